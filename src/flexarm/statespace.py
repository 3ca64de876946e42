"""State-space model of the arm with the shoulder servo in the loop (Appendix, eqs. A1-A2).

Three blocks, joined by :func:`control.interconnect` through named signals:

* the **structure** (:func:`structure_system`): the free-hub system modes of the arm, driven by
  the hub torque ``tau``; outputs ``hub_angle``, ``hub_rate``, ``tip_accel``,
  ``tip_displacement`` and ``tip_deflection``;
* the **motor** (:func:`motor_system`, eq. A1): ``tau = b v_a - c hub_rate``;
* the **proportional controller** (:func:`controller_system`, eq. A2 with injected noise):
  ``v_a = K_P (theta_d - hub_angle) + v_n``, continuous or sampled with a zero-order hold.

Together they make the servo a torsional spring k = b K_P (eq. A3) and a damper c on the
hub, and the injected voltage v_n a hub torque b v_n. :func:`closed_loop` builds the loop,
:func:`closed_loop_poles` sorts its poles into oscillatory and real ones.

References
----------
.. [1] J. Milford and S. Asokanthan, "Configuration dependent eigenfrequencies for a two-link
   flexible manipulator: experimental verification", Journal of Sound and Vibration 222(2),
   191-207, 1999. https://doi.org/10.1006/jsvi.1998.2020
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from flexarm import servo, validation
from flexarm._lazy import lazy_module
from flexarm.errors import ModelError, ParameterError
from flexarm.parameters import ArmParameters, Motor
from flexarm.poles import Poles, split_poles

if TYPE_CHECKING:  # annotations only
    import pandas as pd

control = lazy_module("control")  # imported on first use: start-up time (issue 14)

__all__ = [
    "STRUCTURE_OUTPUTS",
    "ModalModel",
    "PoleBranches",
    "Poles",
    "closed_loop",
    "closed_loop_poles",
    "continued_poles",
    "controller_system",
    "motor_system",
    "structure_system",
    "two_joint_structure",
    "two_servo_loop",
]

#: Output signals of :func:`structure_system`, in order.
STRUCTURE_OUTPUTS = ("hub_angle", "hub_rate", "tip_accel", "tip_displacement",
                     "tip_deflection")
#: Output signals of :func:`two_joint_structure`, in order.
TWO_JOINT_STRUCTURE_OUTPUTS = ("hub_angle", "elbow_angle", "hub_rate", "elbow_rate",
                               "tip_accel", "tip_displacement", "tip_deflection")
#: Output signals of :func:`two_servo_loop` (``closed_loop`` with kp = (K_P1, K_P2)), in order.
TWO_SERVO_OUTPUTS = ("tip_accel", "hub_angle", "elbow_angle", "i1", "i2")
#: Output signals of :func:`closed_loop`, in order.
CLOSED_LOOP_OUTPUTS = (*STRUCTURE_OUTPUTS, "v_a", "tau")


class ModalModel(Protocol):
    """What :func:`structure_system` needs of a set of modes: ``flexarm.modes.SystemModes``
    (exact) or ``flexarm.fem.FEModes`` (finite elements) both provide it.

    Every attribute is an array with one entry per mass-normalised mode.
    """

    omega: np.ndarray             #: natural frequency [rad/s]
    rigid_body: np.ndarray        #: True for a rigid-body (0 Hz) mode
    hub_rotation: np.ndarray      #: psi_0 of the mode [rad per unit modal coordinate]
    tip_displacement: np.ndarray  #: payload transverse displacement w_P [m per unit]
    tip_deflection: np.ndarray    #: w_P minus the rigid rotation psi_0 R [m per unit]


def _modal_arrays(modes: ModalModel) -> dict[str, np.ndarray]:
    names = ("omega", "rigid_body", "hub_rotation", "tip_displacement", "tip_deflection")
    arrays = {n: np.atleast_1d(np.asarray(getattr(modes, n))) for n in names}
    sizes = {a.shape for a in arrays.values()}
    if len(sizes) != 1 or arrays["omega"].ndim != 1 or arrays["omega"].size == 0:
        raise ModelError("modes: omega, rigid_body, hub_rotation, tip_displacement and "
                         f"tip_deflection must be 1-D of one length, got {sizes}")
    if not np.all(np.isfinite(arrays["omega"])) or np.any(arrays["omega"] < 0):
        raise ModelError("modes: omega must be finite and >= 0")
    return arrays


def structure_system(modes: ModalModel, *, damping_ratio: float | Sequence[float] = 0.0,
                     name: str = "arm") -> control.StateSpace:
    """The arm's modal model with the hub torque as input.

    Parameters
    ----------
    modes : SystemModes
        Mass-normalised system modes, e.g. ``flexarm.modes.system_modes(...,
        shoulder_stiffness=0.0)`` for the free hub that the servo then closes. Any number of
        modes.
    damping_ratio : float or sequence of float
        Structural modal damping ratio zeta of the flexible modes (one value for all or one
        per mode; ignored for rigid-body modes) [-].
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        States ``q<i>``, ``q<i>_dot`` (modal coordinate and rate, mode by mode, so that A is
        block diagonal); input ``tau`` [N m]; outputs ``hub_angle`` [rad], ``hub_rate``
        [rad/s], ``tip_accel`` [m/s^2], ``tip_displacement`` [m], ``tip_deflection`` [m].

    Notes
    -----
    The modal equations are q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = psi_0i tau.
    The hub angle is sum psi_0i q_i and the payload's absolute transverse acceleration is

        w_P'' = sum phi_Pi (-omega_i^2 q_i - 2 zeta_i omega_i q_i') + (sum phi_Pi psi_0i) tau,

    with phi_Pi the ``tip_displacement`` of mode i: the direct feedthrough
    D = sum phi_Pi psi_0i is what a truncated modal model of an accelerometer needs.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm import default_parameters, system_modes
    >>> from flexarm.statespace import closed_loop_poles, structure_system
    >>> modes = system_modes(default_parameters(), 0.0, 3, shoulder_stiffness=0.0)
    >>> arm = structure_system(modes, damping_ratio=0.01)
    >>> arm.nstates, arm.input_labels
    (6, ['tau'])
    >>> arm.output_labels
    ['hub_angle', 'hub_rate', 'tip_accel', 'tip_displacement', 'tip_deflection']

    Its poles are the flexible modes' (at the damping asked for) and the rigid mode's
    double pole at s = 0:

    >>> poles = closed_loop_poles(arm)
    >>> bool(np.allclose(poles.frequency_hz, modes.frequency_hz[1:])), poles.damping_ratio
    (True, array([0.01, 0.01]))
    >>> bool(np.allclose(poles.real_poles, 0.0))
    True
    """
    arr = _modal_arrays(modes)
    omega, psi0 = arr["omega"].astype(float), arr["hub_rotation"].astype(float)
    phi_p, delta = arr["tip_displacement"].astype(float), arr["tip_deflection"].astype(float)
    n = omega.size
    zeta = np.asarray(damping_ratio, dtype=float).ravel()
    if zeta.size not in (1, n):
        raise ParameterError(f"damping_ratio: expected one value or {n}, got {zeta.size}")
    zeta = np.broadcast_to(zeta, (n,)).copy()
    if not np.all(np.isfinite(zeta)) or np.any(zeta < 0):
        raise ParameterError(f"damping_ratio = {damping_ratio!r}: must be finite and >= 0")
    zeta[arr["rigid_body"].astype(bool)] = 0.0
    a = np.zeros((2 * n, 2 * n))
    b = np.zeros((2 * n, 1))
    c = np.zeros((len(STRUCTURE_OUTPUTS), 2 * n))
    for i in range(n):
        q, qd = 2 * i, 2 * i + 1
        a[q, qd] = 1.0
        a[qd, q] = -omega[i] ** 2
        a[qd, qd] = -2.0 * zeta[i] * omega[i]
        b[qd, 0] = psi0[i]
        c[0, q] = psi0[i]
        c[1, qd] = psi0[i]
        c[2, q], c[2, qd] = phi_p[i] * a[qd, q], phi_p[i] * a[qd, qd]
        c[3, q] = phi_p[i]
        c[4, q] = delta[i]
    d = np.zeros((len(STRUCTURE_OUTPUTS), 1))
    d[2, 0] = float(np.sum(phi_p * psi0))
    states = [s for i in range(1, n + 1) for s in (f"q{i}", f"q{i}_dot")]
    return control.ss(a, b, c, d, inputs=["tau"], outputs=list(STRUCTURE_OUTPUTS),
                      states=states, name=name)


def _static(gains: Sequence[float], inputs: Sequence[str], output: str, name: str,
            dt: float | None) -> control.StateSpace:
    d = np.asarray(gains, dtype=float).reshape(1, -1)
    return control.ss(np.zeros((0, 0)), np.zeros((0, d.shape[1])), np.zeros((1, 0)), d,
                      inputs=list(inputs), outputs=[output], name=name, dt=dt)


def motor_system(motor: Motor, *, name: str = "motor") -> control.StateSpace:
    """The geared DC motor as a static block: tau = b v_a - c hub_rate (eq. A1).

    Parameters
    ----------
    motor : Motor
        The shoulder motor (``params.motor1``).
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        No states; inputs ``v_a`` [V] and ``hub_rate`` [rad/s]; output ``tau`` [N m].

    Notes
    -----
    b = N_g K_m / R_a (:func:`flexarm.servo.torque_per_volt`) and c = N_g^2 (K_m K_b / R_a
    + c_v) (:func:`flexarm.servo.servo_damping`). The rotor-inertia term -I_m N_g^2 theta''
    of eq. (A1) is not here: it belongs to the hub inertia of the structure's modes.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm import default_parameters, servo
    >>> from flexarm.statespace import motor_system
    >>> motor = default_parameters().motor1
    >>> block = motor_system(motor)
    >>> block.nstates, block.input_labels, block.output_labels
    (0, ['v_a', 'hub_rate'], ['tau'])
    >>> expected = [servo.torque_per_volt(motor), -servo.servo_damping(motor)]
    >>> bool(np.allclose(block.D, [expected]))
    True
    """
    return _static([servo.torque_per_volt(motor), -servo.servo_damping(motor)],
                   ["v_a", "hub_rate"], "tau", name, None)


def controller_system(kp: float, *, dt: float | None = None,
                      name: str = "controller") -> control.StateSpace:
    """The proportional servo controller with injected noise (eq. A2).

    Parameters
    ----------
    kp : float
        Proportional gain K_P [V/rad], >= 0.
    dt : float, optional
        Sample time [s] of a sampled controller; None for continuous time.
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        No states; inputs ``theta_d`` [rad], ``hub_angle`` [rad], ``v_n`` [V]; output
        ``v_a`` = K_P (theta_d - hub_angle) + v_n [V].

    Examples
    --------
    >>> from flexarm.statespace import controller_system
    >>> controller = controller_system(8.7, dt=0.001)
    >>> controller.input_labels, controller.dt
    (['theta_d', 'hub_angle', 'v_n'], 0.001)
    >>> controller.D.tolist()
    [[8.7, -8.7, 1.0]]
    """
    validation.nonnegative("kp", kp, "V/rad")
    return _static([kp, -kp, 1.0], ["theta_d", "hub_angle", "v_n"], "v_a", name, dt)


def _default_modes(params: ArmParameters, theta2: float, n_modes: int,
                   elbow_stiffness: float) -> ModalModel:
    from flexarm.modes import system_modes  # imported here: modes is a separate layer

    return system_modes(params, theta2, n_modes, shoulder_stiffness=0.0,
                        elbow_stiffness=elbow_stiffness)


#: Bounds of a sampled servo's rate [Hz]. Why: below 1e-3 Hz (a sample every 17 minutes) the
#: zero-order hold of modes up to ~1 kHz is exp(A dt) of a matrix with entries ~1e7 and
#: overflows (5e-324 Hz gave LinAlgError); above 1e9 Hz dt = 1e-9 s makes exp(A dt) - I lose
#: every digit of the slow modes. A rate outside them is refused by name.
SERVO_RATE_BOUNDS_HZ = (1e-3, 1e9)


def _servo_rate(servo_rate_hz: float) -> float:
    rate = validation.positive("servo_rate_hz", servo_rate_hz, "Hz")
    lo, hi = SERVO_RATE_BOUNDS_HZ
    if not lo <= rate <= hi:
        raise ParameterError(
            f"servo_rate_hz = {rate!r}: must lie in [{lo:g}, {hi:g}] [Hz] (a sampled servo)")
    return rate


def closed_loop(params: ArmParameters, theta2: float, kp: float | tuple[float, float], *,
                n_modes: int = 5,
                damping_ratio: float | Sequence[float] = 0.0,
                servo_rate_hz: float | None = None, elbow_stiffness: float = math.inf,
                modes: ModalModel | None = None,
                name: str = "closed_loop") -> control.StateSpace:
    """The arm with the shoulder servo under proportional control (eqs. A1-A2).

    Parameters
    ----------
    params : ArmParameters
        Arm and motor parameters; the shoulder motor is ``params.motor1``.
    theta2 : float
        Elbow angle theta_2 [rad].
    kp : float or (float, float)
        Proportional gain K_P [V/rad] (eq. A2). A pair (K_P1, K_P2) closes both joint loops
        and returns the two-input model of :func:`two_servo_loop` (``elbow_stiffness`` is
        then not used; ``modes`` must be the free-free modes).
    n_modes : int
        Number of free-hub system modes kept, the rigid-body mode included.
    damping_ratio : float or sequence of float
        Structural modal damping of the flexible modes [-]; see :func:`structure_system`.
    servo_rate_hz : float, optional
        Sample rate of a sampled controller [Hz]: the motor and structure are then
        discretised with a zero-order hold (:func:`control.sample_system`) and the whole loop
        is discrete with dt = 1 / servo_rate_hz. None (default): continuous time.
    elbow_stiffness : float
        Elbow joint stiffness [N m/rad] passed to the modes; inf (default) locks the elbow.
    modes : SystemModes, optional
        Free-hub modes to use instead of ``flexarm.modes.system_modes(params, theta2,
        n_modes, shoulder_stiffness=0.0, elbow_stiffness=elbow_stiffness)``; then
        ``theta2``, ``n_modes`` and ``elbow_stiffness`` are not used.
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        Inputs ``theta_d`` [rad] and ``v_n`` [V]; outputs ``hub_angle`` [rad], ``hub_rate``
        [rad/s], ``tip_accel`` [m/s^2], ``tip_displacement`` [m], ``tip_deflection`` [m],
        ``v_a`` [V], ``tau`` [N m].

    Raises
    ------
    ParameterError
        A negative or non-finite gain, a servo rate outside ``SERVO_RATE_BOUNDS_HZ`` or a
        bad number of modes (the same error as :func:`flexarm.modes.system_modes`).

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> system = closed_loop(default_parameters(), 0.0, kp=8.7, n_modes=3)
    >>> system.input_labels
    ['theta_d', 'v_n']
    >>> system.nstates
    6
    """
    if isinstance(kp, (tuple, list, np.ndarray)):
        return two_servo_loop(params, theta2, kp, n_modes=n_modes,
                              damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz,
                              modes=modes, name=name)
    validation.nonnegative("kp", kp, "V/rad")
    dt = None if servo_rate_hz is None else 1.0 / _servo_rate(servo_rate_hz)
    if modes is None:
        theta2 = validation.finite("theta2", theta2, "rad")
        modes = _default_modes(params, theta2, validation.count("n_modes", n_modes),
                               elbow_stiffness)
    structure = structure_system(modes, damping_ratio=damping_ratio, name="arm")
    motor = motor_system(params.motor1)
    inputs = ["theta_d", "v_n"]
    outputs = list(CLOSED_LOOP_OUTPUTS)
    if dt is None:
        controller = controller_system(kp)
        return control.interconnect([structure, motor, controller], inplist=inputs,
                                    outlist=outputs, inputs=inputs, outputs=outputs,
                                    name=name)
    plant_outputs = [*STRUCTURE_OUTPUTS, "tau"]
    plant = control.interconnect([structure, motor], inplist=["v_a"], outlist=plant_outputs,
                                 inputs=["v_a"], outputs=plant_outputs, name="plant")
    plant_d = control.sample_system(plant, dt, method="zoh", name="plant_d")
    controller = controller_system(kp, dt=dt)
    return control.interconnect([plant_d, controller], inplist=inputs, outlist=outputs,
                                inputs=inputs, outputs=outputs, name=name, dt=dt)


def closed_loop_poles(sys: control.StateSpace, *, real_tol: float = 1e-9) -> Poles:
    """Poles of ``sys`` split into oscillatory pairs (sorted by frequency) and real poles.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous or discrete system (e.g. from :func:`closed_loop`).
    real_tol : float
        A pole s counts as real when |Im s| <= real_tol |s| [-].

    Returns
    -------
    Poles
        For a discrete system the poles z are mapped to s = ln(z) / dt first. Ordering as in
        :mod:`flexarm.poles` (real poles by ascending magnitude).

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> poles = closed_loop_poles(closed_loop(default_parameters(), 0.0, kp=8.7, n_modes=3))
    >>> poles.frequency_hz.round(3), poles.damping_ratio.round(4)
    (array([0.174, 0.919]), array([0.0121, 0.014 ]))
    """
    p = np.linalg.eigvals(np.asarray(sys.A, dtype=float)) if sys.nstates else np.zeros(0)
    dt = None
    if sys.isdtime(strict=True):
        dt = float(sys.dt)
        with np.errstate(divide="ignore"):
            p = np.log(p.astype(complex)) / dt
    return split_poles(p, real_tol=real_tol, dt=dt)


# ---------------------------------------------------------------------------------------------
# Both joints servo-driven (docs/model.md, "Both joints servo-driven")
# ---------------------------------------------------------------------------------------------

def two_joint_structure(modes: ModalModel, *, damping_ratio: float | Sequence[float] = 0.0,
                        name: str = "arm") -> control.StateSpace:
    """The arm's modal model driven by both joint torques.

    Parameters
    ----------
    modes : SystemModes or FEModes
        Mass-normalised modes with both joints free, e.g.
        ``flexarm.modes.system_modes(..., shoulder_stiffness=0.0, elbow_stiffness=0.0)``;
        they must have ``elbow_relative_rotation`` (psi2 - psi1 of each mode).
    damping_ratio : float or sequence of float
        Structural modal damping of the flexible modes [-] (rigid-body modes get none).
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        Inputs ``tau1`` (shoulder gearbox torque on psi0) and ``tau2`` (elbow gearbox torque on
        psi2 - psi1) [N m]; outputs :data:`TWO_JOINT_STRUCTURE_OUTPUTS`: ``hub_angle`` psi0
        and ``elbow_angle`` psi2 - psi1 [rad] (the two encoders), their rates [rad/s],
        ``tip_accel`` [m/s^2], ``tip_displacement`` and ``tip_deflection`` [m].

    Notes
    -----
    q_i'' + 2 zeta_i omega_i q_i' + omega_i^2 q_i = psi_0i tau1 + r_i tau2, with r_i the
    mode's ``elbow_relative_rotation``: tau2's virtual work is tau2 (delta psi2 - delta psi1).
    The accelerometer's feedthrough is sum phi_Pi psi_0i for tau1 and sum phi_Pi r_i for tau2.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.modes import system_modes
    >>> modes = system_modes(default_parameters(), 0.0, 3, shoulder_stiffness=0.0,
    ...                      elbow_stiffness=0.0)
    >>> two_joint_structure(modes).input_labels
    ['tau1', 'tau2']
    """
    arr = _modal_arrays(modes)
    rel = np.atleast_1d(np.asarray(getattr(modes, "elbow_relative_rotation", np.nan), float))
    if rel.shape != arr["omega"].shape or not np.all(np.isfinite(rel)):
        raise ModelError("modes: elbow_relative_rotation must be finite, one per mode (the "
                         "modes of a two-link arm)")
    one = structure_system(modes, damping_ratio=damping_ratio, name=name)
    a = np.asarray(one.A, dtype=float)
    n = arr["omega"].size
    b = np.zeros((2 * n, 2))
    b[:, 0] = np.asarray(one.B, dtype=float)[:, 0]
    b[1::2, 1] = rel
    c_one = np.asarray(one.C, dtype=float)
    c = np.zeros((len(TWO_JOINT_STRUCTURE_OUTPUTS), 2 * n))
    c[0], c[2] = c_one[0], c_one[1]
    c[1, 0::2], c[3, 1::2] = rel, rel
    c[4:] = c_one[2:]
    d = np.zeros((len(TWO_JOINT_STRUCTURE_OUTPUTS), 2))
    phi_p = arr["tip_displacement"].astype(float)
    d[4] = [np.sum(phi_p * arr["hub_rotation"]), np.sum(phi_p * rel)]
    return control.ss(a, b, c, d, inputs=["tau1", "tau2"],
                      outputs=list(TWO_JOINT_STRUCTURE_OUTPUTS), states=one.state_labels,
                      name=name)


#: Structure outputs the two-servo loop does not report (the closed loop's outputs are the
#: rig's sensors: accelerometer, encoders, current sensors).
_UNUSED = ("tip_displacement", "tip_deflection")


def _joint_motor(motor: Motor, joint: int) -> control.StateSpace:
    """Motor ``joint`` (eq. A1, no inductance): tau and armature current from v_a and rate.

    tau = b v_a - c rate and i = (v_a - K_b N_g rate) / R_a, with b and c of
    :func:`motor_system`.
    """
    rate = "hub_rate" if joint == 1 else "elbow_rate"
    gain = np.array([[servo.torque_per_volt(motor), -servo.servo_damping(motor)],
                     [1.0 / motor.armature_resistance,
                      -motor.back_emf_constant * motor.gear_ratio / motor.armature_resistance]])
    return control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), gain,
                      inputs=[f"v_a{joint}", rate], outputs=[f"tau{joint}", f"i{joint}"],
                      name=f"motor{joint}")


def _joint_controller(kp: float, joint: int, dt: float | None) -> control.StateSpace:
    """v_a = -K_P angle + v (set point zero, eq. A2 with the excitation voltage v)."""
    angle = "hub_angle" if joint == 1 else "elbow_angle"
    return _static([-kp, 1.0], [angle, f"v{joint}"], f"v_a{joint}", f"controller{joint}", dt)


def two_servo_loop(params: ArmParameters, theta2: float, kp: Sequence[float], *,
                   n_modes: int = 5, damping_ratio: float | Sequence[float] = 0.0,
                   servo_rate_hz: float | None = None, modes: ModalModel | None = None,
                   name: str = "closed_loop") -> control.StateSpace:
    """The arm as built: both joints driven by DC servos under proportional control.

    Parameters
    ----------
    params : ArmParameters
        Arm and motors: ``params.motor1`` drives the shoulder, ``params.motor2`` the elbow.
    theta2 : float
        Elbow angle theta_2 [rad] of the configuration.
    kp : (float, float)
        (K_P1, K_P2) [V/rad] (eq. A2). K_P2 = inf locks the elbow: the elbow loop is then
        dropped and the result is the single-servo loop of :func:`closed_loop` with inputs
        and outputs renamed (no ``i2``: ``v2`` is kept and drives nothing).
    n_modes : int
        Free-free system modes kept (both rigid-body modes included).
    damping_ratio : float or sequence of float
        Structural modal damping of the flexible modes [-].
    servo_rate_hz : float, optional
        Both controllers sampled at this rate with a zero-order hold (as in
        :func:`closed_loop`); None: continuous time.
    modes : SystemModes or FEModes, optional
        Modes with both joints free to use instead of the exact ones.
    name : str
        System name.

    Returns
    -------
    control.StateSpace
        Inputs ``v1``, ``v2`` (excitation voltages added to each controller's output) [V];
        outputs :data:`TWO_SERVO_OUTPUTS`: ``tip_accel`` [m/s^2], ``hub_angle`` and
        ``elbow_angle`` (psi0 and psi2 - psi1) [rad], ``i1``, ``i2`` (armature currents) [A].

    Notes
    -----
    Each loop is a spring k_l = N_gl K_ml K_Pl / R_al and a damper
    c_l = N_gl^2 (K_ml K_bl / R_al + c_vl) on its joint's angle (eq. A3), the elbow's on the
    relative rotation psi2 - psi1 since its stator rides on link 1's tip body.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> system = two_servo_loop(default_parameters(), 0.0, (8.7, 43.9), n_modes=4)
    >>> system.input_labels, system.output_labels
    (['v1', 'v2'], ['tip_accel', 'hub_angle', 'elbow_angle', 'i1', 'i2'])
    """
    gains = np.asarray(kp, dtype=float).ravel()
    if gains.size != 2:
        raise ParameterError(f"kp = {kp!r}: give one gain or a pair (K_P1, K_P2) [V/rad]")
    kp1 = validation.nonnegative("kp[0]", float(gains[0]), "V/rad")
    kp2 = validation.nonnegative("kp[1]", float(gains[1]), "V/rad", allow_inf=True)
    dt = None if servo_rate_hz is None else 1.0 / _servo_rate(servo_rate_hz)
    inputs = ["v1", "v2"]
    if math.isinf(kp2):
        return _locked_elbow_loop(params, theta2, kp1, n_modes, damping_ratio, servo_rate_hz,
                                  modes, name)
    if modes is None:
        from flexarm.modes import system_modes  # a separate layer

        theta2 = validation.finite("theta2", theta2, "rad")
        modes = system_modes(params, theta2, validation.count("n_modes", n_modes),
                             shoulder_stiffness=0.0, elbow_stiffness=0.0)
    if np.asarray(modes.omega).size < 2:
        raise ParameterError(f"n_modes = {np.asarray(modes.omega).size}: the two-servo loop "
                             "needs both rigid-body modes of the free-free arm (n_modes >= 2)")
    _check_conditioning(modes, (servo.servo_stiffness(params.motor1, kp1),
                                servo.servo_stiffness(params.motor2, kp2)))
    structure = two_joint_structure(modes, damping_ratio=damping_ratio)
    motors = [_joint_motor(params.motor1, 1), _joint_motor(params.motor2, 2)]
    outputs = list(TWO_SERVO_OUTPUTS)
    controllers = [_joint_controller(kp1, 1, dt), _joint_controller(kp2, 2, dt)]
    if dt is None:
        return control.interconnect([structure, *motors, *controllers], inplist=inputs,
                                    outlist=outputs, inputs=inputs, outputs=outputs,
                                    ignore_outputs=list(_UNUSED), name=name)
    plant_in = ["v_a1", "v_a2"]
    plant_out = ["tip_accel", "hub_angle", "elbow_angle", "i1", "i2"]
    plant = control.interconnect([structure, *motors], inplist=plant_in, outlist=plant_out,
                                 inputs=plant_in, outputs=plant_out,
                                 ignore_outputs=list(_UNUSED), name="plant")
    plant_d = control.sample_system(plant, dt, method="zoh", name="plant_d")
    return control.interconnect([plant_d, *controllers], inplist=inputs, outlist=outputs,
                                inputs=inputs, outputs=outputs, name=name, dt=dt)


#: Largest ratio of a joint spring's modal stiffness k r_i^2 to the highest kept omega_i^2.
#: Why: beyond it the state matrix spans more than 12 decades and the eigenvalues keep fewer
#: than 4 digits (K_P2 = 1e300 V/rad gave poles at 1e142 rad/s with positive real parts).
MAX_JOINT_STIFFNESS_RATIO = 1e12


def _check_conditioning(modes: ModalModel, stiffness: tuple[float, float]) -> None:
    omega = np.asarray(modes.omega, dtype=float)
    scale = max(float(np.max(omega)) ** 2, 1e-300)
    rows = (np.asarray(modes.hub_rotation, float),
            np.asarray(modes.elbow_relative_rotation, float))
    for joint, (k, r) in enumerate(zip(stiffness, rows, strict=True), start=1):
        ratio = k * float(np.max(r**2)) / scale
        if ratio > MAX_JOINT_STIFFNESS_RATIO:
            raise ModelError(
                f"kp[{joint - 1}]: joint {joint}'s servo stiffness {k:.3g} N m/rad is "
                f"{ratio:.2g} times the highest kept mode's (more than "
                f"{MAX_JOINT_STIFFNESS_RATIO:g}): the poles would be round-off; "
                + ("lock the elbow with kp = (K_P1, inf)" if joint == 2 else "lower K_P1"))


def _locked_elbow_loop(params: ArmParameters, theta2: float, kp1: float, n_modes: int,
                       damping_ratio: float | Sequence[float], servo_rate_hz: float | None,
                       modes: ModalModel | None, name: str) -> control.StateSpace:
    """K_P2 = inf: the single-servo loop with the two-servo signal names."""
    single = closed_loop(params, theta2, kp1, n_modes=n_modes, damping_ratio=damping_ratio,
                         servo_rate_hz=servo_rate_hz, modes=modes, name="single")
    dt = single.dt if single.isdtime(strict=True) else None
    motor = params.motor1
    # i1 = (v_a - K_b N_g hub_rate) / R_a from the single loop's v_a and hub_rate
    current = _static([1.0 / motor.armature_resistance,
                       -motor.back_emf_constant * motor.gear_ratio / motor.armature_resistance],
                      ["v_a", "hub_rate"], "i1", "current1", dt)
    rename = _static([1.0, 0.0], ["v1", "v2"], "v_n", "inputs", dt)
    outputs = ["tip_accel", "hub_angle", "i1"]
    return control.interconnect([rename, single, current], inplist=["v1", "v2"],
                                outlist=outputs, inputs=["v1", "v2"], outputs=outputs,
                                ignore_inputs=["theta_d"],
                                ignore_outputs=["tip_displacement",
                                                "tip_deflection", "tau"],
                                name=name, dt=dt)


# ---------------------------------------------------------------------------------------------
# Which mode a closed-loop pole continues
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class PoleBranches:
    """The closed-loop poles followed along the servo damping, one branch per mode.

    Under proportional control each servo is a spring k and a damper c on its joint (eq.
    A3). With c = 0 the loop's poles are the undamped spring-hinged modes of its modal model;
    as c grows from 0 to the servo's value each of them moves to one closed-loop pole, and as
    c grows on to infinity the joint is held and the pole ends at a clamped mode, or on the
    real axis (the branch of the joint's own spring mode, overdamped). Row j is the branch
    that starts at the j-th spring-hinged mode.

    Attributes
    ----------
    undamped_hz : ndarray, shape (n,)
        Frequency of each branch at c = 0: the modal model's spring-hinged modes [Hz].
    pole : ndarray of complex, shape (n,)
        The branch's closed-loop pole at the servo's damping, upper half plane [rad/s]; real
        (imaginary part 0) when that mode is overdamped.
    clamped_hz : ndarray, shape (n,)
        Frequency at which the branch ends as c goes to infinity (the modal model with the
        joint held) [Hz]; NaN when it ends on the real axis.
    """

    undamped_hz: np.ndarray
    pole: np.ndarray
    clamped_hz: np.ndarray

    def to_dataframe(self) -> pd.DataFrame:  # pandas imported here only
        """One row per branch: ``mode``, ``undamped_hz``, ``frequency_hz``,
        ``damping_ratio`` (NaN when overdamped), ``clamped_hz``.

        Examples
        --------
        >>> import numpy as np
        >>> b = PoleBranches(np.array([1.0]), np.array([-0.1 + 6.0j]), np.array([1.1]))
        >>> b.to_dataframe().columns.tolist()
        ['mode', 'undamped_hz', 'frequency_hz', 'damping_ratio', 'clamped_hz']
        """
        import pandas as pd

        return pd.DataFrame({"mode": np.arange(1, self.undamped_hz.size + 1),
                             "undamped_hz": self.undamped_hz,
                             "frequency_hz": self.frequency_hz,
                             "damping_ratio": self.damping_ratio,
                             "clamped_hz": self.clamped_hz})

    @property
    def oscillatory(self) -> np.ndarray:
        """Whether each branch's pole at the servo's damping is oscillatory."""
        return np.abs(self.pole.imag) > _REAL_TOL * np.abs(self.pole)

    @property
    def frequency_hz(self) -> np.ndarray:
        """Natural frequency |s| / (2 pi) of each branch's pole [Hz] (NaN when real)."""
        return np.where(self.oscillatory, np.abs(self.pole) / (2 * np.pi), np.nan)

    @property
    def damping_ratio(self) -> np.ndarray:
        """Damping ratio -Re s / |s| of each branch's pole [-] (NaN when real)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.oscillatory, -self.pole.real / np.abs(self.pole), np.nan)


#: |Im s| <= this times |s|: a real pole (as closed_loop_poles' default real_tol).
_REAL_TOL = 1e-9
#: Damping scale factors of the continuation: 0, then 1e-3 .. 1 (the servo's damping), then
#: on to 1e4 (the joint held); steps a factor 10**0.2 apart, small enough that no two poles
#: trade places between steps on the Table 2 arm (checked by the continuity of each branch).
_SCALES_UP = np.concatenate([[0.0], np.logspace(-3, 0, 16)])
_SCALES_ON = np.logspace(0, 4, 21)[1:]


def _damping_scaled(params: ArmParameters, scale: float, two: bool) -> ArmParameters:
    import dataclasses

    def scaled(motor: Motor) -> Motor:
        return dataclasses.replace(motor, back_emf_constant=motor.back_emf_constant * scale,
                                   viscous_friction=motor.viscous_friction * scale)

    return dataclasses.replace(params, motor1=scaled(params.motor1),
                               **({"motor2": scaled(params.motor2)} if two else {}))


def _continuous_poles(sys: control.StateSpace) -> np.ndarray:
    p = np.linalg.eigvals(np.asarray(sys.A, dtype=float)).astype(complex)
    if sys.isdtime(strict=True):
        with np.errstate(divide="ignore"):
            p = np.log(p) / float(sys.dt)
    return p


def _follow(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """``current`` reordered so that entry i is the pole nearest to ``previous[i]`` (an
    assignment over all pairs, so that no two branches take the same pole)."""
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(previous[:, None] - current[None, :])
    cost[~np.isfinite(cost)] = 1e300
    _, column = linear_sum_assignment(cost)
    return current[column]


def continued_poles(params: ArmParameters, theta2: float, kp: float | tuple[float, float], *,
                    n_modes: int = 5, damping_ratio: float | Sequence[float] = 0.0,
                    servo_rate_hz: float | None = None) -> PoleBranches:
    """Each closed-loop pole with the mode it continues: the root locus over the servo damping.

    The servo dampers (back-EMF and viscous friction, c = N_g^2 (K_m K_b / R_a + c_v)) are
    scaled from 0 through their value (the closed loop of :func:`closed_loop`) to 1e4 times
    it, and every pole is followed from step to step (nearest, each pole once). See
    :class:`PoleBranches`.

    Parameters
    ----------
    params, theta2, kp, n_modes, damping_ratio, servo_rate_hz
        As in :func:`closed_loop` (a pair ``kp`` scales both joints' dampers).

    Returns
    -------
    PoleBranches
        One branch per spring-hinged mode of the modal model, in order of frequency.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> b = continued_poles(default_parameters(), 0.0, 8.7, n_modes=5)
    >>> b.undamped_hz.round(3)          # spring-hinged modes of the 5-mode model
    array([0.173, 0.894, 3.528, 4.684, 8.933])
    >>> b.frequency_hz.round(3)         # the hub's 3.5 Hz spring mode is overdamped
    array([0.173, 0.919,   nan, 4.506, 8.902])
    >>> b.clamped_hz.round(3)           # where each branch ends with the hub held
    array([0.179, 0.925,   nan, 4.505, 8.899])
    """
    two = isinstance(kp, (tuple, list, np.ndarray))
    if two:
        from flexarm.modes import system_modes

        theta2 = validation.finite("theta2", theta2, "rad")
        modes = system_modes(params, theta2, validation.count("n_modes", n_modes),
                             shoulder_stiffness=0.0, elbow_stiffness=0.0)
    else:
        theta2 = validation.finite("theta2", theta2, "rad")
        modes = _default_modes(params, theta2, validation.count("n_modes", n_modes), math.inf)

    def loop_at(scale: float) -> control.StateSpace:
        return closed_loop(_damping_scaled(params, scale, two), theta2, kp, modes=modes,
                           damping_ratio=damping_ratio, servo_rate_hz=servo_rate_hz)

    if servo_rate_hz is None:
        # the continuous loop's state matrix is affine in the dampers (each adds -c times
        # its joint rate to its joint torque): two builds, then A(s) = A0 + s (A1 - A0)
        a0 = np.asarray(loop_at(0.0).A, dtype=float)
        slope = np.asarray(loop_at(1.0).A, dtype=float) - a0

        def poles_at(scale: float) -> np.ndarray:
            return np.linalg.eigvals(a0 + scale * slope).astype(complex)
    else:
        def poles_at(scale: float) -> np.ndarray:
            return _continuous_poles(loop_at(scale))

    track = poles_at(0.0)
    upper = np.flatnonzero(track.imag > _REAL_TOL * np.abs(track))
    upper = upper[np.argsort(np.abs(track[upper]))]
    undamped_hz = np.abs(track[upper]) / (2 * np.pi)
    for scale in _SCALES_UP[1:]:
        track = _follow(track, poles_at(scale))
    at_servo = track[upper].copy()
    for scale in _SCALES_ON:
        track = _follow(track, poles_at(scale))
    end = track[upper]
    held = np.abs(end.imag) > _REAL_TOL * np.abs(end)
    clamped_hz = np.where(held, np.abs(end) / (2 * np.pi), np.nan)
    return PoleBranches(undamped_hz=undamped_hz, pole=at_servo, clamped_hz=clamped_hz)
