"""Exact modes of an arm of N >= 1 flexible links (dynamic stiffness, Wittrick-Williams).

The arm is a planar chain: link 1's hub turns about the fixed shoulder axis, and joint
j >= 2 sits at the axis E_(j-1) of link j - 1's tip body, where link j leaves at the joint
angle theta_j from link j - 1. Every link is an inextensible Euler-Bernoulli beam with the
bodies and offsets of one column of Table 2 (docs/model.md, "N links"):

* link j's hub: its root is o_hj beyond the joint axis; its root rotation is
  psi_j = psi_t(j-1) + r_j, with r_j the joint's rotation relative to link j - 1's tip body
  (psi_t0 = 0: the ground). A locked (or clamped) joint has r_j = 0; otherwise the joint
  spring k_j and the hub inertia I_hj + I_mj N_gj^2 act on r_j;
* link j's tip body: mass m_tj and rotary inertia I_tj, its axis o_tj beyond the beam's
  tip; it turns with the beam's tip slope psi_tj = w_j'(L_j) and moves across link j by
  v_j = w_j(L_j) + o_tj psi_tj;
* the chain's kinematics: link j and its tip body translate along link j's axis by
  u_j = u_(j-1) cos theta_j + v_(j-1) sin theta_j (u_1 = 0), and the joint axis moves
  across link j by t_j = v_(j-1) cos theta_j - u_(j-1) sin theta_j, so
  w_j(0) = t_j + o_hj psi_j and w_j'(0) = psi_j.

The characteristic matrix K(omega) is the sum of each beam's exact 4 x 4 dynamic stiffness
(:func:`flexarm.dynamic_stiffness.beam_dynamic_stiffness`) carried to the chain's
coordinates (r_j, v_j, psi_tj), plus the joint springs and minus omega^2 times the rigid
bodies' mass matrix. For N = 2 it is the two-link arm of docs/model.md in other
coordinates (:mod:`flexarm.modes` gives it in the two-link names). The number of natural
frequencies below omega is the Wittrick-Williams count
[1] J(omega) = sum_j J_m,j(omega) + s{K(omega)}, which brackets every root of every
configuration. s{K} (K's negative eigenvalues) and det K come from symmetric elimination:
on K itself for a short chain (at most ``_DENSE_LIMIT`` coordinates), and for a longer one
link by link from the tip: link N's own coordinates appear in its matrix alone, so their
elimination leaves the exact dynamic stiffness of link N on joint N's coordinates (the end
conditions carried to that joint), which joins link N - 1's matrix, and so on to the
shoulder, at a cost that grows as N instead of N^3. The frequencies of a sweep are solved
all at once (numpy arrays over the configurations and modes, the configurations last in
memory): for every sixth configuration of a sweep (the seeds), a Rayleigh-Ritz model of
the same chain (a few Hermite elements per beam) gives upper bounds and mode vectors, and
the root of the exact
Rayleigh quotient q^T K(omega) q of each vector is a far better start (its error is second
order in the vector's); the other configurations start from the seeds' roots interpolated
along the sweep (continuation). The count then checks a bracket about each start and every
later trial point, so the start only decides how fast a root is found, never which root.

References
----------
.. [1] W. H. Wittrick and F. W. Williams, "A general algorithm for computing natural
   frequencies of elastic structures", Q. J. Mech. Appl. Math. 24(3), 263-284, 1971.
   https://doi.org/10.1093/qjmam/24.3.263
.. [2] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", J. Sound Vib. 222(2), 191-207, 1999.
   https://doi.org/10.1006/jsvi.1998.2020
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexarm import validation
from flexarm.chain_parameters import ChainParameters
from flexarm.dynamic_stiffness import (
    _entry_array,
    clamped_clamped_count,
    field_coefficients,
    field_values,
)
from flexarm.errors import ParameterError, SolverError
from flexarm.servo import reflected_inertia

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes

__all__ = [
    "ChainEigenfrequencies",
    "ChainModes",
    "chain_eigenfrequencies",
    "chain_mode_count",
    "chain_modes",
]

# ---------------------------------------------------------------------------------------------
# Assembly over a batch of configurations
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class _Beam:
    flexural_rigidity: float
    mass_per_length: float
    length: float
    link: int
    transform: np.ndarray  # (batch, 4, n): chain DOFs -> [w(0), w'(0), w(L), w'(L)]


@dataclass(frozen=True)
class _Link:
    """Link j's step of the condensation (:func:`_condensed_inertia_and_det`), over a batch.

    Its coordinates: y = (u, v, psi) of link j - 1's tip body (the axial and transverse
    displacement of its axis E_(j-1) in link j - 1's frame and its rotation; none for link
    1, at the ground), then z = (r_j if the joint is not locked, v_j, psi_tj). In them
    A_j(omega) = sum_k w_k(omega) coefficients[..., k] (w = [1, -omega^2, e_1 ... e_6 of
    beam j]) holds link j's beam, bodies and joint; link j's tip enters the links beyond as
    (u_j, v_j, psi_tj) = (cos theta_j u + sin theta_j v, z_v, z_psi) (u_1 = 0).
    """

    coefficients: np.ndarray  # (batch, d * d, 8), d = len(y) + len(z)
    n_incoming: int  # len(y): 3, or 0 for link 1
    cos: np.ndarray  # (batch,) cos theta_j (1 for link 1)
    sin: np.ndarray  # (batch,) sin theta_j (0 for link 1)
    tip: tuple[int, int]  # where v_j and psi_tj are among the coordinates
    coordinates: np.ndarray  # (batch, d, n): these coordinates from the chain's

    def take(self, index: np.ndarray) -> _Link:
        return _Link(self.coefficients[index], self.n_incoming, self.cos[index],
                     self.sin[index], self.tip, self.coordinates[index])


@dataclass(frozen=True)
class _Chain:
    dof_names: tuple[str, ...]
    beams: tuple[_Beam, ...]
    stiffness: np.ndarray  # (batch, n, n) joint springs
    mass: np.ndarray  # (batch, n, n) rigid bodies
    links: tuple[_Link, ...]  # link by link, for the count (a long chain; else empty)
    rows: dict[str, np.ndarray]  # named outputs, (batch, n) rows of the DOF vector
    mechanisms: np.ndarray  # (batch,) zero-frequency modes (free joints)
    params: ChainParameters
    #: (batch, n * n, 2 + 6 n_beams) for a chain of at most ``_DENSE_LIMIT`` coordinates,
    #: counted on K itself: K(omega) = sum_k w_k(omega) coefficients[..., k] with
    #: w = [1, -omega^2, e_1 ... e_6 of beam 1, ...] (e the entries of D L^3 / EI), one
    #: matrix product per configuration at all of its frequencies; None beyond
    coefficients: np.ndarray | None = None

    @property
    def batch(self) -> int:
        return self.mechanisms.shape[0]

    def take(self, index: np.ndarray) -> _Chain:
        """The configurations ``index`` (repeats allowed) of the batch, for the root search
        (the output rows are left out)."""
        return _Chain(self.dof_names,
                      tuple(_Beam(b.flexural_rigidity, b.mass_per_length, b.length, b.link,
                                  b.transform[index]) for b in self.beams),
                      self.stiffness[index], self.mass[index],
                      tuple(link.take(index) for link in self.links), {},
                      self.mechanisms[index], self.params,
                      None if self.coefficients is None else self.coefficients[index])

    def beam_x(self, omega: np.ndarray) -> np.ndarray:
        """beta_j L_j of every beam at omega, shape (n_beams,) + omega.shape."""
        scale = np.array([(b.mass_per_length / b.flexural_rigidity) ** 0.25 * b.length
                          for b in self.beams])
        return scale.reshape((-1,) + (1,) * np.ndim(omega)) * np.sqrt(omega)

    def matrix_last(self, omega: np.ndarray, x: np.ndarray | None = None,
                    index: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """K(omega) of each point in the chain's coordinates, shape (n, n, P), and the
        beams' delta, (n_beams, P).

        ``omega`` has the shape (r * m,): r frequencies for each of the m configurations
        ``index`` (all of them, m = batch, if None), the r sets one after the other.
        delta_j = (1 - cos x_j cosh x_j) / cosh x_j vanishes at beam j's clamped-clamped
        frequencies, the poles of K. Assembled point by point (springs - omega^2 bodies +
        sum T^T D(omega) T), at a cost that grows as N^3: for a few points (mode shapes, the
        count where the link-by-link elimination is not trusted).
        """
        x = self.beam_x(omega) if x is None else x
        entries, delta = _entry_array(x)  # (6, n_beams, P)
        configs = np.arange(self.batch) if index is None else index
        configs = np.tile(configs, omega.size // configs.size)
        k = self.stiffness[configs] - (omega**2)[:, None, None] * self.mass[configs]
        for i, b in enumerate(self.beams):
            d = np.einsum("kp,kab->pab", entries[:, i], _beam_basis(b.length))
            t = b.transform[configs]
            k += (b.flexural_rigidity / b.length**3) * (np.swapaxes(t, 1, 2) @ d @ t)
        return np.moveaxis(k, 0, -1), delta

    def matrix(self, omega: np.ndarray, x: np.ndarray | None = None,
               index: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """K(omega) of each point, shape (P, n, n), and the beams' delta (as
        :meth:`matrix_last`)."""
        k, delta = self.matrix_last(omega, x, index)
        return np.moveaxis(k, -1, 0), delta


def _outer(row: np.ndarray, weight: np.ndarray | float) -> np.ndarray:
    """weight r r^T for each configuration of a batch of rows r, shape (batch, n, n)."""
    return np.asarray(weight, dtype=float).reshape(-1, 1, 1) * row[:, :, None] * row[:, None, :]


def _beam_basis(length: float) -> np.ndarray:
    """The six 4 x 4 matrices B_k with D L^3 / EI = sum_k e_k B_k (e_k the entries of
    ``_SERIES``): D = EI/L^3 [[d00, L d01, d02, L d03], [L d01, L^2 d11, -L d03, L^2 d13],
    [d02, -L d03, d00, -L d01], [L d03, L^2 d13, -L d01, L^2 d11]]."""
    basis = np.zeros((6, 4, 4))
    for k, entries in enumerate((
            [(0, 0, 1), (2, 2, 1)],                                      # d00
            [(0, 1, length), (2, 3, -length)],                           # d01
            [(0, 2, 1)],                                                 # d02
            [(0, 3, length), (1, 2, -length)],                           # d03
            [(1, 1, length**2), (3, 3, length**2)],                      # d11
            [(1, 3, length**2)])):                                       # d13
        for i, j, value in entries:
            basis[k, i, j] = basis[k, j, i] = value
    return basis


def _beam_terms(transform: np.ndarray, flexural_rigidity: float, length: float,
                ) -> np.ndarray:
    """The six matrices C_k = T^T B_k T EI / L^3 (batch, n, n) with T^T D T = sum_k e_k C_k
    (:func:`_beam_basis`; T (batch, 4, n) the beam's end displacements in coordinates)."""
    t = transform[None]  # (1, batch, 4, n)
    return (flexural_rigidity / length**3) * (np.swapaxes(t, 2, 3)
                                              @ (_beam_basis(length)[:, None] @ t))


def _check_stiffness(joint: int, value: np.ndarray) -> None:
    name = f"joint_stiffness[{joint}]"
    if np.any(np.isnan(value)) or np.any(value < 0):
        raise ParameterError(f"{name} = {value!r}: must be >= 0 [N m/rad] (inf = locked)")
    if np.any(np.isinf(value)) and not np.all(np.isinf(value)):
        raise ParameterError(f"{name}: mixes infinite (locked) and finite values in one sweep")


def _configurations(params: ChainParameters, joint_angles, joint_stiffness,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Angles (batch, N - 1) [rad] and stiffnesses (batch, N) [N m/rad], broadcast."""
    n = params.n_links
    angles = np.asarray(joint_angles, dtype=float)
    if n == 1:
        if angles.size != 0:
            raise ParameterError(f"joint_angles: a single link has no joint angle, got "
                                 f"shape {angles.shape}")
        angles = np.zeros((angles.shape[0] if angles.ndim == 2 else 1, 0))
    else:
        if angles.ndim == 1 and angles.shape[0] == n - 1:
            angles = angles[None, :]
        if angles.ndim != 2 or angles.shape[1] != n - 1:
            raise ParameterError(
                f"joint_angles has shape {angles.shape}: expected (n_configs, {n - 1}), the "
                f"angles theta2..theta{n} [rad] of each configuration")
        if not np.all(np.isfinite(angles)):
            raise ParameterError("joint_angles: must be finite [rad]")
    if joint_stiffness is None:
        joint_stiffness = [math.inf] * n
    if not hasattr(joint_stiffness, "__len__") or isinstance(joint_stiffness, str):
        raise ParameterError(f"joint_stiffness = {joint_stiffness!r}: give one value (or "
                             f"array) per joint, {n} in all")
    if len(joint_stiffness) != n:
        raise ParameterError(f"joint_stiffness: {len(joint_stiffness)} values for {n} joints")
    stiff = [np.asarray(k, dtype=float) for k in joint_stiffness]
    nb = max([angles.shape[0]] + [k.size for k in stiff])
    if angles.shape[0] not in (1, nb):
        raise ParameterError(f"joint_angles: {angles.shape[0]} configurations against "
                             f"{nb} joint stiffnesses")
    angles = np.broadcast_to(angles, (nb, n - 1)).copy()
    columns = []
    for j, k in enumerate(stiff, start=1):
        k = k.ravel()
        if k.size not in (1, nb):
            raise ParameterError(f"joint_stiffness[{j}]: {k.size} values for {nb} "
                                 "configurations")
        k = np.broadcast_to(k, (nb,))
        _check_stiffness(j, k)
        columns.append(k)
    return angles, np.stack(columns, axis=1)


def _assemble(params: ChainParameters, angles: np.ndarray, stiff: np.ndarray) -> _Chain:
    """The chain's matrices for each configuration (module docstring's kinematics)."""
    n_links = params.n_links
    nb = angles.shape[0]
    rigid = [bool(np.all(np.isinf(stiff[:, j]))) for j in range(n_links)]
    names: list[str] = []
    for j in range(1, n_links + 1):
        if not rigid[j - 1]:
            names.append(f"joint{j}_rotation")
        names += [f"link{j}_tip_displacement", f"link{j}_tip_rotation"]
    n = len(names)
    index = {name: i for i, name in enumerate(names)}

    def unit(name: str) -> np.ndarray:
        row = np.zeros((nb, n))
        row[:, index[name]] = 1.0
        return row

    zero = np.zeros((nb, n))
    u_prev = v_prev = tip_prev = zero  # the ground
    mass = np.zeros((nb, n, n))
    springs = np.zeros((nb, n, n))
    beams, links = [], []
    rows: dict[str, np.ndarray] = {}
    absolute = np.zeros(nb)  # link j's direction from link 1's [rad]
    directions = []
    for j in range(1, n_links + 1):
        lk, motor = params.link(j), params.motor(j)
        if j == 1:
            u, t_root = zero, zero
        else:
            c, s = np.cos(angles[:, j - 2])[:, None], np.sin(angles[:, j - 2])[:, None]
            u = c * u_prev + s * v_prev
            t_root = c * v_prev - s * u_prev
            absolute = absolute + angles[:, j - 2]
        directions.append(absolute.copy())
        r = zero if rigid[j - 1] else unit(f"joint{j}_rotation")
        psi_root = tip_prev + r
        v, psi_t = unit(f"link{j}_tip_displacement"), unit(f"link{j}_tip_rotation")
        transform = np.stack([t_root + lk.hub_offset * psi_root, psi_root,
                              v - lk.tip_offset * psi_t, psi_t], axis=1)
        beams.append(_Beam(lk.flexural_rigidity, lk.mass_per_length, lk.length, j, transform))
        hub = lk.hub_inertia + reflected_inertia(motor)
        mass += (_outer(u, lk.beam_mass + lk.tip_mass) + _outer(v, lk.tip_mass)
                 + _outer(psi_t, lk.tip_inertia))
        if not rigid[j - 1]:
            mass += _outer(r, hub)
            springs += _outer(r, stiff[:, j - 1])
        if n > _DENSE_LIMIT:
            links.append(_link_step(lk, hub, nb, None if j == 1 else angles[:, j - 2],
                                    None if rigid[j - 1] else stiff[:, j - 1],
                                    {"u": u_prev, "v_prev": v_prev, "psi_prev": tip_prev,
                                     "r": r, "v": v, "psi": psi_t}))
        rows[f"joint{j}_relative_rotation"] = r
        rows[f"link{j}_root_rotation"] = psi_root
        rows[f"link{j}_tip_displacement"] = v
        rows[f"link{j}_tip_rotation"] = psi_t
        rows[f"link{j}_axial_displacement"] = u
        u_prev, v_prev, tip_prev = u, v, psi_t
    rows["hub_rotation"] = rows["joint1_relative_rotation"]
    rows["tip_displacement"] = rows[f"link{n_links}_tip_displacement"]
    # lever arm of the payload across link N about the shoulder axis
    radius = sum((lk.hub_offset + lk.length + lk.tip_offset)
                 * np.cos(directions[-1] - directions[j])
                 for j, lk in enumerate(params.links))
    rows["tip_deflection"] = rows["tip_displacement"] - radius[:, None] * rows["hub_rotation"]
    mechanisms = np.sum(stiff == 0, axis=1).astype(int)
    coefficients = None
    if n <= _DENSE_LIMIT:
        terms = [_beam_terms(b.transform, b.flexural_rigidity, b.length) for b in beams]
        coefficients = np.concatenate([springs[None], mass[None], *terms])
        coefficients = np.ascontiguousarray(np.moveaxis(coefficients, 0, -1)
                                            .reshape(nb, n * n, -1))
    return _Chain(tuple(names), tuple(beams), springs, mass, tuple(links), rows, mechanisms,
                  params, coefficients)


#: Chains of at most this many coordinates are counted on K in the chain's coordinates
#: (:func:`_dense_inertia_and_det`), longer ones link by link
#: (:func:`_condensed_inertia_and_det`). Why 6: measured on 91 x 5 sweeps
#: (benchmarks/bench_chain.py, ms CPU, on K against link by link): Table 2's arm
#: (4 coordinates) 4.75 against 5.41, three locked links (6) 7.3 against 9.4, five (10) 21.3
#: against 14.6, eight (16) 81.7 against 33.0; K's cost grows as N^3, the condensation's as N.
_DENSE_LIMIT = 6


#: Link j's own coordinates in the order they follow y (the elimination takes the last
#: first): v_1 first on link 1, psi_tj first beyond. Why: near the roots of ten chains of 1-8
#: links (clamped, free, spring and locked joints; 63 points each), this order left 53 of
#: the 630 points with a pivot below ``_PIVOT_FLOOR``, the best of the 36 choices of one
#: order for link 1 and one for the others (the worst left 143; v_j first on every link 90,
#: psi_tj first on every link 104); with the exchange of :func:`_swap_in_best` 27 are left,
#: from five links on.
_Z_ORDER = {True: ("psi", "r", "v"), False: ("r", "v", "psi")}  # link 1?


def _link_step(lk, hub_inertia: float, nb: int, angle: np.ndarray | None,
               joint_stiffness: np.ndarray | None, rows: dict[str, np.ndarray]) -> _Link:
    """Link j's matrices in its own coordinates (:class:`_Link`): y = (u, v, psi) of the
    previous tip (none for link 1, ``angle`` None), then r_j (``joint_stiffness`` None: a
    locked joint, no r_j), v_j, psi_tj; the kinematics of the module docstring. ``rows``:
    each of them as a row of the chain's coordinates, (batch, n) ("u", "v_prev",
    "psi_prev", "r", "v", "psi")."""
    n_in = 0 if angle is None else 3
    local = [name for name in _Z_ORDER[angle is None]
             if name != "r" or joint_stiffness is not None]
    d = n_in + len(local)
    eye = np.broadcast_to(np.eye(d)[None], (nb, d, d))
    zero = np.zeros((nb, d))
    if angle is None:
        c, s = np.ones(nb), np.zeros(nb)
        t_root = u = psi_prev = zero
    else:
        c, s = np.cos(angle), np.sin(angle)
        t_root = c[:, None] * eye[:, 1] - s[:, None] * eye[:, 0]
        u = c[:, None] * eye[:, 0] + s[:, None] * eye[:, 1]
        psi_prev = eye[:, 2]
    at = {name: n_in + i for i, name in enumerate(local)}
    r = zero if joint_stiffness is None else eye[:, at["r"]]
    v, psi_t = eye[:, at["v"]], eye[:, at["psi"]]
    psi_root = psi_prev + r
    transform = np.stack([t_root + lk.hub_offset * psi_root, psi_root,
                          v - lk.tip_offset * psi_t, psi_t], axis=1)
    mass = (_outer(u, lk.beam_mass + lk.tip_mass) + _outer(v, lk.tip_mass)
            + _outer(psi_t, lk.tip_inertia))
    springs = np.zeros((nb, d, d))
    if joint_stiffness is not None:
        mass += _outer(r, hub_inertia)
        springs += _outer(r, joint_stiffness)
    terms = _beam_terms(transform, lk.flexural_rigidity, lk.length)
    coefficients = np.concatenate([springs[None], mass[None], terms])  # (8, nb, d, d)
    names = ["u", "v_prev", "psi_prev"][:n_in] + local
    return _Link(np.ascontiguousarray(np.moveaxis(coefficients, 0, -1).reshape(nb, d * d, 8)),
                 n_in, c, s, (at["v"], at["psi"]), np.stack([rows[k] for k in names], axis=1))


# ---------------------------------------------------------------------------------------------
# Count, determinant and the Rayleigh-Ritz start
# ---------------------------------------------------------------------------------------------

#: A pivot (other than the last) below this fraction of its row's largest entry sends the
#: matrix to the elimination with the largest remaining diagonal first, and where that too
#: meets one, to the eigenvalue count. Why: elimination then grows entries by up to
#: |a|^2 / |pivot|, which costs digits of the last pivot, the one whose sign changes at a
#: root. Measured on the uniform beam (two bare links), mode 8: at 1e-10 the root was off by
#: 3e-10, at 1e-2 by 2e-16 (as with the eigenvalue count everywhere), at a cost within the
#: timing noise of the benchmark (benchmarks/bench_chain.py).
_PIVOT_FLOOR = 1e-2


def _dense_inertia_and_det(k: np.ndarray,
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Negative eigenvalues and determinant of each symmetric matrix k[:, :, p], and the
    points whose elimination is not trusted (None if none).

    Symmetric Gaussian elimination without interchanges (the form of [1]): the signs of its
    pivots are the inertia (Sylvester's law) and their product is det K. Where a pivot
    other than the last is small against its row of K (``_PIVOT_FLOOR``), the elimination
    is not trusted, and those points are returned for :func:`_pivoted_inertia_and_det`.
    ``k`` (n, n, ...) is overwritten; the results are flat over its trailing axes.
    """
    n = k.shape[0]
    rows = np.max(np.abs(k[:-1]), axis=1)  # (n - 1, ...): each row's largest entry
    pivots = np.empty((n, *k.shape[2:]))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for p in range(n - 1):  # k[p, p] is the p-th pivot once rows < p are eliminated
            pivots[p] = k[p, p]
            col = k[p + 1:, p] / pivots[p]
            k[p + 1:, p + 1:] -= col[:, None] * k[p, p + 1:]
        pivots[n - 1] = k[n - 1, n - 1]
        det = np.prod(pivots, axis=0).ravel()
    negative = np.count_nonzero(pivots < 0, axis=0).ravel()
    shaky = (np.any(np.abs(pivots[:-1]) <= _PIVOT_FLOOR * rows, axis=0).ravel()
             | ~np.isfinite(det))
    if np.any(shaky):
        return negative, det, np.nonzero(shaky)[0]
    return negative, det, None


