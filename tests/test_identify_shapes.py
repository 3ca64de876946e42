"""Several channels and two inputs: the FRF matrix, common-pole mode shapes, MAC (issues 10, 12).

The virtual records are simulated at 100 Hz from the continuous closed loop discretised with a
zero-order hold (flexarm.simulate.zoh_discretise), driven by band-limited noise
(flexarm.excitation.NoiseSource) drawn at 100 Hz and held over each sample: for a held input
the discrete model is exact, so the FRF of the record is that of the ZOH-equivalent discrete
system C (e^{jwT} I - A_d)^-1 B_d + D, against which the estimate is checked.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from flexarm import default_parameters
from flexarm.compare import model_shapes_at
from flexarm.errors import IdentificationError
from flexarm.excitation import NoiseSource
from flexarm.identify import fit_mode_shapes, frf_matrix, frf_matrix_records, mac
from flexarm.modes import system_modes
from flexarm.sensors import accelerometer_rows
from flexarm.simulate import DiscreteSimulator, zoh_discretise
from flexarm.statespace import closed_loop

RATE_HZ = 100.0
DT = 1.0 / RATE_HZ
THETA2 = math.radians(45.0)
ZETA = 0.01


def _simulate(system, c, d, inputs):
    a_d, b_d = zoh_discretise(np.asarray(system.A), np.asarray(system.B), DT)
    return DiscreteSimulator(a_d, b_d, c, d, block_len=4096).run(inputs).T


def _discrete_frf(system, c, d, frequency_hz):
    """C (z I - A_d)^-1 B_d + D at z = exp(j 2 pi f T), shape (n_f, n_out, n_in)."""
    a_d, b_d = zoh_discretise(np.asarray(system.A), np.asarray(system.B), DT)
    z = np.exp(2j * np.pi * np.asarray(frequency_hz) * DT)
    eye = np.eye(a_d.shape[0])
    return np.array([c @ np.linalg.solve(zk * eye - a_d, b_d) + d for zk in z])


# ------------------------------------------------------------------ the estimator on known systems

def test_h1_phase_sign_on_a_delay():
    """y = u delayed 3 samples: H = exp(-j w 3T); the conjugate mistake flips the phase."""
    rng = np.random.default_rng(3)
    u = rng.standard_normal((20000, 1))
    y = np.roll(u, 3, axis=0)
    est = frf_matrix(u, y, RATE_HZ, nperseg=512)
    f = est.frequency_hz[1:100]
    expected = np.exp(-2j * np.pi * f * 3 * DT)
    # rtol 1e-2: the circular shift's wrap-around and the window's bias at 3 of 512 samples
    np.testing.assert_allclose(est.frf[1:100, 0, 0], expected, atol=1e-2)
    np.testing.assert_allclose(est.h2[1:100, 0, 0], expected, atol=1e-2)
    np.testing.assert_allclose(est.hv[1:100, 0, 0], expected, atol=1e-2)


def test_two_input_h1_separates_two_filters():
    """Independent inputs through two known FIR filters: H1 recovers each; coherence 1."""
    rng = np.random.default_rng(4)
    u = rng.standard_normal((40000, 2))
    b1, b2 = [1.0, 0.5], [0.2, -0.7, 0.1]
    y = (signal.lfilter(b1, 1, u[:, 0]) + signal.lfilter(b2, 1, u[:, 1]))[:, None]
    est = frf_matrix(u, y, RATE_HZ, nperseg=256)
    _, h1 = signal.freqz(b1, worN=est.frequency_hz, fs=RATE_HZ)
    _, h2 = signal.freqz(b2, worN=est.frequency_hz, fs=RATE_HZ)
    # atol 2e-2: FIR responses are exact; the residual is segment-edge leakage (~ taps/nperseg)
    np.testing.assert_allclose(est.frf[1:, 0, 0], h1[1:], atol=2e-2)
    np.testing.assert_allclose(est.frf[1:, 0, 1], h2[1:], atol=2e-2)
    assert np.min(est.coherence[1:, 0]) > 0.99
    assert est.h2 is None and est.hv is None
    # one row per bin: frequency, re/im/abs/phase of each of the 2 channels, the coherence
    frame = est.to_dataframe()
    assert frame.shape == (est.frequency_hz.size, 1 + 2 * 4 + 1)
    np.testing.assert_array_equal(frame["frf_re[y1/u2]"], est.frf[:, 0, 1].real)


def test_frf_matrix_refuses_three_inputs_and_mismatched_lengths():
    rng = np.random.default_rng(0)
    with pytest.raises(IdentificationError, match="at most 2 inputs"):
        frf_matrix(rng.standard_normal((4096, 3)), rng.standard_normal(4096), RATE_HZ)
    with pytest.raises(IdentificationError, match="u has 4096 samples, y 4000"):
        frf_matrix(rng.standard_normal(4096), rng.standard_normal(4000), RATE_HZ)
    with pytest.raises(IdentificationError, match="output 2"):
        frf_matrix(rng.standard_normal(4096),
                   np.stack([rng.standard_normal(4096), np.zeros(4096)], axis=1), RATE_HZ,
                   nperseg=256)


# ------------------------------------------------------------------ three accelerometers (issue 10)

@pytest.fixture(scope="module")
def three_sensor_record():
    params = default_parameters()
    modes = system_modes(params, THETA2, 5, shoulder_stiffness=0.0)
    system = closed_loop(params, THETA2, 8.7, damping_ratio=ZETA, modes=modes)
    positions = [(2, params.link2.length), (1, params.link1.length),
                 (1, 0.5 * params.link1.length)]
    c, d = accelerometer_rows(system, modes, positions)
    d = d[:, 1:]        # input v_n only (theta_d = 0)
    n = round(600 * RATE_HZ)
    v = NoiseSource(RATE_HZ, rms_v=1.0, band_hz=(0.0, 20.0), seed=10).draw(n)
    sys_v = system[:, 1]
    y = _simulate(sys_v, c, d, v[np.newaxis])
    return params, positions, system, v, y, c, d


def test_accelerometer_row_at_the_payload_is_the_tip_accel_output(three_sensor_record):
    """Phi q'' with the payload's w_P = w2(L2) + o_t2 w2'(L2) equals closed_loop's tip_accel."""
    params, _, system, *_ = three_sensor_record
    modes = system_modes(params, THETA2, 5, shoulder_stiffness=0.0)
    c_tip, _ = accelerometer_rows(system, modes, [(2, params.link2.length)])
    tip = list(system.output_labels).index("tip_accel")
    n = modes.omega.size
    offset = params.link2.tip_offset
    slope = np.array([float(modes.shape(i, 2, params.link2.length, 1)) for i in range(n)])
    rate = [list(system.state_labels).index(f"arm_q{i}_dot") for i in range(1, n + 1)]
    c_payload = c_tip + offset * slope @ np.asarray(system.A)[rate]
    np.testing.assert_allclose(c_payload[0], np.asarray(system.C)[tip], rtol=1e-8, atol=1e-8)


