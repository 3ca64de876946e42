"""Sensors of an N-link rig (strain gauges, accelerometers, encoders) and its simulated log.

The strain and acceleration outputs are checked against closed forms independent of the
modal model: at low frequency a link moves as a rigid body turning with its hub, and the
bending it carries is the quasi-static response to its own inertia load.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flexarm.chain_parameters import load_chain_parameters
from flexarm.chain_statespace import servo_chain_model
from flexarm.cli import main
from flexarm.errors import ParameterError
from flexarm.identify.records import read_log
from flexarm.simulate_chain import (
    ChainSensor,
    chain_sensor_rows,
    parse_chain_sensor,
    simulate_chain_experiment,
)

ROOT = Path(__file__).parent.parent
ONE_LINK = ROOT / "data" / "single_link_example.toml"
THREE_LINK = ROOT / "tests" / "data" / "three_link.toml"


def _response(model, c, d, frequency_hz):
    s = 2j * math.pi * frequency_hz
    x = np.linalg.solve(s * np.eye(model.a.shape[0]) - model.a, model.b)
    return c @ x + d


def _arm_with_tip_body():
    arm = load_chain_parameters(ONE_LINK)
    return arm.replace_link(1, tip_mass=0.03, tip_inertia=2e-6, tip_offset=0.01)


def test_strain_gauge_reads_the_quasi_static_bending_of_the_accelerated_link():
    # A link whose hub turns with angular acceleration alpha carries the inertia load
    # -mu alpha (o_h + s) along it and -m_t alpha (o_h + L + o_t) at its tip body (plus the
    # tip body's -I_t alpha): at x the bending moment of everything beyond x gives
    # epsilon(x) = c alpha [mu int_x^L (o_h + s)(s - x) ds + m_t (o_h + L + o_t)(L + o_t - x)
    # + I_t] / EI. At 0.01 Hz (0.3 % of the first servo pole) the gauge's response over the
    # encoder's angular acceleration is that constant.
    arm = _arm_with_tip_body()
    lk = arm.link(1)
    for x in (0.01, 0.2):
        model = servo_chain_model(arm, [], [2.0], n_modes=12, strain_gauges={"g": (1, x)})
        rows = [model.output_labels.index(n) for n in ("joint1_angle", "strain_g")]
        g = _response(model, model.c[rows], model.d[rows], 0.01)[:, 0]
        s2 = (2j * math.pi * 0.01) ** 2
        measured = g[1] / (s2 * g[0])
        length, oh, mu = lk.length, lk.hub_offset, lk.beam_mass / lk.length
        integral = mu * ((length**3 - x**3) / 3 + (oh - x) * (length**2 - x**2) / 2
                         - oh * x * (length - x))
        tip = (lk.tip_mass * (oh + length + lk.tip_offset) * (length + lk.tip_offset - x)
               + lk.tip_inertia)
        closed = 0.5 * lk.thickness * (integral + tip) / lk.flexural_rigidity
        # measured 3.4e-5 (x = 0.01) with 12 modes, the truncation of the static curvature:
        # 2e-4 is the margin (8 modes leave 2.3e-4)
        assert abs(measured.imag) < 1e-9 * abs(measured)
        assert measured.real == pytest.approx(closed, rel=2e-4)


def test_accelerometer_moves_with_the_rigid_link_at_low_frequency():
    # a(x) = (o_h + x) alpha on the beam, (o_h + L + (x - L)) alpha on the tip body
    arm = _arm_with_tip_body()
    lk = arm.link(1)
    model = servo_chain_model(arm, [], [2.0], n_modes=8)
    sensors = {"mid": ChainSensor(1, 0.2), "body": ChainSensor(1, lk.length + 0.005)}
    c, d = chain_sensor_rows(model, arm, sensors)
    k = model.output_labels.index("joint1_angle")
    g = _response(model, np.vstack([model.c[[k]], c]), np.vstack([model.d[[k]], d]), 0.01)
    alpha = (2j * math.pi * 0.01) ** 2 * g[0, 0]
    for row, x in enumerate((0.2, lk.length + 0.005), start=1):
        assert (g[row, 0] / alpha).real == pytest.approx(lk.hub_offset + x, rel=1e-4)


def test_sensor_text_forms_and_refusals():
    assert parse_chain_sensor("g=link2:0.3:strain") == ("g", ChainSensor(2, 0.3, "strain"))
    assert parse_chain_sensor("a=link3:0.1") == ("a", ChainSensor(3, 0.1, "accel"))
    for bad in ("g=link1:0.1:torque", "g=1:0.1", "=link1:0.1", "g=link1:-1:strain"):
        with pytest.raises(ParameterError):
            parse_chain_sensor(bad)
    arm = load_chain_parameters(ONE_LINK)
    with pytest.raises(ParameterError, match="beam's length"):
        ChainSensor(1, 0.43, "strain").check(arm, "g")
    with pytest.raises(ParameterError, match="links 1 to 1"):
        ChainSensor(2, 0.1).check(arm, "g")


def test_simulated_strain_log_reads_back_with_its_channels(tmp_path):
    arm = load_chain_parameters(ONE_LINK)
    out = tmp_path / "one.csv"
    written = simulate_chain_experiment(arm, [], [2.0], 20.0, seed=3, n_modes=5,
                                        sensors={"root_strain": (1, 0.01, "strain")},
                                        signals=["hub_angle"], out=out)
    log = read_log(out)
    assert list(log.channels) == ["tip_accel_m_s2", "root_strain"]
    assert log.metadata["unit.root_strain"] == "strain"
    assert log.n_samples == written.n_samples == 2000
    memory = simulate_chain_experiment(arm, [], [2.0], 20.0, seed=3, n_modes=5,
                                       sensors={"root_strain": (1, 0.01, "strain")},
                                       signals=["hub_angle"])
    assert np.allclose(memory.data["root_strain"], log.channels["root_strain"], rtol=1e-12,
                       atol=0)
    # the strain noise is the only difference between two gauge streams at one place
    assert memory.data["hub_angle_rad"].std() > 0


def test_three_link_log_keeps_the_extra_voltages_as_signals(tmp_path):
    arm = load_chain_parameters(THREE_LINK)
    out = tmp_path / "three.csv"
    simulate_chain_experiment(arm, np.radians([30, 45]), [8.7, 43.9, 40.0], 10.0, seed=1,
                              n_modes=6, excite=[1, 3], sensors={"g3": (3, 0.05, "strain")},
                              out=out)
    log = read_log(out)
    assert list(log.channels) == ["tip_accel_m_s2", "g3"]
    assert log.metadata["signals"] == "voltage3_v"
    assert log.metadata["chain_position.g3"] == "link3:0.05"
    import pandas as pd

    frame = pd.read_csv(out, comment="#")
    assert not np.any(frame["voltage2_v"]) and np.std(frame["voltage3_v"]) > 0.5
    with pytest.raises(ParameterError, match="include joint 1"):
        simulate_chain_experiment(arm, np.radians([30, 45]), [8.7, 43.9, 40.0], 10.0, seed=1,
                                  n_modes=6, excite=[3])


def _cli_json(capsys, argv):
    assert main([*argv, "--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_simulate_then_identify_the_strain_channel(tmp_path, capsys):
    out = tmp_path / "s.csv"
    summary = _cli_json(capsys, [
        "simulate", "--params", str(ONE_LINK), "--kp", "2",
        "--duration", "120", "--sample-rate", "200", "--band", "0:60", "--seed", "1",
        "--out", str(out), "--sensor", "root_strain=link1:0.01:strain", "--n-modes", "5"])
    assert summary["header"]["links"] == 1 and summary["samples"] == 24000
    found = _cli_json(capsys, ["identify", str(out), "--output", "root_strain",
                               "--n-peaks", "2", "--band", "10:70"])
    model = servo_chain_model(load_chain_parameters(ONE_LINK), [], [2.0], n_modes=5)
    poles = np.linalg.eigvals(model.a)
    flexible = np.sort(np.abs(poles[poles.imag > 2 * math.pi * 10])) / (2 * math.pi)
    fitted = [f["frequency_hz"] for f in found["fit"]]
    # the second and third servo poles (23.2, 63.8 Hz, zeta < 1 %): the fit of 120 s
    # of record resolves them far inside 0.1 %
    assert fitted == pytest.approx(flexible[:2], rel=1e-3)


@pytest.mark.parametrize("argv, words", [
    (["--sensor", "g=link1:0.5:strain"], "beam's length"),
    (["--sensor", "g=link1:0.1:torque"], "NAME=linkN:X"),
    (["--kp2", "4"], "--kp2"),
    (["--theta3", "10"], "--theta3"),
])
def test_cli_simulate_refusals_are_one_line(tmp_path, capsys, argv, words):
    try:
        code = main(["simulate", "--params", str(ONE_LINK), "--kp", "2",
                     "--duration", "10", "--seed", "1", "--out", str(tmp_path / "x.csv"),
                     *argv])
    except SystemExit as exc:  # argparse's refusal of an option's text
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("command", ["simulate", "model"])
def test_cli_one_link_takes_no_theta2_and_two_links_need_it(tmp_path, capsys, command):
    # a single link has no joint angle: --theta2 is refused in one line, not left unused;
    # a two-link arm (Table 2, or a file of two links) cannot run without it
    rest = (["--duration", "10", "--seed", "1", "--out", str(tmp_path / "x.csv")]
            if command == "simulate" else [])
    code = main([command, "--params", str(ONE_LINK), "--theta2", "0", "--kp", "2", *rest])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "single link, no joint angle; leave --theta2 out" in err
    for argv in ([], ["--kps", "8.7,43.9"]):
        code = main([command, "--kp", "2", *argv, *rest])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1 and "--theta2: required" in err
    assert not (tmp_path / "x.csv").exists()


def test_one_link_file_without_thickness_is_refused_naming_the_key(tmp_path, capsys):
    text = "\n".join(line for line in ONE_LINK.read_text().splitlines()
                     if not line.startswith("thickness"))
    path = tmp_path / "no_thickness.toml"
    path.write_text(text)
    code = main(["simulate", "--params", str(path), "--duration", "10",
                 "--seed", "1", "--out", str(tmp_path / "x.csv"),
                 "--sensor", "g=link1:0.01:strain"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "link1.thickness" in err


def test_cli_identify_compares_with_the_n_link_closed_loop(tmp_path, capsys):
    out = tmp_path / "s.csv"
    _cli_json(capsys, [
        "simulate", "--params", str(ONE_LINK), "--kp", "2",
        "--duration", "120", "--sample-rate", "200", "--band", "0:60", "--seed", "2",
        "--out", str(out), "--sensor", "root_strain=link1:0.01:strain", "--n-modes", "5"])
    # the 2 most prominent peaks: among the 2 lowest of this 120 s record is a maximum at
    # 51.5 Hz that is no mode (its fit ends on mode 3 and is dropped with a note)
    found = _cli_json(capsys, ["identify", str(out), "--params", str(ONE_LINK), "--output",
                               "root_strain", "--n-peaks", "2", "--select", "prominent",
                               "--band", "10:70"])
    modes = found["comparison"]["modes"]
    # clamped column: Blevins' cantilever, f_i = (beta_i L)^2 / (2 pi) sqrt(EI / (mu L^4))
    # (the hub offset does not enter: the clamp holds the beam's root)
    lk = load_chain_parameters(ONE_LINK).link(1)
    scale = math.sqrt(lk.flexural_rigidity * lk.length / (lk.beam_mass * lk.length**4))
    for row, beta_l in zip(modes, (1.875104069, 4.694091133, 7.854757438), strict=False):
        assert row["exact_clamped_hz"] == pytest.approx(beta_l**2 / (2 * math.pi) * scale,
                                                        rel=1e-8)
    # the fits of modes 2 and 3 (23.2 and 63.8 Hz) against the closed loop of the header's
    # model: the same model made the log, so this checks the plumbing, to 0.1 %
    matched = [m for m in modes if m["fit_hz"] is not None]
    assert [m["mode"] for m in matched] == [2, 3]
    for m in matched:
        assert abs(m["fit_vs_closed_loop"]["percent"]) < 0.1
    assert "links = 1" not in " ".join(found["notes"])


def test_gain_sweep_poles_tend_to_the_spring_hinged_modes_without_servo_damping():
    # K_b = c_v = 0 leaves the servo a pure spring k = N_g K_m K_P / R_a (eq. A3): the
    # closed loop's poles are then the exact spring-hinged modes, approached from above by
    # the truncated modal model (measured 6.4e-7 at most with 8 free modes, 4.8e-8 with 12)
    import dataclasses

    from flexarm.chain_parameters import ChainParameters
    from flexarm.chain_statespace import chain_gain_sweep

    arm = load_chain_parameters(ONE_LINK)
    motor = dataclasses.replace(arm.motor(1), back_emf_constant=1e-12, viscous_friction=0.0)
    arm = ChainParameters(arm.links, (motor,), source="undamped servo")
    sweep = chain_gain_sweep(arm, [], [1.0], [5.0, 50.0, 500.0], n_poles=3, n_modes=8)
    excess = sweep.frequency_hz / sweep.spring_hinged_hz - 1
    assert np.all(excess > -1e-12) and np.all(excess < 2e-6)
    assert np.max(sweep.damping_ratio) < 1e-9
    assert sweep.plot().get_xscale() == "log"


def test_cli_model_lists_the_strain_gauge_and_the_encoder(capsys):
    out = _cli_json(capsys, ["model", "--params", str(ONE_LINK), "--kp", "2",
                             "--n-modes", "5", "--sensor", "root=link1:0.01:strain"])
    assert out["outputs"] == ["tip_accel", "joint1_angle", "i1", "strain_root"]
    assert out["strain_gauges"] == [{"name": "root", "link": 1, "x_m": 0.01,
                                     "half_thickness_m": 0.0004}]
    assert main(["model", "--params", str(ONE_LINK), "--kp", "2",
                 "--sensor", "g=link1:0.5:strain"]) == 2
    assert "beam's length" in capsys.readouterr().err


def test_cli_identify_refuses_a_parameter_file_of_another_arm(tmp_path, capsys):
    out = tmp_path / "s.csv"
    simulate_chain_experiment(load_chain_parameters(ONE_LINK), [], [2.0], 40.0, seed=1,
                              n_modes=5, out=out)
    assert main(["identify", str(out), "--params", str(THREE_LINK), "--resolution",
                 "0.1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "header links = 1" in err


def test_two_link_chain_log_meets_the_two_servo_model(tmp_path, capsys):
    # the N-link simulator on Table 2's two links (servo_chain_model) against the two-link
    # comparison (flexarm.statespace.two_servo_loop, another implementation of that loop):
    # the fitted poles of the log and the two-servo model agree far inside the fit's
    # interval (measured 3e-6 relative on modes 1-3 with 300 s; bound 1e-4)
    out = tmp_path / "two.csv"
    _cli_json(capsys, ["simulate", "--theta2", "30", "--kps", "8.7,43.9", "--duration", "200",
                       "--seed", "4", "--out", str(out), "--n-modes", "6"])
    found = _cli_json(capsys, ["identify", str(out), "--n-peaks", "3"])
    assert found["comparison"]["kp2_v_per_rad"] == 43.9
    modes = found["comparison"]["modes"]
    assert [m["mode"] for m in modes if m["fit_hz"] is not None] == [1, 2, 3]
    for m in modes:
        assert abs(m["fit_vs_closed_loop"]["percent"]) < 1e-2


def test_servo_model_reuses_free_modes_and_refuses_others():
    from flexarm.chain import chain_modes

    arm = load_chain_parameters(ONE_LINK)
    free = chain_modes(arm, [], 5, joint_stiffness=[0.0])
    again = servo_chain_model(arm, [], [2.0], n_modes=5, modes=free)
    fresh = servo_chain_model(arm, [], [2.0], n_modes=5)
    assert np.array_equal(again.a, fresh.a) and np.array_equal(again.c, fresh.c)
    clamped = chain_modes(arm, [], 5)  # no rigid-body mode: not the free arm's
    with pytest.raises(ParameterError, match="free modes"):
        servo_chain_model(arm, [], [2.0], n_modes=5, modes=clamped)