def _pivoted_inertia_and_det(k: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`_dense_inertia_and_det`, eliminating at each step the remaining diagonal entry
    of largest magnitude (a symmetric permutation P^T K P, which keeps the inertia and the
    determinant); returns the points still not trusted (a remaining diagonal small
    against its row: only a 2 x 2 pivot would do) as a boolean mask.

    Why: the chain's coordinates in their natural order give small pivots at 0.2 % of the
    points of the two-link sweep but 23 % of a five-link one (measured on
    benchmarks/bench_chain.py's chains near their roots); with the largest diagonal first
    none of those points had a pivot below 1e-4 of its row. ``k`` (n, n, P) is overwritten.
    """
    n, _, size = k.shape
    points = np.arange(size)
    diagonal = np.arange(n)
    rows = np.max(np.abs(k), axis=1)  # (n, P)
    pivots = np.empty((n, size))
    live = np.ones((n, size), dtype=bool)
    shaky = np.zeros(size, dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for p in range(n):
            chosen = np.argmax(np.where(live, np.abs(k[diagonal, diagonal]), -1.0), axis=0)
            row = k[chosen, :, points].T  # (n, P): the pivot's row
            pivot = row[chosen, points]
            pivots[p] = pivot
            if p < n - 1:
                shaky |= np.abs(pivot) <= _PIVOT_FLOOR * rows[chosen, points]
            live[chosen, points] = False
            k -= row[:, None, :] * (row / pivot)[None, :, :]
        det = np.prod(pivots, axis=0)
    return np.count_nonzero(pivots < 0, axis=0), det, shaky | ~np.isfinite(det)


#: Up to this many untrusted points are counted by their eigenvalues directly, more by
#: :func:`_pivoted_inertia_and_det` first: the pivoted elimination's cost is a dozen numpy
#: calls per coordinate (0.15 ms for a 4 x 4 K at any number of points, against 0.02 ms
#: for the eigenvalues of three), while at hundreds of points (a five-link sweep) it is
#: the cheaper, and its count agrees with the sign of its own determinant.
_FEW_POINTS = 32


def _evaluate(chain: _Chain, omega: np.ndarray, index: np.ndarray | None = None,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """J(omega) (natural frequencies strictly below omega > 0), the beams' J_m sum, and
    F(omega) = det K(omega) prod_j delta_j(omega), of each point (configurations as in
    :meth:`_Chain.matrix_last`).

    The factors delta_j cancel the poles of det K at the beams' clamped-clamped
    frequencies, so F is continuous and changes sign at a root, poles or not; it only
    proposes trial points, the count decides. The inertia and determinant of K come from K
    in the chain's coordinates (:func:`_dense_inertia_and_det`) for a short chain, link by
    link (:func:`_condensed_inertia_and_det`) for a long one; where that elimination is
    not trusted, from K with the largest diagonal first, or from its eigenvalues.
    """
    x = chain.beam_x(omega)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        entries, delta = _entry_array(x)  # (6, n_beams, P)
    bad = ~np.all(np.isfinite(entries), axis=(0, 1))
    if np.any(bad):  # omega exactly on a beam's clamped-clamped frequency: step off it
        omega = np.where(bad, omega * (1 + 1e-13), omega)
        x = chain.beam_x(omega)
        entries, delta = _entry_array(x)
    beams = np.sum(clamped_clamped_count(x, delta), axis=0)
    if chain.coefficients is not None:
        k = _dense_matrix(chain, omega, entries, index)
        original = k.copy()
        negative, det, shaky = _dense_inertia_and_det(k)
        k = None if shaky is None else original[..., shaky]
    else:
        negative, det, shaky = _condensed_inertia_and_det(chain, omega, entries, index)
        if shaky is not None:  # K in the chain's coordinates at those points
            configs = np.arange(chain.batch) if index is None else index
            k, _ = chain.matrix_last(omega[shaky], x[:, shaky],
                                     configs[shaky % configs.size])
            k = np.ascontiguousarray(k)
    if shaky is not None:
        if shaky.size > _FEW_POINTS:
            negative[shaky], det[shaky], still = _pivoted_inertia_and_det(k.copy())
            k, shaky = k[..., still], shaky[still]
    if shaky is not None and shaky.size:  # by the eigenvalues, after a diagonal congruence
        kb = np.moveaxis(k, -1, 0)
        scale = 1.0 / np.sqrt(np.abs(np.diagonal(kb, axis1=1, axis2=2)) + 1e-300)
        ks = kb * scale[:, :, None] * scale[:, None, :]
        negative[shaky] = np.sum(np.linalg.eigvalsh(ks) < 0.0, axis=1)
        det[shaky] = np.linalg.det(kb)
    return beams + negative, beams, det * np.prod(delta, axis=0)


def _dense_matrix(chain: _Chain, omega: np.ndarray, entries: np.ndarray,
                  index: np.ndarray | None) -> np.ndarray:
    """K(omega) (n, n, P) of a short chain from its ``coefficients``: one matrix product per
    configuration (points as in :meth:`_Chain.matrix_last`)."""
    chosen = chain.coefficients if index is None else chain.coefficients[index]
    m, n_terms = chosen.shape[0], chosen.shape[2]
    r = omega.size // m
    weights = np.empty((n_terms, r, m))  # each configuration's r frequencies
    weights[0] = 1.0
    weights[1] = -(omega**2).reshape(r, m)
    weights[2:] = np.swapaxes(entries, 0, 1).reshape(-1, r, m)  # beam-major
    with np.errstate(over="ignore", invalid="ignore"):
        k = np.matmul(chosen, np.moveaxis(weights, 2, 0))  # (m, n * n, r)
    n = math.isqrt(chosen.shape[1])
    # points last and contiguous: the elimination's rows are then contiguous arrays
    return np.ascontiguousarray(np.moveaxis(k, 0, 2)).reshape(n, n, omega.size)


def _condensed_inertia_and_det(chain: _Chain, omega: np.ndarray, entries: np.ndarray,
                               index: np.ndarray | None,
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Negative eigenvalues and determinant of K(omega) at each point, from the tip link
    to the shoulder, and the points whose elimination is not trusted (None if none).

    Link N's coordinates z_N appear in link N's matrix A_N alone, so eliminating them
    (symmetric Gaussian elimination in the order of ``_Z_ORDER``, the link's largest
    diagonal exchanged in where a pivot is small) leaves S_N, the exact dynamic stiffness
    of link N on its joint's coordinates (u, v, psi of link N - 1's tip); added to link
    N - 1's matrix through u_(N-1) = cos theta u + sin theta v, it is eliminated in turn,
    down to link 1, whose joint is the ground. This is the elimination of K in the order
    z_N, z_(N-1), ..., z_1, so the pivots' signs are K's inertia (Sylvester's law) and their
    product is det K, at a cost of a few 6 x 6 matrices per link instead of one dense
    matrix of 2-3 N coordinates (whose cost grows as N^3). A pivot (but the very last)
    below ``_PIVOT_FLOOR`` of its row marks the point as untrusted. ``entries``: the six
    entries of every beam at each point, (6, n_beams, P).
    """
    m = chain.batch if index is None else index.size
    size = omega.size
    r = size // m
    negative = np.zeros(size, dtype=int)
    det = np.ones(size)
    shaky = np.zeros(size, dtype=bool)
    weights = np.empty((8, r, m))
    weights[0] = 1.0
    weights[1] = -(omega**2).reshape(r, m)
    beyond = None  # S of the links beyond, (3, 3, P)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for j in range(len(chain.links) - 1, -1, -1):
            link = chain.links[j]
            chosen = link.coefficients if index is None else link.coefficients[index]
            d = math.isqrt(chosen.shape[1])
            weights[2:] = entries[:, j].reshape(6, r, m)
            a = np.matmul(chosen, np.moveaxis(weights, 2, 0))  # (m, d * d, r)
            a = np.ascontiguousarray(np.moveaxis(a, 0, 2)).reshape(d, d, size)
            if beyond is not None:
                _add_beyond(a, beyond, link, index, r)
            n_in = link.n_incoming
            rows = np.max(np.abs(a[n_in:]), axis=1)  # (d - n_in, P): z's rows
            pivots = np.empty((d - n_in, size))
            for p in range(d - 1, n_in - 1, -1):
                if p > n_in:
                    weak = np.abs(a[p, p]) <= _PIVOT_FLOOR * rows[p - n_in]
                    if np.any(weak):
                        _swap_in_best(a, rows, np.nonzero(weak)[0], n_in, p)
                pivots[p - n_in] = a[p, p]
                if p:
                    col = a[:p, p] / pivots[p - n_in]
                    a[:p, :p] -= col[:, None] * a[p, :p]
            negative += np.count_nonzero(pivots < 0, axis=0)
            det *= np.prod(pivots, axis=0)
            checked = slice(1, None) if j == 0 else slice(None)  # the very last pivot's
            shaky |= np.any(np.abs(pivots[checked]) <= _PIVOT_FLOOR * rows[checked], axis=0)
            beyond = a[:n_in, :n_in]
    shaky |= ~np.isfinite(det)
    return negative, det, (np.nonzero(shaky)[0] if np.any(shaky) else None)


def _swap_in_best(a: np.ndarray, rows: np.ndarray, points: np.ndarray, n_in: int,
                  p: int) -> None:
    """At ``points``, exchange coordinate p of the link (row and column: a symmetric
    permutation, which keeps K's inertia and determinant) with the one of n_in..p whose
    diagonal is the largest against its row (``rows``, exchanged alike), so that it is
    eliminated next. Why: with a fixed order within the link, 17 of 63 points near the roots
    of a five-link chain with free and spring joints had a pivot below ``_PIVOT_FLOOR``."""
    candidates = np.arange(n_in, p + 1)
    ratio = (np.abs(a[candidates, candidates][:, points])
             / rows[candidates - n_in][:, points])
    best = candidates[np.argmax(ratio, axis=0)]
    moved = best != p
    points, best = points[moved], best[moved]
    if points.size == 0:
        return
    for axis in (0, 1):  # rows, then columns
        index_p = (p, slice(None), points) if axis == 0 else (slice(None), p, points)
        index_b = (best, slice(None), points) if axis == 0 else (slice(None), best, points)
        held = a[index_p].copy()
        a[index_p] = a[index_b]
        a[index_b] = held
    held = rows[p - n_in, points].copy()
    rows[p - n_in, points] = rows[best - n_in, points]
    rows[best - n_in, points] = held


def _add_beyond(a: np.ndarray, beyond: np.ndarray, link: _Link, index: np.ndarray | None,
                r: int) -> None:
    """a += G^T S G in place: S (3, 3, P) of the links beyond on (u_j, v_j, psi_tj), with
    v_j, psi_tj link j's last two coordinates and u_j = cos theta_j u + sin theta_j v of its
    first two (u_1 = 0: link 1 adds S's v and psi rows only)."""
    v, psi = link.tip
    a[v, v] += beyond[1, 1]
    a[psi, psi] += beyond[2, 2]
    a[v, psi] += beyond[1, 2]
    a[psi, v] += beyond[2, 1]
    if not link.n_incoming:
        return
    c = np.tile(link.cos if index is None else link.cos[index], r)
    s = np.tile(link.sin if index is None else link.sin[index], r)
    s_uu = beyond[0, 0]
    a[0, 0] += c * c * s_uu
    a[1, 1] += s * s * s_uu
    cross = c * s * s_uu
    a[0, 1] += cross
    a[1, 0] += cross
    for k, z in ((1, v), (2, psi)):
        a[0, z] += c * beyond[0, k]
        a[z, 0] += c * beyond[k, 0]
        a[1, z] += s * beyond[0, k]
        a[z, 1] += s * beyond[k, 0]


@functools.lru_cache(maxsize=64)
def _hermite_element(link_length: float, n_el: int, flexural_rigidity: float,
                     mass_per_length: float) -> tuple[np.ndarray, np.ndarray]:
    """Assembled Hermite stiffness and consistent mass of a beam in ``n_el`` elements
    (kept for the next sweep of the same beam: read-only)."""
    h = link_length / n_el
    ke = flexural_rigidity / h**3 * np.array([
        [12.0, 6 * h, -12.0, 6 * h], [6 * h, 4 * h**2, -6 * h, 2 * h**2],
        [-12.0, -6 * h, 12.0, -6 * h], [6 * h, 2 * h**2, -6 * h, 4 * h**2]])
    me = mass_per_length * h / 420.0 * np.array([
        [156.0, 22 * h, 54.0, -13 * h], [22 * h, 4 * h**2, 13 * h, -3 * h**2],
        [54.0, 13 * h, 156.0, -22 * h], [-13 * h, -3 * h**2, -22 * h, 4 * h**2]])
    size = 2 * (n_el + 1)
    kb, mb = np.zeros((size, size)), np.zeros((size, size))
    for e in range(n_el):
        kb[2 * e:2 * e + 4, 2 * e:2 * e + 4] += ke
        mb[2 * e:2 * e + 4, 2 * e:2 * e + 4] += me
    kb.flags.writeable = mb.flags.writeable = False
    return kb, mb


def _ritz_upper_bounds(chain: _Chain, n_modes: int, n_el: int,
                       ) -> tuple[np.ndarray, np.ndarray]:
    """omega (batch, n_modes) of a Rayleigh-Ritz model of the same chain, each beam cut in
    ``n_el`` Hermite elements, and its mode vectors' chain coordinates (batch, n, n_modes).

    The frequencies are upper bounds of the exact ones (the cubic fields are admissible
    fields of the same energy functional); both only start the search.
    """
    nb, n = chain.stiffness.shape[:2]
    inner = 2 * (n_el - 1)
    total = n + inner * len(chain.beams)
    big_k = np.zeros((nb, total, total))
    big_m = np.zeros((nb, total, total))
    big_k[:, :n, :n] = chain.stiffness
    big_m[:, :n, :n] = chain.mass
    for i, b in enumerate(chain.beams):
        kb, mb = _hermite_element(b.length, n_el, b.flexural_rigidity, b.mass_per_length)
        g = np.zeros((nb, 2 * (n_el + 1), total))
        g[:, :2, :n] = b.transform[:, :2]
        g[:, -2:, :n] = b.transform[:, 2:]
        start = n + i * inner
        g[:, 2:-2, start:start + inner] = np.eye(inner)
        gt = np.swapaxes(g, 1, 2)
        big_k += gt @ kb @ g
        big_m += gt @ mb @ g
    inverse = np.linalg.inv(np.linalg.cholesky(big_m))  # L^-1, M = L L^T
    inverse_t = np.swapaxes(inverse, 1, 2)
    reduced = inverse @ big_k @ inverse_t
    reduced = 0.5 * (reduced + np.swapaxes(reduced, 1, 2))
    omega_sq, vectors = np.linalg.eigh(reduced)
    vectors = inverse_t @ vectors[:, :, :n_modes]
    return np.sqrt(np.clip(omega_sq[:, :n_modes], 0.0, None)), vectors[:, :n]


#: Hermite cubic elements overestimate omega by about 4.2e-4 (beta h)^4 (measured on the
#: Table 2 arm over angles and joint conditions, modes 1-8); 1e-3 (beta h)^4 is the
#: estimate used (it only sizes a first bracket, which the count then checks).
_RITZ_ERROR = 1e-3
#: beta h of the Ritz mesh at the highest requested mode: up to 1.5. Measured on the Table 2
#: sweep's seeds (5 modes): the Ritz bounds err by up to 1.4e-3, the exact quotient's roots
#: by 2.8e-7 (at 1.2: 5.9e-4 and 4.8e-8, with a mesh of 5 elements per link instead of 4);
#: either leaves two rounds of the search, and the smaller Ritz eigenproblem saved 5-10 % of
#: the sweep; at 1.8 some sweeps need a third round.
_RITZ_BETA_H = 1.5


def _ritz_start(chain: _Chain, n_modes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ritz upper bounds (batch, n_modes), their estimated relative error, and the Ritz
    vectors' chain coordinates (batch, n, n_modes).

    The mesh starts at two elements per beam (more if the chain has fewer DOFs than
    n_modes) and is refined once to beta h <= 1.2 at the highest mode, so its cost follows
    the modes asked for, not the number of links.
    """
    n = chain.stiffness.shape[1]
    # a first mesh from the wavenumber the highest mode would have on a uniform cantilever
    # of the whole length, (n_modes - 1/2) pi / L (bodies lower it: 0.75 of it), on the
    # longest link; refined below if the Ritz frequencies need more
    total = sum(b.length for b in chain.beams)
    x_guess = 0.75 * (n_modes - 0.5) * math.pi * max(b.length for b in chain.beams) / total
    n_el = max(2, math.ceil(max(0, n_modes + 2 - n) / (2 * len(chain.beams))) + 1,
               math.ceil(x_guess / _RITZ_BETA_H))
    try:
        for _ in range(4):
            guess, vectors = _ritz_upper_bounds(chain, n_modes, n_el)
            beta_h = float(np.max(chain.beam_x(guess[:, -1]))) / n_el
            if beta_h <= _RITZ_BETA_H:
                break
            n_el = math.ceil(n_el * beta_h / _RITZ_BETA_H)
    except np.linalg.LinAlgError:  # a mass matrix too ill-conditioned for Cholesky
        guess = vectors = None
    if guess is None or not np.all(np.isfinite(guess)):
        # no start: a guess of the order of the modes with a 50 % "error", from which the
        # count widens every bracket as far as it must (slower, as safe)
        order = np.arange(1, n_modes + 1) ** 2
        guess = np.broadcast_to(_bound_scale(chain) * order, (chain.batch, n_modes)).copy()
        return guess, np.full(guess.shape, 0.5), None
    x = np.max(chain.beam_x(guess), axis=0)  # (batch, n_modes)
    return guess, _RITZ_ERROR * (x / n_el) ** 4, vectors


#: Where the root of each Ritz vector's exact quotient is sought: guess (1 - e s) for these
#: s, e the Ritz bound's estimated relative error (the bound is above the root, by about
#: 0.4 e measured, by 4 e at most allowed).
_QUOTIENT_POINTS = np.array([0.0, 1.0, 2.5, 4.0])


def _quotient_roots(chain: _Chain, config: np.ndarray, vectors: np.ndarray,
                    guess: np.ndarray, error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roots of the exact Rayleigh quotient q^T K(omega) q of each Ritz vector q, and a
    conservative estimate of their error [rad/s].

    K(omega) condenses the exact beams onto the chain's coordinates, so this quotient is
    stationary at the exact null vector: an error e in q moves its root by O(e^2), far
    less than the Ritz bound's error (measured on the Table 2 arm with 4 elements: 1e-7
    to 3e-13 relative against 1e-3 to 6e-8). The quotient is evaluated at four points
    below the Ritz bound (``_QUOTIENT_POINTS``), all in one evaluation, and its root is the
    inverse cubic interpolant at 0 (the quotient falls monotonically between the poles of
    K: d(q^T K q)/d omega is -2 omega times a kinetic energy); over a span of 4e-3 of the
    root its error is of the order of (4e-3)^4, far below the quotient's own. Where the
    result leaves the plausible range (a pole of K between, a flat quotient), the Ritz bound
    and its error are kept. Only a start: the count brackets the root afterwards.
    """
    points = guess[None, :] * (1 - error[None, :] * _QUOTIENT_POINTS[:, None])  # (4, R)
    # q^T K(omega) q = sum_k w_k(omega) q^T C_k q: the products q^T C_k q once per vector
    # (on K's coefficients, or link by link on each link's coordinates of q), then only
    # the weights at the four points
    if chain.coefficients is not None:
        n = vectors.shape[1]
        terms = np.einsum("ri,rijk,rj->kr", vectors,
                          chain.coefficients[config].reshape(config.size, n, n, -1), vectors)
        springs_mass, beam_terms = terms[:2], terms[2:].reshape(-1, 6, config.size)
    else:
        springs_mass = np.zeros((2, config.size))
        beam_terms = []
        for link in chain.links:
            local = np.einsum("rdn,rn->rd", link.coordinates[config], vectors)
            d = local.shape[1]
            terms = np.einsum("rd,rdek,re->kr", local,
                              link.coefficients[config].reshape(-1, d, d, 8), local)
            springs_mass += terms[:2]
            beam_terms.append(terms[2:])
        beam_terms = np.stack(beam_terms)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        entries, _ = _entry_array(chain.beam_x(points))  # (6, n_beams, 4, R)
        f = (springs_mass[0] - points**2 * springs_mass[1]
             + np.einsum("kbpr,bkr->pr", entries, beam_terms))
        # Lagrange weights in f at f = 0: the inverse interpolants of order 3 (all four
        # points) and 2 (the three nearest the bound), whose difference sizes the error
        weights = _lagrange(f.T, np.zeros(f.shape[1]))  # (R, 4)
        root = np.sum(weights * points.T, axis=1)
        lower = np.sum(_lagrange(f[:3].T, np.zeros(f.shape[1])) * points[:3].T, axis=1)
        plausible = (np.isfinite(root) & (root <= guess * (1 + 1e-9))
                     & (root >= guess * (1 - 4 * error)))
        spread = np.abs(guess - root)
        estimate = np.maximum(4 * spread**2 / np.maximum(root, 1e-300),
                              10 * np.abs(root - lower))
    return (np.where(plausible, root, guess),
            np.where(plausible, np.minimum(estimate, error * guess), error * guess))


def _bound_scale(chain: _Chain) -> float:
    """A frequency of the order of the first flexible mode [rad/s] (for absolute floors)."""
    b = min(chain.beams, key=lambda b: b.length)
    return 1.875**2 / b.length**2 * math.sqrt(b.flexural_rigidity / b.mass_per_length)


# ---------------------------------------------------------------------------------------------
# The root search
# ---------------------------------------------------------------------------------------------

#: In a sweep of at least this many configurations, every ``_SEED_STRIDE``-th one (and the
#: last) is started from its Ritz model, the others from those seeds' estimates
#: interpolated along the sweep (``_continued``); then all roots are bracketed together.
#: Why 6: on the Table 2 sweep (1 deg apart) a stride of 6 gave the fewest rounds of the
#: search and the least CPU time of 6, 8 and 10.
_CONTINUE_FROM = 12
_SEED_STRIDE = 6
#: Seeds per interpolation (a local Lagrange polynomial of degree 5 in the sweep's index).
#: Measured on the Table 2 sweep (91 angles, 1 deg apart, seeds 6 deg apart): the start errs
#: by 6e-7 relative at most (4e-6 with 4 seeds, 1e-7 with 8, which reach further than the
#: smoothness of a veering pair of modes supports).
_STENCIL = 6
#: A configuration whose interpolated start is doubtful by more than this (relative) is
#: started from its own Ritz model instead (a batch that is no sweep, a mode crossing).
_CONTINUE_LIMIT = 1e-3
#: The interpolated start's error is taken as this many times its difference from the
#: lower-order polynomial: that difference is 36 times the actual error in the median on the
#: Table 2 sweep, but 0.4 times it at worst; 4 left no bracket to widen there, and a wider
#: first bracket costs nothing (the first estimate's error is of third order in its width).
_SPREAD = 4.0
#: The error of the first estimate (the inverse quadratic interpolant through the first
#: three points s_a, s_c, s_b of a bracket) taken as this many times
#: |(s - s_a)(s - s_c)(s - s_b)| / s_b^2. Measured over sweeps of the Table 2 arm (5 and 8
#: modes; locked, servo-driven and free joints) and of chains of 1, 3 and 5 links, where
#: the error exceeded 1e-13 relative: up to 510 times that product (the higher modes the
#: most). It only places the first pair of trial points; a pair that misses the root
#: costs a round, never the root.
_IQI_ERROR = 1000.0


def _solve(chain: _Chain, n_modes: int, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """omega (batch, n_modes) [rad/s] and the rigid-body mask.

    Root i of each configuration is kept in a bracket [lo, up] with J(lo) < i <= J(up): the
    count at every trial point decides which end moves, so a root is never skipped, counted
    twice or confused with a pole of det K. The brackets start about an estimate of the
    root, as wide as its estimated error, each end checked by the count and widened until
    it holds; then pairs of points about the regula-falsi point of F = det K prod delta_j
    (bisection while the bracket holds more than this root or stalls), to
    (up - lo) <= tol * up. The root returned is the regula-falsi point of the final
    bracket, well inside it.

    The estimate is the root of the exact Rayleigh quotient of a Ritz vector, or, in a
    sweep (a batch of at least ``_CONTINUE_FROM`` configurations), for all but every
    ``_SEED_STRIDE``-th configuration, the same root at the neighbouring seed
    configurations interpolated along the sweep: continuation, which saves the Ritz
    eigenproblems and, being closer, a round of the search. The estimate only decides how
    fast a root is found, never which root.
    """
    n_modes = validation.count("n_modes", n_modes)
    if validation.positive("tol", tol) >= 1e-3:
        raise ParameterError(f"tol = {tol!r}: must lie in (0, 1e-3)")
    nb = chain.batch
    omega = np.zeros((nb, n_modes))
    rigid = np.arange(1, n_modes + 1)[None, :] <= chain.mechanisms[:, None]
    if nb < _CONTINUE_FROM:
        every = np.arange(nb)
        _bracket_all(chain, every, *_ritz_estimates(chain, every, n_modes), tol, omega)
        return omega, rigid
    is_seed = np.zeros(nb, dtype=bool)
    is_seed[::_SEED_STRIDE] = True
    is_seed[-1] = True
    seeds, rest = np.nonzero(is_seed)[0], np.nonzero(~is_seed)[0]
    # the seeds' estimates (the roots of their exact Rayleigh quotients, 1e-7 or better,
    # far inside the interpolation's error) continued to the other configurations
    seed_start, seed_spread = _ritz_estimates(chain, seeds, n_modes)
    start, spread, same = _continued(seeds, seed_start, seed_spread, rest,
                                     chain.mechanisms)
    flexible = ~rigid[rest]
    with np.errstate(invalid="ignore"):
        doubtful = flexible & ~(spread <= _CONTINUE_LIMIT * start)
    good = same & ~np.any(doubtful, axis=1)
    configs = np.concatenate([seeds, rest[good]])
    start = np.concatenate([seed_start, start[good]])
    spread = np.concatenate([seed_spread, spread[good]])
    if not np.all(good):  # the rest from their own Ritz starts
        others = rest[~good]
        other_start, other_spread = _ritz_estimates(chain, others, n_modes)
        configs = np.concatenate([configs, others])
        start = np.concatenate([start, other_start])
        spread = np.concatenate([spread, other_spread])
    _bracket_all(chain, configs, start, spread, tol, omega)
    return omega, rigid


def _ritz_estimates(chain: _Chain, configs: np.ndarray, n_modes: int,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Estimates of the roots (len(configs), n_modes) of the configurations ``configs``
    and of their errors [rad/s], from their Ritz models (NaN for rigid modes)."""
    part = chain if configs.size == chain.batch else chain.take(configs)
    guess, error, vectors = _ritz_start(part, n_modes)
    start = np.full(guess.shape, np.nan)
    spread = np.full(guess.shape, np.nan)
    # mode-major, so that the roots tile the configurations (see _matrices_for)
    modes, rows = np.nonzero(np.arange(1, n_modes + 1)[:, None] > part.mechanisms[None, :])
    if rows.size == 0:
        return start, spread
    if vectors is None:
        start[rows, modes] = guess[rows, modes]
        spread[rows, modes] = 0.5 * guess[rows, modes]
    else:
        start[rows, modes], spread[rows, modes] = _quotient_roots(
            part, rows, vectors[rows, :, modes], guess[rows, modes], error[rows, modes])
    return start, spread


def _bracket_all(chain: _Chain, configs: np.ndarray, start: np.ndarray, spread: np.ndarray,
                 tol: float, omega: np.ndarray) -> None:
    """The flexible roots of the configurations ``configs`` from their estimates
    (len(configs), n_modes), into ``omega[configs]``."""
    n_modes = omega.shape[1]
    modes, rows = np.nonzero(np.arange(1, n_modes + 1)[:, None]
                             > chain.mechanisms[configs][None, :])  # mode-major
    if rows.size == 0:
        return
    config = configs[rows]
    omega[config, modes] = _bracket_roots(chain, config, modes + 1, start[rows, modes],
                                          spread[rows, modes], chain.mechanisms[config],
                                          tol, _bound_scale(chain))


def _lagrange(positions: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Weights (n_points, k) of the Lagrange polynomial through ``positions`` (n_points, k)
    at ``points`` (n_points,)."""
    k = positions.shape[1]
    gaps = positions[:, :, None] - positions[:, None, :]  # s_a - s_b
    ratio = (points[:, None, None] - positions[:, None, :]) / np.where(np.eye(k, dtype=bool),
                                                                       1.0, gaps)
    ratio[:, np.arange(k), np.arange(k)] = 1.0
    return np.prod(ratio, axis=2)


def _continued(seeds: np.ndarray, values: np.ndarray, errors: np.ndarray, points: np.ndarray,
               mechanisms: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots at the configurations ``points`` continued from the estimates ``values``
    (n_seeds, n_modes) at ``seeds`` (sorted indices of the sweep), whose errors are about
    ``errors``: the Lagrange polynomial through the ``_STENCIL`` nearest seeds in the
    sweep's index; an estimate of its error (``_SPREAD`` times its difference from the
    polynomial through the nearest ``_STENCIL - 2``, plus the largest error of the seeds it
    rests on); and whether the stencil's configurations have the configuration's number of
    mechanisms."""
    def polynomial(order: int) -> tuple[np.ndarray, np.ndarray]:
        order = min(order, seeds.size)
        first = np.clip(np.searchsorted(seeds, points) - order // 2, 0, seeds.size - order)
        stencil = first[:, None] + np.arange(order)
        weights = _lagrange(seeds[stencil].astype(float), points.astype(float))
        return np.einsum("pa,pam->pm", weights, values[stencil]), stencil

    full, stencil = polynomial(_STENCIL)
    lower, _ = polynomial(_STENCIL - 2)
    same = np.all(mechanisms[seeds[stencil]] == mechanisms[points][:, None], axis=1)
    return full, _SPREAD * np.abs(full - lower) + np.max(errors[stencil], axis=1), same


def _matrices_for(chain: _Chain, config: np.ndarray) -> tuple[_Chain, np.ndarray]:
    """The matrices of the configurations ``config`` of a list of roots, and the position
    of each root's configuration in them. Where the roots repeat one list of distinct
    configurations (all modes of a sweep, mode-major), each configuration is taken once and
    the roots tile it, so an evaluation at every root needs no gather."""
    period = np.unique(config).size
    if config.size % period == 0 and np.array_equal(
            config, np.tile(config[:period], config.size // period)):
        return (chain.take(config[:period]),
                np.tile(np.arange(period), config.size // period))
    return chain.take(config), np.arange(config.size)


#: Points dividing a bisected bracket of at most (this - 1) tol into pieces below tol.
_NARROW_POINTS = 8


def _tighten(rows: np.ndarray, t: np.ndarray, jt: np.ndarray, bt: np.ndarray, ft: np.ndarray,
             target: np.ndarray, up: np.ndarray, j_up: np.ndarray, b_up: np.ndarray,
             f_up: np.ndarray, lo: np.ndarray, j_lo: np.ndarray, b_lo: np.ndarray,
             f_lo: np.ndarray) -> None:
    """Move the ends of the brackets ``rows`` (m of them) in place to the trial points
    ``t`` (k points per row, flattened row-fastest: shape (k * m,)) by their counts ``jt``:
    up to the lowest point with J(t) >= target, lo to the highest below, if tighter."""
    m = rows.size
    t, jt, bt, ft = (a.reshape(-1, m) for a in (t, jt, bt, ft))
    columns = np.arange(m)
    above = jt >= target[rows]
    first_up = np.argmin(np.where(above, t, np.inf), axis=0)
    last_lo = np.argmax(np.where(above, -np.inf, t), axis=0)
    for pick, is_up, end, j_end, b_end, f_end in (
            (first_up, True, up, j_up, b_up, f_up), (last_lo, False, lo, j_lo, b_lo, f_lo)):
        value = t[pick, columns]
        side = above[pick, columns] if is_up else ~above[pick, columns]
        tighter = side & ((value < end[rows]) if is_up else (value > end[rows]))
        moved = rows[tighter]
        end[moved] = value[tighter]
        j_end[moved] = jt[pick, columns][tighter]
        b_end[moved] = bt[pick, columns][tighter]
        f_end[moved] = ft[pick, columns][tighter]


def _bracket_roots(chain: _Chain, config: np.ndarray, target: np.ndarray, start: np.ndarray,
                   spread: np.ndarray, rigid: np.ndarray, tol: float,
                   scale: float) -> np.ndarray:
    """Root ``target[i]`` of configuration ``config[i]`` of ``chain``, from an estimate
    ``start[i]`` whose error is about ``spread[i]`` [rad/s]."""
    size = target.size
    sub, position = _matrices_for(chain, config)
    centre = np.maximum(start, 1e-9 * scale)
    step = np.clip(spread / centre, 0.25 * tol, 0.5)
    up = centre * (1 + step)
    lo = centre * (1 - step)
    step_up = step.copy()
    step_lo = step.copy()
    j_up, b_up, f_up = (np.empty(size, int), np.empty(size, int), np.empty(size))
    j_lo, b_lo, f_lo = (np.empty(size, int), np.empty(size, int), np.empty(size))
    fix_up = fix_lo = np.ones(size, dtype=bool)  # ends whose count is still to be taken
    moved = np.zeros(size, dtype=bool)  # brackets widened: their first three points differ
    for _ in range(200):
        redo_up, redo_lo = np.nonzero(fix_up)[0], np.nonzero(fix_lo)[0]
        if redo_up.size == redo_lo.size == size:  # the first pass: every end and the centre
            j, beams, f = _evaluate(sub, np.concatenate([up, lo, centre]))
            j_c, b_c, f_c = j[2 * size:], beams[2 * size:], f[2 * size:]
        else:
            moved[redo_up] = True
            moved[redo_lo] = True
            j, beams, f = _evaluate(chain, np.concatenate([up[redo_up], lo[redo_lo]]),
                                    np.concatenate([config[redo_up], config[redo_lo]]))
        n_up = redo_up.size
        j_up[redo_up], b_up[redo_up], f_up[redo_up] = j[:n_up], beams[:n_up], f[:n_up]
        n_both = n_up + redo_lo.size
        j_lo[redo_lo], b_lo[redo_lo], f_lo[redo_lo] = (j[n_up:n_both], beams[n_up:n_both],
                                                       f[n_up:n_both])
        fix_up = j_up < target
        fix_lo = j_lo >= target
        if not (np.any(fix_up) or np.any(fix_lo)):
            break
        # widen: up grows, lo falls geometrically (eightfold a step: an estimate far off
        # its error costs few steps); lo = 0 holds every root below it, and J(0+) is the
        # number of mechanisms, below every flexible root
        step_up = np.where(fix_up, step_up * 8, step_up)
        step_lo = np.where(fix_lo, np.minimum(step_lo * 8, 1.0), step_lo)
        up = np.where(fix_up, up * (1 + step_up), up)
        lo = np.where(fix_lo, np.where(step_lo >= 1.0, 0.0, up * (1 - step_lo)), lo)
        zero_lo = fix_lo & (lo == 0.0)
        j_lo, b_lo, f_lo = (np.where(zero_lo, rigid, j_lo), np.where(zero_lo, 0, b_lo),
                            np.where(zero_lo, 1.0, f_lo))
        fix_lo = fix_lo & ~zero_lo
        if not (np.any(fix_up) or np.any(fix_lo)):
            break
    else:  # pragma: no cover - only for absurd parameters
        raise SolverError("could not bracket the requested modes from their Ritz bounds")
    # Each step evaluates two points, s - d and s + d, about the regula-falsi point s of
    # the bracket (once the bracket holds this root alone and F changes sign across it):
    # when they straddle the root, the bracket shrinks to 2 d from both sides, and the next
    # s, from two close points on either side, is nearly a Newton step. d is half the last
    # move of s (the error of the previous estimate), or less when the moves shrink
    # quadratically, at least tol / 4; the first d follows from the bracket's width. A
    # bracket that is not isolated, or did not halve in two steps, is bisected instead (a
    # guaranteed rate).
    # The first estimate: the inverse quadratic interpolant through lo, the centre and up
    # (its error is of the third order in the bracket's width, where the regula-falsi
    # point's is of the second); the regula-falsi point counts as the estimate before it,
    # so that the step after it follows from their difference. The centre's count narrows
    # the bracket like any trial point. Its error is about |F'''/6F'| |(s - lo)(s - c)
    # (s - up)|, and |F'''/F'| is of the order of 1/omega^2 between roots: the first pair
    # is set at ``_IQI_ERROR`` times |(s - lo)(s - c)(s - up)| / up^2 from it (when that
    # is less than the rule below), so that with an estimate this close the first pair
    # already ends the search.
    with np.errstate(divide="ignore", invalid="ignore"):
        f0, f1, f2 = f_lo, f_c, f_up
        iqi = (lo * f1 * f2 / ((f0 - f1) * (f0 - f2)) + centre * f0 * f2 / ((f1 - f0) * (f1 - f2))
               + up * f0 * f1 / ((f2 - f0) * (f2 - f1)))
        regula = (lo * f_up - up * f_lo) / (f_up - f_lo)
    inside = ~moved & (centre > lo) & (centre < up)
    width0 = up - lo
    with np.errstate(invalid="ignore", over="ignore"):
        iqi_error = _IQI_ERROR * np.abs((iqi - lo) * (iqi - centre) * (iqi - up)) / up**2
    above = inside & (j_c >= target)
    below = inside & (j_c < target)
    up, j_up, b_up, f_up = (np.where(above, centre, up), np.where(above, j_c, j_up),
                            np.where(above, b_c, b_up), np.where(above, f_c, f_up))
    lo, j_lo, b_lo, f_lo = (np.where(below, centre, lo), np.where(below, j_c, j_lo),
                            np.where(below, b_c, b_lo), np.where(below, f_c, f_lo))
    override = np.where(inside & np.isfinite(iqi) & np.isfinite(regula) & (iqi > lo)
                        & (iqi < up), iqi, np.nan)
    first_pass = np.isfinite(override)
    active = (up - lo) > tol * up
    previous = np.where(first_pass, regula, np.nan)
    last_move = np.where(first_pass, 0.5 * width0, 0.0)
    # a pair more than tol apart cannot end the search in this round: where the bound is
    # of the order of tol, the pair is set just inside tol (one that misses costs a round)
    first_error = np.where(first_pass, np.where(iqi_error < 10 * tol * up, 0.45 * tol * up,
                                                iqi_error), np.inf)
    width_1ago = np.full(size, np.inf)
    width_2ago = np.full(size, np.inf)
    for _ in range(400):
        if not np.any(active):
            break
        idx = np.nonzero(active)[0]
        a_, b_ = lo[idx], up[idx]
        fa, fb = f_lo[idx], f_up[idx]
        isolated = ((j_lo[idx] == target[idx] - 1) & (j_up[idx] == target[idx]) & (a_ > 0)
                    & (np.sign(fa) * np.sign(fb) < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            secant = (a_ * fb - b_ * fa) / (fb - fa)
        secant = np.where(np.isfinite(override[idx]), override[idx], secant)
        override[idx] = np.nan
        stalled = (b_ - a_) > 0.5 * width_2ago[idx]
        use = isolated & np.isfinite(secant) & ~stalled
        last = previous[idx]
        move = np.abs(secant - last)
        # the estimates converge about quadratically: after moves m1 then m2 the error of
        # the newest is about m2^2 / m1; four times that, but never above m2 / 2
        with np.errstate(divide="ignore", invalid="ignore"):
            predicted = np.where(last_move[idx] > 0, 4 * move**2 / last_move[idx], np.inf)
        # the first: regula falsi on [a, b] errs by about |F''/2F'| (r - a)(b - r), with
        # |F''/F'| of the order of 1/omega between roots: a multiple of (b - a)^2 / b
        # (measured on the Table 2 sweep: 1.1 times it, 1.7 at most; a pair that misses
        # the root only costs a step, the count keeps the bracket)
        first = np.minimum(0.05 * (b_ - a_), 4 * (b_ - a_) ** 2 / b_)
        half = np.where(np.isnan(last), first, np.minimum(0.5 * move, predicted))
        half = np.maximum(np.minimum(half, first_error[idx]), 0.4 * tol * b_)
        first_error[idx] = np.inf
        low = np.maximum(secant - half, a_ + 0.1 * tol * b_)
        high = np.minimum(secant + half, b_ - 0.1 * tol * b_)
        # a bracket that is bisected gets k points dividing it (geometrically if it spans
        # more than a factor 4): two in a round of many roots, more in a round of a few,
        # whose cost is the call rather than the points
        m = idx.size
        if np.all(use):  # pairs only
            k = 2
            points = np.stack([low, high])
        else:
            k = 2 if m >= 32 else max(2, 64 // m)
            fractions = np.arange(1, k + 1)[:, None] / (k + 1)
            geometric = (a_ > 0) & (b_ > 4 * a_)
            with np.errstate(divide="ignore", invalid="ignore"):
                divided = np.where(geometric,
                                   a_ * (b_ / np.where(geometric, a_, 1.0)) ** fractions,
                                   a_ + (b_ - a_) * fractions)
            points = np.where(use, np.concatenate([low[None], np.broadcast_to(
                high, (k - 1, m))]), divided)
        pair = points.ravel()
        j, beams, f = _evaluate(sub, pair, None if m == size else position[idx])
        _tighten(idx, pair, j, beams, f, target, up, j_up, b_up, f_up, lo, j_lo, b_lo, f_lo)
        # a bisected bracket already within a few tol, where F's sign is rounding (it is
        # not isolated): divided into pieces below tol in a second, small evaluation, so
        # that it ends in this round instead of taking a round of its own
        narrow = np.nonzero(~use & ((b_ - a_) <= (_NARROW_POINTS - 1) * tol * b_))[0]
        if narrow.size and k < _NARROW_POINTS:
            fine = (a_[narrow] + (b_ - a_)[narrow] * np.arange(1, _NARROW_POINTS + 1)[:, None]
                    / (_NARROW_POINTS + 1))
            rows = idx[narrow]
            jf, bf, ff = _evaluate(sub, fine.ravel(), position[rows])
            _tighten(rows, fine.ravel(), jf, bf, ff, target, up, j_up, b_up, f_up, lo, j_lo,
                     b_lo, f_lo)
        # the first regula-falsi point errs by at most about half its bracket: taken as
        # its "move", so that the next one, from a pair about it, may end the search
        last_move[idx] = np.where(use, np.where(np.isnan(last), 0.5 * (b_ - a_), move), 0.0)
        previous[idx] = np.where(use, secant, np.nan)
        width_2ago[idx] = np.where(stalled, np.inf, width_1ago[idx])
        width_1ago[idx] = b_ - a_
        active[idx] = (up[idx] - lo[idx]) > tol * up[idx]
    else:  # pragma: no cover
        raise SolverError("root bracketing did not converge")
    true_lo, true_up = f_lo, f_up
    # the root: the regula-falsi point of the final bracket where F changes sign once in
    # it (far inside the bracket's width), else its midpoint
    with np.errstate(divide="ignore", invalid="ignore"):
        secant = (lo * true_up - up * true_lo) / (true_up - true_lo)
    single = ((j_lo == target - 1) & (j_up == target)
              & (np.sign(true_lo) * np.sign(true_up) < 0)
              & np.isfinite(secant) & (secant >= lo) & (secant <= up))
    return np.where(single, secant, 0.5 * (lo + up))


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------

def _lam(params: ChainParameters, omega: np.ndarray) -> np.ndarray:
    """lambda = beta_1 L with L = L1 + ... + LN (eq. 23 of [2], generalised)."""
    l1 = params.link(1)
    return params.total_length * (l1.mass_per_length * omega**2 / l1.flexural_rigidity) ** 0.25


def _angle_columns(n_links: int) -> list[str]:
    return [f"theta{j}_deg" for j in range(2, n_links + 1)]


def _new_axes(ax: Axes | None) -> Axes:
    """``ax``, or the axes of a new figure of its own (never pyplot's global state)."""
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    return Figure(figsize=(6.4, 4.2), layout="constrained").add_subplot()


def _plot_sweep(ax: Axes | None, angle_deg: np.ndarray, frequency_hz: np.ndarray,
                rigid_body: np.ndarray, xlabel: str, line_kwargs: dict) -> Axes:
    """Frequencies [Hz] (n_configs, n_modes) against an angle [deg], one line per mode
    that is flexible somewhere in the sweep (rigid-body entries left out), on a
    logarithmic frequency axis when there are several."""
    ax = _new_axes(ax)
    order = np.argsort(angle_deg, kind="stable")
    marker = "o" if angle_deg.size < 2 else None
    for i in range(frequency_hz.shape[1]):
        flexible = ~rigid_body[order, i]
        if not np.any(flexible):
            continue
        values = np.where(flexible, frequency_hz[order, i], np.nan)
        ax.plot(angle_deg[order], values, **{"marker": marker, "label": f"mode {i + 1}",
                                              **line_kwargs})
    ax.set_xlabel(xlabel)
    ax.set_ylabel("natural frequency [Hz]")
    if len(ax.get_lines()) > 1:  # modes a decade or more apart: each one's variation shows
        ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_lines():
        ax.legend(fontsize="small")
    return ax


@dataclass(frozen=True)
class ChainEigenfrequencies:
    """Natural frequencies of an N-link arm over a sweep of configurations.

    Attributes
    ----------
    joint_angles : ndarray, shape (n_configs, N - 1)
        theta2 ... thetaN of each configuration [rad].
    joint_stiffness : ndarray, shape (n_configs, N)
        k1 ... kN [N m/rad] (inf: locked joint or clamped shoulder; 0: free).
    omega : ndarray, shape (n_configs, n_modes)
        Natural circular frequencies [rad/s].
    frequency_hz : ndarray, shape (n_configs, n_modes)
        Natural frequencies [Hz].
    lam : ndarray, shape (n_configs, n_modes)
        lambda = beta_1 L, L = L1 + ... + LN [-] (eq. 23 of [2] with the whole length).
    rigid_body : ndarray of bool, shape (n_configs, n_modes)
        True for the zero-frequency modes of free joints.
    """

    joint_angles: np.ndarray
    joint_stiffness: np.ndarray
    omega: np.ndarray
    frequency_hz: np.ndarray
    lam: np.ndarray
    rigid_body: np.ndarray

    def to_dataframe(self) -> pd.DataFrame:
        """One row per configuration and mode: ``theta2_deg`` ... ``thetaN_deg`` [deg],
        ``mode``, ``frequency_hz`` [Hz], ``omega`` [rad/s], ``lam`` [-], ``rigid_body``.

        Examples
        --------
        >>> import numpy as np
        >>> from flexarm.chain import chain_eigenfrequencies
        >>> from flexarm.chain_parameters import load_chain_parameters
        >>> sweep = chain_eigenfrequencies(load_chain_parameters(), np.radians([[0.0]]), 2)
        >>> print(sweep.to_dataframe().round(3).to_string(index=False))
         theta2_deg  mode  frequency_hz  omega   lam  rigid_body
                0.0     1         0.179  1.126 1.153       False
                0.0     2         0.925  5.813 2.620       False
        """
        import pandas as pd

        n_configs, n_modes = self.omega.shape
        table = {name: np.repeat(np.degrees(self.joint_angles[:, i]), n_modes)
                 for i, name in enumerate(_angle_columns(self.joint_angles.shape[1] + 1))}
        table.update({"mode": np.tile(np.arange(1, n_modes + 1), n_configs),
                      "frequency_hz": self.frequency_hz.ravel(), "omega": self.omega.ravel(),
                      "lam": self.lam.ravel(), "rigid_body": self.rigid_body.ravel()})
        return pd.DataFrame(table)

    def plot(self, ax: Axes | None = None, *, joint: int = 2, **line_kwargs) -> Axes:
        """The natural frequencies against one joint angle, one line per mode (as the
        paper's Figure 3 for the elbow).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; by default a new :class:`matplotlib.figure.Figure` of its own
            (pyplot's global figures are never touched).
        joint : int
            The joint whose angle theta_joint [deg] is the abscissa, 2 to N (the others
            are whatever the sweep holds); ignored for a single link, whose
            configurations are then numbered.
        **line_kwargs
            Passed to :meth:`matplotlib.axes.Axes.plot`.

        Returns
        -------
        matplotlib.axes.Axes
            Frequency [Hz] (a logarithmic axis when there are several modes) against
            theta_joint [deg]; rigid-body modes left out.

        Examples
        --------
        >>> import numpy as np
        >>> from flexarm.chain import chain_eigenfrequencies
        >>> from flexarm.chain_parameters import load_chain_parameters
        >>> sweep = chain_eigenfrequencies(load_chain_parameters(),
        ...                                np.radians(np.arange(91.0))[:, None], 3)
        >>> sweep.plot().get_xlabel()
        'theta2 [deg]'
        """
        n_links = self.joint_angles.shape[1] + 1
        if n_links == 1:
            x, label = np.arange(self.omega.shape[0], dtype=float), "configuration"
        else:
            if isinstance(joint, bool) or joint not in range(2, n_links + 1):
                raise ParameterError(f"joint = {joint!r}: must be 2 to {n_links}")
            x, label = np.degrees(self.joint_angles[:, joint - 2]), f"theta{joint} [deg]"
        return _plot_sweep(ax, x, self.frequency_hz, self.rigid_body, label, line_kwargs)


@dataclass(frozen=True)
class ChainModes:
    """Mass-normalised exact modes of an N-link arm at one configuration.

    The modal coordinates q_i obey q_i'' + omega_i^2 q_i = Q_i: the modal mass in the
    kinetic-energy inner product (beams, their axial translations and every rigid body) is 1.

    Attributes
    ----------
    joint_angles : ndarray, shape (N - 1,)
        theta2 ... thetaN [rad].
    omega, frequency_hz, lam, rigid_body : ndarray, shape (n_modes,)
        As in :class:`ChainEigenfrequencies`.
    dof_names : tuple of str
        The chain's coordinates: ``jointJ_rotation`` (r_J, relative to link J - 1's tip body
        [rad]; absent for a locked joint), ``linkJ_tip_displacement`` (v_J [m]),
        ``linkJ_tip_rotation`` (psi_tJ [rad]).
    dof_vectors : ndarray, shape (n_modes, n_dofs)
        The modes' values of those coordinates (mass-normalised).
    hub_rotation : ndarray
        r_1 = psi0 of each mode, the shoulder encoder's reading [rad] (0 when clamped).
    tip_displacement : ndarray
        v_N, the payload's displacement across link N [m].
    tip_deflection : ndarray
        v_N less the rigid rotation psi0 R_P about the shoulder [m].
    """

    joint_angles: np.ndarray
    omega: np.ndarray
    frequency_hz: np.ndarray
    lam: np.ndarray
    rigid_body: np.ndarray
    dof_names: tuple[str, ...]
    dof_vectors: np.ndarray
    hub_rotation: np.ndarray
    tip_displacement: np.ndarray
    tip_deflection: np.ndarray
    _chain: _Chain
    _fields: tuple  # per mode, per beam: (basis, coefficients)

    @property
    def n_modes(self) -> int:
        """Number of modes."""
        return self.omega.size

    @property
    def n_links(self) -> int:
        """N."""
        return len(self._chain.beams)

    def output(self, name: str) -> np.ndarray:
        """A named modal output of each mode, per unit modal coordinate (SI).

        Parameters
        ----------
        name : str
            ``jointJ_relative_rotation`` (the joint encoder J [rad]), ``linkJ_root_rotation``
            [rad], ``linkJ_tip_displacement`` [m], ``linkJ_tip_rotation`` [rad],
            ``linkJ_axial_displacement`` [m], ``hub_rotation``, ``tip_displacement`` or
            ``tip_deflection``.
        """
        if name not in self._chain.rows:
            raise ParameterError(f"output {name!r}: unknown (one of "
                                 f"{', '.join(sorted(self._chain.rows))})")
        return self.dof_vectors @ self._chain.rows[name][0]

    def shape(self, index: int, link: int, x: np.ndarray, derivative: int = 0) -> np.ndarray:
        """phi_l(x_l) of the mode at ``index`` (0-based) on link ``link``, or a derivative.

        Parameters
        ----------
        index : int
            The mode's index, 0-based (mode ``index + 1``).
        link : int
            1 to N.
        x : array_like
            Positions along the beam from its root, 0 <= x <= L_l [m].
        derivative : {0, 1, 2, 3}
            0 deflection [m], 1 slope [rad], 2 curvature [1/m], 3 [1/m^2].
        """
        if isinstance(link, bool) or link not in range(1, self.n_links + 1):
            raise ParameterError(f"link = {link!r}: must be 1 to {self.n_links}")
        beam = self._chain.beams[link - 1]
        x = np.asarray(x, dtype=float)
        if np.any(x < -1e-12 * beam.length) or np.any(x > beam.length * (1 + 1e-12)):
            raise ParameterError(f"x must lie in [0, {beam.length}] m on link {link}")
        basis, coeffs = self._fields[index][link - 1]
        return field_values(basis, coeffs, x, flexural_rigidity=beam.flexural_rigidity,
                            mass_per_length=beam.mass_per_length, length=beam.length,
                            omega=float(self.omega[index]), derivative=derivative)

    def strain(self, link: int, x: float) -> np.ndarray:
        """Bending strain of each mode at position x on link ``link`` (a strain gauge) [-].

        epsilon = -(h / 2) w''(x) on the beam's face on the side of positive deflection,
        with h the link's ``thickness`` from the parameter file (per unit modal coordinate;
        the opposite face reads the negative).

        Parameters
        ----------
        link : int
            1 to N.
        x : float
            Position from the beam's root, 0 <= x <= L_l [m].

        Returns
        -------
        ndarray, shape (n_modes,)
        """
        half = 0.5 * self._chain.params.link(link).thickness
        curvature = np.array([float(self.shape(i, link, np.array(float(x)), 2))
                              for i in range(self.n_modes)])
        return -half * curvature

    def energy_products(self) -> tuple[np.ndarray, np.ndarray]:
        """Gram matrices (M, K) of the modes in the kinetic- and strain-energy products.

        For exact mass-normalised modes M = I and K = diag(omega^2) (Gauss-Legendre
        quadrature over every beam, plus the rigid bodies and the joint springs).
        """
        q = self.dof_vectors
        big_m = q @ self._chain.mass[0] @ q.T
        big_k = q @ self._chain.stiffness[0] @ q.T
        for b in self._chain.beams:
            x, w = _quadrature(b, float(np.max(self.omega)))
            phi = np.array([self.shape(i, b.link, x) for i in range(self.n_modes)])
            curv = np.array([self.shape(i, b.link, x, 2) for i in range(self.n_modes)])
            big_m += b.mass_per_length * (phi * w) @ phi.T
            big_k += b.flexural_rigidity * (curv * w) @ curv.T
        return big_m, big_k

    def plot(self, ax: Axes | None = None, *, n_points: int = 101,
             link_numbers: tuple[int, ...] | None = None, **line_kwargs) -> Axes:
        """The mode shapes along the arm: each mode's deflection on every link.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; by default a new :class:`matplotlib.figure.Figure` of its own
            (pyplot's global figures are never touched).
        n_points : int
            Points along each link.
        link_numbers : tuple of int, optional
            The links' numbers in the labels (default 1 to N).
        **line_kwargs
            Passed to :meth:`matplotlib.axes.Axes.plot`.

        Returns
        -------
        matplotlib.axes.Axes
            The deflection w_l(x) across each link, each mode scaled so that its largest
            |w| over the arm is 1, against the distance along the arm from the shoulder
            axis [m] (each link's hub offset, beam and tip offset laid end to end, the
            joints' angles left out); dotted lines at the joints.

        Examples
        --------
        >>> from flexarm.chain import chain_modes
        >>> from flexarm.chain_parameters import load_chain_parameters
        >>> ax = chain_modes(load_chain_parameters(), [0.5], 3).plot()
        >>> ax.get_xlabel()
        'distance along the arm [m]'
        """
        from flexarm.validation import count

        n_points = count("n_points", n_points)
        ax = _new_axes(ax)
        numbers = tuple(range(1, self.n_links + 1)) if link_numbers is None else link_numbers
        starts, here = [], 0.0
        for lk in self._chain.params.links:
            starts.append(here + lk.hub_offset)
            here += lk.hub_offset + lk.length + lk.tip_offset
        grids = [np.linspace(0.0, b.length, n_points) for b in self._chain.beams]
        for i in range(self.n_modes):
            fields = [self.shape(i, j + 1, x) for j, x in enumerate(grids)]
            scale = max(float(np.max(np.abs(f))) for f in fields) or 1.0
            kind = "rigid" if self.rigid_body[i] else f"{self.frequency_hz[i]:.3g} Hz"
            color = None
            for j, (x, f) in enumerate(zip(grids, fields)):
                kwargs = {"label": f"mode {i + 1} ({kind})" if j == 0 else None,
                          **line_kwargs}
                if color is not None:
                    kwargs.setdefault("color", color)
                (line,) = ax.plot(starts[j] + x, f / scale, **kwargs)
                color = line.get_color()
        for j in range(1, self.n_links):
            ax.axvline(starts[j] - self._chain.params.links[j].hub_offset, color="0.6",
                       linestyle=":", linewidth=1)
        ax.axhline(0.0, color="0.8", linewidth=0.8)
        ax.set_xlabel("distance along the arm [m]")
        ax.set_ylabel("deflection / largest deflection [-]")
        angles = ", ".join(f"theta{j + 2} = {np.degrees(a):.4g} deg"
                           for j, a in enumerate(self.joint_angles))
        ax.set_title(f"mode shapes, links {', '.join(map(str, numbers))}"
                     + (f" ({angles})" if angles else ""), fontsize="medium")
        ax.legend(fontsize="small")
        return ax

    def to_dataframe(self) -> pd.DataFrame:
        """One row per mode: the joint angles [deg], ``mode``, ``frequency_hz`` [Hz],
        ``omega`` [rad/s], ``lam``, ``rigid_body``, ``hub_rotation`` [rad],
        ``tip_displacement`` and ``tip_deflection`` [m] (per unit modal coordinate)."""
        import pandas as pd

        table = {name: float(np.degrees(self.joint_angles[i]))
                 for i, name in enumerate(_angle_columns(self.n_links))}
        table.update({"mode": np.arange(1, self.n_modes + 1),
                      "frequency_hz": self.frequency_hz, "omega": self.omega,
                      "lam": self.lam, "rigid_body": self.rigid_body,
                      "hub_rotation": self.hub_rotation,
                      "tip_displacement": self.tip_displacement,
                      "tip_deflection": self.tip_deflection})
        return pd.DataFrame(table, index=np.arange(self.n_modes))


def _quadrature(beam: _Beam, omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, L], enough for the field at omega."""
    x = (beam.mass_per_length * omega**2 / beam.flexural_rigidity) ** 0.25 * beam.length
    nodes, weights = np.polynomial.legendre.leggauss(int(40 + 4 * math.ceil(x)))
    return 0.5 * beam.length * (nodes + 1), 0.5 * beam.length * weights


def _null_vectors(chain: _Chain, omega: np.ndarray) -> np.ndarray:
    """Null vectors of K(omega_i) (one configuration), repeated roots grouped."""
    vectors = np.zeros((omega.size, chain.stiffness.shape[1]))
    i = 0
    while i < omega.size:
        j = i + 1
        while j < omega.size and abs(omega[j] - omega[i]) <= 1e-9 * max(omega[i], 1e-300):
            j += 1
        k = chain.matrix(np.array([omega[i]]))[0][0]
        if not np.all(np.isfinite(k)):  # a root on a beam's pole: shape taken just off it
            k = chain.matrix(np.array([omega[i] * (1 + 1e-10)]))[0][0]
        scale = 1.0 / np.sqrt(np.abs(np.diag(k)) + 1e-300)
        _, _, vh = np.linalg.svd(k * scale[:, None] * scale[None, :])
        for m in range(j - i):
            vectors[i + m] = vh[-1 - m] * scale
        i = j
    return vectors


def _fields_of(chain: _Chain, omega: np.ndarray, q: np.ndarray) -> tuple:
    return tuple(tuple(field_coefficients(float(omega[i]), b.transform[0] @ q[i],
                                          flexural_rigidity=b.flexural_rigidity,
                                          mass_per_length=b.mass_per_length, length=b.length)
                       for b in chain.beams) for i in range(omega.size))


def _modes_from(chain: _Chain, angles: np.ndarray, omega: np.ndarray,
                rigid: np.ndarray) -> ChainModes:
    q = _null_vectors(chain, omega)

    def build(vectors: np.ndarray) -> ChainModes:
        out = {name: vectors @ row[0] for name, row in chain.rows.items()}
        return ChainModes(angles, omega, omega / (2 * np.pi), _lam(chain.params, omega),
                          rigid, chain.dof_names, vectors, out["hub_rotation"],
                          out["tip_displacement"], out["tip_deflection"], chain,
                          _fields_of(chain, omega, vectors))

    gram, _ = build(q).energy_products()
    groups = np.concatenate([[0], np.cumsum(np.abs(np.diff(omega)) > 1e-9 * np.maximum(
        omega[1:], 1e-300))])
    transform = np.zeros_like(gram)
    for g in np.unique(groups):
        sel = np.nonzero(groups == g)[0]
        transform[np.ix_(sel, sel)] = np.linalg.inv(np.linalg.cholesky(gram[np.ix_(sel, sel)])).T
    q = transform.T @ q
    tip = q @ chain.rows["tip_displacement"][0]
    for i in range(omega.size):  # sign: largest |tip displacement| (else largest DOF) > 0
        ref = tip[i] if abs(tip[i]) > 1e-12 * np.max(np.abs(q[i])) else q[i][
            np.argmax(np.abs(q[i]))]
        if ref < 0:
            q[i] = -q[i]
    return build(q)


# ---------------------------------------------------------------------------------------------
# Public functions
# ---------------------------------------------------------------------------------------------

def chain_eigenfrequencies(params: ChainParameters, joint_angles: np.ndarray,
                           n_modes: int = 5, *, joint_stiffness=None,
                           tol: float = 1e-12) -> ChainEigenfrequencies:
    """Exact natural frequencies of an N-link arm over a sweep of configurations.

    Parameters
    ----------
    params : ChainParameters
        The links and motors.
    joint_angles : array_like, shape (n_configs, N - 1) or (N - 1,)
        theta2 ... thetaN of each configuration [rad]; link j leaves joint j at theta_j
        from link j - 1's direction, counter-clockwise positive. For N = 1 give an empty
        array (``np.zeros((1, 0))``).
    n_modes : int
        Modes per configuration, counted from the lowest (rigid modes of free joints
        included).
    joint_stiffness : sequence of N floats or arrays, optional
        k1 ... kN [N m/rad], each a value or one per configuration: ``inf`` locks the
        joint (clamps the shoulder), 0 frees it, a finite value is a spring-hinged or
        servo-driven joint (e.g. ``servo.servo_stiffness(motor, kp)``, eq. A3). Default:
        every joint locked and the shoulder clamped.
    tol : float
        Relative width of the final bracket of each root [-].

    Returns
    -------
    ChainEigenfrequencies

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.chain import chain_eigenfrequencies
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> arm = load_chain_parameters()  # Table 2's two links
    >>> sweep = chain_eigenfrequencies(arm, np.radians([[0.0], [90.0]]), 2)
    >>> sweep.frequency_hz.round(3)
    array([[0.179, 0.925],
           [0.224, 0.634]])
    """
    angles, stiff = _configurations(params, joint_angles, joint_stiffness)
    chain = _assemble(params, angles, stiff)
    omega, rigid = _solve(chain, n_modes, tol)
    return ChainEigenfrequencies(angles, stiff, omega, omega / (2 * np.pi),
                                 _lam(params, omega), rigid)


def chain_modes(params: ChainParameters, joint_angles: np.ndarray, n_modes: int = 5, *,
                joint_stiffness=None, tol: float = 1e-12) -> ChainModes:
    """Exact, mass-normalised modes of an N-link arm at one configuration.

    Parameters
    ----------
    params : ChainParameters
    joint_angles : array_like, shape (N - 1,)
        theta2 ... thetaN [rad].
    n_modes : int
        Number of modes from the lowest.
    joint_stiffness : sequence of N floats, optional
        k1 ... kN [N m/rad] as in :func:`chain_eigenfrequencies`.
    tol : float
        Relative width of the final root bracket [-].

    Returns
    -------
    ChainModes

    Examples
    --------
    >>> from flexarm.chain import chain_modes
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> modes = chain_modes(load_chain_parameters(), [0.0], 3)
    >>> modes.frequency_hz.round(3)
    array([0.179, 0.925, 4.505])
    """
    angles, stiff = _configurations(params, np.atleast_1d(np.asarray(joint_angles, float))
                                    if params.n_links > 1 else np.zeros((1, 0)),
                                    joint_stiffness)
    if angles.shape[0] != 1:
        raise ParameterError("chain_modes: give one configuration (one value per joint)")
    chain = _assemble(params, angles, stiff)
    omega, rigid = _solve(chain, n_modes, tol)
    return _modes_from(chain, angles[0], omega[0], rigid[0])


def chain_mode_count(params: ChainParameters, joint_angles: np.ndarray, omega: float, *,
                     joint_stiffness=None) -> int:
    """Number of natural frequencies strictly below ``omega`` [rad/s] (Wittrick-Williams).

    Examples
    --------
    >>> import math
    >>> from flexarm.chain import chain_mode_count
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> chain_mode_count(load_chain_parameters(), [0.0], 2 * math.pi * 1.0)
    2
    """
    omega = validation.positive("omega", omega, "rad/s")
    angles, stiff = _configurations(params, np.atleast_1d(np.asarray(joint_angles, float))
                                    if params.n_links > 1 else np.zeros((1, 0)),
                                    joint_stiffness)
    chain = _assemble(params, angles[:1], stiff[:1])
    return int(_evaluate(chain, np.array([float(omega)]))[0][0])
