"""Reading a log of the CSV/TSV format (``docs/log-format.md``), and the variants real rigs
write: other column names, ``;``, tab or whitespace separators (told from the header line),
decimal commas (told from the first data line), units in the names, no time column but a
sample rate.

The file is scanned once for its comment lines and header, read by pandas' C parser, and
located line by line only when that fails: anything that is not a uniformly sampled record
raises :class:`flexarm.errors.LogFormatError` with one line naming the file, the line
(1-based, comment lines counted) or column, and what is wrong.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import LogFormatError
from flexarm.identify.records.assemble import build_log, check_options
from flexarm.identify.records.header import read_metadata
from flexarm.identify.records.log import MAX_COLUMNS, Log
from flexarm.identify.records.messages import show
from flexarm.tools import check_input_file, note_input

pd = lazy_module("pandas")  # imported on first use: start-up time

__all__ = ["read_log"]

_BLANK = " \t\v\f"  # what the C parser skips around a number (C isspace without newlines)
_MIN_SAMPLES = 8
_NON_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.ASCII | re.IGNORECASE)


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
        return None if math.isfinite(value) else f"{show(text)} is not finite"
    if _NON_FINITE.fullmatch(text):
        return f"{text} is not finite"
    hint = ""
    if decimal == "." and _number_pattern(",").fullmatch(text):
        hint = " (a decimal comma? use --decimal ,)"
    return f"{show(cell)} is not a number{hint}"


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
                    return f"line {number}, column {show(names[i])}: {problem}", good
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
    >>> from flexarm.tools import forget_inputs
    >>> folder = Path(tempfile.mkdtemp())

    A rig's log with its own names, time in ms and acceleration in g (stated in the names):

    >>> path = folder / "rig.csv"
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
    """
    path = Path(path)
    note_input(path)
    ignore = (ignore_columns,) if isinstance(ignore_columns, str) else tuple(ignore_columns)
    check_options(path, separator, decimal, accel_unit, time_unit, sample_rate_hz,
                   time_tolerance, gap_factor, min_samples)
    comments, header_line, header, first = _scan_head(path)
    if header is None:
        what = "only comment lines" if comments else "empty file"
        raise LogFormatError(f"{path}: {what}, no header line")
    metadata, meta_lines, free = read_metadata(path, comments)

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
    return build_log(
        path, names, lambda used: _read_values(path, header_line, sep, decimal, names, used),
        has_rows=first is not None, columns=columns, ignore=ignore, metadata=metadata,
        meta_where={key: f"line {number}" for key, number in meta_lines.items()}, free=free,
        accel_unit=accel_unit, time_unit=time_unit, sample_rate_hz=sample_rate_hz,
        time_tolerance=time_tolerance, gap_factor=gap_factor, min_samples=min_samples,
        header_where=f"line {header_line}", row="line", first_row=header_line + 1,
        channels=channels)
