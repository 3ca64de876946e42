"""``flexarm reproduce``: the paper's results, virtually, from Table 2."""

from __future__ import annotations

import argparse
from pathlib import Path

from flexarm.cli._common import emit_json
from flexarm.errors import LogFormatError
from flexarm.experiments import quiet, stderr_progress
from flexarm.parameters import load_parameters


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce", help="reproduce the paper's figures, tables and report",
        description="Figure 3 (exact and virtually identified eigenfrequencies over elbow "
                    "angle), Figure A2 (single links against the servo gain), the gain map, "
                    "the printed-vs-consistent boundary conditions, and a Markdown report.")
    p.add_argument("--out", default="results", metavar="DIR",
                   help="output folder (default: results/)")
    p.add_argument("--logs", metavar="DIR",
                   help="folder of your own logs to identify and overlay on Figure 3")
    p.add_argument("--quick", action="store_true",
                   help="coarse grids and short logs (about 20 s; for tests)")
    p.add_argument("--seed", type=int, default=None, help="base seed of the virtual logs")
    p.add_argument("--params", metavar="FILE", help="TOML file overriding Table 2")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="what to print when done: a short table or the JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from flexarm.experiments.reproduce import reproduce  # heavy imports only when used

    params = load_parameters(args.params)
    if args.logs is not None and not Path(args.logs).is_dir():
        raise LogFormatError(f"{args.logs}: --logs must be a folder of logs")
    result = reproduce(params, args.out, quick=args.quick, logs_dir=args.logs,
                       seed=args.seed, progress=quiet if args.quiet else stderr_progress)
    s = result.summary
    if args.format == "json":
        emit_json(s)
        return 0
    print(f"wrote {result.out_dir}/report.md with figures and tables ({result.seconds:.0f} s)")
    print(f"mode 2 falls {s['mode2_fall_pct']:.1f} % from 0 to 90 deg (paper: 31.7 %)")
    ch = ", ".join(f"{v:+.1f} %" for v in s["change_0_to_90_pct"])
    print(f"change of modes 1-3 from 0 to 90 deg: {ch}")
    for res, err in s["mode2_peak_vs_exact"].items():
        worst = err["worst_pct"]
        print(f"mode 2 virtual peak vs exact at {res} Hz resolution: worst "
              f"{'-' if worst is None else f'{worst:.2f} %'} (paper: about 2.2 %)")
    kp = s["kp_for_xi50"]
    print(f"K_P for xi = 50 (L = L1 + L2): shoulder {kp['shoulder']['L = L1 + L2']:.2f} V/rad "
          f"(paper 8.7), elbow {kp['elbow']['L = L1 + L2']:.2f} V/rad (paper 43.9)")
    return 0
