"""From named channels to a checked :class:`~flexarm.identify.records.Log`: the one place
where every reader (CSV/TSV, TDMS, UFF, .mat, HDF5) maps its channels to the log schema,
applies their units, refuses values the numerics cannot take and silent channels, and finds
the sample rate from a time column or a stated rate, saying every assumption in ``notes``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import LogFormatError
from flexarm.identify.records.columns import (
    assign_columns,
    column_unit,
    recognise,
    stated_unit,
)
from flexarm.identify.records.header import channel_names, number_or_none
from flexarm.identify.records.log import (
    INPUTS,
    MAX_ABS_VALUE,
    MIN_SIGNAL_PEAK,
    SAMPLE_RATE_BOUNDS_HZ,
    Log,
)
from flexarm.identify.records.messages import show
from flexarm.identify.records.units import (
    ACCEL_UNITS,
    G_M_S2,
    TIME_UNIT_WORDS,
    TIME_UNITS,
    UNITS,
    canonical_accel_unit,
    canonical_time_unit,
    input_quantity,
    unit_key,
)

pd = lazy_module("pandas")  # imported on first use: start-up time

__all__ = ["check_values"]

def _resolve(path: Path, quantity: str, stated: dict[str, str]) -> str | None:
    if len(set(stated.values())) > 1:
        raise LogFormatError(f"{path}: {quantity} unit stated differently: "
                             + ", ".join(f"{k} says {v}" for k, v in stated.items()))
    return next(iter(stated.values()), None)


def check_values(path: Path, first_line: int, name: str, column: np.ndarray,
                 signal: bool, row: str = "line") -> None:
    """Refuse values the numerics cannot take, and a silent (constant) signal channel.

    Parameters
    ----------
    path : Path or str
        The file, for messages.
    first_line : int
        The row number of the column's first value (1-based, as messages count rows).
    name : str
        The column's name, for messages.
    column : ndarray
        The values in SI units.
    signal : bool
        Whether the column is a signal (refused when constant or below
        :data:`~flexarm.identify.records.MIN_SIGNAL_PEAK`), not a time column.
    row : str
        What a row is called in messages (``"line"``, ``"sample"``).

    Raises
    ------
    LogFormatError
        One line naming the file, the row and the column.

    Examples
    --------
    >>> check_values("log.csv", 2, "tip", np.ones(4), signal=True)
    Traceback (most recent call last):
    ...
    flexarm.errors.LogFormatError: log.csv: column 'tip' is constant (1 on all 4 data lines): ...
    """
    magnitude = np.abs(column)
    peak = int(np.argmax(magnitude))
    if magnitude[peak] > MAX_ABS_VALUE:
        raise LogFormatError(
            f"{path}: {row} {first_line + peak}, column {show(name)}: {column[peak]:.6g} "
            f"(in SI units) is beyond +-{MAX_ABS_VALUE:g}, which the spectra cannot square")
    if not signal:
        return
    if np.all(column == column[0]):
        raise LogFormatError(
            f"{path}: column {show(name)} is constant ({column[0]:.6g} on all {column.size} "
            f"data lines): a silent channel; check the wiring or the column mapping")
    if magnitude[peak] < MIN_SIGNAL_PEAK:
        raise LogFormatError(
            f"{path}: column {show(name)}: its largest magnitude {magnitude[peak]:.3g} (in SI "
            f"units) is below {MIN_SIGNAL_PEAK:g}, where squares underflow; rescale it")


def check_rate(where: str, rate: float, origin: str) -> None:
    """Refuse a sample rate outside :data:`SAMPLE_RATE_BOUNDS_HZ`; ``origin`` says where it
    comes from."""
    lo, hi = SAMPLE_RATE_BOUNDS_HZ
    if not (math.isfinite(rate) and lo <= rate <= hi):
        raise LogFormatError(f"{where}: sample rate {rate:.6g} Hz {origin} is outside "
                             f"[{lo:g}, {hi:g}] Hz")


def build_log(path: Path, names: list[str],
              read_values: Callable[[list[int]], np.ndarray], *, has_rows: bool,
              columns: Mapping[str, str] | None, ignore: tuple[str, ...],
              metadata: dict[str, object], meta_where: Mapping[str, str],
              free: tuple[str, ...], accel_unit: str | None, time_unit: str | None,
              sample_rate_hz: float | None, time_tolerance: float, gap_factor: float,
              min_samples: int, header_where: str, row: str, first_row: int,
              unit_names: Sequence[str] | None = None,
              channels: Sequence[str] | None = None) -> Log:
    """The checks and the :class:`Log` shared by :func:`read_log` and the other formats'
    readers (:mod:`flexarm.identify.records.daq`): column mapping, units, values, time and
    sample rate.

    ``names`` are the channels' names as the file has them; ``read_values(used)`` gives the
    used channels (indices into ``names``) as float64 of shape (n, len(used)). Messages name
    ``header_where`` (``"line 3"``, ``"channels"``) for the channel list, ``meta_where[key]``
    for a metadata key, and rows as ``f"{row} {k}"`` counted from ``first_row``.
    ``unit_names`` (default ``names``) are the names whose bracket or suffix states a unit,
    e.g. ``"Force (N)"`` for a channel named ``Force`` whose file property says ``N``.
    ``channels`` are response channels read as they are (None: the ``outputs`` header line's,
    if any); the ``input`` header line names the input column unless ``columns`` does.
    """
    unit_names = names if unit_names is None else list(unit_names)
    if channels is None:
        channels = (channel_names(str(metadata["outputs"])) if "outputs" in metadata else ())
    channels = tuple(channels)
    if "input" in metadata and not {"voltage_v", "force_n"} & set(columns or {}):
        name = str(metadata["input"]).strip()
        columns = {**(columns or {}),
                   "force_n" if recognise(name) == "force_n" else "voltage_v": name}
    if "signals" in metadata:  # recorded signals identification does not use: left out
        mapped = set((columns or {}).values())
        ignore = (*ignore, *(name for name in channel_names(str(metadata["signals"]))
                             if name in names and name not in ignore and name not in mapped
                             and name not in channels))
    assigned = assign_columns(path, header_where, names, columns, ignore, channels)
    explicit = set((columns or {}).keys())
    if not has_rows:
        raise LogFormatError(f"{path}: {header_where}: header only, no data rows")
    if time_unit is not None and "time_s" not in assigned:
        raise LogFormatError(f"{path}: {header_where}: time_unit {time_unit!r} given but "
                             "the file has no time column")

    notes: list[str] = []
    scales, units = {}, {}
    for canonical, index in assigned.items():
        scales[canonical], units[canonical] = column_unit(
            path, header_where, canonical, unit_names[index], canonical in explicit)
    # The format's own names state the SI unit, but as a default: a header or option may
    # say otherwise (``tip_accel_m_s2`` with ``# accel_unit: g``) without a conflict.
    standard = {c for c, i in assigned.items() if names[i] == c}
    for canonical in standard:
        scales[canonical], units[canonical] = 1.0, None
    tip_index = assigned.get("tip_accel_m_s2")
    if tip_index is None:  # a log read as channels: its first channel stands in, as it is
        tip_index = names.index(channels[0])
        units["tip_accel_m_s2"] = None
        standard.add("tip_accel_m_s2")
    accel_name = names[tip_index]
    stated_accel: dict[str, str] = {}
    if accel_unit is not None:
        stated_accel["option accel_unit"] = canonical_accel_unit(accel_unit)
    if "accel_unit" in metadata:
        stated_accel[f"{meta_where['accel_unit']} accel_unit"] = canonical_accel_unit(
            str(metadata["accel_unit"]))
    if units["tip_accel_m_s2"] is not None:
        stated_accel[f"column {show(accel_name)}"] = canonical_accel_unit(units["tip_accel_m_s2"])
    accel_word = _resolve(path, "acceleration", stated_accel)
    if accel_word is None:
        accel_word = "m/s^2"
    if not stated_accel and "tip_accel_m_s2" not in standard:
        notes.append(f"acceleration column {show(accel_name)} read in m/s^2: neither its name "
                     "nor the header states a unit (if it is in g use --accel-unit g)")
    elif accel_word == "g" and len(stated_accel) == 1 and units["tip_accel_m_s2"] is not None:
        notes.append(f"acceleration column {show(accel_name)} read in g, as its name states "
                     f"(x {G_M_S2} m/s^2)")
    scales["tip_accel_m_s2"] = ACCEL_UNITS[accel_word]

    input_column, input_name, input_unit = _input(path, names, assigned, scales, units,
                                                  standard, metadata, meta_where, notes)
    input2_name = names[assigned["voltage2_v"]] if "voltage2_v" in assigned else None
    if input2_name is not None and "voltage2_v" not in standard:
        if units["voltage2_v"] is None:
            notes.append(f"second input column {show(input2_name)} read in V: its name "
                         "states no unit")
        elif units["voltage2_v"].lower() == "mv":
            notes.append(f"second input column {show(input2_name)} read in mV, as its name "
                         "states")

    time_word = "s"
    time_assumed = False
    if "time_s" in assigned:
        time_name = names[assigned["time_s"]]
        stated_time: dict[str, str] = {}
        if time_unit is not None:
            stated_time["option time_unit"] = canonical_time_unit(time_unit)
        if units["time_s"] is not None:
            stated_time[f"column {show(time_name)}"] = canonical_time_unit(units["time_s"])
        resolved = _resolve(path, "time", stated_time)
        time_assumed = resolved is None and "time_s" not in standard
        time_word = resolved or "s"
        scales["time_s"] = TIME_UNITS[time_word]

    channel_index = [names.index(name) for name in channels]
    used = sorted(set(assigned.values()) | set(channel_index))
    values = read_values(used)
    position = {index: k for k, index in enumerate(used)}
    first_data_line = first_row
    n = len(values)
    if n == 0:
        raise LogFormatError(f"{path}: {header_where}: header only, no data rows")
    if n < min_samples:
        raise LogFormatError(f"{path}: {row}s {first_data_line}-{first_data_line + n - 1}: "
                             f"too few samples ({n}, need at least {min_samples})")
    signals = {}
    for canonical, index in assigned.items():
        signals[canonical] = values[:, position[index]] * scales[canonical]
    # A two-input log may leave one input unexcited (all zero), never both.
    quiet = {c for c in ("voltage_v", "voltage2_v")
             if input2_name is not None and not np.any(signals[c])}
    for canonical, index in assigned.items():
        check_values(path, first_data_line, names[index], signals[canonical],
                      signal=canonical != "time_s" and (canonical not in quiet
                                                        or len(quiet) == 2), row=row)
    raw_channels = {name: values[:, position[index]]
                    for name, index in zip(channels, channel_index, strict=True)}
    for name, column in raw_channels.items():
        check_values(path, first_data_line, name, column, signal=True, row=row)
    if "tip_accel_m_s2" not in signals:
        signals["tip_accel_m_s2"] = raw_channels[channels[0]]

    rates: dict[str, float] = {}
    if sample_rate_hz is not None:
        rates["option sample_rate_hz"] = float(sample_rate_hz)
    if "sample_rate_hz" in metadata:
        rates[f"{meta_where['sample_rate_hz']} sample_rate_hz"] = float(
            metadata["sample_rate_hz"])
    if "time_s" in assigned:
        reading = (f"column {show(time_name)} read as {TIME_UNIT_WORDS[time_word]}"
                   + (" (its name states no unit; if it is in ms use --time-unit ms)"
                      if time_assumed else ""))
        time_s = signals["time_s"]
        sample_rate_hz, jitter = check_time(path, time_s, values[:, position[assigned["time_s"]]],
                                 first_data_line, time_name, time_tolerance, gap_factor,
                                 row=row)
        if any(abs(r - sample_rate_hz) > time_tolerance * sample_rate_hz for r in rates.values()):
            raise LogFormatError(f"{path}: sample rate stated differently: "
                                 + ", ".join(f"{k} {v:.9g} Hz" for k, v in rates.items())
                                 + f", time column {sample_rate_hz:.9g} Hz ({reading})")
        check_rate(str(path), sample_rate_hz, f"inferred from {reading}")
        time_source = "column"
        if rates:
            rate_note = (f"sample rate {sample_rate_hz:.9g} Hz from {reading}, as "
                         f"{next(iter(rates))} states")
        else:
            rate_note = f"sample rate {sample_rate_hz:.9g} Hz inferred from {reading}"
            notes.append(rate_note + "; no sample_rate_hz header or option states it")
    else:
        if not rates:
            raise LogFormatError(f"{path}: {header_where}: no time column and no sample "
                                 "rate (add '# sample_rate_hz: ...' or give --sample-rate)")
        origin, sample_rate_hz = next(iter(rates.items()))
        if any(abs(r - sample_rate_hz) > time_tolerance * sample_rate_hz for r in rates.values()):
            raise LogFormatError(f"{path}: sample rate stated differently: "
                                 + ", ".join(f"{k} {v:.9g} Hz" for k, v in rates.items()))
        time_s = np.arange(n) / sample_rate_hz
        jitter = 0.0
        time_source = "sample_rate"
        rate_note = f"sample rate {sample_rate_hz:.9g} Hz from {origin} (no time column)"
        notes.append(f"no time column: times built from the sample rate {sample_rate_hz:.9g} Hz of "
                     f"{origin}, starting at 0 s")

    columns_out = {"time_s": time_s, input_column: signals[input_column],
                   "tip_accel_m_s2": signals["tip_accel_m_s2"]}
    if input2_name is not None:
        columns_out["voltage2_v"] = signals["voltage2_v"]
    data = pd.DataFrame(columns_out, copy=False)
    return Log(data=data, sample_rate_hz=float(sample_rate_hz), metadata=metadata, source=path,
               jitter=float(jitter), input_name=input_name, output_name=accel_name,
               accel_unit=accel_word, time_source=time_source, comments=free,
               notes=tuple(notes), time_unit=time_word, sample_rate_note=rate_note,
               ignored_columns=ignore, input2_name=input2_name, channels=raw_channels,
               channel_units={name: stated_unit(unit_names[names.index(name)])
                              for name in raw_channels},
               input_column=input_column, input_unit=input_unit)


def _input(path: Path, names: list[str], assigned: Mapping[str, int], scales: dict,
           units: dict, standard: set[str], metadata: Mapping[str, object],
           meta_where: Mapping[str, str], notes: list[str]) -> tuple[str, str, str]:
    """(schema name, file's name, unit) of the input column: a voltage (``voltage_v``) or a
    hammer's force (``force_n``), its unit from its name or the header's ``input_unit``
    (which must state the same quantity, and the same unit if both state one); its scale set
    in ``scales`` and what was assumed said in ``notes``."""
    column = "force_n" if "force_n" in assigned else "voltage_v"
    name, unit = names[assigned[column]], units[column]
    quantity, si = INPUTS[column]
    if column == "voltage_v" and unit is not None and input_quantity(unit) != "voltage":
        quantity = input_quantity(unit)  # a force (or another unit) mapped to voltage_v
    if "input_unit" in metadata:
        where, said = meta_where["input_unit"], str(metadata["input_unit"]).strip()
        told = input_quantity(said)
        if quantity is not None and told != quantity:
            other = "force_n" if told == "force" else "voltage_v"
            which = f"column {show(name)}" + (f" ({column})" if name != column else "")
            raise LogFormatError(
                f"{path}: {where}: metadata input_unit: {said} is a {told}, but the input "
                f"{which} is a {quantity}; name a {told}'s column {other} "
                f"(--column {other}=COLUMN)")
        if unit is None:
            unit = said
            scales[column] = UNITS[column][unit_key(said)]
            notes.append(f"input column {show(name)} read in {said}, as the header's "
                         "input_unit states")
        elif UNITS[column].get(unit_key(unit)) != UNITS[column].get(unit_key(said)):
            raise LogFormatError(f"{path}: input unit stated differently: column "
                                 f"{show(name)} says {unit}, {where} input_unit says {said}")
    elif unit is None:
        if column not in standard:
            notes.append(f"input column {show(name)} read in {si}: its name states no unit")
    elif quantity != INPUTS[column][0]:
        notes.append(f"input column {show(name)} kept in its own unit {unit} (mapped to "
                     f"{column})")
    elif unit_key(unit) != si.lower():
        notes.append(f"input column {show(name)} read in {unit}, as its name states")
    return column, name, si if quantity == INPUTS[column][0] else unit


def check_options(path: Path, separator, decimal, accel_unit, time_unit, sample_rate_hz,
                  time_tolerance, gap_factor, min_samples) -> None:
    """Refuse option values by name before the file is opened."""
    if separator is not None and not (
            separator == r"\s+" or (isinstance(separator, str) and len(separator) == 1
                                    and separator not in "\r\n\"")):
        raise LogFormatError(f"{path}: separator {separator!r} is not one character (other "
                             "than a quote or newline) or \\s+")
    if decimal is not None and decimal not in (".", ","):
        raise LogFormatError(f"{path}: decimal {decimal!r} is not '.' or ','")
    if accel_unit is not None and str(accel_unit).strip().lower() not in ACCEL_UNITS:
        raise LogFormatError(f"{path}: accel_unit {accel_unit!r} is not one of g, m/s^2")
    if time_unit is not None and time_unit not in TIME_UNITS:
        raise LogFormatError(f"{path}: time_unit {time_unit!r} is not one of "
                             f"{', '.join(TIME_UNITS)}")
    if sample_rate_hz is not None:
        rate = number_or_none(sample_rate_hz)
        if rate is None or not (math.isfinite(rate) and rate > 0):
            raise LogFormatError(f"{path}: sample_rate_hz {sample_rate_hz!r} is not a positive "
                                 "number")
        check_rate(str(path), rate, "given as option sample_rate_hz")
    for name, value in (("time_tolerance", time_tolerance), ("gap_factor", gap_factor)):
        number = number_or_none(value)
        if number is None or not (math.isfinite(number) and number > 0):
            raise LogFormatError(f"{path}: {name} {value!r} is not a positive number")
    if not (isinstance(min_samples, int) and min_samples >= 2):
        raise LogFormatError(f"{path}: min_samples {min_samples!r} is not a whole number >= 2")


def check_time(path: Path, time_s: np.ndarray, raw: np.ndarray, first_line: int, name: str,
               tolerance: float, gap_factor: float, row: str = "line"
               ) -> tuple[float, float]:
    """(sample rate [Hz], jitter [-]) of a time column, or a LogFormatError.

    ``time_s`` is in seconds, ``raw`` as the file has it (for the messages).
    """
    step = np.diff(time_s)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        i = int(bad[0])
        what = "repeats" if step[i] == 0 else "decreases from"
        raise LogFormatError(
            f"{path}: {row} {first_line + i + 1}, column {show(name)}: time "
            f"{float(raw[i + 1])!r} {what} {float(raw[i])!r} on {row} {first_line + i} (must "
            "increase strictly)")
    median = float(np.median(step))
    deviation = np.abs(step - median) / median
    jitter = float(np.max(deviation))
    gaps = np.flatnonzero(step > gap_factor * median)
    if gaps.size:
        g = int(gaps[0])
        raise LogFormatError(
            f"{path}: {row} {first_line + g + 1}, column {show(name)}: gap of {step[g]:.6g} s "
            f"after {row} {first_line + g} ({step[g] / median:.3g} times the median step "
            f"{median:.6g} s)")
    if jitter > tolerance:
        i = int(np.flatnonzero(deviation > tolerance)[0])
        raise LogFormatError(
            f"{path}: {row} {first_line + i + 1}, column {show(name)}: time step "
            f"{step[i]:.6g} s deviates from the median {median:.6g} s by {jitter:.3g} "
            f"(relative; tolerance {tolerance:g}): the record is not uniformly sampled")
    # The mean step over the whole record: the timestamps' rounding averages out.
    return (len(step)) / float(time_s[-1] - time_s[0]), jitter
