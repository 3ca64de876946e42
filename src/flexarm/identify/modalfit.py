"""The whole-record modal fit: natural frequency, damping ratio and residue with 95% intervals.

A sub-bin estimate of each resonance's natural frequency and damping ratio with a 95%
confidence interval (:func:`fit_modes`), fitted to the DFT of the whole record
(:func:`flexarm.identify.record_spectrum`), not to the Welch estimate.

Notes
-----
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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError
from flexarm.identify.peaks import Peak, _maxima
from flexarm.identify.spectra import RecordSpectrum, _check_intervals, _in_intervals

optimize = lazy_module("scipy.optimize")
stats = lazy_module("scipy.stats")
pd = lazy_module("pandas")

__all__ = ["ModalFitResult", "fit_modes", "lowest_fit_frequency_hz"]

# Modal fit (measured on the Table 2 logs, docs/identification.md section 4):
_INPUT_POLY_TERMS = 6  # a_0 .. a_5: out-of-band modes in G
_TRANSIENT_POLY_TERMS = 4  # b_0 .. b_3: out-of-band modes in the transient term
_BAND_HALF_POWER_WIDTHS = 8.0  # fit band f_n +- 8 zeta f_n (8 half-power half-widths) ...
_BAND_MIN_BINS = 20  # ... but at least +-20 record bins ...
_BAND_MAX_FRACTION = 0.9  # ... and at most +-0.9 f_n (heavily damped modes)
_START_PROMINENCE = 0.02  # decades, of the 5-bin-averaged record H1
_START_DAMPING = (0.002, 0.006, 0.02, 0.06, 0.2)  # grid of starting damping ratios
_FIT_TOL = 1e-13  # least_squares ftol, xtol, gtol (on the normalised record)
_POLISH_NFEV = 6  # evaluations of the polishing least_squares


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
    frequency_std_hz, damping_ratio_std : float
        Standard errors of ``frequency_hz`` [Hz] and ``damping_ratio`` [-]; NaN where no
        interval could be formed (``at_bound``).
    residue : complex
        Residue :math:`r_m` of the pole with positive imaginary part
        [output unit·rad/s / input unit].
    peak_frequency_hz : float
        Frequency of the peak the fit started from [Hz].
    ci_method : str
        ``"covariance"`` (see :func:`fit_modes`), or ``"none: the fit ended on a bound"``.
    at_bound : str or None
        What of the fit ended on a bound of its search (``"damping ratio at the lower bound
        of the search, 0.0001234"``): the fit found no minimum there, so its intervals and
        standard errors are NaN (no interval); None for a fit that converged inside.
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
    frequency_std_hz: float
    damping_ratio_std: float
    residue: complex
    peak_frequency_hz: float
    ci_method: str
    band_hz: tuple[float, float] = (math.nan, math.nan)
    n_bins: int = 0
    resolution_hz: float = math.nan
    at_bound: str | None = None

    @property
    def pole(self) -> complex:
        r"""The continuous pole :math:`p = 2\pi f_n (-\zeta + i\sqrt{1-\zeta^2})` with
        positive imaginary part [rad/s] (named as :attr:`flexarm.poles.Poles.poles` and the
        stabilisation diagram's selected poles)."""
        omega = 2 * math.pi * self.frequency_hz
        zeta = self.damping_ratio
        return complex(omega * -zeta, omega * math.sqrt(max(0.0, 1.0 - zeta**2)))

    @property
    def damped_frequency_hz(self) -> float:
        """Damped natural frequency :math:`f\\sqrt{1-\\zeta^2}` [Hz]."""
        return self.frequency_hz * math.sqrt(max(0.0, 1.0 - self.damping_ratio**2))

    def to_dataframe(self) -> pd.DataFrame:
        """The fit as a one-row table, intervals as ``*_low``/``*_high`` columns.

        Examples
        --------
        >>> fit = ModalFitResult(2.0, 0.01, (1.99, 2.01), (0.008, 0.012), 0.005, 0.001, 1j,
        ...                      2.0, "covariance")
        >>> fit.to_dataframe()[["frequency_hz", "ci95_low_hz"]].to_numpy().tolist()
        [[2.0, 1.99]]
        """
        return pd.DataFrame([{
            "frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
            "ci95_low_hz": self.ci95_hz[0], "ci95_high_hz": self.ci95_hz[1],
            "ci95_damping_low": self.ci95_damping[0], "ci95_damping_high": self.ci95_damping[1],
            "frequency_std_hz": self.frequency_std_hz,
            "damping_ratio_std": self.damping_ratio_std,
            "residue_re": self.residue.real, "residue_im": self.residue.imag,
            "peak_frequency_hz": self.peak_frequency_hz, "ci_method": self.ci_method,
            "band_low_hz": self.band_hz[0], "band_high_hz": self.band_hz[1],
            "n_bins": self.n_bins, "resolution_hz": self.resolution_hz,
            "at_bound": self.at_bound}])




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
    """The record-spectrum bins of one fit band and the linear part of the model there.

    With several records (same length, common channel scales) the frequency response part
    (residues :math:`r_m`, input polynomial) is common to all records and the transient part
    (:math:`t_m`, transient polynomial) is each record's own.
    """

    def __init__(self, spectra: Sequence[RecordSpectrum], select: np.ndarray):
        frequency_hz = spectra[0].frequency_hz[select]
        self.frequency_hz = frequency_hz
        self.s = 2j * np.pi * frequency_hz
        # each record's input DFTs as columns (one per input: a record of two inputs has its
        # frequency response, residues and input polynomial, per input)
        self.u = [_input_columns(sp.input_dft)[select] for sp in spectra]
        self.n_inputs = self.u[0].shape[1]
        centre = 0.5 * (frequency_hz[0] + frequency_hz[-1])
        half = 0.5 * (frequency_hz[-1] - frequency_hz[0])
        x = (frequency_hz - centre) / half
        powers = [x**j for j in range(max(_INPUT_POLY_TERMS, _TRANSIENT_POLY_TERMS))]
        # Complex coefficients: a real column and an imaginary one per power.
        self.input_poly = [np.stack([c for uj in u.T for q in powers[:_INPUT_POLY_TERMS]
                                     for c in (q * uj, 1j * q * uj)], axis=1) for u in self.u]
        self.transient_poly = np.stack([c for q in powers[:_TRANSIENT_POLY_TERMS]
                                        for c in (q + 0j, 1j * q)], axis=1)
        y = np.concatenate([sp.output_dft[select] for sp in spectra])
        self.target = np.concatenate([y.real, y.imag])
        self.n_records = len(spectra)
        # The pole-independent columns (both polynomials), factorised once: a = Q R.
        fixed = self._fixed_columns()
        scale = np.linalg.norm(fixed, axis=0)
        scale[scale == 0] = 1.0
        self._fixed_scale = scale
        try:
            # Stored as rows (columns x bins): einsum contracts fastest over the last axis.
            self._q, self._r = _orthonormal(np.ascontiguousarray((fixed / scale).T))
            self._target_perp = self._project(self.target)
        except np.linalg.LinAlgError:  # degenerate polynomial columns: lstsq throughout
            self._q = None

    def _fixed_columns(self) -> np.ndarray:
        """The input polynomial, then each record's transient polynomial (real columns)."""
        n, k, width = self.s.size, self.n_records, self.transient_poly.shape[1]
        blocks = []
        for i in range(k):
            own = np.zeros((n, k * width), dtype=complex)
            own[:, i * width:(i + 1) * width] = self.transient_poly
            blocks.append(np.concatenate([self.input_poly[i], own], axis=1))
        fixed = np.concatenate(blocks, axis=0)
        return np.concatenate([fixed.real, fixed.imag])

    def _pole_columns(self, poles: np.ndarray) -> np.ndarray:
        """The pole-dependent columns for a batch of pole sets ``poles`` (B, M), as rows:
        shape (B, 2M + 2kM, bins), the input shapes (all records), then each record's
        transient shapes; per mode Re, Im as in :meth:`columns`."""
        n, k = self.s.size, self.n_records
        batch, n_modes = poles.shape
        a = 1.0 / (self.s - poles[..., None])
        b = 1.0 / (self.s - np.conj(poles)[..., None])
        shapes = np.stack([a + b, 1j * (a - b)], axis=2).reshape(batch, 2 * n_modes, n)
        width = 2 * n_modes
        width_in = width * self.n_inputs
        cols = np.zeros((batch, width_in + width * k, k * n), dtype=complex)
        for i, u in enumerate(self.u):
            rows = slice(i * n, (i + 1) * n)
            for j in range(self.n_inputs):
                cols[:, j * width:(j + 1) * width, rows] = shapes * u[:, j]
            cols[:, width_in + width * i:width_in + width * (i + 1), rows] = shapes
        return np.concatenate([cols.real, cols.imag], axis=-1)

    def _project(self, v: np.ndarray) -> np.ndarray:
        """``v`` (..., bins) without its component in the span of the fixed columns; two
        passes ("twice is enough"), so that the result is orthogonal to them to round-off
        even when ``v`` lies nearly in that span."""
        for _ in range(2):
            v = v - np.einsum("im,...i->...m", self._q, np.einsum("im,...m->...i", self._q, v))
        return v

    def _linear_fits(self, poles: np.ndarray):
        """Pole-dependent coefficients (B, nv) and residuals target - model (B, bins) of the
        least-squares fits for a batch of pole sets (B, M), by projection on the fixed
        columns (Frisch-Waugh-Lovell) and CholeskyQR2 of the projected pole columns."""
        v = self._project(self._pole_columns(poles))
        norm = np.sqrt(np.einsum("bcm,bcm->bc", v, v))
        norm[norm == 0] = 1.0
        q, r = _orthonormal(v / norm[..., None])  # (B, nv, bins), (B, nv, nv)
        proj = np.einsum("bcm,m->bc", q, self._target_perp)
        residual = self._target_perp - np.einsum("bcm,bc->bm", q, proj)
        coef = np.linalg.solve(r, proj[..., None])[..., 0] / norm
        return coef, residual

    def columns(self, poles: np.ndarray) -> np.ndarray:
        """Columns with real coefficients: Re r, Im r per mode and the input polynomial
        (common), then per record Re t, Im t per mode and the transient polynomial."""
        shapes = []
        for p in poles:
            a = 1.0 / (self.s - p)
            b = 1.0 / (self.s - np.conj(p))
            # r/(s-p) + conj(r)/(s-conj p) = Re r (a + b) + Im r i (a - b)
            shapes += [a + b, 1j * (a - b)]
        shapes = np.stack(shapes, axis=1)
        transient = np.concatenate([shapes, self.transient_poly], axis=1)
        n, k = self.s.size, self.n_records
        blocks = []
        for i, u in enumerate(self.u):
            own = np.zeros((n, k * transient.shape[1]), dtype=complex)
            own[:, i * transient.shape[1]:(i + 1) * transient.shape[1]] = transient
            blocks.append(np.concatenate([*(shapes * uj[:, None] for uj in u.T),
                                          self.input_poly[i], own], axis=1))
        return np.concatenate(blocks, axis=0)

    def solve(self, poles: np.ndarray):
        """Least-squares linear coefficients for these poles and the residual vector.

        By projection (:meth:`_linear_fits`); plain ``lstsq`` on the whole matrix when a
        factorisation meets (numerically) dependent columns.
        """
        if self._q is not None:
            try:
                var, residual = self._linear_fits(poles[None, :])
            except np.linalg.LinAlgError:
                return self._solve_lstsq(poles)
            var, residual = var[0], residual[0]
            # The fixed columns' coefficients: F c = P_F (target - V d).
            rest = self.target - np.einsum("cm,c->m", self._pole_columns(poles[None, :])[0],
                                           var)
            fixed = np.linalg.solve(self._r, np.einsum("im,m->i", self._q, rest))
            fixed = fixed / self._fixed_scale
            n_modes, k = poles.size, self.n_records
            width = 2 * n_modes
            width_in, n_poly = width * self.n_inputs, 2 * _INPUT_POLY_TERMS * self.n_inputs
            n_trans = 2 * _TRANSIENT_POLY_TERMS
            coef = np.empty(var.size + fixed.size)
            coef[:width_in] = var[:width_in]
            coef[width_in:width_in + n_poly] = fixed[:n_poly]
            for i in range(k):
                base = width_in + n_poly + i * (width + n_trans)
                coef[base:base + width] = var[width_in + width * i:width_in + width * (i + 1)]
                coef[base + width:base + width + n_trans] = fixed[n_poly + i * n_trans:
                                                                  n_poly + (i + 1) * n_trans]
            return coef, -residual
        return self._solve_lstsq(poles)

    def _solve_lstsq(self, poles: np.ndarray):
        cols = self.columns(poles)
        a = np.concatenate([cols.real, cols.imag])
        scale = np.linalg.norm(a, axis=0)
        scale[scale == 0] = 1.0
        coef, *_ = np.linalg.lstsq(a / scale, self.target, rcond=None)
        coef = coef / scale
        return coef, a @ coef - self.target


def _input_columns(dft: np.ndarray) -> np.ndarray:
    """A record's input DFT as columns, shape (n_bins, n_inputs)."""
    return dft[:, None] if dft.ndim == 1 else dft


def _smoothed_frf(spectrum: Sequence[RecordSpectrum], n_avg: int = 5) -> np.ndarray:
    """H1 of the record spectrum averaged over ``n_avg`` neighbouring bins (Daniell); with
    two inputs, the norm over the inputs of the 2-input H1 so averaged."""
    kernel = np.ones(n_avg)
    if spectrum[0].input_dft.ndim == 2:
        def smooth(x):
            return np.apply_along_axis(np.convolve, 0, x, kernel, "same")

        u = [_input_columns(sp.input_dft) for sp in spectrum]
        guu = sum(smooth((np.conj(x)[:, :, None] * x[:, None, :]).reshape(x.shape[0], -1))
                  for x in u).reshape(u[0].shape[0], u[0].shape[1], u[0].shape[1])
        guy = sum(smooth(np.conj(x) * sp.output_dft[:, None])
                  for x, sp in zip(u, spectrum, strict=True))
        regular = np.abs(np.linalg.det(guu)) > 0
        h = np.full(guy.shape, np.nan + 0j)
        h[regular] = np.linalg.solve(guu[regular], guy[regular][..., None])[..., 0]
        return np.linalg.norm(h, axis=1) + 0j
    cross = sum(np.convolve(np.conj(sp.input_dft) * sp.output_dft, kernel, "same")
                for sp in spectrum)
    power = sum(np.convolve(np.abs(sp.input_dft) ** 2, kernel, "same") for sp in spectrum)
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
    frequency_hz, df = spectrum[0].frequency_hz, spectrum[0].resolution_hz
    inside = usable & (frequency_hz >= window[0]) & (frequency_hz <= window[1])
    with np.errstate(divide="ignore"):
        curve = np.log10(np.abs(smooth))
        if peak.omega_power:  # the curve the peak was picked on, |H| / omega^p
            curve = curve - peak.omega_power * np.log10(2 * np.pi * frequency_hz)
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
    grid_f = f_start + df * np.arange(-10, 11)
    grid_zeta = (*_START_DAMPING, zeta_hp)
    costs = _start_costs(band, grid_f, grid_zeta)
    # The first minimum in the order (frequency, then damping) of the former loop.
    i, j = np.unravel_index(int(np.argmin(costs)), costs.shape)
    return float(grid_f[i]), grid_zeta[j]


def _start_costs(band: _Band, grid_f: np.ndarray, grid_zeta: Sequence[float]) -> np.ndarray:
    """Residual sum of squares of the single-mode fit of ``band`` for every pole of the grid
    (rows: ``grid_f``, columns: ``grid_zeta``); the numbers of ``band.solve``, all dampings
    of a frequency in one batch (:meth:`_Band._linear_fits`)."""
    logit = np.array([_logit(z) for z in grid_zeta])
    costs = np.empty((grid_f.size, logit.size))
    for row, f in enumerate(grid_f):
        poles = np.array([_poles(np.array([f, t]))[0] for t in logit])  # (zeta, 1)
        if band._q is None:
            costs[row] = [np.sum(band.solve(p)[1] ** 2) for p in poles]
            continue
        try:
            residual = band._linear_fits(poles)[1]
        except np.linalg.LinAlgError:
            costs[row] = [np.sum(band.solve(p)[1] ** 2) for p in poles]
            continue
        costs[row] = np.einsum("zm,zm->z", residual, residual)
    return costs


def _orthonormal(a: np.ndarray):
    """``q, r`` with ``a = q r``, ``q`` orthonormal columns, ``r`` upper triangular, for
    a few columns stored as rows: ``a`` and ``q`` of shape (..., columns, bins)
    (CholeskyQR2).

    Two passes of a Cholesky factorisation of the Gram matrix: the second restores the
    orthogonality the first loses (error of the pair ~ eps for cond(a) below ~1e7, Yamamoto
    et al. 2015, ETNA 44). Products by ``einsum``, which calls no BLAS: on a busy machine a
    threaded BLAS spends far more waking its threads than computing these small products.
    Raises ``numpy.linalg.LinAlgError`` when ``a`` is too ill-conditioned for that.
    """
    q, r = a, None
    for _ in range(2):
        upper = np.swapaxes(np.linalg.cholesky(np.einsum("...cm,...dm->...cd", q, q)), -1, -2)
        diagonal = np.abs(np.diagonal(upper, axis1=-2, axis2=-1))
        if r is None and np.any(diagonal.min(axis=-1) <= 1e-7 * diagonal.max(axis=-1)):
            raise np.linalg.LinAlgError("columns too close to dependent for CholeskyQR2")
        q = np.einsum("...cd,...cm->...dm", np.linalg.inv(upper), q)
        r = upper if r is None else upper @ r
    return q, r


def _half_width(f_n, zeta, df):
    """Each mode's fit band half-width [Hz] (f_n, zeta scalars or arrays alike)."""
    half = np.clip(_BAND_HALF_POWER_WIDTHS * np.asarray(zeta) * f_n, _BAND_MIN_BINS * df,
                   _BAND_MAX_FRACTION * np.asarray(f_n))
    return float(half) if np.ndim(half) == 0 else half


def _search_intervals(ordered, df: float, f_top: float):
    """Peak frequencies of the starts (sorted) and the interval each fit may search: 30 % of
    the frequency plus 3 peak bins either side, not past the midpoint to a neighbour, above
    half a bin and below ``f_top`` [Hz]."""
    f_peak = np.array([p.frequency_hz for p in ordered])
    reach = 0.3 * f_peak + 3 * np.array([p.resolution_hz for p in ordered])
    mid = 0.5 * (f_peak[1:] + f_peak[:-1])
    lower = np.maximum(f_peak - reach, np.concatenate([[0.5 * df], mid]))
    upper = np.minimum(f_peak + reach, np.concatenate([mid, [f_top]]))
    return f_peak, lower, upper


def _settle(f_n, zeta, df: float, fit_pass) -> list[dict]:
    """The fits of ``fit_pass(f_n, zeta, half)`` (one dict per mode, ``f_n`` and ``zeta``
    among its keys), refitted from their own result until every mode's fitted band
    (:func:`_half_width`) moves by at most 10 %, three passes at most."""
    for _ in range(3):
        half = _half_width(f_n, zeta, df)
        fits = fit_pass(f_n, zeta, half)
        new_f = np.array([fit["f_n"] for fit in fits])
        new_zeta = np.array([fit["zeta"] for fit in fits])
        new_half = _half_width(new_f, new_zeta, df)
        settled = np.all(np.abs(new_half - half) <= 0.1 * half)
        f_n, zeta = new_f, new_zeta
        if settled:
            break
    return fits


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


def _fit_cluster(spectrum, usable, f0, z0, lower, upper, scale: float = 1.0):
    """Joint fit of the modes f0, z0 (arrays) on their merged band (each mode's
    :func:`_half_width` times ``scale``, at least ``_BAND_MIN_BINS`` bins); None if too few
    bins."""
    df = spectrum[0].resolution_hz
    full = _half_width(f0, z0, df)
    half = np.maximum(scale * full, np.minimum(full, _BAND_MIN_BINS * df))
    lo, hi = float(np.min(f0 - half)), float(np.max(f0 + half))
    select = usable & (spectrum[0].frequency_hz >= lo) & (spectrum[0].frequency_hz <= hi)
    n_modes = f0.size
    k = len(spectrum)
    n_linear = _n_linear(n_modes, k, _input_columns(spectrum[0].input_dft).shape[1])
    n_obs = 2 * k * int(select.sum())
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
                residue=coef[0:2 * n_modes:2] + 1j * coef[1:2 * n_modes:2],
                band=(float(band.frequency_hz[0]), float(band.frequency_hz[-1])),
                n_bins=int(select.sum()),
                at_bound=np.array(_at_bounds(result, bounds_lo, bounds_hi, n_modes),
                                  dtype=object))


