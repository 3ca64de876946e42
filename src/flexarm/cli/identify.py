"""``flexarm identify RECORD...``: resonances of one or more records (H1, peaks, modal fit) and
their exports."""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.cli import COMMAND_HELP
from flexarm.cli._channels import add_channel_arguments, channel_reader_options, resolve_channels
from flexarm.cli._common import (
    add_overwrite_argument,
    elbow_angle,
    emit_json,
    frequency_band,
    mode_count,
    output_file,
    positive_float,
    positive_servo_gain,
    progress,
)
from flexarm.cli._reader import accel_unit_option, add_reader_arguments, check_distinct_records
from flexarm.errors import (
    FlexarmError,
    IdentificationError,
    LogFormatError,
    OutputError,
    ParameterError,
)
from flexarm.formatting import finite_or_none, format_interval, plural
from flexarm.identify import (
    anti_alias_from_metadata,
    identify_log,
    identify_records,
    identify_two_inputs,
)
from flexarm.paper import RESOLUTIONS_HZ
from flexarm.tools import atomic_write, check_outputs, commit_outputs, note_input

if TYPE_CHECKING:
    from flexarm.identify.records.logs import Log

__all__ = ["register"]

#: ``--window`` values that are impact-test windows (flexarm.identify.impact), not segment windows.
IMPACT_WINDOWS = ("force", "exponential")

STABILISATION_FORMATS = ("png", "pdf", "svg", "csv")



def order_range(text: str) -> range:
    """Model orders ``LO:HI[:STEP]`` (HI included), e.g. ``2:40:2``."""
    parts = text.split(":")
    try:
        numbers = [int(p) for p in parts]
    except ValueError:
        numbers = []
    if len(numbers) not in (2, 3) or not (1 <= numbers[0] <= numbers[1]) or (
            len(numbers) == 3 and numbers[2] < 1):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected model orders LO:HI[:STEP], integers 1 <= LO <= HI, e.g. 2:40:2")
    step = numbers[2] if len(numbers) == 3 else 1
    return range(numbers[0], numbers[1] + 1, step)


