"""Identified resonances against what the model predicts at the same elbow angle.

Three model references are set beside each identified resonance (docs/servo.md explains
which one a measurement should match):

* the exact undamped eigenfrequencies with a **clamped** shoulder (the paper's Figure 3);
* the exact undamped eigenfrequencies with the **spring-hinged** shoulder of eq. (A3),
  k1 = N_g K_m K_P / R_a, when the servo gain is known;
* the **closed-loop poles** of the servo-in-the-loop model (A1-A2, back-EMF damping
  included), natural frequency and damping ratio, when the servo gain is known.

Errors are given in Hz, in per cent and in frequency bins of the estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flexarm.modes import eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.servo import servo_stiffness

__all__ = ["ModelFrequencies", "compare_identification", "match_modes", "model_frequencies"]


@dataclass(frozen=True)
class ModelFrequencies:
    """Model references at one configuration.

    Attributes
    ----------
    theta2 : float
        Elbow angle [rad].
    kp : float or None
        Shoulder servo gain K_P [V/rad] (None: unknown, only the clamped reference).
    clamped_hz : ndarray
        Exact eigenfrequencies, clamped shoulder [Hz].
    spring_hinged_hz : ndarray or None
        Exact eigenfrequencies, shoulder spring k1 from A3 [Hz].
    closed_loop_hz, closed_loop_damping : ndarray or None
        Oscillatory closed-loop poles: natural frequency [Hz] and damping ratio [-].
    """

    theta2: float
    kp: float | None
    clamped_hz: np.ndarray
    spring_hinged_hz: np.ndarray | None
    closed_loop_hz: np.ndarray | None
    closed_loop_damping: np.ndarray | None


def model_frequencies(params: ArmParameters, theta2: float, kp: float | None = None, *,
                      n_modes: int = 3, n_model_modes: int = 12) -> ModelFrequencies:
    """The clamped, spring-hinged and closed-loop frequencies at ``theta2`` [rad].

    Parameters
    ----------
    params : ArmParameters
    theta2 : float
        Elbow angle [rad].
    kp : float, optional
        Shoulder servo gain K_P [V/rad]; None gives only the clamped reference.
    n_modes : int
        Exact modes to report.
    n_model_modes : int
        Free-hub modes kept in the closed-loop model (12 converge modes 1-3 to < 1e-6).
    """
    clamped = eigenfrequencies(params, theta2, n_modes).frequency_hz[0]
    if kp is None:
        return ModelFrequencies(theta2, None, clamped, None, None, None)
    from flexarm.statespace import closed_loop, closed_loop_poles  # the servo layer

    hinged = eigenfrequencies(params, theta2, n_modes + 1,
                              shoulder_stiffness=servo_stiffness(params.motor1, kp))
    poles = closed_loop_poles(closed_loop(params, theta2, kp, n_modes=n_model_modes))
    keep = poles.frequency_hz <= 1.5 * clamped[-1]
    return ModelFrequencies(theta2, kp, clamped, hinged.frequency_hz[0],
                            poles.frequency_hz[keep], poles.damping_ratio[keep])


def match_modes(identified_hz: np.ndarray, model_hz: np.ndarray,
                max_ratio: float = 1.5) -> list[int | None]:
    """For each model frequency, the index of the nearest identified one (or None).

    Nearness is the ratio of the frequencies; each identified frequency serves one model
    mode at most (closest pairs first) and only within a factor ``max_ratio``.

    Parameters
    ----------
    identified_hz : array_like
        Identified frequencies [Hz].
    model_hz : array_like
        Model frequencies [Hz].
    max_ratio : float
        Largest accepted ratio between matched frequencies [-].
    """
    identified_hz = np.asarray(identified_hz, float)
    pairs = sorted((abs(math.log(f / m)), j, i) for j, m in enumerate(model_hz)
                   for i, f in enumerate(identified_hz) if f > 0 and m > 0)
    result: list[int | None] = [None] * len(model_hz)
    used: set[int] = set()
    for distance, j, i in pairs:
        if distance > math.log(max_ratio) or result[j] is not None or i in used:
            continue
        result[j] = i
        used.add(i)
    return result


def _errors(value: float | None, reference: float | None, bin_hz: float) -> dict:
    if value is None or reference is None or not math.isfinite(reference):
        return {"hz": None, "percent": None, "bins": None}
    diff = value - reference
    return {"hz": diff, "percent": 100.0 * diff / reference, "bins": diff / bin_hz}


def compare_identification(identification, params: ArmParameters, theta2: float, *,
                           kp: float | None = None, n_modes: int | None = None) -> dict:
    """Identified peaks and fits against the model at ``theta2`` [rad], as a plain dict.

    Parameters
    ----------
    identification : flexarm.identify.Identification
    params : ArmParameters
    theta2 : float
        Elbow angle of the record [rad].
    kp : float, optional
        Shoulder servo gain of the record [V/rad]; without it only the clamped reference.
    n_modes : int, optional
        Model modes to compare (default: the number of identified peaks, at least 3).

    Returns
    -------
    dict
        ``{"theta2_deg", "kp_v_per_rad", "resolution_hz", "modes": [{"mode",
        "exact_clamped_hz", "exact_spring_hinged_hz", "closed_loop_hz",
        "closed_loop_damping_ratio", "peak_hz", "fit_hz", "fit_ci95_hz", "fit_damping_ratio",
        "peak_vs_clamped", "fit_vs_clamped", "fit_vs_closed_loop", ...}]}`` with each
        ``*_vs_*`` entry ``{"hz", "percent", "bins"}``.
    """
    peaks = identification.peaks
    fits = identification.fits
    n = n_modes or max(3, len(peaks))
    model = model_frequencies(params, theta2, kp, n_modes=n)
    bin_hz = identification.estimate.resolution_hz
    peak_hz = np.array([p.frequency_hz for p in peaks])
    fit_hz = np.array([f.frequency_hz for f in fits])
    peak_of = match_modes(peak_hz, model.clamped_hz)
    fit_of = match_modes(fit_hz, model.clamped_hz)
    loop_of = (match_modes(model.closed_loop_hz, model.clamped_hz)
               if model.closed_loop_hz is not None else [None] * n)
    hinged_of = (match_modes(model.spring_hinged_hz, model.clamped_hz)
                 if model.spring_hinged_hz is not None else [None] * n)
    rows = []
    for j in range(n):
        peak = None if peak_of[j] is None else float(peak_hz[peak_of[j]])
        fit = None if fit_of[j] is None else fits[fit_of[j]]
        loop = None if loop_of[j] is None else float(model.closed_loop_hz[loop_of[j]])
        hinged = (None if hinged_of[j] is None
                  else float(model.spring_hinged_hz[hinged_of[j]]))
        clamped = float(model.clamped_hz[j])
        fit_f = None if fit is None else fit.frequency_hz
        rows.append({
            "mode": j + 1,
            "exact_clamped_hz": clamped,
            "exact_spring_hinged_hz": hinged,
            "closed_loop_hz": loop,
            "closed_loop_damping_ratio": (None if loop_of[j] is None else
                                          float(model.closed_loop_damping[loop_of[j]])),
            "peak_hz": peak,
            "fit_hz": fit_f,
            "fit_ci95_hz": None if fit is None else list(fit.ci95_hz),
            "fit_damping_ratio": None if fit is None else fit.damping_ratio,
            "peak_vs_clamped": _errors(peak, clamped, bin_hz),
            "fit_vs_clamped": _errors(fit_f, clamped, bin_hz),
            "peak_vs_closed_loop": _errors(peak, loop, bin_hz),
            "fit_vs_closed_loop": _errors(fit_f, loop, bin_hz),
        })
    return {"theta2_deg": math.degrees(theta2), "kp_v_per_rad": kp,
            "resolution_hz": bin_hz, "modes": rows}
