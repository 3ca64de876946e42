"""Figures of the identification (matplotlib, Agg, no pyplot global state).

Every figure is a :class:`matplotlib.figure.Figure` drawn on an Agg canvas and written with
:func:`flexarm.tools.atomic_path`, so a failed plot leaves no file behind.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flexarm.errors import OutputError, ParameterError
from flexarm.tools import atomic_path

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from flexarm.identify.pipeline import Identification

__all__ = ["AXIS_SCALES", "FIGURE_FORMATS", "frf_axis_label", "identification_axes",
           "plot_channel_shapes", "plot_identification"]

FIGURE_FORMATS = ("png", "pdf", "svg")  # matplotlib savefig formats, from the suffix
AXIS_SCALES = ("linear", "log")


def frf_axis_label(input_name: str, output_name: str) -> str:
    """The |H| axis label with the units of the channels (not their names).

    Parameters
    ----------
    input_name, output_name : str
        Channel names; the units come from :func:`flexarm.identify.exports.channel_unit`
        (V and m/s^2 when the name states none).

    Returns
    -------
    str
        ``|H| [(output unit)/input unit]``.

    Examples
    --------
    >>> frf_axis_label("voltage_v", "tip_accel_m_s2")
    '|H| [(m/s^2)/V]'
    >>> frf_axis_label("Force (N)", "Acceleration (m/s^2)")
    '|H| [(m/s^2)/N]'
    """
    from flexarm.identify.exports import channel_unit

    output_unit = channel_unit(output_name, "m/s^2")
    input_unit = channel_unit(input_name, "V")
    if "/" in output_unit or "*" in output_unit:
        output_unit = f"({output_unit})"
    if "/" in input_unit or "*" in input_unit:
        input_unit = f"({input_unit})"
    return f"|H| [{output_unit}/{input_unit}]"


def _figure_path(path: str | Path) -> tuple[Path, str]:
    """``path`` and its image format (from the suffix), or a one-line refusal."""
    path = Path(path)
    image_format = path.suffix.lower().lstrip(".")
    if image_format not in FIGURE_FORMATS:
        raise OutputError(f"{path}: a figure is written as {', '.join(FIGURE_FORMATS)} (from "
                          f"the suffix), not {image_format or 'a name without suffix'!r}")
    return path, image_format


def _fitted_modes(fits, frequency_hz: np.ndarray) -> np.ndarray | None:
    """The fitted modes' FRF, sum of r / (j w - p) + conj(r) / (j w - conj(p)) over the fits
    (None without a finite fit): the poles and residues alone, without the residual terms
    that each band's fit also had, so it follows H1 near the modes only."""
    s = 2j * np.pi * frequency_hz
    total = np.zeros(frequency_hz.size, dtype=complex)
    used = 0
    for fit in fits:
        wn, zeta, r = 2 * np.pi * fit.frequency_hz, fit.damping_ratio, complex(fit.residue)
        if not (np.isfinite(wn) and np.isfinite(zeta) and np.isfinite(r) and 0 <= zeta < 1):
            continue
        p = complex(-zeta * wn, wn * np.sqrt(1 - zeta**2))
        total += r / (s - p) + np.conj(r) / (s - np.conj(p))
        used += 1
    return total if used else None


