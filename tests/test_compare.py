"""Matching identified resonances to model modes, and the comparison table."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from flexarm.compare import compare_identification, match_modes, model_frequencies
from flexarm.modes import eigenfrequencies
from flexarm.servo import servo_stiffness


def test_match_nearest_by_ratio_each_used_once():
    assert match_modes([0.8, 4.4], [0.18, 0.8, 4.5]) == [None, 0, 1]
    assert match_modes([0.5, 0.55], [0.52]) == [0]  # the closer (in ratio) of two candidates
    assert match_modes([10.0], [0.18, 0.8]) == [None, None]  # too far from both


def test_model_references_at_table2(table2):
    th = math.radians(45)
    ref = model_frequencies(table2, th, 8.7)
    assert ref.clamped_hz == pytest.approx(eigenfrequencies(table2, th, 3).frequency_hz[0])
    k1 = servo_stiffness(table2.motor1, 8.7)
    hinged = eigenfrequencies(table2, th, 4, shoulder_stiffness=k1).frequency_hz[0]
    assert ref.spring_hinged_hz == pytest.approx(hinged)
    # the back-EMF damping pins the hub: the closed-loop modes 2-3 lie next to the clamped
    # ones (within 1.5 %), not the spring-hinged hub mode (docs/servo.md)
    assert ref.closed_loop_hz[1:3] == pytest.approx(ref.clamped_hz[1:3], rel=0.015)
    assert np.all(ref.closed_loop_damping > 0)


def test_comparison_of_an_identification_equal_to_the_model(table2):
    th = math.radians(30)
    exact = eigenfrequencies(table2, th, 3).frequency_hz[0]
    # Modes 2 and 3 found (peak i and fit i are one resonance), mode 1 not.
    fake = SimpleNamespace(
        peaks=[SimpleNamespace(frequency_hz=f) for f in exact[1:]],
        fits=[SimpleNamespace(frequency_hz=f * 1.01, ci95_hz=(f, f * 1.02), damping_ratio=0.01)
              for f in exact[1:]],
        estimate=SimpleNamespace(resolution_hz=0.05, n_averages=57))
    out = compare_identification(fake, table2, th)
    assert [m["mode"] for m in out.modes] == [1, 2, 3]
    assert out.modes[0]["peak_hz"] is None  # mode 1 was not picked
    assert out.modes[1]["peak_vs_clamped"]["hz"] == pytest.approx(0.0, abs=1e-12)
    assert out.modes[2]["fit_vs_clamped"]["percent"] == pytest.approx(1.0)
    assert out.modes[2]["fit_vs_clamped"]["bins"] == pytest.approx(0.01 * exact[2] / 0.05)
    assert out.kp is None and out.modes[0]["closed_loop_hz"] is None
    # Labelled by the model mode they match, not by their order.
    assert [r["label"] for r in out.resonances] == ["mode 2", "mode 3"]
    assert len(out.notes) == 1
    assert out.notes[0].startswith(f"model mode 1 (exact clamped {exact[0]:.4g} Hz) matches "
                                      "no identified resonance")


def test_unmatched_resonance_and_reasons(table2):
    th = math.radians(30)
    exact = eigenfrequencies(table2, th, 3).frequency_hz[0]
    # A resonance at 3.3x mode 3 matches nothing below it; a model mode 1 under two bins
    # of a coarse estimate, and a 4-segment average.
    fake = SimpleNamespace(
        peaks=[SimpleNamespace(frequency_hz=exact[1]), SimpleNamespace(frequency_hz=60.0)],
        fits=[], estimate=SimpleNamespace(resolution_hz=0.5, n_averages=4),
        band_hz=(0.5, 70.0))
    out = compare_identification(fake, table2, th, n_modes=3)
    assert [r["label"] for r in out.resonances] == ["mode 2", "unmatched"]
    # each resonance by its own number (from 1) and the model mode it matches
    assert [(r["mode"], r["model_mode"]) for r in out.resonances] == [(1, 2), (2, None)]
    assert "identified resonance 2 at 60 Hz matches no model mode" in "\n".join(out.notes)
    joined = "\n".join(out.notes)
    assert "model mode 1" in joined and "outside the band searched, 0.5-70 Hz" in joined
    assert "below the resolution" in joined and "too few averages (4 segments" in joined
    assert "identified resonance 2 at 60 Hz matches no model mode" in joined


def test_closed_loop_of_the_log_header_model(table2):
    from flexarm.compare import LogModel
    from flexarm.statespace import closed_loop, closed_loop_poles

    th = math.radians(30)
    model = LogModel.from_metadata({"n_modes": 5, "servo_rate_hz": "continuous",
                                    "damping_ratio": 0.0})
    assert model == LogModel(5, None, 0.0)
    assert LogModel.from_metadata({"seed": 1}) is None
    fake = SimpleNamespace(peaks=[], fits=[], estimate=SimpleNamespace(resolution_hz=0.05,
                                                                       n_averages=57))
    out = compare_identification(fake, table2, th, kp=8.7, log_model=model)
    # The closed-loop column is the 5-mode model's own poles (statespace directly).
    poles = closed_loop_poles(closed_loop(table2, th, 8.7, n_modes=5))
    osc = np.sort(poles.frequency_hz[poles.frequency_hz > 0])
    assert [m["closed_loop_hz"] for m in out.modes] == pytest.approx(osc[:3], rel=1e-12)
    assert out.closed_loop_model == ("closed loop, 5 modes as in the log header "
                                        "(continuous servo, damping ratio 0)")
    assert out.closed_loop_converged_model == "closed loop, converged 12 modes"
    assert all("closed_loop_converged_hz" in m for m in out.modes)


# The JSON layout of ``flexarm identify``'s "comparison" (docs and scripts read these keys).
JSON_KEYS = ["theta2_deg", "kp_v_per_rad", "kp2_v_per_rad", "resolution_hz",
             "closed_loop_model", "closed_loop_converged_model", "modes", "resonances", "notes"]
ROW_KEYS = ["mode", "exact_clamped_hz", "exact_spring_hinged_hz", "closed_loop_hz",
            "closed_loop_damping_ratio", "peak_hz", "fit_hz", "fit_ci95_hz",
            "fit_damping_ratio", "peak_vs_clamped", "fit_vs_clamped", "peak_vs_closed_loop",
            "fit_vs_closed_loop"]


def _two_of_three_found(table2, th):
    exact = eigenfrequencies(table2, th, 3).frequency_hz[0]
    fake = SimpleNamespace(
        peaks=[SimpleNamespace(frequency_hz=f) for f in exact[1:]],
        fits=[SimpleNamespace(frequency_hz=f * 1.01, ci95_hz=(f, f * 1.02), damping_ratio=0.01)
              for f in exact[1:]],
        estimate=SimpleNamespace(resolution_hz=0.05, n_averages=57))
    return exact, compare_identification(fake, table2, th)


def test_comparison_is_a_frozen_result_with_the_json_layout(table2):
    import dataclasses

    th = math.radians(30)
    _, out = _two_of_three_found(table2, th)
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.kp = 8.7
    d = out.to_dict()
    assert list(d) == JSON_KEYS
    assert d["theta2_deg"] == pytest.approx(30.0, rel=1e-14)  # radians in, degrees out
    assert [list(row) for row in d["modes"]] == [ROW_KEYS] * 3
    assert d["closed_loop_converged_model"] is None  # no header model: nothing beside it
    assert isinstance(d["notes"], list) and isinstance(d["modes"], list)
    d["modes"][0]["mode"] = 99  # a copy: the result stays as it was
    assert out.modes[0]["mode"] == 1


def test_comparison_dataframe_one_row_per_mode(table2):
    th = math.radians(30)
    exact, out = _two_of_three_found(table2, th)
    table = out.to_dataframe()
    assert table["mode"].tolist() == [1, 2, 3]
    assert table["exact_clamped_hz"].to_numpy() == pytest.approx(exact, rel=1e-15)
    assert np.isnan(table.loc[0, "peak_hz"]) and np.isnan(table.loc[0, "fit_ci95_low_hz"])
    # fit = 1.01 x exact, CI (f, 1.02 f): by construction of the fake identification
    assert table.loc[2, "fit_vs_clamped_percent"] == pytest.approx(1.0, rel=1e-9)
    assert table.loc[2, "fit_ci95_high_hz"] == pytest.approx(1.02 * exact[2], rel=1e-15)
