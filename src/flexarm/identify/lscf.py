"""Polyreference least-squares complex-frequency estimator (p-LSCF, "PolyMAX").

The array-level core of the stabilisation-diagram identification: from frequencies [Hz] and an
FRF array ``frf`` of shape ``(n_freq, n_outputs, n_inputs)`` it estimates poles over a range of
model orders (:func:`lscf_poles`, :func:`lscf_diagram`), flags each pole stable in frequency,
damping and mode vector against the previous order, selects the physical poles by clustering
the stable ones across orders (:func:`~flexarm.identify.stabilisation.select_poles`), and fits
residues and mode shapes with the poles fixed (:func:`~flexarm.identify.shapes.modal_residues`,
an LSFD fit). :func:`lscf` runs all of it.

The diagram's type, the stability flags, the clustering and the selection are shared with
the subspace estimator and live in :mod:`flexarm.identify.stabilisation`; the residue fit
with the poles fixed (LSFD) and the MAC in :mod:`flexarm.identify.shapes`.
:func:`fit_mode_shapes` runs the estimator and the residue fit on an FRF matrix: the poles
common to every channel and their shapes at the sensors.

Notes
-----
Model (right matrix-fraction description, eq. 1-3 of [2]): for output ``o`` the row
``H_o(w)`` (1 x n_inputs) is ``B_o(z) A(z)^-1`` with ``z = exp(i w dt)``,
``B_o(z) = sum_r z^r beta_{o,r}`` (1 x n_inputs rows) and the common denominator matrix
polynomial ``A(z) = sum_r z^r alpha_r`` (n_inputs x n_inputs), ``r = 0..n`` (``n`` is the
model order). ``dt = 1 / (2 f_top)`` with ``f_top`` the top of the band, so ``w dt`` runs over
``(0, pi]`` ([2], section 2). The linearised error ``w_o(w_f) (B_o - H_o A)`` is linear in the
coefficients; with real coefficients its squared norm is the real quadratic form of the
normal equations ``R_o = Re(X_o^H X_o)``, ``S_o = Re(X_o^H Y_o)``, ``T_o = Re(Y_o^H Y_o)``
(eq. 6 of [1]); eliminating ``beta_o = -R_o^-1 S_o alpha`` leaves the reduced normal equations
``M alpha = 0`` with ``M = 2 sum_o (T_o - S_o^T R_o^-1 S_o)`` (eq. 7-8 of [1]), solved with the
highest coefficient ``alpha_n = I`` (the PolyMAX constraint, eq. 9 of [2]). Here ``M`` is
never formed: the real equations ``[X_o Y_o]`` of each output are triangularised once (QR,
columns interleaved by power so that every lower order is a leading block), each output's
numerator is eliminated by a second small QR, and the stacked remainders are solved by least
squares. That is the same solution as the reduced normal equations with the condition number
of ``M`` square-rooted: on the five-mode synthetic system of the tests, order 40, the worst
relative pole error is 4e-13 this way and 2e-9 by forming and solving ``M``.

The poles are the eigenvalues ``z_k`` of the block companion matrix of ``A(z)`` (scipy.linalg.eig),
``s_k = ln(z_k) / dt``; physical poles of ``H = sum r_k / (i w - s_k) + conj`` have
``|z_k| < 1``. The left eigenvectors give the participation factors ``l_k`` (``l_k^T A(z_k)
= 0``), the right ones ``u_k`` (``A(z_k) u_k = 0``), and ``B(z_k) u_k`` is the mode vector over
the outputs at that order, used for the MAC between orders. Unstable poles (``Re s >= 0``),
poles at or above ``max_damping_ratio`` and poles outside the band are dropped.

Sign convention: ``frf`` as ``flexarm.identify`` builds it, ``H1 = csd(u, y) / welch(u)``
(``E[conj(U) Y]``, time dependence ``exp(+i w t)``), so a stable mode is ``r / (i w - s)`` with
``Re s < 0`` and ``z = exp(s dt)`` lies inside the unit circle for the basis
``exp(+i w dt r)``. Written for the opposite convention (``exp(-i w t)``, i.e. ``conj(H)``),
the same estimator has the basis ``exp(-i w dt r)``; feeding a conjugated FRF to this one puts
every physical pole outside the unit circle, where it is dropped (a test checks it).
Frequency scaling: ``w dt`` is the frequency normalised by the band's top, so the powers
``z^r`` stay on the unit circle and the columns of the equations are of one size.

References
----------
.. [1] P. Guillaume, P. Verboven, S. Vanlanduit, H. Van der Auweraer, B. Peeters, "A
   poly-reference implementation of the least-squares complex frequency-domain estimator",
   Proc. IMAC XXI, Kissimmee (FL), 2003.
.. [2] B. Peeters, H. Van der Auweraer, P. Guillaume, J. Leuridan, "The PolyMAX
   frequency-domain method: a new standard for modal parameter estimation?", Shock and
   Vibration 11 (2004) 395-409. https://doi.org/10.1155/2004/523692
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm import validation
from flexarm._lazy import lazy_module
from flexarm.errors import IdentificationError
from flexarm.identify._arrays import band_mask, check_frf, check_weights, real_imag, unit_rows
from flexarm.identify.shapes import ModeShapes, modal_residues
from flexarm.identify.stabilisation import (
    DEFAULT_MAX_DAMPING_RATIO,
    LSCFResult,
    OrderPoles,
    StabilisationDiagram,
    diagram_from_orders,
    select_poles,
)

if TYPE_CHECKING:
    from flexarm.identify.spectra import FRF

linalg = lazy_module("scipy.linalg")  # on first use: start-up time

__all__ = ["coherence_weights", "fit_mode_shapes", "lscf", "lscf_diagram", "lscf_poles"]


# ---------------------------------------------------------------------------------------------
# equation weights
# ---------------------------------------------------------------------------------------------

# Floor of 1 - gamma^2 in the coherence weights (see coherence_weights).
_UNCOHERENT_FLOOR = 1e-6


def coherence_weights(frf: ArrayLike, coherence: ArrayLike) -> np.ndarray:
    """Equation weights ``1 / std(H)`` of an H1 estimate from its coherence (up to a constant).

    Parameters
    ----------
    frf : array_like of complex, shape (n_freq,) or (n_freq, n_outputs[, n_inputs])
        The H1 estimate [output unit / input unit].
    coherence : array_like, shape of ``frf``, (n_freq, n_outputs) or (n_freq,)
        Its ordinary (or, per output, multiple) coherence ``gamma^2`` [-]
        (``FRF.coherence`` is of shape (n_freq, n_outputs)).

    Returns
    -------
    ndarray, shape (n_freq, n_outputs)
        ``sqrt(gamma^2 / max(1 - gamma^2, 1e-6)) / |H|`` (averaged over the inputs), 0 where
        that is not finite (the 0 Hz bin, a non-finite coherence) or the coherence is 0
        [input unit / output unit]. The floor 1e-6 of ``1 - gamma^2`` gives a bin of
        coherence 1 (noise below the rounding, or one average, where the estimate is 1
        everywhere) the largest weight, 1000 / |H|: the relative standard deviation of H it
        stands for, 0.07 % over one average, is below what a transducer's calibration holds.

    Notes
    -----
    The variance of the H1 estimate over ``n_d`` averages is ``|H|^2 (1 - gamma^2) /
    (2 n_d gamma^2)`` ([3], eq. 9.90), so this is ``1 / std(H)`` times ``1 / sqrt(2 n_d)``, a
    constant that does not change the least-squares solution: the weighting of the
    maximum-likelihood and weighted-LSCF estimators ([1], eq. 4; [2], section 2). Without it the
    cost is the squared error of ``H`` itself, dominated by the largest peak (on a servo
    arm's accelerance, which rises like ``omega^2``, the top mode). With it every bin counts by
    its information: a low-frequency mode of small ``|H|`` weighs as much as a large one, and
    the bins where leakage biases H1 (a mode narrower than the bin: the coherence falls there)
    count less.

    References
    ----------
    .. [3] J. S. Bendat, A. G. Piersol, "Random data: analysis and measurement procedures",
       4th ed., Wiley, 2010.

    Examples
    --------
    >>> import numpy as np
    >>> coherence_weights(np.array([2.0, 0.5j]), np.array([0.8, 0.5]))[:, 0].tolist()
    [1.0, 2.0]
    """
    h = np.asarray(frf)
    h = h[:, None] if h.ndim == 1 else h
    c = np.asarray(coherence, dtype=float)
    if c.ndim == 1 and h.ndim >= 2:
        c = c.reshape((-1,) + (1,) * (h.ndim - 1))
    elif c.ndim == 2 and h.ndim == 3:  # FRF.coherence: one per output
        c = c[:, :, None]
    # A coherence of 1 (noise below the rounding, or a single average) is the most reliable
    # bin, not one to drop: 1 - gamma^2 is floored, so its weight is the largest one allowed.
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.sqrt(c / np.maximum(1.0 - c, _UNCOHERENT_FLOOR)) / np.abs(h)
    w = np.where(np.isfinite(w) & (w >= 0), w, 0.0)
    return w.mean(axis=2) if w.ndim == 3 else w


# ---------------------------------------------------------------------------------------------
# one model order
# ---------------------------------------------------------------------------------------------

def _design(freq_band: np.ndarray, order: int, dt: float) -> np.ndarray:
    """``Omega_r(w_f) = exp(i w_f dt r)``, shape (n_freq, order + 1)."""
    phase = 2 * np.pi * freq_band * dt
    return np.exp(1j * phase[:, None] * np.arange(order + 1)[None, :])


def _triangular_factors(freq_band, h, w, max_order, dt) -> np.ndarray:
    """R factors of each output's real equations for orders up to ``max_order``.

    Columns are interleaved by power, ``[beta_0, alpha_0 (m), beta_1, alpha_1 (m), ...]``, so
    that the factor of order ``n`` is the leading ``(n + 1)(m + 1)`` block of that of
    ``max_order``: one QR of the tall matrix serves every order of a diagram.
    Shape (n_out, k, k) with ``k = (max_order + 1)(m + 1)``.
    """
    n_freq, n_out, m = h.shape
    omega_basis = _design(freq_band, max_order, dt)                      # (n_f, n+1)
    k = (max_order + 1) * (m + 1)
    factors = np.empty((n_out, k, k))
    for o in range(n_out):
        x = w[:, o, None] * omega_basis                                    # X_o
        y = -x[:, :, None] * h[:, o, None, :]                              # Y_o, (n_f, n+1, m)
        xy = np.concatenate([x[:, :, None], y], axis=2).reshape(n_freq, k)
        r = np.linalg.qr(real_imag(xy), mode="r")
        factors[o, :r.shape[0]] = r
        factors[o, r.shape[0]:] = 0.0
    return factors


def _denominator(factors: np.ndarray, order: int, m: int):
    """Solve the reduced problem of order ``order`` with ``alpha_n = I``.

    Eliminating each output's numerator (a second, small QR with the numerator columns first)
    leaves the triangular block ``R_aa`` whose Gram matrix is that output's share of the
    reduced normal matrix ``T - S^T R^-1 S`` of [1]; the blocks of all outputs are stacked and
    solved by least squares. Returns alpha (order + 1, m, m) and beta (n_out, order + 1, m).
    """
    k = (order + 1) * (m + 1)
    cols = np.arange(k).reshape(order + 1, m + 1)
    b_idx, a_idx = cols[:, 0], cols[:, 1:].ravel()
    nb = order + 1
    blocks, eliminations = [], []
    for r_full in factors:
        r2 = np.linalg.qr(r_full[:k, :k][:, np.concatenate([b_idx, a_idx])], mode="r")
        blocks.append(r2[nb:, nb:])
        eliminations.append((r2[:nb, :nb], r2[:nb, nb:]))
    z = np.concatenate(blocks, axis=0)
    nm = order * m
    sol, *_ = np.linalg.lstsq(z[:, :nm], -z[:, nm:], rcond=None)
    alpha = np.concatenate([sol, np.eye(m)], axis=0)                       # ((n+1) m, m)
    beta = np.empty((factors.shape[0], nb, m))
    for o, (r_bb, r_ba) in enumerate(eliminations):
        beta[o] = -linalg.solve_triangular(r_bb, r_ba @ alpha)      # beta_o = -R^-1 S a
    return alpha.reshape(order + 1, m, m), beta


def _companion(alpha: np.ndarray) -> np.ndarray:
    """Block companion matrix of ``A(z) = sum alpha_r z^r`` with ``alpha_n = I``."""
    n, m = alpha.shape[0] - 1, alpha.shape[1]
    c = np.zeros((n * m, n * m))
    if n > 1:
        c[:-m, m:] = np.eye((n - 1) * m)
    c[-m:, :] = -np.concatenate(list(alpha[:-1]), axis=1)
    return c


def lscf_poles(frequency_hz: ArrayLike, frf: ArrayLike, order: int, *,
               weights: ArrayLike | None = None,
               band: tuple[float, float] | None = None,
               max_damping_ratio: float = DEFAULT_MAX_DAMPING_RATIO) -> OrderPoles:
    """p-LSCF poles, participation factors and mode vectors of one model order.

    Parameters
    ----------
    frequency_hz : array_like, shape (n_freq,)
        Frequencies [Hz], increasing; bins at 0 Hz or with a non-finite FRF are skipped.
    frf : array_like, shape (n_freq, n_outputs, n_inputs)
        FRF ``H[f, o, i]`` (``(n_freq,)`` or ``(n_freq, n_outputs)`` for one input)
        [output unit / input unit].
    order : int
        Model order ``n`` >= 1: degree of ``A(z)``, ``n * n_inputs`` poles before the
        conjugate pairs are halved.
    weights : array_like, shape (n_freq,) or (n_freq, n_outputs), optional
        Weight ``w_o(w_f)`` of each output's equation error (eq. 4 of [1]), e.g. the inverse
        standard deviation of H or ``sqrt(coh / (1 - coh))``; default 1.
    band : (float, float), optional
        Frequencies used [Hz]; default all finite bins above 0 Hz. Poles outside it are dropped.
    max_damping_ratio : float, optional
        Poles with a damping ratio at or above this are dropped [-].

    Returns
    -------
    OrderPoles
        Sorted by frequency.

    Raises
    ------
    IdentificationError
        Bad shapes, a band with too few bins for the order.

    Notes
    -----
    See the module docstring: ``z = exp(i w dt)``, ``dt = 1 / (2 f_top)``, reduced normal
    equations of [1] with ``alpha_n = I`` as in [2], block companion eigenproblem.

    References
    ----------
    .. [1] P. Guillaume et al., Proc. IMAC XXI, 2003.
    .. [2] B. Peeters et al., Shock and Vibration 11 (2004) 395-409.

    Examples
    --------
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.linspace(1, 20, 400)
    >>> h = modal_frf(f, [continuous_pole(10.0, 0.02)])          # one mode: 10 Hz, 2 %
    >>> round(float(lscf_poles(f, h, 12).frequency_hz[0]), 6)
    10.0
    """
    frequency_hz, frf = check_frf(frequency_hz, frf)
    w = check_weights(weights, frequency_hz, frf)
    mask, (lo, hi) = band_mask(frequency_hz, frf, band)
    order = _check_order(order, mask.sum(), frf.shape[2], lo, hi)
    dt = 1.0 / (2.0 * hi)
    factors = _triangular_factors(frequency_hz[mask], frf[mask], w[mask], order, dt)
    return _order_poles(factors, order, frf.shape[2], dt, (lo, hi), max_damping_ratio)


def _check_order(order, n_bins: int, m: int, lo: float, hi: float) -> int:
    order = validation.count("order", order)
    if 2 * n_bins < (order + 1) * (m + 1):
        raise IdentificationError(f"band {lo:g}-{hi:g} Hz: {n_bins} bins are too few for "
                                  f"model order {order} with {m} input(s)")
    return order


def _order_poles(factors, order: int, m: int, dt: float, band, max_damping_ratio: float):
    """Poles of one order from the shared triangular factors (see :func:`lscf_poles`)."""
    lo, hi = band
    alpha, beta = _denominator(factors, order, m)
    eigval, vl, vr = linalg.eig(_companion(alpha), left=True, right=True)
    with np.errstate(divide="ignore"):
        s = np.log(eigval.astype(complex)) / dt
    wn = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = -s.real / wn
    f_n = wn / (2 * np.pi)
    keep = (np.isfinite(s) & (s.imag > 0) & (zeta > 0) & (zeta < max_damping_ratio)
            & (f_n >= lo) & (f_n <= hi))
    idx = np.flatnonzero(keep)
    idx = idx[np.argsort(f_n[idx])]
    participation = unit_rows(np.conj(vl[-m:, idx]).T)
    u = vr[:m, idx]                                                        # (m, k)
    zk = eigval[idx]
    powers = zk[None, :] ** np.arange(order + 1)[:, None]                  # (n+1, k)
    b_at = np.einsum("orm,rk->okm", beta, powers)                          # B_o(z_k)
    shape = np.einsum("okm,mk->ko", b_at, u)                               # B(z_k) u_k
    return OrderPoles(order=order, pole=s[idx], frequency_hz=f_n[idx],
                      damping_ratio=zeta[idx], participation=participation,
                      mode_shape=unit_rows(shape))


# ---------------------------------------------------------------------------------------------
# the diagram over model orders and the automatic selection
# ---------------------------------------------------------------------------------------------

def _coherence_like(coherence, frequency_hz, frf) -> np.ndarray:
    """The coherence as given, of shape (n_freq,), (n_freq, n_outputs) (one per output, as
    ``FRF.coherence``) or that of ``frf``; anything else refused."""
    c = np.asarray(coherence, dtype=float)
    if c.shape not in (frequency_hz.shape, frf.shape[:2], frf.shape):
        raise IdentificationError(f"coherence: shape {c.shape} matches neither frequency_hz "
                                  f"{frequency_hz.shape}, (n_freq, n_outputs) {frf.shape[:2]} "
                                  f"nor frf {frf.shape}")
    return c


def lscf_diagram(frequency_hz: ArrayLike, frf: ArrayLike, orders: Iterable[int], *,
                 weights: ArrayLike | str | None = None,
                 band: tuple[float, float] | None = None, f_tol: float = 0.01,
                 zeta_tol: float = 0.05, mac_tol: float = 0.98,
                 max_damping_ratio: float = DEFAULT_MAX_DAMPING_RATIO,
                 coherence: ArrayLike | None = None,
                 f_tol_hz: float | None = None) -> StabilisationDiagram:
    """p-LSCF poles over a range of model orders, flagged stable against the previous order.

    Parameters
    ----------
    frequency_hz : array_like, shape (n_freq,)
        Frequencies [Hz].
    frf : array_like, shape (n_freq, n_outputs, n_inputs)
        FRF [output unit / input unit].
    orders : iterable of int
        Model orders (each >= 1); used in increasing order.
    weights : array_like, shape (n_freq,) or (n_freq, n_outputs), or "coherence", optional
        Equation weights (see :func:`lscf_poles`); ``"coherence"``: the inverse standard
        deviation of H1 from ``coherence`` (:func:`coherence_weights`), the weighting to use
        when the coherence rests on many averages; default 1.
    band : (float, float), optional
        Frequencies fitted [Hz].
    f_tol : float, optional
        Stable in frequency: ``|f - f_prev| < max(f_tol f_prev, f_tol_hz)`` [-] (1 %).
    zeta_tol : float, optional
        Stable in damping: ``|zeta - zeta_prev| / zeta_prev < zeta_tol`` [-] (5 %).
    mac_tol : float, optional
        Stable in vector: ``MAC(psi, psi_prev) > mac_tol`` [-] (0.98); with one output every
        pole passes.
    max_damping_ratio : float, optional
        Poles at or above this damping ratio are dropped [-].
    coherence : array_like, shape (n_freq,), (n_freq, n_outputs) or (n_freq, n_outputs,
        n_inputs), optional
        Coherence of the H1 estimate (``FRF.coherence`` as it is): drawn behind the
        diagram (mean over channels), and the weights with ``weights="coherence"`` [-].
    f_tol_hz : float, optional
        Absolute floor of the frequency tolerance [Hz]; default half the bin width of the
        data in the band. Below ``f_tol_hz / f_tol`` (50 bins) a relative tolerance asks more
        than the data hold: a mode a few bins above 0 Hz moves by a few per cent between orders
        while staying within a fraction of a bin.

    Returns
    -------
    StabilisationDiagram

    Notes
    -----
    "Previous order" is the previous entry of ``orders``; the comparison pole is the one
    nearest in frequency. These are the classic criteria of a stabilisation diagram ([2],
    section 3).

    References
    ----------
    .. [2] B. Peeters et al., Shock and Vibration 11 (2004) 395-409.

    Examples
    --------
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.linspace(1, 20, 400)
    >>> h = modal_frf(f, [continuous_pole(10.0, 0.02)])          # one mode: 10 Hz, 2 %
    >>> d = lscf_diagram(f, h, range(2, 11, 2))
    >>> [round(float(x), 3) for x in d.frequency_hz[d.stable_frequency]]
    [10.0, 10.0, 10.0, 10.0]
    """
    frequency_hz, frf = check_frf(frequency_hz, frf)
    if isinstance(weights, str):
        if weights != "coherence" or coherence is None:
            raise IdentificationError(f"weights: {weights!r} is neither an array nor "
                                      "'coherence' with a coherence given")
        weights = coherence_weights(frf, _coherence_like(coherence, frequency_hz, frf))
    w = check_weights(weights, frequency_hz, frf)
    orders = np.array(sorted({int(n) for n in orders}), dtype=int)
    if orders.size == 0:
        raise IdentificationError("orders: no model order given")
    for name, value in (("f_tol", f_tol), ("zeta_tol", zeta_tol),
                        ("max_damping_ratio", max_damping_ratio)):
        validation.positive(name, value)
    validation.within("mac_tol", mac_tol, 0.0, 1.0)
    mask, band = band_mask(frequency_hz, frf, band)
    if f_tol_hz is None:
        f_tol_hz = 0.5 * float(np.median(np.diff(frequency_hz[mask]))) if mask.sum() > 1 else 0.0
    else:
        validation.nonnegative("f_tol_hz", f_tol_hz)
    m = frf.shape[2]
    for n in orders:
        _check_order(n, mask.sum(), m, *band)
    dt = 1.0 / (2.0 * band[1])
    factors = _triangular_factors(frequency_hz[mask], frf[mask], w[mask], int(orders[-1]), dt)
    if coherence is not None:
        coherence = _coherence_like(coherence, frequency_hz, frf)
        if coherence.ndim > 1:
            coherence = coherence.mean(axis=tuple(range(1, coherence.ndim)))
    per_order = [_order_poles(factors, int(n), m, dt, band, max_damping_ratio)
                 for n in orders]
    return diagram_from_orders(per_order, f_tol=f_tol, zeta_tol=zeta_tol, f_tol_hz=f_tol_hz,
                               mac_tol=mac_tol, frf_frequency_hz=frequency_hz, frf=frf,
                               weights=w, coherence=coherence, band=band)


def lscf(frequency_hz: ArrayLike, frf: ArrayLike, orders: Iterable[int], *,
         weights: ArrayLike | str | None = None,
         band: tuple[float, float] | None = None, f_tol: float = 0.01, zeta_tol: float = 0.05,
         mac_tol: float = 0.98, max_damping_ratio: float = DEFAULT_MAX_DAMPING_RATIO,
         require: Sequence[str] | None = None, min_fraction: float = 0.5,
         cluster_distance: float | None = None, expected_hz: ArrayLike | None = None,
         coherence: ArrayLike | None = None, residual_powers: Sequence[int] = (-2, 0, 2),
         f_tol_hz: float | None = None, min_contribution: float = 0.0,
         model_support: float | None = None) -> LSCFResult:
    """p-LSCF stabilisation diagram and automatic selection of the physical poles.

    Parameters
    ----------
    frequency_hz : array_like, shape (n_freq,)
        Frequencies [Hz].
    frf : array_like, shape (n_freq, n_outputs, n_inputs)
        FRF, averaged by the caller [output unit / input unit].
    orders : iterable of int
        Model orders of the diagram.
    weights : array_like, shape (n_freq,) or (n_freq, n_outputs), optional
        Equation weights (see :func:`lscf_poles`), or ``"coherence"`` for the inverse standard
        deviation of H1 (:func:`coherence_weights`, see :func:`lscf_diagram`); default 1.
    band : (float, float), optional
        Frequencies fitted [Hz].
    f_tol, zeta_tol, mac_tol : float, optional
        Stability criteria (see :func:`lscf_diagram`) [-].
    f_tol_hz : float, optional
        Absolute floor of the frequency tolerance (see :func:`lscf_diagram`) [Hz].
    max_damping_ratio : float, optional
        Poles at or above this damping ratio are dropped [-].
    require : sequence of str, optional
        Stability flags a pole needs for the selection (see
        :func:`~flexarm.identify.stabilisation.select_poles`).
    min_fraction, cluster_distance : float, optional
        Selection rule (see :func:`~flexarm.identify.stabilisation.select_poles`) [-].
    expected_hz : array_like, shape (n_modes, 3), optional
        Model frequencies (centre, low, high) [Hz], e.g. the exact model's with their
        intervals.
    coherence : array_like, optional
        Coherence of the H1 estimate [-]: drawn behind the diagram, and the weights with
        ``weights="coherence"``.
    residual_powers : sequence of int, optional
        Residual terms of the residue fit (see :func:`~flexarm.identify.shapes.modal_residues`).
    min_contribution : float, optional
        Smallest peak of a selected mode's own term relative to the measured FRF (see
        :func:`select_poles`) [-]; default 0 (off).
    model_support : float, optional
        With ``expected_hz``: select a pole where the model predicts a mode and no cluster
        passed the count, if the diagram's poles in that mode's interval carry the FRF (their
        term peaks at ``model_support`` times ``||H||`` or more; see
        :func:`~flexarm.identify.stabilisation.select_poles`) [-]; default None (off).

    Returns
    -------
    LSCFResult

    Notes
    -----
    Keep the number of unknowns of the highest order, ``(n + 1)(n_inputs + 1)`` per output,
    well below the ``2 n_bins`` real equations of the band: near that limit the estimator fits
    the noise and noise poles repeat too. On the shipped hammer record (128 bins in
    600-1000 Hz, one channel) orders 2-60 select five poles and orders 2-120 (242 unknowns for
    256 equations) eight.

    References
    ----------
    .. [1] P. Guillaume, P. Verboven, S. Vanlanduit, H. Van der Auweraer, B. Peeters, "A
       poly-reference implementation of the least-squares complex frequency-domain
       estimator", Proc. IMAC XXI, 2003.
    .. [2] B. Peeters, H. Van der Auweraer, P. Guillaume, J. Leuridan, "The PolyMAX
       frequency-domain method: a new standard for modal parameter estimation?", Shock and
       Vibration 11 (2004) 395-409.

    Examples
    --------
    >>> from flexarm.identify.shapes import continuous_pole, modal_frf
    >>> f = np.linspace(1, 20, 400)
    >>> h = modal_frf(f, [continuous_pole(10.0, 0.02)])          # one mode: 10 Hz, 2 %
    >>> res = lscf(f, h, range(2, 21))
    >>> [round(p.frequency_hz, 6) for p in res.poles]
    [10.0]
    """
    diagram = lscf_diagram(frequency_hz, frf, orders, weights=weights, band=band, f_tol=f_tol,
                            zeta_tol=zeta_tol, mac_tol=mac_tol, max_damping_ratio=max_damping_ratio,
                            coherence=coherence, f_tol_hz=f_tol_hz)
    poles = select_poles(diagram, require=require, min_fraction=min_fraction,
                         cluster_distance=cluster_distance,
                         expected_hz=expected_hz, residual_powers=residual_powers,
                         min_contribution=min_contribution, model_support=model_support)
    return LSCFResult.of(diagram, poles, expected_hz)


# ---------------------------------------------------------------------------------------------
# several channels: the common poles and their shapes
# ---------------------------------------------------------------------------------------------

def fit_mode_shapes(estimate: FRF, *, band: tuple[float, float] | None = None,
                    bands: Sequence[tuple[float, float]] | None = None,
                    orders: Iterable[int] = range(2, 41, 2),
                    poles: Sequence[complex] | None = None,
                    residual_powers: Sequence[int] = (-2, 0, 2)) -> ModeShapes:
    """Common poles across all channels and a residue per channel: the shapes at the sensors.

    Parameters
    ----------
    estimate : FRF
        The FRF matrix (:func:`flexarm.identify.frf_matrix`).
    band : (float, float), optional
        Frequencies fitted [Hz] (one band); or give ``bands``.
    bands : sequence of (float, float), optional
        Several bands [Hz], each fitted on its own (poles and residues): an unweighted
        least-squares fit over decades of an accelerance is ruled by its high-frequency end,
        so a mode an order of magnitude below the others needs its own band.
    orders : iterable of int, optional
        Model orders of the p-LSCF stabilisation diagram (:func:`lscf`); orders too high for
        a band's bins are dropped.
    poles : sequence of complex, optional
        Continuous poles [rad/s] to use instead (e.g. from :func:`flexarm.identify.fit_modes`)
        with one ``band``; then ``orders`` is not used.
    residual_powers : sequence of int, optional
        Residual terms of the residue fit (:func:`flexarm.identify.shapes.modal_residues`).

    Returns
    -------
    ModeShapes
        Sorted by frequency; the shape of each mode is its residue column (one input) or the
        first left singular vector of its residue matrix (two inputs).

    Raises
    ------
    IdentificationError
        Neither or both of ``band`` and ``bands``, no pole found in a band, and what the
        residue fit refuses.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from flexarm.identify import frf_matrix
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(40000)
    >>> b, a = signal.iirpeak(10.0, 20.0, fs=100.0)
    >>> x = signal.lfilter(b, a, u)
    >>> est = frf_matrix(u, np.stack([x, -0.5 * x], axis=1), 100.0, nperseg=1024)
    >>> fit = fit_mode_shapes(est, band=(5.0, 15.0), orders=range(2, 12, 2))
    >>> fit.frequency_hz.round(1), fit.mode_shape.real.round(3)
    (array([10.]), array([[ 0.894, -0.447]]))
    """
    if (band is None) == (bands is None):
        raise IdentificationError("give one band or several bands, not both or neither")
    if bands is None:
        bands = [band]
    if poles is not None and len(bands) != 1:
        raise IdentificationError("poles: give them with one band")
    orders = list(orders)
    n_in = estimate.frf.shape[2]
    all_poles, all_shapes, all_residues = [], [], []
    for lo, hi in bands:
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise IdentificationError(f"band {lo!r}:{hi!r} Hz must have 0 < low < high")
        if poles is None:
            n_bins = int(np.sum((estimate.frequency_hz >= lo) & (estimate.frequency_hz <= hi)))
            usable = [o for o in orders if (o + 1) * (n_in + 1) < 2 * n_bins]
            if not usable:
                raise IdentificationError(f"band {lo:g}-{hi:g} Hz: {n_bins} bins are too few "
                                          "for any of the model orders")
            result = lscf(estimate.frequency_hz, estimate.frf, usable, band=(lo, hi),
                          residual_powers=residual_powers)
            pole = np.array([p.pole for p in result.poles], dtype=complex)
        else:
            pole = np.atleast_1d(np.asarray(poles, dtype=complex))
        if pole.size == 0:
            raise IdentificationError(f"no physical pole found in {lo:g}-{hi:g} Hz")
        fit = modal_residues(estimate.frequency_hz, estimate.frf, pole, band=(lo, hi),
                             residual_powers=residual_powers)
        all_poles.append(pole)
        all_shapes.append(fit.mode_shape)
        all_residues.append(fit.residues)
    pole = np.concatenate(all_poles)
    order = np.argsort(np.abs(pole))
    return ModeShapes.from_poles(pole[order], np.concatenate(all_shapes)[order],
                                 np.concatenate(all_residues)[order])
