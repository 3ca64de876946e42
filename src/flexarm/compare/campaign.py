"""A campaign's results beside the arm model: the model's reference frequencies for a
stabilisation diagram, and the MAC of the shapes at the sensors against the model's.

:func:`flexarm.identify.campaign.identify_campaign` knows nothing of the arm; what needs
the model to judge its results is here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from flexarm.compare.frequencies import LogModel, match_modes, model_frequencies

if TYPE_CHECKING:
    from flexarm.identify.campaign import SensorShapes
    from flexarm.parameters import ArmParameters

__all__ = ["mac_against_model", "reference_frequencies"]


def reference_frequencies(params: ArmParameters, theta2: float, *, kp: float | None = None,
                          kp2: float | None = None, log_model: LogModel | None = None
                          ) -> dict[str, list[float]]:
    """The model's frequencies of modes 1-3 at ``theta2``: exact clamped and, with a gain,
    closed loop.

    Parameters
    ----------
    params : ArmParameters
        The arm.
    theta2 : float
        Elbow angle [rad].
    kp, kp2 : float, optional
        Shoulder and elbow servo gains [V/rad]; without ``kp`` no closed loop (``kp2`` alone
        is not used).
    log_model : LogModel, optional
        The model the record was simulated with (its header), for the closed loop.

    Returns
    -------
    dict
        ``"exact clamped"`` and, with ``kp``, ``"closed loop"`` (each closed-loop mode
        matched to a clamped one, the clamped frequency where none matches) [Hz].

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> lines = reference_frequencies(default_parameters(), 0.0, kp=8.7)
    >>> sorted(lines), len(lines["closed loop"]) == len(lines["exact clamped"])
    (['closed loop', 'exact clamped'], True)
    """
    extra: dict[str, object] = ({} if log_model is None or kp is None else
                                {"n_model_modes": log_model.n_modes,
                                 "servo_rate_hz": log_model.servo_rate_hz,
                                 "damping_ratio": log_model.damping_ratio})
    if kp is not None and kp2 is not None:
        extra["kp2"] = kp2
    model = model_frequencies(params, theta2, kp, **extra)
    lines = {"exact clamped": [float(f) for f in model.clamped_hz]}
    if model.closed_loop_hz is not None:
        of = match_modes(model.closed_loop_hz, model.clamped_hz)
        lines["closed loop"] = [float(model.clamped_hz[j]) if i is None
                                else float(model.closed_loop_hz[i]) for j, i in enumerate(of)]
    return lines


def mac_against_model(shapes: SensorShapes, params: ArmParameters, theta2: float,
                      positions: Sequence[tuple[int, float]], *,
                      kp: float | tuple[float, float], log_model: LogModel | None = None
                      ) -> list[dict[str, object] | None]:
    """The MAC of each identified shape against the closed-loop model's shape at the
    sensor positions.

    Each identified mode is set against the closed-loop mode nearest in frequency (ratio),
    when it is also the identified mode nearest to that one (a spurious peak beside a mode is
    left unmatched). The model's shapes are the absolute transverse acceleration of each
    point, rigid rotations included (:func:`flexarm.compare.model_shapes_at`).

    Parameters
    ----------
    shapes : SensorShapes
        The identified shapes (:func:`flexarm.identify.campaign.sensor_shapes`).
    params : ArmParameters
        The arm.
    theta2 : float
        Elbow angle [rad].
    positions : sequence of (int, float)
        (link, x [m]) of each response channel, in the order of ``shapes.output_names``.
    kp : float or (float, float)
        Shoulder servo gain, or shoulder and elbow gains [V/rad].
    log_model : LogModel, optional
        The model the record was simulated with (modes kept, modal damping).

    Returns
    -------
    list of dict or None
        Per identified mode: None (unmatched) or ``mac`` [-], ``model_frequency_hz`` [Hz],
        ``model_mode`` (1-based) and ``model_shape`` (``channel``, ``re``, ``im``).

    Examples
    --------
    >>> import math     # the model's own shape of its mode 2, taken as identified: MAC 1
    >>> from flexarm import default_parameters
    >>> from flexarm.compare import model_shapes_at
    >>> from flexarm.identify.campaign import SensorShape, SensorShapes
    >>> from flexarm.identify.modalfit import ModalFitResult
    >>> params, theta2 = default_parameters(), math.radians(45.0)
    >>> at = [(1, 0.5 * params.link1.length), (1, params.link1.length),
    ...       (2, params.link2.length)]
    >>> model = model_shapes_at(params, theta2, at, kp=8.7)
    >>> fit = ModalFitResult(float(model.frequency_hz[1]), 0.01, (0.0, 0.0), (0.0, 0.0),
    ...                      0.0, 0.0, 0j, 0.0, "covariance")
    >>> mode = SensorShape(1, fit, (0.0, 1.0), model.mode_shape[1], model.mode_shape[1])
    >>> shapes = SensorShapes(("a", "b", "c"), None, (mode,))
    >>> [(m["model_mode"], round(m["mac"], 9))
    ...  for m in mac_against_model(shapes, params, theta2, at, kp=8.7)]
    [(2, 1.0)]
    """
    from flexarm.compare.matching import match_modes
    from flexarm.compare.shapes import model_shapes_at
    from flexarm.identify.shapes import mac

    extra = ({} if log_model is None else
             {"n_modes": log_model.n_modes, "damping_ratio": log_model.damping_ratio})
    model = model_shapes_at(params, theta2, list(positions), kp=kp, **extra)
    fitted = np.array([m.fit.frequency_hz for m in shapes.modes])
    # mutual nearest in frequency: a spurious peak beside a mode is left unmatched
    of = match_modes(fitted, model.frequency_hz, max_ratio=math.inf, rule="mutual")
    model_of = {i: j for j, i in enumerate(of) if i is not None}
    found: list[dict[str, object] | None] = []
    for i, mode in enumerate(shapes.modes):
        if i not in model_of:
            found.append(None)
            continue
        j = model_of[i]
        found.append({"mac": float(mac(mode.shape, model.mode_shape[j])),
                      "model_frequency_hz": float(model.frequency_hz[j]), "model_mode": j + 1,
                      "model_shape": [{"channel": name, "re": float(v.real),
                                       "im": float(v.imag)}
                                      for name, v in zip(shapes.output_names,
                                                         model.mode_shape[j], strict=True)]})
    return found
