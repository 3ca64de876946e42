"""Exact system modes of the two-link arm (and of one link on its own).

The characteristic matrix is the exact dynamic stiffness matrix K(omega) of the arm: the two
beams' exact dynamic stiffnesses (:mod:`flexarm.dynamic_stiffness`) assembled with the rigid
bodies of docs/model.md through their kinematics, plus the joint springs. Its entries are the
natural boundary conditions of Hamilton's principle for docs/model.md's energy functional
(docs/model.md derives them and shows that they reduce to eqs. 7-14 of [1] when the offsets
vanish). K(omega) is real and symmetric, so the modes are orthogonal in the kinetic- and
strain-energy inner products.

Eigenvalues are found with the Wittrick-Williams algorithm [2]: the number of natural
frequencies below omega is

    J(omega) = sum over beams of J_m(omega) + s{K(omega)}

with J_m the clamped-clamped count of each beam and s{K} the number of negative eigenvalues
of K(omega). Bisection on J brackets every eigenvalue individually, so no mode can be missed,
duplicated or invented, close roots are separated and repeated roots keep their multiplicity;
the poles of det K (the beams' clamped-clamped frequencies) never confuse it.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", J. Sound Vib. 222(2), 191-207, 1999.
   https://doi.org/10.1006/jsvi.1998.2020
.. [2] W. H. Wittrick and F. W. Williams, "A general algorithm for computing natural
   frequencies of elastic structures", Q. J. Mech. Appl. Math. 24(3), 263-284, 1971.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexarm import validation
from flexarm.dynamic_stiffness import (
    beam_dynamic_stiffness,
    clamped_clamped_count,
    field_coefficients,
    field_values,
)
from flexarm.errors import ParameterError, SolverError
from flexarm.parameters import ArmParameters
from flexarm.servo import reflected_inertia

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "Eigenfrequencies",
    "SystemModes",
    "eigenfrequencies",
    "mode_count",
    "single_link_eigenfrequencies",
    "single_link_modes",
    "system_modes",
]


# ---------------------------------------------------------------------------------------------
# Assembly: beams + rigid bodies + springs, batched over configurations
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Beam:
    flexural_rigidity: float
    mass_per_length: float
    length: float
    link: int
    transform: np.ndarray  # (batch, 4, n_dofs): global DOFs -> [w(0), w'(0), w(L), w'(L)]


@dataclass(frozen=True)
class _Assembly:
    dof_names: tuple[str, ...]
    beams: tuple[_Beam, ...]
    stiffness: np.ndarray  # (batch, n, n) lumped springs
    mass: np.ndarray  # (batch, n, n) rigid bodies
    rows: dict[str, np.ndarray]  # named outputs as (batch, n) rows of the DOF vector
    reference: ArmParameters
    mechanisms: np.ndarray  # (batch,) number of zero-frequency modes (free joints)

    @property
    def batch(self) -> int:
        return self.stiffness.shape[0]

    def take(self, index: np.ndarray) -> _Assembly:
        """The configurations ``index`` (repeats allowed) of the batch."""
        return _Assembly(
            self.dof_names,
            tuple(_Beam(b.flexural_rigidity, b.mass_per_length, b.length, b.link,
                        b.transform[index]) for b in self.beams),
            self.stiffness[index], self.mass[index],
            {k: v[index] for k, v in self.rows.items()}, self.reference,
            self.mechanisms[index])

    def matrix(self, omega: np.ndarray) -> np.ndarray:
        """K(omega) for each configuration (omega has shape (batch,))."""
        k = self.stiffness - (omega**2)[:, None, None] * self.mass
        for b in self.beams:
            d = beam_dynamic_stiffness(omega, flexural_rigidity=b.flexural_rigidity,
                                       mass_per_length=b.mass_per_length, length=b.length)
            k = k + np.swapaxes(b.transform, 1, 2) @ (d @ b.transform)
        return k

    def beam_count(self, omega: np.ndarray) -> np.ndarray:
        """Sum of the beams' clamped-clamped counts J_m below omega."""
        total = np.zeros(omega.shape, dtype=int)
        for b in self.beams:
            x = (b.mass_per_length * omega**2 / b.flexural_rigidity) ** 0.25 * b.length
            total += clamped_clamped_count(x)
        return total


def _outer(row: np.ndarray, weight: np.ndarray | float) -> np.ndarray:
    """weight r r^T for each configuration of a batch of rows r, shape (batch, n, n)."""
    return np.asarray(weight).reshape(-1, 1, 1) * row[:, :, None] * row[:, None, :]


#: Largest finite elbow stiffness, as xi2 = k2 L / EI2 (Table 1): measured on Table 2 at 0 and
#: 1 rad, the frequencies of a finite stiffness differ from the locked elbow's by 2.7e-8 at
#: xi2 = 5e8 (round-off and the physics alike), 2.3e-7 at 5e9, 3.7e-6 at 5e10 and 7.7e-4 at
#: 5e12: past 1e9 the round-off, not the joint, makes the difference.
MAX_ELBOW_XI = 1e9


