"""A campaign's results beside the arm model: the model's reference frequencies for a
stabilisation diagram, and the MAC of the shapes at the sensors against the model's.

:func:`flexarm.identify.campaign.identify_campaign` knows nothing of the arm; what needs
the model to judge its results is here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from flexarm.compare.frequencies import LogModel, match_modes, model_frequencies

if TYPE_CHECKING:
    from flexarm.identify import Identification
    from flexarm.identify.campaign import SensorShapes
    from flexarm.parameters import ArmParameters

__all__ = ["attach_model_mac", "campaign_comparison", "mac_against_model", "reference_frequencies",
           "reference_lines", "servo_gain"]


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


def servo_gain(value: object) -> float | None:
    """A servo gain of a record's header or the command line [V/rad], or None when it is not
    a positive finite number.

    Parameters
    ----------
    value : object
        The gain as given (a header value, an option, or None).

    Returns
    -------
    float or None

    Examples
    --------
    >>> servo_gain(8.7), servo_gain(0.0), servo_gain("8.7"), servo_gain(True)
    (8.7, None, None, None)
    """
    return (float(value) if isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0 else None)


def campaign_comparison(identification: Identification, params: ArmParameters,
                        theta2: float | None, kp: object, metadata: Mapping[str, object],
                        kp2: object = None) -> dict | None:
    """The model comparison of an identification at the record's elbow angle (JSON-ready),
    or None when the angle is unknown.

    When the header names the model the log was simulated with (``n_modes``,
    ``servo_rate_hz``, ``damping_ratio``), the closed-loop columns use that same model;
    with an elbow gain (``kp2`` or the header's ``kp2_v_per_rad``) it is the two-servo
    loop.

    Parameters
    ----------
    identification : Identification
        The campaign's identification.
    params : ArmParameters
        The arm.
    theta2 : float or None
        Elbow angle [rad]; None: no comparison.
    kp, kp2 : object
        Shoulder and elbow servo gains [V/rad] as given (:func:`servo_gain` decides which
        are known); the elbow gain counts only with a shoulder gain.
    metadata : mapping
        The record's header.

    Returns
    -------
    dict or None
        :meth:`flexarm.compare.Comparison.to_dict`, or None.

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> campaign_comparison(None, default_parameters(), None, 8.7, {}) is None  # no angle
    True
    """
    if theta2 is None:
        return None
    from flexarm.compare.frequencies import compare_identification

    extra = {} if servo_gain(kp) is None else {"kp": servo_gain(kp)}
    if extra and servo_gain(kp2) is not None:
        extra["kp2"] = servo_gain(kp2)
    result = compare_identification(identification, params, theta2,
                                    log_model=LogModel.from_metadata(metadata),
                                    metadata=metadata, **extra).to_dict()
    return result


def reference_lines(params: ArmParameters, theta2: float | None, kp: object,
                    metadata: Mapping[str, object], kp2: object = None
                    ) -> dict[str, list[float]]:
    """Model frequencies of modes 1-3 at the record's angle: exact clamped and, with a gain,
    closed loop (the log's own model when the header names it).

    Parameters
    ----------
    params : ArmParameters
        The arm.
    theta2 : float or None
        Elbow angle [rad]; None (unknown): no frequencies.
    kp, kp2 : object
        Shoulder and elbow servo gains as given [V/rad] (:func:`servo_gain` decides which
        are known).
    metadata : mapping
        The record's header (the model it was simulated with, when it names one).

    Returns
    -------
    dict
        :func:`reference_frequencies`, or empty when the angle is unknown [Hz].

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> sorted(reference_lines(default_parameters(), 0.0, 8.7, {}))
    ['closed loop', 'exact clamped']
    >>> sorted(reference_lines(default_parameters(), 0.0, None, {})), reference_lines(
    ...     default_parameters(), None, 8.7, {})
    (['exact clamped'], {})
    """
    if theta2 is None:
        return {}
    return reference_frequencies(params, theta2, kp=servo_gain(kp), kp2=servo_gain(kp2),
                                 log_model=LogModel.from_metadata(metadata))


def attach_model_mac(shapes: SensorShapes, shapes_part: dict, channels: Sequence,
                     params: ArmParameters, theta2: float | None, kp: object,
                     metadata: Mapping[str, object]) -> list[str]:
    """The MAC of each identified shape against the closed-loop model's shapes at the
    sensor positions (filled into ``shapes_part``, the JSON of the shapes), or the note why
    there is none.

    Parameters
    ----------
    shapes : SensorShapes
        The identified shapes.
    shapes_part : dict
        Their JSON (``"modes"`` in the order of ``shapes.modes``), updated in place.
    channels : sequence
        The record's channels (``role``, ``name``, ``position``).
    params : ArmParameters
        The arm.
    theta2 : float or None
        Elbow angle [rad], None when unknown.
    kp : object
        The shoulder servo gain as given [V/rad]; the elbow gain is the header's
        ``kp2_v_per_rad`` (the model the record was made with).
    metadata : mapping
        The record's header.

    Returns
    -------
    list of str
        The notes: how the MAC was taken, or why it was not.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> from flexarm import default_parameters
    >>> tip = SimpleNamespace(role="output", name="tip", position=None)
    >>> notes = attach_model_mac(None, {}, [tip], default_parameters(), 0.0, 8.7, {})
    >>> notes[0].split(" (")[0]
    'no MAC against the model: no position for tip'
    """
    outputs = [c for c in channels if c.role == "output"]
    missing = [c.name for c in outputs if c.position is None]
    if missing:
        return [f"no MAC against the model: no position for {', '.join(missing)} "
                "(--position COLUMN=linkN:X or a position.COLUMN header line)"]
    if theta2 is None:
        return ["no MAC against the model: the elbow angle is unknown (header "
                "elbow_angle_deg or --theta2)"]
    if servo_gain(kp) is None:
        return ["no MAC against the model: the shoulder servo gain is unknown (header "
                "kp_v_per_rad or --kp)"]
    kp2 = metadata.get("kp2_v_per_rad")   # the header's: the model the record was made with
    gain = (float(kp), float(kp2)) if isinstance(kp2, int | float) and kp2 > 0 else float(kp)
    found = mac_against_model(shapes, params, theta2,
                              [c.position for c in outputs], kp=gain,
                              log_model=LogModel.from_metadata(metadata))
    for entry, match in zip(shapes_part["modes"], found, strict=True):
        if match is not None:
            entry.update(match)
    shapes_part["model_compared"] = True
    return [f"MAC against the closed-loop model at theta2 = {math.degrees(theta2):g} deg, "
            f"K_P = {gain} V/rad, at the sensor positions (absolute transverse acceleration "
            "of each point, rigid rotations included); each mode against the closed-loop "
            "mode nearest in frequency, when it is also the fitted mode nearest to that one "
            "(else no MAC)"]
