"""``flexarm calibrate INPUT...``: physical parameters of the arm from identified frequencies.

Inputs are logs (identified on the way; each log's elbow angle and servo gain from its
header), folders of logs, or CSV tables of frequencies (theta2_deg, kp_v_per_rad, mode,
frequency_hz, frequency_std_hz). The fit is :func:`flexarm.calibrate.calibrate`; docs/calibration.md
explains it. With ``--out DIR`` the command writes, each file atomically: calibrated.toml (the
parameter file every command takes with --params), calibration.png, calibration.json,
parameters.csv, residuals.csv and correlation.csv.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import math
import sys
from collections.abc import Iterator
from pathlib import Path

from flexarm.calibrate import DEFAULT_FREE, MODELS, TABLE_COLUMNS
from flexarm.cli import COMMAND_HELP, _chain_calibrate
from flexarm.cli._common import (
    add_overwrite_argument,
    add_params_argument,
    bounded_float,
    emit_json,
    mode_count,
    positive_float,
    progress,
)
from flexarm.cli._reader import add_reader_arguments, check_distinct_records, read_log_from_args
from flexarm.errors import IdentificationError, LogFormatError, OutputError, ParameterError
from flexarm.paper import RESOLUTIONS_HZ

__all__ = ["free_list", "register"]

#: File names written into --out.
OUTPUT_NAMES = ("calibrated.toml", "calibration.png", "calibration.json", "parameters.csv",
                "residuals.csv", "correlation.csv")


def free_list(text: str) -> tuple[str, ...]:
    """An argparse type: ``EI1,EI2,tip_mass2`` checked against the known parameter names."""
    from flexarm.calibrate import resolve_parameter  # light: no pandas until calibrate runs

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"{text!r}: expected parameter names, e.g. "
                                         "EI1,EI2,tip_mass2")
    for name in names:
        try:
            resolve_parameter(name)
        except ParameterError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return names


def relative_floor(text: str) -> float:
    """An argparse type: ``0.1%`` or ``0.001`` (a fraction in [0, 1))."""
    body = text.strip()
    percent = body.endswith("%")
    try:
        value = float(body.removesuffix("%")) / (100.0 if percent else 1.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a relative floor such as 0.1% "
                                         "or 0.001") from None
    if not (math.isfinite(value) and 0.0 <= value < 1.0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be at least 0 and below 100%")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``calibrate`` subcommand."""
    p = sub.add_parser(
        "calibrate", help=COMMAND_HELP["calibrate"],
        description="Estimate chosen parameters of the model (EI, masses, inertias, offsets, "
                    "servo constants) by weighted nonlinear least squares on frequencies "
                    "identified at several elbow angles, with standard errors, an "
                    "identifiability check and a chi-square test of fit "
                    "(docs/calibration.md).")
    p.add_argument("inputs", nargs="+", type=Path, metavar="INPUT",
                   help="log files (format: docs/log-format.md; elbow_angle_deg and, for a "
                        "servo-driven shoulder, kp_v_per_rad in each header), folders of logs "
                        "(*.csv, *.tsv, *.txt), or CSV tables with the columns "
                        + ",".join(TABLE_COLUMNS) + " (kp_v_per_rad empty for a clamped "
                        "shoulder, mode empty when unknown)")
    p.add_argument("--free", type=free_list, default=DEFAULT_FREE, metavar="NAMES",
                   help="parameters to estimate, comma-separated: EI1, EI2, beam_mass1, "
                        "tip_mass2 (payload), tip_inertia1, hub_inertia1, hub_offset2, "
                        "tip_offset1, torque_constant1, damping_ratio, ... or section.key "
                        f"(default {','.join(DEFAULT_FREE)})")
    add_params_argument(p, "; its values are the starting point and hold the fixed "
                           "parameters")
    p.add_argument("--out", type=Path, metavar="DIR",
                   help="folder to write " + ", ".join(OUTPUT_NAMES) + " into (created if "
                        "missing; its parent must exist); default: print only")
    add_overwrite_argument(p, "replace those files in --out if they exist (other files in the "
                              "folder are never touched)")
    p.add_argument("--model", choices=MODELS, default="auto",
                   help="model of a configuration with a known servo gain: exact (the "
                        "shoulder a spring, eq. A3) or closed_loop (natural frequencies of "
                        "the damped closed-loop poles, what a servo-driven rig measures); "
                        "auto (default): closed_loop when some input has a gain, else exact. "
                        "A clamped shoulder always uses the exact clamped model")
    p.add_argument("--closed-loop-modes", type=mode_count, metavar="N",
                   help="free-hub modes of the closed-loop model (default: the n_modes the "
                        "logs' headers state when they agree, else 8)")
    p.add_argument("--elbow-stiffness", type=positive_float, default=math.inf, metavar="K",
                   help="elbow joint stiffness of the model [N m/rad] (default: locked)")
    p.add_argument("--alpha", default=0.01, metavar="P",
                   type=bounded_float(0.0, 1.0, open_lo=True, open_hi=True,
                                      why="a level of the test, a probability"),
                   help="level of the chi-square test, 0 < P < 1: the fit is rejected when "
                        "p < P (default 0.01)")
    p.add_argument("--sigma-floor", type=relative_floor, default=0.0, metavar="REL",
                   help="relative floor of each identified frequency's standard error, e.g. "
                        "0.1%% (or 0.001): frequency_std_hz is raised to at least REL x the "
                        "frequency (default none: the identifier's standard errors)")
    p.add_argument("--accept-rejected", action="store_true",
                   help="write calibrated.toml even when the chi-square test rejects the "
                        "model (its header then says REJECTED and gives the widened "
                        "intervals); default: a rejected fit writes every other output but "
                        "not calibrated.toml")
    p.add_argument("--scale-covariance", action="store_true",
                   help="scale the covariance by chi^2/dof (standard errors known only up to "
                        "a common factor); default: the frequency_std_hz are the true standard "
                        "errors")
    p.add_argument("--resolution", type=positive_float, default=RESOLUTIONS_HZ[0],
                   metavar="HZ",
                   help="resolution of the identification of logs [Hz] (default %(default)g)")
    p.add_argument("--n-peaks", type=mode_count, default=3, metavar="N",
                   help="resonances identified per log (default 3)")
    p.add_argument("--format", choices=("table", "json"), default="table",
                   help="table (default; the verdict and every note below it) or json on "
                        "stdout")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_reader_arguments(p)
    _chain_calibrate.add_chain_arguments(p)
    p.set_defaults(run=run)


