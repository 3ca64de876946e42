"""Files of measured FRFs: UFF data-set 58 FRFs (function type 4, with their coherences,
type 6) and the FRF CSV layout that ``flexarm identify --frf-csv`` writes
(:data:`FRF_CSV_COLUMNS`), read into one :class:`~flexarm.identify.spectra.FRF`; and
:func:`is_frf_file`, which tells such a file from a file of time records.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.errors import LogFormatError
from flexarm.identify.records.daq import (
    SUFFIXES,
    UFF_COHERENCE,
    UFF_FRF,
    UFF_TIME_RESPONSE,
    open_record,
    read_uff_sets,
)
from flexarm.identify.records.messages import show

if TYPE_CHECKING:
    from flexarm.identify.spectra import FRF

__all__ = ["FRF_CSV_COLUMNS", "is_frf_file", "read_frf"]

#: Columns of an FRF CSV file, as ``flexarm identify --frf-csv`` writes it.
FRF_CSV_COLUMNS = ("frequency_hz", "re", "im", "abs", "phase_deg", "coherence", "n_averages")
# |H| and the phase stated beside re, im must agree with them to this (relative; repr
# round-trips exactly, a spreadsheet's 15 digits too).
_FRF_CSV_AGREEMENT = 1e-9


def _csv_header(path: Path) -> list[str] | None:
    """The header row of a CSV file (after ``#`` lines), or None for an empty file."""
    with open(path, encoding="utf-8-sig", errors="replace") as handle:
        for line in handle:
            if line.strip() and not line.lstrip().startswith("#"):
                return [c.strip() for c in line.strip().split(",")]
    return None


def is_frf_file(path: str | Path) -> bool:
    """Whether ``path`` holds measured FRFs rather than time records.

    A UFF file whose data-sets 58 are FRFs (function type 4, with coherences, type 6, beside
    them), or a CSV file whose header is that of ``flexarm identify --frf-csv``
    (:data:`FRF_CSV_COLUMNS`). Other files (and other suffixes) are not.

    Parameters
    ----------
    path : str or Path
        A measurement file.

    Returns
    -------
    bool

    Raises
    ------
    LogFormatError
        A UFF file that mixes FRFs and time responses, or that pyuff cannot read.

    Examples
    --------
    >>> is_frf_file("record.tdms")
    False
    """
    path = Path(path)
    kind = SUFFIXES.get(path.suffix.lower())
    if not path.is_file() or kind not in ("uff", "csv"):
        return False
    if kind == "csv":
        return tuple(_csv_header(path) or ()) == FRF_CSV_COLUMNS
    types = {d.get("func_type") for d in read_uff_sets(path) if d.get("type") == 58}
    if UFF_FRF not in types:
        return False
    if UFF_TIME_RESPONSE in types:
        raise LogFormatError(f"{path}: holds both FRFs (function type 4) and time responses "
                             "(1): one file is either records or FRFs")
    return True


def _uff_frfs(path: Path) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray, str | None,
                                         int | None]]:
    """(name, frequency_hz, frf, coherence, unit, n_averages) of each FRF data-set of a UFF
    file; a coherence data-set (type 6) pairs with the FRF of the same response and
    reference DOF."""
    def dof(d):
        return tuple(d.get(k) for k in ("rsp_node", "rsp_dir", "ref_node", "ref_dir",
                                        "load_case_id"))

    def axis(number, d, name):
        values = np.asarray(d["data"])
        if values.size != d.get("num_pts"):
            raise LogFormatError(f"{path}: data-set {number} {show(name)} has "
                                 f"{values.size} values, its header declares "
                                 f"{d.get('num_pts')} (truncated?)")
        x = np.asarray(d.get("x"), dtype=float).ravel()
        if x.size != values.size or np.any(np.diff(x) <= 0) or not np.all(np.isfinite(x)):
            raise LogFormatError(f"{path}: data-set {number} {show(name)}: its "
                                 "frequencies are not increasing finite numbers")
        if d.get("abscissa_spec_data_type") not in (None, 0, 18):
            raise LogFormatError(f"{path}: data-set {number} {show(name)}: abscissa "
                                 f"type {d.get('abscissa_spec_data_type')}, not a frequency "
                                 "(18)")
        return x, values

    found, coherences = [], {}
    for number, d in enumerate(read_uff_sets(path), start=1):
        if d.get("type") != 58:
            continue
        name = str(d.get("id1", "")).strip() or f"data-set {number}"
        if d.get("func_type") == UFF_COHERENCE:
            x, values = axis(number, d, name)
            coherences[dof(d)] = (x, np.real(values).astype(float))
        elif d.get("func_type") == UFF_FRF:
            x, values = axis(number, d, name)
            if not np.iscomplexobj(values):
                raise LogFormatError(f"{path}: data-set {number} {show(name)}: an FRF "
                                     "must be complex (ordinate data type 5 or 6)")
            top = str(d.get("ordinate_axis_units_lab", "")).strip()
            bottom = str(d.get("orddenom_axis_units_lab", "")).strip()
            unit = (f"{top}/{bottom}" if top and bottom and "NONE" not in (top, bottom)
                    else None)
            match = re.search(r"n_averages\s+(\d+)", " ".join(
                str(d.get(k, "")) for k in ("id2", "id3", "id4", "id5")))
            found.append((name, x, values.astype(complex), dof(d), unit,
                          int(match.group(1)) if match else None))
        else:
            raise LogFormatError(f"{path}: data-set {number} {show(name)} has function "
                                 f"type {d.get('func_type')}; a file of FRFs holds FRFs (4) "
                                 "and coherences (6)")
    if not found:
        raise LogFormatError(f"{path}: no FRF (data-set 58, function type 4) in the file")
    result = []
    for name, x, values, key, unit, n_avg in found:
        coherence = np.full(x.size, np.nan)
        if key in coherences:
            cx, cv = coherences[key]
            if cx.size != x.size or not np.allclose(cx, x, rtol=1e-9, atol=0):
                raise LogFormatError(f"{path}: the coherence of {show(name)} is on other "
                                     "frequencies than the FRF")
            coherence = cv
        result.append((name, x, values, coherence, unit, n_avg))
    return result