def register(subparsers) -> None:
    """Add the ``identify`` subcommand."""
    parser = subparsers.add_parser(
        "identify", help=COMMAND_HELP["identify"],
        description="Identify the resonances of one or more records: the H1 (or H2) frequency "
                    "response, its peaks and a modal fit with intervals, compared with the "
                    "model when the angle and gain are known, and their exports.")
    parser.add_argument("log", type=Path, nargs="+", metavar="RECORD",
                        help="record file(s) or folder(s) of one configuration: CSV/TSV log "
                             "(docs/log-format.md), NI TDMS, UFF 58/58b, MATLAB .mat or HDF5; "
                             "several records are averaged. Or files of measured FRFs (UFF 58 "
                             "FRFs, function type 4, or CSV in the layout --frf-csv writes): "
                             "every FRF is a channel, identified with --method peaks or lscf "
                             "and shapes over the FRFs")
    parser.add_argument("--resolution", type=positive_float, default=RESOLUTIONS_HZ[0],
                        metavar="HZ",
                        help="requested frequency resolution [Hz] (default %(default)g)")
    parser.add_argument("--n-peaks", type=mode_count, default=3, metavar="N",
                        help="number of resonances reported (default 3). Which: the local "
                             "maxima of |H| (and of |H|/omega^2 on a stronger mode's flank) "
                             "in the band with a prominence of at least --prominence and a "
                             "coherence of at least --min-coherence, then the N lowest in "
                             "frequency (--select prominent: the N most prominent), with "
                             "or without --band; a peak below the lowest frequency the "
                             "modal fit supports on the record is skipped with a note")
    parser.add_argument("--select", choices=("lowest", "prominent"), default="lowest",
                        help="which N of the qualifying peaks are reported: the lowest in "
                             "frequency (default) or the most prominent (an impact test's "
                             "band with weaker side peaks)")
    parser.add_argument("--prominence", type=positive_float, default=0.02,
                        metavar="DECADES",
                        help="least prominence of a peak in log10|H| (default 0.02, 5 %%; "
                             "in a noisy estimate its variance makes wiggles that pass "
                             "it where |H| is small: a band above them, a larger value or "
                             "--select prominent keeps them out)")
    parser.add_argument("--min-coherence", type=_coherence_level, metavar="LEVEL",
                        help="coherence floor of a peak, 0 to 1 (default: the level zero "
                             "coherence exceeds with probability 5 %% over the estimate's "
                             "averages, 0.052 for 57; leakage of a mode narrower than the "
                             "bin pulls its peak's coherence down, see the notes)")
    parser.add_argument("--estimator", choices=("H1", "H2"), default="H1",
                        help="H1 = S_uy/S_uu (noise on the acceleration, default) or "
                             "H2 = S_yy/S_yu (noise on the voltage)")
    parser.add_argument("--window", default="hann",
                        help="segment window (scipy.signal.get_window name; default hann), or "
                             "an impact-test window on the whole record: force (a tapered "
                             "rectangle on the input's pulse) or exponential (on input and "
                             "output; the damping it adds is subtracted from the fit); both "
                             "then use boxcar segments")
    impact = parser.add_argument_group(
        "impact test", "hammer records: each hit a record; double hits and clipping flagged "
                       "(or refused with --strict) on every record")
    impact.add_argument("--trigger", type=_trigger_level, metavar="LEVEL",
                        help="cut each file into hits where the input (force) reaches LEVEL "
                             "(negative: falls to it) [input unit]")
    impact.add_argument("--pre-trigger", type=_nonnegative_int, default=0, metavar="N",
                        help="samples kept before each trigger (default 0; with --trigger)")
    impact.add_argument("--strict", action="store_true",
                        help="refuse a record with a double hit or a clipped channel instead "
                             "of noting it")
    parser.add_argument("--band", type=frequency_band, metavar="LO:HI",
                        help="frequency band searched [Hz]")
    parser.add_argument("--exclude", type=frequency_band, action="append", default=[],
                        metavar="LO:HI", help="frequency interval ignored [Hz] (repeatable)")
    parser.add_argument("--anti-alias", type=positive_float, metavar="HZ",
                        help="corner of the recording's anti-alias lowpass [Hz]; the default "
                             "band stops there (default: the log header's anti_alias line, "
                             "else not known: the band is where the input spectrum is within "
                             "10 dB of its maximum)")
    parser.add_argument("--theta2", type=elbow_angle, metavar="DEG",
                        help="elbow angle [deg] for the model comparison (default: header)")
    parser.add_argument("--kp", type=positive_servo_gain, metavar="K_P",
                        help="shoulder servo gain [V/rad] of the record, for the closed-loop "
                             "comparison (default: the header's kp_v_per_rad)")
    parser.add_argument("--kp2", type=positive_float, metavar="K_P2",
                        help="elbow servo gain [V/rad] of the record: the comparison is "
                             "with both joints servo-driven (default: the header's "
                             "kp2_v_per_rad, else the elbow locked)")
    parser.add_argument("--params", metavar="FILE",
                        help="TOML file overriding Table 2, for the model comparison")
    parser.add_argument("--plot", type=output_file, metavar="FILE",
                        help="write the FRF figure; the format follows the suffix "
                             "(.png, .pdf or .svg)")
    parser.add_argument("--csv", type=output_file, metavar="FILE",
                        help="write peaks and fits as CSV")
    parser.add_argument("--uff", type=output_file, metavar="FILE",
                        help="write FRF and coherence as UFF data-set 58 (ID line 3 states "
                             "n_averages)")
    parser.add_argument("--frf-csv", type=output_file, metavar="FILE",
                        help="write the FRF as CSV: frequency_hz, re, im, abs, phase_deg, "
                             "coherence, n_averages")
    parser.add_argument("--shapes-csv", type=output_file, metavar="FILE",
                        help="write the fitted modes' residue at each response channel (the "
                             "mode shape at the sensors) as CSV")
    add_overwrite_argument(parser)
    parser.add_argument("--shapes-plot", type=output_file, metavar="FILE",
                        help="with several response channels: draw each fitted mode's shape "
                             "at the sensors, beside the model's when compared (.png, .pdf "
                             "or .svg)")
    parser.add_argument("--phase-unwrap", action="store_true",
                        help="with --plot: draw the phase unwrapped")
    parser.add_argument("--xscale", choices=("linear", "log"), default="linear",
                        help="with --plot: frequency axis scale (default linear)")
    parser.add_argument("--yscale", choices=("linear", "log"), default="log",
                        help="with --plot: |H| axis scale (default log)")
    parser.add_argument("--method", choices=("peaks", "lscf", "ssi"), default="peaks",
                        help="start the modal fit at peaks of |H1| (default) or at the poles "
                             "a p-LSCF stabilisation diagram selects. Measured on 24 virtual "
                             "logs: from the data alone lscf selects mode 1 in 21/24 at "
                             "0.049 Hz and 0/24 at 0.098 Hz (mode 1 narrower than a 20th of "
                             "the bin); with the model's frequencies in 24/24 at both, then "
                             "marked as supported by the model; peaks meets the targets at "
                             "both without a model; ssi: the poles of an input-output "
                             "subspace diagram of the record (time domain; on independent "
                             "finite-element logs modes 1-3 from the data alone at both "
                             "resolutions; docs/identification.md)")
    parser.add_argument("--orders", type=order_range, metavar="LO:HI[:STEP]",
                        help="model orders of the lscf diagram (default 2:N:2, N the highest "
                             "even order with 2(N+1) unknowns at most the number of bins in "
                             "the band, at most 40; ssi: 2:40:2, its block rows the highest "
                             "order, at least 40)")
    parser.add_argument("--lscf-diagram", choices=("welch", "record"), default="welch",
                        help="with --method lscf: build the diagram on the Welch H1 (default) "
                             "or on the whole-record ratio Y/U (leakage-free; orders 2:60:2; "
                             "modes 1-3 of independent finite-element logs from the data "
                             "alone, docs/identification.md)")
    parser.add_argument("--stabilisation", type=output_file, action="append", default=[],
                        metavar="FILE",
                        help="with --method lscf or ssi: write the stabilisation diagram; .png, "
                             ".pdf or .svg draws it, .csv writes its data (repeatable)")
    parser.add_argument("--seed-from-model", action="store_true",
                        help="with --method lscf: also start a fit at the model frequency of "
                             "each model mode the diagram did not select (a note says so)")
    parser.add_argument("--no-model-support", action="store_true",
                        help="with --method lscf: select only the poles the diagram repeats "
                             "over half its orders; by default a model mode none matches is "
                             "also selected when the diagram's poles in its interval carry "
                             "the FRF there (marked * and noted)")
    parser.add_argument("--format", choices=("table", "json"), default="table",
                        help="table (default; notes printed below it) or json on stdout")
    add_channel_arguments(parser)
    add_reader_arguments(parser)
    parser.set_defaults(run=run)


def _gain(value: object) -> float | None:
    """A servo gain of the header or the command line, or None when it is not a positive
    finite number."""
    return (float(value) if isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0 else None)


def _comparison(identification, params_file: str | None, theta2_deg: float | None,
                kp: object, metadata, kp2: object = None) -> dict | None:
    """The model comparison at the record's elbow angle, or None when it is unknown.

    When the header names the model the log was simulated with (``n_modes``,
    ``servo_rate_hz``, ``damping_ratio``), the closed-loop columns use that same model;
    with an elbow gain (``--kp2`` or the header's ``kp2_v_per_rad``) it is the two-servo
    loop.
    """
    if theta2_deg is None:
        return None
    from flexarm.compare import LogModel, compare_identification
    from flexarm.parameters import load_parameters

    extra = {} if _gain(kp) is None else {"kp": _gain(kp)}
    if extra and _gain(kp2) is not None:
        extra["kp2"] = _gain(kp2)
    result = compare_identification(identification, load_parameters(params_file),
                                    math.radians(theta2_deg),
                                    log_model=LogModel.from_metadata(metadata),
                                    metadata=metadata, **extra).to_dict()
    return result


#: The library's names for what the command line spells as options (notes are written by
#: the library, which names its own arguments; the command prints its own options).
_CLI_WORDS = (("a lower min_coherence", "a lower --min-coherence"),
              ("(min_coherence lowers it)", "(--min-coherence lowers it)"),
              ("(n_peaks)", "(--n-peaks)"),
              ("(a longer record, or fit=False for the peaks alone)", "(a longer record)"))


