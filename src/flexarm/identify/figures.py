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
    from flexarm.identify.pipeline import Identification

__all__ = ["AXIS_SCALES", "FIGURE_FORMATS", "frf_axis_label", "plot_identification"]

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


def plot_identification(identification: Identification, path: str | Path, *,
                        exact_hz: Sequence[float] | None = None, dpi: int = 120,
                        phase_unwrap: bool = False, xscale: str = "linear",
                        yscale: str = "log") -> Path:
    """FRF magnitude and phase, coherence, picked peaks and fitted frequencies, as a figure.

    Parameters
    ----------
    identification : flexarm.identify.Identification
        The result to draw.
    path : str or Path
        Output file, written atomically; the format follows its suffix: ``.png``, ``.pdf``
        or ``.svg``.
    exact_hz : sequence of float, optional
        Model (exact) frequencies to mark [Hz].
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
        ``path``.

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
    path = Path(path)
    image_format = path.suffix.lower().lstrip(".")
    if image_format not in FIGURE_FORMATS:
        raise OutputError(f"{path}: a figure is written as {', '.join(FIGURE_FORMATS)} (from "
                          f"the suffix), not {image_format or 'a name without suffix'!r}")
    for name, scale in (("xscale", xscale), ("yscale", yscale)):
        if scale not in AXIS_SCALES:
            raise ParameterError(f"{name} {scale!r}: expected one of {', '.join(AXIS_SCALES)}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # heavy: on first use
    from matplotlib.figure import Figure

    est = identification.estimate
    fits, peaks = identification.fits, identification.peaks
    frequency_hz = est.frequency_hz[1:]
    frf = est.frf[1:]
    f_top = max([p.frequency_hz for p in peaks] + [f.frequency_hz for f in fits]
                + list(exact_hz or []) + [est.resolution_hz])
    f_max = min(frequency_hz[-1], 1.5 * f_top)
    shown = frequency_hz <= f_max

    fig = Figure(figsize=(8, 8), layout="constrained")
    FigureCanvasAgg(fig)
    ax_mag, ax_phase, ax_coh = fig.subplots(3, 1, sharex=True,
                                            gridspec_kw={"height_ratios": [3, 1.5, 1]})
    ax_mag.plot(frequency_hz[shown], np.abs(frf[shown]), color="C0", lw=1,
                    label=f"{est.estimator} ({est.resolution_hz:.4g} Hz bins, "
                          f"{est.n_segments} segments)")
    ax_mag.plot([p.frequency_hz for p in peaks], [p.magnitude for p in peaks], "o",
                color="C1", label="picked peaks")
    phase = np.angle(frf[shown])
    if phase_unwrap:
        finite = np.isfinite(phase)
        phase[finite] = np.unwrap(phase[finite])
    ax_phase.plot(frequency_hz[shown], np.degrees(phase), color="C0", lw=1)
    ax_coh.plot(frequency_hz[shown], est.coherence[1:][shown], color="C0", lw=1)
    for i, fit in enumerate(fits):
        for ax in (ax_mag, ax_phase, ax_coh):
            if all(np.isfinite(fit.ci95_hz)):
                ax.axvspan(*fit.ci95_hz, color="C2", alpha=0.3, lw=0)
            ax.axvline(fit.frequency_hz, color="C2", lw=1, ls="--",
                       label=("fitted $f_n$ (95% CI)" if (i == 0 and ax is ax_mag) else None))
    for i, f in enumerate(exact_hz or []):
        for ax in (ax_mag, ax_phase, ax_coh):
            ax.axvline(f, color="C3", lw=1, ls=":",
                       label=("model" if (i == 0 and ax is ax_mag) else None))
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
    if identification.source:
        ax_mag.set_title(Path(identification.source).name, fontsize="medium")
    for ax in (ax_mag, ax_phase, ax_coh):
        ax.grid(True, which="both", alpha=0.3)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=image_format, dpi=dpi)
    return path
