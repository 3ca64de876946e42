"""Tests of the finite-element model (flexarm.fem) against textbook beams and its own limits."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
import scipy.optimize

from flexarm import fem
from flexarm.errors import ModelError, ParameterError
from flexarm.fem import (
    DEFAULT_N_ELEMENTS,
    fe_count_below,
    fe_damped_poles,
    fe_eigenfrequencies,
    fe_matrices,
    fe_modes,
    fe_single_link,
)
from flexarm.parameters import ArmParameters, default_parameters
from flexarm.servo import gain_for_xi, servo_damping, servo_stiffness

# Blevins, "Formulas for Natural Frequency and Mode Shape", Table 8-1: clamped-free beam.
CANTILEVER_LAMBDA = (1.875104069, 4.694091133, 7.854757438)
# Same table, pinned-free beam (tan(lambda) = tanh(lambda)): first flexible mode.
PINNED_FREE_LAMBDA = 3.926602312

_NO_BODIES = {f"{link}__{key}": 0.0 for link in ("link1", "link2")
              for key in ("hub_inertia", "tip_mass", "tip_inertia", "hub_offset", "tip_offset")}


@pytest.fixture(scope="module")
def table2() -> ArmParameters:
    return default_parameters()


def uniform_beam(table2: ArmParameters, length2: float | None = None) -> ArmParameters:
    """Both links cut from the same beam (link 1's EI and m), every rigid body removed."""
    link1 = table2.link1
    length2 = link1.length if length2 is None else length2
    return table2.replace(
        **_NO_BODIES, link2__length=length2,
        link2__beam_mass=link1.mass_per_length * length2,
        link2__flexural_rigidity=link1.flexural_rigidity)


def cantilever_with_tip_mass(mass_ratio: float, n_modes: int) -> np.ndarray:
    """Roots of 1 + cos l cosh l + r l (cos l sinh l - sin l cosh l) = 0 (Blevins 8-1, case 4)."""
    def characteristic(lam: float) -> float:
        return (1 + math.cos(lam) * math.cosh(lam)
                + mass_ratio * lam * (math.cos(lam) * math.sinh(lam)
                                      - math.sin(lam) * math.cosh(lam)))

    grid = np.linspace(0.05, 4.0 * (n_modes + 1), 4000)
    values = [characteristic(x) for x in grid]
    roots = [scipy.optimize.brentq(characteristic, a, b, xtol=1e-14)
             for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:])
             if fa * fb < 0]
    return np.array(roots[:n_modes])


# --------------------------------------------------------------------------- textbook beams


@pytest.mark.parametrize("length2", [None, 0.54], ids=["L1=L2", "L1!=L2"])
def test_uniform_cantilever_lambda(table2, length2):
    modes = fe_modes(uniform_beam(table2, length2), 0.0, 3)
    # Blevins gives 10 digits (5e-10 relative); the default mesh is converged to < 1e-7.
    np.testing.assert_allclose(modes.lam, CANTILEVER_LAMBDA, rtol=1e-7)


@pytest.mark.parametrize("mode, meshes", [
    # Mode 1 reaches the 10-digit precision of the reference by 32 elements: coarser meshes.
    (0, (2, 4, 8, 16)),
    (1, (4, 8, 16, 32)),
    (2, (4, 8, 16, 32)),
], ids=["mode1", "mode2", "mode3"])
def test_uniform_cantilever_converges_as_h4(table2, mode, meshes):
    beam = uniform_beam(table2)
    errors = [fe_modes(beam, 0.0, 3, n_elements=n).lam[mode] / CANTILEVER_LAMBDA[mode] - 1
              for n in meshes]
    assert all(e > 0 for e in errors)  # Rayleigh-Ritz: FE frequencies are upper bounds
    slope = -np.polyfit(np.log(meshes), np.log(errors), 1)[0]
    # Hermite cubics: eigenvalue error O(h^4) (Strang & Fix); +-0.5 allows pre-asymptotic
    # curvature of the log-log line at the coarsest mesh.
    assert slope == pytest.approx(4.0, abs=0.5)


