"""``flexarm plan --params FILE`` for an arm of N != 2 links (in-process, no Dask).

The two-link plan stays in :mod:`flexarm.cli.plan`; with an N-link parameter file the plan
is :func:`flexarm.plan_chain.plan_chain` over ``--durations`` x ``--seeds`` at one
configuration (``--theta2`` ... ``--thetaN``, one angle each, for N >= 3), on the
channel ``--channel`` of the sensors ``--sensor``, and its JSON goes to
``--out DIR/plan_chain.json``.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from flexarm.chain_parameters import load_chain_parameters
from flexarm.cli._chain_identify import is_chain_file
from flexarm.cli._chain_model import _gains
from flexarm.cli._chain_modes import add_angle_arguments, check_joint_count
from flexarm.cli._common import emit_json, frequency_band, progress
from flexarm.errors import ParameterError

#: The file ``--out DIR`` gets for an N-link plan.
CHAIN_PLAN_NAME = "plan_chain.json"


def _sensor(text: str):
    from flexarm.simulate_chain import parse_chain_sensor

    try:
        return parse_chain_sensor(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_chain_arguments(p: argparse.ArgumentParser) -> None:
    """--kps, --sensor, --channel, --band, --noise-band and --sample-rate (N-link path)."""
    group = p.add_argument_group("N-link arm", "with --params FILE of links = N != 2: one "
                                 "configuration, run in this process (no --scheduler, "
                                 "--workers or --resume)")
    group.add_argument("--kps", default=None, metavar="K1,...,KN",
                       help="every servo's gain [V/rad] (one link: --kp)")
    group.add_argument("--sensor", action="append", type=_sensor, default=[],
                       metavar="NAME=linkN:X[:strain]", help="a sensor, as flexarm simulate's")
    group.add_argument("--channel", default=None, metavar="NAME",
                       help="the channel identified (default the tip accelerometer)")
    group.add_argument("--band", type=frequency_band, default=None, metavar="LO:HI",
                       help="band searched for resonances [Hz] (default up to Nyquist)")
    group.add_argument("--noise-band", type=frequency_band, default=(0.0, 20.0),
                       metavar="LO:HI", help="band of the injected voltage [Hz] (default 0:20)")
    group.add_argument("--sample-rate", type=float, default=100.0, metavar="HZ",
                       help="logging rate [Hz] (default 100)")
    add_angle_arguments(group, "joint angles theta3 ... thetaN [deg] of an arm of N >= 3 "
                               "links, one value each (default 0, said in the notes); "
                               "with one --theta2 angle")


def requested(args: argparse.Namespace) -> bool:
    """True for an N-link parameter file; an N-link option without one is refused."""
    if is_chain_file(args.params):
        return True
    for option, value in (("--kps", args.kps), ("--sensor", args.sensor or None),
                          ("--channel", args.channel), ("--band", args.band)):
        if value is not None:
            raise ParameterError(f"{option}: applies with an N-link parameter file "
                                 "(--params FILE with links = N != 2)")
    return False


def run_chain_plan(args: argparse.Namespace) -> int:
    """Plan, print, and write ``--out DIR/plan_chain.json``."""
    from flexarm.plan_chain import plan_chain
    from flexarm.tools import atomic_write, check_output_folder, check_outputs, commit_outputs

    for option, value in (("--scheduler", args.scheduler), ("--workers", args.workers),
                          ("--resume", args.resume or None)):
        if value is not None:
            raise ParameterError(f"{option}: an N-link plan runs in this process")
    params = load_chain_parameters(args.params)
    n = params.n_links
    angles, angle_notes = _angles(args, params)
    rate = args.sample_rate
    if not (math.isfinite(rate) and 1e-3 <= rate <= 1e6):
        raise ParameterError(f"--sample-rate {rate:g}: a rate in [0.001, 1e6] Hz")
    if args.out is not None:
        check_output_folder(args.out)
        check_outputs([(f"--out {args.out}", args.out / CHAIN_PLAN_NAME)],
                      overwrite=args.overwrite)
    sensors = dict(args.sensor)
    plan = plan_chain(params, np.radians(angles), _gains(args, n), args.durations, args.seeds,
                      resolution_hz=args.resolutions[0], n_peaks=args.n_modes,
                      target=args.target, sample_rate_hz=rate, band_hz=args.noise_band,
                      search_band_hz=args.band, channel=args.channel, sensors=sensors,
                      base_seed=args.base_seed,
                      progress=lambda f: progress(f"flexarm plan: {100 * f:3.0f}%"))
    payload = {"n_links": n, "parameters": params.source,
               **{f"theta{j + 2}_deg": a for j, a in enumerate(angles)},
               "resolution_hz": args.resolutions[0],
               "channel": args.channel or "tip_accel_m_s2", **plan.to_dict()}
    payload["notes"] = angle_notes + payload["notes"]
    if len(args.resolutions) > 1:
        payload["notes"].append(f"an N-link plan uses one resolution: "
                                f"{args.resolutions[0]:g} Hz (the first of --resolutions)")
    bad: list[str] = []
    payload = _finite(payload, "", bad)
    if bad:
        payload["notes"].append("not a finite number, given as null (a mode not found in "
                                "more than 5 % of the seeds has an infinite p95): "
                                + ", ".join(bad))
    if args.out is not None:
        args.out.mkdir(exist_ok=True)
        with atomic_write(args.out / CHAIN_PLAN_NAME) as handle:
            json.dump(payload, handle, indent=2, allow_nan=False, default=str)
        commit_outputs()
    if args.format == "json":
        emit_json(payload)
        return 0
    print(f"# N-link plan of {params.source}: channel {payload['channel']}, "
          f"{args.seeds} seeds per duration, target {100 * args.target:g} %")
    print(f"{'mode':>4} {'f [Hz]':>10} {'duration [s]':>12} {'p95 |err|':>10} "
          f"{'coverage':>9} {'shortest [s]':>12}")
    for m in payload["modes"]:
        for row in m["by_duration"]:
            p95 = "inf" if row["p95"] is None else format(row["p95"], ".3g")
            print(f"{m['mode']:>4} {m['reference_hz']:>10.4f} {row['duration_s']:>12g} "
                  f"{p95:>10} {row['coverage']:>9.2f} "
                  f"{'-' if m['shortest_duration_s'] is None else m['shortest_duration_s']:>12}")
    for note in payload["notes"]:
        print(f"note: {note}")
    return 0


def _angles(args: argparse.Namespace, params) -> tuple[list[float], list[str]]:
    """theta2 ... thetaN [deg] of the plan's one configuration, and the notes on them.

    A single link has none (``--theta2`` is not used: the option's default is the two-link
    plan's sweep); N >= 3 links need one ``--theta2`` angle, and ``--theta3`` ...
    ``--thetaN`` one value each (0 where not given, said in a note).
    """
    n = params.n_links
    check_joint_count(args, params)
    if n == 1:
        return [], []
    if len(args.theta2) != 1:
        raise ParameterError(f"--theta2: a plan of an arm of {n} links is of one "
                             "configuration; give one angle (and one per --theta3 ...)")
    angles, notes = [float(args.theta2[0])], []
    for j in range(3, n + 1):
        value = getattr(args, f"theta{j}")
        if value is None:
            notes.append(f"--theta{j} not given: theta{j} = 0 deg")
            value = [0.0]
        if len(value) != 1:
            raise ParameterError(f"--theta{j}: a plan is of one configuration; give one angle")
        angles.append(float(value[0]))
    return angles, notes


def _finite(value, where: str, bad: list[str]):
    """``value`` with every non-finite float as None, each one's place listed in ``bad``."""
    if isinstance(value, dict):
        return {k: _finite(v, f"{where}.{k}" if where else str(k), bad)
                for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v, f"{where}[{i}]", bad) for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        bad.append(where)
        return None
    return value