def _at_bounds(result, lower, upper, n_modes: int) -> list[str | None]:
    """For each mode, what of its fit ended on a bound of the search (None: nothing).

    A least-squares fit stopped by a bound has not found a minimum: its Gauss-Newton
    covariance describes a point the data did not choose, so no interval is formed from it.
    A parameter is on a bound when ``least_squares`` says so (``active_mask``) or it lies
    within 1e-6 (relative, at least 1e-6 absolute) of one.
    """
    x = result.x
    near_lo = (result.active_mask < 0) | (x - lower <= 1e-6 * np.maximum(1.0, np.abs(lower)))
    near_hi = (result.active_mask > 0) | (upper - x <= 1e-6 * np.maximum(1.0, np.abs(upper)))
    found: list[str | None] = []
    for m in range(n_modes):
        parts = []
        for k, what, show in ((m, "natural frequency", lambda v: f"{v:.6g} Hz"),
                              (n_modes + m, "damping ratio",
                               lambda v: f"{1.0 / (1.0 + math.exp(-v)):.4g}")):
            if near_lo[k] or near_hi[k]:
                side = "lower" if near_lo[k] else "upper"
                bound = lower[k] if near_lo[k] else upper[k]
                parts.append(f"{what} at the {side} bound of the search, {show(bound)}")
        found.append("; ".join(parts) or None)
    return found


