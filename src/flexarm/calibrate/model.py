"""The model at the frequency table's configurations: which model, its frequencies, and
their sensitivities to the parameters.

A configuration is an elbow angle and a shoulder servo gain (none: the shoulder clamped).
With a gain the shoulder is either the spring of eq. (A3) in the exact model, or the servo
in the loop (the damped closed-loop poles); :func:`choose_model` is the one place that picks
between them when the caller says ``"auto"``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from flexarm.calibrate.names import (
    DAMPING,
    parameter_label,
    parameter_value,
    resolve_parameter,
    with_values,
)
from flexarm.errors import ParameterError
from flexarm.modes import eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.servo import servo_stiffness

__all__ = ["MODELS", "choose_model", "closed_loop_from_headers", "model_frequencies_hz",
           "sensitivity"]

#: The models :func:`choose_model` accepts (``auto`` picks one of the other two).
MODELS = ("auto", "exact", "closed_loop")


def choose_model(model: str, has_gain: bool) -> tuple[str, str | None]:
    """The model of the configurations with a known servo gain, and why it was chosen.

    Parameters
    ----------
    model : {"auto", "exact", "closed_loop"}
        ``"auto"`` (the default of :func:`flexarm.calibrate.calibrate` and of ``flexarm
        calibrate``): ``"closed_loop"`` when some configuration has a gain (the damped
        closed-loop poles are what an identification of a servo-driven rig measures), else
        ``"exact"``.
    has_gain : bool
        Whether some row of the frequency table has a servo gain.

    Returns
    -------
    model : str
        ``"exact"`` or ``"closed_loop"``.
    note : str or None
        The sentence saying what ``auto`` chose (None when the model was given).

    Raises
    ------
    ParameterError
        An unknown model.

    Examples
    --------
    >>> from flexarm.calibrate import choose_model
    >>> choose_model("auto", True)[0], choose_model("auto", False)[0]
    ('closed_loop', 'exact')
    >>> choose_model("exact", True)
    ('exact', None)
    """
    if model not in MODELS:
        raise ParameterError(f"model = {model!r}: must be 'auto', 'exact' or 'closed_loop'")
    if model != "auto":
        return model, None
    if has_gain:
        return "closed_loop", ("model: closed_loop (auto: some rows have a servo gain; the "
                               "model 'exact' fits the spring-hinged exact model instead)")
    return "exact", "model: exact (auto: no row has a servo gain, the shoulder is clamped)"


def closed_loop_from_headers(headers: Sequence[Mapping[str, object]]
                             ) -> tuple[int | None, float, list[str]]:
    """The closed-loop model size and structural damping the logs' headers state.

    Parameters
    ----------
    headers : sequence of mapping
        The header (``Log.metadata``) of each log; those without a servo gain
        (``kp_v_per_rad``) are left out.

    Returns
    -------
    n_modes : int or None
        The free-hub modes the logs were simulated with, when their headers agree (None:
        none stated, or they differ).
    damping_ratio : float
        Their structural damping ratio (0 when they state none or differ) [-].
    notes : list of str
        A disagreement, or a sampled servo the continuous closed loop does not model.

    Examples
    --------
    >>> from flexarm.calibrate import closed_loop_from_headers
    >>> header = {"kp_v_per_rad": 8.7, "n_modes": 6, "damping_ratio": 0.01}
    >>> closed_loop_from_headers([header, header])
    (6, 0.01, [])
    >>> closed_loop_from_headers([header, {**header, "n_modes": 8}])[:2]
    (None, 0.0)
    """
    from flexarm.compare import LogModel

    notes: list[str] = []
    models = {LogModel.from_metadata(header) for header in headers
              if header.get("kp_v_per_rad") not in (None, "", "none")}
    models.discard(None)
    if len(models) != 1:
        if len(models) > 1:
            notes.append("the logs' headers state different closed-loop models; using 8 "
                         "free-hub modes and no structural damping (--closed-loop-modes)")
        return None, 0.0, notes
    (model,) = models
    if model.servo_rate_hz is not None:
        notes.append(f"the logs were simulated with a servo sampled at "
                     f"{model.servo_rate_hz:g} Hz; the calibration's closed loop is "
                     "continuous")
    return model.n_modes, model.damping_ratio, notes


def model_frequencies_hz(params: ArmParameters, theta2: Sequence[float] | np.ndarray,
                         kp: Sequence[float] | np.ndarray | None = None, *, n_modes: int = 4,
                         model: str = "exact", damping_ratio: float = 0.0,
                         elbow_stiffness: float = math.inf,
                         closed_loop_modes: int = 8) -> np.ndarray:
    """Model natural frequencies at each configuration, shape (n_configs, n_modes) [Hz].

    Parameters
    ----------
    params : ArmParameters
    theta2 : array_like
        Elbow angles [rad].
    kp : array_like, optional
        Shoulder servo gain of each configuration [V/rad]; NaN (or no array) for a clamped
        shoulder.
    n_modes : int
        Modes per configuration, counted from the lowest oscillatory one.
    model : {"exact", "closed_loop"}
        ``"exact"``: undamped eigenfrequencies, the shoulder a spring k1 = N_g K_m K_P / R_a
        (eq. A3) where the gain is known. ``"closed_loop"``: natural frequencies |s|/2pi of
        the oscillatory closed-loop poles (eqs. A1-A2, back-EMF damping and ``damping_ratio``
        included) where the gain is known. Clamped configurations use the exact clamped model
        in both cases.
    damping_ratio : float
        Structural modal damping ratio of the closed-loop model [-].
    elbow_stiffness : float
        Elbow joint stiffness [N m/rad]; inf locks the elbow.
    closed_loop_modes : int
        Free-hub modes kept in the closed-loop model (the simulator's default is 8).

    Returns
    -------
    numpy.ndarray
        NaN where the model has fewer oscillatory modes than ``n_modes``.

    Examples
    --------
    >>> import math
    >>> import numpy as np
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import model_frequencies_hz
    >>> params, theta2 = default_parameters(), np.radians([0.0, 90.0])

    Table 2 at 0 and 90 deg with the shoulder clamped, then with the shoulder at 90 deg a
    spring of K_P = 8.7 V/rad (the exact model), which adds the servo's hub mode (3.53 Hz):

    >>> model_frequencies_hz(params, theta2, n_modes=3).round(3)
    array([[0.179, 0.925, 4.505],
           [0.224, 0.634, 4.426]])
    >>> model_frequencies_hz(params, theta2, [math.nan, 8.7], n_modes=3).round(3)
    array([[0.179, 0.925, 4.505],
           [0.216, 0.613, 3.531]])
    """
    if model not in ("exact", "closed_loop"):
        raise ParameterError(f"model = {model!r}: must be 'exact' or 'closed_loop'")
    theta2 = np.atleast_1d(np.asarray(theta2, float))
    kp = np.full(theta2.shape, np.nan) if kp is None else np.broadcast_to(
        np.asarray(kp, float), theta2.shape)
    out = np.full((theta2.size, n_modes), np.nan)
    clamped = np.isnan(kp)
    if np.any(clamped):
        out[clamped] = eigenfrequencies(
            params, theta2[clamped], n_modes, elbow_stiffness=elbow_stiffness).frequency_hz
    hinged = ~clamped
    if not np.any(hinged):
        return out
    if model == "exact":
        k1 = servo_stiffness(params.motor1, 1.0) * kp[hinged]
        out[hinged] = eigenfrequencies(
            params, theta2[hinged], n_modes, shoulder_stiffness=k1,
            elbow_stiffness=elbow_stiffness).frequency_hz
        return out
    from flexarm.statespace import closed_loop, closed_loop_poles  # the servo layer

    for i in np.flatnonzero(hinged):
        poles = closed_loop_poles(closed_loop(params, float(theta2[i]), float(kp[i]),
                                              n_modes=closed_loop_modes,
                                              damping_ratio=damping_ratio,
                                              elbow_stiffness=elbow_stiffness))
        freq = np.asarray(poles.frequency_hz, float)[:n_modes]
        out[i, :freq.size] = freq
    return out



def sensitivity(params: ArmParameters, theta2: Sequence[float] | np.ndarray,
                names: Sequence[str], *, n_modes: int = 3, kp: float | None = None,
                model: str = "exact", elbow_stiffness: float = math.inf,
                step: float = 1e-4) -> np.ndarray:
    """Normalised sensitivities (p / f) df/dp of the modes, shape (n_angles, n_modes, n_names).

    Parameters
    ----------
    params : ArmParameters
    theta2 : array_like
        Elbow angles [rad].
    names : sequence of str
        Parameters (any name :func:`resolve_parameter` accepts); each must be > 0.
    n_modes : int
        Modes, from the lowest.
    kp : float, optional
        Shoulder gain [V/rad]; None for a clamped shoulder.
    model : {"exact", "closed_loop"}
        As in :func:`model_frequencies_hz`.
    elbow_stiffness : float
        Elbow stiffness [N m/rad].
    step : float
        Central-difference step in ln p (1e-4: truncation error ~1e-8, far above the solver's
        1e-12 bracket) [-].

    Notes
    -----
    d ln f / d ln p: a value of 0.5 means 1 % more p gives 0.5 % more f. With a clamped shoulder
    and locked elbow, the sensitivities to every stiffness sum to +1/2 and to every mass and
    inertia to -1/2 (dimensional analysis: f scales as sqrt(EI / m)).

    Returns
    -------
    numpy.ndarray
        d ln f / d ln p, shape (n_angles, n_modes, n_names) [-].

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import sensitivity

    Mode 1 of Table 2 follows EI1 (about 0.46) against the payload; mode 2 at 90 deg feels
    the payload as much as EI2:

    >>> s = sensitivity(default_parameters(), np.radians([0.0, 90.0]), ["EI1", "tip_mass2"],
    ...                 n_modes=2)
    >>> s.shape
    (2, 2, 2)
    >>> s[:, 0, :].round(2)  # mode 1 at 0 and 90 deg: EI1, tip_mass2
    array([[ 0.46, -0.32],
           [ 0.46, -0.29]])
    >>> s[1, 1, :].round(2)  # mode 2 at 90 deg
    array([ 0.23, -0.26])
    """
    theta2 = np.atleast_1d(np.asarray(theta2, float))
    canon = [resolve_parameter(n) for n in names]
    gains = None if kp is None else np.full(theta2.shape, float(kp))
    out = np.empty((theta2.size, n_modes, len(canon)))
    for j, name in enumerate(canon):
        value = 0.0 if name == DAMPING else parameter_value(params, name)
        if not value > 0:
            raise ParameterError(f"sensitivity: {parameter_label(name)} = {value!r} must be > 0")
        sides = []
        for sign in (1.0, -1.0):
            arm, zeta = with_values(params, [name], [value * math.exp(sign * step)])
            sides.append(model_frequencies_hz(arm, theta2, gains, n_modes=n_modes, model=model,
                                              damping_ratio=zeta or 0.0,
                                              elbow_stiffness=elbow_stiffness))
        out[:, :, j] = (np.log(sides[0]) - np.log(sides[1])) / (2 * step)
    return out
