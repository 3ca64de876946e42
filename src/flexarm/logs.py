"""The measurement log: writing and reading the CSV format of ``docs/log-format.md``.

A log is CSV with optional ``# key: value`` comment lines, one header row and one row per
sample::

    # elbow_angle_deg: 45
    # sample_rate_hz: 100
    time_s,voltage_v,tip_accel_m_s2
    0.00,0.8131,-0.00172

The writer produces exactly that (floats with round-trip precision, atomically), either from
whole arrays (:func:`write_log`, :func:`write_log_frame`) or chunk by chunk
(:func:`log_writer`), byte for byte the same. The reader also accepts what real rigs write:
other column names, ``;`` or tab separators, decimal commas, acceleration in g, no time column
but a sample rate. Anything it cannot read as a uniformly sampled record raises
:class:`flexarm.errors.LogFormatError` with one line naming the file, the line (1-based,
comment lines counted) or column, and what is wrong.
"""

from __future__ import annotations

import contextlib
import csv
import math
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np
import pandas as pd

from flexarm.errors import LogFormatError, OutputError
from flexarm.tools import atomic_write, note_input

__all__ = ["COLUMNS", "G_M_S2", "Log", "LogWriter", "log_writer", "read_log", "write_log",
           "write_log_frame"]

#: The canonical column names, in file order: time [s], servo voltage [V], tip acceleration
#: [m/s²].
COLUMNS = ("time_s", "voltage_v", "tip_accel_m_s2")


def _metadata_lines(metadata: Mapping[str, object], path: Path) -> list[str]:
    """``# key: value`` lines; refuses keys or values that would not read back."""
    lines = []
    for key, value in metadata.items():
        key = str(key)
        if isinstance(value, float | np.floating):
            text = repr(float(value))
        elif isinstance(value, np.integer):
            text = str(int(value))
        else:
            text = str(value)
        if not key or key != key.strip() or ":" in key or any(c in key for c in "\r\n"):
            raise LogFormatError(f"{path}: metadata key {key!r} must be non-empty, without "
                                 "':', newlines or surrounding spaces")
        if any(c in text for c in "\r\n"):
            raise LogFormatError(f"{path}: metadata value of {key!r} contains a newline")
        lines.append(f"# {key}: {text}\n")
    return lines


class LogWriter:
    """Rows appended to a log that :func:`log_writer` is writing.

    Parameters
    ----------
    handle : file object
        The open (temporary) text file, positioned after the header row.
    path : Path
        The final file, for messages.

    Attributes
    ----------
    n_rows : int
        Rows written so far.
    """

    def __init__(self, handle: IO[str], path: Path) -> None:
        self._handle = handle
        self.path = path
        self.n_rows = 0

    def write(self, time_s, voltage_v, tip_accel_m_s2) -> None:
        """Append rows: one per sample of the three equally long arrays.

        Parameters
        ----------
        time_s : array_like, shape (n,)
            Sample times [s].
        voltage_v : array_like, shape (n,)
            Servo input voltage [V].
        tip_accel_m_s2 : array_like, shape (n,)
            Tip (payload) absolute acceleration [m/s²].
        """
        arrays = [np.asarray(a, dtype=float).ravel() for a in (time_s, voltage_v,
                                                                 tip_accel_m_s2)]
        if len({a.size for a in arrays}) != 1:
            raise LogFormatError(
                f"{self.path}: columns have different lengths "
                + ", ".join(f"{n}={a.size}" for n, a in zip(COLUMNS, arrays, strict=True)))
        self.write_frame(pd.DataFrame(dict(zip(COLUMNS, arrays, strict=True)), copy=False))

    def write_frame(self, frame: pd.DataFrame) -> None:
        """Append the rows of a frame holding exactly the columns of :data:`COLUMNS`.

        Parameters
        ----------
        frame : pandas.DataFrame
            Columns ``time_s, voltage_v, tip_accel_m_s2`` (any order; written in that order)
            in their units [s, V, m/s²].
        """
        missing = [c for c in COLUMNS if c not in frame.columns]
        extra = [str(c) for c in frame.columns if c not in COLUMNS]
        if missing or extra:
            raise LogFormatError(f"{self.path}: frame columns must be {', '.join(COLUMNS)} "
                                 f"(missing {missing}, unknown {extra})")
        # No float_format: pandas writes repr(), the shortest string that round-trips float64,
        # one value at a time, so rows written in pieces are the bytes of one call.
        with _os_errors(self.path):
            frame.loc[:, list(COLUMNS)].to_csv(self._handle, index=False, header=False,
                                               lineterminator="\n")
        self.n_rows += len(frame)