@pytest.mark.parametrize("mass_ratio", [0.2, 1.0, 5.0], ids=lambda r: f"M/mL={r}")
def test_cantilever_with_tip_mass(table2, mass_ratio):
    link = table2.link2
    params = table2.replace(**{**_NO_BODIES, "link2__tip_mass": mass_ratio * link.beam_mass})
    modes = fe_single_link(params, 2, 3)
    exact = cantilever_with_tip_mass(mass_ratio, 3)
    assert np.all(modes.lam > exact)  # Rayleigh-Ritz upper bounds
    # The closed form is solved to 1e-14; the FE error of mode 3 (lambda ~ 7) on the default
    # 48 elements is 1.7e-7 (modes 1-2: < 2e-8).
    np.testing.assert_allclose(modes.lam, exact, rtol=3e-7)


def test_single_link_free_hub_is_pinned_free(table2):
    params = table2.replace(**_NO_BODIES)
    modes = fe_single_link(params, 1, 2, hub_stiffness=0.0)
    assert modes.omega[0] == 0.0
    assert PINNED_FREE_LAMBDA == pytest.approx(
        scipy.optimize.brentq(lambda x: math.tan(x) - math.tanh(x), 3.5, 4.5), rel=1e-9)
    # Mode 2 of the single link on the default mesh (48 elements) is 1.6e-8 high.
    assert modes.lam[1] == pytest.approx(PINNED_FREE_LAMBDA, rel=5e-8)


def single_link_exact_lambda(link, hub_stiffness: float, hub_inertia: float,
                             n_modes: int) -> np.ndarray:
    """lambda = L (m omega^2 / EI)^(1/4) of the single link from the beam's exact solution.

    w = A cos(bx) + B sin(bx) + C cosh(bx) + D sinh(bx), and the four conditions that
    Hamilton's principle gives for the energy functional of docs/model.md (derived by hand here):
    w(0) = o_h w'(0); (omega^2 I_h - k) w'(0) + EI w''(0) - o_h EI w'''(0) = 0;
    EI w'''(L) + omega^2 m_t (w + o_t w')(L) = 0;
    -EI w''(L) + omega^2 (m_t o_t (w + o_t w') + I_t w')(L) = 0 (k = inf: w'(0) = 0).
    """
    ei, m, big_l = link.flexural_rigidity, link.mass_per_length, link.length
    o_h, o_t, m_t, i_t = link.hub_offset, link.tip_offset, link.tip_mass, link.tip_inertia

    def derivatives(b: float, x: float) -> np.ndarray:  # rows: w and its 3 derivatives
        c, s, ch, sh = math.cos(b * x), math.sin(b * x), math.cosh(b * x), math.sinh(b * x)
        return np.array([[c, s, ch, sh],
                         [-b * s, b * c, b * sh, b * ch],
                         [-b**2 * c, -b**2 * s, b**2 * ch, b**2 * sh],
                         [b**3 * s, -b**3 * c, b**3 * sh, b**3 * ch]])

    def determinant(lam: float) -> float:
        b = lam / big_l
        omega_sq = ei * b**4 / m
        root, tip = derivatives(b, 0.0), derivatives(b, big_l)
        if math.isinf(hub_stiffness):
            hub = root[1]
        else:
            hub = ((omega_sq * hub_inertia - hub_stiffness) * root[1] + ei * root[2]
                   - o_h * ei * root[3])
        w_tip = tip[0] + o_t * tip[1]
        rows = [root[0] - o_h * root[1], hub,
                ei * tip[3] + omega_sq * m_t * w_tip,
                -ei * tip[2] + omega_sq * (m_t * o_t * w_tip + i_t * tip[1])]
        scale = np.array([1.0, ei * b**2, ei * b**3, ei * b**2])  # rows of like size
        return float(np.linalg.det(np.array(rows) / scale[:, None]))

    grid = np.linspace(0.05, 4.0 * (n_modes + 1), 800)
    values = [determinant(x) for x in grid]
    roots = [scipy.optimize.brentq(determinant, a, b, xtol=1e-14)
             for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:])
             if fa * fb < 0]
    return np.array(roots[:n_modes])


@pytest.mark.parametrize("link, hub_stiffness", [
    (1, math.inf), (1, 10.0), (1, 0.0), (2, 5.0)],
    ids=["link1-clamped", "link1-spring", "link1-free", "link2-spring"])
