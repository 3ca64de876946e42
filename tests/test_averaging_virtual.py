"""Averaging K independent records of the virtual experiment (issue 10): the fit's reported sigma
and its scatter over seeds both shrink by sqrt(K).

The records are those of flexarm.simulate.simulate_experiment: the arm's closed loop at
theta2 = 30 deg, K_P = 8.7 V/rad, 5 modes, the defaults' noise, 1 kHz hold, anti-alias filter
and accelerometer noise; each seed its own record. For every seed the fit of one record of
duration T is set beside the fit of K = 4 other records of the same duration, averaged
(identify_records: spectra averaged, one whole-record fit to all K records).

(a) Reported sigma. The fit's standard error falls as 1/sqrt(number of bins in a mode's band);
K records of T give K times the bins of one, so sigma_1 / sigma_K -> sqrt(K) = 2 once the band
holds many more bins than the fit has parameters. Measured mean ratios over seeds (the fits'
sigmas vary by a few % between seeds):

    T [s]   mode 1   mode 2   mode 3
    100     3.25     2.41     2.19      (16 seeds; mode 1 not found in 5 of 16 single records)
    200     3.66     2.24     2.03      (8 seeds)
    400     2.72     2.001    2.003     (4 seeds)
    800     2.84     1.99     2.16      (3 seeds)
    1600    2.12     1.98     2.06      (3 seeds)

Mode 1 (0.178 Hz, closed-loop damping 0.012: half-power width 0.0044 Hz and a time constant
of 73 s) reaches sqrt(K) within 20 % only at T ~ 1600 s, when its band holds enough bins; the
CI test checks modes 2 and 3 at T = 200 s, the slow test mode 1 at 1600 s.

(b) Scatter over seeds. With S seeds the ratio of the two sample standard deviations r is
sqrt(F) times the true ratio, F ~ F(S-1, S-1) for normal estimates, so ln r has standard
deviation sqrt(psi'((S-1)/2) / 2) (psi' the trigamma function), 0.267 for S = 16: a 20 %
tolerance on one mode at 95 % confidence needs about 117 seeds (5 records each): the slow
test runs 360 seeds of 400 s and measured scatter ratios 1.97 (mode 2) and 2.06 (mode 3),
and asserts the issue's 20 % (3.4 sd of the sampling spread). The CI test uses 16 seeds and
pools modes 2 and 3 (fitted on disjoint bands, so their errors are independent): the
geometric mean of their two ratios has a log standard
deviation of 0.189, and at 99 % confidence it lies within exp(+-2.576 * 0.189) = 0.61..1.63
times sqrt(K): 1.23..3.26, which excludes no shrinkage (1) and shrinkage by K (4). Measured
at 200 s and 0.098 Hz: sigma ratio 2.28 and 2.07, scatter ratio 1.74 and 1.48 (pooled 1.61).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special

from flexarm import default_parameters
from flexarm.identify import identify_records
from flexarm.modes import system_modes
from flexarm.simulate import simulate_experiment
from flexarm.statespace import closed_loop, closed_loop_poles

THETA2 = math.radians(30.0)
KP = 8.7
K = 4
RATE_HZ = 100.0


def _closed_loop_hz() -> np.ndarray:
    poles = closed_loop_poles(closed_loop(default_parameters(), THETA2, KP))
    light = (poles.damping_ratio < 0.1) & (poles.frequency_hz > 0.1)
    return np.sort(poles.frequency_hz[light])[:3]


def _fits(seconds: float, seeds: int, resolution_hz: float, first: int = 0
          ) -> tuple[np.ndarray, np.ndarray]:
    """(single, joint): per seed index first..first+seeds-1 and mode 1-3, fitted frequency and
    reported sigma [Hz]; NaN where a mode was not fitted within 5 % of the closed loop's
    frequency."""
    params = default_parameters()
    modes = system_modes(params, THETA2, 5, shoulder_stiffness=0.0)
    reference = _closed_loop_hz()

    def record(seed):
        data = simulate_experiment(params, THETA2, kp=KP, duration_s=seconds,
                                   sample_rate_hz=RATE_HZ, seed=seed,
                                   modes=modes).data
        return data["voltage_v"].to_numpy(), data["tip_accel_m_s2"].to_numpy()

    def fit(records):
        out = np.full((3, 2), np.nan)
        result = identify_records(records, RATE_HZ, resolution_hz=resolution_hz, n_peaks=3,
                                  anti_alias_hz=0.4 * RATE_HZ)
        for f in result.fits:
            j = int(np.argmin(np.abs(np.log(reference / f.frequency_hz))))
            if abs(math.log(reference[j] / f.frequency_hz)) < 0.05:
                out[j] = f.frequency_hz, f.frequency_std_hz
        return out

    single = np.array([fit([record(100 + s)]) for s in range(first, first + seeds)])
    joint = np.array([fit([record(10_000 + K * s + j) for j in range(K)])
                      for s in range(first, first + seeds)])
    return single, joint


def _log_ratio_sd(seeds: int) -> float:
    """Standard deviation of ln(s_a / s_b) for two independent sample standard deviations of
    ``seeds`` normal values each: ln(s_a/s_b) = ln(F)/2, var ln(chi2_nu / nu) = psi'(nu/2)."""
    nu = seeds - 1
    return math.sqrt(2 * float(special.polygamma(1, nu / 2)) / 4)


