"""The arm model's mode shapes at sensor positions, to set beside the identified ones.

:func:`model_shapes_at` gives the closed-loop model's oscillatory poles and their shapes at
the sensor positions of a test, as a :class:`~flexarm.identify.shapes.ModeShapes` like the one
:func:`flexarm.identify.fit_mode_shapes` fits to an FRF matrix, so that the two compare with
:func:`flexarm.identify.shapes.mac`. :func:`shape_matrix` holds the shape values at the
sensors and :func:`accelerometer_rows` the output rows of accelerometers on a continuous
closed loop (:mod:`flexarm.sensors` builds its outputs from them).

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
from flexarm.errors import ParameterError
from flexarm.identify.shapes import ModeShapes
from flexarm.modes import system_modes
from flexarm.parameters import ArmParameters
from flexarm.statespace import closed_loop

control = lazy_module("control")

__all__ = ["accelerometer_rows", "model_shapes_at", "shape_matrix"]


def shape_matrix(modes: object, positions: Sequence[tuple[int, float]], *,
                 params: ArmParameters | None = None) -> np.ndarray:
    """Shape values of every mode at the sensors: ``Phi[s, i] = phi_i(x_s)`` on link l_s.

    Parameters
    ----------
    modes : SystemModes
        Exact modes (:func:`flexarm.modes.system_modes`).
    positions : sequence of (int, float)
        Sensor positions: link (1 or 2) and distance from the link's root x [m], on the beam
        (0 <= x <= L_l) or, with ``params``, on the rigid tip body beyond it
        (L_l < x <= L_l + o_tl, the tip offset: link 2's payload centre at x = L_2 + o_t2).
    params : ArmParameters, optional
        The arm the modes are of; needed for points on the tip bodies only.

    Returns
    -------
    ndarray, shape (n_sensors, n_modes)
        Transverse displacement per unit modal coordinate [m]: w_l(x), which in the model
        (docs/model.md) is the absolute displacement across the link's undeformed axis, the
        hub's and the elbow's rigid rotations included (w_1'(0) is the hub angle); on the tip
        body w_l(L_l) + (x - L_l) w_l'(L_l), the point moving rigidly with the beam's end.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> modes = system_modes(default_parameters(), 0.0, 3, shoulder_stiffness=0.0)
    >>> shape_matrix(modes, [(1, 0.25), (1, 0.5)]).shape
    (2, 3)
    """
    if len(positions) == 0:
        raise ParameterError("positions: give at least one (link, x) sensor position")
    n = int(np.asarray(modes.omega).size)
    rows = []
    for s, (link, x) in enumerate(positions):
        if link not in (1, 2):
            raise ParameterError(f"positions[{s}]: link {link!r} must be 1 or 2")
        x = float(x)
        beam = None if params is None else (params.link1 if link == 1 else params.link2)
        if beam is not None and beam.length < x <= beam.length * (1 + 1e-12) + beam.tip_offset:
            end = beam.length
            rows.append([float(modes.shape(i, link, end) + (x - end) * modes.shape(i, link, end, 1))
                         for i in range(n)])
        else:
            rows.append([float(modes.shape(i, link, x)) for i in range(n)])
    return np.array(rows)


def accelerometer_rows(system: control.StateSpace, modes: object,
                       positions: Sequence[tuple[int, float]], *,
                       params: ArmParameters | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Output rows (C, D) of accelerometers at ``positions`` for a continuous closed loop.

    The acceleration is ``Phi q''`` with ``q''`` read off the rows of ``A x + B u`` that
    belong to the modal rates (states named ``..q<i>_dot``).

    Parameters
    ----------
    system : control.StateSpace
        Continuous closed loop built on ``modes`` (:func:`flexarm.statespace.closed_loop`).
    modes : SystemModes
        The modes the loop was built from.
    positions : sequence of (int, float)
        Sensor positions (link, x [m]), as in :func:`shape_matrix`.
    params : ArmParameters, optional
        The arm, for points on the tip bodies (:func:`shape_matrix`).

    Returns
    -------
    (ndarray, ndarray)
        C of shape (n_sensors, n_states) and D of shape (n_sensors, n_inputs) [m/s² per unit
        state and per unit input].

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> params = default_parameters()
    >>> modes = system_modes(params, 0.0, 3, shoulder_stiffness=0.0)
    >>> c, d = accelerometer_rows(closed_loop(params, 0.0, 8.7, modes=modes), modes, [(1, 0.5)])
    >>> c.shape, d.shape
    ((1, 6), (1, 2))
    """
    a, b = np.asarray(system.A, float), np.asarray(system.B, float)
    phi = shape_matrix(modes, positions, params=params)
    n = phi.shape[1]
    labels = list(system.state_labels)
    rate = [next((k for k, name in enumerate(labels) if name.endswith(f"q{i}_dot")), None)
            for i in range(1, n + 1)]
    if None in rate or system.isdtime(strict=True):
        raise ParameterError("system: a continuous closed loop whose states are the modes' "
                             "q<i>, q<i>_dot is needed")
    return phi @ a[rate], phi @ b[rate]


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
