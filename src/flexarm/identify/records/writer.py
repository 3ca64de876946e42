"""Writing a log in the CSV format of ``docs/log-format.md``: floats with round-trip
precision, atomically, either from whole arrays (:func:`write_log`, :func:`write_log_frame`)
or chunk by chunk (:func:`log_writer`), byte for byte the same::

    # elbow_angle_deg: 45
    # sample_rate_hz: 100
    time_s,voltage_v,tip_accel_m_s2
    0.00,0.8131,-0.00172
"""

from __future__ import annotations

import contextlib
import functools
import re
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import LogFormatError, OutputError
from flexarm.identify.records.header import metadata_lines
from flexarm.identify.records.log import (
    COLUMNS,
    FORCE_COLUMNS,
    INPUTS,
    SCHEMA_COLUMNS,
    TWO_INPUT_COLUMNS,
)
from flexarm.tools import atomic_write

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

pd = lazy_module("pandas")  # imported on first use: start-up time

__all__ = ["LogWriter", "fast_formatter", "log_writer", "write_log", "write_log_frame"]

_EXTRA_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")


def _check_columns(path: Path, columns: tuple[str, ...]) -> tuple[str, ...]:
    """A writer's columns: :data:`COLUMNS`, :data:`TWO_INPUT_COLUMNS` or
    :data:`FORCE_COLUMNS`, then any further columns (response channels,
    :data:`SIGNAL_COLUMNS`) named once each with letters, digits, ``_``, ``.`` and ``-``
    (names a header key can hold)."""
    columns = tuple(columns)
    base = (TWO_INPUT_COLUMNS if columns[:4] == TWO_INPUT_COLUMNS
            else FORCE_COLUMNS if columns[:3] == FORCE_COLUMNS else COLUMNS)
    extra = columns[len(base):]
    bad = [c for c in extra if not isinstance(c, str) or not _EXTRA_NAME.fullmatch(c)
           or c in SCHEMA_COLUMNS]
    if columns[:len(base)] != base or bad or len(set(extra)) != len(extra):
        raise LogFormatError(f"{path}: columns {columns!r}: must be {COLUMNS!r}, "
                             f"{TWO_INPUT_COLUMNS!r} or {FORCE_COLUMNS!r}, then further "
                             "columns named once each (letters, digits, _ . -)")
    return columns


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
def fast_formatter() -> bool:
    """Whether orjson is importable and formats the probe values as pandas does (the writer
    then formats finite blocks with orjson, byte for byte pandas' text).

    Returns
    -------
    bool

    Examples
    --------
    >>> isinstance(fast_formatter(), bool)
    True
    """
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
                if fast_formatter() and np.isfinite(block).all():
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
        :data:`COLUMNS` (default), :data:`TWO_INPUT_COLUMNS` (a fourth column
        ``voltage2_v``, the elbow servo's excitation voltage) or :data:`FORCE_COLUMNS` (a
        hammer's force ``force_n`` [N] as the input), optionally followed by further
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
    lines = metadata_lines(metadata or {}, path)
    with atomic_write(path) as handle:
        with _os_errors(path):
            handle.writelines(lines)
            handle.write(",".join(columns) + "\n")
        yield LogWriter(handle, path, columns)
        with _os_errors(path):
            handle.flush()


def write_log(path: str | Path, time_s: ArrayLike, input_values: ArrayLike,
              tip_accel_m_s2: ArrayLike, metadata: Mapping[str, object] | None = None, *,
              input_column: str = "voltage_v", voltage2_v: ArrayLike | None = None,
              extra: Mapping[str, ArrayLike] | None = None) -> Path:
    """Write a log in the format of ``docs/log-format.md``, atomically.

    Parameters
    ----------
    path : str or Path
        Output file; its directory is created if needed. Nothing is left under ``path`` when
        writing fails.
    time_s : array_like, shape (n,)
        Sample times [s].
    input_values : array_like, shape (n,)
        The input, in the unit of ``input_column``: the servo voltage [V] or the hammer's
        force [N].
    tip_accel_m_s2 : array_like, shape (n,)
        Tip (payload) absolute acceleration [m/s²].
    metadata : mapping of str to object, optional
        Written as ``# key: value`` lines before the header, in mapping order (e.g.
        ``elbow_angle_deg``, ``sample_rate_hz``, ``kp_v_per_rad``, ``seed``). Floats are written
        with ``repr`` so that they read back exactly.
    input_column : {"voltage_v", "force_n"}
        What the input is, the name of its column (:data:`~flexarm.identify.records.INPUTS`):
        a voltage (default, :data:`COLUMNS`) or an impact hammer's force
        (:data:`FORCE_COLUMNS`).
    voltage2_v : array_like, shape (n,), optional
        Elbow servo excitation voltage [V] of a two-input experiment, written as a fourth
        column ``voltage2_v``; None (default): the three columns of :data:`COLUMNS`.
    extra : mapping of str to array_like, optional
        Further columns, written after those in mapping order (more accelerometers [m/s²],
        :data:`SIGNAL_COLUMNS`).

    Returns
    -------
    Path
        The log written (``path``).

    Notes
    -----
    Floats are written with ``repr`` precision (the shortest decimal string that reads back
    to the same float64), so a written and re-read log is bit-identical.

    Examples
    --------
    >>> import tempfile
    >>> from flexarm.identify.records import read_log
    >>> from flexarm.tools import forget_inputs
    >>> folder = Path(tempfile.mkdtemp())
    >>> t = np.arange(200) / 100.0
    >>> u, a = np.sin(2 * np.pi * t), 0.1 * np.cos(2 * np.pi * t) / 3
    >>> path = write_log(folder / "log.csv", t, u, a,
    ...                  {"elbow_angle_deg": 30, "sample_rate_hz": 100.0})
    >>> path.read_text().splitlines()[:3]
    ['# elbow_angle_deg: 30', '# sample_rate_hz: 100.0', 'time_s,voltage_v,tip_accel_m_s2']
    >>> log = read_log(path)
    >>> log.sample_rate_hz, log.theta2_deg, log.notes
    (100.0, 30.0, ())
    >>> bool(np.array_equal(log.tip_accel_m_s2, a))  # bit-identical round trip
    True

    A hammer's record, its input a force in N:

    >>> path = write_log(folder / "hit.csv", t, 50 * np.exp(-t / 0.02), a,
    ...                  input_column="force_n")
    >>> log = read_log(path)
    >>> log.input_column, log.input_unit, log.data.columns.tolist()
    ('force_n', 'N', ['time_s', 'force_n', 'tip_accel_m_s2'])
    >>> forget_inputs()  # the logs were noted as inputs of this process
    """
    path = Path(path)
    if input_column not in INPUTS:
        raise LogFormatError(f"{path}: input_column {input_column!r} is not one of "
                             f"{', '.join(INPUTS)}")
    if input_column == "force_n" and voltage2_v is not None:
        raise LogFormatError(f"{path}: voltage2_v given with a hammer's force_n: a record is "
                             "driven by voltages or by a hammer")
    given = [time_s, input_values, tip_accel_m_s2]
    names = (COLUMNS if input_column == "voltage_v" else FORCE_COLUMNS) if voltage2_v is None \
        else TWO_INPUT_COLUMNS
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
    """Write a DataFrame holding the columns ``time_s, voltage_v, tip_accel_m_s2`` (or
    ``force_n`` in place of ``voltage_v``) as a log.

    Parameters
    ----------
    path : str or Path
        Output file, written atomically.
    frame : pandas.DataFrame
        Must hold exactly the three columns of :data:`COLUMNS` or :data:`FORCE_COLUMNS`,
        or the four of :data:`TWO_INPUT_COLUMNS` (any order; written in that order) in their
        units [s, V or N, m/s², V].
    metadata : mapping of str to object, optional
        ``# key: value`` header lines, see :func:`write_log`.

    Returns
    -------
    Path
        The log written (``path``).

    Examples
    --------
    >>> import tempfile
    >>> frame = pd.DataFrame({"voltage_v": [0.0, 0.5], "time_s": [0.0, 0.01],
    ...                       "tip_accel_m_s2": [0.0, -0.02]})
    >>> path = write_log_frame(Path(tempfile.mkdtemp()) / "log.csv", frame,
    ...                        {"sample_rate_hz": 100.0})
    >>> path.read_text().splitlines()
    ['# sample_rate_hz: 100.0', 'time_s,voltage_v,tip_accel_m_s2', '0.0,0.0,0.0', '0.01,0.5,-0.02']
    """
    path = Path(path)
    names = (TWO_INPUT_COLUMNS if "voltage2_v" in frame.columns
             else FORCE_COLUMNS if "force_n" in frame.columns else COLUMNS)
    missing = [c for c in names if c not in frame.columns]
    extra = [str(c) for c in frame.columns if c not in names]
    if missing or extra:
        raise LogFormatError(f"{path}: frame columns must be {', '.join(names)} "
                             f"(missing {missing}, unknown {extra})")
    with log_writer(path, metadata, columns=names) as log:
        log.write_frame(frame)
    return path
