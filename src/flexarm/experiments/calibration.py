"""Calibration of the model on the user's logs: the report section of ``reproduce --logs``.

The user's logs (read and checked by :func:`flexarm.experiments.figure3.read_user_logs`) are
identified at the study's first resolution and the chosen parameters are fitted
(:func:`flexarm.calibrate.calibrate`) on the closed-loop model of each log's gain, the model an
identification of a servo-driven rig measures. The section reports the estimates, the
chi-square verdict and the figure; a calibration the data cannot support (too few
frequencies, parameters they cannot separate, a model driven out of its physical range) is
reported with the library's sentence instead of numbers, and the rest of the run goes on.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from flexarm.calibrate import DEFAULT_FREE
from flexarm.errors import IdentificationError, ParameterError, SolverError
from flexarm.experiments import Progress, quiet
from flexarm.formatting import finite_json
from flexarm.tools import atomic_write, save_figure

if TYPE_CHECKING:
    from flexarm.experiments.figure3 import Figure3Settings, UserLog
    from flexarm.parameters import ArmParameters

__all__ = ["report_lines", "run"]

#: Files this section writes into the output folder.
FILES = ("calibration.png", "calibration.json", "calibrated.toml")


def run(params: ArmParameters, settings: Figure3Settings,
        user_logs: Sequence[UserLog],
        out_dir: Path, *, free: Sequence[str] = DEFAULT_FREE,
        progress: Progress = quiet) -> dict:
    """Calibrate ``free`` on the user logs; write the figure, the JSON and the TOML.

    Parameters
    ----------
    params : ArmParameters
        The model the run uses: the starting point, and the values of the fixed parameters.
    settings : Figure3Settings
        The study's settings (resolution, number of modes, model size where a header states
        none).
    user_logs : sequence of UserLog
        The logs, with their gains and model sizes.
    out_dir : Path
        Output folder.
    free : sequence of str
        Parameters to estimate (:func:`flexarm.calibrate.resolve_parameter` names).
    progress : callable
        Receives one line per step.

    Returns
    -------
    dict
        JSON-ready: ``free``, ``calibrated`` (bool), and either the result
        (:meth:`CalibrationResult.to_dict` plus ``files``) or ``reason`` (one sentence).
    """
    from flexarm.calibrate import calibrate, choose_model, frequency_table_from_identifications
    from flexarm.identify import identify_log

    free = tuple(free)
    idents, gains, names = [], [], []
    for user in user_logs:
        try:
            idents.append(identify_log(user.log, resolution_hz=settings.resolutions_hz[0],
                                       n_peaks=settings.n_modes, band=settings.band_hz))
        except IdentificationError as exc:
            progress(f"calibration: {user.path.name}: nothing identified: {exc}")
            continue
        gains.append(user.kp)
        names.append(user.path.name)
    sizes = {u.n_model_modes for u in user_logs}
    closed_loop_modes = sizes.pop() if len(sizes) == 1 else settings.n_model_modes
    # the library's choice (the closed loop: every user log has a gain), as flexarm calibrate's
    model, _ = choose_model("auto", any(gain is not None for gain in gains))
    out = {"free": list(free), "logs": names, "model": model,
           "closed_loop_modes": closed_loop_modes,
           "resolution_hz": settings.resolutions_hz[0]}
    try:
        if not idents:
            raise IdentificationError("no log had an identified resonance")
        table = frequency_table_from_identifications(idents, gains)
        result = calibrate(table, free, params, model=model,
                           closed_loop_modes=closed_loop_modes,
                           progress=lambda m: progress(f"calibration: {m}"))
    except (IdentificationError, ParameterError, SolverError) as exc:
        progress(f"calibration: not calibrated: {exc}")
        return {**out, "calibrated": False, "reason": str(exc)}
    save_figure(result.plot_figure(), out_dir / "calibration.png")
    files = list(FILES)
    if result.fit_accepted:
        result.write_parameters(out_dir / "calibrated.toml",
                                provenance=["flexarm reproduce --logs: " + ", ".join(names)])
    else:  # a rejected model's estimates are not the rig's parameters: no parameter file
        files.remove("calibrated.toml")
    body, _ = finite_json({**out, "calibrated": True, **result.to_dict(), "files": files})
    with atomic_write(out_dir / "calibration.json") as handle:
        json.dump(body, handle, indent=2, allow_nan=False)
        handle.write("\n")
    progress(f"calibration of {', '.join(free)} on {len(names)} log(s): {result.verdict}")
    return body


def _fmt(value, spec: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return format(value, spec)


def report_lines(summary: dict) -> list[str]:
    """The report's "Calibration on your logs" section (empty without user logs).

    Parameters
    ----------
    summary : dict
        The run's summary; its ``calibration`` entry is what :func:`run` returned.
    """
    cal = summary.get("calibration")
    if not cal:
        return []
    lines = ["## Calibration on your logs", "",
             f"Free parameters {', '.join(cal['free'])}, fitted (`flexarm.calibrate`, "
             f"docs/calibration.md) to the frequencies identified in your logs at Δf = "
             f"{cal['resolution_hz']:g} Hz, on the closed-loop model of each log's K_P "
             f"({cal['closed_loop_modes']} free-hub modes), starting from the run's "
             "parameters.", ""]
    if not cal["calibrated"]:
        return [*lines, f"Not calibrated: {cal['reason']}.", ""]
    lines += ["| parameter | start | estimate | std error | 95 % interval | change |",
              "|---|---|---|---|---|---|"]
    for p in cal["parameters"]:
        lines.append(f"| {p['parameter']} | {_fmt(p['start'], '.6g')} | "
                     f"{_fmt(p['estimate'], '.6g')} | {_fmt(p['std_error'], '.3g')} | "
                     f"[{_fmt(p['ci95_low'], '.6g')}, {_fmt(p['ci95_high'], '.6g')}] | "
                     f"{_fmt(p['change_percent'], '+.2f')} % |")
    fitted = [r for r in cal["residuals"] if r["status"] == "fitted"]
    spurious = len(cal["residuals"]) - len(fitted)
    lines += ["", f"**Verdict:** {cal['verdict']}.", "",
              f"{len(fitted)} frequencies fitted"
              + (f", {spurious} rejected as spurious" if spurious else "")
              + f", {len(cal['missing_modes'])} model modes without a measured frequency. "
              + ("The parameter file `calibrated.toml` holds the estimates (use it with "
                 "`--params`); " if "calibrated.toml" in cal["files"] else
                 "The chi-square test rejects the model, so no parameter file was written "
                 "and the intervals above are widened (" + cal["intervals"]["method"]
                 + "); ")
              + "`calibration.json` holds the correlation, the residuals per angle and "
              "mode in Hz, % and σ, the singular values and the diagnosis.", "",
              "![Calibration](calibration.png)", ""]
    return lines
