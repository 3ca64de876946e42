"""``flexarm reproduce``: the paper's results, virtually, from Table 2."""

from __future__ import annotations

import argparse
from pathlib import Path

from flexarm import paper
from flexarm.calibrate import DEFAULT_FREE
from flexarm.cli import COMMAND_HELP
from flexarm.cli._common import add_overwrite_argument, emit_json
from flexarm.errors import LogFormatError
from flexarm.experiments import quiet, stderr_progress
from flexarm.parameters import load_parameters


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce", help=COMMAND_HELP["reproduce"],
        description="Figure 3 (exact and virtually identified eigenfrequencies over elbow "
                    "angle), Figure A2 (single links against the servo gain), the gain map, "
                    "the printed-vs-consistent boundary conditions, and a Markdown report "
                    "with its JSON summary. Everything is written into a temporary folder "
                    "beside --out that replaces --out only when the run is complete.")
    p.add_argument("--out", default="results", metavar="DIR",
                   help="output folder (default: results). It must be new, empty, or (with "
                        "--overwrite) the output of an earlier run, which is replaced as a "
                        "whole; a folder with other files is refused, and so is a second run "
                        "into the same folder while one is writing")
    add_overwrite_argument(p, "replace the folder of an earlier run (only the files that "
                              "run wrote: a file added to it since is refused)")
    p.add_argument("--logs", metavar="DIR",
                   help="folder of your own logs (*.csv, *.tsv, *.txt, each with "
                        "elbow_angle_deg in its header), checked before anything is "
                        "simulated, then identified, overlaid on Figure 3 and compared with "
                        "the closed-loop model in the report")
    p.add_argument("--calibrate", type=_free_or_none, default=DEFAULT_FREE, metavar="NAMES",
                   help="with --logs: parameters calibrated on your logs, comma-separated "
                        f"(default {','.join(DEFAULT_FREE)}; none: no calibration); the "
                        "report gets "
                        "the estimates, the chi-square verdict and the figure")
    p.add_argument("--quick", action="store_true",
                   help="coarse grids and short logs (about 25 s of CPU time; for tests)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="base seed of the virtual logs; the log at the i-th tested angle "
                        "uses N + i (default: 1999)")
    p.add_argument("--params", metavar="FILE",
                   help="TOML file overriding Table 2 key by key")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="what to print on stdout when done: a few headline lines (table, "
                        "the default) or the JSON summary, the same as summary.json")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(run=run)


def _free_or_none(text: str) -> tuple[str, ...]:
    from flexarm.cli.calibrate import free_list

    return () if text.strip().lower() == "none" else free_list(text)


def _pct(value: float | None, spec: str = ".1f") -> str:
    return "-" if value is None else f"{value:{spec}} %"


def _kp(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f} V/rad"


def run(args: argparse.Namespace) -> int:
    from flexarm.experiments.reproduce import (  # heavy imports only when used
        check_replaceable,
        reproduce,
    )
    from flexarm.tools import note_input

    params = load_parameters(args.params)
    if args.logs is not None:
        if not Path(args.logs).is_dir():
            raise LogFormatError(f"{args.logs}: --logs must be a folder of logs")
        note_input(args.logs)
        from flexarm.cli._reader import check_distinct_records
        from flexarm.tools import log_files

        check_distinct_records(log_files(args.logs))  # a copied log would count twice
    check_replaceable(Path(args.out), args.overwrite)  # before --logs is identified
    result = reproduce(params, args.out, quick=args.quick, logs_dir=args.logs,
                       seed=args.seed, calibrate=args.calibrate,
                       progress=quiet if args.quiet else stderr_progress,
                       overwrite=args.overwrite)
    s = result.summary
    if args.format == "json":
        emit_json(s)
        return 0
    print(f"wrote {result.out_dir}/report.md with figures and tables ({result.seconds:.0f} s)")
    claims = paper.CLAIMS
    print(f"mode 2 falls {_pct(s['mode2_fall_pct'])} from 0 to 90 deg "
          f"(paper: {claims['mode2_fall_pct']:g} %)")
    ch = ", ".join("-" if v is None else f"{v:+.1f} %" for v in s["change_0_to_90_pct"])
    print(f"change of modes 1-3 from 0 to 90 deg: {ch}")
    for res, err in s["mode2_peak_vs_exact"].items():
        print(f"mode 2 virtual peak vs exact at {res} Hz resolution: worst "
              f"{_pct(err['worst_pct'], '.2f')} "
              f"(paper: about {claims['mode2_prediction_pct']:g} %)")
    kp = s["kp_for_xi50"]
    print(f"K_P for xi = 50 (L = L1 + L2): shoulder {_kp(kp['shoulder']['L = L1 + L2'])} "
          f"(paper {paper.SHOULDER_KP_V_PER_RAD:g}), elbow {_kp(kp['elbow']['L = L1 + L2'])} "
          f"(paper {paper.ELBOW_KP_V_PER_RAD:g})")
    user = s.get("user_logs")
    if user:
        worst = ", ".join(f"mode {m} {_pct(v['worst_pct'], '.2f')} (Δf = {res} Hz)"
                          for m, by_res in user["fit_vs_closed_loop"].items()
                          for res, v in by_res.items())
        print(f"your {len(user['files'])} log(s), fit vs closed loop, worst: {worst}")
    cal = s.get("calibration")
    if cal:
        if cal["calibrated"]:
            change = ", ".join(f"{p['parameter']} {p['change_percent']:+.2f} %"
                               if p["change_percent"] is not None else f"{p['parameter']} -"
                               for p in cal["parameters"])
            print(f"calibration on your logs: {change}; {cal['verdict']}")
        else:
            print(f"calibration on your logs: not calibrated: {cal['reason']}")
    return 0
