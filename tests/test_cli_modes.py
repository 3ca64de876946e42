"""``flexarm modes``: formats, options, and one-line refusals with exit status 2."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from flexarm import servo
from flexarm.cli import main
from flexarm.cli._common import display_number, emit_json, join_negative_values, plural
from flexarm.modes import eigenfrequencies


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_json_layout_and_values(capsys, table2):
    out = _json(capsys, ["modes", "--theta2", "0,45,90", "--n-modes", "3", "--format", "json"])
    assert out["theta2_deg"] == [0.0, 45.0, 90.0]
    ref = eigenfrequencies(table2, np.radians([0, 45, 90]), 3)
    assert np.array(out["frequency_hz"]) == pytest.approx(ref.frequency_hz, rel=1e-12)
    assert np.array(out["lambda"]) == pytest.approx(ref.lam, rel=1e-12)


def test_range_and_servo_gain(capsys, table2):
    out = _json(capsys, ["modes", "--theta2", "0:90:30", "--kp", "8.7", "--format", "json"])
    assert out["theta2_deg"] == [0.0, 30.0, 60.0, 90.0]
    k1 = servo.servo_stiffness(table2.motor1, 8.7)
    assert out["shoulder_stiffness_n_m_per_rad"] == pytest.approx(k1)
    ref = eigenfrequencies(table2, np.radians(out["theta2_deg"]), 3, shoulder_stiffness=k1)
    assert np.array(out["frequency_hz"]) == pytest.approx(ref.frequency_hz, rel=1e-12)


def test_free_hub_and_elbow_spring(capsys):
    out = _json(capsys, ["modes", "--theta2", "30", "--shoulder", "free", "--elbow-stiffness",
                         "50", "--format", "json"])
    assert out["frequency_hz"][0][0] == 0.0 and out["rigid_body"][0][0] is True
    assert out["elbow_stiffness_n_m_per_rad"] == 50.0


def test_fem_method_agrees(capsys):
    a = _json(capsys, ["modes", "--theta2", "60", "--format", "json"])
    b = _json(capsys, ["modes", "--theta2", "60", "--method", "fem", "--format", "json"])
    # FE default mesh: < 1e-7 for the first three modes (docs/fem.md)
    assert np.array(b["frequency_hz"]) == pytest.approx(np.array(a["frequency_hz"]),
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
    assert np.array(out["frequency_hz"]) == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["--theta2", "abc"], r"--theta2: 'abc': expected angles"),
        (["--theta2", "90:0:15"], r"step > 0 and stop >= start"),
        (["--n-modes", "0"], r"--n-modes: '0': expected a whole number from 1 to 1000"),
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


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["modes", "--theta2", "-30:30:15"], ["modes", "--theta2=-30:30:15"]),
        (["modes", "--theta2", "-30,0"], ["modes", "--theta2=-30,0"]),
        (["modes", "--theta2", "-1.5e1"], ["modes", "--theta2=-1.5e1"]),
        (["modes", "--theta2", "-.5,.5"], ["modes", "--theta2=-.5,.5"]),
        (["modes", "--theta2", "30", "-h"], ["modes", "--theta2", "30", "-h"]),
        (["modes", "--theta2", "--n-modes", "2"], ["modes", "--theta2", "--n-modes", "2"]),
        (["modes", "--theta2=-5", "-1"], ["modes", "--theta2=-5", "-1"]),
        (["identify", "--", "--band", "-1"], ["identify", "--", "--band", "-1"]),
        (["modes", "--theta2", "-30:x"], ["modes", "--theta2", "-30:x"]),
    ],
    ids=["range", "list", "exponent", "leading-dot", "help-flag-kept", "option-kept",
         "already-joined", "after-double-dash", "not-a-number"],
)
def test_join_negative_values(argv, expected):
    assert join_negative_values(argv) == expected


def test_negative_angles_in_lists_and_ranges(capsys, table2):
    out = _json(capsys, join_negative_values(["modes", "--theta2", "-30:30:15", "--format",
                                              "json"]))
    assert out["theta2_deg"] == [-30.0, -15.0, 0.0, 15.0, 30.0]
    out = _json(capsys, join_negative_values(["modes", "--theta2", "-30,0", "--format",
                                              "json"]))
    # theta2 -> -theta2 is a mirror image of the arm: the same frequencies (docs/model.md)
    ref = eigenfrequencies(table2, np.radians([30, 0]), 3).frequency_hz
    assert np.array(out["frequency_hz"]) == pytest.approx(ref, rel=1e-9)


def test_angles_shown_rounded(capsys):
    # 0.1 + 2 * 0.1 is 0.30000000000000004 in floating point; shown as 0.3
    out = _json(capsys, ["modes", "--theta2", "0.1:0.3:0.1", "--format", "json"])
    assert out["theta2_deg"] == [0.1, 0.2, 0.3]
    assert main(["modes", "--theta2", "0.1:0.3:0.1", "--format", "csv"]) == 0
    assert [line.split(",")[0] for line in capsys.readouterr().out.splitlines()[1:]] == [
        "0.1", "0.2", "0.3"]


def test_display_number_and_plural():
    assert display_number(np.degrees(np.radians(30.0))) == 30.0
    assert display_number(29.999999999999996) == 30.0
    assert display_number(0.1 + 0.2) == 0.3
    assert display_number(1.234567890123456) == 1.23456789012  # 12 significant figures
    assert display_number(float("nan")) != display_number(float("nan"))  # NaN passes
    assert (plural(1, "mode"), plural(0, "mode"), plural(2, "axis", "axes")) == (
        "1 mode", "0 modes", "2 axes")


def test_fem_mesh_option(capsys, table2):
    coarse = _json(capsys, ["modes", "--theta2", "0", "--method", "fem", "--n-elements", "4",
                            "--format", "json"])
    assert coarse["n_elements"] == 4
    exact = eigenfrequencies(table2, 0.0, 3).frequency_hz[0]
    error = abs(np.array(coarse["frequency_hz"][0]) / exact - 1)
    # 4 Hermite elements per link: mode 3 errs by more than the 48-element mesh (< 1e-7,
    # docs/fem.md) but the mesh is still a fair model (error falls as n^-4)
    assert 1e-7 < error[2] < 1e-2


@pytest.mark.parametrize(
    ("argv", "pattern"),
    [
        (["--method", "fem", "--n-modes", "1000"],
         r"--n-modes 1000: the finite-element model with --n-elements 48 has only \d+ "
         r"degrees of freedom; use --n-elements \d+ or more"),
        (["--n-elements", "8"], r"--n-elements 8: applies to --method fem only"),
        (["--method", "fem", "--n-elements", "0"],
         r"--n-elements: '0': expected a whole number from 1 to 400"),
    ],
    ids=["fem-too-many-modes", "mesh-without-fem", "zero-elements"],
)
def test_fem_mesh_refusals(capsys, argv, pattern):
    try:
        status = main(["modes", "--theta2", "0", *argv])
    except SystemExit as exc:
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(pattern, err[0]), err


def test_json_never_writes_nan(capsys):
    emit_json({"a": float("nan"), "b": [1.0, np.inf, np.float64(-np.inf)], "notes": []})
    out = json.loads(capsys.readouterr().out)  # strict JSON: no NaN/Infinity tokens
    assert out["a"] is None and out["b"] == [1.0, None, None]
    assert out["notes"] == ["not a finite number, written as null: a, b[1], b[2]"]
    emit_json({"x": np.array([np.nan])})  # no notes list: still valid JSON
    assert json.loads(capsys.readouterr().out) == {"x": [None]}


def test_help_has_no_markup_and_explains_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["modes", "--help"])
    text = capsys.readouterr().out
    assert not re.search(r"``|:func:|:mod:|:class:|:math:", text)
    # every option line in the help is followed by an explanation
    parser_actions = [a for a in _modes_parser()._actions if a.option_strings]
    assert all(a.help for a in parser_actions), [a.dest for a in parser_actions if not a.help]


def _modes_parser():
    import argparse

    from flexarm.cli import modes

    sub = argparse.ArgumentParser().add_subparsers()
    modes.register(sub)
    return sub.choices["modes"]
