"""Both joints servo-driven (docs/model.md): free-free modes, the two-servo loop, its limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm import default_parameters, paper, servo
from flexarm.errors import ParameterError
from flexarm.fem import fe_damped_poles, fe_modes
from flexarm.modes import eigenfrequencies, system_modes
from flexarm.statespace import closed_loop, closed_loop_poles

KP1 = paper.SHOULDER_KP_V_PER_RAD
KP2 = paper.ELBOW_KP_V_PER_RAD
ANGLES = [0.0, 45.0, 90.0]


@pytest.fixture(scope="module")
def params():
    return default_parameters()


@pytest.fixture(scope="module")
def undamped(params):
    """Both motors with K_b = c_v = 0: each loop is a pure spring (A3)."""
    return params.replace(motor1__back_emf_constant=0.0, motor1__viscous_friction=0.0,
                          motor2__back_emf_constant=0.0, motor2__viscous_friction=0.0)


def _joint_outputs(modes, rigid):
    """Rows (psi0, psi2 - psi1, w_P) of the modes, shape (3, n)."""
    sel = np.asarray(rigid)
    return np.array([np.asarray(modes.hub_rotation)[sel],
                     np.asarray(modes.elbow_relative_rotation)[sel],
                     np.asarray(modes.tip_displacement)[sel]])


@pytest.mark.parametrize("theta2_deg", ANGLES, ids=lambda t: f"theta2={t:g}deg")
def test_free_free_participations_match_fe(params, theta2_deg):
    """Both joints free: each mode's shoulder and elbow participation agrees with the FE."""
    theta2 = math.radians(theta2_deg)
    exact = system_modes(params, theta2, 6, shoulder_stiffness=0.0, elbow_stiffness=0.0)
    fe = fe_modes(params, theta2, 6, shoulder_stiffness=0.0, elbow_stiffness=0.0)
    assert exact.rigid_body.tolist() == [True, True, False, False, False, False]
    flex = ~exact.rigid_body
    # flexible modes: FE (48 elements) within its discretisation error of mode 6 (~3e-8
    # in omega, measured 2.5e-8); mode shapes' joint values agree to 1e-7 (measured 4e-8)
    np.testing.assert_allclose(exact.frequency_hz[flex], fe.frequency_hz[flex], rtol=1e-7)
    np.testing.assert_allclose(_joint_outputs(exact, flex), _joint_outputs(fe, flex),
                               rtol=1e-6, atol=1e-7)
    # the two rigid-body modes span a plane in which any M-orthonormal basis is valid; the
    # projector sum_i r_i r_i^T of their joint and tip values does not depend on the basis
    # (measured 8e-10 absolute on entries of order 1-10)
    rx, rf = _joint_outputs(exact, ~flex), _joint_outputs(fe, ~flex)
    np.testing.assert_allclose(rx @ rx.T, rf @ rf.T, rtol=1e-8, atol=1e-10)


def test_joint_participations_give_the_static_joint_compliances(params):
    """Static torques through the modal sums: tau1 turns the hub by tau1/k1, tau2 the elbow
    by tau2/k2, and neither turns the other joint.

    Statics by hand: link 2 beyond the elbow carries no load, so the elbow spring alone
    balances tau2 and the shoulder spring alone balances tau1 (the pair tau2 on link 1's tip
    and link 2's root nets zero on the arm); the other joint's spring carries no torque.
    The modal sums are sum_i a_i b_i / omega_i^2 with a, b the joint participations.
    """
    k1 = servo.servo_stiffness(params.motor1, KP1)
    k2 = servo.servo_stiffness(params.motor2, KP2)
    modes = system_modes(params, 0.3, 40, shoulder_stiffness=k1, elbow_stiffness=k2)
    h, r, w2 = modes.hub_rotation, modes.elbow_relative_rotation, modes.omega**2
    # 40 modes: the truncated tails (measured 7e-11, 1.5e-9 and 3e-13 of the scale)
    np.testing.assert_allclose(np.sum(h * h / w2), 1.0 / k1, rtol=1e-7)
    np.testing.assert_allclose(np.sum(r * r / w2), 1.0 / k2, rtol=1e-7)
    assert abs(np.sum(h * r / w2)) < 1e-9 / math.sqrt(k1 * k2)
    # a locked elbow has no relative rotation
    np.testing.assert_array_equal(system_modes(params, 0.0, 2).elbow_relative_rotation, 0.0)