# ---------------------------------------------------------------------------------------------
# Inputs
# ---------------------------------------------------------------------------------------------

def _header_fields(path: Path) -> list[str]:
    """The comma-separated fields of the first line that is neither blank nor a comment."""
    try:
        with open(path, encoding="utf-8", errors="replace") as handle:
            for _, line in zip(range(1000), handle):
                if line.strip() and not line.lstrip().startswith("#"):
                    return [f.strip() for f in line.split(",")]
    except OSError:
        return []  # read_log names the problem
    return []


def _expand(paths: list[Path]) -> list[Path]:
    """Folders replaced by their logs (sorted, hidden files left out), each file checked to
    be a regular file before its header is peeked at."""
    from flexarm.tools import log_files

    out = []
    for path in paths:
        out.extend(log_files(path) if path.is_dir() else [path])
    check_distinct_records(out)  # regular files, none a copy of another (counted twice)
    return out


def read_inputs(paths: list[Path], args: argparse.Namespace, say) -> tuple[object, list, list]:
    """The frequency table of every input, the logs read, and the notes.

    Every file is read and checked (a log's elbow angle too) before any log is identified.
    """
    import pandas as pd

    from flexarm.calibrate import frequency_table_from_logs, read_frequency_table

    tables, logs, notes = [], [], []
    for path in _expand(paths):
        fields = _header_fields(path)
        if "frequency_hz" in fields or "theta2_deg" in fields:
            tables.append(read_frequency_table(path))
            continue
        try:
            log = read_log_from_args(path, args)
        except LogFormatError as exc:
            detail = str(exc).removeprefix(f"{path}:").strip()
            raise LogFormatError(f"{path}: neither a frequency table (a header "
                                 f"{','.join(TABLE_COLUMNS)}) nor a log: {detail}") from None
        if log.theta2_deg is None:
            raise LogFormatError(f"{path}: no elbow_angle_deg in the header; calibration "
                                 "needs each log's elbow angle")
        notes += [f"{path.name}: {note}" for note in log.notes]
        logs.append((path, log))
    for path, log in logs:
        try:
            table = frequency_table_from_logs(
                [log], resolution_hz=args.resolution, n_peaks=args.n_peaks, progress=say)
        except IdentificationError as exc:
            raise IdentificationError(f"{path}: {exc}") from None
        tables.append(table)
        notes += table.attrs.get("notes", [])
    return pd.concat(tables, ignore_index=True), logs, notes


