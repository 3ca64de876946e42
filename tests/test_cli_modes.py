"""``flexarm modes``: formats, options, and one-line refusals with exit status 2."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from flexarm import servo
from flexarm.cli import main
from flexarm.modes import eigenfrequencies


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_json_layout_and_values(capsys, table2):
    out = _json(capsys, ["modes", "--theta2", "0,45,90", "--n-modes", "3", "--format", "json"])
    assert out["theta2_deg"] == [0.0, 45.0, 90.0]
    ref = eigenfrequencies(table2, np.radians([0, 45, 90]), 3)
    assert np.array(out["frequencies_hz"]) == pytest.approx(ref.frequency_hz, rel=1e-12)
    assert np.array(out["lambda"]) == pytest.approx(ref.lam, rel=1e-12)


def test_range_and_servo_gain(capsys, table2):
    out = _json(capsys, ["modes", "--theta2", "0:90:30", "--kp", "8.7", "--format", "json"])
    assert out["theta2_deg"] == [0.0, 30.0, 60.0, 90.0]
    k1 = servo.servo_stiffness(table2.motor1, 8.7)
    assert out["shoulder_stiffness_n_m_per_rad"] == pytest.approx(k1)
    ref = eigenfrequencies(table2, np.radians(out["theta2_deg"]), 3, shoulder_stiffness=k1)
    assert np.array(out["frequencies_hz"]) == pytest.approx(ref.frequency_hz, rel=1e-12)


def test_free_hub_and_elbow_spring(capsys):
    out = _json(capsys, ["modes", "--theta2", "30", "--shoulder", "free", "--elbow-stiffness",
                         "50", "--format", "json"])
    assert out["frequencies_hz"][0][0] == 0.0 and out["rigid_body"][0][0] is True
    assert out["elbow_stiffness_n_m_per_rad"] == 50.0


def test_fem_method_agrees(capsys):
    a = _json(capsys, ["modes", "--theta2", "60", "--format", "json"])
    b = _json(capsys, ["modes", "--theta2", "60", "--method", "fem", "--format", "json"])
    # FE default mesh: < 1e-7 for the first three modes (docs/fem.md)
    assert np.array(b["frequencies_hz"]) == pytest.approx(np.array(a["frequencies_hz"]),
                                                          rel=1e-6)


def test_table_and_csv(capsys):
    assert main(["modes", "--theta2", "0,90"]) == 0
    table = capsys.readouterr().out
    assert "shoulder clamped" in table and "0.925107" in table  # mode 2 at 0 deg [Hz]
    assert main(["modes", "--theta2", "0,90", "--format", "csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("theta2_deg,f1_hz") and len(lines) == 3


def test_params_file_override(capsys, tmp_path, table2):
    f = tmp_path / "heavy.toml"
    f.write_text("[link2]\ntip_mass = 1.0\n")
    out = _json(capsys, ["modes", "--theta2", "0", "--params", str(f), "--format", "json"])
    ref = eigenfrequencies(table2.replace(link2__tip_mass=1.0), 0.0, 3).frequency_hz
    assert np.array(out["frequencies_hz"]) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["--theta2", "abc"], r"--theta2: 'abc': expected angles"),
        (["--theta2", "90:0:15"], r"step > 0 and stop >= start"),
        (["--n-modes", "0"], r"--n-modes: '0': expected a positive whole number"),
        (["--kp", "-1"], r"--kp: '-1': expected a number >= 0"),
        (["--kp", "1", "--shoulder", "clamped"], r"not allowed with argument"),
        (["--params", "/nonexistent/p.toml"], r"/nonexistent/p\.toml: no such file"),
        (["--method", "magic"], r"invalid choice: 'magic'"),
    ],
    ids=["angle-text", "angle-range", "n-modes", "negative-kp", "two-shoulders",
         "missing-params", "method"],
)
def test_bad_arguments_exit_2_with_one_line(capsys, argv, pattern):
    with pytest.raises(SystemExit) as exc:
        code = main(["modes", *argv])
        raise SystemExit(code)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert re.search(pattern, err[0]), err[0]
    assert "Traceback" not in err[0]


def test_bad_params_value_is_one_line(capsys, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[link1]\nlength = -0.5\n")
    assert main(["modes", "--params", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"flexarm modes: error: {f}: link1.length = -0.5: must be positive"]
