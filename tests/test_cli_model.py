"""Tests of the ``flexarm model`` and ``flexarm simulate`` subcommands."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from flexarm import default_parameters, servo
from flexarm.cli import main
from flexarm.identify.records import read_log
from flexarm.modes import eigenfrequencies


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("theta2_deg", [0.0, 90.0], ids=lambda t: f"theta2={t:g}deg")
def test_model_json(capsys, theta2_deg):
    out = run_json(capsys, ["model", "--theta2", str(theta2_deg), "--kp", "8.7",
                            "--n-modes", "6", "--format", "json"])
    frequency_hz = [p["frequency_hz"] for p in out["poles"]]
    assert frequency_hz == sorted(frequency_hz)
    assert all(0 < p["damping_ratio"] < 1 for p in out["poles"])
    assert len(out["real_poles"]) == 2  # the overdamped hub mode
    params = default_parameters()
    k = servo.servo_stiffness(params.motor1, 8.7)
    theta2 = np.array([math.radians(theta2_deg)])
    n = len(out["modes"])   # one row per mode of the modal model (6), one of them overdamped
    assert n == 6
    np.testing.assert_allclose(out["exact_spring_hinged_hz"],
                               eigenfrequencies(params, theta2, n,
                                                shoulder_stiffness=k).frequency_hz[0],
                               rtol=1e-12)  # the same call: identical up to JSON's repr
    clamped = eigenfrequencies(params, theta2, n).frequency_hz[0]
    np.testing.assert_allclose(out["exact_clamped_hz"], clamped, rtol=1e-12)
    # with the back-EMF damper the flexible poles 3.. sit near the clamped frequencies
    np.testing.assert_allclose(frequency_hz[2:4], clamped[2:4], rtol=0.01)


def test_model_table(capsys):
    assert main(["model", "--theta2", "45", "--n-modes", "4"]) == 0
    out = capsys.readouterr().out
    assert "clamped" in out and "spring-hinged" in out and "real poles" in out


@pytest.mark.parametrize("argv", [
    ["model", "--theta2", "abc"],
    ["model", "--theta2", "0", "--kp", "-1"],
    ["model", "--theta2", "0", "--n-modes", "0"],
    ["model", "--theta2", "nan"],
    ["model", "--theta2", "0", "--params", "/nonexistent/p.toml"],
    ["simulate", "--theta2", "0", "--duration", "1", "--seed", "1", "--sample-rate", "300",
     "--out", "x.csv"],
    ["simulate", "--theta2", "0", "--duration", "1", "--seed", "-2", "--out", "x.csv"],
], ids=["theta2-text", "negative-kp", "zero-modes", "nan-angle", "missing-params",
        "rate-not-divisor", "negative-seed"])
def test_bad_arguments_exit_2_with_one_line(capsys, tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse refusals
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err
    assert not (tmp_path / "x.csv").exists()


def test_simulate_writes_log(capsys, tmp_path):
    out = tmp_path / "log.csv"  # in an existing folder: a missing one is refused (misuse corpus)
    assert main(["simulate", "--theta2", "45", "--kp", "8.7", "--duration", "10",
                 "--sample-rate", "100", "--seed", "4", "--n-modes", "5", "--out", str(out)]) == 0
    log = read_log(out)
    assert log.n_samples == 1000
    assert log.metadata["elbow_angle_deg"] == pytest.approx(45.0)
    assert log.metadata["kp_v_per_rad"] == pytest.approx(8.7)
    assert "wrote 1000 samples" in capsys.readouterr().err


@pytest.mark.parametrize("rate", ["5e-324", "1", "50"], ids=lambda r: f"rate={r}")
def test_model_refuses_servo_rate_below_nyquist_of_loop(capsys, rate):
    # the Table 2 loop at 5 modes has its fastest pole at |s| = 158.4 1/s (the back-EMF
    # damped hub pole, 25.2 Hz); twice that, 50.4 Hz, is the least rate that holds it
    assert main(["model", "--theta2", "30", "--servo-rate", rate]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert re.search(rf"--servo-rate {rate}: below twice the fastest pole .* use at least "
                     r"50\.\d+ Hz", err[0]), err


def test_model_sampled_loop_near_continuous(capsys):
    # at 1 kHz (20 x the bound) the sampled poles sit close to the continuous ones; the ZOH
    # adds about half a step of delay, so agreement within 2 % on frequency is expected
    cont = run_json(capsys, ["model", "--theta2", "30", "--format", "json"])
    disc = run_json(capsys, ["model", "--theta2", "30", "--servo-rate", "1000",
                             "--format", "json"])
    assert disc["servo_rate_hz"] == 1000.0
    np.testing.assert_allclose([p["frequency_hz"] for p in disc["poles"]],
                               [p["frequency_hz"] for p in cont["poles"]], rtol=0.02)


def test_model_one_mode_is_singular(capsys):
    assert main(["model", "--theta2", "30", "--n-modes", "1"]) == 0
    out = capsys.readouterr().out
    assert "1 mode," in out and "1 modes" not in out


def test_model_help_without_markup(capsys):
    with pytest.raises(SystemExit):
        main(["model", "--help"])
    text = capsys.readouterr().out
    assert not re.search(r"``|:func:|:mod:|:class:", text)
    for option in ("--theta2", "--kp", "--n-modes", "--damping-ratio", "--servo-rate",
                   "--params", "--format"):
        # argparse prints an option with no help as a bare line; each must have text after it
        assert re.search(rf"{option}\b[^\n]*\n?\s+\S", text), option


def test_model_two_servo_json(capsys):
    """--kp2: the two-servo loop's poles; the exact spring-hinged column uses k1 and k2."""
    out = run_json(capsys, ["model", "--theta2", "45", "--kp", "8.7", "--kp2", "43.9",
                            "--n-modes", "8", "--format", "json"])
    params = default_parameters()
    k2 = servo.servo_stiffness(params.motor2, 43.9)
    assert out["kp2_v_per_rad"] == 43.9
    # k2 = N_g K_m K_P / R_a by hand from Table 2's motor 2
    m2 = params.motor2
    assert out["elbow_servo_stiffness_n_m_per_rad"] == pytest.approx(
        m2.gear_ratio * m2.torque_constant * 43.9 / m2.armature_resistance, rel=1e-12)
    exact = eigenfrequencies(params, np.array([math.radians(45)]), 8,
                             shoulder_stiffness=servo.servo_stiffness(params.motor1, 8.7),
                             elbow_stiffness=k2).frequency_hz[0]
    shown = out["exact_spring_hinged_hz"]
    np.testing.assert_allclose(shown, exact[:len(shown)], rtol=1e-12)
    frequency_hz = [p["frequency_hz"] for p in out["poles"]]
    locked = [p["frequency_hz"] for p in out["locked_elbow_poles"]]
    # the elbow servo softens the arm: mode 2 below the locked elbow's, above the undamped
    # spring-hinged one (the elbow back-EMF damper stiffens it dynamically)
    assert exact[1] < frequency_hz[1] < locked[1]
    assert len(out["real_poles"]) == 2


