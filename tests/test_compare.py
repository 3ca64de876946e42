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
    fake = SimpleNamespace(
        peaks=[SimpleNamespace(frequency_hz=f) for f in exact[1:]],
        fits=[SimpleNamespace(frequency_hz=f * 1.01, ci95_hz=(f, f * 1.02), damping_ratio=0.01)
              for f in exact],
        estimate=SimpleNamespace(resolution_hz=0.05))
    out = compare_identification(fake, table2, th)
    assert [m["mode"] for m in out["modes"]] == [1, 2, 3]
    assert out["modes"][0]["peak_hz"] is None  # mode 1 was not picked
    assert out["modes"][1]["peak_vs_clamped"]["hz"] == pytest.approx(0.0, abs=1e-12)
    assert out["modes"][2]["fit_vs_clamped"]["percent"] == pytest.approx(1.0)
    assert out["modes"][2]["fit_vs_clamped"]["bins"] == pytest.approx(0.01 * exact[2] / 0.05)
    assert out["kp_v_per_rad"] is None and out["modes"][0]["closed_loop_hz"] is None
