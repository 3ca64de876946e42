"""The virtual experiment with both joints servo-driven (issue 12): v1, v2 excited by
independent noise streams, both voltage channels logged."""

from __future__ import annotations

import hashlib
import math

import control
import numpy as np
import pytest
from scipy import signal

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.errors import LogFormatError, ParameterError
from flexarm.excitation import NoiseSource
from flexarm.identify.records import TWO_INPUT_COLUMNS, read_log, write_log
from flexarm.modes import system_modes
from flexarm.simulate import simulate_experiment
from flexarm.statespace import closed_loop

THETA2 = math.radians(30.0)
KP1, KP2 = 8.7, 43.9
SAMPLE_RATE_HZ, BAND_HZ = 100.0, 20.0       # the defaults: 100 Hz logging, noise 0..20 Hz


@pytest.fixture(scope="module")
def params():
    return default_parameters()


@pytest.fixture(scope="module")
def modes(params):
    """Four modes with both joints free (the two rigid-body modes and two flexible ones),
    computed once for every simulation of this module."""
    return system_modes(params, THETA2, 4, shoulder_stiffness=0.0, elbow_stiffness=0.0)


def _run(params, modes, excite, duration_s=300.0, seed=3, **extra):
    return simulate_experiment(params, THETA2, kp=KP1, duration_s=duration_s, seed=seed,
                               modes=modes,
                               kp2=KP2, excite=excite, **extra).data


@pytest.fixture(scope="module")
def records(params, modes):
    """300 s records (N = 30 000 samples) without sensor noise, one per ``excite``."""
    return {excite: _run(params, modes, excite, accel_noise_rms=0.0)
            for excite in ("shoulder", "elbow", "both")}


# Statistics of independent band-limited noise. Bartlett: the sample correlation of two
# independent stationary sequences has variance (1/N) sum_k rho1(k) rho2(k); for two equal
# spectra flat on [0, B] at the rate f_s, sum_k rho(k)^2 = f_s / (2 B) (Parseval), so
# sigma_r = sqrt(f_s / (2 B N)). The RMS estimate of one channel has relative standard
# deviation sqrt(sum rho^2 / (2 N)) = sqrt(f_s / (4 B N)). The Butterworth-shaped spectrum
# is not flat: its measured sum_k rho^2 is 2.33 (< 2.5), so these sigmas are on the high side.
# Bounds at 4.5 sigma: a false alarm once in 1.5e5 runs.
def _sigma_correlation(n: int) -> float:
    return math.sqrt(SAMPLE_RATE_HZ / (2 * BAND_HZ * n))


def _sigma_rms(n: int) -> float:
    return math.sqrt(SAMPLE_RATE_HZ / (4 * BAND_HZ * n))


def test_two_input_channels_are_uncorrelated_with_the_rms_asked(records):
    data = records["both"]
    assert list(data.columns) == list(TWO_INPUT_COLUMNS)
    v1, v2 = data["voltage_v"].to_numpy(), data["voltage2_v"].to_numpy()
    n = v1.size
    assert n == 30_000
    bound = 4.5 * _sigma_correlation(n)                       # 0.041 for N = 30 000
    assert abs(np.corrcoef(v1, v2)[0, 1]) < bound
    for v in (v1, v2):                                        # 1 V asked (the default)
        assert abs(math.sqrt(np.mean(v**2)) - 1.0) < 4.5 * _sigma_rms(n)     # 2.9 %


def test_correlation_bound_holds_over_seeds(params, modes):
    """The bound is not met by luck: over 8 seeds the correlations' spread is that of the
    derivation (their RMS over sigma_r is sqrt(chi-square_8 / 8) times 0.97, the measured
    spectrum's factor: outside [0.4, 2.0] with probability below 1 %), and none exceeds
    the bound."""
    rs = []
    for seed in range(8):
        data = _run(params, modes, "both", duration_s=100.0, seed=seed, accel_noise_rms=0.0)
        rs.append(np.corrcoef(data["voltage_v"], data["voltage2_v"])[0, 1])
    sigma = _sigma_correlation(len(data))
    assert max(abs(r) for r in rs) < 4.5 * sigma
    assert 0.4 * sigma < math.sqrt(np.mean(np.square(rs))) < 2.0 * sigma


def test_an_unexcited_input_is_zero_and_the_streams_are_shared(records):
    both, shoulder, elbow = records["both"], records["shoulder"], records["elbow"]
    assert not shoulder["voltage2_v"].any() and not elbow["voltage_v"].any()
    # The same seed gives the same stream on each input whether the other is excited or not.
    assert np.array_equal(both["voltage_v"], shoulder["voltage_v"])
    assert np.array_equal(both["voltage2_v"], elbow["voltage2_v"])