def _check_out(args: argparse.Namespace) -> None:
    """Refuse an --out that cannot be a folder, is, holds or lies inside an input, or whose
    files exist (without --overwrite), before anything is read or fitted."""
    from flexarm.tools import check_output_folder, check_outputs, note_input

    for path in [*args.inputs, *([args.params] if args.params else [])]:
        note_input(path)
    out = args.out
    if out is None:
        return
    check_output_folder(out)
    if not out.exists() and not out.parent.is_dir():
        raise OutputError(f"{out}: the folder {str(out.parent)!r} does not exist")
    check_outputs([(f"--out {out}", out / name) for name in OUTPUT_NAMES],
                  overwrite=args.overwrite)


@contextlib.contextmanager
def _claim_out(args: argparse.Namespace) -> Iterator[None]:
    """Hold --out's lock (the one reproduce and plan take) for the whole run and move the
    outputs into place before letting it go; a failed run leaves no file and no new folder."""
    from flexarm.tools import commit_outputs, discard_outputs, folder_lock

    if args.out is None:
        yield
        return
    with folder_lock(args.out, "flexarm calibrate"):
        _check_out(args)  # again, now that no other run can change it
        created = not args.out.exists()
        try:
            yield
            commit_outputs()
        except BaseException:
            discard_outputs()
            if created:
                with contextlib.suppress(OSError):
                    args.out.rmdir()
            raise


# ---------------------------------------------------------------------------------------------
# Outputs
# ---------------------------------------------------------------------------------------------

def _payload(result, inputs: list[Path], notes: list[str]) -> dict:
    payload = result.to_dict()
    payload["inputs"] = [str(p) for p in inputs]
    payload["free"] = list(result.labels)
    payload["closed_loop_modes"] = result.closed_loop_modes if result.model == "closed_loop" \
        else None
    payload["elbow_stiffness"] = result.elbow_stiffness
    payload["n_frequencies"] = len(result.residuals)
    payload["n_fitted"] = int((result.residuals["status"] == "fitted").sum())
    payload["notes"] = _notes(result, notes)
    return payload


def _notes(result, notes: list[str]) -> list[str]:
    out = list(notes)
    for _, row in result.rejected.iterrows():
        out.append(f"rejected as spurious (matches no model mode): {row['frequency_hz']:.6g} "
                   f"Hz at theta2 = {row['theta2_deg']:g} deg"
                   + (f" ({row['source']})" if row.get("source") else ""))
    for theta, kp, mode in result.missing_modes:
        out.append(f"no measured frequency for model mode {mode} at theta2 = {theta:g} deg"
                   + ("" if kp is None else f", K_P = {kp:g} V/rad"))
    out += [f"not identifiable: {s}" for s in result.identifiability]
    out += list(result.notes)
    if result.widened:
        out.append(f"intervals {result.interval_note}")
    for d in result.diagnosis[:3]:
        how = "refitted" if d.chi_square_refit is not None else "score test"
        out.append(f"diagnosis: freeing {d.parameter} gives chi^2 = "
                   f"{d.chi_square_if_freed:.4g} ({how})"
                   + (f"; equally {', '.join(d.equivalent)}" if d.equivalent else "")
                   + (f"; {d.refit_note}" if d.refit_note else ""))
    out.append("standard errors: the covariance is scaled by chi^2/dof" if
               result.covariance_scaled else
               "standard errors: frequency_std_hz taken as the true standard errors (covariance "
               "not scaled; --scale-covariance scales it by chi^2/dof)")
    return out


