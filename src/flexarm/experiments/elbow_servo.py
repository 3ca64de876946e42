"""The locked-elbow assumption tested dynamically: both joints servo-driven.

The paper treats a high-gain elbow servo as a locked elbow. :mod:`flexarm.experiments.gain_map`
tests that statically (undamped springs, clamped shoulder). This study closes both servo loops
(:func:`flexarm.statespace.closed_loop` with ``kp = (K_P1, K_P2)``: each motor's back-EMF and
friction damp its own joint, the elbow's on the relative rotation psi2 - psi1) and compares the
damped closed-loop modes 1-3 with the locked-elbow closed loop at the same shoulder gain:

* the modes over elbow angle for a range of K_P2, beside the locked-elbow prediction;
* the gain beyond which the lock holds to ``tolerance`` in frequency (every mode 1-3, every
  angle), with damping, and the same with both motors' damping removed (K_b = c_v = 0);
* the modal damping ratios with the elbow motor as built, without its back-EMF (K_b2 = 0),
  and with the elbow locked;
* the K_P1 x K_P2 map of the worst frequency gap at one angle.

Modes are matched by order among the oscillatory poles with damping ratio below
:data:`HINGE_DAMPING`: the elbow hinge mode of the two-servo loop is heavily damped by the
elbow back-EMF (zeta 0.4-0.9 where it is oscillatory at all, two real poles at low gain) and
has no counterpart in the locked arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm import paper
from flexarm.experiments import Progress, new_figure, quiet, save_figure, write_csv
from flexarm.modes import system_modes
from flexarm.parameters import ArmParameters
from flexarm.servo import servo_stiffness, xi_for_stiffness
from flexarm.statespace import closed_loop, closed_loop_poles

__all__ = ["FULL", "HINGE_DAMPING", "QUICK", "ElbowServoResult", "ElbowServoSettings", "run"]

#: Oscillatory poles damped more than this are the elbow hinge mode, not modes 1-3 [-].
HINGE_DAMPING = 0.3


@dataclass(frozen=True)
class ElbowServoSettings:
    """Grids: elbow angles [deg], K_P2 and K_P1 [V/rad] (log), modes and tolerance."""

    theta2_deg: tuple[float, ...] = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
    elbow_kp_min: float = 1.0
    elbow_kp_max: float = 1e4
    n_elbow_kp: int = 33
    shown_elbow_kp: tuple[float, ...] = (10.0, paper.ELBOW_KP_V_PER_RAD, 200.0, 1000.0)
    shoulder_kp_min: float = 1.0
    shoulder_kp_max: float = 100.0
    n_shoulder_kp: int = 9
    map_theta2_deg: float = 45.0
    n_map_elbow_kp: int = 13
    n_modes: int = 3
    n_model_modes: int = 16
    tolerance: float = 0.01


FULL = ElbowServoSettings()
QUICK = ElbowServoSettings(theta2_deg=(0.0, 45.0, 90.0), n_elbow_kp=9, n_shoulder_kp=3,
                           n_map_elbow_kp=4, n_model_modes=12)


@dataclass(frozen=True)
class ElbowServoResult:
    """Arrays over (angle, K_P2, mode); gains [V/rad], frequencies [Hz], damping [-]."""

    settings: ElbowServoSettings
    theta2_deg: np.ndarray
    elbow_kp: np.ndarray
    frequency_hz: np.ndarray        # (n_theta, n_kp2, n_modes) both loops, as built
    damping_ratio: np.ndarray       # (n_theta, n_kp2, n_modes)
    no_back_emf_damping_ratio: np.ndarray  # the same with K_b2 = 0
    undamped_frequency_hz: np.ndarray      # both motors with K_b = c_v = 0
    locked_hz: np.ndarray           # (n_theta, n_modes) locked elbow, shoulder loop damped
    locked_damping_ratio: np.ndarray
    locked_undamped_hz: np.ndarray
    error: np.ndarray               # (n_kp2,) worst |f/f_locked - 1| over angles, modes
    undamped_error: np.ndarray
    kp_lock: float | None           # damped: the gain beyond which error <= tolerance
    kp_lock_undamped: float | None
    xi_lock: float | None
    error_at_paper_kp: float        # damped, at paper.ELBOW_KP_V_PER_RAD
    shoulder_kp: np.ndarray         # K_P1 x K_P2 map at map_theta2_deg
    map_elbow_kp: np.ndarray
    map_error: np.ndarray           # (n_kp1, n_map_kp2)


def _modes_of(poles, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The first n oscillatory poles damped less than HINGE_DAMPING (NaN where missing)."""
    keep = poles.damping_ratio < HINGE_DAMPING
    f, z = poles.frequency_hz[keep][:n], poles.damping_ratio[keep][:n]
    pad = n - f.size
    return (np.concatenate([f, np.full(pad, np.nan)]),
            np.concatenate([z, np.full(pad, np.nan)]))


