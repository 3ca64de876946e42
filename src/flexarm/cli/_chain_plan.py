"""``flexarm plan --params FILE`` for an arm of N != 2 links (in-process, no Dask).

The two-link plan stays in :mod:`flexarm.cli.plan`; with an N-link parameter file the plan
is :func:`flexarm.plan_chain.plan_chain` over the product of the joint-angle lists
(``--theta2`` ... ``--thetaN``, each a value, a list or a range) x every ``--resolutions``
value x ``--durations`` x ``--seeds``, on the channel ``--channel`` of the sensors
``--sensor``; its JSON goes to ``--out DIR/plan_chain.json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math

import numpy as np

from flexarm.chain_parameters import load_chain_parameters
from flexarm.cli._chain_identify import is_chain_file
from flexarm.cli._chain_model import _gains, check_theta2
from flexarm.cli._chain_modes import add_angle_arguments, check_joint_count
from flexarm.cli._common import (
    angle_list,
    display_number,
    emit_json,
    frequency_band,
    progress_by_tenths,
)
from flexarm.errors import ParameterError
from flexarm.formatting import finite_json, plural

#: The file ``--out DIR`` gets for an N-link plan.
CHAIN_PLAN_NAME = "plan_chain.json"
#: Most configuration x resolution cells of one N-link plan (the product of the angle lists
#: times the number of --resolutions). Why: each cell is --durations x --seeds records
#: simulated and identified in this process, one after the other; at the command's defaults
#: (150 ... 1200 s, 40 seeds) a cell of the three-link test arm takes about 1.5 min on one
#: core (flexarm.plan_chain's figures), so 200 cells are about five hours, a night's run: a
#: larger product is likelier a mistyped step (0:90:1) than a plan.
MAX_PLAN_CELLS = 200


def _sensor(text: str):
    from flexarm.simulate_chain import parse_chain_sensor

    try:
        return parse_chain_sensor(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_chain_arguments(p: argparse.ArgumentParser) -> None:
    """--kps, --sensor, --channel, --band, --noise-band, --sample-rate and --theta3 ...
    (N-link path)."""
    group = p.add_argument_group(
        "N-link arm", "with --params FILE of links = N != 2: a sweep over the product of "
        f"--theta2 ... --thetaN and every --resolutions value (at most {MAX_PLAN_CELLS} "
        "configuration x resolution cells), run in this process (no --scheduler, --workers "
        "or --resume); the table and JSON add the worst configuration per mode")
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
                               "links, each a value, a list or a range as --theta2; the plan "
                               "is over their product (default 0, said in the notes)")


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


def run_chain_plan(args: argparse.Namespace, default_theta2: str) -> int:
    """Plan, print, and write ``--out DIR/plan_chain.json``; ``default_theta2`` is the
    command's ``--theta2`` when none is given (``0:90:15``)."""
    from flexarm.plan_chain import plan_chain
    from flexarm.tools import atomic_write, check_output_folder, check_outputs, commit_outputs

    for option, value in (("--scheduler", args.scheduler), ("--workers", args.workers),
                          ("--resume", args.resume or None)):
        if value is not None:
            raise ParameterError(f"{option}: an N-link plan runs in this process")
    params = load_chain_parameters(args.params)
    n = params.n_links
    angles_deg, angle_notes = _configurations(args, params, default_theta2)
    rate = args.sample_rate
    if not (math.isfinite(rate) and 1e-3 <= rate <= 1e6):
        raise ParameterError(f"--sample-rate {rate:g}: a rate in [0.001, 1e6] Hz")
    gains = _gains(args, n)
    if args.base_seed < 0:
        raise ParameterError(f"--base-seed {args.base_seed}: a whole number >= 0")
    if args.out is not None:
        check_output_folder(args.out)
        check_outputs([(f"--out {args.out}", args.out / CHAIN_PLAN_NAME)],
                      overwrite=args.overwrite)
    plan = plan_chain(params, np.radians(angles_deg), gains, args.durations, args.seeds,
                      resolutions_hz=args.resolutions, n_peaks=args.n_modes,
                      target=args.target, sample_rate_hz=rate, band_hz=args.noise_band,
                      search_band_hz=args.band, channel=args.channel,
                      sensors=dict(args.sensor), base_seed=args.base_seed,
                      progress=progress_by_tenths("flexarm plan"))
    names = [f"theta{j}_deg" for j in range(2, n + 1)]
    result = plan.to_dict()
    # the user's angles, not their radian round trip
    for row in [*result["configurations"], *result["rows"], *result["worst"]]:
        row.update(zip(names, (display_number(a) for a in
                               angles_deg[row["configuration"] - 1])))
    payload, bad = finite_json({"n_links": n, "parameters": params.source,
                                "channel": args.channel or "tip_accel_m_s2",
                                "kps": gains, "joint_angle_names": names, **result})
    payload["notes"] = angle_notes + payload["notes"]
    if bad:
        payload["notes"].append(
            f"{len(bad)} numbers not finite, given as null (a p95 is infinite where a mode "
            "was not found in more than 5 % of the seeds): " + ", ".join(bad[:5])
            + (" ..." if len(bad) > 5 else ""))
    if args.out is not None:
        args.out.mkdir(exist_ok=True)
        with atomic_write(args.out / CHAIN_PLAN_NAME) as handle:
            json.dump(payload, handle, indent=2, allow_nan=False)
            handle.write("\n")
        commit_outputs()
    if args.format == "json":
        emit_json(payload)
        return 0
    _print_table(payload, args, names)
    return 0