def _cli_words(note: str) -> str:
    for api, cli in _CLI_WORDS:
        note = note.replace(api, cli)
    return note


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
             f"{plural(n_seg, 'segment')}"
             + (f" over {payload['n_records']} records" if payload["n_records"] > 1 else "")
             + f", n_averages = {payload['n_averages']}"]
    comparison = payload.get("comparison")
    labels = ([r["label"] for r in comparison["resonances"]] if comparison is not None
              else [f"#{i}" for i in range(1, len(payload["peaks"]) + 1)])
    head = "model mode" if comparison is not None else "resonance"
    start = "pole [Hz]" if payload.get("method") in ("lscf", "ssi") else "peak [Hz]"
    lines.append(f"{head:>10} {start:>10} {'coh':>6} {'fit f_n [Hz]':>13} "
                 f"{'95% CI [Hz]':>25} {'zeta':>8}")

    def number(value, fmt):
        return "-" if value is None else format(value, fmt)

    by_model = {p["frequency_hz"] for p in (payload.get("lscf") or {}).get("selected_poles", [])
                if p.get("support") == "model"}
    for label, p, f in zip(labels, payload["peaks"], payload["fit"] or
                           [None] * len(payload["peaks"]), strict=True):
        if f is None:
            fit_cells = f"{'-':>13} {'-':>25} {'-':>8}"
        else:
            lo, hi = f["ci95_hz"]
            interval = "[-, -]" if lo is None or hi is None else format_interval(lo, hi)
            fit_cells = (f"{number(f['frequency_hz'], '.6g'):>13} {interval:>25} "
                         f"{number(f['damping_ratio'], '.4f'):>8}")
        mark = "*" if p["frequency_hz"] in by_model else ""
        lines.append(f"{label:>10} {number(p['frequency_hz'], '.4f') + mark:>10} "
                     f"{number(p['coherence'], '.3f'):>6} {fit_cells}")
    if by_model:
        lines.append("* pole selected with the model's support: no cluster of the diagram "
                     "repeated over half the orders there (see the note)")
    if comparison is not None:
        kp, kp2 = comparison["kp_v_per_rad"], comparison.get("kp2_v_per_rad")
        lines.append(f"model at theta2 = {comparison['theta2_deg']:g} deg"
                     + ("" if kp is None else f", K_P = {kp:g} V/rad")
                     + ("" if kp2 is None else f", K_P2 = {kp2:g} V/rad")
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
    two = payload.get("two_input")
    if two is not None:
        coh = two["multiple_coherence"]
        lines.append(f"two inputs ({two['estimator']}, {two['resolution_hz']:.5g} Hz, "
                     f"n_averages = {two['n_averages']}; multiple coherence in the band: min "
                     f"{number(coh['min'], '.3f')}, median {number(coh['median'], '.3f')})")
        for entry in two["inputs"]:
            cells = ", ".join(f"{p['frequency_hz']:.4f} Hz (|H| {p['magnitude']:.4g})"
                              for p in entry["peaks"]) or "none"
            lines.append(f"  {entry['input']}: peaks {cells}")
    lines += _channel_lines(payload)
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


def _check_stabilisation(args: argparse.Namespace) -> None:
    """Refuse --stabilisation without lscf, or with a suffix it cannot write, before reading."""
    for path in args.stabilisation:
        if args.method not in ("lscf", "ssi"):
            raise OutputError(f"{path}: --stabilisation needs --method lscf or ssi")
        suffix = path.suffix.lower().lstrip(".")
        if suffix not in STABILISATION_FORMATS:
            raise OutputError(f"{path}: --stabilisation writes "
                              f"{', '.join(STABILISATION_FORMATS)} (from the file name's "
                              f"suffix), not {suffix or 'a name without suffix'!r}")
    if args.orders is not None and args.method not in ("lscf", "ssi"):
        raise ParameterError("--orders needs --method lscf or ssi")
    given = [name for name, value in (("--seed-from-model", args.seed_from_model),
                                      ("--no-model-support", args.no_model_support)) if value]
    if given and args.method != "lscf":
        raise ParameterError(f"{' and '.join(given)} need{'s' if len(given) == 1 else ''} "
                             "--method lscf")
    peak_options = [name for name, value in (("--min-coherence", args.min_coherence is not None),
                                             ("--select", args.select != "lowest"),
                                             ("--prominence", args.prominence != 0.02))
                    if value]
    if peak_options and args.method == "lscf":
        raise ParameterError(f"{' and '.join(peak_options)}: the peak rules of --method peaks; "
                             "--method lscf selects poles from its diagram")


def _model_lines(params_file: str | None, theta2_deg: float | None, kp: object,
                 metadata, kp2: object = None) -> dict[str, list[float]]:
    """Model frequencies of modes 1-3 at the record's angle: exact clamped and, with a gain,
    closed loop (the log's own model when the header names it); empty when the angle is
    unknown."""
    if theta2_deg is None:
        return {}
    from flexarm.compare import LogModel, match_modes, model_frequencies
    from flexarm.parameters import load_parameters

    gain = (float(kp) if isinstance(kp, int | float) and not isinstance(kp, bool)
            and math.isfinite(kp) and kp > 0 else None)
    log_model = LogModel.from_metadata(metadata)
    extra = ({} if log_model is None else
             {"n_model_modes": log_model.n_modes, "servo_rate_hz": log_model.servo_rate_hz,
              "damping_ratio": log_model.damping_ratio})
    if gain is not None and _gain(kp2) is not None:
        extra["kp2"] = _gain(kp2)
    model = model_frequencies(load_parameters(params_file), math.radians(theta2_deg), gain,
                              **(extra if gain is not None else {}))
    lines = {"exact clamped": [float(f) for f in model.clamped_hz]}
    if model.closed_loop_hz is not None:
        of = match_modes(model.closed_loop_hz, model.clamped_hz)
        lines["closed loop"] = [float(model.clamped_hz[j]) if i is None
                                else float(model.closed_loop_hz[i]) for j, i in enumerate(of)]
    return lines


def _write_stabilisation(identification, paths, lines: dict[str, list[float]]) -> None:
    from flexarm.tools import atomic_path

    result = identification.lscf
    for path in paths:
        if path.suffix.lower() == ".csv":
            table = result.to_long_dataframe(lines)
            with atomic_write(path) as handle:
                table.to_csv(handle, index=False, lineterminator="\n")
            continue
        ax = result.plot(reference_hz=lines)
        name = "p-LSCF" if identification.method == "lscf" else "input-output SSI"
        ax.set_title(f"{identification.source}: {name} stabilisation diagram")
        with atomic_path(path) as tmp:
            ax.figure.savefig(tmp, format=path.suffix.lower().lstrip("."), dpi=120)


def read_record(path: Path, args: argparse.Namespace) -> Log:
    """Read one record file with the reader options: the one place where ``identify`` reads
    files, any format :func:`flexarm.identify.records.read_measurement` knows (by the suffix)."""
    from flexarm.identify.records.daq import read_measurement

    try:
        columns, outputs = channel_reader_options(args)
    except FlexarmError as exc:
        raise type(exc)(f"{path}: {exc}") from None
    return read_measurement(path, columns=columns or None,
                            ignore_columns=tuple(args.ignore_column), separator=args.separator,
                            decimal=args.decimal, accel_unit=accel_unit_option(args),
                            time_unit=args.time_unit, sample_rate_hz=args.sample_rate,
                            channels=outputs)


def _frf_files(paths: list[Path]) -> bool:
    """Whether the files hold measured FRFs (all of them) rather than time records (none);
    a mixture is refused."""
    from flexarm.identify.records.daq import is_frf_file

    kinds = [is_frf_file(path) for path in paths]
    if any(kinds) and not all(kinds):
        frf, record = (next(p for p, k in zip(paths, kinds, strict=True) if k is want)
                       for want in (True, False))
        raise LogFormatError(f"{record}: a time record given with the measured FRFs of {frf}: "
                             "identify takes either records or FRFs")
    return all(kinds)


def record_paths(paths: list[Path]) -> list[Path]:
    """The record files named on the command line, a folder standing for its measurement
    files (by suffix, sorted by name); a file named twice is refused."""
    from flexarm.identify.records.daq import SUFFIXES

    found: list[Path] = []
    for path in paths:
        if path.is_dir():
            inside = sorted(p for p in path.iterdir()
                            if p.is_file() and p.suffix.lower() in SUFFIXES)
            if not inside:
                raise LogFormatError(f"{path}: folder holds no measurement file "
                                     f"({', '.join(sorted(SUFFIXES))})")
            found += inside
        else:
            found.append(path)
    seen: dict[Path, Path] = {}
    for path in found:
        key = path.resolve()
        if key in seen:
            raise LogFormatError(f"{path}: record given twice (also as {seen[key]})")
        seen[key] = path
    check_distinct_records(found)
    return found


def check_same_configuration(logs: list[Log]) -> None:
    """Refuse records that disagree in sample rate, channels or header elbow angle, in one
    line naming both files."""
    first = logs[0]
    for log in logs[1:]:
        if not math.isclose(log.sample_rate_hz, first.sample_rate_hz, rel_tol=1e-9):
            what = (f"sample rate {log.sample_rate_hz:.9g} Hz, {first.source} "
                    f"{first.sample_rate_hz:.9g} Hz")
        elif (log.input_name, log.output_name) != (first.input_name, first.output_name):
            what = (f"channels {log.input_name} -> {log.output_name}, {first.source} "
                    f"{first.input_name} -> {first.output_name}")
        elif list(log.channels) != list(first.channels):  # whichever record comes first
            what = (f"response channels {', '.join(log.channels) or 'none of its own'}, "
                    f"{first.source} {', '.join(first.channels) or 'none of its own'}")
        elif (log.voltage2_v is None) != (first.voltage2_v is None):
            count = {True: "one input", False: "two inputs"}
            what = (f"{count[log.voltage2_v is None]}, {first.source} "
                    f"{count[first.voltage2_v is None]}")
        elif (log.elbow_angle_deg is None) != (first.elbow_angle_deg is None) or (
                log.elbow_angle_deg is not None
                and not math.isclose(log.elbow_angle_deg, first.elbow_angle_deg,
                                     rel_tol=0.0, abs_tol=1e-9)):
            what = (f"header elbow angle {log.elbow_angle_deg} deg, {first.source} "
                    f"{first.elbow_angle_deg} deg")
        else:
            continue
        raise LogFormatError(f"{log.source}: not the configuration of {first.source}: {what}; "
                             "averaged records must agree")


def _coherence_level(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a coherence level from 0 to 1")
    return value


def _nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number >= 0")
    return value


def _trigger_level(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value == 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite level other than 0 "
                                         "(negative: a falling trigger)")
    return value


def _name(log: Log) -> str:
    return "record" if log.source is None else Path(log.source).name


def _checked(notes: list[str], strict: bool, check, *args, **kwargs) -> None:
    """Run an impact check (``refuse=True``): its one-line message becomes a note, or with
    ``--strict`` the refusal."""
    try:
        check(*args, refuse=True, **kwargs)
    except IdentificationError as exc:
        if strict:
            raise
        notes.append(str(exc))


def _impact_records(logs: list[Log], args: argparse.Namespace
                    ) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str], object]:
    """The records of an impact test: each file, or each hit of it (``--trigger``), checked
    for a double hit and clipping, with the force or exponential window applied.

    Returns the (u, y) records, the notes and the exponential window (None without one).
    """
    from flexarm.identify.impact import (
        check_clipping,
        check_double_hit,
        exponential_window,
        force_window,
        split_hits,
    )

    pieces: list[tuple[str, Log, np.ndarray, np.ndarray]] = []
    notes: list[str] = []
    for log in logs:
        u = np.asarray(log.voltage_v, dtype=float)
        y = np.asarray(log.tip_accel_m_s2, dtype=float)
        if args.trigger is None:
            pieces.append((_name(log), log, u, y))
            continue
        hits = split_hits(u, log.sample_rate_hz, level=args.trigger,
                          pretrigger_samples=args.pre_trigger)
        if hits.n_hits == 0:
            raise IdentificationError(f"{log.source}: no complete hit at --trigger "
                                      f"{args.trigger:g} with --pre-trigger {args.pre_trigger} "
                                      f"({len(hits.dropped)} too near the record's ends)")
        for k in range(hits.n_hits):
            pieces.append((f"{_name(log)} hit {k + 1}", log, hits.segment(k, u),
                           hits.segment(k, y)))
    length = min(u.size for _, _, u, _ in pieces)
    if any(u.size > length for _, _, u, _ in pieces):
        notes.append(f"records cut to the shortest, {length} samples, for the common fit")
    records, window = [], None
    for name, log, u, y in pieces:
        u, y = u[:length], y[:length]
        rate = log.sample_rate_hz
        _checked(notes, args.strict, check_double_hit, u, rate, name=name)
        _checked(notes, args.strict, check_clipping, u, name=name, channel=log.input_name)
        _checked(notes, args.strict, check_clipping, y, name=name, channel=log.output_name)
        if args.window == "force":
            u = force_window(u, rate).apply(u)
        elif args.window == "exponential":
            start = args.pre_trigger if args.trigger is not None else 0
            window = exponential_window(length, rate, start=start)
            u, y = window.apply(u), window.apply(y)
        records.append((u, y))
    return records, notes, window


