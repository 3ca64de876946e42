"""Export of an FRF estimate as Universal File Format data-set 58 (via pyuff).

Two records are written: the FRF (function type 4, complex) and the coherence (function type
6, real), both on the even frequency axis of the estimate [Hz]. Other modal-analysis programs
read them directly.

References
----------
.. [1] Universal File Format, data-set 58 "Function at nodal DOF" (SDRC/Siemens), as
   implemented by pyuff 2.5 (https://github.com/ladisk/pyuff).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.formatting import plural
from flexarm.tools import atomic_path

if TYPE_CHECKING:
    from flexarm.identify.spectra import FRFEstimate

__all__ = ["channel_unit", "write_uff58"]

_FRF, _COHERENCE = 4, 6  # data-set 58 function types
_EVEN = 1  # abscissa spacing: even
# Specific data types of data-set 58: 0 unknown, 1 general, 12 acceleration, 13 excitation
# force, 18 frequency.
_SPEC_GENERAL, _SPEC_FREQUENCY, _SPEC_ACCELERATION, _SPEC_FORCE, _SPEC_UNKNOWN = 1, 18, 12, 13, 0
_KNOWN_UNITS = {"voltage_v": "V", "tip_accel_m_s2": "m/s^2"}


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


def write_uff58(estimate: FRFEstimate, path: str | Path, *, input_name: str = "voltage_v",
                output_name: str = "tip_accel_m_s2", title: str = "flexarm identify",
                binary: bool = False) -> Path:
    """Write the FRF and coherence of ``estimate`` to ``path`` as UFF data-set 58.

    Both records have an even abscissa (``abscissa_min`` 0, ``abscissa_inc`` the bin width
    [Hz]); the FRF's ordinate unit is that of the output (m/s^2: the reader converts g) and
    its denominator unit that of the input (V, or the unit a mapped column states, e.g. N).

    Parameters
    ----------
    estimate : flexarm.identify.FRFEstimate
        The estimate to export.
    path : str or Path
        Output file, written atomically.
    input_name, output_name : str
        Channel names for the ID lines and the units.
    title : str
        First ID line.
    binary : bool, optional
        Data-set 58b (binary) instead of ASCII 58.

    Returns
    -------
    Path
        ``path``.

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

    frequency_hz = np.asarray(estimate.frequency_hz, dtype=float)
    input_unit = channel_unit(input_name, "V")
    output_unit = channel_unit(output_name, "m/s^2")
    common = dict(
        binary=int(binary), id1=title[:80],
        id3=f"{estimate.estimator} {estimate.resolution_hz:.6g} Hz, "
            f"{plural(estimate.n_segments, 'segment')}"[:80],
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
                         data=np.nan_to_num(np.asarray(estimate.frf, dtype=complex)),
                         **common),
        pyuff.prepare_58(func_type=_COHERENCE, id2="coherence",
                         ordinate_spec_data_type=_SPEC_UNKNOWN,
                         ordinate_axis_units_lab="-",
                         orddenom_spec_data_type=_SPEC_UNKNOWN, orddenom_axis_units_lab="-",
                         data=np.nan_to_num(np.asarray(estimate.coherence, dtype=float)),
                         **common),
    ]
    # The axis labels (not the units) carry the channel names; prepare_58 has no argument
    # for them, so they are set on its dictionary.
    records[0].update(ordinate_axis_lab=output_name[:20], orddenom_axis_lab=input_name[:20])
    path = Path(path)
    with atomic_path(path) as tmp:
        pyuff.UFF(str(tmp)).write_sets(records, mode="overwrite")
    return path
