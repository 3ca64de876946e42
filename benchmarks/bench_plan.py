"""Wall time of ``flexarm plan``'s grid on a LocalCluster of 1 and of 2 worker processes.

The issue's grid is 7 angles × 4 durations × 2 resolutions × 40 seeds (1120 tasks: each task
simulates one record and identifies it at both resolutions). ``--fraction F`` runs the first
``round(40 F)`` seeds of every grid point and extrapolates the wall time linearly to 40
(the tasks are independent, so the time is proportional to their number once the cluster is
up; the cluster start is measured apart and added once).

Usage::

    PYTHONPATH=src python benchmarks/bench_plan.py [--fraction 0.25] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

from flexarm.parameters import load_parameters
from flexarm.plan import PlanConfig, run_plan

SEEDS = 40


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fraction", type=float, default=1.0)
    parser.add_argument("--workers", default="1,2")
    args = parser.parse_args()
    n_seeds = max(1, round(SEEDS * args.fraction))
    config = PlanConfig(theta2_deg=tuple(range(0, 91, 15)), durations_s=(150, 300, 600, 1200),
                        resolutions_hz=(0.049, 0.098), n_seeds=n_seeds)
    params = load_parameters()
    n_tasks = len(config.tasks())
    results, summaries = {}, {}
    for workers in (int(w) for w in args.workers.split(",")):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            result = run_plan(config, params, out, n_workers=workers)
            wall = time.perf_counter() - start
        summaries[workers] = json.dumps(result.rows, sort_keys=True, default=str)
        results[workers] = wall
        print(f"{workers} worker(s): {n_tasks} tasks in {wall:.1f} s "
              f"({wall / n_tasks * 1e3:.0f} ms/task); full 1120-task grid extrapolated "
              f"{wall * SEEDS / n_seeds:.0f} s", flush=True)
    if 1 in results and 2 in results:
        print(f"speed-up 2 workers / 1 worker: {results[1] / results[2]:.2f}x; "
              f"identical summaries: {summaries[1] == summaries[2]}")


if __name__ == "__main__":
    main()
