"""Argument checks shared by every layer of flexarm, each raising one error per kind of mistake.

Which error for which mistake (the rule every module follows):

- :class:`~flexarm.errors.ParameterError`: a value given to a function or in a parameter
  file is not a number, is not finite, is out of its range, or is not a whole number where a
  count is wanted. The same bad argument (say ``n_modes = 0``) raises the same type whichever
  function it was given to.
- :class:`~flexarm.errors.ModelError`: each argument is valid, but the model cannot meet the
  request (more modes than the FE mesh has DOFs, fewer oscillatory poles than asked, an
  ill-conditioned mesh for the geometry). Raised by the physics modules themselves.
- :class:`~flexarm.errors.SolverError`: an internal guarantee failed (report it).

Every check returns the value converted to a plain Python ``float`` or ``int``, and its
message is one line: ``[where: ]name = value: what is wrong [unit]``.

Examples
--------
>>> from flexarm import validation
>>> validation.positive("length", 0.5, "m")
0.5
>>> validation.count("n_modes", 0)
Traceback (most recent call last):
...
flexarm.errors.ParameterError: n_modes = 0: must be a whole number >= 1
"""

from __future__ import annotations

import math
import numbers
import reprlib

from flexarm.errors import ParameterError

__all__ = ["count", "finite", "nonnegative", "number", "positive", "within"]


_SHOW = reprlib.Repr()
_SHOW.maxlevel, _SHOW.maxlong, _SHOW.maxstring, _SHOW.maxother = 2, 24, 40, 40