def _csv_frf(path: Path):
    """(name, frequency_hz, frf, coherence, unit, n_averages) of an FRF CSV file."""
    import pandas as pd

    try:
        table = pd.read_csv(path, comment="#", dtype=float, skip_blank_lines=True)
    except (ValueError, pd.errors.ParserError) as exc:
        detail = " ".join(str(exc).split())[:160]
        raise LogFormatError(f"{path}: not a readable FRF CSV file ({detail})") from None
    if tuple(table.columns) != FRF_CSV_COLUMNS:
        raise LogFormatError(f"{path}: columns {', '.join(table.columns)}; an FRF CSV file has "
                             f"{', '.join(FRF_CSV_COLUMNS)}")
    if table.empty:
        raise LogFormatError(f"{path}: no rows")
    f = table["frequency_hz"].to_numpy()
    h = table["re"].to_numpy() + 1j * table["im"].to_numpy()
    first_row = 2  # 1-based line of the first row when there are no comment lines
    with open(path, encoding="utf-8-sig", errors="replace") as handle:
        for line in handle:
            if line.strip() and not line.lstrip().startswith("#"):
                break
            first_row += 1
    if not np.all(np.isfinite(f)) or np.any(np.diff(f) <= 0):
        bad = int(np.argmax(~np.isfinite(f) | np.r_[False, np.diff(f) <= 0]))
        raise LogFormatError(f"{path}: line {first_row + bad}: frequency_hz "
                             f"{float(table['frequency_hz'].iloc[bad])!r} is not above the "
                             "previous row's finite frequency")
    stated = table["abs"].to_numpy()
    known = np.isfinite(h)
    with np.errstate(invalid="ignore"):
        off = known & ~(np.abs(np.abs(h) - stated) <= _FRF_CSV_AGREEMENT * np.abs(h) + 1e-300)
    if off.any():
        bad = int(np.argmax(off))
        raise LogFormatError(f"{path}: line {first_row + bad}: abs {float(stated[bad])!r} is "
                             f"not |re + i im| = {float(abs(h[bad]))!r}")
    averages = table["n_averages"].dropna().unique()
    if averages.size > 1:
        raise LogFormatError(f"{path}: n_averages differs between rows ({averages[0]:g}, "
                             f"{averages[1]:g}); one FRF has one number of averages")
    n_avg = int(averages[0]) if averages.size else None
    return (path.stem, f, h, table["coherence"].to_numpy(), None, n_avg)


