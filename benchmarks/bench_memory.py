"""Peak memory of ``flexarm simulate`` at long durations: bounded, not growing with the record.

Each run is a fresh child process (``python -m flexarm simulate --theta2 30 --duration D``
writing into a temporary folder); its peak resident set size is the ``ru_maxrss`` that
``os.wait4`` returns for that child alone. A first child that only imports the command gives
the floor (Python, numpy, scipy, pandas, python-control). The brief's bound: 10 h at 100 Hz
below 250 MB.

Run: ``PYTHONPATH=src /tmp/venv/bin/python benchmarks/bench_memory.py [--hours 10 100]``
(100 h takes a few minutes and writes a ~2 GB log, removed afterwards).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import describe

#: The bound on the peak RSS of a 10-hour run [MB].
LIMIT_MB = 250.0


def _child(argv: list[str]) -> tuple[float, float]:
    """Run ``python argv`` to completion; (peak RSS [MB], wall time [s]) of that child."""
    start = time.perf_counter()
    child = subprocess.Popen([sys.executable, *argv], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    elapsed = time.perf_counter() - start
    if child.returncode != 0:
        raise SystemExit(f"child {argv} exited with {child.returncode}")
    return usage.ru_maxrss * 1024 / 1e6, elapsed  # Linux reports KiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, nargs="+", default=[10.0],
                        help="record lengths to run [h] (default 10)")
    args = parser.parse_args()
    print(f"machine: {describe()}")
    floor, _ = _child(["-c", "import flexarm.cli.simulate"])
    print(f"import floor: peak RSS {floor:.0f} MB")
    for hours in args.hours:
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "log.csv"
            rss, elapsed = _child(["-m", "flexarm", "simulate", "--theta2", "30",
                                   "--duration", f"{3600 * hours:g}", "--seed", "0",
                                   "--out", str(out)])
            size = out.stat().st_size
        verdict = ""
        if hours == 10.0:
            verdict = f" ({'below' if rss < LIMIT_MB else 'ABOVE'} the {LIMIT_MB:g} MB bound)"
        print(f"simulate {hours:g} h at 100 Hz: {elapsed:.1f} s, peak RSS {rss:.0f} MB"
              f"{verdict}, log {size / 1e9:.2f} GB ({rss - floor:.0f} MB above the floor)")


if __name__ == "__main__":
    main()