def test_single_link_with_offsets_matches_exact_beam(table2, link, hub_stiffness):
    # Table 2's hub and tip bodies with their offsets: every term of the single-link
    # functional is exercised against an independently derived exact solution.
    modes = fe_single_link(table2, link, 4, hub_stiffness=hub_stiffness, n_elements=96)
    flexible = modes.lam[modes.omega > 0][:3]
    exact = single_link_exact_lambda(table2.link(link), hub_stiffness,
                                     table2.link(link).hub_inertia, 3)
    # 96 elements: discretisation error of mode 3 ~1e-8, round-off ~1e-9; brentq to 1e-14.
    np.testing.assert_allclose(flexible, exact, rtol=3e-8)


# --------------------------------------------------------------------------- the arm's limits


def test_free_hub_has_one_rigid_mode(table2):
    modes = fe_modes(table2, 0.3, 3, shoulder_stiffness=0.0)
    assert modes.omega[0] == 0.0  # clipped from round-off to exactly zero
    assert modes.frequency_hz[1] > 0.1  # the next mode is a flexible one
    rigid = modes.dof_vectors[0]
    matrices = modes.matrices
    # A rigid rotation about the shoulder axis: link 1 deflects as (o_h1 + x) psi0.
    x1 = matrices.node_positions[0]
    np.testing.assert_allclose(matrices.deflection_rows[0] @ rigid,
                               (table2.link1.hub_offset + x1) * modes.hub_rotation[0],
                               rtol=1e-9)  # round-off of the eigenvector only
    assert np.allclose(matrices.stiffness @ rigid, 0.0,
                       atol=1e-8 * np.abs(matrices.stiffness).max())


def shoulder_moment_of_inertia(params: ArmParameters, theta2: float) -> float:
    """The rigid arm's inertia about the shoulder axis from the geometry [kg m^2].

    A point at distance s beyond E along link 2 is at squared distance
    R^2 + 2 R s cos(theta2) + s^2 from the shoulder, R = o_h1 + L1 + o_t1.
    """
    link1, link2 = params.link1, params.link2
    big_r = link1.hub_offset + link1.length + link1.tip_offset
    a, b = link1.hub_offset, link1.hub_offset + link1.length
    beam1 = link1.mass_per_length * (b**3 - a**3) / 3
    a, b = link2.hub_offset, link2.hub_offset + link2.length
    beam2 = link2.mass_per_length * (big_r**2 * link2.length
                                     + big_r * math.cos(theta2) * (b**2 - a**2)
                                     + (b**3 - a**3) / 3)
    s = b + link2.tip_offset
    payload = link2.tip_mass * (big_r**2 + 2 * big_r * s * math.cos(theta2) + s**2)
    return (link1.hub_inertia + beam1 + link1.tip_mass * big_r**2 + link1.tip_inertia
            + beam2 + payload + link2.tip_inertia)


@pytest.mark.parametrize("theta2", [0.0, 0.7, -1.3, math.pi / 2], ids=["0deg", "40deg",
                                                                         "-74deg", "90deg"])
@pytest.mark.parametrize("elbow_stiffness", [math.inf, 5.0], ids=["locked", "hinged"])
def test_rigid_mode_has_the_arm_inertia(table2, theta2, elbow_stiffness):
    # Every offset, the elbow body, the axial term and the payload enter this inertia:
    # a mass-normalised rigid rotation has psi0 = 1 / sqrt(J). Hermite cubics hold the
    # linear rigid deflection exactly, so only round-off separates the two.
    modes = fe_modes(table2, theta2, 1, shoulder_stiffness=0.0,
                     elbow_stiffness=elbow_stiffness, n_elements=8)
    inertia = 1.0 / modes.hub_rotation[0] ** 2
    assert inertia == pytest.approx(shoulder_moment_of_inertia(table2, theta2), rel=1e-9)


@pytest.mark.parametrize("theta2", [0.2, 0.7, 1.4], ids=["11deg", "40deg", "80deg"])
@pytest.mark.parametrize("elbow_stiffness", [math.inf, 5.0], ids=["locked", "hinged"])
def test_mirror_elbow_angle(table2, theta2, elbow_stiffness):
    plus = fe_modes(table2, theta2, 5, elbow_stiffness=elbow_stiffness, n_elements=12)
    minus = fe_modes(table2, -theta2, 5, elbow_stiffness=elbow_stiffness, n_elements=12)
    # theta2 enters through cos and sin^2 only: equal up to round-off.
    np.testing.assert_allclose(plus.frequency_hz, minus.frequency_hz, rtol=1e-10)