def _sweep(params: ArmParameters, theta2: float, kp1: float, gains: np.ndarray, n: int,
           free) -> tuple[np.ndarray, np.ndarray]:
    out = [_modes_of(closed_loop_poles(closed_loop(params, theta2, (kp1, float(g)),
                                                   modes=free)), n) for g in gains]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


def _locked(params: ArmParameters, theta2: float, kp1: float, n: int,
            modes) -> tuple[np.ndarray, np.ndarray]:
    return _modes_of(closed_loop_poles(closed_loop(params, theta2, kp1, modes=modes)), n)


def _bases(params: ArmParameters, theta2: float, n_model: int):
    """Free-free and free-hub locked-elbow modes at one angle. The motors' K_b and c_v do
    not enter them (only the rotor inertia does), so every variant of the study shares them."""
    return (system_modes(params, theta2, n_model, shoulder_stiffness=0.0, elbow_stiffness=0.0),
            system_modes(params, theta2, n_model, shoulder_stiffness=0.0))


def lock_gain(gains: np.ndarray, error: np.ndarray, tolerance: float) -> float | None:
    """The gain beyond which ``error`` stays at or below ``tolerance`` (log-log interpolation
    at the last crossing); None if the last gain is still above it."""
    above = np.nonzero(~(error <= tolerance))[0]
    if above.size == 0:
        return float(gains[0])
    j = int(above[-1])
    if j == gains.size - 1:
        return None
    x0, x1 = np.log(gains[j]), np.log(gains[j + 1])
    y0, y1 = np.log(error[j]), np.log(error[j + 1])
    return float(np.exp(x0 + (np.log(tolerance) - y0) * (x1 - x0) / (y1 - y0)))


