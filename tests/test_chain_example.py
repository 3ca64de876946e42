"""The worked single-link example of docs/model.md: its table is what the solver gives."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from flexarm import servo
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import load_chain_parameters

ROOT = Path(__file__).parent.parent
EXAMPLE = ROOT / "data" / "single_link_example.toml"


def _table_rows():
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    block = text.split("<!-- single-link example table -->")[1].split("<!-- end of")[0]
    rows = [line.strip("|").split("|") for line in block.strip().splitlines()[2:]]
    return [[cell.strip() for cell in row] for row in rows]


def _number(cell):
    if cell.startswith("∞"):
        return math.inf
    return float(re.match(r"[0-9.]+", cell).group())


def test_the_single_link_table_is_the_solvers_output():
    # Values are printed to 4 significant digits: rel 5e-4 (plus 0 for the rigid mode).
    params = load_chain_parameters(EXAMPLE)
    rows = _table_rows()
    assert len(rows) == 6
    for row in rows:
        kp = _number(row[0])
        k = math.inf if math.isinf(kp) else servo.servo_stiffness(params.motor(1), kp)
        if not math.isinf(kp):
            assert k == pytest.approx(_number(row[1]), rel=5e-4, abs=1e-12)
        got = chain_eigenfrequencies(params, np.zeros((1, 0)), 3,
                                     joint_stiffness=[k]).frequency_hz[0]
        shown = np.array([_number(cell) for cell in row[2:]])
        assert got == pytest.approx(shown, rel=5e-4, abs=1e-12)


def test_the_clamped_example_is_the_textbook_cantilever():
    # Blevins Table 8-1: lambda = 1.87510407, 4.69409113, 7.85475744 (9 digits).
    params = load_chain_parameters(EXAMPLE)
    lam = chain_eigenfrequencies(params, np.zeros((1, 0)), 3).lam[0]
    assert lam == pytest.approx([1.87510407, 4.69409113, 7.85475744], rel=1e-8)
