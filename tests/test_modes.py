"""The exact solver against textbook closed forms, limits, and the independent FE model.

Closed forms are solved here with scipy.optimize.brentq on the classical characteristic
equations, never with flexarm's own code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import BARE
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from flexarm import ParameterError, fem, servo
from flexarm.modes import (
    eigenfrequencies,
    mode_count,
    single_link_eigenfrequencies,
    system_modes,
)

DEG = np.pi / 180


def _roots(func, n, step=0.05, start=1e-3):
    """The first n sign changes of func on (start, ...), refined by brentq."""
    out, a = [], start
    while len(out) < n:
        b = a + step
        if func(a) * func(b) < 0:
            out.append(brentq(func, a, b, xtol=1e-15, rtol=1e-15))
        a = b
    return np.array(out)


def _cantilever(mu):
    """Cantilever with tip mass ratio mu = M/(m L):
    1 + cos l cosh l + mu l (cos l sinh l - sin l cosh l) = 0, divided by cosh l
    (Blevins, Formulas for Natural Frequency and Mode Shape, 1979, Table 8-1 case 10)."""
    return lambda lam: (1 / np.cosh(lam) + np.cos(lam)
                        + mu * lam * (np.cos(lam) * np.tanh(lam) - np.sin(lam)))


def _spring_hinged(big_k):
    """Pinned root with torsional spring K = k L / EI, free tip; w = A sin + C sinh +
    B (cos - cosh) (Rao, Vibration of Continuous Systems, 2007, sec. 11.5)."""
    def det(lam):
        s, c, sh, ch = np.sin(lam), np.cos(lam), np.sinh(lam), np.cosh(lam)
        return np.linalg.det(np.array([[big_k / lam, big_k / lam, 2.0],
                                       [-s, sh, -(c + ch)], [-c, ch, s - sh]])) / ch**2
    return det


def _assert_same_modes(fe, exact, rel):
    """FE and exact circular frequencies agree; a rigid mode is exactly 0 in the exact
    solver and FE round-off (~1e-5 rad/s) in the FE model."""
    flex = exact > 0
    assert fe[flex] == pytest.approx(exact[flex], rel=rel)
    assert np.all(fe[~flex] < 1e-3) and np.all(exact[~flex] == 0.0)


def _link_lambda(params, link, omega):
    lk = params.link(link)
    return lk.length * (lk.mass_per_length * omega**2 / lk.flexural_rigidity) ** 0.25


# --- textbook values ----------------------------------------------------------------------

def test_uniform_clamped_free_beam_gives_the_textbook_eigenvalues(uniform):
    # Blevins Table 8-1, clamped-free: 1.87510407, 4.69409113, 7.85475744. Two equal bare
    # links at theta2 = 0 are one uniform beam of length L; tolerance 1e-9 as asked (the
    # solver brackets each root to 1e-12 relative in omega).
    lam = eigenfrequencies(uniform, 0.0, 3).lam[0]
    assert lam == pytest.approx([1.875104068711961, 4.694091132974175, 7.854757438237613],
                                rel=1e-9, abs=0)


def test_twenty_modes_without_overflow(uniform):
    # cos l cosh l = -1 solved as cos l + sech l = 0; modes up to lambda ~ 61 (cosh ~ 1e26)
    ref = _roots(lambda x: np.cos(x) + 1 / np.cosh(x), 20)
    lam = eigenfrequencies(uniform, 0.0, 20).lam[0]
    assert np.all(np.isfinite(lam))
    assert lam == pytest.approx(ref, rel=1e-9, abs=0)


@pytest.mark.parametrize("mu", [0.2, 1.0, 5.0], ids=["mu=0.2", "mu=1", "mu=5"])
def test_cantilever_with_tip_mass(table2, mu):
    p = table2.replace(**BARE)
    lk = p.link2
    p = p.replace(link2__tip_mass=mu * lk.beam_mass)
    ref = _roots(_cantilever(mu), 4)
    single = single_link_eigenfrequencies(p, 2, n_modes=4)
    assert _link_lambda(p, 2, single.omega[0]) == pytest.approx(ref, rel=1e-9, abs=0)


def test_blevins_tip_mass_value(table2):
    # Blevins Table 8-1 case 10 lists lambda_1 = 1.24792 for M/(mL) = 1 (6 digits)
    p = table2.replace(**BARE).replace(link1__tip_mass=table2.link1.beam_mass)
    om = single_link_eigenfrequencies(p, 1, n_modes=1).omega[0, 0]
    assert _link_lambda(p, 1, om) == pytest.approx(1.24792, abs=5e-6)


@pytest.mark.parametrize("big_k", [0.5, 5.0, 50.0], ids=["K=0.5", "K=5", "K=50"])
def test_spring_hinged_free_beam(table2, big_k):
    p = table2.replace(**BARE)
    k = big_k * p.link1.flexural_rigidity / p.link1.length
    ref = _roots(_spring_hinged(big_k), 3, start=0.05)
    om = single_link_eigenfrequencies(p, 1, hub_stiffness=k, n_modes=3).omega[0]
    assert _link_lambda(p, 1, om) == pytest.approx(ref, rel=1e-9, abs=0)


def test_pinned_free_has_a_rigid_mode_and_the_textbook_values(table2):
    # Blevins Table 8-1, pinned-free: 0 (rigid), 3.92660231, 7.06858275, 10.2101761
    p = table2.replace(**BARE)
    res = single_link_eigenfrequencies(p, 1, hub_stiffness=0.0, n_modes=4)
    assert res.rigid_body[0].tolist() == [True, False, False, False]
    assert res.omega[0, 0] == 0.0
    assert _link_lambda(p, 1, res.omega[0, 1:]) == pytest.approx(
        [3.926602312, 7.068582745, 10.21017612], rel=1e-9)


# --- limits ------------------------------------------------------------------------------

@pytest.mark.parametrize("joint", ["shoulder", "elbow"])
def test_stiff_joint_tends_to_rigid(table2, joint):
    rigid = eigenfrequencies(table2, 0.7, 5).omega[0]
    gaps = []
    for k in (1e3, 1e4, 1e5):
        kw = {f"{joint}_stiffness": k}
        om = eigenfrequencies(table2, 0.7, 5, **kw).omega[0]
        assert np.all(om < rigid)  # a finite spring is softer than a rigid joint
        gaps.append((rigid - om) / rigid)
    gaps = np.array(gaps)
    # the gap is the spring's compliance: it falls like 1/k (ratio 10 per decade; 8-12 allows
    # the second-order term at k = 1e3)
    assert np.all((gaps[:-1] / gaps[1:] > 8) & (gaps[:-1] / gaps[1:] < 12))
    assert np.all(gaps[-1] < 2e-4)


def test_a_very_stiff_elbow_tends_to_the_locked_one_at_the_rate_of_its_compliance(table2):
    # xi2 = k2 L / EI2 from 1e9 to 1e13: the spring's compliance moves the frequencies and
    # the tip displacement by O(1/xi2), so the difference from the locked elbow must fall
    # tenfold per decade (9-11x allows round-off at 1e13, where it is ~1e-13) and stay
    # below 1e-7 at xi2 = 1e9 (measured 1.7e-9). The previous two-link assembly lost digits
    # to round-off there (2e-7 at 5e9, 8e-4 at 5e12) and had to refuse such a joint.
    locked = system_modes(table2, 0.7, 4)
    per_xi = table2.link2.flexural_rigidity / (table2.link1.length + table2.link2.length)
    gaps = []
    for xi in (1e9, 1e10, 1e11, 1e12, 1e13):
        stiff = system_modes(table2, 0.7, 4, elbow_stiffness=xi * per_xi)
        gaps.append(max(np.max(np.abs(stiff.omega / locked.omega - 1)),
                        np.max(np.abs(stiff.tip_displacement / locked.tip_displacement - 1))))
    gaps = np.array(gaps)
    assert gaps[0] < 1e-7
    assert np.all((gaps[:-1] / gaps[1:] > 9) & (gaps[:-1] / gaps[1:] < 11))


def test_mirror_configurations_agree(table2):
    th = np.array([0.3, 1.0, 1.5, 2.5])
    a = eigenfrequencies(table2, th, 5, shoulder_stiffness=5.0).omega
    b = eigenfrequencies(table2, -th, 5, shoulder_stiffness=5.0).omega
    assert a == pytest.approx(b, rel=1e-11)


def test_frequencies_rise_with_joint_stiffness(table2):
    k = np.array([0.01, 0.1, 1.0, 10.0, 100.0, 1e3])
    om = eigenfrequencies(table2, np.full(k.size, 0.5), 5, shoulder_stiffness=k).omega
    assert np.all(np.diff(om, axis=0) > 0)


@pytest.mark.parametrize("change", [{"link2__tip_mass": 0.4}, {"link1__tip_mass": 1.0},
                                    {"link2__tip_inertia": 1e-3}, {"link1__hub_inertia": 0.1}],
                         ids=["payload", "elbow-mass", "payload-inertia", "hub-inertia"])
def test_added_mass_lowers_every_frequency(table2, change):
    base = eigenfrequencies(table2, 0.8, 5, shoulder_stiffness=3.0).omega
    heavy = eigenfrequencies(table2.replace(**change), 0.8, 5, shoulder_stiffness=3.0).omega
    assert np.all(heavy <= base * (1 + 1e-12))


def test_free_hub_reports_its_rigid_mode(table2):
    res = eigenfrequencies(table2, [0.0, 1.2], 4, shoulder_stiffness=0.0)
    assert np.all(res.frequency_hz[:, 0] == 0.0)
    assert res.rigid_body[:, 0].all() and not res.rigid_body[:, 1:].any()


def test_bad_arguments_are_refused(table2):
    with pytest.raises(ParameterError, match="shoulder_stiffness"):
        eigenfrequencies(table2, 0.0, 3, shoulder_stiffness=-1.0)
    with pytest.raises(ParameterError, match="n_modes"):
        eigenfrequencies(table2, 0.0, 0)
    with pytest.raises(ParameterError, match="theta2"):
        eigenfrequencies(table2, math.nan, 3)


# --- against the independent finite-element model -----------------------------------------

ANGLES = np.arange(0, 91, 5) * DEG


@pytest.mark.parametrize("kp", [None, 8.7], ids=["clamped", "spring-hinged"])
def test_exact_equals_fem_over_elbow_angles(table2, kp):
    k1 = math.inf if kp is None else servo.servo_stiffness(table2.motor1, kp)
    exact = eigenfrequencies(table2, ANGLES, 5, shoulder_stiffness=k1).omega
    fe = np.array([fem.fe_modes(table2, t, 5, shoulder_stiffness=k1).omega for t in ANGLES])
    # FE (Hermite cubics, default mesh) converges from above as h^4; its error for the
    # first 5 modes is ~2e-8 (docs/fem.md), so 1e-6 tests the exact solver, not the mesh.
    # Rayleigh-Ritz: FE is an upper bound, up to its eigen-solver round-off (~1e-9, mode 1)
    assert np.all(fe >= exact * (1 - 1e-8))
    assert fe == pytest.approx(exact, rel=1e-6, abs=0)


def test_exact_equals_fem_with_spring_hinged_elbow(table2):
    k2 = servo.servo_stiffness(table2.motor2, 20.0)
    exact = eigenfrequencies(table2, 1.0, 5, shoulder_stiffness=0.0, elbow_stiffness=k2)
    fe = fem.fe_modes(table2, 1.0, 5, shoulder_stiffness=0.0, elbow_stiffness=k2)
    assert fe.omega[1:] == pytest.approx(exact.omega[0, 1:], rel=1e-6)
    assert exact.omega[0, 0] == 0.0


def test_twenty_table2_modes_equal_fem(table2):
    exact = eigenfrequencies(table2, 0.7, 20).omega[0]
    fe = fem.fe_modes(table2, 0.7, 20, n_elements=160).omega
    # 160 elements per link: FE error grows with the mode (h^4) to 5.4e-7 at mode 20
    assert fe == pytest.approx(exact, rel=1e-6)
    assert np.all(np.diff(exact) > 0)


def test_single_link_equals_fem(table2):
    for link in (1, 2):
        for k in (0.0, 3.0, math.inf):
            ex = single_link_eigenfrequencies(table2, link, k, 4).omega[0]
            fe = fem.fe_single_link(table2, link, 4, hub_stiffness=k).omega
            _assert_same_modes(fe, ex, rel=1e-6)


def test_mode_shapes_equal_fem(table2):
    ex = system_modes(table2, 0.6, 5, shoulder_stiffness=4.0)
    fe = fem.fe_modes(table2, 0.6, 5, shoulder_stiffness=4.0)
    for name in ("hub_rotation", "tip_displacement"):
        a, b = getattr(ex, name), getattr(fe, name)
        sign = np.sign(ex.tip_displacement * fe.tip_displacement)
        # mass-normalised shapes: FE shape error ~ sqrt of its eigenvalue error
        assert a == pytest.approx(sign * b, rel=1e-4, abs=1e-6 * np.max(np.abs(a)))


# --- orthogonality -----------------------------------------------------------------------

@pytest.mark.parametrize(
    ("k1", "k2", "theta2"),
    [(math.inf, math.inf, 0.0), (0.0, math.inf, 45 * DEG), (6.0, 2.0, 80 * DEG)],
    ids=["clamped-locked", "free-locked", "springs"])
def test_modes_are_orthogonal_in_both_energy_products(table2, k1, k2, theta2):
    modes = system_modes(table2, theta2, 6, shoulder_stiffness=k1, elbow_stiffness=k2)
    big_m, big_k = modes.energy_products()
    # quadrature of the exact fields: round-off level, 1e-9 leaves room for 6 modes
    assert np.max(np.abs(big_m - np.eye(6))) < 1e-9
    assert np.max(np.abs(big_k - np.diag(modes.omega**2))) < 1e-9 * np.max(modes.omega**2)


def test_rigid_mode_shape_is_a_rigid_rotation(table2):
    modes = system_modes(table2, 0.9, 2, shoulder_stiffness=0.0)
    x = np.linspace(0, table2.link1.length, 7)
    phi = modes.shape(0, 1, x)
    psi0 = modes.hub_rotation[0]
    assert phi == pytest.approx((table2.link1.hub_offset + x) * psi0, rel=1e-10)
    assert abs(modes.tip_deflection[0]) < 1e-12


# --- the count never misses or invents a mode (property test) ----------------------------

def _zero_or(hi):
    """0 or a value in [1e-9 hi, hi]: parameters.py refuses nonzero values below 1e-12 (the
    numerics' bound), and a subnormal inertia (2.2e-309, once drawn) is no arm."""
    return st.one_of(st.just(0.0), st.floats(1e-9 * hi, hi))


links = st.fixed_dictionaries({
    "length": st.floats(0.2, 1.5), "beam_mass": st.floats(0.05, 1.0),
    "flexural_rigidity": st.floats(0.05, 5.0), "hub_inertia": _zero_or(0.05),
    "tip_mass": _zero_or(2.0), "tip_inertia": _zero_or(5e-3),
    "hub_offset": _zero_or(0.05), "tip_offset": _zero_or(0.05)})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])  # no slow shrinking
