"""Exact eigenfrequency sweep against the finite-element model, side by side.

91 elbow angles x 5 modes of the Table 2 arm (clamped shoulder), the exact solver with its
root bracket at 1e-12 relative, against the FE model on the coarsest mesh that reaches 1e-6
relative on all 455 frequencies (FE converges from above as h^4). Prints both times, their
ratio and the accuracy of each. The FE baseline is timed twice: as a user calls it
(``fe_modes`` per angle: assembly and solve) and in its fair, strongest form (the K, M
matrices of every angle assembled once, outside the timed loop; only the generalized
symmetric eigensolve, eigenvalues only, in the shift-inverted form ``fe_modes`` uses, is
timed). Times as in benchmarks/_timing.py (CPU and wall clock, minimum and median).

Run: nice python benchmarks/bench_modes.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense problems: no thread pool

import numpy as np
from _machine import describe
from _timing import fe_sweep_baseline, load, timed
from scipy.optimize import brentq

from flexarm import default_parameters, fem
from flexarm.modes import eigenfrequencies


def main() -> None:
    params = default_parameters()
    theta2 = np.radians(np.arange(91.0))
    n_modes = 5
    exact = eigenfrequencies(params, theta2, n_modes, tol=1e-12).omega
    t_exact = timed(lambda: eigenfrequencies(params, theta2, n_modes, tol=1e-12), 21)

    def fe_sweep(n_el: int) -> np.ndarray:
        return np.array([fem.fe_modes(params, t, n_modes, n_elements=n_el).omega
                         for t in theta2])

    for n_el in (8, 12, 16, 20, 24, 32, 48):
        err = np.max(np.abs(fe_sweep(n_el) - exact) / exact)
        if err <= 1e-6:
            break
    t_fe = timed(lambda: fe_sweep(n_el), 3, warmup=0)

    fe_solve_only = fe_sweep_baseline(params, theta2, n_modes, n_el)
    err_solve = np.max(np.abs(fe_solve_only() - exact) / exact)
    t_fe_solve = timed(fe_solve_only, 5, warmup=1)

    # the exact solver's own accuracy, on the uniform beam against cos l cosh l = -1
    p = default_parameters()
    bare = {f"{lk}__{k}": 0.0 for lk in ("link1", "link2")
            for k in ("hub_inertia", "tip_mass", "tip_inertia", "hub_offset", "tip_offset")}
    u = p.replace(**bare, link2__length=p.link1.length, link2__beam_mass=p.link1.beam_mass,
                  link2__flexural_rigidity=p.link1.flexural_rigidity)
    lam = eigenfrequencies(u, 0.0, n_modes).lam[0]
    ref = [brentq(lambda x: np.cos(x) + 1 / np.cosh(x), (k + 0.5) * np.pi - 1.4,
                  (k + 0.5) * np.pi + 1.4, xtol=1e-15) for k in range(n_modes)]
    exact_err = np.max(np.abs(lam - ref) / ref)

    print(f"machine: {describe()}, {load()}")
    print(f"sweep: {theta2.size} elbow angles x {n_modes} modes, Table 2, clamped shoulder")
    print(f"exact (Wittrick-Williams, tol 1e-12): {t_exact}   textbook error {exact_err:.1e}")
    print(f"FE ({n_el} Hermite elements/link):     {t_fe}   max error vs exact {err:.1e}")
    print(f"FE, assembled once, eigensolve only:  {t_fe_solve}   max error vs exact "
          f"{err_solve:.1e}")
    print(f"CPU-min ratio FE / exact: {t_fe.cpu_min / t_exact.cpu_min:.1f}x (fe_modes per "
          f"angle), {t_fe_solve.cpu_min / t_exact.cpu_min:.1f}x (fair: assembly once, the "
          "strongest baseline)")


if __name__ == "__main__":
    main()
