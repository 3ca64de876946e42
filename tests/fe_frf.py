"""An independent frequency response of the arm with the shoulder servo, from the FE model.

The finite-element model of :mod:`flexarm.fem` (Hermite beams, consistent mass; it shares no
code with the exact modes or the state-space model) with the servo of eqs. A1-A3 closed on
its hub rotation: a torsional spring k = N_g K_m K_P / R_a, a damper
c = N_g^2 (K_m K_b / R_a + c_v), and the injected voltage v_n as the hub torque
(N_g K_m / R_a) v_n. The motor constants are read from the parameters here, not from
flexarm.servo. Solving (K + k h h^T - w^2 M + j w c h h^T) q = b h v_n at each frequency gives
the absolute transverse acceleration -w^2 r q of any point r of the mesh per volt.
"""

from __future__ import annotations

import numpy as np

from flexarm.fem import fe_matrices


def fe_accelerance(params, theta2: float, kp: float, frequency_hz, points) -> np.ndarray:
    """FE FRF [(m/s^2)/V] from v_n to each point, shape (len(points), len(frequency_hz)).

    ``points`` are ("tip",) for the payload or (link, node) for a node of the default mesh
    (48 elements per link: node 24 is mid-link, node 48 the beam's end).
    """
    fe = fe_matrices(params, theta2, shoulder_stiffness=0.0)
    motor = params.motor1
    b = motor.gear_ratio * motor.torque_constant / motor.armature_resistance
    k = b * kp
    c = motor.gear_ratio**2 * (motor.torque_constant * motor.back_emf_constant
                               / motor.armature_resistance + motor.viscous_friction)
    h = fe.hub_rotation_row
    rows = np.array([fe.tip_displacement_row if p == ("tip",)
                     else fe.deflection_rows[p[0] - 1][p[1]] for p in points])
    stiffness = fe.stiffness + k * np.outer(h, h)
    damping = c * np.outer(h, h)
    out = np.empty((len(points), len(frequency_hz)), dtype=complex)
    for j, f in enumerate(np.asarray(frequency_hz, dtype=float)):
        w = 2 * np.pi * f
        q = np.linalg.solve(stiffness - w**2 * fe.mass + 1j * w * damping, b * h)
        out[:, j] = -(w**2) * (rows @ q)
    return out


def fe_hub_plant(params, theta2: float, frequency_hz) -> np.ndarray:
    """FE FRF of the hub angle per volt of armature voltage with the servo loop open (no
    K_P spring; the motor's back-EMF and friction damper stay): P(j w) [rad/V]."""
    fe = fe_matrices(params, theta2, shoulder_stiffness=0.0)
    motor = params.motor1
    b = motor.gear_ratio * motor.torque_constant / motor.armature_resistance
    c = motor.gear_ratio**2 * (motor.torque_constant * motor.back_emf_constant
                               / motor.armature_resistance + motor.viscous_friction)
    h = fe.hub_rotation_row
    out = np.empty(len(frequency_hz), dtype=complex)
    for j, f in enumerate(np.asarray(frequency_hz, dtype=float)):
        w = 2 * np.pi * f
        q = np.linalg.solve(fe.stiffness - w**2 * fe.mass + 1j * w * c * np.outer(h, h), b * h)
        out[j] = h @ q
    return out
