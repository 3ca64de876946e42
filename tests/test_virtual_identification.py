"""The identification targets on the project's real virtual experiment (section 4.2 of the paper).

Logs: ``simulate_experiment(default_parameters(), theta2, 8.7, 600, 100, seed=s, n_modes=8)``
(Table 2 arm, K_P = 8.7 V/rad, 600 s at 100 Hz, white-noise voltage 0-20 Hz, accelerometer
noise 1e-3 m/s² RMS), identified with ``identify_log``'s defaults (no band). References: the
closed-loop poles of ``compare.model_frequencies`` (12 model modes) for the accuracy targets;
for the interval coverage the poles of the 8-mode model the logs were simulated with, because
the fit resolves the difference: 1e-7 to 5e-7 Hz (up to 5e-6 bin) for modes 2-3, more than the
half-width of mode 3's interval (docs/identification.md, section 4).

Targets (the project's issue): raw peaks (maxima of |H1|, or of |H1|/omega^2 on a flank)
within one bin of the truth for modes 2 and 3 and two bins for mode 1, at 0.049 and 0.098 Hz;
the fit within 0.1 bin; its 95% interval covering the truth in at least 90% of 20 seeds. The
quick checks use 0°, 45°, 90° and seeds 0-7; the checks over all seven angles use 20 seeds
held out (100-119): the peak rule and the tolerances were measured on seeds 0-19
(docs/identification.md), so they are not tested on the seeds they were tuned on. Counts are
binomial bounds (tests/binomial_bounds.py), not the counts measured on some seeds.
"""

from __future__ import annotations

import math
import time
from functools import cache

import numpy as np
import pytest
from binomial_bounds import count_ceiling, coverage_floor

from flexarm import default_parameters
from flexarm.compare import model_frequencies
from flexarm.identify import identify_log
from flexarm.identify.records import Log, read_log
from flexarm.simulate import simulate_experiment

KP = 8.7
RESOLUTIONS = (0.049, 0.098)
FEW_ANGLES = (0.0, 45.0, 90.0)
ALL_ANGLES = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
FEW_SEEDS = range(8)
HELD_OUT_SEEDS = range(100, 120)  # the rule and tolerances were measured on seeds 0-19
PEAK_TOLERANCE_BINS = np.array([2.0, 1.0, 1.0])  # modes 1, 2, 3 (the issue)
FIT_TOLERANCE_BINS = 0.1
# Raw peaks outside the target are chance events: on seeds 0-19 one of 840 (at 60° mode 2,
# 0.7319 Hz, lies 0.011 bin above bin 15 of the 0.0488 Hz grid, and in seed 0 |H1| is larger
# one bin up, 2.45 against 2.14: 1.011 bins off). The one-sided 95 % upper bound of that rate
# is chi2.ppf(0.95, 4) / 2 = 4.74 in 840 (Poisson); the held-out checks allow the count of
# misses a rate that high exceeds with probability 1e-3 per check (count_ceiling): 3 of 60
# peaks, each still within twice the tolerance.
MISS_RATE_UPPER = 4.74 / 840


@cache
def _experiment(theta2_deg: float, seed: int):
    return simulate_experiment(default_parameters(), math.radians(theta2_deg), kp=KP,
                               duration_s=600.0,
                               sample_rate_hz=100.0, seed=seed, n_modes=8)


def _log(theta2_deg: float, seed: int) -> Log:
    # The log as read_log returns it (the CSV round trip is tested in test_logs.py and once
    # below; skipping it here keeps the suite fast).
    experiment = _experiment(theta2_deg, seed)
    return Log(data=experiment.data, sample_rate_hz=100.0, metadata=experiment.metadata)


@cache
def _identify(theta2_deg: float, seed: int, resolution_hz: float):
    return identify_log(_log(theta2_deg, seed), resolution_hz=resolution_hz, n_peaks=3)


@cache
def _truth(theta2_deg: float, n_model_modes: int = 12):
    model = model_frequencies(default_parameters(), math.radians(theta2_deg), KP,
                              n_model_modes=n_model_modes)
    return model.closed_loop_hz[:3], model.closed_loop_damping[:3]


