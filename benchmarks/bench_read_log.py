"""Time and peak memory of reading and identifying a 10-million-row log.

Writes the log (a seeded 3-mode system at 100 Hz, 100 000 s) to a temporary directory in a
child process, then reads and identifies it in this process and prints the wall time and the
peak resident memory (``resource.getrusage``) and the peak of Python-traced allocations
(``tracemalloc``, which counts numpy arrays), with the CPU time of each step (on a machine
shared with other jobs the wall time includes waiting for a core). The file is deleted
afterwards. To time another checkout's code, run this script with that checkout's ``src``
first on ``PYTHONPATH``.

Usage: ``python benchmarks/bench_read_log.py [--rows N]``

Measured (issue 10: "the 10 M-row single log is not slower than today"), this script run three
times each, alternating, on the same machine (AMD EPYC, 2 cores, Python 3.11.7,
``OPENBLAS_NUM_THREADS=1``; the machine shared with other jobs, load average 1.0-4.6, so the
CPU times are the fair comparison), median of 3:

=====================================  ==================  ==================  ==========
step                                   main (23ce685)      before (d418140)    before/main
=====================================  ==================  ==================  ==========
``read_log`` CPU / wall                3.07 s / 2.93 s     3.10 s / 3.25 s     1.01 / 1.11
``identify_log`` CPU / wall            107.6 s / 157.8 s   237.4 s / 255.5 s   2.21 / 1.62
traced peak read / identify            710 / 1482 MiB      710 / 1467 MiB
=====================================  ==================  ==================  ==========

d418140 is the commit before identify.py became the identify subpackage (7ba994b); it ran
with ``PYTHONPATH`` at a worktree of it and this same script. The three fits agree to the
printed digits. The identification is not slower than before: it takes 2.2 times less CPU.
(The README's earlier 6.5 s for this identification came from a version before the
whole-record modal fit.)
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np
from scipy import signal

from flexarm.identify import identify_log
from flexarm.identify.records import read_log, write_log

MODES = ((0.21, 0.10, 0.3), (1.9, 0.30, 1.0), (7.3, 0.005, 0.3))  # f_n [Hz], zeta, gain
FS = 100.0


def _write(path: str, rows: int) -> None:
    rng = np.random.default_rng(0)
    u = rng.standard_normal(rows)
    y = np.zeros(rows)
    for f_n, zeta, gain in MODES:
        omega = 2 * np.pi * f_n
        b, a, _ = signal.cont2discrete(([gain, 0, 0], [1, 2 * zeta * omega, omega**2]),
                                       1 / FS, method="zoh")
        y += signal.lfilter(b.ravel(), a, u)
    y += 0.01 * np.std(y) * rng.standard_normal(rows)
    write_log(path, np.arange(rows) / FS, u, y, {"sample_rate_hz": FS, "seed": 0})


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: KiB


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000_000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.csv"
        t0 = time.perf_counter()
        child = multiprocessing.get_context("spawn").Process(target=_write,
                                                             args=(str(path), args.rows))
        child.start()
        child.join()
        if child.exitcode != 0:
            print("writing failed", file=sys.stderr)
            return 1
        size_mib = path.stat().st_size / 2**20
        print(f"wrote {args.rows} rows, {size_mib:.0f} MiB in {time.perf_counter() - t0:.1f} s")
        rss_before = _rss_mib()
        tracemalloc.start()
        t0, c0 = time.perf_counter(), time.process_time()
        log = read_log(path)
        t_read, c_read = time.perf_counter() - t0, time.process_time() - c0
        _, peak_read = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        t0, c0 = time.perf_counter(), time.process_time()
        ident = identify_log(log, resolution_hz=0.049, n_peaks=3)
        t_ident, c_ident = time.perf_counter() - t0, time.process_time() - c0
        _, peak_ident = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"read_log:     {t_read:6.2f} s (CPU {c_read:6.2f} s), "
              f"traced peak {peak_read / 2**20:7.0f} MiB")
        print(f"identify_log: {t_ident:6.2f} s (CPU {c_ident:6.2f} s), "
              f"traced peak {peak_ident / 2**20:7.0f} MiB "
              f"({ident.estimate.n_averages} segments)")
        print(f"process peak RSS {_rss_mib():.0f} MiB (before reading {rss_before:.0f} MiB)")
        for fit in ident.fits:
            print(f"  f_n = {fit.frequency_hz:.5f} Hz, zeta = {fit.damping_ratio:.4f}, "
                  f"95% CI [{fit.ci95_hz[0]:.5f}, {fit.ci95_hz[1]:.5f}] Hz")
    return 0


if __name__ == "__main__":
    sys.exit(main())