def test_three_accelerometers_mode_shapes_mac(three_sensor_record):
    params, positions, _, v, y, *_ = three_sensor_record
    est = frf_matrix(v, y, RATE_HZ, resolution_hz=0.0122)
    model = model_shapes_at(params, THETA2, positions, kp=8.7, damping_ratio=ZETA)
    fit = fit_mode_shapes(est, bands=[(0.1, 0.3), (0.3, 1.5), (2.0, 7.0)])
    print("identified", fit.frequency_hz, "model", model.frequency_hz)
    for k in range(3):
        j = int(np.argmin(np.abs(fit.frequency_hz - model.frequency_hz[k])))
        value = float(mac(fit.mode_shape[j], model.mode_shape[k]))
        print(f"mode {k + 1}: {fit.frequency_hz[j]:.4f} Hz vs {model.frequency_hz[k]:.4f} Hz, "
              f"MAC {value:.6f}")
        assert value >= 0.99


# ----------------------------------------------------------- both joints excited at once (issue 12)

def test_two_input_h1_matches_the_two_servo_closed_loop():
    """Independent noise on v1 and v2 of the two-servo loop (K_P 8.7, 43.9 V/rad): the 2-input
    H1 of the record is the closed loop's 1x2 FRF matrix (tip acceleration / v1, v2).

    The record is the ZOH-held input through the exact discrete model, so the reference is
    C (e^{jwT} I - A_d)^-1 B_d + D. Tolerance 5 % (the issue's) where the multiple coherence
    exceeds 0.99. The error is measured against the size of the FRF row (both inputs'
    elements together): H1's random error is set by the residual spectrum over the input
    spectra, the same for both elements of a row, so an element near its own antiresonance
    (where it is a small part of the row) is judged on the scale of the row, not on its own.
    """
    from flexarm import paper
    from flexarm.statespace import closed_loop_poles

    params = default_parameters()
    system = closed_loop(params, THETA2, (paper.SHOULDER_KP_V_PER_RAD, paper.ELBOW_KP_V_PER_RAD),
                         n_modes=6, damping_ratio=ZETA)
    out = system.output_labels.index("tip_accel")
    ins = [system.input_labels.index(name) for name in ("v1", "v2")]
    a = np.asarray(system.A)
    b = np.asarray(system.B)[:, ins]
    c = np.asarray(system.C)[[out], :]
    d = np.asarray(system.D)[[out]][:, ins]
    seeds = np.random.SeedSequence(12).spawn(2)
    n = int(600 * RATE_HZ)
    u = np.column_stack([NoiseSource(RATE_HZ, rms_v=1.0, band_hz=(0.0, 20.0), seed=s).draw(n)
                         for s in seeds])
    a_d, b_d = zoh_discretise(a, b, DT)
    y = DiscreteSimulator(a_d, b_d, c, d, block_len=4096).run(u.T).T
    est = frf_matrix(u, y, RATE_HZ, resolution_hz=0.049)
    z = np.exp(2j * np.pi * est.frequency_hz * DT)
    eye = np.eye(a_d.shape[0])
    ref = np.array([c @ np.linalg.solve(zk * eye - a_d, b_d) + d for zk in z])
    good = (est.coherence[:, 0] > 0.99) & (est.frequency_hz > 0)
    assert good.sum() > 100, good.sum()
    row = np.linalg.norm(ref[good], axis=-1, keepdims=True)
    err = np.abs(est.frf[good] - ref[good]) / row
    assert err.max() < 0.05, err.max()  # measured 2.8 % worst over 845 bins, 57 averages
    # each input's resonance peaks are the closed loop's lightly damped modes (maxima of
    # |H| / omega^2, the displacement-like FRF, as the peak picker reads accelerance)
    poles = closed_loop_poles(system)
    light = poles.frequency_hz[(poles.damping_ratio < 0.1) & (poles.frequency_hz > 0.1)
                               & (poles.frequency_hz < 6.0)]
    bin_hz = est.frequency_hz[1] - est.frequency_hz[0]
    for j in range(2):
        f_all = est.frequency_hz
        mag = np.abs(est.frf[:, 0, j]) / np.maximum(2 * np.pi * f_all, 1e-9) ** 2
        inside = (f_all > 0.1) & (f_all < 6.0)
        peaks, _ = signal.find_peaks(np.where(inside, np.log(mag), -np.inf), prominence=0.5)
        found = est.frequency_hz[peaks]
        for f in light:
            assert np.min(np.abs(found - f)) <= 2 * bin_hz, (j, f, found)