def _correct_damping(identification, window) -> tuple[object, list[str], list[float]]:
    """The fits' damping before the exponential window (the exact shift of each pole's real
    part, :meth:`flexarm.identify.impact.ExponentialWindow.corrected_damping`), with a note per mode
    and the damping identified on the windowed records."""
    import dataclasses

    fits, notes, windowed = [], [], []
    for fit in identification.fits:
        zeta, f_n = fit.damping_ratio, fit.frequency_hz
        windowed.append(zeta)
        if not (math.isfinite(zeta) and math.isfinite(f_n) and 0 <= zeta < 1 and f_n > 0):
            fits.append(fit)
            continue
        low, high = (window.corrected_damping(min(max(z, 0.0), 1 - 1e-12), f_n)
                     if math.isfinite(z) else z for z in fit.ci95_damping)
        corrected = window.corrected_damping(zeta, f_n)
        fits.append(dataclasses.replace(fit, damping_ratio=corrected, ci95_damping=(low, high)))
        notes.append(
            f"exponential window (tau = {window.tau_s:.6g} s, {100 * window.end_fraction:g} % "
            f"at the record's end) added {window.added_damping(f_n):.4g} damping at "
            f"{f_n:.6g} Hz: zeta {zeta:.4g} on the windowed records, {corrected:.4g} corrected")
    return dataclasses.replace(identification, fits=fits), notes, windowed