def test_tip_acceleration_is_the_superposition_of_the_single_inputs(records):
    """The loop, the anti-alias filter and the decimation are linear: the record excited on
    both inputs is the sum of the two single-input records with the same streams. Measured
    3.7e-14 of the RMS (rounding in the FFT convolution); 1e-12 allows for other machines."""
    both = records["both"]["tip_accel_m_s2"].to_numpy()
    parts = (records["shoulder"]["tip_accel_m_s2"].to_numpy()
             + records["elbow"]["tip_accel_m_s2"].to_numpy())
    rms = math.sqrt(np.mean(both**2))
    assert np.max(np.abs(both - parts)) < 1e-12 * rms


def test_elbow_input_matches_python_control(params, modes):
    """The elbow-excited record rebuilt independently: the v2 stream (the seed's third child),
    python-control's ZOH discretisation and forced response of the two-servo loop from v2 to
    the tip acceleration, scipy's anti-alias filter and every 10th sample. Agreement to
    1e-9 of the RMS (measured 3.6e-14; the two simulators round differently)."""
    seed, duration_s, internal_hz = 5, 20.0, 1000.0
    data = simulate_experiment(params, THETA2, kp=KP1, duration_s=duration_s, seed=seed,
                               modes=modes,
                               kp2=KP2, excite="elbow", accel_noise_rms=0.0).data
    n_int = int(duration_s * internal_hz)
    v2 = NoiseSource(internal_hz, rms_v=1.0, band_hz=(0.0, BAND_HZ),
                     seed=np.random.SeedSequence(seed).spawn(3)[2]).draw(n_int)
    loop = closed_loop(params, THETA2, (KP1, KP2), modes=modes)
    path = loop[loop.output_labels.index("tip_accel"), loop.input_labels.index("v2")]
    discrete = control.sample_system(path, 1.0 / internal_hz, method="zoh")
    accel = control.forced_response(discrete, U=v2).outputs
    sos = signal.butter(8, 0.4 * SAMPLE_RATE_HZ, btype="lowpass", fs=internal_hz, output="sos")
    expected_v2 = signal.sosfilt(sos, v2)[::10]
    expected_accel = signal.sosfilt(sos, accel)[::10]
    rms = math.sqrt(np.mean(expected_accel**2))
    assert np.max(np.abs(data["voltage2_v"].to_numpy() - expected_v2)) < 1e-12
    assert np.max(np.abs(data["tip_accel_m_s2"].to_numpy() - expected_accel)) < 1e-9 * rms


def test_log_reads_back_both_voltage_channels(params, modes, tmp_path):
    path = tmp_path / "two.csv"
    written = simulate_experiment(params, THETA2, kp=KP1, duration_s=20.0, seed=1, modes=modes,
                                  kp2=KP2,
                              excite="both", out=path)
    in_memory = simulate_experiment(params, THETA2, kp=KP1, duration_s=20.0, seed=1, modes=modes,
                                    kp2=KP2,
                                    excite="both")
    assert written.metadata["kp2_v_per_rad"] == KP2 and written.metadata["excite"] == "both"
    log = read_log(path)
    assert log.notes == ()
    assert log.input2_name == "voltage2_v"
    assert log.metadata["kp2_v_per_rad"] == KP2 and log.metadata["excite"] == "both"
    for column in TWO_INPUT_COLUMNS:                        # bit-identical round trip
        assert np.array_equal(log.data[column], in_memory.data[column])
    assert np.array_equal(log.voltage2_v, in_memory.data["voltage2_v"])
    # The streamed file is the in-memory record's, byte for byte.
    other = in_memory.to_log(tmp_path / "again.csv")
    assert other.read_bytes() == path.read_bytes()


def test_log_with_one_input_unexcited_reads_back(params, modes, tmp_path):
    path = simulate_experiment(params, THETA2, kp=KP1, duration_s=5.0, seed=1, modes=modes, kp2=KP2,
                               excite="shoulder", out=tmp_path / "shoulder.csv").path
    log = read_log(path)
    assert not log.voltage2_v.any() and log.voltage_v.any()


def test_single_input_log_is_unchanged(params, tmp_path):
    """kp2=None is today's single-servo experiment: the log made by main at e658761 (before
    the two-input simulation existed) with these arguments has this SHA-256; the same bytes
    with excite="shoulder" written out."""
    path = tmp_path / "one.csv"
    kwargs = dict(duration_s=20.0, seed=7, n_modes=3, chunk_s=7.0, quantisation_lsb=1e-3,
                  accel_noise_rms=0.02)
    simulate_experiment(params, THETA2, **kwargs, out=path)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == (
        "addd2860020af3a7ef89c2fe2dcdb170c7803e631fc0dff3bb4f8afb6f001f6e")
    again = simulate_experiment(params, THETA2, kp2=None,
                            excite="shoulder", **kwargs, out=tmp_path / "explicit.csv")
    assert again.path.read_bytes() == path.read_bytes()
    log = read_log(path)
    assert log.voltage2_v is None and log.input2_name is None
    assert list(log.data.columns) == ["time_s", "voltage_v", "tip_accel_m_s2"]
    assert "kp2_v_per_rad" not in log.metadata and "excite" not in log.metadata


