"""Tests of flexarm.simulate: exact ZOH simulation, DAQ stage and the virtual experiment."""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import re
import shutil
from pathlib import Path
from types import SimpleNamespace

import control
import numpy as np
import pytest
from scipy import signal

import flexarm
from flexarm import default_parameters
from flexarm.cli import build_parser, main
from flexarm.errors import ModelError, OutputError, ParameterError
from flexarm.identify.records import LogWriter, read_log
from flexarm.identify.records.header import metadata_lines
from flexarm.modes import system_modes
from flexarm.parameters import parameters_digest
from flexarm.simulate import (
    DiscreteSimulator,
    estimate_log_bytes,
    simulate_experiment,
    zoh_discretise,
)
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


@pytest.mark.parametrize(("frequency_hz", "zeta"), [(1.0, 0.01), (4.5, 0.0), (20.0, 0.2)],
                         ids=["1Hz-lightly-damped", "4.5Hz-undamped", "20Hz-damped"])
def test_single_mode_step_response_is_exact(frequency_hz, zeta):
    """q'' + 2 zeta w q' + w^2 q = g u, unit step: the closed form at every sample."""
    w, g = 2 * np.pi * frequency_hz, 3.0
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


@pytest.mark.parametrize("scan", ["numba", "numpy"])
def test_matches_forced_response(arm_discrete, scan):
    a, b, c, d = arm_discrete
    u = np.random.default_rng(0).standard_normal(30_000)
    t = np.arange(u.size) * DT
    ref = control.forced_response(control.ss(a, b, c, d, DT), t, u).outputs
    sim = DiscreteSimulator(a, b, c, d, scan=scan)
    assert sim.scan == scan
    y = sim.run(u)[0]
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


def _recursion(a, b, c, d, u, x0=None):
    """The plain recursion, sample by sample: the reference the simulator must equal."""
    x = np.zeros(a.shape[0]) if x0 is None else np.array(x0, dtype=float)
    y = np.empty((c.shape[0], u.shape[1]))
    for k in range(u.shape[1]):
        y[:, k] = c @ x + d @ u[:, k]
        x = a @ x + b @ u[:, k]
    return y, x


def test_ill_conditioned_basis_falls_back_to_the_original_coordinates():
    """A defective A (a Jordan block, no eigenvector basis) and the arm's model with the
    modal path switched off (max_condition = 0): both run with A^L and equal the recursion."""
    a = np.array([[0.95, 1.0, 0.0], [0.0, 0.95, 1.0], [0.0, 0.0, 0.95]])
    b, c, d = np.array([[0.0], [0.0], [1.0]]), np.array([[1.0, 0.0, 0.0]]), np.array([[0.5]])
    u = np.random.default_rng(5).standard_normal((1, 2_000))
    sim = DiscreteSimulator(a, b, c, d, block_len=16)
    assert sim._rates is None                     # the basis was refused
    ref, x = _recursion(a, b, c, d, u)
    y = np.concatenate([sim.run(u[:, :777])[0], sim.run(u[:, 777:])[0]])
    # rounding only (the Jordan block's transient grows to ~1e3 before it decays)
    assert np.max(np.abs(y - ref[0])) < 1e-12 * np.max(np.abs(ref))
    np.testing.assert_allclose(sim.state, x, rtol=1e-12, atol=0)


@pytest.mark.parametrize("scan", ["numba", "numpy"])
def test_modal_and_original_coordinates_agree_on_the_arm(arm_discrete, scan):
    a, b, c, d = arm_discrete
    u = np.random.default_rng(6).standard_normal(20_000)
    modal = DiscreteSimulator(a, b, c, d, scan=scan)
    dense = DiscreteSimulator(a, b, c, d, max_condition=0.0)
    assert modal._rates is not None and dense._rates is None
    ym, yd = modal.run(u)[0], dense.run(u)[0]
    # the eigenvector basis of the arm's model has condition ~5e2: its rounding, ~1e-13 per
    # step, accumulates over the record like a random walk, ~1e-13 sqrt(20 000) = 1.6e-11;
    # measured over eight input seeds and two roundings of the same modes (1e-13 apart):
    # 1.3-3.6e-12 of the largest output, 2.0e-12-1.4e-11 of the largest final state
    # (the original coordinates agree with the plain recursion to 8e-14)
    assert np.max(np.abs(ym - yd)) < 1e-11 * np.max(np.abs(yd))
    np.testing.assert_allclose(modal.state, dense.state, rtol=0,
                               atol=5e-11 * np.max(np.abs(dense.state)))