def _two_inputs(logs: list[Log]) -> tuple[str, list[str]]:
    """Which inputs of the records drive the identification: ``"v1"`` (a one-input log, or v2
    all zero), ``"v2"`` (v1 all zero: the single-input path runs on v2) or ``"both"``; and the
    notes saying so."""
    second = [entry.voltage2_v for entry in logs]
    if any(v is None for v in second):
        return "v1", []
    for entry in logs:
        if np.array_equal(np.asarray(entry.voltage_v, dtype=float),
                          np.asarray(entry.voltage2_v, dtype=float)):
            raise IdentificationError(
                f"{entry.source}: voltage2_v (v2) is identical to voltage_v (v1): the two "
                "inputs cannot be told apart (the response is the sum of both paths); record "
                "independent inputs, or drop one column (--ignore-column)")
    first_zero = all(not np.any(np.asarray(entry.voltage_v, dtype=float)) for entry in logs)
    second_zero = all(not np.any(np.asarray(v, dtype=float)) for v in second)
    for entry in logs:  # the header's excite line against the inputs that carry a signal
        excite = entry.metadata.get("excite")
        v1_zero = not np.any(np.asarray(entry.voltage_v, dtype=float))
        v2_zero = not np.any(np.asarray(entry.voltage2_v, dtype=float))
        silent = ("voltage2_v (v2)" if excite in ("elbow", "both") and v2_zero else
                  "voltage_v (v1)" if excite in ("shoulder", "both") and v1_zero else None)
        if silent is not None:
            raise IdentificationError(f"{entry.source}: header excite: {excite}, but {silent} "
                                      "is all zero; the header and the record disagree")
    if second_zero:
        return "v1", ["voltage2_v (v2) is all zero: one input, v1"]
    if first_zero:
        return "v2", ["voltage_v (v1) is all zero: one input, v2 (voltage2_v); peaks and fit "
                      "are of tip acceleration / v2"]
    return "both", []


def _two_input_peaks(logs: list[Log], resolution_hz: float, window: str,
                     band: tuple[float, float] | None, n_peaks: int) -> dict:
    """The 2-input H1 (input cross-spectral matrix, multiple coherence) of the records, the
    ``n_peaks`` lowest resonances per input: maxima of |H|/omega^2 (the accelerance read as a
    displacement-like FRF) with a prominence of at least 0.5 in ln in the band."""
    from scipy import signal

    from flexarm.identify import frf_matrix, frf_matrix_records

    estimates = [frf_matrix(np.column_stack([entry.voltage_v, entry.voltage2_v]),
                            np.asarray(entry.tip_accel_m_s2, dtype=float)[:, None],
                            entry.sample_rate_hz, resolution_hz=resolution_hz, window=window)
                 for entry in logs]
    est = frf_matrix_records(estimates)
    frf, coherence = est.frf, est.coherence
    f = est.frequency_hz
    lo, hi = band if band is not None else (f[1], f[-1])
    inside = (f >= lo) & (f <= hi) & (f > 0)
    inputs = []
    for j, name in enumerate(("v1", "v2")):
        with np.errstate(divide="ignore"):
            mag = np.abs(frf[:, 0, j]) / np.maximum(2 * np.pi * f, 1e-300) ** 2
            level = np.where(inside & (mag > 0), np.log(mag), -np.inf)
        found, _ = signal.find_peaks(level, prominence=0.5)
        inputs.append({"input": name, "peaks": [
            {"frequency_hz": float(f[k]), "magnitude": float(np.abs(frf[k, 0, j])),
             "coherence": float(coherence[k, 0])} for k in found[:n_peaks]]})
    good = coherence[inside, 0]
    return {"estimator": "H1 (2 inputs)", "resolution_hz": float(est.resolution_hz),
            "n_averages": int(est.n_averages), "band_hz": [float(lo), float(hi)],
            "inputs": inputs,
            "multiple_coherence": {"min": float(np.min(good)) if good.size else None,
                                   "median": float(np.median(good)) if good.size else None}}


def _shape_bands(f_n: list[float], top_hz: float) -> list[tuple[float, float]]:
    """A band around each fitted frequency for its residues: from the geometric mean with
    the mode below (half the frequency for the lowest) to that with the mode above (twice
    the frequency, at most ``top_hz``, for the highest)."""
    bands = []
    for k, f in enumerate(f_n):
        lo = math.sqrt(f * f_n[k - 1]) if k > 0 else 0.5 * f
        hi = math.sqrt(f * f_n[k + 1]) if k + 1 < len(f_n) else min(2.0 * f, top_hz)
        bands.append((lo, hi))
    return bands


