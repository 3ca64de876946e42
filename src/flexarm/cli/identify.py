"""``flexarm identify LOG``: resonances of a log (H1, peaks, modal fit) and their exports."""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from flexarm.cli._common import (
    emit_json,
    frequency_band,
    output_file,
    positive_float,
    positive_int,
)
from flexarm.cli._reader import add_reader_arguments, read_log_from_args
from flexarm.errors import IdentificationError, OutputError
from flexarm.formatting import finite_or_none, format_interval, plural
from flexarm.identify import identify_log
from flexarm.paper import RESOLUTIONS_HZ
from flexarm.tools import atomic_write

if TYPE_CHECKING:
    from flexarm.logs import Log

__all__ = ["register"]





def register(subparsers) -> None:
    """Add the ``identify`` subcommand."""
    parser = subparsers.add_parser(
        "identify", help="identify resonances of a log (H1, peaks, modal fit)",
        description=__doc__.splitlines()[0].replace("``", ""))
    parser.add_argument("log", type=Path, metavar="LOG",
                        help="log file (CSV or TSV; format: docs/log-format.md)")
    parser.add_argument("--resolution", type=positive_float, default=RESOLUTIONS_HZ[0],
                        metavar="HZ",
                        help="requested frequency resolution [Hz] (default %(default)g)")
    parser.add_argument("--n-peaks", type=positive_int, default=3, metavar="N",
                        help="number of resonances (default 3)")
    parser.add_argument("--estimator", choices=("H1", "H2"), default="H1",
                        help="H1 = S_uy/S_uu (noise on the acceleration, default) or "
                             "H2 = S_yy/S_yu (noise on the voltage)")
    parser.add_argument("--window", default="hann",
                        help="segment window (scipy.signal.get_window name; default hann)")
    parser.add_argument("--band", type=frequency_band, metavar="LO:HI",
                        help="frequency band searched [Hz]")
    parser.add_argument("--exclude", type=frequency_band, action="append", default=[],
                        metavar="LO:HI", help="frequency interval ignored [Hz] (repeatable)")
    parser.add_argument("--anti-alias", type=positive_float, metavar="HZ",
                        help="corner of the recording's anti-alias lowpass [Hz]; the default "
                             "band stops there (default: the log header's anti_alias line, "
                             "else not known: the band is where the input spectrum is within "
                             "10 dB of its maximum)")
    parser.add_argument("--theta2", type=float, metavar="DEG",
                        help="elbow angle [deg] for the model comparison (default: header)")
    parser.add_argument("--kp", type=positive_float, metavar="K_P",
                        help="shoulder servo gain [V/rad] of the record, for the closed-loop "
                             "comparison (default: the header's kp_v_per_rad)")
    parser.add_argument("--params", metavar="FILE",
                        help="TOML file overriding Table 2, for the model comparison")
    parser.add_argument("--plot", type=output_file, metavar="FILE",
                        help="write the FRF figure; the format follows the suffix "
                             "(.png, .pdf or .svg)")
    parser.add_argument("--csv", type=output_file, metavar="FILE",
                        help="write peaks and fits as CSV")
    parser.add_argument("--uff", type=output_file, metavar="FILE",
                        help="write FRF and coherence as UFF data-set 58")
    parser.add_argument("--format", choices=("table", "json"), default="table",
                        help="table (default; notes printed below it) or json on stdout")
    add_reader_arguments(parser)
    parser.set_defaults(run=run)


