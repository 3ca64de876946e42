"""The files the identify command writes that a run on records and a run on measured FRFs
share: the peaks-and-fits CSV, the stabilisation diagram (figure or CSV) and the residues CSV.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from flexarm.tools import atomic_write

__all__ = ["write_csv", "write_residues", "write_stabilisation"]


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
