"""Table 2 as data, validation of every key, user overrides (issue: parameters)."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from flexarm import ParameterError, default_parameters, load_parameters


def test_table2_values_are_the_published_ones(table2):
    # Table 2 of the paper, transcribed independently of the data file.
    assert table2.link1.length == 0.500 and table2.link2.length == 0.540
    assert table2.link1.flexural_rigidity == 0.203 and table2.link2.flexural_rigidity == 0.193
    assert table2.link1.hub_offset == pytest.approx(16e-3)
    assert table2.link2.tip_offset == pytest.approx(20e-3)
    assert table2.motor1.gear_ratio == 50 and table2.motor2.gear_ratio == 66
    assert table2.motor2.armature_resistance == 3.7
    assert table2.total_length == pytest.approx(1.04)


def test_dimensionless_groups_follow_table1(table2):
    g = table2.dimensionless()
    m1 = 0.121 / 0.5
    assert g.eta == pytest.approx(0.5 / 1.04)
    assert g.epsilon[0] == pytest.approx(0.0204 / (m1 * 1.04**3))
    assert g.eta_tip[0] == pytest.approx(0.61 / (m1 * 1.04))
    assert g.alpha[1] == pytest.approx((1.3e-4 + 0.224 * 0.020**2) / (0.129 / 0.54 * 1.04**3))
    assert g.z_mb == pytest.approx((0.129 + 0.224) / (m1 * 1.04))
    assert g.gamma == pytest.approx(0.193 / 0.203)


@pytest.mark.parametrize(
    ("change", "pattern"),
    [
        ({"link1__length": 0.0}, r"link1\.length = 0\.0: must be positive"),
        ({"link2__flexural_rigidity": -1.0}, r"link2\.flexural_rigidity = -1\.0: must be pos"),
        ({"link1__beam_mass": math.nan}, r"link1\.beam_mass = nan: must be finite"),
        ({"link2__tip_mass": math.inf}, r"link2\.tip_mass = inf: must be finite"),
        ({"link1__hub_inertia": -0.1}, r"link1\.hub_inertia = -0\.1: must not be negative"),
        ({"motor1__armature_resistance": 0.0}, r"motor1\.armature_resistance = 0\.0"),
        ({"link1__tip_offset": "abc"}, r"link1\.tip_offset = 'abc': not a number"),
        ({"link1__colour": 1.0}, r"link1\.colour: unknown parameter"),
    ],
    ids=["zero-length", "negative-EI", "nan-mass", "inf-mass", "negative-inertia",
         "zero-resistance", "text", "unknown-key"],
)
def test_bad_values_are_refused_with_key_and_value(change, pattern):
    with pytest.raises(ParameterError, match=pattern):
        default_parameters().replace(**change)


def test_user_file_overrides_key_by_key(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text("[link2]\ntip_mass = 0.5\n")
    p = load_parameters(f)
    assert p.link2.tip_mass == 0.5
    assert p.link2.tip_inertia == default_parameters().link2.tip_inertia


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[link3]\nlength = 1\n", r"mine\.toml: \[link3\]: unknown section"),
        ("[link1]\nlenght = 1\n", r"mine\.toml: link1\.lenght: unknown parameter"),
        ("[link1]\nlength = -2\n", r"mine\.toml: link1\.length = -2: must be positive"),
        ("[link1\nlength = 1\n", r"mine\.toml: not valid TOML"),
    ],
    ids=["unknown-section", "misspelt-key", "negative", "broken-toml"],
)
def test_bad_files_name_the_file_and_key(tmp_path, text, pattern):
    f = tmp_path / "mine.toml"
    f.write_text(text)
    with pytest.raises(ParameterError, match=pattern):
        load_parameters(f)


def test_missing_key_is_refused_without_defaults(table2):
    mapping = table2.to_dict()
    del mapping["motor2"]["gear_ratio"]
    with pytest.raises(ParameterError, match=r"motor2\.gear_ratio: missing"):
        type(table2).from_mapping(mapping)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ParameterError, match=r"nothere\.toml: no such file"):
        load_parameters(tmp_path / "nothere.toml")


def test_packaged_table_is_found_from_any_directory(tmp_path):
    code = "import flexarm; print(flexarm.default_parameters().link1.length)"
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "0.5"



@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("[link1]\nlength = " + "9" * 400 + "\n",
         r"mine\.toml: link1\.length = 9+\.\.\.9+: too large for a floating-point number"),
        ("[link1]\nlength = 5e-324\n",
         r"mine\.toml: link1\.length = 5e-324: outside the range the solvers can take"),
        ("[link1]\nlength = 1e13\n", r"link1\.length = 10000000000000\.0: outside the range"),
        ("[link2]\ntip_mass = 1e-300\n", r"link2\.tip_mass = 1e-300: outside .* or 0$"),
        ("[link1]\nlength = " + "[" * 5000 + "1" + "]" * 5000 + "\n",
         r"mine\.toml: not a parameter file: arrays or tables nested too deeply"),
        ("[link1]\nlength = [[[[[[1]]]]]]\n", r"link1\.length = \[\[\[\.\.\.\]\]\]: not a number"),
    ],
    ids=["400-digit-integer", "subnormal-length", "huge-length", "tiny-mass", "deep-nesting",
         "nested-array"],
)
def test_values_the_numerics_cannot_take_are_refused_by_key(tmp_path, text, pattern):
    """Issue 8: each of these raised OverflowError, ZeroDivisionError or RecursionError."""
    f = tmp_path / "mine.toml"
    f.write_text(text)
    with pytest.raises(ParameterError, match=pattern):
        load_parameters(f)


def test_zero_and_bounds_of_nonnegative_values_are_accepted(table2):
    p = table2.replace(link2__tip_mass=0.0, link1__hub_offset=1e-12, link1__length=1e-6)
    assert (p.link2.tip_mass, p.link1.hub_offset, p.link1.length) == (0.0, 1e-12, 1e-6)
