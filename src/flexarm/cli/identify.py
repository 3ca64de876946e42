"""``flexarm identify LOG``: resonances of a log (H1, peaks, modal fit) and their exports."""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

from flexarm.cli._common import emit_json, positive_float, positive_int
from flexarm.cli._reader import add_reader_arguments, read_log_from_args
from flexarm.identify import identify_log
from flexarm.logs import COLUMNS
from flexarm.tools import atomic_write

__all__ = ["register"]


def _mapping(text: str) -> tuple[str, str]:
    name, sep, file_name = text.partition("=")
    if not sep or name.strip() not in COLUMNS or not file_name:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected CANONICAL=FILE_COLUMN with CANONICAL one of "
            f"{', '.join(COLUMNS)}")
    return name.strip(), file_name


def _interval(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(p) for p in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LO:HI in Hz") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise argparse.ArgumentTypeError(f"{text!r}: expected 0 <= LO < HI in Hz")
    return lo, hi


def _separator(text: str) -> str:
    named = {"tab": "\t", "\\t": "\t", "comma": ",", "semicolon": ";", "whitespace": r"\s+"}
    value = named.get(text.lower(), text)
    if len(value) != 1 and value != r"\s+":
        raise argparse.ArgumentTypeError(f"{text!r}: expected one character, tab, comma, "
                                         "semicolon or whitespace")
    return value


def register(subparsers) -> None:
    """Add the ``identify`` subcommand."""
    parser = subparsers.add_parser(
        "identify", help="identify resonances of a log (H1, peaks, modal fit)",
        description=__doc__.splitlines()[0])
    parser.add_argument("log", type=Path, metavar="LOG", help="log file (CSV, MODEL.md format)")
    parser.add_argument("--resolution", type=positive_float, default=0.049, metavar="HZ",
                        help="requested frequency resolution [Hz] (default 0.049)")
    parser.add_argument("--n-peaks", type=positive_int, default=3, metavar="N",
                        help="number of resonances (default 3)")
    parser.add_argument("--estimator", choices=("H1", "H2"), default="H1")
    parser.add_argument("--window", default="hann",
                        help="segment window (scipy.signal.get_window name; default hann)")
    parser.add_argument("--band", type=_interval, metavar="LO:HI",
                        help="frequency band searched [Hz]")
    parser.add_argument("--exclude", type=_interval, action="append", default=[],
                        metavar="LO:HI", help="frequency interval ignored [Hz] (repeatable)")
    parser.add_argument("--theta2", type=float, metavar="DEG",
                        help="elbow angle [deg] for the model comparison (default: header)")
    parser.add_argument("--kp", type=positive_float, metavar="K_P",
                        help="shoulder servo gain [V/rad] of the record, for the closed-loop "
                             "comparison (default: the header's kp_v_per_rad)")
    parser.add_argument("--params", metavar="FILE",
                        help="TOML file overriding Table 2, for the model comparison")
    parser.add_argument("--plot", type=Path, metavar="PNG", help="write the FRF figure")
    parser.add_argument("--csv", type=Path, metavar="FILE", help="write peaks and fits as CSV")
    parser.add_argument("--uff", type=Path, metavar="FILE",
                        help="write FRF and coherence as UFF data-set 58")
    parser.add_argument("--format", choices=("table", "json"), default="table")
    add_reader_arguments(parser)
    parser.set_defaults(run=run)


def _comparison(identification, params_file: str | None, theta2_deg: float | None,
                kp: object) -> dict | None:
    """The model comparison at the record's elbow angle, or None when it is unknown."""
    if theta2_deg is None:
        return None
    from flexarm.compare import compare_identification
    from flexarm.parameters import load_parameters

    extra = {"kp": float(kp)} if isinstance(kp, int | float) else {}
    return compare_identification(identification, load_parameters(params_file),
                                  math.radians(theta2_deg), **extra)


def _write_csv(identification, path: Path) -> None:
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["kind", "index", "frequency_hz", "magnitude", "coherence",
                         "uncertainty_hz", "damping_ratio", "ci95_low_hz", "ci95_high_hz",
                         "ci95_damping_low", "ci95_damping_high"])
        for i, p in enumerate(identification.peaks, start=1):
            writer.writerow(["peak", i, repr(p.frequency_hz), repr(p.magnitude),
                             repr(p.coherence), repr(p.uncertainty_hz), "", "", "", "", ""])
        for i, f in enumerate(identification.fits, start=1):
            writer.writerow(["fit", i, repr(f.frequency_hz), "", "", repr(f.std_hz),
                             repr(f.damping_ratio), repr(f.ci95_hz[0]), repr(f.ci95_hz[1]),
                             repr(f.ci95_damping[0]), repr(f.ci95_damping[1])])


