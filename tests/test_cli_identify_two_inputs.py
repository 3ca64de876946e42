"""``flexarm identify`` on a two-input log (issue 12): the 2-input H1 per input, and the
single-input path when one of the two inputs is all zero.

The logs are simulated from the two-servo closed loop (K_P = 8.7, 43.9 V/rad) with
independent noise on v1 and v2; the reference is the damped poles of that closed loop
(flexarm.statespace.closed_loop_poles), an independent eigenvalue computation.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.simulate import simulate_experiment
from flexarm.statespace import closed_loop, closed_loop_poles

THETA2 = math.radians(45.0)
KP = (8.7, 43.9)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("two_inputs")
    params = default_parameters()
    paths = {}
    for excite in ("both", "shoulder", "elbow"):
        paths[excite] = folder / f"{excite}.csv"
        simulate_experiment(params, THETA2, KP[0], 300.0, 100.0, seed=1, kp2=KP[1],
                            excite=excite, out=paths[excite])
    return paths


def _identify(path, capsys, *extra):
    assert main(["identify", str(path), "--format", "json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_both_inputs_peaks_are_the_two_servo_modes(logs, capsys):
    payload = _identify(logs["both"], capsys)
    two = payload["two_input"]
    assert [entry["input"] for entry in two["inputs"]] == ["v1", "v2"]
    lo, hi = two["band_hz"]
    poles = closed_loop_poles(closed_loop(default_parameters(), THETA2, KP))
    light = poles.frequency_hz[(poles.damping_ratio < 0.1) & (poles.frequency_hz > 0.1)
                               & (poles.frequency_hz >= lo) & (poles.frequency_hz <= hi)]
    light = np.sort(light)[:3]   # the 3 peaks asked for by default are the lowest
    assert light.size == 3, poles
    bin_hz = two["resolution_hz"]
    for entry in two["inputs"]:
        found = np.array([p["frequency_hz"] for p in entry["peaks"]])
        assert found.size == 3, entry
        assert all(p["magnitude"] > 0 for p in entry["peaks"])
        # 2 bins: a peak is read on the bin grid (half a bin) and leakage of a lightly damped
        # mode over a 20 s segment moves the maximum by up to about a bin (measured: up to
        # 0.92 bin, mode 2 on v2 at 0.7324 Hz against 0.7774 Hz)
        for f in light:
            assert np.min(np.abs(found - f)) <= 2 * bin_hz, (entry["input"], f, found)
    # the multiple coherence of noise-driven, lightly noisy records is near 1 over most bins
    assert two["multiple_coherence"]["median"] > 0.99
    # the single-input path stays on v1, and says so
    assert any("v1 only" in note for note in payload["notes"])
    assert payload["input_name"] == "voltage_v"
    assert len(payload["fit"]) == 3


def test_both_inputs_table_lists_each_inputs_peaks(logs, capsys):
    assert main(["identify", str(logs["both"])]) == 0
    out = capsys.readouterr().out
    assert "  v1: peaks " in out and "  v2: peaks " in out
    assert "v1 only" in out


@pytest.mark.parametrize(("excite", "word"), [("shoulder", "v2) is all zero"),
                                               ("elbow", "v1) is all zero")])
def test_one_input_all_zero_takes_the_single_input_path(logs, capsys, excite, word):
    payload = _identify(logs[excite], capsys)
    assert "two_input" not in payload
    assert any(word in note for note in payload["notes"]), payload["notes"]
    assert payload["input_name"] == ("voltage2_v" if excite == "elbow" else "voltage_v")
    # the fit on the non-zero input finds modes 1-3 of the two-servo loop (within 2 bins)
    poles = closed_loop_poles(closed_loop(default_parameters(), THETA2, KP))
    light = np.sort(poles.frequency_hz[(poles.damping_ratio < 0.1)
                                       & (poles.frequency_hz > 0.1)])[:3]
    fitted = np.array([f["frequency_hz"] for f in payload["fit"]])
    bin_hz = payload["resolution_hz"]
    for f in light:
        assert np.min(np.abs(fitted - f)) <= 2 * bin_hz, (excite, f, fitted)


def test_two_servo_log_says_its_closed_loop_column_is_the_locked_elbow(logs, capsys):
    """A log made with K_P2 gets a note that the comparison's closed loop is the single-servo
    model (the two differ by up to 2.3 % at the paper's gains): nothing silently wrong."""
    notes = " ".join(_identify(logs["both"], capsys)["notes"])
    assert "both joints servo-driven" in notes and "flexarm model --kp2" in notes
