"""Exact system modes of the two-link arm (and of one link on its own).

The characteristic matrix is the exact dynamic stiffness matrix K(omega) of the arm: the two
beams' exact dynamic stiffnesses (:mod:`flexarm.dynamic_stiffness`) assembled with the rigid
bodies of docs/model.md through their kinematics, plus the joint springs. Its entries are the
natural boundary conditions of Hamilton's principle for docs/model.md's energy functional
(docs/model.md derives them and shows that they reduce to eqs. 7-14 of [1] when the offsets
vanish). K(omega) is real and symmetric, so the modes are orthogonal in the kinetic- and
strain-energy inner products.

This module is the two-link (and one-link) face of the N-link solver :mod:`flexarm.chain`,
which assembles K(omega) and finds its roots: the functions here take the two-link
parameters and the paper's names (theta2, the shoulder and elbow stiffnesses) and return
the two-link result types. Eigenvalues are found with the Wittrick-Williams algorithm [2]:
the number of natural frequencies below omega is

    J(omega) = sum over beams of J_m(omega) + s{K(omega)}

with J_m the clamped-clamped count of each beam and s{K} the number of negative eigenvalues
of K(omega). The count checks every bracket of every root, so no mode can be missed,
duplicated or invented, close roots are separated and repeated roots keep their
multiplicity; the poles of det K (the beams' clamped-clamped frequencies) never confuse it.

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

from flexarm.chain import (
    ChainModes,
    _plot_sweep,
    chain_eigenfrequencies,
    chain_mode_count,
    chain_modes,
)
from flexarm.chain_parameters import ChainParameters
from flexarm.errors import ParameterError
from flexarm.parameters import ArmParameters

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes

__all__ = [
    "Eigenfrequencies",
    "SystemModes",
    "eigenfrequencies",
    "mode_count",
    "single_link_eigenfrequencies",
    "single_link_modes",
    "system_modes",
]


def _check_stiffness(name: str, value: np.ndarray) -> None:
    if np.any(np.isnan(value)) or np.any(value < 0):
        raise ParameterError(f"{name} = {value!r}: must be >= 0 [N m/rad] (inf = rigid)")
    if np.any(np.isinf(value)) and not np.all(np.isinf(value)):
        raise ParameterError(f"{name}: mixes infinite (rigid) and finite values in one sweep")


def _two_link_sweep(theta2, shoulder_stiffness, elbow_stiffness,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """theta2, k1, k2 broadcast to one configuration each (1-D) and checked."""
    theta2, k1, k2 = np.broadcast_arrays(np.atleast_1d(np.asarray(theta2, float)),
                                         np.asarray(shoulder_stiffness, float),
                                         np.asarray(elbow_stiffness, float))
    theta2, k1, k2 = theta2.ravel(), k1.ravel(), k2.ravel()
    if not np.all(np.isfinite(theta2)):
        raise ParameterError(f"theta2 = {theta2!r}: must be finite [rad]")
    _check_stiffness("shoulder_stiffness", k1)
    _check_stiffness("elbow_stiffness", k2)
    return theta2, k1, k2


def _single_link(params: ArmParameters, link: int, hub_stiffness) -> tuple[ChainParameters,
                                                                           np.ndarray]:
    """Link ``link`` alone as a one-link chain, and its hub stiffnesses (1-D, checked)."""
    if isinstance(link, bool) or link not in (1, 2):
        raise ParameterError(f"link = {link!r}: must be 1 or 2")
    k = np.atleast_1d(np.asarray(hub_stiffness, float)).ravel()
    _check_stiffness("hub_stiffness", k)
    return ChainParameters((params.link(link),), (params.motor(link),),
                           source=params.source), k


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



    def plot(self, ax: Axes | None = None, **line_kwargs) -> Axes:
        """The natural frequencies against the elbow angle, one line per mode (Figure 3).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; by default a new :class:`matplotlib.figure.Figure` of its own
            (pyplot's global figures are never touched).
        **line_kwargs
            Passed to :meth:`matplotlib.axes.Axes.plot` (e.g. ``color``, ``linestyle``).

        Returns
        -------
        matplotlib.axes.Axes
            Frequency [Hz] (a logarithmic axis when there are several modes) against
            theta2 [deg]; rigid-body (zero-frequency) modes are left out.

        Examples
        --------
        >>> import numpy as np
        >>> from flexarm import default_parameters, eigenfrequencies
        >>> sweep = eigenfrequencies(default_parameters(), np.radians(np.arange(91.0)), 3)
        >>> ax = sweep.plot()
        >>> ax.get_xlabel(), len(ax.get_lines())
        ('theta2 [deg]', 3)
        """
        return _plot_sweep(ax, self.theta2_deg, self.frequency_hz, self.rigid_body,
                           "theta2 [deg]", line_kwargs)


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
        Names of the arm's degrees of freedom (rotations [rad], displacements [m]):
        ``hub_rotation`` (psi0; absent for a clamped shoulder), ``elbow_displacement``
        (v_E), ``elbow_rotation`` (psi1), ``link2_root_rotation`` (psi2; absent for a
        locked elbow), ``tip_beam_displacement`` and ``tip_beam_rotation`` (w2(L2),
        w2'(L2)); for a single link ``hub_rotation``, ``tip_beam_displacement`` and
        ``tip_beam_rotation``.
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
    _modes: ChainModes  # the chain solver's modes (its links numbered from 1)
    _links: tuple[int, ...]  # the arm's number of each of the chain's links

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
        if self._modes.n_links == 1:
            return np.full(self.n_modes, np.nan)
        return self._modes.output("joint2_relative_rotation")

    @property
    def links(self) -> tuple[int, ...]:
        """The link numbers whose beams the modes span."""
        return self._links

    def shape(self, index: int, link: int, x: np.ndarray, derivative: int = 0) -> np.ndarray:
        """phi_l(x_l) of the mode at ``index`` (0-based), or its ``derivative``-th derivative.

        Parameters
        ----------
        index : int
            The mode's index, 0-based (mode ``index + 1``).
        link : {1, 2}
        x : array_like
            Positions along the beam from its root, 0 <= x <= L_l [m].
        derivative : {0, 1, 2, 3}
            0 deflection [m], 1 slope [rad], 2 curvature [1/m], 3 [1/m^2].
        """
        if link not in self._links:
            raise ParameterError(f"link = {link!r}: the modes span link(s) "
                                 f"{', '.join(map(str, self._links))}")
        return self._modes.shape(index, self._links.index(link) + 1, x, derivative)

    def energy_products(self) -> tuple[np.ndarray, np.ndarray]:
        """Gram matrices of the modes in the kinetic- and strain-energy inner products.

        Returns ``(M, K)``: M_ij = sum_l int m_l phi_i phi_j dx + q_i^T M_bodies q_j and
        K_ij = sum_l int EI_l phi_i'' phi_j'' dx + q_i^T K_springs q_j, by Gauss-Legendre
        quadrature. For exact, mass-normalised modes, M = I and K = diag(omega^2).
        """
        return self._modes.energy_products()

    def plot(self, ax: Axes | None = None, *, n_points: int = 101, **line_kwargs) -> Axes:
        """The mode shapes along the arm: each mode's deflection on every link.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw; by default a new :class:`matplotlib.figure.Figure` of its own.
        n_points : int
            Points along each link.
        **line_kwargs
            Passed to :meth:`matplotlib.axes.Axes.plot`.

        Returns
        -------
        matplotlib.axes.Axes
            As :meth:`flexarm.chain.ChainModes.plot`: each mode's deflection (scaled to a
            largest value of 1) against the distance along the arm from the shoulder [m].

        Examples
        --------
        >>> from flexarm import default_parameters, system_modes
        >>> ax = system_modes(default_parameters(), 0.5, 3).plot()
        >>> ax.get_xlabel()
        'distance along the arm [m]'
        """
        return self._modes.plot(ax, n_points=n_points, link_numbers=self._links,
                                **line_kwargs)


def _system_modes(modes: ChainModes, theta2: float, params: ArmParameters,
                  links: tuple[int, ...]) -> SystemModes:
    """The two-link (or single-link) view of the chain solver's modes."""
    last = modes.n_links
    tip_rotation = modes.output(f"link{last}_tip_rotation")
    tip_beam = (modes.output(f"link{last}_tip_displacement")
                - params.link(links[-1]).tip_offset * tip_rotation)
    columns: dict[str, np.ndarray] = {}
    if "joint1_rotation" in modes.dof_names:
        columns["hub_rotation"] = modes.hub_rotation
    if last == 2:
        columns["elbow_displacement"] = modes.output("link1_tip_displacement")
        columns["elbow_rotation"] = modes.output("link1_tip_rotation")
        if "joint2_rotation" in modes.dof_names:
            columns["link2_root_rotation"] = modes.output("link2_root_rotation")
    columns["tip_beam_displacement"] = tip_beam
    columns["tip_beam_rotation"] = tip_rotation
    elbow = columns.get("elbow_displacement", np.full(modes.n_modes, np.nan))
    return SystemModes(float(theta2), modes.omega, modes.frequency_hz,
                       _lam(params, modes.omega), modes.rigid_body, tuple(columns),
                       np.column_stack(list(columns.values())), modes.hub_rotation,
                       modes.tip_displacement, modes.tip_deflection, elbow, modes, links)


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
    theta_b, k1_b, k2_b = _two_link_sweep(theta2, shoulder_stiffness, elbow_stiffness)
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
        The one elbow angle theta_20 of the modes [rad].
    n_modes : int
        How many modes, from the lowest (a free hub's rigid mode included).
    shoulder_stiffness, elbow_stiffness : float
        k1, k2 [N m/rad] as in :func:`eigenfrequencies` (one value each).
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
    theta, k1, k2 = _two_link_sweep(float(theta2), shoulder_stiffness, elbow_stiffness)
    if theta.size != 1:
        raise ParameterError("system_modes: give one elbow angle and one value per joint "
                             "stiffness")
    modes = chain_modes(ChainParameters.from_arm(params), theta, n_modes,
                        joint_stiffness=[float(k1[0]), float(k2[0])], tol=tol)
    return _system_modes(modes, float(theta2), params, (1, 2))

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
    theta, k1, k2 = _two_link_sweep(float(theta2), shoulder_stiffness, elbow_stiffness)
    return chain_mode_count(ChainParameters.from_arm(params), theta, omega,
                            joint_stiffness=[float(k1[0]), float(k2[0])])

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
    chain, k = _single_link(params, link, hub_stiffness)
    sweep = chain_eigenfrequencies(chain, np.zeros((k.size, 0)), n_modes,
                                   joint_stiffness=[k], tol=tol)
    return Eigenfrequencies(np.zeros(k.size), sweep.omega, sweep.frequency_hz,
                            _lam(params, sweep.omega), sweep.rigid_body)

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
        How many modes, from the lowest.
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
    chain, k = _single_link(params, link, hub_stiffness)
    if k.size != 1:
        raise ParameterError("hub_stiffness: give a single value for mode shapes")
    modes = chain_modes(chain, [], n_modes, joint_stiffness=[float(k[0])], tol=tol)
    return _system_modes(modes, 0.0, params, (link,))
