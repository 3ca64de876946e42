"""``flexarm identify RECORD...``: resonances of one or more records (H1, peaks, modal fit) and
their exports."""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING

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
from flexarm.cli._identify_files import export_labels, write_outputs
from flexarm.cli._identify_table import identify_table
from flexarm.cli._reader import accel_unit_option, add_reader_arguments, frf_files, record_paths
from flexarm.errors import (
    FlexarmError,
    IdentificationError,
    OutputError,
    ParameterError,
)
from flexarm.formatting import finite_json
from flexarm.identify.campaign import (
    IMPACT_WINDOWS,
    ImpactTest,
    check_same_configuration,
    identify_campaign,
)
from flexarm.paper import RESOLUTIONS_HZ
from flexarm.tools import check_outputs, commit_outputs, note_input

if TYPE_CHECKING:
    from flexarm.identify.records import Log

__all__ = ["register"]

STABILISATION_FORMATS = ("png", "pdf", "svg", "csv")

#: The files ``identify`` writes (``--stabilisation`` repeatable): option and help.
_OUTPUT_FILES = (
    ("--plot", "write the FRF figure; the format follows the suffix "
               "(.png, .pdf or .svg)"),
    ("--csv", "write peaks and fits as CSV"),
    ("--uff", "write FRF and coherence as UFF data-set 58 (ID line 3 states "
              "n_averages)"),
    ("--frf-csv", "write the FRF as CSV: frequency_hz, re, im, abs, phase_deg, "
                  "coherence, n_averages"),
    ("--shapes-csv", "write the fitted modes' residue at each response channel (the "
                     "mode shape at the sensors) as CSV"),
    ("--shapes-plot", "with several response channels: draw each fitted mode's shape "
                      "at the sensors, beside the model's when compared (.png, .pdf "
                      "or .svg)"),
    ("--stabilisation", "with --method lscf or ssi: write the stabilisation diagram; .png, "
                        ".pdf or .svg draws it, .csv writes its data (repeatable)"),
)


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
    for flag, text in _OUTPUT_FILES:
        parser.add_argument(flag, type=output_file, metavar="FILE", help=text,
                            **({"action": "append", "default": []}
                               if flag == "--stabilisation" else {}))
    add_overwrite_argument(parser)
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
    parser.add_argument("--lscf-diagram", choices=("auto", "welch", "record"), default="auto",
                        help="with --method lscf: build the diagram on the Welch H1 or on the "
                             "whole-record ratio Y/U (leakage-free; orders 2:60:2); auto "
                             "(default): the whole record with >= 10 Welch averages (long "
                             "noise-excited records), Welch below (a few hammer hits); "
                             "either way fitted on the band widened by 1/8 at each end, "
                             "poles outside the band noted, not reported")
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


def _comparison(identification, params_file: str | None, theta2_deg: float | None,
                kp: object, metadata, kp2: object = None) -> dict | None:
    """The model comparison at the record's elbow angle, or None when it is unknown
    (:func:`flexarm.compare.campaign.campaign_comparison`; an N-link file: its own)."""
    from flexarm.cli import _chain_identify

    if _chain_identify.is_chain_file(params_file):  # an arm of N != 2 links
        return _chain_identify.chain_comparison(identification, params_file, kp, metadata,
                                                str(identification.source))
    if theta2_deg is None:
        return None
    from flexarm.compare.campaign import campaign_comparison
    from flexarm.parameters import load_parameters

    return campaign_comparison(identification, load_parameters(params_file),
                               math.radians(theta2_deg), kp, metadata, kp2)


#: The library's names for what the command line spells as options (notes are written by
#: the library, which names its own arguments; the command prints its own options).
_CLI_WORDS = (("a lower min_coherence", "a lower --min-coherence"),
              ("(min_coherence lowers it)", "(--min-coherence lowers it)"),
              ("(n_peaks)", "(--n-peaks)"),
              ("(a longer record, or fit=False for the peaks alone)", "(a longer record)"))


