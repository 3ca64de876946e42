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
import functools
import math
import re
import shlex
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import LogFormatError, OutputError
from flexarm.tools import atomic_write, check_input_file, note_input

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

pd = lazy_module("pandas")  # imported on first use: start-up time (issue 14)

__all__ = ["COLUMNS", "EXCITE", "G_M_S2", "SIGNAL_COLUMNS", "TWO_INPUT_COLUMNS", "Log",
           "LogWriter", "log_writer", "read_log", "write_log", "write_log_frame"]

#: The canonical column names, in file order: time [s], servo voltage [V], tip acceleration
#: [m/s²].
COLUMNS = ("time_s", "voltage_v", "tip_accel_m_s2")
#: The columns of a log with two excitation inputs: the canonical three, then the elbow
#: servo's excitation voltage v2 [V] (last, so that a reader of the first three is unchanged).
TWO_INPUT_COLUMNS = (*COLUMNS, "voltage2_v")
#: Columns a simulated log may carry besides the response channels: the encoders' angles
#: [rad] and the armature currents [A]. A log's ``signals`` header line names those it has;
#: the reader leaves them out as ``ignore_columns`` would (identification uses none of them).
SIGNAL_COLUMNS = ("hub_angle_rad", "elbow_angle_rad", "motor_current_a", "motor2_current_a")
_EXTRA_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")


def _check_columns(path: Path, columns: tuple[str, ...]) -> tuple[str, ...]:
    """A writer's columns: :data:`COLUMNS` or :data:`TWO_INPUT_COLUMNS`, then any further
    columns (response channels, :data:`SIGNAL_COLUMNS`) named once each with letters, digits,
    ``_``, ``.`` and ``-`` (names a header key can hold)."""
    columns = tuple(columns)
    base = TWO_INPUT_COLUMNS if columns[:4] == TWO_INPUT_COLUMNS else COLUMNS
    extra = columns[len(base):]
    bad = [c for c in extra if not isinstance(c, str) or not _EXTRA_NAME.fullmatch(c)
           or c in TWO_INPUT_COLUMNS]
    if columns[:len(base)] != base or bad or len(set(extra)) != len(extra):
        raise LogFormatError(f"{path}: columns {columns!r}: must be {COLUMNS!r} or "
                             f"{TWO_INPUT_COLUMNS!r}, then further columns named once each "
                             "(letters, digits, _ . -)")
    return columns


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


# The fast formatter. pandas writes a float64 column as ``values.astype(str)``: numpy's
# shortest round-trip digits, positional for 1e-4 <= |x| < 1e16, else scientific with an
# exponent of at least two digits (``1e-05``, ``1e+16``): the format of Python's repr. orjson
# (Ryu-family shortest round-trip, about 30 times faster than repr) writes the same digits
# with two differences of form only, both rewritten here: positional also for
# 1e-5 <= |x| < 1e-4 (``0.0000123`` for ``1.23e-05``) and one-digit negative exponents
# (``1e-6`` for ``1e-06``). It writes NaN and inf as ``null``; a block holding one goes through
# pandas. tests/test_simulate.py proves the identity on random bit patterns and edge values.
_BLOCK_ROWS = 1 << 18  # rows formatted at a time: about 12 MB of text
_SHORT_EXPONENT = re.compile(rb"e-([1-9])(?![0-9])")
_DIGITS = re.compile(rb"[1-9][0-9]*")


def _small_to_scientific(text: bytes) -> bytes:
    """Every number ``0.0000D...`` (in [1e-5, 1e-4)) of orjson's text as repr writes it,
    ``D.…e-05``; found with bytes.find (a regex scan of the whole text costs 4 times more)."""
    pieces, last = [], 0
    at = text.find(b".0000")
    while at >= 0:
        digits = _DIGITS.match(text, at + 5)
        # a number's start: "0.0000" after '[', ',' or '-' (not 10.00001, 3.00002)
        if digits and text[at - 1] == ord("0") and text[at - 2] in b"[,-":
            found = digits.group()
            pieces += [text[last:at - 1], found[:1], b"." + found[1:] if found[1:] else b"",
                       b"e-05"]
            last = digits.end()
        at = text.find(b".0000", at + 5)
    return b"".join([*pieces, text[last:]]) if pieces else text


def _orjson_rows(block: np.ndarray) -> bytes:
    """The CSV rows of a finite float64 (n, 3) block, byte for byte pandas' ``to_csv``."""
    import orjson

    text = orjson.dumps(np.ascontiguousarray(block), option=orjson.OPT_SERIALIZE_NUMPY)
    magnitude = np.abs(block)
    if np.any((magnitude < 1e-4) & (magnitude >= 1e-5)):
        text = _small_to_scientific(text)
    if np.any((magnitude < 1e-5) & (magnitude > 0)):
        text = _SHORT_EXPONENT.sub(rb"e-0\1", text)
    return text.replace(b"],[", b"\n")[2:-2] + b"\n"


# Values where the two formats are known to part (exponent thresholds and widths, subnormals,
# the largest double, -0.0, whole numbers): a later orjson that formats any of them otherwise
# turns the fast path off instead of changing the files.
_PROBE = np.array([[0.0, -0.0, 1.0], [1e16, -9.999999999999998e15, 1e-4], [9.99e-5, 1e-5, -1.5e-5],
                   [9.99e-6, 1e-7, 1.2345e-10], [5e-324, 2.2250738585072014e-308, 1e-100],
                   [1.7976931348623157e308, 1e22, 123456789012345680.0], [0.1, 100.0, -3.0],
                   [10.00001, 0.30000000000000004, 36000.01]])