def run(params: ArmParameters, settings: ElbowServoSettings, out_dir, *,
        progress: Progress = quiet) -> ElbowServoResult:
    """Run the study; writes ``elbow_servo.csv``, ``elbow_servo_map.csv``, ``elbow_servo.png``."""
    s = settings
    kp1 = paper.SHOULDER_KP_V_PER_RAD
    theta = np.asarray(s.theta2_deg, dtype=float)
    gains = np.geomspace(s.elbow_kp_min, s.elbow_kp_max, s.n_elbow_kp)
    gains = np.unique(np.concatenate([gains, s.shown_elbow_kp]))
    no_emf = params.replace(motor2__back_emf_constant=0.0)
    bare = params.replace(motor1__back_emf_constant=0.0, motor1__viscous_friction=0.0,
                          motor2__back_emf_constant=0.0, motor2__viscous_friction=0.0)
    f, z, z_no, f_bare, lk_f, lk_z, lk_bare = [], [], [], [], [], [], []
    for deg in theta:
        th = math.radians(deg)
        free, locked = _bases(params, th, s.n_model_modes)
        a, b = _sweep(params, th, kp1, gains, s.n_modes, free)
        f.append(a)
        z.append(b)
        z_no.append(_sweep(no_emf, th, kp1, gains, s.n_modes, free)[1])
        f_bare.append(_sweep(bare, th, kp1, gains, s.n_modes, free)[0])
        a, b = _locked(params, th, kp1, s.n_modes, locked)
        lk_f.append(a)
        lk_z.append(b)
        lk_bare.append(_locked(bare, th, kp1, s.n_modes, locked)[0])
        progress(f"elbow servo: theta2 = {deg:g} deg, {3 * gains.size} two-servo loops")
    f, z, z_no, f_bare = map(np.array, (f, z, z_no, f_bare))
    lk_f, lk_z, lk_bare = map(np.array, (lk_f, lk_z, lk_bare))
    error = np.max(np.abs(f / lk_f[:, None, :] - 1), axis=(0, 2))
    undamped_error = np.max(np.abs(f_bare / lk_bare[:, None, :] - 1), axis=(0, 2))
    kp_lock = lock_gain(gains, error, s.tolerance)
    kp_lock_bare = lock_gain(gains, undamped_error, s.tolerance)
    xi_lock = (None if kp_lock is None
               else xi_for_stiffness(params, 2, servo_stiffness(params.motor2, kp_lock)))
    at_paper = float(error[int(np.argmin(np.abs(gains - paper.ELBOW_KP_V_PER_RAD)))])
    # the K_P1 x K_P2 map at one angle
    kp1s = np.geomspace(s.shoulder_kp_min, s.shoulder_kp_max, s.n_shoulder_kp)
    map_gains = np.geomspace(s.elbow_kp_min, s.elbow_kp_max, s.n_map_elbow_kp)
    th = math.radians(s.map_theta2_deg)
    free, locked = _bases(params, th, s.n_model_modes)
    rows = []
    for k in kp1s:
        ref = _locked(params, th, float(k), s.n_modes, locked)[0]
        fk = _sweep(params, th, float(k), map_gains, s.n_modes, free)[0]
        rows.append(np.max(np.abs(fk / ref - 1), axis=1))
    map_error = np.array(rows)
    progress(f"elbow servo: K_P1 x K_P2 map ({kp1s.size} x {map_gains.size}) done")
    result = ElbowServoResult(s, theta, gains, f, z, z_no, f_bare, lk_f, lk_z, lk_bare, error,
                              undamped_error, kp_lock, kp_lock_bare, xi_lock, at_paper, kp1s,
                              map_gains, map_error)
    n = s.n_modes
    write_csv(out_dir / "elbow_servo.csv",
              ["theta2_deg", "elbow_kp_v_per_rad",
               *[f"f{i + 1}_hz" for i in range(n)], *[f"zeta{i + 1}" for i in range(n)],
               *[f"zeta{i + 1}_no_elbow_back_emf" for i in range(n)],
               *[f"f{i + 1}_undamped_hz" for i in range(n)],
               *[f"f{i + 1}_locked_hz" for i in range(n)],
               *[f"zeta{i + 1}_locked" for i in range(n)]],
              [[float(theta[a]), float(gains[b]), *map(float, f[a, b]), *map(float, z[a, b]),
                *map(float, z_no[a, b]), *map(float, f_bare[a, b]), *map(float, lk_f[a]),
                *map(float, lk_z[a])]
               for a in range(theta.size) for b in range(gains.size)])
    write_csv(out_dir / "elbow_servo_map.csv",
              ["shoulder_kp_v_per_rad", "elbow_kp_v_per_rad", "worst_relative_gap_vs_locked"],
              [[float(kp1s[a]), float(map_gains[b]), float(map_error[a, b])]
               for a in range(kp1s.size) for b in range(map_gains.size)])
    save_figure(plot(result), out_dir / "elbow_servo.png")
    return result