def _table(payload: dict) -> str:
    lines = [f"{payload['source']}: {payload['estimator']} at {payload['resolution_hz']:.5g} Hz "
             f"(requested {payload['requested_resolution_hz']:g} Hz), "
             f"{payload['n_segments']} segments",
             f"{'mode':>4} {'peak [Hz]':>10} {'coh':>6} {'fit f_n [Hz]':>13} "
             f"{'95% CI [Hz]':>23} {'zeta':>8}"]
    for i, (p, f) in enumerate(zip(payload["peaks"], payload["fit"], strict=True), start=1):
        lines.append(f"{i:>4} {p['frequency_hz']:>10.4f} {p['coherence']:>6.3f} "
                     f"{f['frequency_hz']:>13.5f} "
                     f"[{f['ci95_hz'][0]:>9.5f}, {f['ci95_hz'][1]:>9.5f}] "
                     f"{f['damping_ratio']:>8.4f}")
    comparison = payload.get("comparison")
    if comparison is not None:
        kp = comparison["kp_v_per_rad"]
        lines.append(f"model at theta2 = {comparison['theta2_deg']:g} deg"
                     + ("" if kp is None else f", K_P = {kp:g} V/rad")
                     + " (errors of the fit; bins of the estimate)")
        lines.append(f"{'mode':>4} {'exact clamped':>14} {'closed loop':>12} {'fit':>10} "
                     f"{'vs exact':>16} {'vs closed loop':>18}")

        def cell(value, fmt):
            return "-" if value is None else format(value, fmt)

        for m in comparison["modes"]:
            ve, vl = m["fit_vs_clamped"], m["fit_vs_closed_loop"]
            lines.append(
                f"{m['mode']:>4} {m['exact_clamped_hz']:>14.5f} "
                f"{cell(m['closed_loop_hz'], '.5f'):>12} {cell(m['fit_hz'], '.5f'):>10} "
                f"{cell(ve['percent'], '+.2f') + ' %':>9} {cell(ve['bins'], '+.2f'):>6} "
                f"{cell(vl['percent'], '+.4f') + ' %':>11} {cell(vl['bins'], '+.3f'):>6}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Read, identify, then (only when all that succeeded) write the requested outputs."""
    log = read_log_from_args(args.log, args)
    identification = identify_log(log, resolution_hz=args.resolution, n_peaks=args.n_peaks,
                                  band=args.band, exclude=args.exclude,
                                  estimator=args.estimator, window=args.window)
    payload = identification.to_dict()
    theta2_deg = args.theta2 if args.theta2 is not None else log.elbow_angle_deg
    kp = args.kp if args.kp is not None else log.metadata.get("kp_v_per_rad")
    comparison = _comparison(identification, args.params, theta2_deg, kp)
    if comparison is not None:
        payload["comparison"] = comparison
    # Outputs last, each atomic: a failure above leaves no file behind.
    if args.plot is not None:
        from flexarm.plots import plot_identification

        exact = None if comparison is None else [m["exact_clamped_hz"]
                                                 for m in comparison["modes"]]
        plot_identification(identification, args.plot, exact_hz=exact)
    if args.csv is not None:
        _write_csv(identification, args.csv)
    if args.uff is not None:
        from flexarm.uff import write_uff58

        write_uff58(identification.estimate, args.uff, input_name=log.input_name,
                    output_name=log.output_name)
    if args.format == "json":
        emit_json(payload)
    else:
        print(_table(payload))
    return 0