def test_initial_state_and_output_array(arm_discrete):
    a, b, c, d = arm_discrete
    x0 = np.random.default_rng(7).standard_normal(a.shape[0])
    sim = DiscreteSimulator(a, b, c, d, x0=x0)
    # the basis round trip x0 -> V^-1 x0 -> V (V^-1 x0): its error is bounded by the
    # basis's condition (459) times eps times the 20 terms of each product, 2.0e-12 of
    # |x0|; measured 3.3e-14 to 1.6e-13 over ten start vectors, 2.5e-13 with the modes
    # rounded differently (1e-13 apart)
    np.testing.assert_allclose(sim.state, x0, rtol=0, atol=1e-12 * np.max(np.abs(x0)))
    u = np.random.default_rng(8).standard_normal((1, 5_003))
    out = np.full((1, 5_003), np.nan)
    assert sim.run(u, out=out) is out
    ref, x = _recursion(a, b, c, d, u, x0)
    assert np.max(np.abs(out - ref)) < 1e-11 * np.max(np.abs(ref))
    np.testing.assert_allclose(sim.state, x, rtol=0, atol=1e-11 * np.max(np.abs(x)))
    # out may be the input itself (outputs written over the samples they came from)
    again = DiscreteSimulator(a, b, c, d, x0=x0)
    v = u.copy()
    assert again.run(v, out=v) is v
    np.testing.assert_array_equal(v, out)
    with pytest.raises(ModelError, match=r"out: expected contiguous float64 rows of shape"):
        sim.run(u, out=np.empty((1, 5_002)))
    with pytest.raises(ModelError, match=r"out: expected"):
        sim.run(u, out=np.empty((1, 10_006))[:, ::2])


def _scan_case(total: int, seed: int):
    """Rates from a fast decay (1e-5) to nearly undamped (|mu| = 1 - 1e-9), and an exact
    zero; random inputs and start; the plain recursion's states and end."""
    rng = np.random.default_rng(seed)
    mu = np.array([1e-5, 0.5 + 0.8j, (1 - 1e-9) * np.exp(0.3j), -0.9, 0.0])
    e = rng.standard_normal((total, mu.size)) + 1j * rng.standard_normal((total, mu.size))
    z0 = rng.standard_normal(mu.size) + 1j * rng.standard_normal(mu.size)
    z, ref = z0.copy(), np.empty((total, mu.size), dtype=complex)
    for k in range(total):
        ref[k] = z
        z = mu * z + e[k]
    return mu, e, z0, ref, z


@pytest.mark.parametrize("total", [0, 1, 15, 16, 17, 31, 32, 33, 255, 256, 257, 4_099])
@pytest.mark.parametrize("step", [2, 4, 16])
def test_first_order_scan_equals_the_recursion(total, step):
    """All columns at once, superblocks of ``step`` nested to any depth, ragged ends."""
    from flexarm.simulate.engine import _first_order_scan

    mu, e, z0, ref, z = _scan_case(total, total + 100 * step)
    out = np.full_like(ref, np.nan)
    end = _first_order_scan(mu, e, z0, out, step=step)
    # the same sums regrouped: rounding, relative to the largest state (about sqrt(N) here)
    scale = max(1.0, np.max(np.abs(ref)) if total else 1.0)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-13 * scale * max(1, total) ** 0.5)
    np.testing.assert_allclose(end, z, rtol=0, atol=1e-13 * scale * max(1, total) ** 0.5)


@pytest.mark.parametrize("total", [0, 1, 17, 4_099])
def test_compiled_scan_equals_the_recursion(total):
    """The numba loop (numba is in the test extras: the test fails rather than skips
    without it), against the Python recursion."""
    from flexarm.simulate.engine import _compiled_scan

    scan = _compiled_scan()
    assert scan is not None, "numba is part of the test extras"
    mu, e, z0, ref, z = _scan_case(total, total)
    start = z0.copy()
    out = np.full_like(ref, np.nan)
    end = scan(mu, e, z0, out)
    # the same operations in the same order; the compiled complex product may fuse its
    # multiply-adds: rounding of one step, relative to the largest state
    scale = max(1.0, np.max(np.abs(ref)) if total else 1.0)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-14 * scale * max(1, total) ** 0.5)
    np.testing.assert_allclose(end, z, rtol=0, atol=1e-14 * scale * max(1, total) ** 0.5)
    np.testing.assert_array_equal(z0, start)                # the start is not modified


