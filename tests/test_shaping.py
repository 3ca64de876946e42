"""Input shapers (flexarm.shaping) against the published formulas, and shaped moves of the arm.

Closed forms are computed here independently of the module: the ZV, ZVD and ZVDD amplitudes
and times of Singer & Seering (1990) and Singhose (2009), the undamped EI shaper of Singhose,
Seering & Singer (1994) and Singhose's curve fits of the damped EI amplitudes, and the residual
vibration V(omega, zeta) written from its definition (the amplitude of the sum of the damped
sinusoids each impulse starts).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm.errors import ModelError, ParameterError
from flexarm.modes import system_modes
from flexarm.move import simulate_move, simulate_moves
from flexarm.shaping import (
    convolve,
    design,
    ei,
    residual_vibration,
    scheduled_shaper,
    zv,
    zvd,
    zvdd,
)


def _v(times, amps, omega, zeta):
    """V from its definition: the residual sinusoid's amplitude after the last impulse,
    relative to one unit impulse's, as the sum of each impulse's cos and sin terms."""
    wd = omega * math.sqrt(1 - zeta**2)
    tn = times[-1]
    c = sum(a * math.exp(-zeta * omega * (tn - t)) * math.cos(wd * t)
            for t, a in zip(times, amps, strict=True))
    s = sum(a * math.exp(-zeta * omega * (tn - t)) * math.sin(wd * t)
            for t, a in zip(times, amps, strict=True))
    return math.hypot(c, s)


def _published(kind, f, zeta):
    """Singer & Seering's ZV/ZVD and Singhose's ZVDD: binomial amplitudes in K at T_d/2."""
    k = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    half = 1 / (2 * f * math.sqrt(1 - zeta**2))
    amps = {"zv": [1, k], "zvd": [1, 2 * k, k**2], "zvdd": [1, 3 * k, 3 * k**2, k**3]}[kind]
    total = sum(amps)
    return np.arange(len(amps)) * half, np.array(amps) / total


KINDS = {"zv": zv, "zvd": zvd, "zvdd": zvdd}


@pytest.mark.parametrize("zeta", [0.0, 0.012, 0.1, 0.4], ids=lambda z: f"zeta{z}")
@pytest.mark.parametrize("kind", ["zv", "zvd", "zvdd"])
def test_zv_family_is_the_published_closed_form(kind, zeta):
    shaper = KINDS[kind](0.7, zeta)
    times, amps = _published(kind, 0.7, zeta)
    np.testing.assert_allclose(shaper.times_s, times, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(shaper.amplitudes, amps, rtol=1e-13)
    assert shaper.amplitudes.sum() == pytest.approx(1.0, abs=1e-15)
    assert shaper.duration_s == pytest.approx(times[-1], rel=1e-13)


#: The order of V's zero at the design frequency: ZV's V grows linearly with the frequency
#: error, ZVD's quadratically (dV/domega = 0), ZVDD's cubically (and d2V/domega2 = 0).
ORDER = {"zv": 1, "zvd": 2, "zvdd": 3}


@pytest.mark.parametrize("zeta", [0.0, 0.02, 0.2], ids=lambda z: f"zeta{z}")
@pytest.mark.parametrize("kind", ["zv", "zvd", "zvdd"])
def test_residual_is_zero_at_the_design_point_with_the_promised_derivatives(kind, zeta):
    f = 0.9
    shaper = KINDS[kind](f, zeta)
    omega = 2 * math.pi * f
    t, a = shaper.times_s.tolist(), shaper.amplitudes.tolist()
    assert _v(t, a, omega, zeta) < 1e-14
    assert float(shaper.residual(omega, zeta)) < 1e-14
    # halving the frequency error divides V by 2^order (to 3 %: the next term of the series)
    for sign in (+1, -1):
        big = _v(t, a, omega * (1 + sign * 2e-3), zeta)
        small = _v(t, a, omega * (1 + sign * 1e-3), zeta)
        assert big / small == pytest.approx(2 ** ORDER[kind], rel=0.03)
    # the module's vectorised V is the definition's
    grid = omega * np.linspace(0.5, 1.5, 11)
    expected = [_v(t, a, w, zeta) for w in grid]
    np.testing.assert_allclose(shaper.residual(grid, zeta), expected, rtol=1e-10, atol=1e-15)


@pytest.mark.parametrize("tol", [0.02, 0.05, 0.1])
def test_undamped_ei_is_the_published_closed_form(tol):
    shaper = ei(0.5, 0.0, tol)
    np.testing.assert_allclose(shaper.amplitudes, [(1 + tol) / 4, (1 - tol) / 2,
                                                   (1 + tol) / 4], rtol=1e-13)
    np.testing.assert_allclose(shaper.times_s, [0.0, 1.0, 2.0], atol=1e-13)


@pytest.mark.parametrize("zeta", [0.0, 0.01, 0.05, 0.1, 0.2], ids=lambda z: f"zeta{z}")
@pytest.mark.parametrize("tol", [0.02, 0.05, 0.1])
def test_ei_meets_its_tolerance_with_zero_slope_and_two_zeros(zeta, tol):
    f = 1.3
    shaper = ei(f, zeta, tol)
    omega = 2 * math.pi * f
    t, a = shaper.times_s.tolist(), shaper.amplitudes.tolist()
    assert sum(a) == pytest.approx(1.0, abs=1e-14)
    assert _v(t, a, omega, zeta) == pytest.approx(tol, abs=1e-9)
    h = 1e-5
    slope = (_v(t, a, omega * (1 + h), zeta) - _v(t, a, omega * (1 - h), zeta)) / (2 * h)
    assert abs(slope) < 1e-6                       # a local maximum at the design frequency
    ratio = np.linspace(0.5, 1.5, 20001)
    v = np.array([_v(t, a, omega * r, zeta) for r in ratio[::20]])
    below, above = v[ratio[::20] < 1], v[ratio[::20] > 1]
    # V falls to zero on both sides (to the grid's 0.1 % spacing: V's slope there is ~2)
    assert below.min() < 5e-3 and above.min() < 5e-3
    assert v.max() > tol  # and rises again beyond the zeros


@pytest.mark.parametrize("zeta", [0.0, 0.01, 0.05, 0.1], ids=lambda z: f"zeta{z}")
@pytest.mark.parametrize("tol", [0.02, 0.05, 0.1])
def test_damped_ei_agrees_with_singhose_curve_fit(zeta, tol):
    """Singhose's fits of A1 and A3 over 0 <= zeta <= 0.3, 0 <= V_tol <= 0.15 (Singhose 2009,
    Table 1). They are curve fits: agreement to 3e-3 in amplitude, their stated accuracy."""
    z, v = zeta, tol
    a1 = (0.24968 + 0.24961 * v + 0.80008 * z + 1.23328 * v * z + 0.49599 * z**2
          + 3.17316 * v * z**2)
    a3 = (0.25149 + 0.21474 * v - 0.83249 * z + 1.41498 * v * z + 0.85181 * z**2
          - 4.90094 * v * z**2)
    shaper = ei(1.0, zeta, tol)
    assert shaper.amplitudes[0] == pytest.approx(a1, abs=3e-3)
    assert shaper.amplitudes[2] == pytest.approx(a3, abs=3e-3)


def test_convolution_multiplies_the_residuals_and_adds_the_durations():
    a, b = zvd(0.3, 0.01), ei(1.7, 0.02, 0.05)
    both = convolve(a, b)
    assert both.amplitudes.sum() == pytest.approx(1.0, abs=1e-14)
    assert both.duration_s == pytest.approx(a.duration_s + b.duration_s, rel=1e-14)
    assert np.all(np.diff(both.times_s) > 0)
    for omega, zeta in [(1.0, 0.0), (2 * math.pi * 0.3, 0.01), (9.0, 0.05)]:
        expected = _v(a.times_s.tolist(), a.amplitudes.tolist(), omega, zeta) * \
            _v(b.times_s.tolist(), b.amplitudes.tolist(), omega, zeta)
        assert float(both.residual(omega, zeta)) == pytest.approx(expected, rel=1e-10,
                                                                  abs=1e-15)


def test_coincident_impulses_are_merged():
    both = convolve(zv(1.0), zv(1.0))     # 0, 0.5 + 0, 0 + 0.5, 1: three distinct times
    np.testing.assert_allclose(both.times_s, [0.0, 0.5, 1.0])
    np.testing.assert_allclose(both.amplitudes, [0.25, 0.5, 0.25])


@pytest.mark.parametrize("call, message", [
    (lambda: zv(0.0), "frequency_hz"),
    (lambda: zvd(1.0, 1.0), "does not oscillate"),
    (lambda: ei(1.0, 0.0, 0.5), "vibration_tolerance"),
    (lambda: design("zvx", 1.0), "kind"),
    (lambda: residual_vibration([0.0], [1.0], -1.0, 0.0), "omega"),
])
def test_bad_design_requests_are_refused(call, message):
    with pytest.raises(ParameterError, match=message):
        call()


# --- the arm: the servo-in-the-loop simulation -------------------------------------------------

MOVE = math.radians(10.0)
ANGLES = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)


@pytest.fixture(scope="module")
def moves(table2):
    """Per angle: (scheduled, fixed at 0 deg, fixed at 45 deg) ZVD on modes 1-3."""
    fixed0 = scheduled_shaper(table2, 0.0, 8.7)
    fixed45 = scheduled_shaper(table2, math.radians(45), 8.7)
    out = {}
    for deg in ANGLES:
        th = math.radians(deg)
        structure = system_modes(table2, th, 8, shoulder_stiffness=0.0)
        own = scheduled_shaper(table2, th, 8.7, structure=structure)
        out[deg] = simulate_moves(table2, th, 8.7, MOVE, [own, fixed0, fixed45],
                                  modes=structure)
    return out


def test_scheduled_zvd_leaves_under_one_percent_at_every_angle(moves):
    """The issue's bound, 1 % of the unshaped move's residual tip deflection (peak and RMS).
    Measured: peak 0.028-0.043 %, RMS 0.004-0.011 %: what is left is the unshaped modes 4+
    and the e^-5 tail of the servo's transient."""
    for deg, (own, _, _) in moves.items():
        assert own.ratio["tip_deflection_m"]["peak"] <= 0.01, deg
        assert own.ratio["tip_deflection_m"]["rms"] <= 0.01, deg


