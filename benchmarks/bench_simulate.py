"""Benchmark of flexarm.simulate against control.forced_response.

One hour at a 1 kHz internal rate through the 20-state closed loop (10 free-hub modes,
shoulder servo K_P = 8.7 V/rad, theta2 = 0), ZOH-discretised; the same discrete system and
the same input go through :class:`flexarm.simulate.DiscreteSimulator` (in 60 s chunks, as
``simulate_experiment`` does) and through ``control.forced_response`` (one shot). Then the
time of one hour written to a log, in memory then written (``simulate_experiment`` +
``to_log``) and streamed (``simulate_to_log``), and the peak memory of a 10-hour
``simulate_experiment`` (100 Hz log). The peak RSS of the streamed command at 10 h and 100 h
is measured by ``bench_memory.py``.

Run: ``/tmp/venv/bin/python benchmarks/bench_simulate.py [--hours H] [--long-hours H]``.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
import tracemalloc

import control
import numpy as np
from _machine import describe

from flexarm import default_parameters
from flexarm.modes import system_modes
from flexarm.simulate import (
    DiscreteSimulator,
    simulate_experiment,
    simulate_to_log,
    zoh_discretise,
)
from flexarm.statespace import closed_loop

RATE_HZ = 1000.0
KP = 8.7


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0, help="record for the timing (1)")
    parser.add_argument("--long-hours", type=float, default=10.0,
                        help="record for the memory measurement (10)")
    args = parser.parse_args()

    print(f"machine: {describe()}")
    params = default_parameters()
    modes = system_modes(params, 0.0, 10, shoulder_stiffness=0.0)
    sys = closed_loop(params, 0.0, KP, modes=modes)
    i, o = sys.input_labels.index("v_n"), sys.output_labels.index("tip_accel")
    dt = 1.0 / RATE_HZ
    a, b = zoh_discretise(sys.A, sys.B[:, [i]], dt)
    c, d = sys.C[[o], :], sys.D[[o]][:, [i]]
    n = int(args.hours * 3600 * RATE_HZ)
    u = np.random.default_rng(0).standard_normal(n)
    print(f"model: {a.shape[0]} states; record: {n} samples ({args.hours:g} h at "
          f"{RATE_HZ:g} Hz)")

    start = time.perf_counter()
    sim = DiscreteSimulator(a, b, c, d)
    chunk = int(60 * RATE_HZ)
    ours = np.concatenate([sim.run(u[k:k + chunk])[0] for k in range(0, n, chunk)])
    t_ours = time.perf_counter() - start

    start = time.perf_counter()
    ref = control.forced_response(control.ss(a, b, c, d, dt), np.arange(n) * dt, u).outputs
    t_ref = time.perf_counter() - start

    rel = float(np.max(np.abs(ours - ref)) / np.max(np.abs(ref)))
    print(f"DiscreteSimulator:       {t_ours:8.3f} s")
    print(f"control.forced_response: {t_ref:8.3f} s")
    print(f"speed-up: {t_ref / t_ours:.0f}x; max |difference| / max |output| = {rel:.2e}")
    del ref, ours, u

    start = time.perf_counter()
    simulate_experiment(params, 0.0, KP, 3600.0 * args.hours, 100.0, seed=0, modes=modes)
    print(f"simulate_experiment, {args.hours:g} h (noise, model, DAQ): "
          f"{time.perf_counter() - start:.2f} s")

    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        simulate_experiment(params, 0.0, KP, 3600.0 * args.hours, 100.0, seed=0,
                            modes=modes).to_log(f"{folder}/a.csv")
        t_memory = time.perf_counter() - start
        start = time.perf_counter()
        simulate_to_log(f"{folder}/b.csv", params, 0.0, KP, 3600.0 * args.hours, 100.0,
                        seed=0, modes=modes)
        t_stream = time.perf_counter() - start
        with open(f"{folder}/a.csv", "rb") as a, open(f"{folder}/b.csv", "rb") as b:
            same = a.read() == b.read()
    print(f"{args.hours:g} h to a log: in memory then written {t_memory:.2f} s, streamed "
          f"{t_stream:.2f} s (byte-identical: {same}; most of it is formatting the CSV)")

    tracemalloc.start()
    start = time.perf_counter()
    exp = simulate_experiment(params, 0.0, KP, 3600.0 * args.long_hours, 100.0, seed=0,
                              modes=modes)
    elapsed = time.perf_counter() - start
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    held = exp.data.memory_usage(deep=True).sum()
    print(f"simulate_experiment, {args.long_hours:g} h: {elapsed:.1f} s; peak traced memory "
          f"{peak / 2**20:.0f} MiB (the 100 Hz log itself: {held / 2**20:.0f} MiB; the "
          f"1 kHz record would be {3600 * args.long_hours * RATE_HZ * 16 / 2**20:.0f} MiB)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process peak RSS (includes the forced_response run above): {rss:.0f} MiB")


if __name__ == "__main__":
    main()