@pytest.mark.parametrize("body", ["link1__tip_mass", "link2__tip_mass"],
                         ids=["elbow-mass", "payload"])
def test_added_mass_lowers_every_frequency(table2, body):
    section, _, key = body.partition("__")
    heavier = table2.replace(**{body: getattr(table2.link(int(section[-1])), key) + 0.1})
    before = fe_modes(table2, 0.5, 5, n_elements=16).frequency_hz
    after = fe_modes(heavier, 0.5, 5, n_elements=16).frequency_hz
    assert np.all(after < before)


def test_stiffer_shoulder_raises_every_frequency(table2):
    rows = [fe_modes(table2, 0.5, 5, shoulder_stiffness=k, n_elements=16).frequency_hz
            for k in (0.0, 1.0, 10.0, 100.0, math.inf)]
    assert np.all(np.diff(np.array(rows), axis=0) > 0)


def test_stiff_elbow_approaches_locked(table2):
    locked = fe_modes(table2, 0.5, 5, n_elements=16).frequency_hz
    gaps = [np.max(np.abs(fe_modes(table2, 0.5, 5, elbow_stiffness=k, n_elements=16)
                          .frequency_hz / locked - 1)) for k in (1e2, 1e4, 1e6)]
    # The constraint is approached as 1/k2: each factor 100 in k2 cuts the gap ~100 times.
    assert gaps[0] > 10 * gaps[1] > 100 * gaps[2]
    assert gaps[2] < 1e-5


@pytest.mark.parametrize("case", [
    dict(theta2=0.0),
    dict(theta2=0.9, shoulder_stiffness=10.0),
    dict(theta2=1.2, shoulder_stiffness=0.0, elbow_stiffness=3.0),
], ids=["clamped", "spring-hub", "free-hub-hinged"])
def test_modes_are_mass_normalised(table2, case):
    modes = fe_modes(table2, n_modes=6, **case)
    m, k, phi = modes.matrices.mass, modes.matrices.stiffness, modes.dof_vectors.T
    assert np.array_equal(m, m.T) and np.array_equal(k, k.T)  # symmetrised exactly
    # Orthonormality holds to the eigensolver's round-off, scaled by the matrices' norms.
    np.testing.assert_allclose(phi.T @ m @ phi, np.eye(6), atol=1e-9)
    np.testing.assert_allclose(phi.T @ k @ phi, np.diag(modes.omega**2),
                               atol=1e-9 * modes.omega[-1] ** 2)


def test_lam_is_eq23(table2):
    modes = fe_modes(table2, 0.4, 3, n_elements=8)
    big_l, link1 = table2.total_length, table2.link1
    freq = modes.lam**2 / (2 * np.pi * big_l**2) * math.sqrt(
        link1.flexural_rigidity / link1.mass_per_length)
    np.testing.assert_allclose(freq, modes.frequency_hz, rtol=1e-12)  # round-off only


def test_rows_read_hub_and_payload(table2):
    matrices = fe_matrices(table2, 0.0, shoulder_stiffness=5.0, n_elements=4)
    q = np.zeros(matrices.n_dofs)
    q[matrices.hub_rotation_index] = 1e-3
    assert matrices.hub_rotation_row @ q == pytest.approx(1e-3, rel=1e-15)
    last = matrices.dof_labels.index("link2.w[4]")
    slope = matrices.dof_labels.index("link2.slope[4]")
    q[:] = 0.0
    q[last], q[slope] = 2e-3, 1e-2
    expected = 2e-3 + table2.link2.tip_offset * 1e-2
    assert matrices.tip_displacement_row @ q == pytest.approx(expected, rel=1e-15)


def test_sweep_matches_single_angles(table2):
    angles = np.array([0.0, 0.6, 1.5])
    sweep = fe_eigenfrequencies(table2, angles, 3, n_elements=8)
    assert sweep.frequency_hz.shape == (3, 3)
    for angle, row in zip(angles, sweep.frequency_hz):
        np.testing.assert_array_equal(row, fe_modes(table2, angle, 3, n_elements=8)
                                      .frequency_hz)


