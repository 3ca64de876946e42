"""The N-link exact solver against the two-link solver, closed forms, limits and the FE model.

Closed forms are solved here with scipy.optimize.brentq on the classical characteristic
equations; the finite-element model (flexarm.fem.fe_chain_modes) shares no code with the
exact solver (flexarm.chain).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from two_link_reference import _two_link_assembly, reference_eigenfrequencies

from flexarm import ParameterError, default_parameters
from flexarm.chain import (
    chain_eigenfrequencies,
    chain_mode_count,
    chain_modes,
)
from flexarm.chain_parameters import ChainParameters, load_chain_parameters
from flexarm.fem import (
    fe_chain_eigenfrequencies,
    fe_chain_matrices,
    fe_chain_modes,
    fe_matrices,
)
from flexarm.modes import system_modes

DEG = np.pi / 180
THREE_LINK = Path(__file__).parent / "data" / "three_link.toml"
INF = math.inf

# Blevins, Formulas for Natural Frequency and Mode Shape (1979), Table 8-1: clamped-free
BLEVINS_CLAMPED_FREE = [1.87510407, 4.69409113, 7.85475744, 10.99554073]


def _roots(func, n, step=0.02, start=1e-3):
    """The first n sign changes of func on (start, ...), refined by brentq."""
    out, a = [], start
    while len(out) < n:
        b = a + step
        if func(a) * func(b) < 0:
            out.append(brentq(func, a, b, xtol=1e-15, rtol=1e-15))
        a = b
    return np.array(out)


def _bare(link, **changes):
    """A link without bodies and offsets (and with ``changes``)."""
    bare = dict(hub_inertia=0.0, tip_mass=0.0, tip_inertia=0.0, hub_offset=0.0,
                tip_offset=0.0)
    return dataclasses.replace(link, **{**bare, **changes})


@pytest.fixture(scope="module")
def two() -> ChainParameters:
    return ChainParameters.from_arm(default_parameters())


@pytest.fixture(scope="module")
def three() -> ChainParameters:
    return load_chain_parameters(THREE_LINK)


# --- N = 2 is today's two-link solver -------------------------------------------------------

TWO_LINK_CASES = [
    pytest.param(INF, INF, id="clamped-locked"),
    pytest.param(0.0, INF, id="free-locked"),
    pytest.param(0.0, 0.0, id="free-free"),
    pytest.param(3.0, 5.0, id="springs"),
    pytest.param(INF, 0.0, id="clamped-free-elbow"),
    pytest.param(40.0, INF, id="servo-locked"),
]


@pytest.mark.parametrize(("k1", "k2"), TWO_LINK_CASES)
def test_two_links_give_the_two_link_solver_frequencies_to_1e_12(two, k1, k2):
    # The frozen two-link solver (tests/two_link_reference.py: its own assembly in psi0,
    # v_E, psi1, psi2, w2(L2), w2'(L2) and its own bisection) brackets each root to 1e-12
    # relative and returns the bracket's midpoint, the chain solver to better than 1e-14:
    # they agree to 1e-12 (measured 5e-13).
    angles = np.radians([-75.0, -10.0, 0.0, 15.0, 45.0, 89.0, 90.0, 135.0])
    chain = chain_eigenfrequencies(two, angles[:, None], 6, joint_stiffness=[k1, k2])
    omega, rigid = reference_eigenfrequencies(default_parameters(), angles, 6,
                                              shoulder_stiffness=k1, elbow_stiffness=k2)
    assert np.array_equal(chain.rigid_body, rigid)
    assert chain.omega[~rigid] == pytest.approx(omega[~rigid], rel=1e-12, abs=0)
    assert np.all(chain.omega[rigid] == 0.0)


@pytest.mark.parametrize(("k1", "k2"), [(INF, INF), (3.0, 5.0), (0.0, INF), (INF, 0.0)])
def test_two_link_mode_vectors_are_null_vectors_of_the_reference_assembly(k1, k2):
    # system_modes (the chain solver's modes in the two-link coordinates psi0, v_E, psi1,
    # psi2, w2(L2), w2'(L2)) against the frozen assembly of those coordinates: each DOF
    # vector must be a null vector of its K(omega_i), |K q| / (|K| |q|) at round-off
    # (measured below 1e-12; 1e-10 leaves room for cond K ~ 1e4 and the root's 1e-12).
    params = default_parameters()
    modes = system_modes(params, 0.7, 5, shoulder_stiffness=k1, elbow_stiffness=k2)
    asm = _two_link_assembly(params, np.array([0.7]), k1, k2)
    assert modes.dof_names == asm.dof_names
    for i in np.nonzero(~modes.rigid_body)[0]:
        k = asm.matrix(np.array([modes.omega[i]]))[0]
        q = modes.dof_vectors[i]
        scale = 1.0 / np.sqrt(np.abs(np.diag(k)))  # rotations and displacements alike
        ks = k * scale[:, None] * scale[None, :]
        qs = q / scale
        assert np.linalg.norm(ks @ qs) <= 1e-10 * np.linalg.norm(ks, 2) * np.linalg.norm(qs)


# --- N = 1: the classical clamped beam ------------------------------------------------------

def test_one_bare_link_gives_blevins_clamped_free_values():
    # Table values to their 9 printed digits (relative 1e-8 covers the rounding).
    link = _bare(default_parameters().link1)
    one = ChainParameters((link,), (default_parameters().motor1,))
    lam = chain_eigenfrequencies(one, np.zeros((1, 0)), 4).lam[0]
    assert lam == pytest.approx(BLEVINS_CLAMPED_FREE, rel=1e-8)


def test_fe_of_one_bare_link_converges_to_blevins_clamped_free_values():
    # The FE model of a single link (no joint angle: an empty (n_configs, 0) array) against
    # Blevins' table: Hermite cubics are admissible, so each frequency lies above the
    # exact one, by (lambda / n)^4 times 6.6e-4..6.9e-4 (measured, modes 1-4, 6-24
    # elements); bound 1e-3 (lambda / n)^4, and the error falls as h^4 (16x per halving,
    # 14-18 allowed: the constant drifts by 5 % between these meshes).
    link = _bare(default_parameters().link1)
    one = ChainParameters((link,), (default_parameters().motor1,))
    lam = np.array(BLEVINS_CLAMPED_FREE)
    exact = lam**2 * np.sqrt(link.flexural_rigidity
                             / (link.mass_per_length * link.length**4)) / (2 * np.pi)
    errors = []
    for n in (12, 24):
        hz = fe_chain_eigenfrequencies(one, np.zeros((2, 0)), 4, n_elements=n)
        assert hz.shape == (2, 4)
        error = hz[0] / exact - 1
        assert np.all(error > 0)
        assert np.all(error < 1e-3 * (lam / n) ** 4)
        errors.append(error)
    assert np.all((errors[0] / errors[1] > 14) & (errors[0] / errors[1] < 18))
    with pytest.raises(ParameterError, match="no joint angle"):
        fe_chain_eigenfrequencies(one, [0.3], 2, n_elements=4)


@pytest.mark.parametrize(("mu", "j"), [(0.5, 0.0), (1.0, 0.02), (0.2, 0.1)])
def test_one_link_with_a_tip_body_solves_the_classical_frequency_equation(mu, j):
    # Cantilever with tip mass M = mu m L and rotary inertia J = j m L^3 (Laura, Pombo &
    # Susemihl, J. Sound Vib. 37, 1974; Blevins Table 8-1 case 10 for J = 0):
    #   1 + c C + l mu (c S - s C) - l^3 j (C s + S c) + l^4 mu j (1 - c C) = 0,
    # divided by C = cosh l. brentq to 1e-15; the solver's 1e-12 bracket gives 1e-10.
    base = default_parameters().link1
    m, length = base.mass_per_length, base.length
    link = _bare(base, tip_mass=mu * m * length, tip_inertia=j * m * length**3)
    one = ChainParameters((link,), (default_parameters().motor1,))

    def equation(x):
        s, c, sh, ch = np.sin(x), np.cos(x), np.sinh(x), np.cosh(x)
        return (1 + c * ch + x * mu * (c * sh - s * ch) - x**3 * j * (ch * s + sh * c)
                + x**4 * mu * j * (1 - c * ch)) / ch

    lam = chain_eigenfrequencies(one, np.zeros((1, 0)), 4).lam[0]
    assert lam == pytest.approx(_roots(equation, 4), rel=1e-10)


# --- limits ---------------------------------------------------------------------------------

@pytest.mark.parametrize("lengths", [(0.3, 0.5, 0.2), (0.4, 0.4), (0.25, 0.25, 0.25, 0.25)],
                         ids=["three", "two", "four"])
def test_straight_bare_chain_is_one_beam_of_the_summed_length(lengths):
    # Joints at 0 deg, no offsets, no joint bodies, equal EI and m: a uniform cantilever of
    # length sum(L_j), lambda = beta L with L the summed length (Blevins, 9 digits).
    base = default_parameters().link1
    m = base.mass_per_length
    links = tuple(_bare(base, length=lj, beam_mass=m * lj) for lj in lengths)
    chain = ChainParameters(links, (default_parameters().motor1,) * len(links))
    lam = chain_eigenfrequencies(chain, np.zeros((1, len(links) - 1)), 4).lam[0]
    assert lam == pytest.approx(BLEVINS_CLAMPED_FREE, rel=1e-8)


def _stub_arm(factor):
    """Table 2's links 1 and 2 (new elbow body) and a link 3 of 0.2 m with EI x factor and
    mass / factor of link 2's, carrying the payload; and the two-link arm whose tip body is
    link 2's tip body and that payload joined rigidly (mass, centre and inertia combined)."""
    params = default_parameters()
    l1, l2 = params.link1, params.link2
    payload = dict(tip_mass=0.224, tip_inertia=1.3e-4, tip_offset=0.02)
    elbow_body = dict(tip_mass=0.3, tip_inertia=4e-4, tip_offset=0.01)
    stub = dataclasses.replace(l2, length=0.2, beam_mass=l2.beam_mass / factor * 0.2 / l2.length,
                               flexural_rigidity=l2.flexural_rigidity * factor,
                               hub_inertia=0.0, hub_offset=0.03, **payload)
    three = ChainParameters((l1, dataclasses.replace(l2, **elbow_body), stub),
                            (params.motor1,) * 3)
    # the joined body on link 2: masses at o_t2 and o_t2 + o_h3 + L3 + o_t3 beyond its tip
    m_a, m_b = elbow_body["tip_mass"], payload["tip_mass"]
    x_a = elbow_body["tip_offset"]
    x_b = x_a + stub.hub_offset + stub.length + payload["tip_offset"]
    total = m_a + m_b
    centre = (m_a * x_a + m_b * x_b) / total
    inertia = (elbow_body["tip_inertia"] + payload["tip_inertia"]
               + m_a * (x_a - centre) ** 2 + m_b * (x_b - centre) ** 2)
    joined = dataclasses.replace(l2, tip_mass=total, tip_inertia=inertia, tip_offset=centre)
    return three, ChainParameters((l1, joined), (params.motor1,) * 2)


