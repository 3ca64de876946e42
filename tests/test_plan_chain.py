"""flexarm.plan_chain over configurations x resolutions of a three-link arm: each
configuration as planned alone, references that follow the angles, the worst case."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from flexarm.chain_parameters import load_chain_parameters
from flexarm.compare.chain import chain_closed_loop_hz
from flexarm.errors import ParameterError
from flexarm.plan_chain import plan_chain

ROOT = Path(__file__).parent.parent
ARM = load_chain_parameters(ROOT / "tests" / "data" / "three_link.toml")
KP = [2.0, 2.0, 2.0]
#: theta2 x theta3 = {0, 90} x {0, 30} deg, in the product's order (theta3 fastest)
CONFIGURATIONS = np.radians([[0.0, 0.0], [0.0, 30.0], [90.0, 0.0], [90.0, 30.0]])
BAND = (1.0, 10.0)
#: short records (20 s and 40 s at 100 Hz), two seeds, two resolutions: about 2 s per
#: configuration on one core
OPTIONS = {"resolutions_hz": (0.1, 0.2), "n_peaks": 2, "sample_rate_hz": 100.0,
           "band_hz": (0.0, 15.0), "search_band_hz": BAND, "n_modes": 8}
DURATIONS = (20.0, 40.0)


PROGRESS: list[float] = []


@pytest.fixture(scope="module")
def sweep():
    return plan_chain(ARM, CONFIGURATIONS, KP, DURATIONS, 2, progress=PROGRESS.append,
                      **OPTIONS)


def test_progress_runs_over_the_whole_campaign(sweep):
    # one call per record: 4 configurations x 2 durations x 2 seeds, every resolution
    # reading the same records
    assert PROGRESS == pytest.approx([k / 16 for k in range(1, 17)], rel=1e-12)


def test_the_sweep_has_every_configuration_resolution_duration_and_mode(sweep):
    assert sweep.joint_angles.shape == (4, 2)
    assert sweep.reference_hz.shape == (4, 2)
    assert len(sweep.statistics) == 4
    assert all(len(s) == 2 and all(len(d) == 2 and len(d[0]) == 2 for d in s)
               for s in sweep.statistics)
    assert sweep.seeds == (0, 1)
    payload = sweep.to_dict()
    assert [(c["theta2_deg"], c["theta3_deg"]) for c in payload["configurations"]] == [
        (0.0, 0.0), (0.0, 30.0), (90.0, 0.0), (90.0, 30.0)]
    assert len(payload["rows"]) == 4 * 2 * 2  # configuration x resolution x mode
    assert len(sweep.to_dataframe()) == 4 * 2 * 2 * 2  # ... x duration


@pytest.mark.parametrize("c", range(4), ids=["0-0", "0-30", "90-0", "90-30"])
def test_a_configuration_planned_alone_gives_the_same_numbers(sweep, c):
    # the same seeds at every configuration (common random numbers): the sweep's numbers at
    # configuration c are those of the plan of c alone, exactly (the same computation)
    alone = plan_chain(ARM, CONFIGURATIONS[c], KP, DURATIONS, 2, **OPTIONS)
    np.testing.assert_array_equal(alone.reference_hz[0], sweep.reference_hz[c])
    np.testing.assert_equal(alone.statistics[0], sweep.statistics[c])  # NaN == NaN here
    assert alone.shortest_s[0] == sweep.shortest_s[c]


def test_the_references_are_each_configurations_closed_loop_poles(sweep):
    for c, angles in enumerate(CONFIGURATIONS):
        loop_hz, _ = chain_closed_loop_hz(ARM, angles, KP, n_modes=8)
        in_band = loop_hz[(loop_hz >= BAND[0]) & (loop_hz <= BAND[1])][:2]
        # the same eigenvalue problem solved again: equal to round-off
        np.testing.assert_allclose(sweep.reference_hz[c], in_band, rtol=1e-12)


def test_the_references_and_the_records_follow_the_angles(sweep):
    # mode 1 at theta2 = 90 deg vs 0 deg (theta3 = 0): 1.375 vs 1.604 Hz from the poles
    # computed on their own; a plan ignoring the angles would give one value
    at_0 = chain_closed_loop_hz(ARM, CONFIGURATIONS[0], KP, n_modes=8)[0]
    at_90 = chain_closed_loop_hz(ARM, CONFIGURATIONS[2], KP, n_modes=8)[0]
    f0, f90 = (f[(f >= BAND[0]) & (f <= BAND[1])][0] for f in (at_0, at_90))
    assert abs(f90 / f0 - 1) > 0.01
    assert sweep.reference_hz[0, 0] == pytest.approx(f0, rel=1e-12)
    assert sweep.reference_hz[2, 0] == pytest.approx(f90, rel=1e-12)
    # the records were simulated at their own configuration: the fits of the 40 s records
    # (0.1 Hz) sit on their configuration's pole, within 0.1 % (measured 1e-4), more than
    # ten times closer than the other configuration's pole (14 % away)
    for c in (0, 2):
        stats = sweep.statistics[c][0][1][0]
        assert stats["found"] == 1.0
        assert abs(stats["bias"]) < 1e-3


def _shortest(durations, stats, target):
    """The criterion written out again: p95 <= target and coverage >= 0.9 at this and every
    longer duration."""
    best = None
    for d, s in sorted(zip(durations, stats), reverse=True):
        if not (s["p95"] <= target and s["coverage"] >= 0.9):
            break
        best = d
    return best


def test_the_worst_configuration_needs_the_longest_record(sweep):
    for m, worst in enumerate(sweep.worst):
        best = []  # per configuration, the shortest over resolutions from its statistics
        for per_resolution in sweep.statistics:
            met = [s for s in (_shortest(DURATIONS, [d[m] for d in per_duration],
                                         sweep.target) for per_duration in per_resolution)
                   if s is not None]
            best.append(min(met) if met else None)
        never = tuple(c for c, b in enumerate(best) if b is None)
        assert worst["never_met"] == never
        if never:  # the worst case is one that never meets the target: no duration
            assert (worst["configuration"], worst["shortest_s"]) == (never[0], None)
        else:
            assert worst["shortest_s"] == max(best)
            assert worst["configuration"] == best.index(max(best))
    # the check can tell configurations apart (measured with these seeds: mode 2 needs 20 s
    # at (0, 0) and 40 s elsewhere), not a tie an argmax would pass blindly
    assert sweep.worst[1]["shortest_s"] == 40.0 and sweep.worst[1]["configuration"] == 1


def test_a_target_no_configuration_meets_gives_no_worst_duration_and_a_note():
    plan = plan_chain(ARM, CONFIGURATIONS[[0, 2]], KP, (20.0,), 2, target=1e-7,
                      **{**OPTIONS, "resolutions_hz": (0.2,)})
    for m, worst in enumerate(plan.worst):
        assert worst["shortest_s"] is None and worst["never_met"] == (0, 1)
        assert any(note.startswith(f"mode {m + 1}: no duration meets the target")
                   and "theta2 = 0 deg, theta3 = 0 deg; theta2 = 90 deg" in note
                   for note in plan.notes), plan.notes
    assert plan.to_dict()["worst"][0]["shortest_duration_s"] is None


@pytest.mark.parametrize("angles, words", [
    ([[0.0, 0.0, 0.0]], r"expected \(n_configurations, 2\)"),
    ([[0.0, math.nan]], "finite"),
    (np.zeros((0, 2)), "expected"),
])
def test_malformed_configurations_are_refused(angles, words):
    with pytest.raises(ParameterError, match=words):
        plan_chain(ARM, angles, KP, DURATIONS, 2, **OPTIONS)


def test_a_resolution_listed_twice_is_refused():
    with pytest.raises(ParameterError, match="resolutions_hz: a value is listed twice"):
        plan_chain(ARM, CONFIGURATIONS, KP, DURATIONS, 2,
                   **{**OPTIONS, "resolutions_hz": (0.1, 0.1)})


def test_a_pole_that_leaves_the_band_at_one_configuration_is_said():
    # 1-1.5 Hz: mode 1 is at 1.375 Hz at theta2 = 90 deg but 1.604 Hz at 0 deg (poles from
    # chain_closed_loop_hz, above): no reference at 0 deg, counted as not found, and said
    plan = plan_chain(ARM, CONFIGURATIONS[[0, 2]], KP, (20.0,), 2,
                      **{**OPTIONS, "resolutions_hz": (0.2,), "search_band_hz": (1.0, 1.5)})
    assert plan.reference_hz.shape == (2, 1)
    assert math.isnan(plan.reference_hz[0, 0])
    assert plan.reference_hz[1, 0] == pytest.approx(1.3753644, rel=1e-6)
    assert plan.statistics[0][0][0][0]["found"] == 0.0
    assert plan.worst[0]["never_met"][0] == 0 and plan.worst[0]["shortest_s"] is None
    assert any(note.startswith("theta2 = 0 deg, theta3 = 0 deg: only 0 closed-loop pole")
               for note in plan.notes), plan.notes