def test_compiled_scan_without_a_writable_cache(monkeypatch):
    """numba refuses ``cache=True`` where it can write no cache (a read-only install and
    home): the loop is then compiled in memory instead of failing."""
    import numba

    from flexarm.simulate.engine import _compiled_scan

    real = numba.njit

    def no_cache(*args, cache=False, **kwargs):
        if cache:
            raise RuntimeError("cannot cache function '_scan_loop': no locator available")
        return real(*args, **kwargs)

    monkeypatch.setattr(numba, "njit", no_cache)
    _compiled_scan.cache_clear()
    try:
        scan = _compiled_scan()
        mu, e, z0, ref, z = _scan_case(50, 3)
        out = np.empty_like(ref)
        np.testing.assert_allclose(scan(mu, e, z0, out), z, rtol=1e-13)
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))
    finally:
        _compiled_scan.cache_clear()        # the next user compiles (or loads) the cached one


def test_scan_choice_refusals(arm_discrete, monkeypatch):
    a, b, c, d = arm_discrete
    assert DiscreteSimulator(a, b, c, d).scan == "numpy"                  # the default
    with pytest.raises(ModelError, match=r"scan = 'fast': must be 'numpy' or 'numba'"):
        DiscreteSimulator(a, b, c, d, scan="fast")
    monkeypatch.setattr("flexarm.simulate.engine._compiled_scan", lambda: None)   # numba missing
    with pytest.raises(ModelError, match=r"needs numba: pip install numba \(or the extra: "
                                         r"pip install '\.\[fast\]'"):
        DiscreteSimulator(a, b, c, d, scan="numba")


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
    one = simulate_experiment(params, 0.0, kp=KP, duration_s=30.0, sample_rate_hz=100.0,
                              chunk_s=30.0, **kwargs)
    many = simulate_experiment(params, 0.0, kp=KP, duration_s=30.0, sample_rate_hz=100.0,
                               chunk_s=0.37, **kwargs)
    again = simulate_experiment(params, 0.0, kp=KP, duration_s=30.0, sample_rate_hz=100.0,
                                chunk_s=30.0, **kwargs)
    other = simulate_experiment(params, 0.0, kp=KP, duration_s=30.0, sample_rate_hz=100.0, seed=8,
                                modes=modes0)
    assert len(one.data) == 3000
    assert one.data.equals(again.data)
    # re-blocked sums in the recursion and the filters: rounding only
    np.testing.assert_allclose(many.data.to_numpy(), one.data.to_numpy(), rtol=0,
                               atol=1e-11 * np.max(np.abs(one.data["tip_accel_m_s2"])))
    assert not np.allclose(other.data["voltage_v"], one.data["voltage_v"])


def test_quantisation_and_progress(params, modes0):
    calls = []
    exp = simulate_experiment(params, 0.0, kp=KP, duration_s=20.0, sample_rate_hz=100.0, seed=1,
                              modes=modes0,
                              quantisation_lsb=0.01, chunk_s=5.0, progress=calls.append)
    steps = exp.data["tip_accel_m_s2"].to_numpy() / 0.01
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)  # multiples of the LSB
    assert calls == [0.25, 0.5, 0.75, 1.0]


def test_log_round_trip(params, modes0, tmp_path):
    exp = simulate_experiment(params, math.radians(45.0), kp=KP, duration_s=5.0,
                              sample_rate_hz=100.0, seed=2,
                              modes=modes0)
    path = exp.to_log(tmp_path / "sim.csv")
    log = read_log(path)
    assert log.sample_rate_hz == pytest.approx(100.0, rel=1e-9)  # times are k / 100
    for key in ("elbow_angle_deg", "sample_rate_hz", "kp_v_per_rad", "seed", "n_modes",
                "internal_rate_hz"):
        assert key in log.metadata
    assert log.metadata["seed"] == 2
    np.testing.assert_array_equal(log.tip_accel_m_s2, exp.data["tip_accel_m_s2"].to_numpy())