#: The library's keywords in its refusals (``method='lscf'``, ``pre_trigger=10``) as options.
_CLI_OPTIONS = re.compile(r"\b(method|estimator|window|trigger|pre_trigger)=('?)([^'\s:,)]*)\2")


def _cli_words(note: str) -> str:
    for api, cli in _CLI_WORDS:
        note = note.replace(api, cli)
    return note


def _in_cli_words(call, *args, **kwargs):
    """``call(*args, **kwargs)``, its refusal reworded in the command's options."""
    try:
        return call(*args, **kwargs)
    except FlexarmError as exc:
        text = _CLI_OPTIONS.sub(lambda m: f"--{m[1].replace('_', '-')} {m[3]}".rstrip(),
                                str(exc))
        raise type(exc)(text) from None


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


def read_record(path: Path, args: argparse.Namespace) -> Log:
    """Read one record file with the reader options: the one place where ``identify`` reads
    files, any format :func:`flexarm.identify.records.read_measurement` knows (by the suffix)."""
    from flexarm.identify.records import read_measurement

    try:
        columns, outputs = channel_reader_options(args)
    except FlexarmError as exc:
        raise type(exc)(f"{path}: {exc}") from None
    return read_measurement(path, columns=columns or None,
                            ignore_columns=tuple(args.ignore_column), separator=args.separator,
                            decimal=args.decimal, accel_unit=accel_unit_option(args),
                            time_unit=args.time_unit, sample_rate_hz=args.sample_rate,
                            channels=outputs)


def _option_type(convert, valid, expected: str):
    """An argparse type: ``convert(text)``, refused with "expected ..." unless ``valid``."""
    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not valid(value):
            raise argparse.ArgumentTypeError(f"{text!r}: expected {expected}")
        return value
    return parse


_coherence_level = _option_type(float, lambda v: 0 <= v <= 1, "a coherence level from 0 to 1")
_nonnegative_int = _option_type(int, lambda v: v >= 0, "a whole number >= 0")
_trigger_level = _option_type(float, lambda v: math.isfinite(v) and v != 0,
                              "a finite level other than 0 (negative: a falling trigger)")


def _method(args: argparse.Namespace, model_hz):
    """The method of ``identify_campaign`` from the command line: a name, or the diagram's
    options."""
    from flexarm.identify import LSCFOptions, SSIOptions

    if args.method == "ssi":
        return SSIOptions(orders=args.orders)
    if args.method == "lscf":
        return LSCFOptions(orders=args.orders, model_hz=model_hz,
                           seed_from_model=args.seed_from_model, diagram=args.lscf_diagram,
                           **({"model_support": None} if args.no_model_support else {}))
    return args.method


def _check_options(args: argparse.Namespace) -> ImpactTest | None:
    """Refuse what the options alone rule out, before any file is read; the impact test."""
    _check_plot_suffix(args.plot)
    _check_stabilisation(args)
    window = args.window if args.window in IMPACT_WINDOWS else None
    if window is None and args.trigger is None and not args.pre_trigger:
        return None
    return _in_cli_words(ImpactTest, window=window, trigger=args.trigger,
                         pre_trigger=args.pre_trigger, strict=args.strict)


