"""Run every study and write the report: the body of ``flexarm reproduce``."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from flexarm.experiments import Progress, figure3, figure_a2, gain_map, printed_bcs, quiet
from flexarm.experiments.report import summarise, write_report
from flexarm.parameters import ArmParameters

__all__ = ["Reproduction", "reproduce"]


@dataclass(frozen=True)
class Reproduction:
    """Results of every study, the summary dict and the output folder."""

    out_dir: Path
    figure3: figure3.Figure3Result
    figure_a2: figure_a2.FigureA2Result
    gain_map: gain_map.GainMapResult
    printed: printed_bcs.PrintedResult
    summary: dict
    seconds: float


def reproduce(params: ArmParameters, out_dir: str | Path, *, quick: bool = False,
              logs_dir: str | Path | None = None, seed: int | None = None,
              progress: Progress = quiet) -> Reproduction:
    """Reproduce the paper's results into ``out_dir`` (figures, tables, report).

    Parameters
    ----------
    params : ArmParameters
    out_dir : path
        Output folder (created).
    quick : bool
        Use each study's ``QUICK`` settings (coarser grids, shorter logs) instead of ``FULL``.
    logs_dir : path, optional
        Folder of the user's own logs, identified and overlaid on Figure 3.
    seed : int, optional
        Base seed of the virtual experiment (default: the study's own).
    progress : callable
        Receives one line per step.
    """
    start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pick = "QUICK" if quick else "FULL"
    s3 = getattr(figure3, pick)
    if seed is not None:
        from dataclasses import replace

        s3 = replace(s3, seed=seed)
    r3 = figure3.run(params, s3, out, logs_dir=None if logs_dir is None else Path(logs_dir),
                     progress=progress)
    ra2 = figure_a2.run(params, getattr(figure_a2, pick), out, progress=progress)
    rg = gain_map.run(params, getattr(gain_map, pick), out, progress=progress)
    rp = printed_bcs.run(params, getattr(printed_bcs, pick), out, progress=progress)
    summary = summarise(params, r3, ra2, rg, rp)
    write_report(summary, r3, out)
    seconds = time.perf_counter() - start
    progress(f"report written to {out / 'report.md'} ({seconds:.1f} s)")
    return Reproduction(out, r3, ra2, rg, rp, summary, seconds)