def _n_linear(n_modes: int, n_records: int, n_inputs: int = 1) -> int:
    """Linear coefficients of a fit of ``n_modes`` modes to ``n_records`` records."""
    return (n_inputs * (2 * n_modes + 2 * _INPUT_POLY_TERMS)
            + n_records * (2 * n_modes + 2 * _TRANSIENT_POLY_TERMS))


def lowest_fit_frequency_hz(record_resolution_hz: float, n_records: int = 1,
                            n_inputs: int = 1) -> float:
    r"""The lowest natural frequency a single-mode fit can be made at [Hz].

    The fit band of a mode at :math:`f_n` reaches at most :math:`0.9 f_n` either side
    (:func:`fit_modes`), so it holds about :math:`1.8 f_n / \Delta f` whole-record bins; the
    fit needs at least as many real equations as unknowns plus 8 (its linear coefficients,
    :math:`f_n`, :math:`\zeta`). Below the frequency returned a peak cannot be fitted.

    Parameters
    ----------
    record_resolution_hz : float
        Bin of the whole-record DFT, ``1/T`` [Hz].
    n_records : int, optional
        Records fitted together (each adds its own transient coefficients).
    n_inputs : int, optional
        Inputs of each record (each adds its residues and input polynomial).

    Returns
    -------
    float
        The frequency [Hz] (two bins of margin for the rounding of the band to bins).

    Examples
    --------
    >>> round(lowest_fit_frequency_hz(0.005), 4)   # a 200 s record
    0.0528
    """
    bins = (_n_linear(1, n_records, n_inputs) + 2 + 8) / (2 * n_records)
    return (bins + 2.0) * record_resolution_hz / (2 * _BAND_MAX_FRACTION)