def test_locked_elbow_is_the_single_servo_loop(params):
    """kp = (K_P1, inf): the same poles as the scalar single-servo loop (to 1e-12)."""
    for theta2 in np.radians(ANGLES):
        two = closed_loop_poles(closed_loop(params, theta2, (KP1, math.inf), n_modes=6))
        one = closed_loop_poles(closed_loop(params, theta2, KP1, n_modes=6))
        a, b = np.sort_complex(two.poles), np.sort_complex(one.poles)
        assert np.max(np.abs(a - b) / np.abs(b)) < 1e-12


def test_two_servo_signals(params):
    sys = closed_loop(params, 0.0, (KP1, KP2), n_modes=4)
    assert sys.input_labels == ["v1", "v2"]
    assert sys.output_labels == ["tip_accel", "hub_angle", "elbow_angle", "i1", "i2"]
    # static gains from hand: at DC each loop is a spring, theta_l = b_l v_l / k_l = v_l / K_Pl
    dc = np.asarray(sys.dcgain())
    np.testing.assert_allclose(dc[1, 0], 1.0 / KP1, rtol=1e-9)
    np.testing.assert_allclose(dc[2, 1], 1.0 / KP2, rtol=1e-9)
    # and the currents then carry the whole voltage at rest: i_l = (v_l - K_Pl theta_l)/R_a = 0
    # for the driven joint, i.e. no DC current for a pure P loop at equilibrium
    np.testing.assert_allclose(dc[3, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(dc[4, 1], 0.0, atol=1e-9)


def test_two_servo_sampled_tends_to_continuous(params):
    cont = closed_loop_poles(closed_loop(params, 0.0, (KP1, KP2), n_modes=5))
    disc = closed_loop_poles(closed_loop(params, 0.0, (KP1, KP2), n_modes=5,
                                         servo_rate_hz=5000.0))
    # a ZOH delays by half a sample: O(f T), bounded by 20 / rate for modes < 10 Hz
    np.testing.assert_allclose(disc.frequency_hz[:3], cont.frequency_hz[:3], rtol=20 / 5000)


@pytest.mark.parametrize("kp", [(KP1,), (KP1, KP2, 1.0), (KP1, -1.0)], ids=str)
def test_bad_gain_pairs(params, kp):
    with pytest.raises(ParameterError, match="kp"):
        closed_loop(params, 0.0, kp, n_modes=3)


@pytest.mark.parametrize("kp2", [KP2, 200.0], ids=lambda k: f"KP2={k:g}")
@pytest.mark.parametrize("theta2_deg", ANGLES, ids=lambda t: f"theta2={t:g}deg")
def test_two_servo_poles_match_damped_fe(params, theta2_deg, kp2):
    """Both loops against the FE quadratic eigenproblem with both servos as springs/dampers."""
    theta2 = math.radians(theta2_deg)
    poles = closed_loop_poles(closed_loop(params, theta2, (KP1, kp2), n_modes=24))
    fe = fe_damped_poles(params, theta2, hub_stiffness=servo.servo_stiffness(params.motor1, KP1),
                         hub_damping=servo.servo_damping(params.motor1),
                         elbow_stiffness=servo.servo_stiffness(params.motor2, kp2),
                         elbow_damping=servo.servo_damping(params.motor2), n_modes=4,
                         n_elements=24)
    # Measured (24 free-free modes in the loop, 24 elements per link): frequencies 1.0e-7
    # (K_P2 = 43.9) and 3.7e-7 (200), the FE mesh's error (it halves per mesh doubling);
    # damping ratios 8e-9 and 2e-8 absolute. The bounds: 1e-6 and 1e-4.
    np.testing.assert_allclose(poles.frequency_hz[:4], fe.frequency_hz, rtol=1e-6)
    np.testing.assert_allclose(poles.damping_ratio[:4], fe.damping_ratio, atol=1e-4)
    np.testing.assert_allclose(poles.real_poles, fe.real_poles, rtol=1e-4)


@pytest.mark.parametrize("theta2_deg", ANGLES, ids=lambda t: f"theta2={t:g}deg")
def test_stiff_elbow_servo_converges_to_locked_elbow_as_one_over_kp2(params, theta2_deg):
    """K_P2 -> inf: the two-servo poles tend to the locked-elbow loop's, the gap as 1/K_P2."""
    theta2 = math.radians(theta2_deg)
    free = system_modes(params, theta2, 24, shoulder_stiffness=0.0, elbow_stiffness=0.0)
    locked = closed_loop_poles(closed_loop(params, theta2, KP1, n_modes=24)).frequency_hz[:3]
    gains = np.array([1e3, 3e3, 1e4, 3e4, 1e5])
    gaps = np.array([np.abs(closed_loop_poles(closed_loop(params, theta2, (KP1, k), modes=free))
                            .frequency_hz[:3] / locked - 1) for k in gains])
    slopes = [np.polyfit(np.log(gains), np.log(gaps[:, i]), 1)[0] for i in range(3)]
    # a stiff spring in series with the arm: the frequency gap is first order in 1/k2.
    # Measured slopes -1.0000, -0.9998, -1.0046 at 45 deg (the last bends towards the
    # 24-mode truncation floor, ~1e-9, at 1e5 V/rad)
    np.testing.assert_allclose(slopes, -1.0, atol=0.01)
    assert np.all(gaps[-1] < 2e-5)


@pytest.mark.parametrize("theta2_deg", ANGLES, ids=lambda t: f"theta2={t:g}deg")
def test_no_elbow_motor_gives_free_elbow_modes(params, theta2_deg):
    """K_P2 = 0 and the elbow motor removed (K_b2 = c_v2 = 0): the free-elbow modes."""
    theta2 = math.radians(theta2_deg)
    bare = params.replace(motor1__back_emf_constant=0.0, motor1__viscous_friction=0.0,
                          motor2__back_emf_constant=0.0, motor2__viscous_friction=0.0)
    k1 = servo.servo_stiffness(bare.motor1, KP1)
    exact = eigenfrequencies(bare, np.array([theta2]), 5, shoulder_stiffness=k1,
                             elbow_stiffness=0.0)
    assert exact.rigid_body[0].tolist() == [True, False, False, False, False]
    system = closed_loop(bare, theta2, (KP1, 0.0), n_modes=40)
    poles = closed_loop_poles(system)
    eigenvalues = np.linalg.eigvals(np.asarray(system.A))
    # the free elbow's rigid mode is a double pole at 0, split by round-off into a real or
    # a complex pair (measured |s| <= 6e-7 rad/s): every other pole is above 0.2 Hz
    tiny = np.abs(eigenvalues) < 1e-5
    assert np.count_nonzero(tiny) == 2 and np.all(np.abs(eigenvalues[~tiny]) > 1.0)
    flexible = poles.frequency_hz[poles.frequency_hz > 1e-3]
    # Ritz from the free-free modes with the shoulder spring (measured 4e-11 at 40 modes)
    np.testing.assert_allclose(flexible[:4], exact.frequency_hz[0, 1:], rtol=1e-9)
    # and with the shoulder motor's damping on, the single-servo loop on free-elbow modes
    # (today's model with elbow_stiffness = 0) is the same system
    damped = params.replace(motor2__back_emf_constant=0.0, motor2__viscous_friction=0.0)
    two = closed_loop_poles(closed_loop(damped, theta2, (KP1, 0.0), n_modes=12))
    one = closed_loop_poles(closed_loop(damped, theta2, KP1, n_modes=12, elbow_stiffness=0.0))
    a, b = np.sort_complex(two.poles), np.sort_complex(one.poles)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.max(np.abs(b)))


@pytest.mark.parametrize("kp2", [KP2, 200.0], ids=lambda k: f"KP2={k:g}")
@pytest.mark.parametrize("theta2_deg", ANGLES, ids=lambda t: f"theta2={t:g}deg")
def test_undamped_servos_give_exact_spring_hinged_frequencies(undamped, theta2_deg, kp2):
    """K_b = c_v = 0 in both motors: the exact spring-hinged frequencies (A3, both joints)."""
    theta2 = math.radians(theta2_deg)
    exact = eigenfrequencies(undamped, np.array([theta2]), 4,
                             shoulder_stiffness=servo.servo_stiffness(undamped.motor1, KP1),
                             elbow_stiffness=servo.servo_stiffness(undamped.motor2, kp2))
    poles = closed_loop_poles(closed_loop(undamped, theta2, (KP1, kp2), n_modes=40))
    # Ritz from 40 free-free modes: measured 4e-11 (an upper bound each)
    np.testing.assert_allclose(poles.frequency_hz[:4], exact.frequency_hz[0], rtol=1e-9)
    assert np.all(poles.frequency_hz[:4] >= exact.frequency_hz[0] * (1 - 1e-11))
    np.testing.assert_allclose(poles.damping_ratio[:4], 0.0, atol=1e-12)


def test_fe_elbow_damping_needs_a_finite_elbow_spring(params):
    with pytest.raises(ParameterError, match=r"elbow_damping.*finite elbow_stiffness"):
        fe_damped_poles(params, 0.0, hub_stiffness=1.0, hub_damping=0.1, elbow_damping=0.5,
                        n_elements=4)
    with pytest.raises(ParameterError, match="elbow_damping"):
        fe_damped_poles(params, 0.0, hub_stiffness=1.0, hub_damping=0.1, elbow_stiffness=1.0,
                        elbow_damping=-1.0, n_elements=4)
