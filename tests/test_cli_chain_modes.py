"""``flexarm modes`` for arms of N links: --theta3 ... --thetaN, --joint, and refusals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flexarm import servo
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import load_chain_parameters
from flexarm.cli import main
from flexarm.fem import fe_chain_modes

THREE_LINK = str(Path(__file__).parent / "data" / "three_link.toml")


def _json(capsys, argv):
    assert main([*argv, "--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_three_link_arm_agrees_with_an_independent_fe_model_to_2e_6(capsys):
    # The acceptance check: the exact modes of the three-link arm at theta2 = 30, theta3 = 45
    # against the FE model (no code shared with the exact solver) with 32 elements per link,
    # whose discretisation error is below 5e-8 for these modes (h^4 convergence: 12 -> 24
    # elements changes them by at most 1.4e-6, so 32 elements leave < 1.4e-6 / 15 * (24/32)^4).
    out = _json(capsys, ["modes", "--params", THREE_LINK, "--theta2", "30", "--theta3", "45",
                         "--n-modes", "4"])
    assert out["joint_angles_deg"] == [[30.0, 45.0]]
    fe = fe_chain_modes(load_chain_parameters(THREE_LINK), np.radians([30.0, 45.0]), 4,
                        n_elements=32)
    assert np.array(out["frequency_hz"][0]) == pytest.approx(fe.frequency_hz, rel=2e-6)
    # ... and the command's FE path is that model
    fem_out = _json(capsys, ["modes", "--params", THREE_LINK, "--theta2", "30", "--theta3",
                             "45", "--n-modes", "4", "--method", "fem", "--n-elements", "32"])
    assert np.array(fem_out["frequency_hz"][0]) == pytest.approx(fe.frequency_hz, rel=1e-12)


def test_sweep_is_over_the_product_of_the_angle_lists(capsys):
    out = _json(capsys, ["modes", "--params", THREE_LINK, "--theta2", "0,30",
                         "--theta3", "0:90:45", "--n-modes", "3"])
    assert out["joint_angles_deg"] == [[0, 0], [0, 45], [0, 90], [30, 0], [30, 45], [30, 90]]
    ref = chain_eigenfrequencies(load_chain_parameters(THREE_LINK),
                                 np.radians(out["joint_angles_deg"]), 3)
    assert np.array(out["frequency_hz"]) == pytest.approx(ref.frequency_hz, rel=1e-12)
    assert out["joint_angle_names"] == ["theta2_deg", "theta3_deg"]


def test_theta3_defaults_to_zero_and_joint_conditions_apply(capsys):
    params = load_chain_parameters(THREE_LINK)
    out = _json(capsys, ["modes", "--params", THREE_LINK, "--theta2", "20", "--shoulder",
                         "free", "--elbow-stiffness", "3", "--joint", "3:kp=40"])
    k3 = servo.servo_stiffness(params.motor(3), 40.0)
    assert out["joint_angles_deg"] == [[20.0, 0.0]]
    assert out["joints"] == ["free", "k = 3.0 N m/rad", "K_P = 40.0 V/rad"]
    assert out["joint_stiffness_n_m_per_rad"] == pytest.approx([0.0, 3.0, k3])
    ref = chain_eigenfrequencies(params, np.radians([[20.0, 0.0]]), 3,
                                 joint_stiffness=[0.0, 3.0, k3])
    assert np.array(out["frequency_hz"]) == pytest.approx(ref.frequency_hz, rel=1e-12)
    assert out["rigid_body"] == [[True, False, False]]


def test_two_link_arm_takes_joint_options_too(capsys):
    out = _json(capsys, ["modes", "--theta2", "0,90", "--joint", "2:free", "--n-modes", "2"])
    ref = chain_eigenfrequencies(load_chain_parameters(), np.radians([[0.0], [90.0]]), 2,
                                 joint_stiffness=[np.inf, 0.0])
    assert np.array(out["frequency_hz"]) == pytest.approx(ref.frequency_hz, rel=1e-12)


def test_single_link_file_ignores_theta2_and_says_so(tmp_path, capsys):
    text = Path(THREE_LINK).read_text(encoding="utf-8").replace("links = 3", "links = 1")
    keep = text.split("[link2]")[0] + "[motor1]" + text.split("[motor1]")[1].split("[motor2]")[0]
    path = tmp_path / "one.toml"
    path.write_text(keep, encoding="utf-8")
    out = _json(capsys, ["modes", "--params", str(path), "--n-modes", "2"])
    assert out["n_links"] == 1 and out["joint_angles_deg"] == [[]]
    assert "no joint angle" in out["notes"][0]
    assert main(["modes", "--params", str(path)]) == 0
    assert "# note: a single link has no joint angle" in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "message"), [
    (["--theta4", "10"], r"--theta4: the arm of .* has 3 links"),
    (["--joint", "3:kq=2"], "SPEC is locked, free"),
    (["--joint", "1:free"], "joint J >= 2"),
    (["--joint", "4:free"], "has 3 joints"),
    (["--joint", "2:free", "--elbow-stiffness", "3"], "joint 2 is already given by"),
    (["--n-elements", "8"], "applies to --method fem only"),
    (["--theta2", "0:90:1", "--theta3", "0:90:1", "--theta2", "0:359:1"], "configurations"),
])
def test_bad_requests_exit_2_with_one_line(capsys, argv, message):
    assert main(["modes", "--params", THREE_LINK, *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    import re

    assert re.search(message, err), err


def test_a_very_stiff_elbow_tends_to_the_locked_elbow(capsys):
    # A spring-hinged elbow of k2 = 1e15 N m/rad (xi2 = k2 L / EI2 ~ 5e15) is locked to far
    # more digits than printed: the spring's compliance moves mode 1 by about 1/xi2. The
    # two-link assembly of flexarm.modes loses digits to round-off there (7.7e-4 at
    # xi2 = 5e12, hence its bound); the chain solver behind `flexarm modes` must not: it
    # agrees with the locked elbow to 1e-9 relative (measured: the printed digits coincide).
    stiff = _json(capsys, ["modes", "--theta2", "0,60", "--n-modes", "4",
                           "--elbow-stiffness", "1e15"])
    locked = _json(capsys, ["modes", "--theta2", "0,60", "--n-modes", "4"])
    np.testing.assert_allclose(stiff["frequency_hz"], locked["frequency_hz"], rtol=1e-9)
