"""The N-link exact solver: sweep cost against N, and the two-link sweep against its baselines.

1. Cost against N: 91 configurations x 5 modes of chains of N = 1, 2, 3, 5, 8 links (Table
   2's link 1 with a tip body, repeated; every joint angle swept together over 0..90 deg /
   (N-1), locked joints, clamped shoulder), the exact solver
   (flexarm.chain.chain_eigenfrequencies, tol 1e-12). Printed per N and per link, and for
   N >= 3 with each of the two counts forced (on K in the chain's coordinates, whose cost
   grows as N^3, and link by link, as N): the solver uses the first up to 6 coordinates.
   All of them are timed in turn, one call each per round, 15 rounds.
2. The two-link sweep users wait for (91 elbow angles x 5 modes, Table 2, clamped shoulder):
   - the chain solver as it runs (a sweep continued from every sixth configuration);
   - the same solver with every configuration started from its own Ritz model (the path
     before continuation);
   - the frozen two-link solver the N-link one replaced (tests/two_link_reference.py: its
     own assembly, bisection on the count);
   - the FE baseline: 20 Hermite elements per link (2e-6 accuracy), assembled once, only the
     shift-inverted symmetric eigensolve timed, with single-threaded BLAS;
   - a floor of this kind of solver: the beams' dynamic-stiffness entries (three
     transcendental functions per beam) at the points the search evaluates, once;
   and the largest differences between them.

Times: CPU time of this process (time.process_time) and wall-clock time, the minimum over
the repeats (the least disturbed run) and the median; the machine and its load average are
printed, since a loaded shared machine inflates both.

Run: nice python benchmarks/bench_chain.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense problems: no thread pool

import dataclasses
import sys
from pathlib import Path
from unittest import mock

import numpy as np
from _machine import describe
from _timing import fe_sweep_baseline, load, timed, timed_together

import flexarm.chain as chain_module
from flexarm import default_parameters
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import ChainParameters
from flexarm.dynamic_stiffness import _entry_array

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from two_link_reference import reference_eigenfrequencies


def every_configuration_from_ritz(func):
    """func() with continuation switched off (each configuration from its Ritz start)."""
    with mock.patch.object(chain_module, "_CONTINUE_FROM", sys.maxsize):
        return func()


def with_dense_limit(limit: int, func):
    """func() with chains of up to ``limit`` coordinates counted on K, longer link by link."""
    with mock.patch.object(chain_module, "_DENSE_LIMIT", limit):
        return func()


def evaluated_points(func) -> np.ndarray:
    """beta L of every beam (n_beams, P) at the P points where func()'s root search
    evaluates the count."""
    seen = []
    honest = chain_module._evaluate

    def spy(chain, omega, index=None):
        seen.append(chain.beam_x(omega))
        return honest(chain, omega, index)

    with mock.patch.object(chain_module, "_evaluate", spy):
        func()
    return np.concatenate(seen, axis=-1)


def main() -> None:
    params = default_parameters()
    n_modes = 5
    angles = np.radians(np.arange(91.0))
    print(f"machine: {describe()}")
    print(f"at start: {load()}")

    print("1. cost against N (91 configurations x 5 modes, exact, tol 1e-12)")
    link = dataclasses.replace(params.link1, tip_mass=0.2, tip_inertia=2e-4)
    calls = {}
    for n in (1, 2, 3, 5, 8):
        chain = ChainParameters((link,) * n, (params.motor1,) * n)
        joint_angles = np.repeat(angles[:, None], n - 1, axis=1) / max(n - 1, 1)
        calls[(n, "")] = lambda c=chain, a=joint_angles: chain_eigenfrequencies(c, a, n_modes)
        if n >= 3:
            for name, limit in (("on K", sys.maxsize), ("link by link", 0)):
                calls[(n, name)] = lambda c=chain, a=joint_angles, k=limit: with_dense_limit(
                    k, lambda: chain_eigenfrequencies(c, a, n_modes))
    times = timed_together(calls, 15)  # in turn: a burst of load falls on every N alike
    for (n, name), t in times.items():
        if name:
            print(f"      counted {name:12s}: CPU min {t.cpu_min * 1e3:7.2f} ms")
        else:
            print(f"   N = {n}: {t}   CPU min per link {t.cpu_min * 1e3 / n:5.2f} ms")

    print("2. two-link sweep, Table 2: 91 elbow angles x 5 modes, clamped shoulder")
    two = ChainParameters.from_arm(params)

    def sweep() -> np.ndarray:
        return chain_eigenfrequencies(two, angles[:, None], n_modes).omega

    exact = sweep()
    t_chain = timed(sweep, 41)
    ritz = every_configuration_from_ritz(sweep)
    t_ritz = timed(lambda: every_configuration_from_ritz(sweep), 21)
    old, _ = reference_eigenfrequencies(params, angles, n_modes)
    t_old = timed(lambda: reference_eigenfrequencies(params, angles, n_modes), 9)
    n_el = 20
    fe_solve = fe_sweep_baseline(params, angles, n_modes, n_el)
    err_fe = np.max(np.abs(fe_solve() - exact) / exact)
    t_fe = timed(fe_solve, 9, warmup=1)
    print(f"   chain solver, continued sweep:  {t_chain}")
    print(f"   each angle from its Ritz start: {t_ritz}   differs by "
          f"{np.max(np.abs(ritz / exact - 1)):.1e}")
    print(f"   frozen two-link solver:         {t_old}   differs by "
          f"{np.max(np.abs(old / exact - 1)):.1e}")
    print(f"   FE, {n_el} elements/link, solve:  {t_fe}   max error {err_fe:.1e}")
    x = evaluated_points(sweep)
    t_floor = timed(lambda: _entry_array(x), 41)
    print(f"   floor, the beams' entries at the {x.shape[1]} points evaluated: {t_floor}")
    print(f"   CPU-min ratios: Ritz-start / continued {t_ritz.cpu_min / t_chain.cpu_min:.1f}x, "
          f"two-link / continued {t_old.cpu_min / t_chain.cpu_min:.1f}x, "
          f"FE / continued {t_fe.cpu_min / t_chain.cpu_min:.1f}x, "
          f"continued / floor {t_chain.cpu_min / t_floor.cpu_min:.1f}x")
    print(f"at end: {load()}")


if __name__ == "__main__":
    main()
