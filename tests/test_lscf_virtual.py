"""p-LSCF selection and the whole-record fit started from it, on the virtual experiment.

Logs: ``simulate_experiment(default_parameters(), theta2, 8.7, 600, 100, seed=s, n_modes=8)``
(Table 2 arm, K_P = 8.7 V/rad, 600 s at 100 Hz), as in test_virtual_identification.py. The
FRF is ``frf_estimate`` at each resolution of ``flexarm.paper.RESOLUTIONS_HZ``; the diagram
is ``lscf`` over orders 2-40 (0.049 Hz) or 2-30 (0.098 Hz) on 0.03-6 Hz with the estimate's
coherence, ``weights="coherence"`` (inverse-std weights) and ``max_damping_ratio`` 0.5.
References, computed independently of the estimator: the closed-loop poles of
``compare.model_frequencies`` (12 model modes) for the accuracy, those of the 8-mode model
the logs were simulated with for the interval coverage (the fit resolves the difference, see
test_virtual_identification.py).

What the selection is held to (measured on 3 angles x 8 seeds, docs/identification.md, section 9):

* no spurious pole in 0.1-6 Hz: every selected pole lies within one FRF bin of a closed-loop
  mode, at most one per mode, and within half a bin of it (the Welch estimate is biased by
  leakage: every mode is narrower than a bin; measured at most 0.35 bin at 0.049 Hz and
  0.26 bin at 0.098 Hz);
* modes 2 and 3 selected in every log at both resolutions; mode 1 (0.17-0.22 Hz, 3-4 bins
  above 0 Hz, coherence 0.1-0.4 there) in 21 of 24 at 0.049 Hz with the default rule, 24 of
  24 with the opt-in contribution rule (``min_fraction`` 0.45, ``min_contribution`` 0.5), and
  listed in ``not_found`` otherwise. At 0.098 Hz the data alone never select mode 1 (the
  floors of the data-only rule are the measured counts, to catch a regression);
* with the model's support (``model_support`` 1, what ``identify(method="lscf")`` uses with
  model frequencies): modes 1-3 in 24 of 24 logs at both resolutions, no spurious pole,
  mode 1 supported by the model in 24 logs at 0.098 Hz and in the 3 the count misses at
  0.049 Hz. Its frequency is then the median of the diagram's poles in the model's interval
  (one bin either side of the closed-loop mode): measured at most 0.72 bin off at 0.098 Hz
  (0.44 at 0.049 Hz), so it is held to that interval, not to half a bin. The fit started
  from that selection alone (``fit_start(result)``, no model seeds) meets the targets;
* negative control: the same logs with fake model modes at 1.2, 3.0 and 5.5 Hz (where the
  arm has none, intervals one bin either side) select no pole there in any log at either
  resolution, and the selection of modes 1-3 is unchanged by the fake rows (the diagram's
  poles in those intervals carry at most 0.66 of ``|H|``, mode 1's 1.96-8.35).

Why not at 0.098 Hz (measured on the same 24 logs, orders 2-40, ``max_damping_ratio`` 0.95): mode 1
(true damping 0.012-0.014, half-power width 0.004-0.006 Hz, decay time 58-76 s against
10.24 s segments) sits at 1.8-2.2 bins; the three bins around it have coherence 0.01-0.55
(median below 0.1 in the first two): leakage, not noise (the accelerometer noise's spectrum
is five orders below the signal's there). The coherence weights give those bins 1/100-1/800
of the weight of the 2-3.5 Hz bins between modes 2 and 3 (``sqrt(gamma^2 / (1 - gamma^2))``
0.2-0.6 against 60-170), so the estimator puts no pole near mode 1 below
order 18-24; above, a pole within one bin appears in 8-12 of the 20 orders, with an apparent
damping of 0.25-0.49 (the Hann kernel's width, not the mode's) and a median offset of -0.19
to +0.70 bin (scatter 0.06-0.31 bin over the orders). Under half the orders, it fails the
clustering's count; lowering the count (0.25-0.45 of the orders, or "present in 80-90 % of
the orders since its first appearance") admits poles in the high-coherence 1.8-3.9 Hz region
that repeat as often (6-19 of 24 logs with a spurious pole), and the contribution rule that
removes those leaves modes 2-3 split into two clusters less than a bin apart at orders
above 30 (7-16 logs). No weighting tried changed this (a relative error floor of 0.3-10 % in
the weights, the coherence capped at 0.5 or 0.9, weights 1/|H|, unit weights), nor the
displacement FRF ``H / (i w)^2`` (mode 1 0 of 24, modes 2-3 lost in 5-6 logs), nor the 0 Hz
bin in the band, nor a band 0.03-1.5 Hz (15 bins: orders up to 14; mode 1 in 6 of 24).

That is what the model's support answers: in the model's interval, and only there, the
count is waived, and the pole must carry the FRF instead (its own term peaking at >= 1 |H|,
``select_poles``). Mode 1 has a pole in its interval at 1-4 of the 14 default orders (2-28;
none frequency-stable in 8 of 24 logs), fewer than a fake interval at 3.0 Hz (up to 8): a
count alone cannot tell them apart, the contribution does.

The fit: ``fit_modes`` from ``fit_start(result, model_seeds=True)`` (the selected poles, and
the model's frequency for a mode not found) meets the targets of the peak method: within 0.1
bin of the closed-loop poles, 95 % intervals covering the simulated poles in >= 90 %; so does
``fit_start(result)`` of the model-supported selection, without model seeds.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from flexarm import default_parameters
from flexarm.compare import model_frequencies
from flexarm.identify import LSCFOptions, fit_modes, frf_estimate, record_spectrum
from flexarm.identify.lscf import lscf
from flexarm.identify.stabilisation import fit_start
from flexarm.paper import RESOLUTIONS_HZ
from flexarm.simulate import simulate_experiment

KP = 8.7
FEW_ANGLES = (0.0, 45.0, 90.0)
ALL_ANGLES = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
FEW_SEEDS = range(8)
ALL_SEEDS = range(20)
# Orders: the highest keeps the unknowns, 2 (n + 1) for one input, at or below half the 2 n_bins
# real equations of the band (122 bins at 0.049 Hz, 61 at 0.098 Hz). Orders 2-40 at 0.098 Hz
# (82 unknowns for 122 equations) fitted noise: a spurious pole at 1.81 Hz in 1 of 24 logs.
ORDERS = {RESOLUTIONS_HZ[0]: range(2, 41, 2), RESOLUTIONS_HZ[1]: range(2, 31, 2)}
BAND = (0.03, 6.0)
SELECTED_TOLERANCE_BINS = 0.5
MODEL_SUPPORTED_TOLERANCE_BINS = 1.0
# The pipeline's rule with model frequencies (flexarm.identify.pipeline._MODEL_SUPPORT): a
# model mode no cluster matches is selected if the diagram's poles in its interval carry the
# FRF (own term >= 1 |H|). Fake model modes where the arm has none, for the negative control.
MODEL_RULE = (("model_support", 1.0),)
FAKE_HZ = (1.2, 3.0, 5.5)
FIT_TOLERANCE_BINS = 0.1
RES_IDS = [f"{r:g}Hz" for r in RESOLUTIONS_HZ]


@cache
def _record(theta2_deg: float, seed: int):
    experiment = simulate_experiment(default_parameters(), math.radians(theta2_deg), kp=KP,
                                     duration_s=600.0,
                                     sample_rate_hz=100.0, seed=seed, n_modes=8)
    return (experiment.data["voltage_v"].to_numpy(),
            experiment.data["tip_accel_m_s2"].to_numpy())


@cache
def _truth(theta2_deg: float, n_model_modes: int = 12) -> np.ndarray:
    model = model_frequencies(default_parameters(), math.radians(theta2_deg), KP,
                              n_model_modes=n_model_modes)
    return np.asarray(model.closed_loop_hz[:3])


@cache
def _estimate(theta2_deg: float, seed: int, resolution_hz: float):
    u, y = _record(theta2_deg, seed)
    return frf_estimate(u, y, 100.0, resolution_hz=resolution_hz)


@cache
def _lscf(theta2_deg: float, seed: int, resolution_hz: float, rule: tuple = (),
          fake_hz: tuple = (), orders: tuple | None = None, band: tuple = BAND):
    est = _estimate(theta2_deg, seed, resolution_hz)
    f = np.concatenate([_truth(theta2_deg), fake_hz])
    bin_hz = est.resolution_hz
    expected = np.column_stack([f, f - bin_hz, f + bin_hz])   # one bin either side
    h, coherence = est.siso()
    result = lscf(est.frequency_hz, h, orders or ORDERS[resolution_hz], band=band,
                  coherence=coherence, weights="coherence", max_damping_ratio=0.5,
                  expected_hz=expected, **dict(rule))
    return result, bin_hz


@cache
def _fit(theta2_deg: float, seed: int, resolution_hz: float):
    result, bin_hz = _lscf(theta2_deg, seed, resolution_hz)
    u, y = _record(theta2_deg, seed)
    return fit_modes(record_spectrum(u, y, 100.0), fit_start(result, model_seeds=True)), bin_hz


def _check_selection(theta2_deg: float, seed: int, resolution_hz: float,
                     rule: tuple = ()) -> set[int]:
    """No spurious pole; each selected pole near its mode. Returns the modes found (from 1)."""
    result, bin_hz = _lscf(theta2_deg, seed, resolution_hz, rule)
    f = _truth(theta2_deg)
    in_band = [p for p in result.poles if 0.1 <= p.frequency_hz <= 6.0]
    modes = [p.model_mode for p in in_band]
    assert None not in modes, [(p.frequency_hz, p.model_mode) for p in in_band]
    assert len(set(modes)) == len(modes), modes
    for p in in_band:
        # a pole the model supports is the median of the diagram's poles in the model's
        # interval (one bin either side): held to that interval (measured at most 0.72 bin)
        tolerance = MODEL_SUPPORTED_TOLERANCE_BINS if p.support == "model" else \
            SELECTED_TOLERANCE_BINS
        assert abs(p.frequency_hz - f[p.model_mode - 1]) <= tolerance * bin_hz
    assert set(modes) | set(result.not_found) == {1, 2, 3}
    return set(modes)


# measured over 3 angles x 8 seeds (24 logs): modes found [mode 1, mode 2, mode 3]
# (21, 24, 24) at 0.049 Hz, (0, 24, 24) at 0.098 Hz; mode 1's floor one below the count
FOUND_FLOOR = {RESOLUTIONS_HZ[0]: (20, 24, 24), RESOLUTIONS_HZ[1]: (0, 24, 24)}
# The opt-in rule of select_poles: clusters over 45 % of the orders, each pole's own term
# peaking at >= 0.5 |H| (min_contribution). Measured (24 logs): (24, 24, 24) at 0.049 Hz, no
# spurious pole (min_fraction 0.45 alone: one, at 2.567 Hz, contribution 0.065; the modes'
# contributions 1.19-11.5); (0, 24, 24) at 0.098 Hz, where mode 1 is not in enough orders
# (see the module docstring). Floors one below the counts.
CONTRIBUTION_RULE = (("min_fraction", 0.45), ("min_contribution", 0.5))
CONTRIBUTION_FLOOR = {RESOLUTIONS_HZ[0]: (23, 24, 24), RESOLUTIONS_HZ[1]: (0, 24, 24)}


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_selection_has_no_spurious_pole(resolution_hz):
    found = np.zeros(3, int)
    for theta2_deg in FEW_ANGLES:
        for seed in FEW_SEEDS:
            for mode in _check_selection(theta2_deg, seed, resolution_hz):
                found[mode - 1] += 1
    assert np.all(found >= FOUND_FLOOR[resolution_hz]), found


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_contribution_rule_selects_mode_1_at_0049_hz(resolution_hz):
    found = np.zeros(3, int)
    for theta2_deg in FEW_ANGLES:
        for seed in FEW_SEEDS:
            for mode in _check_selection(theta2_deg, seed, resolution_hz, CONTRIBUTION_RULE):
                found[mode - 1] += 1
            result, _ = _lscf(theta2_deg, seed, resolution_hz, CONTRIBUTION_RULE)
            assert all(p.contribution >= 0.5 for p in result.poles)
    assert np.all(found >= CONTRIBUTION_FLOOR[resolution_hz]), found


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_model_support_selects_modes_1_to_3_in_every_log(resolution_hz):
    # measured (24 logs): (24, 24, 24) at both resolutions, no spurious pole; the issue's
    # target, so no floor below it. Without the rule mode 1 is 0 of 24 at 0.098 Hz and 21 at
    # 0.049 Hz (test_selection_has_no_spurious_pole): this test fails without it.
    found = np.zeros(3, int)
    by_model = np.zeros(3, int)
    for theta2_deg in FEW_ANGLES:
        for seed in FEW_SEEDS:
            for mode in _check_selection(theta2_deg, seed, resolution_hz, MODEL_RULE):
                found[mode - 1] += 1
            result, _ = _lscf(theta2_deg, seed, resolution_hz, MODEL_RULE)
            data_only, _ = _lscf(theta2_deg, seed, resolution_hz)
            # the rule only adds: every pole the data select is still there, as it was
            assert [p.frequency_hz for p in result.poles if p.support == "data"] == \
                [p.frequency_hz for p in data_only.poles]
            for p in result.poles:
                if p.support == "model":
                    by_model[p.model_mode - 1] += 1
                    assert p.contribution >= 1.0 and p.n_orders >= 1
                    assert 0 <= p.n_stable_orders <= p.n_orders
                    assert p.model_mode in data_only.not_found
    assert found.tolist() == [24, 24, 24], found
    # mode 1 by the model in every log at 0.098 Hz, in the 3 the count misses at 0.049 Hz
    # (mode 3 by the model in one log at 0.098 Hz, orders 2-28; none at 2-30)
    assert by_model[0] == {RESOLUTIONS_HZ[0]: 3, RESOLUTIONS_HZ[1]: 24}[resolution_hz]


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_model_support_negative_control_fake_model_modes(resolution_hz):
    # fake model modes at 1.2, 3.0 and 5.5 Hz (the arm has none there; 3.0 Hz is in the
    # high-coherence region where bias poles repeat, 5.5 Hz near the band's top): no pole may
    # be selected in their intervals, and modes 1-3 must come out as without them. Measured:
    # the diagram has poles in those intervals in up to 22 of 24 logs, their term peaking at
    # at most 0.66 |H| (mode 1's: 1.96-8.35); none selected.
    for theta2_deg in FEW_ANGLES:
        for seed in FEW_SEEDS:
            result, _ = _lscf(theta2_deg, seed, resolution_hz, MODEL_RULE, FAKE_HZ)
            reference, _ = _lscf(theta2_deg, seed, resolution_hz, MODEL_RULE)
            assert [p.model_mode for p in result.poles if p.model_mode is not None
                    and p.model_mode >= 4] == [], (theta2_deg, seed)
            assert [p.frequency_hz for p in result.poles] == \
                [p.frequency_hz for p in reference.poles]
            assert set(result.not_found) == {4, 5, 6}


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_fit_from_the_model_supported_selection_meets_the_targets(resolution_hz):
    # CI-sized: one log per angle, seed 0; fit_start(result) without model seeds, so mode 1's
    # start is the diagram's pole (at 0.098 Hz the model-supported one). The 24-log count is
    # test_model_supported_selection_through_identify_over_24_logs (24 logs, in CI too).
    for theta2_deg in FEW_ANGLES:
        result, bin_hz = _lscf(theta2_deg, 0, resolution_hz, MODEL_RULE)
        u, y = _record(theta2_deg, 0)
        fits = fit_modes(record_spectrum(u, y, 100.0), fit_start(result))
        assert len(fits) == 3
        got = np.array([x.frequency_hz for x in fits])
        assert np.all(np.abs(got - _truth(theta2_deg)) / bin_hz < FIT_TOLERANCE_BINS), got


def test_the_diagram_marks_a_model_supported_pole(tmp_path):
    # an open star on a dashed line, its own legend entry; the tables carry the support
    result, _ = _lscf(45.0, 0, RESOLUTIONS_HZ[1], MODEL_RULE)
    assert [p.support for p in result.poles] == ["model", "data", "data"]
    labels = result.plot().get_legend_handles_labels()[1]
    assert "selected (model-supported)" in labels and "selected" in labels
    table = result.to_dataframe()
    assert list(table["support"]) == ["model", "data", "data"]
    long = result.to_long_dataframe()
    assert list(long.loc[long["kind"] == "selected", "support"]) == ["model", "data", "data"]


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_model_supported_selection_through_identify_over_24_logs(resolution_hz):
    # The target through the pipeline with its defaults (orders 2-40 at 0.049 Hz,
    # 2-28 at 0.098 Hz; model frequencies the closed-loop modes, one bin either side; no
    # seed_from_model): modes 1-3 selected, no spurious pole, the fit within 0.1 bin and its
    # 95 % intervals covering the simulated poles in >= 90 % (21 of 24, as above). Measured:
    # (24, 24, 24) selected; fit within 1e-5 bin; covered 22, 23, 24 of 24 at both.
    from flexarm.identify import identify

    inside = np.zeros(3)
    for theta2_deg in FEW_ANGLES:
        truth, f8 = _truth(theta2_deg), _truth(theta2_deg, 8)
        for seed in FEW_SEEDS:
            u, y = _record(theta2_deg, seed)
            result = identify(u, y, 100.0, resolution_hz=resolution_hz, band=BAND,
                              method=LSCFOptions(model_hz=truth))
            bin_hz = result.estimate.resolution_hz
            poles = [p for p in result.lscf.poles if 0.1 <= p.frequency_hz <= 6.0]
            assert sorted(p.model_mode for p in poles) == [1, 2, 3], (theta2_deg, seed)
            assert not any("not selected" in n for n in result.notes)
            assert len(result.fits) == 3
            got = np.array([x.frequency_hz for x in result.fits])
            assert np.all(np.abs(got - truth) / bin_hz < FIT_TOLERANCE_BINS), got
            inside += [lo <= f <= hi for (lo, hi), f in zip([x.ci95_hz for x in result.fits],
                                                            f8, strict=True)]
    assert np.all(inside >= 21), inside


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_fit_from_the_selection_meets_the_targets(resolution_hz):
    worst = np.zeros(3)
    inside = np.zeros(3)
    n = 0
    for theta2_deg in FEW_ANGLES:
        f12, f8 = _truth(theta2_deg), _truth(theta2_deg, 8)
        for seed in FEW_SEEDS:
            fits, bin_hz = _fit(theta2_deg, seed, resolution_hz)
            assert len(fits) == 3
            got = np.array([x.frequency_hz for x in fits])
            worst = np.maximum(worst, np.abs(got - f12) / bin_hz)
            inside += [lo <= f <= hi for (lo, hi), f in zip([x.ci95_hz for x in fits], f8,
                                                            strict=True)]
            n += 1
    assert np.all(worst < FIT_TOLERANCE_BINS), worst
    # 24 intervals per mode: >= 21 covered is the 90 % less one interval (as in
    # test_virtual_identification.py)
    assert np.all(inside >= 21), inside / n


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
@pytest.mark.parametrize("theta2_deg", ALL_ANGLES, ids=lambda d: f"{d:g}deg")
def test_all_angles_over_20_seeds(theta2_deg, resolution_hz):
    inside = np.zeros(3)
    f12, f8 = _truth(theta2_deg), _truth(theta2_deg, 8)
    for seed in ALL_SEEDS:
        _check_selection(theta2_deg, seed, resolution_hz)
        fits, bin_hz = _fit(theta2_deg, seed, resolution_hz)
        got = np.array([x.frequency_hz for x in fits])
        assert np.all(np.abs(got - f12) / bin_hz < FIT_TOLERANCE_BINS)
        inside += [lo <= f <= hi for (lo, hi), f in zip([x.ci95_hz for x in fits], f8,
                                                        strict=True)]
    # 20 seeds: an honest 95 % interval covers at least 17 (as in
    # test_virtual_identification.py)
    assert np.all(inside >= 17), inside


def test_fit_start_of_a_selected_pole():
    # the adapter's Peak: the selected frequency, the FRF's bin as its uncertainty
    result, bin_hz = _lscf(45.0, 0, RESOLUTIONS_HZ[0])
    peaks = fit_start(result)
    assert [p.frequency_hz for p in peaks] == [p.frequency_hz for p in result.poles]
    assert all(p.resolution_hz == pytest.approx(bin_hz) for p in peaks)


@pytest.mark.parametrize("resolution_hz", RESOLUTIONS_HZ, ids=RES_IDS)
def test_identify_method_lscf_is_the_same_pipeline(resolution_hz):
    # identify(method="lscf") with the model's closed-loop frequencies (intervals one bin
    # either side, as above) selects what lscf() with the model's support does here and fits
    # within 0.1 bin; a model-supported pole is a note; a model mode still not selected is a
    # note, and is fitted only with seed_from_model. The pipeline fits the Welch diagram on
    # the band widened by 1/8 of its width at each end (the lower end at least half of it)
    # and keeps the poles inside the band: the reference is lscf() on that widened band.
    from flexarm.identify import identify

    u, y = _record(45.0, 0)
    truth = _truth(45.0)
    width = BAND[1] - BAND[0]
    widened = (max(BAND[0] - width / 8, BAND[0] / 2), BAND[1] + width / 8)
    reference, bin_hz = _lscf(45.0, 0, resolution_hz, MODEL_RULE, band=widened)
    assert all(BAND[0] <= p.frequency_hz <= BAND[1] for p in reference.poles)
    for seed in (False, True):
        result = identify(u, y, 100.0, resolution_hz=resolution_hz, band=BAND,
                          method=LSCFOptions(orders=ORDERS[resolution_hz], weights="coherence",
                                             model_hz=truth, seed_from_model=seed,
                                             diagram="welch"))
        assert [p.frequency_hz for p in result.lscf.poles] == pytest.approx(
            [p.frequency_hz for p in reference.poles], rel=1e-12)
        missing = [f"model mode {j} at {truth[j - 1]:.4f} Hz not selected by the diagram"
                   for j in reference.not_found]
        assert [n for n in result.notes if "not selected" in n and
                any(n.startswith(m) for m in missing)] == [n for n in result.notes
                                                           if "not selected" in n]
        supported = [f"model mode {p.model_mode} at {truth[p.model_mode - 1]:.4f} Hz selected "
                     "with the model's support" for p in reference.poles if p.support == "model"]
        assert [n for n in result.notes if "model's support" in n and
                any(n.startswith(m) for m in supported)] == [n for n in result.notes
                                                             if "model's support" in n]
        assert len(supported) == sum("model's support" in n for n in result.notes)
        fitted = {p.model_mode for p in reference.poles} | (set(reference.not_found) if seed
                                                            else set())
        assert len(result.fits) == len(fitted)
        got = np.array([f.frequency_hz for f in result.fits])
        want = truth[[m - 1 for m in sorted(fitted)]]
        assert np.all(np.abs(got - want) < FIT_TOLERANCE_BINS * bin_hz), (got, want)
