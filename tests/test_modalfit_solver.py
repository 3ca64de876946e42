"""The modal fit's linear solver (projection on the polynomial columns, CholeskyQR2) against
``numpy.linalg.lstsq`` (SVD) on the whole matrix of the same band.

The two are different algorithms for one least-squares problem, so they agree to round-off
amplified by the problem's condition: measured 6e-15 to 6e-13 relative on these bands; the
tolerance 1e-9 is the one the fast solver is held to (the fits' outputs identical to that).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from flexarm.identify import record_spectra, record_spectrum
from flexarm.identify.modalfit import _Band, _logit, _poles, _start_costs

FS = 100.0
TOL = 1e-9  # relative; measured agreement 6e-15 to 6e-13 (see the module docstring)


def _record(seed: int, modes=((5.0, 0.02), (5.6, 0.01)), n=40_000):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = 0.05 * rng.standard_normal(n)
    for f_n, zeta in modes:
        z = np.exp(2 * np.pi * f_n * (-zeta + 1j * np.sqrt(1 - zeta**2)) / FS)
        y += signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    return u, y


def _band(spectra, lo=4.2, hi=6.4):
    f = spectra[0].frequency_hz
    return _Band(spectra, (f >= lo) & (f <= hi))


def _agree(band, poles):
    coef, residual = band.solve(poles)
    coef_ref, residual_ref = band._solve_lstsq(poles)
    assert band._q is not None  # the fast path was taken
    assert np.linalg.norm(residual - residual_ref) <= TOL * np.linalg.norm(residual_ref)
    n = 2 * poles.size  # the residues: the coefficients the fit returns
    assert np.allclose(coef[:n], coef_ref[:n], rtol=TOL, atol=TOL * np.max(np.abs(coef_ref[:n])))
    model = residual + band.target  # the whole model, all coefficients
    assert np.linalg.norm(band.target + residual_ref - model) <= TOL * np.linalg.norm(model)


@pytest.mark.parametrize("theta", [[5.0, _logit(0.02)], [5.3, _logit(0.2)],
                                   [5.0, 5.6, _logit(0.02), _logit(0.01)]])
def test_solve_matches_lstsq_one_record(theta):
    band = _band([record_spectrum(*_record(1), FS)])
    _agree(band, _poles(np.array(theta))[0])


def test_solve_matches_lstsq_two_records():
    band = _band(record_spectra([_record(1), _record(2)], FS))
    _agree(band, _poles(np.array([5.0, 5.6, _logit(0.02), _logit(0.01)]))[0])


def test_start_costs_match_lstsq():
    band = _band([record_spectrum(*_record(3), FS)], 4.6, 5.4)
    grid_f = 5.0 + 0.0025 * np.arange(-10, 11)
    grid_zeta = (0.002, 0.006, 0.02, 0.06, 0.2, 0.03)
    costs = _start_costs(band, grid_f, grid_zeta)
    ref = np.array([[np.sum(band._solve_lstsq(_poles(np.array([f, _logit(z)]))[0])[1] ** 2)
                     for z in grid_zeta] for f in grid_f])
    assert np.max(np.abs(costs - ref) / ref) <= TOL
    assert np.argmin(costs) == np.argmin(ref)


def test_degenerate_columns_fall_back_to_lstsq():
    """A zero input makes the input columns zero: the factorisation refuses, lstsq solves."""
    u, y = _record(4)
    spectrum = record_spectrum(u, y, FS)
    spectrum = type(spectrum)(**{**spectrum.__dict__,
                                 "input_dft": np.zeros_like(spectrum.input_dft)})
    band = _band([spectrum])
    assert band._q is None
    poles = _poles(np.array([5.0, _logit(0.02)]))[0]
    coef, residual = band.solve(poles)
    coef_ref, residual_ref = band._solve_lstsq(poles)
    assert np.array_equal(residual, residual_ref) and np.array_equal(coef, coef_ref)