# A bad argument value is a ParameterError; valid values that do not fit together (rates
# that are not whole multiples, a servo rate other than the internal rate) a ModelError.
@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"sample_rate_hz": 300.0}, ModelError, r"whole multiple"),
    ({"duration_s": -1.0}, ParameterError, r"duration_s = -1\.0"),
    ({"seed": -1}, ParameterError, r"seed = -1"),
    ({"servo_rate_hz": 500.0}, ModelError, r"servo_rate_hz = 500\.0"),
    ({"accel_noise_rms": -0.1}, ParameterError, r"accel_noise_rms"),
    ({"sample_rate_hz": True}, ParameterError, r"sample_rate_hz = True: not a number"),
], ids=["rate-not-multiple", "negative-duration", "negative-seed", "servo-rate",
        "negative-noise", "bool-rate"])
def test_bad_requests_refused(params, modes0, kwargs, error, match):
    args = {"duration_s": 1.0, "sample_rate_hz": 100.0, "seed": 0}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        simulate_experiment(params, 0.0, kp=KP, modes=modes0, **args)


@pytest.mark.parametrize("theta2_deg", [0.0, 90.0], ids=lambda t: f"theta2={t:g}deg")
def test_spectrum_matches_closed_loop(params, theta2_deg):
    """H1 = csd(u, y) / welch(u) of a 600 s log against the closed-loop FRF v_n -> ẅ_P."""
    theta2 = math.radians(theta2_deg)
    exp = simulate_experiment(params, theta2, kp=KP, duration_s=600.0, sample_rate_hz=100.0,
                              seed=3, n_modes=10)
    u, y = exp.data["voltage_v"].to_numpy(), exp.data["tip_accel_m_s2"].to_numpy()
    frequency_hz, p_uy = signal.csd(u, y, fs=100.0, nperseg=2048)
    _, p_uu = signal.welch(u, fs=100.0, nperseg=2048)
    _, p_yy = signal.welch(y, fs=100.0, nperseg=2048)
    h1 = p_uy / p_uu
    coherence = np.abs(p_uy) ** 2 / (p_uu * p_yy)
    sys = exp.system[exp.system.output_labels.index("tip_accel"),
                     exp.system.input_labels.index("v_n")]
    sampled = control.sample_system(sys, DT, method="zoh")   # what was simulated
    h_sampled = control.frequency_response(sampled, 2 * np.pi * frequency_hz).complex
    h_cont = control.frequency_response(sys, 2 * np.pi * frequency_hz).complex
    good = coherence > 0.99
    assert good.sum() > 300  # most bins of the 0-20 Hz band and beyond are coherent
    # the brief's 5 %: random error of H1 at coherence 0.99 with 29 averages is ~2 %
    assert np.max(np.abs(h1[good] / h_sampled[good] - 1)) < 0.05
    # The continuous FRF differs from the 1 kHz ZOH one by about pi f T (the hold's
    # half-sample delay): 3.8 % at 12 Hz, so below 12 Hz the 5 % holds for it too.
    low = good & (frequency_hz < 12.0)
    assert np.max(np.abs(h1[low] / h_cont[low] - 1)) < 0.05
    # |H1| peaks within one bin of the closed-loop resonances of modes 2 and 3
    poles = closed_loop_poles(sys)
    bin_hz = frequency_hz[1]
    for f_res in poles.frequency_hz[1:3]:
        window = (frequency_hz > 0.8 * f_res) & (frequency_hz < 1.2 * f_res)
        peak = frequency_hz[window][np.argmax(np.abs(h1[window]))]
        assert abs(peak - f_res) <= bin_hz


# ---------------------------------------------------------------------------------------------
# Streaming to a log, the header, and refusals made before anything is simulated
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("pieces", [[1, 999, 4000], [7] * 100 + [4300], [5000]],
                         ids=["uneven", "many-small", "one"])
def test_normal_draws_in_pieces_equal_one_draw(pieces):
    """The premise of drawing the sensor noise chunk by chunk: numpy's Generator draws
    standard normals without carrying state between calls (no cached second value)."""
    whole = np.random.default_rng(11).standard_normal(5000)
    rng = np.random.default_rng(11)
    parts = np.concatenate([rng.standard_normal(n) for n in pieces])
    np.testing.assert_array_equal(parts, whole)


@pytest.mark.parametrize("extra", [{}, {"quantisation_lsb": 1e-3, "accel_noise_rms": 0.02}],
                         ids=["default-daq", "quantised-noisy"])
