"""The studies that reproduce the paper, one module each, each with its settings in one place.

Every study module defines a frozen settings dataclass with ``FULL`` and ``QUICK`` instances
and ``run(params, settings, out_dir, progress=...)``, which writes its CSV tables and PNG
figures into ``out_dir`` (atomically, file by file) and returns a result object with the
numbers the report quotes. ``flexarm reproduce`` runs them all and writes the report; the
scripts in the repository's top-level ``experiments/`` folder run one study each.

* :mod:`.figure3` - configuration dependence and the virtual identification experiment
* :mod:`.figure_a2` - single-link eigenvalues against the servo gain (Appendix)
* :mod:`.gain_map` - frequencies over elbow angle and shoulder gain; locked-elbow check
* :mod:`.printed_bcs` - the printed boundary conditions against the consistent model
* :mod:`.report` - the Markdown report and its JSON summary
"""

from __future__ import annotations

import csv
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from flexarm.tools import atomic_write, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["TESTED_DEG", "Progress", "new_figure", "save_figure", "stderr_progress",
           "write_csv"]

Progress = Callable[[str], None]

#: The elbow angles of the paper's experiment, 0-90 deg by 15 (Figure 3) [deg]: the tested
#: angles of the Figure 3 study and the elbow-lock check of the gain map.
TESTED_DEG: tuple[float, ...] = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)


def stderr_progress(message: str) -> None:
    """Progress lines on stderr."""
    print(f"[flexarm] {message}", file=sys.stderr, flush=True)


def quiet(message: str) -> None:
    """No progress output."""


def write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[object]]) -> Path:
    """A CSV table, written atomically; floats with 10 significant digits."""
    def fmt(v: object) -> object:
        return f"{v:.10g}" if isinstance(v, float) else ("" if v is None else v)

    with atomic_write(path) as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(header)
        writer.writerows([[fmt(v) for v in row] for row in rows])
    return path


def new_figure(**kwargs) -> Figure:
    """A matplotlib Figure on an Agg canvas (no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # heavy: only when drawing
    from matplotlib.figure import Figure

    fig = Figure(layout="constrained", **kwargs)
    FigureCanvasAgg(fig)
    return fig