@functools.cache
def _fast_formatter() -> bool:
    """Whether orjson is importable and formats the probe values as pandas does."""
    try:
        fast = _orjson_rows(_PROBE)
    except ImportError:
        return False
    return fast == "".join(",".join(row) + "\n" for row in _PROBE.astype(str)).encode()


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

    def __init__(self, handle: IO[str], path: Path,
                 columns: tuple[str, ...] = COLUMNS) -> None:
        self._handle = handle
        self.path = path
        self.columns = columns
        self.n_rows = 0

    def write(self, time_s, voltage_v, tip_accel_m_s2, voltage2_v=None) -> None:
        """Append rows: one per sample of the equally long arrays.

        Parameters
        ----------
        time_s : array_like, shape (n,)
            Sample times [s].
        voltage_v : array_like, shape (n,)
            Servo input voltage [V].
        tip_accel_m_s2 : array_like, shape (n,)
            Tip (payload) absolute acceleration [m/s²].
        voltage2_v : array_like, shape (n,), optional
            Elbow servo excitation voltage [V]: required when the log was opened with
            :data:`TWO_INPUT_COLUMNS`, refused otherwise.
        """
        given = (time_s, voltage_v, tip_accel_m_s2)
        if self.columns not in (COLUMNS, TWO_INPUT_COLUMNS):
            raise LogFormatError(f"{self.path}: the log's columns are {', '.join(self.columns)}"
                                 "; give them all with write_columns")
        if (voltage2_v is None) != (self.columns == COLUMNS):
            raise LogFormatError(f"{self.path}: the log's columns are {', '.join(self.columns)}"
                                 f"; voltage2_v {'missing' if voltage2_v is None else 'given'}")
        if voltage2_v is not None:
            given = (*given, voltage2_v)
        arrays = [np.asarray(a, dtype=float).ravel() for a in given]
        if len({a.size for a in arrays}) != 1:
            raise LogFormatError(
                f"{self.path}: columns have different lengths "
                + ", ".join(f"{n}={a.size}" for n, a in zip(self.columns, arrays, strict=True)))
        self._write_columns(arrays)

    def write_columns(self, *columns: ArrayLike) -> None:
        """Append rows given one equally long array per column of the log, in its order.

        Parameters
        ----------
        *columns : array_like, shape (n,) each
            The values of every column of :attr:`columns` [their units], in that order.
        """
        arrays = [np.asarray(a, dtype=float).ravel() for a in columns]
        if len(arrays) != len(self.columns) or len({a.size for a in arrays}) != 1:
            raise LogFormatError(
                f"{self.path}: expected {len(self.columns)} equally long columns "
                f"({', '.join(self.columns)}), got sizes {[a.size for a in arrays]}")
        self._write_columns(arrays)

    def _write_columns(self, arrays: list[np.ndarray]) -> None:
        """Append float64 columns in blocks: the fast formatter where its bytes are pandas',
        pandas itself for a block holding a non-finite value."""
        n = arrays[0].size
        for start in range(0, n, _BLOCK_ROWS):
            block = np.column_stack([a[start:start + _BLOCK_ROWS] for a in arrays])
            with _os_errors(self.path):
                if _fast_formatter() and np.isfinite(block).all():
                    self._handle.flush()
                    self._handle.buffer.write(_orjson_rows(block))
                else:
                    pd.DataFrame(block, columns=list(self.columns), copy=False).to_csv(
                        self._handle, index=False, header=False, lineterminator="\n")
            self.n_rows += len(block)

    def write_frame(self, frame: pd.DataFrame) -> None:
        """Append the rows of a frame holding exactly the log's columns.

        Parameters
        ----------
        frame : pandas.DataFrame
            Columns ``time_s, voltage_v, tip_accel_m_s2`` (and ``voltage2_v`` for a log of
            :data:`TWO_INPUT_COLUMNS`), any order, written in that order, in their units
            [s, V, m/s², V].
        """
        columns = self.columns
        missing = [c for c in columns if c not in frame.columns]
        extra = [str(c) for c in frame.columns if c not in columns]
        if missing or extra:
            raise LogFormatError(f"{self.path}: frame columns must be {', '.join(columns)} "
                                 f"(missing {missing}, unknown {extra})")
        if all(frame[c].dtype == np.float64 for c in columns):
            self._write_columns([frame[c].to_numpy() for c in columns])
            return
        # No float_format: pandas writes repr(), the shortest string that round-trips float64,
        # one value at a time, so rows written in pieces are the bytes of one call.
        with _os_errors(self.path):
            frame.loc[:, list(columns)].to_csv(self._handle, index=False, header=False,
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
def log_writer(path: str | Path, metadata: Mapping[str, object] | None = None, *,
               columns: tuple[str, ...] = COLUMNS) -> Iterator[LogWriter]:
    """Write a log chunk by chunk into a temporary file; move it onto ``path`` at the end.

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created if needed. When the ``with`` block raises, the
        temporary file is removed and ``path`` keeps its earlier content, if any.
    metadata : mapping of str to object, optional
        ``# key: value`` header lines, see :func:`write_log`.
    columns : tuple of str
        :data:`COLUMNS` (default) or :data:`TWO_INPUT_COLUMNS` (a fourth column
        ``voltage2_v``, the elbow servo's excitation voltage), optionally followed by further
        columns (more response channels, :data:`SIGNAL_COLUMNS`) that
        :meth:`LogWriter.write_columns` fills.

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
    columns = _check_columns(path, columns)
    lines = _metadata_lines(metadata or {}, path)
    with atomic_write(path) as handle:
        with _os_errors(path):
            handle.writelines(lines)
            handle.write(",".join(columns) + "\n")
        yield LogWriter(handle, path, columns)
        with _os_errors(path):
            handle.flush()


def write_log(path: str | Path, time_s: ArrayLike, voltage_v: ArrayLike,
              tip_accel_m_s2: ArrayLike, metadata: Mapping[str, object] | None = None, *,
              voltage2_v: ArrayLike | None = None,
              extra: Mapping[str, ArrayLike] | None = None) -> Path:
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
    voltage2_v : array_like, shape (n,), optional
        Elbow servo excitation voltage [V] of a two-input experiment, written as a fourth
        column ``voltage2_v``; None (default): the three columns of :data:`COLUMNS`.
    extra : mapping of str to array_like, optional
        Further columns, written after those in mapping order (more accelerometers [m/s²],
        :data:`SIGNAL_COLUMNS`).

    Returns
    -------
    Path
        ``path``.

    Notes
    -----
    Floats are written with ``repr`` precision (the shortest decimal string that reads back
    to the same float64), so a written and re-read log is bit-identical.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from flexarm.identify.records.logs import read_log, write_log
    >>> from flexarm.tools import forget_inputs
    >>> tmp = tempfile.TemporaryDirectory()
    >>> t = np.arange(200) / 100.0
    >>> u, a = np.sin(2 * np.pi * t), 0.1 * np.cos(2 * np.pi * t) / 3
    >>> path = write_log(Path(tmp.name) / "log.csv", t, u, a,
    ...                  {"elbow_angle_deg": 30, "sample_rate_hz": 100.0})
    >>> path.read_text().splitlines()[:3]
    ['# elbow_angle_deg: 30', '# sample_rate_hz: 100.0', 'time_s,voltage_v,tip_accel_m_s2']
    >>> log = read_log(path)
    >>> log.sample_rate_hz, log.elbow_angle_deg, log.notes
    (100.0, 30.0, ())
    >>> bool(np.array_equal(log.tip_accel_m_s2, a))  # bit-identical round trip
    True
    >>> forget_inputs()  # the log was noted as an input of this process
    >>> tmp.cleanup()
    """
    path = Path(path)
    given = [time_s, voltage_v, tip_accel_m_s2]
    names = COLUMNS if voltage2_v is None else TWO_INPUT_COLUMNS
    if voltage2_v is not None:
        given.append(voltage2_v)
    arrays = [np.asarray(a, dtype=float).ravel() for a in given]
    if len({a.size for a in arrays}) != 1:
        raise LogFormatError(
            f"{path}: columns have different lengths "
            + ", ".join(f"{n}={a.size}" for n, a in zip(names, arrays, strict=True)))
    if extra:
        names = (*names, *(str(k) for k in extra))
        arrays += [np.asarray(a, dtype=float).ravel() for a in extra.values()]
        names = _check_columns(path, names)
        if len({a.size for a in arrays}) != 1:
            raise LogFormatError(f"{path}: columns have different lengths " + ", ".join(
                f"{n}={a.size}" for n, a in zip(names, arrays, strict=True)))
        with log_writer(path, metadata, columns=names) as log:
            log.write_columns(*arrays)
        return path
    frame = pd.DataFrame(dict(zip(names, arrays, strict=True)), copy=False)
    return write_log_frame(path, frame, metadata)


def write_log_frame(path: str | Path, frame: pd.DataFrame,
                    metadata: Mapping[str, object] | None = None) -> Path:
    """Write a DataFrame holding the columns ``time_s, voltage_v, tip_accel_m_s2`` as a log.

    Parameters
    ----------
    path : str or Path
        Output file, written atomically.
    frame : pandas.DataFrame
        Must hold exactly the three columns of :data:`COLUMNS`, or the four of
        :data:`TWO_INPUT_COLUMNS` (any order; written in that order) in their units
        [s, V, m/s², V].
    metadata : mapping of str to object, optional
        ``# key: value`` header lines, see :func:`write_log`.

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import pandas as pd
    >>> from flexarm.identify.records.logs import write_log_frame
    >>> tmp = tempfile.TemporaryDirectory()
    >>> frame = pd.DataFrame({"voltage_v": [0.0, 0.5], "time_s": [0.0, 0.01],
    ...                       "tip_accel_m_s2": [0.0, -0.02]})
    >>> path = write_log_frame(Path(tmp.name) / "log.csv", frame, {"sample_rate_hz": 100.0})
    >>> path.read_text().splitlines()
    ['# sample_rate_hz: 100.0', 'time_s,voltage_v,tip_accel_m_s2', '0.0,0.0,0.0', '0.01,0.5,-0.02']
    >>> tmp.cleanup()
    """
    path = Path(path)
    names = TWO_INPUT_COLUMNS if "voltage2_v" in frame.columns else COLUMNS
    missing = [c for c in names if c not in frame.columns]
    extra = [str(c) for c in frame.columns if c not in names]
    if missing or extra:
        raise LogFormatError(f"{path}: frame columns must be {', '.join(names)} "
                             f"(missing {missing}, unknown {extra})")
    with log_writer(path, metadata, columns=names) as log:
        log.write_frame(frame)
    return path


# ---------------------------------------------------------------------------------------------
# Reading
# ---------------------------------------------------------------------------------------------

#: Standard gravity [m/s²] (CGPM 1901), the factor of an acceleration given in g.
G_M_S2 = 9.80665

# Column names recognised without a mapping, after lower-casing, spaces and dashes as '_', and
# removing a unit, either in brackets (``accel (g)``, ``time [ms]``) or as a last '_' token
# (``accel_g``, ``time_ms``, ``tip_accel_m_s2``: the canonical names are alias + unit).
_ALIASES = {
    "time_s": ("time", "t", "times", "timestamp"),
    "voltage_v": ("voltage", "volt", "volts", "v", "u", "input", "servo_voltage",
                  "input_voltage", "voltage_in", "voltage1", "voltage_1", "v1", "u1", "input1",
                  "input_1", "shoulder_voltage", "voltage_shoulder"),
    "tip_accel_m_s2": ("tip_accel", "accel", "acceleration", "acc", "a", "tip_acceleration",
                       "output"),
    "voltage2_v": ("voltage2", "voltage_2", "v2", "u2", "input2", "input_2", "elbow_voltage",
                   "voltage_elbow"),
}
_ALIAS_TO_NAME = {alias: name for name, aliases in _ALIASES.items() for alias in aliases}

# Units: scale factor to SI, per quantity; the keys are the spellings accepted in brackets.
_ACCEL_UNITS = {"g": G_M_S2, "m/s2": 1.0, "m/s^2": 1.0, "m/s²": 1.0, "m_s2": 1.0,
                "m s-2": 1.0, "ms-2": 1.0, "m/s/s": 1.0}
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6}
_VOLTAGE_UNITS = {"v": 1.0, "mv": 1e-3}
_UNITS = {"time_s": _TIME_UNITS, "voltage_v": _VOLTAGE_UNITS, "tip_accel_m_s2": _ACCEL_UNITS,
          "voltage2_v": _VOLTAGE_UNITS}
