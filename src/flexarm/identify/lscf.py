"""Polyreference least-squares complex-frequency estimator (p-LSCF, "PolyMAX").

The array-level core of the stabilisation-diagram identification: from frequencies [Hz] and an
FRF array ``frf`` of shape ``(n_freq, n_outputs, n_inputs)`` it estimates poles over a range of
model orders (:func:`lscf_poles`, :func:`stabilisation`), flags each pole stable in frequency,
damping and mode vector against the previous order, selects the physical poles by clustering
the stable ones across orders (:func:`select_poles`), and fits residues and mode shapes with
the poles fixed (:func:`modal_residues`, an LSFD fit). :func:`lscf` runs all of it.

Self-contained (numpy/scipy; pandas and matplotlib imported inside the methods that need them)
so that it can move into an identification subpackage unchanged.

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
poles above ``max_damping`` and poles outside the band are dropped.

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
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike
from scipy.cluster import hierarchy

from flexarm import validation
from flexarm.errors import IdentificationError, ParameterError

if TYPE_CHECKING:
    from flexarm.identify import Peak

__all__ = ["LSCFResult", "ModalResidues", "OrderPoles", "SelectedPole", "StabilisationDiagram",
           "coherence_weights", "fit_start", "lscf", "lscf_poles", "mac", "modal_residues",
           "select_poles", "stabilisation"]


# ---------------------------------------------------------------------------------------------
# input checks
# ---------------------------------------------------------------------------------------------

# Floor of 1 - gamma^2 in the coherence weights (see coherence_weights).
_UNCOHERENT_FLOOR = 1e-6

def _check_frf(frequency_hz, frf) -> tuple[np.ndarray, np.ndarray]:
    frequency_hz = np.asarray(frequency_hz, dtype=float)
    frf = np.asarray(frf)
    if frequency_hz.ndim != 1 or frequency_hz.size < 2:
        raise IdentificationError(f"frequency_hz: need a 1-D array of at least 2 frequencies, "
                                  f"got shape {frequency_hz.shape}")
    if frf.ndim == 1:
        frf = frf[:, None, None]
    elif frf.ndim == 2:
        frf = frf[:, :, None]
    if frf.ndim != 3 or frf.shape[0] != frequency_hz.size:
        raise IdentificationError(f"frf: shape {frf.shape} is not (n_freq={frequency_hz.size}, "
                                  "n_outputs, n_inputs)")
    if np.any(np.diff(frequency_hz) <= 0):
        raise IdentificationError("frequency_hz: frequencies are not strictly increasing")
    return frequency_hz, frf.astype(complex)


def _check_weights(weights, frequency_hz, frf) -> np.ndarray:
    """Weights as (n_freq, n_outputs), all finite and >= 0."""
    n_freq, n_out = frf.shape[:2]
    if weights is None:
        return np.ones((n_freq, n_out))
    w = np.asarray(weights, dtype=float)
    if w.shape == (n_freq,):
        w = np.repeat(w[:, None], n_out, axis=1)
    if w.shape != (n_freq, n_out):
        raise IdentificationError(f"weights: shape {np.shape(weights)} is not (n_freq,) or "
                                  f"(n_freq, n_outputs) = {(n_freq, n_out)}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise IdentificationError("weights: not all finite and >= 0")
    return w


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


def _band_mask(frequency_hz, frf, band) -> tuple[np.ndarray, tuple[float, float]]:
    finite = np.all(np.isfinite(frf), axis=(1, 2)) & (frequency_hz > 0)
    if band is None:
        if not finite.any():
            raise IdentificationError("frf: no finite value above 0 Hz")
        lo, hi = float(frequency_hz[finite][0]), float(frequency_hz[finite][-1])
    else:
        lo, hi = (float(b) for b in band)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise IdentificationError(f"band: {band!r} is not 0 <= low < high [Hz]")
    mask = finite & (frequency_hz >= lo) & (frequency_hz <= hi)
    return mask, (lo, hi)


# ---------------------------------------------------------------------------------------------
# one model order
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class OrderPoles:
    """Poles of one model order (stable, in band), from :func:`lscf_poles`.

    Attributes
    ----------
    order : int
        Model order ``n`` (degree of the matrix polynomials).
    pole : ndarray of complex, shape (k,)
        Continuous poles ``s = ln(z) / dt`` [rad/s], positive imaginary part.
    frequency_hz : ndarray, shape (k,)
        Undamped natural frequency ``|s| / 2 pi`` [Hz].
    damping_ratio : ndarray, shape (k,)
        ``-Re(s) / |s|`` [-].
    participation : ndarray of complex, shape (k, n_inputs)
        Participation factors ``l_k`` (left null vectors of ``A(z_k)``, unit norm).
    mode_shape : ndarray of complex, shape (k, n_outputs)
        ``B(z_k) u_k`` (unit norm): the mode vector over the outputs at this order.
    """

    order: int
    pole: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    participation: np.ndarray
    mode_shape: np.ndarray

    def to_dataframe(self):
        """The poles as a table, one row per pole.

        Returns
        -------
        pandas.DataFrame
            Columns order, frequency_hz, damping_ratio, pole_real, pole_imag [rad/s].
        """
        import pandas as pd

        return pd.DataFrame({"order": np.full(self.pole.size, self.order),
                             "frequency_hz": self.frequency_hz,
                             "damping_ratio": self.damping_ratio,
                             "pole_real": self.pole.real, "pole_imag": self.pole.imag})


def _design(freq_band: np.ndarray, order: int, dt: float) -> np.ndarray:
    """``Omega_r(w_f) = exp(i w_f dt r)``, shape (n_freq, order + 1)."""
    phase = 2 * np.pi * freq_band * dt
    return np.exp(1j * phase[:, None] * np.arange(order + 1)[None, :])


def _real(a: np.ndarray) -> np.ndarray:
    return np.concatenate([a.real, a.imag], axis=0)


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
        r = np.linalg.qr(_real(xy), mode="r")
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
        beta[o] = -scipy.linalg.solve_triangular(r_bb, r_ba @ alpha)      # beta_o = -R^-1 S a
    return alpha.reshape(order + 1, m, m), beta


def _companion(alpha: np.ndarray) -> np.ndarray:
    """Block companion matrix of ``A(z) = sum alpha_r z^r`` with ``alpha_n = I``."""
    n, m = alpha.shape[0] - 1, alpha.shape[1]
    c = np.zeros((n * m, n * m))
    if n > 1:
        c[:-m, m:] = np.eye((n - 1) * m)
    c[-m:, :] = -np.concatenate(list(alpha[:-1]), axis=1)
    return c


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)


def lscf_poles(frequency_hz: ArrayLike, frf: ArrayLike, order: int, *,
               weights: ArrayLike | None = None,
               band: tuple[float, float] | None = None, max_damping: float = 0.2) -> OrderPoles:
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
    max_damping : float, optional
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
    >>> import numpy as np
    >>> f = np.linspace(1, 20, 400)
    >>> s = 2 * np.pi * 10 * (-0.02 + 1j * np.sqrt(1 - 0.02**2))  # 10 Hz, 2 %
    >>> h = 1 / (2j * np.pi * f - s) + 1 / (2j * np.pi * f - np.conj(s))
    >>> round(float(lscf_poles(f, h, 12).frequency_hz[0]), 6)
    10.0
    """
    frequency_hz, frf = _check_frf(frequency_hz, frf)
    w = _check_weights(weights, frequency_hz, frf)
    mask, (lo, hi) = _band_mask(frequency_hz, frf, band)
    order = _check_order(order, mask.sum(), frf.shape[2], lo, hi)
    dt = 1.0 / (2.0 * hi)
    factors = _triangular_factors(frequency_hz[mask], frf[mask], w[mask], order, dt)
    return _order_poles(factors, order, frf.shape[2], dt, (lo, hi), max_damping)