def test_fixed_angle_shapers_degrade_away_from_their_design_angle(moves):
    """The shaper fixed at 0 deg loses its effect as mode 2 falls (31 % by 90 deg); the one
    at 45 deg on both sides. Bounds are a factor ~2 inside the measured values (fixed at 0:
    1.4 % at 60, 6.9 % at 75, 13 % at 90 deg; fixed at 45: 0.6 % at 0, 6.4 % at 90 deg)."""
    fixed0 = {deg: m[1].ratio["tip_deflection_m"]["peak"] for deg, m in moves.items()}
    fixed45 = {deg: m[2].ratio["tip_deflection_m"]["peak"] for deg, m in moves.items()}
    own = {deg: m[0].ratio["tip_deflection_m"]["peak"] for deg, m in moves.items()}
    assert fixed0[0.0] == pytest.approx(own[0.0], rel=1e-9)      # the same shaper at 0 deg
    assert fixed0[60.0] > 0.01 and fixed0[90.0] > 0.05
    assert all(fixed0[a] < fixed0[b] for a, b in [(30, 45), (45, 60), (60, 75), (75, 90)])
    assert fixed45[45.0] == pytest.approx(own[45.0], rel=1e-9)
    assert fixed45[0.0] > 0.003 and fixed45[90.0] > 0.03
    # near its design angle a fixed shaper is at the floor the scheduled one is at (< 0.1 %:
    # modes 4+ and the servo's tail, where 15 deg gave 0.034 % against 0.038 %)
    assert all(fixed0[deg] >= own[deg] or fixed0[deg] < 1e-3 for deg in ANGLES)


