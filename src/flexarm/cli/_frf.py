"""``flexarm identify`` on files of measured FRFs (UFF 58 FRFs, FRF CSV files).

:func:`run_frf` is what ``identify`` runs when its files hold FRFs instead of time records
(:func:`flexarm.identify.records.is_frf_file`): every FRF is a channel (several files: their FRFs
joined), identified with :func:`flexarm.identify.identify_frf`.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from flexarm.cli._common import emit_json, progress
from flexarm.errors import IdentificationError, ParameterError
from flexarm.formatting import format_interval, plural
from flexarm.paper import RESOLUTIONS_HZ

__all__ = ["run_frf"]

# Options of ``identify`` that act on time records only: refused with FRFs (the value each
# takes when not given, and how it is spelt).
_RECORD_ONLY = (("trigger", None, "--trigger"), ("pre_trigger", 0, "--pre-trigger"),
                ("strict", False, "--strict"), ("anti_alias", None, "--anti-alias"),
                ("estimator", "H1", "--estimator"), ("window", "hann", "--window"),
                ("plot", None, "--plot"), ("uff", None, "--uff"), ("frf_csv", None, "--frf-csv"),
                ("seed_from_model", False, "--seed-from-model"),
                ("no_model_support", False, "--no-model-support"),
                ("theta2", None, "--theta2"), ("kp", None, "--kp"), ("params", None, "--params"),
                ("column", [], "--column"), ("ignore_column", [], "--ignore-column"),
                ("separator", None, "--separator"), ("decimal", None, "--decimal"),
                ("accel_unit", None, "--accel-unit"), ("time_unit", None, "--time-unit"),
                ("sample_rate", None, "--sample-rate"))


def _check_options(args: argparse.Namespace) -> None:
    given = [flag for name, default, flag in _RECORD_ONLY
             if getattr(args, name, default) not in (default, None, [], False)]
    for name in ("input", "output", "sensitivity", "position"):
        if getattr(args, name, None):
            given.append(f"--{name}")
    if given:
        raise ParameterError(f"{', '.join(given)}: appl{'ies' if len(given) == 1 else 'y'} to "
                             "time records, not to a file of measured FRFs")


def _table(payload: dict) -> str:
    def number(value, fmt):
        return "-" if value is None else format(value, fmt)

    names = payload["channels"]
    lines = [f"{payload['source']}: {plural(len(names), 'measured FRF')} "
             f"({payload['unit'] or 'unit not stated'}), "
             f"{payload['frequency_range_hz'][0]:g}-{payload['frequency_range_hz'][1]:g} Hz at "
             f"{payload['resolution_hz']:.5g} Hz, n_averages = "
             f"{number(payload['n_averages'], 'd')}; method {payload['method']}, band "
             f"{payload['band_hz'][0]:g}-{payload['band_hz'][1]:g} Hz",
             f"{'mode':>4} {'start [Hz]':>10} {'fit f_n [Hz]':>13} {'95% CI [Hz]':>25} "
             f"{'zeta':>9} " + " ".join(f"{n[:16]:>16}" for n in names)]
    for k, (p, f) in enumerate(zip(payload["peaks"], payload["fit"] or [None] * len(
            payload["peaks"]), strict=True), start=1):
        if f is None:
            lines.append(f"{k:>4} {p['frequency_hz']:>10.4f} {'-':>13}")
            continue
        lo, hi = f["ci95_hz"]
        interval = "[-, -]" if lo is None or hi is None else format_interval(lo, hi)
        mark = "!" if f["at_bound"] else ""
        shape = " ".join(f"{s['abs']:>7.4f} {s['phase_deg']:>+7.1f}" + " "
                         for s in f["shape"] or [])
        lines.append(f"{k:>4} {p['frequency_hz']:>10.4f} "
                     f"{number(f['frequency_hz'], '.7g') + mark:>13} {interval:>25} "
                     f"{number(f['damping_ratio'], '.6f'):>9} {shape}")
    lines.append("shape over the FRFs: |residue| (unit norm) and phase [deg] of each mode")
    if any(f["at_bound"] for f in payload["fit"]):
        lines.append("! the fit ended on a bound of its search: no interval (see the note)")
    lines += [f"note: {note}" for note in payload["notes"]]
    return "\n".join(lines)


def _write_shapes(result, path: Path) -> None:
    """The residue of every fitted mode at each FRF (the columns of ``--shapes-csv``)."""
    from flexarm.cli._identify_files import write_residues
    from flexarm.identify.frfinput import _names

    unit = f"({result.frf.unit or 'FRF unit'})*rad/s"
    ordered = sorted(result.fits, key=lambda fit: fit.frequency_hz)
    write_residues(path, ((k, fit, name, unit, r)
                           for k, fit in enumerate(ordered, start=1)
                           for name, r in zip(_names(result.frf),
                                              result.shapes.residues[k - 1, :, 0],
                                              strict=True)))


def run_frf(args: argparse.Namespace, paths: list[Path]) -> int:
    """Identify the measured FRFs of ``paths`` with the options of ``identify``."""
    from flexarm.identify import identify_frf
    from flexarm.identify.records import read_frf
    from flexarm.tools import check_not_input

    _check_options(args)
    for path in [args.csv, args.shapes_csv, *args.stabilisation]:
        if path is not None:
            check_not_input(path)
    frf = read_frf(*paths)
    notes = []
    if not math.isclose(args.resolution, RESOLUTIONS_HZ[0]):
        notes.append(f"--resolution {args.resolution:g} Hz not used: measured FRFs are "
                     f"identified at their own resolution, {frf.resolution_hz:.6g} Hz")
    progress(f"flexarm identify: {plural(frf.frf.shape[1], 'measured FRF')}, "
             f"{'p-LSCF diagram' if args.method == 'lscf' else 'peaks'} and the modal fit "
             "of the FRFs")
    try:
        result = identify_frf(frf, method=args.method, n_peaks=args.n_peaks, band=args.band,
                              exclude=args.exclude, orders=args.orders)
    except IdentificationError as exc:
        raise IdentificationError(f"{paths[0]}: {exc}") from None
    payload = result.to_dict()
    payload["records"] = [str(p) for p in paths]
    payload["notes"] = notes + payload["notes"]
    if result.frf.n_averages is None:
        payload["notes"].append("the file states no number of averages")
    from flexarm.cli._identify_files import write_csv, write_stabilisation

    if args.stabilisation:
        if result.lscf is None:
            raise ParameterError("--stabilisation needs --method lscf")
        write_stabilisation(_Named(result), args.stabilisation, {})
    if args.csv is not None:
        write_csv(result, args.csv)
    if args.shapes_csv is not None:
        if not result.fits:
            raise IdentificationError(f"--shapes-csv {args.shapes_csv}: no fitted mode to write")
        _write_shapes(result, args.shapes_csv)
    if args.format == "json":
        emit_json(payload)
    else:
        print(_table(payload))
    return 0


class _Named:
    """What ``_write_stabilisation`` reads of an identification: ``lscf`` and ``source``."""

    def __init__(self, result) -> None:
        self.lscf = result.lscf
        self.source = result.frf.source