def _check_order(order, n_bins: int, m: int, lo: float, hi: float) -> int:
    order = validation.count("order", order)
    if 2 * n_bins < (order + 1) * (m + 1):
        raise IdentificationError(f"band {lo:g}-{hi:g} Hz: {n_bins} bins are too few for "
                                  f"model order {order} with {m} input(s)")
    return order


def _order_poles(factors, order: int, m: int, dt: float, band, max_damping: float):
    """Poles of one order from the shared triangular factors (see :func:`lscf_poles`)."""
    lo, hi = band
    alpha, beta = _denominator(factors, order, m)
    eigval, vl, vr = scipy.linalg.eig(_companion(alpha), left=True, right=True)
    with np.errstate(divide="ignore"):
        s = np.log(eigval.astype(complex)) / dt
    wn = np.abs(s)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = -s.real / wn
    f_n = wn / (2 * np.pi)
    keep = (np.isfinite(s) & (s.imag > 0) & (zeta > 0) & (zeta < max_damping)
            & (f_n >= lo) & (f_n <= hi))
    idx = np.flatnonzero(keep)
    idx = idx[np.argsort(f_n[idx])]
    participation = _unit(np.conj(vl[-m:, idx]).T)
    u = vr[:m, idx]                                                        # (m, k)
    zk = eigval[idx]
    powers = zk[None, :] ** np.arange(order + 1)[:, None]                  # (n+1, k)
    b_at = np.einsum("orm,rk->okm", beta, powers)                          # B_o(z_k)
    shape = np.einsum("okm,mk->ko", b_at, u)                               # B(z_k) u_k
    return OrderPoles(order=order, pole=s[idx], frequency_hz=f_n[idx],
                      damping_ratio=zeta[idx], participation=participation,
                      mode_shape=_unit(shape))


def mac(a: ArrayLike, b: ArrayLike) -> np.ndarray:
    """Modal assurance criterion ``|a^H b|^2 / (|a|^2 |b|^2)`` of complex vectors.

    Parameters
    ----------
    a, b : array_like, shape (..., n)
        Mode vectors (broadcast against each other) [-].

    Returns
    -------
    ndarray
        MAC in [0, 1], shape of the broadcast leading axes.

    Examples
    --------
    >>> float(mac([1, 1j], [2, 2j])), float(mac([1, 0], [0, 1]))
    (1.0, 0.0)
    """
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    num = np.abs(np.sum(np.conj(a) * b, axis=-1)) ** 2
    den = np.sum(np.abs(a) ** 2, axis=-1) * np.sum(np.abs(b) ** 2, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, 0.0)


# ---------------------------------------------------------------------------------------------
# residues with the poles fixed (LSFD)
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class ModalResidues:
    """Residues and mode shapes with the poles fixed, from :func:`modal_residues`.

    Attributes
    ----------
    pole : ndarray of complex, shape (k,)
        The fixed poles [rad/s].
    residues : ndarray of complex, shape (k, n_outputs, n_inputs)
        ``R_k`` of ``H = sum_k R_k / (i w - s_k) + conj(R_k) / (i w - conj(s_k)) + residuals``
        [output unit / input unit · rad/s].
    mode_shape : ndarray of complex, shape (k, n_outputs)
        First left singular vector of each ``R_k`` (its only column with one input), unit norm,
        largest component real and positive.
    residual_powers : tuple of int
        Powers ``p`` of the residual terms ``c_p (i w / w_c)^p``.
    residual_coefficients : ndarray, shape (n_residual_terms, n_outputs, n_inputs)
        Their real coefficients ``c_p`` [output unit / input unit].
    omega_c : float
        Reference frequency ``w_c`` of the residual terms (centre of the band) [rad/s].
    """

    pole: np.ndarray
    residues: np.ndarray
    mode_shape: np.ndarray
    residual_powers: tuple[int, ...]
    residual_coefficients: np.ndarray
    omega_c: float

    def to_dataframe(self):
        """The residues as a table, one row per pole, output and input.

        Returns
        -------
        pandas.DataFrame
            Columns mode (index of the pole), output, input, frequency_hz, damping_ratio,
            residue_real, residue_imag [output unit / input unit · rad/s].
        """
        import pandas as pd

        k, n_out, m = self.residues.shape
        mode, out, inp = np.meshgrid(np.arange(k), np.arange(n_out), np.arange(m),
                                     indexing="ij")
        wn = np.abs(self.pole)
        with np.errstate(invalid="ignore", divide="ignore"):
            zeta = -self.pole.real / wn
        r = self.residues.ravel()
        return pd.DataFrame({"mode": mode.ravel(), "output": out.ravel(), "input": inp.ravel(),
                             "frequency_hz": (wn / (2 * np.pi))[mode.ravel()],
                             "damping_ratio": zeta[mode.ravel()],
                             "residue_real": r.real, "residue_imag": r.imag})

    def synthesize(self, frequency_hz) -> np.ndarray:
        """The fitted FRF at ``frequency_hz`` [Hz], shape (n_freq, n_outputs, n_inputs).

        Parameters
        ----------
        frequency_hz : array_like, shape (n_freq,)
            Frequencies [Hz].
        """
        iw = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            h = np.einsum("fk,kom->fom", 1 / (iw[:, None] - self.pole[None, :]), self.residues)
            h = h + np.einsum("fk,kom->fom", 1 / (iw[:, None] - np.conj(self.pole)[None, :]),
                              np.conj(self.residues))
            for p, c in zip(self.residual_powers, self.residual_coefficients):
                h = h + ((iw / self.omega_c) ** p)[:, None, None] * c[None]
        return h


def _phase_normalised(v: np.ndarray) -> np.ndarray:
    v = _unit(v)
    big = np.argmax(np.abs(v), axis=-1)
    ref = np.take_along_axis(v, big[..., None], axis=-1)
    return v * np.conj(ref) / np.where(np.abs(ref) > 0, np.abs(ref), 1.0)