def _comparison(identification, params_file: str | None, theta2_deg: float | None,
                kp: object, metadata) -> dict | None:
    """The model comparison at the record's elbow angle, or None when it is unknown.

    When the header names the model the log was simulated with (``n_modes``,
    ``servo_rate_hz``, ``damping_ratio``), the closed-loop columns use that same model.
    """
    if theta2_deg is None:
        return None
    from flexarm.compare import LogModel, compare_identification
    from flexarm.parameters import load_parameters

    extra = ({"kp": float(kp)} if isinstance(kp, int | float) and not isinstance(kp, bool)
             and math.isfinite(kp) and kp > 0 else {})
    return compare_identification(identification, load_parameters(params_file),
                                  math.radians(theta2_deg),
                                  log_model=LogModel.from_metadata(metadata),
                                  metadata=metadata, **extra).to_dict()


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
    n_seg = payload["n_segments"]
    lines = [f"{payload['source']}: {payload['estimator']} at {payload['resolution_hz']:.5g} Hz "
             f"(requested {payload['requested_resolution_hz']:g} Hz), "
             f"{plural(n_seg, 'segment')}"]
    comparison = payload.get("comparison")
    labels = ([r["label"] for r in comparison["resonances"]] if comparison is not None
              else [f"#{i}" for i in range(1, len(payload["peaks"]) + 1)])
    head = "model mode" if comparison is not None else "resonance"
    lines.append(f"{head:>10} {'peak [Hz]':>10} {'coh':>6} {'fit f_n [Hz]':>13} "
                 f"{'95% CI [Hz]':>25} {'zeta':>8}")

    def number(value, fmt):
        return "-" if value is None else format(value, fmt)

    for label, p, f in zip(labels, payload["peaks"], payload["fit"] or
                           [None] * len(payload["peaks"]), strict=True):
        if f is None:
            fit_cells = f"{'-':>13} {'-':>25} {'-':>8}"
        else:
            lo, hi = f["ci95_hz"]
            interval = "[-, -]" if lo is None or hi is None else format_interval(lo, hi)
            fit_cells = (f"{number(f['frequency_hz'], '.6g'):>13} {interval:>25} "
                         f"{number(f['damping_ratio'], '.4f'):>8}")
        lines.append(f"{label:>10} {number(p['frequency_hz'], '.4f'):>10} "
                     f"{number(p['coherence'], '.3f'):>6} {fit_cells}")
    if comparison is not None:
        kp = comparison["kp_v_per_rad"]
        lines.append(f"model at theta2 = {comparison['theta2_deg']:g} deg"
                     + ("" if kp is None else f", K_P = {kp:g} V/rad")
                     + " (errors of the fit, in % and in bins of the estimate)")
        if comparison.get("closed_loop_model"):
            lines.append(f"  closed loop column: {comparison['closed_loop_model']}")
        lines.append(f"{'mode':>4} {'exact clamped':>14} {'closed loop':>12} {'fit':>12} "
                     f"{'vs exact':>22} {'vs closed loop':>24}")
        for m in comparison["modes"]:
            ve, vl = m["fit_vs_clamped"], m["fit_vs_closed_loop"]
            vs_exact = (f"{number(ve['percent'], '+.2f')} % "
                        f"({number(ve['bins'], '+.2f')} bins)")
            vs_loop = (f"{number(vl['percent'], '+.4f')} % "
                       f"({number(vl['bins'], '+.3f')} bins)")
            lines.append(
                f"{m['mode']:>4} {m['exact_clamped_hz']:>14.5f} "
                f"{number(m['closed_loop_hz'], '.5f'):>12} {number(m['fit_hz'], '.7g'):>12} "
                f"{vs_exact:>22} {vs_loop:>24}")
    for note in payload.get("notes", []):
        lines.append(f"note: {note}")
    return "\n".join(lines)


def _check_plot_suffix(path: Path | None) -> None:
    """Refuse a figure name whose suffix is not a format the figure can be written in,
    before the log is read."""
    if path is None:
        return
    from flexarm.identify.figures import FIGURE_FORMATS

    suffix = path.suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        raise OutputError(f"{path}: --plot writes {', '.join(FIGURE_FORMATS)} (from the file "
                          f"name's suffix), not {suffix or 'a name without suffix'!r}")


def read_record(path: Path, args: argparse.Namespace) -> Log:
    """Read one record file with the reader options: the one place where ``identify`` reads
    files (CSV/TSV logs today; other DAQ formats plug in here)."""
    return read_log_from_args(path, args)


def run(args: argparse.Namespace) -> int:
    """Read, identify, then (only when all that succeeded) write the requested outputs."""
    _check_plot_suffix(args.plot)
    log = read_record(args.log, args)
    try:
        identification = identify_log(log, resolution_hz=args.resolution, n_peaks=args.n_peaks,
                                      band=args.band, exclude=args.exclude,
                                      estimator=args.estimator, window=args.window,
                                      anti_alias_hz=args.anti_alias)
    except IdentificationError as exc:  # name the file and how its sample rate was found
        raise IdentificationError(f"{args.log}: {exc} ({log.sample_rate_note})") from None
    theta2_deg = args.theta2 if args.theta2 is not None else log.elbow_angle_deg
    kp = args.kp if args.kp is not None else log.metadata.get("kp_v_per_rad")
    comparison = _comparison(identification, args.params, theta2_deg, kp, log.metadata)
    payload = identification.to_dict()
    # what the reader assumed (units, sample rate): in the JSON notes, and on stderr with a table
    payload["notes"] = [*log.notes, *payload["notes"]]
    if args.format != "json":
        for note in log.notes:
            print(f"flexarm identify: note: {note}", file=sys.stderr)
    if comparison is not None:
        bad: list[str] = []
        payload["comparison"] = finite_or_none(comparison, bad, "comparison")
        payload["notes"] += comparison["notes"]
        if bad:
            payload["notes"].append(f"not a finite number, given as null: {', '.join(bad)}")
    # Outputs last, each atomic: a failure above leaves no file behind.
    if args.plot is not None:
        from flexarm.identify.figures import plot_identification

        exact = None if comparison is None else [m["exact_clamped_hz"]
                                                 for m in comparison["modes"]]
        plot_identification(identification, args.plot, exact_hz=exact)
    if args.csv is not None:
        _write_csv(identification, args.csv)
    if args.uff is not None:
        from flexarm.identify.exports import write_uff58

        write_uff58(identification.estimate, args.uff, input_name=log.input_name,
                    output_name=log.output_name)
    if args.format == "json":
        emit_json(payload)
    else:  # the reader's notes went to stderr above
        print(_table({**payload, "notes": payload["notes"][len(log.notes):]}))
    return 0