def test_unshaped_tip_acceleration_holds_mode_4_unless_it_is_shaped(table2):
    """On the accelerometer, mode 4 (8.8 Hz) weighs omega^2 more than on the deflection: a
    shaper on modes 1-3 leaves up to ~10 % of the unshaped acceleration, one on modes 1-4
    ~1 % (measured at 90 deg: 6.8 % and 0.14 %)."""
    th = math.radians(90)
    three, four = simulate_moves(table2, th, 8.7, MOVE, [
        scheduled_shaper(table2, th, 8.7), scheduled_shaper(table2, th, 8.7, (1, 2, 3, 4))])
    assert three.ratio["tip_accel_m_s2"]["peak"] > 0.02
    assert four.ratio["tip_accel_m_s2"]["peak"] < 0.01


def test_both_servos_scheduled_shaper(table2):
    """With the elbow servo in the loop (K_P2 = 43.9 V/rad) the hinge pole (zeta ~0.9) is not
    a vibration mode; the shaper on the two-servo loop's modes 1-3 still leaves < 1 %
    (measured 0.026-0.038 %)."""
    th = math.radians(60)
    shaper = scheduled_shaper(table2, th, 8.7, kp2=43.9)
    assert any("hinge" in n for n in shaper.notes)
    move = simulate_move(table2, th, 8.7, MOVE, shaper, kp2=43.9)
    assert move.ratio["tip_deflection_m"]["peak"] < 0.01
    locked = scheduled_shaper(table2, th, 8.7)
    assert not np.allclose(shaper.frequency_hz, locked.frequency_hz, rtol=1e-3)


