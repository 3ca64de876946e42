"""Tests of flexarm.simulate: exact ZOH simulation, DAQ stage and the virtual experiment."""

from __future__ import annotations

import itertools
import math

import control
import numpy as np
import pytest
from scipy import signal

from flexarm import default_parameters
from flexarm.errors import ModelError
from flexarm.logs import read_log
from flexarm.modes import system_modes
from flexarm.simulate import DiscreteSimulator, simulate_experiment, zoh_discretise
from flexarm.statespace import closed_loop, closed_loop_poles

KP = 8.7
DT = 1e-3  # internal step [s]


@pytest.fixture(scope="module")
def params():
    return default_parameters()


@pytest.fixture(scope="module")
def modes0(params):
    """Ten free-hub modes at theta2 = 0 (a 20-state closed loop)."""
    return system_modes(params, 0.0, 10, shoulder_stiffness=0.0)


@pytest.fixture(scope="module")
def arm_discrete(params, modes0):
    """The 20-state closed loop v_n -> tip_accel, ZOH-discretised at 1 kHz."""
    sys = closed_loop(params, 0.0, KP, modes=modes0)
    i, o = sys.input_labels.index("v_n"), sys.output_labels.index("tip_accel")
    a, b = zoh_discretise(sys.A, sys.B[:, [i]], DT)
    return a, b, sys.C[[o], :], sys.D[[o]][:, [i]]


def test_zoh_matches_cont2discrete(params, modes0):
    sys = closed_loop(params, 0.0, KP, modes=modes0)
    a, b = zoh_discretise(sys.A, sys.B, DT)
    ref = signal.cont2discrete((sys.A, sys.B, sys.C, sys.D), DT, method="zoh")
    # two expm evaluations of the same matrix: rounding only
    np.testing.assert_allclose(a, ref[0], rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(b, ref[1], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(("freq_hz", "zeta"), [(1.0, 0.01), (4.5, 0.0), (20.0, 0.2)],
                         ids=["1Hz-lightly-damped", "4.5Hz-undamped", "20Hz-damped"])
def test_single_mode_step_response_is_exact(freq_hz, zeta):
    """q'' + 2 zeta w q' + w^2 q = g u, unit step: the closed form at every sample."""
    w, g = 2 * np.pi * freq_hz, 3.0
    a_c = np.array([[0.0, 1.0], [-w**2, -2 * zeta * w]])
    a, b = zoh_discretise(a_c, np.array([[0.0], [g]]), DT)
    n = 20_000
    y = DiscreteSimulator(a, b, [[1.0, 0.0]], [[0.0]]).run(np.ones(n))[0]
    t = np.arange(n) * DT
    wd = w * math.sqrt(1 - zeta**2)
    exact = g / w**2 * (1 - np.exp(-zeta * w * t)
                        * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)))
    # a step is piecewise constant, so the ZOH model is exact; 1e-9 of the peak allows
    # for the 20 000-step accumulation of rounding in expm and the recursion
    assert np.max(np.abs(y - exact)) < 1e-9 * np.max(np.abs(exact))


def test_single_mode_sine_response_is_exact():
    """A damped mode driven by a held sine: after the transient, the closed-form steady state.

    With u[k] = sin(W k T) held, the steady state is q[k] = Im(H(z) e^(jWkT)) with
    z = e^(jWT) and H(z) = C (z I - A_d)^-1 B_d, the exact ZOH transfer function.
    """
    w, big_w, zeta = 2 * np.pi * 2.0, 2 * np.pi * 0.7, 0.05
    a_c = np.array([[0.0, 1.0], [-w**2, -2 * zeta * w]])
    a, b = zoh_discretise(a_c, np.array([[0.0], [1.0]]), DT)
    c = np.array([[1.0, 0.0]])
    n = 200_000  # 200 s: the transient (time constant 1.6 s) has decayed by e^-125
    k = np.arange(n)
    y = DiscreteSimulator(a, b, c, [[0.0]]).run(np.sin(big_w * k * DT))[0]
    z = np.exp(1j * big_w * DT)
    h = (c @ np.linalg.solve(z * np.eye(2) - a, b))[0, 0]
    steady = np.imag(h * np.exp(1j * big_w * k * DT))
    tail = slice(n - 10_000, n)
    # 1e-9 of the amplitude: rounding of 200 000 steps, the transient is e^-125 smaller
    assert np.max(np.abs(y[tail] - steady[tail])) < 1e-9 * np.max(np.abs(steady))