def _mode_shapes(identification, logs: list[Log], responses: dict[str, np.ndarray],
                 channels: list, args: argparse.Namespace, window: str, used: str,
                 theta2_deg: float | None, kp: object, params) -> tuple[dict, list, list]:
    """The FRF matrix of all response channels, the residue of every fitted mode at each of
    them with the fit's poles (common to the channels) and, with positions, angle and K_P,
    the MAC against the closed-loop model's shapes at the sensor positions.

    Returns the JSON part, the per-mode (index, fit, residues) and notes.
    """
    from flexarm.identify import fit_mode_shapes, frf_matrix, frf_matrix_records
    from flexarm.identify.shapes import continuous_pole, mac

    outputs = [c for c in channels if c.role == "output"]
    estimates = []
    for entry in logs:
        u = (np.column_stack([entry.voltage_v, entry.voltage2_v]) if used == "both"
             else entry.voltage2_v if used == "v2" else entry.voltage_v)
        estimates.append(frf_matrix(u, responses[str(entry.source)], entry.sample_rate_hz,
                                    resolution_hz=args.resolution, window=window))
    est = frf_matrix_records(estimates)
    notes: list[str] = []
    fits = [(k, fit) for k, fit in enumerate(identification.fits, start=1)
            if math.isfinite(fit.frequency_hz) and math.isfinite(fit.damping_ratio)
            and fit.frequency_hz > 0 and 0 <= fit.damping_ratio < 1]
    bands = _shape_bands([fit.frequency_hz for _, fit in fits],
                         float(est.frequency_hz[-1]))
    modes, found = [], []
    for (k, fit), band in zip(fits, bands, strict=True):
        zeta = fit.damping_ratio
        try:
            shapes = fit_mode_shapes(est, band=band,
                                     poles=[continuous_pole(fit.frequency_hz, zeta)])
        except IdentificationError as exc:
            notes.append(f"mode {k} ({fit.frequency_hz:.6g} Hz): no shape ({exc})")
            continue
        shape, residues = shapes.mode_shape[0], shapes.residues[0]
        found.append((k, fit, residues))
        modes.append({"mode": k, "frequency_hz": fit.frequency_hz, "damping_ratio": zeta,
                      "band_hz": [band[0], band[1]],
                      "shape": [{"channel": c.name, "re": float(v.real), "im": float(v.imag),
                                 "abs": float(abs(v)),
                                 "phase_deg": float(np.degrees(np.angle(v)))}
                                for c, v in zip(outputs, shape, strict=True)],
                      "mac": None, "model_frequency_hz": None, "model_mode": None})
    model = None
    missing = [c.name for c in outputs if c.position is None]
    if missing:
        notes.append(f"no MAC against the model: no position for {', '.join(missing)} "
                     "(--position COLUMN=linkN:X or a position.COLUMN header line)")
    elif theta2_deg is None:
        notes.append("no MAC against the model: the elbow angle is unknown (header "
                     "elbow_angle_deg or --theta2)")
    elif not (isinstance(kp, int | float) and not isinstance(kp, bool) and math.isfinite(kp)
              and kp > 0):
        notes.append("no MAC against the model: the shoulder servo gain is unknown (header "
                     "kp_v_per_rad or --kp)")
    else:
        from flexarm.compare import LogModel, model_shapes_at

        log_model = LogModel.from_metadata(logs[0].metadata)
        kp2 = logs[0].metadata.get("kp2_v_per_rad")
        gain = (float(kp), float(kp2)) if isinstance(kp2, int | float) and kp2 > 0 else float(kp)
        extra = ({} if log_model is None else
                 {"n_modes": log_model.n_modes, "damping_ratio": log_model.damping_ratio})
        model = model_shapes_at(params, math.radians(theta2_deg),
                                [c.position for c in outputs], kp=gain, **extra)
        fitted = np.array([fit.frequency_hz for _, fit, _ in found])
        for i, entry in enumerate(modes):
            # mutual nearest in frequency: a spurious peak beside a mode is left unmatched
            j = int(np.argmin(np.abs(np.log(model.frequency_hz / fitted[i]))))
            if int(np.argmin(np.abs(np.log(fitted / model.frequency_hz[j])))) != i:
                continue
            value = float(mac(np.array([s["re"] + 1j * s["im"] for s in entry["shape"]]),
                              model.mode_shape[j]))
            entry.update(mac=value, model_frequency_hz=float(model.frequency_hz[j]),
                         model_mode=j + 1,
                         model_shape=[{"channel": c.name, "re": float(v.real),
                                       "im": float(v.imag)}
                                      for c, v in zip(outputs, model.mode_shape[j],
                                                      strict=True)])
        notes.append(f"MAC against the closed-loop model at theta2 = {theta2_deg:g} deg, "
                     f"K_P = {gain} V/rad, at the sensor positions (absolute transverse "
                     "acceleration of each point, rigid rotations included); each mode "
                     "against the closed-loop mode nearest in frequency, when it is also the "
                     "fitted mode nearest to that one (else no MAC)")
    part = {"method": "common poles (the fit's), a residue per channel in a band around each "
                      "mode (flexarm.identify.fit_mode_shapes)",
            "n_outputs": len(outputs), "outputs": [c.name for c in outputs],
            "frf_matrix": {"resolution_hz": float(est.resolution_hz),
                           "n_averages": int(est.n_averages),
                           "n_inputs": int(est.frf.shape[2])},
            "modes": modes, "model_compared": model is not None}
    return part, found, notes


def _write_channel_shapes(path: Path, found: list, outputs: list, input_unit: str) -> None:
    """The mode shapes at the sensors as CSV (the columns of write_shapes_csv), one row per
    mode and channel: the residue of the common-pole fit at that channel."""
    from flexarm.identify.exports import SHAPES_CSV_COLUMNS

    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(SHAPES_CSV_COLUMNS)
        for k, fit, residues in found:
            for c, r in zip(outputs, residues[:, 0], strict=True):
                r = complex(r)
                writer.writerow([k, repr(fit.frequency_hz), repr(fit.damping_ratio), c.name,
                                 f"({c.unit})*rad/s/{input_unit}", repr(r.real), repr(r.imag),
                                 repr(abs(r)), repr(float(np.degrees(np.angle(r))))])


