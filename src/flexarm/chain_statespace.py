"""State-space model of an N-link arm with a DC servo per joint under proportional control.

The structure is the arm's free modes (every joint free, :func:`flexarm.chain.chain_modes`
with zero joint stiffness: N rigid-body modes and the flexible ones), mass-normalised, so
that q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = sum_j R_ji tau_j, with R_ji the relative
rotation of joint j in mode i: the virtual work of gearbox torque tau_j is
tau_j (delta psi_j - delta psi_t(j-1)), since motor j's stator rides on link j - 1's tip
body (the ground for j = 1). Servo j (eqs. A1, A2 with motor j's constants) gives

    tau_j = b_j (v_j - K_Pj angle_j) - c_j rate_j,   b_j = N_gj K_mj / R_aj,
    c_j = N_gj^2 (K_mj K_bj / R_aj + c_vj),

with angle_j = sum_i R_ji q_i the joint's encoder reading and v_j an excitation voltage added
to the controller's output. For N = 2 this is :func:`flexarm.statespace.two_servo_loop`.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", J. Sound Vib. 222(2), 191-207, 1999.
   https://doi.org/10.1006/jsvi.1998.2020
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexarm import servo, validation
from flexarm.chain import ChainModes, chain_modes
from flexarm.chain_parameters import ChainParameters
from flexarm.errors import ModelError, ParameterError

if TYPE_CHECKING:  # annotations only
    import control
    from matplotlib.axes import Axes

__all__ = ["ChainGainSweep", "ServoChainModel", "chain_gain_sweep", "servo_chain_model"]


@dataclass(frozen=True)
class ServoChainModel:
    """The closed loop of an N-link arm with a servo per joint, as state-space matrices.

    Attributes
    ----------
    a, b, c, d : ndarray
        dx/dt = a x + b u, y = c x + d u; x = (q_1, q_1', ..., q_n, q_n') over the kept modes.
    input_labels : tuple of str
        ``v1`` ... ``vN``: excitation voltages [V].
    output_labels : tuple of str
        ``tip_accel`` [m/s^2] (the payload across link N), ``joint1_angle`` ...
        ``jointN_angle`` (the encoders) [rad], ``i1`` ... ``iN`` (armature currents) [A],
        then one ``strain_<name>`` per strain gauge [-].
    modes : ChainModes
        The free modes the model is built on.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    input_labels: tuple[str, ...]
    output_labels: tuple[str, ...]
    modes: ChainModes

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``a`` [rad/s], sorted by imaginary part then real part."""
        values = np.linalg.eigvals(self.a)
        return values[np.lexsort((values.real, values.imag))]

    def to_statespace(self) -> control.StateSpace:
        """The model as a ``control.StateSpace`` with its labels."""
        import control

        return control.ss(self.a, self.b, self.c, self.d, inputs=list(self.input_labels),
                          outputs=list(self.output_labels), name="servo_chain")


def servo_chain_model(params: ChainParameters, joint_angles: Sequence[float],
                      kp: Sequence[float], *, n_modes: int = 8,
                      damping_ratio: float = 0.0,
                      strain_gauges: dict[str, tuple[int, float]] | None = None,
                      modes: ChainModes | None = None) -> ServoChainModel:
    """The N-link arm with every joint driven by its servo under proportional control.

    Parameters
    ----------
    params : ChainParameters
        Links and motors; motor j drives joint j.
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad].
    kp : sequence of N floats
        K_P1 ... K_PN [V/rad], each >= 0 and finite (eq. A2).
    n_modes : int
        Free modes kept, the N rigid-body modes included (so at least N).
    damping_ratio : float
        Structural modal damping of the flexible modes [-].
    strain_gauges : dict, optional
        ``{name: (link, x)}``: a gauge at x [m] from link's root; its output is the bending
        strain -(h/2) w''(x) (``ChainModes.strain``).
    modes : ChainModes, optional
        The free modes (every joint free) of ``params`` at ``joint_angles``, to reuse over
        several gains; default computed (:func:`flexarm.chain.chain_modes`).

    Returns
    -------
    ServoChainModel

    Examples
    --------
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> from flexarm.chain_statespace import servo_chain_model
    >>> model = servo_chain_model(load_chain_parameters(), [0.0], [8.7, 43.9], n_modes=4)
    >>> model.input_labels, model.output_labels
    (('v1', 'v2'), ('tip_accel', 'joint1_angle', 'joint2_angle', 'i1', 'i2'))
    """
    n_links = params.n_links
    gains = [validation.nonnegative(f"kp[{j}]", k, "V/rad") for j, k in enumerate(kp)]
    if len(gains) != n_links:
        raise ParameterError(f"kp: {len(gains)} gains for {n_links} joints")
    n_modes = validation.count("n_modes", n_modes)
    if n_modes < n_links:
        raise ParameterError(f"n_modes = {n_modes}: the free arm has {n_links} rigid-body "
                             "modes; keep them all (n_modes >= N)")
    zeta = validation.nonnegative("damping_ratio", damping_ratio)
    if modes is None:
        modes = chain_modes(params, joint_angles, n_modes, joint_stiffness=[0.0] * n_links)
    elif modes.n_modes != n_modes or modes.n_links != n_links or int(
            np.count_nonzero(modes.rigid_body)) != n_links:
        raise ParameterError(f"modes: {modes.n_modes} modes of {modes.n_links} links with "
                             f"{int(np.count_nonzero(modes.rigid_body))} rigid-body ones; "
                             f"expected the {n_modes} free modes of this {n_links}-link arm")
    omega = modes.omega
    rel = np.array([modes.output(f"joint{j}_relative_rotation")
                    for j in range(1, n_links + 1)])  # (N, n)
    motors = [params.motor(j) for j in range(1, n_links + 1)]
    b_gain = np.array([servo.torque_per_volt(m) for m in motors])
    c_gain = np.array([servo.servo_damping(m) for m in motors])
    k_gain = b_gain * np.array(gains)
    stiffness = np.diag(omega**2) + rel.T @ (k_gain[:, None] * rel)
    damping = np.diag(np.where(modes.rigid_body, 0.0, 2 * zeta * omega)) + rel.T @ (
        c_gain[:, None] * rel)
    ratio = float(np.max(np.diag(rel.T @ (k_gain[:, None] * rel)))) / max(
        float(np.max(omega)) ** 2, 1e-300)
    if ratio > 1e12:
        raise ModelError(f"kp: a servo stiffness {ratio:.2g} times the highest kept mode's: "
                         "the poles would be round-off; lower the gains")
    n = omega.size
    a = np.zeros((2 * n, 2 * n))
    a[0::2, 1::2] = np.eye(n)
    a[1::2, 0::2] = -stiffness
    a[1::2, 1::2] = -damping
    b = np.zeros((2 * n, n_links))
    b[1::2] = rel.T * b_gain
    gauges = dict(strain_gauges or {})
    labels = (["tip_accel"] + [f"joint{j}_angle" for j in range(1, n_links + 1)]
              + [f"i{j}" for j in range(1, n_links + 1)] + [f"strain_{g}" for g in gauges])
    c = np.zeros((len(labels), 2 * n))
    d = np.zeros((len(labels), n_links))
    tip = modes.tip_displacement
    c[0] = tip @ a[1::2]  # w_P'' = phi_P . q''
    d[0] = tip @ b[1::2]
    for j in range(n_links):
        c[1 + j, 0::2] = rel[j]
        # i_j = (v_a - K_b N_g rate) / R_a, v_a = v_j - K_P angle
        m = motors[j]
        c[1 + n_links + j, 0::2] = -gains[j] * rel[j] / m.armature_resistance
        c[1 + n_links + j, 1::2] = (-m.back_emf_constant * m.gear_ratio * rel[j]
                                    / m.armature_resistance)
        d[1 + n_links + j, j] = 1.0 / m.armature_resistance
    for row, (name, (link, x)) in enumerate(gauges.items(), start=1 + 2 * n_links):
        if not (isinstance(link, int) and 1 <= link <= n_links) or not math.isfinite(x):
            raise ParameterError(f"strain gauge {name!r}: ({link!r}, {x!r}): expected "
                                 f"(link 1..{n_links}, x [m])")
        c[row, 0::2] = modes.strain(link, x)
    return ServoChainModel(a, b, c, d, tuple(f"v{j}" for j in range(1, n_links + 1)),
                           tuple(labels), modes)


@dataclass(frozen=True)
class ChainGainSweep:
    """The closed loop's oscillatory poles and the exact spring-hinged modes against one
    joint's servo gain (the other joints' gains held).

    Attributes
    ----------
    joint : int
        The joint whose gain is swept (1-based).
    kp : ndarray, shape (n_gains,)
        Its gains K_P [V/rad].
    frequency_hz, damping_ratio : ndarray, shape (n_gains, n_poles)
        |s| / 2 pi [Hz] and -Re s / |s| of each oscillatory closed-loop pole, by frequency.
    spring_hinged_hz : ndarray, shape (n_gains, n_poles)
        The exact modes with every joint a spring k = N_g K_m K_P / R_a (eq. A3), no
        servo damping [Hz].
    clamped_hz : ndarray, shape (n_poles,)
        The exact modes with every joint locked and the shoulder clamped [Hz].
    """

    joint: int
    kp: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    spring_hinged_hz: np.ndarray
    clamped_hz: np.ndarray

    def plot(self, ax=None) -> Axes:
        """Pole frequencies (dots, coloured by damping) and spring-hinged modes (lines)
        against K_P on a log axis; the clamped modes as dotted asymptotes.

        Returns
        -------
        matplotlib.axes.Axes
        """
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(6.4, 4.2)).subplots()
        for j in range(self.spring_hinged_hz.shape[1]):
            ax.plot(self.kp, self.spring_hinged_hz[:, j], color="0.5", lw=1,
                    label="exact, spring-hinged (eq. A3)" if j == 0 else None)
        for f in self.clamped_hz:
            ax.axhline(f, color="0.3", ls=":", lw=0.8)
        k = np.repeat(self.kp, self.frequency_hz.shape[1])
        dots = ax.scatter(k, self.frequency_hz.ravel(), c=self.damping_ratio.ravel(), s=12,
                          cmap="viridis", vmin=0.0, vmax=1.0, zorder=3,
                          label="closed-loop poles")
        ax.figure.colorbar(dots, ax=ax, label="damping ratio of the pole [-]")
        ax.set_xscale("log")
        ax.set_xlabel(f"servo gain K_P{self.joint} [V/rad]")
        ax.set_ylabel("natural frequency [Hz]")
        ax.set_ylim(0.0, 1.1 * float(np.max(self.clamped_hz)))
        ax.legend(loc="center left", fontsize="small")
        ax.set_title("clamped modes dotted")
        return ax


def chain_gain_sweep(params: ChainParameters, joint_angles: Sequence[float],
                     kp: Sequence[float], gains: Sequence[float], *, joint: int = 1,
                     n_poles: int = 3, n_modes: int = 10) -> ChainGainSweep:
    """Closed-loop poles and spring-hinged modes over ``gains`` of one joint's servo.

    Parameters
    ----------
    params : ChainParameters
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad].
    kp : sequence of N floats
        Every servo's gain [V/rad]; the ``joint`` one is replaced by each of ``gains``.
    gains : sequence of float
        The swept gains K_P [V/rad], each > 0.
    joint : int
        The swept joint (1 to N).
    n_poles : int
        Oscillatory poles (and exact modes) kept per gain.
    n_modes : int
        Free modes of the closed-loop model.

    Returns
    -------
    ChainGainSweep

    Examples
    --------
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> sweep = chain_gain_sweep(load_chain_parameters(), [0.0], [8.7, 43.9], [1.0, 10.0],
    ...                          n_poles=2, n_modes=6)
    >>> sweep.frequency_hz.shape
    (2, 2)
    """
    from flexarm.chain import chain_eigenfrequencies

    params.motor(joint)
    grid = np.asarray(gains, dtype=float).reshape(-1)
    if grid.size == 0 or not np.all(np.isfinite(grid)) or np.any(grid <= 0):
        raise ParameterError("gains: finite and > 0 [V/rad], at least one")
    base = [float(k) for k in kp]
    angles = np.asarray(joint_angles, dtype=float).reshape(1, -1)
    f = np.full((grid.size, n_poles), np.nan)
    z = np.full((grid.size, n_poles), np.nan)
    hinged = np.full((grid.size, n_poles), np.nan)
    from flexarm.chain import chain_modes

    free = chain_modes(params, angles[0], n_modes, joint_stiffness=[0.0] * params.n_links)
    for i, g in enumerate(grid):
        gains_i = list(base)
        gains_i[joint - 1] = float(g)
        model = servo_chain_model(params, angles[0], gains_i, n_modes=n_modes, modes=free)
        poles = np.linalg.eigvals(model.a)
        upper = poles[poles.imag > 1e-9 * np.max(np.abs(poles))]
        upper = upper[np.argsort(np.abs(upper))][:n_poles]
        f[i, :upper.size] = np.abs(upper) / (2 * math.pi)
        z[i, :upper.size] = -upper.real / np.abs(upper)
        stiff = [servo.servo_stiffness(params.motor(j + 1), k) for j, k in enumerate(gains_i)]
        hinged[i] = chain_eigenfrequencies(params, angles, n_poles,
                                           joint_stiffness=stiff).frequency_hz[0]
    clamped = chain_eigenfrequencies(params, angles, n_poles).frequency_hz[0]
    return ChainGainSweep(joint, grid, f, z, hinged, clamped)