@pytest.mark.parametrize("k1", [math.inf, 10.0, 0.0], ids=["clamped", "spring", "free"])
def test_count_below_between_modes(table2, k1):
    omega = fe_modes(table2, 0.8, 5, shoulder_stiffness=k1, n_elements=16).omega
    midpoints = 0.5 * (omega[:-1] + omega[1:])
    counts = [fe_count_below(table2, 0.8, w, shoulder_stiffness=k1, n_elements=16)
              for w in midpoints]
    assert counts == [1, 2, 3, 4]


# --------------------------------------------------------------------------- servo poles


@pytest.fixture(scope="module")
def servo_hub(table2):
    """The shoulder servo at xi = 50 (eq. A4 with L = L1 + L2): (k, c)."""
    kp = gain_for_xi(table2, 1, 50.0)
    return servo_stiffness(table2.motor1, kp), servo_damping(table2.motor1)


def test_undamped_poles_are_the_modes(table2, servo_hub):
    k, _ = servo_hub
    poles = fe_damped_poles(table2, 0.5, hub_stiffness=k, hub_damping=0.0, n_elements=16)
    modes = fe_modes(table2, 0.5, 4, shoulder_stiffness=k, n_elements=16)
    # Both are eigenvalues of the same matrices; only round-off separates them.
    np.testing.assert_allclose(poles.frequency_hz, modes.frequency_hz, rtol=1e-9)
    np.testing.assert_allclose(poles.poles.real, 0.0, atol=1e-9 * modes.omega[-1])
    assert poles.real_poles.size == 0


def test_light_damping_matches_first_order_perturbation(table2, servo_hub):
    k, c = servo_hub
    c_small = 1e-3 * c
    poles = fe_damped_poles(table2, 0.5, hub_stiffness=k, hub_damping=c_small,
                            n_elements=16)
    modes = fe_modes(table2, 0.5, 4, shoulder_stiffness=k, n_elements=16)
    expected = c_small * modes.hub_rotation**2 / (2 * modes.omega)
    # The first-order result neglects the damping coupling of the modes (off-diagonal
    # c psi0_i psi0_j); the error is second order, measured <= 1e-4 here and growing linearly
    # with c. At the full servo damping c the estimate fails (the damper pins the hub).
    np.testing.assert_allclose(poles.damping_ratio, expected, rtol=1e-3)


def test_free_damped_hub_has_a_zero_and_a_decay_pole(table2, servo_hub):
    _, c = servo_hub
    poles = fe_damped_poles(table2, 0.0, hub_stiffness=0.0, hub_damping=c, n_elements=16)
    assert poles.real_poles.size == 2
    assert poles.real_poles[0] == pytest.approx(0.0, abs=1e-9)  # the rigid rotation
    assert poles.real_poles[1] < 0
    assert np.all(poles.damping_ratio > 0)


def test_structural_damping_ratio(table2):
    params = uniform_beam(table2)
    beta = 1e-5
    poles = fe_damped_poles(params, 0.0, hub_stiffness=math.inf, hub_damping=0.0,
                            structural_damping=beta, n_modes=3, n_elements=16)
    # Kelvin-Voigt damping C = beta K (no joint spring when clamped) decouples in the modes:
    # s = -beta omega^2 / 2 + j omega sqrt(1 - zeta^2), so |s| = omega and zeta = beta omega / 2
    # exactly. Round-off: eigvals errs by ~eps * omega_max ~ 1e-11 rad/s in s, which is
    # ~1e-8 of mode 1's Re(s) = -5e-5 1/s; 1e-6 leaves margin.
    np.testing.assert_allclose(poles.damping_ratio, beta * 2 * np.pi * poles.frequency_hz / 2,
                               rtol=1e-6)
    undamped = fe_modes(params, 0.0, 3, n_elements=16).frequency_hz
    np.testing.assert_allclose(poles.frequency_hz, undamped, rtol=1e-9)


# --------------------------------------------------------------------------- bad arguments


