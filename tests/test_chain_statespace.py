"""The N-link arm with a servo per joint: against the two-link loop and the exact modes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from flexarm import ParameterError, default_parameters, servo
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import ChainParameters, load_chain_parameters
from flexarm.chain_statespace import servo_chain_model
from flexarm.statespace import two_servo_loop

THREE_LINK = Path(__file__).parent / "data" / "three_link.toml"


def test_two_links_are_the_two_servo_loop():
    # flexarm.statespace.two_servo_loop builds the same loop by interconnecting separate
    # motor, controller and structure blocks (python-control), on the two-link solver's
    # modes; the matrices here are written directly. Poles and responses to 1e-10.
    reference = two_servo_loop(default_parameters(), 0.6, (8.7, 43.9), n_modes=6)
    model = servo_chain_model(load_chain_parameters(), [0.6], [8.7, 43.9], n_modes=6)
    ref_poles = np.sort_complex(np.linalg.eigvals(reference.A))
    got = np.sort_complex(model.poles())
    assert got == pytest.approx(ref_poles, rel=1e-10, abs=1e-10 * np.max(np.abs(ref_poles)))
    omega = 2 * np.pi * np.array([0.3, 1.0, 4.0])
    assert model.output_labels[:5] == ("tip_accel", "joint1_angle", "joint2_angle", "i1", "i2")
    expected = reference(1j * omega)
    assert model.to_statespace()(1j * omega) == pytest.approx(
        expected, abs=1e-10 * np.max(np.abs(expected)))


def test_undamped_servos_give_the_spring_hinged_chain_frequencies():
    # With K_b = c_v = 0 each servo is only the spring k_j = N_g K_m K_P / R_a (eq. A3):
    # the closed loop built on the free modes is a Ritz model of the spring-hinged arm,
    # whose exact frequencies the chain solver gives independently. The loop's must lie
    # above them and converge as modes are added: measured 5e-7 at 16 modes, 1.4e-8 at 24.
    params = load_chain_parameters(THREE_LINK)
    motors = tuple(dataclasses.replace(m, back_emf_constant=0.0, viscous_friction=0.0)
                   for m in params.motors)
    arm = ChainParameters(params.links, motors)
    gains = [8.0, 20.0, 30.0]
    stiffness = [servo.servo_stiffness(m, g) for m, g in zip(motors, gains)]
    angles = np.radians([30.0, 45.0])
    exact = chain_eigenfrequencies(arm, [angles], 4, joint_stiffness=stiffness).omega[0]
    errors = []
    for n_modes in (16, 24):
        poles = servo_chain_model(arm, angles, gains, n_modes=n_modes).poles()
        assert np.max(np.abs(poles.real)) < 1e-9 * np.max(np.abs(poles))
        omega = np.sort(np.abs(poles.imag))[::2][:4]
        errors.append(omega / exact - 1)
    assert np.all(errors[0] > -1e-12) and np.all(errors[1] > -1e-12)
    assert np.all(errors[0] < 1e-6) and np.all(errors[1] < 3e-8)
    assert np.all(errors[1] < errors[0] / 10)


def test_a_constant_voltage_turns_its_joint_by_v_over_kp_and_bends_nothing():
    # At DC nothing loads the arm: tau1 = 0, so the encoder settles at v1 / K_P1, the other
    # joints and every strain gauge at 0 (the rigid-body modes carry the static turn).
    params = load_chain_parameters(THREE_LINK)
    model = servo_chain_model(params, np.radians([30.0, 45.0]), [8.0, 20.0, 30.0],
                              n_modes=10, damping_ratio=0.01,
                              strain_gauges={"root": (1, 0.0), "mid3": (3, 0.15)})
    gain = model.to_statespace().dcgain()
    labels = list(model.output_labels)
    assert gain[labels.index("joint1_angle"), 0] == pytest.approx(1 / 8.0, rel=1e-9)
    for name in ("joint2_angle", "joint3_angle", "strain_root", "strain_mid3", "tip_accel"):
        assert abs(gain[labels.index(name), 0]) < 1e-9
    assert gain[labels.index("joint3_angle"), 2] == pytest.approx(1 / 30.0, rel=1e-9)


def test_bad_requests_are_refused():
    params = load_chain_parameters(THREE_LINK)
    with pytest.raises(ParameterError, match="2 gains for 3 joints"):
        servo_chain_model(params, [0.1, 0.2], [1.0, 2.0])
    with pytest.raises(ParameterError, match="n_modes >= N"):
        servo_chain_model(params, [0.1, 0.2], [1.0, 2.0, 3.0], n_modes=2)
    with pytest.raises(ParameterError, match="strain gauge 'g'"):
        servo_chain_model(params, [0.1, 0.2], [1.0, 2.0, 3.0], n_modes=4,
                          strain_gauges={"g": (4, 0.1)})
