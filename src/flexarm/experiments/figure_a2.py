"""Figure A2: single-link eigenvalues against the servo gain K_P (Appendix).

Each link on its own (docs/model.md, "Single link"): its hub on the ground with the servo spring
k = N_g K_m K_P / R_a (A3), its tip bodies and offsets. The first four eigenvalues are
plotted against K_P with the clamped-free (K_P -> inf) and pinned-free (K_P = 0) values of
the same link as reference lines, and the K_P that gives xi = 50 by eq. (A4) is set beside
the paper's K_P of the shoulder and of the elbow (:mod:`flexarm.paper`) for several choices
of the length L.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flexarm import paper
from flexarm.experiments import Progress, new_figure, quiet, save_figure, write_csv
from flexarm.modes import single_link_eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.servo import gain_for_xi, servo_stiffness

__all__ = ["FULL", "QUICK", "FigureA2Result", "FigureA2Settings", "run"]

#: The Appendix's gains for xi = 50 [V/rad], by joint (1 shoulder, 2 elbow).
_PAPER_KP = {1: paper.SHOULDER_KP_V_PER_RAD, 2: paper.ELBOW_KP_V_PER_RAD}


@dataclass(frozen=True)
class FigureA2Settings:
    """Settings: the K_P sweep [V/rad] (log-spaced), modes, and xi of the near-clamped gain."""

    kp_min: float = 1e-2
    kp_max: float = 1e4
    n_kp: int = 121
    n_modes: int = 4
    xi: float = paper.XI


FULL = FigureA2Settings()
QUICK = FigureA2Settings(n_kp=25)


@dataclass(frozen=True)
class FigureA2Result:
    """lam[link] (n_kp, n_modes) with lambda_l = L_l (m_l omega^2 / EI_l)^(1/4); references."""

    settings: FigureA2Settings
    kp: np.ndarray
    lam: dict[int, np.ndarray]
    clamped: dict[int, np.ndarray]
    pinned: dict[int, np.ndarray]
    kp_xi: dict[int, dict[str, float]]  # link -> {length label: K_P}
    #: link -> the reference length L [m] for which eq. (A4) gives the paper's K_P at xi
    length_for_paper_kp: dict[int, float] = field(default_factory=dict)


def _link_lambda(params: ArmParameters, link: int, omega: np.ndarray) -> np.ndarray:
    lk = params.link(link)
    return lk.length * (lk.mass_per_length * omega**2 / lk.flexural_rigidity) ** 0.25


def run(params: ArmParameters, settings: FigureA2Settings, out_dir, *,
        progress: Progress = quiet) -> FigureA2Result:
    """Run the study; writes ``figure_a2.csv``, ``figure_a2_kp_xi50.csv``, ``figure_a2.png``."""
    s = settings
    kp = np.geomspace(s.kp_min, s.kp_max, s.n_kp)
    lam, clamped, pinned, kp_xi, length_for_paper = {}, {}, {}, {}, {}
    for link in (1, 2):
        k = servo_stiffness(params.motor(link), 1.0) * kp
        om = single_link_eigenfrequencies(params, link, k, s.n_modes).omega
        lam[link] = _link_lambda(params, link, om)
        clamped[link] = _link_lambda(params, link, single_link_eigenfrequencies(
            params, link, math.inf, s.n_modes).omega[0])
        pinned[link] = _link_lambda(params, link, single_link_eigenfrequencies(
            params, link, 0.0, s.n_modes).omega[0])
        lengths = {"L = L1 + L2": params.total_length, "L = L_l": params.link(link).length}
        kp_xi[link] = {name: gain_for_xi(params, link, s.xi, length)
                       for name, length in lengths.items()}
        # eq. (A4): K_P = xi EI / (L k_per_volt) is proportional to 1/L
        length_for_paper[link] = gain_for_xi(params, link, s.xi, 1.0) / _PAPER_KP[link]
        progress(f"figure A2: link {link} swept over {kp.size} gains")
    result = FigureA2Result(s, kp, lam, clamped, pinned, kp_xi, length_for_paper)
    write_csv(out_dir / "figure_a2.csv",
              ["kp_v_per_rad", *[f"link{lk}_lambda{i + 1}" for lk in (1, 2)
                                 for i in range(s.n_modes)]],
              [[float(kp[j]), *map(float, lam[1][j]), *map(float, lam[2][j])]
               for j in range(kp.size)])
    write_csv(out_dir / "figure_a2_kp_xi50.csv",
              ["servo", "length_choice", "length_m", "kp_v_per_rad", "paper_kp_v_per_rad"],
              [[("shoulder", "elbow")[lk - 1], name,
                params.total_length if "L1 + L2" in name else params.link(lk).length,
                value, _PAPER_KP[lk]] for lk in (1, 2) for name, value in kp_xi[lk].items()])
    save_figure(plot(result), out_dir / "figure_a2.png")
    return result


def plot(result: FigureA2Result):
    """Two panels (shoulder, elbow): lambda_i against K_P with reference lines."""
    fig = new_figure(figsize=(11, 4.6))
    axes = fig.subplots(1, 2, sharey=False)
    for ax, link, title in zip(axes, (1, 2), ("(a) shoulder servo, link 1 alone",
                                             "(b) elbow servo, link 2 alone")):
        for i in range(result.settings.n_modes):
            ax.semilogx(result.kp, result.lam[link][:, i], color=f"C{i}", lw=1.8,
                        label=f"mode {i + 1}")
            ax.axhline(result.clamped[link][i], color=f"C{i}", ls="--", lw=0.9)
            ax.axhline(result.pinned[link][i], color=f"C{i}", ls=":", lw=0.9)
        ax.plot([], [], "k--", lw=0.9, label="clamped-free (K_P → ∞)")
        ax.plot([], [], "k:", lw=0.9, label="pinned-free (K_P = 0)")
        kp_sum = result.kp_xi[link]["L = L1 + L2"]
        ax.axvline(kp_sum, color="0.4", lw=1)
        ax.axvline(_PAPER_KP[link], color="C3", lw=1, ls="-.")
        ax.text(kp_sum, ax.get_ylim()[1] * 0.97, f" ξ=50: {kp_sum:.1f}", fontsize=7,
                va="top", color="0.3")
        ax.text(_PAPER_KP[link], ax.get_ylim()[1] * 0.90, f" paper: {_PAPER_KP[link]}",
                fontsize=7, va="top", color="C3")
        ax.set_xlabel("servo gain K_P [V/rad]")
        ax.set_ylabel("eigenvalue λ_l = L_l (m_l ω² / EI_l)^¼ [-]")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper left")
    return fig
