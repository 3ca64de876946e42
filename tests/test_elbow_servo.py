"""The elbow-servo study (flexarm.experiments.elbow_servo): the lock gain and its outputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm import default_parameters, servo
from flexarm.experiments import elbow_servo
from flexarm.modes import eigenfrequencies


def test_lock_gain_interpolates_the_last_crossing():
    gains = np.array([1.0, 10.0, 100.0, 1000.0])
    # below tolerance at the first gain, above in the middle, below again: the last crossing
    # counts. error = 1/g beyond 10: log-log interpolation is exact, 1/g = 0.02 at g = 50
    error = np.array([0.005, 0.1, 0.01, 0.001])
    assert elbow_servo.lock_gain(gains, error, 0.02) == pytest.approx(50.0, rel=1e-12)
    assert elbow_servo.lock_gain(gains, error, 0.5) == 1.0
    assert elbow_servo.lock_gain(gains, np.array([1.0, 1.0, 1.0, 0.5]), 0.1) is None


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    settings = elbow_servo.ElbowServoSettings(
        theta2_deg=(45.0,), elbow_kp_min=30.0, elbow_kp_max=3000.0, n_elbow_kp=5,
        shown_elbow_kp=(43.9,), n_shoulder_kp=2, n_map_elbow_kp=2, n_model_modes=12)
    out = tmp_path_factory.mktemp("elbow_servo")
    return elbow_servo.run(default_parameters(), settings, out), out


def test_study_outputs(small):
    result, out = small
    for name in ("elbow_servo.csv", "elbow_servo_map.csv", "elbow_servo.png"):
        assert (out / name).stat().st_size > 0
    # measured 107 V/rad over 7 angles (FULL) and 102 V/rad at 45 deg alone
    assert 30.0 < result.kp_lock < 200.0
    assert result.map_error.shape == (2, 2)


def test_study_undamped_reference_is_the_exact_spring_hinged_shoulder(small):
    """With K_b = c_v = 0 the locked reference is the A3 spring-hinged shoulder, exactly."""
    result, _ = small
    params = default_parameters()
    exact = eigenfrequencies(params, np.array([math.radians(45.0)]), 3,
                             shoulder_stiffness=servo.servo_stiffness(params.motor1, 8.7))
    # Ritz from 12 free-hub modes (measured 1.4e-7)
    np.testing.assert_allclose(result.locked_undamped_hz[0], exact.frequency_hz[0], rtol=1e-6)


def test_study_gap_falls_as_one_over_kp2(small):
    result, _ = small
    high = result.elbow_kp >= 300.0
    slope = np.polyfit(np.log(result.elbow_kp[high]), np.log(result.error[high]), 1)[0]
    # a stiff joint spring: first order in 1/k2 (measured -0.998 over 300-3000 V/rad)
    assert slope == pytest.approx(-1.0, abs=0.05)
