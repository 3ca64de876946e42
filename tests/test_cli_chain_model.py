"""``flexarm model`` for arms of N links with a servo per joint (--kps, --theta3 ...)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from flexarm.chain_parameters import load_chain_parameters
from flexarm.chain_statespace import servo_chain_model
from flexarm.cli import main
from flexarm.statespace import closed_loop_poles

ROOT = Path(__file__).parent.parent
THREE_LINK = str(ROOT / "tests" / "data" / "three_link.toml")
ONE_LINK = str(ROOT / "data" / "single_link_example.toml")


def _json(capsys, argv):
    assert main([*argv, "--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_two_links_with_kps_are_the_two_servo_command(capsys):
    # --kp 8.7 --kp2 43.9 runs flexarm.statespace.two_servo_loop (interconnected blocks on
    # the two-link solver's modes); --kps runs the N-link model: the same poles to 1e-9.
    two = _json(capsys, ["model", "--theta2", "30", "--kp", "8.7", "--kp2", "43.9",
                         "--n-modes", "5"])
    chain = _json(capsys, ["model", "--theta2", "30", "--kps", "8.7,43.9", "--n-modes", "5"])
    for a, b in zip(two["poles"], chain["poles"], strict=True):
        assert b["frequency_hz"] == pytest.approx(a["frequency_hz"], rel=1e-9)
        assert b["damping_ratio"] == pytest.approx(a["damping_ratio"], rel=1e-7)
    assert np.sort(chain["real_poles"]) == pytest.approx(np.sort(two["real_poles"]), rel=1e-9)


def test_three_links_report_the_servo_model_and_the_spring_hinged_arm(capsys):
    out = _json(capsys, ["model", "--params", THREE_LINK, "--theta2", "30", "--theta3", "45",
                         "--kps", "8.7,43.9,40", "--n-modes", "6"])
    model = servo_chain_model(load_chain_parameters(THREE_LINK), np.radians([30.0, 45.0]),
                              [8.7, 43.9, 40.0], n_modes=6)
    poles = closed_loop_poles(model.to_statespace())
    assert [p["frequency_hz"] for p in out["poles"]] == pytest.approx(poles.frequency_hz,
                                                                       rel=1e-12)
    assert out["outputs"] == ["tip_accel", "joint1_angle", "joint2_angle", "joint3_angle",
                              "i1", "i2", "i3"]
    assert out["joint_angles_deg"] == [30.0, 45.0]
    assert len(out["exact_spring_hinged_hz"]) == len(out["poles"])


def test_single_link_takes_kp_and_no_theta2(capsys):
    out = _json(capsys, ["model", "--params", ONE_LINK, "--kp", "5", "--n-modes", "4"])
    assert out["n_links"] == 1 and out["kp_v_per_rad"] == [5.0]
    assert not any("theta2" in note for note in out["notes"])
    assert main(["model", "--params", ONE_LINK, "--kp", "5"]) == 0
    assert capsys.readouterr().out.startswith("# 1 link;")


@pytest.mark.parametrize(("argv", "message"), [
    (["--params", THREE_LINK], r"--kps: an arm of 3 links needs one servo gain per joint"),
    (["--params", THREE_LINK, "--kps", "1,2"], "expected 3 finite gains"),
    (["--params", THREE_LINK, "--kps", "1,x,2"], "expected gains"),
    (["--params", THREE_LINK, "--kps", "1,2,3", "--theta3", "0,10"], "give one angle"),
    (["--params", THREE_LINK, "--kps", "1,2,3", "--kp2", "4"], "--kp2: not available"),
    (["--params", THREE_LINK, "--kps", "1,2,3", "--theta5", "3"], "has 3 links"),
])
def test_bad_requests_exit_2_with_one_line(capsys, argv, message):
    assert main(["model", "--theta2", "30", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and re.search(message, err), err
