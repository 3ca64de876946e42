"""The paper's printed boundary conditions (eqs. 7-14), with each erratum switchable.

The printed equations keep some offset terms and drop others (docs/model.md, "Errata"). This
module builds their 8x8 characteristic matrix literally, as a boundary-value problem in the
coefficients of eq. (4), so that the effect of each difference on the frequencies can be
measured: with every correction switched on it is the consistent model of
:mod:`flexarm.modes` (an independent formulation of it, used as a cross-check in the tests);
with none it is the paper as printed (the moment-arm garble of eq. 9 read as docs/model.md says).

The printed set is not self-adjoint, so the Wittrick-Williams count does not apply: roots are
found as sign changes of the (row-scaled) determinant on a fine logarithmic grid, refined with
Brent's method. That is adequate for this comparison study; it is not the project's solver.

References
----------
.. [1] Milford & Asokanthan (1999), eqs. (7)-(14).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
from scipy.optimize import brentq

from flexarm.errors import ParameterError, SolverError
from flexarm.parameters import ArmParameters
from flexarm.servo import reflected_inertia

__all__ = ["CORRECTIONS", "printed_eigenfrequencies"]

#: The printed-versus-consistent differences, each switchable (docs/model.md, errata).
CORRECTIONS = {
    "hub_offset": "eqs. (7)-(8): w1(0) = o_h1 w1'(0) and the shear force's moment o_h1 EI1 w1'''",
    "axial_moment": "eq. (9): moment of link 2's axial inertia about the elbow axis",
    "axial_translation": "eq. (10): axial inertia moves with the elbow axis v_E, not w1(L1)",
    "continuity": "eq. (11): w2(0) = v_E cos(theta2) + o_h2 w1'(L1) (offsets in continuity)",
}


def _basis(beta: float, length: float, x: float) -> np.ndarray:
    """Rows [w, w', w'', w'''] of {sin, cos, e^-bx, e^-b(L-x)} at x, shape (4, 4)."""
    s, c = math.sin(beta * x), math.cos(beta * x)
    e0, e1 = math.exp(-beta * x), math.exp(-beta * (length - x))
    b = beta
    return np.array([
        [s, c, e0, e1],
        [b * c, -b * s, -b * e0, b * e1],
        [-b * b * s, -b * b * c, b * b * e0, b * b * e1],
        [-(b**3) * c, b**3 * s, -(b**3) * e0, b**3 * e1],
    ])


def _matrix(params: ArmParameters, theta2: float, omega: float, k1: float,
            corrections: frozenset[str]) -> np.ndarray:
    """The 8x8 characteristic matrix of the printed (or corrected) eqs. 7-14 at omega."""
    l1, l2 = params.link1, params.link2
    b1 = (l1.mass_per_length * omega**2 / l1.flexural_rigidity) ** 0.25
    b2 = (l2.mass_per_length * omega**2 / l2.flexural_rigidity) ** 0.25
    r10 = _basis(b1, l1.length, 0.0)
    r1l = _basis(b1, l1.length, l1.length)
    r20 = _basis(b2, l2.length, 0.0)
    r2l = _basis(b2, l2.length, l2.length)
    z = np.zeros(4)
    ei1, ei2, w2 = l1.flexural_rigidity, l2.flexural_rigidity, omega**2
    cos2, sin2 = math.cos(theta2), math.sin(theta2)
    axial = (l2.beam_mass + l2.tip_mass) * sin2**2
    hub_inertia = l1.hub_inertia + reflected_inertia(params.motor1)
    oh1 = l1.hub_offset if "hub_offset" in corrections else 0.0
    v_e = r1l[0] + l1.tip_offset * r1l[1]  # elbow axis displacement, in link 1's coefficients
    rows = []
    # (7) and (8): shoulder
    rows.append(np.concatenate([r10[0] - oh1 * r10[1], z]))
    if math.isinf(k1):
        rows.append(np.concatenate([r10[1], z]))
    else:
        rows.append(np.concatenate([ei1 * r10[2] - (k1 - w2 * hub_inertia) * r10[1]
                                    - oh1 * ei1 * r10[3], z]))
    # (9): moment balance of the elbow body
    arm = l1.tip_offset * cos2 + l2.hub_offset
    row9_1 = (ei1 * r1l[2] - w2 * (l1.tip_inertia + l1.tip_mass * l1.tip_offset**2) * r1l[1]
              - w2 * l1.tip_mass * l1.tip_offset * r1l[0])
    if "axial_moment" in corrections:
        row9_1 = row9_1 - w2 * l1.tip_offset * axial * v_e
    rows.append(np.concatenate([row9_1, -ei2 * r20[2] + arm * ei2 * r20[3]]))
    # (10): force balance of the elbow body
    carried = v_e if "axial_translation" in corrections else r1l[0]
    rows.append(np.concatenate([ei1 * r1l[3] + w2 * l1.tip_mass * v_e + w2 * axial * carried,
                                -ei2 * cos2 * r20[3]]))
    # (11) and (12): continuity
    offset = (l1.tip_offset * cos2 + l2.hub_offset) if "continuity" in corrections else 0.0
    rows.append(np.concatenate([-cos2 * r1l[0] - offset * r1l[1], r20[0]]))
    rows.append(np.concatenate([r1l[1], -r20[1]]))
    # (13) and (14): end point with the payload
    rows.append(np.concatenate([z, ei2 * r2l[2] - w2 * (l2.tip_inertia + l2.tip_mass
                                                        * l2.tip_offset**2) * r2l[1]
                                - w2 * l2.tip_mass * l2.tip_offset * r2l[0]]))
    rows.append(np.concatenate([z, ei2 * r2l[3] + w2 * l2.tip_mass * (r2l[0] + l2.tip_offset
                                                                      * r2l[1])]))
    m = np.array(rows)
    return m / np.linalg.norm(m, axis=1, keepdims=True)


def _frequency_ceiling(params: ArmParameters, n: int) -> float:
    """An upper bound [rad/s] on the consistent model's n-th natural frequency, in closed form.

    Clamping the elbow (w and w' fixed) is a constraint and removing the rigid bodies removes
    mass; both raise every eigenvalue (Courant's minimax principle), so the n-th frequency of
    the arm, at any elbow angle and any shoulder spring (at most the clamped one), is at most
    the n-th of the union of link 1 clamped-clamped and link 2 clamped-free, bare beams:
    lambda_k < (k + 1/2) pi + 0.02 and lambda_k < (k - 1/2) pi + 0.31 respectively (Blevins,
    Table 8-1: 4.7300, 7.8532, ... and 1.8751, 4.6941, ...), omega = lambda^2 / L^2
    sqrt(EI / m). Used only to place the root scan; the count n + 1 covers a free hub's
    rigid mode.
    """
    k = np.arange(1, n + 1)
    out = []
    for link, lam in ((params.link1, (k + 0.5) * math.pi + 0.02),
                      (params.link2, (k - 0.5) * math.pi + 0.31)):
        out.append(lam**2 / link.length**2
                   * math.sqrt(link.flexural_rigidity / link.mass_per_length))
    return float(np.sort(np.concatenate(out))[n - 1])


def printed_eigenfrequencies(params: ArmParameters, theta2: float, n_modes: int = 3, *,
                             corrections: Iterable[str] = (),
                             shoulder_stiffness: float = math.inf,
                             omega_max: float | None = None,
                             grid_points: int = 1500) -> np.ndarray:
    """Natural frequencies [Hz] from the printed eqs. (7)-(14), with chosen corrections.

    Parameters
    ----------
    params : ArmParameters
    theta2 : float
        Elbow angle [rad].
    n_modes : int
        Number of flexible modes (lowest first).
    corrections : iterable of str
        Keys of :data:`CORRECTIONS` to apply; all of them give the consistent model.
    shoulder_stiffness : float
        k1 [N m/rad]; ``inf`` clamps the shoulder (w1'(0) = 0 replaces eq. 8).
    omega_max : float, optional
        Upper end of the root scan [rad/s]; by default twice a closed-form upper bound of the
        consistent model's (n + 1)-th natural frequency (link 1 clamped-clamped and link 2
        clamped-free, see ``_frequency_ceiling``), so this module needs no solver of its own.
    grid_points : int
        Points of the logarithmic scan; roots closer than one grid step can be missed.

    Returns
    -------
    ndarray, shape (n_modes,)
        Natural frequencies [Hz].

    Raises
    ------
    ParameterError
        An unknown correction name.
    SolverError
        Fewer than ``n_modes`` sign changes below ``omega_max``.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm import default_parameters, eigenfrequencies
    >>> from flexarm.printed import CORRECTIONS, printed_eigenfrequencies
    >>> params = default_parameters()

    With every correction the printed equations give the consistent model's frequencies
    (:mod:`flexarm.modes`, an independent formulation); as printed, the first is 3.5 % high:

    >>> consistent = printed_eigenfrequencies(params, 0.0, 2, corrections=CORRECTIONS,
    ...                                       grid_points=200)
    >>> exact = eigenfrequencies(params, 0.0, 2).frequency_hz[0]
    >>> bool(np.allclose(consistent, exact, rtol=1e-9))
    True
    >>> printed_eigenfrequencies(params, 0.0, 2, grid_points=200).round(4)
    array([0.1855, 0.921 ])
    """
    chosen = frozenset(corrections)
    unknown = chosen - set(CORRECTIONS)
    if unknown:
        raise ParameterError(f"corrections: unknown {sorted(unknown)}; "
                             f"expected some of {sorted(CORRECTIONS)}")
    if omega_max is None:  # the printed roots lie near the consistent ones
        omega_max = 2.0 * _frequency_ceiling(params, n_modes + 1)

    def det(omega: float) -> float:
        return float(np.linalg.det(_matrix(params, theta2, omega, shoulder_stiffness, chosen)))

    grid = np.geomspace(omega_max * 1e-4, omega_max, grid_points)
    values = np.array([det(w) for w in grid])
    roots = []
    for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:]):
        if fa == 0.0:
            roots.append(a)
        elif fa * fb < 0:
            roots.append(brentq(det, a, b, xtol=1e-14 * b, rtol=1e-14))
        if len(roots) == n_modes:
            return np.array(roots) / (2 * math.pi)
    raise SolverError(f"printed_eigenfrequencies: found {len(roots)} of {n_modes} roots "
                      f"below omega_max = {omega_max:.4g} rad/s")
