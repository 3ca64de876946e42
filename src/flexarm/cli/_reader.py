"""The log reader's command-line options, shared by every command that reads logs.

``add_reader_arguments(parser)`` adds them; ``read_log_from_args(path, args)`` reads a log
with them. Where the notes of the returned log go (stderr, JSON) is the command's choice.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flexarm.cli._common import positive_float
from flexarm.errors import LogFormatError
from flexarm.identify.records import COLUMNS, TIME_UNITS, Log, read_log

__all__ = ["add_reader_arguments", "check_distinct_records", "frf_files", "read_log_from_args",
           "record_paths"]

# What --column may name: the schema's columns, the input a voltage or a hammer's force.
_MAPPED = (*COLUMNS, "force_n")
_SEPARATORS = {"tab": "\t", "\\t": "\t", "comma": ",", "semicolon": ";", "whitespace": r"\s+"}


def _mapping(text: str) -> tuple[str, str]:
    name, sep, file_name = text.partition("=")
    if not sep or name.strip() not in _MAPPED or not file_name:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected NAME=COLUMN with NAME one of {', '.join(_MAPPED)}, "
            "e.g. --column time_s=X_Value")
    return name.strip(), file_name


def _column_name(text: str) -> str:
    if not text:
        raise argparse.ArgumentTypeError("expected a column name of the file")
    return text


def _separator(text: str) -> str:
    value = _SEPARATORS.get(text.lower(), text)
    if value != r"\s+" and (len(value) != 1 or value in "\r\n\""):
        raise argparse.ArgumentTypeError(f"{text!r}: expected one character, tab, comma, "
                                         "semicolon or whitespace")
    return value


def add_reader_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the "log reader" option group: --column, --ignore-column, --separator,
    --decimal, --accel-unit, --time-unit, --sample-rate."""
    group = parser.add_argument_group(
        "log reader", "how the log file is read; the format is described in "
                      "docs/log-format.md")
    group.add_argument(
        "--column", type=_mapping, action="append", default=[], metavar="NAME=COLUMN",
        help="read the file's column COLUMN as NAME (time_s, voltage_v, force_n for a "
             "hammer's force, or tip_accel_m_s2), "
             "e.g. --column time_s=X_Value; a unit in the column name is used, as in "
             "accel_g or 'accel (g)' (repeatable)")
    group.add_argument(
        "--ignore-column", type=_column_name, action="append", default=[], metavar="COLUMN",
        help="leave the file's column COLUMN out, e.g. a temperature or a sample index "
             "(repeatable)")
    group.add_argument(
        "--separator", type=_separator, metavar="SEP",
        help="field separator: one character, tab, comma, semicolon or whitespace "
             "(default: detected from the header line)")
    group.add_argument("--decimal", choices=(".", ","),
                       help="decimal mark (default: detected from the first data line)")
    group.add_argument(
        "--accel-unit", choices=("g", "m/s2", "m/s^2"),
        help="acceleration unit of the file (default: from the column name or the "
             "accel_unit header line, else m/s^2, which is then noted)")
    group.add_argument(
        "--time-unit", choices=tuple(TIME_UNITS),
        help="unit of the time column (default: from its name, e.g. time_ms, else seconds, "
             "which is then noted)")
    group.add_argument(
        "--sample-rate", type=positive_float, metavar="HZ",
        help="sample rate in Hz, for a log without a time column (with one, it must agree)")


def column_mapping(args: argparse.Namespace, where: str = "") -> dict[str, str]:
    """The ``--column NAME=COLUMN`` options as a mapping; a NAME given twice is refused
    (a LogFormatError starting with ``where``)."""
    columns: dict[str, str] = {}
    for name, file_name in args.column:
        if name in columns:
            raise LogFormatError(f"{where}--column {name}=... given twice ({columns[name]} "
                                 f"and {file_name})")
        columns[name] = file_name
    return columns


def accel_unit_option(args: argparse.Namespace) -> str | None:
    """``--accel-unit`` as the reader spells it (``m/s2`` read as ``m/s^2``), or None."""
    return None if args.accel_unit is None else args.accel_unit.replace("m/s2", "m/s^2")


def read_log_from_args(path: str | Path, args: argparse.Namespace) -> Log:
    """Read the log at ``path`` with the options of :func:`add_reader_arguments`.

    Parameters
    ----------
    path : str or Path
        The log file.
    args : argparse.Namespace
        The parsed options (``column``, ``ignore_column``, ``separator``, ``decimal``,
        ``accel_unit``, ``time_unit``, ``sample_rate``).

    Returns
    -------
    Log
        As :func:`flexarm.identify.records.read_log` returns it; its ``notes`` are left to
        the caller.

    Raises
    ------
    LogFormatError
        For a NAME given twice in ``--column``, and everything ``read_log`` refuses.
    """
    columns = column_mapping(args, f"{path}: ")
    return read_log(path, columns=columns or None, ignore_columns=tuple(args.ignore_column),
                    separator=args.separator, decimal=args.decimal,
                    accel_unit=accel_unit_option(args),
                    time_unit=args.time_unit, sample_rate_hz=args.sample_rate)


def check_distinct_records(paths: list[Path]) -> None:
    """Refuse a record whose content is that of another one given (a copy or a hard link):
    averaged as two, it would make the intervals too narrow by sqrt(2)."""
    from flexarm.tools import check_input_file, file_digest

    digests: dict[str, Path] = {}
    for path in paths:
        check_input_file(path)  # a FIFO or a device is never opened
        try:
            digest = file_digest(path)
        except OSError:
            continue  # the reader names the problem
        if digest in digests:
            raise LogFormatError(f"{path}: the same record as {digests[digest]} (identical "
                                 "content: a copy or a link); averaging it twice would narrow "
                                 "the intervals as if it were a second record")
        digests[digest] = path


def frf_files(paths: list[Path]) -> bool:
    """Whether the files hold measured FRFs (all of them) rather than time records (none);
    a mixture is refused."""
    from flexarm.identify.records import is_frf_file

    kinds = [is_frf_file(path) for path in paths]
    if any(kinds) and not all(kinds):
        frf, record = (next(p for p, k in zip(paths, kinds, strict=True) if k is want)
                       for want in (True, False))
        raise LogFormatError(f"{record}: a time record given with the measured FRFs of {frf}: "
                             "identify takes either records or FRFs")
    return all(kinds)


def record_paths(paths: list[Path]) -> list[Path]:
    """The record files named on the command line, a folder standing for its measurement
    files (by suffix, sorted by name); a file named twice is refused."""
    from flexarm.identify.records import SUFFIXES

    found: list[Path] = []
    for path in paths:
        if path.is_dir():
            inside = sorted(p for p in path.iterdir()
                            if p.is_file() and p.suffix.lower() in SUFFIXES)
            if not inside:
                raise LogFormatError(f"{path}: folder holds no measurement file "
                                     f"({', '.join(sorted(SUFFIXES))})")
            found += inside
        else:
            found.append(path)
    seen: dict[Path, Path] = {}
    for path in found:
        key = path.resolve()
        if key in seen:
            raise LogFormatError(f"{path}: record given twice (also as {seen[key]})")
        seen[key] = path
    check_distinct_records(found)
    return found
