"""The arm model's mode shapes at sensor positions, to set beside the identified ones.

:func:`model_shapes_at` gives the closed-loop model's oscillatory poles and their shapes at
the sensor positions of a test, as a :class:`~flexarm.identify.shapes.ModeShapes` like the one
:func:`flexarm.identify.fit_mode_shapes` fits to an FRF matrix, so that the two compare with
:func:`flexarm.identify.shapes.mac`. :func:`flexarm.sensors.shape_matrix` holds the shape values at
the sensors and :func:`flexarm.sensors.accelerometer_rows` the output rows of accelerometers
on a continuous closed loop.

Notes
-----
For an accelerometer at position x of link l the measured quantity is the absolute transverse
acceleration :math:`\\ddot w_l(x) = \\sum_i \\phi_{l,i}(x) \\ddot q_i`, with
:math:`\\phi_{l,i}` the shape of system mode i (:meth:`flexarm.modes.SystemModes.shape`) and
:math:`q_i` its modal coordinate. The servo couples the modal coordinates, so the shapes seen
in a closed-loop test are those of the closed loop's eigenvectors v_k:
:math:`\\Phi v_k^{(q)}`, with :math:`\\Phi_{si} = \\phi_{l_s,i}(x_s)`. A residue of mode k is
:math:`\\lambda_k^2 (\\Phi v_k^{(q)}) (w_k^T B)`: its column over the outputs is that shape
times one complex number, so the MAC compares them directly.

References
----------
.. [1] R. J. Allemang, "The modal assurance criterion - twenty years of use and abuse",
   Sound and Vibration 37(8), 14-23, 2003.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.identify.shapes import ModeShapes
from flexarm.modes import system_modes
from flexarm.parameters import ArmParameters
from flexarm.sensors import shape_matrix
from flexarm.statespace import closed_loop

control = lazy_module("control")

__all__ = ["model_shapes_at"]


def model_shapes_at(params: ArmParameters, theta2: float,
                    positions: Sequence[tuple[int, float]], *,
                    kp: float | tuple[float, float], n_modes: int = 5,
                    damping_ratio: float | Sequence[float] = 0.0) -> ModeShapes:
    """The closed loop's oscillatory modes and their shapes at sensor positions.

    Parameters
    ----------
    params : ArmParameters
        Arm and motors.
    theta2 : float
        Elbow angle [rad].
    positions : sequence of (int, float)
        Sensor positions (link, x [m]) as in :func:`shape_matrix` (points on the tip bodies
        included); the quantity is the absolute transverse displacement across the link's
        undeformed axis (or acceleration: the same shape), rigid rotations included.
    kp : float or (float, float)
        K_P [V/rad] of the shoulder servo (elbow locked), or (K_P1, K_P2) for both servos.
    n_modes : int, optional
        System modes kept (free hub; and free elbow with two servos).
    damping_ratio : float or sequence of float, optional
        Structural modal damping of the flexible modes [-].

    Returns
    -------
    ModeShapes
        Oscillatory closed-loop poles by frequency, shapes ``Phi v_k`` (see the module notes).

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> shapes = model_shapes_at(default_parameters(), 0.0, [(1, 0.5), (2, 0.54)], kp=8.7,
    ...                          n_modes=3)
    >>> shapes.frequency_hz.round(3), shapes.mode_shape.shape
    (array([0.174, 0.919]), (2, 2))
    """
    two = isinstance(kp, (tuple, list, np.ndarray))
    modes = system_modes(params, theta2, n_modes, shoulder_stiffness=0.0,
                         elbow_stiffness=0.0 if two else math.inf)
    system = closed_loop(params, theta2, kp, damping_ratio=damping_ratio, modes=modes)
    a = np.asarray(system.A, float)
    labels = list(system.state_labels)
    n = int(np.asarray(modes.omega).size)
    disp = [next(k for k, name in enumerate(labels) if name.endswith(f"q{i}"))
            for i in range(1, n + 1)]
    lam, vec = np.linalg.eig(a)
    osc = np.flatnonzero(lam.imag > 1e-9 * np.abs(lam))
    osc = osc[np.argsort(np.abs(lam[osc]))]
    shapes = (shape_matrix(modes, positions, params=params) @ vec[disp][:, osc]).T
    return ModeShapes.from_poles(lam[osc], shapes)