def test_matches_forced_response(arm_discrete):
    a, b, c, d = arm_discrete
    u = np.random.default_rng(0).standard_normal(30_000)
    t = np.arange(u.size) * DT
    ref = control.forced_response(control.ss(a, b, c, d, DT), t, u).outputs
    y = DiscreteSimulator(a, b, c, d).run(u)[0]
    # the brief's 1e-9 relative to the largest output; measured ~1e-13
    assert np.max(np.abs(y - ref)) < 1e-9 * np.max(np.abs(ref))


@pytest.mark.parametrize("block_len", [1, 7, 256], ids=lambda m: f"M={m}")
def test_mimo_matches_recursion(block_len):
    rng = np.random.default_rng(4)
    q, _ = np.linalg.qr(rng.standard_normal((6, 6)))
    a = q @ np.diag(rng.uniform(-0.95, 0.95, 6)) @ q.T
    b, c, d = rng.standard_normal((6, 2)), rng.standard_normal((3, 6)), rng.standard_normal((3, 2))
    u = rng.standard_normal((2, 1000))
    x = np.zeros(6)
    ref = np.empty((3, 1000))
    for k in range(1000):
        ref[:, k] = c @ x + d @ u[:, k]
        x = a @ x + b @ u[:, k]
    sim = DiscreteSimulator(a, b, c, d, block_len=block_len)
    # orthogonally diagonalisable, well-conditioned: rounding only
    np.testing.assert_allclose(sim.run(u), ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    np.testing.assert_allclose(sim.state, x, rtol=0, atol=1e-12 * np.max(np.abs(x)))


@pytest.mark.parametrize("chunks", [[10_000], [1, 255, 256, 257, 9_231], [999] * 10 + [10]],
                         ids=["one-shot", "odd-chunks", "equal-chunks"])
def test_chunked_equals_one_shot(arm_discrete, chunks):
    a, b, c, d = arm_discrete
    u = np.random.default_rng(1).standard_normal(10_000)
    whole = DiscreteSimulator(a, b, c, d).run(u)[0]
    sim = DiscreteSimulator(a, b, c, d)
    edges = np.cumsum([0, *chunks])
    parts = np.concatenate([sim.run(u[s:e])[0] for s, e in itertools.pairwise(edges)])
    # different block alignment: the same sums in another order
    assert np.max(np.abs(parts - whole)) < 1e-11 * np.max(np.abs(whole))


def test_experiment_chunking_and_seed(params, modes0):
    kwargs = {"seed": 7, "modes": modes0}
    one = simulate_experiment(params, 0.0, KP, 30.0, 100.0, chunk_s=30.0, **kwargs)
    many = simulate_experiment(params, 0.0, KP, 30.0, 100.0, chunk_s=0.37, **kwargs)
    again = simulate_experiment(params, 0.0, KP, 30.0, 100.0, chunk_s=30.0, **kwargs)
    other = simulate_experiment(params, 0.0, KP, 30.0, 100.0, seed=8, modes=modes0)
    assert len(one.data) == 3000
    assert one.data.equals(again.data)
    # re-blocked sums in the recursion and the filters: rounding only
    np.testing.assert_allclose(many.data.to_numpy(), one.data.to_numpy(), rtol=0,
                               atol=1e-11 * np.max(np.abs(one.data["tip_accel_m_s2"])))
    assert not np.allclose(other.data["voltage_v"], one.data["voltage_v"])


def test_quantisation_and_progress(params, modes0):
    calls = []
    exp = simulate_experiment(params, 0.0, KP, 20.0, 100.0, seed=1, modes=modes0,
                              quantisation_lsb=0.01, chunk_s=5.0, progress=calls.append)
    steps = exp.data["tip_accel_m_s2"].to_numpy() / 0.01
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)  # multiples of the LSB
    assert calls == [0.25, 0.5, 0.75, 1.0]


