"""The beam's exact dynamic stiffness against an independent construction and its limits."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm.dynamic_stiffness import (
    beam_dynamic_stiffness,
    clamped_clamped_count,
    field_coefficients,
    field_values,
)

EI, M, L = 0.2, 0.24, 0.5
BEAM = {"flexural_rigidity": EI, "mass_per_length": M, "length": L}


def _omega(x):
    return np.sqrt(EI / M) * (x / L) ** 2


def _reference(x):
    """D = B A^-1 in the classical sin/cos/sinh/cosh basis (fine for moderate x)."""
    b = x / L

    def rows(xx):
        xi = b * xx
        s, c, sh, ch = np.sin(xi), np.cos(xi), np.sinh(xi), np.cosh(xi)
        return [np.array([s, c, sh, ch]), b * np.array([c, -s, ch, sh]),
                b**2 * np.array([-s, -c, sh, ch]), b**3 * np.array([-c, s, ch, sh])]

    r0, r1 = rows(0.0), rows(L)
    a = np.array([r0[0], r0[1], r1[0], r1[1]])
    bf = EI * np.array([r0[3], -r0[2], -r1[3], r1[2]])
    return bf @ np.linalg.inv(a)


@pytest.mark.parametrize("x", [0.05, 0.5, 0.999, 1.001, 3.0, 4.7, 9.0, 15.0])
def test_matches_direct_inversion(x):
    # The direct inversion loses about x-dependent digits (cond(A) grows like e^x); 1e-9 is
    # what it can certify up to x = 15; small x exercises the Taylor branch.
    d = beam_dynamic_stiffness(_omega(x), **BEAM)
    ref = _reference(x)
    assert np.max(np.abs(d - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_static_limit_is_the_hermite_stiffness():
    k = EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L**2, -6 * L, 2 * L**2],
                              [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L**2, -6 * L, 4 * L**2]])
    assert np.allclose(beam_dynamic_stiffness(0.0, **BEAM), k, rtol=1e-15, atol=0)


def test_low_frequency_expansion_is_stiffness_minus_consistent_mass():
    # D = K - omega^2 M_consistent + O(omega^4): the standard consistent mass of the cubic.
    om = _omega(0.1)  # O(omega^4) term ~1e-7 relative; round-off ~1e-10
    mc = M * L / 420 * np.array([[156, 22 * L, 54, -13 * L],
                                 [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                                 [54, 13 * L, 156, -22 * L],
                                 [-13 * L, -3 * L**2, -22 * L, 4 * L**2]])
    d0 = beam_dynamic_stiffness(0.0, **BEAM)
    d = beam_dynamic_stiffness(om, **BEAM)
    assert np.allclose((d0 - d) / om**2, mc, rtol=1e-6, atol=0)


def test_symmetric_and_finite_at_high_frequency():
    for x in (50.0, 300.0, 700.0, 5000.0):  # cosh(700) ~ 1e304; the scaled form never forms it
        d = beam_dynamic_stiffness(_omega(x), **BEAM)
        assert np.all(np.isfinite(d)) and np.allclose(d, d.T, rtol=1e-14)


def test_clamped_clamped_count_against_roots():
    # Roots of cos x cosh x = 1 (Blevins, Table 8-1: 4.73004, 7.85320, 10.9956, 14.1372)
    roots = [4.730040745, 7.853204624, 10.99560784, 14.13716549]
    for n, r in enumerate(roots):
        assert clamped_clamped_count(r - 1e-6) == n
        assert clamped_clamped_count(r + 1e-6) == n + 1


@pytest.mark.parametrize("x", [0.0, 0.3, 1.9, 2.1, 12.0, 80.0])
def test_field_meets_its_ends_and_the_beam_equation(x):
    om = _omega(x)
    ends = np.array([0.3, -0.7, 1.1, 0.4])
    basis, c = field_coefficients(om, ends, **BEAM)
    got = [field_values(basis, c, np.array(p), omega=om, derivative=d, **BEAM) for p, d in
           [(0.0, 0), (0.0, 1), (L, 0), (L, 1)]]
    assert np.allclose(got, ends, atol=1e-12)
    # end forces of the field equal D d (consistency of field and stiffness)
    forces = [EI * field_values(basis, c, np.array(0.0), omega=om, derivative=3, **BEAM),
              -EI * field_values(basis, c, np.array(0.0), omega=om, derivative=2, **BEAM),
              -EI * field_values(basis, c, np.array(L), omega=om, derivative=3, **BEAM),
              EI * field_values(basis, c, np.array(L), omega=om, derivative=2, **BEAM)]
    ref = beam_dynamic_stiffness(om, **BEAM) @ ends
    assert np.allclose(forces, ref, rtol=1e-9, atol=1e-9 * np.max(np.abs(ref)))


def test_the_beam_properties_are_keyword_only():
    """EI, m and L are three floats a caller could swap: none is taken by position."""
    with pytest.raises(TypeError):
        beam_dynamic_stiffness(EI, M, L, 1.0)
    with pytest.raises(TypeError):
        field_coefficients(M, EI, L, 1.0, np.zeros(4))
    with pytest.raises(TypeError):
        field_values("hermite", np.zeros(4), M, EI, L, 1.0, np.array(0.0))