@pytest.mark.parametrize(("theta2", "k1"), [(0.0, INF), (40 * DEG, INF), (-70 * DEG, 5.0)])
def test_a_stiff_light_link_is_a_rigid_extension_of_the_arm_without_it(theta2, k1):
    # Link 3 straight on (theta3 = 0, locked) made stiff and light by a factor f: the
    # difference from the rigid extension is the link's compliance and mass, O(1/f). At
    # f = 1e3 and 1e4 it must be below 0.2 / f (measured 0.11 / f at most) and fall tenfold
    # from one to the other (measured 10.0 +- 0.1): the limit is reached, at the predicted
    # rate. (Beyond a contrast of about 1e6 in EI / L^3 round-off takes over: docs/model.md.)
    errors = []
    for factor in (1e3, 1e4):
        three, two = _stub_arm(factor)
        got = chain_eigenfrequencies(three, [[theta2, 0.0]], 5, joint_stiffness=[k1, INF, INF])
        ref = chain_eigenfrequencies(two, [[theta2]], 5, joint_stiffness=[k1, INF])
        errors.append(np.abs(got.omega[0] / ref.omega[0] - 1))
        assert np.all(errors[-1] < 0.2 / factor)
    assert errors[0] / errors[1] == pytest.approx(10.0, rel=0.05)