def test_streamed_log_is_byte_identical_to_in_memory(params, modes0, tmp_path, extra):
    args = (params, math.radians(30.0))
    kwargs = {"kp": KP, "duration_s": 25.0, "sample_rate_hz": 100.0, "seed": 5,
              "modes": modes0, "chunk_s": 3.7, **extra}     # 7 chunks, last short
    streamed = simulate_experiment(*args, **kwargs, out=tmp_path / "streamed.csv")
    in_memory = simulate_experiment(*args, **kwargs).to_log(tmp_path / "in_memory.csv")
    assert (tmp_path / "streamed.csv").read_bytes() == in_memory.read_bytes()
    assert streamed.n_samples == 2500 and streamed.duration_s == 25.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in_memory.csv", "streamed.csv"]


def test_simulate_experiment_returns_one_type_whatever_out(params, modes0, tmp_path):
    """In memory or streamed, an Experiment: the streamed one has a path and no data, and
    its methods read the file back to the numbers of the one held in memory."""
    from flexarm.simulate import Experiment

    args = (params, math.radians(45.0))
    kwargs = {"kp": KP, "duration_s": 12.0, "sample_rate_hz": 100.0, "seed": 3, "modes": modes0}
    held = simulate_experiment(*args, **kwargs)
    written = simulate_experiment(*args, **kwargs, out=tmp_path / "w.csv")
    assert type(held) is Experiment and type(written) is Experiment
    assert held.path is None and held.n_samples == 1200 and held.duration_s == 12.0
    assert written.data is None and written.path == tmp_path / "w.csv"
    assert written.n_samples == 1200 and written.duration_s == 12.0
    assert written.metadata == held.metadata
    assert written.to_dataframe().equals(held.to_dataframe())
    assert written.as_log().data.equals(held.as_log().data)
    copy = written.to_log(tmp_path / "copy.csv")
    assert copy.read_bytes() == (tmp_path / "w.csv").read_bytes()
    with pytest.raises(ParameterError, match="give its data or the path"):
        Experiment(data=None)


def test_experiment_plot_draws_the_record_on_its_own_figure(params, modes0):
    """plot() draws the logged acceleration and voltage (their samples, not a copy of
    something else) on a new Figure, or on the axes given, never on pyplot's."""
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    experiment = simulate_experiment(params, 0.0, kp=KP, duration_s=5.0, sample_rate_hz=100.0,
                                     seed=2, modes=modes0)
    before = plt.get_fignums()
    ax = experiment.plot()
    assert isinstance(ax, Axes) and plt.get_fignums() == before
    (accel,) = ax.get_lines()
    np.testing.assert_array_equal(accel.get_ydata(), experiment.data["tip_accel_m_s2"])
    twin = next(a for a in ax.figure.axes if a is not ax)
    (volts,) = twin.get_lines()
    np.testing.assert_array_equal(volts.get_ydata(), experiment.data["voltage_v"])
    # the acceleration in the lower half of its scale, the voltage in the upper half
    low, high = ax.get_ylim()
    assert accel.get_ydata().max() < low + 0.5 * (high - low)
    low, high = twin.get_ylim()
    assert volts.get_ydata().min() > low + 0.5 * (high - low)
    mine = Figure().subplots()
    assert experiment.plot(ax=mine) is mine


def test_stream_writes_each_chunk_as_it_is_made(params, modes0, tmp_path, monkeypatch):
    """The file grows chunk by chunk: when a chunk is written, the ones before it are on disk
    already (not held back in memory)."""
    sizes, rows = [], []
    original = LogWriter.write

    def spy(self, time_s, voltage_v, tip_accel_m_s2):
        self._handle.flush()
        sizes.append(os.fstat(self._handle.fileno()).st_size)
        rows.append(len(time_s))
        original(self, time_s, voltage_v, tip_accel_m_s2)

    monkeypatch.setattr(LogWriter, "write", spy)
    calls = []
    simulate_experiment(params, 0.0, kp=KP, duration_s=20.0, sample_rate_hz=100.0, seed=1,
                        modes=modes0,
                    chunk_s=5.0, progress=calls.append, out=tmp_path / "log.csv")
    assert rows == [500] * 4
    assert all(later > earlier for earlier, later in itertools.pairwise(sizes))
    assert calls == [0.25, 0.5, 0.75, 1.0]


