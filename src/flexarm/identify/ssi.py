"""Input-output subspace identification (SSI) with its own stabilisation diagram.

A time-domain estimator of the poles of one input-output record, for the cases where an FRF
estimate cannot carry the modes (modes narrower than its bin, a few bins above 0 Hz, or a
short transient record). Arrays in, no knowledge of the arm; the diagram and the automatic
selection are those of the p-LSCF estimator (:mod:`flexarm.identify.stabilisation`:
:func:`~flexarm.identify.stabilisation.diagram_from_orders`,
:func:`~flexarm.identify.stabilisation.select_poles`), so that both estimators are read, drawn
and exported alike.

Notes
-----
Method: past-output MOESP (PO-MOESP, [1]_; the input-output subspace method of [2]_, ch. 3).
Both channels are normalised by their RMS, then decimated by ``q`` with scipy's zero-phase FIR
(:func:`scipy.signal.decimate`, the same filter on both, so the input-output relation in the
pass band is kept). With ``i`` block rows the Hankel matrices of the past and future inputs
and outputs ``U_p, U_f, Y_p, Y_f`` (``i x j`` each, ``j = N - 2 i + 1``) are stacked as
``[U_f; U_p; Y_p; Y_f]`` and triangularised (``numpy.linalg.qr`` of the transpose, the LQ
factorisation). The block ``L_32`` (future outputs against the past, the future inputs
projected out) has the column space of the extended observability matrix: its SVD
``L_32 = U S V^T`` gives ``Gamma_n = U_n S_n^(1/2)`` for every order ``n`` at once, and
``A_n = Gamma_n[:-1]^+ Gamma_n[1:]`` (shift invariance, least squares). The poles are
``s = ln(z) f_d`` of the eigenvalues ``z`` of ``A_n``, ``f_d = f_s / q``; the input-output
method needs no stochastic model of the noise (past outputs are instruments).

Defaults (measured, docs/identification.md): ``q`` the largest integer with
``f_s / q >= 4 f_top`` (the band's top at most half the new Nyquist frequency, well inside the
FIR's pass band); ``i = 40`` block rows; orders 2, 4, ... 40.

References
----------
.. [1] M. Verhaegen, "Identification of the deterministic part of MIMO state space models
   given in innovations form from input-output data", Automatica 30(1) (1994) 61-74.
   https://doi.org/10.1016/0005-1098(94)90229-1
.. [2] P. Van Overschee, B. De Moor, Subspace Identification for Linear Systems, Kluwer, 1996.
   https://doi.org/10.1007/978-1-4613-0465-4
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import scipy.signal
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import ArrayLike

from flexarm import validation
from flexarm.errors import IdentificationError
from flexarm.identify.stabilisation import (
    DEFAULT_MAX_DAMPING_RATIO,
    LSCFResult,
    OrderPoles,
    diagram_from_orders,
    select_poles,
)

if TYPE_CHECKING:
    from flexarm.identify.stabilisation import StabilisationDiagram

__all__ = ["decimation_factor", "ssi", "ssi_diagram"]

DEFAULT_BLOCK_ROWS = 40
DEFAULT_MAX_ORDER = 40


def decimation_factor(sample_rate_hz: float, band_top_hz: float) -> int:
    """The largest ``q`` with ``sample_rate_hz / q >= 4 band_top_hz`` (at least 1) [-].

    Examples
    --------
    >>> decimation_factor(100.0, 6.0), decimation_factor(25600.0, 1000.0)
    (4, 6)
    """
    validation.positive("sample_rate_hz", sample_rate_hz)
    validation.positive("band_top_hz", band_top_hz)
    return max(1, int(sample_rate_hz // (4.0 * band_top_hz)))


def _normalised(x: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or not np.all(np.isfinite(x)):
        raise IdentificationError(f"{name}: expected a 1-D array of finite samples")
    x = x - x.mean()
    peak = np.max(np.abs(x))
    rms = peak * math.sqrt(np.mean((x / peak) ** 2)) if peak > 0 else 0.0
    if not rms > 0:
        raise IdentificationError(f"{name}: constant channel, nothing to identify")
    return x / rms


def _observability_basis(u: np.ndarray, y: np.ndarray, block_rows: int):
    """Left singular vectors and values of L_32 (PO-MOESP)."""
    i = block_rows
    j = u.size - 2 * i + 1
    hu = sliding_window_view(u, j)[: 2 * i]
    hy = sliding_window_view(y, j)[: 2 * i]
    stacked = np.vstack([hu[i:], hu[:i], hy[:i], hy[i:]]) / math.sqrt(j)
    r = np.linalg.qr(stacked.T, mode="r")
    lower = r[: 4 * i].T
    l32 = lower[3 * i:, i:3 * i]
    basis, singular, _ = np.linalg.svd(l32)
    return basis, singular


def ssi_diagram(u: ArrayLike, y: ArrayLike, sample_rate_hz: float, *,
                band: tuple[float, float], orders: Iterable[int] | None = None,
                block_rows: int = DEFAULT_BLOCK_ROWS, decimate: int | None = None,
                max_damping_ratio: float = DEFAULT_MAX_DAMPING_RATIO, f_tol: float = 0.01,
                zeta_tol: float = 0.05,
                f_tol_hz: float | None = None,
                frf: tuple[ArrayLike, ArrayLike] | None = None) -> StabilisationDiagram:
    """Input-output SSI poles over model orders, flagged stable against the previous order.

    Parameters
    ----------
    u, y : array_like, shape (n,)
        Input and output samples [input unit], [output unit].
    sample_rate_hz : float
        Sample rate [Hz].
    band : (float, float)
        Poles outside it are dropped [Hz].
    orders : iterable of int, optional
        State dimensions of the diagram (each >= 1, at most ``block_rows``); default 2, 4,
        ... 40 (or ``block_rows``).
    block_rows : int, optional
        Block rows ``i`` of the Hankel matrices (default 40).
    decimate : int, optional
        Decimation factor ``q``; default :func:`decimation_factor` of the band's top.
    max_damping_ratio : float, optional
        Poles at or above this damping ratio are dropped [-].
    f_tol, zeta_tol, f_tol_hz : float, optional
        Stability criteria, as in :func:`flexarm.identify.lscf.lscf_diagram`; ``f_tol_hz`` defaults
        to half the bin of the record, ``1 / (2 T)`` [Hz].
    frf : (frequency_hz, frf), optional
        An FRF to draw behind the diagram and to fit the residues of the selection on;
        default the whole-record ratio of the DFTs, ``Y_k / U_k``, in the band.

    Returns
    -------
    flexarm.identify.stabilisation.StabilisationDiagram
        Mode vectors and participation factors are 1 (one input, one output).

    Raises
    ------
    IdentificationError
        Non-finite or constant channels, a record too short for the block rows, orders
        beyond the block rows.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(20_000)
    >>> z = np.exp(2 * np.pi * 5.0 * (-0.02 + 1j * np.sqrt(1 - 0.02**2)) / 100.0)
    >>> y = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    >>> d = ssi_diagram(u, y, 100.0, band=(1.0, 20.0), orders=[2, 4])
    >>> sorted({round(float(f), 3) for f in d.frequency_hz})
    [5.0]
    """
    validation.positive("sample_rate_hz", sample_rate_hz)
    lo, hi = (float(band[0]), float(band[1]))
    if not (0 <= lo < hi):
        raise IdentificationError(f"band {band!r}: expected 0 <= low < high [Hz]")
    uu, yy = _normalised(u, "u"), _normalised(y, "y")
    if uu.size != yy.size:
        raise IdentificationError(f"u and y have {uu.size} and {yy.size} samples")
    n_samples = uu.size
    q = decimation_factor(sample_rate_hz, hi) if decimate is None else int(decimate)
    if q < 1:
        raise IdentificationError(f"decimate = {decimate!r}: must be a positive integer")
    if q > 1:
        uu = scipy.signal.decimate(uu, q, ftype="fir", zero_phase=True)
        yy = scipy.signal.decimate(yy, q, ftype="fir", zero_phase=True)
    fs = sample_rate_hz / q
    i = int(block_rows)
    if i < 2 or uu.size < 4 * i + 4 * i:
        raise IdentificationError(f"{uu.size} samples after decimation by {q}: too few for "
                                  f"{i} block rows (need {8 * i})")
    orders = (np.arange(2, min(DEFAULT_MAX_ORDER, i) + 1, 2) if orders is None
              else np.array(sorted({int(n) for n in orders}), dtype=int))
    if orders.size == 0 or orders[0] < 1 or orders[-1] > i:
        raise IdentificationError(f"orders: each must lie in 1..{i} (the block rows)")
    basis, singular = _observability_basis(uu, yy, i)
    if f_tol_hz is None:
        f_tol_hz = 0.5 * sample_rate_hz / n_samples
    per_order = []
    for n in orders:
        gamma = basis[:, :n] * np.sqrt(singular[:n])
        a = np.linalg.lstsq(gamma[:-1], gamma[1:], rcond=None)[0]
        z = np.linalg.eigvals(a).astype(complex)
        z = z[np.abs(z) > 0]
        s = np.log(z) * fs
        f_hz = np.abs(s) / (2 * math.pi)
        zeta = -s.real / np.abs(s)
        keep = ((s.imag > 0) & (zeta > 0) & (zeta < max_damping_ratio)
                & (f_hz >= lo) & (f_hz <= hi))
        order_idx = np.argsort(f_hz[keep])
        s, f_hz, zeta = s[keep][order_idx], f_hz[keep][order_idx], zeta[keep][order_idx]
        ones = np.ones((s.size, 1), complex)      # one input, one output: no vector
        per_order.append(OrderPoles(order=int(n), pole=s, frequency_hz=f_hz,
                                    damping_ratio=zeta, participation=ones, mode_shape=ones))
    if frf is None:
        uf, yf = np.fft.rfft(np.asarray(u, float) - np.mean(u)), np.fft.rfft(
            np.asarray(y, float) - np.mean(y))
        freq = np.fft.rfftfreq(n_samples, 1.0 / sample_rate_hz)
        inside = (freq >= lo) & (freq <= hi) & (np.abs(uf) > 0)
        freq, h = freq[inside], (yf[inside] / uf[inside])
    else:
        freq, h = (np.asarray(frf[0], float), np.asarray(frf[1], complex))
    return diagram_from_orders(per_order, f_tol=f_tol, zeta_tol=zeta_tol, f_tol_hz=f_tol_hz,
                               mac_tol=None, frf_frequency_hz=freq, frf=h.reshape(-1, 1, 1),
                               weights=np.ones((freq.size, 1)), coherence=None, band=(lo, hi))


def ssi(u: ArrayLike, y: ArrayLike, sample_rate_hz: float, *, band: tuple[float, float],
        orders: Iterable[int] | None = None, block_rows: int = DEFAULT_BLOCK_ROWS,
        decimate: int | None = None, max_damping_ratio: float = DEFAULT_MAX_DAMPING_RATIO,
        f_tol: float = 0.01,
        zeta_tol: float = 0.05, min_fraction: float = 0.5,
        require: Sequence[str] = ("frequency",),
        frf: tuple[ArrayLike, ArrayLike] | None = None) -> LSCFResult:
    """SSI stabilisation diagram and its automatically selected poles.

    The diagram of :func:`ssi_diagram`; the selection of
    :func:`flexarm.identify.stabilisation.select_poles` (clusters of poles stable in frequency
    that repeat over ``min_fraction`` of the orders).

    Parameters
    ----------
    u, y, sample_rate_hz, band, orders, block_rows, decimate, max_damping_ratio, f_tol, zeta_tol,
    frf
        See :func:`ssi_diagram`.
    min_fraction : float, optional
        A cluster is a pole when it holds poles of this fraction of the orders [-] (0.5).
    require : sequence of str, optional
        Stability flags a pole needs to be clustered (default frequency).

    Returns
    -------
    flexarm.identify.stabilisation.LSCFResult
        The diagram and the selected poles (``expected_hz`` None).

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> rng = np.random.default_rng(3)
    >>> t = np.arange(20_000) / 100.0                    # 200 s at 100 Hz
    >>> wn = 2 * np.pi * 5.0                             # one mode: 5 Hz, 2 % damping
    >>> u = rng.standard_normal(t.size)                  # white-noise input
    >>> _, y, _ = signal.lsim(([wn**2], [1.0, 0.04 * wn, wn**2]), u, t)
    >>> result = ssi(u, y + 0.01 * rng.standard_normal(t.size), 100.0, band=(1.0, 20.0))
    >>> [(round(p.frequency_hz, 3), round(p.damping_ratio, 3)) for p in result.poles]
    [(5.0, 0.02)]
    """
    diagram = ssi_diagram(u, y, sample_rate_hz, band=band, orders=orders,
                          block_rows=block_rows, decimate=decimate,
                          max_damping_ratio=max_damping_ratio,
                          f_tol=f_tol, zeta_tol=zeta_tol, frf=frf)
    poles = (() if diagram.order.size == 0
             else select_poles(diagram, require=require, min_fraction=min_fraction))
    return LSCFResult.of(diagram, poles)
