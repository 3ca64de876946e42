"""``flexarm identify`` with several response channels (issue 10): three accelerometers on the
virtual arm written to a log file and identified end to end by the command line.

The record is made as in tests/test_identify_shapes.py: the continuous closed loop (theta2 = 45
deg, K_P = 8.7 V/rad, 5 modes, modal damping 0.01) discretised with a zero-order hold and
driven by band-limited noise held over each 10 ms sample, so that the record is exact for the
model. Its accelerometer rows (flexarm.compare.accelerometer_rows) are the absolute
transverse acceleration of each point: the model's w_l(x) already holds the hub's and the
elbow's rigid rotations (w_1'(0) is the hub angle, docs/model.md), and a point on the payload
moves rigidly with link 2's end, w_2(L_2) + o_t2 w_2'(L_2), the closed loop's own tip
acceleration output (checked below against closed_loop's C row, an independent construction).
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.excitation import NoiseSource
from flexarm.identify.records import G_M_S2
from flexarm.modes import system_modes
from flexarm.sensors import accelerometer_rows, shape_matrix
from flexarm.simulate import DiscreteSimulator, zoh_discretise
from flexarm.statespace import closed_loop

RATE_HZ = 100.0
THETA2_DEG = 45.0
ZETA = 0.01
KP = 8.7
SECONDS = 300.0
#: The mid-link accelerometer is logged in volts, through a 100 mV/g sensor.
MID_SENSITIVITY_V_PER_G = 0.1


def _record(seed: int, seconds: float = SECONDS):
    params = default_parameters()
    theta2 = math.radians(THETA2_DEG)
    modes = system_modes(params, theta2, 5, shoulder_stiffness=0.0)
    system = closed_loop(params, theta2, KP, damping_ratio=ZETA, modes=modes)
    positions = [(2, params.link2.length + params.link2.tip_offset),  # the payload
                 (1, params.link1.length), (1, 0.5 * params.link1.length)]
    c, d = accelerometer_rows(system, modes, positions, params=params)
    sys_v = system[:, 1]          # input v_n only (theta_d = 0)
    a_d, b_d = zoh_discretise(np.asarray(sys_v.A), np.asarray(sys_v.B), 1 / RATE_HZ)
    n = round(seconds * RATE_HZ)
    v = NoiseSource(RATE_HZ, rms_v=1.0, band_hz=(0.0, 20.0), seed=seed).draw(n)
    y = DiscreteSimulator(a_d, b_d, c, d[:, 1:], block_len=4096).run(v[np.newaxis]).T
    return params, positions, v, y


def _write(path, v, y, positions, header_outputs: bool) -> None:
    mid_v = y[:, 2] / G_M_S2 * MID_SENSITIVITY_V_PER_G
    lines = [f"# elbow_angle_deg: {THETA2_DEG:g}", f"# sample_rate_hz: {RATE_HZ:g}",
             f"# kp_v_per_rad: {KP:g}", "# n_modes: 5", f"# damping_ratio: {ZETA:g}",
             f"# position.tip_accel_m_s2: link2:{positions[0][1]!r}"]
    if header_outputs:
        lines.append("# outputs: tip_accel_m_s2, elbow_accel_m_s2, mid1_v")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write("\n".join([*lines, "time_s,voltage_v,tip_accel_m_s2,elbow_accel_m_s2,"
                                "mid1_v"]) + "\n")
        np.savetxt(handle, np.column_stack([np.arange(v.size) / RATE_HZ, v, y[:, 0], y[:, 1],
                                            mid_v]), fmt="%.12g", delimiter=",")


@pytest.fixture(scope="module")
def three_channel_log(tmp_path_factory):
    params, positions, v, y = _record(seed=10)
    path = tmp_path_factory.mktemp("channels") / "three.csv"
    _write(path, v, y, positions, header_outputs=True)
    return path, params, positions


def test_payload_point_is_the_closed_loops_tip_acceleration():
    """A point on the tip body (x = L_2 + o_t2) is w_2(L_2) + o_t2 w_2'(L_2): closed_loop's
    tip_accel row, built by the state-space code on its own (1e-8: both are sums of the
    same modal terms, rounding only)."""
    params = default_parameters()
    theta2 = math.radians(THETA2_DEG)
    modes = system_modes(params, theta2, 5, shoulder_stiffness=0.0)
    system = closed_loop(params, theta2, KP, damping_ratio=ZETA, modes=modes)
    x = params.link2.length + params.link2.tip_offset
    c, _ = accelerometer_rows(system, modes, [(2, x)], params=params)
    tip = list(system.output_labels).index("tip_accel")
    np.testing.assert_allclose(c[0], np.asarray(system.C)[tip], rtol=1e-8, atol=1e-8)
    # beyond the beam without params (no tip body known): refused as before
    with pytest.raises(Exception, match="x must lie"):
        shape_matrix(modes, [(2, x)])


def test_three_accelerometers_end_to_end_mac(three_channel_log, tmp_path, capsys):
    path, _, positions = three_channel_log
    shapes_csv = tmp_path / "shapes.csv"
    argv = ["identify", str(path), "--sensitivity", "mid1_v=100mV/g",
            "--position", "elbow_accel_m_s2=link1:0.5", "--position", "mid1_v=link1:0.25",
            "--shapes-csv", str(shapes_csv)]
    assert main([*argv, "--format", "json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    channels = {c["name"]: c for c in payload["channels"]}
    assert list(channels) == ["voltage_v", "tip_accel_m_s2", "elbow_accel_m_s2", "mid1_v"]
    mid = channels["mid1_v"]
    assert (mid["unit"], mid["sensitivity"], mid["sensitivity_source"], mid["assumed"]) == (
        "m/s^2", "100mV/g", "option --sensitivity", False)
    assert mid["position"] == {"link": 1, "x_m": 0.25}
    assert channels["tip_accel_m_s2"]["position_source"] == "header position.tip_accel_m_s2"
    assert channels["tip_accel_m_s2"]["position"]["x_m"] == pytest.approx(positions[0][1])
    shapes = payload["mode_shapes"]
    assert shapes["n_outputs"] == 3 and shapes["model_compared"]
    by_model = {m["model_mode"]: m for m in shapes["modes"] if m["model_mode"] is not None}
    # The target, MAC >= 0.99 for modes 1-3. Measured (seed 10, 300 s, 0.049 Hz, 28
    # averages): 0.99335, 0.99575, 0.99792. The record is noise-free; what is left is the
    # leakage bias of the 0.049 Hz Welch estimate in each mode's band (mode 1, at 0.18 Hz,
    # has 6 bins in its band; at 0.024 Hz it reaches 0.998, tests/test_identify_shapes.py
    # reaches 0.9998 at 0.012 Hz). The MAC is scale-sensitive per channel: reading mid1_v
    # without its 100 mV/g (a factor 98) would take it far below 0.99.
    for k in (1, 2, 3):
        assert by_model[k]["mac"] >= 0.99, (k, by_model[k])
    # the common poles are the fit's: the model's closed-loop frequencies within 0.1 bin
    bin_hz = shapes["frf_matrix"]["resolution_hz"]
    for k in (1, 2, 3):
        m = by_model[k]
        assert abs(m["frequency_hz"] - m["model_frequency_hz"]) < 0.1 * bin_hz
    with open(shapes_csv, encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 3 * len(shapes["modes"])
    assert {r["channel"] for r in rows} == {"tip_accel_m_s2", "elbow_accel_m_s2", "mid1_v"}
    assert all(r["unit"] == "(m/s^2)*rad/s/V" for r in rows)
    # the table says the same: a line per channel and the MAC column
    assert main(argv[:-2]) == 0
    table = capsys.readouterr().out
    assert "channel mid1_v (output, m/s^2): read in V, as its name states, divided by " \
           "100mV/g, at link 1 x = 0.25 m (option --position)" in table
    assert f"{by_model[1]['mac']:.5f}" in table


def test_several_multichannel_records_average(tmp_path, capsys):
    """Two records named by --output (comma list) instead of the header: the FRF matrix
    averages both (twice one record's segments); an unstated unit is said to be assumed."""
    paths = []
    for seed in (3, 4):
        _, positions, v, y = _record(seed=seed, seconds=60.0)
        path = tmp_path / f"r{seed}.csv"
        _write(path, v, y, positions, header_outputs=False)
        paths.append(str(path))
    argv = ["identify", *paths, "--output", "tip_accel_m_s2,mid1_v",
            "--output", "elbow_accel_m_s2", "--sensitivity", "mid1_v=0.1V/g",
            "--format", "json"]
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    shapes = payload["mode_shapes"]
    assert shapes["outputs"] == ["tip_accel_m_s2", "mid1_v", "elbow_accel_m_s2"]
    assert shapes["frf_matrix"]["n_averages"] == payload["n_averages"]
    assert payload["n_records"] == 2
    assert not shapes["model_compared"]  # elbow and mid positions not given
    assert any("no position for mid1_v, elbow_accel_m_s2" in n for n in payload["notes"])
    channels = {c["name"]: c for c in payload["channels"]}
    assert channels["mid1_v"]["assumed"] is False
    assert channels["elbow_accel_m_s2"]["read_as"].startswith("in m/s^2, as its name")