def _errors_in_bins(theta2_deg, seeds, resolution_hz):
    """Raw-peak and fit errors [bins] against the closed-loop poles, shape (seeds, 3)."""
    f_true, _ = _truth(theta2_deg)
    peaks, fits = [], []
    for seed in seeds:
        ident = _identify(theta2_deg, seed, resolution_hz)
        assert len(ident.peaks) == len(ident.fits) == 3, (seed, ident.notes)
        bin_hz = ident.estimate.resolution_hz
        peaks.append([(p.frequency_hz - f) / bin_hz for p, f in zip(ident.peaks, f_true,
                                                                   strict=True)])
        fits.append([(x.frequency_hz - f) / bin_hz for x, f in zip(ident.fits, f_true,
                                                                  strict=True)])
    return np.array(peaks), np.array(fits)


def _coverage(theta2_deg, seeds, resolution_hz):
    """Fraction of seeds whose 95% frequency interval holds the simulated system's pole."""
    f_true, _ = _truth(theta2_deg, n_model_modes=8)
    inside = [[lo <= f <= hi for (lo, hi), f in
               zip([x.ci95_hz for x in _identify(theta2_deg, seed, resolution_hz).fits],
                   f_true, strict=True)] for seed in seeds]
    return np.mean(inside, axis=0)


def _check_accuracy(theta2_deg, seeds, resolution_hz, max_misses=0):
    peaks, fits = _errors_in_bins(theta2_deg, seeds, resolution_hz)
    misses = np.abs(peaks) > PEAK_TOLERANCE_BINS
    assert misses.sum() <= max_misses, peaks[misses]
    assert np.all(np.abs(peaks) <= 2 * PEAK_TOLERANCE_BINS), np.abs(peaks).max(axis=0)
    worst_fit = np.abs(fits).max(axis=0)
    assert np.all(worst_fit < FIT_TOLERANCE_BINS), worst_fit


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS, ids=["0.049Hz", "0.098Hz"])
@pytest.mark.parametrize("theta2_deg", FEW_ANGLES, ids=lambda d: f"{d:g}deg")
def test_peaks_and_fits_on_the_virtual_experiment(theta2_deg, resolution_hz):
    # Measured over 20 seeds and all seven angles (docs/identification.md): raw peaks at
    # most 1.6 / 0.8 / 0.9 bins off, fits at most 3e-5 bin.
    _check_accuracy(theta2_deg, FEW_SEEDS, resolution_hz)


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS, ids=["0.049Hz", "0.098Hz"])
def test_ci_coverage_over_8_seeds(resolution_hz):
    # 8 seeds at each of three angles, pooled per mode: 24 intervals. A 95% interval covers
    # at least 21 of 24 with probability 0.97; the threshold 21/24 = 87.5% is the 90%
    # less one interval, so that an honest 95% interval passes by design, not by luck.
    coverage = np.mean([_coverage(d, FEW_SEEDS, resolution_hz) for d in FEW_ANGLES], axis=0)
    assert np.all(coverage >= 21 / 24), coverage


def test_defaults_search_below_the_anti_alias_corner_and_are_fast(tmp_path):
    # Through a real CSV log, with no band: the first three resonances, in well under the
    # issue's "few seconds" (measured about 0.3 s on a 2-core container).
    log = read_log(_experiment(45.0, 0).to_log(tmp_path / "virtual_theta45.csv"))
    start = time.perf_counter()
    ident = identify_log(log, resolution_hz=0.049)
    elapsed = time.perf_counter() - start
    assert elapsed < 5.0, elapsed
    f_true, _ = _truth(45.0)
    assert [p.frequency_hz for p in ident.peaks] == pytest.approx(f_true,
                                                                  abs=2 * 100 / 2048)
    assert max(p.frequency_hz for p in ident.peaks) < 0.4 * log.sample_rate_hz
    # one note, and it is the leakage note: the Table 2 modes (2 zeta f_n = 0.005-0.03 Hz)
    # are narrower than the 0.049 Hz bin
    assert len(ident.notes) == 1
    assert ident.notes[0].startswith("resonances narrower than the 0.04883 Hz resolution")


