"""Disk and memory budgeting of a simulated record: refuse up front what would not fit.

A request is sized before anything is built: its sample count (refused past 2^53 internal
samples, where the sample index stops being exact in float64), the bytes of its CSV log against
the free space of the log's folder (:func:`estimate_log_bytes`, :func:`check_log_fits`), or the
bytes of an in-memory record against the machine's memory.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path

from flexarm.errors import ModelError, OutputError

__all__ = ["check_log_fits", "estimate_log_bytes"]


#: Most internal-rate samples a request may ask for: beyond 2^53 the sample index is no
#: longer exact in float64 (and the run would take millennia).
_MAX_INTERNAL_SAMPLES = 2**53

#: Bytes per value of the voltage and acceleration columns assumed by the size estimate: a
#: sign, "0.", leading zeros and the up to 17 significant digits of a round-trip repr
#: (measured on simulated logs: 18 to 20 on average).
_BYTES_PER_SIGNAL_VALUE = 22

#: Bytes an in-memory record holds per sample and column: a float64, and once more while the
#: DataFrame is built from the columns.
_MEMORY_BYTES_PER_VALUE = 16


def _size(n_bytes: float) -> str:
    """``n_bytes`` in binary units, three significant digits (``745 GiB``)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n_bytes) < 1024 or unit == "PiB":
            return f"{n_bytes:.3g} {unit}"
        n_bytes /= 1024
    raise AssertionError("unreachable")


def sample_count(duration_s: float, sample_rate_hz: float, factor: int) -> int:
    """Logging samples of the request, refused when none or absurdly many."""
    samples = duration_s * sample_rate_hz
    if not math.isfinite(samples) or samples * factor > _MAX_INTERNAL_SAMPLES:
        raise ModelError(f"duration_s = {duration_s:g} at sample_rate_hz = {sample_rate_hz:g}: "
                         f"{samples:.3g} samples ({samples * factor:.3g} at the internal rate) "
                         f"are more than a record can hold (2^53 internal samples)")
    n_log = math.floor(samples + 1e-9)
    if n_log < 1:
        raise ModelError(f"duration_s = {duration_s:g}: shorter than one logging sample")
    return n_log


def estimate_log_bytes(n_samples: int, sample_rate_hz: float, *, n_signals: int = 2) -> int:
    """An estimate, on the high side, of the size of a simulated log of ``n_samples`` rows.

    Parameters
    ----------
    n_samples : int
        Rows of the log.
    sample_rate_hz : float
        Logging rate [Hz] (the time column's widest value is
        (n_samples - 1) / sample_rate_hz).
    n_signals : int
        Columns besides the time: 2 (voltage and acceleration), 3 for a two-input log.

    Returns
    -------
    int
        Bytes: per row the width of the last time value, 22 bytes for each of the voltage
        and acceleration values (a round-trip ``repr``: measured 18 to 20 on average) and
        a separator or newline after each column; plus 2 KiB for the header.

    Examples
    --------
    >>> from flexarm.simulate import estimate_log_bytes

    An hour at 100 Hz: 360 000 rows of len("3599.99") = 7 bytes of time, 2 x 22 bytes of
    values and 3 separators, plus the 2 KiB allowed for the header:

    >>> estimate_log_bytes(360_000, 100.0)
    19442048
    >>> 360_000 * (len("3599.99") + 2 * 22 + 3) + 2048
    19442048
    """
    time_width = len(repr((n_samples - 1) / sample_rate_hz))
    return n_samples * (time_width + n_signals * (_BYTES_PER_SIGNAL_VALUE + 1) + 1) + 2048


def _existing_folder(path: Path) -> Path:
    folder = path.absolute().parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return folder


def check_log_fits(path: str | Path, n_samples: int, sample_rate_hz: float, *,
                   n_signals: int = 2) -> None:
    """Refuse a log that would not fit in the free space of its folder.

    Parameters
    ----------
    path : str or Path
        The log file to be written (its nearest existing folder is measured).
    n_samples : int
        Rows of the log.
    sample_rate_hz : float
        Its sample rate [Hz] (see :func:`estimate_log_bytes`).
    n_signals : int
        Columns besides the time (see :func:`estimate_log_bytes`).

    Raises
    ------
    OutputError
        The estimated size exceeds the free space; the message gives both figures.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.errors import OutputError
    >>> from flexarm.simulate import check_log_fits
    >>> tmp = tempfile.TemporaryDirectory()
    >>> check_log_fits(Path(tmp.name) / "log.csv", 60_000, 100.0)  # 10 minutes: fits
    >>> try:  # 10^15 rows (300 000 years at 100 Hz) fit on no disk
    ...     check_log_fits(Path(tmp.name) / "log.csv", 10**15, 100.0)
    ... except OutputError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    the log would take about 56 PiB (1000000000000000 rows of ~63 bytes) but ... free
    >>> tmp.cleanup()
    """
    path, n_log = Path(path), n_samples
    folder = _existing_folder(path)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return  # no figure to compare with: the write itself reports a full disk
    need = estimate_log_bytes(n_log, sample_rate_hz, n_signals=n_signals)
    if need > free:
        raise OutputError(f"{path}: the log would take about {_size(need)} ({n_log} rows of "
                          f"~{need // n_log} bytes) but {folder} has {_size(free)} free")


def check_memory_fits(duration_s: float, n_log: int, n_columns: int) -> None:
    """Refuse an in-memory record larger than the machine's memory."""
    need = n_log * n_columns * _MEMORY_BYTES_PER_VALUE
    try:
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return  # not a POSIX system that tells: numpy's MemoryError is the refusal there
    if need > total:
        raise ModelError(f"duration_s = {duration_s:g}: {n_log} samples need about "
                         f"{_size(need)} in memory, more than this machine's {_size(total)}; "
                         "simulate_experiment(..., out=FILE) streams them to a file instead")
