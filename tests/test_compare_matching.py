"""Mode matching, the one rule every comparison of identified with model modes uses
(flexarm.compare.match_modes). Expected pairings are worked out by hand from the log-ratio
distances written beside each case, never taken from the code's output."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm.compare import MATCH_RULES, match_modes
from flexarm.errors import ParameterError


def test_each_model_mode_takes_the_nearest_in_ratio_within_the_factor():
    # ln(0.95/0.93) = 0.021, ln(4.4/4.5) = -0.022, 12/4.5 = 2.7 > 1.5: unmatched
    assert match_modes([0.95, 4.4, 12.0], [0.18, 0.93, 4.5]) == [None, 0, 1]
    # the nearer in ratio wins the mode: |ln(0.55/0.52)| = 0.056 > |ln(0.5/0.52)| = 0.039
    assert match_modes([0.55, 0.5], [0.52]) == [1]
    # exactly at the factor is inside, just beyond is out
    assert match_modes([1.5], [1.0]) == [0]
    assert match_modes([1.5 * (1 + 1e-9)], [1.0]) == [None]


def test_closest_first_hands_a_taken_frequency_on_and_mutual_does_not():
    # 1.1 Hz is nearest to 0.93 (ln 1.1/0.93 = 0.168 < ln 1.45/1.1 = 0.276), which 0.92 holds
    identified, model = [0.92, 1.1], [0.93, 1.45]
    assert match_modes(identified, model, rule="closest_first") == [0, 1]
    assert match_modes(identified, model, rule="mutual") == [0, None]


def test_mutual_rule_without_a_gate_matches_far_pairs():
    # each is the other's nearest although 3x apart: no gate (max_ratio inf) keeps the pair
    assert match_modes([3.0], [1.0], max_ratio=math.inf, rule="mutual") == [0]
    assert match_modes([3.0], [1.0], rule="mutual") == [None]  # the default factor 1.5


def test_standard_errors_widen_the_gate():
    # 1.06 Hz is ln(1.06) = 0.0583 from 1.0 Hz: outside a 5 % gate (ln 1.05 = 0.0488); with
    # 5 sigma of 0.001 Hz the gate is 0.0488 + 0.0047 = 0.0535 (still out), of 0.003 Hz
    # 0.0488 + 0.0142 = 0.0629 (in)
    assert match_modes([1.06], [1.0], max_ratio=1.05) == [None]
    assert match_modes([1.06], [1.0], max_ratio=1.05, frequency_std_hz=[0.001],
                       k_sigma=5.0) == [None]
    assert match_modes([1.06], [1.0], max_ratio=1.05, frequency_std_hz=[0.003],
                       k_sigma=5.0) == [0]


def test_a_stated_mode_is_kept_and_claims_before_the_unnumbered():
    # the row numbered 2 is nearer mode 1 in ratio, but may only take mode 2 (within 1.5)
    assert match_modes([1.05, 1.2], [1.0, 1.6], modes=[None, 2]) == [0, 1]
    # numbered rows claim first: the unnumbered 1.01 would be nearer mode 1 than 1.2 is
    assert match_modes([1.01, 1.2], [1.0], modes=[None, 1]) == [1]
    # a stated mode outside the gate leaves the row unmatched rather than re-numbered
    assert match_modes([3.0], [1.0, 2.9], modes=[1]) == [None, None]


def test_non_positive_and_missing_frequencies_match_nothing():
    assert match_modes([np.nan, -1.0, 0.0, 1.0], [1.0, np.nan]) == [3, None]
    assert match_modes([], [1.0]) == [None]
    assert match_modes([1.0], []) == []


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"rule": "nearest"}, r"rule = 'nearest': must be one of closest_first, mutual"),
    ({"max_ratio": 1.0}, r"max_ratio = 1.0: must be > 1"),
    ({"modes": [1, 2]}, r"modes: 2 entries for 1 identified frequencies"),
], ids=["rule", "gate", "modes"])
def test_bad_options_are_refused_in_one_line(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        match_modes([1.0], [1.0], **kwargs)
    assert set(MATCH_RULES) == {"closest_first", "mutual"}