def test_header_says_how_the_log_was_made(params, tmp_path):
    path = simulate_experiment(params, math.radians(30.0), kp=7.5, duration_s=2.0,
                               sample_rate_hz=100.0,
                           seed=9, n_modes=4, damping_ratio=0.01, out=tmp_path / "log.csv").path
    lines = path.read_text(encoding="utf-8").splitlines()
    # degrees(radians(30)) is 29.999999999999996; the header shows the angle for display
    assert "# elbow_angle_deg: 30" in lines
    meta = read_log(path).metadata
    assert meta["n_modes"] == 4
    assert meta["kp_v_per_rad"] == 7.5
    assert meta["seed"] == 9
    assert meta["damping_ratio"] == 0.01
    assert meta["internal_rate_hz"] == 1000.0
    assert meta["servo_rate_hz"] == "continuous"
    assert meta["anti_alias"] == "butterworth order 8 at 40 Hz"     # 0.4 x 100 Hz
    assert meta["params_sha256"] == parameters_digest(params)
    assert meta["params_sha256"] != parameters_digest(params.replace(link2__tip_mass=0.3))
    assert meta["flexarm_version"] == flexarm.__version__
    assert meta["band_hz"] == "0:20"


@pytest.mark.parametrize(("theta2", "given", "line"), [
    (math.radians(30.0), None, "# elbow_angle_deg: 30"),
    (math.radians(-12.5), None, "# elbow_angle_deg: -12.5"),
    (math.radians(1 / 3), None, "# elbow_angle_deg: 0.333333333333"),      # 12 digits
    (math.radians(1 / 3), 1 / 3, "# elbow_angle_deg: 0.3333333333333333"),  # as given
], ids=["30deg", "negative", "rounded-12-digits", "given-degrees"])
def test_header_angle_for_display(params, modes0, theta2, given, line):
    exp = simulate_experiment(params, theta2, kp=KP, duration_s=0.1, sample_rate_hz=100.0,
                              modes=modes0,
                              theta2_deg=given)
    assert line + "\n" in metadata_lines(exp.metadata, Path("x"))


def test_given_degrees_must_be_theta2(params, modes0):
    with pytest.raises(ModelError, match=r"theta2_deg = 31\.0 is not theta2"):
        simulate_experiment(params, math.radians(30.0), kp=KP, duration_s=0.1,
                            sample_rate_hz=100.0, modes=modes0,
                            theta2_deg=31.0)


def test_log_that_does_not_fit_on_the_disk_is_refused(params, tmp_path, monkeypatch):
    free = 50_000
    monkeypatch.setattr(shutil, "disk_usage", lambda _: SimpleNamespace(
        total=10**9, used=10**9 - free, free=free))
    target = tmp_path / "sub" / "log.csv"
    # 10 s at 100 Hz: 1000 rows of at least 40 bytes (three numbers of ~12-20 digits), so
    # more than 50 kB however the estimate is made
    with pytest.raises(OutputError, match=r"log\.csv: the log would take about .* \(1000 rows "
                                          r"of ~\d+ bytes\) but .* has 48\.8 KiB free"):
        simulate_experiment(params, 0.0, kp=KP, duration_s=10.0, sample_rate_hz=100.0, out=target)
    assert list(tmp_path.iterdir()) == []          # refused before any folder or file


def test_size_estimate_is_on_the_high_side(params, modes0, tmp_path):
    path = simulate_experiment(params, 0.0, kp=KP, duration_s=60.0, sample_rate_hz=100.0,
                           modes=modes0, accel_noise_rms=0.0, out=tmp_path / "log.csv").path
    actual = path.stat().st_size
    estimate = estimate_log_bytes(6000, 100.0)
    # above the real size, but not absurdly: within 1.5x (the margin of 22 bytes a value)
    assert actual < estimate < 1.5 * actual


@pytest.mark.parametrize(("duration_s", "match"), [
    (1e300, r"2\^53 internal samples"),
    (1e9, r"need about 4\.\d+ TiB in memory"),       # 1e11 samples x 48 bytes
], ids=["overflow", "larger-than-memory"])
def test_absurd_in_memory_requests_refused_up_front(params, duration_s, match):
    with pytest.raises(ModelError, match=match):
        simulate_experiment(params, 0.0, kp=KP, duration_s=duration_s, sample_rate_hz=100.0)