def test_mirrored_chain_has_the_same_frequencies(three):
    # (theta2, theta3) -> (-theta2, -theta3) is the mirror image of the arm.
    a = chain_eigenfrequencies(three, np.radians([[30.0, 45.0], [-20.0, 80.0]]), 5)
    b = chain_eigenfrequencies(three, -np.radians([[30.0, 45.0], [-20.0, 80.0]]), 5)
    assert a.omega == pytest.approx(b.omega, rel=1e-12)
    # ... while bending link 3 the other way is another arm
    c = chain_eigenfrequencies(three, np.radians([[30.0, -45.0]]), 5)
    assert abs(c.omega[0, 1] / a.omega[0, 1] - 1) > 1e-3


# --- N = 3 against the finite-element model -------------------------------------------------

THREE_LINK_CASES = [
    pytest.param((30.0, 45.0), (INF, INF, INF), id="clamped-locked"),
    pytest.param((90.0, -60.0), (0.0, INF, INF), id="free-hub"),
    pytest.param((10.0, 120.0), (25.0, 4.0, 2.0), id="springs"),
    pytest.param((45.0, 45.0), (0.0, 0.0, 0.0), id="all-free"),
    pytest.param((60.0, 0.0), (INF, 3.0, INF), id="one-hinge"),
]


