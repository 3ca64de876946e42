"""``flexarm plan``: how long to record at each angle to identify each mode within a target."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from flexarm import paper
from flexarm.cli import COMMAND_HELP, _chain_plan
from flexarm.cli._common import (
    add_overwrite_argument,
    add_params_argument,
    angle_list,
    bounded_int,
    emit_json,
    mode_count,
    progress,
    servo_gain,
)
from flexarm.errors import FlexarmError, OutputError
from flexarm.formatting import finite_json

#: Most records per angle and duration (--seeds); the plan's tasks are bounded by
#: flexarm.plan.MAX_TASKS as well.
MAX_SEEDS = 10_000
#: The elbow angles [deg] planned when --theta2 is not given.
DEFAULT_THETA2 = "0:90:15"
#: Most worker processes of the local cluster (each a Python process of about 100 MB).
MAX_WORKERS = 256


def _positive_list(kind: str):
    def parse(text: str) -> tuple[float, ...]:
        try:
            values = tuple(float(v) for v in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r}: expected {kind} as a comma-separated list") from None
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise argparse.ArgumentTypeError(f"{text!r}: every {kind[:-1]} must be > 0")
        if len(set(values)) != len(values):
            raise argparse.ArgumentTypeError(f"{text!r}: a value is listed twice")
        return values
    return parse


def target_fraction(text: str) -> float:
    """``0.5%`` (per cent) or ``0.005`` (a fraction) → 0.005."""
    raw = text.strip()
    percent = raw.endswith("%")
    try:
        value = float(raw[:-1] if percent else raw)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a relative error such as 0.5% or 0.005") from None
    value = value / 100 if percent else value
    if not (math.isfinite(value) and 0 < value < 1):
        hint = f" (did you mean {raw}%?)" if not percent and 1 <= value < 100 else ""
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a relative error between 0 and 100 %{hint}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    kp = paper.SHOULDER_KP_V_PER_RAD
    p = sub.add_parser(
        "plan", help=COMMAND_HELP["plan"],
        description="Run the virtual experiment over angles x durations x resolutions x "
                    "seeds on a dask cluster, identify every log and report, per mode and "
                    "angle, the error distribution against the closed-loop model, the "
                    "interval coverage and the shortest duration that meets the target at "
                    "95 % confidence (p95 of |error| <= target and coverage >= 90 %). "
                    "With --params FILE of an arm of N != 2 links the plan runs in this "
                    "process over the product of --theta2 ... --thetaN and every "
                    "--resolutions value, and adds the worst configuration per mode.")
    p.add_argument("--theta2", type=angle_list, default=None, metavar="DEG",
                   help="elbow angles [deg], a list or start:stop:step (default "
                        f"{DEFAULT_THETA2}); of an N-link arm the sweep is over the product "
                        "with --theta3 ... --thetaN")
    p.add_argument("--durations", type=_positive_list("durations"),
                   default=(150.0, 300.0, 600.0, 1200.0), metavar="S,S,...",
                   help="record lengths [s] (default 150,300,600,1200)")
    p.add_argument("--resolutions", type=_positive_list("resolutions"),
                   default=tuple(paper.RESOLUTIONS_HZ), metavar="HZ,HZ,...",
                   help="resolutions of the estimate the peaks are read from [Hz] "
                        "(default the paper's, "
                        + ",".join(f"{r:g}" for r in paper.RESOLUTIONS_HZ) + ")")
    p.add_argument("--seeds", default=40, metavar="N",
                   type=bounded_int(1, MAX_SEEDS, "and at most 100000 tasks in all"),
                   help=f"records per angle and duration, 1 to {MAX_SEEDS} (default 40)")
    p.add_argument("--base-seed", type=int, default=0, metavar="N",
                   help="seed of the plan; each record's seed is derived from it (of an "
                        "N-link arm: record k has seed base + k at every configuration and "
                        "duration) (default 0)")
    p.add_argument("--target", type=target_fraction, default=0.005, metavar="X",
                   help="target relative error of each frequency, 0.5%% or 0.005 "
                        "(default 0.5%%)")
    p.add_argument("--n-modes", type=mode_count, default=3, metavar="N",
                   help="modes to identify and report (default 3)")
    p.add_argument("--kp", type=servo_gain, default=kp, metavar="K_P",
                   help=f"shoulder servo gain K_P [V/rad] (default {kp:g}, the paper's)")
    add_params_argument(p)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="run on an existing dask scheduler instead of a local cluster")
    where.add_argument("--workers", type=bounded_int(1, MAX_WORKERS, "processes of this "
                                                     "machine"), default=None, metavar="N",
                       help=f"worker processes of the local cluster, 1 to {MAX_WORKERS} "
                            "(default: one per core)")
    p.add_argument("--out", type=Path, default=Path("flexarm-plan"), metavar="DIR",
                   help="folder of the run: plan.json, tasks.jsonl (streamed), summary.csv, "
                        "summary.json, error_vs_duration.png (default flexarm-plan)")
    add_overwrite_argument(p, "replace summary.csv, summary.json and error_vs_duration.png "
                              "in --out if they exist")
    p.add_argument("--resume", action="store_true",
                   help="finish a plan started in --out with the same options, skipping "
                        "the tasks it already finished")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="table for people (default) or json for machines")
    _chain_plan.add_chain_arguments(p)
    p.set_defaults(run=run)


#: The files plan writes into --out at the end (besides plan.json and tasks.jsonl).
SUMMARY_NAMES = ("summary.json", "summary.csv", "error_vs_duration.png")


def _reporter():
    state = {"last": 0.0}

    def report(done: int, total: int) -> None:
        now = time.monotonic()
        if done in (0, total) or now - state["last"] >= 1.0:
            state["last"] = now
            progress(f"flexarm plan: {done}/{total} tasks done")
    return report


def run(args: argparse.Namespace) -> int:
    from flexarm.parameters import load_parameters
    from flexarm.plan import MANIFEST, PlanConfig, check_scheduler_address
    from flexarm.tools import check_output_folder, check_outputs, folder_lock

    if _chain_plan.requested(args):  # an N-link parameter file
        return _chain_plan.run_chain_plan(args, DEFAULT_THETA2)
    params = load_parameters(args.params)
    try:
        theta2 = angle_list(DEFAULT_THETA2) if args.theta2 is None else args.theta2
        config = PlanConfig(theta2_deg=tuple(float(t) for t in theta2),
                            durations_s=args.durations, resolutions_hz=args.resolutions,
                            n_seeds=args.seeds, target=args.target, base_seed=args.base_seed,
                            n_modes=args.n_modes, kp=args.kp)
    except FlexarmError as exc:  # the library names its field; the command names its option
        raise type(exc)(_option_words(str(exc))) from None
    if args.scheduler is not None:
        check_scheduler_address(args.scheduler)
    if not args.out.parent.is_dir():
        raise OutputError(f"{args.out}: the folder {str(args.out.parent)!r} does not exist")
    check_output_folder(args.out)
    if not args.resume and (args.out / MANIFEST).exists():  # the likelier mistake, said first
        raise OutputError(f"{args.out / MANIFEST}: a plan was already run into this folder; "
                          "pass --resume to finish it, or choose another folder")
    check_outputs([(f"--out {args.out}", args.out / name) for name in SUMMARY_NAMES],
                  overwrite=args.overwrite)
    with folder_lock(args.out, "flexarm plan"):  # the lock reproduce and calibrate take
        return _run(args, params, config)


#: The plan's fields as the command's options spell them (a refusal names the option).
_OPTION_OF_FIELD = {"durations_s": "--durations", "theta2_deg": "--theta2",
                    "resolutions_hz": "--resolutions", "n_seeds": "--seeds"}


def _option_words(message: str) -> str:
    """A PlanConfig refusal in the command's words: ``durations_s[0] = 0.01`` becomes
    ``--durations value 1 = 0.01``."""
    import re

    for field, option in _OPTION_OF_FIELD.items():
        message = re.sub(rf"\b{field}\[(\d+)\]",
                         lambda m, o=option: f"{o} value {int(m.group(1)) + 1}", message)
        message = re.sub(rf"\b{field}\b", option, message)
    return message


def _run(args: argparse.Namespace, params, config) -> int:
    from flexarm.plan import run_plan
    from flexarm.tools import atomic_path, atomic_write, commit_outputs

    try:
        result = run_plan(config, params, args.out, scheduler=args.scheduler,
                          n_workers=args.workers, resume=args.resume, progress=_reporter())
    except FlexarmError as exc:  # the library names its argument; the command its option
        raise type(exc)(str(exc).replace("resume=True", "--resume")) from None
    payload, _ = finite_json({**result.to_dict(), "notes": []})
    with atomic_write(args.out / "summary.json") as handle:
        json.dump(payload, handle, indent=2, allow_nan=False)
        handle.write("\n")
    with atomic_path(args.out / "summary.csv") as tmp:
        result.to_dataframe().to_csv(tmp, index=False)
    figure = result.plot().figure
    with atomic_path(args.out / "error_vs_duration.png") as tmp:
        figure.savefig(tmp, format="png", dpi=120)
    commit_outputs()  # in place before the folder's lock is let go
    if args.format == "json":
        emit_json({**result.to_dict(), "notes": []})
        return 0
    out = sys.stdout
    out.write(f"target {100 * config.target:g} % at 95 % confidence "
              f"(p95 of |error| <= target, coverage >= 90 %), {config.n_seeds} seeds\n")
    out.write(f"{'mode':>4} {'theta2_deg':>10} {'res_hz':>7} {'shortest_s':>10}  "
              "p95 [%] / coverage per duration\n")
    for short in result.shortest:
        rows = [r for r in result.rows if r["mode"] == short["mode"] and
                r["theta2_deg"] == short["theta2_deg"] and
                r["resolution_hz"] == short["resolution_hz"]]
        cells = "  ".join(f"{r['duration_s']:g}s:{100 * r['p95']:.3g}/{r['coverage']:.2f}"
                          for r in rows)
        best = short["shortest_duration_s"]
        out.write(f"{short['mode']:>4} {short['theta2_deg']:>10g} {short['resolution_hz']:>7g} "
                  f"{'none' if best is None else f'{best:g}':>10}  {cells}\n")
    out.write(f"written: {args.out / 'summary.csv'}, {args.out / 'summary.json'}, "
              f"{args.out / 'error_vs_duration.png'}\n")
    return 0
