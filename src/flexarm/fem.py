"""An independent finite-element model of the arm (Hermite beam elements, consistent mass).

This is the cross-check of the exact (dynamic-stiffness) eigenfrequencies: it is built from
the kinematics and the energy functional of docs/model.md only, and shares no code with the
exact solver.

Each link is an Euler-Bernoulli beam divided into ``n_elements`` equal Hermite-cubic
elements (nodal transverse deflection w and slope w' at every node). The rigid bodies enter
through a linear transformation ``u = T q`` from the independent degrees of freedom ``q`` to
the nodal values ``u`` of both beams plus the hub rotations, written out from the kinematic
constraints of docs/model.md:

- shoulder hub: ``w1(0) = o_h1 psi0``, ``w1'(0) = psi0`` (psi0 removed when clamped);
- elbow: ``psi1 = w1'(L1)``, ``v_E = w1(L1) + o_t1 psi1``,
  ``w2(0) = v_E cos(theta2) + o_h2 psi2`` and ``w2'(0) = psi2`` with ``psi2 = psi1`` for the
  locked elbow, ``psi2`` independent for the spring-hinged elbow;
- axial rigid translation of link 2 and payload ``u_a = v_E sin(theta2)``;
- payload ``w_P = w2(L2) + o_t2 w2'(L2)``.

Every rigid body adds a rank-one term ``m r r^T`` to the mass matrix, with ``r`` the row
vector that gives its coordinate from ``q``; the joint springs add ``k r r^T`` to the
stiffness matrix. Then ``K = T^T K_b T + sum k r r^T`` and ``M = T^T M_b T + sum m r r^T``,
symmetric by construction (the functional of docs/model.md is self-adjoint).

Accuracy of the default mesh (``DEFAULT_N_ELEMENTS`` = 48 elements per link, 192 DOFs for
the locked arm with a clamped shoulder): against a Richardson extrapolation of the
eigenvalues (24 and 48 elements), the first five frequencies of the Table 2 arm at
theta2 = 0 have relative errors 1e-11, 5e-11, 6e-9, 2.4e-8 and 6.9e-8 (the same at 90 deg);
the discretisation error falls as n^-4, and the round-off floor of mode 1 is about 1e-9
(it grows as n^4: 2e-8 at 64 elements). ``docs/fem.md`` has the table.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", Journal of Sound and Vibration 222(2),
   191-207, 1999. https://doi.org/10.1006/jsvi.1998.2020
.. [2] R. D. Cook, D. S. Malkus, M. E. Plesha and R. J. Witt, "Concepts and Applications of
   Finite Element Analysis", 4th ed., Wiley, 2002 (Hermite beam element, consistent mass).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexarm import validation
from flexarm._lazy import lazy_module
from flexarm.errors import ModelError, ParameterError
from flexarm.parameters import ArmParameters, Link
from flexarm.poles import Poles, split_poles
from flexarm.servo import reflected_inertia

if TYPE_CHECKING:
    import pandas as pd

    from flexarm.chain_parameters import ChainParameters

# scipy.linalg is loaded on first use (scipy's lazy submodules): start-up time (issue 14)
scipy = lazy_module("scipy")

__all__ = [
    "DEFAULT_N_ELEMENTS",
    "MAX_ROUNDOFF",
    "FEFrequencySweep",
    "FEMatrices",
    "FEModes",
    "fe_chain_eigenfrequencies",
    "fe_chain_matrices",
    "fe_chain_modes",
    "fe_count_below",
    "fe_damped_poles",
    "fe_eigenfrequencies",
    "fe_matrices",
    "fe_modes",
    "fe_single_link",
]

DEFAULT_N_ELEMENTS = 48
"""Elements per link of the default mesh: first five modes of Table 2 to < 1e-7 relative."""

MAX_ROUNDOFF = 1e-4
"""Largest estimated round-off error (relative, in omega) that :func:`fe_modes` returns; a
model whose estimate exceeds it is refused with a ModelError (``FEModes.roundoff_error``)."""


@dataclass(frozen=True, eq=False)
class FEMatrices:
    """Stiffness and mass matrices of the FE model and how to read its DOF vector.

    Attributes
    ----------
    stiffness : ndarray, shape (n, n)
        K [SI: N/m, N, N m/rad by DOF type], symmetric positive semi-definite.
    mass : ndarray, shape (n, n)
        M [SI: kg, kg m, kg m^2 by DOF type], symmetric positive definite.
    bending_stiffness : ndarray, shape (n, n)
        The beams' share ``T^T K_b T`` of K (no joint springs); structural damping uses it.
    dof_labels : tuple of str
        One label per DOF: ``"psi0"`` (hub rotation [rad]), ``"psi2"`` (link 2 root rotation
        of the spring-hinged elbow [rad]), ``"link1.w[3]"`` (deflection [m] at node 3),
        ``"link1.slope[3]"`` (slope [rad] at node 3), ...
    hub_rotation_index : int or None
        Index of ``psi0`` in the DOF vector; None when the hub is clamped.
    hub_rotation_row : ndarray, shape (n,)
        Row vector h with ``psi0 = h @ q`` (all zero when the hub is clamped).
    tip_displacement_row : ndarray, shape (n,)
        Row vector p with ``w_P = p @ q``, the payload's transverse displacement [m]
        (for a single link, ``w(L) + o_t w'(L)``).
    tip_deflection_row : ndarray, shape (n,)
        Row vector of ``w_P - R_P psi0``, w_P less the rigid rotation about the shoulder (R_P
        the payload's lever arm along link 2's normal, as in ``flexarm.modes``) [m].
    n_mechanisms : int
        Number of zero-frequency (rigid-body) modes: a free hub and a free elbow add one each.
    deflection_rows : tuple of ndarray, shape (n_elements + 1, n) each
        For each beam, the rows giving its nodal deflections w [m] from q.
    node_positions : tuple of ndarray, shape (n_elements + 1,) each
        Axial coordinate x of those nodes from the beam's root [m].
    theta2 : float
        Elbow angle [rad] (NaN for a single link).
    n_elements : int
        Elements per link.
    """

    stiffness: np.ndarray
    mass: np.ndarray
    bending_stiffness: np.ndarray
    dof_labels: tuple[str, ...]
    hub_rotation_index: int | None
    hub_rotation_row: np.ndarray
    tip_displacement_row: np.ndarray
    tip_deflection_row: np.ndarray
    n_mechanisms: int
    deflection_rows: tuple[np.ndarray, ...]
    node_positions: tuple[np.ndarray, ...]
    theta2: float
    n_elements: int
    #: Row vector e with ``psi2 - psi1 = e @ q``, the elbow's relative rotation (the elbow
    #: encoder) [rad]; all zero for a locked elbow or a single link.
    elbow_relative_rotation_row: np.ndarray | None = None

    @property
    def n_dofs(self) -> int:
        """Number of independent degrees of freedom."""
        return self.stiffness.shape[0]


@dataclass(frozen=True, eq=False)
class FEModes:
    """The lowest undamped modes of the FE model.

    It has the fields of ``flexarm.modes.SystemModes`` that :func:`flexarm.statespace.
    structure_system` needs (the ``ModalModel`` protocol), with the same layout: one row per
    mode.

    Attributes
    ----------
    omega : ndarray, shape (n_modes,)
        Natural angular frequencies [rad/s], ascending; rigid-body modes are exactly 0.
    frequency_hz : ndarray, shape (n_modes,)
        ``omega / (2 pi)`` [Hz].
    lam : ndarray, shape (n_modes,)
        Dimensionless frequency ``lambda = L (m_ref omega^2 / EI_ref)^(1/4)`` [-]: eq. (23)
        of [1] with L = L1 + L2 and link 1's m1, EI1 for the arm; the link's own L_l, m_l,
        EI_l for a single link.
    rigid_body : ndarray of bool, shape (n_modes,)
        True for the zero-frequency (mechanism) modes of a free hub or elbow.
    dof_vectors : ndarray, shape (n_modes, n_dofs)
        Mode vectors, mass-normalised: ``dof_vectors @ M @ dof_vectors.T = I``.
    hub_rotation : ndarray, shape (n_modes,)
        psi0 of each mass-normalised mode [rad / (kg^0.5 m)]; 0 for a clamped hub.
    tip_displacement : ndarray, shape (n_modes,)
        w_P of each mass-normalised mode.
    tip_deflection : ndarray, shape (n_modes,)
        w_P less the rigid rotation psi0 R_P (as in ``flexarm.modes.SystemModes``).
    roundoff_error : ndarray, shape (n_modes,)
        Estimated relative round-off error of ``omega`` (0 for a rigid mode): the larger of
        the a-priori bound ``eps omega_h^2 / shift`` (omega_h^2 = EI / (m h^4) of the
        stiffest element) and the cancellation ``eps |phi|^T |K| |phi| / omega^2`` of the
        mode's Rayleigh quotient, halved (omega, not omega^2). It overestimates the measured
        error 2-20x (docs/fem.md). Discretisation error is not in it.
    matrices : FEMatrices
        The model that was solved.
    """

    omega: np.ndarray
    frequency_hz: np.ndarray
    lam: np.ndarray
    rigid_body: np.ndarray
    dof_vectors: np.ndarray
    hub_rotation: np.ndarray
    tip_displacement: np.ndarray
    tip_deflection: np.ndarray
    roundoff_error: np.ndarray
    matrices: FEMatrices

    def to_dataframe(self) -> pd.DataFrame:
        """The modes as a table, one row per mode (the DOF vectors and matrices left out).

        The first columns are those of :meth:`flexarm.modes.SystemModes.to_dataframe`, so the
        FE and exact tables can be set side by side.

        Returns
        -------
        pandas.DataFrame
            Columns ``theta2_deg`` [deg] (NaN for a single link), ``mode`` (1 = the lowest),
            ``frequency_hz`` [Hz], ``omega`` [rad/s], ``lam`` [-], ``rigid_body`` (bool),
            the mass-normalised modal values ``hub_rotation``, ``tip_displacement`` and
            ``tip_deflection`` (SI, as in the attributes), and ``roundoff_error`` [-].

        Examples
        --------
        >>> from flexarm import default_parameters
        >>> from flexarm.fem import fe_modes
        >>> modes = fe_modes(default_parameters(), 0.0, 3, shoulder_stiffness=0.0,
        ...                  n_elements=8)
        >>> table = modes.to_dataframe()
        >>> print(table[["mode", "frequency_hz", "rigid_body"]].round(4).to_string(index=False))
         mode  frequency_hz  rigid_body
            1        0.0000        True
            2        0.6022       False
            3        1.4778       False
        >>> bool((table["roundoff_error"] < 1e-10).all())
        True
        """
        import pandas as pd

        return pd.DataFrame({
            "theta2_deg": math.degrees(self.matrices.theta2),
            "mode": np.arange(1, self.omega.size + 1), "frequency_hz": self.frequency_hz,
            "omega": self.omega, "lam": self.lam, "rigid_body": self.rigid_body,
            "hub_rotation": self.hub_rotation, "tip_displacement": self.tip_displacement,
            "tip_deflection": self.tip_deflection, "roundoff_error": self.roundoff_error})

    @property
    def elbow_relative_rotation(self) -> np.ndarray:
        """psi2 - psi1 of each mode, the elbow encoder's reading (0 for a locked elbow)."""
        row = self.matrices.elbow_relative_rotation_row
        if row is None:
            return np.zeros(self.omega.size)
        return self.dof_vectors @ row


@dataclass(frozen=True, eq=False)
class FEFrequencySweep:
    """Eigenfrequencies of the FE model over elbow angles.

    Attributes
    ----------
    theta2 : ndarray, shape (n_angles,)
        Elbow angles [rad].
    frequency_hz : ndarray, shape (n_angles, n_modes)
        Natural frequencies [Hz] at each angle, ascending along a row.
    lam : ndarray, shape (n_angles, n_modes)
        The same as dimensionless frequencies lambda (eq. 23 of [1]).
    rigid_body : ndarray of bool, shape (n_angles, n_modes)
        True for the zero-frequency modes of a free hub or elbow.
    """

    theta2: np.ndarray
    frequency_hz: np.ndarray
    lam: np.ndarray
    rigid_body: np.ndarray

    def to_dataframe(self) -> pd.DataFrame:
        """The sweep as a table, one row per angle and mode (angles outer).

        The columns are those of :meth:`flexarm.modes.Eigenfrequencies.to_dataframe`.

        Returns
        -------
        pandas.DataFrame
            Columns ``theta2_deg`` [deg], ``mode`` (1 = the lowest), ``frequency_hz`` [Hz],
            ``omega`` [rad/s], ``lam`` [-] and ``rigid_body`` (bool).

        Examples
        --------
        >>> import numpy as np
        >>> from flexarm import default_parameters
        >>> from flexarm.fem import fe_eigenfrequencies
        >>> sweep = fe_eigenfrequencies(default_parameters(), np.radians([0.0, 90.0]), 2,
        ...                             n_elements=8)
        >>> print(sweep.to_dataframe().round(3).to_string(index=False))
         theta2_deg  mode  frequency_hz  omega   lam  rigid_body
                0.0     1         0.179  1.126 1.153       False
                0.0     2         0.925  5.813 2.620       False
               90.0     1         0.224  1.404 1.288       False
               90.0     2         0.634  3.985 2.169       False
        """
        import pandas as pd

        n_angles, n_modes = self.frequency_hz.shape
        frequency_hz = self.frequency_hz.ravel()
        return pd.DataFrame({"theta2_deg": np.repeat(np.degrees(self.theta2), n_modes),
                             "mode": np.tile(np.arange(1, n_modes + 1), n_angles),
                             "frequency_hz": frequency_hz, "omega": 2 * np.pi * frequency_hz,
                             "lam": self.lam.ravel(), "rigid_body": self.rigid_body.ravel()})


# --------------------------------------------------------------------------- beam elements


def _beam_matrices(link: Link, n_elements: int) -> tuple[np.ndarray, np.ndarray]:
    """Assembled K_b, M_b of one uniform beam, nodal DOFs (w_0, w'_0, w_1, w'_1, ...)."""
    h = link.length / n_elements
    ke = link.flexural_rigidity / h**3 * np.array([
        [12.0, 6 * h, -12.0, 6 * h],
        [6 * h, 4 * h**2, -6 * h, 2 * h**2],
        [-12.0, -6 * h, 12.0, -6 * h],
        [6 * h, 2 * h**2, -6 * h, 4 * h**2]])
    me = link.mass_per_length * h / 420.0 * np.array([
        [156.0, 22 * h, 54.0, -13 * h],
        [22 * h, 4 * h**2, 13 * h, -3 * h**2],
        [54.0, 13 * h, 156.0, -22 * h],
        [-13 * h, -3 * h**2, -22 * h, 4 * h**2]])
    size = 2 * (n_elements + 1)
    stiffness = np.zeros((size, size))
    mass = np.zeros((size, size))
    for e in range(n_elements):
        block = slice(2 * e, 2 * e + 4)
        stiffness[block, block] += ke
        mass[block, block] += me
    return stiffness, mass


class _Model:
    """Bookkeeping of the transformation u = T q and of the rank-one rigid-body terms.

    ``u`` holds the hub rotations and every beam's nodal values. A coordinate is either
    independent (a column of T of its own) or fixed by a constraint as a combination of
    coordinates defined before it; rows of T are then combinations of earlier rows.
    """

    def __init__(self, n_elements: int) -> None:
        self.n_elements = n_elements
        self._rows: dict[str, dict[int, float]] = {}  # u name -> {q index: coefficient}
        self.labels: list[str] = []
        self._beams: list[tuple[str, Link]] = []
        self._mass_terms: list[tuple[float, dict[str, float]]] = []
        self._spring_terms: list[tuple[float, dict[str, float]]] = []

    def free(self, name: str) -> None:
        self._rows[name] = {len(self.labels): 1.0}
        self.labels.append(name)

    def fixed(self, name: str, combination: dict[str, float]) -> None:
        row: dict[int, float] = {}
        for other, coef in combination.items():
            for j, c in self._rows[other].items():
                row[j] = row.get(j, 0.0) + coef * c
        self._rows[name] = row

    def beam(self, name: str, link: Link, root: dict[str, dict[str, float]]) -> None:
        """Add a beam whose root deflection and slope are given combinations."""
        self.fixed(f"{name}.w[0]", root["w"])
        self.fixed(f"{name}.slope[0]", root["slope"])
        for node in range(1, self.n_elements + 1):
            self.free(f"{name}.w[{node}]")
            self.free(f"{name}.slope[{node}]")
        self._beams.append((name, link))

    def mass(self, value: float, combination: dict[str, float]) -> None:
        self._mass_terms.append((value, combination))

    def spring(self, value: float, combination: dict[str, float]) -> None:
        self._spring_terms.append((value, combination))

    def row(self, combination: dict[str, float]) -> np.ndarray:
        out = np.zeros(len(self.labels))
        for name, coef in combination.items():
            for j, c in self._rows[name].items():
                out[j] += coef * c
        return out

    def matrices(self, *, hub: str | None, tip: dict[str, float], radius: float,
                 n_mechanisms: int, theta2: float,
                 elbow: dict[str, float] | None = None) -> FEMatrices:
        n = self.n_elements
        nq = len(self.labels)
        bending = np.zeros((nq, nq))
        mass = np.zeros((nq, nq))
        deflection_rows = []
        positions = []
        for name, link in self._beams:
            kb, mb = _beam_matrices(link, n)
            names = [f"{name}.{kind}[{node}]" for node in range(n + 1)
                     for kind in ("w", "slope")]
            t = np.array([self.row({u: 1.0}) for u in names])
            bending += t.T @ kb @ t
            mass += t.T @ mb @ t
            deflection_rows.append(t[0::2].copy())
            positions.append(np.linspace(0.0, link.length, n + 1))
        bending = 0.5 * (bending + bending.T)  # T^T A T is symmetric only up to round-off
        mass = 0.5 * (mass + mass.T)
        stiffness = bending.copy()
        for value, combination in self._spring_terms:
            r = self.row(combination)
            stiffness += value * np.outer(r, r)
        for value, combination in self._mass_terms:
            r = self.row(combination)
            mass += value * np.outer(r, r)
        hub_index = None if hub is None else self.labels.index(hub)
        hub_row = self.row({hub: 1.0}) if hub is not None else np.zeros(nq)
        tip_row = self.row(tip)
        return FEMatrices(
            stiffness=stiffness, mass=mass, bending_stiffness=bending,
            dof_labels=tuple(self.labels), hub_rotation_index=hub_index,
            hub_rotation_row=hub_row, tip_displacement_row=tip_row,
            tip_deflection_row=tip_row - radius * hub_row, n_mechanisms=n_mechanisms,
            deflection_rows=tuple(deflection_rows), node_positions=tuple(positions),
            theta2=theta2, n_elements=n,
            elbow_relative_rotation_row=np.zeros(nq) if elbow is None else self.row(elbow))


def _hub(model: _Model, func: str, name: str, stiffness: float, inertia: float) -> str | None:
    """Add the hub rotation (independent unless clamped) with its inertia and spring."""
    stiffness = validation.nonnegative(name, stiffness, "N m/rad", where=func, allow_inf=True)
    if math.isinf(stiffness):
        model.fixed("psi0", {})
        return None
    model.free("psi0")
    model.mass(inertia, {"psi0": 1.0})
    model.spring(stiffness, {"psi0": 1.0})
    return "psi0"


# --------------------------------------------------------------------------- public API


def fe_matrices(params: ArmParameters, theta2: float, *,
                shoulder_stiffness: float = math.inf, elbow_stiffness: float = math.inf,
                n_elements: int = DEFAULT_N_ELEMENTS) -> FEMatrices:
    """Stiffness and mass matrices of the two-link arm (docs/model.md, "The arm").

    Parameters
    ----------
    params : ArmParameters
        Links, bodies and motors (Table 2 of [1]).
    theta2 : float
        Elbow angle theta2 [rad].
    shoulder_stiffness : float, default math.inf
        k1, torsional spring of the shoulder hub to ground [N m/rad]; ``math.inf`` clamps the
        hub (psi0 removed), 0 leaves it free (a rigid-body mode at 0 Hz).
    elbow_stiffness : float, default math.inf
        k2, torsional spring across the elbow [N m/rad]; ``math.inf`` locks the elbow,
        a finite value adds the independent root rotation psi2 of link 2 with
        ``1/2 k2 (psi2 - psi1)^2`` in V and ``1/2 I_h2 (psi2' - psi1')^2`` in T,
        I_h2 = link2.hub_inertia + I_m2 N_g2^2.
    n_elements : int, default DEFAULT_N_ELEMENTS
        Hermite elements per link.

    Returns
    -------
    FEMatrices

    Raises
    ------
    ParameterError
        A non-finite theta2, a negative or NaN stiffness, or ``n_elements < 1``.

    Notes
    -----
    The hub inertia is ``I_h1 + I_m1 N_g1^2`` (eq. A1). The rigid-body terms are
    ``m_t1 v_E^2``, ``I_t1 psi1^2``, ``(m_b2 + m_t2) u_a^2``, ``m_t2 w_P^2`` and
    ``I_t2 w2'(L2)^2`` in 2T, the energy functional of docs/model.md.

    Examples
    --------
    >>> import numpy as np

    Eight elements per link, a deflection and a slope at each of the 8 + 8 nodes beyond the
    clamped root: 32 DOFs; a free hub adds psi0 (a mechanism):

    >>> from flexarm import default_parameters
    >>> from flexarm.fem import fe_matrices
    >>> clamped = fe_matrices(default_parameters(), 0.0, n_elements=8)
    >>> clamped.n_dofs, clamped.dof_labels[:2], clamped.n_mechanisms
    (32, ('link1.w[1]', 'link1.slope[1]'), 0)
    >>> free = fe_matrices(default_parameters(), 0.0, shoulder_stiffness=0.0, n_elements=8)
    >>> free.n_dofs, free.dof_labels[free.hub_rotation_index], free.n_mechanisms
    (33, 'psi0', 1)
    >>> bool(np.allclose(free.mass, free.mass.T) and np.all(np.linalg.eigvalsh(free.mass) > 0))
    True
    """
    return _arm_matrices(params, theta2, shoulder_stiffness, elbow_stiffness, n_elements,
                         "fe_matrices")


def _arm_matrices(params: ArmParameters, theta2: float, shoulder_stiffness: float,
                  elbow_stiffness: float, n_elements: int, func: str,
                  shoulder_name: str = "shoulder_stiffness") -> FEMatrices:
    n = validation.count("n_elements", n_elements, where=func)
    theta2 = validation.finite("theta2", theta2, "rad", where=func)
    k2 = validation.nonnegative("elbow_stiffness", elbow_stiffness, "N m/rad", where=func,
                                allow_inf=True)
    link1, link2 = params.link1, params.link2
    model = _Model(n)
    hub = _hub(model, func, shoulder_name, shoulder_stiffness,
               link1.hub_inertia + reflected_inertia(params.motor1))
    # w1(0) = o_h1 psi0, w1'(0) = psi0
    model.beam("link1", link1, {"w": {"psi0": link1.hub_offset}, "slope": {"psi0": 1.0}})
    w1_tip, psi1 = f"link1.w[{n}]", f"link1.slope[{n}]"
    v_e = {w1_tip: 1.0, psi1: link1.tip_offset}  # v_E = w1(L1) + o_t1 psi1
    relative = None
    if math.isinf(k2):  # locked elbow: psi2 = psi1
        model.fixed("psi2", {psi1: 1.0})
    else:
        model.free("psi2")
        relative = {"psi2": 1.0, psi1: -1.0}
        model.spring(k2, relative)
        model.mass(link2.hub_inertia + reflected_inertia(params.motor2), relative)
    # w2(0) = v_E cos(theta2) + o_h2 psi2, w2'(0) = psi2
    w2_root = {key: value * math.cos(theta2) for key, value in v_e.items()}
    w2_root["psi2"] = link2.hub_offset
    model.beam("link2", link2, {"w": w2_root, "slope": {"psi2": 1.0}})
    # u_a = v_E sin(theta2) carries link 2 and the payload axially
    model.mass(link1.tip_mass, v_e)
    model.mass(link1.tip_inertia, {psi1: 1.0})
    model.mass((link2.beam_mass + link2.tip_mass) * math.sin(theta2) ** 2, v_e)
    w_p = {f"link2.w[{n}]": 1.0, f"link2.slope[{n}]": link2.tip_offset}  # w2 + o_t2 w2'
    model.mass(link2.tip_mass, w_p)
    model.mass(link2.tip_inertia, {f"link2.slope[{n}]": 1.0})
    radius = ((link1.hub_offset + link1.length + link1.tip_offset) * math.cos(theta2)
              + link2.hub_offset + link2.length + link2.tip_offset)
    mechanisms = int(shoulder_stiffness == 0) + int(k2 == 0)
    return model.matrices(hub=hub, tip=w_p, radius=radius, n_mechanisms=mechanisms,
                          theta2=theta2, elbow=relative)


def _single_link_matrices(params: ArmParameters, link: int, hub_stiffness: float,
                          n_elements: int, func: str) -> FEMatrices:
    if link not in (1, 2) or isinstance(link, bool):
        raise ParameterError(f"{func}: link = {link!r}: must be 1 or 2")
    n = validation.count("n_elements", n_elements, where=func)
    beam = params.link(link)
    model = _Model(n)
    hub = _hub(model, func, "hub_stiffness", hub_stiffness,
               beam.hub_inertia + reflected_inertia(params.motor(link)))
    name = f"link{link}"
    model.beam(name, beam, {"w": {"psi0": beam.hub_offset}, "slope": {"psi0": 1.0}})
    tip = {f"{name}.w[{n}]": 1.0, f"{name}.slope[{n}]": beam.tip_offset}
    model.mass(beam.tip_mass, tip)
    model.mass(beam.tip_inertia, {f"{name}.slope[{n}]": 1.0})
    return model.matrices(hub=hub, tip=tip,
                          radius=beam.hub_offset + beam.length + beam.tip_offset,
                          n_mechanisms=int(hub_stiffness == 0), theta2=math.nan)


def _eigen(matrices: FEMatrices, shift: float,
           n_modes: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``n_modes`` (all if None) omega^2 [rad^2/s^2] and mass-normalised vectors.

    ``K phi = omega^2 M phi`` is solved as ``M v = mu (K + shift M) v`` for the largest mu,
    ``omega^2 = 1/mu - shift``. Solved directly, the lowest omega^2 would carry a round-off
    error of about eps * omega_max^2 (1e-6 relative for the first Table 2 mode at 40
    elements per link); inverted, the error is about eps * (omega^2 + shift) / shift relative,
    and the shift (> 0) keeps K + shift M positive definite for a free hub.
    """
    stiffness, mass = matrices.stiffness, matrices.mass
    n = matrices.n_dofs
    count = n if n_modes is None else n_modes
    mu, vectors = scipy.linalg.eigh(mass, stiffness + shift * mass,
                                    subset_by_index=[n - count, n - 1])
    mu, vectors = mu[::-1], vectors[:, ::-1]
    omega_sq = np.clip(1.0 / mu - shift, 0.0, None)  # a rigid mode's round-off -> exactly 0
    shapes = vectors / np.sqrt(mu)  # v^T (K + shift M) v = 1, v^T M v = mu
    return omega_sq, shapes


def _reference_shift(length: float, mass_per_length: float, flexural_rigidity: float) -> float:
    """EI / (m L^4) [rad^2/s^2], the square of the frequency unit of eq. (23)."""
    return flexural_rigidity / (mass_per_length * length**4)


def _roundoff(matrices: FEMatrices, links: Sequence[Link], shift: float,
              omega_sq: np.ndarray, vectors: np.ndarray, rigid: np.ndarray) -> np.ndarray:
    """Estimated relative round-off error of each omega (see ``FEModes.roundoff_error``)."""
    eps = np.finfo(float).eps
    h = [lk.length / matrices.n_elements for lk in links]
    element = max(lk.flexural_rigidity / (lk.mass_per_length * hl**4)
                  for lk, hl in zip(links, h))
    a_priori = eps * element / shift
    magnitude = np.abs(vectors)
    cancellation = np.einsum("mi,ij,mj->m", magnitude, np.abs(matrices.stiffness), magnitude)
    with np.errstate(divide="ignore", invalid="ignore"):
        rayleigh = eps * cancellation / omega_sq
    return np.where(rigid, 0.0, 0.5 * np.maximum(a_priori, rayleigh))


def _solve(matrices: FEMatrices, n_modes: int, func: str, links: Sequence[Link],
           length: float, mass_per_length: float, flexural_rigidity: float) -> FEModes:
    n_modes = validation.count("n_modes", n_modes, where=func)
    if n_modes > matrices.n_dofs:
        raise ModelError(f"{func}: n_modes = {n_modes}: the model has only "
                         f"{matrices.n_dofs} DOFs; refine n_elements")
    shift = _reference_shift(length, mass_per_length, flexural_rigidity)
    try:
        omega_sq, shapes = _eigen(matrices, shift, n_modes)
    except np.linalg.LinAlgError:  # K + shift M not positive definite in floating point
        raise ModelError(f"{func}: the FE matrices are too ill-conditioned for this geometry "
                         f"at n_elements = {matrices.n_elements} (K + shift M lost "
                         "definiteness); use the exact solver") from None
    rigid = np.arange(n_modes) < matrices.n_mechanisms
    omega_sq = np.where(rigid, 0.0, omega_sq)  # a mechanism is exactly 0 Hz
    vectors = shapes.T  # one row per mode, as SystemModes.dof_vectors
    tip = vectors @ matrices.tip_displacement_row
    vectors = vectors * np.where(tip < 0, -1.0, 1.0)[:, None]  # sign convention: w_P >= 0
    error = _roundoff(matrices, links, shift, omega_sq, vectors, rigid)
    if np.any(error > MAX_ROUNDOFF):
        worst = int(np.argmax(error))
        raise ModelError(
            f"{func}: mode {worst + 1}: estimated round-off error {error[worst]:.2g} (relative) "
            f"exceeds {MAX_ROUNDOFF:g}: the FE model is ill-conditioned for this geometry at "
            f"n_elements = {matrices.n_elements} (fewer elements, or the exact solver)")
    omega = np.sqrt(omega_sq)
    return FEModes(
        omega=omega, frequency_hz=omega / (2 * np.pi),
        lam=length * (omega_sq * mass_per_length / flexural_rigidity) ** 0.25,
        rigid_body=rigid, dof_vectors=vectors,
        hub_rotation=vectors @ matrices.hub_rotation_row,
        tip_displacement=vectors @ matrices.tip_displacement_row,
        tip_deflection=vectors @ matrices.tip_deflection_row, roundoff_error=error,
        matrices=matrices)


def fe_modes(params: ArmParameters, theta2: float, n_modes: int = 5, *,
             shoulder_stiffness: float = math.inf, elbow_stiffness: float = math.inf,
             n_elements: int = DEFAULT_N_ELEMENTS) -> FEModes:
    """The lowest undamped modes of the two-link arm by finite elements.

    Parameters
    ----------
    params : ArmParameters
        Links, bodies and motors (Table 2 of [1]).
    theta2 : float
        Elbow angle [rad].
    n_modes : int, default 5
        Number of modes, lowest first.
    shoulder_stiffness, elbow_stiffness : float, default math.inf
        k1 and k2 [N m/rad], as in :func:`fe_matrices`.
    n_elements : int, default DEFAULT_N_ELEMENTS
        Hermite elements per link. The default gives the first five modes of Table 2 to
        < 1e-7 relative (see the module docstring); the error falls as n^-4.

    Returns
    -------
    FEModes
        ``lam`` is eq. (23) of [1]: ``f = lam^2 / (2 pi L^2) sqrt(EI1 / m1)``, L = L1 + L2.

    Raises
    ------
    ParameterError
        Bad theta2, stiffness, ``n_modes`` or ``n_elements``.
    ModelError
        ``n_modes`` larger than the number of DOFs, or an estimated round-off error above
        :data:`MAX_ROUNDOFF` (a geometry the mesh cannot resolve in floating point, e.g. a
        1 um link beside a 0.5 m one).

    Notes
    -----
    Solves ``K phi = omega^2 M phi`` with :func:`scipy.linalg.eigh` (``subset_by_index``).
    FE eigenvalues are upper bounds of the exact ones (Rayleigh-Ritz).

    Examples
    --------
    >>> import numpy as np

    Even eight elements per link give the exact frequencies (:mod:`flexarm.modes`) to about
    1e-5, from above; the modes are mass-normalised:

    >>> from flexarm import default_parameters, eigenfrequencies
    >>> from flexarm.fem import fe_matrices, fe_modes
    >>> params = default_parameters()
    >>> fe = fe_modes(params, 0.0, 3, n_elements=8)
    >>> fe.frequency_hz.round(3)
    array([0.179, 0.925, 4.505])
    >>> exact = eigenfrequencies(params, 0.0, 3).frequency_hz[0]
    >>> bool(np.all(fe.frequency_hz >= exact) and np.all(fe.frequency_hz / exact - 1 < 2e-5))
    True
    >>> M = fe.matrices.mass
    >>> bool(np.allclose(fe.dof_vectors @ M @ fe.dof_vectors.T, np.eye(3)))
    True
    """
    matrices = _arm_matrices(params, theta2, shoulder_stiffness, elbow_stiffness, n_elements,
                             "fe_modes")
    return _solve(matrices, n_modes, "fe_modes", (params.link1, params.link2),
                  params.total_length,
                  params.link1.mass_per_length, params.link1.flexural_rigidity)


def fe_single_link(params: ArmParameters, link: int, n_modes: int = 4, *,
                   hub_stiffness: float = math.inf,
                   n_elements: int = DEFAULT_N_ELEMENTS) -> FEModes:
    """Modes of one link alone on a grounded, spring-restrained hub (docs/model.md, Fig. A2).

    Parameters
    ----------
    params : ArmParameters
        Links, bodies and motors (Table 2 of [1]).
    link : {1, 2}
        Link 1 (tip body: the elbow motor m_t1, I_t1) or link 2 (tip body: the payload).
    n_modes : int, default 4
        Number of modes, lowest first.
    hub_stiffness : float, default math.inf
        k_l [N m/rad]; ``math.inf`` clamps the hub, 0 leaves it free.
    n_elements : int, default DEFAULT_N_ELEMENTS
        Hermite elements on the link.

    Returns
    -------
    FEModes
        ``lam = L_l (m_l omega^2 / EI_l)^(1/4)`` with the link's own length and properties
        (1.8751... for a bare cantilever); ``tip_displacement`` is ``w(L) + o_tl w'(L)``.

    Notes
    -----
    Hub inertia ``I_hl + I_ml N_gl^2``, ``w(0) = o_hl psi0``, ``w'(0) = psi0``;
    ``2 T_tip = m_tl (w(L) + o_tl w'(L))'^2 + I_tl w'(L)'^2``.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.fem import fe_single_link
    >>> from flexarm.modes import single_link_eigenfrequencies
    >>> params = default_parameters()
    >>> fe_single_link(params, 1, 2, n_elements=8).frequency_hz.round(3)
    array([0.389, 4.866])
    >>> single_link_eigenfrequencies(params, 1, n_modes=2).frequency_hz[0].round(3)  # exact
    array([0.389, 4.866])
    """
    matrices = _single_link_matrices(params, link, hub_stiffness, n_elements,
                                     "fe_single_link")
    beam = params.link(link)
    return _solve(matrices, n_modes, "fe_single_link", (beam,), beam.length,
                  beam.mass_per_length,
                  beam.flexural_rigidity)


def fe_count_below(params: ArmParameters, theta2: float, omega: float, *,
                   shoulder_stiffness: float = math.inf, elbow_stiffness: float = math.inf,
                   n_elements: int = DEFAULT_N_ELEMENTS) -> int:
    """Number of FE eigenvalues below omega, for a Wittrick-Williams count comparison.

    Parameters
    ----------
    params : ArmParameters
        Links, bodies and motors (Table 2 of [1]).
    theta2 : float
        Elbow angle [rad].
    omega : float
        Angular frequency [rad/s], finite and >= 0.
    shoulder_stiffness, elbow_stiffness : float
        k1, k2 [N m/rad] as in :func:`fe_matrices`.
    n_elements : int
        Hermite elements per link (default DEFAULT_N_ELEMENTS).

    Returns
    -------
    int
        The number of FE natural frequencies strictly below ``omega``. FE eigenvalues are
        upper bounds of the exact ones, so this count is never above the exact count J;
        the two agree when omega is not within the discretisation error of a frequency.

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters
    >>> from flexarm.fem import fe_count_below
    >>> from flexarm.modes import mode_count
    >>> params = default_parameters()
    >>> omega = 2 * math.pi * 10.0  # 10 Hz
    >>> fe_count_below(params, 0.0, omega, n_elements=8), mode_count(params, 0.0, omega)
    (4, 4)
    """
    omega = validation.nonnegative("omega", omega, "rad/s", where="fe_count_below")
    matrices = _arm_matrices(params, theta2, shoulder_stiffness, elbow_stiffness, n_elements,
                             "fe_count_below")
    shift = _reference_shift(params.total_length, params.link1.mass_per_length,
                             params.link1.flexural_rigidity)
    mu = scipy.linalg.eigh(matrices.mass, matrices.stiffness + shift * matrices.mass,
                           eigvals_only=True)
    return int(np.count_nonzero(1.0 / mu - shift < omega**2))


def fe_eigenfrequencies(params: ArmParameters, theta2: Sequence[float] | np.ndarray,
                        n_modes: int = 5, *, shoulder_stiffness: float = math.inf,
                        elbow_stiffness: float = math.inf,
                        n_elements: int = DEFAULT_N_ELEMENTS) -> FEFrequencySweep:
    """:func:`fe_modes` frequencies over an array of elbow angles.

    Parameters
    ----------
    params : ArmParameters
        Links, bodies and motors (Table 2 of [1]).
    theta2 : array_like of float, shape (n_angles,)
        Elbow angles [rad].
    n_modes : int, default 5
        Number of modes, lowest first.
    shoulder_stiffness, elbow_stiffness : float
        k1, k2 [N m/rad] as in :func:`fe_matrices`.
    n_elements : int
        Hermite elements per link (default DEFAULT_N_ELEMENTS).

    Returns
    -------
    FEFrequencySweep
        ``frequency_hz``, ``lam`` and ``rigid_body`` of shape (n_angles, n_modes).

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm import default_parameters
    >>> from flexarm.fem import fe_eigenfrequencies
    >>> sweep = fe_eigenfrequencies(default_parameters(), np.radians([0.0, 90.0]), 2,
    ...                             n_elements=8)
    >>> sweep.frequency_hz.round(3)
    array([[0.179, 0.925],
           [0.224, 0.634]])
    """
    angles = np.atleast_1d(np.asarray(theta2, dtype=float))
    if angles.ndim != 1:
        raise ParameterError(
            f"fe_eigenfrequencies: theta2 has shape {angles.shape}: expected a 1-D array")
    results = [fe_modes(params, float(a), n_modes, shoulder_stiffness=shoulder_stiffness,
                        elbow_stiffness=elbow_stiffness, n_elements=n_elements)
               for a in angles]
    return FEFrequencySweep(
        theta2=angles,
        frequency_hz=np.array([r.frequency_hz for r in results]).reshape(len(angles), -1),
        lam=np.array([r.lam for r in results]).reshape(len(angles), -1),
        rigid_body=np.array([r.rigid_body for r in results]).reshape(len(angles), -1))


def fe_damped_poles(params: ArmParameters, theta2: float, *, hub_stiffness: float,
                    hub_damping: float, n_modes: int = 4, structural_damping: float = 0.0,
                    elbow_stiffness: float = math.inf, elbow_damping: float = 0.0,
                    n_elements: int = DEFAULT_N_ELEMENTS) -> Poles:
    """Poles of the arm with a spring-damper hub (the proportional DC servo, eqs. A1-A3).

    Parameters
    ----------
    params : ArmParameters
        Links, bodies and motors (Table 2 of [1]).
    theta2 : float
        Elbow angle [rad].
    hub_stiffness : float
        k [N m/rad], e.g. ``servo.servo_stiffness(params.motor1, kp)`` (eq. A3).
    hub_damping : float
        c [N m s/rad] on psi0, e.g. ``servo.servo_damping(params.motor1)`` (eq. A1).
    n_modes : int, default 4
        Number of oscillatory poles returned (lowest natural frequency first).
    structural_damping : float, default 0.0
        Kelvin-Voigt coefficient beta [s] of the beams: ``beta T^T K_b T`` is added to C,
        which gives a clamped beam's mode a damping ratio ``beta omega / 2``.
    elbow_stiffness : float, default math.inf
        k2 [N m/rad] as in :func:`fe_matrices`: the elbow servo's spring
        ``servo.servo_stiffness(params.motor2, kp2)`` on the relative rotation psi2 - psi1.
    elbow_damping : float, default 0.0
        c2 [N m s/rad] on the relative rate psi2' - psi1', e.g.
        ``servo.servo_damping(params.motor2)``: the elbow motor's back-EMF and friction
        (docs/model.md, "Both joints servo-driven"). Needs a finite ``elbow_stiffness``.
    n_elements : int
        Hermite elements per link (default DEFAULT_N_ELEMENTS).

    Returns
    -------
    Poles
        The first ``n_modes`` oscillatory pairs and every real pole, ordered as in
        :mod:`flexarm.poles` (the type :func:`flexarm.statespace.closed_loop_poles` returns).

    Raises
    ------
    ParameterError
        Negative or NaN stiffness or damping, bad counts.
    ModelError
        Fewer than ``n_modes`` oscillatory poles.

    Notes
    -----
    ``(s^2 M + s C + K) x = 0`` with ``C = c h h^T + c2 e e^T + beta K_b`` (h the hub
    rotation row, e the elbow's relative rotation row).
    It is written in the coordinates of all undamped mass-normalised modes, ``x = Phi eta``
    (an exact change of basis, no truncation), and linearised in the companion form with the
    state ``(Omega eta, eta')``::

        d/dt [Omega eta; eta'] = [[0, Omega], [-Omega, -Phi^T C Phi]] [Omega eta; eta']

    whose norm is the highest FE frequency rather than its square, so the low poles keep
    their accuracy; the 2n eigenvalues come from :func:`scipy.linalg.eigvals`.

    Examples
    --------
    >>> import numpy as np

    The shoulder servo at K_P = 8.7 V/rad as a spring-damper hub (eqs. A1-A3). Without the
    damper the pole frequencies are the undamped modes of the spring-hinged arm:

    >>> from flexarm import default_parameters, servo
    >>> from flexarm.fem import fe_damped_poles, fe_modes
    >>> params = default_parameters()
    >>> k = servo.servo_stiffness(params.motor1, 8.7)
    >>> c = servo.servo_damping(params.motor1)
    >>> poles = fe_damped_poles(params, 0.0, hub_stiffness=k, hub_damping=c, n_modes=2,
    ...                         n_elements=8)
    >>> poles.frequency_hz.round(3), poles.damping_ratio.round(4)
    (array([0.173, 0.919]), array([0.0121, 0.014 ]))
    >>> undamped = fe_damped_poles(params, 0.0, hub_stiffness=k, hub_damping=0.0, n_modes=2,
    ...                            n_elements=8)
    >>> modes = fe_modes(params, 0.0, 2, shoulder_stiffness=k, n_elements=8)
    >>> bool(np.allclose(undamped.frequency_hz, modes.frequency_hz, rtol=1e-9))
    True
    """
    func = "fe_damped_poles"
    c = validation.nonnegative("hub_damping", hub_damping, "N m s/rad", where=func)
    beta = validation.nonnegative("structural_damping", structural_damping, "s", where=func)
    c2 = validation.nonnegative("elbow_damping", elbow_damping, "N m s/rad", where=func)
    n_modes = validation.count("n_modes", n_modes, where=func)
    matrices = _arm_matrices(params, theta2, hub_stiffness, elbow_stiffness, n_elements,
                             func, shoulder_name="hub_stiffness")
    if c2 > 0 and math.isinf(elbow_stiffness):
        raise ParameterError(f"{func}: elbow_damping = {c2!r} needs a finite elbow_stiffness "
                             "(a locked elbow has no relative rate to damp)")
    shift = _reference_shift(params.total_length, params.link1.mass_per_length,
                             params.link1.flexural_rigidity)
    omega_sq, phi = _eigen(matrices, shift)
    omega = np.sqrt(omega_sq)
    hub = matrices.hub_rotation_row @ phi
    elbow = matrices.elbow_relative_rotation_row @ phi
    damping = (c * np.outer(hub, hub) + c2 * np.outer(elbow, elbow)
               + beta * (phi.T @ matrices.bending_stiffness @ phi))
    n = len(omega)
    state = np.block([[np.zeros((n, n)), np.diag(omega)],
                      [-np.diag(omega), -damping]])
    # LAPACK returns real eigenvalues with an exactly zero imaginary part; the absolute floor
    # (scale) only catches the split of a double zero pole (free hub, c = 0) by round-off.
    split = split_poles(scipy.linalg.eigvals(state), scale=max(float(omega[-1]), 1.0))
    if split.frequency_hz.size < n_modes:
        raise ModelError(f"{func}: n_modes = {n_modes}: only {split.frequency_hz.size} "
                         "oscillatory poles")
    n_real = split.real_poles.size
    return Poles(frequency_hz=split.frequency_hz[:n_modes],
                 damping_ratio=split.damping_ratio[:n_modes], real_poles=split.real_poles,
                 poles=np.concatenate([split.poles[:n_modes],
                                       split.poles[len(split.poles) - n_real:]]))


# --------------------------------------------------------------------------- N links


def fe_chain_matrices(params: ChainParameters, joint_angles: Sequence[float], *,
                      joint_stiffness: Sequence[float] | None = None,
                      n_elements: int = DEFAULT_N_ELEMENTS) -> FEMatrices:
    """Stiffness and mass matrices of an N-link arm (docs/model.md, "N links").

    Parameters
    ----------
    params : flexarm.chain_parameters.ChainParameters
        The N links and motors.
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad] (empty for one link).
    joint_stiffness : sequence of N floats, optional
        k1 ... kN [N m/rad]: ``math.inf`` locks joint j (clamps the shoulder), 0 frees it.
        Default: all locked, the shoulder clamped.
    n_elements : int, default DEFAULT_N_ELEMENTS
        Hermite elements per link.

    Returns
    -------
    FEMatrices
        ``theta2`` is theta2 (NaN for one link); ``elbow_relative_rotation_row`` is joint
        2's relative rotation (zero when locked or for one link).

    Notes
    -----
    The constraints, written out joint by joint as in :func:`fe_matrices`: link j's root
    rotation is ``psi_j`` (free for a hinged joint, else equal to link j - 1's tip slope;
    link 1's is the hub rotation psi0); the joint axis after link j moves across link j by
    ``v_j = w_j(L_j) + o_tj w_j'(L_j)`` and, with link j, along it by ``u_j``; link j + 1
    then translates along its axis by ``u_(j+1) = u_j cos theta + v_j sin theta`` and its
    root is ``w_(j+1)(0) = v_j cos theta - u_j sin theta + o_h(j+1) psi_(j+1)``. Rigid-body
    terms of 2T: ``(m_bj + m_tj) u_j^2``, ``m_tj v_j^2``, ``I_tj w_j'(L_j)^2`` and the hub
    inertia ``I_hj + I_mj N_gj^2`` on the joint's relative rotation.

    Examples
    --------
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> from flexarm.fem import fe_chain_matrices, fe_matrices
    >>> from flexarm import default_parameters
    >>> chain = fe_chain_matrices(load_chain_parameters(), [0.5], n_elements=8)
    >>> chain.n_dofs == fe_matrices(default_parameters(), 0.5, n_elements=8).n_dofs
    True
    """
    func = "fe_chain_matrices"
    n = validation.count("n_elements", n_elements, where=func)
    n_links = params.n_links
    angles = [validation.finite(f"joint_angles[{i}]", a, "rad", where=func)
              for i, a in enumerate(joint_angles)]
    if len(angles) != n_links - 1:
        raise ParameterError(f"{func}: {len(angles)} joint angles for {n_links} links "
                             f"(theta2..theta{n_links})")
    stiff = [math.inf] * n_links if joint_stiffness is None else list(joint_stiffness)
    if len(stiff) != n_links:
        raise ParameterError(f"{func}: {len(stiff)} joint stiffnesses for {n_links} joints")
    stiff = [validation.nonnegative(f"joint_stiffness[{j + 1}]", k, "N m/rad", where=func,
                                    allow_inf=True) for j, k in enumerate(stiff)]
    model = _Model(n)
    first = params.link(1)
    hub = _hub(model, func, "joint_stiffness[1]", stiff[0],
               first.hub_inertia + reflected_inertia(params.motor(1)))
    axial: dict[str, float] = {}  # u_(j-1), along link j - 1
    across: dict[str, float] = {}  # v_(j-1), across link j - 1
    tip_slope = None
    relative_2 = None
    direction = [0.0]
    for j in range(1, n_links + 1):
        link = params.link(j)
        name = f"link{j}"
        if j == 1:
            root_slope = "psi0"
            root_w: dict[str, float] = {"psi0": link.hub_offset}
            u_j: dict[str, float] = {}
        else:
            theta = angles[j - 2]
            direction.append(direction[-1] + theta)
            c, s = math.cos(theta), math.sin(theta)
            root_slope = f"psi{j}"
            if math.isinf(stiff[j - 1]):
                model.fixed(root_slope, {tip_slope: 1.0})
            else:
                model.free(root_slope)
                relative = {root_slope: 1.0, tip_slope: -1.0}
                model.spring(stiff[j - 1], relative)
                model.mass(link.hub_inertia + reflected_inertia(params.motor(j)), relative)
                if j == 2:
                    relative_2 = relative
            u_j = _combine((c, axial), (s, across))
            root_w = _combine((c, across), (-s, axial))
            root_w[root_slope] = root_w.get(root_slope, 0.0) + link.hub_offset
        model.beam(name, link, {"w": root_w, "slope": {root_slope: 1.0}})
        tip_slope = f"{name}.slope[{n}]"
        v_j = {f"{name}.w[{n}]": 1.0, tip_slope: link.tip_offset}
        model.mass(link.beam_mass + link.tip_mass, u_j)
        model.mass(link.tip_mass, v_j)
        model.mass(link.tip_inertia, {tip_slope: 1.0})
        axial, across = u_j, v_j
    radius = sum((lk.hub_offset + lk.length + lk.tip_offset)
                 * math.cos(direction[-1] - direction[j]) for j, lk in enumerate(params.links))
    mechanisms = sum(int(k == 0) for k in stiff)
    return model.matrices(hub=hub, tip=across, radius=radius, n_mechanisms=mechanisms,
                          theta2=angles[0] if angles else math.nan, elbow=relative_2)


def _combine(*terms: tuple[float, dict[str, float]]) -> dict[str, float]:
    """sum of coefficient * combination, as one combination of coordinate names."""
    out: dict[str, float] = {}
    for coef, combination in terms:
        for key, value in combination.items():
            out[key] = out.get(key, 0.0) + coef * value
    return out


def fe_chain_modes(params: ChainParameters, joint_angles: Sequence[float], n_modes: int = 5,
                   *, joint_stiffness: Sequence[float] | None = None,
                   n_elements: int = DEFAULT_N_ELEMENTS) -> FEModes:
    """The lowest undamped modes of an N-link arm by finite elements.

    Parameters
    ----------
    params : flexarm.chain_parameters.ChainParameters
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad].
    n_modes : int, default 5
        Number of modes, lowest first.
    joint_stiffness : sequence of N floats, optional
        k1 ... kN [N m/rad] as in :func:`fe_chain_matrices`.
    n_elements : int, default DEFAULT_N_ELEMENTS
        Hermite elements per link.

    Returns
    -------
    FEModes
        ``lam = L (m_1 omega^2 / EI_1)^(1/4)``, L = L1 + ... + LN.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> from flexarm.fem import fe_chain_modes, fe_modes
    >>> from flexarm import default_parameters
    >>> chain = fe_chain_modes(load_chain_parameters(), [0.5], 3, n_elements=8)
    >>> two = fe_modes(default_parameters(), 0.5, 3, n_elements=8)
    >>> bool(np.allclose(chain.omega, two.omega, rtol=1e-12))
    True
    """
    matrices = fe_chain_matrices(params, joint_angles, joint_stiffness=joint_stiffness,
                                 n_elements=n_elements)
    first = params.link(1)
    return _solve(matrices, n_modes, "fe_chain_modes", params.links, params.total_length,
                  first.mass_per_length, first.flexural_rigidity)


def fe_chain_eigenfrequencies(params: ChainParameters, joint_angles: np.ndarray,
                              n_modes: int = 5, *,
                              joint_stiffness: Sequence[float] | None = None,
                              n_elements: int = DEFAULT_N_ELEMENTS) -> np.ndarray:
    """:func:`fe_chain_modes` frequencies [Hz] over configurations.

    Parameters
    ----------
    params : flexarm.chain_parameters.ChainParameters
    joint_angles : array_like, shape (n_configs, N - 1)
        theta2 ... thetaN of each configuration [rad]; for a single link (no joint angle)
        an empty array, ``np.zeros((n_configs, 0))`` (one configuration if 1-D).
    n_modes : int, default 5
    joint_stiffness : sequence of N floats, optional
        k1 ... kN [N m/rad] as in :func:`fe_chain_matrices`.
    n_elements : int
        Hermite elements per link.

    Returns
    -------
    ndarray, shape (n_configs, n_modes)
        Natural frequencies [Hz].

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> from flexarm.fem import fe_chain_eigenfrequencies
    >>> fe_chain_eigenfrequencies(load_chain_parameters(), np.radians([[0.0], [90.0]]), 2,
    ...                           n_elements=8).round(3)
    array([[0.179, 0.925],
           [0.224, 0.634]])
    """
    angles = np.asarray(joint_angles, dtype=float)
    n_angles = params.n_links - 1
    if n_angles == 0:
        if angles.size != 0:
            raise ParameterError(f"joint_angles: a single link has no joint angle, got shape "
                                 f"{angles.shape}")
        angles = np.zeros((angles.shape[0] if angles.ndim == 2 else 1, 0))
    elif angles.ndim > 2 or angles.size % n_angles != 0 or (angles.ndim == 2
                                                            and angles.shape[1] != n_angles):
        raise ParameterError(f"joint_angles has shape {angles.shape}: expected (n_configs, "
                             f"{n_angles}), the angles theta2..theta{params.n_links} [rad]")
    else:
        angles = angles.reshape(-1, n_angles)
    return np.array([fe_chain_modes(params, row, n_modes, joint_stiffness=joint_stiffness,
                                    n_elements=n_elements).frequency_hz for row in angles])
