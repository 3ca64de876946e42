"""Calibration of 3 parameters on 7 elbow angles x 3 modes: wall time and model evaluations.

The data: exact eigenfrequencies (clamped shoulder, locked elbow) of an arm with EI x 0.93
on both links and the payload x 1.15, at 0, 15, ..., 90 deg, plus Gaussian noise of 0.1 % of
each frequency; free EI1, EI2 and tip_mass2, started from Table 2. One "model evaluation" is
the exact solver run at all 7 angles (one batched Wittrick-Williams call). The Jacobian is by
forward differences in ln p (step 1e-6, against the solver's 1e-12 root bracket: a relative
derivative error ~1e-6), so each Gauss-Newton step costs 1 + 3 evaluations; an analytic
Jacobian from the modes' energy products would cost one mode-shape solve per angle instead of
three frequency solves, which does not pay at 3 parameters (docs/calibration.md).

Also the same fit on the damped closed-loop poles (K_P = 8.7 V/rad, 8 free-hub modes), where an
evaluation is 7 state-space builds and eigenvalue problems.

Run: python benchmarks/bench_calibrate.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small dense problems: no thread pool

import time

import numpy as np
import pandas as pd
from _machine import describe

from flexarm import default_parameters
from flexarm.calibrate import calibrate, model_frequencies_hz

FREE = ("EI1", "EI2", "tip_mass2")


def data(arm, kp=None, model="exact") -> pd.DataFrame:
    deg = np.arange(0.0, 91.0, 15.0)
    gains = None if kp is None else np.full(deg.shape, kp)
    freq = model_frequencies_hz(arm, np.radians(deg), gains, n_modes=3, model=model)
    sigma = 1e-3 * freq
    noise = np.random.default_rng(0).standard_normal(freq.shape)
    return pd.DataFrame({"theta2_deg": np.repeat(deg, 3),
                         "kp_v_per_rad": np.nan if kp is None else kp,
                         "mode": np.tile([1, 2, 3], deg.size),
                         "frequency_hz": (freq + sigma * noise).ravel(),
                         "frequency_std_hz": sigma.ravel()})


def run(table, params, model, repeat):
    times, result = [], None
    for _ in range(repeat):
        start = time.perf_counter()
        result = calibrate(table, FREE, params, model=model)
        times.append(time.perf_counter() - start)
    return min(times), result


def main() -> None:
    params = default_parameters()
    truth = params.replace(link1__flexural_rigidity=0.93 * params.link1.flexural_rigidity,
                           link2__flexural_rigidity=0.93 * params.link2.flexural_rigidity,
                           link2__tip_mass=1.15 * params.link2.tip_mass)
    expected = np.array([truth.link1.flexural_rigidity, truth.link2.flexural_rigidity,
                         truth.link2.tip_mass])
    theta = np.radians(np.arange(0.0, 91.0, 15.0))
    start = time.perf_counter()
    for _ in range(20):
        model_frequencies_hz(params, theta, n_modes=3)
    one_eval = (time.perf_counter() - start) / 20

    print(f"machine: {describe()}")
    print("calibration: 3 free (EI1, EI2, tip_mass2), 7 angles x 3 modes, sigma 0.1 %")
    for label, kp, model, repeat in (("exact, clamped shoulder", None, "exact", 3),
                                     ("closed-loop poles, K_P 8.7", 8.7, "closed_loop", 1)):
        table = data(truth, kp, model)
        wall, result = run(table, params, model, repeat)
        err = (result.estimate - expected) / result.std_error
        print(f"{label:28s} wall {wall:6.2f} s   model evaluations "
              f"{result.n_model_evaluations:3d}   chi^2 {result.chi_square:5.2f} / "
              f"{result.dof} dof   errors {np.array2string(err, precision=2)} sigma")
    print(f"one exact evaluation (7 angles x 3 modes): {one_eval * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