def test_log_round_trip(params, modes0, tmp_path):
    exp = simulate_experiment(params, math.radians(45.0), KP, 5.0, 100.0, seed=2,
                              modes=modes0)
    path = exp.to_log(tmp_path / "sim.csv")
    log = read_log(path)
    assert log.sample_rate_hz == pytest.approx(100.0, rel=1e-9)  # times are k / 100
    for key in ("elbow_angle_deg", "sample_rate_hz", "kp_v_per_rad", "seed", "n_modes",
                "internal_rate_hz"):
        assert key in log.metadata
    assert log.metadata["seed"] == 2
    np.testing.assert_array_equal(log.tip_accel_m_s2, exp.data["tip_accel_m_s2"].to_numpy())


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"fs_hz": 300.0}, r"whole multiple"),
    ({"duration_s": -1.0}, r"duration_s = -1\.0"),
    ({"seed": -1}, r"seed = -1"),
    ({"servo_rate_hz": 500.0}, r"servo_rate_hz = 500\.0"),
    ({"accel_noise_rms": -0.1}, r"accel_noise_rms"),
], ids=["rate-not-multiple", "negative-duration", "negative-seed", "servo-rate",
        "negative-noise"])
def test_bad_requests_refused(params, modes0, kwargs, match):
    args = {"duration_s": 1.0, "fs_hz": 100.0, "seed": 0}
    args.update(kwargs)
    with pytest.raises(ModelError, match=match):
        simulate_experiment(params, 0.0, KP, modes=modes0, **args)


@pytest.mark.parametrize("theta2_deg", [0.0, 90.0], ids=lambda t: f"theta2={t:g}deg")
def test_spectrum_matches_closed_loop(params, theta2_deg):
    """H1 = csd(u, y) / welch(u) of a 600 s log against the closed-loop FRF v_n -> ẅ_P."""
    theta2 = math.radians(theta2_deg)
    exp = simulate_experiment(params, theta2, KP, 600.0, 100.0, seed=3, n_modes=10)
    u, y = exp.data["voltage_v"].to_numpy(), exp.data["tip_accel_m_s2"].to_numpy()
    freq, p_uy = signal.csd(u, y, fs=100.0, nperseg=2048)
    _, p_uu = signal.welch(u, fs=100.0, nperseg=2048)
    _, p_yy = signal.welch(y, fs=100.0, nperseg=2048)
    h1 = p_uy / p_uu
    coherence = np.abs(p_uy) ** 2 / (p_uu * p_yy)
    sys = exp.system[exp.system.output_labels.index("tip_accel"),
                     exp.system.input_labels.index("v_n")]
    sampled = control.sample_system(sys, DT, method="zoh")   # what was simulated
    h_sampled = control.frequency_response(sampled, 2 * np.pi * freq).complex
    h_cont = control.frequency_response(sys, 2 * np.pi * freq).complex
    good = coherence > 0.99
    assert good.sum() > 300  # most bins of the 0-20 Hz band and beyond are coherent
    # the brief's 5 %: random error of H1 at coherence 0.99 with 29 averages is ~2 %
    assert np.max(np.abs(h1[good] / h_sampled[good] - 1)) < 0.05
    # The continuous FRF differs from the 1 kHz ZOH one by about pi f T (the hold's
    # half-sample delay): 3.8 % at 12 Hz, so below 12 Hz the 5 % holds for it too.
    low = good & (freq < 12.0)
    assert np.max(np.abs(h1[low] / h_cont[low] - 1)) < 0.05
    # |H1| peaks within one bin of the closed-loop resonances of modes 2 and 3
    poles = closed_loop_poles(sys)
    bin_hz = freq[1]
    for f_res in poles.frequency_hz[1:3]:
        window = (freq > 0.8 * f_res) & (freq < 1.2 * f_res)
        peak = freq[window][np.argmax(np.abs(h1[window]))]
        assert abs(peak - f_res) <= bin_hz