def test_move_command_and_window(table2):
    shaper = scheduled_shaper(table2, 0.3, 8.7)
    move = simulate_move(table2, 0.3, 8.7, MOVE, shaper, duration_s=15.0)
    assert move.reference_rad[0] == pytest.approx(MOVE * shaper.amplitudes[0])
    assert move.reference_rad[-1] == pytest.approx(MOVE)
    assert move.window_s[0] == pytest.approx(shaper.duration_s + move.settle_s)
    # the servo got there (P law, no load: no steady-state error), without vibration
    assert move.hub_angle_rad[-1] == pytest.approx(MOVE, rel=1e-4)
    with pytest.raises(ModelError, match="residual window"):
        simulate_move(table2, 0.3, 8.7, MOVE, shaper, duration_s=8.0)


# --- an independent plant: the finite-element arm, integrated here ------------------------------

def _fe_move(params, theta2, kp, shaper, move, *, n_elements=6, dt=0.02, settle=2.0,
             window=20.0):
    """Peak tip deflection after the command of the FE arm (fem.fe_matrices: full M and K, no
    modal truncation) under the P servo written out here: hub spring k = N_g K_m K_P / R_a
    and damper c = N_g^2 (K_m K_b / R_a + c_v) (eqs. A1-A3), the reference entering as the
    torque k theta_ref on psi0. Integrated exactly for the piecewise-constant reference by
    the matrix exponential of the first-order system, interval by interval."""
    from scipy import linalg

    from flexarm.fem import fe_matrices

    m1 = params.motor1
    k = m1.gear_ratio * m1.torque_constant * kp / m1.armature_resistance
    c = m1.gear_ratio**2 * (m1.torque_constant * m1.back_emf_constant
                            / m1.armature_resistance + m1.viscous_friction)
    fe = fe_matrices(params, theta2, shoulder_stiffness=k, n_elements=n_elements)
    h = fe.hub_rotation_row
    n = fe.n_dofs
    minv = np.linalg.inv(fe.mass)
    a = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-minv @ fe.stiffness, -minv @ (c * np.outer(h, h))]])
    b = np.concatenate([np.zeros(n), minv @ (k * h)])
    aug = np.zeros((2 * n + 1, 2 * n + 1))
    aug[:2 * n, :2 * n], aug[:2 * n, 2 * n] = a, b
    cache = {}

    def step(x, u, tau):
        key = round(tau, 12)
        if key not in cache:
            phi = linalg.expm(aug * tau)
            cache[key] = phi[:2 * n, :2 * n], phi[:2 * n, 2 * n]
        ad, bd = cache[key]
        return ad @ x + bd * u

    end = shaper.times_s[-1]
    grid = np.arange(0.0, end + settle + window + dt / 2, dt)
    breaks = np.union1d(grid, shaper.times_s)
    on_grid = set(np.round(grid, 9).tolist())
    levels = shaper.command(breaks, move)       # the reference held from each break on
    x, t_prev, u, out = np.zeros(2 * n), 0.0, 0.0, []
    for t, level in zip(breaks, levels, strict=True):
        if t > t_prev:
            x = step(x, u, t - t_prev)
        t_prev, u = t, level
        if t >= end + settle - 1e-9 and round(t, 9) in on_grid:
            out.append(fe.tip_deflection_row @ x[:n])
    return float(np.max(np.abs(out)))


