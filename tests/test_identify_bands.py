"""Heavily damped modes: the modal fit's band checked against narrower ones.

Sources the modal fit's model (modes plus low-order polynomials) does not contain: the
single-link example's closed loop (the N-link simulator; its servo adds real poles at 0.74
and 3.67 Hz beside the zeta = 0.32 mode at 4.444 Hz), and a structure built here with
scipy.signal (a zeta = 0.3 mode at 4.5 Hz beside a real pole at 0.8 Hz, 1 % output noise),
and the same structure's FRF written here as a formula (the FRF-input fit, 1 % noise).
Fitted once on its +-0.9 f_n band, each gives a wrong frequency with a tight interval; the
band check must give intervals that cover, without making them useless. The thresholds were
set on seeds 0-23 (single link) and 0-11 (scipy structure, docs/identification.md); these
tests use seeds 100-111 of each.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import signal

import flexarm.identify.modalfit as modalfit
from flexarm.chain_parameters import load_chain_parameters
from flexarm.compare.chain import chain_closed_loop_hz
from flexarm.identify import FRF, identify
from flexarm.identify.frfinput import fit_modes_frf, pick_peaks_frf
from flexarm.simulate_chain import simulate_chain_experiment

SEEDS = range(100, 112)
SAMPLE_RATE_HZ = 100.0


def _scipy_record(seed: int, duration_s: float = 120.0):
    """u, y of the scipy structure: s^2 / (s^2 + 2 zeta w s + w^2) + a / (s + a)."""
    rng = np.random.default_rng(seed)
    n = round(duration_s * SAMPLE_RATE_HZ)
    u = rng.standard_normal(n)
    w, a = 2 * np.pi * 4.5, 2 * np.pi * 0.8
    y = np.zeros(n)
    for num, den in (([1.0, 0.0, 0.0], [1.0, 2 * 0.3 * w, w * w]), ([0.0, a], [1.0, a])):
        with warnings.catch_warnings():  # the leading zero of the real pole's numerator
            warnings.simplefilter("ignore", signal.BadCoefficients)
            b, d, _ = signal.cont2discrete((num, den), 1 / SAMPLE_RATE_HZ, method="zoh")
        y += signal.lfilter(np.ravel(b), d, u)
    return u, y + 0.01 * np.std(y) * rng.standard_normal(n)


@pytest.fixture(scope="module")
def single_link_records():
    arm = load_chain_parameters("data/single_link_example.toml")
    pole_hz = chain_closed_loop_hz(arm, [], [2.0], n_modes=8)[0][0]
    records = []
    for seed in SEEDS:
        run = simulate_chain_experiment(arm, [], [2.0], 60.0, SAMPLE_RATE_HZ, seed=seed,
                                        n_modes=8, band_hz=(0.0, 20.0))
        records.append((run.data["voltage_v"].to_numpy(), run.data["tip_accel_m_s2"].to_numpy()))
    return records, pole_hz


def _fits_near(records, truth_hz, n_peaks):
    fits, notes = [], []
    for u, y in records:
        ident = identify(u, y, SAMPLE_RATE_HZ, resolution_hz=0.049, n_peaks=n_peaks,
                         band=(0.5, 40.0), select="lowest")
        near = [f for f in ident.fits if abs(f.frequency_hz / truth_hz - 1) < 0.05]
        assert len(near) == 1, [f.frequency_hz for f in ident.fits]
        fits.append(near[0])
        notes.append(ident.to_dict()["notes"])
    return fits, notes


def _summary(fits, truth_hz):
    f = np.array([fit.frequency_hz for fit in fits])
    lo = np.array([fit.ci95_hz[0] for fit in fits])
    hi = np.array([fit.ci95_hz[1] for fit in fits])
    covered = int(np.count_nonzero((lo <= truth_hz) & (truth_hz <= hi)))
    return f / truth_hz - 1, np.median((hi - lo) / 2 / truth_hz), covered


def test_single_link_mode_is_covered_once_checked(single_link_records):
    # Measured on these seeds: coverage 12/12, errors -5.7e-4 .. +5.3e-4, median half-width
    # 6.2e-4. The bounds: 10 of 12 (honest 95 % intervals fall below it with probability
    # 2 %), a half-width under 2e-3 (three times the measured), errors under 2e-3, every fit
    # noted as narrowed.
    records, pole_hz = single_link_records
    fits, notes = _fits_near(records, pole_hz, 3)
    error, half, covered = _summary(fits, pole_hz)
    assert covered >= 10
    assert half < 2e-3
    assert np.max(np.abs(error)) < 2e-3
    assert all(fit.ci_method.startswith("covariance of the fit on") for fit in fits)
    assert all(any("the model does not hold over the wider band" in n for n in record)
               for record in notes)


def test_single_link_mode_fitted_once_on_the_wide_band_is_wrong(single_link_records,
                                                               monkeypatch):
    # The failure the check removes, on the same records: measured coverage 0/12, errors
    # +1.2e-3 .. +7.6e-3 with a median half-width of 5.2e-4.
    monkeypatch.setattr(modalfit, "_WIDE_BAND_FRACTION", np.inf)
    records, pole_hz = single_link_records
    fits, _ = _fits_near(records, pole_hz, 3)
    error, half, covered = _summary(fits, pole_hz)
    assert covered <= 2
    assert np.median(error) > 2e-3 and half < 1e-3
    assert all(fit.ci_method == "covariance" for fit in fits)


def test_scipy_structure_is_covered_once_checked(monkeypatch):
    # Measured on these seeds: coverage 12/12, errors -1.0e-2 .. +1.8e-2, median half-width
    # 2.2e-2; fitted once: coverage 0/12, errors -1.9e-2 .. -1.3e-2 with a half-width of
    # 2.0e-3. An interval ten times wider is what 1 % noise on a mode this damped supports;
    # the bounds: 10 of 12 covered, a half-width under 6e-2, errors under 5e-2.
    truth = 4.5
    records = [_scipy_record(seed) for seed in SEEDS]
    fits, _ = _fits_near(records, truth, 2)
    error, half, covered = _summary(fits, truth)
    assert covered >= 10
    assert half < 6e-2
    assert np.max(np.abs(error)) < 5e-2
    monkeypatch.setattr(modalfit, "_WIDE_BAND_FRACTION", np.inf)
    once, _ = _fits_near(records, truth, 2)
    _, half_once, covered_once = _summary(once, truth)
    assert covered_once <= 2 and half_once < 5e-3


def test_a_lightly_damped_mode_is_fitted_once():
    # The 7.3 Hz mode of the three-mode test system (zeta 0.005): its band is within
    # +-0.25 f_n, so no second fit, and its interval method stays the covariance.
    from synthetic_system import simulate

    u, y, rate = simulate(101, duration_s=300.0)
    ident = identify(u, y, rate, resolution_hz=0.049, n_peaks=3, band=(0.1, 20.0))
    light = [f for f in ident.fits if abs(f.frequency_hz - 7.3) < 0.1]
    assert len(light) == 1 and light[0].ci_method == "covariance"


def _frf(seed: int, df: float = 0.01) -> FRF:
    """The scipy structure's FRF s^2 / (s^2 + 2 zeta w s + w^2) + a / (s + a) on 0.01-20 Hz,
    with complex noise of 1 % of |H|."""
    rng = np.random.default_rng(seed)
    f = np.arange(df, 20.0, df)
    s = 2j * np.pi * f
    w, a = 2 * np.pi * 4.5, 2 * np.pi * 0.8
    h = s**2 / (s**2 + 2 * 0.3 * w * s + w * w) + a / (s + a)
    h = h + 0.01 * np.abs(h) * (rng.standard_normal(f.size)
                                + 1j * rng.standard_normal(f.size)) / np.sqrt(2)
    return FRF(f, h[:, None, None], np.full((f.size, 1), np.nan), None, df)


def _frf_fits():
    fits = []
    for seed in SEEDS:
        frf = _frf(seed)
        fit, = fit_modes_frf(frf, pick_peaks_frf(frf, 1, band=(1.0, 15.0)))[0]
        fits.append(fit)
    return fits


def test_frf_input_mode_is_covered_once_checked():
    # The FRF-input fit shares the rule. Measured on these seeds: coverage 11/12, errors
    # -1.2e-3 .. +8.0e-3, half-width 6.6e-3.
    fits = _frf_fits()
    error, half, covered = _summary(fits, 4.5)
    assert covered >= 10 and half < 2e-2 and np.max(np.abs(error)) < 2e-2
    assert all(fit.ci_method.startswith("covariance of the fit on") for fit in fits)


def test_frf_input_mode_fitted_once_on_the_wide_band_is_wrong(monkeypatch):
    # Measured on these seeds: coverage 0/12, errors +3.0e-2 .. +3.1e-2, half-width 2.3e-3.
    monkeypatch.setattr(modalfit, "_WIDE_BAND_FRACTION", np.inf)
    error, half, covered = _summary(_frf_fits(), 4.5)
    assert covered <= 2 and np.min(error) > 2e-2 and half < 5e-3