def _check_common(spectra: Sequence[RecordSpectrum]) -> None:
    """Refuse records that cannot share one fit: none, other lengths, rates or scales."""
    if not spectra:
        raise IdentificationError("no record spectrum to fit")
    first = spectra[0]
    for i, other in enumerate(spectra[1:], start=2):
        if (other.frequency_hz.size != first.frequency_hz.size
                or other.sample_rate_hz != first.sample_rate_hz):
            raise IdentificationError(
                f"record {i} ({other.frequency_hz.size} bins at {other.sample_rate_hz:.6g} Hz) "
                f"differs from record 1 ({first.frequency_hz.size} bins at "
                f"{first.sample_rate_hz:.6g} Hz): the joint fit needs records of one length "
                "and sample rate")
        if (other.input_scale != first.input_scale
                or other.output_scale != first.output_scale):
            raise IdentificationError(f"record {i} is scaled differently from record 1: build "
                                      "the spectra together with record_spectra")


def fit_modes(spectrum: RecordSpectrum | Sequence[RecordSpectrum], peaks: Sequence[Peak], *,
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
    set again from each fit until it settles (at most three fits). A mode whose band exceeds
    :math:`\\pm 0.25 f_n` (a heavily damped one) is fitted again on narrower bands until two
    successive fits agree, and the narrower of them is reported (``ci_method`` and
    :func:`fit_notes` say so): over a band that wide the model of one mode and polynomials
    may not hold, and the wide fit's interval would not cover (docs/identification.md).

    Parameters
    ----------
    spectrum : RecordSpectrum or sequence of RecordSpectrum
        DFTs of the record (:func:`flexarm.identify.record_spectrum`), or of several records
        of one configuration (:func:`flexarm.identify.record_spectra`: the same length and
        common channel scales), fitted together: one frequency response (poles, residues,
        input polynomial) and each record's own transient term.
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

    Examples
    --------
    A displacement-like resonance: the AR(2) filter of one z-plane pole pair, whose
    s-plane pole ``ln(z) f_s`` the fit recovers.

    >>> import numpy as np
    >>> from scipy import signal
    >>> from flexarm.identify import frf_estimate, pick_peaks, record_spectrum
    >>> u = np.random.default_rng(1).standard_normal(40_000)   # 400 s at 100 Hz
    >>> a = [1.0, -1.8, 0.95]                                    # poles 0.9 +- 0.37j
    >>> y = signal.lfilter([1.0], a, u) + 0.1 * np.random.default_rng(2).standard_normal(u.size)
    >>> s = np.log(np.roots(a)[0]) * 100.0                       # [rad/s]
    >>> round(float(abs(s)) / (2 * np.pi), 3), round(float(-s.real / abs(s)), 3)
    (6.284, 0.065)
    >>> peaks = pick_peaks(frf_estimate(u, y, 100.0, resolution_hz=0.098), 1, band=(1.0, 20.0))
    >>> fit, = fit_modes(record_spectrum(u, y, 100.0), peaks)
    >>> round(fit.frequency_hz, 3), round(fit.damping_ratio, 3)
    (6.284, 0.065)
    >>> bool(fit.ci95_hz[0] < abs(s) / (2 * np.pi) < fit.ci95_hz[1])
    True
    """
    if not peaks:
        raise IdentificationError("no peaks to fit")
    spectra = [spectrum] if isinstance(spectrum, RecordSpectrum) else list(spectrum)
    _check_common(spectra)
    spectrum = spectra[0]
    _check_intervals(band, exclude)
    frequency_hz, df = spectrum.frequency_hz, spectrum.resolution_hz
    usable = ((frequency_hz > 0) & (frequency_hz < 0.5 * spectrum.sample_rate_hz)
              & ~_in_intervals(frequency_hz, exclude))
    if band is not None:
        usable &= (frequency_hz >= band[0]) & (frequency_hz <= band[1])
    order = np.argsort([p.frequency_hz for p in peaks], kind="stable")
    ordered = [peaks[i] for i in order]
    f_peak, lower, upper = _search_intervals(ordered, df, frequency_hz[-1])
    smooth = _smoothed_frf(spectra)
    # The start is looked for within 1.5 peak bins (and above half the peak frequency).
    bins = np.array([p.resolution_hz for p in ordered])
    look_lo = np.maximum(lower, np.maximum(f_peak - 1.5 * bins, 0.5 * f_peak))
    look_hi = np.minimum(upper, f_peak + 1.5 * bins)
    starts = [_start(spectra, usable, smooth, p, (lo, hi))
              for p, lo, hi in zip(ordered, look_lo, look_hi, strict=True)]
    f_n = np.array([s[0] for s in starts])
    zeta = np.array([s[1] for s in starts])

    def fit_pass(f_n, zeta, half):
        fits: list[dict | None] = [None] * f_n.size
        for group in _clusters(f_n, half):
            g = np.array(group)
            result = _fit_cluster(spectra, usable, f_n[g], zeta[g], lower[g], upper[g])
            if result is None:
                raise IdentificationError(
                    f"too few record bins around {', '.join(f'{f:.4g}' for f in f_n[g])} Hz "
                    "for a modal fit")
            for m, fit in zip(group, split_modes(result, len(group)), strict=True):
                fits[m] = fit
        return fits

    fits = _settle(f_n, zeta, df, fit_pass)
    fits = _band_checked(fits, spectra, usable, lower, upper, df)
    with np.errstate(over="ignore"):
        ratio = spectrum.output_scale / spectrum.input_scale  # residues back in units
    results: list[ModalFitResult | None] = [None] * len(peaks)
    for m, fit in enumerate(fits):
        results[order[m]] = fit_result(fit, complex(fit["residue"]) * ratio,
                                       ordered[m].frequency_hz, df)
    return results


#: A mode whose fit band reaches beyond +-this fraction of its frequency (a damping ratio
#: above about 0.03) is fitted again on narrower bands (:func:`_band_checked`). Why: over a
#: band that wide the response holds more than one mode and low-order polynomials (a
#: servo's real poles, the shoulders of other modes), and the fit drifts with the band.
#: Measured on the single-link example's closed-loop mode (zeta 0.32 at 4.44 Hz, 12 records
#: of 60 s): the estimate erred by +6.8e-3 relative with a 95 % half-width of 5.2e-4 on
#: +-0.9 f_n, by +7.2e-4 / 4.9e-5 on +-0.6 f_n, +1.8e-4 / 9.3e-5 on +-0.4 f_n, and -4.9e-5 /
#: 9.9e-4 on +-0.25 f_n (intervals covering on the last only).
_WIDE_BAND_FRACTION = 0.25
#: Two fits of a mode on nested bands disagree when their frequencies differ by more than
#: this many standard errors of the difference (the narrower fit's variance less the
#: wider's: the test of Hausman, both fits consistent if the model holds on the wider band,
#: the wider one the more precise); the difference's variance is taken as at least a
#: quarter of the narrower fit's, so that two nearly equal variances cannot make any
#: difference significant.
_BAND_TEST_Z = 3.0
#: Each check's band is this fraction of the one before (a halving costs too much of the
#: estimate's precision at low signal-to-noise ratios: a zeta = 0.3 mode with 1 % output
#: noise erred by 1.2e-2 on +-0.4 f_n against 3.0e-3 on +-0.6 f_n), at most
#: ``_BAND_STEPS`` times (each band at least _BAND_MIN_BINS bins either side).
_BAND_STEP = 2 / 3
_BAND_STEPS = 4


def split_modes(result: dict, n_modes: int) -> list[dict]:
    """One dict per mode of a cluster's joint fit: its arrays and lists indexed by mode, the
    rest (the band, the bin count) shared (the record fit's and the FRF fit's)."""
    return [{key: (value[k] if isinstance(value, np.ndarray | list) else value)
             for key, value in result.items()} for k in range(n_modes)]


def _band_checked(fits: list[dict], spectra, usable, lower, upper, df: float) -> list[dict]:
    """The record fits through :func:`band_checked`: clusters as the fit groups them, each
    refitted by :func:`_fit_cluster` on a narrower band."""
    f_n = np.array([fit["f_n"] for fit in fits])
    zeta = np.array([fit["zeta"] for fit in fits])
    half = _half_width(f_n, zeta, df)

    def refit(group: list[int], scale: float):
        g = np.array(group, dtype=int)
        result = _fit_cluster(spectra, usable, f_n[g], zeta[g], lower[g], upper[g],
                              scale=scale)
        return None if result is None else split_modes(result, len(group))

    return band_checked(fits, _clusters(f_n, half), half, refit, df)


def band_checked(fits: list[dict], clusters: list[list[int]], half: np.ndarray, refit,
                 df: float) -> list[dict]:
    """The fits (dicts with ``f_n``, ``std_f``, ``band``, ``at_bound``), each cluster with a
    mode of a wide band (``half`` beyond ``_WIDE_BAND_FRACTION`` f_n) checked against its fit
    on a narrower band (``refit(group, scale)``: the fits of those modes on ``scale`` times
    their band, or None). Where the two disagree (``_BAND_TEST_Z``) the model does not hold
    over the wider band, and the band is narrowed again (``_BAND_STEP``) until two successive
    fits agree; the narrower of that pair is kept, with its own interval (the wider one may
    still carry a bias the narrower one's noise hides). If no pair agrees down to the
    narrowest band (``_BAND_STEPS``, ``_BAND_MIN_BINS``), the narrowest fit is kept with its
    interval widened by its difference from the last wider one. Only the modes whose fits
    disagreed change (a mode fitted beside them that agreed keeps its first fit). A changed
    fit carries ``narrowed``: (its refused band's (lo, hi) [Hz], the f_n [Hz] there, whether
    widened); the record fit and the FRF fit share this rule."""
    f_n = np.array([fit["f_n"] for fit in fits])
    out = list(fits)
    for group in clusters:
        # a mode on a bound of its search has no estimate to check: the others are refitted
        # without it
        group = [m for m in group if fits[m]["at_bound"] is None]
        g = np.array(group, dtype=int)
        if not np.any(half[g] > _WIDE_BAND_FRACTION * f_n[g]):
            continue
        wide, scale = [fits[m] for m in group], 1.0
        refused: list = [None] * len(group)  # per mode: (band, f_n) of its refused fit
        final = None
        for _ in range(_BAND_STEPS):
            if np.all(_BAND_MIN_BINS * df >= _BAND_STEP * scale * half[g]):
                break  # no narrower band left
            narrow = refit(group, _BAND_STEP * scale)
            if narrow is None or any(n["at_bound"] is not None for n in narrow):
                break  # no estimate on the narrower band to check against
            differ = [_band_difference(w, n) > _BAND_TEST_Z
                      for w, n in zip(wide, narrow, strict=True)]
            if not any(differ):
                final = narrow
                break
            for k, w in enumerate(wide):
                if differ[k] and refused[k] is None:
                    refused[k] = (w["band"], w["f_n"])
            last = [(w["f_n"], n["f_n"]) for w, n in zip(wide, narrow, strict=True)]
            wide, scale = narrow, _BAND_STEP * scale
        widened = final is None  # no pair agreed: the narrowest fit, widened
        for k, m in enumerate(group):
            if refused[k] is None:  # this mode agreed with every narrower fit: kept as is
                continue
            fit = dict(wide[k] if widened else final[k])
            if widened:
                delta = abs(last[k][0] - last[k][1]) / float(stats.norm.ppf(0.975))
                fit["std_f"] = math.hypot(fit["std_f"], delta)
            fit["narrowed"] = (refused[k][0], refused[k][1], widened)
            out[m] = fit
    return out


def _band_difference(wide: dict, narrow: dict) -> float:
    """|f_wide - f_narrow| in standard errors of the difference (see ``_BAND_TEST_Z``)."""
    variance = max(narrow["std_f"] ** 2 - wide["std_f"] ** 2, 0.25 * narrow["std_f"] ** 2)
    if not (variance > 0 and math.isfinite(variance)):
        return 0.0
    return abs(wide["f_n"] - narrow["f_n"]) / math.sqrt(variance)


def fit_result(fit: dict, residue: complex, peak_frequency_hz: float,
               resolution_hz: float) -> ModalFitResult:
    """The :class:`ModalFitResult` of one settled fit (``f_n``, ``zeta``, their standard
    errors ``std_f``, ``std_z``, ``band``, ``n_bins``, ``at_bound``): 95 % intervals from the
    standard errors, none for a fit that ended on a bound of its search (no minimum found)."""
    z95 = float(stats.norm.ppf(0.975))
    f, z, sf, sz, bound = fit["f_n"], fit["zeta"], fit["std_f"], fit["std_z"], fit["at_bound"]
    if bound is not None:  # no minimum found: no interval (see _at_bounds)
        sf = sz = math.nan
    method = "covariance" if bound is None else "none: the fit ended on a bound"
    if bound is None and "narrowed" in fit:
        (w_lo, w_hi), f_wide, widened = fit["narrowed"]
        lo, hi = fit["band"]
        method = (f"covariance of the fit on {lo:.4g}-{hi:.4g} Hz: the fit on "
                  f"{w_lo:.4g}-{w_hi:.4g} Hz gave {f_wide:.6g} Hz, outside what the "
                  "narrower band allows (the model does not hold over the wider band)")
        if widened:
            method += "; no narrower pair agreed, so the interval is widened by the last difference"
    return ModalFitResult(
        frequency_hz=float(f), damping_ratio=float(z),
        ci95_hz=(float(f - z95 * sf), float(f + z95 * sf)),
        ci95_damping=((math.nan, math.nan) if bound is not None
                      else (float(max(0.0, z - z95 * sz)), float(z + z95 * sz))),
        frequency_std_hz=float(sf), damping_ratio_std=float(sz), residue=residue,
        peak_frequency_hz=peak_frequency_hz,
        ci_method=method,
        band_hz=fit["band"], n_bins=fit["n_bins"], resolution_hz=resolution_hz,
        at_bound=bound)


def fit_notes(fits) -> list[str]:
    """The note on each fit that ended on a bound of its search (no interval, JSON null) and
    on each fitted on a narrower band than its damping asked for (see :func:`fit_modes`)."""
    notes = []
    for k, fit in enumerate(fits, start=1):
        if fit.at_bound is not None:
            notes.append(f"fit {k} ({fit.frequency_hz:.6g} Hz): {fit.at_bound}: the fit found "
                         "no minimum inside its search, so no interval is given (null)")
        elif fit.ci_method.startswith("covariance of the fit on"):
            notes.append(f"fit {k} ({fit.frequency_hz:.6g} Hz): {fit.ci_method}")
    return notes