# Units written as the last '_' tokens of a name (``accel_g``), longest first.
_NAME_SUFFIXES = {
    "time_s": (("sec", "s"), ("ms", "ms"), ("us", "us"), ("s", "s")),
    "voltage_v": (("mv", "mV"), ("v", "V")),
    "voltage2_v": (("mv", "mV"), ("v", "V")),
    "tip_accel_m_s2": (("m_s_2", "m/s^2"), ("m_s2", "m/s^2"), ("ms2", "m/s^2"),
                       ("mps2", "m/s^2"), ("g", "g")),
}
#: Values of the ``time_unit`` option and their factor to seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
_TIME_UNIT_WORDS = {"s": "seconds", "ms": "milliseconds", "us": "microseconds"}

_UNIT_SUFFIX = re.compile(r"^(?P<base>.*?)\s*[(\[](?P<unit>[^)\]]*)[)\]]\s*$")
_METADATA_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_INT = re.compile(r"[+-]?[0-9]+", re.ASCII)
_FLOAT = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_NON_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.ASCII | re.IGNORECASE)
_BLANK = " \t\v\f"  # what the C parser skips around a number (C isspace without newlines)
_MIN_SAMPLES = 8

# Bounds on what downstream numerics can take. A record of 1e10 samples whose values reach
# 1e100 gives segment sums up to 1e110, squared 1e220, and divided by a sample rate down to
# 1e-9 Hz 1e229: still far below the float64 maximum 1.8e308. A channel whose largest value
# is 1e-100 squares to 1e-200, far above the smallest normal float 2.2e-308 (below it,
# spectra lose their precision and intervals become [-inf, inf]). No sensor gives either.
#: Largest accepted magnitude of any value in SI units.
MAX_ABS_VALUE = 1e100
#: Smallest accepted largest-magnitude of a signal channel (that is not all zero) in SI units.
MIN_SIGNAL_PEAK = 1e-100
#: Accepted sample rates [Hz]: 1 GHz is beyond any accelerometer DAQ (they stop near 100
#: kHz), and the identification's segment lengths (sample_rate_hz / resolution) must stay
#: countable; 1e-9 Hz is one sample in 30 years.
SAMPLE_RATE_BOUNDS_HZ = (1e-9, 1e9)
_SHOW = 60  # longest name or cell quoted in a message
#: Widest header accepted: the reader uses three columns and each other one must be named in
#: ``ignore_columns``; a wider header is not a log (and is refused before any per-column work).
MAX_COLUMNS = 1024


@dataclass(frozen=True, eq=False)
class Log:
    """A uniformly sampled record read by :func:`read_log`.

    Attributes
    ----------
    data : pandas.DataFrame
        Columns ``time_s`` [s], ``voltage_v`` [V] (or whatever input was mapped to it, in its
        own unit) and ``tip_accel_m_s2`` [m/s²], float64; then ``voltage2_v`` [V] (the elbow
        servo's excitation of a two-input log) when the file has that column.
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
    notes : tuple of str
        Every assumption the reader made, one sentence each: a unit assumed because neither
        the column name nor the header states one, a unit read from a column name, a sample
        rate inferred from the time column and stated nowhere else. Empty for a log whose
        names and header state everything (as the simulator writes them).
    time_unit : str
        Unit of the file's time column (``"s"``, ``"ms"`` or ``"us"``); ``data`` is in s.
    sample_rate_note : str
        Where the sample rate comes from, as a sentence, e.g. ``"sample rate 0.1 Hz inferred
        from column 'time' read as seconds (...; if it is in ms use --time-unit ms)"``; for
        messages that concern the rate.
    ignored_columns : tuple of str
        The file's columns left out (``ignore_columns``).
    input2_name : str or None
        The file's name of the second input column (``voltage2_v``), None when it has none.
    channels : dict of str to ndarray
        Response channels read as the file has them (``channels`` of :func:`read_log`, or
        the header's ``outputs`` line), by column name, no unit applied; empty otherwise.
        When the file has no acceleration column of its own, ``tip_accel_m_s2`` is the first
        of them, as it is.
    channel_units : dict of str to str or None
        The unit each channel's name states (``elbow (V)``, ``mid_accel_g``), or None.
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
    notes: tuple[str, ...] = ()
    time_unit: str = "s"
    sample_rate_note: str = ""
    ignored_columns: tuple[str, ...] = ()
    input2_name: str | None = None
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    channel_units: dict[str, str | None] = field(default_factory=dict)

    @property
    def time_s(self) -> np.ndarray:
        """Sample times [s]."""
        return self.data["time_s"].to_numpy()

    @property
    def voltage_v(self) -> np.ndarray:
        """Input samples [V] (or the mapped input's unit)."""
        return self.data["voltage_v"].to_numpy()

    @property
    def voltage2_v(self) -> np.ndarray | None:
        """Second input samples [V] (the elbow servo's excitation), or None if not logged."""
        if "voltage2_v" not in self.data.columns:
            return None
        return self.data["voltage2_v"].to_numpy()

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

    def to_dataframe(self) -> pd.DataFrame:
        """The record as a table, one row per sample (a copy of :attr:`data`).

        Returns
        -------
        pandas.DataFrame
            Columns ``time_s`` [s], ``voltage_v`` [V], ``tip_accel_m_s2`` [m/s²]; its
            ``attrs`` hold ``sample_rate_hz`` [Hz] and the header's ``metadata``.

        Examples
        --------
        >>> import tempfile
        >>> from pathlib import Path
        >>> from flexarm.identify.records.logs import read_log
        >>> from flexarm.tools import forget_inputs
        >>> tmp = tempfile.TemporaryDirectory()
        >>> path = Path(tmp.name) / "rig.csv"
        >>> rows = [f"{10 * k},{0.1 * k:.1f},{0.01 * k:.2f}" for k in range(10)]
        >>> _ = path.write_text("\\n".join(["t (ms),u,accel (g)", *rows]) + "\\n")
        >>> table = read_log(path).to_dataframe()  # ms and g read from the names
        >>> print(table.head(3).round(4).to_string(index=False))
         time_s  voltage_v  tip_accel_m_s2
           0.00        0.0          0.0000
           0.01        0.1          0.0981
           0.02        0.2          0.1961
        >>> table.attrs["sample_rate_hz"]
        100.0
        >>> forget_inputs()
        >>> tmp.cleanup()
        """
        frame = self.data.copy()
        frame.attrs = {"sample_rate_hz": self.sample_rate_hz, "metadata": dict(self.metadata)}
        return frame


def _show(text: str) -> str:
    """``repr`` of a name or cell, shortened so that a message stays one readable line."""
    if len(text) > _SHOW:
        return repr(text[:_SHOW]) + f"... ({len(text)} characters)"
    return repr(text)


def _show_names(names: list[str]) -> str:
    shown = ", ".join(n[:_SHOW] for n in names[:8])
    return shown + (f", ... ({len(names)} columns)" if len(names) > 8 else "")


def _cli(*words: str) -> str:
    """An option as a user types it in a shell (quoted where needed)."""
    return " ".join(shlex.quote(w) for w in words)


def _parse_value(text: str) -> object:
    """A metadata value as int, finite float or (stripped) str; ASCII digits only."""
    if _INT.fullmatch(text) and len(text) <= 4000:
        return int(text)
    if _FLOAT.fullmatch(text):
        value = float(text)
        if math.isfinite(value):
            return value
    return text


def _lines(handle) -> Iterator[tuple[int, bytes]]:
    """(1-based line number, bytes without terminator) of a binary file.

    Lines end at LF, CR LF or a lone CR, as pandas' C parser counts them.
    """
    number = 0
    for raw in handle:
        body = raw[:-1] if raw.endswith(b"\n") else raw
        if body.endswith(b"\r"):
            body = body[:-1]
        for part in body.split(b"\r"):
            number += 1
            yield number, part


def _decode(path: Path, number: int, raw: bytes) -> str:
    if number == 1 and raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise LogFormatError(
            f"{path}: line {number}: byte 0x{raw[exc.start]:02x} at position {exc.start + 1} "
            "is not UTF-8 text (save the log as UTF-8)") from None


def _split(line: str, sep: str) -> list[str]:
    """A data line's cells, split as the C parser splits them (no quoting)."""
    if sep == r"\s+":
        return re.split(r"[ \t]+", line.strip(" \t"))
    return line.split(sep)


def _split_header(path: Path, number: int, line: str, sep: str) -> list[str]:
    if sep == r"\s+":
        return _split(line, sep)
    try:
        return [c.strip() for c in next(csv.reader([line], delimiter=sep))]
    except csv.Error as exc:
        raise LogFormatError(f"{path}: line {number}: the header cannot be split ({exc})"
                             ) from None


def _detect_separator(header: str) -> str:
    for sep in ("\t", ";", ","):
        if sep in header:
            return sep
    if len(header.split()) > 1:
        return r"\s+"
    return ","


def _normalise(name: str) -> tuple[str, str | None]:
    """(lower-case base name with spaces as '_', unit in brackets or None) of a column name."""
    match = _UNIT_SUFFIX.match(name)
    base, unit = (match["base"], match["unit"].strip()) if match else (name, None)
    return re.sub(r"[\s\-]+", "_", base.strip().lower()), unit


def _name_unit(base: str, canonical: str, any_head: bool) -> str | None:
    """The unit written as the last '_' tokens of ``base`` (``accel_g``), or None."""
    for suffix, unit in _NAME_SUFFIXES[canonical]:
        head = base[: -len(suffix) - 1]
        if base.endswith("_" + suffix) and head and (any_head or head in _ALIASES[canonical]):
            return unit
    return None


def _recognise(name: str) -> str | None:
    """The canonical name a column name is an alias of (with or without unit), or None."""
    base, _ = _normalise(name)
    if base in _ALIAS_TO_NAME:
        return _ALIAS_TO_NAME[base]
    for canonical in TWO_INPUT_COLUMNS:
        if _name_unit(base, canonical, any_head=False) is not None:
            return canonical
    return None


def _scan_head(path: Path) -> tuple[list[tuple[int, str]], int, str | None, str | None]:
    """Comment lines (line number, text), header line number, header text, first data line."""
    comments: list[tuple[int, str]] = []
    header_line, header, first = 0, None, None
    try:
        check_input_file(path)  # a FIFO or a device, told before it is opened
        if not path.is_file() and path.exists():
            raise LogFormatError(f"{path}: not a regular file")
        with open(path, "rb") as handle:
            for number, raw in _lines(handle):
                line = _decode(path, number, raw)
                stripped = line.strip()
                if header is None:
                    if stripped.startswith("#"):
                        comments.append((number, stripped[1:].strip()))
                    elif stripped:
                        header_line, header = number, line
                elif stripped:
                    first = line
                    break
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read ({exc.strerror})") from None
    return comments, header_line, header, first


def _number(value: object) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) \
        else None