def _configurations(args: argparse.Namespace, params, default_theta2: str,
                    ) -> tuple[np.ndarray, list[str]]:
    """The plan's configurations [deg], shape (n, N - 1): the product of the angle lists
    (``--theta2`` ... ``--thetaN``), and the notes on them.

    A single link has none (``--theta2`` is refused, as on every command); of N >= 3 links
    an angle not given is 0, said in a note; ``--theta2`` not given is the plan's default
    sweep (``default_theta2``), said too. More than :data:`MAX_PLAN_CELLS` configuration x
    resolution cells are refused before anything runs.
    """
    n = params.n_links
    check_joint_count(args, params)
    if n == 1:
        check_theta2(args, 1, params.source)
        return np.zeros((1, 0)), []
    notes = []
    if args.theta2 is None:
        notes.append(f"--theta2 not given: theta2 = {default_theta2} deg, the plan's default")
    lists = [np.asarray(angle_list(default_theta2) if args.theta2 is None else args.theta2,
                        float)]
    for j in range(3, n + 1):
        value = getattr(args, f"theta{j}")
        if value is None:
            notes.append(f"--theta{j} not given: theta{j} = 0 deg")
            value = [0.0]
        lists.append(np.asarray(value, float))
    count = math.prod(a.size for a in lists)
    cells = count * len(args.resolutions)
    if cells > MAX_PLAN_CELLS:
        raise ParameterError(
            f"--theta2 ... --theta{n}, --resolutions: {cells} configuration x resolution "
            f"cells ({count} configurations x {len(args.resolutions)} resolutions), more "
            f"than {MAX_PLAN_CELLS}; use larger angle steps or fewer resolutions")
    return np.array(list(itertools.product(*lists)), float).reshape(count, n - 1), notes


def _print_table(payload: dict, args: argparse.Namespace, names: list[str]) -> None:
    """One row per configuration x resolution x mode, then the worst case per mode."""
    seeds = payload["seeds"]
    print(f"# N-link plan of {payload['parameters']}: channel {payload['channel']}, "
          f"{plural(len(payload['configurations']), 'configuration')}, {len(seeds)} seeds per "
          f"configuration and duration (seeds {seeds[0]}..{seeds[-1]} at every one), "
          f"target {100 * args.target:g} % (p95 of |error| <= target, coverage >= 90 %)")
    head = [*names, "resolution_hz", "mode", "reference_hz", "shortest_s"]
    print(" ".join(f"{h:>13}" for h in head) + "  p95 [%] / coverage per duration")
    for row in payload["rows"]:
        cells = "  ".join(
            f"{c['duration_s']:g}s:{'inf' if c['p95'] is None else format(100 * c['p95'], '.3g')}"
            f"/{c['coverage']:.2f}" for c in row["by_duration"])
        shown = [*(f"{row[name]:g}" for name in names), f"{row['resolution_hz']:g}",
                 str(row["mode"]), _number(row["reference_hz"], ".5f"),
                 _number(row["shortest_duration_s"], "g", "none")]
        print(" ".join(f"{v:>13}" for v in shown) + "  " + cells)
    print("# worst case per mode: the configuration needing the longest record, each at "
          "its best resolution")
    print(" ".join(f"{h:>13}" for h in ["mode", *names, "resolution_hz", "shortest_s"]))
    for w in payload["worst"]:
        shown = [str(w["mode"]), *(f"{w[name]:g}" for name in names),
                 _number(w["resolution_hz"], "g", "-"),
                 _number(w["shortest_duration_s"], "g", "none")]
        never = ["; ".join(", ".join(f"{name[:-4]} = {c[name]:g}" for name in names)
                           or "the single link" for c in payload["configurations"]
                           if c["configuration"] in w["never_met"])]
        tail = f"  never met at: {never[0]}" if w["never_met"] else ""
        print(" ".join(f"{v:>13}" for v in shown) + tail)
    for note in payload["notes"]:
        print(f"note: {note}")
    if args.out is not None:
        print(f"written: {args.out / CHAIN_PLAN_NAME}")


def _number(value, spec: str, missing: str = "-") -> str:
    return missing if value is None else format(value, spec)