def test_same_seed_shoulder_stream_with_and_without_the_elbow_servo(params, modes, records):
    """The shoulder stream is child 0 of the seed in both models: kp2 does not change v1."""
    single = simulate_experiment(params, THETA2, kp=KP1, duration_s=300.0, seed=3, n_modes=3,
                                 accel_noise_rms=0.0).data
    assert np.array_equal(single["voltage_v"], records["shoulder"]["voltage_v"])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"excite": "elbow"}, r"excite = 'elbow' needs kp2"),
    ({"excite": "both"}, r"excite = 'both' needs kp2"),
    ({"excite": "wrist", "kp2": KP2}, r"excite = 'wrist': must be one of shoulder, elbow, both"),
    ({"kp2": -1.0}, r"kp2"),
    ({"kp2": math.inf, "excite": "both"}, r"kp2"),
    ({"kp2": math.nan}, r"kp2"),
], ids=["elbow-no-kp2", "both-no-kp2", "unknown-excite", "kp2-negative", "kp2-inf", "kp2-nan"])
def test_bad_two_input_requests_refused(params, modes, kwargs, match):
    with pytest.raises(ParameterError, match=match):
        simulate_experiment(params, THETA2, kp=KP1, duration_s=1.0, modes=modes, **kwargs)


@pytest.mark.parametrize(("header", "notes"), [
    ("time_s,voltage_v,tip_accel_m_s2,voltage2_v", ()),
    ("time_s,v1,accel,u2 (mV)", ("second input column 'u2 (mV)' read in mV, as its name "
                                 "states",)),
    ("t,voltage,a,elbow_voltage", ("second input column 'elbow_voltage' read in V: its name "
                                   "states no unit",)),
], ids=["canonical", "alias-mv", "alias-no-unit"])
def test_reader_aliases_of_the_second_input(tmp_path, header, notes):
    t = np.arange(20) / 100.0
    rows = [f"{k / 100:g},{math.sin(k)!r},{math.cos(k)!r},{2 * math.sin(3 * k)!r}"
            for k in range(20)]
    path = tmp_path / "log.csv"
    path.write_text("# sample_rate_hz: 100.0\n" + "\n".join([header, *rows]) + "\n")
    log = read_log(path)
    scale = 1e-3 if "mV" in header else 1.0
    assert np.allclose(log.time_s, t, rtol=0, atol=1e-15)
    assert np.array_equal(log.voltage2_v, scale * 2 * np.sin(3 * np.arange(20)))
    assert [n for n in log.notes if "second input" in n] == list(notes)


def test_reader_refuses_both_inputs_silent(tmp_path):
    t = np.arange(20) / 100.0
    path = write_log(tmp_path / "quiet.csv", t, np.zeros(20), np.sin(t), voltage2_v=np.zeros(20))
    with pytest.raises(LogFormatError, match=r"voltage_v.*constant.*silent"):
        read_log(path)


def test_reader_refuses_a_stuck_second_input(tmp_path):
    t = np.arange(20) / 100.0
    path = write_log(tmp_path / "stuck.csv", t, np.sin(t), np.cos(t),
                     voltage2_v=np.full(20, 0.5))
    with pytest.raises(LogFormatError, match=r"voltage2_v.*constant"):
        read_log(path)


def test_cli_two_inputs(tmp_path, capsys):
    out = tmp_path / "log.csv"
    assert main(["simulate", "--theta2", "30", "--kp", "8.7", "--kp2", "43.9", "--excite",
                 "both", "--n-modes", "4", "--duration", "5", "--seed", "2", "--out",
                 str(out)]) == 0
    capsys.readouterr()
    log = read_log(out)
    assert log.metadata["kp_v_per_rad"] == 8.7 and log.metadata["kp2_v_per_rad"] == 43.9
    assert log.metadata["excite"] == "both" and log.metadata["n_modes"] == 4
    assert log.voltage_v.any() and log.voltage2_v.any()


@pytest.mark.parametrize(("line", "match"), [
    ("# excite: wrist", r"line 1: metadata excite: 'wrist' is not one of shoulder, elbow, both"),
    ("# kp2_v_per_rad: -3", r"line 1: metadata kp2_v_per_rad: -3 is not a gain in \[0, 1e6\]"),
], ids=["excite", "kp2"])
def test_reader_checks_the_two_servo_header(tmp_path, line, match):
    t = np.arange(20) / 100.0
    path = write_log(tmp_path / "log.csv", t, np.sin(t), np.cos(t), voltage2_v=np.sin(2 * t))
    path.write_text(line + "\n" + path.read_text())
    with pytest.raises(LogFormatError, match=match):
        read_log(path)