# Header keys that the reader checks: key -> (test of the number, what it must be). The
# bounds are those the model and the identification can take (see SAMPLE_RATE_BOUNDS_HZ).
_LO, _HI = SAMPLE_RATE_BOUNDS_HZ
_METADATA_CHECKS = {
    "sample_rate_hz": (lambda v: _LO <= v <= _HI, f"a sample rate in [{_LO:g}, {_HI:g}] Hz"),
    "servo_rate_hz": (lambda v: _LO <= v <= _HI, f"a rate in [{_LO:g}, {_HI:g}] Hz"),
    # One turn either way: beyond it an angle is a typing error, not an arm configuration.
    "elbow_angle_deg": (lambda v: abs(v) <= 360, "an angle in [-360, 360] deg"),
    # A servo gain of a MV per radian drives no real servo; the model's poles stay finite.
    "kp_v_per_rad": (lambda v: 0 <= v <= 1e6, "a gain in [0, 1e6] V/rad"),
    "kp2_v_per_rad": (lambda v: 0 <= v <= 1e6, "a gain in [0, 1e6] V/rad"),
}
#: Values of the ``excite`` header: which servo inputs the simulator's noise drove.
EXCITE = ("shoulder", "elbow", "both")
_METADATA_INTS = {"n_modes": (1, 1000), "seed": (0, 2**128 - 1)}
_TEXT_KEYS = ("accel_unit", "params_sha256", "input", "outputs", "signals")
#: Prefixes of the per-channel header keys, ``unit.COLUMN``, ``sensitivity.COLUMN`` and
#: ``position.COLUMN`` (their values are kept as text and checked).
_CHANNEL_KEYS = ("unit", "sensitivity", "position")
#: Physical units a sensor sensitivity may be per: SI factor and quantity.
_SENSITIVITY_PER = {**{unit: (factor, "acceleration") for unit, factor in _ACCEL_UNITS.items()},
                    "n": (1.0, "force")}
_SENSITIVITY = re.compile(r"(?P<value>[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
                          r"|[+-]?(?:inf|infinity|nan))\s*(?P<volt>mv|v)\s*/\s*(?P<per>.+)",
                          re.ASCII | re.IGNORECASE)
_POSITION = re.compile(r"link\s*(?P<link>[0-9]+)\s*:\s*(?P<x>\S+)", re.ASCII | re.IGNORECASE)


def _unit_key(text: str) -> str:
    """A unit as written in a sensitivity or a channel's unit line, as the key of the unit
    tables: lower case, no spaces, ``**`` read as ``^`` (``M/S**2`` -> ``m/s^2``)."""
    return text.strip().lower().replace(" ", "").replace("**", "^")


def _sensitivity(text: str) -> tuple[float, str, str]:
    """A sensor sensitivity ``100mV/g``, ``1.02 V/(m/s^2)``, ``2.25 mV/N`` as (volts per SI
    unit, quantity ``"acceleration"`` or ``"force"``, the unit it is per as written); a
    ValueError saying what is wrong."""
    match = _SENSITIVITY.fullmatch(text.strip())
    if match is None:
        raise ValueError(f"{text!r} is not a sensitivity NUMBER mV/UNIT or NUMBER V/UNIT "
                         "(UNIT g, m/s^2 or N), e.g. 100mV/g")
    per = match["per"].strip()
    if per.startswith("(") and per.endswith(")"):
        per = per[1:-1].strip()
    key = _unit_key(per)
    if key not in _SENSITIVITY_PER:
        raise ValueError(f"{text!r}: a sensitivity is per g, m/s^2 or N, not per {per!r}")
    value = float(match["value"])
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{text!r}: a sensitivity must be a finite number > 0")
    factor, quantity = _SENSITIVITY_PER[key]
    volts = value * (1e-3 if match["volt"].lower() == "mv" else 1.0)
    return volts / factor, quantity, per


def _position(text: str) -> tuple[int, float]:
    """A sensor position ``link2:0.5`` (link 1 or 2, metres from the link's root) as
    (link, x); a ValueError saying what is wrong."""
    match = _POSITION.fullmatch(text.strip())
    x = None
    if match is not None and _FLOAT.fullmatch(match["x"]):
        x = float(match["x"])
    if match is None or x is None:
        raise ValueError(f"{text!r} is not a position linkN:X (N 1 or 2, X metres from the "
                         "link's root), e.g. link2:0.5")
    link = int(match["link"])
    if link not in (1, 2):
        raise ValueError(f"{text!r}: the arm has links 1 and 2, not {link}")
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"{text!r}: the distance along the link must be a finite number >= 0")
    return link, x


