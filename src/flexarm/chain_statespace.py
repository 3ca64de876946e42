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

__all__ = ["ServoChainModel", "servo_chain_model"]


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
                      ) -> ServoChainModel:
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
    modes = chain_modes(params, joint_angles, n_modes, joint_stiffness=[0.0] * n_links)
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
