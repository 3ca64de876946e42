"""Identification of resonances from a log: H1/H2 estimate, peak picking, modal fit.

The virtual experiment of [1]_ (section 4.2) reads the first resonances of the voltage-to-tip-
acceleration FRF off an H1 estimate at 0.049 or 0.098 Hz resolution. This module does that
(:func:`frf_estimate`, :func:`pick_peaks`) and adds a sub-bin estimate of each resonance's
natural frequency and damping ratio with a 95% confidence interval (:func:`fit_modes`), fitted
to the DFT of the whole record (:func:`record_spectrum`), not to the Welch estimate.

Notes
-----
H1 and H2 are built on ``scipy.signal.csd`` / ``welch`` with the convention
``csd(x, y) = E[conj(X) Y]``:

.. math:: H_1 = S_{uy} / S_{uu}, \\qquad H_2 = S_{yy} / S_{yu} = S_{yy} / \\overline{S_{uy}}.

The modal fit is a frequency-domain output-error fit to the DFTs :math:`U_k, Y_k` of the whole
record (bin :math:`1/T`). For a linear system observed over :math:`[0, T)` the DFT obeys
([2]_, ch. 6; exact in the z domain, and in the s form below up to terms that the band
polynomials absorb)

.. math:: Y_k = G(s_k) U_k + T(s_k) + N_k, \\qquad s_k = 2\\pi i f_k,

where the transient term :math:`T(s) = C (sI - A)^{-1} (x(0) - x(T))` has the same poles as
:math:`G` (it carries what the Welch estimate calls leakage) and :math:`N_k` is the DFT of the
output noise, white across bins for white noise. Around one or a few modes, in a band
:math:`f_c \\pm h`,

.. math:: Y_k = \\sum_m \\Big[\\Big(\\frac{r_m}{s_k - p_m} + \\frac{\\bar r_m}{s_k - \\bar p_m}
          \\Big) U_k + \\frac{t_m}{s_k - p_m} + \\frac{\\bar t_m}{s_k - \\bar p_m}\\Big]
          + U_k \\sum_{j<6} a_j x_k^j + \\sum_{j<4} b_j x_k^j,
          \\quad x_k = (f_k - f_c) / h,

with :math:`p_m = 2\\pi f_m(-\\zeta_m + i\\sqrt{1-\\zeta_m^2})`; the polynomials stand for the
modes outside the band. Residues, transient coefficients and polynomial coefficients are linear
and solved inside each step (variable projection); :math:`f_m, \\zeta_m` are fitted by
``scipy.optimize.least_squares`` without weights (the noise is white across bins). The 95%
intervals come from the Gauss-Newton covariance scaled by the residual variance. See
docs/identification.md for the choice and the measured accuracy and coverage.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", Journal of Sound and Vibration 222(2),
   191-207, 1999. https://doi.org/10.1006/jsvi.1998.2020
.. [2] R. Pintelon and J. Schoukens, System Identification: A Frequency Domain Approach, 2nd
   ed., Wiley-IEEE Press, 2012, ch. 6 (transient term of the DFT of a finite record).
   https://doi.org/10.1002/9781118287422
.. [3] G. C. Carter, C. H. Knapp and A. H. Nuttall, "Estimation of the magnitude-squared
   coherence function via overlapped fast Fourier transform processing", IEEE Transactions
   on Audio and Electroacoustics 21(4), 337-344, 1973 (the distribution of the estimate for
   unrelated signals). https://doi.org/10.1109/TAU.1973.1162496
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError
from flexarm.formatting import finite_or_none, plural
from flexarm.paper import RESOLUTIONS_HZ

# imported on first use: start-up time (issue 14)
optimize = lazy_module("scipy.optimize")
signal = lazy_module("scipy.signal")
stats = lazy_module("scipy.stats")

__all__ = [
    "FRFEstimate",
    "Identification",
    "ModalFitResult",
    "Peak",
    "RecordSpectrum",
    "default_band",
    "fit_modes",
    "frf_estimate",
    "identify_log",
    "pick_peaks",
    "record_spectrum",
    "zero_coherence_level",
]

_ESTIMATORS = ("H1", "H2")
_PICKED_ON = ("|H|", "|H|/omega^2")
_ANTI_ALIAS_FRACTION = 0.4  # the DAQ's anti-alias corner, 0.4 of the sample rate (docs/model.md)
_INPUT_FLOOR = 0.1  # default band: input spectrum within 10 dB of its maximum
# Peaks: bins 0-1 of a Hann-window estimate lie in the main lobe of DC (removed with the
# mean), and two maxima within the main lobe (+-2 bins) are one resonance.
_FIRST_BIN = 2
_MAIN_LOBE_BINS = 2
# Modal fit (measured on the Table 2 logs, docs/identification.md section 4):
_INPUT_POLY_TERMS = 6  # a_0 .. a_5: out-of-band modes in G
_TRANSIENT_POLY_TERMS = 4  # b_0 .. b_3: out-of-band modes in the transient term
_BAND_HALF_POWER_WIDTHS = 8.0  # fit band f_n +- 8 zeta f_n (8 half-power half-widths) ...
_BAND_MIN_BINS = 20  # ... but at least +-20 record bins ...
_BAND_MAX_FRACTION = 0.9  # ... and at most +-0.9 f_n (heavily damped modes)
_START_PROMINENCE = 0.02  # decades, of the 5-bin-averaged record H1
_START_DAMPING = (0.002, 0.006, 0.02, 0.06, 0.2)  # grid of starting damping ratios
# A channel whose RMS variation is below 1e-12 of its largest magnitude is constant: rounding
# of the mean of a constant leaves about 1e-16; any measured signal is far above 1e-12.
_CONSTANT_LEVEL = 1e-12
# Segments longer than this cannot be indexed by numpy on any machine (2**62 samples).
_MAX_SEGMENT = 2**62
_FIT_TOL = 1e-13  # least_squares ftol, xtol, gtol (on the normalised record)
_POLISH_NFEV = 6  # evaluations of the polishing least_squares


def _normalised(x: np.ndarray, name: str) -> tuple[np.ndarray, float]:
    """``x`` with its mean removed, divided by its RMS, and that RMS [unit].

    The identification works on the normalised channels, so that nothing in it (tolerances of
    the optimiser, the floor of a least-squares solve, squares that overflow or underflow)
    depends on the unit or the absolute level of a channel. The scale is taken in two steps
    (the largest magnitude, then the RMS of the data divided by it), so that neither a level
    of 1e300 nor one of 1e-300 overflows or underflows when squared.

    Raises
    ------
    IdentificationError
        A non-finite sample, or a constant (silent) channel.
    """
    if not np.all(np.isfinite(x)):
        raise IdentificationError(f"{name}: the samples must be finite numbers")
    peak = float(np.max(np.abs(x))) if x.size else 0.0
    if peak == 0.0:
        raise IdentificationError(f"{name} is zero throughout: a silent channel carries no "
                                  "frequency response")
    x = x / peak
    x = x - x.mean()
    rms = float(np.sqrt(np.mean(x * x)))
    # A constant channel leaves only the rounding of its mean (1e-16 of its level).
    if rms <= _CONSTANT_LEVEL:
        raise IdentificationError(f"{name} is constant ({peak:.6g} in magnitude, variation "
                                  f"{rms:.2g} of it): a silent channel carries no frequency "
                                  "response")
    return x / rms, peak * rms


@dataclass(frozen=True, eq=False)
class FRFEstimate:
    """A Welch-averaged FRF estimate.

    Attributes
    ----------
    frequency_hz : ndarray
        Frequencies [Hz], 0 to Nyquist, spacing ``resolution_hz``.
    frf : ndarray of complex
        H1 or H2 [output unit / input unit].
    coherence : ndarray
        Ordinary coherence :math:`\\gamma^2` [-].
    resolution_hz : float
        Bin width actually used, ``sample_rate_hz / nperseg`` [Hz].
    requested_resolution_hz : float or None
        The resolution asked for [Hz].
    n_segments : int
        Number of Welch segments averaged.
    estimator : str
        ``"H1"`` or ``"H2"``.
    nperseg, noverlap : int
        Segment length and overlap [samples].
    sample_rate_hz : float
        Sample rate [Hz].
    window : str
        Segment window name.
    detrend : str or bool
        The detrending (see :func:`frf_estimate`).
    suu, syy : ndarray
        Auto spectral densities of the normalised input and output [1/Hz]; times
        ``input_scale**2`` (``output_scale**2``) they are in unit²/Hz.
    suy : ndarray of complex
        Cross spectral density ``csd(u, y)`` of the normalised channels [1/Hz]; times
        ``input_scale * output_scale`` in unit·unit/Hz.
    input_scale, output_scale : float
        RMS of each channel about its mean, by which it was divided [input unit], [output
        unit]. The estimate is made on the normalised channels so that it does not depend on
        their level (a level of 1e154 would overflow the squares); ``frf`` is scaled back.
    """

    frequency_hz: np.ndarray
    frf: np.ndarray
    coherence: np.ndarray
    resolution_hz: float
    requested_resolution_hz: float | None
    n_segments: int
    estimator: str
    nperseg: int
    noverlap: int
    sample_rate_hz: float
    window: str
    detrend: str | bool
    suu: np.ndarray
    syy: np.ndarray
    suy: np.ndarray
    input_scale: float = 1.0
    output_scale: float = 1.0


@dataclass(frozen=True, eq=False)
class RecordSpectrum:
    """DFTs of a whole record, the data of :func:`fit_modes`.

    Attributes
    ----------
    frequency_hz : ndarray
        Frequencies [Hz], 0 to Nyquist, spacing ``resolution_hz``.
    input_dft, output_dft : ndarray of complex
        ``numpy.fft.rfft`` of the input and the output, record means removed, each divided
        by its RMS ``input_scale`` / ``output_scale`` [-] (times the scale: the DFT in the
        channel's unit).
    resolution_hz : float
        Bin width ``1/T = sample_rate_hz/n`` [Hz].
    sample_rate_hz : float
        Sample rate [Hz].
    input_scale, output_scale : float
        RMS of each channel about its mean [input unit], [output unit]. The fit works on
        the normalised DFTs, so that its result does not depend on the channels' levels
        (the optimiser's gradient tolerance is absolute; see :func:`fit_modes`).
    """

    frequency_hz: np.ndarray
    input_dft: np.ndarray
    output_dft: np.ndarray
    resolution_hz: float
    sample_rate_hz: float
    input_scale: float = 1.0
    output_scale: float = 1.0


@dataclass(frozen=True)
class Peak:
    """A peak of :math:`|H|` on the frequency grid.

    Attributes
    ----------
    frequency_hz : float
        Bin frequency of the local maximum [Hz].
    magnitude : float
        :math:`|H|` there [output unit / input unit].
    coherence : float
        Coherence there [-].
    uncertainty_hz : float
        The bin width [Hz]: a raw peak is known to ± one bin.
    index : int
        Bin index.
    prominence : float
        Prominence of :math:`\\log_{10}` of the picked curve [decades].
    picked_on : str
        ``"|H|"``: a local maximum of :math:`|H|` itself (the paper's reading);
        ``"|H|/omega^2"``: a local maximum of :math:`|H|/\\omega^2` only, i.e. of the
        displacement-like FRF, for a weak mode on the rising flank of a stronger one whose
        :math:`|H|` has no maximum of its own (see :func:`pick_peaks`).
    """

    frequency_hz: float
    magnitude: float
    coherence: float
    uncertainty_hz: float
    index: int
    prominence: float
    picked_on: str = "|H|"


@dataclass(frozen=True)
class ModalFitResult:
    """A fitted resonance.

    Attributes
    ----------
    frequency_hz : float
        Undamped natural frequency :math:`|p|/2\\pi` [Hz].
    damping_ratio : float
        :math:`\\zeta = -\\mathrm{Re}\\,p/|p|` [-].
    ci95_hz : tuple of float
        95% confidence interval of ``frequency_hz`` [Hz].
    ci95_damping : tuple of float
        95% confidence interval of ``damping_ratio`` [-].
    std_hz, std_damping : float
        Standard errors [Hz], [-].
    residue : complex
        Residue :math:`r_m` of the pole with positive imaginary part
        [output unit·rad/s / input unit].
    peak_frequency_hz : float
        Frequency of the peak the fit started from [Hz].
    ci_method : str
        ``"covariance"`` (the only method; see :func:`fit_modes`).
    band_hz : tuple of float
        Frequency band of the record spectrum the mode was fitted on [Hz].
    n_bins : int
        Record-spectrum bins in that band.
    resolution_hz : float
        Bin width of the record spectrum, ``1/T`` [Hz].
    """

    frequency_hz: float
    damping_ratio: float
    ci95_hz: tuple[float, float]
    ci95_damping: tuple[float, float]
    std_hz: float
    std_damping: float
    residue: complex
    peak_frequency_hz: float
    ci_method: str
    band_hz: tuple[float, float] = (math.nan, math.nan)
    n_bins: int = 0
    resolution_hz: float = math.nan

    @property
    def damped_frequency_hz(self) -> float:
        """Damped natural frequency :math:`f\\sqrt{1-\\zeta^2}` [Hz]."""
        return self.frequency_hz * math.sqrt(max(0.0, 1.0 - self.damping_ratio**2))


def nperseg_for_resolution(sample_rate_hz: float, resolution_hz: float, *,
                           power_of_two: bool = True) -> int:
    """Segment length for a requested bin width.

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz : float
        Requested bin width [Hz].
    power_of_two : bool, optional
        True (default, the paper's convention): the power of two nearest
        ``sample_rate_hz / df`` on a log scale, so 100 Hz with 0.049 Hz gives 2048 points
        (0.0488 Hz) and 0.098 Hz gives 1024 (0.0977 Hz). False: ``round(sample_rate_hz / df)``
        (2041 points, 0.04900 Hz).

    Returns
    -------
    int
        ``nperseg``; the resolution used is ``sample_rate_hz / nperseg`` [Hz].
    """
    if not (math.isfinite(resolution_hz) and resolution_hz > 0):
        raise IdentificationError(f"resolution {resolution_hz!r} Hz is not a positive number")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise IdentificationError(f"sample rate {sample_rate_hz!r} Hz is not a positive number")
    points = sample_rate_hz / resolution_hz
    if not (math.isfinite(points) and points <= _MAX_SEGMENT):
        raise IdentificationError(
            f"resolution {resolution_hz!r} Hz at {sample_rate_hz:.6g} Hz sampling needs "
            f"segments of {points:.3g} samples, more than any record can hold "
            f"({_MAX_SEGMENT:.3g})")
    if power_of_two:
        return 2 ** max(1, round(math.log2(points)))
    return max(2, round(points))


def frf_estimate(u, y, sample_rate_hz: float, *, resolution_hz: float | None = None,
                 nperseg: int | None = None, window: str = "hann", overlap: float = 0.5,
                 estimator: str = "H1", detrend: str | bool = "record") -> FRFEstimate:
    """Welch estimate of the FRF from input ``u`` to output ``y``.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input [V] and output [m/s²] samples.
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz : float, optional
        Requested bin width [Hz]; ``nperseg`` is the nearest power of two to
        ``sample_rate_hz / resolution_hz`` (see :func:`nperseg_for_resolution`); pass
        ``nperseg`` for any other length.
    nperseg : int, optional
        Segment length [samples]; give this or ``resolution_hz`` (default 2048 samples).
    window : str, optional
        Window name for ``scipy.signal.get_window``.
    overlap : float, optional
        Fraction of a segment shared with the next, 0 <= overlap < 1.
    estimator : {"H1", "H2"}
        H1 = S_uy / S_uu (noise on the output), H2 = S_yy / S_yu (noise on the input).
    detrend : {"record", "constant", False}
        ``"record"`` (default) subtracts the mean of the whole record and then calls scipy with
        ``detrend=False``; ``"constant"`` is scipy's per-segment mean removal, which with a
        Hann window also biases bin 1 (bad for a mode near 0.2 Hz at 0.098 Hz bins); False
        leaves the data alone.

    Returns
    -------
    FRFEstimate

    Raises
    ------
    IdentificationError
        Record shorter than two segments, bad options.
    """
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if estimator not in _ESTIMATORS:
        raise IdentificationError(f"estimator {estimator!r} is not one of H1, H2")
    if u.size != y.size:
        raise IdentificationError(f"input has {u.size} samples, output {y.size}")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise IdentificationError(f"sample rate {sample_rate_hz!r} Hz is not a positive number")
    if not 0 <= overlap < 1:
        raise IdentificationError(f"overlap {overlap!r} is not in [0, 1)")
    if resolution_hz is not None and nperseg is not None:
        raise IdentificationError("give resolution_hz or nperseg, not both")
    if nperseg is None:
        nperseg = (2048 if resolution_hz is None
                   else nperseg_for_resolution(sample_rate_hz, resolution_hz))
    noverlap = round(overlap * nperseg)
    step = nperseg - noverlap
    n_segments = 0 if u.size < nperseg else (u.size - nperseg) // step + 1
    if n_segments < 2:
        raise IdentificationError(
            f"record of {u.size} samples ({u.size / sample_rate_hz:.6g} s) is too short for two "
            f"segments of {nperseg} samples ({nperseg / sample_rate_hz:.6g} s, "
            f"resolution {sample_rate_hz / nperseg:.6g} Hz, "
            f"overlap {noverlap}); need at least {nperseg + step} samples")
    try:
        signal.get_window(window, 8)
    except ValueError as exc:
        raise IdentificationError(f"window {window!r}: {exc}") from None
    if detrend not in ("record", "constant", False):
        raise IdentificationError(f"detrend {detrend!r} is not one of 'record', 'constant', "
                                  "False")
    # Normalised channels (see _normalised): H and the coherence are computed on them and
    # H is scaled back by the ratio of the scales, so no square of a sample is ever formed
    # at the channel's own level. Without the record-mean detrend the mean is put back.
    u_n, u_scale = _normalised(u, "input (voltage)")
    y_n, y_scale = _normalised(y, "output (acceleration)")
    if detrend != "record":
        u_n = u_n + u.mean() / u_scale
        y_n = y_n + y.mean() / y_scale
    scipy_detrend = "constant" if detrend == "constant" else False
    kwargs = dict(fs=sample_rate_hz, window=window, nperseg=nperseg, noverlap=noverlap,
                  detrend=scipy_detrend)
    frequency_hz, suu = signal.welch(u_n, **kwargs)
    _, syy = signal.welch(y_n, **kwargs)
    _, suy = signal.csd(u_n, y_n, **kwargs)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        frf = suy / suu if estimator == "H1" else syy / np.conj(suy)
        coherence = np.abs(suy) ** 2 / (suu * syy)
        frf = frf * (y_scale / u_scale)
    return FRFEstimate(frequency_hz=frequency_hz, frf=frf, coherence=coherence,
                       resolution_hz=sample_rate_hz / nperseg,
                       requested_resolution_hz=resolution_hz, n_segments=n_segments,
                       estimator=estimator, nperseg=nperseg, noverlap=noverlap,
                       sample_rate_hz=float(sample_rate_hz), window=window, detrend=detrend,
                       suu=suu, syy=syy, suy=suy, input_scale=u_scale, output_scale=y_scale)


def _in_intervals(frequency_hz: np.ndarray, intervals: Sequence[tuple[float, float]]) -> np.ndarray:
    mask = np.zeros(frequency_hz.shape, dtype=bool)
    for lo, hi in intervals:
        mask |= (frequency_hz >= lo) & (frequency_hz <= hi)
    return mask


def _check_intervals(band, exclude):
    """Refuse a band or exclusion interval that is not 0 <= low < high [Hz]."""
    named = [("exclude", interval) for interval in exclude]
    if band is not None:
        named.insert(0, ("band", band))
    for name, (lo, hi) in named:
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise IdentificationError(f"{name} interval {lo!r}:{hi!r} Hz must have "
                                      "0 <= low < high")




def _check_band_has_bins(band: tuple[float, float], bins: np.ndarray, sample_rate_hz: float,
                         what: str) -> None:
    """Refuse a band above the Nyquist frequency or one that holds none of ``bins`` [Hz]."""
    lo, hi = band
    nyquist = 0.5 * sample_rate_hz
    if lo >= nyquist:
        raise IdentificationError(f"band {lo:g}:{hi:g} Hz lies above the Nyquist frequency "
                                  f"{nyquist:.6g} Hz of the {sample_rate_hz:.6g} Hz record")
    if not np.any((bins >= lo) & (bins <= hi)):
        raise IdentificationError(f"band {lo:g}:{hi:g} Hz holds no frequency bin of {what} "
                                  f"(bins {bins[1] - bins[0] if bins.size > 1 else 0:.4g} Hz "
                                  "apart): widen it or refine the resolution")


def record_spectrum(u, y, sample_rate_hz: float) -> RecordSpectrum:
    """DFTs of the whole record of input ``u`` and output ``y``, means removed.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input [V] and output [m/s²] samples.
    sample_rate_hz : float
        Sample rate [Hz].

    Returns
    -------
    RecordSpectrum
        Bin width ``sample_rate_hz / n`` [Hz].

    Raises
    ------
    IdentificationError
        Different lengths, a bad sample rate, fewer than 64 samples, a constant channel.
    """
    u = np.asarray(u, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if u.size != y.size:
        raise IdentificationError(f"input has {u.size} samples, output {y.size}")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise IdentificationError(f"sample rate {sample_rate_hz!r} Hz is not a positive number")
    if u.size < 64:
        raise IdentificationError(f"record of {u.size} samples is too short for a modal fit")
    u_n, u_scale = _normalised(u, "input (voltage)")
    y_n, y_scale = _normalised(y, "output (acceleration)")
    return RecordSpectrum(frequency_hz=np.arange(u.size // 2 + 1) * (sample_rate_hz / u.size),
                          input_dft=np.fft.rfft(u_n), output_dft=np.fft.rfft(y_n),
                          resolution_hz=sample_rate_hz / u.size,
                          sample_rate_hz=float(sample_rate_hz),
                          input_scale=u_scale, output_scale=y_scale)


def default_band(estimate: FRFEstimate) -> tuple[float, float]:
    """The band searched for peaks when none is given [Hz].

    From the first bin up to the highest frequency below the anti-alias corner (0.4 of the sample
    rate, the DAQ of docs/model.md) at which the input auto spectrum is within 10 dB of its
    maximum there: above that the FRF is noise over noise (the peaks near 48 Hz of an
    unrestricted search).

    Parameters
    ----------
    estimate : FRFEstimate
        The FRF estimate.

    Returns
    -------
    (float, float)
        Lowest and highest frequency [Hz].
    """
    frequency_hz = estimate.frequency_hz
    below = (frequency_hz > 0) & (frequency_hz <= _ANTI_ALIAS_FRACTION * estimate.sample_rate_hz)
    if not below.any():
        raise IdentificationError("no frequency bin below the anti-alias corner")
    level = np.max(estimate.suu[below])
    fed = below & (estimate.suu >= _INPUT_FLOOR * level)
    return float(frequency_hz[1]), float(frequency_hz[fed].max())


def zero_coherence_level(n_segments: int, alpha: float = 0.05) -> float:
    """Coherence that an estimate over ``n_segments`` segments of unrelated signals exceeds
    with probability ``alpha``: :math:`1 - \\alpha^{1/(n_d - 1)}` [3]_ [-]."""
    return 1.0 - alpha ** (1.0 / max(1, n_segments - 1))


def _maxima(values: np.ndarray, usable: np.ndarray, prominence: float, distance: int = 1):
    """Local maxima of ``values`` (non-finite treated as its minimum) that are ``usable``,
    at least ``distance`` bins apart (the less prominent of two closer ones dropped)."""
    finite = np.isfinite(values)
    if not finite.any():
        return np.array([], dtype=int), np.array([])
    values = np.where(finite, values, np.min(values[finite]))
    # Local maxima of the whole curve; the band and exclusions only discard some, so that
    # the edge of an excluded interval is never mistaken for a peak.
    index, props = signal.find_peaks(values, prominence=prominence, distance=distance)
    keep = usable[index]
    return index[keep], props["prominences"][keep]


def _unclaimed(flank: np.ndarray, own: np.ndarray) -> np.ndarray:
    """Maxima of |H|/omega^2 that are neither the nearest one to a maximum of |H| nor
    within the main lobe (two bins) of one."""
    if own.size == 0 or flank.size == 0:
        return flank
    claimed = {int(flank[np.argmin(np.abs(flank - i))]) for i in own}
    return np.array([i for i in flank if int(i) not in claimed
                     and np.min(np.abs(own - i)) > _MAIN_LOBE_BINS], dtype=int)


def _normalised_frf(estimate: FRFEstimate) -> np.ndarray:
    """The estimator of ``estimate`` on its normalised channels (``frf`` over the scale
    ratio, computed without forming that ratio)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        if estimate.estimator == "H1":
            return estimate.suy / estimate.suu
        return estimate.syy / np.conj(estimate.suy)


def pick_peaks(estimate: FRFEstimate, n_peaks: int, *,
               band: tuple[float, float] | None = None,
               exclude: Sequence[tuple[float, float]] = (),
               min_coherence: float | None = None, prominence: float = 0.02,
               select: str | None = None,
               flank: bool = True) -> list[Peak]:
    """The first ``n_peaks`` resonances read off the FRF estimate, in order of frequency.

    A resonance is a local maximum of :math:`|H|` (the paper's reading) with a prominence of
    :math:`\\log_{10}|H|` of at least ``prominence`` and a coherence of at least
    ``min_coherence``, inside the band and outside the excluded intervals. A weak mode on the
    rising flank of a stronger one may have no maximum of :math:`|H|` at all (mode 1 of the
    Table 2 arm at 0.098 Hz bins); with ``flank`` the maxima of :math:`|H|/\\omega^2` (the
    same estimate divided by a smooth known function, which removes the :math:`\\omega^2`
    rise of an acceleration FRF) that are not the nearest such maximum to any maximum of
    :math:`|H|` are resonances too, marked ``picked_on="|H|/omega^2"``.

    Parameters
    ----------
    estimate : FRFEstimate
        The FRF estimate.
    n_peaks : int
        Number of peaks wanted.
    band : (float, float), optional
        Frequency interval searched [Hz]; default :func:`default_band` (below the anti-alias
        corner, where the input spectrum is within 10 dB of its maximum).
    exclude : sequence of (float, float), optional
        Frequency intervals ignored [Hz] (mains, known disturbances).
    min_coherence : float, optional
        Peaks where the coherence is lower are ignored [-]. Default: the level that zero
        coherence exceeds with probability 5% over the estimate's :math:`n_d` segments,
        :math:`1 - 0.05^{1/(n_d - 1)}` [3]_ (0.052 for 57 segments, 0.026 for 116). It is
        low on purpose: a lightly damped mode that rings longer than a segment leaks, and
        leakage alone pulls the coherence at its peak down to 0.04-0.4 (Table 2 logs).
    prominence : float, optional
        Least prominence of :math:`\\log_{10}|H|` [decades] (0.02 is 5%).
    select : {"lowest", "prominent"}, optional
        Keep the ``n_peaks`` lowest in frequency (the first resonances) or the ``n_peaks``
        most prominent. Default: the most prominent when a ``band`` is given (the user has
        said where the resonances are; an impact test's band holds weaker side peaks), the
        lowest otherwise (the default band of a Table 2 log holds six modes, and modes 4-5
        are more prominent than mode 1).
    flank : bool, optional
        Also look for resonances on the flank of stronger ones (see above).

    Returns
    -------
    list of Peak
        At most ``n_peaks``, fewer when fewer qualify (never an error: a study over many
        logs goes on; :func:`identify_log` notes the shortfall).

    Raises
    ------
    IdentificationError
        ``n_peaks`` below 1, a bad band, exclusion or ``select``; a band above the Nyquist
        frequency or without a bin of the estimate.
    """
    if n_peaks < 1:
        raise IdentificationError(f"n_peaks {n_peaks!r} must be at least 1")
    if select is None:
        select = "lowest" if band is None else "prominent"
    if select not in ("lowest", "prominent"):
        raise IdentificationError(f"select {select!r} is not one of 'lowest', 'prominent'")
    _check_intervals(band, exclude)
    frequency_hz = estimate.frequency_hz
    first = np.arange(frequency_hz.size) >= _FIRST_BIN
    if band is not None:
        _check_band_has_bins(band, frequency_hz[first], estimate.sample_rate_hz,
                             f"the {estimate.resolution_hz:.4g} Hz estimate")
    lo, hi = default_band(estimate) if band is None else band
    if min_coherence is None:
        min_coherence = zero_coherence_level(estimate.n_segments)
    with np.errstate(divide="ignore", invalid="ignore"):
        # log|H| of the normalised channels: |H| less a constant (the log of the scale
        # ratio), which neither the maxima nor their prominences see, and finite even where
        # the ratio is beyond the float range.
        log_mag = np.log10(np.abs(_normalised_frf(estimate)))
        usable = (first & (frequency_hz >= lo) & (frequency_hz <= hi)
                  & ~_in_intervals(frequency_hz, exclude)
                  & (estimate.coherence >= min_coherence))
    distance = _MAIN_LOBE_BINS + 1
    own, own_prom = _maxima(log_mag, usable, prominence, distance)
    found = [(int(i), float(p), _PICKED_ON[0]) for i, p in zip(own, own_prom, strict=True)]
    if flank:
        # Bins 0-1 are left out of the displacement-like curve altogether, so that it may
        # peak at its first bin: a mode at or below bin 2 on the flank of the next.
        with np.errstate(divide="ignore"):
            log_disp = np.where(first, log_mag - 2 * np.log10(2 * np.pi * frequency_hz), -np.inf)
        disp, disp_prom = _maxima(log_disp, usable, prominence, distance)
        extra = set(_unclaimed(disp, own).tolist())
        found += [(int(i), float(p), _PICKED_ON[1])
                  for i, p in zip(disp, disp_prom, strict=True) if int(i) in extra]
    if select == "lowest":
        found.sort(key=lambda item: item[0])
    else:
        found.sort(key=lambda item: -item[1])
    chosen = sorted(found[:n_peaks], key=lambda item: item[0])
    return [Peak(frequency_hz=float(frequency_hz[i]), magnitude=float(abs(estimate.frf[i])),
                 coherence=float(estimate.coherence[i]),
                 uncertainty_hz=estimate.resolution_hz, index=i, prominence=prom,
                 picked_on=kind) for i, prom, kind in chosen]


# --- modal fit on the record spectrum -------------------------------------------------------

def _poles(theta: np.ndarray):
    n = theta.size // 2
    f_n = theta[:n]
    zeta = 1.0 / (1.0 + np.exp(-theta[n:]))  # logistic: 0 < zeta < 1
    omega = 2 * np.pi * f_n
    return omega * (-zeta + 1j * np.sqrt(1 - zeta**2)), f_n, zeta


def _logit(zeta):
    return np.log(zeta / (1 - zeta))


class _Band:
    """The record-spectrum bins of one fit band and the linear part of the model there."""

    def __init__(self, spectrum: RecordSpectrum, select: np.ndarray):
        frequency_hz = spectrum.frequency_hz[select]
        self.frequency_hz = frequency_hz
        self.s = 2j * np.pi * frequency_hz
        self.u = spectrum.input_dft[select]
        self.y = spectrum.output_dft[select]
        centre = 0.5 * (frequency_hz[0] + frequency_hz[-1])
        half = 0.5 * (frequency_hz[-1] - frequency_hz[0])
        x = (frequency_hz - centre) / half
        powers = [x**j for j in range(max(_INPUT_POLY_TERMS, _TRANSIENT_POLY_TERMS))]
        # Complex coefficients: a real column and an imaginary one per power.
        poly = ([p * self.u for p in powers[:_INPUT_POLY_TERMS]]
                + [p + 0j for p in powers[:_TRANSIENT_POLY_TERMS]])
        self.poly = np.stack([c for p in poly for c in (p, 1j * p)], axis=1)
        self.target = np.concatenate([self.y.real, self.y.imag])

    def columns(self, poles: np.ndarray) -> np.ndarray:
        """Columns with real coefficients: Re r, Im r, Re t, Im t per mode, then the polys."""
        cols = []
        for p in poles:
            a = 1.0 / (self.s - p)
            b = 1.0 / (self.s - np.conj(p))
            # r/(s-p) + conj(r)/(s-conj p) = Re r (a + b) + Im r i (a - b)
            even, odd = a + b, 1j * (a - b)
            cols += [even * self.u, odd * self.u, even, odd]
        return np.concatenate([np.stack(cols, axis=1), self.poly], axis=1)

    def solve(self, poles: np.ndarray):
        """Least-squares linear coefficients for these poles and the residual vector."""
        cols = self.columns(poles)
        a = np.concatenate([cols.real, cols.imag])
        scale = np.linalg.norm(a, axis=0)
        scale[scale == 0] = 1.0
        coef, *_ = np.linalg.lstsq(a / scale, self.target, rcond=None)
        coef = coef / scale
        return coef, a @ coef - self.target


def _smoothed_frf(spectrum: RecordSpectrum, n_avg: int = 5) -> np.ndarray:
    """H1 of the record spectrum averaged over ``n_avg`` neighbouring bins (Daniell)."""
    kernel = np.ones(n_avg)
    cross = np.convolve(np.conj(spectrum.input_dft) * spectrum.output_dft, kernel, "same")
    power = np.convolve(np.abs(spectrum.input_dft) ** 2, kernel, "same")
    with np.errstate(divide="ignore", invalid="ignore"):
        return cross / power


def _half_power_damping(magnitude, index, df):
    """Damping ratio from the half-power width around bin ``index``, in [0.002, 0.6]."""
    level = magnitude[index] / math.sqrt(2)
    left = index
    while left > 1 and magnitude[left] > level:
        left -= 1
    right = index
    while right < magnitude.size - 1 and magnitude[right] > level:
        right += 1
    return float(np.clip((right - left) * df / (2 * index * df), 0.002, 0.6))


def _start(spectrum, usable, smooth, peak, window):
    """Starting (f_n, zeta) for one peak: the smoothed record FRF's highest maximum in the
    window and its half-power damping, then the best single-mode fit on a grid of
    frequencies around it and damping ratios."""
    frequency_hz, df = spectrum.frequency_hz, spectrum.resolution_hz
    inside = usable & (frequency_hz >= window[0]) & (frequency_hz <= window[1])
    with np.errstate(divide="ignore"):
        curve = np.log10(np.abs(smooth))
        if peak.picked_on == _PICKED_ON[1]:
            curve = curve - 2 * np.log10(2 * np.pi * frequency_hz)
    index, _ = _maxima(curve, inside, _START_PROMINENCE)
    if index.size:
        i_start = int(index[np.argmax(curve[index])])
    else:
        i_start = int(np.argmin(np.abs(frequency_hz - peak.frequency_hz)))
    f_start = float(frequency_hz[i_start])
    zeta_hp = _half_power_damping(np.abs(smooth), i_start, df)
    near = usable & (np.abs(frequency_hz - f_start) <= _half_width(f_start, zeta_hp, df))
    if near.sum() < 2 * (_INPUT_POLY_TERMS + _TRANSIENT_POLY_TERMS) + 8:
        return f_start, zeta_hp
    band = _Band(spectrum, near)
    best = (math.inf, f_start, zeta_hp)
    for f in f_start + df * np.arange(-10, 11):
        for zeta in (*_START_DAMPING, zeta_hp):
            poles, _, _ = _poles(np.array([f, _logit(zeta)]))
            cost = float(np.sum(band.solve(poles)[1] ** 2))
            if cost < best[0]:
                best = (cost, float(f), zeta)
    return best[1], best[2]


def _half_width(f_n, zeta, df):
    return float(np.clip(_BAND_HALF_POWER_WIDTHS * zeta * f_n, _BAND_MIN_BINS * df,
                         _BAND_MAX_FRACTION * f_n))


def _clusters(f_n, half):
    """Groups of modes whose bands f_n +- half overlap (fitted together)."""
    groups, current = [], [0]
    for m in range(1, f_n.size):
        if f_n[m] - half[m] <= f_n[current[-1]] + half[current[-1]]:
            current.append(m)
        else:
            groups.append(current)
            current = [m]
    groups.append(current)
    return groups


def _fit_cluster(spectrum, usable, f0, z0, lower, upper):
    """Joint fit of the modes f0, z0 (arrays) on their merged band; None if too few bins."""
    half = np.array([_half_width(f, z, spectrum.resolution_hz) for f, z in zip(f0, z0,
                                                                                 strict=True)])
    lo, hi = float(np.min(f0 - half)), float(np.max(f0 + half))
    select = usable & (spectrum.frequency_hz >= lo) & (spectrum.frequency_hz <= hi)
    n_modes = f0.size
    n_linear = 4 * n_modes + 2 * (_INPUT_POLY_TERMS + _TRANSIENT_POLY_TERMS)
    n_obs = 2 * int(select.sum())
    if n_obs < n_linear + 2 * n_modes + 8:
        return None
    band = _Band(spectrum, select)
    theta0 = np.concatenate([f0, _logit(z0)])
    bounds_lo = np.concatenate([np.maximum(lower, lo), np.full(n_modes, -9.0)])
    bounds_hi = np.concatenate([np.minimum(upper, hi), np.full(n_modes, 3.0)])
    theta0 = np.clip(theta0, bounds_lo + 1e-12, bounds_hi - 1e-12)

    def residual(theta):
        return band.solve(_poles(theta)[0])[1]

    # A well-posed fit converges in 5-30 evaluations; 200 bounds the time on poor data.
    result = optimize.least_squares(residual, theta0, bounds=(bounds_lo, bounds_hi),
                                    x_scale="jac", method="trf", max_nfev=200)
    # Polish: a few steps with a central-difference Jacobian and tolerances far below the
    # defaults, so that the converged point does not move with the rounding of the data (a
    # channel scaled by 1e-12 gives the same f_n, zeta to 1e-9; with the forward-difference
    # Jacobian alone they differ by up to 2.5e-9).
    polish = optimize.least_squares(residual, result.x, bounds=(bounds_lo, bounds_hi),
                                    x_scale="jac", method="trf", jac="3-point",
                                    ftol=_FIT_TOL, xtol=_FIT_TOL, gtol=_FIT_TOL,
                                    max_nfev=_POLISH_NFEV)
    if polish.cost <= result.cost:
        result = polish
    poles, f_n, zeta = _poles(result.x)
    coef, _ = band.solve(poles)
    dof = max(1, n_obs - n_linear - 2 * n_modes)
    s2 = 2 * result.cost / dof
    cov = s2 * np.linalg.pinv(result.jac.T @ result.jac)
    std = np.sqrt(np.diag(cov))
    return dict(f_n=f_n, zeta=zeta, std_f=std[:n_modes],
                std_z=std[n_modes:] * zeta * (1 - zeta),  # d zeta / d theta (logistic)
                residue=coef[0:4 * n_modes:4] + 1j * coef[1:4 * n_modes:4],
                band=(float(band.frequency_hz[0]), float(band.frequency_hz[-1])),
                n_bins=int(select.sum()))


def fit_modes(spectrum: RecordSpectrum, peaks: Sequence[Peak], *,
              band: tuple[float, float] | None = None,
              exclude: Sequence[tuple[float, float]] = ()) -> list[ModalFitResult]:
    """Natural frequency and damping ratio of each picked resonance, with 95% intervals.

    The output-error model of the module notes is fitted to the record spectrum around each
    mode, on the band :math:`f_n \\pm 8 \\zeta f_n` (at least 20 record bins, at most
    :math:`0.9 f_n`, each side); modes whose bands overlap are fitted together. The start:
    the highest maximum of the record H1 averaged over 5 bins (of :math:`|H|/\\omega^2` for
    a peak picked on that) within 1.5 peak bins of the peak, its half-power damping, then
    the best single-mode fit on a grid of 21 frequencies (one record bin apart) and 6
    damping ratios. Each natural frequency stays within 30% + 3 peak bins of its peak and
    between the midpoints to the neighbouring peaks, so that modes cannot swap. The band is
    set again from each fit until it settles (at most three fits).

    Parameters
    ----------
    spectrum : RecordSpectrum
        DFTs of the record (:func:`record_spectrum`).
    peaks : sequence of Peak
        Starting points, one per mode (from :func:`pick_peaks`).
    band : (float, float), optional
        Restrict the fit to this frequency interval [Hz].
    exclude : sequence of (float, float), optional
        Frequency intervals left out of the fit [Hz].

    Returns
    -------
    list of ModalFitResult
        In the order of ``peaks``. Intervals: estimate ± 1.96 standard errors of the
        Gauss-Newton covariance :math:`s^2 (J^T J)^{-1}`, with :math:`s^2` the residual
        variance (measured coverage on the Table 2 logs in docs/identification.md).

    Raises
    ------
    IdentificationError
        No peaks, too few record bins around a mode.
    """
    if not peaks:
        raise IdentificationError("no peaks to fit")
    _check_intervals(band, exclude)
    frequency_hz, df = spectrum.frequency_hz, spectrum.resolution_hz
    usable = ((frequency_hz > 0) & (frequency_hz < 0.5 * spectrum.sample_rate_hz)
              & ~_in_intervals(frequency_hz, exclude))
    if band is not None:
        usable &= (frequency_hz >= band[0]) & (frequency_hz <= band[1])
    order = np.argsort([p.frequency_hz for p in peaks], kind="stable")
    ordered = [peaks[i] for i in order]
    f_peak = np.array([p.frequency_hz for p in ordered])
    reach = 0.3 * f_peak + 3 * np.array([p.uncertainty_hz for p in ordered])
    mid = 0.5 * (f_peak[1:] + f_peak[:-1])
    lower = np.maximum(f_peak - reach, np.concatenate([[0.5 * df], mid]))
    upper = np.minimum(f_peak + reach, np.concatenate([mid, [frequency_hz[-1]]]))
    smooth = _smoothed_frf(spectrum)
    # The start is looked for within 1.5 peak bins (and above half the peak frequency).
    bins = np.array([p.uncertainty_hz for p in ordered])
    look_lo = np.maximum(lower, np.maximum(f_peak - 1.5 * bins, 0.5 * f_peak))
    look_hi = np.minimum(upper, f_peak + 1.5 * bins)
    starts = [_start(spectrum, usable, smooth, p, (lo, hi))
              for p, lo, hi in zip(ordered, look_lo, look_hi, strict=True)]
    f_n = np.array([s[0] for s in starts])
    zeta = np.array([s[1] for s in starts])
    fits: list[dict | None] = [None] * f_n.size
    for _ in range(3):
        half = np.array([_half_width(f, z, df) for f, z in zip(f_n, zeta, strict=True)])
        for group in _clusters(f_n, half):
            g = np.array(group)
            result = _fit_cluster(spectrum, usable, f_n[g], zeta[g], lower[g], upper[g])
            if result is None:
                raise IdentificationError(
                    f"too few record bins around {', '.join(f'{f:.4g}' for f in f_n[g])} Hz "
                    "for a modal fit")
            for k, m in enumerate(group):
                fits[m] = {key: (value[k] if isinstance(value, np.ndarray) else value)
                           for key, value in result.items()}
        new_f = np.array([fit["f_n"] for fit in fits])
        new_zeta = np.array([fit["zeta"] for fit in fits])
        new_half = np.array([_half_width(f, z, df) for f, z in zip(new_f, new_zeta,
                                                                   strict=True)])
        settled = np.all(np.abs(new_half - half) <= 0.1 * half)
        f_n, zeta = new_f, new_zeta
        if settled:
            break
    z95 = float(stats.norm.ppf(0.975))
    with np.errstate(over="ignore"):
        ratio = spectrum.output_scale / spectrum.input_scale  # residues back in units
    results: list[ModalFitResult | None] = [None] * len(peaks)
    for m, fit in enumerate(fits):
        f, z, sf, sz = fit["f_n"], fit["zeta"], fit["std_f"], fit["std_z"]
        results[order[m]] = ModalFitResult(
            frequency_hz=float(f), damping_ratio=float(z),
            ci95_hz=(float(f - z95 * sf), float(f + z95 * sf)),
            ci95_damping=(float(max(0.0, z - z95 * sz)), float(z + z95 * sz)),
            std_hz=float(sf), std_damping=float(sz), residue=complex(fit["residue"]) * ratio,
            peak_frequency_hz=ordered[m].frequency_hz, ci_method="covariance",
            band_hz=fit["band"], n_bins=fit["n_bins"], resolution_hz=df)
    return results


# --- one call from a log --------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify_log`: the estimate, the picked peaks and the fits.

    ``notes`` says what fell short (fewer peaks than asked for); ``spectrum`` is the record
    spectrum the fits were made on (None without a fit); ``band_hz``, ``n_peaks_requested``
    and ``coherence_floor`` are the band searched [Hz], the number of peaks asked for and
    the coherence below which a peak was ignored [-] (for the notes of
    :func:`flexarm.compare.compare_identification`).
    """

    estimate: FRFEstimate
    peaks: list[Peak]
    fits: list[ModalFitResult]
    source: str | None = None
    elbow_angle_deg: float | None = None
    input_name: str = "voltage_v"
    output_name: str = "tip_accel_m_s2"
    notes: tuple[str, ...] = ()
    spectrum: RecordSpectrum | None = field(default=None, repr=False)
    band_hz: tuple[float, float] | None = None
    n_peaks_requested: int | None = None
    coherence_floor: float | None = None

    def to_dict(self) -> dict[str, object]:
        """The JSON layout of ``flexarm identify --format json``.

        A number that is not finite (an FRF magnitude beyond the float range, an interval
        that could not be formed) is given as None (JSON null), and a note says which.
        """
        bad: list[str] = []
        clean = finite_or_none(self._raw_dict(), bad)
        notes = list(self.notes)
        if bad:
            notes.append(f"not a finite number, given as null: {', '.join(bad)}")
        clean["notes"] = notes
        return clean

    def _raw_dict(self) -> dict[str, object]:
        est = self.estimate
        return {
            "source": self.source,
            "estimator": est.estimator,
            "sample_rate_hz": est.sample_rate_hz,
            "requested_resolution_hz": est.requested_resolution_hz,
            "resolution_hz": est.resolution_hz,
            "nperseg": est.nperseg,
            "n_segments": est.n_segments,
            "elbow_angle_deg": self.elbow_angle_deg,
            "peaks": [{"frequency_hz": p.frequency_hz, "magnitude": p.magnitude,
                       "coherence": p.coherence, "uncertainty_hz": p.uncertainty_hz,
                       "picked_on": p.picked_on}
                      for p in self.peaks],
            "fit": [{"frequency_hz": f.frequency_hz, "damping_ratio": f.damping_ratio,
                     "ci95_hz": list(f.ci95_hz), "ci95_damping": list(f.ci95_damping),
                     "ci_method": f.ci_method, "band_hz": list(f.band_hz),
                     "fit_resolution_hz": f.resolution_hz} for f in self.fits],
        }


def identify_log(log, *, resolution_hz: float = RESOLUTIONS_HZ[0], n_peaks: int = 3,
                 band: tuple[float, float] | None = None,
                 exclude: Sequence[tuple[float, float]] = (), estimator: str = "H1",
                 window: str = "hann", overlap: float = 0.5,
                 min_coherence: float | None = None,
                 prominence: float = 0.02, fit: bool = True, ci: str = "covariance",
                 select: str | None = None, flank: bool = True) -> Identification:
    """H1/H2 estimate, peak picking and modal fit of a :class:`flexarm.logs.Log`.

    Parameters
    ----------
    log : flexarm.logs.Log
        The record (input ``voltage_v``, output ``tip_accel_m_s2``).
    resolution_hz : float, optional
        Requested bin width of the estimate the peaks are read from [Hz] (0.049 and 0.098 in
        [1]_). The fit does not depend on it beyond its starting points: it uses the whole
        record (bin ``1/T``).
    n_peaks : int, optional
        Number of resonances: without a band the lowest in frequency, with one the most
        prominent in it (see ``select``).
    band, exclude, min_coherence, prominence, select, flank
        See :func:`pick_peaks`; ``band`` and ``exclude`` restrict the fit too.
    estimator, window, overlap
        See :func:`frf_estimate`.
    fit : bool, optional
        Run :func:`fit_modes` (True) or only pick peaks.
    ci : {"covariance"}, optional
        Interval method of :func:`fit_modes` (kept for callers of earlier versions, which
        also offered a Welch-segment jackknife; see docs/identification.md).

    Returns
    -------
    Identification
        With fewer peaks (and fits) than ``n_peaks`` when fewer qualify; ``notes`` says so.
    """
    if ci != "covariance":
        raise IdentificationError(f"ci {ci!r} is not 'covariance'")
    estimate = frf_estimate(log.voltage_v, log.tip_accel_m_s2, log.sample_rate_hz,
                            resolution_hz=resolution_hz, window=window, overlap=overlap,
                            estimator=estimator)
    peaks = pick_peaks(estimate, n_peaks, band=band, exclude=exclude,
                       min_coherence=min_coherence, prominence=prominence, select=select,
                       flank=flank)
    notes = []
    lo, hi = default_band(estimate) if band is None else band
    level = (zero_coherence_level(estimate.n_segments) if min_coherence is None
             else min_coherence)
    if len(peaks) < n_peaks:
        notes.append(f"found {len(peaks)} of {plural(n_peaks, 'peak')} in "
                     f"{lo:.4g}-{hi:.4g} Hz with prominence >= {prominence:g} decades and "
                     f"coherence >= {level:.3g} ({plural(estimate.n_segments, 'segment')} "
                     "averaged)")
    spectrum, fits = None, []
    if fit and peaks:
        spectrum = record_spectrum(log.voltage_v, log.tip_accel_m_s2, log.sample_rate_hz)
        fits = fit_modes(spectrum, peaks, band=band, exclude=exclude)
    return Identification(estimate=estimate, peaks=peaks, fits=fits,
                          source=None if log.source is None else str(log.source),
                          elbow_angle_deg=log.elbow_angle_deg, input_name=log.input_name,
                          output_name=log.output_name, notes=tuple(notes),
                          spectrum=spectrum, band_hz=(lo, hi), n_peaks_requested=n_peaks,
                          coherence_floor=level)
