"""The printed boundary conditions (eqs. 7-14) against the consistent model.

For each elbow angle, the frequencies of modes 1-3 from the consistent model, from the
equations as printed, and from the consistent model with each single correction removed (so
each difference's own effect shows), with a clamped and with the servo's spring-hinged
shoulder (the hub-offset terms matter only when the hub moves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm import paper
from flexarm.experiments import Progress, new_figure, quiet, save_figure, write_csv
from flexarm.modes import eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.printed import CORRECTIONS, printed_eigenfrequencies
from flexarm.servo import servo_stiffness

__all__ = ["FULL", "QUICK", "PrintedResult", "PrintedSettings", "run"]


@dataclass(frozen=True)
class PrintedSettings:
    """Elbow angles [deg], shoulder servo gain for the spring-hinged case [V/rad], modes."""

    theta2_deg: tuple[float, ...] = (0.0, 45.0, 90.0)
    kp: float = paper.SHOULDER_KP_V_PER_RAD
    n_modes: int = 3


FULL = PrintedSettings()
QUICK = PrintedSettings(theta2_deg=(0.0, 90.0))


@dataclass(frozen=True)
class PrintedResult:
    """rows: one per (shoulder, angle, variant) with the frequencies and % vs consistent."""

    settings: PrintedSettings
    rows: list[dict]


def run(params: ArmParameters, settings: PrintedSettings, out_dir, *,
        progress: Progress = quiet) -> PrintedResult:
    """Run the study; writes ``printed_bcs.csv`` and ``printed_bcs.png``."""
    s = settings
    rows = []
    variants = [("printed", ())] + [(f"without {c}", tuple(set(CORRECTIONS) - {c}))
                                    for c in CORRECTIONS]
    for shoulder, k1 in (("clamped", math.inf),
                         ("spring-hinged", servo_stiffness(params.motor1, s.kp))):
        n_exact = s.n_modes + (0 if math.isinf(k1) else 1)
        for deg in s.theta2_deg:
            th = math.radians(deg)
            exact = eigenfrequencies(params, th, n_exact,
                                     shoulder_stiffness=k1).frequency_hz[0]
            rows.append({"shoulder": shoulder, "theta2_deg": deg, "variant": "consistent",
                         "frequency_hz": exact, "change_pct": np.zeros(n_exact)})
            for name, corr in variants:
                f = printed_eigenfrequencies(params, th, n_exact, corrections=corr,
                                             shoulder_stiffness=k1)
                rows.append({"shoulder": shoulder, "theta2_deg": deg, "variant": name,
                             "frequency_hz": f, "change_pct": 100 * (f - exact) / exact})
        progress(f"printed boundary conditions: {shoulder} shoulder done")
    result = PrintedResult(s, rows)
    n = s.n_modes + 1
    write_csv(out_dir / "printed_bcs.csv",
              ["shoulder", "theta2_deg", "variant", *[f"f{i + 1}_hz" for i in range(n)],
               *[f"change{i + 1}_pct" for i in range(n)]],
              [[r["shoulder"], r["theta2_deg"], r["variant"],
                *[float(v) for v in r["frequency_hz"]] + [None] * (n - r["frequency_hz"].size),
                *[float(v) for v in r["change_pct"]] + [None] * (n - r["frequency_hz"].size)]
               for r in rows])
    save_figure(plot(result), out_dir / "printed_bcs.png")
    return result


def plot(result: PrintedResult):
    """Bars: % change of modes 1-3 (clamped shoulder) for each printed variant and angle."""
    s = result.settings
    rows = [r for r in result.rows if r["shoulder"] == "clamped" and r["variant"] != "consistent"]
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    fig = new_figure(figsize=(10, 4))
    axes = fig.subplots(1, len(s.theta2_deg), sharey=True)
    axes = np.atleast_1d(axes)
    width = 0.8 / len(variants)
    for ax, deg in zip(axes, s.theta2_deg):
        for v_i, variant in enumerate(variants):
            r = next(r for r in rows if r["theta2_deg"] == deg and r["variant"] == variant)
            x = np.arange(s.n_modes) + (v_i - (len(variants) - 1) / 2) * width
            ax.bar(x, r["change_pct"][: s.n_modes], width, label=variant, color=f"C{v_i}")
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(np.arange(s.n_modes), [f"mode {i + 1}" for i in range(s.n_modes)])
        ax.set_title(f"θ2 = {deg:g}°", fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("frequency change vs consistent model [%]")
    axes[-1].legend(fontsize=7)
    fig.suptitle("Printed boundary conditions (eqs. 7–14) vs the consistent model, "
                 "clamped shoulder")
    return fig
