"""``flexarm shape``: input shapers scheduled on the elbow angle, from the model or from logs."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from flexarm import paper
from flexarm.cli import COMMAND_HELP, _chain_shape
from flexarm.cli._common import (
    MAX_DAMPING_RATIO,
    MAX_MODES,
    add_overwrite_argument,
    add_params_argument,
    angle_list,
    bounded_float,
    display_number,
    emit_json,
    mode_count,
    output_file,
    positive_float,
    progress,
    servo_gain,
)
from flexarm.cli._reader import add_reader_arguments, read_log_from_args
from flexarm.errors import IdentificationError, ParameterError

#: Frequency errors of the sensitivity table [-].
ERRORS = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)
#: The normal quantile of the 95 % intervals propagated from an identification.
Z95 = 1.959963984540054



def _modes(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected mode numbers such as 1,2,3") \
            from None
    if not values or min(values) < 1 or len(set(values)) != len(values):
        raise argparse.ArgumentTypeError(f"{text!r}: distinct mode numbers >= 1, e.g. 1,2,3")
    return values


def register(sub: argparse._SubParsersAction) -> None:
    from flexarm.shaping import KINDS

    p = sub.add_parser(
        "shape", help=COMMAND_HELP["shape"],
        description="Input shapers (ZV, ZVD, ZVDD, EI, convolved over the chosen modes) "
                    "designed on the closed loop's poles at each elbow angle (the shoulder "
                    "servo, or both servos with --kp2), or on the frequencies and damping "
                    "identified in logs (--from-log). For each: the impulse times [s] and "
                    "amplitudes, the duration (the delay it adds to a move), and the residual "
                    "vibration of each mode when its frequency is off by -30 to +30 %. With "
                    "--from-log, each mode's 95 % interval is propagated to the residual the "
                    "shaper guarantees. docs/shaping.md explains the method.",
        )
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--theta2", type=angle_list, metavar="LIST",
                        help="elbow angles [deg]: a list (0,45,90) or a range (0:90:15)")
    source.add_argument("--from-log", nargs="+", type=Path, metavar="LOG",
                        help="design from the resonances identified in these logs, each at "
                             "the elbow angle its header states")
    kp = paper.SHOULDER_KP_V_PER_RAD
    p.add_argument("--kp", type=servo_gain, default=kp, metavar="K_P",
                   help=f"shoulder servo gain K_P [V/rad] (default {kp:g}, the paper's)")
    p.add_argument("--kp2", type=servo_gain, default=None, metavar="K_P2",
                   help="close the elbow loop too, with this gain [V/rad] (default: elbow "
                        "locked)")
    p.add_argument("--modes", type=_modes, default=(1, 2, 3), metavar="LIST",
                   help="vibration modes to shape, 1 = the lowest (default 1,2,3)")
    p.add_argument("--shaper", choices=KINDS[1:], default="zvd",
                   help="shaper kind (default zvd)")
    p.add_argument("--tolerance", default=0.05, metavar="V",
                   type=bounded_float(0.0, 1.0, open_lo=True, open_hi=True,
                                      why="a fraction of the unshaped vibration"),
                   help="vibration tolerance of the EI shaper [-], 0 < V < 1 (default 0.05)")
    p.add_argument("--n-modes", type=mode_count, default=8, metavar="N",
                   help=f"system modes in the closed-loop model, 1 to {MAX_MODES} (default 8)")
    p.add_argument("--damping-ratio", default=0.0, metavar="ZETA",
                   type=bounded_float(0.0, MAX_DAMPING_RATIO, open_hi=True,
                                      why="a flexible mode is underdamped"),
                   help="structural modal damping ratio of the flexible modes, 0 <= ZETA < 1 "
                        "(default 0)")
    p.add_argument("--resolution", type=positive_float, default=paper.RESOLUTIONS_HZ[0],
                   metavar="HZ", help="frequency resolution of the identification of "
                                      "--from-log logs [Hz] (default %(default)g)")
    add_params_argument(p, " (e.g. the calibrated.toml of flexarm calibrate)")
    add_reader_arguments(p)
    _chain_shape.add_chain_arguments(p)
    p.add_argument("--csv", type=output_file, metavar="FILE",
                   help="write the lookup table (one row per angle and impulse) to this "
                        "file (default none; an existing file is refused unless --overwrite)")
    add_overwrite_argument(p, "replace the --csv file if it exists")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="table for people (default) or json for machines")
    p.set_defaults(run=run)


def _from_model(args, params) -> list[dict]:
    from flexarm.shaping import scheduled_shaper, sensitivity

    rows = []
    for deg in args.theta2:
        shaper = scheduled_shaper(params, math.radians(deg), args.kp, args.modes,
                                  args.shaper, kp2=args.kp2, n_modes=args.n_modes,
                                  damping_ratio=args.damping_ratio,
                                  vibration_tolerance=args.tolerance)
        rows.append({"theta2_deg": display_number(deg), "source": "model", "shaper": shaper,
                     "sensitivity": sensitivity(shaper, ERRORS), "guaranteed": None})
    return rows


def _from_logs(args) -> list[dict]:
    from flexarm.identify import identify_log
    from flexarm.shaping import design, guaranteed_residual, sensitivity

    rows = []
    need = max(args.modes)
    for path in args.from_log:
        log = read_log_from_args(path, args)
        ident = identify_log(log, resolution_hz=args.resolution, n_peaks=need)
        if ident.theta2_deg is None:
            raise IdentificationError(f"{path}: no elbow_angle_deg in the header; the "
                                      "shaper's angle must be known")
        fits = sorted(ident.fits, key=lambda fit: fit.frequency_hz)
        if len(fits) < need:
            raise IdentificationError(
                f"{path}: {len(fits)} resonance(s) identified, mode {need} asked for "
                "(--modes)")
        chosen = [fits[m - 1] for m in args.modes]
        f = np.array([fit.frequency_hz for fit in chosen])
        z = np.array([fit.damping_ratio for fit in chosen])
        sf = np.array([fit.frequency_std_hz for fit in chosen])
        sz = np.array([fit.damping_ratio_std for fit in chosen])
        shaper = design(args.shaper, f, z, vibration_tolerance=args.tolerance)
        bound = guaranteed_residual(shaper, np.column_stack([f - Z95 * sf, f + Z95 * sf]),
                                    np.column_stack([z - Z95 * sz, z + Z95 * sz]))
        notes = ["modes numbered by the identified resonances' frequencies (the lowest is "
                 "mode 1); a missed or spurious resonance shifts the numbering"]
        notes += [f"mode {m}: no finite interval, no residual guaranteed"
                  for m, b in zip(args.modes, bound, strict=True) if not np.isfinite(b)]
        progress(f"flexarm shape: {path}: " + ", ".join(
            f"{fi:.4f} Hz (zeta {zi:.4f})" for fi, zi in zip(f, z, strict=True)))
        rows.append({"theta2_deg": display_number(float(ident.theta2_deg)),
                     "source": str(path), "shaper": shaper,
                     "sensitivity": sensitivity(shaper, ERRORS),
                     "guaranteed": {"frequency_hz": f, "frequency_std_hz": sf,
                                    "damping_ratio": z, "damping_ratio_std": sz,
                                    "residual_bound": bound},
                     "notes": notes})
    return rows


def _write_csv(path: Path, rows: list[dict]) -> None:
    from flexarm.tools import atomic_write

    with atomic_write(path) as handle:
        handle.write("theta2_deg,impulse,time_s,amplitude,duration_s\n")
        for row in rows:
            s = row["shaper"]
            for i, (t, a) in enumerate(zip(s.times_s, s.amplitudes, strict=True), start=1):
                handle.write(f"{row['theta2_deg']:g},{i},{float(t)!r},{float(a)!r},"
                             f"{float(s.duration_s)!r}\n")


def run(args: argparse.Namespace) -> int:
    from flexarm.parameters import load_parameters
    from flexarm.tools import check_outputs, note_input

    for path in [*(args.from_log or []), *([args.params] if args.params else [])]:
        note_input(path)  # before the outputs are checked: none may be an input
    check_outputs([("--csv", args.csv)], overwrite=args.overwrite)
    if _chain_shape.requested(args):  # an N-link arm
        rows, parameters = _chain_shape.chain_rows(args, ERRORS)
        if args.csv is not None:
            _write_csv(args.csv, rows)
        if args.format == "json":
            emit_json(_payload(args, rows, parameters))
        else:
            _print_table(args, rows, parameters)
        return 0
    if args.from_log is not None and args.params is not None:
        raise ParameterError("--params is not used with --from-log (the shaper comes from "
                             "the identified frequencies); give one or the other")
    if args.from_log is not None and args.kp2 is not None:
        raise ParameterError("--kp2 is not used with --from-log (the logs' frequencies "
                             "already hold the servos)")
    if args.from_log is not None:
        rows = _from_logs(args)
        parameters = None
    else:
        params = load_parameters(args.params)
        rows = _from_model(args, params)
        parameters = params.source
    if args.csv is not None:
        _write_csv(args.csv, rows)
    if args.format == "json":
        emit_json(_payload(args, rows, parameters))
        return 0
    _print_table(args, rows, parameters)
    return 0


def _payload(args, rows, parameters) -> dict:
    notes = []
    shapers = []
    for row in rows:
        s = row["shaper"]
        entry = {"theta2_deg": row["theta2_deg"], "source": row["source"], **s.to_dict(),
                 "sensitivity": {"frequency_error": list(ERRORS),
                                 "residual": row["sensitivity"].T.tolist()}}
        if row["guaranteed"] is not None:
            g = row["guaranteed"]
            entry["identified"] = {k: np.asarray(v).tolist() for k, v in g.items()}
            entry["notes"] = entry["notes"] + row["notes"]
        shapers.append(entry)
    if args.csv is not None:
        notes.append(f"lookup table written to {args.csv}")
    return {"kind": args.shaper, "modes": list(args.modes), "kp_v_per_rad": args.kp,
            "kp2_v_per_rad": args.kp2, "vibration_tolerance": args.tolerance
            if args.shaper == "ei" else None, "parameters": parameters, "shapers": shapers,
            "notes": notes}


def _print_table(args, rows, parameters) -> None:
    servo = f"K_P = {args.kp:g} V/rad" + ("" if args.kp2 is None else
                                           f", K_P2 = {args.kp2:g} V/rad")
    origin = parameters if parameters is not None else "identified in the logs"
    print(f"# {args.shaper.upper()} shaper on modes {','.join(map(str, args.modes))}, "
          f"{servo}, from {origin}")
    print("# columns -30% .. +30%: residual vibration V [-] of the mode when its frequency is "
          "off by that much (1 = unshaped)"
          + ("; guaranteed: the largest V over the mode's 95 % interval of frequency and "
             "damping" if args.from_log else ""))
    errors = " ".join(f"{f'{100 * e:+.0f}%':>6}" for e in ERRORS)
    print(f"{'theta2':>7} {'mode':>4} {'f [Hz]':>9} {'zeta':>7} {'duration [s]':>12} "
          f"{errors}" + ("  guaranteed" if args.from_log else ""))
    for row in rows:
        s = row["shaper"]
        for k, mode in enumerate(args.modes):
            first = k == 0
            cells = " ".join(f"{v:6.4f}" for v in row["sensitivity"][:, k])
            bound = ""
            if row["guaranteed"] is not None:
                b = row["guaranteed"]["residual_bound"][k]
                bound = f"  {b:.2e}" if np.isfinite(b) else "  none"
            print(f"{row['theta2_deg']:>7g} {mode:>4} {s.frequency_hz[k]:9.5f} "
                  f"{s.damping_ratio[k]:7.5f} "
                  + (f"{s.duration_s:12.4f}" if first else " " * 12)
                  + f" {cells}{bound}")
        print(f"{'':>7} impulses t [s]: " + " ".join(f"{t:.4f}" for t in s.times_s))
        print(f"{'':>7} amplitudes:     " + " ".join(f"{a:.4f}" for a in s.amplitudes))
        for note in s.notes + tuple(row.get("notes", ())):
            print(f"{'':>7} note: {note}")
    if args.csv is not None:
        print(f"# lookup table written to {args.csv}")
