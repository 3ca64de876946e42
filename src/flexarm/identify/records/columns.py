"""What a column's name says: which column of the log schema it is (by the aliases a rig
writes: ``time``, ``u``, ``accel (g)``, ``acc_m_s2``, ...), the unit it states, and the
assignment of a file's columns to the schema, with every refusal a header can earn.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

from flexarm.errors import LogFormatError
from flexarm.identify.records.log import COLUMNS, SCHEMA_COLUMNS
from flexarm.identify.records.messages import cli_option, show, show_names
from flexarm.identify.records.units import UNITS

__all__ = ["ALIASES", "split_name", "stated_unit"]

# Column names recognised without a mapping, after lower-casing, spaces and dashes as '_', and
# removing a unit, either in brackets (``accel (g)``, ``time [ms]``) or as a last '_' token
# (``accel_g``, ``time_ms``, ``tip_accel_m_s2``: the canonical names are alias + unit).
ALIASES = {
    "time_s": ("time", "t", "times", "timestamp"),
    "voltage_v": ("voltage", "volt", "volts", "v", "u", "input", "servo_voltage",
                  "input_voltage", "voltage_in", "voltage1", "voltage_1", "v1", "u1", "input1",
                  "input_1", "shoulder_voltage", "voltage_shoulder"),
    "tip_accel_m_s2": ("tip_accel", "accel", "acceleration", "acc", "a", "tip_acceleration",
                       "output"),
    "voltage2_v": ("voltage2", "voltage_2", "v2", "u2", "input2", "input_2", "elbow_voltage",
                   "voltage_elbow"),
    "force_n": ("force", "hammer", "hammer_force", "impact_force", "input_force", "force_in"),
}
_ALIAS_TO_NAME = {alias: name for name, aliases in ALIASES.items() for alias in aliases}
# Units written as the last '_' tokens of a name (``accel_g``), longest first.
_NAME_SUFFIXES = {
    "time_s": (("sec", "s"), ("ms", "ms"), ("us", "us"), ("s", "s")),
    "voltage_v": (("mv", "mV"), ("v", "V")),
    "voltage2_v": (("mv", "mV"), ("v", "V")),
    "force_n": (("kn", "kN"), ("n", "N")),
    "tip_accel_m_s2": (("m_s_2", "m/s^2"), ("m_s2", "m/s^2"), ("ms2", "m/s^2"),
                       ("mps2", "m/s^2"), ("g", "g")),
}

_UNIT_SUFFIX = re.compile(r"^(?P<base>.*?)\s*[(\[](?P<unit>[^)\]]*)[)\]]\s*$")


def split_name(name: str) -> tuple[str, str | None]:
    """(lower-case base name with spaces as '_', unit in brackets or None) of a column name.

    Parameters
    ----------
    name : str
        A column name as the file has it.

    Returns
    -------
    base : str
        The name without its bracketed unit, lower case, runs of spaces and dashes as ``_``.
    unit : str or None
        The unit in brackets, stripped; None when the name has none.

    Examples
    --------
    >>> split_name("Tip Accel [m/s^2]"), split_name("time_ms")
    (('tip_accel', 'm/s^2'), ('time_ms', None))
    """
    match = _UNIT_SUFFIX.match(name)
    base, unit = (match["base"], match["unit"].strip()) if match else (name, None)
    return re.sub(r"[\s\-]+", "_", base.strip().lower()), unit


def name_unit(base: str, canonical: str, any_head: bool) -> str | None:
    """The unit written as the last '_' tokens of ``base`` (``accel_g``), or None."""
    for suffix, unit in _NAME_SUFFIXES[canonical]:
        head = base[: -len(suffix) - 1]
        if base.endswith("_" + suffix) and head and (any_head or head in ALIASES[canonical]):
            return unit
    return None


def recognise(name: str) -> str | None:
    """The canonical name a column name is an alias of (with or without unit), or None. A
    hammer's force is one only with a unit in its name (``force (N)``, ``hammer_kn``,
    ``force_n``): a bare ``force`` or ``hammer`` may be a raw sensor signal in volts."""
    base, bracket = split_name(name)
    if base in _ALIAS_TO_NAME:
        canonical = _ALIAS_TO_NAME[base]
        return None if canonical == "force_n" and bracket is None else canonical
    for canonical in SCHEMA_COLUMNS:
        if name_unit(base, canonical, any_head=False) is not None:
            return canonical
    return None


def stated_unit(name: str) -> str | None:
    """The unit a column name states, in brackets (``elbow (V)``) or as a last ``_`` part
    known for an acceleration or a voltage (``elbow_accel_g``, ``mid_m_s2``, ``force_mv``).

    Parameters
    ----------
    name : str
        A channel's column name.

    Returns
    -------
    str or None
        The unit as written; None when the name states none.

    Examples
    --------
    >>> stated_unit("elbow (V)"), stated_unit("mid_accel_g"), stated_unit("mid")
    ('V', 'g', None)
    """
    base, bracket = split_name(name)
    if bracket is not None:
        return bracket
    for canonical in ("tip_accel_m_s2", "voltage_v"):
        unit = name_unit(base, canonical, any_head=True)
        if unit is not None:
            return unit
    return None


def check_names(where: str, names: list[str]) -> dict[str, int]:
    """Name -> index; refuses empty and repeated names (in one pass: linear in the width)."""
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        if not name:
            raise LogFormatError(f"{where}: column {i + 1} has an empty name")
        if name in index:
            raise LogFormatError(f"{where}: column {i + 1} {show(name)} duplicates column "
                                 f"{index[name] + 1}")
        index[name] = i
    return index


def assign_columns(path: Path, header_where: str, names: list[str],
                    columns: Mapping[str, str] | None, ignore: tuple[str, ...],
                    channels: tuple[str, ...] = ()) -> dict[str, int]:
    """Canonical name -> column index in the file; ``channels`` (response channels read as
    they are) are checked and left out of the recognition by alias."""
    where = f"{path}: {header_where}"
    index = check_names(where, names)
    mapped = {file_name: canonical for canonical, file_name in (columns or {}).items()}
    seen: set[str] = set()
    for name in channels:
        if name in seen:
            raise LogFormatError(f"{where}: output channel {show(name)} given twice")
        seen.add(name)
        if name not in index:
            raise LogFormatError(f"{where}: output channel {show(name)}: no such column in "
                                 f"the header ({show_names(names)})")
        if name in ignore:
            raise LogFormatError(f"{where}: column {show(name)} is both an output channel "
                                 "and ignored")
        if name in mapped:
            role = "the input" if mapped[name] in _INPUT_NAMES else mapped[name]
            raise LogFormatError(f"{where}: column {show(name)} is both an output channel "
                                 f"and {role} ({mapped[name]})")
        alias = recognise(name)
        if alias in ("time_s", *_INPUT_NAMES) and alias not in (columns or {}):
            role = "the time" if alias == "time_s" else "the input"
            raise LogFormatError(f"{where}: column {show(name)} is both an output channel "
                                 f"and {role} ({alias}, by its name)")
    assigned: dict[str, int] = {}
    for canonical, file_name in (columns or {}).items():
        if canonical not in SCHEMA_COLUMNS:
            raise LogFormatError(f"{path}: column mapping {canonical}={file_name}: "
                                 f"{canonical!r} is not one of {', '.join(SCHEMA_COLUMNS)}")
        if file_name not in index:
            raise LogFormatError(f"{where}: column mapping {canonical}={file_name}: no column "
                                 f"{show(str(file_name))} in the header "
                                 f"({show_names(names)})")
        if file_name in ignore:
            raise LogFormatError(f"{where}: column {show(file_name)} is both mapped to "
                                 f"{canonical} and ignored")
        assigned[canonical] = index[file_name]
    for name in ignore:
        if name not in index:
            raise LogFormatError(f"{where}: ignored column {show(str(name))} is not in the "
                                 f"header ({show_names(names)})")
    skip = (set(assigned.values()) | {index[name] for name in ignore}
            | {index[name] for name in channels})
    unknown = []
    for i, name in enumerate(names):
        if i in skip:
            continue
        canonical = recognise(name)
        if canonical is None:
            unknown.append(i)
            continue
        if canonical in assigned:
            j = assigned[canonical]
            raise LogFormatError(
                f"{where}: columns {j + 1} {show(names[j])} and {i + 1} {show(name)} both "
                f"give {canonical} (leave one out with {cli_option('--ignore-column', name)})")
        assigned[canonical] = i
    _check_one_input(where, names, assigned)
    given = {*assigned, *(("voltage_v",) if "force_n" in assigned else ())}
    missing = [c for c in COLUMNS if c not in given and not (channels and c == "tip_accel_m_s2")]
    if unknown:
        i = unknown[0]
        name = names[i]
        ignore_hint = f"leave it out with {cli_option('--ignore-column', name)}"
        if len(missing) == 1:
            hint = f"read it with {cli_option('--column', f'{missing[0]}={name}')} or {ignore_hint}"
        elif missing:
            hint = (f"read it with {cli_option('--column', f'NAME={name}')} (NAME one of "
                    f"{', '.join(missing)}) or {ignore_hint}")
        else:
            hint = ignore_hint
        raise LogFormatError(f"{where}: column {i + 1} {show(name)} is unknown (expected "
                             f"{', '.join(COLUMNS)} or an alias); {hint}")
    for canonical in ("voltage_v",) if channels else ("voltage_v", "tip_accel_m_s2"):
        if canonical not in given:
            hint = " (force_n=COLUMN for a hammer's force)" if canonical == "voltage_v" else ""
            raise LogFormatError(f"{where}: no {canonical} column (header: "
                                 f"{show_names(names)}); name one with "
                                 f"{cli_option('--column', f'{canonical}=COLUMN')}{hint}")
    return assigned


_INPUT_NAMES = ("voltage_v", "voltage2_v", "force_n")


def _check_one_input(where: str, names: list[str], assigned: Mapping[str, int]) -> None:
    """Refuse a hammer's force beside a voltage input: a record has one kind of input."""
    if "force_n" not in assigned:
        return
    for other in ("voltage_v", "voltage2_v"):
        if other in assigned:
            i, j = sorted((assigned[other], assigned["force_n"]))
            first, second = (other, "force_n") if i == assigned[other] else ("force_n", other)
            raise LogFormatError(
                f"{where}: columns {i + 1} {show(names[i])} ({first}) and {j + 1} "
                f"{show(names[j])} ({second}) are both an input: a record is driven by a "
                f"voltage or by a hammer's force (leave one out with "
                f"{cli_option('--ignore-column', names[j])})")


