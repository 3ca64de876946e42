"""The DC servo under proportional control as a joint spring and damper (Appendix, A1-A4).

Under v_a = K_P (theta_d - theta) + v_n, eq. (A1) gives at the gearbox output

    tau = -k theta - c theta_dot - I_m N_g^2 theta_ddot + b v_n

with the servo stiffness k = N_g K_m K_P / R_a (A3), the damping
c = N_g^2 (K_m K_b / R_a + c_v), and the voltage-to-torque gain b = N_g K_m / R_a.

References
----------
.. [1] Milford & Asokanthan (1999), Appendix, eqs. (A1)-(A4).
"""

from __future__ import annotations

from flexarm import validation
from flexarm.errors import ParameterError
from flexarm.parameters import ArmParameters, Motor

__all__ = [
    "gain_for_xi",
    "reflected_inertia",
    "servo_damping",
    "servo_stiffness",
    "torque_per_volt",
    "xi_for_stiffness",
]


def torque_per_volt(motor: Motor) -> float:
    """b = N_g K_m / R_a, joint torque per armature volt [N m/V] (eq. A1).

    Parameters
    ----------
    motor : Motor
        The servo motor (``params.motor1`` for the shoulder).

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> round(torque_per_volt(default_parameters().motor1), 4)
    1.1037
    """
    return motor.gear_ratio * motor.torque_constant / motor.armature_resistance


def servo_stiffness(motor: Motor, kp: float) -> float:
    """k = N_g K_m K_P / R_a, the servo's joint stiffness [N m/rad] (eq. A3).

    Parameters
    ----------
    motor : Motor
    kp : float
        Proportional gain K_P [V/rad].

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> round(servo_stiffness(default_parameters().motor1, 8.7), 4)
    9.6022
    """
    return torque_per_volt(motor) * validation.nonnegative("kp", kp, "V/rad")


def servo_damping(motor: Motor) -> float:
    """c = N_g^2 (K_m K_b / R_a + c_v), back-EMF plus friction damping [N m s/rad] (eq. A1).

    Parameters
    ----------
    motor : Motor

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> round(servo_damping(default_parameters().motor1), 4)
    3.3496
    """
    return motor.gear_ratio**2 * (
        motor.torque_constant * motor.back_emf_constant / motor.armature_resistance
        + motor.viscous_friction)


def reflected_inertia(motor: Motor) -> float:
    """I_m N_g^2, the rotor inertia seen at the joint [kg m^2] (eq. A1).

    Parameters
    ----------
    motor : Motor

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> reflected_inertia(default_parameters().motor1)
    0.0
    """
    return motor.rotor_inertia * motor.gear_ratio**2


def gain_for_xi(params: ArmParameters, joint: int, xi: float,
                length: float | None = None) -> float:
    """K_P that gives the stiffness ratio xi = k L / EI_l (eq. A4) [V/rad].

    Parameters
    ----------
    params : ArmParameters
    joint : {1, 2}
        1 for the shoulder servo (EI_1), 2 for the elbow servo (EI_2).
    xi : float
        Dimensionless joint stiffness xi_l of Table 1.
    length : float, optional
        The reference length L of Table 1 [m]; the default is L = L1 + L2 as in Table 1.
        The Appendix's numbers may have used another (see docs/servo.md).

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> params = default_parameters()
    >>> xi = xi_for_stiffness(params, 1, servo_stiffness(params.motor1, 8.7))
    >>> round(gain_for_xi(params, 1, xi), 6)  # the inverse of xi_for_stiffness
    8.7
    """
    big_l = _reference_length(params, length)
    stiffness = validation.nonnegative("xi", xi) * _link(params, joint).flexural_rigidity / big_l
    return stiffness / torque_per_volt(params.motor(joint))


def xi_for_stiffness(params: ArmParameters, joint: int, stiffness: float,
                     length: float | None = None) -> float:
    """xi_l = k L / EI_l for a joint stiffness k [N m/rad] (Table 1).

    Parameters
    ----------
    params : ArmParameters
    joint : {1, 2}
        1 for the shoulder (EI_1), 2 for the elbow (EI_2).
    stiffness : float
        Joint stiffness k [N m/rad].
    length : float, optional
        Reference length L [m]; default L = L1 + L2.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> params = default_parameters()
    >>> round(xi_for_stiffness(params, 1, servo_stiffness(params.motor1, 8.7)), 2)
    49.19
    """
    big_l = _reference_length(params, length)
    k = validation.nonnegative("stiffness", stiffness, "N m/rad", allow_inf=True)
    return k * big_l / _link(params, joint).flexural_rigidity


def _reference_length(params: ArmParameters, length: float | None) -> float:
    return params.total_length if length is None else validation.positive("length", length,
                                                                          "m")


def _link(params: ArmParameters, joint: int):  # -> Link
    if isinstance(joint, bool) or joint not in (1, 2):
        raise ParameterError(f"joint = {joint!r}: must be 1 (shoulder) or 2 (elbow)")
    return params.link(joint)
