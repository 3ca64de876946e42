"""Numbers for people: intervals and estimates printed to the precision their width needs,
and values made JSON-ready (:func:`finite_json`)."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["finite_json", "format_interval", "plural", "significant_decimals"]


def significant_decimals(width: float, digits: int = 2) -> int:
    """Decimals needed to show ``digits`` significant figures of ``width`` (>= 0).

    Parameters
    ----------
    width : float
        The width (or standard error) that sets the precision; zero or non-finite gives 6.
    digits : int
        Significant figures of the width to keep.

    Examples
    --------
    >>> significant_decimals(0.00042)
    5
    >>> significant_decimals(12.0)
    0
    """
    if not (math.isfinite(width) and width > 0):
        return 6
    return max(0, digits - 1 - math.floor(math.log10(width)))


def format_interval(low: float, high: float, *, digits: int = 2, sep: str = ", ") -> str:
    """``[low, high]`` with as many decimals as two significant figures of the width need.

    An interval printed at the estimate's precision can read ``[0.18339, 0.18339]``; here the
    two ends always differ in the last shown digit (unless the width is zero).

    Examples
    --------
    >>> format_interval(0.183386, 0.183394)
    '[0.1833860, 0.1833940]'
    >>> format_interval(0.61, 0.66)
    '[0.610, 0.660]'
    """
    if not (math.isfinite(low) and math.isfinite(high)):
        return "[-, -]"
    decimals = significant_decimals(abs(high - low), digits)
    return f"[{low:.{decimals}f}{sep}{high:.{decimals}f}]"


def plural(count: int, word: str, plural_form: str | None = None) -> str:
    """``"1 mode"``, ``"3 modes"``: a count with its noun in the right number.

    Examples
    --------
    >>> plural(1, "mode"), plural(4, "segment")
    ('1 mode', '4 segments')
    """
    return f"{count} {word if count == 1 else (plural_form or word + 's')}"


def finite_json(value: Any, path: str = "") -> tuple[Any, list[str]]:
    """A JSON-ready copy of ``value``, and the paths of the numbers that became None.

    numpy arrays become lists and numpy scalars plain numbers, tuples become lists, mapping
    keys strings; every non-finite float (NaN, inf; a complex with a non-finite part) becomes
    None, since it is not JSON. The paths (``poles[2].damping_ratio``) let the caller say which
    values were written as null. The result serialises with ``json.dump(...,
    allow_nan=False)`` when ``value`` holds nothing else than those types, str, bool and None.

    Parameters
    ----------
    value : object
        Nested dicts, lists, tuples, numpy arrays and scalars, str, int, float, complex, None.
    path : str
        The name of ``value`` itself, the prefix of the paths.

    Returns
    -------
    clean : object
        The copy.
    replaced : list of str
        The path of each number replaced by None, in order (``"value"`` for ``value`` itself
        without a ``path``).

    Examples
    --------
    >>> import numpy as np
    >>> finite_json({"f": [1.0, float("inf")], "n": np.int64(3)})
    ({'f': [1.0, None], 'n': 3}, ['f[1]'])
    >>> finite_json({2: np.array([np.nan, 0.5])}, "fit")
    ({'2': [None, 0.5]}, ['fit.2[0]'])
    """
    replaced: list[str] = []

    def walk(obj: Any, where: str) -> Any:
        if hasattr(obj, "tolist") and hasattr(obj, "dtype"):  # numpy array or scalar
            obj = obj.tolist()
        if isinstance(obj, dict):
            return {str(key): walk(item, f"{where}.{key}" if where else str(key))
                    for key, item in obj.items()}
        if isinstance(obj, list | tuple):
            return [walk(item, f"{where}[{i}]") for i, item in enumerate(obj)]
        finite = (math.isfinite(obj.real) and math.isfinite(obj.imag)
                  if isinstance(obj, complex) else
                  not isinstance(obj, float) or math.isfinite(obj))
        if not finite:
            replaced.append(where or "value")
            return None
        return obj

    return walk(value, path), replaced
