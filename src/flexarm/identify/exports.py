"""Exports of an identification: the FRF as CSV and as Universal File Format data-set 58 (via
pyuff), the fitted mode shapes (residues at the sensors) as CSV.

UFF 58: two records are written, the FRF (function type 4, complex) and the coherence
(function type 6, real), both on the even frequency axis of the estimate [Hz]. Other
modal-analysis programs read them directly. Data-set 58 has no field for the number of
averages; ID line 3 states it (``n_averages 93``).

References
----------
.. [1] Universal File Format, data-set 58 "Function at nodal DOF" (SDRC/Siemens), as
   implemented by pyuff 2.5 (https://github.com/ladisk/pyuff).
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.errors import OutputError
from flexarm.formatting import plural
from flexarm.identify.records import FRF_CSV_COLUMNS as _FRF_CSV_COLUMNS
from flexarm.tools import atomic_path, atomic_write

if TYPE_CHECKING:
    from flexarm.identify.pipeline import Identification
    from flexarm.identify.spectra import FRF

__all__ = ["FRF_CSV_COLUMNS", "SHAPES_CSV_COLUMNS", "channel_unit", "uff_first_bin",
           "write_frf_csv", "write_shapes_csv", "write_uff58"]

#: Columns of :func:`write_frf_csv` (what :func:`flexarm.identify.records.read_frf` reads back).
FRF_CSV_COLUMNS = _FRF_CSV_COLUMNS
#: Columns of :func:`write_shapes_csv`.
SHAPES_CSV_COLUMNS = ("mode", "frequency_hz", "damping_ratio", "channel", "unit",
                      "residue_re", "residue_im", "residue_abs", "residue_phase_deg")

_FRF, _COHERENCE = 4, 6  # data-set 58 function types
_EVEN = 1  # abscissa spacing: even
# Specific data types of data-set 58: 0 unknown, 1 general, 12 acceleration, 13 excitation
# force, 18 frequency.
_SPEC_GENERAL, _SPEC_FREQUENCY, _SPEC_ACCELERATION, _SPEC_FORCE, _SPEC_UNKNOWN = 1, 18, 12, 13, 0
_KNOWN_UNITS = {"voltage_v": "V", "force_n": "N", "tip_accel_m_s2": "m/s^2"}


def channel_unit(name: str, default: str) -> str:
    """The unit of a channel from its name: ``voltage_v`` is V, ``tip_accel_m_s2`` m/s^2, a
    file column such as ``Force (N)`` or ``force [N]`` its bracketed unit, else ``default``.

    Parameters
    ----------
    name : str
        Channel name (canonical or the file's column).
    default : str
        Unit when the name states none.

    Returns
    -------
    str
        The unit.

    Examples
    --------
    >>> channel_unit("Force (N)", "V"), channel_unit("tip_accel_m_s2", "-"), channel_unit("x", "V")
    ('N', 'm/s^2', 'V')
    """
    if name in _KNOWN_UNITS:
        return _KNOWN_UNITS[name]
    match = re.search(r"[\(\[]\s*([^\)\]]+?)\s*[\)\]]\s*$", name)
    return match.group(1) if match else default


def uff_first_bin(estimate: FRF) -> int:
    """Index of the first bin that :func:`write_uff58` writes: the first where H and the
    coherence are both finite numbers.

    Data-set 58 has no mark for a value that is not known, and a 0 written in its place
    would be read as a measured zero. The bins below the first finite one (the 0 Hz bin of a
    mean-free record, where there is no input power and H is undefined) are left out: the
    file's abscissa starts above them. A non-finite bin above that is not left out
    silently: the export is refused.

    Parameters
    ----------
    estimate : flexarm.identify.FRF
        The estimate to export.

    Returns
    -------
    int
        Index of the first written bin (``abscissa_min`` is its frequency [Hz]).

    Raises
    ------
    OutputError
        No finite bin, or a non-finite bin after the first finite one (named by frequency).

    Examples
    --------
    >>> import dataclasses
    >>> import numpy as np
    >>> from flexarm.identify import frf_estimate
    >>> u = np.random.default_rng(0).standard_normal(4096)
    >>> est = frf_estimate(u, 2 * u, 100.0, nperseg=256)
    >>> gap = est.frf.copy(); gap[0] = np.nan
    >>> uff_first_bin(est), uff_first_bin(dataclasses.replace(est, frf=gap))
    (0, 1)
    """
    frf, coherence = estimate.siso()
    finite = np.isfinite(frf) & np.isfinite(coherence)
    if not finite.any():
        raise OutputError("UFF 58: no bin of the FRF and coherence is a finite number")
    first = int(np.argmax(finite))
    gaps = np.flatnonzero(~finite[first:])
    if gaps.size:
        f = float(estimate.frequency_hz[first + gaps[0]])
        raise OutputError(f"UFF 58: H or the coherence is not a finite number at {f:.6g} Hz "
                          f"({plural(gaps.size, 'bin')} above {estimate.frequency_hz[first]:.6g}"
                          " Hz); data-set 58 cannot mark a value as unknown, so it is not "
                          "written")
    return first


def write_uff58(estimate: FRF, path: str | Path, *, input_name: str = "voltage_v",
                output_name: str = "tip_accel_m_s2", title: str = "flexarm identify",
                binary: bool = False) -> Path:
    """Write the FRF and coherence of ``estimate`` to ``path`` as UFF data-set 58.

    Both records have an even abscissa (``abscissa_min`` the first written bin,
    ``abscissa_inc`` the bin width [Hz]): bins where H or the coherence is not a finite
    number are not written as numbers they are not (:func:`uff_first_bin`: the 0 Hz bin,
    where H is undefined, is left out; any other is refused). The FRF's ordinate unit is that
    of the output (m/s^2: the reader converts g) and its denominator unit that of the input
    (V, or the unit a mapped column states, e.g. N).

    Parameters
    ----------
    estimate : flexarm.identify.FRF
        The estimate to export.
    path : str or Path
        Output UFF file, written atomically.
    input_name, output_name : str
        Channel names for the ID lines and the units.
    title : str
        First ID line.
    binary : bool, optional
        Data-set 58b (binary) instead of ASCII 58.

    Returns
    -------
    Path
        ``path``, holding the FRF and the coherence records.

    Raises
    ------
    OutputError
        A non-finite bin above the first finite one (see :func:`uff_first_bin`).

    Examples
    --------
    >>> import numpy as np, pyuff, tempfile, pathlib
    >>> from flexarm.identify import frf_estimate
    >>> u = np.random.default_rng(0).standard_normal(4096)
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> path = write_uff58(frf_estimate(u, 2 * u, 100.0, nperseg=256), folder / "frf.uff")
    >>> [record["func_type"] for record in pyuff.UFF(str(path)).read_sets()]
    [4, 6]
    """
    import pyuff  # on first use: start-up time

    first = uff_first_bin(estimate)
    frf, coherence = estimate.siso()
    frequency_hz = np.asarray(estimate.frequency_hz, dtype=float)[first:]
    input_unit = channel_unit(input_name, "V")
    output_unit = channel_unit(output_name, "m/s^2")
    common = dict(
        binary=int(binary), id1=title[:80],
        id3=f"{estimate.estimator} {estimate.resolution_hz:.6g} Hz, "
            f"n_averages {estimate.n_averages}, "
            f"{plural(estimate.n_records, 'record')}"[:80],
        id4=f"input {input_name} [{input_unit}]"[:80],
        id5=f"output {output_name} [{output_unit}]"[:80],
        rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1, abscissa_spec_data_type=_SPEC_FREQUENCY,
        abscissa_axis_units_lab="Hz", abscissa_spacing=_EVEN, abscissa_min=float(frequency_hz[0]),
        abscissa_inc=float(estimate.resolution_hz), num_pts=frequency_hz.size, x=frequency_hz)
    records = [
        pyuff.prepare_58(func_type=_FRF, id2=f"{estimate.estimator} FRF",
                         ordinate_spec_data_type=_SPEC_ACCELERATION,
                         ordinate_axis_units_lab=output_unit[:20],
                         orddenom_spec_data_type=(_SPEC_FORCE if input_unit == "N"
                                                  else _SPEC_GENERAL),
                         orddenom_axis_units_lab=input_unit[:20],
                         data=np.asarray(frf, dtype=complex)[first:],
                         **common),
        pyuff.prepare_58(func_type=_COHERENCE, id2="coherence",
                         ordinate_spec_data_type=_SPEC_UNKNOWN,
                         ordinate_axis_units_lab="-",
                         orddenom_spec_data_type=_SPEC_UNKNOWN, orddenom_axis_units_lab="-",
                         data=np.asarray(coherence, dtype=float)[first:],
                         **common),
    ]
    # The axis labels (not the units) carry the channel names; prepare_58 has no argument
    # for them, so they are set on its dictionary.
    records[0].update(ordinate_axis_lab=output_name[:20], orddenom_axis_lab=input_name[:20])
    path = Path(path)
    with atomic_path(path) as tmp:
        pyuff.UFF(str(tmp)).write_sets(records, mode="overwrite")
    return path


def write_frf_csv(estimate: FRF, path: str | Path) -> Path:
    """Write the FRF of ``estimate`` as CSV, one row per frequency bin.

    Columns (:data:`FRF_CSV_COLUMNS`): ``frequency_hz`` [Hz]; ``re``, ``im``, ``abs`` of H
    [output unit / input unit]; ``phase_deg`` (wrapped, (-180, 180]) [deg]; ``coherence``
    [-]; ``n_averages``, the number of segments averaged (the same on every row). Numbers
    are written with ``repr``, so they read back exactly; a bin where H is not defined
    (no input power) reads ``nan``.

    Parameters
    ----------
    estimate : flexarm.identify.FRF
        The estimate to export.
    path : str or Path
        Output CSV file, written atomically.

    Returns
    -------
    Path
        ``path``, one row per frequency bin.

    Examples
    --------
    >>> import numpy as np, pandas as pd, tempfile, pathlib
    >>> from flexarm.identify import frf_estimate
    >>> u = np.random.default_rng(0).standard_normal(4096)
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> path = write_frf_csv(frf_estimate(u, 2 * u, 100.0, nperseg=256), folder / "frf.csv")
    >>> table = pd.read_csv(path)
    >>> float(table["abs"].iloc[5]), int(table["n_averages"].iloc[0])
    (2.0, 31)
    """
    frequency_hz = np.asarray(estimate.frequency_hz, dtype=float)
    frf, coherence = estimate.siso()
    phase_deg = np.degrees(np.angle(frf))
    path = Path(path)
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(FRF_CSV_COLUMNS)
        for f, h, phase, coh in zip(frequency_hz.tolist(), frf.tolist(), phase_deg.tolist(),
                                    coherence.tolist(), strict=True):
            writer.writerow([repr(f), repr(h.real), repr(h.imag), repr(abs(h)), repr(phase),
                             repr(coh), estimate.n_averages])
    return path


def write_shapes_csv(identification: Identification, path: str | Path) -> Path:
    """Write the fitted modes' residues at each response channel (the mode shape at the
    sensors, up to a scale) as CSV, one row per mode and channel.

    Columns (:data:`SHAPES_CSV_COLUMNS`): ``mode`` (1, 2, ...), ``frequency_hz`` [Hz],
    ``damping_ratio`` [-], ``channel`` (its name), ``unit`` (of the residue: output unit per
    input unit times rad/s), ``residue_re``, ``residue_im``, ``residue_abs``,
    ``residue_phase_deg`` [deg]. With one response channel each mode has one row: its
    residue, the shape's single entry.

    Parameters
    ----------
    identification : flexarm.identify.Identification
        A result with fits.
    path : str or Path
        Output CSV file (written to a temporary name, then moved into place).

    Returns
    -------
    Path
        ``path``, one row per mode and channel.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from scipy import signal
    >>> from flexarm.identify import identify
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(40_000)
    >>> z = np.exp(2 * np.pi * 5.0 * (-0.02 + 1j * np.sqrt(1 - 0.02**2)) / 100.0)
    >>> y = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    >>> result = identify(u, y, 100.0, n_peaks=1, band=(1.0, 20.0))
    >>> path = write_shapes_csv(result, pathlib.Path(tempfile.mkdtemp()) / "shapes.csv")
    >>> path.read_text().splitlines()[0].split(",")[:4]
    ['mode', 'frequency_hz', 'damping_ratio', 'channel']
    """
    output = identification.output_name
    unit = (f"({channel_unit(output, 'm/s^2')})*rad/s/"
            f"{channel_unit(identification.input_name, 'V')}")
    path = Path(path)
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(SHAPES_CSV_COLUMNS)
        for mode, fit in enumerate(identification.fits, start=1):
            residue = complex(fit.residue)
            writer.writerow([mode, repr(fit.frequency_hz), repr(fit.damping_ratio), output,
                             unit, repr(residue.real), repr(residue.imag), repr(abs(residue)),
                             repr(float(np.degrees(np.angle(residue))))])
    return path
