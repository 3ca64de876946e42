"""The measurement log: writing and reading the CSV format of MODEL.md.

A log is CSV with optional ``# key: value`` comment lines, one header row and one row per
sample::

    # elbow_angle_deg: 45
    # sample_rate_hz: 100
    time_s,voltage_v,tip_accel_m_s2
    0.00,0.8131,-0.00172

The writer produces exactly that (floats with round-trip precision, atomically). The reader
also accepts what real rigs write: other column names, ``;`` or tab separators, decimal
commas, acceleration in g, no time column but a sample rate. Anything it cannot read as a
uniformly sampled record raises :class:`flexarm.errors.LogFormatError` with one line naming
the file, the line (1-based, comment lines counted) or column, and what is wrong.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from flexarm.errors import LogFormatError
from flexarm.tools import atomic_write

__all__ = ["COLUMNS", "write_log", "write_log_frame"]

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


def write_log(path: str | Path, time_s, voltage_v, tip_accel_m_s2,
              metadata: Mapping[str, object] | None = None) -> Path:
    """Write a log in the format of MODEL.md, atomically.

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
    lines = _metadata_lines(metadata or {}, path)
    with atomic_write(path) as handle:
        handle.writelines(lines)
        # No float_format: pandas writes repr(), the shortest string that round-trips float64.
        frame.loc[:, list(COLUMNS)].to_csv(handle, index=False, lineterminator="\n")
    return path