def _write_outputs(result, payload: dict, out: Path, provenance: list[str],
                   accept_rejected: bool = False) -> list[Path]:
    import json

    from flexarm.formatting import finite_json
    from flexarm.tools import atomic_write, output_error, save_figure

    try:
        out.mkdir(exist_ok=True)
    except OSError as exc:
        raise output_error(out, exc, "cannot create the folder") from None
    written = []
    wrote_toml = result.fit_accepted or accept_rejected
    if wrote_toml:
        written.append(result.write_parameters(out / "calibrated.toml", provenance=provenance,
                                               accept_rejected=accept_rejected))
    else:
        old = (" (the calibrated.toml already in that folder is left as it was: it is not "
               "this fit's)" if (out / "calibrated.toml").exists() else "")
        payload["notes"].append(
            "calibrated.toml not written: the chi-square test rejects the model, so the "
            "estimates are not the rig's parameters; the other files show why "
            "(--accept-rejected writes it, with the verdict in its header)" + old)
    written.append(save_figure(result.plot_figure(), out / "calibration.png"))
    names = [n for n in OUTPUT_NAMES if n != "calibrated.toml" or wrote_toml]
    body, _ = finite_json({**payload, "files": [str(out / n) for n in names]})
    with atomic_write(out / "calibration.json") as handle:
        json.dump(body, handle, indent=2, allow_nan=False)
        handle.write("\n")
    written.append(out / "calibration.json")
    for name, frame in (("parameters.csv", result.to_dataframe()),
                        ("residuals.csv", result.residuals)):
        with atomic_write(out / name) as handle:
            frame.to_csv(handle, index=False, lineterminator="\n")
        written.append(out / name)
    with atomic_write(out / "correlation.csv") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["parameter", *result.labels])
        for label, row in zip(result.labels, result.correlation):
            writer.writerow([label, *("" if not math.isfinite(v) else repr(float(v))
                                      for v in row)])
    written.append(out / "correlation.csv")
    return written


def _number(value, spec: str) -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def _table(result, payload: dict) -> str:
    import pandas as pd

    res = result.residuals
    configs = sorted({(float(t), None if math.isnan(k) else float(k))
                      for t, k in zip(res["theta2_deg"], res["kp_v_per_rad"])},
                     key=lambda c: (c[1] or -1.0, c[0]))
    model = result.model + (f" ({result.closed_loop_modes} free-hub modes)"
                            if result.model == "closed_loop" else "")
    heading = "95% interval" + (" (WIDENED)" if result.widened else "")
    lines = [f"calibration of {', '.join(result.labels)} on {payload['n_fitted']} of "
             f"{payload['n_frequencies']} frequencies at {len(configs)} configurations, "
             f"model {model}",
             f"{'parameter':<14} {'start':>12} {'estimate':>12} {'std error':>10} "
             f"{heading:>29} {'change':>9}"]
    for row in result.to_dataframe().itertuples():
        interval = f"[{_number(row.ci95_low, '.7g')}, {_number(row.ci95_high, '.7g')}]"
        lines.append(f"{row.parameter:<14} {row.start:>12.6g} {_number(row.estimate, '.6g'):>12}"
                     f" {_number(row.std_error, '.3g'):>10} {interval:>29} "
                     f"{_number(row.change_percent, '+.2f'):>7} %")
    if len(result.labels) > 1:
        lines.append("correlation")
        lines.append(" " * 14 + "".join(f"{label:>12}" for label in result.labels))
        for label, row in zip(result.labels, result.correlation):
            lines.append(f"{label:<14}" + "".join(f"{_number(v, '.3f'):>12}" for v in row))
    lines.append(f"{'theta2 [deg]':>12} {'K_P [V/rad]':>11} {'mode':>4} {'measured [Hz]':>14} "
                 f"{'sigma [Hz]':>10} {'model [Hz]':>12} {'resid [Hz]':>11} {'[%]':>8} "
                 f"{'[sigma]':>8}  status")
    for r in res.itertuples():
        kp = "clamped" if math.isnan(r.kp_v_per_rad) else f"{r.kp_v_per_rad:g}"
        mode = "-" if pd.isna(r.model_mode) else str(int(r.model_mode))
        lines.append(f"{r.theta2_deg:>12g} {kp:>11} {mode:>4} {r.frequency_hz:>14.7g} "
                     f"{r.frequency_std_hz:>10.3g} {_number(r.model_hz, '.7g'):>12} "
                     f"{_number(r.residual_hz, '+.3g'):>11} "
                     f"{_number(r.residual_percent, '+.2g'):>8} "
                     f"{_number(r.residual_sigma, '+.2f'):>8}  {r.status}")
    if result.widened:
        lines.append(f"intervals: {result.interval_note}")
    lines.append(f"verdict: {result.verdict}")
    lines += [f"note: {note}" for note in payload["notes"]]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------