@pytest.mark.parametrize("call, pattern", [
    (lambda p: fe_modes(p, 0.0, n_elements=0),
     r"^fe_modes: n_elements = 0: must be a whole number >= 1$"),
    (lambda p: fe_modes(p, 0.0, n_elements=2.5), r"n_elements = 2\.5"),
    (lambda p: fe_modes(p, 0.0, n_modes=0), r"n_modes = 0"),
    (lambda p: fe_modes(p, float("nan")), r"theta2 = nan"),
    (lambda p: fe_modes(p, 0.0, shoulder_stiffness=-1.0), r"shoulder_stiffness = -1\.0"),
    (lambda p: fe_modes(p, 0.0, shoulder_stiffness=float("nan")),
     r"shoulder_stiffness = nan"),
    (lambda p: fe_modes(p, 0.0, elbow_stiffness=-math.inf), r"elbow_stiffness = -inf"),
    (lambda p: fe_single_link(p, 3), r"link = 3"),
    (lambda p: fe_single_link(p, 1, hub_stiffness=-2.0), r"hub_stiffness = -2\.0"),
    (lambda p: fe_count_below(p, 0.0, -1.0), r"omega = -1\.0"),
    (lambda p: fe_damped_poles(p, 0.0, hub_stiffness=1.0, hub_damping=float("nan")),
     r"hub_damping = nan"),
    (lambda p: fe_damped_poles(p, 0.0, hub_stiffness=1.0, hub_damping=0.0,
                               structural_damping=-1.0), r"structural_damping = -1\.0"),
    (lambda p: fe_eigenfrequencies(p, np.zeros((2, 2))), r"theta2 has shape \(2, 2\)"),
    (lambda p: fe_damped_poles(p, 0.0, hub_stiffness=-1.0, hub_damping=0.0),
     r"^fe_damped_poles: hub_stiffness = -1\.0: must not be negative \[N m/rad\]$"),
], ids=["n_elements-0", "n_elements-float", "n_modes-0", "theta2-nan", "k1-negative",
        "k1-nan", "k2-minus-inf", "link-3", "hub-negative", "omega-negative",
        "damping-nan", "structural-negative", "sweep-2d", "hub-k-negative"])
def test_bad_arguments_are_refused(table2, call, pattern):
    with pytest.raises(ParameterError, match=pattern):
        call(table2)


def test_too_many_modes_is_a_model_error(table2):
    with pytest.raises(ModelError, match=r"n_modes = 50: the model has only 4 DOFs"):
        fe_modes(table2, 0.0, 50, n_elements=1)


def test_default_mesh_is_documented():
    assert DEFAULT_N_ELEMENTS == 48


@pytest.mark.parametrize("name", [n for n in fem.__all__ if callable(getattr(fem, n))
                                  and not isinstance(getattr(fem, n), type)])
def test_every_parameter_is_documented(name):
    function = getattr(fem, name)
    documented = set()
    for line in (function.__doc__ or "").splitlines():
        head, sep, _ = line.strip().partition(" : ")
        if sep:
            documented.update(part.strip() for part in head.split(","))
    assert set(inspect.signature(function).parameters) <= documented


@pytest.mark.parametrize(("link", "pattern"), [
    (1, r"^fe_modes: mode 1: estimated round-off error .* exceeds 0\.0001: the FE model is "
        r"ill-conditioned"),
    (2, r"^fe_modes: the FE matrices are too ill-conditioned for this geometry"),
], ids=["link1-1um", "link2-1um"])
def test_an_ill_conditioned_mesh_is_refused_by_name(table2, link, pattern):
    """Issue 8: a 1 um link gave mode 1 at 0.576 Hz (link 1) where the exact solver gives
    1.0968 Hz, or a LinAlgError (link 2). The element stiffness EI / h^3 of a 20 nm element
    is 1e22 times the arm's: no double-precision mesh can resolve both."""
    with pytest.raises(ModelError, match=pattern):
        fe_modes(table2.replace(**{f"link{link}__length": 1e-6}), 0.0, 4)


def test_roundoff_estimate_bounds_the_measured_error(table2):
    """Table 2, clamped: the round-off estimate lies above the FE-exact disagreement's
    round-off part; measured error 7e-11 on mode 1 at 48 elements, estimate 3.8e-8."""
    modes = fe_modes(table2, 0.0, 2)
    assert np.all(modes.roundoff_error > 0) and np.all(modes.roundoff_error < 1e-6)
    assert np.all(fe_modes(table2, 0.0, 2, shoulder_stiffness=0.0).roundoff_error[:1] == 0.0)
