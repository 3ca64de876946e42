"""Gain map: the two-link frequencies over elbow angle and shoulder servo gain, and how stiff
the elbow servo must be before the locked-elbow assumption holds to 1 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm import paper
from flexarm.experiments import TESTED_DEG, Progress, new_figure, quiet, save_figure, write_csv
from flexarm.modes import eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.servo import servo_stiffness, xi_for_stiffness

__all__ = ["FULL", "QUICK", "GainMapResult", "GainMapSettings", "run"]

@dataclass(frozen=True)
class GainMapSettings:
    """Grids: elbow angles [deg], shoulder K_P and elbow K_P [V/rad] (log), tolerance [-]."""

    theta2_step_deg: float = 5.0
    kp_min: float = 0.3
    kp_max: float = 300.0
    n_kp: int = 31
    elbow_kp_min: float = 0.1
    elbow_kp_max: float = 1e5
    n_elbow_kp: int = 61
    elbow_theta2_deg: tuple[float, ...] = TESTED_DEG
    n_modes: int = 3
    tolerance: float = 0.01


FULL = GainMapSettings()
QUICK = GainMapSettings(theta2_step_deg=15.0, n_kp=9, n_elbow_kp=25,
                        elbow_theta2_deg=(0.0, 45.0, 90.0))


@dataclass(frozen=True)
class GainMapResult:
    """frequency_hz (n_theta, n_kp, n_modes) with the shoulder spring from K_P; the elbow check."""

    settings: GainMapSettings
    theta2_deg: np.ndarray
    kp: np.ndarray
    frequency_hz: np.ndarray
    elbow_kp: np.ndarray
    elbow_error: np.ndarray  # (n_elbow_kp,) worst relative error vs locked, modes 1..n
    elbow_kp_for_tolerance: float | None
    elbow_xi_for_tolerance: float | None
    elbow_error_at_paper_kp: float  # worst error at the Appendix's elbow K_P (flexarm.paper)


def run(params: ArmParameters, settings: GainMapSettings, out_dir, *,
        progress: Progress = quiet) -> GainMapResult:
    """Run the study; writes ``gain_map.csv``, ``elbow_lock.csv`` and ``gain_map.png``."""
    s = settings
    theta = np.arange(0.0, 90.0 + 1e-9, s.theta2_step_deg)
    kp = np.geomspace(s.kp_min, s.kp_max, s.n_kp)
    tt, kk = np.meshgrid(theta, kp, indexing="ij")
    k1 = servo_stiffness(params.motor1, 1.0) * kk
    # with a spring-hinged shoulder the hub mode is mode 1: the first n modes, hub included
    frequency_hz = eigenfrequencies(params, np.radians(tt.ravel()), s.n_modes,
                            shoulder_stiffness=k1.ravel()).frequency_hz.reshape(
        theta.size, kp.size, s.n_modes)
    progress(f"gain map: {tt.size} (angle, K_P) configurations solved")
    elbow_kp = np.geomspace(s.elbow_kp_min, s.elbow_kp_max, s.n_elbow_kp)
    th_e = np.radians(np.asarray(s.elbow_theta2_deg))
    locked = eigenfrequencies(params, th_e, s.n_modes).frequency_hz
    t2, e2 = np.meshgrid(th_e, elbow_kp, indexing="ij")
    hinged = eigenfrequencies(params, t2.ravel(), s.n_modes,
                              elbow_stiffness=servo_stiffness(params.motor2, 1.0) * e2.ravel()
                              ).frequency_hz.reshape(th_e.size, elbow_kp.size, s.n_modes)
    error = np.max(np.abs(hinged - locked[:, None, :]) / locked[:, None, :], axis=(0, 2))
    ok = np.nonzero(error <= s.tolerance)[0]
    # the error falls monotonically with the gain: the first gain below tolerance
    kp_tol = None
    if ok.size:
        j = ok[0]
        if j == 0:
            kp_tol = float(elbow_kp[0])
        else:  # interpolate in log-log between the bracketing gains
            x0, x1 = np.log(elbow_kp[j - 1]), np.log(elbow_kp[j])
            y0, y1 = np.log(error[j - 1]), np.log(error[j])
            kp_tol = float(np.exp(x0 + (np.log(s.tolerance) - y0) * (x1 - x0) / (y1 - y0)))
    xi_tol = (None if kp_tol is None else
              xi_for_stiffness(params, 2, servo_stiffness(params.motor2, kp_tol)))
    at_paper = eigenfrequencies(params, th_e, s.n_modes, elbow_stiffness=servo_stiffness(
        params.motor2, paper.ELBOW_KP_V_PER_RAD)).frequency_hz
    error_paper = float(np.max(np.abs(at_paper - locked) / locked))
    progress("gain map: locked-elbow check done")
    result = GainMapResult(s, theta, kp, frequency_hz, elbow_kp, error, kp_tol, xi_tol, error_paper)
    write_csv(out_dir / "gain_map.csv",
              ["theta2_deg", "kp_v_per_rad", *[f"f{i + 1}_hz" for i in range(s.n_modes)]],
              [[float(theta[a]), float(kp[b]), *map(float, frequency_hz[a, b])]
               for a in range(theta.size) for b in range(kp.size)])
    write_csv(out_dir / "elbow_lock.csv",
              ["elbow_kp_v_per_rad", "elbow_stiffness_n_m_per_rad",
               "worst_relative_error_vs_locked"],
              [[float(g), servo_stiffness(params.motor2, float(g)), float(e)]
               for g, e in zip(elbow_kp, error)])
    save_figure(plot(result), out_dir / "gain_map.png")
    return result


def plot(result: GainMapResult):
    """Contours of modes 1..n over (K_P, theta2), and the locked-elbow error against K_P2."""
    s = result.settings
    fig = new_figure(figsize=(4.2 * (s.n_modes + 1), 4.2))
    axes = fig.subplots(1, s.n_modes + 1)
    for i in range(s.n_modes):
        ax = axes[i]
        cs = ax.contourf(result.kp, result.theta2_deg, result.frequency_hz[:, :, i], levels=14,
                         cmap="viridis")
        ax.contour(result.kp, result.theta2_deg, result.frequency_hz[:, :, i], levels=14,
                   colors="k", linewidths=0.3)
        fig.colorbar(cs, ax=ax, label=f"mode {i + 1} frequency [Hz]")
        ax.set_xscale("log")
        ax.set_xlabel("shoulder gain K_P [V/rad]")
        ax.set_ylabel("elbow angle θ2 [deg]")
        ax.set_title(f"mode {i + 1}, shoulder spring from A3", fontsize=9)
    ax = axes[-1]
    ax.loglog(result.elbow_kp, result.elbow_error, color="C0", lw=1.8)
    ax.axhline(s.tolerance, color="C3", ls="--", lw=1, label=f"{100 * s.tolerance:g} %")
    if result.elbow_kp_for_tolerance is not None:
        ax.axvline(result.elbow_kp_for_tolerance, color="0.4", lw=1,
                   label=f"K_P2 = {result.elbow_kp_for_tolerance:.3g} V/rad "
                         f"(ξ2 = {result.elbow_xi_for_tolerance:.3g})")
    ax.set_xlabel("elbow gain K_P2 [V/rad]")
    ax.set_ylabel(f"worst |f − f_locked| / f_locked, modes 1–{s.n_modes}")
    ax.set_title("elbow servo vs locked elbow", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig
