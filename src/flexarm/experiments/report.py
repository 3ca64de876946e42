"""The Markdown report and JSON summary of a reproduction run.

Every number in the report comes from the study results passed in (nothing is typed in by
hand except the paper's own claims, which are quoted as such).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from flexarm import paper
from flexarm.experiments.calibration import report_lines as calibration_lines
from flexarm.experiments.elbow_servo import ElbowServoResult
from flexarm.experiments.figure3 import Figure3Result
from flexarm.experiments.figure_a2 import FigureA2Result
from flexarm.experiments.gain_map import GainMapResult
from flexarm.experiments.printed_bcs import PrintedResult
from flexarm.experiments.shaping_study import report_lines as shaping_lines
from flexarm.formatting import finite_json, format_interval
from flexarm.parameters import ArmParameters
from flexarm.tools import atomic_write

__all__ = ["summarise", "write_report"]

#: What the paper states (section 4, conclusions, Appendix), as written into the summary:
#: :data:`flexarm.paper.CLAIMS` and the Appendix's two gains.
_PAPER = {
    **paper.CLAIMS,
    "kp_shoulder_v_per_rad": paper.SHOULDER_KP_V_PER_RAD,
    "kp_elbow_v_per_rad": paper.ELBOW_KP_V_PER_RAD,
}


def _prediction_errors(rows: list[dict], mode: int, key: str, reference: str) -> dict:
    """Worst and mean |identified - model| / model [%] per requested resolution."""
    out = {}
    for res in sorted({r["requested_resolution_hz"] for r in rows}):
        sel = [r for r in rows if r["mode"] == mode and r["requested_resolution_hz"] == res
               and r[key] is not None and r[reference] is not None]
        err = [100 * abs(r[key] - r[reference]) / r[reference] for r in sel]
        out[f"{res:g}"] = {"worst_pct": max(err) if err else None,
                           "mean_pct": float(np.mean(err)) if err else None,
                           "found": len(sel), "of": len({r["theta2_deg"] for r in rows})}
    return out


def _user_log_summary(fig3: Figure3Result) -> dict:
    """The user logs: per file and for all, identified against exact and closed loop."""
    rows = fig3.user_logs
    files = {}
    for r in rows:
        files.setdefault(r["source"], {
            "theta2_deg": r["theta2_deg"], "closed_loop_kp_v_per_rad":
            r["closed_loop_kp_v_per_rad"], "closed_loop_model_modes":
            r["closed_loop_model_modes"], "closed_loop_from": r["closed_loop_from"]})
    n = fig3.settings.n_modes
    return {
        "files": files,
        "fit_vs_closed_loop": {m: _prediction_errors(rows, m, "fit_hz", "closed_loop_hz")
                               for m in range(1, n + 1)},
        "fit_vs_exact": {m: _prediction_errors(rows, m, "fit_hz", "exact_clamped_hz")
                         for m in range(1, n + 1)},
        "rows": rows,
    }


def summarise(params: ArmParameters, fig3: Figure3Result, a2: FigureA2Result,
              gmap: GainMapResult, printed: PrintedResult, *,
              elbow: ElbowServoResult | None = None) -> dict:
    """The headline numbers as a JSON-ready dict (non-finite numbers as None)."""
    summary = _summary(params, fig3, a2, gmap, printed)
    if elbow is not None:
        summary["elbow_servo"] = _elbow_summary(elbow)
    return finite_json(summary)[0]


def _elbow_summary(r: ElbowServoResult) -> dict:
    """Both joints servo-driven against the locked elbow (flexarm.experiments.elbow_servo)."""
    j = int(np.argmin(np.abs(r.elbow_kp - paper.ELBOW_KP_V_PER_RAD)))
    a = int(np.argmin(np.abs(r.theta2_deg - r.settings.map_theta2_deg)))
    return {
        "shoulder_kp_v_per_rad": paper.SHOULDER_KP_V_PER_RAD,
        "kp2_for_1pct_damped": r.kp_lock,
        "xi2_for_1pct_damped": r.xi_lock,
        "kp2_for_1pct_undamped_springs": r.kp_lock_undamped,
        "worst_gap_at_paper_kp2_pct": 100 * r.error_at_paper_kp,
        "worst_gap_below_lock_pct": 100 * float(np.nanmax(r.error)),
        "worst_gap_below_lock_undamped_pct": 100 * float(np.nanmax(r.undamped_error)),
        "damping_at_paper_kp2": {
            "theta2_deg": float(r.theta2_deg[a]),
            "as_built": r.damping_ratio[a, j].tolist(),
            "no_elbow_back_emf": r.no_back_emf_damping_ratio[a, j].tolist(),
            "locked": r.locked_damping_ratio[a].tolist(),
        },
    }


def _elbow_lines(s: dict, static_kp: float | None) -> list[str]:
    e = s.get("elbow_servo")
    if not e:
        return []
    d = e["damping_at_paper_kp2"]
    ratio = [b / lk for b, lk in zip(d["as_built"], d["locked"], strict=True)]
    no_emf = [b / lk for b, lk in zip(d["no_elbow_back_emf"], d["locked"], strict=True)]
    return [
        "## Both joints servo-driven: the locked elbow tested dynamically",
        "",
        "![Elbow servo](elbow_servo.png)",
        "",
        f"With both loops closed (K_P1 = {_fmt(e['shoulder_kp_v_per_rad'])} V/rad, each motor's "
        "back-EMF and friction in the loop, the elbow's on the relative rotation), modes 1–3 "
        f"agree with the locked-elbow closed loop to 1 % at every tested angle once "
        f"K_P2 > {_fmt(e['kp2_for_1pct_damped'])} V/rad (ξ2 = {_fmt(e['xi2_for_1pct_damped'])}); "
        f"with both motors' damping removed the same criterion gives "
        f"{_fmt(e['kp2_for_1pct_undamped_springs'])} V/rad, and the static check above "
        f"(clamped shoulder, undamped springs) {_fmt(static_kp)} V/rad. At the paper's "
        f"{paper.ELBOW_KP_V_PER_RAD} V/rad the worst gap is "
        f"{_fmt(e['worst_gap_at_paper_kp2_pct'])} %"
        + (": the paper's elbow gain does not make a locked elbow to 1 %. "
           if e["worst_gap_at_paper_kp2_pct"] > 1.0 else ", within 1 %. ")
        + "Below the lock gain the elbow back-EMF keeps the gap small: "
        f"at most {_fmt(e['worst_gap_below_lock_pct'])} % over the whole range, against "
        f"{_fmt(e['worst_gap_below_lock_undamped_pct'])} % with springs alone (there the soft "
        "hinge adds a low mode). At θ2 = "
        f"{_fmt(d['theta2_deg'])}° and the paper's gains the elbow servo changes the modal "
        "damping of modes 1–3 by the factors "
        + ", ".join(f"{v:.2f}" for v in ratio) + " of the locked elbow's ("
        + ", ".join(f"{v:.2f}" for v in no_emf) + " without the elbow back-EMF).",
        "",
    ]


def _summary(params: ArmParameters, fig3: Figure3Result, a2: FigureA2Result,
             gmap: GainMapResult, printed: PrintedResult) -> dict:
    ex = fig3.exact_hz
    i0, i90 = 0, int(np.argmin(np.abs(fig3.fine_deg - 90.0)))
    change = 100 * (ex[i90] - ex[i0]) / ex[i0]
    spread = 100 * (ex.max(axis=0) - ex.min(axis=0)) / ex.max(axis=0)
    printed_clamped = [r for r in printed.rows if r["shoulder"] == "clamped"
                       and r["variant"] == "printed"]
    printed_all = [r for r in printed.rows if r["variant"] != "consistent"]
    return {
        "paper": _PAPER,
        "exact_hz_at_0_deg": ex[i0].tolist(),
        "exact_hz_at_90_deg": ex[i90].tolist(),
        "change_0_to_90_pct": change.tolist(),
        "mode2_fall_pct": float(-change[1]),
        "range_over_0_90_pct_of_max": spread.tolist(),
        "mode2_peak_vs_exact": _prediction_errors(fig3.identified, 2, "peak_hz",
                                                  "exact_clamped_hz"),
        "mode2_peak_vs_closed_loop": _prediction_errors(fig3.identified, 2, "peak_hz",
                                                        "closed_loop_hz"),
        "fit_vs_exact": {m: _prediction_errors(fig3.identified, m, "fit_hz",
                                               "exact_clamped_hz")
                         for m in range(1, fig3.settings.n_modes + 1)},
        "fit_vs_closed_loop": {m: _prediction_errors(fig3.identified, m, "fit_hz",
                                                     "closed_loop_hz")
                               for m in range(1, fig3.settings.n_modes + 1)},
        "kp_for_xi50": {("shoulder", "elbow")[lk - 1]: a2.kp_xi[lk] for lk in (1, 2)},
        "length_for_paper_kp_m": {("shoulder", "elbow")[lk - 1]: a2.length_for_paper_kp[lk]
                                  for lk in (1, 2)},
        "lengths_m": {"L1 + L2": params.total_length, "L1": params.link(1).length,
                      "L2": params.link(2).length},
        "printed_change_pct_clamped": {
            f"{r['theta2_deg']:g}": r["change_pct"][: fig3.settings.n_modes].tolist()
            for r in printed_clamped},
        "printed_worst_change_pct": float(max(np.max(np.abs(r["change_pct"]))
                                              for r in printed_all)),
        "elbow_kp_for_1pct": gmap.elbow_kp_for_tolerance,
        "elbow_xi_for_1pct": gmap.elbow_xi_for_tolerance,
        "elbow_error_at_paper_kp_pct": 100 * gmap.elbow_error_at_paper_kp,
        "settings": {"kp": fig3.settings.kp, "duration_s": fig3.settings.duration_s,
                     "sample_rate_hz": fig3.settings.sample_rate_hz, "seed": fig3.settings.seed,
                     "tested_deg": list(fig3.settings.tested_deg),
                     "resolutions_hz": list(fig3.settings.resolutions_hz)},
        "parameters": params.source,
        "user_logs": _user_log_summary(fig3) if fig3.user_logs else None,
    }


def _fmt(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return f"{value:.{digits}g}"


def _ci(r: dict) -> str:
    lo, hi = r["fit_ci95_lo_hz"], r["fit_ci95_hi_hz"]
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)):
        return "–"
    return format_interval(lo, hi)


def _row(r: dict) -> str:
    return (f"| {r['theta2_deg']:g} | {_fmt(r['resolution_hz'], 4)} | {r['mode']} | "
            f"{r['exact_clamped_hz']:.4f} | {_fmt(r['closed_loop_hz'], 5)} | "
            f"{_fmt(r['peak_hz'], 5)} | {_fmt(r['fit_hz'], 5)} | {_ci(r)} |")


def _worst_sentence(by_mode: dict) -> str:
    return "; ".join(f"mode {m}: " + ", ".join(
        f"Δf = {res} Hz {_fmt(v['worst_pct'])} %" for res, v in errors.items())
        for m, errors in by_mode.items())


def _length_sentence(s: dict) -> str:
    """Which reference length L reproduces the Appendix's gains (computed, eq. A4)."""
    need = s["length_for_paper_kp_m"]
    lengths = s["lengths_m"]

    def nearest(value: float) -> str:
        name, length = min(lengths.items(), key=lambda kv: abs(kv[1] - value))
        return f"{name} = {length:.3g} m, {100 * (value - length) / length:+.1f} %"

    return ("Eq. (A4) gives the Appendix's K_P for ξ = 50 with L = "
            f"{need['shoulder']:.3g} m for the shoulder ({_PAPER['kp_shoulder_v_per_rad']}"
            f" V/rad; nearest of the lengths {nearest(need['shoulder'])}) and L = "
            f"{need['elbow']:.3g} m for the elbow ({_PAPER['kp_elbow_v_per_rad']} V/rad; "
            f"nearest {nearest(need['elbow'])}).")


