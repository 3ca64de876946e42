"""``flexarm calibrate LOGS --params FILE`` where FILE is an arm of N != 2 links.

The two-link calibration stays in :mod:`flexarm.cli.calibrate`; with an N-link parameter
file the logs (of one configuration, as ``flexarm simulate`` writes them for an N-link arm)
are identified on one channel (``--channel``, e.g. a strain gauge's) and one link's EI is
fitted to the frequencies (:func:`flexarm.calibrate_chain.calibrate_chain_ei`).
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

from flexarm.chain_parameters import load_chain_parameters
from flexarm.cli._chain_identify import _numbers, is_chain_file
from flexarm.cli._common import emit_json, frequency_band, progress
from flexarm.errors import ParameterError

#: Files ``--out DIR`` writes for an N-link arm.
CHAIN_OUTPUT_NAMES = ("calibrated.toml", "calibration.json", "calibration.png")
_EI = re.compile(r"(?:EI|link)(?P<link>[0-9]+)(?:\.flexural_rigidity)?", re.IGNORECASE)


def add_chain_arguments(p: argparse.ArgumentParser) -> None:
    """--channel and --band (the N-link path)."""
    p.add_argument("--channel", default=None, metavar="COLUMN",
                   help="N-link parameter file: the logs' response column identified, e.g. "
                        "a strain gauge's (default the tip accelerometer)")
    p.add_argument("--band", type=frequency_band, default=None, metavar="LO:HI",
                   help="N-link parameter file: the band searched for resonances [Hz]")


def requested(args: argparse.Namespace) -> bool:
    """True for an N-link parameter file; --channel or --band without one is refused."""
    if is_chain_file(args.params):
        return True
    for option, value in (("--channel", args.channel), ("--band", args.band)):
        if value is not None:
            raise ParameterError(f"{option}: applies with an N-link parameter file "
                                 "(--params FILE with links = N != 2)")
    return False


def _link(args: argparse.Namespace, n: int) -> int:
    free = list(args.free)
    if tuple(free) == ("EI1", "EI2", "tip_mass2") and n == 1:  # the two-link default
        return 1
    if len(free) != 1 or not (m := _EI.fullmatch(free[0])):
        raise ParameterError(f"--free {','.join(free)}: an N-link arm calibrates one link's "
                             "flexural rigidity, e.g. --free EI1")
    link = int(m["link"])
    if not 1 <= link <= n:
        raise ParameterError(f"--free {free[0]}: the arm has links 1 to {n}")
    return link


def _toml(params) -> str:
    lines = ["# flexarm calibrate: the N-link parameter file with the calibrated EI",
             f"links = {params.n_links}", ""]
    for section, values in params.to_dict().items():
        if section == "links":
            continue
        lines.append(f"[{section}]")
        lines += [f"{key} = {float(value)!r}" for key, value in values.items()]
        lines.append("")
    return "\n".join(lines)


def run_chain_calibrate(args: argparse.Namespace) -> int:
    """Identify the logs, fit one EI, print (and with --out write) the result."""
    from flexarm.calibrate_chain import calibrate_chain_ei, chain_frequencies_from_logs
    from flexarm.identify.records import read_log
    from flexarm.tools import (
        atomic_path,
        atomic_write,
        check_output_folder,
        check_outputs,
        commit_outputs,
        log_files,
        note_input,
    )

    params = load_chain_parameters(args.params)
    n = params.n_links
    link = _link(args, n)
    model = {"auto": "closed_loop", "closed_loop": "closed_loop",
             "exact": "spring_hinged"}[args.model]
    paths: list[Path] = []
    for item in args.inputs:
        note_input(item)
        paths += log_files(item) if Path(item).is_dir() else [Path(item)]
    if args.out is not None:
        check_output_folder(args.out)
        check_outputs([(f"--out {args.out}", args.out / name) for name in CHAIN_OUTPUT_NAMES],
                      overwrite=args.overwrite)
    say = (lambda message: None) if args.quiet else (
        lambda message: progress(f"flexarm calibrate: {message}"))
    say(f"identifying {len(paths)} log(s) on {args.channel or 'tip_accel_m_s2'}")
    head = read_log(paths[0]).metadata
    where = str(paths[0])
    if head.get("links") != n:
        raise ParameterError(f"{where}: header links = {head.get('links')!r}, but "
                             f"{params.source} has {n}")
    gains = _numbers(head.get("kps_v_per_rad"), "kps_v_per_rad", n, where)
    angles = ([] if n == 1 else
              _numbers(head.get("joint_angles_deg"), "joint_angles_deg", n - 1, where))
    f, s, notes = chain_frequencies_from_logs(paths, channel=args.channel, band=args.band,
                                              n_peaks=args.n_peaks,
                                              resolution_hz=args.resolution)
    if f.size == 0:
        raise ParameterError(f"{where}: no fitted resonance with an interval to calibrate on")
    if args.sigma_floor:
        s = [max(si, args.sigma_floor * fi) for fi, si in zip(f, s, strict=True)]
    n_modes = args.closed_loop_modes or head.get("n_modes") or 12
    zeta = head.get("damping_ratio", 0.0)
    say(f"fitting EI{link} to {f.size} frequencies ({model})")
    result = calibrate_chain_ei(f, s, params, [math.radians(a) for a in angles], gains,
                                link=link, model=model, n_modes=int(n_modes),
                                damping_ratio=float(zeta), alpha=args.alpha)
    payload = {"inputs": [str(p) for p in paths], "channel": args.channel or "tip_accel_m_s2",
               "n_links": n, **result.to_dict()}
    payload["notes"] = [*notes, *payload["notes"]]
    files = []
    if args.out is not None:
        args.out.mkdir(exist_ok=True)
        calibrated = params.replace_link(link, flexural_rigidity=result.estimate)
        with atomic_write(args.out / "calibrated.toml") as handle:
            handle.write(_toml(calibrated))
        with atomic_write(args.out / "calibration.json") as handle:
            json.dump(payload, handle, indent=2)
        ax = result.plot()
        with atomic_path(args.out / "calibration.png") as tmp:
            ax.figure.savefig(tmp, format="png", dpi=120, bbox_inches="tight")
        commit_outputs()
        files = [str(args.out / name) for name in CHAIN_OUTPUT_NAMES]
    payload["files"] = files
    if args.format == "json":
        emit_json(payload)
        return 0
    print(f"# EI{link} of {params.source} from {len(paths)} log(s), channel "
          f"{payload['channel']}, model {model}")
    print(f"{'mode':>4} {'identified [Hz]':>16} {'std [Hz]':>10} {'model [Hz]':>12}")
    for row in payload["frequencies"]:
        print(f"{row['mode']:>4} {row['frequency_hz']:>16.6f} {row['frequency_std_hz']:>10.2g}"
              f" {row['model_hz']:>12.6f}")
    lo, hi = result.ci95
    print(f"EI{link} = {result.estimate:.8g} N m^2 (start {result.start:.6g}), std "
          f"{result.std:.3g} ({100 * result.std / result.estimate:.2g} %), 95 % "
          f"[{lo:.8g}, {hi:.8g}]; chi-square {result.chi_square:.3g} "
          f"on {result.dof} dof" + ("" if result.p_value is None
                                    else f", p = {result.p_value:.3g}"))
    for note in payload["notes"]:
        print(f"note: {note}")
    if files:
        print("wrote " + ", ".join(files))
    return 0
