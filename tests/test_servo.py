"""The servo relations A1-A4 with Table 2's numbers worked by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm import servo
from flexarm.modes import single_link_modes


def test_a3_stiffness_and_a1_damping_by_hand(table2):
    m = table2.motor1
    # k = N_g K_m K_P / R_a = 50 * 0.0596 * 8.7 / 2.7
    assert servo.servo_stiffness(m, 8.7) == pytest.approx(50 * 0.0596 * 8.7 / 2.7, rel=1e-15)
    # c = N_g^2 (K_m K_b / R_a + c_v) = 2500 (0.0596 * 0.0573 / 2.7 + 7.5e-5)
    assert servo.servo_damping(m) == pytest.approx(2500 * (0.0596 * 0.0573 / 2.7 + 7.5e-5))
    assert servo.torque_per_volt(m) == pytest.approx(50 * 0.0596 / 2.7)
    assert servo.reflected_inertia(m) == 0.0


def test_a4_gain_for_xi50(table2):
    # K_P = EI_1 R_a xi / (L N_g K_m) with L = L1 + L2 = 1.04 m: 8.84 V/rad (paper: 8.7)
    expected = 0.203 * 2.7 * 50 / (1.04 * 50 * 0.0596)
    assert servo.gain_for_xi(table2, 1, 50.0) == pytest.approx(expected, rel=1e-14)
    assert servo.gain_for_xi(table2, 2, 50.0, length=0.54) == pytest.approx(
        0.193 * 3.7 * 50 / (0.54 * 66 * 0.0171), rel=1e-14)


def test_xi_and_gain_are_inverse(table2):
    for joint in (1, 2):
        kp = servo.gain_for_xi(table2, joint, 37.0)
        k = servo.servo_stiffness(table2.motor(joint), kp)
        assert servo.xi_for_stiffness(table2, joint, k) == pytest.approx(37.0, rel=1e-14)


def test_single_link_modes_are_mass_normalised(table2):
    k = servo.servo_stiffness(table2.motor1, 8.7)
    modes = single_link_modes(table2, 1, k, 4)
    big_m, big_k = modes.energy_products()
    assert np.max(np.abs(big_m - np.eye(4))) < 1e-9
    assert np.max(np.abs(big_k - np.diag(modes.omega**2))) < 1e-9 * modes.omega[-1] ** 2
    assert math.isfinite(modes.hub_rotation[0]) and modes.links == (1,)
