"""Figures of a calibration: the fit against the elbow angle, and the sensitivities.

Every function draws on a Figure of its own (Agg canvas) or on the axes given, never on
pyplot's global state; :func:`flexarm.tools.save_figure` writes one atomically.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from flexarm.calibrate.model import sensitivity
from flexarm.calibrate.names import parameter_label, resolve_parameter
from flexarm.parameters import ArmParameters

if TYPE_CHECKING:  # annotations only: matplotlib is imported where it is drawn
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from flexarm.calibrate.result import CalibrationResult

__all__ = ["SENSITIVITY_NAMES", "plot_calibration", "plot_sensitivity"]


def _curves_grid(result: CalibrationResult, n_angles: int
                 ) -> tuple[np.ndarray, int, list[float]]:
    """The angles of the model curves [deg], the modes drawn, and the gains (-1: clamped)."""
    res = result.residuals
    lo, hi = res["theta2_deg"].min(), res["theta2_deg"].max()
    grid_deg = np.linspace(lo, hi, n_angles) if hi > lo else np.array([lo])
    fitted_modes = res["model_mode"].dropna()
    top = int(fitted_modes.max()) if len(fitted_modes) else result.n_modes
    return grid_deg, top, sorted(set(res["kp_v_per_rad"].fillna(-1.0)))


def plot_calibration(result: CalibrationResult, ax: Axes | None = None, *,
                     n_angles: int = 46) -> Axes:
    """Frequency against elbow angle: measurements, model before and after, 95% band.

    Parameters
    ----------
    result : CalibrationResult
        The calibration.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new Figure (Agg canvas, no pyplot state).
    n_angles : int
        Angles of the model curves over the measured range.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import calibrate, model_frequencies_hz, plot_calibration
    >>> params, angles = default_parameters(), [0.0, 45.0, 90.0]
    >>> f = model_frequencies_hz(params, np.radians(angles), n_modes=2).ravel() * 1.01
    >>> table = pd.DataFrame({"theta2_deg": np.repeat(angles, 2), "kp_v_per_rad": np.nan,
    ...                       "mode": np.tile([1, 2], 3), "frequency_hz": f,
    ...                       "frequency_std_hz": 1e-3 * f})
    >>> ax = plot_calibration(calibrate(table, ["EI1", "EI2"], params))
    >>> ax.get_xlabel(), ax.get_yscale()
    ('elbow angle θ2 [deg]', 'log')
    """
    if ax is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7.0, 5.0))
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    res = result.residuals
    grid_deg, top, gains = _curves_grid(result, n_angles)
    markers = "osD^v"
    for gi, gain in enumerate(gains):
        kp = None if gain < 0 else gain
        tag = "clamped" if kp is None else f"K_P {kp:g} V/rad"
        before, after, half = result.band(np.radians(grid_deg), kp)
        for m in range(top):
            first = m == 0
            ax.fill_between(grid_deg, after[:, m] - half[:, m], after[:, m] + half[:, m],
                            color=f"C{gi}", alpha=0.25, lw=0,
                            label=f"after, 95% band ({tag})" if first else None)
            ax.plot(grid_deg, after[:, m], color=f"C{gi}", lw=1.2,
                    label=f"after ({tag})" if first else None)
            ax.plot(grid_deg, before[:, m], color=f"C{gi}", lw=1.0, ls="--",
                    label=f"before ({tag})" if first else None)
        rows = res[res["kp_v_per_rad"].fillna(-1.0) == gain]
        for status, face in (("fitted", f"C{gi}"), ("spurious", "none")):
            sel = rows[rows["status"] == status]
            if len(sel):
                ax.errorbar(sel["theta2_deg"], sel["frequency_hz"], yerr=sel["frequency_std_hz"],
                            fmt=markers[gi % len(markers)], mfc=face, mec=f"C{gi}",
                            ecolor=f"C{gi}", ms=4, capsize=2, ls="none",
                            label=f"measured ({tag})" if status == "fitted"
                            else f"rejected as spurious ({tag})")
    ax.set_yscale("log")
    readable_log_ticks(ax)
    if gains:
        _, after, _ = result.band(np.radians(grid_deg), None if gains[0] < 0 else gains[0])
        for m in range(top):
            ax.annotate(f"mode {m + 1}", (grid_deg[-1], after[-1, m]), xytext=(4, 0),
                        textcoords="offset points", va="center", fontsize=8)
    ax.set_xlabel("elbow angle θ2 [deg]")
    ax.set_ylabel("natural frequency [Hz]")
    title = (f"calibration ({result.model}): χ² = {result.chi_square:.3g}, "
             f"{result.dof} dof, p = {result.p_value:.2g}")
    if result.widened:
        title += f"; rejected: band widened ×{result.widening:.3g}"
    if not np.all(np.isfinite(result.covariance_log)):
        title += "; no band (a parameter is not identified)"
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="best")
    return ax


def plot_calibration_figure(result: CalibrationResult, fig: Figure | None = None, *,
                            n_angles: int = 46) -> Figure:
    """The figure of :meth:`CalibrationResult.plot_figure`: :func:`plot_calibration` above,
    and per mode the deviation from the after-model in per cent below (where the error bars
    and the 95 % band, a fraction of a per cent, can be seen).

    Parameters
    ----------
    result : CalibrationResult
        The calibration.
    fig : matplotlib.figure.Figure, optional
        Figure to draw on; default a new one on an Agg canvas (no pyplot state).
    n_angles : int
        Angles of the model curves over the measured range.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    res = result.residuals
    grid_deg, top, gains = _curves_grid(result, n_angles)
    if fig is None:
        fig = Figure(figsize=(max(7.0, 3.2 * top), 8.0), layout="constrained")
        FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, top, height_ratios=(1.6, 1.0))
    plot_calibration(result, fig.add_subplot(grid[0, :]), n_angles=n_angles)
    curves = {g: result.band(np.radians(grid_deg), None if g < 0 else g) for g in gains}
    for m in range(top):
        ax = fig.add_subplot(grid[1, m])
        extent, shift = [], []
        for gi, gain in enumerate(gains):
            before, after, half = curves[gain]
            scale = 100.0 / after[:, m]
            ax.fill_between(grid_deg, -half[:, m] * scale, half[:, m] * scale,
                            color=f"C{gi}", alpha=0.25, lw=0)
            ax.plot(grid_deg, (before[:, m] - after[:, m]) * scale, color=f"C{gi}",
                    ls="--", lw=1.0)
            ax.axhline(0.0, color=f"C{gi}", lw=1.0)
            if np.any(np.isfinite(half[:, m])):  # NaN: no band (unidentified)
                extent.append(np.nanmax(half[:, m] * scale))
            shift.append((before[:, m] - after[:, m]) * scale)
            rows = res[(res["kp_v_per_rad"].fillna(-1.0) == gain)
                       & (res["model_mode"] == m + 1)].dropna(subset=["model_hz"])
            if len(rows):
                bar = 100.0 * rows["frequency_std_hz"] / rows["model_hz"]
                ax.errorbar(rows["theta2_deg"], rows["residual_percent"], yerr=bar,
                            fmt="o", color=f"C{gi}", ms=3, capsize=2, ls="none")
                extent.append(float(np.max(np.abs(rows["residual_percent"]) + bar)))
        # the scale of the measurements and the band; the before-model, often many
        # per cent away, is then named in the title instead of squashing them
        limit = 1.3 * max(extent) if extent and max(extent) > 0 else 1.0
        ax.set_ylim(-limit, limit)
        shift = np.concatenate(shift)
        title = f"mode {m + 1}: measured − after [%]"
        if np.nanmax(np.abs(shift)) > limit:
            title += (f"\nbefore − after: {np.nanmin(shift):+.3g} to "
                      f"{np.nanmax(shift):+.3g} % (off scale)")
        ax.set_title(title, fontsize=8)
        # deviations of 1e-5 % would get an offset label over the title: plain numbers
        ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:.2g}"))
        ax.set_xlabel("elbow angle θ2 [deg]")
        if m == 0:
            ax.set_ylabel("deviation from the after-model [%]")
    return fig


