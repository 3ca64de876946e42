"""Long records: the log writer's rate, and a 10-hour log simulated and identified.

1. The writer: a 10 h, 100 Hz simulated record (3.6 M rows, 3 columns) written with
   :func:`flexarm.identify.records.write_log` (the fast path), median of ``--repeat`` runs, in
   rows/s of wall and of CPU time (on a shared machine the CPU rate is the steadier figure), against
   the writer it replaced (pandas ``to_csv``, the same bytes: checked), run once.
2. ``flexarm simulate --theta2 30 --duration 36000`` (10 h at 100 Hz, streamed to disk) and
   ``flexarm identify`` of that log, each as a fresh process, median of ``--repeat`` runs.

Run: ``python benchmarks/bench_long_records.py [--repeat N] [--hours H]``.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import describe

from flexarm import default_parameters
from flexarm.identify.records import COLUMNS, write_log
from flexarm.simulate import simulate_experiment

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _timed(func) -> tuple[float, float]:
    """(wall, CPU) seconds of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    func()
    return time.perf_counter() - wall, time.process_time() - cpu


def _command(args: list[str]) -> float:
    """Wall seconds of ``python -m flexarm ARGS`` as a fresh process (this source tree)."""
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "flexarm", *args], check=True, env=env,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per median (5)")
    parser.add_argument("--hours", type=float, default=10.0, help="record length (10)")
    args = parser.parse_args()
    print(f"machine: {describe()}")
    duration = 3600.0 * args.hours
    data = simulate_experiment(default_parameters(), math.radians(30.0),
                               duration_s=duration, seed=1).data
    columns = [data[c].to_numpy() for c in COLUMNS]
    rows = len(data)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "log.csv"
        runs = [_timed(lambda: write_log(path, *columns)) for _ in range(args.repeat)]
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        size = path.stat().st_size
        fast_rows = path.read_bytes().split(b"\n", 1)[1]
        buffer = io.StringIO()
        old_wall, old_cpu = _timed(lambda: data.to_csv(buffer, index=False, header=False,
                                                       lineterminator="\n"))
        same = fast_rows == buffer.getvalue().encode()
        print(f"write_log, {rows} rows x 3 columns ({size / 2**20:.0f} MiB), median of "
              f"{args.repeat}: {wall:.2f} s wall = {rows / wall / 1e6:.2f} M rows/s "
              f"({rows / cpu / 1e6:.2f} M rows/s of CPU time)")
        print(f"pandas to_csv (the writer it replaced), once: {old_wall:.2f} s wall = "
              f"{rows / old_wall / 1e6:.2f} M rows/s ({rows / old_cpu / 1e6:.2f} of CPU); "
              f"same bytes: {same}; speed-up {old_wall / wall:.1f}x")

        log = str(Path(folder) / "sim.csv")
        simulate = [_command(["simulate", "--theta2", "30", "--duration", f"{duration:g}",
                              "--seed", "1", "--out", log]) for _ in range(args.repeat)]
        identify = [_command(["identify", log, "--format", "json"])
                    for _ in range(args.repeat)]
        print(f"flexarm simulate --duration {duration:g} (100 Hz, streamed): median "
              f"{statistics.median(simulate):.1f} s wall (runs: "
              + ", ".join(f"{t:.1f}" for t in simulate) + ")")
        print(f"flexarm identify of that log: median {statistics.median(identify):.1f} s wall "
              "(runs: " + ", ".join(f"{t:.1f}" for t in identify) + "); target <= 6 s")


if __name__ == "__main__":
    main()
