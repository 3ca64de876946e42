"""``flexarm plan`` for a single flexible link and a three-link arm (flexarm.plan_chain),
in-process."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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
    assert [m["reference_hz"] for m in payload["rows"]] == pytest.approx(in_band[:2],
                                                                          rel=1e-9)
    assert payload["configurations"] == [{"configuration": 1}]
    for mode in payload["rows"]:
        row = mode["by_duration"][0]
        # lightly damped modes of 60 s records: found in every seed, error far inside 0.5 %
        assert row["n"] == 3 and row["found"] == 1.0 and row["p95"] < 1e-4
        assert mode["shortest_duration_s"] == 60.0
    assert [w["shortest_duration_s"] for w in payload["worst"]] == [60.0, 60.0]
    assert json.loads((out / "plan_chain.json").read_text()) == payload


@pytest.mark.parametrize("argv, words", [
    (["--workers", "2"], "--workers"),
    (["--resume"], "--resume"),
    (["--theta2", "0,30"], "--theta2: the arm of"),  # a single link has no joint angle
    (["--theta3", "10"], "has 1 link"),
])
def test_single_link_plan_refusals(tmp_path, capsys, argv, words):
    code = main([*BASE, "--durations", "60", "--seeds", "3", "--out", str(tmp_path / "p"),
                 *argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "p").exists()


THREE = ["plan", "--params", THREE_LINK, "--kps", "2,2,2", "--resolutions", "0.05",
         "--n-modes", "2", "--sample-rate", "40", "--noise-band", "0:15", "--band", "1:10"]


def test_three_link_plan_at_one_configuration(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main([*THREE, "--theta2", "30", "--theta3", "45", "--durations", "120",
                 "--seeds", "2", "--out", str(out), "--format", "json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["n_links"] == 3
    assert payload["configurations"] == [{"configuration": 1, "theta2_deg": 30.0,
                                          "theta3_deg": 45.0}]
    # the reference: the closed-loop poles `flexarm model` gives at that configuration
    assert main(["model", "--params", THREE_LINK, "--kps", "2,2,2", "--theta2", "30",
                 "--theta3", "45", "--n-modes", "8", "--format", "json"]) == 0
    poles = [p["frequency_hz"] for p in json.loads(capsys.readouterr().out)["poles"]]
    in_band = [f for f in poles if 1 <= f <= 10]
    assert [m["reference_hz"] for m in payload["rows"]] == pytest.approx(in_band[:2],
                                                                          rel=1e-9)
    # 120 s records: both modes found in every seed; the 4.83 Hz mode (about 100 cycles
    # per averaging segment) far inside 0.1 %, measured 2e-6 on 300 s records
    assert all(m["by_duration"][0]["found"] == 1.0 for m in payload["rows"])
    assert payload["rows"][1]["by_duration"][0]["p95"] < 1e-3
    saved = json.loads((out / "plan_chain.json").read_text())
    assert saved["configurations"][0]["theta3_deg"] == 45.0


SWEEP = ["plan", "--params", THREE_LINK, "--kps", "2,2,2", "--resolutions", "0.2",
         "--n-modes", "2", "--sample-rate", "100", "--noise-band", "0:15", "--band", "1:10",
         "--theta2", "0,60", "--theta3", "0:30:30", "--durations", "20", "--seeds", "2"]


def _in_band(theta2_deg, theta3_deg):
    from flexarm.chain_parameters import load_chain_parameters
    from flexarm.compare.chain import chain_closed_loop_hz

    f, _ = chain_closed_loop_hz(load_chain_parameters(THREE_LINK),
                                np.radians([theta2_deg, theta3_deg]), [2, 2, 2], n_modes=8)
    return f[(f >= 1) & (f <= 10)][:2]


def test_three_link_plan_over_a_product_of_angles_in_json(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main([*SWEEP, "--out", str(out), "--format", "json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    product = [(0.0, 0.0), (0.0, 30.0), (60.0, 0.0), (60.0, 30.0)]
    assert [(c["theta2_deg"], c["theta3_deg"]) for c in payload["configurations"]] == product
    assert payload["joint_angle_names"] == ["theta2_deg", "theta3_deg"]
    rows = payload["rows"]
    assert len(rows) == 4 * 1 * 2  # configuration x resolution x mode
    for c, angles in enumerate(product):
        mine = [r for r in rows if r["configuration"] == c + 1]
        assert all((r["theta2_deg"], r["theta3_deg"]) == angles for r in mine)
        assert [r["mode"] for r in mine] == [1, 2]
        # each configuration's own closed-loop poles (the poles move: 1.60 Hz at 0/0,
        # 1.42 Hz at 60/0), to round-off
        assert [r["reference_hz"] for r in mine] == pytest.approx(_in_band(*angles),
                                                                  rel=1e-12)
    assert [w["mode"] for w in payload["worst"]] == [1, 2]
    assert json.loads((out / "plan_chain.json").read_text()) == payload


def test_three_link_plan_over_a_product_of_angles_as_a_table(tmp_path, capsys):
    assert main([*SWEEP, "--out", str(tmp_path / "plan")]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = lines.index(next(x for x in lines if x.split()[:2] == ["theta2_deg", "theta3_deg"]))
    assert lines[head].split()[:6] == ["theta2_deg", "theta3_deg", "resolution_hz", "mode",
                                       "reference_hz", "shortest_s"]
    table = [x.split() for x in lines[head + 1:head + 9]]
    assert [(t[0], t[1], t[3]) for t in table] == [
        (a, b, m) for a in ("0", "60") for b in ("0", "30") for m in ("1", "2")]
    assert float(table[4][4]) == pytest.approx(_in_band(60, 0)[0], abs=1e-5)  # 5 decimals
    worst = lines.index(next(x for x in lines if x.startswith("# worst case per mode")))
    assert lines[worst + 1].split() == ["mode", "theta2_deg", "theta3_deg", "resolution_hz",
                                        "shortest_s"]
    assert [x.split()[0] for x in lines[worst + 2:worst + 4]] == ["1", "2"]


@pytest.mark.parametrize("argv, words", [
    (["--theta2", "30", "--theta4", "10"], "has 3 links"),
    (["--theta2", "30", "--base-seed", "-1"], "--base-seed -1: a whole number >= 0"),
    (["--theta2", "0:90:1", "--theta3", "0:90:30"],
     "364 configuration x resolution cells (364 configurations x 1 resolutions), more "
     "than 200"),
    (["--theta3", "0:90:30", "--resolutions",  # --theta2 not given: 0:90:15, 7 angles
      "0.05,0.1,0.2,0.3,0.4,0.5,0.6,0.8"],
     "224 configuration x resolution cells (28 configurations x 8 resolutions)"),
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