def _user_log_lines(s: dict) -> list[str]:
    user = s.get("user_logs")
    if not user:
        return []
    lines = ["## Your logs", "",
             "Identified exactly as the virtual logs. The closed-loop column is the model with "
             "the K_P and model size stated in each log's header (the study's own where the "
             "header states none):", ""]
    lines += [f"- {name}: θ2 = {f['theta2_deg']:g}°, K_P = {f['closed_loop_kp_v_per_rad']:g} "
              f"V/rad, {f['closed_loop_model_modes']} model modes (from the "
              f"{f['closed_loop_from']})" for name, f in user["files"].items()]
    lines += ["", "| log | θ2 [deg] | Δf [Hz] | mode | exact [Hz] | closed loop [Hz] "
              "| peak [Hz] | fit [Hz] | fit 95 % CI [Hz] |",
              "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['source']} {_row(r)}" for r in user["rows"]]
    lines += ["", "Sub-bin fit of your logs against the closed-loop poles (worst over the "
              "logs): " + _worst_sentence(user["fit_vs_closed_loop"]) + ".", ""]
    return lines


def write_report(summary: dict, fig3: Figure3Result, out_dir: Path) -> Path:
    """``report.md`` (figures embedded by relative path) and ``summary.json``."""
    s = finite_json(summary)[0]
    with atomic_write(out_dir / "summary.json") as handle:
        json.dump(s, handle, indent=2, allow_nan=False)
        handle.write("\n")
    ch = s["change_0_to_90_pct"]
    lines = [
        "# flexarm: reproduction of Milford & Asokanthan (1999)",
        "",
        f"Parameters: {s['parameters']} (Table 2). Virtual experiment: K_P = "
        f"{s['settings']['kp']:g} V/rad, {s['settings']['duration_s']:g} s logs at "
        f"{s['settings']['sample_rate_hz']:g} Hz, seed {s['settings']['seed']}, elbow angles "
        f"{', '.join(f'{t:g}' for t in s['settings']['tested_deg'])} deg.",
        "",
        "## The paper's claims beside this project's numbers",
        "",
        "| claim | paper | flexarm |",
        "|---|---|---|",
        f"| fall of mode 2 from 0° to 90° | {_PAPER['mode2_fall_pct']} % | "
        f"{s['mode2_fall_pct']:.1f} % (exact, clamped shoulder) |",
        f"| frequencies vary by up to | {_PAPER['variation_up_to_pct']:g} % | "
        f"change 0° → 90°: mode 1 {ch[0]:+.1f} %, mode 2 {ch[1]:+.1f} %, mode 3 "
        f"{ch[2]:+.1f} % |",
    ]
    for res, err in s["mode2_peak_vs_exact"].items():
        lines.append(f"| mode 2 predicted within (Δf = {res} Hz) | "
                     f"{_PAPER['mode2_prediction_pct']} % | worst {_fmt(err['worst_pct'])}"
                     f" %, mean {_fmt(err['mean_pct'])} % (virtual peaks vs exact, "
                     f"{err['found']}/{err['of']} angles) |")
    fit2 = s["fit_vs_exact"]["2"]  # JSON keys are strings
    lines.append("| mode 2 predicted within (sub-bin fit) | "
                 f"{_PAPER['mode2_prediction_pct']} % | worst "
                 + ", ".join(f"{_fmt(v['worst_pct'])} % (Δf = {res} Hz)"
                             for res, v in fit2.items())
                 + " (fit vs exact clamped: the servo's shift of the mode) |")
    kp = s["kp_for_xi50"]
    lines += [
        f"| K_P for ξ = 50, shoulder | {_PAPER['kp_shoulder_v_per_rad']} V/rad | "
        + ", ".join(f"{v:.2f} V/rad ({k})" for k, v in kp["shoulder"].items()) + " |",
        f"| K_P for ξ = 50, elbow | {_PAPER['kp_elbow_v_per_rad']} V/rad | "
        + ", ".join(f"{v:.2f} V/rad ({k})" for k, v in kp["elbow"].items()) + " |",
        "",
        _length_sentence(s),
        "",
        "## Figure 3: configuration dependence",
        "",
        "![Figure 3](figure3.png)",
        "",
        "Lines: exact eigenfrequencies (clamped shoulder, locked elbow) and the closed-loop "
        "poles of the servo-in-the-loop model. Markers: raw |H1| peaks of the virtual "
        "experiment with the bin width as error bar, and the sub-bin modal fit.",
        "",
        "| θ2 [deg] | Δf [Hz] | mode | exact [Hz] | closed loop [Hz] | peak [Hz] | fit [Hz] "
        "| fit 95 % CI [Hz] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += [_row(r) for r in fig3.identified]
    lines += ["", "Sub-bin fit against the closed-loop poles (worst over the tested angles): "
              + _worst_sentence(s["fit_vs_closed_loop"]) + ".", ""]
    lines += _user_log_lines(s)
    lines += calibration_lines(s)
    lines += [
        "## Figure A2: single links against the servo gain",
        "",
        "![Figure A2](figure_a2.png)",
        "",
        "## Gain map and the locked elbow",
        "",
        "![Gain map](gain_map.png)",
        "",
        f"The locked-elbow assumption holds to 1 % (modes 1–3, every tested angle, clamped "
        f"shoulder) once the elbow gain exceeds K_P2 = {_fmt(s['elbow_kp_for_1pct'])} V/rad "
        f"(ξ2 = {_fmt(s['elbow_xi_for_1pct'])}). At the Appendix's "
        f"{paper.ELBOW_KP_V_PER_RAD} V/rad the worst difference is "
        f"{_fmt(s['elbow_error_at_paper_kp_pct'])} %.",
        "",
        *_elbow_lines(s, s["elbow_kp_for_1pct"]),
        *shaping_lines(s.get("shaping")),
        "## Printed boundary conditions",
        "",
        "![Printed boundary conditions](printed_bcs.png)",
        "",
        "Change of modes 1–3 [%] when the printed eqs. (7)–(14) replace the consistent ones "
        "(clamped shoulder): "
        + "; ".join(f"θ2 = {k}°: " + ", ".join(f"{v:+.2f}" for v in vals)
                    for k, vals in s["printed_change_pct_clamped"].items())
        + f". The worst single difference over all variants is "
          f"{s['printed_worst_change_pct']:.2f} %. Each variant's numbers are in "
          "printed_bcs.csv; docs/model.md lists the errata.",
        "",
        "## Files",
        "",
        "figure3_exact.csv, figure3_closed_loop.csv, figure3_identified.csv, figure_a2.csv, "
        "figure_a2_kp_xi50.csv, gain_map.csv, elbow_lock.csv, printed_bcs.csv, summary.json, "
        + ("elbow_servo.csv, elbow_servo_map.csv, " if s.get("elbow_servo") else "")
        + ("shaping.csv, " if s.get("shaping") else "")
        + ("figure3_user_logs.csv, " if s.get("user_logs") else "")
        + ("calibration.json, calibrated.toml, "
           if (s.get("calibration") or {}).get("calibrated") else "")
        + "logs/ (the virtual logs, in the log format real rigs write).",
        "",
    ]
    with atomic_write(out_dir / "report.md") as handle:
        handle.write("\n".join(lines))
    return out_dir / "report.md"
