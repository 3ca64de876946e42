"""The N-link exact solver: sweep cost against N, and the two-link sweep against its baselines.

1. Cost against N: 91 configurations x 5 modes of chains of N = 1, 2, 3, 5 links (Table 2's
   link 1 repeated, locked joints at 0..90 deg, clamped shoulder), the exact solver
   (flexarm.chain.chain_eigenfrequencies, tol 1e-12). Printed per N and per link.
2. The two-link sweep users wait for (91 elbow angles x 5 modes, Table 2): the chain solver,
   the two-link solver it replaces (flexarm.modes with its own assembly and bracketing, the
   version before the chain solver, kept for system_modes) and the FE baseline: 20 Hermite
   elements per link, assembled once, only the shift-inverted symmetric eigensolve timed
   (the strongest form of benchmarks/bench_modes.py), with its accuracy.

Times are the best of several runs of CPU time (time.process_time), so that other processes
on a shared machine inflate them less than wall-clock time; the machine load is printed too.

Run: python benchmarks/bench_chain.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense problems: no thread pool

import dataclasses
import time

import numpy as np
import scipy.linalg
from _machine import describe

from flexarm import default_parameters, fem
from flexarm.chain import _assemble, _configurations, _solve, chain_eigenfrequencies
from flexarm.chain_parameters import ChainParameters


def best_time(func, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.process_time()
        func()
        times.append(time.process_time() - start)
    return min(times)


def old_two_link(params, theta2, n_modes):
    """The two-link solver before the chain solver: modes._two_link_assembly + modes._solve."""
    from flexarm import modes

    asm = modes._two_link_assembly(params, theta2, np.inf, np.inf)
    return modes._solve(asm, n_modes, 1e-12)[0]


def main() -> None:
    params = default_parameters()
    n_modes = 5
    angles = np.radians(np.arange(91.0))
    print(f"machine: {describe()}, load average {os.getloadavg()[0]:.1f}")

    print("1. cost against N (91 configurations x 5 modes, exact, tol 1e-12)")
    link = dataclasses.replace(params.link1, tip_mass=0.2, tip_inertia=2e-4)
    for n in (1, 2, 3, 5):
        chain = ChainParameters((link,) * n, (params.motor1,) * n)
        joint_angles = np.repeat(angles[:, None], n - 1, axis=1) / max(n - 1, 1)
        if n == 1:
            joint_angles = np.zeros((angles.size, 0))
        t = best_time(lambda c=chain, a=joint_angles: chain_eigenfrequencies(c, a, n_modes), 7)
        print(f"   N = {n}: {t * 1e3:7.1f} ms   {t * 1e3 / n:6.1f} ms per link")

    print("2. two-link sweep, Table 2: 91 elbow angles x 5 modes, clamped shoulder")
    two = ChainParameters.from_arm(params)
    exact = chain_eigenfrequencies(two, angles[:, None], n_modes).omega
    t_chain = best_time(lambda: chain_eigenfrequencies(two, angles[:, None], n_modes), 9)
    old = old_two_link(params, angles, n_modes)
    t_old = best_time(lambda: old_two_link(params, angles, n_modes), 9)
    # the same solve without argument checks and result objects: the solver alone
    ang, stiff = _configurations(two, angles[:, None], None)
    t_core = best_time(lambda: _solve(_assemble(two, ang, stiff), n_modes, 1e-12), 9)
    n_el = 20
    assembled = [fem.fe_matrices(params, t, n_elements=n_el) for t in angles]
    link1 = params.link1
    shift = link1.flexural_rigidity / (link1.mass_per_length * params.total_length**4)

    def fe_solve_only() -> np.ndarray:
        out = np.empty((angles.size, n_modes))
        for row, mats in enumerate(assembled):
            n = mats.n_dofs
            mu = scipy.linalg.eigh(mats.mass, mats.stiffness + shift * mats.mass,
                                   subset_by_index=[n - n_modes, n - 1], eigvals_only=True)
            out[row] = np.sqrt(1.0 / mu[::-1] - shift)
        return out

    err_fe = np.max(np.abs(fe_solve_only() - exact) / exact)
    t_fe = best_time(fe_solve_only, 5)
    print(f"   chain solver (all angles at once):  {t_chain * 1e3:7.1f} ms  "
          f"(assembly and solve only: {t_core * 1e3:.1f} ms); differs from the two-link "
          f"solver by {np.max(np.abs(exact / old - 1)):.1e}")
    print(f"   two-link solver (before):           {t_old * 1e3:7.1f} ms")
    print(f"   FE, {n_el} elements/link, eigensolve: {t_fe * 1e3:7.1f} ms  "
          f"max error {err_fe:.1e}")
    print(f"   ratios: two-link / chain {t_old / t_chain:.1f}x, FE / chain {t_fe / t_chain:.1f}x")


if __name__ == "__main__":
    main()
