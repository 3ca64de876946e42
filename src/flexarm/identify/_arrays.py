"""Checks and small array helpers shared by the FRF-domain estimators of this package.

The p-LSCF estimator (:mod:`flexarm.identify.lscf`) and the residue fit with the poles fixed
(:func:`flexarm.identify.shapes.modal_residues`) take the same FRF arrays, weights and band;
their checks and the two vector helpers live here, once. Internal: not part of the public API.
"""

from __future__ import annotations

import math

import numpy as np

from flexarm.errors import IdentificationError

__all__ = ["band_mask", "check_frf", "check_weights", "real_imag", "unit_rows"]


def check_frf(frequency_hz, frf) -> tuple[np.ndarray, np.ndarray]:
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


def check_weights(weights, frequency_hz, frf) -> np.ndarray:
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


def band_mask(frequency_hz, frf, band) -> tuple[np.ndarray, tuple[float, float]]:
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



def real_imag(a: np.ndarray) -> np.ndarray:
    """Real and imaginary parts stacked along the first axis (complex equations as real ones)."""
    return np.concatenate([a.real, a.imag], axis=0)


def unit_rows(v: np.ndarray) -> np.ndarray:
    """``v`` scaled to unit norm along its last axis (a zero vector stays zero)."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)