def _prefix(where: str | None, name: str, value: object) -> str:
    # reprlib: a 400-digit integer or a deeply nested array is shown cut short, never in full
    # (and never with a RecursionError)
    return f"{where + ': ' if where else ''}{name} = {_SHOW.repr(value)}"


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def number(name: str, value: object, unit: str = "", *, where: str | None = None) -> float:
    """``value`` as a float: a real number (not a bool), NaN and infinities kept.

    Parameters
    ----------
    name : str
        The argument's or key's name, as the user wrote it.
    value : object
        The value to check.
    unit : str
        Unit shown in the message, e.g. ``"m"`` (empty: none).
    where : str, optional
        A prefix naming the function or file.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        Not a real number, or an integer too large for a float.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.validation import number
    >>> number("mass", np.float32(0.25), "kg")
    0.25
    >>> number("mass", float("nan"))
    nan
    >>> number("mass", "0.25", "kg", where="params.toml")
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: params.toml: mass = '0.25': not a number [kg]
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{_prefix(where, name, value)}: not a number{_unit(unit)}")
    try:
        return float(value)
    except OverflowError:
        raise ParameterError(f"{_prefix(where, name, value)}: too large for a floating-point "
                             f"number{_unit(unit)}") from None


def finite(name: str, value: object, unit: str = "", *, where: str | None = None) -> float:
    """A finite real number (any sign).

    Parameters ``name``, ``value``, ``unit``, ``where`` as in :func:`number`.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        Not a number, NaN or infinite.

    Examples
    --------
    >>> from flexarm.validation import finite
    >>> finite("theta2", -1.5, "rad")
    -1.5
    >>> finite("theta2", float("inf"), "rad")
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: theta2 = inf: must be finite [rad]
    """
    out = number(name, value, unit, where=where)
    if not math.isfinite(out):
        raise ParameterError(f"{_prefix(where, name, value)}: must be finite{_unit(unit)}")
    return out


def positive(name: str, value: object, unit: str = "", *, where: str | None = None,
             allow_inf: bool = False) -> float:
    """A real number > 0 (finite unless ``allow_inf``).

    Parameters ``name``, ``value``, ``unit``, ``where`` as in :func:`number`.

    ``allow_inf`` : bool, default False, accepts ``+inf`` (e.g. a rigid joint).

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        Not a number, NaN, infinite (unless allowed), or <= 0.

    Examples
    --------
    >>> from flexarm.validation import positive
    >>> positive("sample_rate_hz", 200, "Hz")
    200.0
    >>> positive("joint_stiffness", float("inf"), "N m/rad", allow_inf=True)
    inf
    >>> positive("length", 0.0, "m", where="link1")
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: link1: length = 0.0: must be positive [m]
    """
    out = _real(name, value, unit, where, allow_inf)
    if out <= 0:
        raise ParameterError(f"{_prefix(where, name, value)}: must be positive{_unit(unit)}")
    return out


def nonnegative(name: str, value: object, unit: str = "", *, where: str | None = None,
                allow_inf: bool = False) -> float:
    """A real number >= 0 (finite unless ``allow_inf``).

    Parameters ``name``, ``value``, ``unit``, ``where``, ``allow_inf`` as in :func:`positive`.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        Not a number, NaN, infinite (unless allowed), or < 0.

    Examples
    --------
    >>> from flexarm.validation import nonnegative
    >>> nonnegative("payload_mass", 0, "kg")
    0.0
    >>> nonnegative("payload_mass", -0.1, "kg")
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: payload_mass = -0.1: must not be negative [kg]
    """
    out = _real(name, value, unit, where, allow_inf)
    if out < 0:
        raise ParameterError(
            f"{_prefix(where, name, value)}: must not be negative{_unit(unit)}")
    return out


def within(name: str, value: object, lo: float, hi: float, unit: str = "", *,
           where: str | None = None) -> float:
    """A finite real number with ``lo <= value <= hi``.

    Parameters ``name``, ``value``, ``unit``, ``where`` as in :func:`number`.

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        Not a finite number, or outside [lo, hi].

    Examples
    --------
    >>> from flexarm.validation import within
    >>> within("overlap", 0.5, 0.0, 0.95)
    0.5
    >>> within("overlap", 1.0, 0.0, 0.95)
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: overlap = 1.0: must lie in [0, 0.95]
    """
    out = finite(name, value, unit, where=where)
    if not lo <= out <= hi:
        raise ParameterError(f"{_prefix(where, name, value)}: must lie in "
                             f"[{lo:g}, {hi:g}]{_unit(unit)}")
    return out


def count(name: str, value: object, lo: int = 1, hi: int | None = None, *,
          where: str | None = None) -> int:
    """A whole number ``lo <= value (<= hi)``; bools and floats are refused.

    Parameters
    ----------
    name : str
        The argument's name.
    value : object
        The value to check (an ``int`` or numpy integer).
    lo, hi : int
        Inclusive bounds; ``hi = None`` leaves it unbounded.
    where : str, optional
        A prefix naming the function or file.

    Returns
    -------
    int

    Raises
    ------
    ParameterError
        Not a whole number, or out of range.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.validation import count
    >>> count("n_modes", np.int64(3))
    3
    >>> count("n_elements", 2.0)
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: n_elements = 2.0: must be a whole number >= 1
    >>> count("n_modes", 7, hi=6, where="fe_modes")
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: fe_modes: n_modes = 7: must be a whole number <= 6
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{_prefix(where, name, value)}: must be a whole number >= {lo}")
    out = int(value)
    if out < lo:
        raise ParameterError(f"{_prefix(where, name, value)}: must be a whole number >= {lo}")
    if hi is not None and out > hi:
        raise ParameterError(f"{_prefix(where, name, value)}: must be a whole number "
                             f"<= {hi}")
    return out


def _real(name: str, value: object, unit: str, where: str | None, allow_inf: bool) -> float:
    out = number(name, value, unit, where=where)
    if math.isnan(out) or (math.isinf(out) and not (allow_inf and out > 0)):
        allowed = "finite or +inf" if allow_inf else "finite"
        raise ParameterError(f"{_prefix(where, name, value)}: must be {allowed}{_unit(unit)}")
    return out
