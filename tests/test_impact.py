"""Impact-test tools (flexarm.identify.impact) on the shipped hammer record and on closed forms.

data/impact_test_1.tsv (pyFRF's public hammer test, 25.6 kHz, 1 s, 25600 samples) shows ONE
hit: the force is below 1 N up to sample 19 (0.85 N), 36.5 N at sample 20 (0.781 ms), peaks
at 68.64 N at sample 22 and is back to -0.21 N at sample 27; after that it stays within
±0.25 N (noise, 0.36 % of the peak). The acceleration peaks at 437.5 m/s² and is still at
1.5 m/s² (0.34 %) in the last 10 ms. Neither channel repeats its extreme value. These figures
are read off the file (its lines 23-31), not from the code under test.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import curve_fit

from flexarm.errors import IdentificationError, ParameterError
from flexarm.identify import impact
from flexarm.identify.records import read_log

IMPACT = Path(__file__).parents[1] / "data" / "impact_test_1.tsv"
COLUMNS = {"time_s": "X_Value", "voltage_v": "Force (N)",
           "tip_accel_m_s2": "Acceleration (m/s^2)"}


@pytest.fixture(scope="module")
def record():
    log = read_log(IMPACT, columns=COLUMNS)
    return log.voltage_v, log.tip_accel_m_s2, log.sample_rate_hz


# --- the shipped record ---------------------------------------------------------------------

def test_record_header_as_expected(record):
    force, _, rate = record
    assert force.size == 25600
    assert rate == pytest.approx(25600.0, rel=1e-8)  # time column printed to 1e-8 s
    assert force.max() == 68.6402 and int(np.argmax(force)) == 22


def test_force_window_on_the_real_hit(record):
    force, _, rate = record
    window = impact.force_window(force, rate)
    # 5 % of 68.64 N is 3.43 N: samples 20-26 are above it (36.5 ... 14.9 N), 19 and 27 not
    assert (window.start, window.stop, window.peak_index) == (20, 27, 22)
    assert window.taper == 7  # default taper: as long as the pulse
    assert window.length_s == pytest.approx(7 / 25600, rel=1e-8)
    w = window.weights
    assert np.all(w[20:27] == 1.0)
    assert np.all(w[:13] == 0.0) and np.all(w[34:] == 0.0)
    # the half-cosine taper: 0.5 (1 - cos(pi k / 8)), k = 1..7, rising before, falling after
    taper = 0.5 * (1 - np.cos(np.pi * np.arange(1, 8) / 8))
    np.testing.assert_allclose(w[13:20], taper, rtol=1e-15)
    np.testing.assert_allclose(w[27:34], taper[::-1], rtol=1e-15)
    windowed = window.apply(force)
    # the pulse is kept whole; the noise elsewhere (std 0.03 N after the pulse) is removed
    np.testing.assert_array_equal(windowed[20:27], force[20:27])
    assert np.count_nonzero(windowed[34:]) == 0
    frame = window.to_dataframe()
    assert list(frame.columns) == ["time_s", "weight"] and len(frame) == 25600


def test_force_window_length_option(record):
    force, _, rate = record
    window = impact.force_window(force, rate, length_s=0.001, taper_s=0.0)
    assert (window.start, window.stop) == (20, 20 + 26)  # round(0.001 s * 25600 Hz) = 26
    assert window.weights.sum() == 26
    with pytest.raises(ParameterError, match=r"length_s = 0.0001: shorter than the pulse \(7 "
                                             r"samples"):
        impact.force_window(force, rate, length_s=1e-4)


def test_exponential_window_on_the_real_record(record):
    force, accel, rate = record
    start = impact.force_window(force, rate).start
    window = impact.exponential_window(accel.size, rate, end_fraction=0.01, start=start)
    # tau = (25600 - 1 - 20) / rate / ln(100)
    assert window.tau_s == pytest.approx(25579 / 25600 / np.log(100), rel=1e-8)
    assert window.weights[-1] == pytest.approx(0.01, rel=1e-12)
    assert np.all(window.weights[:21] == 1.0)
    tail = np.abs(window.apply(accel)[-256:]).max()
    # 1.50 m/s^2 in the last 10 ms, times at most exp(-(25344 - 20)/25600/tau) = 0.0104
    assert tail <= 1.50319 * np.exp(-(25344 - 20) / rate / window.tau_s) * (1 + 1e-12)
    # the damping it adds at the record's first mode (near 99 Hz, say): 1/(tau 2 pi f)
    assert window.added_damping(100.0) == pytest.approx(
        np.log(100) / (25579 / 25600) / (2 * np.pi * 100.0), rel=1e-8)


def test_real_record_has_no_double_hit(record):
    force, _, rate = record
    check = impact.check_double_hit(force, rate, name=IMPACT.name, refuse=True)
    assert check.ok and check.second_index is None
    assert (check.first_index, check.first_peak) == (22, 68.6402)
    # independent: after the pulse (sample 27 on) nothing reaches 10 % of 68.64 N
    assert np.abs(force[27:]).max() < 0.1 * 68.6402
    assert check.to_dataframe().loc[0, "second_index"] == -1


def test_a_bounce_added_to_the_real_record_is_flagged_by_name(record):
    force, _, rate = record
    bounced = force.copy()
    delay = 256  # 10 ms later, 30 % of the pulse
    bounced[20 + delay:27 + delay] += 0.3 * force[20:27]
    check = impact.check_double_hit(bounced, rate, name="impact_test_1+bounce")
    assert not check.ok
    assert check.second_index == 22 + delay
    # the noise under the bounce shifts the ratio by at most 0.25 N / 68.64 N = 0.4 %
    assert check.ratio == pytest.approx(0.3, abs=0.004)
    assert check.delay_s == pytest.approx(delay / rate, rel=1e-12)
    with pytest.raises(IdentificationError, match=r"^impact_test_1\+bounce: double hit: a "
                                                  r"second pulse of 2\d\.\d .*10 ms after"):
        impact.check_double_hit(bounced, rate, name="impact_test_1+bounce", refuse=True)
    # a bounce under the fraction is not a double hit
    assert impact.check_double_hit(bounced, rate, fraction=0.35).ok


def test_a_harder_second_hit_is_still_the_second():
    force = np.zeros(1000)
    force[100:103] = [20.0, 50.0, 20.0]
    force[400:403] = [40.0, 90.0, 40.0]
    check = impact.check_double_hit(force, 1000.0, name="hit")
    assert (check.ok, check.first_index, check.second_index) == (False, 101, 401)
    assert check.ratio == pytest.approx(90 / 50, rel=1e-15)


def test_real_record_is_not_clipped(record):
    force, accel, _ = record
    for values, channel in ((force, "Force (N)"), (accel, "Acceleration (m/s^2)")):
        check = impact.check_clipping(values, name=IMPACT.name, channel=channel, refuse=True)
        assert check.ok and check.n_runs == 0
        # independent: each channel reaches its maximum and its minimum once
        assert np.count_nonzero(values == values.max()) == 1
        assert np.count_nonzero(values == values.min()) == 1


def _runs_by_loop(values, level, shortest):
    """(first sample, length) of runs of >= shortest samples at +-level: a plain loop."""
    runs, k = [], 0
    while k < values.size:
        for sign in (1.0, -1.0):
            j = k
            while j < values.size and sign * values[j] >= level:
                j += 1
            if j - k >= shortest:
                runs.append((k, j - k))
            if j > k:
                k = j - 1
                break
        k += 1
    return runs


def test_the_real_response_clipped_is_flagged(record):
    _, accel, _ = record
    # the response at 25.6 kHz is impulsive: above 300 m/s^2 for 20 samples in runs of 1-2,
    # so it is clipped at 150 m/s^2 (427 samples beyond), as a +-150 m/s^2 sensor would
    clipped = np.clip(accel, -150.0, 150.0)
    expected = _runs_by_loop(clipped, 150.0, 3)
    check = impact.check_clipping(clipped, name="impact_test_1", channel="accel")
    assert not check.ok
    assert (check.n_runs, check.first_index) == (len(expected), expected[0][0])
    assert check.longest_run == max(n for _, n in expected)
    assert check.n_clipped == sum(n for _, n in expected)
    # with the stated range, every sample at or beyond it counts (runs of 1 included)
    over = np.count_nonzero(np.abs(accel) >= 300.0)
    ranged = impact.check_clipping(accel, adc_range=300.0, name="impact_test_1",
                                   channel="accel")
    assert ranged.n_clipped == over == 20 and not ranged.ok
    with pytest.raises(IdentificationError, match=r"^impact_test_1: channel accel clipped: "
                                                  r"\d+ runs? of up to \d+ samples at the "
                                                  r"ADC range \[-300, 300\]"):
        impact.check_clipping(accel, adc_range=(-300.0, 300.0), name="impact_test_1",
                              channel="accel", refuse=True)
    assert impact.check_clipping(accel, adc_range=500.0).ok


def test_synthetic_clipped_record_flagged():
    t = np.arange(2048) / 2048.0
    response = 3.0 * np.exp(-2.0 * t) * np.sin(2 * np.pi * 40.0 * t)
    saturated = np.clip(response, -2.0, 2.0)
    # closed form: |response| >= 2 where exp(-2t)|sin| >= 2/3, the first peaks only
    check = impact.check_clipping(saturated)
    expected = np.abs(response) >= 2.0
    assert check.n_clipped == np.count_nonzero(expected)
    assert check.first_index == int(np.argmax(expected))
    assert {check.low, check.high} == {-2.0, 2.0}
    assert impact.check_clipping(response).ok
    frame = check.to_dataframe()
    assert frame.loc[0, "n_runs"] == check.n_runs


def test_trigger_split_of_the_real_record(record):
    force, _, rate = record
    hits = impact.split_hits(force, rate, level=5.0, pretrigger_samples=16)
    # one hit: the force crosses 5 N once, at sample 20 (36.5 N; 0.85 N before)
    assert hits.n_hits == 1 and hits.triggers == (20,)
    assert (hits.starts, hits.stops) == ((4,), (25600,))
    # the file keeps 20 samples before the trigger: a 32-sample pre-trigger drops the hit
    short = impact.split_hits(force, rate, level=5.0, pretrigger_samples=32)
    assert short.n_hits == 0 and short.dropped == (20,)


def test_trigger_split_of_repeated_real_hits(record):
    force, accel, rate = record
    # three copies of the first 0.25 s (6400 samples) end to end: three hits
    long_force = np.tile(force[:6400], 3)
    long_accel = np.tile(accel[:6400], 3)
    hits = impact.split_hits(long_force, rate, level=5.0, pretrigger_samples=16,
                             length_samples=4096)
    assert hits.triggers == (20, 6420, 12820)
    assert hits.n_hits == 3
    for k in range(3):
        np.testing.assert_array_equal(hits.segment(k, long_accel), accel[4:4100])
    frame = hits.to_dataframe()
    np.testing.assert_allclose(frame["trigger_time_s"], np.array([20, 6420, 12820]) / rate)
    # a bounce inside a hit's length does not start a hit; without a length it does
    bounced = long_force.copy()
    bounced[276:283] += 0.3 * long_force[20:27]
    assert impact.split_hits(bounced, rate, level=5.0, pretrigger_samples=16,
                             length_samples=4096).n_hits == 3
    assert impact.split_hits(bounced, rate, level=5.0, pretrigger_samples=16).n_hits == 4


# --- the damping an exponential window adds: against a closed-form single mode --------------

def _damped_sine(t, amplitude, sigma, omega_d):
    return amplitude * np.exp(-sigma * t) * np.sin(omega_d * t)


@pytest.mark.parametrize(("frequency_hz", "zeta", "end_fraction"),
                         [(95.0, 0.02, 0.01), (310.0, 0.01, 0.05), (40.0, 0.005, 0.01)])
def test_exponential_window_damping_correction_closed_form(frequency_hz, zeta, end_fraction):
    """The closed-form impulse response of one mode, windowed, then identified by a least-
    squares fit of a damped sine (scipy): its damping minus 1/(τ ω_n) is the true damping."""
    rate, n = 2048.0, 1024
    t = np.arange(n) / rate
    omega = 2 * np.pi * frequency_hz
    omega_d = omega * np.sqrt(1 - zeta ** 2)
    response = _damped_sine(t, 1.0, zeta * omega, omega_d)
    window = impact.exponential_window(n, rate, end_fraction=end_fraction)
    (_, sigma_fit, omega_d_fit), _ = curve_fit(
        _damped_sine, t, window.apply(response), p0=(1.0, zeta * omega * 2, omega_d * 1.001))
    omega_n_fit = np.hypot(sigma_fit, omega_d_fit)
    zeta_fit = sigma_fit / omega_n_fit
    # the window's decay rate adds exactly 1/tau (noise-free fit: 1e-9 relative)
    assert sigma_fit == pytest.approx(zeta * omega + 1 / window.tau_s, rel=1e-9)
    # first order: zeta_fit - 1/(tau omega_n) = zeta up to the neglected change of omega_n;
    # measured 8.6e-6, 3.6e-7 and 4.3e-6 for these cases (zeta' = 0.035, 0.013, 0.042):
    # tolerance 2e-5
    first_order = zeta_fit - window.added_damping(omega_n_fit / (2 * np.pi))
    assert first_order == pytest.approx(zeta, abs=2e-5)
    # the exact shift of the pole's real part recovers zeta to the fit's precision (measured
    # within 1e-15): tolerance 1e-12
    exact = window.corrected_damping(zeta_fit, omega_n_fit / (2 * np.pi))
    assert exact == pytest.approx(zeta, abs=1e-12)


def test_added_damping_formula():
    # 1 / (tau omega_n): tau = 0.1 s, 50 Hz -> 1 / (0.1 * 314.159...) = 0.0318310
    assert impact.exponential_added_damping(0.1, 50.0) == pytest.approx(1 / (10 * np.pi),
                                                                       rel=1e-15)
    np.testing.assert_allclose(impact.exponential_added_damping(0.1, [50.0, 100.0]),
                               [1 / (10 * np.pi), 1 / (20 * np.pi)], rtol=1e-15)
    with pytest.raises(ParameterError, match=r"tau_s = 0.0: must be positive"):
        impact.exponential_added_damping(0.0, 50.0)


@pytest.mark.parametrize(("call", "message"), [
    (lambda: impact.force_window(np.zeros(10), 100.0), r"all samples are zero"),
    (lambda: impact.force_window(np.ones((2, 3)), 100.0), r"one-dimensional"),
    (lambda: impact.force_window([1.0, np.nan], 100.0), r"sample 1 is nan"),
    (lambda: impact.exponential_window(10, 100.0, end_fraction=1.0), r"end_fraction = 1.0"),
    (lambda: impact.check_double_hit(np.ones(10), 1.0, fraction=0.1, decay_fraction=0.2),
     r"decay_fraction = 0.2"),
    (lambda: impact.check_clipping(np.ones(10), adc_range=(1.0, -1.0)), r"low must be below"),
    (lambda: impact.split_hits(np.ones(10), 1.0, level=0.0), r"level = 0"),
    (lambda: impact.split_hits(np.ones(10), 1.0, level=1.0, pretrigger_samples=4,
                               length_samples=3), r"length_samples = 3"),
], ids=["zero-force", "2d", "nan", "end-fraction", "decay", "range", "level", "length"])
def test_bad_arguments_refused(call, message):
    with pytest.raises(ParameterError, match=message):
        call()