def read_frf(*paths: str | Path, names: Sequence[str] | None = None) -> FRF:
    """Read measured FRFs (UFF data-set 58 FRFs, or FRF CSV files) into one FRF matrix.

    Every FRF is one channel (an output, of one input): the FRF data-sets of a UFF file in
    their order, named by their ``id1`` line, each paired with the coherence data-set
    (function type 6) of the same response and reference DOF when there is one; an FRF CSV
    file (the layout of ``flexarm identify --frf-csv``: :data:`FRF_CSV_COLUMNS`) is one
    channel named by its file name. Several files are read one after the other, their
    channels joined. All channels must share one frequency axis.

    Parameters
    ----------
    *paths : str or Path
        ``.uff``/``.unv`` or ``.csv`` files.
    names : sequence of str, optional
        Channel names instead of the files' (one per FRF).

    Returns
    -------
    flexarm.identify.FRF
        ``frf`` of shape (n_freq, n_channels, 1); ``coherence`` NaN where the file gives none
        (not known); ``n_averages`` as stated (the CSV column, or ``n_averages N`` on an ID
        line of the UFF), None if not stated or not the same in all channels;
        ``resolution_hz`` the median spacing; ``output_names``, ``unit`` (``"m/s^2/N"``
        from the UFF axis units) and ``source``. No spectra (see the class notes).

    Raises
    ------
    LogFormatError
        One line naming the file: not UFF or CSV, no FRF, a time response among the FRFs,
        frequencies not increasing or differing between channels, a CSV row whose ``abs``
        disagrees with its ``re``, ``im``.

    Examples
    --------
    >>> import tempfile
    >>> import pyuff
    >>> path = Path(tempfile.mkdtemp()) / "frf.uff"
    >>> f = np.arange(1.0, 101.0)
    >>> s = 2 * np.pi * 40.0 * (-0.01 + 1j)                  # a 40 Hz mode, 1 % damping
    >>> h = -(2 * np.pi * f) ** 2 / ((2j * np.pi * f - s) * (2j * np.pi * f - np.conj(s)))
    >>> sets = [pyuff.prepare_58(
    ...     func_type=4, id1=name, rsp_node=k, rsp_dir=3, ref_node=1, ref_dir=3,
    ...     ord_data_type=6, num_pts=f.size, abscissa_spacing=1, abscissa_min=1.0,
    ...     abscissa_inc=1.0, abscissa_spec_data_type=18, ordinate_spec_data_type=12,
    ...     ordinate_axis_units_lab="m/s^2", orddenom_spec_data_type=13,
    ...     orddenom_axis_units_lab="N", data=k * h, x=f)
    ...     for k, name in ((1, "tip"), (2, "root"))]
    >>> pyuff.UFF(str(path)).write_sets(sets, mode="add")
    >>> frf = read_frf(path)
    >>> frf.frf.shape, frf.output_names, frf.unit
    ((100, 2, 1), ('tip', 'root'), 'm/s^2/N')
    """
    from flexarm.identify.spectra import FRF

    if not paths:
        raise LogFormatError("read_frf: no file given")
    channels, sources = [], []
    for path in paths:
        path = open_record(path)
        kind = SUFFIXES.get(path.suffix.lower())
        if kind == "uff":
            channels += [(path, *c) for c in _uff_frfs(path)]
        elif kind == "csv":
            channels.append((path, *_csv_frf(path)))
        else:
            raise LogFormatError(f"{path}: FRFs are read from UFF (.uff, .unv) or FRF CSV "
                                 f"(.csv) files, not {path.suffix or 'a file without suffix'}")
        sources.append(str(path))
    first_path, first_name, f = channels[0][0], channels[0][1], channels[0][2]
    for path, name, x, *_ in channels[1:]:
        if x.size != f.size or not np.allclose(x, f, rtol=1e-9, atol=1e-12 * abs(f[-1])):
            raise LogFormatError(f"{path}: FRF {show(name)} is on other frequencies "
                                 f"({x.size} from {x[0]:.6g} Hz) than {show(first_name)} "
                                 f"of {first_path} ({f.size} from {f[0]:.6g} Hz): the FRFs "
                                 "of one identification share one frequency axis")
    if names is not None and len(names) != len(channels):
        raise LogFormatError(f"names: {len(names)} given for {len(channels)} FRFs")
    units = {c[5] for c in channels}
    averages = {c[6] for c in channels}
    return FRF(
        frequency_hz=f, frf=np.stack([c[3] for c in channels], axis=1)[:, :, None],
        coherence=np.stack([c[4] for c in channels], axis=1),
        n_averages=averages.pop() if len(averages) == 1 else None,
        resolution_hz=float(np.median(np.diff(f))) if f.size > 1 else math.nan,
        output_names=tuple(names) if names is not None else tuple(c[1] for c in channels),
        input_names=("input",), unit=units.pop() if len(units) == 1 else None,
        source=", ".join(sources))