def _stated_unit(name: str) -> str | None:
    """The unit a column name states, in brackets (``elbow (V)``) or as a last ``_`` part
    known for an acceleration or a voltage (``elbow_accel_g``, ``mid_m_s2``, ``force_mv``);
    None when it states none."""
    base, bracket = _normalise(name)
    if bracket is not None:
        return bracket
    for canonical in ("tip_accel_m_s2", "voltage_v"):
        unit = _name_unit(base, canonical, any_head=True)
        if unit is not None:
            return unit
    return None


def _channel_names(text: str) -> list[str]:
    """Column names of a comma list (``outputs`` header, ``--output a,b``), stripped."""
    return [part.strip() for part in text.split(",")]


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
            raise LogFormatError(f"{path}: line {number}: metadata "
                                 f"key {key!r} repeats line {lines[key]}")
        value = value.strip()
        text_key = key in _TEXT_KEYS or key.partition(".")[0] in _CHANNEL_KEYS
        metadata[key] = value if text_key else _parse_value(value)
        lines[key] = number
    _check_metadata(path, metadata, {key: f"line {number}" for key, number in lines.items()})
    return metadata, lines, tuple(free)


def _check_metadata(path: Path, metadata: Mapping[str, object],
                    where: Mapping[str, str]) -> None:
    """Refuse metadata values out of their range; ``where[key]`` locates a key ("line 3")."""
    for key, (test, need) in _METADATA_CHECKS.items():
        if key == "servo_rate_hz" and metadata.get(key) == "continuous":
            continue  # the simulator's word for a continuous-time servo
        if key in metadata:
            number = _number(metadata[key])
            shown = _show(metadata[key]) if number is None else repr(metadata[key])
            if key.endswith("_hz") and (number is None or number <= 0):
                need = "a positive number"
            if number is None or not test(number):
                raise LogFormatError(f"{path}: {where[key]}: metadata {key}: {shown} "
                                     f"is not {need}")
    for key, (lo, hi) in _METADATA_INTS.items():
        if key in metadata:
            value = metadata[key]
            if not (isinstance(value, int) and lo <= value <= hi):
                shown = _show(value) if isinstance(value, str) else repr(value)
                raise LogFormatError(f"{path}: {where[key]}: metadata {key}: "
                                     f"{shown} is not a whole number in "
                                     f"[{lo}, {hi if hi < 1e6 else f'2^{hi.bit_length()}-1'}]")
    if "accel_unit" in metadata:
        unit = str(metadata["accel_unit"]).lower()
        if unit not in _ACCEL_UNITS:
            raise LogFormatError(f"{path}: {where['accel_unit']}: metadata accel_unit: "
                                 f"{_show(str(metadata['accel_unit']))} is not one of g, "
                                 "m/s^2")
    if "excite" in metadata and metadata["excite"] not in EXCITE:
        raise LogFormatError(f"{path}: {where['excite']}: metadata excite: "
                             f"{_show(str(metadata['excite']))} is not one of "
                             f"{', '.join(EXCITE)}")
    for key, value in metadata.items():
        kind, dot, column = key.partition(".")
        if not (dot and column and kind in _CHANNEL_KEYS):
            continue
        text = str(value)
        try:
            if kind == "sensitivity":
                _sensitivity(text)
            elif kind == "position":
                _position(text)
            elif _unit_key(text) not in _ACCEL_UNITS and _unit_key(text) != "strain":
                raise ValueError(f"{_show(text)} is not one of g, m/s^2, strain")
        except ValueError as exc:
            raise LogFormatError(f"{path}: {where[key]}: metadata {key}: {exc}") from None
    for key in ("input", "outputs", "signals"):
        if key in metadata and not all(_channel_names(str(metadata[key]))):
            raise LogFormatError(f"{path}: {where[key]}: metadata {key}: "
                                 f"{_show(str(metadata[key]))} has an empty column name")
    if "params_sha256" in metadata:
        if not re.fullmatch(r"[0-9a-fA-F]{64}", str(metadata["params_sha256"])):
            raise LogFormatError(f"{path}: {where['params_sha256']}: metadata "
                                 f"params_sha256: {_show(str(metadata['params_sha256']))} is "
                                 "not 64 hexadecimal digits")


def _check_names(where: str, names: list[str]) -> dict[str, int]:
    """Name -> index; refuses empty and repeated names (in one pass: linear in the width)."""
    index: dict[str, int] = {}
    for i, name in enumerate(names):
        if not name:
            raise LogFormatError(f"{where}: column {i + 1} has an empty name")
        if name in index:
            raise LogFormatError(f"{where}: column {i + 1} {_show(name)} duplicates column "
                                 f"{index[name] + 1}")
        index[name] = i
    return index


def _assign_columns(path: Path, header_where: str, names: list[str],
                    columns: Mapping[str, str] | None, ignore: tuple[str, ...],
                    channels: tuple[str, ...] = ()) -> dict[str, int]:
    """Canonical name -> column index in the file; ``channels`` (response channels read as
    they are) are checked and left out of the recognition by alias."""
    where = f"{path}: {header_where}"
    index = _check_names(where, names)
    mapped = {file_name: canonical for canonical, file_name in (columns or {}).items()}
    seen: set[str] = set()
    for name in channels:
        if name in seen:
            raise LogFormatError(f"{where}: output channel {_show(name)} given twice")
        seen.add(name)
        if name not in index:
            raise LogFormatError(f"{where}: output channel {_show(name)}: no such column in "
                                 f"the header ({_show_names(names)})")
        if name in ignore:
            raise LogFormatError(f"{where}: column {_show(name)} is both an output channel "
                                 "and ignored")
        if name in mapped:
            role = "the input" if mapped[name].startswith("voltage") else mapped[name]
            raise LogFormatError(f"{where}: column {_show(name)} is both an output channel "
                                 f"and {role} ({mapped[name]})")
        alias = _recognise(name)
        if alias in ("time_s", "voltage_v", "voltage2_v") and alias not in (columns or {}):
            role = "the time" if alias == "time_s" else "the input"
            raise LogFormatError(f"{where}: column {_show(name)} is both an output channel "
                                 f"and {role} ({alias}, by its name)")
    assigned: dict[str, int] = {}
    for canonical, file_name in (columns or {}).items():
        if canonical not in TWO_INPUT_COLUMNS:
            raise LogFormatError(f"{path}: column mapping {canonical}={file_name}: "
                                 f"{canonical!r} is not one of {', '.join(TWO_INPUT_COLUMNS)}")
        if file_name not in index:
            raise LogFormatError(f"{where}: column mapping {canonical}={file_name}: no column "
                                 f"{_show(str(file_name))} in the header "
                                 f"({_show_names(names)})")
        if file_name in ignore:
            raise LogFormatError(f"{where}: column {_show(file_name)} is both mapped to "
                                 f"{canonical} and ignored")
        assigned[canonical] = index[file_name]
    for name in ignore:
        if name not in index:
            raise LogFormatError(f"{where}: ignored column {_show(str(name))} is not in the "
                                 f"header ({_show_names(names)})")
    skip = (set(assigned.values()) | {index[name] for name in ignore}
            | {index[name] for name in channels})
    unknown = []
    for i, name in enumerate(names):
        if i in skip:
            continue
        canonical = _recognise(name)
        if canonical is None:
            unknown.append(i)
            continue
        if canonical in assigned:
            j = assigned[canonical]
            raise LogFormatError(
                f"{where}: columns {j + 1} {_show(names[j])} and {i + 1} {_show(name)} both "
                f"give {canonical} (leave one out with {_cli('--ignore-column', name)})")
        assigned[canonical] = i
    missing = [c for c in COLUMNS if c not in assigned and not (channels and c == "tip_accel_m_s2")]
    if unknown:
        i = unknown[0]
        name = names[i]
        ignore_hint = f"leave it out with {_cli('--ignore-column', name)}"
        if len(missing) == 1:
            hint = f"read it with {_cli('--column', f'{missing[0]}={name}')} or {ignore_hint}"
        elif missing:
            hint = (f"read it with {_cli('--column', f'NAME={name}')} (NAME one of "
                    f"{', '.join(missing)}) or {ignore_hint}")
        else:
            hint = ignore_hint
        raise LogFormatError(f"{where}: column {i + 1} {_show(name)} is unknown (expected "
                             f"{', '.join(COLUMNS)} or an alias); {hint}")
    for canonical in ("voltage_v",) if channels else ("voltage_v", "tip_accel_m_s2"):
        if canonical not in assigned:
            raise LogFormatError(f"{where}: no {canonical} column (header: "
                                 f"{_show_names(names)}); name one with "
                                 f"{_cli('--column', f'{canonical}=COLUMN')}")
    return assigned