@pytest.mark.parametrize(("angles_deg", "stiffness"), THREE_LINK_CASES)
def test_three_links_agree_with_the_fe_model_within_its_convergence(three, angles_deg,
                                                                    stiffness):
    # Hermite FE converges from above as h^4: the 12 -> 24 element change estimates the
    # 24-element error as (f12 - f24) / 15 (Richardson). The exact frequencies must lie
    # below the FE ones and within twice that estimate of them (plus the FE round-off
    # floor of 2e-9 relative, docs/fem.md).
    angles = np.radians(angles_deg)
    exact = chain_eigenfrequencies(three, [angles], 6, joint_stiffness=stiffness)
    coarse = fe_chain_modes(three, angles, 6, joint_stiffness=stiffness, n_elements=12)
    fine = fe_chain_modes(three, angles, 6, joint_stiffness=stiffness, n_elements=24)
    assert np.array_equal(exact.rigid_body[0], fine.rigid_body)
    flex = ~fine.rigid_body
    omega = exact.omega[0, flex]
    estimate = np.abs(coarse.omega[flex] - fine.omega[flex]) / 15
    assert np.all(np.abs(fine.omega[flex] - omega) <= 2 * estimate + 2e-9 * omega)
    assert np.all(fine.omega[flex] >= omega * (1 - 2e-9))
    assert np.all(exact.omega[0, ~flex] == 0.0)


def test_count_of_the_three_link_chain_agrees_with_the_fe_count(three):
    # FE eigenvalues are upper bounds; away from every frequency the counts agree.
    angles = np.radians([30.0, 45.0])
    fe = fe_chain_modes(three, angles, 12, n_elements=24)
    for omega in 0.5 * (fe.omega[:-1] + fe.omega[1:]):
        assert chain_mode_count(three, angles, omega) == np.count_nonzero(fe.omega < omega)


def test_three_link_modes_are_orthonormal_in_both_energies(three):
    # Exact modes of a self-adjoint problem: M = I, K = diag(omega^2) to quadrature
    # round-off (1e-10 relative).
    modes = chain_modes(three, np.radians([30.0, 45.0]), 6, joint_stiffness=[0.0, 5.0, INF])
    big_m, big_k = modes.energy_products()
    assert big_m == pytest.approx(np.eye(6), abs=1e-10)
    scale = np.max(modes.omega) ** 2
    assert big_k / scale == pytest.approx(np.diag(modes.omega**2) / scale, abs=1e-10)
    assert modes.rigid_body[0] and not modes.rigid_body[1]


def test_three_link_shapes_match_the_fe_deflections(three):
    # The exact field at the FE nodes against the FE mode (both mass-normalised, tip
    # displacement positive); 24 elements carry the shapes to about 1e-6 of their size.
    angles = np.radians([30.0, 45.0])
    modes = chain_modes(three, angles, 4)
    fe = fe_chain_modes(three, angles, 4, n_elements=24)
    for i in range(4):
        for link in (1, 2, 3):
            rows = fe.matrices.deflection_rows[link - 1]
            x = fe.matrices.node_positions[link - 1]
            ref = rows @ fe.dof_vectors[i]
            assert modes.shape(i, link, x) == pytest.approx(ref, abs=1e-5 * np.max(np.abs(ref)))


def test_fe_chain_of_two_links_is_the_two_link_fe_model(two):
    # The N-link FE assembly and the two-link one build the same matrices (same DOFs).
    for k1, k2 in ((INF, INF), (0.0, 3.0)):
        chain = fe_chain_matrices(two, [0.4], joint_stiffness=[k1, k2], n_elements=6)
        ref = fe_matrices(default_parameters(), 0.4, shoulder_stiffness=k1,
                          elbow_stiffness=k2, n_elements=6)
        assert chain.dof_labels == ref.dof_labels
        assert chain.stiffness == pytest.approx(ref.stiffness, rel=1e-13, abs=1e-12)
        assert chain.mass == pytest.approx(ref.mass, rel=1e-13, abs=1e-15)
        assert chain.tip_deflection_row == pytest.approx(ref.tip_deflection_row, abs=1e-14)


# --- sweeps and refusals --------------------------------------------------------------------

