"""Identification of measured FRFs: peaks or p-LSCF poles, the modal fit, the mode shapes.

The FRFs of a file (:func:`flexarm.identify.records.read_frf`: UFF data-set 58 FRFs, or FRF CSV
files) are the data, not a record: there is no record spectrum to fit and no segment to average, so
the
modal fit is made on the FRFs themselves, one set of poles common to all of them and a residue
per FRF (:func:`fit_modes_frf`). :func:`identify_frf` runs what ``flexarm identify`` runs on
such a file.

Notes
-----
Around one or a few modes, in a band :math:`f_c \\pm h`, each FRF :math:`o` is modelled as

.. math:: H_o(\\omega_k) = \\sum_m \\Big(\\frac{r_{om}}{i\\omega_k - p_m}
          + \\frac{\\bar r_{om}}{i\\omega_k - \\bar p_m}\\Big)
          + \\sum_{j<4} c_{oj} x_k^j, \\qquad x_k = (f_k - f_c) / h,

with :math:`p_m = 2\\pi f_m(-\\zeta_m + i\\sqrt{1-\\zeta_m^2})`, complex residues
:math:`r_{om}` and a complex polynomial for the modes outside the band (the input polynomial
of :func:`flexarm.identify.fit_modes`, without its transient term: an FRF has none). Residues
and polynomial coefficients are linear and solved inside each step (variable projection),
each FRF divided by its RMS in the band so that every FRF counts alike; :math:`f_m,
\\zeta_m` are fitted by ``scipy.optimize.least_squares``. The 95 % intervals come from the
Gauss-Newton covariance scaled by the residual variance; a fit that ends on a bound of its
search has none (:attr:`ModalFitResult.at_bound`). The mode shape over the FRFs is the
residue column of each mode, unit norm, largest component real (:class:`ModeShapes`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError
from flexarm.formatting import finite_json, plural
from flexarm.identify.lscf import lscf
from flexarm.identify.modalfit import (
    _BAND_MIN_BINS,
    _START_DAMPING,
    ModalFitResult,
    _at_bounds,
    _half_power_damping,
    _half_width,
    _logit,
    _poles,
    _search_intervals,
    _settle,
    band_checked,
    fit_notes,
    fit_result,
    split_modes,
)
from flexarm.identify.peaks import _FIRST_BIN, _MAIN_LOBE_BINS, _PICKED_ON, Peak, _maxima
from flexarm.identify.shapes import ModeShapes, mac
from flexarm.identify.spectra import FRF, _check_intervals, _in_intervals
from flexarm.identify.stabilisation import DEFAULT_MAX_DAMPING_RATIO

if TYPE_CHECKING:
    from flexarm.identify.stabilisation import LSCFResult

optimize = lazy_module("scipy.optimize")
stats = lazy_module("scipy.stats")
pd = lazy_module("pandas")

__all__ = ["FRFIdentification", "fit_modes_frf", "identify_frf", "pick_peaks_frf"]

METHODS = ("peaks", "lscf")
_POLY_TERMS = 4  # c_0 .. c_3 per FRF: the modes outside the band
_MAX_DEFAULT_ORDER = 40
# Fewer averages than this (or a coherence not known): unit LSCF weights; the rule of
# flexarm.identify.identify for Welch estimates.
_COHERENCE_WEIGHT_MIN_AVERAGES = 10
# Two modes whose shapes over the FRFs have a MAC above this are not told apart by them (a
# note says so): the usual threshold of a "consistent" correspondence (Allemang 2003).
_ALIKE_MAC = 0.9


@dataclass(frozen=True, eq=False)
class FRFIdentification:
    """The result of :func:`identify_frf`.

    Attributes
    ----------
    frf : FRF
        The FRFs identified (one column per channel).
    method : str
        ``"peaks"`` (picked on the summed |H|) or ``"lscf"`` (selected by the diagram).
    peaks : list of Peak
        The starts of the fits, in order of frequency.
    fits : list of ModalFitResult
        One per peak (empty without a fit); ``residue`` is that of the first FRF.
    shapes : ModeShapes or None
        Poles of the fits and their shapes over the FRFs (residue columns), None without a
        fit.
    band_hz : (float, float)
        The band searched [Hz].
    notes : tuple of str
        What was assumed or fell short.
    lscf : LSCFResult or None
        The stabilisation diagram and its selection (``method="lscf"``).
    """

    frf: FRF
    method: str
    peaks: list[Peak]
    fits: list[ModalFitResult]
    shapes: ModeShapes | None
    band_hz: tuple[float, float]
    notes: tuple[str, ...] = ()
    lscf: LSCFResult | None = field(default=None, repr=False)

    def to_dataframe(self) -> pd.DataFrame:
        """One row per mode and FRF: the fit and the shape component.

        Examples
        --------
        >>> from flexarm.identify import FRF
        >>> from flexarm.identify.shapes import continuous_pole, modal_frf
        >>> f = np.arange(1.0, 101.0)                  # two FRFs of one mode, 40 Hz, 1 %
        >>> h = modal_frf(f, [continuous_pole(40.0, 0.01)], [[[1.0], [-2.0]]])
        >>> frf = FRF(f, h, np.full((100, 2), np.nan), None, 1.0)
        >>> identify_frf(frf, n_peaks=1).to_dataframe().shape
        (2, 8)
        """
        rows = []
        names = _names(self.frf)
        for k, fit in enumerate(self.fits):
            for o, name in enumerate(names):
                v = complex(self.shapes.mode_shape[k, o]) if self.shapes is not None else np.nan
                rows.append({"mode": k + 1, "frequency_hz": fit.frequency_hz,
                             "damping_ratio": fit.damping_ratio, "ci95_low_hz": fit.ci95_hz[0],
                             "ci95_high_hz": fit.ci95_hz[1], "channel": name,
                             "shape_abs": abs(v), "shape_phase_deg": math.degrees(np.angle(v))})
        return pd.DataFrame(rows)

    def auto_mac(self) -> np.ndarray:
        """MAC between the fitted modes' shapes over the FRFs, shape (n_modes, n_modes) [-]:
        near 1 off the diagonal, the FRFs cannot tell two modes' shapes apart.

        Examples
        --------
        >>> from flexarm.identify import FRF
        >>> from flexarm.identify.shapes import continuous_pole, modal_frf
        >>> f = np.arange(1.0, 201.0)          # 40 and 120 Hz, shapes (1, 1) and (1, -1)
        >>> poles = [continuous_pole(40.0, 0.01), continuous_pole(120.0, 0.01)]
        >>> h = modal_frf(f, poles, [[[1.0], [1.0]], [[1.0], [-1.0]]])
        >>> frf = FRF(f, h, np.full((200, 2), np.nan), None, 1.0)
        >>> identify_frf(frf, n_peaks=2).auto_mac().round(3).tolist()
        [[1.0, 0.0], [0.0, 1.0]]
        """
        if self.shapes is None:
            return np.empty((0, 0))
        v = self.shapes.mode_shape
        return np.asarray(mac(v[:, None, :], v[None, :, :]), dtype=float)

    def to_dict(self) -> dict[str, object]:
        """The JSON layout of ``flexarm identify --format json`` for a file of FRFs; numbers
        that are not finite are given as null, with a note."""
        names = _names(self.frf)
        known = bool(np.any(np.isfinite(self.frf.coherence)))
        fits = []
        for k, fit in enumerate(self.fits):
            shape = (None if self.shapes is None else
                     [{"channel": name, "re": float(v.real), "im": float(v.imag),
                       "abs": float(abs(v)), "phase_deg": float(np.degrees(np.angle(v)))}
                      for name, v in zip(names, self.shapes.mode_shape[k], strict=True)])
            fits.append({"frequency_hz": fit.frequency_hz, "damping_ratio": fit.damping_ratio,
                         "ci95_hz": list(fit.ci95_hz), "ci95_damping": list(fit.ci95_damping),
                         "ci_method": fit.ci_method, "at_bound": fit.at_bound,
                         "band_hz": list(fit.band_hz), "shape": shape})
        raw = {
            "source": self.frf.source, "input": "frf", "method": self.method,
            "channels": list(names), "unit": self.frf.unit,
            "n_averages": self.frf.n_averages, "resolution_hz": self.frf.resolution_hz,
            "frequency_range_hz": [float(self.frf.frequency_hz[0]),
                                   float(self.frf.frequency_hz[-1])],
            "band_hz": list(self.band_hz),
            "peaks": [{"frequency_hz": p.frequency_hz, "magnitude": p.magnitude,
                       "coherence": p.coherence if known else None,
                       "resolution_hz": p.resolution_hz, "picked_on": p.picked_on}
                      for p in self.peaks],
            "fit": fits,
        }
        if self.shapes is not None:
            raw["auto_mac"] = self.auto_mac().tolist()
        if self.lscf is not None:
            from flexarm.identify.pipeline import _lscf_dict

            raw["lscf"] = _lscf_dict(self.lscf)
        clean, bad = finite_json(raw)
        notes = list(self.notes)
        if not known:
            notes.append("the FRFs come without a coherence: not known (null)")
        if self.shapes is not None and len(self.fits) > 1:
            auto = self.auto_mac()
            k, j = np.unravel_index(np.argmax(auto - np.eye(len(auto))), auto.shape)
            if auto[k, j] > _ALIKE_MAC:
                notes.append(
                    f"the shapes of modes {k + 1} and {j + 1} have MAC {auto[k, j]:.4f} over "
                    f"these {plural(self.frf.frf.shape[1], 'FRF')} (auto_mac): the FRFs do not "
                    "tell the modes' shapes apart (sensors co-located or too few)")
        notes += fit_notes(self.fits)
        if bad:
            notes.append(f"not a finite number, given as null: {', '.join(bad)}")
        clean["notes"] = notes
        return clean


def _names(frf: FRF) -> tuple[str, ...]:
    n_out = frf.frf.shape[1]
    return frf.output_names if len(frf.output_names) == n_out else tuple(
        f"FRF {o + 1}" for o in range(n_out))


def _check_matrix(frf: FRF) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and the FRFs of one input as (n_freq, n_outputs)."""
    f = np.asarray(frf.frequency_hz, dtype=float)
    h = np.asarray(frf.frf)
    if h.ndim != 3 or h.shape[0] != f.size:
        raise IdentificationError(f"frf: shape {h.shape} is not (n_freq={f.size}, n_outputs, "
                                  "n_inputs)")
    if h.shape[2] != 1:
        raise IdentificationError(f"frf: {h.shape[2]} inputs; the identification of measured "
                                  "FRFs takes one input (one reference)")
    if f.size < 2 * _FIRST_BIN + 4 or np.any(np.diff(f) <= 0):
        raise IdentificationError("frequency_hz: need increasing frequencies, at least 8")
    return f, h[:, :, 0].astype(complex)