def _check_stiffness(name: str, value: np.ndarray) -> None:
    if np.any(np.isnan(value)) or np.any(value < 0):
        raise ParameterError(f"{name} = {value!r}: must be >= 0 [N m/rad] (inf = rigid)")
    if np.any(np.isinf(value)) and not np.all(np.isinf(value)):
        raise ParameterError(f"{name}: mixes infinite (rigid) and finite values in one sweep")


def _two_link_assembly(params: ArmParameters, theta2: np.ndarray, shoulder_stiffness: np.ndarray,
                       elbow_stiffness: np.ndarray) -> _Assembly:
    """docs/model.md's arm: DOFs psi0, v_E, psi1, [psi2], w2(L2), w2'(L2)."""
    theta2, k1, k2 = np.broadcast_arrays(np.asarray(theta2, float),
                                         np.asarray(shoulder_stiffness, float),
                                         np.asarray(elbow_stiffness, float))
    theta2, k1, k2 = theta2.ravel(), k1.ravel(), k2.ravel()
    if not np.all(np.isfinite(theta2)):
        raise ParameterError(f"theta2 = {theta2!r}: must be finite [rad]")
    _check_stiffness("shoulder_stiffness", k1)
    _check_stiffness("elbow_stiffness", k2)
    l1, l2 = params.link1, params.link2
    xi2 = np.where(np.isinf(k2), 0.0, k2) * (l1.length + l2.length) / l2.flexural_rigidity
    if np.max(xi2, initial=0.0) > MAX_ELBOW_XI:
        worst = float(np.max(k2[np.isfinite(k2)]))
        raise ParameterError(
            f"elbow_stiffness = {worst:g} N m/rad: xi2 = k2 L / EI2 = {np.max(xi2):.3g} is "
            f"above {MAX_ELBOW_XI:g}, where the solver loses digits to round-off (2e-7 "
            "relative at 5e9, 8e-4 at 5e12) while the joint is locked to 8 digits: give inf "
            "(a locked elbow)")
    clamped = bool(np.all(np.isinf(k1)))
    locked = bool(np.all(np.isinf(k2)))
    names = ["hub_rotation", "elbow_displacement", "elbow_rotation", "link2_root_rotation",
             "tip_beam_displacement", "tip_beam_rotation"]
    idx = {n: i for i, n in enumerate(names)}
    nb, n = theta2.size, len(names)
    cos2, sin2 = np.cos(theta2), np.sin(theta2)

    def unit(name: str) -> np.ndarray:
        row = np.zeros((nb, n))
        row[:, idx[name]] = 1.0
        return row

    psi0, v_e, psi1 = unit("hub_rotation"), unit("elbow_displacement"), unit("elbow_rotation")
    psi2 = psi1 if locked else unit("link2_root_rotation")
    w_t, th_t = unit("tip_beam_displacement"), unit("tip_beam_rotation")
    t1 = np.stack([l1.hub_offset * psi0, psi0, v_e - l1.tip_offset * psi1, psi1], axis=1)
    t2 = np.stack([cos2[:, None] * v_e + l2.hub_offset * psi2, psi2, w_t, th_t], axis=1)

    w_p = w_t + l2.tip_offset * th_t
    mass = (_outer(psi0, l1.hub_inertia + reflected_inertia(params.motor1))
            + _outer(v_e, l1.tip_mass + (l2.beam_mass + l2.tip_mass) * sin2**2)
            + _outer(psi1, l1.tip_inertia)
            + _outer(w_p, l2.tip_mass)
            + _outer(th_t, l2.tip_inertia))
    stiffness = np.zeros((nb, n, n))
    if not clamped:
        stiffness += _outer(psi0, k1)
    if not locked:
        rel = psi2 - psi1
        mass += _outer(rel, l2.hub_inertia + reflected_inertia(params.motor2))
        stiffness += _outer(rel, k2)
    radius = (l1.hub_offset + l1.length + l1.tip_offset) * cos2 + (
        l2.hub_offset + l2.length + l2.tip_offset)
    rows = {"hub_rotation": psi0, "elbow_displacement": v_e, "elbow_rotation": psi1,
            "elbow_relative_rotation": psi2 - psi1,  # the elbow encoder; 0 when locked
            "tip_displacement": w_p, "tip_deflection": w_p - radius[:, None] * psi0,
            "tip_rotation": th_t}
    keep = [i for i, name in enumerate(names)
            if not ((clamped and name == "hub_rotation")
                    or (locked and name == "link2_root_rotation"))]
    beams = (_Beam(l1.flexural_rigidity, l1.mass_per_length, l1.length, 1, t1[:, :, keep]),
             _Beam(l2.flexural_rigidity, l2.mass_per_length, l2.length, 2, t2[:, :, keep]))
    # every beam has EI > 0, so the only mechanisms are free joints: a free hub (k1 = 0)
    # and a free hinge (k2 = 0)
    mechanisms = (k1 == 0).astype(int) + (k2 == 0).astype(int)
    return _Assembly(tuple(names[i] for i in keep), beams,
                     stiffness[:, keep][:, :, keep], mass[:, keep][:, :, keep],
                     {k: v[:, keep] for k, v in rows.items()}, params, mechanisms)


