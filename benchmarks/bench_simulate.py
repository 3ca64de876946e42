"""Benchmark of flexarm.simulate against the best available baselines and the physical floor.

One hour at a 1 kHz internal rate through the 20-state closed loop (10 free-hub modes,
shoulder servo K_P = 8.7 V/rad, theta2 = 0), ZOH-discretised. The same discrete system and the
same input go through

* :class:`flexarm.simulate.DiscreteSimulator` (in 60 s chunks, as ``simulate_experiment``
  does);
* ``scipy.signal.lfilter`` per mode: the system diagonalised, each complex pair (or real
  pole) of A one real second-order (first-order) section, the sections run side by side (one
  compiled ``lfilter`` loop each) and summed with D u: the strongest baseline;
* ``scipy.signal.dlsim`` and ``control.forced_response`` (both a Python-level loop or close
  to it), on a shorter record (``--short-hours``) and scaled linearly to the full one.

Each ratio is printed, with the physical floor: the flops of the recursion in modal
(block-diagonal) form, 7 n N for n states over N samples (per 2-state block and sample: a
2x2 rotation-scaling, 6 flops, the input, 2, and the output, 4 = 12 per mode, 14 with its
bookkeeping; the dense form would be 2 n^2 N), divided by this machine's flop rate measured by
a numpy float64 matmul. The target is the simulator within 3x that floor.

Then the time of one hour written to a log, in memory then written (``simulate_experiment`` +
``to_log``) and streamed (``simulate_experiment``), and the peak memory of a 10-hour
``simulate_experiment`` (100 Hz log). The peak RSS of the streamed command at 10 h and 100 h
is measured by ``bench_memory.py``; the write rate and the long-record commands by
``bench_long_records.py``.

Run: ``python benchmarks/bench_simulate.py [--hours H] [--short-hours H] [--long-hours H]``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one core: the floor is one core's rate

import argparse
import resource
import tempfile
import time
import tracemalloc

import control
import numpy as np
from _machine import describe
from scipy import signal

from flexarm import default_parameters
from flexarm.modes import system_modes
from flexarm.simulate import (
    DiscreteSimulator,
    simulate_experiment,
    zoh_discretise,
)
from flexarm.statespace import closed_loop

RATE_HZ = 1000.0
KP = 8.7


def modal_lfilter(a, b, c, d, u: np.ndarray) -> np.ndarray:
    """y of the discrete system (a, b, c, d) for input u: one real section per mode, each run
    by ``scipy.signal.lfilter`` (a compiled loop), summed with D u."""
    lam, vec = np.linalg.eig(a)
    residue = (c @ vec)[0] * np.linalg.solve(vec, b)[:, 0]     # H(z) = D + sum r / (z - lam)
    y = d[0, 0] * u
    done = np.zeros(lam.size, dtype=bool)
    for k in np.argsort(-np.abs(lam.imag)):
        if done[k]:
            continue
        done[k] = True
        if abs(lam[k].imag) > 1e-12 * abs(lam[k]):       # a pair: r/(z-l) + conj
            partner = np.argmin(np.where(done, np.inf, np.abs(lam - np.conj(lam[k]))))
            done[partner] = True
            lk, rk = lam[k], residue[k]
            num = [0.0, 2 * rk.real, -2 * (rk * np.conj(lk)).real]
            den = [1.0, -2 * lk.real, abs(lk) ** 2]
        else:
            num, den = [0.0, residue[k].real], [1.0, -lam[k].real]
        y = y + signal.lfilter(num, den, u)
    return y


def best_of(repeat: int, func, *args):
    """(shortest wall time, result) of ``repeat`` calls ``func(*args)``."""
    best, result = np.inf, None
    for _ in range(repeat):
        start = time.perf_counter()
        result = func(*args)
        best = min(best, time.perf_counter() - start)
    return best, result


def matmul_flop_rate(size: int = 1024) -> float:
    """float64 flop/s of a numpy matmul (2 size^3 flops), best of 5."""
    x = np.random.default_rng(1).standard_normal((size, size))
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        x @ x
        best = min(best, time.perf_counter() - start)
    return 2 * size**3 / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=1.0, help="record for the timing (1)")
    parser.add_argument("--short-hours", type=float, default=0.1,
                        help="record for dlsim and forced_response, scaled (0.1)")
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

    chunk = int(60 * RATE_HZ)

    def simulator(record: np.ndarray) -> np.ndarray:
        sim = DiscreteSimulator(a, b, c, d)
        return np.concatenate([sim.run(record[k:k + chunk])[0]
                               for k in range(0, record.size, chunk)])

    # best of 3: the machine may be shared; the slow baselines run once
    t_ours, ours = best_of(3, simulator, u)
    t_lfilter, ref = best_of(3, modal_lfilter, a, b, c, d, u)
    rel = float(np.max(np.abs(ours - ref)) / np.max(np.abs(ref)))
    del ref

    n_short = int(args.short_hours * 3600 * RATE_HZ)
    scale = n / n_short
    start = time.perf_counter()
    ref_dlsim = signal.dlsim((a, b, c, d, dt), u[:n_short])[1][:, 0]
    t_dlsim = (time.perf_counter() - start) * scale
    start = time.perf_counter()
    ref_ctrl = control.forced_response(control.ss(a, b, c, d, dt), np.arange(n_short) * dt,
                                       u[:n_short]).outputs
    t_ctrl = (time.perf_counter() - start) * scale
    peak = np.max(np.abs(ours[:n_short]))
    rel_dlsim = float(np.max(np.abs(ours[:n_short] - ref_dlsim)) / peak)
    rel_ctrl = float(np.max(np.abs(ours[:n_short] - ref_ctrl)) / peak)

    n_states = a.shape[0]
    rate = matmul_flop_rate()
    flops_modal, flops_dense = 7 * n_states * n, 2 * n_states**2 * n
    floor = flops_modal / rate
    print(f"flop rate (numpy float64 matmul 1024^2, best of 5): {rate / 1e9:.1f} GFLOP/s")
    print(f"floor: modal recursion 7 n N = {flops_modal:.2e} flops -> {floor * 1e3:.1f} ms "
          f"(dense 2 n^2 N = {flops_dense:.2e} flops -> {flops_dense / rate * 1e3:.0f} ms)")
    print(f"DiscreteSimulator:            {t_ours:8.3f} s   {t_ours / floor:6.1f}x the floor "
          f"(target <= 3x)")
    for name, t_ref, err, note in (
            ("per-mode lfilter:", t_lfilter, rel, ""),
            ("scipy.signal.dlsim:", t_dlsim, rel_dlsim, f" (scaled from {args.short_hours:g} h)"),
            ("control.forced_response:", t_ctrl, rel_ctrl,
             f" (scaled from {args.short_hours:g} h)")):
        print(f"{name:29s} {t_ref:8.3f} s   simulator {t_ref / t_ours:6.1f}x faster; "
              f"max |difference| / max |output| = {err:.1e}{note}")
    print(f"against the strongest baseline (per-mode lfilter): {t_lfilter / t_ours:.1f}x")
    del ours, u, ref_dlsim, ref_ctrl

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
        simulate_experiment(params, 0.0, KP, 3600.0 * args.hours, 100.0,
                        seed=0, modes=modes, out=f"{folder}/b.csv")
        t_stream = time.perf_counter() - start
        with open(f"{folder}/a.csv", "rb") as a, open(f"{folder}/b.csv", "rb") as b:
            same = a.read() == b.read()
    print(f"{args.hours:g} h to a log: in memory then written {t_memory:.2f} s, streamed "
          f"{t_stream:.2f} s (byte-identical: {same})")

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
