"""Physical units of a record's channels: the spellings accepted, their factors to SI, and
the sensor sensitivities that turn volts into a quantity.

Every table maps a spelling (lower case, as :func:`unit_key` writes it) to the factor that
takes a value in that unit to SI.
"""

from __future__ import annotations

import math
import re

__all__ = ["ACCEL_UNITS", "FORCE_UNITS", "G_M_S2", "TIME_UNITS", "VOLTAGE_UNITS",
           "input_quantity", "parse_sensitivity", "unit_key"]

#: Standard gravity [m/s²] (CGPM 1901), the factor of an acceleration given in g.
G_M_S2 = 9.80665


# Units: scale factor to SI, per quantity; the keys are the spellings accepted in brackets.
ACCEL_UNITS = {"g": G_M_S2, "m/s2": 1.0, "m/s^2": 1.0, "m/s²": 1.0, "m_s2": 1.0,
                "m s-2": 1.0, "ms-2": 1.0, "m/s/s": 1.0}
TIME_SPELLINGS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6}
VOLTAGE_UNITS = {"v": 1.0, "mv": 1e-3}
FORCE_UNITS = {"n": 1.0, "kn": 1e3}
#: The table of each schema column.
UNITS = {"time_s": TIME_SPELLINGS, "voltage_v": VOLTAGE_UNITS, "tip_accel_m_s2": ACCEL_UNITS,
         "voltage2_v": VOLTAGE_UNITS, "force_n": FORCE_UNITS}
#: Values of the ``time_unit`` option and their factor to seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
TIME_UNIT_WORDS = {"s": "seconds", "ms": "milliseconds", "us": "microseconds"}



#: Physical units a sensor sensitivity may be per: SI factor and quantity.
_SENSITIVITY_PER = {**{unit: (factor, "acceleration") for unit, factor in ACCEL_UNITS.items()},
                    "n": (1.0, "force")}
_SENSITIVITY = re.compile(r"(?P<value>[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
                          r"|[+-]?(?:inf|infinity|nan))\s*(?P<volt>mv|v)\s*/\s*(?P<per>.+)",
                          re.ASCII | re.IGNORECASE)


def unit_key(text: str) -> str:
    """A unit as written in a sensitivity or a channel's unit line, as the key of the unit
    tables: lower case, no spaces, ``**`` read as ``^`` (``M/S**2`` -> ``m/s^2``).

    Parameters
    ----------
    text : str
        A unit as written.

    Returns
    -------
    str
        The key of :data:`ACCEL_UNITS` (and the other tables) it would be.

    Examples
    --------
    >>> unit_key(" M/S**2 "), unit_key("m s-2")
    ('m/s^2', 'ms-2')
    """
    return text.strip().lower().replace(" ", "").replace("**", "^")


def parse_sensitivity(text: str) -> tuple[float, str, str]:
    """A sensor sensitivity ``100mV/g``, ``1.02 V/(m/s^2)``, ``2.25 mV/N`` as (volts per SI
    unit, quantity ``"acceleration"`` or ``"force"``, the unit it is per as written).

    Parameters
    ----------
    text : str
        The sensitivity as a header line or the command line writes it.

    Returns
    -------
    volts_per_si : float
        Volts per SI unit of the quantity [V/(m/s^2)] or [V/N].
    quantity : str
        ``"acceleration"`` or ``"force"``.
    per : str
        The unit it is per, as written.

    Raises
    ------
    ValueError
        Saying what is wrong (the caller adds the file and the line).

    Examples
    --------
    >>> parse_sensitivity("1 V/N")
    (1.0, 'force', 'N')
    >>> volts, quantity, per = parse_sensitivity("100mV/g")
    >>> round(volts, 6), quantity, per
    (0.010197, 'acceleration', 'g')
    """
    match = _SENSITIVITY.fullmatch(text.strip())
    if match is None:
        raise ValueError(f"{text!r} is not a sensitivity NUMBER mV/UNIT or NUMBER V/UNIT "
                         "(UNIT g, m/s^2 or N), e.g. 100mV/g")
    per = match["per"].strip()
    if per.startswith("(") and per.endswith(")"):
        per = per[1:-1].strip()
    key = unit_key(per)
    if key not in _SENSITIVITY_PER:
        raise ValueError(f"{text!r}: a sensitivity is per g, m/s^2 or N, not per {per!r}")
    value = float(match["value"])
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{text!r}: a sensitivity must be a finite number > 0")
    factor, quantity = _SENSITIVITY_PER[key]
    volts = value * (1e-3 if match["volt"].lower() == "mv" else 1.0)
    return volts / factor, quantity, per


def input_quantity(unit: str) -> str | None:
    """What an input in ``unit`` is: ``"voltage"`` (V, mV), ``"force"`` (N, kN) or None.

    Parameters
    ----------
    unit : str
        A unit as written.

    Returns
    -------
    str or None
        The quantity, None for a unit of neither.

    Examples
    --------
    >>> input_quantity("mV"), input_quantity(" N "), input_quantity("lbf")
    ('voltage', 'force', None)
    """
    key = unit_key(unit)
    return "voltage" if key in VOLTAGE_UNITS else "force" if key in FORCE_UNITS else None


def canonical_accel_unit(unit: str) -> str:
    """The acceleration unit a reader reports, ``"g"`` or ``"m/s^2"``, of a spelling."""
    return "g" if unit.strip().lower() == "g" else "m/s^2"


def canonical_time_unit(unit: str) -> str:
    """The key of :data:`TIME_UNITS` (``"s"``, ``"ms"``, ``"us"``) of a spelling."""
    unit = unit.strip().lower()
    return {"sec": "s", "µs": "us", "μs": "us"}.get(unit, unit)
