"""Shared harness of the solver benchmarks: repeated timing and the FE sweep baseline.

Times are taken as both CPU time of this process (time.process_time, which other processes
on a shared machine inflate less) and wall-clock time; a benchmark quotes the minimum over
the repeats (the run least disturbed) and the median, with the machine's load average.
"""

from __future__ import annotations

import os
import statistics
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from flexarm import fem


@dataclass(frozen=True)
class Timing:
    """Seconds per call over the repeats: CPU and wall clock, minimum and median."""

    cpu_min: float
    cpu_median: float
    wall_min: float
    wall_median: float

    def __str__(self) -> str:
        return (f"CPU min {self.cpu_min * 1e3:7.2f} ms (median {self.cpu_median * 1e3:7.2f}), "
                f"wall min {self.wall_min * 1e3:7.2f} ms (median {self.wall_median * 1e3:7.2f})")


def timed(func, repeat: int, warmup: int = 2) -> Timing:
    """Time ``func()`` ``repeat`` times after ``warmup`` untimed calls."""
    for _ in range(warmup):
        func()
    cpu, wall = [], []
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        func()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return Timing(min(cpu), statistics.median(cpu), min(wall), statistics.median(wall))


def timed_together(funcs: dict, repeat: int, warmup: int = 2) -> dict:
    """Time every ``funcs[name]()`` ``repeat`` times, one call of each in turn (so that a
    burst of load on a shared machine falls on all of them alike)."""
    for _ in range(warmup):
        for func in funcs.values():
            func()
    cpu = {name: [] for name in funcs}
    wall = {name: [] for name in funcs}
    for _ in range(repeat):
        for name, func in funcs.items():
            c0, w0 = time.process_time(), time.perf_counter()
            func()
            cpu[name].append(time.process_time() - c0)
            wall[name].append(time.perf_counter() - w0)
    return {name: Timing(min(cpu[name]), statistics.median(cpu[name]), min(wall[name]),
                         statistics.median(wall[name])) for name in funcs}


def load() -> str:
    """The machine's load averages (1, 5, 15 min)."""
    return "load average " + ", ".join(f"{v:.1f}" for v in os.getloadavg())


def fe_sweep_baseline(params, theta2: np.ndarray, n_modes: int, n_elements: int):
    """The FE sweep in its strongest form: K, M of every angle assembled once (not timed),
    returning the function that runs only the shift-inverted symmetric eigensolve of each
    (eigenvalues only, as ``fem.fe_modes`` does) and gives omega (n_angles, n_modes)."""
    assembled = [fem.fe_matrices(params, t, n_elements=n_elements) for t in theta2]
    link1 = params.link1
    shift = link1.flexural_rigidity / (link1.mass_per_length * params.total_length**4)

    def solve() -> np.ndarray:
        out = np.empty((len(assembled), n_modes))
        for row, mats in enumerate(assembled):
            n = mats.n_dofs
            mu = scipy.linalg.eigh(mats.mass, mats.stiffness + shift * mats.mass,
                                   subset_by_index=[n - n_modes, n - 1], eigvals_only=True)
            out[row] = np.sqrt(1.0 / mu[::-1] - shift)
        return out

    return solve
