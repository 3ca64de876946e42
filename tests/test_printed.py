"""The printed boundary conditions: an independent boundary-value formulation.

With every correction applied, the 8x8 boundary-value determinant of eqs. (7)-(14) (a
different formulation: coefficients of eq. 4, no dynamic stiffness, no Wittrick-Williams)
must give the exact solver's frequencies; with the offsets zero, the printed equations are
already consistent and must give them too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import BARE

from flexarm import ParameterError
from flexarm.modes import eigenfrequencies
from flexarm.printed import CORRECTIONS, printed_eigenfrequencies

OFFSETS = {f"{lk}__{k}": 0.0 for lk in ("link1", "link2") for k in ("hub_offset", "tip_offset")}


@pytest.mark.parametrize("theta2_deg", [0, 37, 90])
@pytest.mark.parametrize("k1", [math.inf, 3.0], ids=["clamped", "spring"])
def test_corrected_printed_equations_are_the_exact_model(table2, theta2_deg, k1):
    th = math.radians(theta2_deg)
    exact = eigenfrequencies(table2, th, 3, shoulder_stiffness=k1).frequency_hz[0]
    bvp = printed_eigenfrequencies(table2, th, 3, corrections=CORRECTIONS,
                                   shoulder_stiffness=k1)
    # Brent on the determinant to 1e-14 against a 1e-12 bracket: 1e-10 is comfortable
    assert bvp == pytest.approx(exact, rel=1e-10)


def test_without_offsets_the_printed_equations_are_exact(table2):
    p = table2.replace(**OFFSETS)
    exact = eigenfrequencies(p, 1.1, 3, shoulder_stiffness=2.0).frequency_hz[0]
    printed = printed_eigenfrequencies(p, 1.1, 3, shoulder_stiffness=2.0)
    assert printed == pytest.approx(exact, rel=1e-10)


def test_printed_offsets_change_the_table2_frequencies(table2):
    exact = eigenfrequencies(table2, 0.0, 3).frequency_hz[0]
    printed = printed_eigenfrequencies(table2, 0.0, 3)
    # the missing continuity offsets stiffen modes 1 and 3 by several per cent (docs/model.md)
    assert np.all(np.abs(printed - exact) / exact > np.array([0.01, 0.001, 0.01]))


def test_bare_uniform_beam(table2):
    p = table2.replace(**BARE, link2__length=0.5, link2__beam_mass=0.121,
                       link2__flexural_rigidity=0.203)
    f = printed_eigenfrequencies(p, 0.0, 2)
    lam = p.total_length * (p.link1.mass_per_length * (2 * np.pi * f) ** 2
                            / p.link1.flexural_rigidity) ** 0.25
    assert lam == pytest.approx([1.875104068711961, 4.694091132974175], rel=1e-10)


def test_unknown_correction_is_refused(table2):
    with pytest.raises(ParameterError, match=r"corrections: unknown \['typo'\]"):
        printed_eigenfrequencies(table2, 0.0, 3, corrections=["typo"])


@pytest.mark.parametrize("k1", [math.inf, 3.0, 0.0], ids=["clamped", "spring", "free"])
def test_scan_ceiling_bounds_the_exact_frequencies(table2, k1):
    """The closed-form ceiling is above the exact solver's n-th frequency at every angle
    (Courant's minimax: a clamped elbow and bare beams raise every eigenvalue), so printed.py
    places its scan without calling the exact solver."""
    from flexarm.printed import _frequency_ceiling

    for n in (1, 3, 6):
        ceiling = _frequency_ceiling(table2, n)
        exact = eigenfrequencies(table2, np.radians([0, 45, 90, 135, 180]), n,
                                 shoulder_stiffness=k1).omega[:, -1]
        assert np.all(exact < ceiling)


def test_printed_does_not_import_a_solver():
    import ast

    import flexarm.printed as printed

    tree = ast.parse(open(printed.__file__, encoding="utf-8").read())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert not imported & {"flexarm.modes", "flexarm.fem", "flexarm.statespace"}
