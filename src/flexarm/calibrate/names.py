"""The calibratable parameters: their names and where each sits in ArmParameters.

A free parameter is named canonically ``section.key`` (``link1.flexural_rigidity``,
``motor1.torque_constant``) or by a short name (``EI1``, ``tip_mass2``, ``payload``); the
structural damping ratio of the closed-loop model, not an ArmParameters key, is
``damping_ratio``.
"""

from __future__ import annotations

from collections.abc import Sequence

from flexarm.errors import ParameterError
from flexarm.parameters import ArmParameters

__all__ = ["DAMPING", "DEFAULT_FREE", "parameter_label", "resolve_parameter"]

#: Parameters calibrated by default (by :func:`flexarm.calibrate.calibrate`'s callers:
#: ``flexarm calibrate`` and ``flexarm reproduce --logs``): the beams' stiffness and the
#: payload, the three a lab most often does not know, well determined by 3 modes over the
#: elbow angles.
DEFAULT_FREE = ("EI1", "EI2", "tip_mass2")

#: The ArmParameters keys of a link and of a motor that can be freed.
LINK_KEYS = ("length", "beam_mass", "flexural_rigidity", "hub_inertia", "tip_mass",
             "tip_inertia", "hub_offset", "tip_offset")
MOTOR_KEYS = ("gear_ratio", "torque_constant", "back_emf_constant", "armature_resistance",
              "viscous_friction", "rotor_inertia")
#: The structural modal damping ratio of the closed-loop model (not an ArmParameters key).
DAMPING = "damping_ratio"
_SHORT = {"flexural_rigidity": "EI"}


def _aliases() -> dict[str, str]:
    table = {DAMPING: DAMPING, "zeta": DAMPING}
    for number in (1, 2):
        for key in LINK_KEYS:
            canonical = f"link{number}.{key}"
            table[f"{_SHORT.get(key, key)}{number}"] = canonical
            table[f"{key}{number}"] = canonical
        for key in MOTOR_KEYS:
            table[f"{key}{number}"] = f"motor{number}.{key}"
    table["payload"] = "link2.tip_mass"
    return {k.lower(): v for k, v in table.items()}


_ALIASES = _aliases()


def resolve_parameter(name: str) -> str:
    """The canonical ``section.key`` of a parameter name (or ``"damping_ratio"``).

    Parameters
    ----------
    name : str
        ``link1.flexural_rigidity``, ``link1__flexural_rigidity``, or a short name: ``EI1``,
        ``EI2``, ``beam_mass1``, ``tip_mass2`` (also ``payload``), ``hub_inertia2``,
        ``tip_offset1``, ``torque_constant1``, ... (the key followed by the link or motor
        number), or ``damping_ratio`` (structural damping of the closed-loop model).

    Returns
    -------
    str
        ``link1.flexural_rigidity``, ``motor1.torque_constant``, ... or ``damping_ratio``.

    Raises
    ------
    ParameterError
        An unknown name; the message lists the short names.

    Examples
    --------
    >>> from flexarm.calibrate import resolve_parameter
    >>> resolve_parameter("EI1"), resolve_parameter("payload"), resolve_parameter("zeta")
    ('link1.flexural_rigidity', 'link2.tip_mass', 'damping_ratio')
    >>> resolve_parameter("link2__hub_offset"), resolve_parameter("torque_constant1")
    ('link2.hub_offset', 'motor1.torque_constant')
    >>> resolve_parameter("EI3")
    Traceback (most recent call last):
    ...
    flexarm.errors.ParameterError: free parameter 'EI3': unknown; the short names are ...
    """
    text = str(name).strip()
    dotted = text.replace("__", ".")
    section, sep, key = dotted.partition(".")
    if sep:
        keys = LINK_KEYS if section in ("link1", "link2") else (
            MOTOR_KEYS if section in ("motor1", "motor2") else ())
        if key in keys:
            return f"{section}.{key}"
    elif text.lower() in _ALIASES:
        return _ALIASES[text.lower()]
    known = ", ".join(dict.fromkeys(parameter_label(v) for v in _ALIASES.values()))
    raise ParameterError(f"free parameter {name!r}: unknown; the short names are {known} "
                         "(payload = tip_mass2), or section.key, e.g. link1.flexural_rigidity")


def parameter_label(canonical: str) -> str:
    """The short name of a canonical parameter (``link1.flexural_rigidity`` -> ``EI1``).

    Parameters
    ----------
    canonical : str
        A name returned by :func:`resolve_parameter`.

    Returns
    -------
    str
        The short name (``EI1``, ``tip_mass2``, ``torque_constant1``, ``damping_ratio``).

    Examples
    --------
    >>> from flexarm.calibrate import parameter_label, resolve_parameter
    >>> parameter_label("link1.flexural_rigidity"), parameter_label("motor1.torque_constant")
    ('EI1', 'torque_constant1')
    >>> parameter_label(resolve_parameter("payload"))
    'tip_mass2'
    """
    if canonical == DAMPING:
        return DAMPING
    section, _, key = canonical.partition(".")
    return f"{_SHORT.get(key, key)}{section[-1]}"


def parameter_value(params: ArmParameters, canonical: str) -> float:
    """The value of a canonical parameter (not ``damping_ratio``) in ``params`` [SI]."""
    section, _, key = canonical.partition(".")
    return float(getattr(getattr(params, section), key))


def with_values(params: ArmParameters, names: Sequence[str], values: Sequence[float]
                ) -> tuple[ArmParameters, float | None]:
    """``params`` with the named values set; the structural damping ratio returned apart."""
    changes, zeta = {}, None
    for name, value in zip(names, values):
        if name == DAMPING:
            zeta = float(value)
        else:
            changes[name.replace(".", "__")] = float(value)
    return (params.replace(**changes) if changes else params), zeta


def join_names(names: Sequence[str]) -> str:
    """``a``, ``a and b``, ``a, b and c``: names in a sentence."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