def run(args: argparse.Namespace) -> int:
    """Read and check every input, identify the logs, fit, then write the outputs."""
    if _chain_calibrate.requested(args):  # an N-link parameter file
        return _chain_calibrate.run_chain_calibrate(args)
    _check_out(args)
    with _claim_out(args):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    from flexarm.calibrate import calibrate, choose_model, closed_loop_from_headers
    from flexarm.parameters import load_parameters
    from flexarm.tools import commit_outputs

    say = (lambda message: None) if args.quiet else (
        lambda message: progress(f"flexarm calibrate: {message}"))
    params = load_parameters(args.params)
    table, logs, notes = read_inputs(list(args.inputs), args, say)
    if len(table) <= len(args.free):
        raise IdentificationError(
            f"{len(table)} frequencies for {len(args.free)} free parameter(s) "
            f"({', '.join(args.free)}): need more frequencies than unknowns; add angles, "
            "modes or logs, or free fewer parameters")
    has_gain = bool(table["kp_v_per_rad"].notna().any())
    model, _ = choose_model(args.model, has_gain)  # the library's choice, to read the headers
    header_modes, zeta = None, 0.0
    if model == "closed_loop":
        header_modes, zeta, header_notes = closed_loop_from_headers(
            [log.metadata for _, log in logs])
        notes += header_notes
    closed_loop_modes = args.closed_loop_modes or header_modes or 8
    if model == "closed_loop" and has_gain:
        say(f"fitting {len(table)} frequencies on the closed-loop model "
            f"({closed_loop_modes} free-hub modes)")
    result = calibrate(table, args.free, params, model=args.model, damping_ratio=zeta,
                       elbow_stiffness=args.elbow_stiffness, alpha=args.alpha,
                       scale_covariance=args.scale_covariance, sigma_floor=args.sigma_floor,
                       closed_loop_modes=closed_loop_modes, progress=say)
    payload = _payload(result, list(args.inputs), notes)
    if args.out is not None:
        provenance = ["inputs: " + ", ".join(str(p) for p in args.inputs),
                      f"start: {params.source}"]
        written = _write_outputs(result, payload, args.out, provenance, args.accept_rejected)
        commit_outputs()  # every file in place, or none of them, before the report
        payload["files"] = [str(p) for p in written]
    else:
        payload["files"] = []
        payload["notes"].append("no files written (--out DIR writes the parameter file, the "
                                "figure and the tables)")
    if args.format == "json":
        emit_json(payload)
    else:
        print(_table(result, payload))
        if payload["files"]:
            print("wrote " + ", ".join(payload["files"]))
        if any(Path(f).name == "calibrated.toml" for f in payload["files"]):
            print(f"use it: flexarm modes --params {args.out / 'calibrated.toml'}")
    sys.stdout.flush()
    return 0