def _single_link_assembly(params: ArmParameters, link: int,
                          hub_stiffness: np.ndarray) -> _Assembly:
    """One link on the ground (Appendix, Figure A2): DOFs psi0, w(L), w'(L)."""
    if link not in (1, 2):
        raise ParameterError(f"link = {link!r}: must be 1 or 2")
    k = np.atleast_1d(np.asarray(hub_stiffness, float)).ravel()
    _check_stiffness("hub_stiffness", k)
    lk = params.link(link)
    clamped = bool(np.all(np.isinf(k)))
    nb = k.size
    eye = np.broadcast_to(np.eye(3), (nb, 3, 3))
    psi0, w_t, th_t = eye[:, 0], eye[:, 1], eye[:, 2]
    t = np.stack([lk.hub_offset * psi0, psi0, w_t, th_t], axis=1)
    w_p = w_t + lk.tip_offset * th_t

    mass = (_outer(psi0, lk.hub_inertia + reflected_inertia(params.motor(link)))
            + _outer(w_p, lk.tip_mass) + _outer(th_t, lk.tip_inertia))
    stiffness = np.zeros((nb, 3, 3)) if clamped else _outer(psi0, k)
    radius = lk.hub_offset + lk.length + lk.tip_offset
    rows = {"hub_rotation": psi0, "tip_displacement": w_p,
            "tip_deflection": w_p - radius * psi0, "tip_rotation": th_t}
    keep = [1, 2] if clamped else [0, 1, 2]
    names = ("hub_rotation", "tip_beam_displacement", "tip_beam_rotation")
    beam = _Beam(lk.flexural_rigidity, lk.mass_per_length, lk.length, link, t[:, :, keep])
    return _Assembly(tuple(names[i] for i in keep), (beam,), stiffness[:, keep][:, :, keep],
                     mass[:, keep][:, :, keep], {n: r[:, keep] for n, r in rows.items()},
                     params, (k == 0).astype(int))


# ---------------------------------------------------------------------------------------------
# Wittrick-Williams count and bisection
# ---------------------------------------------------------------------------------------------

def _negative_count(k: np.ndarray) -> np.ndarray:
    """Number of negative eigenvalues of each symmetric matrix (Jacobi-scaled first).

    The diagonal congruence D K D keeps the inertia (Sylvester's law) and equilibrates rows
    that mix rotations and translations, so the sign of a small eigenvalue is resolved to
    round-off of the scaled matrix.
    """
    scale = 1.0 / np.sqrt(np.abs(np.diagonal(k, axis1=1, axis2=2)) + 1e-300)
    ks = k * scale[:, :, None] * scale[:, None, :]
    return np.sum(np.linalg.eigvalsh(ks) < 0.0, axis=1)