def plot(result: ElbowServoResult):
    """Top: modes 1-3 over angle for several K_P2 against the locked elbow. Bottom: the gap
    against K_P2 (damped, undamped), modal damping (as built, no elbow back-EMF, locked), and
    the K_P1 x K_P2 map."""
    s = result.settings
    n = s.n_modes
    fig = new_figure(figsize=(4.2 * max(n, 3), 8.0))
    axes = fig.subplots(2, max(n, 3))
    shown = [int(np.argmin(np.abs(result.elbow_kp - g))) for g in s.shown_elbow_kp]
    for i in range(n):
        ax = axes[0, i]
        ax.plot(result.theta2_deg, result.locked_hz[:, i], "k--", lw=1.6, label="locked elbow")
        for c, j in enumerate(shown):
            ax.plot(result.theta2_deg, result.frequency_hz[:, j, i], color=f"C{c}", marker="o",
                    ms=3, lw=1, label=f"K_P2 = {result.elbow_kp[j]:.3g} V/rad")
        ax.set_xlabel("elbow angle θ2 [deg]")
        ax.set_ylabel(f"mode {i + 1} frequency [Hz]")
        ax.set_title(f"mode {i + 1}, both loops closed (K_P1 = "
                     f"{paper.SHOULDER_KP_V_PER_RAD:g} V/rad)", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    ax = axes[1, 0]
    ax.loglog(result.elbow_kp, result.error, color="C0", lw=1.8, label="with motor damping")
    ax.loglog(result.elbow_kp, result.undamped_error, color="C1", lw=1.2, ls="-.",
              label="K_b = c_v = 0 (springs only)")
    ax.axhline(s.tolerance, color="C3", ls="--", lw=1, label=f"{100 * s.tolerance:g} %")
    for value, color in ((result.kp_lock, "C0"), (result.kp_lock_undamped, "C1")):
        if value is not None:
            ax.axvline(value, color=color, lw=0.8, ls=":")
    ax.axvline(paper.ELBOW_KP_V_PER_RAD, color="0.5", lw=0.8, label="paper's K_P2")
    ax.set_xlabel("elbow gain K_P2 [V/rad]")
    ax.set_ylabel(f"worst |f / f_locked − 1|, modes 1–{n}")
    ax.set_title("two servos vs locked elbow", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax = axes[1, 1]
    a = int(np.argmin(np.abs(result.theta2_deg - s.map_theta2_deg)))
    for i in range(n):
        ax.semilogx(result.elbow_kp, result.damping_ratio[a, :, i], color=f"C{i}", lw=1.6,
                    label=f"mode {i + 1}")
        ax.semilogx(result.elbow_kp, result.no_back_emf_damping_ratio[a, :, i], color=f"C{i}",
                    lw=1, ls=":")
        ax.axhline(result.locked_damping_ratio[a, i], color=f"C{i}", lw=0.8, ls="--")
    ax.set_xlabel("elbow gain K_P2 [V/rad]")
    ax.set_ylabel("damping ratio ζ [-]")
    ax.set_title(f"θ2 = {result.theta2_deg[a]:g}°: solid as built, dotted K_b2 = 0, "
                 "dashed locked", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax = axes[1, 2]
    cs = ax.contourf(result.map_elbow_kp, result.shoulder_kp,
                     np.log10(np.maximum(result.map_error, 1e-12)), levels=12, cmap="viridis")
    ax.contour(result.map_elbow_kp, result.shoulder_kp, result.map_error,
               levels=[s.tolerance], colors="w", linewidths=1.5)
    fig.colorbar(cs, ax=ax, label="log10 worst gap vs locked (modes 1–3)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("elbow gain K_P2 [V/rad]")
    ax.set_ylabel("shoulder gain K_P1 [V/rad]")
    ax.set_title(f"θ2 = {s.map_theta2_deg:g}°, white: {100 * s.tolerance:g} %", fontsize=9)
    for extra in axes[0, n:]:
        extra.set_visible(False)
    return fig
