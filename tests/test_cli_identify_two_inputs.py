"""``flexarm identify`` on a two-input log: the 2-input H1 and the two-input fit by default,
the 2-input H1 per input, the comparison with the two-servo closed loop, and the single-input
path when one of the two inputs is all zero.

The logs are simulated from the two-servo closed loop (K_P = 8.7, 43.9 V/rad) with
independent noise on v1 and v2; the reference is the eigenvalues of that closed loop's state
matrix (numpy.linalg.eigvals of flexarm.statespace.closed_loop(...).A), computed here, not by
the identification or the comparison code.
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
        simulate_experiment(params, THETA2, kp=KP[0], duration_s=300.0, sample_rate_hz=100.0,
                            seed=1, kp2=KP[1],
                            excite=excite, out=paths[excite])
    return paths


def _identify(path, capsys, *extra):
    assert main(["identify", str(path), "--format", "json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


def _loop_eigenvalues(kp, n_modes=5):
    """Natural frequency [Hz] and damping ratio of the closed loop's oscillatory poles, from
    the eigenvalues of its state matrix, sorted by frequency."""
    a = np.asarray(closed_loop(default_parameters(), THETA2, kp, n_modes=n_modes).A)
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 0]
    order = np.argsort(np.abs(lam))
    return np.abs(lam[order]) / (2 * np.pi), -lam[order].real / np.abs(lam[order])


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
    assert payload["input_name"] == "voltage_v"


def test_two_input_log_from_its_path_alone_gives_the_two_servo_modes(logs, capsys):
    """Nothing but the path: the 2-input H1 and fit give modes 1-3 of the two-servo loop,
    within one bin, and the comparison's closed-loop column is that loop."""
    payload = _identify(logs["both"], capsys)
    f_ref, zeta_ref = _loop_eigenvalues(KP)
    light = zeta_ref < 0.1
    f_ref, zeta_ref = f_ref[light][:3], zeta_ref[light][:3]
    bin_hz = payload["resolution_hz"]
    fits = payload["fit"]
    assert len(fits) == 3 and len(payload["peaks"]) == 3
    for fit, f, zeta in zip(fits, f_ref, zeta_ref, strict=True):
        # the headline target: within one bin of the Welch estimate (measured 6e-7 Hz off)
        assert abs(fit["frequency_hz"] - f) <= bin_hz, (fit, f)
        # the whole-record two-input fit is far better than a bin: its 95 % interval holds
        # the pole (measured: 2e-8-6e-7 Hz off, intervals 3e-6-5e-6 Hz wide) and is narrower
        # than a tenth of a bin
        lo, hi = fit["ci95_hz"]
        assert lo <= f <= hi and hi - lo < 0.1 * bin_hz, (fit, f)
        # damping of the servo loop (back-EMF): measured within 0.1 % of it; 2 % allowed
        assert fit["damping_ratio"] == pytest.approx(zeta, rel=0.02)
    comparison = payload["comparison"]
    assert comparison["kp2_v_per_rad"] == KP[1]
    assert "both joints servo-driven (K_P2 = 43.9 V/rad)" in comparison["closed_loop_model"]
    loop = [m["closed_loop_hz"] for m in comparison["modes"][:3]]
    # the header's model (5 modes, continuous servo): the eigenvalues to round-off
    assert loop == pytest.approx(f_ref, rel=1e-9)
    # and the locked-elbow loop is not it (mode 2 differs by 2.2 %)
    locked, _ = _loop_eigenvalues(KP[0])
    assert abs(loop[1] / locked[1] - 1) > 0.01
    assert not any("v1 only" in note for note in payload["notes"])
    assert any("2-input H1" in note for note in payload["notes"])


def test_kp2_option_names_the_comparisons_closed_loop(logs, capsys):
    """--kp2 overrides the header; on a log excited on v1 alone (kp2 in the header) the
    comparison is with the two-servo loop too."""
    payload = _identify(logs["both"], capsys, "--kp2", "20")
    f_ref, zeta_ref = _loop_eigenvalues((KP[0], 20.0))
    f_ref = f_ref[zeta_ref < 0.1][:3]
    assert payload["comparison"]["kp2_v_per_rad"] == 20.0
    assert [m["closed_loop_hz"] for m in payload["comparison"]["modes"][:3]] == pytest.approx(
        f_ref, rel=1e-9)
    shoulder = _identify(logs["shoulder"], capsys)["comparison"]
    f_ref, zeta_ref = _loop_eigenvalues(KP)
    assert [m["closed_loop_hz"] for m in shoulder["modes"][:3]] == pytest.approx(
        f_ref[zeta_ref < 0.1][:3], rel=1e-9)


def test_both_inputs_table_lists_each_inputs_peaks(logs, capsys):
    assert main(["identify", str(logs["both"])]) == 0
    out = capsys.readouterr().out
    assert "  v1: peaks " in out and "  v2: peaks " in out
    assert "K_P2 = 43.9 V/rad" in out and "2-input H1" in out


def test_two_input_log_refuses_h2(logs, capsys):
    assert main(["identify", str(logs["both"]), "--estimator", "H2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "takes --estimator H1" in err[0]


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
