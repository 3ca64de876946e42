"""Tests of flexarm.statespace: the servo-in-the-loop state-space model (eqs. A1-A3)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import control
import numpy as np
import pytest
import scipy.linalg

from flexarm import default_parameters, paper, servo
from flexarm.errors import ParameterError
from flexarm.fem import fe_damped_poles
from flexarm.modes import eigenfrequencies, system_modes
from flexarm.statespace import (
    closed_loop,
    closed_loop_poles,
    controller_system,
    motor_system,
    structure_system,
)

KP = paper.SHOULDER_KP_V_PER_RAD  # the paper's shoulder gain [V/rad]


@dataclass(frozen=True)
class LumpedModes:
    """Mass-normalised modes of a hand-made hub + tip-mass system (the SystemModes fields)."""

    omega: np.ndarray
    frequency_hz: np.ndarray
    rigid_body: np.ndarray
    hub_rotation: np.ndarray
    tip_displacement: np.ndarray
    tip_deflection: np.ndarray


def lumped_modes(k_hub: float = 0.0, *, inertia: float = 0.3, mass: float = 0.2,
                 radius: float = 1.0, k_beam: float = 40.0) -> LumpedModes:
    """Hub (inertia J, rotation psi0) carrying a tip mass m at radius R on a spring k_b.

    Coordinates (psi0, w) with w_P = R psi0 + w: M = [[J + m R^2, m R], [m R, m]],
    K = diag(k_hub, k_b). Two modes; with k_hub = 0 the first is the rigid-body mode.
    """
    big_m = np.array([[inertia + mass * radius**2, mass * radius], [mass * radius, mass]])
    omega_sq, vec = scipy.linalg.eigh(np.diag([k_hub, k_beam]), big_m)
    vec = vec / np.sqrt(np.einsum("ij,ik,kj->j", vec, big_m, vec))
    omega = np.sqrt(np.clip(omega_sq, 0.0, None))
    omega[omega < 1e-7] = 0.0
    return LumpedModes(omega, omega / (2 * np.pi), omega == 0.0, vec[0],
                       radius * vec[0] + vec[1], vec[1])


@pytest.fixture(scope="module")
def params():
    return default_parameters()


@pytest.fixture(scope="module")
def undamped_servo(params):
    """Table 2 with K_b = c_v = 0: the servo is a pure spring (A3)."""
    return params.replace(motor1__back_emf_constant=0.0, motor1__viscous_friction=0.0)


def test_structure_signals_and_feedthrough():
    modes = lumped_modes()
    sys = structure_system(modes, damping_ratio=0.02)
    assert sys.input_labels == ["tau"]
    assert sys.output_labels == ["hub_angle", "hub_rate", "tip_accel", "tip_displacement",
                                 "tip_deflection"]
    d_expected = float(np.sum(modes.tip_displacement * modes.hub_rotation))
    # D of the accelerometer is a sum of two products: rounding only
    assert sys.D[2, 0] == pytest.approx(d_expected, abs=1e-15)
    # the rigid-body mode stays undamped: its 2x2 block is [[0, 1], [0, 0]]
    assert np.array_equal(sys.A[:2, :2], [[0.0, 1.0], [0.0, 0.0]])
    assert sys.A[3, 3] == pytest.approx(-2 * 0.02 * modes.omega[1], rel=1e-14)


def test_tip_accel_is_second_derivative_of_tip_displacement():
    """ẅ_P output equals C_w A^2 x + C_w A B u for the displacement output row C_w."""
    sys = structure_system(lumped_modes(), damping_ratio=0.05)
    c_w = sys.C[3]
    # exact algebra on small numbers: agreement to rounding
    np.testing.assert_allclose(sys.C[2], c_w @ sys.A @ sys.A, rtol=1e-12, atol=1e-12)
    assert sys.D[2, 0] == pytest.approx(float(c_w @ sys.A @ sys.B[:, 0]), abs=1e-12)


def test_motor_and_controller_are_a1_a2(params):
    motor = motor_system(params.motor1)
    np.testing.assert_array_equal(
        motor.D, [[servo.torque_per_volt(params.motor1), -servo.servo_damping(params.motor1)]])
    ctrl = controller_system(KP)
    assert ctrl.input_labels == ["theta_d", "hub_angle", "v_n"]
    np.testing.assert_array_equal(ctrl.D, [[KP, -KP, 1.0]])


@pytest.mark.parametrize("kp", [0.5, KP, 43.9], ids=lambda k: f"kp={k}")
def test_all_modes_reproduce_spring_hinged_exactly(undamped_servo, kp):
    """With every mode of a 2-DOF system kept, closing the loop = adding the spring k (A3)."""
    k = servo.servo_stiffness(undamped_servo.motor1, kp)
    sys = closed_loop(undamped_servo, 0.0, kp, modes=lumped_modes())
    poles = closed_loop_poles(sys)
    # two small eigenproblems of the same matrices: rounding only
    np.testing.assert_allclose(poles.frequency_hz, lumped_modes(k).frequency_hz, rtol=1e-10)
    np.testing.assert_allclose(poles.damping_ratio, 0.0, atol=1e-12)


def test_closed_loop_signals(params):
    sys = closed_loop(params, 0.0, KP, modes=lumped_modes())
    assert sys.input_labels == ["theta_d", "v_n"]
    for name in ("tip_accel", "hub_angle", "v_a", "tau"):
        assert name in sys.output_labels
    # static gain from theta_d to hub angle is 1 for a type-0 spring on a free hub
    gain = control.dcgain(sys)[sys.output_labels.index("hub_angle"), 0]
    assert gain == pytest.approx(1.0, rel=1e-9)  # a 4x4 solve: rounding only


@pytest.mark.parametrize("theta2_deg", [0.0, 45.0, 90.0], ids=lambda t: f"theta2={t:g}deg")
def test_a3_spring_hinged_convergence(undamped_servo, theta2_deg):
    """K_b = c_v = 0: closed-loop frequencies -> exact spring-hinged ones as n grows (A3)."""
    theta2 = math.radians(theta2_deg)
    k = servo.servo_stiffness(undamped_servo.motor1, KP)
    exact = eigenfrequencies(undamped_servo, np.array([theta2]), 3,
                             shoulder_stiffness=k).frequency_hz[0]
    errors = []
    for n in (3, 5, 10, 20):
        f = closed_loop_poles(closed_loop(undamped_servo, theta2, KP,
                                          n_modes=n)).frequency_hz[:3]
        errors.append(np.max(np.abs(f / exact - 1)))
        # Ritz from the free-hub modes: every truncation is an upper bound
        assert np.all(f >= exact * (1 - 1e-11))  # 1e-11: the exact solver's root tolerance
    assert all(e1 > e2 for e1, e2 in itertools.pairwise(errors))
    # measured 2.1e-9 at n = 20 (docs/servo.md); 1e-8 leaves room for solver tolerance
    assert errors[-1] < 1e-8


@pytest.mark.parametrize("theta2_deg", [0.0, 45.0, 90.0], ids=lambda t: f"theta2={t:g}deg")
def test_damped_poles_match_fe(params, theta2_deg):
    """Full servo damping: modes 1-3 agree with the independent FE quadratic eigenproblem."""
    theta2 = math.radians(theta2_deg)
    poles = closed_loop_poles(closed_loop(params, theta2, KP, n_modes=10))
    fe = fe_damped_poles(params, theta2, hub_stiffness=servo.servo_stiffness(params.motor1, KP),
                         hub_damping=servo.servo_damping(params.motor1), n_modes=3,
                         n_elements=16)
    # Measured at 0, 45 and 90 deg (16 elements per link, 10 modes in the loop): frequencies
    # agree to 4.6e-7 - 4.8e-7 (the FE mesh: 8.4e-6 at 8 elements, 7.5e-8 at 48), damping
    # ratios to 6.9e-6 and the two real poles to 1.03e-4 (both the loop's 10-mode truncation:
    # unchanged from 16 to 48 elements). Tolerances about twice the measured agreement.
    np.testing.assert_allclose(poles.frequency_hz[:3], fe.frequency_hz, rtol=1e-6)
    np.testing.assert_allclose(poles.damping_ratio[:3], fe.damping_ratio, rtol=1.5e-5)
    # the hub mode is overdamped by the back-EMF: two real poles like the FE's, and both
    # results order them alike (ascending |s|, flexarm.poles)
    np.testing.assert_allclose(poles.real_poles, fe.real_poles, rtol=2e-4)


@pytest.mark.parametrize("rate_hz", [200.0, 1000.0, 5000.0], ids=lambda r: f"servo={r:g}Hz")
def test_sampled_controller_tends_to_continuous(params, rate_hz):
    modes = system_modes(params, 0.0, 5, shoulder_stiffness=0.0)
    cont = closed_loop_poles(closed_loop(params, 0.0, KP, modes=modes))
    sampled_sys = closed_loop(params, 0.0, KP, modes=modes, servo_rate_hz=rate_hz)
    assert sampled_sys.dt == pytest.approx(1.0 / rate_hz)
    sampled = closed_loop_poles(sampled_sys)
    # a ZOH delays by half a sample: the first three frequencies move by O(f T), and
    # 20 / rate bounds that for these modes (< 5 Hz)
    np.testing.assert_allclose(sampled.frequency_hz[:3], cont.frequency_hz[:3],
                               rtol=20.0 / rate_hz)


def test_poles_split_real_and_oscillatory():
    sys = control.ss(np.diag([-1.0, -3.0]), np.ones((2, 1)), np.ones((1, 2)), 0.0)
    pair = control.ss([[0, 1], [-4.0, -0.4]], [[0], [1]], [[1, 0]], 0.0)
    poles = closed_loop_poles(control.append(sys, pair))
    np.testing.assert_allclose(poles.real_poles, [-1.0, -3.0])  # ascending |s|
    # omega_n = 2 rad/s and zeta = 0.4 / (2 * 2) exactly, up to eigvals' rounding
    np.testing.assert_allclose(poles.frequency_hz, [2 / (2 * np.pi)], rtol=1e-12)
    np.testing.assert_allclose(poles.damping_ratio, [0.1], rtol=1e-12)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"kp": -1.0}, r"kp = -1\.0"),
    ({"kp": math.nan}, r"kp = nan"),
    ({"kp": KP, "servo_rate_hz": 0.0}, r"servo_rate_hz = 0\.0"),
    ({"kp": KP, "servo_rate_hz": 5e-324}, r"servo_rate_hz = 5e-324: must lie in"),
    ({"kp": 10**400}, r"kp = .*too large"),
    ({"kp": KP, "n_modes": 0}, r"n_modes = 0"),
    ({"kp": KP, "damping_ratio": -0.1, "modes": lumped_modes()}, r"damping_ratio"),
], ids=["negative-gain", "nan-gain", "zero-rate", "subnormal-rate", "huge-gain", "no-modes",
        "negative-damping"])
def test_bad_requests_refused(params, kwargs, match):
    # a bad argument is a ParameterError here as in flexarm.modes (n_modes, issue 9)
    with pytest.raises(ParameterError, match=match):
        closed_loop(params, 0.0, **kwargs)


@pytest.mark.parametrize("theta2", [0.0, 0.8], ids=lambda t: f"theta2={t:g}rad")
def test_fe_modes_feed_the_closed_loop_like_exact_modes(params, theta2):
    """FEModes satisfies the ModalModel protocol: the loop built on 8 free-hub FE modes
    (48 elements) matches the loop on 8 exact modes to the FE accuracy. Measured: natural
    frequencies 5.1e-7 (the FE error of mode 8), damping ratios 6.4e-7, real poles 6.3e-10;
    tolerances about twice that."""
    from flexarm.fem import fe_modes

    exact = closed_loop_poles(closed_loop(
        params, theta2, KP, modes=system_modes(params, theta2, 8, shoulder_stiffness=0.0)))
    fe = fe_modes(params, theta2, 8, shoulder_stiffness=0.0)
    assert fe.rigid_body.tolist() == [True] + [False] * 7
    from_fe = closed_loop_poles(closed_loop(params, theta2, KP, modes=fe))
    np.testing.assert_allclose(from_fe.frequency_hz, exact.frequency_hz, rtol=1e-6)
    np.testing.assert_allclose(from_fe.damping_ratio, exact.damping_ratio, rtol=1.5e-6)
    np.testing.assert_allclose(from_fe.real_poles, exact.real_poles, rtol=5e-9)


def test_poles_table_and_picture():
    """Poles.to_dataframe has one row per pole; plot draws on a given axes (no pyplot)."""
    from matplotlib.figure import Figure

    sys = control.ss([[0, 1], [-4.0, -0.4]], [[0], [1]], [[1, 0]], 0.0)
    poles = closed_loop_poles(control.append(sys, control.ss(-1.0, 1.0, 1.0, 0.0)))
    table = poles.to_dataframe()
    assert table["kind"].tolist() == ["oscillatory", "real"]
    # omega_n = 2 rad/s, zeta = 0.1; the real pole -1 has |s| / 2 pi Hz
    np.testing.assert_allclose(table["frequency_hz"], [1 / np.pi, 1 / (2 * np.pi)], rtol=1e-12)
    np.testing.assert_allclose(table["damping_ratio"], [0.1, 1.0], rtol=1e-12)
    ax = Figure().subplots()
    assert poles.plot(ax) is ax and len(ax.lines) == 1