def _evaluate(asm: _Assembly, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J(omega), the beams' J_m sum and det K(omega), per configuration (omega > 0).

    J counts the natural frequencies strictly below omega. det K is continuous between two
    beam clamped-clamped frequencies, where it changes sign at each natural frequency.
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        k = asm.matrix(omega)
    bad = ~np.all(np.isfinite(k), axis=(1, 2))
    if np.any(bad):  # omega exactly on a beam's clamped-clamped frequency: step off it
        omega = np.where(bad, omega * (1 + 1e-13), omega)
        k = asm.matrix(omega)
    beams = asm.beam_count(omega)
    return beams + _negative_count(k), beams, np.linalg.det(k)


def _count(asm: _Assembly, omega: np.ndarray) -> np.ndarray:
    """J(omega): natural frequencies strictly below omega (omega > 0), per configuration."""
    return _evaluate(asm, omega)[0]


def _first_guess(asm: _Assembly) -> float:
    """A frequency of the order of the first flexible mode [rad/s]."""
    b = min(asm.beams, key=lambda b: b.length)
    return 1.875**2 / b.length**2 * math.sqrt(b.flexural_rigidity / b.mass_per_length) * 0.1


def _solve(asm: _Assembly, n_modes: int, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """omega (batch, n_modes) and the rigid-body mask.

    Each root i is kept in a bracket [lo, up] with J(lo) < i <= J(up) (the count decides
    which end moves, so the root's identity is never in doubt); the trial point is a
    bisection until the root is alone between two beam poles, then Illinois regula falsi
    on det K, guarded to stay inside the bracket. Stops at (up - lo) <= tol * up.
    """
    n_modes = validation.count("n_modes", n_modes)
    if validation.positive("tol", tol) >= 1e-3:
        raise ParameterError(f"tol = {tol!r}: must lie in (0, 1e-3)")
    nb = asm.batch
    rigid = asm.mechanisms
    hi = np.full(nb, _first_guess(asm))
    for _ in range(200):
        short = _count(asm, hi) < n_modes
        if not np.any(short):
            break
        hi = np.where(short, hi * 2.0, hi)
    else:  # pragma: no cover - only for absurd parameters
        raise SolverError("could not bracket the requested modes (frequency grew past 2^200)")
    order = np.arange(1, n_modes + 1)
    target = np.broadcast_to(order, (nb, n_modes)).ravel()
    which = np.repeat(np.arange(nb), n_modes)
    sub = asm.take(which)
    active = target > rigid[which]
    lo, up = np.zeros(target.size), hi[which].copy()
    # the bracket's ends: counts below them, beam counts and det K there
    j_lo, b_lo, f_lo = rigid[which].astype(int), np.zeros(target.size, int), np.ones(target.size)
    j_up, b_up, f_up = _evaluate(sub, up)
    last_side = np.zeros(target.size, int)  # +1 upper end moved last, -1 lower end, 0 none
    for _ in range(400):
        if not np.any(active):
            break
        idx = np.nonzero(active)[0]
        a_, b_ = lo[idx], up[idx]
        # one root isolated between two consecutive beam poles: det K changes sign once,
        # so regula falsi (Illinois) is safe; otherwise bisect on the count
        isolated = ((j_lo[idx] == target[idx] - 1) & (j_up[idx] == target[idx])
                    & (b_lo[idx] == b_up[idx]) & (a_ > 0)
                    & (np.sign(f_lo[idx]) * np.sign(f_up[idx]) < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = (a_ * f_up[idx] - b_ * f_lo[idx]) / (f_up[idx] - f_lo[idx])
        guard = 0.25 * tol * b_
        secant = np.clip(secant, a_ + guard, b_ - guard)
        bisect = np.where((a_ > 0) & (b_ > 4 * a_), np.sqrt(a_ * b_), 0.5 * (a_ + b_))
        trial = np.where(isolated & np.isfinite(secant), secant, bisect)
        j, beams, f = _evaluate(sub.take(idx), trial)
        above = j >= target[idx]
        # Illinois: an end kept twice in a row has its function value halved
        keep_lo = above & (last_side[idx] == 1)
        keep_up = ~above & (last_side[idx] == -1)
        f_lo[idx] = np.where(keep_lo, 0.5 * f_lo[idx], f_lo[idx])
        f_up[idx] = np.where(keep_up, 0.5 * f_up[idx], f_up[idx])
        up[idx], j_up[idx], b_up[idx], f_up[idx] = (
            np.where(above, trial, b_), np.where(above, j, j_up[idx]),
            np.where(above, beams, b_up[idx]), np.where(above, f, f_up[idx]))
        lo[idx], j_lo[idx], b_lo[idx], f_lo[idx] = (
            np.where(above, a_, trial), np.where(above, j_lo[idx], j),
            np.where(above, b_lo[idx], beams), np.where(above, f_lo[idx], f))
        last_side[idx] = np.where(above, 1, -1)
        active[idx] = (up[idx] - lo[idx]) > tol * up[idx]
    else:  # pragma: no cover
        raise SolverError("root bracketing did not converge")
    omega = np.where(target > rigid[which], 0.5 * (lo + up), 0.0).reshape(nb, n_modes)
    return omega, (target <= rigid[which]).reshape(nb, n_modes)


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------

def _lam(params: ArmParameters, omega: np.ndarray) -> np.ndarray:
    """lambda = beta_1 L with L = L1 + L2 (eqs. 5, 6, 23)."""
    l1 = params.link1
    return params.total_length * (l1.mass_per_length * omega**2 / l1.flexural_rigidity) ** 0.25


@dataclass(frozen=True)
class Eigenfrequencies:
    """Natural frequencies over a sweep of configurations.

    Attributes
    ----------
    theta2 : ndarray, shape (n_configs,)
        Elbow angles [rad] (zeros for a single link).
    omega : ndarray, shape (n_configs, n_modes)
        Natural circular frequencies [rad/s].
    frequency_hz : ndarray, shape (n_configs, n_modes)
        Natural frequencies [Hz].
    lam : ndarray, shape (n_configs, n_modes)
        Eigenvalues lambda of eq. (23) (L = L1 + L2) [-].
    rigid_body : ndarray of bool, shape (n_configs, n_modes)
        True for the zero-frequency (mechanism) modes of a free hub.
    """

    theta2: np.ndarray
    omega: np.ndarray
    frequency_hz: np.ndarray
    lam: np.ndarray
    rigid_body: np.ndarray

    @property
    def theta2_deg(self) -> np.ndarray:
        """Elbow angles [deg]."""
        return np.degrees(self.theta2)

    def to_dataframe(self) -> pd.DataFrame:
        """The sweep as a table, one row per configuration and mode (configurations outer).

        Returns
        -------
        pandas.DataFrame
            Columns ``theta2_deg`` [deg], ``mode`` (1 = the lowest, a rigid-body mode
            included), ``frequency_hz`` [Hz], ``omega`` [rad/s], ``lam`` [-] and
            ``rigid_body`` (bool).

        Examples
        --------
        >>> import numpy as np
        >>> from flexarm import default_parameters, eigenfrequencies
        >>> sweep = eigenfrequencies(default_parameters(), np.radians([0.0, 90.0]), n_modes=2)
        >>> table = sweep.to_dataframe()
        >>> table.shape
        (4, 6)
        >>> print(table.round(3).to_string(index=False))
         theta2_deg  mode  frequency_hz  omega   lam  rigid_body
                0.0     1         0.179  1.126 1.153       False
                0.0     2         0.925  5.813 2.620       False
               90.0     1         0.224  1.404 1.288       False
               90.0     2         0.634  3.985 2.169       False
        """
        import pandas as pd

        n_configs, n_modes = self.omega.shape
        return pd.DataFrame({
            "theta2_deg": np.repeat(self.theta2_deg, n_modes),
            "mode": np.tile(np.arange(1, n_modes + 1), n_configs),
            "frequency_hz": self.frequency_hz.ravel(), "omega": self.omega.ravel(),
            "lam": self.lam.ravel(), "rigid_body": self.rigid_body.ravel()})


@dataclass(frozen=True)
class SystemModes:
    """Mass-normalised exact system modes at one configuration.

    The generalised coordinates q_i of these modes obey q_i'' + omega_i^2 q_i = Q_i, with the
    generalised force of a hub torque tau being ``hub_rotation[i] * tau``: the modal mass in
    the kinetic-energy inner product of docs/model.md (beams and every rigid body) is 1.

    Attributes
    ----------
    theta2 : float
        Elbow angle [rad].
    omega, frequency_hz, lam, rigid_body : ndarray, shape (n_modes,)
        As in :class:`Eigenfrequencies`.
    dof_names : tuple of str
        Names of the assembly's degrees of freedom (rotations [rad], displacements [m]).
    dof_vectors : ndarray, shape (n_modes, n_dofs)
        The modes' values of those DOFs (mass-normalised).
    hub_rotation : ndarray
        psi0 of each mode [rad] (zero for a clamped shoulder).
    tip_displacement : ndarray
        w_P, transverse displacement of the payload centre [m].
    tip_deflection : ndarray
        w_P less the rigid rotation psi0 R_P about the shoulder (R_P its lever arm along
        link 2's normal) [m].
    elbow_displacement : ndarray
        v_E, displacement of the elbow axis across link 1 [m] (two-link only, else NaN).
    """

    theta2: float
    omega: np.ndarray
    frequency_hz: np.ndarray
    lam: np.ndarray
    rigid_body: np.ndarray
    dof_names: tuple[str, ...]
    dof_vectors: np.ndarray
    hub_rotation: np.ndarray
    tip_displacement: np.ndarray
    tip_deflection: np.ndarray
    elbow_displacement: np.ndarray
    _asm: _Assembly
    _fields: tuple  # per mode: per beam (basis, coefficients)

    @property
    def n_modes(self) -> int:
        """Number of modes."""
        return self.omega.size

    def to_dataframe(self) -> pd.DataFrame:
        """The modes as a table, one row per mode (the DOF vectors and fields left out).

        Returns
        -------
        pandas.DataFrame
            Columns ``theta2_deg`` [deg], ``mode`` (1 = the lowest), ``frequency_hz`` [Hz],
            ``omega`` [rad/s], ``lam`` [-], ``rigid_body`` (bool), then the mass-normalised
            modal values ``hub_rotation`` [rad], ``tip_displacement``, ``tip_deflection`` and
            ``elbow_displacement`` [m] (per unit modal coordinate, SI as in the attributes).

        Examples
        --------
        >>> from flexarm import default_parameters, system_modes
        >>> modes = system_modes(default_parameters(), 0.0, n_modes=3, shoulder_stiffness=0.0)
        >>> table = modes.to_dataframe()
        >>> list(table.columns)  # doctest: +NORMALIZE_WHITESPACE
        ['theta2_deg', 'mode', 'frequency_hz', 'omega', 'lam', 'rigid_body', 'hub_rotation',
         'tip_displacement', 'tip_deflection', 'elbow_displacement']
        >>> print(table[["mode", "frequency_hz", "rigid_body"]].round(4).to_string(index=False))
         mode  frequency_hz  rigid_body
            1        0.0000        True
            2        0.6022       False
            3        1.4778       False
        """
        import pandas as pd

        return pd.DataFrame({
            "theta2_deg": math.degrees(self.theta2), "mode": np.arange(1, self.n_modes + 1),
            "frequency_hz": self.frequency_hz, "omega": self.omega, "lam": self.lam,
            "rigid_body": self.rigid_body, "hub_rotation": self.hub_rotation,
            "tip_displacement": self.tip_displacement, "tip_deflection": self.tip_deflection,
            "elbow_displacement": self.elbow_displacement})

    @property
    def elbow_relative_rotation(self) -> np.ndarray:
        """psi2 - psi1 of each mode, the elbow encoder's reading [rad per unit modal coordinate].

        Link 2's root rotation relative to link 1's tip body: zero for a locked elbow, NaN for
        a single link. It is also the generalised force of a unit elbow gearbox torque tau2,
        whose virtual work is tau2 (delta psi2 - delta psi1) (docs/model.md).
        """
        row = self._asm.rows.get("elbow_relative_rotation")
        if row is None:
            return np.full(self.n_modes, np.nan)
        return self.dof_vectors @ row[0]

    @property
    def links(self) -> tuple[int, ...]:
        """The link numbers whose beams the modes span."""
        return tuple(b.link for b in self._asm.beams)

    def shape(self, mode: int, link: int, x: np.ndarray, derivative: int = 0) -> np.ndarray:
        """phi_l(x_l) of a mode (0-based index), or its ``derivative``-th derivative.

        Parameters
        ----------
        mode : int
            Mode index, 0-based.
        link : {1, 2}
        x : array_like
            Positions along the beam from its root, 0 <= x <= L_l [m].
        derivative : {0, 1, 2, 3}
            0 deflection [m], 1 slope [rad], 2 curvature [1/m], 3 [1/m^2].
        """
        beam_index = self.links.index(link)
        beam = self._asm.beams[beam_index]
        x = np.asarray(x, dtype=float)
        if np.any(x < -1e-12 * beam.length) or np.any(x > beam.length * (1 + 1e-12)):
            raise ParameterError(f"x must lie in [0, {beam.length}] m on link {link}")
        basis, coeffs = self._fields[mode][beam_index]
        return field_values(basis, coeffs, x, flexural_rigidity=beam.flexural_rigidity,
                            mass_per_length=beam.mass_per_length, length=beam.length,
                            omega=float(self.omega[mode]), derivative=derivative)

    def energy_products(self) -> tuple[np.ndarray, np.ndarray]:
        """Gram matrices of the modes in the kinetic- and strain-energy inner products.

        Returns ``(M, K)``: M_ij = sum_l int m_l phi_i phi_j dx + q_i^T M_bodies q_j and
        K_ij = sum_l int EI_l phi_i'' phi_j'' dx + q_i^T K_springs q_j, by Gauss-Legendre
        quadrature. For exact, mass-normalised modes, M = I and K = diag(omega^2).
        """
        n = self.n_modes
        big_m = self.dof_vectors @ self._asm.mass[0] @ self.dof_vectors.T
        big_k = self.dof_vectors @ self._asm.stiffness[0] @ self.dof_vectors.T
        for b in self._asm.beams:
            x, w = _quadrature(b, float(np.max(self.omega)))
            phi = np.array([self.shape(i, b.link, x) for i in range(n)])
            curv = np.array([self.shape(i, b.link, x, 2) for i in range(n)])
            big_m += b.mass_per_length * (phi * w) @ phi.T
            big_k += b.flexural_rigidity * (curv * w) @ curv.T
        return big_m, big_k


def _quadrature(beam: _Beam, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, L], enough for the field at omega."""
    x = (beam.mass_per_length * omega**2 / beam.flexural_rigidity) ** 0.25 * beam.length
    n = int(40 + 4 * math.ceil(x))
    nodes, weights = np.polynomial.legendre.leggauss(n)
    return 0.5 * beam.length * (nodes + 1), 0.5 * beam.length * weights


def _mode_vectors(asm: _Assembly, omega: np.ndarray) -> list[np.ndarray]:
    """Null vectors of K(omega_i) (one configuration), grouped by repeated roots."""
    vectors: list[np.ndarray] = [np.empty(0)] * omega.size
    i = 0
    while i < omega.size:
        j = i + 1
        while j < omega.size and abs(omega[j] - omega[i]) <= 1e-9 * max(omega[i], 1e-300):
            j += 1
        mult = j - i
        k = asm.matrix(np.array([omega[i]]))[0]
        if not np.all(np.isfinite(k)):
            # A root exactly on a beam's clamped-clamped frequency: possible only when the
            # beam's end displacements are orthogonal to that mode's end forces (a mode with
            # every node at rest cannot balance the free end). K is finite on that subspace,
            # so the shape is taken a relative 1e-10 off the pole.
            k = asm.matrix(np.array([omega[i] * (1 + 1e-10)]))[0]
        scale = 1.0 / np.sqrt(np.abs(np.diag(k)) + 1e-300)
        _, _, vh = np.linalg.svd(k * scale[:, None] * scale[None, :])
        for m in range(mult):
            vectors[i + m] = vh[-1 - m] * scale
        i = j
    return vectors


def _modes_from(asm: _Assembly, omega: np.ndarray, rigid: np.ndarray,
                theta2: float) -> SystemModes:
    """Shapes, normalisation and named outputs for one configuration (batch of 1)."""
    vectors = _mode_vectors(asm, omega)
    fields = []
    q_all = []
    for i, q in enumerate(vectors):
        per_beam = []
        for b in asm.beams:
            ends = b.transform[0] @ q
            per_beam.append(field_coefficients(float(omega[i]), ends,
                                               flexural_rigidity=b.flexural_rigidity,
                                               mass_per_length=b.mass_per_length,
                                               length=b.length))
        fields.append(per_beam)
        q_all.append(q)
    q_all = np.array(q_all)
    provisional = SystemModes(theta2, omega, omega / (2 * np.pi), _lam(asm.reference, omega),
                              rigid, asm.dof_names, q_all, *([np.zeros(omega.size)] * 4), asm,
                              tuple(tuple(f) for f in fields))
    gram, _ = provisional.energy_products()
    # M-orthonormalise (Cholesky of the Gram matrix within each group of repeated roots;
    # distinct roots are already orthogonal, so the off-diagonal blocks are round-off)
    groups = np.concatenate([[0], np.cumsum(np.abs(np.diff(omega)) > 1e-9 * np.maximum(
        omega[1:], 1e-300))])
    transform = np.zeros_like(gram)
    for g in np.unique(groups):
        sel = np.nonzero(groups == g)[0]
        block = gram[np.ix_(sel, sel)]
        transform[np.ix_(sel, sel)] = np.linalg.inv(np.linalg.cholesky(block)).T
    q_norm = transform.T @ q_all
    # sign convention: largest |tip displacement| (else largest DOF) positive
    tip = q_norm @ asm.rows["tip_displacement"][0]
    for i in range(omega.size):
        ref = tip[i] if abs(tip[i]) > 1e-12 * np.max(np.abs(q_norm[i])) else q_norm[i][
            np.argmax(np.abs(q_norm[i]))]
        if ref < 0:
            q_norm[i] = -q_norm[i]
    fields = []
    for i in range(omega.size):
        fields.append(tuple(field_coefficients(float(omega[i]), b.transform[0] @ q_norm[i],
                                               flexural_rigidity=b.flexural_rigidity,
                                               mass_per_length=b.mass_per_length,
                                               length=b.length)
                            for b in asm.beams))
    out = {name: q_norm @ row[0] for name, row in asm.rows.items()}
    nan = np.full(omega.size, np.nan)
    return SystemModes(theta2, omega, omega / (2 * np.pi), _lam(asm.reference, omega), rigid,
                       asm.dof_names, q_norm, out["hub_rotation"], out["tip_displacement"],
                       out["tip_deflection"], out.get("elbow_displacement", nan), asm,
                       tuple(fields))


# ---------------------------------------------------------------------------------------------
# Public functions
# ---------------------------------------------------------------------------------------------

def eigenfrequencies(params: ArmParameters, theta2: float | np.ndarray, n_modes: int = 5, *,
                     shoulder_stiffness: float | np.ndarray = math.inf,
                     elbow_stiffness: float | np.ndarray = math.inf,
                     tol: float = 1e-12) -> Eigenfrequencies:
    """Exact natural frequencies of the two-link arm over elbow angles (eqs. 15-24 of [1]).

    Parameters
    ----------
    params : ArmParameters
    theta2 : float or array_like
        Elbow angles theta_20 [rad].
    n_modes : int
        Number of modes, counted from the lowest (a free hub's rigid mode included).
    shoulder_stiffness : float or array_like
        k1 [N m/rad]: ``inf`` clamps the shoulder, 0 frees the hub, a finite value is the
        spring-hinged shoulder of eq. (8) (e.g. ``servo.servo_stiffness(motor1, kp)``).
        Broadcast against ``theta2``.
    elbow_stiffness : float or array_like
        k2 [N m/rad]: ``inf`` is the paper's locked elbow; finite values give the
        spring-hinged elbow of docs/model.md with the elbow hub inertia I_h2.
    tol : float
        Relative width of the final bracket of each root [-].

    Returns
    -------
    Eigenfrequencies

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm import default_parameters
    >>> result = eigenfrequencies(default_parameters(), np.radians([0.0, 90.0]), n_modes=2)
    >>> result.frequency_hz.round(3)
    array([[0.179, 0.925],
           [0.224, 0.634]])
    """
    theta_b, k1_b, k2_b = np.broadcast_arrays(np.atleast_1d(np.asarray(theta2, float)),
                                              np.asarray(shoulder_stiffness, float),
                                              np.asarray(elbow_stiffness, float))
    theta_b, k1_b, k2_b = theta_b.ravel(), k1_b.ravel(), k2_b.ravel()
    if not np.all(np.isfinite(theta_b)):
        raise ParameterError(f"theta2 = {theta_b!r}: must be finite [rad]")
    _check_stiffness("shoulder_stiffness", k1_b)
    _check_stiffness("elbow_stiffness", k2_b)
    # the N-link solver (flexarm.chain) with N = 2: the same model in other coordinates,
    # every angle at once from Ritz starts (docs/model.md, "N links"); 4-5x faster than
    # this module's bracketing, which system_modes and mode_count keep
    from flexarm.chain import chain_eigenfrequencies
    from flexarm.chain_parameters import ChainParameters

    sweep = chain_eigenfrequencies(ChainParameters.from_arm(params), theta_b[:, None],
                                   n_modes, joint_stiffness=[k1_b, k2_b], tol=tol)
    return Eigenfrequencies(theta_b.copy(), sweep.omega, sweep.frequency_hz,
                            _lam(params, sweep.omega), sweep.rigid_body)


def system_modes(params: ArmParameters, theta2: float, n_modes: int = 5, *,
                 shoulder_stiffness: float = math.inf, elbow_stiffness: float = math.inf,
                 tol: float = 1e-12) -> SystemModes:
    """Exact, mass-normalised system modes of the two-link arm at one elbow angle.

    The mode shapes are the null vectors of the characteristic matrix (eq. 25 of [1], by SVD)
    carried into the exact beam fields (eq. 4).

    Parameters
    ----------
    params : ArmParameters
    theta2 : float
        Elbow angle [rad].
    n_modes : int
        Number of modes from the lowest (a free hub's rigid mode included).
    shoulder_stiffness, elbow_stiffness : float
        k1, k2 [N m/rad] as in :func:`eigenfrequencies`.
    tol : float
        Relative width of the final root bracket [-].

    Returns
    -------
    SystemModes

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> modes = system_modes(default_parameters(), 0.0, n_modes=3)
    >>> modes.frequency_hz.round(3)
    array([0.179, 0.925, 4.505])
    >>> modes.dof_vectors.shape  # (n_modes, n_dofs)
    (3, 4)
    """
    asm = _two_link_assembly(params, np.array([float(theta2)]), shoulder_stiffness,
                             elbow_stiffness)
    omega, rigid = _solve(asm, n_modes, tol)
    return _modes_from(asm, omega[0], rigid[0], float(theta2))


def mode_count(params: ArmParameters, theta2: float, omega: float, *,
               shoulder_stiffness: float = math.inf,
               elbow_stiffness: float = math.inf) -> int:
    """Number of natural frequencies of the arm strictly below ``omega`` [rad/s].

    This is the Wittrick-Williams count J(omega) [2] on which the root search rests: the sum
    of the beams' clamped-clamped counts and the number of negative eigenvalues of the
    characteristic matrix K(omega).

    Parameters
    ----------
    params : ArmParameters
    theta2 : float
        Elbow angle [rad].
    omega : float
        Circular frequency [rad/s], > 0.
    shoulder_stiffness, elbow_stiffness : float
        k1, k2 [N m/rad] as in :func:`eigenfrequencies`.

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters
    >>> mode_count(default_parameters(), 0.0, 2 * math.pi * 1.0)  # modes below 1 Hz
    2
    """
    omega = validation.positive("omega", omega, "rad/s")
    asm = _two_link_assembly(params, np.array([float(theta2)]), shoulder_stiffness,
                             elbow_stiffness)
    return int(_count(asm, np.array([float(omega)]))[0])


def single_link_eigenfrequencies(params: ArmParameters, link: int,
                                 hub_stiffness: float | np.ndarray = math.inf,
                                 n_modes: int = 4, *, tol: float = 1e-12) -> Eigenfrequencies:
    """Natural frequencies of link ``link`` on its own (the Appendix's Figure A2).

    The link's hub (inertia I_hl plus the reflected rotor inertia) is on the ground with the
    joint spring; its tip carries m_tl and I_tl with the offsets o_hl and o_tl.

    Parameters
    ----------
    params : ArmParameters
    link : {1, 2}
    hub_stiffness : float or array_like
        k_l [N m/rad]; ``inf`` clamps, 0 frees the hub; an array sweeps it.
    n_modes : int
        Number of modes from the lowest.
    tol : float
        Relative width of the final root bracket [-].

    Returns
    -------
    Eigenfrequencies
        One row per hub stiffness. ``lam`` uses L = L1 + L2 and link 1's beam, as in
        eq. (23); for the link's own lambda_l = beta_l L_l start from ``omega``.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> single_link_eigenfrequencies(default_parameters(), 1, n_modes=2).frequency_hz.round(3)
    array([[0.389, 4.866]])
    """
    asm = _single_link_assembly(params, link, hub_stiffness)
    omega, rigid = _solve(asm, n_modes, tol)
    return Eigenfrequencies(np.zeros(asm.batch), omega, omega / (2 * np.pi),
                            _lam(params, omega), rigid)


def single_link_modes(params: ArmParameters, link: int, hub_stiffness: float = math.inf,
                      n_modes: int = 4, *, tol: float = 1e-12) -> SystemModes:
    """Mass-normalised exact modes of one link on its own.

    Parameters
    ----------
    params : ArmParameters
    link : {1, 2}
    hub_stiffness : float
        k_l [N m/rad] (one value).
    n_modes : int
        Number of modes from the lowest.
    tol : float
        Relative width of the final root bracket [-].

    Returns
    -------
    SystemModes
        See :func:`single_link_eigenfrequencies` for the model.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> modes = single_link_modes(default_parameters(), 1, n_modes=2)
    >>> modes.frequency_hz.round(3)
    array([0.389, 4.866])
    """
    asm = _single_link_assembly(params, link, hub_stiffness)
    if asm.batch != 1:
        raise ParameterError("hub_stiffness: give a single value for mode shapes")
    omega, rigid = _solve(asm, n_modes, tol)
    return _modes_from(asm, omega[0], rigid[0], 0.0)