@contextlib.contextmanager
def _os_errors(path: Path) -> Iterator[None]:
    """Turn an operating-system refusal (disk full, quota, I/O error) into one OutputError."""
    try:
        yield
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None


@contextlib.contextmanager
def log_writer(path: str | Path,
               metadata: Mapping[str, object] | None = None) -> Iterator[LogWriter]:
    """Write a log chunk by chunk into a temporary file; move it onto ``path`` at the end.

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created if needed. When the ``with`` block raises, the
        temporary file is removed and ``path`` keeps its earlier content, if any.
    metadata : mapping of str to object, optional
        ``# key: value`` header lines, see :func:`write_log`.

    Yields
    ------
    LogWriter
        Its :meth:`LogWriter.write` appends rows. The file is the same, byte for byte, as
        :func:`write_log` of the concatenated arrays.

    Examples
    --------
    >>> with log_writer("log.csv", {"sample_rate_hz": 100.0}) as log:  # doctest: +SKIP
    ...     for k in range(10):
    ...         t = np.arange(100 * k, 100 * (k + 1)) / 100.0
    ...         log.write(t, np.sin(t), np.cos(t))
    """
    path = Path(path)
    lines = _metadata_lines(metadata or {}, path)
    with atomic_write(path) as handle:
        with _os_errors(path):
            handle.writelines(lines)
            handle.write(",".join(COLUMNS) + "\n")
        yield LogWriter(handle, path)
        with _os_errors(path):
            handle.flush()


def write_log(path: str | Path, time_s, voltage_v, tip_accel_m_s2,
              metadata: Mapping[str, object] | None = None) -> Path:
    """Write a log in the format of ``docs/log-format.md``, atomically.

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created if needed. Nothing is left under ``path`` when
        writing fails.
    time_s : array_like, shape (n,)
        Sample times [s].
    voltage_v : array_like, shape (n,)
        Servo input voltage [V].
    tip_accel_m_s2 : array_like, shape (n,)
        Tip (payload) absolute acceleration [m/s²].
    metadata : mapping of str to object, optional
        Written as ``# key: value`` lines before the header, in mapping order (e.g.
        ``elbow_angle_deg``, ``sample_rate_hz``, ``kp_v_per_rad``, ``seed``). Floats are written
        with ``repr`` so that they read back exactly.

    Returns
    -------
    Path
        ``path``.

    Notes
    -----
    Floats are written with ``repr`` precision (the shortest decimal string that reads back
    to the same float64), so a written and re-read log is bit-identical.
    """
    path = Path(path)
    arrays = [np.asarray(a, dtype=float).ravel() for a in (time_s, voltage_v, tip_accel_m_s2)]
    if len({a.size for a in arrays}) != 1:
        raise LogFormatError(
            f"{path}: columns have different lengths "
            + ", ".join(f"{n}={a.size}" for n, a in zip(COLUMNS, arrays, strict=True)))
    frame = pd.DataFrame(dict(zip(COLUMNS, arrays, strict=True)), copy=False)
    return write_log_frame(path, frame, metadata)