@given(l1=links, l2=links, theta2=st.floats(-math.pi, math.pi),
       k1=st.sampled_from([math.inf, 0.0, 0.5, 20.0]), frac=st.floats(0.05, 0.95))
def test_exact_and_fem_agree_on_random_arms(table2, l1, l2, theta2, k1, frac):
    p = table2.replace(**{f"link1__{k}": v for k, v in l1.items()},
                       **{f"link2__{k}": v for k, v in l2.items()})
    exact = eigenfrequencies(p, theta2, 4, shoulder_stiffness=k1).omega[0]
    fe = fem.fe_modes(p, theta2, 4, shoulder_stiffness=k1)
    # default 48 elements per link: FE discretisation error < 1e-6 for the first 4 modes of
    # such arms; a soft hub on a massless hub (k1 = 0.5, I_h1 = 0) adds FE round-off (7.9e-6
    # measured on mode 1, once drawn), which the FE model must itself bound: its
    # roundoff_error (2.7e-5 there) covers the disagreement
    flex = exact > 0
    rel = np.maximum(2e-6, fe.roundoff_error[flex])
    assert np.all(np.abs(fe.omega[flex] / exact[flex] - 1) <= rel)
    assert np.all(fe.omega[~flex] == 0.0) and np.all(exact[~flex] == 0.0)
    assert np.array_equal(fe.rigid_body, ~flex)
    # the counts agree at a frequency between two modes (away from either)
    omega = exact[1] + frac * (exact[2] - exact[1])
    assume(min(omega - exact[1], exact[2] - omega) > 1e-4 * omega)
    assert mode_count(p, theta2, omega, shoulder_stiffness=k1) == 2
    assert fem.fe_count_below(p, theta2, omega, shoulder_stiffness=k1) == 2