def _usable(f: np.ndarray, h: np.ndarray, band, exclude) -> np.ndarray:
    usable = np.all(np.isfinite(h), axis=1) & (f > 0) & ~_in_intervals(f, exclude)
    if band is not None:
        usable &= (f >= band[0]) & (f <= band[1])
    return usable


def _summed(h: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """Sum over the FRFs of |H_o| divided by its RMS over the usable bins: a curve with the
    peaks of every FRF, each FRF counting alike whatever its unit or level."""
    mag = np.abs(h)
    scale = np.sqrt(np.mean(mag[usable] ** 2, axis=0)) if usable.any() else np.ones(h.shape[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.sum(np.where(np.isfinite(mag), mag, np.nan) / scale, axis=1)


def pick_peaks_frf(frf: FRF, n_peaks: int, *, band: tuple[float, float] | None = None,
                   exclude: Sequence[tuple[float, float]] = (), prominence: float = 0.02,
                   select: str | None = None) -> list[Peak]:
    """The resonances of measured FRFs: maxima of the summed |H| (each FRF over its RMS).

    Parameters
    ----------
    frf : FRF
        The FRFs (:func:`flexarm.identify.records.read_frf`), one input.
    n_peaks : int
        Number of peaks wanted.
    band : (float, float), optional
        Frequency interval searched [Hz]; default: every finite bin of the FRFs.
    exclude : sequence of (float, float), optional
        Intervals ignored [Hz].
    prominence : float, optional
        Least prominence of the log10 of the summed curve [decades].
    select : {"lowest", "prominent"}, optional
        As in :func:`flexarm.identify.pick_peaks` (default: the most prominent with a band,
        the lowest without).

    Returns
    -------
    list of Peak
        At most ``n_peaks``, in order of frequency; ``magnitude`` is the summed curve there
        [-], ``coherence`` the mean coherence of the FRFs (NaN if not known),
        ``resolution_hz`` the bin width.

    Raises
    ------
    IdentificationError
        A bad band, exclusion, ``select`` or ``n_peaks``.

    Examples
    --------
    >>> from flexarm.identify import FRF
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.arange(1.0, 101.0)
    >>> h = modal_frf(f, [continuous_pole(40.0, 0.01)])           # one mode: 40 Hz, 1 %
    >>> frf = FRF(f, h[:, None, None], np.full((100, 1), np.nan), None, 1.0)
    >>> [p.frequency_hz for p in pick_peaks_frf(frf, 1)]
    [40.0]
    """
    if n_peaks < 1:
        raise IdentificationError(f"n_peaks {n_peaks!r} must be at least 1")
    if select is None:
        select = "lowest" if band is None else "prominent"
    if select not in ("lowest", "prominent"):
        raise IdentificationError(f"select {select!r} is not one of 'lowest', 'prominent'")
    _check_intervals(band, exclude)
    f, h = _check_matrix(frf)
    usable = _usable(f, h, band, exclude)
    usable[:_FIRST_BIN] = False
    if not usable.any():
        raise IdentificationError("no finite FRF bin in the band")
    curve = _summed(h, usable)
    with np.errstate(divide="ignore", invalid="ignore"):
        log_curve = np.log10(curve)
    index, prom = _maxima(log_curve, usable, prominence, _MAIN_LOBE_BINS + 1)
    found = sorted(zip(index.tolist(), prom.tolist()),
                   key=(lambda item: item[0]) if select == "lowest" else (lambda item: -item[1]))
    coherence = np.nanmean(frf.coherence, axis=1) if np.any(np.isfinite(frf.coherence)) \
        else np.full(f.size, np.nan)
    return [Peak(frequency_hz=float(f[i]), magnitude=float(curve[i]),
                 coherence=float(coherence[i]), resolution_hz=float(frf.resolution_hz),
                 index=int(i), prominence=float(p), picked_on=_PICKED_ON[0])
            for i, p in sorted(found[:n_peaks])]


class _FRFBand:
    """The bins of one fit band and the linear part of the model there, for all FRFs."""

    def __init__(self, f: np.ndarray, h: np.ndarray, select: np.ndarray):
        self.frequency_hz = f[select]
        self.scale = np.sqrt(np.mean(np.abs(h[select]) ** 2, axis=0))
        self.h = h[select] / self.scale  # each FRF over its RMS in the band
        self.iw = 2j * np.pi * self.frequency_hz
        centre, half = 0.5 * (self.frequency_hz[0] + self.frequency_hz[-1]), \
            max(0.5 * (self.frequency_hz[-1] - self.frequency_hz[0]), 1e-300)
        x = (self.frequency_hz - centre) / half
        self.poly = x[:, None] ** np.arange(_POLY_TERMS)[None, :]

    def solve(self, poles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(complex residues (n_modes, n_out) on the normalised FRFs, real residual vector)."""
        a = 1 / (self.iw[:, None] - poles[None, :])
        b = 1 / (self.iw[:, None] - np.conj(poles)[None, :])
        # real-linear in Re r, Im r (r/(iw - p) + conj(r)/(iw - conj p)) and complex c_j
        cols = np.concatenate([a + b, 1j * (a - b), self.poly, 1j * self.poly], axis=1)
        g = np.concatenate([cols.real, cols.imag], axis=0)
        y = np.concatenate([self.h.real, self.h.imag], axis=0)
        sol, *_ = np.linalg.lstsq(g, y, rcond=None)
        k = poles.size
        residues = sol[:k] + 1j * sol[k:2 * k]
        return residues, (g @ sol - y).ravel()


def _start(f, h, usable, curve, peak: Peak, df: float):
    """Starting (f_n, zeta) for one peak: the summed curve's highest bin within 1.5 bins,
    its half-power damping, then the best single-mode fit on a grid around it."""
    near_peak = usable & (np.abs(f - peak.frequency_hz) <= 1.5 * peak.resolution_hz + 1e-12)
    i_start = (int(np.flatnonzero(near_peak)[np.argmax(curve[near_peak])]) if near_peak.any()
               else int(np.argmin(np.abs(f - peak.frequency_hz))))
    f_start = float(f[i_start])
    zeta_hp = _half_power_damping(np.where(np.isfinite(curve), curve, 0.0), i_start, df)
    near = usable & (np.abs(f - f_start) <= _half_width(f_start, zeta_hp, df))
    if near.sum() < 2 * _POLY_TERMS + 4:
        return f_start, zeta_hp
    band = _FRFBand(f, h, near)
    best = (math.inf, f_start, zeta_hp)
    for fg in f_start + df * np.linspace(-1.0, 1.0, 9):
        for zg in (*_START_DAMPING, zeta_hp):
            cost = float(np.sum(band.solve(_poles(np.array([fg, _logit(zg)]))[0])[1] ** 2))
            if cost < best[0]:
                best = (cost, float(fg), float(zg))
    return best[1], best[2]


def _bands(f_n, zeta, df, f_peak):
    """Each mode's fit band: f_n +- the half-width of :func:`flexarm.identify.fit_modes`,
    but never beyond the neighbouring peaks (a weak mode's wide start would otherwise take
    in its neighbours' bands, and the polynomial could not follow them)."""
    half = _half_width(f_n, zeta, df)
    lo = np.maximum(f_n - half, np.concatenate([[-np.inf], f_peak[:-1]]))
    hi = np.minimum(f_n + half, np.concatenate([f_peak[1:], [np.inf]]))
    return lo, hi


def _groups(lo, hi):
    """Modes whose bands overlap, fitted together."""
    groups, current = [], [0]
    for m in range(1, lo.size):
        if lo[m] <= max(hi[k] for k in current):
            current.append(m)
        else:
            groups.append(current)
            current = [m]
    groups.append(current)
    return groups


def _fit_cluster(f, h, usable, f0, z0, lower, upper, band_lo, band_hi):
    """Joint fit of the modes f0, z0 on their merged band; None when too few bins."""
    lo, hi = float(np.min(band_lo)), float(np.max(band_hi))
    select = usable & (f >= lo) & (f <= hi)
    n_modes, n_out = f0.size, h.shape[1]
    n_obs = 2 * n_out * int(select.sum())
    n_linear = n_out * (2 * n_modes + 2 * _POLY_TERMS)
    if n_obs < n_linear + 2 * n_modes + 8:
        return None
    band = _FRFBand(f, h, select)
    bounds_lo = np.concatenate([np.maximum(lower, lo), np.full(n_modes, -9.0)])
    bounds_hi = np.concatenate([np.minimum(upper, hi), np.full(n_modes, 3.0)])
    theta0 = np.clip(np.concatenate([f0, _logit(z0)]), bounds_lo + 1e-12, bounds_hi - 1e-12)

    def residual(theta):
        return band.solve(_poles(theta)[0])[1]

    result = optimize.least_squares(residual, theta0, bounds=(bounds_lo, bounds_hi),
                                    x_scale="jac", method="trf", max_nfev=200)
    poles, f_n, zeta = _poles(result.x)
    residues, _ = band.solve(poles)
    dof = max(1, n_obs - n_linear - 2 * n_modes)
    cov = 2 * result.cost / dof * np.linalg.pinv(result.jac.T @ result.jac)
    std = np.sqrt(np.diag(cov))
    return dict(f_n=f_n, zeta=zeta, std_f=std[:n_modes],
                std_z=std[n_modes:] * zeta * (1 - zeta),
                residues=residues * band.scale[None, :],
                band=(float(band.frequency_hz[0]), float(band.frequency_hz[-1])),
                n_bins=int(select.sum()),
                at_bound=_at_bounds(result, bounds_lo, bounds_hi, n_modes))


def fit_modes_frf(frf: FRF, peaks: Sequence[Peak], *,
                  band: tuple[float, float] | None = None,
                  exclude: Sequence[tuple[float, float]] = ()
                  ) -> tuple[list[ModalFitResult], ModeShapes]:
    """Natural frequency, damping ratio (95 % intervals) and shape of each peak, fitted to the
    measured FRFs: poles common to all FRFs, a residue per FRF (see the module notes).

    The band of each mode is :math:`f_n \\pm 8 \\zeta f_n` (at least 20 bins, at most
    :math:`0.9 f_n`, as in :func:`flexarm.identify.fit_modes`); modes whose bands overlap are
    fitted together; each frequency stays between the midpoints to the neighbouring peaks and
    within 30 % + 3 bins of its peak. The band is set again from each fit until it settles
    (at most three fits).

    Parameters
    ----------
    frf : FRF
        The FRFs (one input).
    peaks : sequence of Peak
        Starting points (:func:`pick_peaks_frf` or
        :func:`flexarm.identify.stabilisation.fit_start`).
    band : (float, float), optional
        Restrict the fit to this interval [Hz].
    exclude : sequence of (float, float), optional
        Intervals left out [Hz].

    Returns
    -------
    (list of ModalFitResult, ModeShapes)
        The fits in the order of ``peaks`` (``residue`` that of the first FRF [FRF unit ·
        rad/s], ``resolution_hz`` the bin width) and the poles with their shapes over the
        FRFs (``residues`` of shape (n_modes, n_outputs, 1)), in order of frequency.

    Raises
    ------
    IdentificationError
        No peaks, too few bins around a mode.

    Examples
    --------
    >>> from flexarm.identify import FRF
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.arange(1.0, 101.0)                  # two FRFs of one mode, 40 Hz, 1 %
    >>> h = modal_frf(f, [continuous_pole(40.0, 0.01)], [[[1.0], [-0.5]]])
    >>> frf = FRF(f, h, np.full((100, 2), np.nan), None, 1.0)
    >>> fits, shapes = fit_modes_frf(frf, pick_peaks_frf(frf, 1))
    >>> round(fits[0].frequency_hz, 6), round(fits[0].damping_ratio, 6)
    (40.0, 0.01)
    >>> shapes.mode_shape.real.round(3).tolist()
    [[0.894, -0.447]]
    """
    if not peaks:
        raise IdentificationError("no peaks to fit")
    _check_intervals(band, exclude)
    f, h = _check_matrix(frf)
    df = float(frf.resolution_hz)
    usable = _usable(f, h, band, exclude)
    curve = _summed(h, usable)
    order = np.argsort([p.frequency_hz for p in peaks], kind="stable")
    ordered = [peaks[i] for i in order]
    f_peak, lower, upper = _search_intervals(ordered, df, f[-1])
    starts = [_start(f, h, usable, curve, p, df) for p in ordered]
    f_n = np.array([s[0] for s in starts])
    zeta = np.array([s[1] for s in starts])

    def fit_pass(f_n, zeta, half):
        fits: list[dict | None] = [None] * f_n.size
        band_lo, band_hi = _bands(f_n, zeta, df, f_peak)
        for group in _groups(band_lo, band_hi):
            g = np.array(group)
            result = _fit_cluster(f, h, usable, f_n[g], zeta[g], lower[g], upper[g],
                                  band_lo[g], band_hi[g])
            if result is None:
                raise IdentificationError(
                    f"too few FRF bins around {', '.join(f'{x:.6g}' for x in f_n[g])} Hz for "
                    f"a modal fit (at least {_BAND_MIN_BINS} each side are used)")
            for m, fit in zip(group, split_modes(result, len(group)), strict=True):
                fits[m] = fit
        return fits

    fits = _settle(f_n, zeta, df, fit_pass)
    fits = _band_checked_frf(fits, f, h, usable, lower, upper, df, f_peak)
    results: list[ModalFitResult | None] = [None] * len(peaks)
    for m, fit in enumerate(fits):
        results[order[m]] = fit_result(fit, complex(fit["residues"][0]),
                                       ordered[m].frequency_hz, df)
    pole = np.array([_poles(np.array([fit["f_n"], _logit(fit["zeta"])]))[0][0]
                     for fit in fits])
    residues = np.array([fit["residues"] for fit in fits])
    shapes = ModeShapes.from_poles(pole, residues, residues[:, :, None])
    return results, shapes


def _band_checked_frf(fits, f, h, usable, lower, upper, df, f_peak):
    """The FRF fits through :func:`flexarm.identify.modalfit.band_checked` (the record fit's
    rule for heavily damped modes): each group refitted on its bands scaled about each f_n,
    at least ``_BAND_MIN_BINS`` bins a side."""
    f_n = np.array([fit["f_n"] for fit in fits])
    zeta = np.array([fit["zeta"] for fit in fits])
    band_lo, band_hi = _bands(f_n, zeta, df, f_peak)
    half = _half_width(f_n, zeta, df)

    def refit(group, scale):
        g = np.array(group, dtype=int)
        below, above = f_n[g] - band_lo[g], band_hi[g] - f_n[g]
        floor = _BAND_MIN_BINS * df
        lo = f_n[g] - np.maximum(scale * below, np.minimum(below, floor))
        hi = f_n[g] + np.maximum(scale * above, np.minimum(above, floor))
        result = _fit_cluster(f, h, usable, f_n[g], zeta[g], lower[g], upper[g], lo, hi)
        return None if result is None else split_modes(result, len(group))

    return band_checked(fits, _groups(band_lo, band_hi), half, refit, df)


def _pole_starts(frf: FRF, result: LSCFResult, exclude) -> list[Peak]:
    """A start for the fit at each pole the diagram selected (outside ``exclude``): its
    frequency, the summed |H| and the mean coherence at the nearest bin, one bin of
    uncertainty (the fit looks for its start within 1.5 of it)."""
    f, h = _check_matrix(frf)
    curve = _summed(h, np.all(np.isfinite(h), axis=1) & (f > 0))
    coherence = (np.nanmean(frf.coherence, axis=1) if np.any(np.isfinite(frf.coherence))
                 else np.full(f.size, np.nan))
    starts = []
    for pole in result.poles:
        if _in_intervals(np.array([pole.frequency_hz]), exclude)[0]:
            continue
        i = int(np.argmin(np.abs(f - pole.frequency_hz)))
        starts.append(Peak(frequency_hz=float(pole.frequency_hz), magnitude=float(curve[i]),
                           coherence=float(coherence[i]), resolution_hz=float(frf.resolution_hz),
                           index=i, prominence=0.0, picked_on=_PICKED_ON[0]))
    return sorted(starts, key=lambda p: p.frequency_hz)


def _default_orders(n_bins: int, n_outputs: int) -> range:
    """2, 4, ... up to the highest even order whose unknowns are at most half the real
    equations of the band (as for a log, :func:`flexarm.identify.identify`), at most 40."""
    top = min(_MAX_DEFAULT_ORDER, (n_bins * n_outputs // (n_outputs + 1) - 1) // 2 * 2)
    if top < 2:
        raise IdentificationError(f"{n_bins} bins in the band: too few for a stabilisation "
                                  "diagram")
    return range(2, top + 1, 2)


def identify_frf(frf: FRF, *, method: str = "peaks", n_peaks: int = 3,
                 band: tuple[float, float] | None = None,
                 exclude: Sequence[tuple[float, float]] = (), prominence: float = 0.02,
                 select: str | None = None, fit: bool = True,
                 orders: Sequence[int] | None = None, lscf_weights: str = "auto",
                 max_damping_ratio: float = DEFAULT_MAX_DAMPING_RATIO) -> FRFIdentification:
    """Identify measured FRFs: peaks or p-LSCF poles, the modal fit, the shapes over the FRFs.

    What ``flexarm identify`` runs on a file of FRFs; in Python::

        from flexarm.identify.records import read_frf
        result = identify_frf(read_frf("frfs.uff"), method="lscf", band=(600, 3200))

    Parameters
    ----------
    frf : FRF
        Measured FRFs of one input (:func:`flexarm.identify.records.read_frf`).
    method : {"peaks", "lscf"}, optional
        Start the fits at the peaks of the summed |H| (:func:`pick_peaks_frf`; ``n_peaks``,
        ``prominence``, ``select``) or at the poles the p-LSCF stabilisation diagram of all
        FRFs selects (:func:`flexarm.identify.lscf.lscf`,
        :func:`flexarm.identify.stabilisation.fit_start`: every selected pole is fitted).
    n_peaks, prominence, select
        With ``"peaks"``: see :func:`pick_peaks_frf`.
    band : (float, float), optional
        Band searched and fitted [Hz]; default: every finite bin above 0 Hz.
    exclude : sequence of (float, float), optional
        Intervals ignored [Hz].
    fit : bool, optional
        Run :func:`fit_modes_frf` (True) or only pick the starts.
    orders : sequence of int, optional
        Model orders of the diagram (``"lscf"``); default 2, 4, ... up to the highest whose
        unknowns are at most half the equations of the band, at most 40.
    lscf_weights : {"auto", "coherence", "unit"}, optional
        Equation weights of the diagram: ``"auto"`` takes the coherence weights when every
        FRF has a coherence and at least 10 averages are stated, else unit weights (a note
        says which).
    max_damping_ratio : float, optional
        Diagram poles at or above this damping ratio are dropped [-].

    Returns
    -------
    FRFIdentification

    Raises
    ------
    IdentificationError
        An unknown method or weighting, FRFs of more than one input, a bad band, and what
        the fit refuses.

    Examples
    --------
    >>> from flexarm.identify import FRF
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.arange(1.0, 201.0)
    >>> h = modal_frf(f, [continuous_pole(40.0, 0.01), continuous_pole(120.0, 0.02)])
    >>> frf = FRF(f, h[:, None, None], np.full((200, 1), np.nan), None, 1.0)
    >>> result = identify_frf(frf, method="lscf")
    >>> [round(x.frequency_hz, 3) for x in result.fits]
    [40.0, 120.0]
    """
    if method not in METHODS:
        raise IdentificationError(f"method {method!r} is not one of {', '.join(METHODS)}")
    if lscf_weights not in ("auto", "coherence", "unit"):
        raise IdentificationError(f"lscf_weights {lscf_weights!r} is not one of auto, "
                                  "coherence, unit")
    f, h = _check_matrix(frf)
    finite = np.all(np.isfinite(h), axis=1) & (f > 0)
    if not finite.any():
        raise IdentificationError("the FRFs have no finite bin above 0 Hz")
    lo, hi = (float(f[finite][0]), float(f[finite][-1])) if band is None else band
    notes = []
    n_bad = int(np.count_nonzero(~np.all(np.isfinite(h), axis=1) & (f >= lo) & (f <= hi)))
    if n_bad:
        notes.append(f"{plural(n_bad, 'bin')} where an FRF is not a finite number left out")
    result = None
    if method == "peaks":
        peaks = pick_peaks_frf(frf, n_peaks, band=band, exclude=exclude, prominence=prominence,
                               select=select)
        if len(peaks) < n_peaks:
            notes.append(f"found {len(peaks)} of {plural(n_peaks, 'peak')} in {lo:.6g}-"
                         f"{hi:.6g} Hz with prominence >= {prominence:g} decades")
    else:
        inside = finite & (f >= lo) & (f <= hi)
        n_bins = int(np.count_nonzero(inside))
        orders = _default_orders(n_bins, h.shape[1]) if orders is None else list(orders)
        known = np.all(np.isfinite(np.asarray(frf.coherence)[inside]))
        if lscf_weights == "auto":
            lscf_weights = ("coherence" if known and frf.n_averages is not None
                            and frf.n_averages >= _COHERENCE_WEIGHT_MIN_AVERAGES else "unit")
            averages = ("n_averages not stated" if frf.n_averages is None
                        else plural(frf.n_averages, "average"))
            notes.append(f"lscf weights {lscf_weights} (coherence "
                         f"{'given' if known else 'not given'}, {averages}; coherence weights "
                         f"need >= {_COHERENCE_WEIGHT_MIN_AVERAGES})")
        elif lscf_weights == "coherence" and not known:
            raise IdentificationError("lscf_weights 'coherence': the FRFs have no coherence "
                                      "in the band")
        coherence = np.asarray(frf.coherence) if known else None
        result = lscf(f, h[:, :, None], orders, band=(lo, hi), coherence=coherence,
                      weights="coherence" if lscf_weights == "coherence" else None,
                      max_damping_ratio=max_damping_ratio)
        peaks = _pole_starts(frf, result, exclude)
        if not result.poles:
            notes.append(f"the diagram (orders {orders[0]}-{orders[-1]}) selected no pole in "
                         f"{lo:.6g}-{hi:.6g} Hz")
    fits, shapes = [], None
    if fit and peaks:
        fits, shapes = fit_modes_frf(frf, peaks, band=band, exclude=exclude)
    return FRFIdentification(frf=frf, method=method, peaks=peaks, fits=fits, shapes=shapes,
                             band_hz=(float(lo), float(hi)), notes=tuple(notes), lscf=result)