def test_mode_1_on_the_flank_is_read_off_the_displacement_like_frf():
    # At 90° and 0.098 Hz bins mode 1 (0.217 Hz, between bins 2 and 3) is on the rising
    # flank of mode 2: |H1| increases from bin 1 to bin 6 in seeds 1-4, no local maximum.
    # |H1|/omega^2 peaks at bin 2 (0.195 Hz, 0.22 bin off) and the peak says so.
    f_true, _ = _truth(90.0)
    picked = [_identify(90.0, seed, 0.098).peaks[0] for seed in FEW_SEEDS]
    on_flank = [p for p in picked if p.picked_on == "|H|/omega^2"]
    assert len(on_flank) >= 3, picked
    for p in on_flank:
        assert abs(p.frequency_hz - f_true[0]) <= p.resolution_hz


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS, ids=["0.049Hz", "0.098Hz"])
@pytest.mark.parametrize("theta2_deg", ALL_ANGLES, ids=lambda d: f"{d:g}deg")
def test_all_angles_over_20_held_out_seeds(theta2_deg, resolution_hz):
    # 60 raw peaks per angle and resolution: misses at most count_ceiling(60, 4.74/840) = 3
    _check_accuracy(theta2_deg, HELD_OUT_SEEDS, resolution_hz,
                    max_misses=count_ceiling(3 * len(HELD_OUT_SEEDS), MISS_RATE_UPPER))


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS, ids=["0.049Hz", "0.098Hz"])
def test_ci_coverage_over_20_held_out_seeds_at_all_angles(resolution_hz):
    coverage = np.array([_coverage(d, HELD_OUT_SEEDS, resolution_hz) for d in ALL_ANGLES])
    n = len(HELD_OUT_SEEDS)
    # Binomial floors for honest 95 % intervals, 24 checks per resolution at 2e-4 each (a
    # false failure in under 0.5 % of runs): pooled over the seven angles (140 intervals per
    # mode) at least 122, i.e. 87 % (the target is 90 %; measured on the tuning seeds
    # 93.6 %, 96.4 %, 95.7 %); per angle and mode at least 14 of 20 (measured 17-20 there).
    pooled = np.round(coverage.sum(axis=0) * n).astype(int)
    assert np.all(pooled >= coverage_floor(7 * n, 0.95, 2e-4)), coverage
    assert np.all(np.round(coverage * n) >= coverage_floor(n, 0.95, 2e-4)), coverage


def test_reported_sigma_against_the_scatter_over_seeds():
    # The width of the 95% interval: the RMS standard error the fit reports against the
    # RMS error of the fit about the simulated (8-mode) poles, pooled over 3 angles x 8
    # seeds, per mode. Target [0.6, 1.7] (the issue); ten times inflated standard errors
    # fail it.
    ratios = []
    for mode in range(3):
        err, std = [], []
        for theta2_deg in FEW_ANGLES:
            f_true, _ = _truth(theta2_deg, n_model_modes=8)
            for seed in FEW_SEEDS:
                fit = _identify(theta2_deg, seed, 0.049).fits[mode]
                err.append(fit.frequency_hz - f_true[mode])
                std.append(fit.frequency_std_hz)
        ratios.append(math.sqrt(np.mean(np.square(std)) / np.mean(np.square(err))))
    assert np.all((np.array(ratios) >= 0.6) & (np.array(ratios) <= 1.7)), ratios


def test_a_short_record_says_which_model_modes_it_did_not_find():
    # 60 s at 30 deg: 4 Welch segments. The model's modes are 0.178, 0.855, 4.48 Hz (closed
    # loop, the log header's 5 modes); whatever is found is labelled by the model mode it
    # matches, and every model mode not found has a note with its reason.
    from flexarm.compare import LogModel, compare_identification

    experiment = simulate_experiment(default_parameters(), math.radians(30.0), kp=KP,
                                     duration_s=60.0, sample_rate_hz=100.0,
                                     seed=0)
    log = Log(data=experiment.data, sample_rate_hz=100.0, metadata=experiment.metadata)
    ident = identify_log(log, resolution_hz=0.049)
    out = compare_identification(ident, default_parameters(), math.radians(30.0), kp=KP,
                                 log_model=LogModel.from_metadata(log.metadata))
    model_hz = [m["closed_loop_hz"] for m in out.modes]
    for resonance, fit in zip(out.resonances, ident.fits, strict=True):
        if resonance["model_mode"] is not None:  # within a factor 1.5 of its model mode
            ratio = fit.frequency_hz / model_hz[resonance["model_mode"] - 1]
            assert 1 / 1.5 <= ratio <= 1.5
    found = {r["model_mode"] for r in out.resonances}
    for mode in (1, 2, 3):
        if mode not in found:
            assert any(n.startswith(f"model mode {mode} (closed loop") and
                       ("too few averages (4 segments" in n or "low coherence" in n)
                       for n in out.notes), out.notes
    assert 1 not in found  # mode 1 (0.178 Hz) rings for 76 s: not in a 60 s record