def modal_residues(frequency_hz: ArrayLike, frf: ArrayLike, poles: ArrayLike, *,
                   weights: ArrayLike | None = None,
                   band: tuple[float, float] | None = None,
                   residual_powers: Sequence[int] = (-2, 0, 2)) -> ModalResidues:
    """Least-squares residues and residual terms with the poles fixed (LSFD).

    Parameters
    ----------
    frequency_hz : array_like, shape (n_freq,)
        Frequencies [Hz].
    frf : array_like, shape (n_freq, n_outputs, n_inputs)
        FRF [output unit / input unit].
    poles : array_like of complex, shape (k,)
        Continuous poles ``s_k`` [rad/s] (their conjugates are added).
    weights : array_like, shape (n_freq,) or (n_freq, n_outputs), optional
        Weight of each equation (as in :func:`lscf_poles`); default 1.
    band : (float, float), optional
        Frequencies fitted [Hz]; default all finite bins above 0 Hz.
    residual_powers : sequence of int, optional
        Residual terms ``c_p (i w / w_c)^p`` with real ``c_p``, ``w_c`` the band centre:
        ``-2`` the lower residual of a receptance (modes below the band), ``0`` a constant
        (upper residual of a receptance, lower one of an accelerance), ``2`` the upper residual
        of an accelerance. ``()`` fits the modes alone.

    Returns
    -------
    ModalResidues

    Notes
    -----
    The model, real-linear in ``Re R_k``, ``Im R_k`` and ``c_p``, is fitted to the real and
    imaginary parts of each FRF by ``numpy.linalg.lstsq``; every output and input has the same
    columns, so one solve per output gives all its inputs. This is the least-squares
    frequency-domain (LSFD) step of [2], with full residue matrices rather than mode shapes
    times fixed participation factors.

    References
    ----------
    .. [2] B. Peeters et al., Shock and Vibration 11 (2004) 395-409.

    Examples
    --------
    >>> import numpy as np
    >>> f = np.linspace(1, 20, 400)
    >>> s = 2 * np.pi * 10 * (-0.02 + 1j * np.sqrt(1 - 0.02**2))  # 10 Hz, 2 %
    >>> h = 3j / (2j * np.pi * f - s) - 3j / (2j * np.pi * f - np.conj(s))
    >>> fit = modal_residues(f, h, [s], residual_powers=())
    >>> r = complex(fit.residues[0, 0, 0])
    >>> round(abs(r.real), 9), round(r.imag, 9)
    (0.0, 3.0)
    """
    frequency_hz, frf = _check_frf(frequency_hz, frf)
    w = _check_weights(weights, frequency_hz, frf)
    mask, (lo, hi) = _band_mask(frequency_hz, frf, band)
    poles = np.atleast_1d(np.asarray(poles, dtype=complex))
    powers = tuple(int(p) for p in residual_powers)
    n_col = 2 * poles.size + len(powers)
    if 2 * mask.sum() < n_col:
        raise IdentificationError(f"band {lo:g}-{hi:g} Hz: {mask.sum()} bins are too few for "
                                  f"{poles.size} poles and {len(powers)} residual terms")
    iw = 2j * np.pi * frequency_hz[mask]
    omega_c = float(np.pi * (lo + hi)) if lo > 0 else float(np.pi * hi)
    a = 1 / (iw[:, None] - poles[None, :])
    b = 1 / (iw[:, None] - np.conj(poles)[None, :])
    cols = [a + b, 1j * (a - b)] + [((iw / omega_c) ** p)[:, None] for p in powers]
    g = np.concatenate(cols, axis=1)                                      # (n_f, n_col)
    n_out, m = frf.shape[1:]
    k = poles.size
    residues = np.empty((k, n_out, m), complex)
    coeff = np.empty((len(powers), n_out, m))
    h = frf[mask]
    for o in range(n_out):
        wo = w[mask, o][:, None]
        sol, *_ = np.linalg.lstsq(_real(wo * g), _real(wo * h[:, o, :]), rcond=None)
        residues[:, o, :] = sol[:k] + 1j * sol[k:2 * k]
        coeff[:, o, :] = sol[2 * k:]
    if m == 1:
        shape = residues[:, :, 0]
    else:
        shape = np.array([np.linalg.svd(r)[0][:, 0] for r in residues]).reshape(k, n_out)
    return ModalResidues(pole=poles, residues=residues, mode_shape=_phase_normalised(shape),
                         residual_powers=powers, residual_coefficients=coeff, omega_c=omega_c)


# ---------------------------------------------------------------------------------------------
# stabilisation across orders
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class StabilisationDiagram:
    """Poles over model orders with their stability flags, from :func:`stabilisation`.

    One entry per pole (all orders concatenated, in order then frequency), so the diagram is
    one table (:meth:`to_dataframe`).

    Attributes
    ----------
    orders : ndarray of int
        The model orders, increasing.
    order : ndarray of int, shape (n_poles,)
        Model order of each pole.
    pole : ndarray of complex, shape (n_poles,)
        Continuous poles [rad/s].
    frequency_hz, damping_ratio : ndarray, shape (n_poles,)
        Undamped natural frequency [Hz] and damping ratio [-].
    mode_shape : ndarray of complex, shape (n_poles, n_outputs)
        Mode vector at that order (unit norm).
    participation : ndarray of complex, shape (n_poles, n_inputs)
        Participation factors at that order (unit norm).
    mac_previous : ndarray, shape (n_poles,)
        MAC with the nearest-frequency pole of the previous order (NaN at the first order or
        when the previous order has no pole).
    stable_frequency, stable_damping, stable_vector : ndarray of bool, shape (n_poles,)
        Relative frequency change < ``f_tol``, relative damping change < ``zeta_tol``, MAC >
        ``mac_tol`` against that pole (``stable_vector`` is True with one output: a single
        output has no mode vector to compare).
    f_tol, zeta_tol, mac_tol : float
        The criteria used.
    f_tol_hz : float
        Absolute floor of the frequency tolerance [Hz] (``stable_frequency`` is
        ``|f - f_prev| < max(f_tol f_prev, f_tol_hz)``).
    frf_frequency_hz : ndarray, shape (n_freq,)
        Frequencies of the data [Hz] (``frequency_hz`` are the poles').
    frf : ndarray of complex, shape (n_freq, n_outputs, n_inputs)
        The FRF the poles were estimated from.
    weights : ndarray, shape (n_freq, n_outputs)
        The equation weights used.
    coherence : ndarray, shape (n_freq,) or None
        Coherence to draw behind the poles (mean over channels), if given.
    band : (float, float)
        Frequencies fitted [Hz].
    """

    orders: np.ndarray
    order: np.ndarray
    pole: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    mode_shape: np.ndarray
    participation: np.ndarray
    mac_previous: np.ndarray
    stable_frequency: np.ndarray
    stable_damping: np.ndarray
    stable_vector: np.ndarray
    f_tol: float
    zeta_tol: float
    mac_tol: float
    f_tol_hz: float
    frf_frequency_hz: np.ndarray
    frf: np.ndarray
    weights: np.ndarray
    coherence: np.ndarray | None
    band: tuple[float, float]

    @property
    def stable(self) -> np.ndarray:
        """Stable in frequency, damping and vector (bool, shape (n_poles,))."""
        return self.stable_frequency & self.stable_damping & self.stable_vector

    def at_order(self, order: int) -> np.ndarray:
        """Indices of the poles of one model order.

        Parameters
        ----------
        order : int
            A model order of :attr:`orders`.
        """
        return np.flatnonzero(self.order == order)

    def to_dataframe(self):
        """The diagram as a table, one row per pole (CSV-able with ``.to_csv``).

        Returns
        -------
        pandas.DataFrame
            Columns order, frequency_hz, damping_ratio, mac_previous, stable_frequency,
            stable_damping, stable_vector, stable.
        """
        import pandas as pd

        return pd.DataFrame({
            "order": self.order, "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio, "mac_previous": self.mac_previous,
            "stable_frequency": self.stable_frequency, "stable_damping": self.stable_damping,
            "stable_vector": self.stable_vector, "stable": self.stable})

    def plot(self, ax=None, *, selected: Sequence[SelectedPole] = (),
             expected_hz=None, reference_hz: Mapping[str, ArrayLike] | None = None):
        """Draw the stabilisation diagram: poles by order over frequency, the FRF behind.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; default a new :class:`matplotlib.figure.Figure` (no pyplot state).
        selected : sequence of SelectedPole, optional
            Poles to highlight (vertical line and star at their median order; a
            model-supported pole, ``support="model"``, an open star on a dashed line).
        expected_hz : array_like, shape (n_modes, 3), optional
            Model frequencies (centre, low, high) [Hz]: a dotted line and a shaded interval.
        reference_hz : mapping of str to array_like, optional
            Further model frequencies [Hz] drawn as dashed vertical lines, one colour per
            label (e.g. ``{"exact clamped": ..., "closed loop": ...}``).

        Returns
        -------
        matplotlib.axes.Axes
            The diagram's axes (its twins hold the FRF and the coherence).
        """
        if ax is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            fig = Figure(figsize=(9, 6), layout="constrained")
            FigureCanvasAgg(fig)
            ax = fig.add_subplot()
        lo, hi = self.band
        shown = (self.frf_frequency_hz >= lo) & (self.frf_frequency_hz <= hi)
        ax_h = ax.twinx()
        ax_h.semilogy(self.frf_frequency_hz[shown], np.sum(np.abs(self.frf[shown]), axis=(1, 2)),
                      color="0.6", lw=1, zorder=0, label="sum |H|")
        ax_h.set_ylabel("sum of |H|")
        if self.coherence is not None:
            ax_c = ax.twinx()
            ax_c.spines.right.set_position(("axes", 1.1))
            ax_c.plot(self.frf_frequency_hz[shown], self.coherence[shown], color="C9", lw=0.8,
                      alpha=0.6, label="coherence")
            ax_c.set_ylim(0, 1.05)
            ax_c.set_ylabel("coherence", color="C9")
        ax.set_zorder(ax_h.get_zorder() + 2)
        ax.patch.set_visible(False)
        if lo > 0 and hi >= 10 * lo:
            # a band of a decade or more: on a linear axis its lowest modes crowd together
            ax.set_xscale("log")
        sf, sd, sv = self.stable_frequency, self.stable_damping, self.stable_vector
        if self.frf.shape[1] == 1:
            sv = np.zeros_like(sv)          # one output: no vector to be stable in
        groups = [(~sf, ".", "0.5", "new / unstable"),
                  (sf & ~sd & ~sv, "+", "C1", "stable frequency"),
                  (sf & sd & ~sv, "x", "C2", "stable frequency, damping"),
                  (sf & ~sd & sv, "^", "C4", "stable frequency, vector"),
                  (sf & sd & sv, "o", "C0", "stable frequency, damping, vector")]
        for mask, marker, color, label in groups:
            if mask.any():
                ax.plot(self.frequency_hz[mask], self.order[mask], marker, color=color, ms=5,
                        ls="none", mfc="none" if marker == "o" else color, label=label)
        if expected_hz is not None:
            for i, (f, f_lo, f_hi) in enumerate(_check_expected(expected_hz)):
                ax.axvspan(f_lo, f_hi, color="C3", alpha=0.08, lw=0)
                ax.axvline(f, color="C3", ls=":", lw=1, label="model" if i == 0 else None)
        for k, (label, freqs) in enumerate((reference_hz or {}).items()):
            for i, f in enumerate(np.atleast_1d(np.asarray(freqs, dtype=float))):
                if lo <= f <= hi:
                    ax.axvline(f, color=("C5", "C6", "C8")[k % 3], ls="--", lw=1,
                               label=label if i == 0 else None)
        labelled = set()
        for p in selected:
            by_model = p.support == "model"
            label = "selected (model-supported)" if by_model else "selected"
            ax.axvline(p.frequency_hz, color="k", lw=0.8, alpha=0.6, ls="--" if by_model
                       else "-")
            ax.plot(p.frequency_hz, p.median_order, "*", color="C3", ms=14, mec="k",
                    mfc="none" if by_model else "C3",
                    label=None if label in labelled else label)
            labelled.add(label)
        ax.set_xlim(lo, hi)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("model order")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=4, fontsize="small")
        return ax