# --- figures -----------------------------------------------------------------------------

def test_the_sweep_figure_draws_each_flexible_mode_against_the_angle_in_degrees(table2):
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes

    before = plt.get_fignums()
    sweep = eigenfrequencies(table2, np.radians([0.0, 30.0, 60.0, 90.0]), 4,
                             shoulder_stiffness=0.0)
    ax = sweep.plot()
    assert isinstance(ax, Axes) and plt.get_fignums() == before  # its own Figure
    lines = ax.get_lines()
    assert len(lines) == 3  # the rigid mode 1 left out
    for line, mode in zip(lines, (1, 2, 3)):
        assert line.get_xdata() == pytest.approx([0.0, 30.0, 60.0, 90.0])
        assert line.get_ydata() == pytest.approx(sweep.frequency_hz[:, mode], rel=1e-15)
    assert ax.get_xlabel() == "theta2 [deg]"
    from matplotlib.figure import Figure

    given = Figure().add_subplot()
    assert sweep.plot(given, color="k") is given


def test_the_mode_shape_figure_draws_the_fields_along_the_arm(table2):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    modes = system_modes(table2, 0.4, 3)
    ax = modes.plot(n_points=11)
    assert plt.get_fignums() == before
    lines = ax.get_lines()[:6]  # per mode: link 1, then link 2 (then the guides)
    x1 = np.linspace(0.0, table2.link1.length, 11)
    x2 = np.linspace(0.0, table2.link2.length, 11)
    for i in range(3):
        phi1, phi2 = modes.shape(i, 1, x1), modes.shape(i, 2, x2)
        scale = max(np.max(np.abs(phi1)), np.max(np.abs(phi2)))
        assert lines[2 * i].get_ydata() == pytest.approx(phi1 / scale, abs=1e-15)
        assert lines[2 * i + 1].get_ydata() == pytest.approx(phi2 / scale, abs=1e-15)
        start2 = (table2.link1.hub_offset + table2.link1.length + table2.link1.tip_offset
                  + table2.link2.hub_offset)
        assert lines[2 * i + 1].get_xdata() == pytest.approx(start2 + x2)
        assert lines[2 * i].get_color() == lines[2 * i + 1].get_color()