def identification_axes(identification: Identification, ax: Axes | None = None) -> Axes:
    """|H| of the estimate with the fitted modes' curve and each mode's 95 % interval.

    The axes-level picture behind :meth:`Identification.plot
    <flexarm.identify.Identification.plot>`: the Welch |H| (log scale), the picked peaks,
    the FRF of the fitted modes alone (poles and residues, no residual terms, so it follows
    |H| near the modes only) and, per fitted mode, its natural frequency (dashed) with its
    95 % interval as a band and as an error bar above the curve, at least 0.4 % of the axis
    wide so that an interval narrower than a line stays visible. A fit without an interval
    (it ended on a bound) has its line and no band.

    Parameters
    ----------
    identification : Identification
        The result to draw (one input and one output).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; default a new ``matplotlib.figure.Figure``'s.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``, or the new axes, with |H| and the fitted modes.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.identify import identify
    >>> u = np.random.default_rng(0).standard_normal(8192)
    >>> y = np.convolve(u, [1.0, -1.8, 0.95], "same")
    >>> ax = identification_axes(identify(u, y, 100.0, n_peaks=1, fit=False, band=(1.0, 40.0)))
    >>> ax.get_xlabel()
    'frequency [Hz]'
    """
    if ax is None:
        from matplotlib.figure import Figure

        ax = Figure(figsize=(8.0, 4.5), layout="constrained").add_subplot()
    est = identification.estimate
    fits, peaks = identification.fits, identification.peaks
    h = est.siso().frf
    frequency_hz = est.frequency_hz[1:]
    f_top = max([p.frequency_hz for p in peaks] + [f.frequency_hz for f in fits]
                + [est.resolution_hz])
    f_max = min(frequency_hz[-1], 1.5 * f_top)
    shown = frequency_hz <= f_max
    f = frequency_hz[shown]
    ax.semilogy(f, np.abs(h[1:][shown]), color="C0", lw=1,
                label=f"{est.estimator} ({est.resolution_hz:.4g} Hz bins, "
                      f"{est.n_averages} segments)")
    ax.plot([p.frequency_hz for p in peaks], [p.magnitude for p in peaks], "o", color="C1",
            label="picked peaks")
    fitted = _fitted_modes(fits, f)
    if fitted is not None:
        ax.plot(f, np.abs(fitted), color="C2", lw=1, alpha=0.9,
                label="fitted modes (poles and residues, no residual terms)")
    for i, fit in enumerate(fits):
        lo, hi = fit.ci95_hz
        ax.axvline(fit.frequency_hz, color="C2", lw=1, ls="--",
                   label="fitted $f_n$ with its 95% interval" if i == 0 else None)
        if np.isfinite(lo) and np.isfinite(hi):
            ax.axvspan(lo, hi, color="C2", alpha=0.35, lw=0)
            half = max(0.5 * (hi - lo), 0.002 * f_max)
            ax.errorbar([fit.frequency_hz], [0.93], xerr=[[half], [half]], color="C2",
                        capsize=3, lw=1.5, transform=ax.get_xaxis_transform())
            ax.annotate(f"{fit.frequency_hz:.6g} Hz\n± {0.5 * (hi - lo):.2g} (95%)",
                        (fit.frequency_hz, 0.9), xycoords=("data", "axes fraction"),
                        xytext=(3, -3 - 24 * (i % 2)), textcoords="offset points",
                        va="top", fontsize="x-small", color="C2")
    ax.set_xlim(0, f_max)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(frf_axis_label(identification.input_name, identification.output_name))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize="x-small")
    return ax