def write_log_frame(path: str | Path, frame: pd.DataFrame,
                    metadata: Mapping[str, object] | None = None) -> Path:
    """Write a DataFrame holding the columns ``time_s, voltage_v, tip_accel_m_s2`` as a log.

    Parameters
    ----------
    path : str or Path
        Output file, written atomically.
    frame : pandas.DataFrame
        Must hold exactly the three columns of :data:`COLUMNS` (any order; written in that
        order) in their units [s, V, m/s²].
    metadata : mapping of str to object, optional
        ``# key: value`` header lines, see :func:`write_log`.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    missing = [c for c in COLUMNS if c not in frame.columns]
    extra = [str(c) for c in frame.columns if c not in COLUMNS]
    if missing or extra:
        raise LogFormatError(f"{path}: frame columns must be {', '.join(COLUMNS)} "
                             f"(missing {missing}, unknown {extra})")
    with log_writer(path, metadata) as log:
        log.write_frame(frame)
    return path


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------

#: Standard gravity [m/s²] (CGPM 1901), the factor of an acceleration given in g.
G_M_S2 = 9.80665

# Column names recognised without a mapping, after lower-casing and removing a unit suffix
# such as " (g)" or " [m/s^2]".
_ALIASES = {
    "time_s": ("time_s", "time", "t", "times", "timestamp", "time_sec"),
    "voltage_v": ("voltage_v", "voltage", "volt", "volts", "v", "u", "input", "servo_voltage",
                  "input_voltage", "voltage_in"),
    "tip_accel_m_s2": ("tip_accel_m_s2", "tip_accel", "accel", "acceleration", "acc", "a",
                       "tip_acceleration", "output", "accel_m_s2", "acceleration_m_s2"),
}
_ALIAS_TO_NAME = {alias: name for name, aliases in _ALIASES.items() for alias in aliases}

# Units: scale factor to SI, per quantity.
_ACCEL_UNITS = {"g": G_M_S2, "m/s2": 1.0, "m/s^2": 1.0, "m/s²": 1.0, "m_s2": 1.0,
                "m s-2": 1.0, "ms-2": 1.0, "m/s/s": 1.0}
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}
_VOLTAGE_UNITS = {"v": 1.0, "mv": 1e-3}

_UNIT_SUFFIX = re.compile(r"^(?P<base>.*?)\s*[(\[](?P<unit>[^)\]]*)[)\]]\s*$")
_METADATA_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_MIN_SAMPLES = 8


@dataclass(frozen=True, eq=False)
class Log:
    """A uniformly sampled record read by :func:`read_log`.

    Attributes
    ----------
    data : pandas.DataFrame
        Columns ``time_s`` [s], ``voltage_v`` [V] (or whatever input was mapped to it, in its
        own unit) and ``tip_accel_m_s2`` [m/s²], float64.
    sample_rate_hz : float
        Sample rate [Hz]: (n - 1) / (last time - first time), or the stated rate when there is
        no time column.
    metadata : dict
        The ``# key: value`` header lines; values parsed to int or float where possible.
    source : Path or None
        The file read.
    jitter : float
        Maximum relative deviation of the time step from its median [-] (0 when the time was
        built from the sample rate).
    input_name, output_name : str
        The file's names of the input and output columns.
    accel_unit : str
        The acceleration unit of the file (``"m/s^2"`` or ``"g"``); ``data`` is in m/s².
    time_source : str
        ``"column"`` or ``"sample_rate"``.
    comments : tuple of str
        Comment lines that are not ``key: value`` metadata.
    """

    data: pd.DataFrame
    sample_rate_hz: float
    metadata: dict[str, object] = field(default_factory=dict)
    source: Path | None = None
    jitter: float = 0.0
    input_name: str = "voltage_v"
    output_name: str = "tip_accel_m_s2"
    accel_unit: str = "m/s^2"
    time_source: str = "column"
    comments: tuple[str, ...] = ()

    @property
    def time_s(self) -> np.ndarray:
        """Sample times [s]."""
        return self.data["time_s"].to_numpy()

    @property
    def voltage_v(self) -> np.ndarray:
        """Input samples [V] (or the mapped input's unit)."""
        return self.data["voltage_v"].to_numpy()

    @property
    def tip_accel_m_s2(self) -> np.ndarray:
        """Output samples [m/s²]."""
        return self.data["tip_accel_m_s2"].to_numpy()

    @property
    def n_samples(self) -> int:
        """Number of samples."""
        return len(self.data)

    @property
    def elbow_angle_deg(self) -> float | None:
        """The header's ``elbow_angle_deg`` [deg], or None."""
        value = self.metadata.get("elbow_angle_deg")
        return None if value is None else float(value)


def _parse_value(text: str) -> object:
    """A metadata value as int, float or (stripped) str."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _split_header(line: str, sep: str) -> list[str]:
    if sep == r"\s+":
        return line.split()
    return [c.strip() for c in next(csv.reader([line], delimiter=sep))]


def _detect_separator(header: str) -> str:
    for sep in ("\t", ";", ","):
        if sep in header:
            return sep
    if header.strip() and len(header.split()) > 1:
        return r"\s+"
    return ","


def _normalise(name: str) -> tuple[str, str | None]:
    """(lower-case base name with spaces as '_', unit or None) of a column name."""
    match = _UNIT_SUFFIX.match(name)
    base, unit = (match["base"], match["unit"].strip()) if match else (name, None)
    return re.sub(r"[\s\-]+", "_", base.strip().lower()), unit


def _scan_head(path: Path) -> tuple[list[tuple[int, str]], int, str | None, str | None]:
    """Comment lines (line number, text), header line number, header text, first data line."""
    comments: list[tuple[int, str]] = []
    header_line, header, first = 0, None, None
    try:
        with open(path, encoding="utf-8-sig", newline="") as handle:
            for number, raw in enumerate(handle, start=1):
                line = raw.rstrip("\r\n")
                if header is None:
                    stripped = line.strip()
                    if stripped.startswith("#"):
                        comments.append((number, stripped[1:].strip()))
                    elif stripped:
                        header_line, header = number, line
                elif line.strip():
                    first = line
                    break
                else:
                    break
    except UnicodeDecodeError as exc:
        raise LogFormatError(f"{path}: not a UTF-8 text file ({exc.reason} at byte "
                             f"{exc.start})") from None
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read ({exc.strerror})") from None
    return comments, header_line, header, first


def _metadata(path: Path, comments: list[tuple[int, str]]
              ) -> tuple[dict[str, object], dict[str, int], tuple[str, ...]]:
    metadata: dict[str, object] = {}
    lines: dict[str, int] = {}
    free = []
    for number, text in comments:
        key, colon, value = text.partition(":")
        key = key.strip()
        if not colon or not _METADATA_KEY.match(key):
            free.append(text)
            continue
        if key in metadata:
            raise LogFormatError(f"{path}: line {number}: metadata key {key!r} repeats line "
                                 f"{lines[key]}")
        metadata[key] = _parse_value(value.strip())
        lines[key] = number
    for key in ("sample_rate_hz", "elbow_angle_deg"):
        if key in metadata:
            value = metadata[key]
            ok = isinstance(value, int | float) and math.isfinite(value)
            if ok and key == "sample_rate_hz":
                ok = value > 0
            if not ok:
                need = "a positive number" if key == "sample_rate_hz" else "a finite number"
                raise LogFormatError(f"{path}: line {lines[key]}: metadata {key}: "
                                     f"{value!r} is not {need}")
    if "accel_unit" in metadata:
        unit = str(metadata["accel_unit"]).strip().lower()
        if unit not in _ACCEL_UNITS:
            raise LogFormatError(f"{path}: line {lines['accel_unit']}: metadata accel_unit: "
                                 f"{metadata['accel_unit']!r} is not one of g, m/s^2")
    return metadata, lines, tuple(free)


def _assign_columns(path: Path, header_line: int, names: list[str],
                    columns: Mapping[str, str] | None) -> dict[str, int]:
    """Canonical name -> column index in the file."""
    where = f"{path}: line {header_line}"
    for index, name in enumerate(names):
        if not name:
            raise LogFormatError(f"{where}: column {index + 1} has an empty name")
        if names.index(name) != index:
            raise LogFormatError(f"{where}: column {index + 1} {name!r} duplicates column "
                                 f"{names.index(name) + 1}")
    assigned: dict[str, int] = {}
    for canonical, file_name in (columns or {}).items():
        if canonical not in COLUMNS:
            raise LogFormatError(f"{path}: column mapping {canonical}={file_name}: "
                                 f"{canonical!r} is not one of {', '.join(COLUMNS)}")
        if file_name not in names:
            raise LogFormatError(f"{where}: column mapping {canonical}={file_name}: no column "
                                 f"{file_name!r} in the header ({', '.join(names)})")
        assigned[canonical] = names.index(file_name)
    mapped = set(assigned.values())
    for index, name in enumerate(names):
        if index in mapped:
            continue
        canonical = _ALIAS_TO_NAME.get(_normalise(name)[0])
        if canonical is None:
            raise LogFormatError(
                f"{where}: column {index + 1} {name!r} is unknown (expected "
                f"{', '.join(COLUMNS)} or an alias; map it, e.g. columns="
                f"{{'tip_accel_m_s2': {name!r}}})")
        if canonical in assigned:
            raise LogFormatError(f"{where}: columns {assigned[canonical] + 1} "
                                 f"{names[assigned[canonical]]!r} and {index + 1} {name!r} "
                                 f"both give {canonical}")
        assigned[canonical] = index
    for canonical in ("voltage_v", "tip_accel_m_s2"):
        if canonical not in assigned:
            raise LogFormatError(f"{where}: no {canonical} column (header: "
                                 f"{', '.join(names)}); map one with columns=")
    return assigned


def _unit_scale(path: Path, header_line: int, canonical: str, name: str,
                explicit: bool) -> tuple[float, str | None]:
    """(scale to SI, unit text) from a unit suffix in a column name."""
    unit = _normalise(name)[1]
    if unit is None:
        return 1.0, None
    table = {"time_s": _TIME_UNITS, "voltage_v": _VOLTAGE_UNITS,
             "tip_accel_m_s2": _ACCEL_UNITS}[canonical]
    key = unit.lower().replace(" ", "") if canonical != "tip_accel_m_s2" else unit.lower()
    key = key.replace("**", "^")
    if key in table:
        return table[key], unit
    if canonical == "voltage_v" and explicit:
        return 1.0, unit  # a mapped input (a force, say) keeps its own unit
    raise LogFormatError(f"{path}: line {header_line}: column {name!r}: unit {unit!r} is not "
                         f"one of {', '.join(sorted(table))}")


def _locate_bad_cell(path: Path, first_line: int, sep: str, decimal: str,
                     names: list[str]) -> str:
    """Slow path after the C reader failed: the first line that is not numbers, explained."""
    with open(path, encoding="utf-8-sig", newline="") as handle:
        for number, raw in enumerate(handle, start=1):
            if number < first_line:
                continue
            line = raw.rstrip("\r\n")
            if not line.strip():
                return f"line {number}: empty line inside the data"
            if line.lstrip().startswith("#"):
                return f"line {number}: comment line inside the data"
            cells = _split_header(line, sep)
            if len(cells) != len(names):
                return (f"line {number}: {len(cells)} fields, the header has {len(names)} "
                        f"({sep!r}-separated)")
            for name, cell in zip(names, cells, strict=True):
                text = cell.strip()
                if decimal != ".":
                    text = text.replace(".", "\0").replace(decimal, ".")
                try:
                    value = float(text)
                except ValueError:
                    return f"line {number}, column {name!r}: {cell!r} is not a number"
                if not math.isfinite(value):
                    return f"line {number}, column {name!r}: {cell.strip()} is not finite"
    return "the C reader failed but no bad line was found (report this)"


def _resolve_accel_unit(path: Path, stated: dict[str, str]) -> str:
    units = {k: ("g" if v.strip().lower() == "g" else "m/s^2") for k, v in stated.items()}
    if len(set(units.values())) > 1:
        raise LogFormatError(f"{path}: acceleration unit stated differently: "
                             + ", ".join(f"{k} says {v}" for k, v in units.items()))
    return next(iter(units.values()), "m/s^2")


def read_log(path: str | Path, *, columns: Mapping[str, str] | None = None,
             separator: str | None = None, decimal: str | None = None,
             accel_unit: str | None = None, sample_rate_hz: float | None = None,
             time_tolerance: float = 1e-3, gap_factor: float = 1.5,
             min_samples: int = _MIN_SAMPLES) -> Log:
    """Read a log (MODEL.md format or a rig's variant) into a uniformly sampled record.

    Parameters
    ----------
    path : str or Path
        The CSV file.
    columns : mapping of str to str, optional
        Canonical name (``time_s``, ``voltage_v``, ``tip_accel_m_s2``) -> the file's column
        name, e.g. ``{"voltage_v": "Force (N)", "tip_accel_m_s2": "Acceleration (m/s^2)"}``.
        Unmapped columns are recognised by aliases (``time``, ``t``, ``voltage``, ``u``,
        ``accel``, ``acceleration``, ... with an optional unit suffix such as ``accel (g)``).
    separator : str, optional
        Field separator; detected from the header line when omitted (tab, ``;``, ``,``, or
        whitespace, in that order).
    decimal : str, optional
        Decimal mark; ``,`` is detected for ``;``- or tab-separated files whose first data
        line has commas and no points.
    accel_unit : {"g", "m/s^2"}, optional
        Acceleration unit of the file. Also read from a ``# accel_unit:`` header or a unit in
        the column name; statements that disagree are refused. Default m/s². g = 9.80665 m/s².
    sample_rate_hz : float, optional
        Sample rate [Hz], needed when there is no time column (or read from a
        ``# sample_rate_hz:`` header). With a time column it must agree with it.
    time_tolerance : float, optional
        Largest accepted relative deviation of any time step from the median step [-].
    gap_factor : float, optional
        A time step longer than ``gap_factor`` times the median is reported as a gap [-].
    min_samples : int, optional
        Fewest samples accepted.

    Returns
    -------
    Log

    Raises
    ------
    LogFormatError
        One line naming the file, the line (1-based, comment lines counted) or column, and
        what is wrong.
    """
    path = Path(path)
    note_input(path)
    if accel_unit is not None and accel_unit.strip().lower() not in _ACCEL_UNITS:
        raise LogFormatError(f"{path}: accel_unit {accel_unit!r} is not one of g, m/s^2")
    if sample_rate_hz is not None and not (math.isfinite(sample_rate_hz)
                                           and sample_rate_hz > 0):
        raise LogFormatError(f"{path}: sample_rate_hz {sample_rate_hz!r} is not a positive "
                             "number")
    comments, header_line, header, first = _scan_head(path)
    if header is None:
        what = "only comment lines" if comments else "empty file"
        raise LogFormatError(f"{path}: {what}, no header line")
    metadata, meta_lines, free = _metadata(path, comments)

    sep = separator if separator is not None else _detect_separator(header)
    names = _split_header(header, sep)
    if decimal is None:
        decimal = "."
        if sep != "," and first is not None:
            cells = _split_header(first, sep)
            if any("," in c for c in cells) and not any("." in c for c in cells):
                decimal = ","
    if decimal == sep:
        raise LogFormatError(f"{path}: decimal mark and separator are both {sep!r}")
    assigned = _assign_columns(path, header_line, names, columns)
    explicit = set((columns or {}).keys())
    if first is None:
        raise LogFormatError(f"{path}: line {header_line}: header only, no data rows")

    stated_accel: dict[str, str] = {}
    if accel_unit is not None:
        stated_accel["option accel_unit"] = accel_unit
    if "accel_unit" in metadata:
        stated_accel[f"line {meta_lines['accel_unit']} accel_unit"] = str(
            metadata["accel_unit"])
    scales = {}
    for canonical, index in assigned.items():
        scale, unit = _unit_scale(path, header_line, canonical, names[index],
                                  canonical in explicit)
        scales[canonical] = scale
        if canonical == "tip_accel_m_s2" and unit is not None:
            stated_accel[f"column {names[index]!r}"] = unit
    unit_name = _resolve_accel_unit(path, stated_accel)
    scales["tip_accel_m_s2"] = _ACCEL_UNITS[unit_name]

    first_data_line = header_line + 1
    try:
        frame = pd.read_csv(
            path, sep=sep, decimal=decimal, header=None, names=names, skiprows=header_line,
            dtype=np.float64, engine="c", skip_blank_lines=False, encoding="utf-8-sig")
    except (ValueError, pd.errors.ParserError):
        raise LogFormatError(f"{path}: "
                             + _locate_bad_cell(path, first_data_line, sep, decimal, names)
                             ) from None
    values = frame.to_numpy(copy=False)
    finite = np.isfinite(values)
    if not finite.all():
        bad_rows = np.flatnonzero(~finite.all(axis=1))
        blank = np.isnan(values[bad_rows]).all(axis=1)
        # Trailing blank lines are tolerated; anything else not finite is located.
        tail = len(values) - np.arange(1, len(bad_rows) + 1)[::-1]
        if not (blank.all() and np.array_equal(bad_rows, tail)):
            raise LogFormatError(f"{path}: " + _locate_bad_cell(
                path, first_data_line + int(bad_rows[0]), sep, decimal, names))
        values = values[: bad_rows[0]]
    n = len(values)
    if n == 0:
        raise LogFormatError(f"{path}: line {header_line}: header only, no data rows")
    if n < min_samples:
        raise LogFormatError(f"{path}: lines {first_data_line}-{first_data_line + n - 1}: "
                             f"too few samples ({n}, need at least {min_samples})")

    rates: dict[str, float] = {}
    if sample_rate_hz is not None:
        rates["option sample_rate_hz"] = float(sample_rate_hz)
    if "sample_rate_hz" in metadata:
        rates[f"line {meta_lines['sample_rate_hz']} sample_rate_hz"] = float(
            metadata["sample_rate_hz"])
    if "time_s" in assigned:
        time_s = values[:, assigned["time_s"]] * scales["time_s"]
        fs, jitter = _check_time(path, time_s, first_data_line, names[assigned["time_s"]],
                                 time_tolerance, gap_factor)
        rates["time column"] = fs
        time_source = "column"
    else:
        if not rates:
            raise LogFormatError(f"{path}: line {header_line}: no time column and no sample "
                                 "rate (add '# sample_rate_hz: ...' or give sample_rate_hz)")
        fs = next(iter(rates.values()))
        time_s = np.arange(n) / fs
        jitter = 0.0
        time_source = "sample_rate"
    if any(abs(r - fs) > time_tolerance * fs for r in rates.values()):
        raise LogFormatError(f"{path}: sample rate stated differently: "
                             + ", ".join(f"{k} {v:.9g} Hz" for k, v in rates.items()))

    data = pd.DataFrame({
        "time_s": time_s,
        "voltage_v": values[:, assigned["voltage_v"]] * scales["voltage_v"],
        "tip_accel_m_s2": values[:, assigned["tip_accel_m_s2"]] * scales["tip_accel_m_s2"],
    }, copy=False)
    return Log(data=data, sample_rate_hz=float(fs), metadata=metadata, source=path,
               jitter=float(jitter), input_name=names[assigned["voltage_v"]],
               output_name=names[assigned["tip_accel_m_s2"]], accel_unit=unit_name,
               time_source=time_source, comments=free)


def _check_time(path: Path, time_s: np.ndarray, first_line: int, name: str,
                tolerance: float, gap_factor: float) -> tuple[float, float]:
    """(sample rate [Hz], jitter [-]) of a time column, or a LogFormatError."""
    step = np.diff(time_s)
    bad = np.flatnonzero(step <= 0)
    if bad.size:
        i = int(bad[0])
        what = "repeats" if step[i] == 0 else "decreases from"
        raise LogFormatError(
            f"{path}: line {first_line + i + 1}, column {name!r}: time {float(time_s[i + 1])!r} "
            f"{what} {float(time_s[i])!r} on line {first_line + i} (must increase strictly)")
    median = float(np.median(step))
    deviation = np.abs(step - median) / median
    jitter = float(np.max(deviation))
    gaps = np.flatnonzero(step > gap_factor * median)
    if gaps.size:
        g = int(gaps[0])
        raise LogFormatError(
            f"{path}: line {first_line + g + 1}, column {name!r}: gap of {step[g]:.6g} s "
            f"after line {first_line + g} ({step[g] / median:.3g} times the median step "
            f"{median:.6g} s)")
    if jitter > tolerance:
        i = int(np.flatnonzero(deviation > tolerance)[0])
        raise LogFormatError(
            f"{path}: line {first_line + i + 1}, column {name!r}: time step {step[i]:.6g} s "
            f"deviates from the median {median:.6g} s by {jitter:.3g} (relative; tolerance "
            f"{tolerance:g}): the record is not uniformly sampled")
    # The mean step over the whole record: the timestamps' rounding averages out.
    return (len(step)) / float(time_s[-1] - time_s[0]), jitter