def _column_unit(path: Path, header_where: str, canonical: str, name: str,
                 explicit: bool) -> tuple[float, str | None]:
    """(scale to SI, unit) stated by a column name, in brackets or as a suffix; 1, None when
    it states none. A mapped input (``explicit`` voltage_v, a force say) keeps its own unit."""
    base, bracket = _normalise(name)
    table = _UNITS[canonical]
    suffix = _name_unit(base, canonical, any_head=explicit)
    if bracket is None:
        if suffix is None:
            return 1.0, None
        return table[suffix.lower()], suffix
    key = bracket.lower() if canonical == "tip_accel_m_s2" else bracket.lower().replace(" ", "")
    key = key.replace("**", "^")
    if key not in table:
        if canonical == "voltage_v" and explicit:
            return 1.0, bracket
        raise LogFormatError(f"{path}: {header_where}: column {_show(name)}: unit "
                             f"{bracket!r} is not one of {', '.join(sorted(table))}")
    if suffix is not None and table[suffix.lower()] != table[key]:
        raise LogFormatError(f"{path}: {header_where}: column {_show(name)} states two "
                             f"units, {suffix} and {bracket}")
    return table[key], bracket


def _accel_word(unit: str) -> str:
    return "g" if unit.strip().lower() == "g" else "m/s^2"


def _time_word(unit: str) -> str:
    unit = unit.strip().lower()
    return {"sec": "s", "µs": "us", "μs": "us"}.get(unit, unit)


def _resolve(path: Path, quantity: str, stated: dict[str, str]) -> str | None:
    if len(set(stated.values())) > 1:
        raise LogFormatError(f"{path}: {quantity} unit stated differently: "
                             + ", ".join(f"{k} says {v}" for k, v in stated.items()))
    return next(iter(stated.values()), None)


_NUMBER_CACHE: dict[str, re.Pattern] = {}


