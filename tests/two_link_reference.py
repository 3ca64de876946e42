"""A frozen, independent two-link solver: the reference the N-link solver is tested against.

This is the two-link exact solver flexarm had before the N-link one took over (kept here,
under tests/, only as a test oracle): its own assembly in the coordinates psi0, v_E, psi1,
psi2, w2(L2), w2'(L2) (docs/model.md) and its own root search (bisection on the
Wittrick-Williams count, then Illinois regula falsi on det K, to a bracket of 1e-12
relative, the root its midpoint). It shares only the beam's dynamic stiffness
(flexarm.dynamic_stiffness, itself tested against closed forms) with flexarm.chain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm import validation
from flexarm.dynamic_stiffness import beam_dynamic_stiffness, clamped_clamped_count
from flexarm.errors import ParameterError, SolverError
from flexarm.parameters import ArmParameters
from flexarm.servo import reflected_inertia

#: The old assembly's bound on the elbow stiffness (xi2 = k2 L / EI2), past which it lost
#: digits to round-off.
MAX_ELBOW_XI = 1e9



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




def reference_eigenfrequencies(params: ArmParameters, theta2, n_modes: int, *,
                               shoulder_stiffness=math.inf, elbow_stiffness=math.inf,
                               tol: float = 1e-12) -> tuple[np.ndarray, np.ndarray]:
    """omega (n_configs, n_modes) [rad/s] and the rigid-body mask of the two-link arm."""
    asm = _two_link_assembly(params, np.atleast_1d(np.asarray(theta2, float)),
                             shoulder_stiffness, elbow_stiffness)
    return _solve(asm, n_modes, tol)


def reference_mode_count(params: ArmParameters, theta2: float, omega: float, *,
                         shoulder_stiffness=math.inf, elbow_stiffness=math.inf) -> int:
    """Natural frequencies strictly below omega [rad/s] (the Wittrick-Williams count)."""
    asm = _two_link_assembly(params, np.array([float(theta2)]), shoulder_stiffness,
                             elbow_stiffness)
    return int(_count(asm, np.array([float(omega)]))[0])
