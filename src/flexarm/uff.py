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

from pathlib import Path

import numpy as np
import pyuff

from flexarm.tools import atomic_path

__all__ = ["write_uff58"]

_FRF, _COHERENCE = 4, 6  # data-set 58 function types
_SPEC_FREQUENCY, _SPEC_ACCELERATION, _SPEC_VOLTAGE, _SPEC_UNKNOWN = 18, 12, 0, 0


def write_uff58(estimate, path: str | Path, *, input_name: str = "voltage_v",
                output_name: str = "tip_accel_m_s2", title: str = "flexarm identify",
                binary: bool = False) -> Path:
    """Write the FRF and coherence of ``estimate`` to ``path`` as UFF data-set 58.

    Parameters
    ----------
    estimate : flexarm.identify.FRFEstimate
        The estimate to export.
    path : str or Path
        Output file, written atomically.
    input_name, output_name : str
        Channel names for the ID lines.
    title : str
        First ID line.
    binary : bool, optional
        Data-set 58b (binary) instead of ASCII 58.

    Returns
    -------
    Path
        ``path``.
    """
    freq = np.asarray(estimate.freq, dtype=float)
    common = dict(
        binary=int(binary), id1=title[:80],
        id3=f"{estimate.estimator} {estimate.resolution_hz:.6g} Hz, "
            f"{estimate.n_segments} segments"[:80],
        id4=f"input {input_name}"[:80], id5=f"output {output_name}"[:80],
        rsp_node=1, rsp_dir=1, ref_node=1, ref_dir=1, abscissa_spec_data_type=_SPEC_FREQUENCY,
        abscissa_axis_units_lab="Hz", x=freq)
    records = [
        pyuff.prepare_58(func_type=_FRF, id2=f"{estimate.estimator} FRF",
                         ordinate_spec_data_type=_SPEC_ACCELERATION,
                         ordinate_axis_units_lab="m/s^2",
                         orddenom_spec_data_type=_SPEC_VOLTAGE,
                         orddenom_axis_units_lab=input_name[:20],
                         data=np.nan_to_num(np.asarray(estimate.frf, dtype=complex)),
                         **common),
        pyuff.prepare_58(func_type=_COHERENCE, id2="coherence",
                         ordinate_spec_data_type=_SPEC_UNKNOWN,
                         ordinate_axis_units_lab="-",
                         orddenom_spec_data_type=_SPEC_UNKNOWN, orddenom_axis_units_lab="-",
                         data=np.nan_to_num(np.asarray(estimate.coherence, dtype=float)),
                         **common),
    ]
    path = Path(path)
    with atomic_path(path) as tmp:
        pyuff.UFF(str(tmp)).write_sets(records, mode="overwrite")
    return path