def test_absurd_streamed_request_refused(params, tmp_path):
    with pytest.raises(ModelError, match=r"1e\+302 samples"):
        simulate_experiment(params, 0.0, kp=KP, duration_s=1e300, sample_rate_hz=100.0,
                            out=tmp_path / "log.csv")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# flexarm simulate
# ---------------------------------------------------------------------------------------------

_SIM = ["simulate", "--theta2", "30", "--duration", "2", "--seed", "3", "--n-modes", "3"]


def _exit_status(argv):
    try:
        return main(argv)
    except SystemExit as exc:   # argparse refusals
        return exc.code


def test_cli_band_lo_hi_and_default_accepted(tmp_path):
    assert main([*_SIM, "--band", "0:20", "--out", str(tmp_path / "a.csv")]) == 0
    assert main([*_SIM, "--out", str(tmp_path / "b.csv")]) == 0
    # the documented default 0:20 is the default: the same log byte for byte
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert main([*_SIM, "--band", "2:15", "--out", str(tmp_path / "c.csv")]) == 0
    assert read_log(tmp_path / "c.csv").metadata["band_hz"] == "2:15"


@pytest.mark.parametrize(("band", "hint"), [
    (["0", "20"], r"'0': a band is one argument LO:HI .*use --band 0:HI, e\.g\. --band 0:20"),
    (["5", "30"], r"use --band 5:HI"),
    (["20:5"], r"'20:5': expected 0 <= LO < HI"),
    (["x"], r"'x': expected a band LO:HI in Hz, e\.g\. --band 0:20"),
], ids=["old-form-default", "old-form", "empty-band", "text"])
def test_cli_band_refusals_name_the_syntax(tmp_path, capsys, band, hint):
    status = _exit_status([*_SIM, "--band", *band, "--out", str(tmp_path / "log.csv")])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1 and err.startswith("flexarm simulate: error:")
    assert re.search(hint, err), err
    assert list(tmp_path.iterdir()) == []