def plot_identification(identification: Identification, path: str | Path, *,
                        exact_hz: Sequence[float] | None = None, dpi: int = 120,
                        phase_unwrap: bool = False, xscale: str = "linear",
                        yscale: str = "log",
                        closed_loop_hz: Sequence[float] | None = None,
                        title: str | None = None) -> Path:
    """FRF magnitude and phase, coherence, picked peaks and fitted frequencies, as a figure.

    Parameters
    ----------
    identification : flexarm.identify.Identification
        The result to draw.
    path : str or Path
        Output file, written atomically; the format follows its suffix: ``.png``, ``.pdf``
        or ``.svg``.
    exact_hz : sequence of float, optional
        Model (exact, clamped-shoulder) frequencies to mark [Hz].
    closed_loop_hz : sequence of float, optional
        The closed-loop model's natural frequencies to mark [Hz]: what a servo-driven rig's
        resonances are compared with.
    title : str, optional
        The figure's title (default the record's file name), e.g. with the elbow angle, K_P
        and the resolution.
    dpi : int, optional
        Resolution [dots per inch].
    phase_unwrap : bool, optional
        Draw the phase unwrapped over the bins shown (``numpy.unwrap``) instead of wrapped to
        [-180, 180] deg.
    xscale, yscale : {"linear", "log"}, optional
        Scale of the frequency axis (default linear) and of the |H| axis (default log).

    Returns
    -------
    Path
        ``path``, the figure written there.

    Raises
    ------
    OutputError
        A suffix that is not one of the formats.
    ParameterError
        A scale that is not linear or log.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from flexarm.identify import identify
    >>> u = np.random.default_rng(0).standard_normal(8192)
    >>> y = np.convolve(u, [1.0, -1.8, 0.95], "same")
    >>> result = identify(u, y, 100.0, n_peaks=1, fit=False, band=(1.0, 40.0))
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "frf.png"
    >>> plot_identification(result, path).stat().st_size > 0
    True
    """
    path, image_format = _figure_path(path)
    for name, scale in (("xscale", xscale), ("yscale", yscale)):
        if scale not in AXIS_SCALES:
            raise ParameterError(f"{name} {scale!r}: expected one of {', '.join(AXIS_SCALES)}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # heavy: on first use
    from matplotlib.figure import Figure

    est = identification.estimate
    fits, peaks = identification.fits, identification.peaks
    frequency_hz = est.frequency_hz[1:]
    h, coherence = est.siso()
    frf = h[1:]
    f_top = max([p.frequency_hz for p in peaks] + [f.frequency_hz for f in fits]
                + list(exact_hz or []) + list(closed_loop_hz or []) + [est.resolution_hz])
    f_max = min(frequency_hz[-1], 1.5 * f_top)
    shown = frequency_hz <= f_max

    fig = Figure(figsize=(8, 8), layout="constrained")
    FigureCanvasAgg(fig)
    ax_mag, ax_phase, ax_coh = fig.subplots(3, 1, sharex=True,
                                            gridspec_kw={"height_ratios": [3, 1.5, 1]})
    ax_mag.plot(frequency_hz[shown], np.abs(frf[shown]), color="C0", lw=1,
                    label=f"{est.estimator} ({est.resolution_hz:.4g} Hz bins, "
                          f"{est.n_averages} segments)")
    ax_mag.plot([p.frequency_hz for p in peaks], [p.magnitude for p in peaks], "o",
                color="C1", label="picked peaks")
    fitted = _fitted_modes(fits, frequency_hz[shown])
    if fitted is not None:
        ax_mag.plot(frequency_hz[shown], np.abs(fitted), color="C2", lw=1, alpha=0.9,
                    label="fitted modes (poles and residues, no residual terms)")
    phase = np.angle(frf[shown])
    if phase_unwrap:
        finite = np.isfinite(phase)
        phase[finite] = np.unwrap(phase[finite])
    ax_phase.plot(frequency_hz[shown], np.degrees(phase), color="C0", lw=1)
    if fitted is not None:
        fitted_phase = np.angle(fitted)
        if phase_unwrap:
            fitted_phase = np.unwrap(fitted_phase)
        ax_phase.plot(frequency_hz[shown], np.degrees(fitted_phase), color="C2", lw=1,
                      alpha=0.9)
    ax_coh.plot(frequency_hz[shown], coherence[1:][shown], color="C0", lw=1)
    span = f_max - (frequency_hz[0] if xscale == "log" else 0.0)
    for i, fit in enumerate(fits):
        lo, hi = fit.ci95_hz
        for ax in (ax_mag, ax_phase, ax_coh):
            if np.isfinite(lo) and np.isfinite(hi):
                # the interval as it is, and a bracket at least 0.4 % of the axis wide so
                # that an interval narrower than a line stays visible
                ax.axvspan(lo, hi, color="C2", alpha=0.35, lw=0)
            ax.axvline(fit.frequency_hz, color="C2", lw=1, ls="--",
                       label=("fitted $f_n$ with its 95% interval" if (i == 0 and ax is ax_mag)
                              else None))
        if np.isfinite(lo) and np.isfinite(hi):
            half = max(0.5 * (hi - lo), 0.002 * span)
            ax_coh.errorbar([fit.frequency_hz], [0.15], xerr=[[half], [half]], color="C2",
                            capsize=3, lw=1.5)
            ax_mag.annotate(f"{fit.frequency_hz:.6g} Hz\n± {0.5 * (hi - lo):.2g} (95%)",
                            (fit.frequency_hz, 1.0), xycoords=("data", "axes fraction"),
                            xytext=(3, -3 - 24 * (i % 2)), textcoords="offset points",
                            va="top", fontsize="x-small", color="C2")
    for i, f in enumerate(exact_hz or []):
        for ax in (ax_mag, ax_phase, ax_coh):
            ax.axvline(f, color="C3", lw=1, ls=":",
                       label=("model, clamped shoulder" if (i == 0 and ax is ax_mag)
                              else None))
    for i, f in enumerate(closed_loop_hz or []):
        if f is None or not np.isfinite(f):
            continue
        for ax in (ax_mag, ax_phase, ax_coh):
            ax.axvline(f, color="C4", lw=1.2, ls="-.",
                       label=("model, closed loop" if (i == 0 and ax is ax_mag) else None))
    ax_mag.set_ylabel(frf_axis_label(identification.input_name, identification.output_name))
    ax_mag.set_yscale(yscale)
    ax_phase.set_ylabel("phase [deg]" + (" (unwrapped)" if phase_unwrap else ""))
    if not phase_unwrap:
        ax_phase.set_ylim(-190, 190)
        ax_phase.set_yticks([-180, -90, 0, 90, 180])
    ax_coh.set_ylabel("coherence [-]")
    ax_coh.set_ylim(0, 1.05)
    ax_coh.set_xlabel("frequency [Hz]")
    if xscale == "log":
        ax_coh.set_xscale("log")
        ax_coh.set_xlim(frequency_hz[0], f_max)
    else:
        ax_coh.set_xlim(0, f_max)
    ax_mag.legend(loc="best", fontsize="small")
    if title is None and identification.source:
        title = Path(identification.source).name
    if title:
        ax_mag.set_title(title, fontsize="medium")
    for ax in (ax_mag, ax_phase, ax_coh):
        ax.grid(True, which="both", alpha=0.3)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=image_format, dpi=dpi)
    return path