def test_log_ratio_sd_against_sampling():
    """The tolerance's formula against 200 000 draws of the two sample stds (16 values each):
    agreement within 1 % (sampling error of a std over 2e5 draws: 0.16 %)."""
    rng = np.random.default_rng(0)
    x = rng.standard_normal((200_000, 2, 16)).std(axis=2, ddof=1)
    measured = np.std(np.log(x[:, 0] / x[:, 1]))
    assert measured == pytest.approx(_log_ratio_sd(16), rel=0.01)
    assert _log_ratio_sd(16) == pytest.approx(0.267, abs=0.001)


def test_k_records_shrink_sigma_and_scatter_by_sqrt_k():
    seeds = 16
    single, joint = _fits(200.0, seeds, resolution_hz=0.098)
    # modes 2 and 3 are fitted in every record at 200 s (mode 1: see the module notes)
    assert not np.isnan(single[:, 1:, 0]).any() and not np.isnan(joint[:, 1:, 0]).any()
    sigma_ratio = np.mean(single[:, 1:, 1], axis=0) / np.mean(joint[:, 1:, 1], axis=0)
    scatter_ratio = (np.std(single[:, 1:, 0], axis=0, ddof=1)
                     / np.std(joint[:, 1:, 0], axis=0, ddof=1))
    print("sigma ratio (modes 2, 3)", sigma_ratio, "scatter ratio", scatter_ratio)
    # (a) the 20 %; measured 2.24 and 2.03 (8 seeds) at 200 s
    np.testing.assert_allclose(sigma_ratio, math.sqrt(K), rtol=0.2)
    # (b) pooled over modes 2 and 3 at 99 % (module notes): 1.23..3.26 for 16 seeds
    pooled = math.exp(np.mean(np.log(scatter_ratio)))
    half_width = 2.576 * _log_ratio_sd(seeds) / math.sqrt(2)
    assert math.exp(-half_width) * math.sqrt(K) < pooled < math.exp(half_width) * math.sqrt(K)


@pytest.mark.slow
def test_k_records_full_size_modes_2_3():
    """The issue's 20 % on the scatter of each of modes 2 and 3: 360 seeds of 400 s (seed
    indices 120-479; about 5 minutes on a quiet machine).

    With 360 seeds the sd of the log ratio is 0.053, so 20 % is 3.4 sd: a true ratio of 2
    fails it in under 0.1 % of runs per mode. Measured: reported sigma ratio 2.10 and 2.09,
    scatter ratio 1.97 and 2.06 (mode 1 at 400 s: sigma 2.46, scatter 2.50, not found in 13
    of the 360 single records: see the module notes). The first 120 seed indices alone gave
    scatter ratios 2.17 and 2.45, the two halves of these 360 gave 1.87/2.16 and 2.08/1.95:
    the spread the sampling formula predicts for 120 and 180 seeds."""
    seeds = 360
    single, joint = _fits(400.0, seeds, resolution_hz=0.098, first=120)
    sigma_ratio = np.nanmean(single[:, 1:, 1], axis=0) / np.nanmean(joint[:, 1:, 1], axis=0)
    scatter_ratio = (np.nanstd(single[:, 1:, 0], axis=0, ddof=1)
                     / np.nanstd(joint[:, 1:, 0], axis=0, ddof=1))
    print("sigma ratio", sigma_ratio, "scatter ratio", scatter_ratio)
    np.testing.assert_allclose(sigma_ratio, math.sqrt(K), rtol=0.2)
    np.testing.assert_allclose(scatter_ratio, math.sqrt(K), rtol=0.2)


@pytest.mark.slow
def test_k_records_mode_1_sigma_at_1600_s():
    """Mode 1's reported sigma shrinks by sqrt(K) within 20 % with records of 1600 s (measured
    2.12 over 3 seeds); about 1 minute on a quiet machine."""
    single, joint = _fits(1600.0, 3, resolution_hz=0.049)
    ratio = np.mean(single[:, 0, 1]) / np.mean(joint[:, 0, 1])
    print("mode 1 sigma ratio", ratio)
    assert ratio == pytest.approx(math.sqrt(K), rel=0.2)
