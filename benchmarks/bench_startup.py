"""Start-up time of the command-line tool (issue 14): whole-process wall time, median of 5.

Targets on the project's 2-core machine: ``flexarm --version`` and ``flexarm --help``
<= 0.3 s, ``flexarm modes --theta2 30`` <= 0.7 s. Each run is a fresh interpreter
(``python -m flexarm ...``, the interpreter running this script, with this checkout's
``src`` first on the path), timed with ``time.perf_counter`` around ``subprocess.run``.

Usage: python benchmarks/bench_startup.py [--repeat N]
For the import-time breakdown: python -X importtime -m flexarm --version
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import describe

SRC = Path(__file__).resolve().parents[1] / "src"

#: (command line after ``flexarm``, target [s])
CASES = ((["--version"], 0.3), (["--help"], 0.3), (["modes", "--theta2", "30"], 0.7))


def wall_time(args: list[str], env: dict[str, str]) -> float:
    """Wall time of one ``python -m flexarm ARGS`` process [s]."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "flexarm", *args], env=env, check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per command (default 5)")
    args = parser.parse_args()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(SRC), *filter(None, [os.environ.get("PYTHONPATH")])])}
    print(f"machine: {describe()}")
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    wall_time(["--version"], env)  # warm the file cache; not counted
    for case, target in CASES:
        times = [wall_time(case, env) for _ in range(args.repeat)]
        median = statistics.median(times)
        verdict = "ok" if median <= target else "OVER"
        print(f"flexarm {' '.join(case):<20} median {median:6.3f} s  "
              f"(min {min(times):.3f}, max {max(times):.3f}; target {target} s: {verdict})")


if __name__ == "__main__":
    main()
