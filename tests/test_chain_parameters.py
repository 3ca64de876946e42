"""Parameter files of N-link arms: links = N, every section in full for N != 2."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from flexarm import ParameterError, default_parameters, load_parameters
from flexarm.chain_parameters import MAX_LINKS, ChainParameters, load_chain_parameters

THREE_LINK = Path(__file__).parent / "data" / "three_link.toml"


def _write(tmp_path, text, name="arm.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_three_link_file_is_read_section_by_section():
    chain = load_chain_parameters(THREE_LINK)
    data = tomllib.loads(THREE_LINK.read_text(encoding="utf-8"))
    assert chain.n_links == 3
    for j in (1, 2, 3):
        for key, value in data[f"link{j}"].items():
            assert getattr(chain.link(j), key) == value
        for key, value in data[f"motor{j}"].items():
            assert getattr(chain.motor(j), key) == value
    assert chain.total_length == pytest.approx(0.5 + 0.54 + 0.3)
    assert chain.to_dict()["links"] == 3


def test_no_file_and_links_2_are_table_2_overridden_key_by_key(tmp_path):
    assert load_chain_parameters() == ChainParameters.from_arm(default_parameters())
    path = _write(tmp_path, "links = 2\n[link2]\ntip_mass = 0.5\n")
    chain = load_chain_parameters(path)
    assert chain.link(2).tip_mass == 0.5
    assert chain.link(1) == default_parameters().link1
    # the two-link loader takes the same file (links = 2 stated) and gives the same arm
    assert ChainParameters.from_arm(load_parameters(path)) == chain
    assert chain.to_arm() == load_parameters(path)


def test_every_missing_key_is_named_in_one_line(tmp_path):
    text = THREE_LINK.read_text(encoding="utf-8")
    text = text.replace("tip_offset = 0.020\n", "").replace("[motor3]", "[motor3]\n#")
    text = text.replace("gear_ratio = 66.0\ntorque_constant = 0.0171\n#", "#")
    path = _write(tmp_path, "\n".join(line for line in text.splitlines()
                                      if not line.startswith("viscous_friction")))
    with pytest.raises(ParameterError) as info:
        load_chain_parameters(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    assert "links = 3" in message and "Table 2" in message
    for key in ("link3.tip_offset", "motor1.viscous_friction", "motor2.viscous_friction",
                "motor3.viscous_friction"):
        assert key in message
    assert "link1.tip_offset" not in message


def test_a_single_link_file_needs_its_sections_in_full(tmp_path):
    path = _write(tmp_path, "links = 1\n[link1]\nlength = 0.5\n")
    with pytest.raises(ParameterError, match=r"missing: link1\.thickness, .*motor1\.rotor"):
        load_chain_parameters(path)


@pytest.mark.parametrize(("text", "message"), [
    ("links = 0\n", r"links = 0: must lie in \[1, 20\]"),
    (f"links = {MAX_LINKS + 1}\n", "must lie in"),
    ("links = 2.5\n", "must be an integer"),
    ("links = true\n", "must be an integer"),
    ('links = "3"\n', "must be an integer"),
    ("links = 3\n[link4]\nlength = 1.0\n", r"\[link4\]: unknown section for links = 3"),
    ("links = 1\n[link1]\nlenght = 1.0\n", r"link1\.lenght: unknown parameter"),
    ("links = 1\nlink1 = 3\n", "expected a table"),
])
def test_bad_files_are_refused_in_one_line(tmp_path, text, message):
    with pytest.raises(ParameterError, match=message):
        load_chain_parameters(_write(tmp_path, text))


def test_values_are_checked_with_the_two_link_rules(tmp_path):
    text = THREE_LINK.read_text(encoding="utf-8").replace("length = 0.300", "length = -0.3")
    with pytest.raises(ParameterError, match=r"link3\.length"):
        load_chain_parameters(_write(tmp_path, text))


def test_the_two_link_loader_refuses_another_link_count_by_name():
    with pytest.raises(ParameterError, match=r"links = 3: .*load_chain_parameters"):
        load_parameters(THREE_LINK)


def test_link_numbers_outside_the_chain_are_refused():
    chain = load_chain_parameters(THREE_LINK)
    for bad in (0, 4, True, 1.0):
        with pytest.raises(ParameterError, match="must be an integer in"):
            chain.link(bad)
    with pytest.raises(ParameterError, match="the two-link model needs links = 2"):
        chain.to_arm()


def test_missing_file_and_folder_are_refused(tmp_path):
    with pytest.raises(ParameterError, match="no such file"):
        load_chain_parameters(tmp_path / "absent.toml")
    with pytest.raises(ParameterError, match="folder"):
        load_chain_parameters(tmp_path)