def column_unit(path: Path, header_where: str, canonical: str, name: str,
                explicit: bool) -> tuple[float, str | None]:
    """(scale to SI, unit) stated by a column name, in brackets or as a suffix; 1, None when
    it states none. A mapped input (``explicit`` voltage_v, a force say) keeps its own unit;
    a hammer's ``force_n`` whose name states a voltage is refused."""
    base, bracket = split_name(name)
    table = UNITS[canonical]
    suffix = name_unit(base, canonical, any_head=explicit)
    if canonical == "force_n":
        volts = bracket if bracket is not None else name_unit(base, "voltage_v", any_head=True)
        if volts is not None and volts.replace(" ", "").lower() in UNITS["voltage_v"]:
            raise LogFormatError(
                f"{path}: {header_where}: column {show(name)} is the input force_n [N], but "
                f"its name states {volts}, a voltage: map it to voltage_v "
                f"({cli_option('--column', f'voltage_v={name}')})")
    if bracket is None:
        if suffix is None and canonical == "voltage_v" and explicit:
            # a hammer's column named as such (force_n, hammer_kn) mapped to voltage_v
            suffix = name_unit(base, "force_n", any_head=False)
            if suffix is not None:
                return 1.0, suffix
        if suffix is None:
            return 1.0, None
        return table[suffix.lower()], suffix
    key = bracket.lower() if canonical == "tip_accel_m_s2" else bracket.lower().replace(" ", "")
    key = key.replace("**", "^")
    if key not in table:
        if canonical == "voltage_v" and explicit:
            return 1.0, bracket
        raise LogFormatError(f"{path}: {header_where}: column {show(name)}: unit "
                             f"{bracket!r} is not one of {', '.join(sorted(table))}")
    if suffix is not None and table[suffix.lower()] != table[key]:
        raise LogFormatError(f"{path}: {header_where}: column {show(name)} states two "
                             f"units, {suffix} and {bracket}")
    return table[key], bracket
