"""Several accelerometers in the virtual rig (``flexarm simulate --sensor``), checked against
an independent finite-element computation (tests/fe_frf.py) and identified from the header's
positions alone; and the recorded servo signals.

Tolerances and where they come from (measured on seed 3, asserted on seed 4): a 600 s record at
100 Hz, H1 by scipy's Welch estimate at 0.049 Hz (2048-point segments). A bin counts as
coherent when the random error of |H1| that its coherence implies, sqrt(1 - g^2) / (|g| sqrt(2
n_d)) with n_d the record's non-overlapping segments (Bendat & Piersol, Random Data, 4th ed.,
table 9.6), is at most 2 %; there the simulated FRF must be within 5 % of the FE one (complex
difference). Measured on seed 3: at most 3.1 % (tip), 3.0 % (link 1 at 0.5 m), 3.8 % (link 1 at
0.25 m); on seed 4, the one asserted: 4.6 %, 4.3 %, 4.5 %. The largest errors are 2.4 to 5.8
times the random error the coherence implies, a few bins from the lightly damped modes 4 and 5
(zeta 0.001-0.002): the leakage bias of H1 at 0.049 Hz, which the coherence does not see; so
the 5 % holds with little margin, and a finer resolution or a longer record is what would
tighten it. The FE FRF is the continuous one times the zero-order hold of the 1 kHz internal
rate, (1 - exp(-j w T)) / (j w T): the simulator holds the voltage over each internal sample, a
3.6 deg lag at 20 Hz, which the comparison would otherwise count as a 6 % error. MAC of modes
1-3 from ``identify`` with no option at all: 0.9987, 0.9991, 0.9999 on seed 3 and 0.9976,
0.9990, 0.9998 on seed 4 (target 0.99).
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
from fe_frf import fe_accelerance
from scipy import signal

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.errors import ParameterError
from flexarm.identify.records import read_log
from flexarm.simulate import simulate_experiment

THETA2_DEG = 45.0
SEED = 4                   # the thresholds above were measured on seed 3
NPERSEG = 2048
POINTS = [("tip",), (1, 48), (1, 24)]      # FE nodes: link 1's end and middle (48 elements)


def _json(argv: list[str]) -> dict:
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert main([*argv, "--format", "json"]) == 0
    return json.loads(buffer.getvalue())


@pytest.fixture(scope="module")
def three_sensor_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("sensors") / "arm.csv"
    summary = _json(["simulate", "--theta2", f"{THETA2_DEG:g}", "--duration", "600",
                     "--seed", str(SEED), "--sensor", "elbow_accel_m_s2=link1:0.5",
                     "--sensor", "mid1_accel_m_s2=link1:0.25", "--out", str(path)])
    return path, summary["header"]


def test_header_carries_positions_and_mode_rule(three_sensor_log):
    _, header = three_sensor_log
    assert header["outputs"] == "tip_accel_m_s2, elbow_accel_m_s2, mid1_accel_m_s2"
    assert header["position.tip_accel_m_s2"] == "link2:0.56"
    assert header["position.elbow_accel_m_s2"] == "link1:0.5"
    assert header["position.mid1_accel_m_s2"] == "link1:0.25"
    # every free-hub mode below 6 x 20 Hz: 13 at 45 deg (the 13th at 117.3 Hz, the 14th at
    # 150.0 Hz)
    assert header["n_modes"] == 13 and "below 120 Hz" in header["n_modes_rule"]


def test_each_sensor_matches_the_fe_frf_where_coherent(three_sensor_log):
    path, _ = three_sensor_log
    log = read_log(path)
    v, fs = log.voltage_v, log.sample_rate_hz
    f, pvv = signal.welch(v, fs, nperseg=NPERSEG)
    band = (f > 0.05) & (f < 20.0)
    fe = fe_accelerance(default_parameters(), math.radians(THETA2_DEG), 8.7, f[band], POINTS)
    omega_t = 2 * np.pi * f[band] / 1000.0                       # internal rate 1 kHz
    hold = (1 - np.exp(-1j * omega_t)) / (1j * omega_t)
    n_d = v.size // NPERSEG
    assert list(log.channels) == ["tip_accel_m_s2", "elbow_accel_m_s2", "mid1_accel_m_s2"]
    for row, name in enumerate(log.channels):
        y = log.channels[name]
        h1 = signal.csd(v, y, fs, nperseg=NPERSEG)[1][band] / pvv[band]
        coherence = signal.coherence(v, y, fs, nperseg=NPERSEG)[1][band]
        random_error = np.sqrt(1 - coherence) / np.sqrt(coherence * 2 * n_d)
        coherent = random_error <= 0.02
        assert coherent.sum() > 250, (name, coherent.sum())   # most of the 409 bins
        error = np.abs(h1 - fe[row] * hold) / np.abs(fe[row] * hold)
        assert error[coherent].max() < 0.05, (name, error[coherent].max())


def test_identify_gives_mac_from_header_positions_alone(three_sensor_log, tmp_path):
    path, _ = three_sensor_log
    figure = tmp_path / "shapes.png"
    payload = _json(["identify", str(path), "--shapes-plot", str(figure)])
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    channels = {c["name"]: c for c in payload["channels"]}
    assert channels["mid1_accel_m_s2"]["position"] == {"link": 1, "x_m": 0.25}
    assert channels["mid1_accel_m_s2"]["position_source"] == \
        "header position.mid1_accel_m_s2"
    by_model = {m["model_mode"]: m for m in payload["mode_shapes"]["modes"]
                if m["model_mode"] is not None}
    for k in (1, 2, 3):
        assert by_model[k]["mac"] >= 0.99, (k, by_model[k]["mac"])


def test_sensors_rows_agree_between_continuous_and_sampled_servo():
    """The sampled servo's sensor rows (via the loop's torque output) against the continuous
    loop's: at 10 kHz the two records agree to the hold's small lag (correlation > 0.9999)."""
    params = default_parameters()
    kwargs = dict(duration_s=20.0, seed=2, sensors={"mid1_accel_m_s2": (1, 0.25)},
                  signals=["hub_angle", "motor_current"], accel_noise_rms=0.0,
                  internal_rate_hz=10000.0)
    sampled = simulate_experiment(params, math.radians(30), servo_rate_hz=10000.0, **kwargs)
    continuous = simulate_experiment(params, math.radians(30), **kwargs)
    for column in ("tip_accel_m_s2", "mid1_accel_m_s2", "hub_angle_rad", "motor_current_a"):
        a, b = sampled.data[column].to_numpy(), continuous.data[column].to_numpy()
        assert np.corrcoef(a, b)[0, 1] > 0.9999, column


def test_recorded_signals_are_the_servo_law():
    """hub_angle_rad and motor_current_a obey the motor equation i = (v_a - K_b N_g dpsi/dt)
    / R_a with v_a = -K_P psi + v_n (eq. A1-A2), checked on the logged, unfiltered-in-band
    signals at low frequency, where the anti-alias stage is flat: a least-squares fit of i on
    (v, psi, dpsi/dt) gives the coefficients 1/R_a, -K_P/R_a, -K_b N_g/R_a within 1 %."""
    params = default_parameters()
    run = simulate_experiment(params, 0.0, duration_s=60.0, seed=5, band_hz=(0.0, 5.0),
                              signals=["motor_current", "hub_angle"], accel_noise_rms=0.0)
    data = run.data
    assert run.metadata["signals"] == "hub_angle_rad, motor_current_a"
    psi, i, v = (data[c].to_numpy() for c in ("hub_angle_rad", "motor_current_a",
                                               "voltage_v"))
    rate = np.gradient(psi, 1 / 100.0)
    sl = slice(100, -100)
    coef = np.linalg.lstsq(np.column_stack([v, psi, rate])[sl], i[sl], rcond=None)[0]
    m = params.motor1
    expected = [1 / m.armature_resistance, -8.7 / m.armature_resistance,
                -m.back_emf_constant * m.gear_ratio / m.armature_resistance]
    np.testing.assert_allclose(coef, expected, rtol=0.01)


@pytest.mark.parametrize("sensors, match", [
    ({"tip_accel_m_s2": (1, 0.2)}, "a column the log has already"),
    ({"mid_g": (1, 0.2)}, "states the unit 'g'"),
    ({"mid": (3, 0.2)}, "link 3 must be 1 or 2"),
    ({"mid": (1, 0.7)}, "must lie on link 1"),
    ({"bad name": (1, 0.2)}, "a name of letters"),
], ids=["existing", "unit", "link", "off-link", "name"])
def test_bad_sensors_are_refused(sensors, match):
    with pytest.raises(ParameterError, match=match):
        simulate_experiment(default_parameters(), 0.0, duration_s=1.0, sensors=sensors)


def test_cli_sensor_refusals(tmp_path, capsys):
    out = str(tmp_path / "x.csv")
    base = ["simulate", "--theta2", "0", "--duration", "1", "--seed", "0", "--out", out]
    with pytest.raises(SystemExit) as exit_code:      # refused by argparse itself
        main([*base, "--sensor", "mid=link3:0.2"])
    assert exit_code.value.code == 2
    assert "links 1 and 2" in capsys.readouterr().err
    assert main([*base, "--sensor", "mid=link1:0.2", "--sensor", "mid=link1:0.3"]) == 2
    assert "given twice" in capsys.readouterr().err
    assert main([*base, "--servo-rate", "500", "--internal-rate", "1000"]) == 2
    assert "--servo-rate 500" in capsys.readouterr().err