def _channel_lines(payload: dict) -> list[str]:
    lines = []
    for c in payload.get("channels", []):
        where = ("" if c["position"] is None else
                 f", at link {c['position']['link']} x = {c['position']['x_m']:g} m "
                 f"({c['position_source']})")
        lines.append(f"channel {c['name']} ({c['role']}, {c['unit']}): read {c['read_as']}"
                     + (" [assumed]" if c["assumed"] else "") + where)
    shapes = payload.get("mode_shapes")
    if shapes is None:
        return lines
    matrix = shapes["frf_matrix"]
    lines.append(f"mode shapes at {shapes['n_outputs']} sensors (FRF matrix "
                 f"{matrix['resolution_hz']:.5g} Hz, n_averages = {matrix['n_averages']}; "
                 "common poles, a residue per channel; |shape| and phase [deg])")
    names = shapes["outputs"]
    lines.append(f"{'mode':>4} {'f_n [Hz]':>10} " + " ".join(f"{n[:18]:>18}" for n in names)
                 + f" {'MAC':>8} {'model [Hz]':>10}")
    for m in shapes["modes"]:
        cells = " ".join(f"{s['abs']:>8.4f} {s['phase_deg']:>+8.1f}" + " " for s in m["shape"])
        mac_cell = "-" if m["mac"] is None else f"{m['mac']:.5f}"
        model_cell = "-" if m["model_frequency_hz"] is None else f"{m['model_frequency_hz']:.5f}"
        lines.append(f"{m['mode']:>4} {m['frequency_hz']:>10.5f} {cells}{mac_cell:>8} "
                     f"{model_cell:>10}")
    return lines