def plot_channel_shapes(part: dict, positions: dict, path: str | Path, *,
                        title: str | None = None, dpi: int = 120) -> Path:
    """The fitted mode shapes at the sensors, one panel per mode, beside the model's.

    Parameters
    ----------
    part : dict
        ``flexarm identify``'s JSON ``mode_shapes`` (``modes[].shape``, and with the model
        compared ``modes[].model_shape`` and ``mac``).
    positions : dict of str to (int, float) or None
        Each channel's (link, x [m]); the sensors are drawn along the arm (link 1's x, then
        link 2's after a gap), or in channel order when a position is unknown.
    path : str or Path
        Output file (``.png``, ``.pdf`` or ``.svg``), written atomically.
    title : str, optional
        Figure title.
    dpi : int
        Resolution [dots per inch].

    Returns
    -------
    Path
        ``path``, one panel per mode written there.

    Notes
    -----
    Each shape is unit-norm; the model's is turned by the complex factor that brings it
    closest to the fitted one (least squares), and the real parts of both are drawn, with
    the imaginary part of the fitted shape as a faint bar (a real, normal mode has none).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> part = {"modes": [{"mode": 1, "frequency_hz": 0.18, "mac": None,
    ...                    "shape": [{"channel": "tip", "re": 0.9, "im": 0.0},
    ...                              {"channel": "mid", "re": 0.44, "im": 0.0}]}]}
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "shapes.png"
    >>> plot_channel_shapes(part, {"tip": (2, 0.56), "mid": (1, 0.25)}, path).exists()
    True
    """
    path, image_format = _figure_path(path)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    modes = part["modes"]
    if not modes:
        raise OutputError(f"{path}: no fitted mode shape to draw")
    names = [c["channel"] for c in modes[0]["shape"]]
    known = all(positions.get(n) is not None for n in names)
    x = (np.array([positions[n][1] + (0.0 if positions[n][0] == 1 else 1.0) for n in names])
         if known else np.arange(len(names), dtype=float))
    order = np.argsort(x, kind="stable")
    labels = [(f"link{positions[n][0]}:{positions[n][1]:g}\n{n}" if known else n)
              for n in np.array(names)[order]]
    fig = Figure(figsize=(max(6.0, 3.0 * len(modes)), 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(modes), squeeze=False, sharey=True)[0]
    for ax, mode in zip(axes, modes, strict=True):
        fitted = np.array([c["re"] + 1j * c["im"] for c in mode["shape"]])[order]
        ax.bar(np.arange(len(names)), fitted.imag, width=0.5, color="C0", alpha=0.25,
               label="fitted, imaginary part")
        ax.plot(np.arange(len(names)), fitted.real, "o-", color="C0", label="fitted")
        heading = f"mode {mode['mode']}: {mode['frequency_hz']:.5g} Hz"
        if mode.get("model_shape"):
            model = np.array([c["re"] + 1j * c["im"] for c in mode["model_shape"]])[order]
            turn = np.vdot(model, fitted) / np.vdot(model, model)
            ax.plot(np.arange(len(names)), (turn * model).real, "s--", color="C3", mfc="none",
                    label=f"model ({mode['model_frequency_hz']:.5g} Hz)")
            heading += f", MAC {mode['mac']:.4f}"
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xticks(np.arange(len(names)), labels, fontsize="x-small")
        ax.set_title(heading, fontsize="small")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small", loc="best")
    axes[0].set_ylabel("shape at the sensor (unit norm) [-]")
    if title:
        fig.suptitle(title, fontsize="medium")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=image_format, dpi=dpi)
    return path
