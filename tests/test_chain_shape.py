"""``flexarm shape`` on the closed loop of an N-link arm (a servo per joint)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flexarm.chain_parameters import load_chain_parameters
from flexarm.cli import main
from flexarm.compare.chain import chain_closed_loop_hz

ROOT = Path(__file__).parent.parent
ONE_LINK = str(ROOT / "data" / "single_link_example.toml")
THREE_LINK = str(ROOT / "tests" / "data" / "three_link.toml")


def _json(capsys, argv):
    assert main([*argv, "--format", "json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_two_links_with_kps_give_the_two_servo_shapers(capsys):
    # two implementations of the two-servo loop: flexarm.statespace.two_servo_loop on the
    # two-link solver (--kp --kp2) and servo_chain_model on the N-link one (--kps)
    two = _json(capsys, ["shape", "--theta2", "0,60", "--kp", "8.7", "--kp2", "43.9",
                         "--modes", "1,2", "--n-modes", "6"])
    chain = _json(capsys, ["shape", "--theta2", "0,60", "--kps", "8.7,43.9", "--modes",
                           "1,2", "--n-modes", "6"])
    for a, b in zip(two["shapers"], chain["shapers"], strict=True):
        assert b["frequency_hz"] == pytest.approx(a["frequency_hz"], rel=1e-9)
        assert b["times_s"] == pytest.approx(a["times_s"], rel=1e-8, abs=1e-12)
        assert b["amplitudes"] == pytest.approx(a["amplitudes"], rel=1e-7)


def test_single_link_shaper_is_on_the_lightly_damped_poles(capsys):
    out = _json(capsys, ["shape", "--params", ONE_LINK, "--theta2", "0", "--kp", "2",
                         "--modes", "1,2", "--shaper", "zv", "--n-modes", "6"])
    f, z = chain_closed_loop_hz(load_chain_parameters(ONE_LINK), [], [2.0], n_modes=6)
    light = f[z < 0.3]  # the 4.4 Hz pole, zeta 0.32, is the hub's, not a vibration mode
    shaper = out["shapers"][0]
    assert shaper["frequency_hz"] == pytest.approx(light[:2], rel=1e-12)
    assert any("one link" in note for note in shaper["notes"])
    # a ZV shaper of mode 1 alone: its second impulse at half the damped period
    one = _json(capsys, ["shape", "--params", ONE_LINK, "--theta2", "0", "--kp", "2",
                         "--modes", "1", "--shaper", "zv", "--n-modes", "6"])["shapers"][0]
    zeta = one["damping_ratio"][0]
    half = 0.5 / (light[0] * np.sqrt(1 - zeta**2))
    assert one["times_s"] == pytest.approx([0.0, half], rel=1e-12)


def test_three_links_sweep_theta2(capsys):
    out = _json(capsys, ["shape", "--params", THREE_LINK, "--theta2", "0:90:45", "--theta3",
                         "30", "--kps", "8.7,43.9,40", "--modes", "1", "--n-modes", "7"])
    assert [s["theta2_deg"] for s in out["shapers"]] == [0, 45, 90]
    assert len({s["frequency_hz"][0] for s in out["shapers"]}) == 3


@pytest.mark.parametrize("argv, words", [
    (["--params", THREE_LINK, "--theta2", "0", "--kps", "8.7,43.9"], "3 finite gains"),
    (["--params", ONE_LINK, "--theta2", "0", "--theta3", "10"], "--theta3"),
    (["--params", THREE_LINK, "--theta2", "0", "--kps", "1,1,1", "--kp2", "3"], "--kp2"),
])
def test_refusals(capsys, argv, words):
    assert main(["shape", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