@pytest.mark.parametrize("deg", [30.0, 90.0])
def test_scheduled_shaper_works_on_an_independent_finite_element_arm(table2, deg):
    """The shaper from the exact model's closed-loop poles, applied to the FE arm with the
    servo written out in the test (all FE modes, no truncation): <= 1 % of the FE arm's
    unshaped residual, as on the model (measured 0.03-0.05 %; 6 elements per link put modes
    1-3 within 1e-4 of the exact ones). The 0 deg shaper on the FE arm at 90 deg leaves far
    more (> 5 %, measured ~13 %): the result is the plant's, not the simulator's."""
    th = math.radians(deg)
    own = scheduled_shaper(table2, th, 8.7)
    step = _fe_move(table2, th, 8.7, design("none", 1.0), MOVE)
    shaped = _fe_move(table2, th, 8.7, own, MOVE)
    assert shaped / step <= 0.01
    if deg == 90.0:
        fixed = _fe_move(table2, th, 8.7, scheduled_shaper(table2, 0.0, 8.7), MOVE)
        assert fixed / step > 0.05


# --- a calibrated arm: the shaper from calibrated parameters on the rig they came from ---------

def test_shaper_from_calibrated_parameters_beats_the_nominal_one(tmp_path, table2):
    """The rig: Table 2 with link 1's EI 15 % low and the payload 10 % heavy. Its logs (60 s
    of the noise experiment at 0 and 90 deg) are identified and EI1 and m_t2 calibrated on
    them (flexarm.calibrate on the closed-loop model of each log's gain, the workflow of
    ``flexarm calibrate``); then the shapers from the calibrated and from the nominal
    parameters move the rig at 45 deg, an angle not logged. Measured: nominal 2.0 %,
    calibrated 0.03 % of the unshaped residual; the bounds leave a factor 2-3 to each.
    (The rig differs from the calibrated model only in the two parameters: the FE test
    above is the check against a different plant.)"""
    from flexarm.calibrate import calibrate, frequency_table_from_logs
    from flexarm.simulate import simulate_experiment

    rig = table2.replace(link1__flexural_rigidity=0.85 * table2.link1.flexural_rigidity,
                         link2__tip_mass=1.10 * table2.link2.tip_mass)
    logs = [simulate_experiment(rig, math.radians(deg), kp=8.7, duration_s=60.0, seed=7 + i,
                                n_modes=8)
            .to_log(tmp_path / f"rig_{deg}.csv") for i, deg in enumerate((0, 90))]
    table = frequency_table_from_logs(logs, resolution_hz=0.098)
    result = calibrate(table, ("EI1", "tip_mass2"), table2, model="closed_loop",
                       closed_loop_modes=5)
    assert result.fit_accepted
    th = math.radians(45)
    nominal, fitted = simulate_moves(rig, th, 8.7, MOVE, [
        scheduled_shaper(table2, th, 8.7), scheduled_shaper(result.params, th, 8.7)])
    r_nominal = nominal.ratio["tip_deflection_m"]["peak"]
    r_fitted = fitted.ratio["tip_deflection_m"]["peak"]
    assert r_nominal > 0.01
    assert r_fitted < 0.001