def test_a_sweep_is_the_configurations_one_by_one(three):
    angles = np.radians([[0.0, 0.0], [30.0, 45.0], [90.0, 90.0]])
    sweep = chain_eigenfrequencies(three, angles, 4, joint_stiffness=[INF, [1.0, 2.0, 3.0],
                                                                      INF])
    for row, k2 in enumerate((1.0, 2.0, 3.0)):
        one = chain_eigenfrequencies(three, angles[row], 4, joint_stiffness=[INF, k2, INF])
        assert sweep.omega[row] == pytest.approx(one.omega[0], rel=1e-12)
    table = sweep.to_dataframe()
    assert list(table.columns[:2]) == ["theta2_deg", "theta3_deg"]
    assert table["theta3_deg"].tolist()[4] == pytest.approx(45.0)


@pytest.mark.parametrize(("call", "message"), [
    (lambda p: chain_eigenfrequencies(p, [[0.1]], 3), r"expected \(n_configs, 2\)"),
    (lambda p: chain_eigenfrequencies(p, [[0.1, math.nan]], 3), "finite"),
    (lambda p: chain_eigenfrequencies(p, [[0.1, 0.2]], 3, joint_stiffness=[INF, INF]),
     "2 values for 3 joints"),
    (lambda p: chain_eigenfrequencies(p, [[0.1, 0.2]], 3, joint_stiffness=[INF, -1.0, INF]),
     r"joint_stiffness\[2\]"),
    (lambda p: chain_eigenfrequencies(p, [[0.1, 0.2]] * 2, 3,
                                      joint_stiffness=[[1.0, INF], INF, INF]),
     "mixes infinite"),
    (lambda p: chain_eigenfrequencies(p, [[0.1, 0.2]], 0), "n_modes"),
    (lambda p: chain_modes(p, [0.1, 0.2], 3).shape(0, 4, [0.0]), "link = 4"),
])
def test_bad_requests_are_refused_in_one_line(three, call, message):
    with pytest.raises(ParameterError, match=message):
        call(three)


def test_single_link_takes_no_joint_angle():
    params = default_parameters()
    one = ChainParameters((params.link1,), (params.motor1,))
    with pytest.raises(ParameterError, match="no joint angle"):
        chain_eigenfrequencies(one, [[0.3]], 2)


def test_root_strain_of_a_clamped_beam_follows_its_closed_form_mode():
    # Cantilever mode phi = cosh bx - cos bx - s (sinh bx - sin bx): phi''(0) = 2 b^2 and
    # |phi(L)| = 2, so the root strain -(h/2) w''(0) is -(h/2) b_n^2 (-1)^(n+1) times the tip
    # displacement w(L) (b_n = lambda_n / L, Blevins' lambda_n). Tolerance 1e-8: the
    # 9-digit table values.
    base = default_parameters().link1
    link = _bare(base)
    one = ChainParameters((link,), (default_parameters().motor1,))
    modes = chain_modes(one, [], 3)
    ratio = modes.strain(1, 0.0) / modes.tip_displacement
    beta = np.array(BLEVINS_CLAMPED_FREE[:3]) / link.length
    signs = np.array([1.0, -1.0, 1.0])
    assert ratio == pytest.approx(-0.5 * link.thickness * beta**2 * signs, rel=1e-8)


def test_the_count_not_the_start_decides_which_root(three, monkeypatch):
    # Every start moved onto the next mode's frequency (and told it is exact): the brackets
    # must still end on the right roots, because each end is checked by the count.
    import flexarm.chain as chain_module

    angles = np.radians([[30.0, 45.0], [0.0, 90.0]])
    reference = chain_eigenfrequencies(three, angles, 5).omega
    honest = chain_module._quotient_roots

    def misleading(chain, config, vectors, guess, error):
        start, _ = honest(chain, config, vectors, guess, error)
        return start * 1.7, np.full(start.shape, 1e-13) * start

    monkeypatch.setattr(chain_module, "_quotient_roots", misleading)
    assert chain_eigenfrequencies(three, angles, 5).omega == pytest.approx(reference,
                                                                           rel=1e-12)