def run(args: argparse.Namespace) -> int:
    """Read, identify, then (only when all that succeeded) write the requested outputs."""
    impact = _check_options(args)
    for path in [*args.log, *([args.params] if args.params else [])]:
        note_input(path)  # before the outputs are checked: none may be, or be in, an input
    given = {flag: getattr(args, flag[2:].replace("-", "_")) for flag, _ in _OUTPUT_FILES}
    check_outputs([(flag, path) for flag, value in given.items()
                   for path in (value if isinstance(value, list) else [value])],
                  overwrite=args.overwrite)
    paths = record_paths(args.log)
    if frf_files(paths):  # measured FRFs, not records: identified as FRFs
        from flexarm.cli._frf import run_frf

        return run_frf(args, paths)
    logs = [read_record(path, args) for path in paths]
    check_same_configuration(logs)
    params = None   # the arm, for sensor positions and the model's shapes at the sensors
    if (args.position or len(logs[0].channels) > 1
            or any(key.startswith("position.") for key in logs[0].metadata)):
        from flexarm.cli._chain_identify import is_chain_file
        from flexarm.parameters import load_parameters

        # an N-link file has no two-link shapes: positions are then read unchecked
        params = None if is_chain_file(args.params) else load_parameters(args.params)
    logs, channels, responses = resolve_channels(logs, args, params)
    log = logs[0]
    several = responses is not None and len(log.channels) > 1
    theta2_deg = args.theta2 if args.theta2 is not None else log.theta2_deg
    kp = args.kp if args.kp is not None else log.metadata.get("kp_v_per_rad")
    kp2 = args.kp2 if args.kp2 is not None else log.metadata.get("kp2_v_per_rad")
    lines = {}   # the model's frequencies for the diagram, when the angle is known
    if args.method in ("lscf", "ssi") and theta2_deg is not None:
        from flexarm.compare.campaign import reference_lines
        from flexarm.parameters import load_parameters

        lines = reference_lines(load_parameters(args.params), math.radians(theta2_deg), kp,
                                log.metadata, kp2)
    if args.method in ("lscf", "ssi"):   # the diagram and a fit per selected pole: seconds
        progress(f"flexarm identify: {'p-LSCF' if args.method == 'lscf' else 'SSI'} "
                 "stabilisation diagram, then the whole-record fit from its selected poles")
    if several:
        progress(f"flexarm identify: FRF matrix of {len(log.channels)} channels and the mode "
                 "shapes at the sensors")
    input_label, output_label = export_labels(log, channels)
    model_hz = lines.get("closed loop", lines.get("exact clamped"))
    result = _in_cli_words(
        identify_campaign, logs, resolution_hz=args.resolution, n_peaks=args.n_peaks,
        band=args.band, exclude=args.exclude, estimator=args.estimator,
        window=args.window if impact is None or impact.window is None else "boxcar",
        min_coherence=args.min_coherence, prominence=args.prominence, select=args.select,
        anti_alias_hz=args.anti_alias, impact=impact,
        responses=responses, output_names=[c.name for c in channels if c.role == "output"],
        input_name=input_label, output_name=output_label,
        method=_method(args, model_hz))
    identification = result.identification
    if args.shapes_csv is not None and not identification.fits:
        raise IdentificationError(f"--shapes-csv {args.shapes_csv}: no fitted mode to write")
    comparison = _comparison(identification, args.params, theta2_deg, kp, log.metadata, kp2)
    if args.shapes_plot is not None and not several:
        raise IdentificationError(f"--shapes-plot {args.shapes_plot}: needs several response "
                                  "channels (--output or an outputs header line)")
    payload = result.to_dict()
    if result.shapes is not None:
        from flexarm.compare.campaign import attach_model_mac

        payload["notes"] += attach_model_mac(
            result.shapes, payload["mode_shapes"], channels, params,
            None if theta2_deg is None else math.radians(theta2_deg), kp, log.metadata)
    reader_notes = list(result.reader_notes)
    if channels:
        payload["channels"] = [c.to_dict() for c in channels]
        payload["notes"] += [f"channel {c.name}: read {c.read_as}" for c in channels
                             if c.assumed]
    if args.format != "json":
        for note in reader_notes:
            print(f"flexarm identify: note: {note}", file=sys.stderr)
    if comparison is not None:
        payload["comparison"], bad = finite_json(comparison, "comparison")
        payload["notes"] += comparison["notes"]
        if bad:
            payload["notes"].append(f"not a finite number, given as null: {', '.join(bad)}")
    # Outputs last, each atomic: a failure above leaves no file behind.
    write_outputs(args, result, payload, comparison, lines, channels,
                   (input_label, output_label))
    payload["notes"] = [_cli_words(note) for note in payload["notes"]]
    commit_outputs()  # every output in place, or none of them, before the report
    if args.format == "json":
        emit_json(payload)
    else:  # the reader's notes went to stderr above
        print(identify_table({**payload, "notes": payload["notes"][len(reader_notes):]}))
    return 0
