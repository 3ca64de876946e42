"""The parameter file of a calibration: the TOML every command takes with ``--params``.

It overrides Table 2 key by key: the identified estimates, and every key of the starting
parameters that differs from Table 2, under a comment header that records the fit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from flexarm.calibrate.names import DAMPING
from flexarm.errors import IdentificationError
from flexarm.tools import atomic_write

if TYPE_CHECKING:
    from flexarm.calibrate.result import CalibrationResult

__all__ = ["write_parameter_file"]


def parameter_changes(result: CalibrationResult) -> dict[str, dict[str, float]]:
    """The ArmParameters keys of a calibration to write, as a TOML-shaped mapping.

    Parameters
    ----------
    result : CalibrationResult
        The calibration.

    Returns
    -------
    dict of str to dict of str to float
        The identified estimates, and every other key of the starting parameters that
        differs from Table 2 (an override of the ``--params`` file the fit started from), so
        that the file read on top of Table 2 gives ``result.params``.
    """
    from flexarm.parameters import default_parameters

    out: dict[str, dict[str, float]] = {}
    for name, value in zip(result.names, result.estimate):
        if name != DAMPING and math.isfinite(value):
            section, _, key = name.partition(".")
            out.setdefault(section, {})[key] = float(value)
    table2 = default_parameters().to_dict()
    for section, values in result.params.to_dict().items():
        for key, value in values.items():
            if key not in out.get(section, {}) and value != table2[section][key]:
                out.setdefault(section, {})[key] = float(value)
    return out


def write_parameter_file(result: CalibrationResult, path: str | Path, *,
                         provenance: Sequence[str] = (), accept_rejected: bool = False) -> Path:
    """Write a calibration's parameter TOML (:func:`parameter_changes`), atomically.

    The file overrides Table 2 key by key (``--params FILE``). A comment header records the
    fit: model, free parameters, chi^2, dof, p, the verdict, the estimates with standard
    errors and 95% intervals (marked when widened), and the lines of ``provenance`` (input
    files, command, date).

    Parameters
    ----------
    result : CalibrationResult
        The calibration.
    path : str or Path
        The TOML file.
    provenance : sequence of str
        Extra comment lines (e.g. the input files).
    accept_rejected : bool
        Write the file even when the chi-square test rejects the model; its header then
        starts with ``# REJECTED`` and the verdict. Default False: refuse.

    Returns
    -------
    Path
        The file written (``path``), which ``--params`` reads.

    Raises
    ------
    IdentificationError
        No parameter was identified (nothing to write), or the fit is rejected and
        ``accept_rejected`` is False.

    Examples
    --------
    >>> import tempfile, tomllib
    >>> from pathlib import Path
    >>> import numpy as np, pandas as pd
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import calibrate, model_frequencies_hz
    >>> from flexarm.calibrate.parameter_file import write_parameter_file
    >>> table2 = default_parameters()
    >>> rig = table2.replace(link1__flexural_rigidity=0.95 * table2.link1.flexural_rigidity)
    >>> f = model_frequencies_hz(rig, np.radians([0.0, 90.0]), n_modes=2).ravel()
    >>> table = pd.DataFrame({"theta2_deg": [0.0, 0.0, 90.0, 90.0], "kp_v_per_rad": np.nan,
    ...                       "mode": [1, 2, 1, 2], "frequency_hz": f,
    ...                       "frequency_std_hz": 1e-4 * f})
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = write_parameter_file(calibrate(table, ["EI1"], table2),
    ...                             Path(tmp.name) / "calibrated.toml")
    >>> written = tomllib.loads(path.read_text())
    >>> list(written), round(written["link1"]["flexural_rigidity"]
    ...                      / table2.link1.flexural_rigidity, 3)
    (['link1'], 0.95)
    >>> tmp.cleanup()
    """
    if not result.fit_accepted and not accept_rejected:
        raise IdentificationError(
            f"{path}: not written: the chi-square test rejects the model (p = "
            f"{result.p_value:.3g} < {result.alpha:g}), so these are not the rig's parameters; "
            "accept_rejected=True (flexarm calibrate --accept-rejected) writes them with "
            "the verdict in the header")
    changes = parameter_changes(result)
    if not changes:
        raise IdentificationError(f"{path}: no identified parameter to write")
    lines = ["# flexarm calibration: parameters fitted to identified frequencies"]
    if not result.fit_accepted:
        lines.append("# REJECTED by the chi-square test, written on request "
                     "(--accept-rejected): the model cannot explain the data")
    lines += [f"# model: {result.model}, elbow stiffness {result.elbow_stiffness:g} N m/rad, "
              f"free: {', '.join(result.labels)}",
              f"# {result.verdict}",
              f"# covariance {'scaled by chi^2/dof' if result.covariance_scaled else 'unscaled'}"]
    if result.widened:
        lines.append(f"# intervals WIDENED: {result.interval_note}")
    tag = ", widened" if result.widened else ""
    for label, est, se, (lo, hi) in zip(result.labels, result.estimate, result.std_error,
                                        result.ci95):
        lines.append(f"# {label} = {est:.6g} +- {se:.2g} (1 sigma{tag}), 95 % interval "
                     f"[{lo:.6g}, {hi:.6g}]{tag}")
    lines += [f"# {p}" for p in provenance]
    for section, values in changes.items():
        lines += ["", f"[{section}]"]
        lines += [f"{key} = {value!r}" for key, value in values.items()]
    path = Path(path)
    with atomic_write(path) as handle:
        handle.write("\n".join(lines) + "\n")
    return path