def _coherence_like(coherence, frequency_hz, frf) -> np.ndarray:
    """The coherence as given, of shape (n_freq,), (n_freq, n_outputs) (one per output, as
    ``FRF.coherence``) or that of ``frf``; anything else refused."""
    c = np.asarray(coherence, dtype=float)
    if c.shape not in (frequency_hz.shape, frf.shape[:2], frf.shape):
        raise IdentificationError(f"coherence: shape {c.shape} matches neither frequency_hz "
                                  f"{frequency_hz.shape}, (n_freq, n_outputs) {frf.shape[:2]} "
                                  f"nor frf {frf.shape}")
    return c


def _nearest(f_prev: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Index into sorted ``f_prev`` of the frequency nearest each ``f``."""
    j = np.clip(np.searchsorted(f_prev, f), 1, f_prev.size - 1) if f_prev.size > 1 else \
        np.zeros(f.size, int)
    if f_prev.size > 1:
        left = np.abs(f - f_prev[j - 1]) <= np.abs(f_prev[j] - f)
        j = np.where(left, j - 1, j)
    return j


def stabilisation(frequency_hz: ArrayLike, frf: ArrayLike, orders: Iterable[int], *,
                  weights: ArrayLike | str | None = None,
                  band: tuple[float, float] | None = None, f_tol: float = 0.01,
                  zeta_tol: float = 0.05, mac_tol: float = 0.98, max_damping: float = 0.2,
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
    max_damping : float, optional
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
    >>> import numpy as np
    >>> f = np.linspace(1, 20, 400)
    >>> s = 2 * np.pi * 10 * (-0.02 + 1j * np.sqrt(1 - 0.02**2))  # 10 Hz, 2 %
    >>> h = 1 / (2j * np.pi * f - s) + 1 / (2j * np.pi * f - np.conj(s))
    >>> d = stabilisation(f, h, range(2, 11, 2))
    >>> [round(float(x), 3) for x in d.frequency_hz[d.stable_frequency]]
    [10.0, 10.0, 10.0, 10.0]
    """
    frequency_hz, frf = _check_frf(frequency_hz, frf)
    if isinstance(weights, str):
        if weights != "coherence" or coherence is None:
            raise IdentificationError(f"weights: {weights!r} is neither an array nor "
                                      "'coherence' with a coherence given")
        weights = coherence_weights(frf, _coherence_like(coherence, frequency_hz, frf))
    w = _check_weights(weights, frequency_hz, frf)
    orders = np.array(sorted({int(n) for n in orders}), dtype=int)
    if orders.size == 0:
        raise IdentificationError("orders: no model order given")
    for name, value in (("f_tol", f_tol), ("zeta_tol", zeta_tol), ("max_damping", max_damping)):
        validation.positive(name, value)
    validation.within("mac_tol", mac_tol, 0.0, 1.0)
    mask, band = _band_mask(frequency_hz, frf, band)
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
    single_output = frf.shape[1] == 1
    rows = []
    previous = None
    for n in orders:
        cur = _order_poles(factors, int(n), m, dt, band, max_damping)
        k = cur.pole.size
        mac_prev = np.full(k, np.nan)
        sf = np.zeros(k, bool)
        sd = np.zeros(k, bool)
        if previous is not None and previous.pole.size and k:
            j = _nearest(previous.frequency_hz, cur.frequency_hz)
            fp, zp = previous.frequency_hz[j], previous.damping_ratio[j]
            sf = np.abs(cur.frequency_hz - fp) < np.maximum(f_tol * fp, f_tol_hz)
            sd = np.abs(cur.damping_ratio - zp) < zeta_tol * zp
            mac_prev = mac(cur.mode_shape, previous.mode_shape[j])
        sv = np.ones(k, bool) if single_output else mac_prev > mac_tol
        rows.append((cur, mac_prev, sf, sd, sv & np.isfinite(mac_prev)))
        previous = cur

    def cat(get):
        return np.concatenate([get(r) for r in rows])

    return StabilisationDiagram(
        orders=orders, order=cat(lambda r: np.full(r[0].pole.size, r[0].order)),
        pole=cat(lambda r: r[0].pole), frequency_hz=cat(lambda r: r[0].frequency_hz),
        damping_ratio=cat(lambda r: r[0].damping_ratio),
        mode_shape=np.concatenate([r[0].mode_shape for r in rows], axis=0),
        participation=np.concatenate([r[0].participation for r in rows], axis=0),
        mac_previous=cat(lambda r: r[1]), stable_frequency=cat(lambda r: r[2]),
        stable_damping=cat(lambda r: r[3]), stable_vector=cat(lambda r: r[4]),
        f_tol=float(f_tol), zeta_tol=float(zeta_tol), mac_tol=float(mac_tol),
        f_tol_hz=float(f_tol_hz),
        frf_frequency_hz=frequency_hz, frf=frf, weights=w, coherence=coherence, band=band)


# ---------------------------------------------------------------------------------------------
# automatic selection
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class SelectedPole:
    """A physical pole chosen by :func:`select_poles`.

    Attributes
    ----------
    frequency_hz : float
        Median undamped natural frequency over the cluster [Hz].
    damping_ratio : float
        Median damping ratio over the cluster [-].
    pole : complex
        The continuous pole of that frequency and damping [rad/s].
    n_stable_orders : int
        Number of model orders at which the pole was stable (carried the stability flags the
        selection requires): a cluster's size; for a model-supported pole, how many of the
        poles in the model's interval were stable.
    frequency_std_hz : float
        Standard deviation of the frequency over the cluster [Hz].
    damping_ratio_std : float
        Standard deviation of the damping ratio over the cluster [-].
    median_order : float
        Median model order of the cluster (where the diagram draws it).
    mode_shape : ndarray of complex, shape (n_outputs,)
        Mode vector from the residue fit with the selected poles fixed (unit norm).
    residue : ndarray of complex, shape (n_outputs, n_inputs)
        Its residue matrix [output unit / input unit · rad/s].
    model_mode : int or None
        Index of the model mode (row of ``expected_hz``) whose interval holds this pole.
    contribution : float
        Peak of the mode's own term, ``||residue|| / (-Re pole)``, over ``||H||`` measured at
        the bin nearest its frequency [-] (see :func:`select_poles`, ``min_contribution``).
    support : {"data", "model"}
        Why the pole was selected: ``"data"``, its cluster repeats over enough orders;
        ``"model"``, no cluster did, but the model predicts a mode here and the diagram's
        poles in that mode's interval carry the FRF (see :func:`select_poles`,
        ``model_support``). A model-supported pole's frequency and damping are the medians
        over the orders with a pole in the interval (``n_orders`` of them, stable or not);
        its damping is then the width the estimate shows (the window's, for a mode narrower
        than a bin), not the mode's.
    n_orders : int or None
        Number of model orders with a pole in the cluster (equal to ``n_stable_orders``) or,
        model-supported, in the model's interval.
    """

    frequency_hz: float
    damping_ratio: float
    pole: complex
    n_stable_orders: int
    frequency_std_hz: float
    damping_ratio_std: float
    median_order: float
    mode_shape: np.ndarray
    residue: np.ndarray
    model_mode: int | None
    contribution: float = math.nan
    support: str = "data"
    n_orders: int | None = None

    def to_dataframe(self):
        """The pole as a one-row table (``pandas.concat`` several for a list).

        Returns
        -------
        pandas.DataFrame
            Columns frequency_hz, damping_ratio, n_stable_orders, n_orders,
            frequency_std_hz, damping_ratio_std, median_order, model_mode, contribution, support.
        """
        import pandas as pd

        return pd.DataFrame([{"frequency_hz": self.frequency_hz,
                              "damping_ratio": self.damping_ratio,
                              "n_stable_orders": self.n_stable_orders,
                              "n_orders": self.n_orders,
                              "frequency_std_hz": self.frequency_std_hz,
                              "damping_ratio_std": self.damping_ratio_std,
                              "median_order": self.median_order,
                              "model_mode": self.model_mode,
                              "contribution": self.contribution,
                              "support": self.support}])


def _check_expected(expected_hz) -> np.ndarray:
    e = np.asarray(expected_hz, dtype=float)
    if e.ndim == 1 and e.size == 3:
        e = e[None, :]
    if e.ndim != 2 or e.shape[1] != 3 or not np.all(np.isfinite(e)):
        raise IdentificationError(f"expected_hz: shape {np.shape(expected_hz)} is not "
                                  "(n_modes, 3) finite (frequency, low, high) [Hz]")
    bad = np.flatnonzero(~((e[:, 1] <= e[:, 0]) & (e[:, 0] <= e[:, 2])))
    if bad.size:
        raise IdentificationError(f"expected_hz: row {bad[0]} is not low <= frequency <= high")
    return e


def _s_pole(frequency_hz: float, damping_ratio: float) -> complex:
    wn = 2 * np.pi * frequency_hz
    return complex(-damping_ratio * wn, wn * math.sqrt(max(1 - damping_ratio ** 2, 0.0)))


def _contribution(diagram: StabilisationDiagram, fit: ModalResidues) -> np.ndarray:
    """Peak of each mode's own term over the measured FRF there: ``||R_k|| / (-Re s_k)`` over
    ``||H||`` at the bin nearest the pole's frequency (Frobenius norms over the channels)."""
    wn = np.abs(fit.pole)
    i = np.argmin(np.abs(diagram.frf_frequency_hz[:, None] - wn[None, :] / (2 * np.pi)), axis=0)
    peak = np.linalg.norm(fit.residues, axis=(1, 2)) / -fit.pole.real
    measured = np.linalg.norm(diagram.frf[i], axis=(1, 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(measured > 0, peak / measured, np.inf)


_APART = 1e6   # distance of two poles of one order: never in one cluster (finite for scipy)
_FLAGS = ("frequency", "damping", "vector")


def _candidates(diagram: StabilisationDiagram, require: Sequence[str]) -> np.ndarray:
    unknown = [r for r in require if r not in _FLAGS]
    if unknown:
        raise IdentificationError(f"require: {unknown[0]!r} is not one of {', '.join(_FLAGS)}")
    ok = np.ones(diagram.order.size, bool)
    for name in require:
        ok &= getattr(diagram, f"stable_{name}")
    return np.flatnonzero(ok)


def _clusters(diagram: StabilisationDiagram, idx: np.ndarray, cluster_distance: float):
    """Complete-linkage clusters of the poles ``idx``: lists of indices."""
    if idx.size == 0:
        return []
    if idx.size == 1:
        return [idx]
    f = diagram.frequency_hz[idx]
    # relative distance, measured against at least f_tol_hz / f_tol (the frequency below
    # which the stability criterion is absolute): the same floor as the criterion's
    f_floor = diagram.f_tol_hz / diagram.f_tol
    d_f = np.abs(f[:, None] - f[None, :]) / np.maximum(np.maximum(f[:, None], f[None, :]),
                                                       f_floor)
    if diagram.frf.shape[1] > 1:
        v = diagram.mode_shape[idx]
        d_f = d_f + np.clip(1 - mac(v[:, None, :], v[None, :, :]), 0.0, None)
    order = diagram.order[idx]
    d_f[order[:, None] == order[None, :]] = _APART     # one pole per order in a cluster
    np.fill_diagonal(d_f, 0.0)
    condensed = d_f[np.triu_indices(idx.size, 1)]
    tree = hierarchy.linkage(condensed, method="complete")
    label = hierarchy.fcluster(tree, t=cluster_distance, criterion="distance")
    return [idx[label == c] for c in np.unique(label)]


def select_poles(diagram: StabilisationDiagram, *, require: Sequence[str] | None = None,
                 min_fraction: float = 0.5, cluster_distance: float | None = None,
                 expected_hz: ArrayLike | None = None,
                 residual_powers: Sequence[int] = (-2, 0, 2),
                 min_contribution: float = 0.0,
                 model_support: float | None = None) -> tuple[SelectedPole, ...]:
    """Physical poles: clusters of stable poles that repeat over enough model orders.

    Parameters
    ----------
    diagram : StabilisationDiagram
        From :func:`stabilisation`.
    require : sequence of {"frequency", "damping", "vector"}, optional
        Stability flags a pole needs to be clustered. Default ``("frequency", "vector")`` with
        several outputs, ``("frequency",)`` with one.
    min_fraction : float, optional
        A cluster is kept when it holds poles of at least ``min_fraction`` of the diagram's
        orders [-] (0.5).
    cluster_distance : float, optional
        Cut of the complete-linkage tree [-]: every two poles of one cluster are within this
        distance. Default 0.1 with several outputs (frequency and shape), the diagram's
        ``f_tol`` with one (frequency alone).
    expected_hz : array_like, shape (n_modes, 3), optional
        Model frequencies (centre, low, high) [Hz]; each selected pole whose frequency lies in
        a row's interval gets that row as ``model_mode`` (the nearest centre if several).
    residual_powers : sequence of int, optional
        Residual terms of the residue fit (see :func:`modal_residues`).
    min_contribution : float, optional
        A kept cluster is a physical pole only if its mode's own term peaks at no less than
        this fraction of the measured ``||H||`` at its frequency [-]; default 0 (off). The
        least significant pole below it is dropped and the residues refitted until every
        pole passes.
    model_support : float, optional
        With ``expected_hz``: the contribution a model-supported pole needs [-]; default None
        (off). For each model mode in the band that no cluster matches, the diagram's poles
        inside its interval (any order, stable or not, one per order) become one candidate
        pole (``support="model"``), kept if its own term peaks at no less than
        ``model_support`` times the measured ``||H||`` at its frequency; at most one per model
        mode. ``flexarm.identify.identify`` uses 1 (see Notes).

    Returns
    -------
    tuple of SelectedPole
        Sorted by frequency.

    Notes
    -----
    Rule. The poles that carry the ``require`` flags are clustered by hierarchical clustering
    (``scipy.cluster.hierarchy``, complete linkage) on the distance
    ``d_ij = |f_i - f_j| / max(f_i, f_j) + (1 - MAC_ij)`` (the MAC term only with several
    outputs), two poles of the same order being never in one cluster. A cluster is a physical
    pole when it holds poles of at least ``min_fraction`` of the orders.

    Why. A physical pole is estimated again at every order once the order suffices, at nearly
    the same frequency and with the same shape, so its cluster grows with the number of orders;
    a noise or computational pole moves with the order and rarely meets the stability criteria
    at the same place twice. A mode appears at most once per order, so two modes closer than
    the cut (two modes 1 % apart, found at the same orders) still make two clusters; complete
    linkage bounds the spread inside a cluster, so a chain of drifting poles does not merge
    neighbours. Half of the orders lets a mode that needs the upper half of the range to
    appear still count. Damping is not required by default: it is the least well
    estimated of the three (the linearised estimator's damping has a bias and a scatter at low
    SNR). Measured on the synthetic five-mode system of the tests at 40 dB SNR, 20 seeds: with
    three outputs, requiring damping lost the mode 40 dB below its neighbour (its damping moves
    10-30 % between orders) in 20 of 20 seeds, while frequency and vector selected the five
    true poles and no other in 20 of 20 (no spurious pole at 30 dB either); its MAC between
    distant orders falls to 0.85, hence the cut of 0.1. With one output (no vector), frequency
    alone at a cut of ``f_tol`` found the strong modes in 20 of 20 seeds, the 1 % pair in 17
    and 19 of 20 and one spurious pole in 20 seeds; requiring damping as well lost the pair.

    Modal contribution (``min_contribution``). With the residues fitted to all kept poles
    (:func:`modal_residues`), the term of pole ``k`` peaks at ``||R_k|| / (-Re s_k)`` near its
    damped frequency; a physical mode carries the FRF there (an isolated mode's peak is
    ``|H|`` itself; narrower than the bin, the Welch estimate's peak is lower, so more than
    ``|H|``), while a pole that only models a small systematic error of the estimate (leakage
    bias between modes, where the coherence weights are largest) peaks at a few per cent of
    ``|H|``. Measured on the virtual logs of docs/identification.md (24 logs, 0.049 Hz,
    orders 2-40, ``min_fraction`` 0.45): the closed-loop modes 1.19 to 11.5, the one pole
    that repeats in the high-coherence region between modes 2 and 3 (2.57 Hz) 0.065; with
    looser counts (0.3-0.4 of the orders, five logs checked) such poles at 1.8-3.9 Hz
    0.035-0.36. In standard deviations of H1 those poles are as significant as the modes
    (peaks 44-103 standard deviations against 11-30 for mode 1), so the random error alone
    does not separate them. Not a default: a mode 40 dB below a neighbour peaks on the
    neighbour's flank (the synthetic system of the tests: contribution 0.2).

    Model support (``model_support``). The exact model is a prior: where it predicts a mode,
    less evidence is asked of the data, and only there. A mode narrower than the Welch bin a
    few bins above 0 Hz (mode 1 of the arm at 0.098 Hz) is a leakage bump of low coherence
    that the coherence weights nearly ignore; the estimator puts a pole inside its interval at
    1-4 of 14 orders only, too few for the count, and a count low enough to admit it admits
    bias poles elsewhere. In the model's interval the count is therefore waived, and what is
    asked instead is that the pole carries the FRF there: with the residues fitted to all
    selected poles, its own term peaks at ``model_support`` times the measured ``||H||`` or
    more (1: an isolated, resolved mode's term is ``|H|`` at its peak; a mode narrower than
    the bin more). Measured on the 24 virtual logs (docs/identification.md, section 10, the
    intervals one bin either side of the closed-loop modes): mode 1's candidates 1.65-10.5
    (all 24 logs kept at 0.098 Hz and the three the count misses at 0.049 Hz), the
    candidates in fake intervals at 1.2, 3.0 and 5.5 Hz at most 0.79 (none kept). A
    model-supported pole is reported with the medians over the orders with a pole in the
    interval (``n_orders`` counts those orders); its damping is the width the estimate
    shows, for a mode narrower than the bin the window's, not the mode's.

    Each selected pole is reported with the median frequency and damping over its cluster,
    their standard deviations and the cluster's size (``n_stable_orders``); the residues and
    mode shapes come from :func:`modal_residues` with all selected poles fixed.

    Examples
    --------
    >>> import numpy as np
    >>> f = np.linspace(1, 20, 400)
    >>> s = 2 * np.pi * 10 * (-0.02 + 1j * np.sqrt(1 - 0.02**2))  # 10 Hz, 2 %
    >>> h = 1 / (2j * np.pi * f - s) + 1 / (2j * np.pi * f - np.conj(s))
    >>> picked = select_poles(stabilisation(f, h, range(2, 21)), expected_hz=[10, 9, 11])
    >>> [(round(p.frequency_hz, 6), p.model_mode) for p in picked]
    [(10.0, 0)]
    """
    if validation.positive("min_fraction", min_fraction) > 1:
        raise ParameterError(f"min_fraction = {min_fraction!r}: must lie in (0, 1]")
    validation.nonnegative("min_contribution", min_contribution)
    if model_support is not None:
        validation.positive("model_support", model_support)
    several = diagram.frf.shape[1] > 1
    if require is None:
        require = ("frequency", "vector") if several else ("frequency",)
    if cluster_distance is None:
        cluster_distance = 0.1 if several else diagram.f_tol
    validation.positive("cluster_distance", cluster_distance)
    expected = None if expected_hz is None else _check_expected(expected_hz)
    min_size = min_fraction * diagram.orders.size
    picked = []
    for members in _clusters(diagram, _candidates(diagram, require), cluster_distance):
        if members.size >= min_size:
            picked.append(members)
    stable = np.zeros(diagram.order.size, bool)
    stable[_candidates(diagram, require)] = True
    stats = [_Candidate.of(diagram, members, "data", _model_mode(expected, members, diagram),
                           stable) for members in picked]
    thresholds = {"data": min_contribution, "model": model_support}
    stats, fit, contribution = _refit(diagram, stats, thresholds, residual_powers)
    if model_support is not None and expected is not None:
        extra = _model_supported(diagram, expected, stats, picked, stable)
        if extra:
            stats, fit, contribution = _refit(diagram, stats + extra, thresholds,
                                              residual_powers)
    out = []
    for k, c in enumerate(stats):
        out.append(SelectedPole(frequency_hz=c.frequency_hz, damping_ratio=c.damping_ratio,
                                pole=complex(fit.pole[k]), n_stable_orders=c.n_stable,
                                n_orders=c.n_orders,
                                frequency_std_hz=c.frequency_std_hz,
                                damping_ratio_std=c.damping_ratio_std, median_order=c.median_order,
                                mode_shape=fit.mode_shape[k], residue=fit.residues[k],
                                model_mode=c.model_mode,
                                contribution=float(contribution[k]), support=c.support))
    return tuple(sorted(out, key=lambda p: p.frequency_hz))


@dataclass(frozen=True)
class _Candidate:
    """A pole proposed for the selection: the medians over its diagram poles."""

    frequency_hz: float
    damping_ratio: float
    n_orders: int
    n_stable: int
    frequency_std_hz: float
    damping_ratio_std: float
    median_order: float
    support: str
    model_mode: int | None

    @classmethod
    def of(cls, diagram: StabilisationDiagram, members: np.ndarray, support: str,
           model_mode: int | None, stable: np.ndarray) -> _Candidate:
        """The candidate of the diagram poles ``members``; ``stable`` marks the diagram's
        poles that carry the required stability flags."""
        f, z = diagram.frequency_hz[members], diagram.damping_ratio[members]
        return cls(float(np.median(f)), float(np.median(z)), int(members.size),
                   int(np.count_nonzero(stable[members])), float(np.std(f)), float(np.std(z)),
                   float(np.median(diagram.order[members])), support, model_mode)


def _model_mode(expected, members: np.ndarray, diagram: StabilisationDiagram) -> int | None:
    """The model mode whose interval holds the cluster's median (nearest centre if several)."""
    if expected is None:
        return None
    f = float(np.median(diagram.frequency_hz[members]))
    inside = np.flatnonzero((expected[:, 1] <= f) & (f <= expected[:, 2]))
    return None if inside.size == 0 else int(inside[np.argmin(np.abs(expected[inside, 0] - f))])


def _refit(diagram: StabilisationDiagram, stats: list[_Candidate], thresholds: dict,
           residual_powers):
    """Residues of all candidates; the least significant one below its support's threshold
    of contribution is dropped and the rest refitted until every one passes."""
    stats = list(stats)
    while True:
        if not stats:
            return [], None, np.zeros(0)
        poles = np.array([_s_pole(c.frequency_hz, c.damping_ratio) for c in stats])
        fit = modal_residues(diagram.frf_frequency_hz, diagram.frf, poles,
                             weights=diagram.weights, band=diagram.band,
                             residual_powers=residual_powers)
        contribution = _contribution(diagram, fit)
        need = np.array([thresholds[c.support] for c in stats], dtype=float)
        failing = np.flatnonzero(contribution < need)
        if failing.size == 0:
            return stats, fit, contribution
        del stats[int(failing[np.argmin(contribution[failing])])]


def _model_supported(diagram: StabilisationDiagram, expected: np.ndarray,
                     stats: list[_Candidate], picked: list[np.ndarray],
                     stable: np.ndarray) -> list[_Candidate]:
    """One candidate per model mode in the band that no selected pole matches: the diagram's
    poles inside the mode's interval (any order, stable or not; one per order, the nearest
    the centre; none of a selected cluster)."""
    lo, hi = diagram.band
    matched = {c.model_mode for c in stats}
    used = np.zeros(diagram.order.size, bool)
    for members in picked:
        used[members] = True
    out = []
    for j, (centre, f_lo, f_hi) in enumerate(expected):
        if j in matched or f_hi < lo or f_lo > hi:
            continue
        inside = np.flatnonzero((diagram.frequency_hz >= f_lo) & (diagram.frequency_hz <= f_hi)
                                & ~used)
        nearest: dict[int, int] = {}
        for i in inside:
            n = int(diagram.order[i])
            if n not in nearest or (abs(diagram.frequency_hz[i] - centre)
                                    < abs(diagram.frequency_hz[nearest[n]] - centre)):
                nearest[n] = int(i)
        if nearest:
            members = np.array(sorted(nearest.values()), dtype=int)
            out.append(_Candidate.of(diagram, members, "model", j, stable))
    return out


@dataclass(frozen=True, eq=False)
class LSCFResult:
    """Stabilisation diagram, selected poles and their match to the model, from :func:`lscf`.

    Attributes
    ----------
    diagram : StabilisationDiagram
    poles : tuple of SelectedPole
        The automatically selected physical poles, by frequency.
    expected_hz : ndarray, shape (n_modes, 3) or None
        Model frequencies (centre, low, high) [Hz], if given.
    not_found : tuple of int
        Rows of ``expected_hz`` inside the band that no selected pole matches: modes the model
        predicts but the data does not show.
    """

    diagram: StabilisationDiagram
    poles: tuple[SelectedPole, ...]
    expected_hz: np.ndarray | None
    not_found: tuple[int, ...]

    def to_dataframe(self):
        """The selected poles, then the model modes not found, as one table.

        Returns
        -------
        pandas.DataFrame
            One row per selected pole (``kind`` "selected") and per model mode not found
            (``kind`` "not found"), columns kind, frequency_hz, damping_ratio,
            n_stable_orders, n_orders, frequency_std_hz, damping_ratio_std, model_mode,
            model_frequency_hz, support (``"data"`` or ``"model"``, see
            :class:`SelectedPole`).
        """
        import pandas as pd

        rows = []
        for p in self.poles:
            rows.append({"kind": "selected", "frequency_hz": p.frequency_hz,
                         "damping_ratio": p.damping_ratio, "n_stable_orders": p.n_stable_orders,
                         "n_orders": p.n_orders,
                         "frequency_std_hz": p.frequency_std_hz,
                         "damping_ratio_std": p.damping_ratio_std,
                         "model_mode": p.model_mode,
                         "model_frequency_hz": (None if p.model_mode is None
                                                else float(self.expected_hz[p.model_mode, 0])),
                         "support": p.support})
        for j in self.not_found:
            rows.append({"kind": "not found", "frequency_hz": None, "damping_ratio": None,
                         "n_stable_orders": 0, "n_orders": 0, "frequency_std_hz": None,
                         "damping_ratio_std": None, "model_mode": j,
                         "model_frequency_hz": float(self.expected_hz[j, 0]), "support": None})
        columns = ["kind", "frequency_hz", "damping_ratio", "n_stable_orders", "n_orders",
                   "frequency_std_hz", "damping_ratio_std", "model_mode", "model_frequency_hz",
                   "support"]
        return pd.DataFrame(rows, columns=columns)

    def plot(self, ax=None, *, reference_hz: Mapping[str, ArrayLike] | None = None):
        """The stabilisation diagram with the selected poles and the model frequencies.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; default a new Figure (no pyplot state).
        reference_hz : mapping of str to array_like, optional
            Further model frequencies [Hz] as dashed lines (see
            :meth:`StabilisationDiagram.plot`).

        Returns
        -------
        matplotlib.axes.Axes
        """
        return self.diagram.plot(ax, selected=self.poles, expected_hz=self.expected_hz,
                                 reference_hz=reference_hz)

    def to_long_dataframe(self, reference_hz: Mapping[str, ArrayLike] | None = None):
        """Everything the diagram draws, as one long table (the CLI's ``--stabilisation``
        CSV).

        Parameters
        ----------
        reference_hz : mapping of str to array_like, optional
            Model frequencies [Hz] by label, as given to :meth:`plot`.

        Returns
        -------
        pandas.DataFrame
            Column ``kind``: ``"pole"`` rows (order, frequency_hz, damping_ratio,
            mac_previous, stable_frequency, stable_damping, stable_vector, stable),
            ``"selected"`` rows (frequency_hz, damping_ratio, n_stable_orders,
            frequency_std_hz, damping_ratio_std, order = median order, model_mode numbered from
            1, support ``"data"`` or ``"model"``), ``"model"`` rows (label, model_mode,
            frequency_hz) and ``"frf"`` rows (frequency_hz, sum_abs_frf, coherence) for the
            band.
        """
        import pandas as pd

        d = self.diagram
        poles = d.to_dataframe()
        poles.insert(0, "kind", "pole")
        selected = pd.DataFrame([{"kind": "selected", "order": p.median_order,
                                  "frequency_hz": p.frequency_hz,
                                  "damping_ratio": p.damping_ratio,
                                  "n_stable_orders": p.n_stable_orders,
                                  "n_orders": p.n_orders,
                                  "frequency_std_hz": p.frequency_std_hz,
                                  "damping_ratio_std": p.damping_ratio_std,
                                  "model_mode": None if p.model_mode is None
                                  else p.model_mode + 1, "support": p.support}
                                 for p in self.poles])
        models = []
        for label, freqs in (reference_hz or {}).items():
            for j, f in enumerate(np.atleast_1d(np.asarray(freqs, dtype=float))):
                models.append({"kind": "model", "label": label, "model_mode": j + 1,
                               "frequency_hz": float(f)})
        lo, hi = d.band
        shown = (d.frf_frequency_hz >= lo) & (d.frf_frequency_hz <= hi)
        frf = pd.DataFrame({"kind": "frf", "frequency_hz": d.frf_frequency_hz[shown],
                            "sum_abs_frf": np.sum(np.abs(d.frf[shown]), axis=(1, 2)),
                            "coherence": (np.nan if d.coherence is None
                                          else d.coherence[shown])})
        columns = ["kind", "order", "frequency_hz", "damping_ratio", "mac_previous",
                   "stable_frequency", "stable_damping", "stable_vector", "stable",
                   "n_stable_orders", "n_orders", "frequency_std_hz", "damping_ratio_std",
                   "model_mode", "support", "label", "sum_abs_frf", "coherence"]
        parts = [t for t in (poles, selected, pd.DataFrame(models), frf) if not t.empty]
        table = pd.concat(parts, ignore_index=True).reindex(columns=columns)
        # counts and mode numbers stay integers beside the empty cells of other kinds
        return table.astype({"n_stable_orders": "Int64", "n_orders": "Int64",
                             "model_mode": "Int64"})


def lscf(frequency_hz: ArrayLike, frf: ArrayLike, orders: Iterable[int], *,
         weights: ArrayLike | str | None = None,
         band: tuple[float, float] | None = None, f_tol: float = 0.01, zeta_tol: float = 0.05,
         mac_tol: float = 0.98, max_damping: float = 0.2,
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
        deviation of H1 (:func:`coherence_weights`, see :func:`stabilisation`); default 1.
    band : (float, float), optional
        Frequencies fitted [Hz].
    f_tol, zeta_tol, mac_tol : float, optional
        Stability criteria (see :func:`stabilisation`) [-].
    f_tol_hz : float, optional
        Absolute floor of the frequency tolerance (see :func:`stabilisation`) [Hz].
    max_damping : float, optional
        Poles at or above this damping ratio are dropped [-].
    require : sequence of str, optional
        Stability flags a pole needs for the selection (see :func:`select_poles`).
    min_fraction, cluster_distance : float, optional
        Selection rule (see :func:`select_poles`) [-].
    expected_hz : array_like, shape (n_modes, 3), optional
        Model frequencies (centre, low, high) [Hz], e.g. the exact model's with their
        intervals.
    coherence : array_like, optional
        Coherence of the H1 estimate [-]: drawn behind the diagram, and the weights with
        ``weights="coherence"``.
    residual_powers : sequence of int, optional
        Residual terms of the residue fit (see :func:`modal_residues`).
    min_contribution : float, optional
        Smallest peak of a selected mode's own term relative to the measured FRF (see
        :func:`select_poles`) [-]; default 0 (off).
    model_support : float, optional
        With ``expected_hz``: select a pole where the model predicts a mode and no cluster
        passed the count, if the diagram's poles in that mode's interval carry the FRF (their
        term peaks at ``model_support`` times ``||H||`` or more; see :func:`select_poles`)
        [-]; default None (off).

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
    >>> import numpy as np
    >>> f = np.linspace(1, 20, 400)
    >>> s = 2 * np.pi * 10 * (-0.02 + 1j * np.sqrt(1 - 0.02**2))  # 10 Hz, 2 %
    >>> h = 1 / (2j * np.pi * f - s) + 1 / (2j * np.pi * f - np.conj(s))
    >>> res = lscf(f, h, range(2, 21))
    >>> [round(p.frequency_hz, 6) for p in res.poles]
    [10.0]
    """
    diagram = stabilisation(frequency_hz, frf, orders, weights=weights, band=band, f_tol=f_tol,
                            zeta_tol=zeta_tol, mac_tol=mac_tol, max_damping=max_damping,
                            coherence=coherence, f_tol_hz=f_tol_hz)
    poles = select_poles(diagram, require=require, min_fraction=min_fraction,
                         cluster_distance=cluster_distance,
                         expected_hz=expected_hz, residual_powers=residual_powers,
                         min_contribution=min_contribution, model_support=model_support)
    expected = None if expected_hz is None else _check_expected(expected_hz)
    not_found: tuple[int, ...] = ()
    if expected is not None:
        lo, hi = diagram.band
        matched = {p.model_mode for p in poles}
        not_found = tuple(j for j in range(expected.shape[0])
                          if j not in matched and expected[j, 2] >= lo and expected[j, 1] <= hi)
    return LSCFResult(diagram=diagram, poles=poles, expected_hz=expected, not_found=not_found)


# ---------------------------------------------------------------------------------------------
# starting values of the whole-record fit
# ---------------------------------------------------------------------------------------------

def fit_start(result: LSCFResult, *, model_seeds: bool = False) -> list[Peak]:
    """The selected poles as the starting points of :func:`flexarm.identify.fit_modes`.

    Parameters
    ----------
    result : LSCFResult
        From :func:`lscf` on an FRF of one input and one output.
    model_seeds : bool, optional
        Also start a fit at the centre frequency of every model mode the selection did not
        find (``result.not_found``, rows of ``result.expected_hz``): the exact model seeds
        what the diagram could not show (a mode a few bins above 0 Hz at a coarse
        resolution). Those peaks have ``picked_on`` ``"|H|/omega^2"`` and ``prominence`` 0.

    Returns
    -------
    list of flexarm.identify.Peak
        By frequency. For each selected pole: ``frequency_hz`` its natural frequency,
        ``resolution_hz`` the bin width of the FRF the diagram was built from (the fit looks
        for its start within 1.5 of it), ``magnitude`` and ``coherence`` those of the nearest
        bin, ``prominence`` NaN (no peak was picked), ``picked_on`` ``"|H|"``.

    Raises
    ------
    IdentificationError
        Several outputs or inputs (the whole-record fit is single-channel).

    Examples
    --------
    >>> import numpy as np
    >>> f = np.linspace(1, 20, 400)
    >>> s = 2 * np.pi * 10 * (-0.02 + 1j * np.sqrt(1 - 0.02**2))  # 10 Hz, 2 %
    >>> h = 1 / (2j * np.pi * f - s) + 1 / (2j * np.pi * f - np.conj(s))
    >>> [round(p.frequency_hz, 6) for p in fit_start(lscf(f, h, range(2, 21)))]
    [10.0]
    """
    from flexarm.identify import Peak

    diagram = result.diagram
    if diagram.frf.shape[1:] != (1, 1):
        raise IdentificationError(f"frf: {diagram.frf.shape[1]} outputs and "
                                  f"{diagram.frf.shape[2]} inputs; the whole-record fit takes "
                                  "one of each")
    f_grid = diagram.frf_frequency_hz
    lo, hi = diagram.band
    inside = (f_grid >= lo) & (f_grid <= hi)
    bin_hz = float(np.median(np.diff(f_grid[inside]))) if inside.sum() > 1 else \
        float(np.median(np.diff(f_grid)))
    peaks = []
    for pole in result.poles:
        i = int(np.argmin(np.abs(f_grid - pole.frequency_hz)))
        coherence = math.nan if diagram.coherence is None else float(diagram.coherence[i])
        peaks.append(Peak(frequency_hz=float(pole.frequency_hz),
                          magnitude=float(np.abs(diagram.frf[i, 0, 0])), coherence=coherence,
                          resolution_hz=bin_hz, index=i, prominence=math.nan))
    if model_seeds and result.expected_hz is not None:
        for j in result.not_found:
            f = float(result.expected_hz[j, 0])
            i = int(np.argmin(np.abs(f_grid - f)))
            coherence = math.nan if diagram.coherence is None else float(diagram.coherence[i])
            peaks.append(Peak(frequency_hz=f, magnitude=float(np.abs(diagram.frf[i, 0, 0])),
                              coherence=coherence, resolution_hz=bin_hz, index=i,
                              prominence=0.0, picked_on="|H|/omega^2"))
    return sorted(peaks, key=lambda p: p.frequency_hz)