def test_cli_json_summary(tmp_path, capsys):
    out = tmp_path / "log.csv"
    assert main([*_SIM, "--format", "json", "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["path"] == str(out)
    assert summary["samples"] == 200 and summary["duration_s"] == 2.0    # 2 s at 100 Hz
    assert summary["header"]["elbow_angle_deg"] == 30
    assert summary["header"]["n_modes"] == 3
    assert summary["header"] == read_log(out).metadata


def test_cli_header_keeps_the_degrees_given(tmp_path):
    out = tmp_path / "log.csv"
    assert main([*_SIM[:2], "12.3456789012345", *_SIM[3:], "--out", str(out)]) == 0
    assert "# elbow_angle_deg: 12.3456789012345\n" in out.read_text(encoding="utf-8")


def test_cli_refuses_a_log_larger_than_the_disk(tmp_path, capsys):
    """The issue's case: --duration 1e9 at 100 Hz is 1e11 rows, terabytes of CSV."""
    status = _exit_status(["simulate", "--theta2", "30", "--duration", "1e9", "--seed", "1",
                           "--out", str(tmp_path / "log.csv")])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert re.fullmatch(r"flexarm simulate: error: .*log\.csv: the log would take about "
                        r"[\d.]+ TiB \(100000000000 rows of ~\d+ bytes\) but .* free", err)
    assert list(tmp_path.iterdir()) == []


def test_cli_help_is_plain_and_points_to_the_log_format(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = capsys.readouterr().out
    assert "docs/log-format.md" in text
    assert "MODEL.md" not in text
    assert not re.search(r"``|:func:|:class:|:math:", text)       # no RST markup
    parser = build_parser()
    simulate = next(a for a in parser._actions
                    if isinstance(a, argparse._SubParsersAction)).choices["simulate"]
    unexplained = [a.option_strings for a in simulate._actions if not a.help]
    assert unexplained == []


# ---------------------------------------------------------------------------------------------
# The fast CSV writer: its bytes against the format it replaced, pandas' to_csv (numpy's
# astype(str), which is Python's repr for float64), derived here without flexarm's writer.
# ---------------------------------------------------------------------------------------------

def _reference_rows(columns) -> bytes:
    """Rows as the writer wrote them before the fast path: pandas to_csv, no float_format."""
    import io

    import pandas as pd

    buffer = io.StringIO()
    pd.DataFrame(dict(zip(("time_s", "voltage_v", "tip_accel_m_s2"), columns, strict=True))
                 ).to_csv(buffer, index=False, header=False, lineterminator="\n")
    return buffer.getvalue().encode()


def _rows_written(tmp_path, columns, **metadata) -> bytes:
    """The rows (below the header row) of a log written by write_log."""
    from flexarm.identify.records import write_log

    path = write_log(tmp_path / "log.csv", *columns, metadata=metadata or None)
    text = path.read_bytes()
    return text[text.index(b"tip_accel_m_s2\n") + len(b"tip_accel_m_s2\n"):]


_ADVERSARIAL = [0.0, -0.0, 1.0, -3.0, 100.0, 36000.0, 2.0**53, 2.0**53 + 2, 1e15, 1e16,
                -1e16, 9.999999999999998e15, 1.5e16, 1e22, 1e23, 1.7976931348623157e308,
                1e-4, 9.999999999999999e-05, 1e-5, -1e-5, 1.5e-5, 9.99e-5, 1e-5 * (1 + 2**-52),
                9.99e-6, 1e-6, 1e-7, 1e-9, 1e-10, 1.2345e-10, 1e-100, 1e-300,
                2.2250738585072014e-308, 2.225073858507201e-308, 5e-324, -5e-324, 4e-320,
                0.1, 0.2, 0.30000000000000004, 10.00001, 100.00001, 0.00010000001, 1 / 3]


def test_fast_writer_bytes_equal_pandas_for_adversarial_values(tmp_path):
    values = np.array(_ADVERSARIAL)
    columns = (values, values[::-1].copy(), -values)
    expected = _reference_rows(columns)
    # the reference is also Python's repr, value by value (the documented format)
    assert expected == "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in
                               zip(*(c.tolist() for c in columns), strict=True)).encode()
    assert _rows_written(tmp_path, columns) == expected
    import flexarm.identify.records.writer

    assert flexarm.identify.records.writer.fast_formatter()       # the fast path was the one tested


@pytest.mark.parametrize("draw", ["bit-patterns", "log-uniform"])
def test_fast_writer_bytes_equal_pandas_for_random_doubles(tmp_path, draw):
    """300 000 random doubles: every exponent (random bits) or every decade 1e-320..1e308
    with both signs; the fast path (orjson + two rewrites) must give pandas' bytes."""
    rng = np.random.default_rng(14)
    if draw == "bit-patterns":
        values = rng.integers(0, 2**64, size=400_000, dtype=np.uint64).view(np.float64)
        values = values[np.isfinite(values)][:300_000]
    else:
        values = (rng.choice([-1.0, 1.0], 300_000)
                  * 10.0 ** rng.uniform(-320, 308, 300_000))
    columns = tuple(values.reshape(3, -1))
    assert _rows_written(tmp_path, columns) == _reference_rows(columns)


def test_fast_writer_blocks_and_non_finite_fallback(tmp_path, monkeypatch):
    """Rows split into blocks of 7, one block holding NaN and inf (written by pandas: NaN as
    an empty cell, inf as 'inf'): the bytes of one pandas call."""
    import flexarm.identify.records.writer

    monkeypatch.setattr(flexarm.identify.records.writer, "_BLOCK_ROWS", 7)
    rng = np.random.default_rng(3)
    columns = [np.arange(40) / 100.0, rng.standard_normal(40), rng.standard_normal(40) * 1e-4]
    columns[1][9], columns[2][11] = np.nan, -np.inf
    assert _rows_written(tmp_path, columns) == _reference_rows(columns)


def test_fast_writer_simulated_ten_minutes_equal_pandas(params, modes0, tmp_path):
    """A simulated 10 min log at 100 Hz (60 000 rows, noisy and quantised: tiny values and
    exact multiples) is, below its header, pandas' bytes of the same record."""
    args = (params, math.radians(45.0))
    kwargs = {"kp": KP, "duration_s": 600.0, "sample_rate_hz": 100.0, "seed": 11,
              "modes": modes0, "accel_noise_rms": 1e-4, "quantisation_lsb": 1e-6}
    path = simulate_experiment(*args, **kwargs, out=tmp_path / "log.csv").path
    data = simulate_experiment(*args, **kwargs).data
    text = path.read_bytes()
    rows = text[text.index(b"tip_accel_m_s2\n") + len(b"tip_accel_m_s2\n"):]
    assert rows == _reference_rows([data[c].to_numpy() for c in data.columns])
    assert rows.count(b"\n") == 60_000
