"""``flexarm plan`` for a single flexible link and a three-link arm (flexarm.plan_chain),
in-process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flexarm.cli import main

ROOT = Path(__file__).parent.parent
ONE_LINK = str(ROOT / "data" / "single_link_example.toml")
THREE_LINK = str(ROOT / "tests" / "data" / "three_link.toml")
BASE = ["plan", "--params", ONE_LINK, "--kp", "2", "--resolutions", "0.1", "--n-modes", "2",
        "--sample-rate", "200", "--noise-band", "0:60", "--band", "10:70",
        "--sensor", "g=link1:0.01:strain", "--channel", "g"]


def test_single_link_plan_on_the_strain_gauge(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main([*BASE, "--durations", "60", "--seeds", "3", "--out", str(out),
                 "--format", "json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    # the reference: the oscillatory poles of `flexarm model` (control's pole extraction)
    assert main(["model", "--params", ONE_LINK, "--kp", "2", "--n-modes",
                 "8", "--format", "json"]) == 0
    poles = [p["frequency_hz"] for p in json.loads(capsys.readouterr().out)["poles"]]
    in_band = [f for f in poles if 10 <= f <= 70]
    assert [m["reference_hz"] for m in payload["modes"]] == pytest.approx(in_band[:2],
                                                                           rel=1e-9)
    for mode in payload["modes"]:
        row = mode["by_duration"][0]
        # lightly damped modes of 60 s records: found in every seed, error far inside 0.5 %
        assert row["n"] == 3 and row["found"] == 1.0 and row["p95"] < 1e-4
        assert mode["shortest_duration_s"] == 60.0
    assert json.loads((out / "plan_chain.json").read_text())["n_links"] == 1


@pytest.mark.parametrize("argv, words", [
    (["--workers", "2"], "--workers"),
    (["--resume"], "--resume"),
])
def test_single_link_plan_refusals(tmp_path, capsys, argv, words):
    code = main([*BASE, "--durations", "60", "--seeds", "3", "--out", str(tmp_path / "p"),
                 *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err


THREE = ["plan", "--params", THREE_LINK, "--kps", "2,2,2", "--resolutions", "0.05",
         "--n-modes", "2", "--sample-rate", "40", "--noise-band", "0:15", "--band", "1:10"]


def test_three_link_plan_at_one_configuration(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main([*THREE, "--theta2", "30", "--theta3", "45", "--durations", "120",
                 "--seeds", "2", "--out", str(out), "--format", "json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["n_links"] == 3
    assert (payload["theta2_deg"], payload["theta3_deg"]) == (30.0, 45.0)
    # the reference: the closed-loop poles `flexarm model` gives at that configuration
    assert main(["model", "--params", THREE_LINK, "--kps", "2,2,2", "--theta2", "30",
                 "--theta3", "45", "--n-modes", "8", "--format", "json"]) == 0
    poles = [p["frequency_hz"] for p in json.loads(capsys.readouterr().out)["poles"]]
    in_band = [f for f in poles if 1 <= f <= 10]
    assert [m["reference_hz"] for m in payload["modes"]] == pytest.approx(in_band[:2],
                                                                           rel=1e-9)
    # 120 s records: both modes found in every seed; the 4.83 Hz mode (about 100 cycles
    # per averaging segment) far inside 0.1 %, measured 2e-6 on 300 s records
    assert all(m["by_duration"][0]["found"] == 1.0 for m in payload["modes"])
    assert payload["modes"][1]["by_duration"][0]["p95"] < 1e-3
    assert json.loads((out / "plan_chain.json").read_text())["theta3_deg"] == 45.0


@pytest.mark.parametrize("argv, words", [
    (["--theta2", "0:30:15", "--theta3", "10"], "--theta2: a plan of an arm of 3 links"),
    (["--theta2", "30", "--theta3", "10,20"], "--theta3: a plan is of one configuration"),
    (["--theta2", "30", "--theta4", "10"], "has 3 links"),
])
def test_three_link_plan_refusals(tmp_path, capsys, argv, words):
    code = main([*THREE, *argv, "--durations", "60", "--seeds", "2",
                 "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "p").exists()


def test_three_link_plan_says_an_angle_left_at_zero(tmp_path, capsys):
    assert main([*THREE, "--theta2", "30", "--durations", "60", "--seeds", "2",
                 "--out", str(tmp_path / "p"), "--format", "json"]) == 0
    notes = json.loads(capsys.readouterr().out)["notes"]
    assert "--theta3 not given: theta3 = 0 deg" in notes


def test_plan_refuses_n_link_options_without_a_file(tmp_path, capsys):
    assert main(["plan", "--channel", "g", "--out", str(tmp_path / "q")]) == 2
    assert "N-link parameter file" in capsys.readouterr().err