def _number_pattern(decimal: str) -> re.Pattern:
    if decimal not in _NUMBER_CACHE:
        d = re.escape(decimal)
        _NUMBER_CACHE[decimal] = re.compile(
            rf"[+-]?(?:[0-9]+(?:{d}[0-9]*)?|{d}[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
    return _NUMBER_CACHE[decimal]


def _cell_problem(cell: str, decimal: str) -> str | None:
    """Why one data cell is not a finite number as the C parser reads it, or None."""
    text = cell.strip(_BLANK)
    if not text:
        return "is empty"
    if _number_pattern(decimal).fullmatch(text):
        value = float(text.replace(decimal, "."))
        return None if math.isfinite(value) else f"{_show(text)} is not finite"
    if _NON_FINITE.fullmatch(text):
        return f"{text} is not finite"
    hint = ""
    if decimal == "." and _number_pattern(",").fullmatch(text):
        hint = " (a decimal comma? use --decimal ,)"
    return f"{_show(cell)} is not a number{hint}"


def _locate_bad_cell(path: Path, first_line: int, sep: str, decimal: str,
                     names: list[str], used: list[int]) -> tuple[str | None, int]:
    """After the C reader failed or gave a non-finite value: the first line from
    ``first_line`` on that is not numbers, explained; or (None, number of good lines before
    trailing blank lines) when there is none. One pass, linear in the file size."""
    blank_from = None
    good = 0
    with open(path, "rb") as handle:
        for number, raw in _lines(handle):
            if number < first_line:
                continue
            line = _decode(path, number, raw)
            if not line.strip(_BLANK):
                blank_from = blank_from or number
                continue
            if blank_from is not None:
                return f"line {blank_from}: empty line inside the data", good
            if line.lstrip(_BLANK).startswith("#"):
                return f"line {number}: comment line inside the data", good
            cells = _split(line, sep)
            if len(cells) != len(names):
                return (f"line {number}: {len(cells)} fields, the header has {len(names)} "
                        f"({sep!r}-separated)"), good
            for i in used:
                problem = _cell_problem(cells[i], decimal)
                if problem is not None:
                    return f"line {number}, column {_show(names[i])}: {problem}", good
            good += 1
    return None, good


def _read_values(path: Path, header_line: int, sep: str, decimal: str, names: list[str],
                 used: list[int]) -> np.ndarray:
    """The used columns as float64, shape (n, len(used)), or a LogFormatError at the first
    line that is not numbers where they are needed. Trailing blank lines are ignored."""
    first = header_line + 1
    # Every column is parsed (ignored ones as text): with ``usecols`` the C parser would
    # accept rows with too many fields without a word.
    dtypes = {name: (np.float64 if i in used else object) for i, name in enumerate(names)}

    def parse(nrows: int | None) -> pd.DataFrame:
        return pd.read_csv(
            path, sep=sep, decimal=decimal, header=None, names=names, skiprows=header_line,
            nrows=nrows, dtype=dtypes, engine="c", skip_blank_lines=False,
            encoding="utf-8-sig", quoting=csv.QUOTE_NONE, keep_default_na=False,
            na_values=[""])

    try:
        frame = parse(None)
    except (ValueError, pd.errors.ParserError) as exc:
        problem, good = _locate_bad_cell(path, first, sep, decimal, names, used)
        if problem is not None:
            raise LogFormatError(f"{path}: {problem}") from None
        if good == 0:
            return np.empty((0, len(used)))
        try:
            frame = parse(good)
        except (ValueError, pd.errors.ParserError):
            # The line-by-line check found every line numbers: the two parsers disagree.
            detail = " ".join(str(exc).split())[:200]
            raise LogFormatError(f"{path}: lines {first} on cannot be read as numbers "
                                 f"({detail})") from None
    values = frame[[names[i] for i in used]].to_numpy(dtype=np.float64)
    suspect = ~np.isfinite(values).all(axis=1)
    if len(used) < len(names):  # a missing field of an ignored column: a short row?
        suspect |= frame[[n for i, n in enumerate(names) if i not in used]].isna().to_numpy(
            ).any(axis=1)
    if suspect.any():
        start = int(np.argmax(suspect))
        problem, good = _locate_bad_cell(path, first + start, sep, decimal, names, used)
        if problem is not None:
            raise LogFormatError(f"{path}: {problem}")
        values = values[:start + good]  # only blank lines after those
    return values


def _check_values(path: Path, first_line: int, name: str, column: np.ndarray,
                  signal: bool, row: str = "line") -> None:
    """Refuse values the numerics cannot take, and a silent (constant) signal channel."""
    magnitude = np.abs(column)
    peak = int(np.argmax(magnitude))
    if magnitude[peak] > MAX_ABS_VALUE:
        raise LogFormatError(
            f"{path}: {row} {first_line + peak}, column {_show(name)}: {column[peak]:.6g} "
            f"(in SI units) is beyond +-{MAX_ABS_VALUE:g}, which the spectra cannot square")
    if not signal:
        return
    if np.all(column == column[0]):
        raise LogFormatError(
            f"{path}: column {_show(name)} is constant ({column[0]:.6g} on all {column.size} "
            f"data lines): a silent channel; check the wiring or the column mapping")
    if magnitude[peak] < MIN_SIGNAL_PEAK:
        raise LogFormatError(
            f"{path}: column {_show(name)}: its largest magnitude {magnitude[peak]:.3g} (in SI "
            f"units) is below {MIN_SIGNAL_PEAK:g}, where squares underflow; rescale it")


def _check_rate(where: str, rate: float, origin: str) -> None:
    lo, hi = SAMPLE_RATE_BOUNDS_HZ
    if not (math.isfinite(rate) and lo <= rate <= hi):
        raise LogFormatError(f"{where}: sample rate {rate:.6g} Hz {origin} is outside "
                             f"[{lo:g}, {hi:g}] Hz")


def read_log(path: str | Path, *, columns: Mapping[str, str] | None = None,
             ignore_columns: str | Sequence[str] = (), separator: str | None = None,
             decimal: str | None = None, accel_unit: str | None = None,
             time_unit: str | None = None, sample_rate_hz: float | None = None,
             time_tolerance: float = 1e-3, gap_factor: float = 1.5,
             min_samples: int = _MIN_SAMPLES, channels: Sequence[str] | None = None) -> Log:
    """Read a log (the flexarm format or a rig's variant) into a uniformly sampled record.

    The format, its aliases and units, and every refusal are described in
    ``docs/log-format.md``.

    Parameters
    ----------
    path : str or Path
        The CSV file (UTF-8).
    columns : mapping of str to str, optional
        Canonical name (``time_s``, ``voltage_v``, ``tip_accel_m_s2``) -> the file's column
        name, e.g. ``{"voltage_v": "Force (N)", "tip_accel_m_s2": "Acceleration (m/s^2)"}``.
        Unmapped columns are recognised by aliases (``time``, ``t``, ``voltage``, ``u``,
        ``accel``, ``acceleration``, ... with an optional unit, ``accel (g)`` or ``accel_g``).
        A mapped column's name states its unit the same way (``time_ms`` is in ms).
    ignore_columns : str or sequence of str, optional
        Columns of the file to leave out (a temperature, a sample index); each must be in the
        header. Their cells are not read as numbers.
    separator : str, optional
        Field separator, one character or ``r"\\s+"`` (runs of spaces and tabs); detected
        from the header line when omitted (tab, ``;``, ``,``, or whitespace, in that order).
    decimal : {".", ","}, optional
        Decimal mark; ``,`` is detected for ``;``- or tab-separated files whose first data
        line has commas and no points.
    accel_unit : {"g", "m/s^2"}, optional
        Acceleration unit of the file. Also read from a ``# accel_unit:`` header or a unit in
        the column name; statements that disagree are refused. When none states it, m/s² is
        assumed and said in ``notes``. g = 9.80665 m/s².
    time_unit : {"s", "ms", "us"}, optional
        Unit of the time column; also read from its name (``time_ms``, ``t (ms)``). When none
        states it, seconds are assumed and said in ``notes`` (unless the header's
        ``sample_rate_hz`` confirms it).
    sample_rate_hz : float, optional
        Sample rate [Hz], needed when there is no time column (or read from a
        ``# sample_rate_hz:`` header). With a time column it must agree with it.
    time_tolerance : float, optional
        Largest accepted relative deviation of any time step from the median step [-].
    gap_factor : float, optional
        A time step longer than ``gap_factor`` times the median is reported as a gap [-].
    min_samples : int, optional
        Fewest samples accepted (at least 2).
    channels : sequence of str, optional
        Columns read as response channels (several accelerometers), as the file has them:
        into :attr:`Log.channels`, no unit applied (:attr:`Log.channel_units` says what each
        name states), with the value checks of the other columns. Each must be in the
        header, once, and be neither ignored nor mapped in ``columns``; they are left out of
        the recognition by alias, and the file then needs no acceleration column of its
        own. Default: the header's ``outputs`` line, if any (docs/log-format.md).

    Returns
    -------
    Log
        With ``notes`` saying every assumption made.

    Raises
    ------
    LogFormatError
        One line naming the file, the line (1-based, comment lines counted) or column, and
        what is wrong. Hints are written as the command line's options (``--column
        tip_accel_m_s2=accel``, ``--ignore-column temp``, ``--time-unit ms``); in Python they
        are the parameters ``columns``, ``ignore_columns``, ``time_unit``.

    Notes
    -----
    Every check is one pass over the file or its columns, so any input is read or refused in
    time linear in its size. Values beyond :data:`MAX_ABS_VALUE`, signal channels whose
    largest value is below :data:`MIN_SIGNAL_PEAK` or that are constant, and sample rates
    outside :data:`SAMPLE_RATE_BOUNDS_HZ` are refused: the spectra and fits downstream could
    not take them.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm import read_log
    >>> from flexarm.tools import forget_inputs
    >>> tmp = tempfile.TemporaryDirectory()

    A rig's log with its own names, time in ms and acceleration in g (stated in the names):

    >>> path = Path(tmp.name) / "rig.csv"
    >>> rows = [f"{10 * k},{0.1 * k:.1f},{0.01 * k:.2f}" for k in range(10)]
    >>> _ = path.write_text("\\n".join(["t (ms),u,accel (g)", *rows]) + "\\n")
    >>> log = read_log(path)
    >>> log.n_samples, log.sample_rate_hz, log.time_unit, log.accel_unit
    (10, 100.0, 'ms', 'g')
    >>> round(float(log.tip_accel_m_s2[1]), 7)  # 0.01 g in m/s^2
    0.0980665
    >>> for note in log.notes:
    ...     print(note)
    acceleration column 'accel (g)' read in g, as its name states (x 9.80665 m/s^2)
    input column 'u' read in V: its name states no unit
    sample rate 100 Hz inferred from column 't (ms)' read as milliseconds; no sample_rate_hz
    header or option states it
    >>> forget_inputs()  # read_log noted the file as an input of this process
    >>> tmp.cleanup()
    """
    path = Path(path)
    note_input(path)
    ignore = (ignore_columns,) if isinstance(ignore_columns, str) else tuple(ignore_columns)
    _check_options(path, separator, decimal, accel_unit, time_unit, sample_rate_hz,
                   time_tolerance, gap_factor, min_samples)
    comments, header_line, header, first = _scan_head(path)
    if header is None:
        what = "only comment lines" if comments else "empty file"
        raise LogFormatError(f"{path}: {what}, no header line")
    metadata, meta_lines, free = _metadata(path, comments)

    sep = separator if separator is not None else _detect_separator(header)
    names = _split_header(path, header_line, header, sep)
    if len(names) > MAX_COLUMNS:
        raise LogFormatError(f"{path}: line {header_line}: {len(names)} columns "
                             f"({sep!r}-separated); a log has at most {MAX_COLUMNS}")
    if decimal is None:
        decimal = "."
        if sep != "," and first is not None:
            cells = _split(first, sep)
            if any("," in c for c in cells) and not any("." in c for c in cells):
                decimal = ","
    if decimal == sep:
        raise LogFormatError(f"{path}: decimal mark and separator are both {sep!r}")
    return _build_log(
        path, names, lambda used: _read_values(path, header_line, sep, decimal, names, used),
        has_rows=first is not None, columns=columns, ignore=ignore, metadata=metadata,
        meta_where={key: f"line {number}" for key, number in meta_lines.items()}, free=free,
        accel_unit=accel_unit, time_unit=time_unit, sample_rate_hz=sample_rate_hz,
        time_tolerance=time_tolerance, gap_factor=gap_factor, min_samples=min_samples,
        header_where=f"line {header_line}", row="line", first_row=header_line + 1,
        channels=channels)


def _build_log(path: Path, names: list[str],
               read_values: Callable[[list[int]], np.ndarray], *, has_rows: bool,
               columns: Mapping[str, str] | None, ignore: tuple[str, ...],
               metadata: dict[str, object], meta_where: Mapping[str, str],
               free: tuple[str, ...], accel_unit: str | None, time_unit: str | None,
               sample_rate_hz: float | None, time_tolerance: float, gap_factor: float,
               min_samples: int, header_where: str, row: str, first_row: int,
               unit_names: Sequence[str] | None = None,
               channels: Sequence[str] | None = None) -> Log:
    """The checks and the :class:`Log` shared by :func:`read_log` and the other formats'
    readers (:mod:`flexarm.identify.records.daq`): column mapping, units, values, time and sample
    rate.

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
        channels = (_channel_names(str(metadata["outputs"])) if "outputs" in metadata else ())
    channels = tuple(channels)
    if "input" in metadata and "voltage_v" not in (columns or {}):
        columns = {**(columns or {}), "voltage_v": str(metadata["input"]).strip()}
    if "signals" in metadata:  # recorded signals identification does not use: left out
        mapped = set((columns or {}).values())
        ignore = (*ignore, *(name for name in _channel_names(str(metadata["signals"]))
                             if name in names and name not in ignore and name not in mapped
                             and name not in channels))
    assigned = _assign_columns(path, header_where, names, columns, ignore, channels)
    explicit = set((columns or {}).keys())
    if not has_rows:
        raise LogFormatError(f"{path}: {header_where}: header only, no data rows")
    if time_unit is not None and "time_s" not in assigned:
        raise LogFormatError(f"{path}: {header_where}: time_unit {time_unit!r} given but "
                             "the file has no time column")

    notes: list[str] = []
    scales, units = {}, {}
    for canonical, index in assigned.items():
        scales[canonical], units[canonical] = _column_unit(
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
        stated_accel["option accel_unit"] = _accel_word(accel_unit)
    if "accel_unit" in metadata:
        stated_accel[f"{meta_where['accel_unit']} accel_unit"] = _accel_word(
            str(metadata["accel_unit"]))
    if units["tip_accel_m_s2"] is not None:
        stated_accel[f"column {_show(accel_name)}"] = _accel_word(units["tip_accel_m_s2"])
    accel_word = _resolve(path, "acceleration", stated_accel)
    if accel_word is None:
        accel_word = "m/s^2"
    if not stated_accel and "tip_accel_m_s2" not in standard:
        notes.append(f"acceleration column {_show(accel_name)} read in m/s^2: neither its name "
                     "nor the header states a unit (if it is in g use --accel-unit g)")
    elif accel_word == "g" and len(stated_accel) == 1 and units["tip_accel_m_s2"] is not None:
        notes.append(f"acceleration column {_show(accel_name)} read in g, as its name states "
                     f"(x {G_M_S2} m/s^2)")
    scales["tip_accel_m_s2"] = _ACCEL_UNITS[accel_word]

    input_name = names[assigned["voltage_v"]]
    if units["voltage_v"] is None:
        if "voltage_v" not in standard:
            notes.append(f"input column {_show(input_name)} read in V: its name states no "
                         "unit")
    elif units["voltage_v"].lower() not in _VOLTAGE_UNITS:
        notes.append(f"input column {_show(input_name)} kept in its own unit "
                     f"{units['voltage_v']} (mapped to voltage_v)")
    elif units["voltage_v"].lower() == "mv":
        notes.append(f"input column {_show(input_name)} read in mV, as its name states")
    input2_name = names[assigned["voltage2_v"]] if "voltage2_v" in assigned else None
    if input2_name is not None and "voltage2_v" not in standard:
        if units["voltage2_v"] is None:
            notes.append(f"second input column {_show(input2_name)} read in V: its name "
                         "states no unit")
        elif units["voltage2_v"].lower() == "mv":
            notes.append(f"second input column {_show(input2_name)} read in mV, as its name "
                         "states")

    time_word = "s"
    time_assumed = False
    if "time_s" in assigned:
        time_name = names[assigned["time_s"]]
        stated_time: dict[str, str] = {}
        if time_unit is not None:
            stated_time["option time_unit"] = _time_word(time_unit)
        if units["time_s"] is not None:
            stated_time[f"column {_show(time_name)}"] = _time_word(units["time_s"])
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
        _check_values(path, first_data_line, names[index], signals[canonical],
                      signal=canonical != "time_s" and (canonical not in quiet
                                                        or len(quiet) == 2), row=row)
    raw_channels = {name: values[:, position[index]]
                    for name, index in zip(channels, channel_index, strict=True)}
    for name, column in raw_channels.items():
        _check_values(path, first_data_line, name, column, signal=True, row=row)
    if "tip_accel_m_s2" not in signals:
        signals["tip_accel_m_s2"] = raw_channels[channels[0]]

    rates: dict[str, float] = {}
    if sample_rate_hz is not None:
        rates["option sample_rate_hz"] = float(sample_rate_hz)
    if "sample_rate_hz" in metadata:
        rates[f"{meta_where['sample_rate_hz']} sample_rate_hz"] = float(
            metadata["sample_rate_hz"])
    if "time_s" in assigned:
        reading = (f"column {_show(time_name)} read as {_TIME_UNIT_WORDS[time_word]}"
                   + (" (its name states no unit; if it is in ms use --time-unit ms)"
                      if time_assumed else ""))
        time_s = signals["time_s"]
        sample_rate_hz, jitter = _check_time(path, time_s, values[:, position[assigned["time_s"]]],
                                 first_data_line, time_name, time_tolerance, gap_factor,
                                 row=row)
        if any(abs(r - sample_rate_hz) > time_tolerance * sample_rate_hz for r in rates.values()):
            raise LogFormatError(f"{path}: sample rate stated differently: "
                                 + ", ".join(f"{k} {v:.9g} Hz" for k, v in rates.items())
                                 + f", time column {sample_rate_hz:.9g} Hz ({reading})")
        _check_rate(str(path), sample_rate_hz, f"inferred from {reading}")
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

    columns_out = {"time_s": time_s, "voltage_v": signals["voltage_v"],
                   "tip_accel_m_s2": signals["tip_accel_m_s2"]}
    if input2_name is not None:
        columns_out["voltage2_v"] = signals["voltage2_v"]
    data = pd.DataFrame(columns_out, copy=False)
    return Log(data=data, sample_rate_hz=float(sample_rate_hz), metadata=metadata, source=path,
               jitter=float(jitter), input_name=input_name, output_name=accel_name,
               accel_unit=accel_word, time_source=time_source, comments=free,
               notes=tuple(notes), time_unit=time_word, sample_rate_note=rate_note,
               ignored_columns=ignore, input2_name=input2_name, channels=raw_channels,
               channel_units={name: _stated_unit(unit_names[names.index(name)])
                              for name in raw_channels})


def _check_options(path: Path, separator, decimal, accel_unit, time_unit, sample_rate_hz,
                   time_tolerance, gap_factor, min_samples) -> None:
    """Refuse option values by name before the file is opened."""
    if separator is not None and not (
            separator == r"\s+" or (isinstance(separator, str) and len(separator) == 1
                                    and separator not in "\r\n\"")):
        raise LogFormatError(f"{path}: separator {separator!r} is not one character (other "
                             "than a quote or newline) or \\s+")
    if decimal is not None and decimal not in (".", ","):
        raise LogFormatError(f"{path}: decimal {decimal!r} is not '.' or ','")
    if accel_unit is not None and str(accel_unit).strip().lower() not in _ACCEL_UNITS:
        raise LogFormatError(f"{path}: accel_unit {accel_unit!r} is not one of g, m/s^2")
    if time_unit is not None and time_unit not in TIME_UNITS:
        raise LogFormatError(f"{path}: time_unit {time_unit!r} is not one of "
                             f"{', '.join(TIME_UNITS)}")
    if sample_rate_hz is not None:
        rate = _number(sample_rate_hz)
        if rate is None or not (math.isfinite(rate) and rate > 0):
            raise LogFormatError(f"{path}: sample_rate_hz {sample_rate_hz!r} is not a positive "
                                 "number")
        _check_rate(str(path), rate, "given as option sample_rate_hz")
    for name, value in (("time_tolerance", time_tolerance), ("gap_factor", gap_factor)):
        number = _number(value)
        if number is None or not (math.isfinite(number) and number > 0):
            raise LogFormatError(f"{path}: {name} {value!r} is not a positive number")
    if not (isinstance(min_samples, int) and min_samples >= 2):
        raise LogFormatError(f"{path}: min_samples {min_samples!r} is not a whole number >= 2")


def _check_time(path: Path, time_s: np.ndarray, raw: np.ndarray, first_line: int, name: str,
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
            f"{path}: {row} {first_line + i + 1}, column {_show(name)}: time "
            f"{float(raw[i + 1])!r} {what} {float(raw[i])!r} on {row} {first_line + i} (must "
            "increase strictly)")
    median = float(np.median(step))
    deviation = np.abs(step - median) / median
    jitter = float(np.max(deviation))
    gaps = np.flatnonzero(step > gap_factor * median)
    if gaps.size:
        g = int(gaps[0])
        raise LogFormatError(
            f"{path}: {row} {first_line + g + 1}, column {_show(name)}: gap of {step[g]:.6g} s "
            f"after {row} {first_line + g} ({step[g] / median:.3g} times the median step "
            f"{median:.6g} s)")
    if jitter > tolerance:
        i = int(np.flatnonzero(deviation > tolerance)[0])
        raise LogFormatError(
            f"{path}: {row} {first_line + i + 1}, column {_show(name)}: time step "
            f"{step[i]:.6g} s deviates from the median {median:.6g} s by {jitter:.3g} "
            f"(relative; tolerance {tolerance:g}): the record is not uniformly sampled")
    # The mean step over the whole record: the timestamps' rounding averages out.
    return (len(step)) / float(time_s[-1] - time_s[0]), jitter