def run(args: argparse.Namespace) -> int:
    """Read, identify, then (only when all that succeeded) write the requested outputs."""
    _check_plot_suffix(args.plot)
    _check_stabilisation(args)
    if args.pre_trigger and args.trigger is None and args.window != "exponential":
        raise IdentificationError(f"--pre-trigger {args.pre_trigger}: applies with --trigger "
                                  "or --window exponential only")
    for path in [*args.log, *([args.params] if args.params else [])]:
        note_input(path)  # before the outputs are checked: none may be, or be in, an input
    check_outputs([*((f"--{name.replace('_', '-')}", getattr(args, name))
                     for name in ("plot", "csv", "uff", "frf_csv", "shapes_csv",
                                  "shapes_plot")),
                   *(("--stabilisation", path) for path in args.stabilisation)],
                  overwrite=args.overwrite)
    paths = record_paths(args.log)
    if _frf_files(paths):  # measured FRFs, not records: identified as FRFs
        from flexarm.cli._frf import run_frf

        return run_frf(args, paths)
    logs = [read_record(path, args) for path in paths]
    check_same_configuration(logs)
    params = None   # the arm, for sensor positions and the model's shapes at the sensors
    if (args.position or len(logs[0].channels) > 1
            or any(key.startswith("position.") for key in logs[0].metadata)):
        from flexarm.parameters import load_parameters

        params = load_parameters(args.params)
    logs, channels, responses = resolve_channels(logs, args, params)
    log = logs[0]
    impact = args.window in IMPACT_WINDOWS or args.trigger is not None
    several = responses is not None and len(log.channels) > 1
    # names that state each channel's unit as read (a channel divided by its sensitivity is
    # no longer in the unit its file name states): for the exports' unit fields
    input_label, output_label = log.input_name, log.output_name
    if channels:
        from flexarm.identify.exports import channel_unit

        ins = [c for c in channels if c.role == "input"]
        outs = [c for c in channels if c.role == "output"]
        input_label, output_label = (
            c.name if channel_unit(c.name, c.unit) == c.unit else f"{c.name} [{c.unit}]"
            for c in (ins[0], outs[0]))
    if several and (impact or args.method in ("lscf", "ssi")):
        raise ParameterError(f"{args.log[0]}: several response channels take the default "
                             "--method peaks without an impact window or trigger")
    used, input_notes = _two_inputs(logs)
    if used != "v1" and (impact or args.method in ("lscf", "ssi")):
        raise ParameterError(f"{args.log[0]}: a log excited on v2 takes the default --method "
                             "peaks without an impact window or trigger")
    if used == "both" and args.estimator != "H1":
        raise ParameterError(f"{args.log[0]}: a log excited on both inputs takes --estimator "
                             "H1 (the 2-input H1; H2 has no two-input form here)")
    if impact:
        records, impact_notes, window = _impact_records(logs, args)
        segment_window = "boxcar" if args.window in IMPACT_WINDOWS else args.window
    else:
        records = [(entry.voltage_v if used != "v2" else entry.voltage2_v,
                    entry.tip_accel_m_s2) for entry in logs]
        impact_notes, window, segment_window = [], None, args.window
    names = [_name(entry) for entry in logs]
    source = (str(log.source) if len(logs) == 1
              else f"{names[0]} and {plural(len(logs) - 1, 'more record')}")
    anti_alias = (args.anti_alias if args.anti_alias is not None
                  else anti_alias_from_metadata(log.metadata))
    if args.method in ("lscf", "ssi") and (len(logs) > 1 or impact):
        raise ParameterError(f"--method {args.method}: takes one record without an impact "
                             "window or trigger (use the default --method peaks for several "
                             "records)")
    theta2_deg = args.theta2 if args.theta2 is not None else log.elbow_angle_deg
    kp = args.kp if args.kp is not None else log.metadata.get("kp_v_per_rad")
    lines = (_model_lines(args.params, theta2_deg, kp, log.metadata,
                          args.kp2 if args.kp2 is not None
                          else log.metadata.get("kp2_v_per_rad"))
             if args.method in ("lscf", "ssi") else {})
    model_hz = lines.get("closed loop", lines.get("exact clamped"))
    if args.method in ("lscf", "ssi"):   # the diagram and a fit per selected pole: seconds
        progress(f"flexarm identify: {'p-LSCF' if args.method == 'lscf' else 'SSI'} "
                 "stabilisation diagram, then the whole-record fit from its selected poles")
    try:
        if args.method in ("lscf", "ssi"):
            identification = identify_log(
                log, resolution_hz=args.resolution, n_peaks=args.n_peaks, band=args.band,
                exclude=args.exclude, estimator=args.estimator, window=args.window,
                anti_alias_hz=args.anti_alias, method=args.method, orders=args.orders,
                model_hz=model_hz if args.method == "lscf" else None,
                seed_from_model=args.seed_from_model,
                **({"lscf_diagram": args.lscf_diagram} if args.method == "lscf" else {}),
                **({"model_support": None} if args.no_model_support else {}))
        elif used == "both":
            identification = identify_two_inputs(
                [(entry.voltage_v, entry.voltage2_v, entry.tip_accel_m_s2) for entry in logs],
                log.sample_rate_hz, resolution_hz=args.resolution, n_peaks=args.n_peaks,
                band=args.band, exclude=args.exclude, window=segment_window,
                min_coherence=args.min_coherence, select=args.select,
                prominence=args.prominence,
                anti_alias_hz=anti_alias, input_names=(input_label, "voltage2_v"),
                output_name=output_label, source=source,
                elbow_angle_deg=log.elbow_angle_deg)
        else:
            identification = identify_records(
                records, log.sample_rate_hz, resolution_hz=args.resolution,
                n_peaks=args.n_peaks, band=args.band, exclude=args.exclude,
                estimator=args.estimator, window=segment_window, anti_alias_hz=anti_alias,
                min_coherence=args.min_coherence, select=args.select,
                prominence=args.prominence,
                input_name="voltage2_v" if used == "v2" else input_label,
                output_name=output_label, source=source,
                elbow_angle_deg=log.elbow_angle_deg)
    except IdentificationError as exc:  # name the file and how its sample rate was found
        where = args.log[0] if len(logs) == 1 else f"{names[0]} (and {len(logs) - 1} more)"
        raise IdentificationError(f"{where}: {exc} ({log.sample_rate_note})") from None
    window_notes: list[str] = []
    if window is not None:
        identification, window_notes, windowed = _correct_damping(identification, window)
    if args.shapes_csv is not None and not identification.fits:
        raise IdentificationError(f"--shapes-csv {args.shapes_csv}: no fitted mode to write")
    kp2 = args.kp2 if args.kp2 is not None else log.metadata.get("kp2_v_per_rad")
    comparison = _comparison(identification, args.params, theta2_deg, kp, log.metadata, kp2)
    if args.shapes_plot is not None and not several:
        raise IdentificationError(f"--shapes-plot {args.shapes_plot}: needs several response "
                                  "channels (--output or an outputs header line)")
    shapes_part, found, shape_notes = None, [], []
    if several:
        progress(f"flexarm identify: FRF matrix of {len(log.channels)} channels and the mode "
                 "shapes at the sensors")
        shapes_part, found, shape_notes = _mode_shapes(
            identification, logs, responses, channels, args, segment_window, used, theta2_deg,
            kp, params)
    payload = identification.to_dict()
    payload["records"] = [str(entry.source) for entry in logs]
    payload["n_averages"] = identification.estimate.n_segments
    # what the reader assumed (units, sample rate): in the JSON notes, and on stderr with a table
    reader_notes = list(dict.fromkeys(note for entry in logs for note in entry.notes))
    payload["notes"] = [*reader_notes, *impact_notes, *window_notes, *input_notes,
                        *payload["notes"], *shape_notes]
    if channels:
        payload["channels"] = [c.to_dict() for c in channels]
        payload["notes"] += [f"channel {c.name}: read {c.read_as}" for c in channels
                             if c.assumed]
    if shapes_part is not None:
        payload["mode_shapes"] = shapes_part
    payload["input_name"] = identification.input_name
    if used == "both":
        payload["two_input"] = _two_input_peaks(logs, args.resolution, segment_window,
                                                args.band or identification.band_hz,
                                                args.n_peaks)
    if window is not None:
        payload["exponential_window"] = {"tau_s": window.tau_s,
                                         "end_fraction": window.end_fraction,
                                         "start_sample": window.start}
        for fit, zeta in zip(payload["fit"], windowed, strict=True):
            fit["damping_ratio_windowed"] = zeta if math.isfinite(zeta) else None
    if args.format != "json":
        for note in reader_notes:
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
        closed = None if comparison is None else [m.get("closed_loop_hz")
                                                  for m in comparison["modes"]]
        plot_identification(identification, args.plot, exact_hz=exact,
                            phase_unwrap=args.phase_unwrap, xscale=args.xscale,
                            yscale=args.yscale, closed_loop_hz=closed,
                            title=_figure_title(identification, comparison))
    if args.stabilisation:
        _write_stabilisation(identification, args.stabilisation, lines)
    if args.csv is not None:
        _write_csv(identification, args.csv)
    if args.uff is not None:
        from flexarm.identify.exports import uff_first_bin, write_uff58

        write_uff58(identification.estimate, args.uff, input_name=input_label,
                    output_name=output_label)
        first = uff_first_bin(identification.estimate)
        if first:
            start_hz = float(identification.estimate.frequency_hz[first])
            payload["notes"].append(
                f"--uff {args.uff}: the bins below {start_hz:.6g} Hz are not written (H "
                "undefined there: no input power); the file's abscissa "
                "starts at that bin")
    if args.frf_csv is not None:
        from flexarm.identify.exports import write_frf_csv

        write_frf_csv(identification.estimate, args.frf_csv)
    if args.shapes_plot is not None:
        from flexarm.identify.figures import plot_channel_shapes

        plot_channel_shapes(shapes_part, {c.name: c.position for c in channels
                                          if c.role == "output"}, args.shapes_plot,
                            title=_figure_title(identification, comparison))
    if args.shapes_csv is not None and several:
        _write_channel_shapes(args.shapes_csv, found,
                              [c for c in channels if c.role == "output"],
                              next(c.unit for c in channels if c.role == "input"))
    elif args.shapes_csv is not None:
        from flexarm.identify.exports import write_shapes_csv

        write_shapes_csv(identification, args.shapes_csv)
    payload["notes"] = [_cli_words(note) for note in payload["notes"]]
    commit_outputs()  # every output in place, or none of them, before the report
    if args.format == "json":
        emit_json(payload)
    else:  # the reader's notes went to stderr above
        print(_table({**payload, "notes": payload["notes"][len(reader_notes):]}))
    return 0


def _figure_title(identification, comparison) -> str:
    """The identify figure's title: the record, the elbow angle and K_P of the comparison
    (when known) and the resolution."""
    name = Path(identification.source).name if identification.source else "record"
    parts = [name]
    if comparison is not None:
        parts.append(f"theta2 = {comparison['theta2_deg']:g} deg")
        if comparison.get("kp_v_per_rad") is not None:
            parts.append(f"K_P = {comparison['kp_v_per_rad']:g} V/rad")
    parts.append(f"resolution {identification.estimate.resolution_hz:.4g} Hz")
    return ", ".join(parts)