def test_sensitivity_and_guaranteed_residual_are_v_over_the_error():
    from flexarm.shaping import guaranteed_residual, sensitivity

    shaper = design("zvd", [0.4, 2.0], [0.01, 0.02])
    table = sensitivity(shaper, [-0.2, 0.0, 0.2])
    for k, (f, z) in enumerate([(0.4, 0.01), (2.0, 0.02)]):
        for i, e in enumerate((-0.2, 0.0, 0.2)):
            expected = _v(shaper.times_s.tolist(), shaper.amplitudes.tolist(),
                          2 * math.pi * f * (1 + e), z)
            assert table[i, k] == pytest.approx(expected, rel=1e-10, abs=1e-14)
    # the bound over an interval is at least V at its corners and at most V at a wider one
    bound = guaranteed_residual(shaper, [[0.38, 0.42], [1.9, 2.1]], [[0.0, 0.02], [0.01, 0.03]])
    corner = _v(shaper.times_s.tolist(), shaper.amplitudes.tolist(), 2 * math.pi * 0.42, 0.0)
    assert bound[0] >= corner * (1 - 1e-12)
    assert bound[0] <= sensitivity(shaper, [0.1])[0, 0]  # 0.42 Hz is +5 %, 10 % is worse
    # no finite interval, no guarantee
    assert np.isnan(guaranteed_residual(shaper, [[np.nan, np.nan], [1.9, 2.1]],
                                        [[0.0, 0.02], [0.01, 0.03]])[0])


def test_move_is_the_zero_order_hold_response_between_off_grid_impulses(table2):
    """simulate_move's staircase response at its samples against scipy.signal.lsim on a grid
    20 times finer that holds the impulse times (a zero-order hold of a piecewise-constant
    input is exact there): the impulses fall between simulate_move's own samples."""
    from scipy import signal

    from flexarm.shaping import Shaper
    from flexarm.statespace import closed_loop

    shaper = Shaper(times_s=np.array([0.0, 0.321, 0.805]),
                    amplitudes=np.array([0.3, 0.5, 0.2]), kind="zv")
    move = simulate_move(table2, 0.4, 8.7, MOVE, shaper, duration_s=4.0, sample_rate_hz=50.0,
                         n_modes=5)
    system = closed_loop(table2, 0.4, 8.7, n_modes=5)
    rows = [system.output_labels.index(n) for n in ("hub_angle", "tip_deflection")]
    fine = np.arange(0, 4001) * 1e-3
    u = shaper.command(fine, MOVE)
    sys = signal.StateSpace(system.A, system.B[:, [0]], system.C[rows], system.D[rows][:, [0]])
    _, y, _ = signal.lsim(sys, u, fine, interp=False)
    coarse = y[::20]                                          # every 0.02 s
    np.testing.assert_allclose(move.hub_angle_rad, coarse[:, 0], rtol=0,
                               atol=1e-9 * MOVE)
    np.testing.assert_allclose(move.tip_deflection_m, coarse[:, 1], rtol=0,
                               atol=1e-9 * np.abs(coarse[:, 1]).max())
