"""Vibration suppression scheduled on the elbow angle: the input-shaping study.

A point-to-point move of the shoulder (a step of the servo's reference angle) at each elbow
angle, through the servo-in-the-loop model (:func:`flexarm.move.simulate_moves`), with

* the shaper scheduled on the angle: designed on the closed loop's own poles there
  (:func:`flexarm.shaping.scheduled_shaper`);
* shapers fixed at other angles (0 and 45 deg by default), as a controller tuned once;
* the unshaped step, the reference of every ratio.

The residual vibration is the peak tip deflection after the command ends and the servo's
transient has settled (:mod:`flexarm.move`), as a fraction of the unshaped move's. The
shaper's duration over the angle is the time it adds to the move.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm import paper
from flexarm.experiments import Progress, new_figure, quiet, save_figure, write_csv
from flexarm.parameters import ArmParameters

__all__ = ["FULL", "QUICK", "ShapingResult", "ShapingSettings", "report_lines", "run",
           "summary"]


@dataclass(frozen=True)
class ShapingSettings:
    """Angles [deg], fixed design angles [deg], shaper, modes, move [deg], model size."""

    theta2_deg: tuple[float, ...] = tuple(float(d) for d in range(0, 91, 10))
    fixed_deg: tuple[float, ...] = (0.0, 45.0)
    kind: str = "zvd"
    modes: tuple[int, ...] = (1, 2, 3)
    move_deg: float = 10.0
    n_model_modes: int = 8
    kp: float = paper.SHOULDER_KP_V_PER_RAD


FULL = ShapingSettings()
QUICK = ShapingSettings(theta2_deg=(0.0, 45.0, 90.0))


@dataclass(frozen=True)
class ShapingResult:
    """Ratios [-] and durations [s] over the angles; the unshaped residual peak [m]."""

    settings: ShapingSettings
    theta2_deg: np.ndarray
    scheduled_ratio: np.ndarray       # (n_theta,) peak tip deflection / unshaped
    fixed_ratio: np.ndarray           # (n_fixed, n_theta)
    scheduled_accel_ratio: np.ndarray  # (n_theta,) the same on the tip acceleration
    unshaped_peak_m: np.ndarray       # (n_theta,)
    scheduled_duration_s: np.ndarray  # (n_theta,)
    fixed_duration_s: np.ndarray      # (n_fixed,)


def run(params: ArmParameters, settings: ShapingSettings, out_dir, *,
        progress: Progress = quiet) -> ShapingResult:
    """Run the study; writes ``shaping.csv`` and ``shaping.png``."""
    from flexarm.modes import system_modes
    from flexarm.move import simulate_moves
    from flexarm.shaping import scheduled_shaper

    s = settings
    move = math.radians(s.move_deg)
    fixed = [scheduled_shaper(params, math.radians(d), s.kp, s.modes, s.kind,
                              n_modes=s.n_model_modes) for d in s.fixed_deg]
    theta = np.asarray(s.theta2_deg, dtype=float)
    own_ratio, own_accel, own_dur, base = [], [], [], []
    fixed_ratio = np.empty((len(fixed), theta.size))
    for i, deg in enumerate(theta):
        th = math.radians(deg)
        structure = system_modes(params, th, s.n_model_modes, shoulder_stiffness=0.0)
        own = scheduled_shaper(params, th, s.kp, s.modes, s.kind, n_modes=s.n_model_modes,
                               structure=structure)
        moves = simulate_moves(params, th, s.kp, move, [own, *fixed],
                               n_modes=s.n_model_modes, modes=structure)
        own_ratio.append(moves[0].ratio["tip_deflection_m"]["peak"])
        own_accel.append(moves[0].ratio["tip_accel_m_s2"]["peak"])
        own_dur.append(own.duration_s)
        base.append(moves[0].unshaped_residual["tip_deflection_m"]["peak"])
        fixed_ratio[:, i] = [m.ratio["tip_deflection_m"]["peak"] for m in moves[1:]]
    progress(f"input shaping: {s.kind.upper()} on modes {s.modes} at {theta.size} angles")
    result = ShapingResult(settings=s, theta2_deg=theta, scheduled_ratio=np.array(own_ratio),
                           fixed_ratio=fixed_ratio, scheduled_accel_ratio=np.array(own_accel),
                           unshaped_peak_m=np.array(base),
                           scheduled_duration_s=np.array(own_dur),
                           fixed_duration_s=np.array([f.duration_s for f in fixed]))
    header = ["theta2_deg", "unshaped_peak_m", "scheduled_ratio", "scheduled_accel_ratio",
              *[f"fixed_{d:g}deg_ratio" for d in s.fixed_deg], "scheduled_duration_s"]
    write_csv(out_dir / "shaping.csv", header, [
        [float(theta[i]), float(base[i]), float(own_ratio[i]), float(own_accel[i]),
         *[float(v) for v in fixed_ratio[:, i]], float(own_dur[i])]
        for i in range(theta.size)])
    save_figure(_figure(result), out_dir / "shaping.png")
    return result


def _figure(r: ShapingResult):
    s = r.settings
    fig = new_figure(figsize=(9.0, 3.8))
    left, right = fig.subplots(1, 2)
    left.semilogy(r.theta2_deg, np.full(r.theta2_deg.shape, 100.0), "k:", label="unshaped")
    for d, ratio in zip(s.fixed_deg, r.fixed_ratio, strict=True):
        left.semilogy(r.theta2_deg, 100 * ratio, "s--", ms=4, label=f"fixed at {d:g}°")
    left.semilogy(r.theta2_deg, 100 * r.scheduled_ratio, "o-", ms=4,
                  label="scheduled on θ2")
    left.axhline(1.0, color="0.6", lw=0.8)
    left.annotate("1 %", (r.theta2_deg[-1], 1.0), fontsize=8, color="0.4", va="bottom",
                  ha="right")
    left.set_xlabel("elbow angle θ2 [deg]")
    left.set_ylabel("residual tip deflection [% of unshaped]")
    left.set_title(f"{s.kind.upper()} on modes {','.join(map(str, s.modes))}, "
                   f"{s.move_deg:g}° move", fontsize=10)
    left.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 0.92))
    right.plot(r.theta2_deg, r.scheduled_duration_s, "o-", ms=4, label="scheduled on θ2")
    for d, dur in zip(s.fixed_deg, r.fixed_duration_s, strict=True):
        right.axhline(dur, ls="--", lw=0.8, color="0.5")
        right.annotate(f"fixed at {d:g}°", (r.theta2_deg[-1], dur), fontsize=8,
                       ha="right", va="bottom")
    right.set_xlabel("elbow angle θ2 [deg]")
    right.set_ylabel("shaper duration [s]")
    right.set_title("the time the shaper adds", fontsize=10)
    return fig


def summary(r: ShapingResult) -> dict:
    """The numbers the report quotes (JSON-ready)."""
    s = r.settings
    return {
        "kind": s.kind, "modes": list(s.modes), "move_deg": s.move_deg, "kp_v_per_rad": s.kp,
        "theta2_deg": r.theta2_deg.tolist(),
        "scheduled_ratio": r.scheduled_ratio.tolist(),
        "scheduled_accel_ratio": r.scheduled_accel_ratio.tolist(),
        "fixed": {f"{d:g}": r.fixed_ratio[k].tolist() for k, d in enumerate(s.fixed_deg)},
        "scheduled_duration_s": r.scheduled_duration_s.tolist(),
        "fixed_duration_s": {f"{d:g}": float(v)
                             for d, v in zip(s.fixed_deg, r.fixed_duration_s, strict=True)},
    }


def report_lines(s: dict | None) -> list[str]:
    """The report's input-shaping section, from :func:`summary` (empty without it)."""
    if not s:
        return []
    theta = np.asarray(s["theta2_deg"])
    own = 100 * np.asarray(s["scheduled_ratio"])
    accel = 100 * np.asarray(s["scheduled_accel_ratio"])
    dur = np.asarray(s["scheduled_duration_s"])
    rows = ["| θ2 [deg] | scheduled [%] | " + " | ".join(
        f"fixed at {d}° [%]" for d in s["fixed"]) + " | scheduled duration [s] |",
        "|---|---|" + "---|" * len(s["fixed"]) + "---|"]
    for i, deg in enumerate(theta):
        rows.append(f"| {deg:g} | {own[i]:.3g} | " + " | ".join(
            f"{100 * v[i]:.3g}" for v in s["fixed"].values()) + f" | {dur[i]:.3f} |")
    worst_fixed = {d: (float(theta[int(np.argmax(v))]), 100 * float(np.max(v)))
                   for d, v in s["fixed"].items()}
    modes = ",".join(map(str, s["modes"]))
    return [
        "## Input shaping scheduled on the elbow angle", "",
        "![Input shaping](shaping.png)", "",
        f"A {s['move_deg']:g}° step of the shoulder's reference angle (K_P = "
        f"{s['kp_v_per_rad']:g} V/rad, servo-in-the-loop model), shaped by a "
        f"{s['kind'].upper()} shaper on modes {modes} designed on the closed loop's poles at "
        "each angle, leaves at most "
        f"{own.max():.2g} % of the unshaped move's residual tip deflection over "
        f"{theta.min():g}–{theta.max():g}° (least {own.min():.2g} %). "
        + " ".join(f"The shaper fixed at {d}° leaves up to {w:.2g} % (at {a:g}°)."
                   for d, (a, w) in worst_fixed.items())
        + f" On the tip acceleration the scheduled shaper leaves {accel.min():.2g}–"
          f"{accel.max():.2g} %: the unshaped higher modes weigh ω² more there "
          "(docs/shaping.md). The shaper adds "
          f"{dur.min():.3g}–{dur.max():.3g} s to the move (a ZVD spans one damped period of "
          "each mode it shapes).", "",
        *rows, "", "The numbers are in shaping.csv.", ""]