def test_model_two_servo_table(capsys):
    assert main(["model", "--theta2", "0", "--kp2", "200", "--n-modes", "6"]) == 0
    out = capsys.readouterr().out
    assert "K_P2 = 200 V/rad" in out and "locked f [Hz]" in out and "spring-hinged" in out


def _reference_branches(theta2, kp, n_modes, steps=40):
    """Each spring-hinged mode's closed-loop pole, followed here along the servo damping
    (both motors' back-EMF and friction scaled linearly from 0 to 1, nearest pole at each
    step): a continuation written for the test, with its own schedule and matching."""
    import dataclasses

    from flexarm.statespace import closed_loop

    params = default_parameters()

    def poles(scale):
        m1 = dataclasses.replace(params.motor1,
                                 back_emf_constant=params.motor1.back_emf_constant * scale,
                                 viscous_friction=params.motor1.viscous_friction * scale)
        m2 = dataclasses.replace(params.motor2,
                                 back_emf_constant=params.motor2.back_emf_constant * scale,
                                 viscous_friction=params.motor2.viscous_friction * scale)
        a = closed_loop(dataclasses.replace(params, motor1=m1, motor2=m2), theta2, kp,
                        n_modes=n_modes).A
        return np.linalg.eigvals(np.asarray(a))

    start = poles(0.0)
    branch = np.sort_complex(start[start.imag > 1e-9 * np.abs(start)])
    branch = branch[np.argsort(branch.imag)]
    for scale in np.linspace(0.0, 1.0, steps + 1)[1:] ** 2:  # finer near 0
        now = poles(scale)
        taken = set()
        for i, b in enumerate(branch):
            order = np.argsort(np.abs(now - b))
            k = next(int(k) for k in order if int(k) not in taken)
            taken.add(k)
            branch[i] = now[k]
    return branch


@pytest.mark.parametrize("kp2", [None, 43.9], ids=["shoulder-servo", "two-servos"])
def test_model_rows_pair_each_pole_with_the_mode_it_continues(capsys, kp2):
    """--n-modes 8 gives 8 rows, one per spring-hinged mode; each row's pole is the one that
    mode moves to as the servo damping grows from 0 (a continuation of the test's own), the
    overdamped hub mode a row of its own, and every oscillatory pole in exactly one row."""
    argv = ["model", "--theta2", "45", "--n-modes", "8", "--format", "json"]
    out = run_json(capsys, argv + ([] if kp2 is None else ["--kp2", str(kp2)]))
    rows = out["modes"]
    assert [r["mode"] for r in rows] == list(range(1, 9))
    kp = 8.7 if kp2 is None else (8.7, kp2)
    reference = _reference_branches(math.radians(45), kp, 8)
    for row, pole in zip(rows, reference, strict=True):
        if abs(pole.imag) <= 1e-9 * abs(pole):
            assert row["overdamped"], (row, pole)
            continue
        assert not row["overdamped"], (row, pole)
        assert row["closed_loop_hz"] == pytest.approx(abs(pole) / (2 * math.pi), rel=1e-9)
        assert row["closed_loop_damping_ratio"] == pytest.approx(-pole.real / abs(pole),
                                                                 rel=1e-6)
    found = sorted(r["closed_loop_hz"] for r in rows if not r["overdamped"])
    assert found == pytest.approx(sorted(p["frequency_hz"] for p in out["poles"]), rel=1e-12)
    # row by row would put the 4.46 Hz pole beside the hub's 3.53 Hz spring-hinged mode; the
    # hub mode is overdamped (two real poles) and the 4.46 Hz pole continues the 4.6 Hz mode
    # and ends, with the joint held, at clamped mode 3 (4.4623 Hz, eigenfrequencies)
    third = next(r for r in rows if r["closed_loop_hz"] and 4.4 < r["closed_loop_hz"] < 4.5)
    clamped = eigenfrequencies(default_parameters(), np.array([math.radians(45)]),
                               3).frequency_hz[0]
    assert third["clamped_mode"] == 3
    assert third["exact_clamped_hz"] == pytest.approx(clamped[2], rel=1e-12)
    assert third["exact_spring_hinged_hz"] > 4.5
    assert rows[2]["overdamped"] and rows[2]["exact_spring_hinged_hz"] < 4.0
