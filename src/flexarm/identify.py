"""Identification of resonances from a log: H1/H2 estimate, peak picking, modal fit.

The virtual experiment of [1]_ (section 4.2) reads the first resonances of the voltage-to-tip-
acceleration FRF off an H1 estimate at 0.049 or 0.098 Hz resolution. This module does that
(:func:`frf_estimate`, :func:`pick_peaks`) and adds a sub-bin estimate of each resonance's
natural frequency and damping ratio with a 95% confidence interval (:func:`fit_modes`).

Notes
-----
H1 and H2 are built on ``scipy.signal.csd`` / ``welch`` with the convention
``csd(x, y) = E[conj(X) Y]``:

.. math:: H_1 = S_{uy} / S_{uu}, \\qquad H_2 = S_{yy} / S_{yu} = S_{yy} / \\overline{S_{uy}}.

The modal fit is a leakage-aware rational-fraction least-squares fit. For stationary input the
expected Welch cross spectrum is the true one convolved with the spectral window
:math:`|W(f)|^2` of the segment window, so the fitted model is

.. math:: \\hat H_1(f_k) = \\sum_j K_j \\, H(f_k - \\nu_j), \\quad
          H(f) = \\sum_m \\Big(\\frac{r_m}{s - p_m} + \\frac{\\bar r_m}{s - \\bar p_m}\\Big)
          + c_0 + c_1 s, \\quad s = 2\\pi i f,

with :math:`K` the normalised window kernel, :math:`p_m = \\omega_m(-\\zeta_m +
i\\sqrt{1-\\zeta_m^2})`. The residues and residual terms are linear and solved inside each
step (variable projection); the natural frequencies and damping ratios are fitted by
``scipy.optimize.least_squares`` with weights :math:`\\gamma^2/((1-\\gamma^2)|H_1|^2)` (the
inverse variance of H1). The 95% intervals come from the fit's covariance (or, on request,
a delete-one-block jackknife over contiguous blocks of Welch segments). See
docs/identification.md for the choice and the measured coverage.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", Journal of Sound and Vibration 222(2),
   191-207, 1999. https://doi.org/10.1006/jsvi.1998.2020
.. [2] J. S. Bendat and A. G. Piersol, Random Data, 4th ed., Wiley, 2010, ch. 9 (random errors
   of frequency response estimates).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, signal, stats

from flexarm.errors import IdentificationError

__all__ = [
    "FRFEstimate",
    "Identification",
    "ModalFitResult",
    "Peak",
    "fit_modes",
    "frf_estimate",
    "identify_log",
    "pick_peaks",
]

_ESTIMATORS = ("H1", "H2")
_KERNEL_OVERSAMPLING = 8  # kernel points per frequency bin
_KERNEL_HALF_WIDTH_BINS = 4  # Hann |W|^2 beyond 4 bins is below 1e-6 of its peak


@dataclass(frozen=True, eq=False)
class FRFEstimate:
    """A Welch-averaged FRF estimate.

    Attributes
    ----------
    freq : ndarray
        Frequencies [Hz], 0 to Nyquist, spacing ``resolution_hz``.
    frf : ndarray of complex
        H1 or H2 [output unit / input unit].
    coherence : ndarray
        Ordinary coherence :math:`\\gamma^2` [-].
    resolution_hz : float
        Bin width actually used, ``fs / nperseg`` [Hz].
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
        Auto spectral densities of input and output [unit²/Hz].
    suy : ndarray of complex
        Cross spectral density ``csd(u, y)`` [unit·unit/Hz].
    block_spectra : ndarray, shape (n_blocks, 3, n_freq), complex
        ``suu, syy, suy`` averaged over contiguous blocks of segments, for the jackknife; each
        row weighted by ``block_counts``.
    block_counts : ndarray of int
        Segments per block.
    """

    freq: np.ndarray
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
    block_spectra: np.ndarray = field(repr=False)
    block_counts: np.ndarray = field(repr=False)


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
        Prominence of :math:`\\log_{10}|H|` [decades].
    """

    frequency_hz: float
    magnitude: float
    coherence: float
    uncertainty_hz: float
    index: int
    prominence: float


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
        Residue of the pole with positive imaginary part [output unit·rad/s / input unit].
    peak_frequency_hz : float
        Frequency of the peak the fit started from [Hz].
    ci_method : str
        ``"covariance"`` or ``"jackknife"`` (over blocks of Welch segments).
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
        True (default, the paper's convention): the power of two nearest ``fs / df`` on a
        log scale, so 100 Hz with 0.049 Hz gives 2048 points (0.0488 Hz) and 0.098 Hz gives
        1024 (0.0977 Hz). False: ``round(fs / df)`` (2041 points, 0.04900 Hz).

    Returns
    -------
    int
        ``nperseg``; the resolution used is ``sample_rate_hz / nperseg`` [Hz].
    """
    if not (math.isfinite(resolution_hz) and resolution_hz > 0):
        raise IdentificationError(f"resolution {resolution_hz!r} Hz is not a positive number")
    points = sample_rate_hz / resolution_hz
    if power_of_two:
        return 2 ** max(1, round(math.log2(points)))
    return max(2, round(points))


def frf_estimate(u, y, fs: float, *, resolution_hz: float | None = None,
                 nperseg: int | None = None, window: str = "hann", overlap: float = 0.5,
                 estimator: str = "H1", detrend: str | bool = "record",
                 n_blocks: int = 10) -> FRFEstimate:
    """Welch estimate of the FRF from input ``u`` to output ``y``.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input [V] and output [m/s²] samples.
    fs : float
        Sample rate [Hz].
    resolution_hz : float, optional
        Requested bin width [Hz]; ``nperseg`` is the nearest power of two to
        ``fs / resolution_hz`` (see :func:`nperseg_for_resolution`); pass ``nperseg`` for any
        other length.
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
    n_blocks : int, optional
        Contiguous blocks of segments kept for the jackknife interval of :func:`fit_modes`.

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
    if not (math.isfinite(fs) and fs > 0):
        raise IdentificationError(f"sample rate {fs!r} Hz is not a positive number")
    if not 0 <= overlap < 1:
        raise IdentificationError(f"overlap {overlap!r} is not in [0, 1)")
    if resolution_hz is not None and nperseg is not None:
        raise IdentificationError("give resolution_hz or nperseg, not both")
    if nperseg is None:
        nperseg = 2048 if resolution_hz is None else nperseg_for_resolution(fs, resolution_hz)
    noverlap = round(overlap * nperseg)
    step = nperseg - noverlap
    n_segments = 0 if u.size < nperseg else (u.size - nperseg) // step + 1
    if n_segments < 2:
        raise IdentificationError(
            f"record of {u.size} samples ({u.size / fs:.6g} s) is too short for two segments "
            f"of {nperseg} samples ({nperseg / fs:.6g} s, resolution {fs / nperseg:.6g} Hz, "
            f"overlap {noverlap}); need at least {nperseg + step} samples")
    try:
        signal.get_window(window, 8)
    except ValueError as exc:
        raise IdentificationError(f"window {window!r}: {exc}") from None
    if detrend not in ("record", "constant", False):
        raise IdentificationError(f"detrend {detrend!r} is not one of 'record', 'constant', "
                                  "False")
    if detrend == "record":
        u, y = u - u.mean(), y - y.mean()
    scipy_detrend = "constant" if detrend == "constant" else False
    kwargs = dict(fs=fs, window=window, nperseg=nperseg, noverlap=noverlap,
                  detrend=scipy_detrend)
    freq, suu = signal.welch(u, **kwargs)
    _, syy = signal.welch(y, **kwargs)
    _, suy = signal.csd(u, y, **kwargs)
    with np.errstate(divide="ignore", invalid="ignore"):
        frf = suy / suu if estimator == "H1" else syy / np.conj(suy)
        coherence = np.abs(suy) ** 2 / (suu * syy)
    blocks, counts = _block_spectra(u, y, fs, window, nperseg, step, n_segments, n_blocks,
                                    scipy_detrend == "constant")
    return FRFEstimate(freq=freq, frf=frf, coherence=coherence, resolution_hz=fs / nperseg,
                       requested_resolution_hz=resolution_hz, n_segments=n_segments,
                       estimator=estimator, nperseg=nperseg, noverlap=noverlap,
                       sample_rate_hz=float(fs), window=window, detrend=detrend,
                       suu=suu, syy=syy, suy=suy,
                       block_spectra=blocks, block_counts=counts)


def _block_spectra(u, y, fs, window, nperseg, step, n_segments, n_blocks, segment_mean):
    """Spectra averaged over contiguous blocks of segments (same scaling as scipy's welch)."""
    win = signal.get_window(window, nperseg)
    scale = 1.0 / (fs * np.sum(win**2))
    n_blocks = max(1, min(n_blocks, n_segments))
    edges = np.linspace(0, n_segments, n_blocks + 1).round().astype(int)
    n_freq = nperseg // 2 + 1
    blocks = np.empty((n_blocks, 3, n_freq), dtype=complex)
    for b in range(n_blocks):
        starts = np.arange(edges[b], edges[b + 1]) * step
        idx = starts[:, None] + np.arange(nperseg)
        su, sy = u[idx], y[idx]
        if segment_mean:
            su = su - su.mean(axis=1, keepdims=True)
            sy = sy - sy.mean(axis=1, keepdims=True)
        su, sy = su * win, sy * win
        fu, fy = np.fft.rfft(su, axis=1), np.fft.rfft(sy, axis=1)
        one_sided = np.full(n_freq, 2.0)
        one_sided[0] = 1.0
        if nperseg % 2 == 0:
            one_sided[-1] = 1.0
        blocks[b, 0] = np.mean(np.abs(fu) ** 2, axis=0) * scale * one_sided
        blocks[b, 1] = np.mean(np.abs(fy) ** 2, axis=0) * scale * one_sided
        blocks[b, 2] = np.mean(np.conj(fu) * fy, axis=0) * scale * one_sided
    return blocks, np.diff(edges)


def _in_intervals(freq: np.ndarray, intervals: Sequence[tuple[float, float]]) -> np.ndarray:
    mask = np.zeros(freq.shape, dtype=bool)
    for lo, hi in intervals:
        mask |= (freq >= lo) & (freq <= hi)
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


def pick_peaks(estimate: FRFEstimate, n_peaks: int, *,
               band: tuple[float, float] | None = None,
               exclude: Sequence[tuple[float, float]] = (), min_coherence: float = 0.3,
               prominence: float = 0.02) -> list[Peak]:
    """The ``n_peaks`` most prominent local maxima of :math:`|H|`, in order of frequency.

    Parameters
    ----------
    estimate : FRFEstimate
        The FRF estimate.
    n_peaks : int
        Number of peaks wanted.
    band : (float, float), optional
        Frequency interval searched [Hz]; default from the second bin to Nyquist.
    exclude : sequence of (float, float), optional
        Frequency intervals ignored [Hz] (mains, known disturbances).
    min_coherence : float, optional
        Peaks where the coherence is lower are ignored [-].
    prominence : float, optional
        Least prominence of :math:`\\log_{10}|H|` [decades] (0.02 is 5%).

    Returns
    -------
    list of Peak

    Raises
    ------
    IdentificationError
        Fewer than ``n_peaks`` peaks qualify.
    """
    if n_peaks < 1:
        raise IdentificationError(f"n_peaks {n_peaks!r} must be at least 1")
    _check_intervals(band, exclude)
    freq = estimate.freq
    log_mag = np.log10(np.abs(estimate.frf))
    usable = np.isfinite(log_mag) & (np.arange(freq.size) >= 1)
    if band is not None:
        usable &= (freq >= band[0]) & (freq <= band[1])
    usable &= ~_in_intervals(freq, exclude)
    # Peaks are local maxima of |H| itself; the band and exclusions only discard some, so
    # that the edge of an excluded interval is never mistaken for a peak.
    values = np.where(np.isfinite(log_mag), log_mag, np.nanmin(log_mag[np.isfinite(log_mag)]))
    index, props = signal.find_peaks(values, prominence=prominence)
    keep = usable[index] & (estimate.coherence[index] >= min_coherence)
    index, prom = index[keep], props["prominences"][keep]
    if index.size < n_peaks:
        found = ", ".join(f"{freq[i]:.4g} Hz" for i in index) or "none"
        where = f" in {band[0]:g}-{band[1]:g} Hz" if band is not None else ""
        raise IdentificationError(
            f"found {index.size} peak(s){where} with prominence >= {prominence:g} decades and "
            f"coherence >= {min_coherence:g} ({found}), {n_peaks} wanted")
    best = np.sort(index[np.argsort(prom)[::-1][:n_peaks]])
    prom_of = dict(zip(index.tolist(), prom.tolist(), strict=True))
    return [Peak(frequency_hz=float(freq[i]), magnitude=float(abs(estimate.frf[i])),
                 coherence=float(estimate.coherence[i]),
                 uncertainty_hz=estimate.resolution_hz, index=int(i),
                 prominence=float(prom_of[int(i)])) for i in best]


# --- modal fit ------------------------------------------------------------------------------

class _Model:
    """The leakage-smoothed pole-residue model on the bins ``select`` of a uniform grid.

    :math:`H` is evaluated on a grid ``_KERNEL_OVERSAMPLING`` times finer than the bins and
    convolved with the spectral window :math:`|W(f)|^2` of the segment window; without
    leakage the kernel is a single point.
    """

    def __init__(self, estimate: FRFEstimate, mask: np.ndarray, leakage: bool):
        index = np.flatnonzero(mask)
        first, last = index[0], index[-1]
        self.select = index - first
        df = estimate.resolution_hz
        if leakage:
            win = signal.get_window(estimate.window, estimate.nperseg)
            self.oversampling = _KERNEL_OVERSAMPLING
            half = _KERNEL_HALF_WIDTH_BINS * self.oversampling
            n_fft = estimate.nperseg * self.oversampling
            power = np.abs(np.fft.fft(win, n_fft)) ** 2
            kernel = power[np.arange(-half, half + 1) % n_fft]
            self.kernel = kernel / kernel.sum()
        else:
            self.oversampling, half, self.kernel = 1, 0, np.ones(1)
        step = df / self.oversampling
        n_fine = (last - first) * self.oversampling + 2 * half + 1
        fine = estimate.freq[first] + (np.arange(n_fine) - half) * step
        self.s_fine = 2j * np.pi * fine
        self.s_bins = 2j * np.pi * estimate.freq[index]

    def _smooth(self, values: np.ndarray) -> np.ndarray:
        # Real and imaginary parts separately: np.convolve of complex with real is fine too.
        out = np.convolve(values, self.kernel[::-1], mode="valid")
        return out[:: self.oversampling][self.select]

    def basis(self, poles: np.ndarray) -> np.ndarray:
        """Columns linear in (Re r_m, Im r_m) per mode, then c_0 and c_1 (residual terms)."""
        cols = []
        for p in poles:
            a = 1.0 / (self.s_fine - p)
            b = 1.0 / (self.s_fine - np.conj(p))
            # r/(s-p) + conj(r)/(s-conj p) = Re r (a + b) + Im r i (a - b)
            cols.append(self._smooth(a + b))
            cols.append(self._smooth(1j * (a - b)))
        cols.append(np.ones(self.s_bins.size, dtype=complex))
        cols.append(self._smooth(self.s_fine))
        return np.stack(cols, axis=1)


def _poles(theta):
    n = theta.size // 2
    f_n = theta[:n]
    zeta = 1.0 / (1.0 + np.exp(-theta[n:]))  # logistic: 0 < zeta < 1
    omega = 2 * np.pi * f_n
    return omega * (-zeta + 1j * np.sqrt(1 - zeta**2)), f_n, zeta


def _solve_linear(theta, model, h, sqrt_w):
    poles, _, _ = _poles(theta)
    basis = model.basis(poles) * sqrt_w[:, None]
    a = np.concatenate([basis.real, basis.imag])
    b = np.concatenate([(h * sqrt_w).real, (h * sqrt_w).imag])
    coef, *_ = np.linalg.lstsq(a, b, rcond=None)
    return coef, a @ coef - b


def _fit_once(theta0, model, h, sqrt_w, lower, upper):
    def residual(theta):
        return _solve_linear(theta, model, h, sqrt_w)[1]

    # A well-posed fit converges in 5-30 evaluations; 200 bounds the time on poor data.
    return optimize.least_squares(residual, theta0, bounds=(lower, upper), x_scale="jac",
                                  method="trf", max_nfev=200)


def _weights(h, coherence, max_coherence=0.9999):
    """Inverse variance of H1 up to a constant: gamma²/((1-gamma²)|H|²) [2]_ (eq. 9.73)."""
    gamma2 = np.clip(coherence, 1e-6, max_coherence)
    return gamma2 / ((1 - gamma2) * np.abs(h) ** 2)


def _fit_band(estimate, peaks, band, exclude):
    freq = estimate.freq
    f_peaks = np.array([p.frequency_hz for p in peaks])
    # Per-segment mean removal biases bin 1 (the Hann window spreads DC over +-1 bin).
    first_bin = 2 if estimate.detrend == "constant" else 1
    lo = max(first_bin * estimate.resolution_hz, 0.5 * f_peaks.min())
    hi = min(freq[-1] - 2 * estimate.resolution_hz, 1.5 * f_peaks.max())
    mask = (freq >= lo) & (freq <= hi) & np.isfinite(estimate.frf)
    if band is not None:
        mask &= (freq >= band[0]) & (freq <= band[1])
    mask &= ~_in_intervals(freq, exclude)
    return mask


def _initial_damping(estimate, peak):
    """Half-power bandwidth estimate of the damping ratio, clipped to [0.002, 0.6]."""
    mag = np.abs(estimate.frf)
    i, level = peak.index, mag[peak.index] / math.sqrt(2)
    left = i
    while left > 1 and mag[left] > level:
        left -= 1
    right = i
    while right < mag.size - 1 and mag[right] > level:
        right += 1
    width = (right - left) * estimate.resolution_hz
    return float(np.clip(width / (2 * peak.frequency_hz), 0.002, 0.6))


def fit_modes(estimate: FRFEstimate, peaks: Sequence[Peak], *,
              band: tuple[float, float] | None = None,
              exclude: Sequence[tuple[float, float]] = (),
              leakage: bool = True, ci: str = "covariance") -> list[ModalFitResult]:
    """Natural frequency and damping ratio of each picked resonance, with 95% intervals.

    All peaks are fitted together with the leakage-aware pole-residue model of the module
    notes over the band from half the lowest to 1.5 times the highest peak frequency.

    Parameters
    ----------
    estimate : FRFEstimate
        The FRF estimate (its block spectra give the jackknife interval).
    peaks : sequence of Peak
        Starting points, one per mode.
    band : (float, float), optional
        Restrict the fit to this frequency interval [Hz].
    exclude : sequence of (float, float), optional
        Frequency intervals left out of the fit [Hz].
    leakage : bool, optional
        Model the Welch window's leakage (True) or fit the raw rational fraction (False, for
        comparison; biased damping when the half-power bandwidth is below a few bins).
    ci : {"covariance", "jackknife"}, optional
        95% intervals from the Gauss-Newton covariance of the fit, scaled by the residual
        variance (default; measured coverage 90-100% on the test system), or from a
        delete-one-block jackknife over the estimate's blocks of Welch segments (85-100%,
        five times slower).

    Returns
    -------
    list of ModalFitResult
        In the order of ``peaks``.

    Raises
    ------
    IdentificationError
        No peaks, too few frequency points for the model.
    """
    if not peaks:
        raise IdentificationError("no peaks to fit")
    if ci not in ("covariance", "jackknife"):
        raise IdentificationError(f"ci {ci!r} is not one of 'covariance', 'jackknife'")
    _check_intervals(band, exclude)
    mask = _fit_band(estimate, peaks, band, exclude)
    n_modes = len(peaks)
    n_linear = 2 * n_modes + 2
    if 2 * mask.sum() < n_linear + 2 * n_modes + 4:
        raise IdentificationError(
            f"{mask.sum()} frequency points in the fit band, too few for {n_modes} mode(s)")
    model = _Model(estimate, mask, leakage)
    f0 = np.array([p.frequency_hz for p in peaks])
    z0 = np.array([_initial_damping(estimate, p) for p in peaks])
    theta0 = np.concatenate([f0, np.log(z0 / (1 - z0))])
    # Each natural frequency stays within 30% + 3 bins of its peak (a heavily damped
    # acceleration peak lies above f_n by 1/sqrt(1 - 2 zeta^2)) and between the midpoints to
    # the neighbouring peaks, so that modes cannot swap.
    reach = 0.3 * f0 + 3 * estimate.resolution_hz
    mid = 0.5 * (f0[1:] + f0[:-1])
    f_lo = np.maximum(f0 - reach, np.concatenate([[0.5 * estimate.resolution_hz], mid]))
    f_hi = np.minimum(f0 + reach, np.concatenate([mid, [estimate.freq[-1]]]))
    lower = np.concatenate([f_lo, np.full(n_modes, -9.0)])  # zeta > 1.2e-4
    upper = np.concatenate([f_hi, np.full(n_modes, 3.0)])  # zeta < 0.95
    theta0 = np.clip(theta0, lower + 1e-9, upper - 1e-9)

    def fit(h, coherence, start):
        sqrt_w = np.sqrt(_weights(h, coherence))
        return _fit_once(start, model, h, sqrt_w, lower, upper)

    full = fit(estimate.frf[mask], estimate.coherence[mask], theta0)
    _, f_n, zeta = _poles(full.x)
    coef, _ = _solve_linear(full.x, model, estimate.frf[mask],
                            np.sqrt(_weights(estimate.frf[mask], estimate.coherence[mask])))
    method = None
    if ci == "jackknife":
        std_f, std_z, method, t95 = _jackknife(estimate, mask, fit, full.x)
    if method is None:
        std_f, std_z = _covariance_std(full, zeta, n_modes, n_linear)
        method, t95 = "covariance", float(stats.norm.ppf(0.975))
    results = []
    for m, peak in enumerate(peaks):
        results.append(ModalFitResult(
            frequency_hz=float(f_n[m]), damping_ratio=float(zeta[m]),
            ci95_hz=(float(f_n[m] - t95 * std_f[m]), float(f_n[m] + t95 * std_f[m])),
            ci95_damping=(float(max(0.0, zeta[m] - t95 * std_z[m])),
                          float(zeta[m] + t95 * std_z[m])),
            std_hz=float(std_f[m]), std_damping=float(std_z[m]),
            residue=complex(coef[2 * m], coef[2 * m + 1]),
            peak_frequency_hz=peak.frequency_hz, ci_method=method))
    return results


def _jackknife(estimate, mask, fit, theta):
    """Delete-one-block jackknife standard errors of f_n and zeta, and the t quantile."""
    blocks, counts = estimate.block_spectra, estimate.block_counts
    n_blocks = counts.size
    if n_blocks < 3:
        return None, None, None, None
    total = np.tensordot(counts, blocks, axes=(0, 0))
    f_all, z_all = [], []
    for b in range(n_blocks):
        suu, syy, suy = (total - counts[b] * blocks[b])[:, mask]
        suu, syy = suu.real, syy.real
        h = suy / suu if estimate.estimator == "H1" else syy / np.conj(suy)
        coherence = np.abs(suy) ** 2 / (suu * syy)
        result = fit(h, coherence, theta)
        _, f_n, zeta = _poles(result.x)
        f_all.append(f_n)
        z_all.append(zeta)
    f_all, z_all = np.array(f_all), np.array(z_all)
    factor = (n_blocks - 1) / n_blocks
    std_f = np.sqrt(factor * np.sum((f_all - f_all.mean(axis=0)) ** 2, axis=0))
    std_z = np.sqrt(factor * np.sum((z_all - z_all.mean(axis=0)) ** 2, axis=0))
    return std_f, std_z, "jackknife", float(stats.t.ppf(0.975, n_blocks - 1))


def _covariance_std(result, zeta, n_modes, n_linear):
    """Standard errors from the Gauss-Newton covariance s² (JᵀJ)⁻¹ of the final fit."""
    jac = result.jac
    dof = max(1, jac.shape[0] - jac.shape[1] - n_linear)
    s2 = 2 * result.cost / dof
    cov = s2 * np.linalg.pinv(jac.T @ jac)
    std = np.sqrt(np.diag(cov))
    return std[:n_modes], std[n_modes:] * zeta * (1 - zeta)  # d zeta / d theta (logistic)


# --- one call from a log --------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Identification:
    """The result of :func:`identify_log`: the estimate, the picked peaks and the fits."""

    estimate: FRFEstimate
    peaks: list[Peak]
    fits: list[ModalFitResult]
    source: str | None = None
    elbow_angle_deg: float | None = None
    input_name: str = "voltage_v"
    output_name: str = "tip_accel_m_s2"

    def to_dict(self) -> dict[str, object]:
        """The JSON layout of ``flexarm identify --format json``."""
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
                       "coherence": p.coherence, "uncertainty_hz": p.uncertainty_hz}
                      for p in self.peaks],
            "fit": [{"frequency_hz": f.frequency_hz, "damping_ratio": f.damping_ratio,
                     "ci95_hz": list(f.ci95_hz), "ci95_damping": list(f.ci95_damping),
                     "ci_method": f.ci_method} for f in self.fits],
        }


