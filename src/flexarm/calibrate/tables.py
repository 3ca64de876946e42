"""Frequency tables: the identified frequencies a calibration fits, one row per frequency.

A table has the columns :data:`TABLE_COLUMNS`: the elbow angle [deg], the shoulder servo
gain [V/rad] (empty: a clamped shoulder), the model mode number (1-based; empty: unknown,
matched by the fit), the frequency [Hz] and its standard error [Hz]. It is read from a CSV
(:func:`read_frequency_table`), or made from identifications of logs
(:func:`frequency_table_from_identifications`, :func:`frequency_table_from_logs`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError, LogFormatError, ParameterError
from flexarm.tools import MAX_TABLE_FILE_BYTES, check_input_file, note_input

if TYPE_CHECKING:
    import pandas as pd
else:  # the command line reads TABLE_COLUMNS for its help: no pandas until a table is read
    pd = lazy_module("pandas")

__all__ = [
    "TABLE_COLUMNS",
    "frequency_table_from_identifications",
    "frequency_table_from_logs",
    "read_frequency_table",
]

#: Columns of a frequency table (CSV and DataFrame), in order.
TABLE_COLUMNS = ("theta2_deg", "kp_v_per_rad", "mode", "frequency_hz", "frequency_std_hz")

#: Highest mode number a frequency table may state (the model is built up to it; the beam
#: model is far past its validity long before).
MAX_MODE = 100
#: Smallest frequency_std_hz / frequency_hz accepted: no measurement knows a frequency to
#: better than 1e-9 relative, and a weight 1/sigma of 1e320 overflows the fit (1e-320 Hz was seen).
MIN_RELATIVE_SIGMA = 1e-9
#: Columns renamed since earlier versions (old -> new): refused with the new name.
RENAMED_COLUMNS = {"sigma_hz": "frequency_std_hz"}


def _renamed(columns, where: str) -> str | None:
    """The sentence refusing an old column name, or None."""
    for old, new in RENAMED_COLUMNS.items():
        if old in columns and new not in columns:
            return (f"{where}: column {old} is now called {new} (the standard error of the "
                    f"frequency [Hz]); rename it in the header")
    return None


def check_table(table: pd.DataFrame, source: str = "frequency table") -> pd.DataFrame:
    """The table's columns :data:`TABLE_COLUMNS` (and ``source``) in their types, checked.

    Parameters
    ----------
    table : pandas.DataFrame
        A frequency table (more columns are dropped).
    source : str
        What the table is, for the messages.

    Returns
    -------
    pandas.DataFrame
        A new frame: floats, ``mode`` as nullable Int64.

    Raises
    ------
    ParameterError
        A missing (or renamed) column, or a value out of range, naming the row.
    """
    renamed = _renamed(table.columns, source)
    if renamed:
        raise ParameterError(renamed)
    missing = [c for c in TABLE_COLUMNS if c not in table.columns]
    if missing:
        raise ParameterError(f"{source}: missing column(s) {', '.join(missing)} "
                             f"(expected {', '.join(TABLE_COLUMNS)})")
    out = pd.DataFrame({
        "theta2_deg": np.asarray(table["theta2_deg"], float),
        "kp_v_per_rad": np.asarray(table["kp_v_per_rad"], float),
        "mode": pd.array(table["mode"], dtype="Int64"),
        "frequency_hz": np.asarray(table["frequency_hz"], float),
        "frequency_std_hz": np.asarray(table["frequency_std_hz"], float),
    })
    if "source" in table.columns:
        out["source"] = list(table["source"])
    checks = (("theta2_deg", np.isfinite(out["theta2_deg"])),
              ("kp_v_per_rad", np.isnan(out["kp_v_per_rad"]) | (out["kp_v_per_rad"] > 0)),
              ("mode", out["mode"].isna().to_numpy()
               | ((out["mode"].fillna(1) >= 1) & (out["mode"].fillna(1) <= MAX_MODE)).to_numpy()),
              ("frequency_hz", np.isfinite(out["frequency_hz"]) & (out["frequency_hz"] > 0)),
              ("frequency_std_hz", np.isfinite(out["frequency_std_hz"])
               & (out["frequency_std_hz"] >= MIN_RELATIVE_SIGMA * out["frequency_hz"])))
    for column, ok in checks:
        bad = np.flatnonzero(~np.asarray(ok, bool))
        if bad.size:
            rule = {"theta2_deg": "finite", "kp_v_per_rad": "> 0 or empty",
                    "mode": f"from 1 to {MAX_MODE} or empty", "frequency_hz": "> 0",
                    "frequency_std_hz": f">= {MIN_RELATIVE_SIGMA:g} x frequency_hz"}[column]
            raise ParameterError(f"{source}: row {bad[0] + 1}: {column} = "
                                 f"{table[column].iloc[bad[0]]!r}: out of range (must be "
                                 f"{rule})")
    return out


def read_frequency_table(path: str | Path) -> pd.DataFrame:
    """Read a CSV of identified frequencies (columns :data:`TABLE_COLUMNS`).

    Parameters
    ----------
    path : str or Path
        CSV with a header row ``theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz`` (any
        order, more columns ignored; lines starting with ``#`` are comments).
        ``kp_v_per_rad`` empty for a clamped shoulder, ``mode`` empty when unknown,
        ``frequency_std_hz`` the standard error of the frequency.

    Returns
    -------
    pandas.DataFrame
        The five columns plus ``source`` (``path:line``).

    Raises
    ------
    LogFormatError
        The file is missing, has no such header, or a cell is not a number or out of range;
        the message names the file, line and column.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.calibrate import read_frequency_table
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = Path(tmp.name) / "frequencies.csv"
    >>> _ = path.write_text("# rig 2, accelerometer at the tip\\n"
    ...                     "theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\\n"
    ...                     "0,,1,0.1790,0.0002\\n"
    ...                     "0,,2,0.9250,0.0009\\n"
    ...                     "90,8.7,,0.6130,0.0006\\n")
    >>> table = read_frequency_table(path)
    >>> table.drop(columns="source")
       theta2_deg  kp_v_per_rad  mode  frequency_hz  frequency_std_hz
    0         0.0           NaN     1         0.179    0.0002
    1         0.0           NaN     2         0.925    0.0009
    2        90.0           8.7  <NA>         0.613    0.0006
    >>> table["source"].tolist()
    ['frequencies.csv:3', 'frequencies.csv:4', 'frequencies.csv:5']
    >>> _ = path.write_text("theta2_deg,kp_v_per_rad,mode,frequency_hz,frequency_std_hz\\n"
    ...                     "0,,1.5,0.179,0.0002\\n")
    >>> read_frequency_table(path)
    Traceback (most recent call last):
    ...
    flexarm.errors.LogFormatError: ...frequencies.csv:2: column mode: '1.5' must be a whole
    number from 1 to 100 or empty
    >>> tmp.cleanup()
    """
    path = Path(path)
    note_input(path)
    check_input_file(path, max_bytes=MAX_TABLE_FILE_BYTES)
    try:  # utf-8-sig: a table saved by a spreadsheet starts with a byte-order mark
        lines = path.read_text(encoding="utf-8-sig").splitlines()
    except FileNotFoundError:
        raise LogFormatError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LogFormatError(f"{path}: cannot read: {exc}") from None
    content = [(n, line) for n, line in enumerate(lines, 1)
               if line.strip() and not line.lstrip().startswith("#")]
    if not content:
        raise LogFormatError(f"{path}: empty (expected a header {','.join(TABLE_COLUMNS)})")
    header_line, header = content[0]
    names = [h.strip() for h in header.split(",")]
    renamed = _renamed(names, f"{path}:{header_line}")
    if renamed:
        raise LogFormatError(renamed)
    missing = [c for c in TABLE_COLUMNS if c not in names]
    if missing:
        raise LogFormatError(f"{path}:{header_line}: missing column(s) {', '.join(missing)} "
                             f"(expected {','.join(TABLE_COLUMNS)})")
    where = {c: names.index(c) for c in TABLE_COLUMNS}
    rows: dict[str, list] = {c: [] for c in (*TABLE_COLUMNS, "source")}
    for number, line in content[1:]:
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != len(names):
            raise LogFormatError(f"{path}:{number}: {len(cells)} cells, the header has "
                                 f"{len(names)}")
        for column in TABLE_COLUMNS:
            rows[column].append(_cell(path, number, column, cells[where[column]]))
        rows["source"].append(f"{path.name}:{number}")
    if not rows["source"]:
        raise LogFormatError(f"{path}: no rows after the header")
    return pd.DataFrame(rows).pipe(check_table, str(path))


def _cell(path: Path, line: int, column: str, text: str) -> float | None:
    if text == "" and column in ("kp_v_per_rad", "mode"):
        return math.nan if column == "kp_v_per_rad" else None
    try:
        value = float(text)
    except ValueError:
        raise LogFormatError(f"{path}:{line}: column {column}: {text!r} is not a number") \
            from None
    ok = {"theta2_deg": math.isfinite(value),
          "kp_v_per_rad": math.isfinite(value) and value > 0,
          "mode": math.isfinite(value) and 1 <= value <= MAX_MODE and value == round(value),
          "frequency_hz": math.isfinite(value) and value > 0,
          "frequency_std_hz": math.isfinite(value) and value > 0}[column]
    if not ok:
        rule = {"mode": f"a whole number from 1 to {MAX_MODE} or empty",
                "kp_v_per_rad": "a positive gain or empty (clamped shoulder)",
                "theta2_deg": "finite"}.get(column, "positive")
        raise LogFormatError(f"{path}:{line}: column {column}: {text!r} must be {rule}")
    return int(value) if column == "mode" else value


def frequency_table_from_identifications(
        identifications: Iterable[Any], kp: Sequence[float | None] | None = None,
        theta2_deg: Sequence[float] | None = None) -> pd.DataFrame:
    """A frequency table from :class:`flexarm.identify.Identification` results.

    Parameters
    ----------
    identifications : iterable of Identification
        One per log; each fitted resonance becomes a row with its standard error
        ``frequency_std_hz`` and no mode number (the identifier numbers resonances by
        frequency, which need not be the model's numbering; :func:`calibrate` matches them).
    kp : sequence of float or None, optional
        Shoulder servo gain of each identification [V/rad]; None for a clamped shoulder.
        Default: None for all.
    theta2_deg : sequence of float, optional
        Elbow angle of each [deg]; default each identification's ``theta2_deg``.

    Returns
    -------
    pandas.DataFrame
        The columns :data:`TABLE_COLUMNS` plus ``source`` (each identification's source).

    Raises
    ------
    IdentificationError
        An identification without an elbow angle, or without any fitted resonance.

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters, simulate_experiment
    >>> from flexarm.calibrate import frequency_table_from_identifications
    >>> from flexarm.identify import identify

    A 60 s virtual experiment at 30 deg (K_P = 8.7 V/rad, 100 Hz), identified at 0.098 Hz
    (the identifier's standard errors on such a record are about 1e-6 Hz):

    >>> data = simulate_experiment(default_parameters(), math.radians(30), duration_s=60.0,
    ...                            seed=1).data
    >>> ident = identify(data["voltage_v"], data["tip_accel_m_s2"], 100.0, resolution_hz=0.098,
    ...                  n_peaks=2, theta2_deg=30.0)
    >>> table = frequency_table_from_identifications([ident], kp=[8.7])
    >>> table[["theta2_deg", "kp_v_per_rad", "mode", "frequency_hz"]].round(3)
       theta2_deg  kp_v_per_rad  mode  frequency_hz
    0        30.0           8.7  <NA>         0.855
    1        30.0           8.7  <NA>         4.483
    >>> bool((table["frequency_std_hz"] < 1e-4).all())
    True
    """
    identifications = list(identifications)
    kp = [None] * len(identifications) if kp is None else list(kp)
    rows, dropped = [], []
    for i, ident in enumerate(identifications):
        name = ident.source or f"identification {i + 1}"
        angle = ident.theta2_deg if theta2_deg is None else theta2_deg[i]
        if angle is None:
            raise IdentificationError(f"{name}: no elbow_angle_deg (in the log header or given)")
        if not ident.fits:
            raise IdentificationError(f"{name}: no fitted resonance to calibrate on")
        for fit in ident.fits:
            if not (math.isfinite(fit.frequency_std_hz) and fit.frequency_std_hz > 0):
                # no interval (a fit ended on a bound of its search): a chi-square term needs
                # a standard error, and zero or an invented one would be a silent assumption
                dropped.append(f"{name}: the resonance at {fit.frequency_hz:.6g} Hz has no "
                               "standard error (its fit ended on a bound) and is left out")
                continue
            rows.append({"theta2_deg": float(angle),
                         "kp_v_per_rad": math.nan if kp[i] is None else float(kp[i]),
                         "mode": None, "frequency_hz": fit.frequency_hz,
                         "frequency_std_hz": fit.frequency_std_hz, "source": name})
    if not rows:
        raise IdentificationError("; ".join(dropped) or "no fitted resonance to calibrate on")
    table = check_table(pd.DataFrame(rows), "identifications")
    table.attrs["notes"] = dropped  # said in the calibration's notes
    return table


def frequency_table_from_logs(logs: Iterable[Any], *, resolution_hz: float = 0.049,
                              n_peaks: int = 3,
                              progress: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Identify each log (:func:`flexarm.identify.identify_log`) and tabulate the fits.

    Parameters
    ----------
    logs : iterable of path or flexarm.identify.records.Log
        The logs; the elbow angle (``elbow_angle_deg``) and the shoulder gain
        (``kp_v_per_rad``; absent: clamped shoulder) come from each header.
    resolution_hz : float
        Resolution of the estimate the peaks are picked from [Hz].
    n_peaks : int
        Resonances to identify per log.
    progress : callable, optional
        Called with one line of text per log.

    Returns
    -------
    pandas.DataFrame
        As :func:`frequency_table_from_identifications`: one row per fitted resonance, no
        mode number.

    Examples
    --------
    >>> import math, tempfile
    >>> from pathlib import Path
    >>> from flexarm import default_parameters, simulate_experiment
    >>> from flexarm.calibrate import frequency_table_from_logs
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = simulate_experiment(default_parameters(), math.radians(30), duration_s=60.0,
    ...                            seed=1).to_log(Path(tmp.name) / "log30.csv")
    >>> table = frequency_table_from_logs([path], resolution_hz=0.098, n_peaks=2,
    ...                                   progress=print)
    identified ...log30.csv: 0.855..., 4.48... Hz
    >>> table[["theta2_deg", "kp_v_per_rad", "frequency_hz"]].round(3)
       theta2_deg  kp_v_per_rad  frequency_hz
    0        30.0           8.7         0.855
    1        30.0           8.7         4.483
    >>> tmp.cleanup()
    """
    from flexarm.identify import identify_log
    from flexarm.identify.records import read_log

    idents, gains = [], []
    for item in logs:
        log = item if hasattr(item, "metadata") else read_log(item)
        ident = identify_log(log, resolution_hz=resolution_hz, n_peaks=n_peaks)
        gain = log.metadata.get("kp_v_per_rad")
        idents.append(ident)
        gains.append(None if gain in (None, "", "none") else float(gain))
        if progress is not None:
            progress(f"identified {ident.source or 'log'}: "
                     + ", ".join(f"{f.frequency_hz:.4f}" for f in ident.fits) + " Hz")
    return frequency_table_from_identifications(idents, gains)