#: Parameters of the sensitivity figure.
SENSITIVITY_NAMES = ("EI1", "EI2", "beam_mass1", "beam_mass2", "tip_mass1", "tip_inertia1",
                     "tip_mass2", "tip_inertia2", "tip_offset1", "hub_offset2")


def readable_log_ticks(ax: Axes) -> None:
    """Major ticks 1, 2, 5 per decade written as plain numbers (0.2, 0.5, 1, 2) on a log
    frequency axis, no minor labels: a calibration's modes span one or two decades, where
    the default labels are a few powers of ten or crowded minor labels."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    lo, hi = ax.get_ylim()
    decades = range(math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1)
    ticks = [k * 10.0**d for d in decades for k in (1, 2, 5) if lo <= k * 10.0**d <= hi]
    if len(ticks) >= 2:
        ax.yaxis.set_major_locator(FixedLocator(ticks))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
        ax.yaxis.set_minor_formatter(NullFormatter())


def plot_sensitivity(params: ArmParameters, *, names: Sequence[str] = SENSITIVITY_NAMES,
                     n_modes: int = 3, n_angles: int = 31, fig: Figure | None = None
                     ) -> Figure:
    """One panel per mode: (p/f) df/dp against the elbow angle (0-90 deg), clamped shoulder.

    Parameters
    ----------
    params : ArmParameters
    names : sequence of str
        Parameters to show.
    n_modes : int
        Modes (panels).
    n_angles : int
        Angles from 0 to 90 deg.
    fig : matplotlib.figure.Figure, optional
        Figure to draw on; default a new one on an Agg canvas.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import plot_sensitivity
    >>> fig = plot_sensitivity(default_parameters(), names=["EI1", "EI2", "tip_mass2"],
    ...                        n_modes=2, n_angles=4)
    >>> [ax.get_title() for ax in fig.axes]
    ['mode 1', 'mode 2']
    >>> [line.get_label() for line in fig.axes[0].get_lines()][:3]
    ['EI1', 'EI2', 'tip_mass2']
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if fig is None:
        fig = Figure(figsize=(11.0, 3.8), layout="constrained")
        FigureCanvasAgg(fig)
    deg = np.linspace(0.0, 90.0, n_angles)
    values = sensitivity(params, np.radians(deg), names, n_modes=n_modes)
    axes = fig.subplots(1, n_modes, sharey=True)
    styles = ["-", "--", ":", "-."]
    for m, ax in enumerate(np.atleast_1d(axes)):
        for j, name in enumerate(names):
            ax.plot(deg, values[:, m, j], ls=styles[j // 10 % 4], color=f"C{j % 10}",
                    label=parameter_label(resolve_parameter(name)))
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_title(f"mode {m + 1}")
        ax.set_xlabel("elbow angle θ2 [deg]")
    np.atleast_1d(axes)[0].set_ylabel("(p / f) df/dp [-]")
    np.atleast_1d(axes)[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return fig
