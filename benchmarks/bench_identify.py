"""Wall and CPU time of ``flexarm identify`` on a 10 h, 100 Hz virtual log, before and after.

Writes the log with ``flexarm simulate --theta2 45 --duration 36000 --seed 1`` (or takes
``--log``), then runs ``python -m flexarm identify --format json LOG`` in child processes,
``--repeat`` times each, alternating between this checkout's code and, with ``--baseline DIR``,
the code of another checkout (its ``src`` put first on ``PYTHONPATH``, e.g. a ``git worktree``
of main). Prints the median and minimum wall time, the median CPU time (user + system of the
child) and, with a baseline, the largest relative difference between the two codes' fitted
frequencies, damping ratios and intervals.

On a machine shared with other jobs the wall time includes waiting for a core; the CPU time
of a run is close to the wall time it would take on an idle machine when the run is mostly
single-threaded (numpy's BLAS may add threads: then CPU exceeds that wall time).

Usage: ``python benchmarks/bench_identify.py [--baseline DIR] [--log FILE] [--repeat N]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import describe

HERE = Path(__file__).resolve().parent.parent / "src"


def _env(src: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"]
                                    if env.get("PYTHONPATH") else "")
    return env


def _run(src: Path, log: Path) -> tuple[float, float, dict]:
    """One ``flexarm identify`` run: wall [s], CPU of the child [s], its JSON output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "flexarm", "identify", "--format", "json",
                           str(log)], env=_env(src), capture_output=True, text=True,
                          check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads(done.stdout)


def _fit_numbers(output: dict) -> list[float]:
    numbers = []
    for fit in output["fit"]:
        numbers += [fit["frequency_hz"], fit["damping_ratio"], *fit["ci95_hz"],
                    *fit["ci95_damping"]]
    return numbers


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path,
                        help="checkout whose src/ is timed as 'before' (e.g. a worktree of main)")
    parser.add_argument("--log", type=Path, help="log to identify (default: simulate one)")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(describe(), flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        log = args.log
        if log is None:
            log = Path(tmp) / "log10h.csv"
            subprocess.run([sys.executable, "-m", "flexarm", "simulate", "--theta2", "45",
                            "--duration", "36000", "--seed", "1", "--out", str(log)],
                           env=_env(HERE), check=True, capture_output=True)
        codes = {"this": HERE}
        if args.baseline is not None:
            codes = {"before": args.baseline.resolve() / "src", "after": HERE}
        times: dict[str, list[tuple[float, float]]] = {name: [] for name in codes}
        outputs: dict[str, dict] = {}
        for _ in range(args.repeat):  # alternate, so that both see the same load
            for name, src in codes.items():
                wall, cpu, outputs[name] = _run(src, log)
                times[name].append((wall, cpu))
                print(f"  run {len(times[name])} {name:6s}: wall {wall:6.2f} s, CPU {cpu:6.2f} s",
                      flush=True)
        print(f"flexarm identify {log.name}, {args.repeat} runs each (wall, CPU = user + sys)")
        for name, runs in times.items():
            walls, cpus = [w for w, _ in runs], [c for _, c in runs]
            print(f"  {name:6s}: wall median {statistics.median(walls):6.2f} s "
                  f"(min {min(walls):6.2f} s), CPU median {statistics.median(cpus):6.2f} s")
        if args.baseline is not None:
            old, new = _fit_numbers(outputs["before"]), _fit_numbers(outputs["after"])
            worst = max(abs(a - b) / abs(a) for a, b in zip(old, new, strict=True) if a != 0)
            speed = (statistics.median(w for w, _ in times["before"])
                     / statistics.median(w for w, _ in times["after"]))
            print(f"  speed-up (median wall) {speed:.1f}x; largest relative difference of the "
                  f"fitted f_n, zeta and intervals: {worst:.2g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