def test_without_a_ritz_start_the_count_alone_finds_the_roots(three, monkeypatch):
    # A mass matrix Cholesky cannot factor leaves no Ritz start: the brackets then grow
    # from a rough guess by the count alone, to the same roots.
    import flexarm.chain as chain_module

    angles = np.radians([[30.0, 45.0]])
    reference = chain_eigenfrequencies(three, angles, 5, joint_stiffness=[0.0, INF, 3.0])

    def no_ritz(*args):
        raise np.linalg.LinAlgError("not positive definite")

    monkeypatch.setattr(chain_module, "_ritz_upper_bounds", no_ritz)
    again = chain_eigenfrequencies(three, angles, 5, joint_stiffness=[0.0, INF, 3.0])
    assert np.array_equal(again.rigid_body, reference.rigid_body)
    assert again.omega == pytest.approx(reference.omega, rel=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_random_three_link_arms_agree_with_the_fe_model(seed):
    # Arms drawn around Table 2 (every length, mass, EI, body and offset scaled by 1/3..3,
    # random angles and joint conditions): the exact frequencies lie below the 24-element
    # FE ones and within twice the Richardson estimate of them, plus the FE round-off floor:
    # the FE model's own estimate of it (FEModes.roundoff_error, which overestimates the
    # error 2-20x, docs/fem.md), at least 2e-9. Seeds 0-5.
    rng = np.random.default_rng(1000 + seed)
    base = default_parameters()
    links = []
    for lk in (base.link1, base.link2, base.link1):
        scale = {key: float(np.exp(rng.uniform(np.log(1 / 3), np.log(3))))
                 for key in ("length", "beam_mass", "flexural_rigidity", "hub_inertia",
                             "tip_mass", "tip_inertia", "hub_offset", "tip_offset")}
        links.append(dataclasses.replace(lk, **{k: getattr(lk, k) * v
                                                for k, v in scale.items()}))
    arm = ChainParameters(tuple(links), (base.motor1, base.motor2, base.motor2))
    angles = rng.uniform(-np.pi, np.pi, 2)
    choices = [INF, 0.0, float(rng.uniform(0.5, 50.0))]
    stiffness = [choices[int(rng.integers(3))] for _ in range(3)]
    exact = chain_eigenfrequencies(arm, [angles], 5, joint_stiffness=stiffness)
    coarse = fe_chain_modes(arm, angles, 5, joint_stiffness=stiffness, n_elements=12)
    fine = fe_chain_modes(arm, angles, 5, joint_stiffness=stiffness, n_elements=24)
    assert np.array_equal(exact.rigid_body[0], fine.rigid_body)
    flex = ~fine.rigid_body
    omega = exact.omega[0, flex]
    estimate = np.abs(coarse.omega[flex] - fine.omega[flex]) / 15
    floor = np.maximum(fine.roundoff_error[flex], 2e-9) * omega
    assert np.all(np.abs(fine.omega[flex] - omega) <= 2 * estimate + floor)
    assert np.all(fine.omega[flex] >= omega - floor)


@pytest.mark.parametrize("seed", range(10))
def test_random_two_link_arms_match_the_two_link_solver(seed):
    # modes.eigenfrequencies (which runs on the chain solver) against the frozen two-link
    # assembly and bracketing (tests/two_link_reference.py), on arms drawn around Table 2
    # (every value scaled by 1/3..3), random angles and joint conditions: 1e-12, the
    # reference's bracket (measured 7.7e-13 at worst over 60 other seeds).
    from flexarm.modes import eigenfrequencies

    rng = np.random.default_rng(2000 + seed)
    base = default_parameters()
    keys = ("length", "beam_mass", "flexural_rigidity", "hub_inertia", "tip_mass",
            "tip_inertia", "hub_offset", "tip_offset")
    params = base.replace(**{f"{link}__{key}": getattr(getattr(base, link), key)
                             * float(np.exp(rng.uniform(np.log(1 / 3), np.log(3))))
                             for link in ("link1", "link2") for key in keys})
    angles = rng.uniform(-np.pi, np.pi, 3)
    options = [INF, 0.0, float(np.exp(rng.uniform(-3, 4)))]
    k1, k2 = options[int(rng.integers(3))], options[int(rng.integers(3))]
    new = eigenfrequencies(params, angles, 6, shoulder_stiffness=k1, elbow_stiffness=k2)
    omega, rigid = reference_eigenfrequencies(params, angles, 6, shoulder_stiffness=k1,
                                              elbow_stiffness=k2)
    assert np.array_equal(new.rigid_body, rigid)
    assert new.omega == pytest.approx(omega, rel=1e-12, abs=0)


def test_ten_modes_of_a_straight_bare_chain_to_round_off():
    # Three bare links in line, equal EI and m: the uniform cantilever, cos l cosh l = -1
    # solved by brentq to 1e-15. 4e-13 in lambda (8e-13 in omega, inside the 1e-12
    # bracket): the count must be right to round-off at every mode, not only the first.
    base = default_parameters().link1
    m = base.mass_per_length
    links = tuple(_bare(base, length=lj, beam_mass=m * lj) for lj in (0.3, 0.5, 0.2))
    chain = ChainParameters(links, (default_parameters().motor1,) * 3)
    ref = [brentq(lambda x: np.cos(x) + 1 / np.cosh(x), (k + 0.5) * np.pi - 1.4,
                  (k + 0.5) * np.pi + 1.4, xtol=1e-15) for k in range(10)]
    lam = chain_eigenfrequencies(chain, np.zeros((1, 2)), 10).lam[0]
    assert lam == pytest.approx(ref, rel=4e-13)


# --- the count link by link -------------------------------------------------------------

def _chain_of(n_links):
    params = default_parameters()
    link = dataclasses.replace(params.link1, tip_mass=0.2, tip_inertia=2e-4, hub_offset=0.02,
                               tip_offset=0.03)
    return ChainParameters((link,) * n_links, (params.motor1,) * n_links)


CONDENSED_CASES = [
    pytest.param(1, (INF,), id="one-clamped"),
    pytest.param(1, (0.0,), id="one-free"),
    pytest.param(2, (INF, INF), id="two-locked"),
    pytest.param(2, (0.0, 3.0), id="two-free-spring"),
    pytest.param(3, (40.0, INF, 0.0), id="three-mixed"),
    pytest.param(5, (INF,) * 5, id="five-locked"),
    pytest.param(5, (0.0, 2.0, INF, 5.0, INF), id="five-mixed"),
]


@pytest.mark.parametrize(("n_links", "stiffness"), CONDENSED_CASES)
def test_link_by_link_count_and_determinant_are_those_of_k(n_links, stiffness, monkeypatch):
    # The elimination from the tip link to the shoulder (flexarm.chain's long-chain count,
    # forced here on every chain) against LAPACK's eigenvalues and determinant of K
    # assembled point by point in the chain's coordinates (springs - omega^2 bodies +
    # T^T D T): near every root (1e-3 off, where the last pivot is small) and between them.
    # The count is exact at every trusted point; the determinant agrees to 1e-7 relative
    # (measured 8e-12 .. 1.1e-8 on chains of 1-8 links: K's condition near a root); at most
    # 15 % of the points are left to the pivoted fallback (measured 0-8 %).
    import flexarm.chain as chain_module
    from flexarm.dynamic_stiffness import _entry_array

    monkeypatch.setattr(chain_module, "_DENSE_LIMIT", 0)
    arm = _chain_of(n_links)
    rng = np.random.default_rng(n_links)
    angles = rng.uniform(-np.pi, np.pi, (7, n_links - 1))
    roots = chain_eigenfrequencies(arm, angles, 6, joint_stiffness=list(stiffness)).omega
    flexible = roots[:, np.all(roots > 0, axis=0)]
    between = 0.5 * (flexible[:, :-1] + flexible[:, 1:])
    near = flexible * (1 + rng.choice([-1e-3, 1e-3], flexible.shape))
    omega = np.concatenate([near, between], axis=1).T.ravel()  # mode-major, 7 configurations
    chain = chain_module._assemble(arm, *chain_module._configurations(
        arm, angles, list(stiffness)))
    assert chain.coefficients is None and len(chain.links) == n_links
    entries, _ = _entry_array(chain.beam_x(omega))
    negative, det, shaky = chain_module._condensed_inertia_and_det(chain, omega, entries, None)
    k, _ = chain.matrix_last(omega)
    k = np.moveaxis(k, -1, 0)
    trusted = np.ones(omega.size, dtype=bool)
    if shaky is not None:
        trusted[shaky] = False
    assert np.count_nonzero(~trusted) <= 0.15 * omega.size
    assert np.array_equal(negative[trusted],
                          np.count_nonzero(np.linalg.eigvalsh(k) < 0, axis=1)[trusted])
    np.testing.assert_allclose(det[trusted], np.linalg.det(k)[trusted], rtol=1e-7)


@pytest.mark.parametrize(("n_links", "stiffness"), [CONDENSED_CASES[3], CONDENSED_CASES[4],
                                                     CONDENSED_CASES[6]])
def test_both_counts_give_the_same_sweep(n_links, stiffness, monkeypatch):
    # The same 31-configuration sweep counted on K (every chain dense) and link by link
    # (none dense): each holds every root in a bracket of 1e-12, so they agree to 2e-12.
    import flexarm.chain as chain_module

    arm = _chain_of(n_links)
    angles = np.linspace(0.0, np.pi / 2, 31)[:, None] * np.linspace(1.0, 0.4, n_links - 1)
    results = []
    for limit in (10_000, 0):
        monkeypatch.setattr(chain_module, "_DENSE_LIMIT", limit)
        results.append(chain_eigenfrequencies(arm, angles, 6, joint_stiffness=list(stiffness)))
    assert np.array_equal(results[0].rigid_body, results[1].rigid_body)
    assert results[1].omega == pytest.approx(results[0].omega, rel=2e-12, abs=0)


# --- sweeps continued from seed configurations ---------------------------------------------

def test_a_continued_sweep_equals_each_configuration_solved_alone(two):
    # 91 elbow angles (continued from every sixth) against each angle solved on its own
    # from its Ritz start: both brackets hold the root to 1e-12, so they agree to 1e-12;
    # and the whole sweep against the frozen two-link solver to the same 1e-12.
    angles = np.radians(np.arange(91.0))[:, None]
    for stiffness in ([INF, INF], [0.0, INF], [3.0, 5.0]):
        sweep = chain_eigenfrequencies(two, angles, 6, joint_stiffness=stiffness)
        for row in (0, 1, 7, 44, 89, 90):
            alone = chain_eigenfrequencies(two, angles[row], 6, joint_stiffness=stiffness)
            assert np.array_equal(sweep.rigid_body[row], alone.rigid_body[0])
            assert sweep.omega[row] == pytest.approx(alone.omega[0], rel=1e-12, abs=0)
        omega, rigid = reference_eigenfrequencies(default_parameters(), angles[:, 0], 6,
                                                  shoulder_stiffness=stiffness[0],
                                                  elbow_stiffness=stiffness[1])
        assert np.array_equal(sweep.rigid_body, rigid)
        assert sweep.omega == pytest.approx(omega, rel=1e-12, abs=0)


def test_the_count_not_the_continued_start_decides_which_root(two, monkeypatch):
    # Every continued start moved onto the next mode's frequency and told it is exact: the
    # count at each bracket end must still bring every root home.
    import flexarm.chain as chain_module

    angles = np.radians(np.arange(0.0, 91.0, 2.0))[:, None]
    reference = np.array([chain_eigenfrequencies(two, a, 5).omega[0] for a in angles])
    honest = chain_module._continued

    def misleading(seeds, values, errors, points, mechanisms):
        start, _, same = honest(seeds, values, errors, points, mechanisms)
        return start * 1.7, 1e-13 * start, same

    monkeypatch.setattr(chain_module, "_continued", misleading)
    assert chain_eigenfrequencies(two, angles, 5).omega == pytest.approx(reference,
                                                                         rel=1e-12, abs=0)


def test_a_batch_that_is_no_sweep_is_solved_configuration_by_configuration(three):
    # Random configurations in random order, some with a free joint (a rigid mode the
    # neighbours lack): interpolation along the batch means nothing there, and the doubtful
    # starts fall back to each configuration's Ritz start.
    rng = np.random.default_rng(7)
    angles = rng.uniform(-np.pi, np.pi, (30, 2))
    k2 = np.where(rng.uniform(size=30) < 0.3, 0.0, rng.uniform(1.0, 20.0, 30))
    sweep = chain_eigenfrequencies(three, angles, 5, joint_stiffness=[INF, k2, INF])
    for row in range(0, 30, 4):
        alone = chain_eigenfrequencies(three, angles[row], 5,
                                       joint_stiffness=[INF, k2[row], INF])
        assert np.array_equal(sweep.rigid_body[row], alone.rigid_body[0])
        assert sweep.omega[row] == pytest.approx(alone.omega[0], rel=1e-12, abs=0)


def test_chain_figures_draw_on_their_own_figures(three):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    angles = np.radians([[30.0, 0.0], [30.0, 45.0], [30.0, 90.0]])
    sweep = chain_eigenfrequencies(three, angles, 3)
    ax = sweep.plot(joint=3)
    assert ax.get_xlabel() == "theta3 [deg]"
    assert ax.get_lines()[1].get_xdata() == pytest.approx([0.0, 45.0, 90.0])
    assert ax.get_lines()[1].get_ydata() == pytest.approx(sweep.frequency_hz[:, 1])
    with pytest.raises(ParameterError, match="joint = 4"):
        sweep.plot(joint=4)
    modes = chain_modes(three, angles[1], 2)
    ax = modes.plot(n_points=5)
    assert len([line for line in ax.get_lines() if len(line.get_xdata()) == 5]) == 2 * 3
    assert plt.get_fignums() == before