def identify_log(log, *, resolution_hz: float = 0.049, n_peaks: int = 3,
                 band: tuple[float, float] | None = None,
                 exclude: Sequence[tuple[float, float]] = (), estimator: str = "H1",
                 window: str = "hann", overlap: float = 0.5, min_coherence: float = 0.3,
                 prominence: float = 0.02, fit: bool = True,
                 ci: str = "covariance") -> Identification:
    """H1/H2 estimate, peak picking and modal fit of a :class:`flexarm.logs.Log`.

    Parameters
    ----------
    log : flexarm.logs.Log
        The record (input ``voltage_v``, output ``tip_accel_m_s2``).
    resolution_hz : float, optional
        Requested bin width [Hz] (0.049 and 0.098 in [1]_).
    n_peaks : int, optional
        Number of resonances.
    band, exclude, min_coherence, prominence
        See :func:`pick_peaks`.
    estimator, window, overlap
        See :func:`frf_estimate`.
    fit : bool, optional
        Run :func:`fit_modes` (True) or only pick peaks.
    ci : {"covariance", "jackknife"}, optional
        Interval method of :func:`fit_modes`.

    Returns
    -------
    Identification
    """
    estimate = frf_estimate(log.voltage_v, log.tip_accel_m_s2, log.sample_rate_hz,
                            resolution_hz=resolution_hz, window=window, overlap=overlap,
                            estimator=estimator)
    peaks = pick_peaks(estimate, n_peaks, band=band, exclude=exclude,
                       min_coherence=min_coherence, prominence=prominence)
    fits = fit_modes(estimate, peaks, band=band, exclude=exclude, ci=ci) if fit else []
    return Identification(estimate=estimate, peaks=peaks, fits=fits,
                          source=None if log.source is None else str(log.source),
                          elbow_angle_deg=log.elbow_angle_deg, input_name=log.input_name,
                          output_name=log.output_name)