def test_records_of_unequal_length_average_to_the_known_system():
    """Two independent inputs through a known FIR matrix, records of 3 and 9 segments' worth:
    averaged, H1 is the system's response within the segments' leakage, the coherence 1 and
    n_averages the segments' total; each record's spectra weigh by its segments."""
    rng = np.random.default_rng(11)
    taps = np.array([[[1.0, 0.5], [-0.3, 0.2]], [[0.0, 2.0], [0.7, -0.1]]])  # (out, in, lag)

    def record(n):
        u = rng.standard_normal((n, 2))
        y = np.stack([sum(signal.lfilter(taps[o, i], [1.0], u[:, i]) for i in range(2))
                      for o in range(2)], axis=1)
        return frf_matrix(u, y, 100.0, nperseg=256)

    short, long = record(512), record(1280)
    both = frf_matrix_records([short, long])
    assert both.n_averages == short.n_averages + long.n_averages == 3 + 9
    z = np.exp(-2j * np.pi * both.frequency_hz / 100.0)
    truth = taps[:, :, 0][None] + taps[:, :, 1][None] * z[:, None, None]
    # a 2-tap FIR inside 256-sample Hann segments: the bias is the segments' edge leakage
    # and the few averages; measured 0.025 averaged (the 3-segment record alone: 0.16)
    np.testing.assert_allclose(both.frf[1:], truth[1:], rtol=0, atol=3e-2)
    assert np.all(both.coherence[1:] > 0.999)
    def input_spectra(e):  # of the channels in their units (the FRF keeps normalised ones)
        return e.guu * (e.input_scale[:, None] * e.input_scale[None, :])

    weighted = (3 * input_spectra(short) + 9 * input_spectra(long)) / 12
    np.testing.assert_allclose(input_spectra(both), weighted, rtol=1e-12)
    with pytest.raises(IdentificationError, match=r"record 2: FRF matrix .* other bins"):
        frf_matrix_records([short, frf_matrix(rng.standard_normal((1024, 2)),
                                              rng.standard_normal((1024, 2)), 100.0,
                                              nperseg=128)])
    with pytest.raises(IdentificationError, match="no FRF matrix"):
        frf_matrix_records([])
