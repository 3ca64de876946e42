"""Accelerometers and recorded signals of the virtual rig, beyond the tip accelerometer.

An accelerometer at x on link l reads the absolute transverse acceleration of that point,
:math:`\\ddot w_l(x) = \\sum_i \\phi_{l,i}(x) \\ddot q_i` (docs/identification.md, "Positions
and what the sensor measures"; :func:`accelerometer_rows`). This module
checks the sensors a simulation asks for, chooses how many modes the model needs for them and
gives the output rows (C, D) of the closed loop that the simulator appends to its tip
accelerometer's.

Why more modes for sensors along the links: a truncated modal model reproduces the payload's
accelerance with few modes, but not a point on link 1 (measured against the finite-element
rig of ``tests/fe_frf.py`` at theta2 = 0, 45 and 90 deg, K_P = 8.7 V/rad, 0.05-20 Hz, 800
frequencies): with the 5 free-hub modes of the tip-only default the median error at mid-link
1 is 81-88 % (the modes stop at 8.9 Hz, inside the band); with 11 modes (up to 71.5 Hz) the
90th percentile error over the band is below 0.1 % at the payload, the elbow end and mid-link
of either link, with 9 (38.7 Hz) 1 %. Over a 0.1-15 Hz band, modes up to 4 times its top
(9) left 1.4 % at mid-link 1 away from antiresonances, so the rule,
:data:`SENSOR_MODE_FACTOR`, keeps every mode below 6 times the band's top (13 modes for the
default 20 Hz band, 11 for 15 Hz; tests/test_model_response.py measures the error).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.errors import ParameterError
from flexarm.identify.records import SIGNAL_COLUMNS, TWO_INPUT_COLUMNS
from flexarm.parameters import ArmParameters

control = lazy_module("control")

__all__ = [
    "SENSOR_MODE_FACTOR",
    "SIGNALS",
    "accelerometer_rows",
    "check_sensors",
    "check_signals",
    "modes_below",
    "sensor_rows",
    "shape_matrix",
    "signal_rows",
]

#: Modes kept for sensors along the links: every free-hub (or free-free) mode below this
#: factor times the top of the excited band (measured, see the module notes).
SENSOR_MODE_FACTOR = 6.0
#: Most modes :func:`modes_below` will count (a band top of kHz for this arm).
MAX_SENSOR_MODES = 64

#: Recorded signals: name -> the log columns (shoulder; with the elbow servo also the elbow's).
SIGNALS = {"hub_angle": ("hub_angle_rad", "elbow_angle_rad"),
           "motor_current": ("motor_current_a", "motor2_current_a")}

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")


def check_sensors(params: ArmParameters, sensors: Mapping[str, tuple[int, float]] | None
                  ) -> dict[str, tuple[int, float]]:
    """Accelerometers asked for, checked: a column name and a point on the arm each.

    Parameters
    ----------
    params : ArmParameters
        The arm (link lengths and tip offsets bound the positions).
    sensors : mapping of str to (int, float), optional
        Column name -> (link 1 or 2, distance x from the link's root [m]); x may reach
        L_l + o_tl, a point on the rigid tip body (link 2's payload centre at L_2 + o_t2).

    Returns
    -------
    dict of str to (int, float)
        The sensors in the order given.

    Raises
    ------
    ParameterError
        A name that is a column of the log already, not a header-key name (letters, digits,
        ``_``, ``.``, ``-``), or states a unit other than m/s^2; a link other than 1 or 2; a
        position off the link.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> check_sensors(default_parameters(), {"mid1_accel_m_s2": (1, 0.25)})
    {'mid1_accel_m_s2': (1, 0.25)}
    """
    from flexarm.identify.records import stated_unit, unit_key

    checked: dict[str, tuple[int, float]] = {}
    for name, where in (sensors or {}).items():
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise ParameterError(f"sensor {name!r}: a name of letters, digits, _, . and - "
                                 "starting with a letter, e.g. mid1_accel_m_s2")
        if name in TWO_INPUT_COLUMNS or name in SIGNAL_COLUMNS:
            raise ParameterError(f"sensor {name!r}: a column the log has already; name it "
                                 "otherwise, e.g. mid1_accel_m_s2")
        unit = stated_unit(name)
        if unit is not None and unit_key(unit) not in ("m/s^2", "m/s2", "m_s2"):
            raise ParameterError(f"sensor {name!r}: its name states the unit {unit!r}, but "
                                 "the simulator logs m/s^2 (end it in _m_s2 or state no unit)")
        try:
            link, x = where
            link, x = int(link), float(x)
        except (TypeError, ValueError):
            raise ParameterError(f"sensor {name!r}: position {where!r} must be (link, x [m])"
                                 ) from None
        if link not in (1, 2) or link != where[0]:
            raise ParameterError(f"sensor {name!r}: link {where[0]!r} must be 1 or 2")
        beam = params.link1 if link == 1 else params.link2
        top = beam.length + beam.tip_offset
        if not (math.isfinite(x) and 0.0 <= x <= top * (1 + 1e-12)):
            raise ParameterError(f"sensor {name!r}: x = {x!r} m must lie on link {link}: in "
                                 f"[0, {top:g}] m (beam length {beam.length:g} m plus the tip "
                                 f"offset {beam.tip_offset:g} m)")
        checked[name] = (link, x)
    return checked


def check_signals(signals: Sequence[str] | None) -> tuple[str, ...]:
    """Recorded signals asked for (``"hub_angle"``, ``"motor_current"``), each once.

    Parameters
    ----------
    signals : sequence of str, optional
        Keys of :data:`SIGNALS`.

    Returns
    -------
    tuple of str
        The signals in the order of :data:`SIGNALS`.

    Raises
    ------
    ParameterError
        An unknown signal or one given twice.

    Examples
    --------
    >>> check_signals(["motor_current", "hub_angle"])
    ('hub_angle', 'motor_current')
    """
    given = tuple(signals or ())
    unknown = [s for s in given if s not in SIGNALS]
    if unknown or len(set(given)) != len(given):
        raise ParameterError(f"signals = {list(given)!r}: each of {', '.join(SIGNALS)} at most "
                             "once")
    return tuple(s for s in SIGNALS if s in given)


def modes_below(params: ArmParameters, theta2: float, frequency_hz: float, *,
                elbow_free: bool = False, minimum: int = 1) -> int:
    """How many system modes (free hub; with ``elbow_free`` free-free) lie below a frequency.

    Parameters
    ----------
    params : ArmParameters
        The arm.
    theta2 : float
        Elbow angle [rad].
    frequency_hz : float
        The frequency [Hz], e.g. :data:`SENSOR_MODE_FACTOR` times the top of the band.
    elbow_free : bool
        Count the modes with both joints free (the two-servo model's) instead.
    minimum : int
        The count returned is at least this.

    Returns
    -------
    int
        Modes with a natural frequency below ``frequency_hz``, rigid-body modes included,
        at least ``minimum`` and at most :data:`MAX_SENSOR_MODES`.

    Examples
    --------
    >>> import math
    >>> from flexarm import default_parameters
    >>> modes_below(default_parameters(), math.radians(45), 120.0)
    13
    """
    from flexarm.modes import eigenfrequencies

    n = 8
    while True:
        found = eigenfrequencies(params, np.array([theta2]), n, shoulder_stiffness=0.0,
                                 elbow_stiffness=0.0 if elbow_free else math.inf)
        f = np.asarray(found.frequency_hz[0], dtype=float)
        if f[-1] >= frequency_hz or n >= MAX_SENSOR_MODES:
            break
        n = min(2 * n, MAX_SENSOR_MODES)
    return int(min(max(minimum, np.count_nonzero(f < frequency_hz)), MAX_SENSOR_MODES))


def _rate_states(system: Any, n: int) -> list[int]:
    labels = list(system.state_labels)
    rows = [next((k for k, name in enumerate(labels) if name.endswith(f"q{i}_dot")), None)
            for i in range(1, n + 1)]
    if None in rows:
        raise ParameterError("system: a closed loop whose states are the modes' q<i>, "
                             "q<i>_dot is needed")
    return rows


def sensor_rows(system: Any, modes: Any, positions: Sequence[tuple[int, float]],
                params: ArmParameters, *, damping_ratio: float | Sequence[float] = 0.0
                ) -> tuple[np.ndarray, np.ndarray]:
    """Output rows (C, D) of accelerometers at ``positions`` of a closed loop on ``modes``.

    Parameters
    ----------
    system : control.StateSpace
        :func:`flexarm.statespace.closed_loop` built on ``modes``: continuous (either loop)
        or sampled (the shoulder servo only).
    modes : SystemModes
        Its modes.
    positions : sequence of (int, float)
        (link, x [m]) of each accelerometer.
    params : ArmParameters
        The arm.
    damping_ratio : float or sequence of float
        The structural damping the loop was built with (sampled loop only) [-].

    Returns
    -------
    (ndarray, ndarray)
        C (n_sensors, n_states) and D (n_sensors, n_inputs) [m/s^2 per unit state, input].

    Notes
    -----
    Continuous: :func:`accelerometer_rows`, the modal accelerations
    read off the closed loop's own rows. Sampled: at a sample instant the gearbox torque is
    the loop's ``tau`` output (the held armature voltage less the motor's damping of the
    hub's rate then), so q_i'' = -omega_i^2 q_i - 2 zeta_i omega_i q_i' + psi_0i tau there,
    exactly; the sampled two-servo loop has no such output and is refused.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.modes import system_modes
    >>> from flexarm.statespace import closed_loop
    >>> params = default_parameters()
    >>> modes = system_modes(params, 0.0, 3, shoulder_stiffness=0.0)
    >>> sampled = closed_loop(params, 0.0, 8.7, modes=modes, servo_rate_hz=1000.0)
    >>> c, d = sensor_rows(sampled, modes, [(1, 0.25)], params)
    >>> c.shape, d.shape
    ((1, 6), (1, 2))
    """
    from flexarm.statespace import structure_system

    if not system.isdtime(strict=True):
        return accelerometer_rows(system, modes, positions, params=params)
    outputs = list(system.output_labels)
    if "tau" not in outputs:
        raise ParameterError("sensors with a sampled servo: modelled for the shoulder servo "
                             "alone (the sampled two-servo loop has no torque output)")
    phi = shape_matrix(modes, positions, params=params)
    arm = structure_system(modes, damping_ratio=damping_ratio)
    a_s, b_s = np.asarray(arm.A, float), np.asarray(arm.B, float)
    rates = _rate_states(arm, phi.shape[1])
    loop = list(system.state_labels)
    where = [next((k for k, name in enumerate(loop) if name == own or name.endswith("_" + own)),
                  None) for own in arm.state_labels]
    if None in where or len(loop) != len(where):
        raise ParameterError("system: a sampled closed loop whose states are the modes' "
                             "q<i>, q<i>_dot is needed")
    tau = outputs.index("tau")
    accel_c = np.zeros((len(rates), system.nstates))
    accel_c[:, where] = a_s[rates]
    accel_c += np.outer(b_s[rates, 0], np.asarray(system.C, float)[tau])
    accel_d = np.outer(b_s[rates, 0], np.asarray(system.D, float)[tau])
    return phi @ accel_c, phi @ accel_d


def signal_rows(system: Any, params: ArmParameters, signals: Sequence[str]
                ) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Output rows of the recorded signals: encoder angles [rad] and armature currents [A].

    Parameters
    ----------
    system : control.StateSpace
        :func:`flexarm.statespace.closed_loop` (single or two servos, continuous or sampled).
    params : ArmParameters
        The arm and motors.
    signals : sequence of str
        Keys of :data:`SIGNALS`.

    Returns
    -------
    (list of str, ndarray, ndarray)
        The log columns (:data:`flexarm.identify.records.SIGNAL_COLUMNS`, the elbow's with two
        servos),
        and their C and D rows.

    Notes
    -----
    The shoulder loop has no current output; i = (v_a - K_b N_g theta') / R_a (eq. A1 with
    no inductance) from its ``v_a`` and ``hub_rate``. The two-servo loop has ``hub_angle``,
    ``elbow_angle``, ``i1`` and ``i2``.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> from flexarm.statespace import closed_loop
    >>> params = default_parameters()
    >>> names, c, d = signal_rows(closed_loop(params, 0.0, 8.7, n_modes=3), params,
    ...                           ["motor_current", "hub_angle"])
    >>> names, c.shape
    (['hub_angle_rad', 'motor_current_a'], (2, 6))
    """
    outputs = list(system.output_labels)
    c, d = np.asarray(system.C, float), np.asarray(system.D, float)
    two = "i2" in outputs
    names, rows_c, rows_d = [], [], []
    for key in check_signals(signals):
        shoulder, elbow = SIGNALS[key]
        if key == "hub_angle":
            pairs = [(shoulder, "hub_angle")] + ([(elbow, "elbow_angle")] if two else [])
            for column, label in pairs:
                k = outputs.index(label)
                names.append(column)
                rows_c.append(c[k])
                rows_d.append(d[k])
        elif two or "i1" in outputs:
            for column, label in [(shoulder, "i1")] + ([(elbow, "i2")] if two else []):
                k = outputs.index(label)
                names.append(column)
                rows_c.append(c[k])
                rows_d.append(d[k])
        else:
            motor = params.motor1
            v_a, rate = outputs.index("v_a"), outputs.index("hub_rate")
            back = motor.back_emf_constant * motor.gear_ratio
            names.append(shoulder)
            rows_c.append((c[v_a] - back * c[rate]) / motor.armature_resistance)
            rows_d.append((d[v_a] - back * d[rate]) / motor.armature_resistance)
    width_c, width_d = c.shape[1], d.shape[1]
    return (names, np.array(rows_c).reshape(-1, width_c), np.array(rows_d).reshape(-1, width_d))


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
    >>> from flexarm.modes import system_modes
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
    >>> from flexarm.modes import system_modes
    >>> from flexarm.statespace import closed_loop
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
