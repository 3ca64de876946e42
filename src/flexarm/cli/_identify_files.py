"""The files the identify command writes: those a run on records and a run on measured FRFs
share (the peaks-and-fits CSV, the stabilisation diagram, figure or CSV, and the residues CSV),
and every output of a run on records (:func:`write_outputs`).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.tools import atomic_write

if TYPE_CHECKING:
    from flexarm.identify.records import Log

__all__ = ["export_labels", "write_csv", "write_outputs", "write_residues",
           "write_stabilisation"]


def write_csv(identification, path: Path) -> None:
    """Peaks and fits as CSV (``--csv``; of records or of measured FRFs)."""
    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["kind", "mode", "frequency_hz", "magnitude", "coherence",
                         "resolution_hz", "frequency_std_hz", "damping_ratio", "ci95_low_hz",
                         "ci95_high_hz", "ci95_damping_low", "ci95_damping_high"])
        for i, p in enumerate(identification.peaks, start=1):
            writer.writerow(["peak", i, repr(p.frequency_hz), repr(p.magnitude),
                             repr(p.coherence), repr(p.resolution_hz), "", "", "", "", "", ""])
        for i, f in enumerate(identification.fits, start=1):
            writer.writerow(["fit", i, repr(f.frequency_hz), "", "", "", repr(f.frequency_std_hz),
                             repr(f.damping_ratio), repr(f.ci95_hz[0]), repr(f.ci95_hz[1]),
                             repr(f.ci95_damping[0]), repr(f.ci95_damping[1])])


def write_stabilisation(identification, paths, lines: dict[str, list[float]]) -> None:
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


def write_residues(path: Path, rows) -> None:
    """Mode shapes as CSV (the columns of write_shapes_csv): one row per ``(mode, fit,
    channel, unit, residue)``, the residue of the mode's pole at that channel."""
    from flexarm.identify.exports import SHAPES_CSV_COLUMNS

    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(SHAPES_CSV_COLUMNS)
        for mode, fit, channel, unit, r in rows:
            r = complex(r)
            writer.writerow([mode, repr(fit.frequency_hz), repr(fit.damping_ratio), channel,
                             unit, repr(r.real), repr(r.imag), repr(abs(r)),
                             repr(float(np.degrees(np.angle(r))))])


def export_labels(log: Log, channels: list) -> tuple[str, str]:
    """The input's and the output's names for the exports' unit fields: a channel divided by
    its sensitivity is no longer in the unit its column name states, so its unit is added."""
    if not channels:
        return log.input_name, log.output_name
    from flexarm.identify.exports import channel_unit

    first = [next(c for c in channels if c.role == role) for role in ("input", "output")]
    input_label, output_label = (
        c.name if channel_unit(c.name, c.unit) == c.unit else f"{c.name} [{c.unit}]"
        for c in first)
    if first[1].unit == "strain" and channel_unit(first[1].name, "m/s^2") != "strain":
        output_label = f"{first[1].name} [strain]"  # a strain gauge: not the m/s^2 default
    return input_label, output_label


def write_outputs(args: argparse.Namespace, result, payload: dict, comparison: dict | None,
                   lines: dict, channels: list, labels: tuple[str, str]) -> None:
    """Write the requested files (each atomic; committed together by the caller)."""
    identification = result.identification
    title = _figure_title(identification, comparison)
    if args.plot is not None:
        from flexarm.identify.figures import plot_identification

        exact = None if comparison is None else [m["exact_clamped_hz"]
                                                 for m in comparison["modes"]]
        closed = None if comparison is None else [m.get("closed_loop_hz")
                                                  for m in comparison["modes"]]
        plot_identification(identification, args.plot, exact_hz=exact,
                            phase_unwrap=args.phase_unwrap, xscale=args.xscale,
                            yscale=args.yscale, closed_loop_hz=closed, title=title)
    if args.stabilisation:
        write_stabilisation(identification, args.stabilisation, lines)
    if args.csv is not None:
        write_csv(identification, args.csv)
    if args.uff is not None:
        from flexarm.identify.exports import uff_first_bin, write_uff58

        write_uff58(identification.estimate, args.uff, input_name=labels[0],
                    output_name=labels[1])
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
    outputs = [c for c in channels if c.role == "output"]
    if args.shapes_plot is not None:
        from flexarm.identify.figures import plot_channel_shapes

        plot_channel_shapes(payload["mode_shapes"], {c.name: c.position for c in outputs},
                            args.shapes_plot, title=title)
    if args.shapes_csv is not None and result.shapes is not None:
        unit = next(c.unit for c in channels if c.role == "input")
        write_residues(args.shapes_csv, ((mode.mode, mode.fit, c.name,
                                           f"({c.unit})*rad/s/{unit}", r)
                                          for mode in result.shapes.modes
                                          for c, r in zip(outputs, mode.residues[:, 0],
                                                          strict=True)))
    elif args.shapes_csv is not None:
        from flexarm.identify.exports import write_shapes_csv

        write_shapes_csv(identification, args.shapes_csv)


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
