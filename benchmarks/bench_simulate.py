"""Benchmark of flexarm.simulate against the best available baselines and the physical floor.

One hour at a 1 kHz internal rate through the 20-state closed loop (10 free-hub modes,
shoulder servo K_P = 8.7 V/rad, theta2 = 0), ZOH-discretised. The same discrete system and the
same input go through

* :class:`flexarm.simulate.DiscreteSimulator` (in the chunks ``simulate_experiment`` uses,
  300 s), with its block-start recursion as the numpy scan (the default) and, when numba is
  installed (``flexarm[fast]``), as the numba loop (``scan="numba"``, the time the ratios
  below are of);
* ``scipy.signal.lfilter`` per mode: the system diagonalised, each complex pair (or real
  pole) of A one real second-order (first-order) section, each section one compiled
  ``lfilter`` loop, summed with D u: the strongest baseline, timed both over the whole record
  and chunk by chunk with its state carried (the faster is quoted);
* ``scipy.signal.dlsim`` and ``control.forced_response`` (both a Python-level loop or close
  to it), on a shorter record (``--short-hours``) and scaled linearly to the full one.

The simulator and the lfilter baseline write into an output array that exists already: on
this machine (a virtual machine) the first write to fresh memory costs several microseconds
per 4 KiB page, ~25 ms for the hour's 29 MB output, as much as the arithmetic; the script
prints that cost (a fresh ``np.ones``) beside the rest.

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
import inspect
import mmap
import resource
import tempfile
import time
import tracemalloc

import control
import numpy as np
from _machine import describe
from scipy import signal

from flexarm import default_parameters
from flexarm.errors import ModelError
from flexarm.modes import system_modes
from flexarm.simulate import (
    DiscreteSimulator,
    simulate_experiment,
    zoh_discretise,
)
from flexarm.statespace import closed_loop

RATE_HZ = 1000.0
KP = 8.7


def modal_sections(a, b, c, d):
    """H(z) = D + sum of one real section per mode of the discrete system (a, b, c, d): a
    list of (numerator, denominator) pairs for ``scipy.signal.lfilter`` and D."""
    lam, vec = np.linalg.eig(a)
    residue = (c @ vec)[0] * np.linalg.solve(vec, b)[:, 0]     # H(z) = D + sum r / (z - lam)
    sections = []
    done = np.zeros(lam.size, dtype=bool)
    for k in np.argsort(-np.abs(lam.imag)):
        if done[k]:
            continue
        done[k] = True
        if abs(lam[k].imag) > 1e-12 * abs(lam[k]):       # a pair: r/(z-l) + conj
            partner = np.argmin(np.where(done, np.inf, np.abs(lam - np.conj(lam[k]))))
            done[partner] = True
            lk, rk = lam[k], residue[k]
            sections.append(([0.0, 2 * rk.real, -2 * (rk * np.conj(lk)).real],
                             [1.0, -2 * lk.real, abs(lk) ** 2]))
        else:
            sections.append(([0.0, residue[k].real], [1.0, -lam[k].real]))
    return sections, float(d[0, 0])


def modal_lfilter(sections, d0: float, u: np.ndarray, out: np.ndarray, chunk: int) -> None:
    """y of the discrete system for input u into ``out``: each mode's section run by
    ``scipy.signal.lfilter`` (a compiled loop) chunk by chunk with its state carried, summed
    with D u. ``chunk = u.size`` runs each section over the whole record at once."""
    zi = [signal.lfiltic(num, den, [0.0]) for num, den in sections]
    for start in range(0, u.size, chunk):
        part = u[start:start + chunk]
        acc = out[start:start + chunk]
        np.multiply(d0, part, out=acc)
        for k, (num, den) in enumerate(sections):
            y, zi[k] = signal.lfilter(num, den, part, zi=zi[k])
            acc += y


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

    chunk_s = inspect.signature(simulate_experiment).parameters["chunk_s"].default
    chunk = int(chunk_s * RATE_HZ)
    # Every method writes into one output array touched beforehand: on this machine (a VM)
    # the first write to fresh memory costs about 7 us per 4 KiB page, which for the 29 MB
    # output alone is ~25 ms, more than the arithmetic; it is measured and printed below.
    ours = np.zeros(n)
    ref = np.zeros(n)

    def simulator(record: np.ndarray, out: np.ndarray, scan: str = "numpy") -> None:
        sim = DiscreteSimulator(a, b, c, d, scan=scan)
        for k in range(0, record.size, chunk):
            sim.run(record[k:k + chunk], out=out[np.newaxis, k:k + chunk])

    sections, d0 = modal_sections(a, b, c, d)
    try:
        start = time.perf_counter()
        simulator(u[:chunk], ours[:chunk], "numba")  # numba's import and the loop's load, once
        t_load, scan = time.perf_counter() - start, "numba"
    except ModelError:                               # numba is not installed
        scan = "numpy"
    # best of 3: the machine may be shared; the slow baselines run once
    t_numpy, _ = best_of(3, simulator, u, ours, "numpy")
    t_ours, _ = best_of(3, simulator, u, ours, scan)
    t_lfilter_chunked, _ = best_of(3, modal_lfilter, sections, d0, u, ref, chunk)
    t_lfilter_whole, _ = best_of(3, modal_lfilter, sections, d0, u, ref, n)
    t_lfilter = min(t_lfilter_chunked, t_lfilter_whole)
    rel = float(np.max(np.abs(ours - ref)) / np.max(np.abs(ref)))
    del ref
    fresh = mmap.mmap(-1, n * 8)                # fresh pages, as a new array would get
    start = time.perf_counter()
    np.frombuffer(fresh, dtype=float).fill(1.0)
    t_fault = time.perf_counter() - start
    start = time.perf_counter()
    np.frombuffer(fresh, dtype=float).fill(2.0)
    t_refill = time.perf_counter() - start
    fresh.close()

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
    print(f"first write to a fresh {n * 8 / 1e6:.0f} MB array: {t_fault * 1e3:.0f} ms (page "
          f"faults; writing it again {t_refill * 1e3:.0f} ms): not in the times below")
    print(f"DiscreteSimulator ({chunk_s:g} s chunks, block_len 64), numpy scan: "
          f"{t_numpy:8.3f} s  {t_numpy / floor:5.1f}x the floor")
    if scan == "numba":
        print(f"DiscreteSimulator, scan='numba' (flexarm[fast]): {t_ours:8.3f} s  "
              f"{t_ours / floor:5.1f}x the floor (target <= 3x); numba's import and the "
              f"cached loop's load, once per process: {t_load:.2f} s")
    else:
        print("DiscreteSimulator, scan='numba': numba is not installed "
              "(pip install numba, or '.[fast]'); the ratios below are the numpy scan's")
    for name, t_ref, err, note in (
            ("per-mode lfilter:", t_lfilter, rel,
             f" (best of chunked {t_lfilter_chunked:.3f} s and whole-record "
             f"{t_lfilter_whole:.3f} s)"),
            ("scipy.signal.dlsim:", t_dlsim, rel_dlsim, f" (scaled from {args.short_hours:g} h)"),
            ("control.forced_response:", t_ctrl, rel_ctrl,
             f" (scaled from {args.short_hours:g} h)")):
        print(f"{name:29s} {t_ref:8.3f} s   simulator {t_ref / t_ours:6.1f}x faster; "
              f"max |difference| / max |output| = {err:.1e}{note}")
    print(f"against the strongest baseline (per-mode lfilter): {t_lfilter / t_ours:.1f}x")
    del ours, u, ref_dlsim, ref_ctrl

    start = time.perf_counter()
    simulate_experiment(params, 0.0, kp=KP, duration_s=3600.0 * args.hours, sample_rate_hz=100.0,
                        seed=0, modes=modes)
    print(f"simulate_experiment, {args.hours:g} h (noise, model, DAQ): "
          f"{time.perf_counter() - start:.2f} s")

    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        simulate_experiment(params, 0.0, kp=KP, duration_s=3600.0 * args.hours,
                            sample_rate_hz=100.0, seed=0,
                            modes=modes).to_log(f"{folder}/a.csv")
        t_memory = time.perf_counter() - start
        start = time.perf_counter()
        simulate_experiment(params, 0.0, kp=KP, duration_s=3600.0 * args.hours,
                            sample_rate_hz=100.0,
                        seed=0, modes=modes, out=f"{folder}/b.csv")
        t_stream = time.perf_counter() - start
        with open(f"{folder}/a.csv", "rb") as a, open(f"{folder}/b.csv", "rb") as b:
            same = a.read() == b.read()
    print(f"{args.hours:g} h to a log: in memory then written {t_memory:.2f} s, streamed "
          f"{t_stream:.2f} s (byte-identical: {same})")

    tracemalloc.start()
    start = time.perf_counter()
    exp = simulate_experiment(params, 0.0, kp=KP, duration_s=3600.0 * args.long_hours,
                              sample_rate_hz=100.0, seed=0,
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
