"""The plan's figure: error against record length, one panel per mode."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["plot_error_vs_duration"]


def plot_error_vs_duration(rows: Sequence[Mapping[str, Any]], theta2_deg: Sequence[float],
                           resolutions_hz: Sequence[float], target: float, *,
                           quantile: float = 0.95, ax: Axes | None = None,
                           mode: int | None = None) -> Axes:
    """The ``quantile`` of |relative error| against duration, log-log, one line per angle
    and resolution (a marker per angle, a line style per resolution), with the target.

    A point without an estimate (the mode not found often enough) is marked by an ``x`` on
    the axis's floor in its curve's colour.

    Parameters
    ----------
    rows : sequence of mapping
        :attr:`flexarm.plan.PlanResult.rows` (``mode``, ``theta2_deg``, ``resolution_hz``,
        ``duration_s``, ``p95``).
    theta2_deg, resolutions_hz : sequence of float
        The grid's angles [deg] and resolutions [Hz].
    target : float
        Target relative error [-].
    quantile : float
        The quantile ``p95`` is [-] (for the axis label).
    ax : matplotlib.axes.Axes, optional
        Draw every mode (or ``mode``) on these axes; None: a new Figure, one panel per mode.
    mode : int, optional
        Only this mode (1-based).

    Returns
    -------
    matplotlib.axes.Axes
        The (first) axes drawn on.

    Examples
    --------
    >>> rows = [{"mode": 1, "theta2_deg": 0.0, "resolution_hz": 0.098, "duration_s": d,
    ...          "p95": p} for d, p in ((50.0, 0.02), (100.0, 0.01))]
    >>> ax = plot_error_vs_duration(rows, (0.0,), (0.098,), 0.005)
    >>> ax.get_ylabel()
    'p95 |error| [%]'
    """
    from matplotlib.figure import Figure

    modes = sorted({r["mode"] for r in rows}) if mode is None else [mode]
    if ax is None:
        fig = Figure(figsize=(4.0 * len(modes), 3.4), layout="constrained")
        axes = fig.subplots(1, len(modes), squeeze=False)[0]
    else:
        axes = [ax] * len(modes)
    markers, styles = "osD^vP*Xh", ("-", "--", ":", "-.")
    for axis, shown in zip(axes, modes, strict=True):
        missing_label = "no estimate (mode not found)"
        for i, theta in enumerate(theta2_deg):
            for j, res in enumerate(resolutions_hz):
                sel = [r for r in rows if r["mode"] == shown and
                       r["theta2_deg"] == theta and r["resolution_hz"] == res]
                x = [r["duration_s"] for r in sel]
                y = [r["p95"] if math.isfinite(r["p95"]) else math.nan for r in sel]
                # a marker per angle and a line style per resolution, open markers
                # growing with the curve's index: curves that coincide stay apart
                (line,) = axis.loglog(x, [100 * v for v in y],
                                      marker=markers[i % len(markers)],
                                      ms=3 + 1.5 * ((i + j) % 3), mfc="none",
                                      ls=styles[j % len(styles)], lw=1,
                                      label=f"{theta:g}° / {res:g} Hz")
                gone = [d for d, v in zip(x, y, strict=True) if not math.isfinite(v)]
                if gone:  # marked on the axis's floor, in the curve's colour
                    axis.plot(gone, [0.03] * len(gone), "x", color=line.get_color(),
                              ms=7, mew=1.5, transform=axis.get_xaxis_transform(),
                              clip_on=False, label=missing_label)
                    missing_label = None
        axis.axhline(100 * target, color="k", ls="--", lw=1, label="target")
        axis.set_title(f"mode {shown}")
        axis.set_xlabel("record length [s]")
        axis.set_ylabel(f"p{round(100 * quantile)} |error| [%]")
    axes[-1].legend(fontsize=6, ncol=2)
    return axes[0]
