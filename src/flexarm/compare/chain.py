"""Identified resonances against the model of an arm of N links with a servo per joint.

The N-link counterpart of :func:`flexarm.compare.compare_identification`, in its layout
(:class:`flexarm.compare.Comparison`): each model mode's exact frequency with every joint
locked and the shoulder clamped, with every joint held by its servo's stiffness (eq. A3)
and the closed loop's pole (:func:`flexarm.chain_statespace.servo_chain_model`), beside the
identified peak and fit, matched as the two-link comparison matches them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from flexarm import servo
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import ChainParameters
from flexarm.chain_statespace import servo_chain_model
from flexarm.compare.frequencies import (
    Comparison,
    _errors,
    _resonances,
    _unmatched_mode_note,
    match_modes,
)
from flexarm.errors import ParameterError

__all__ = ["chain_closed_loop_hz", "compare_chain_identification"]

#: Free modes of the closed loop when the log header names none: the two-link comparison's
#: converged count (12), the N rigid-body modes included.
CONVERGED_MODES = 12


def chain_closed_loop_hz(params: ChainParameters, joint_angles: Sequence[float],
                         kp: Sequence[float], *, n_modes: int = CONVERGED_MODES,
                         damping_ratio: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies [Hz] and damping ratios of the closed loop's oscillatory poles.

    Returns
    -------
    frequency_hz, damping_ratio : ndarray
        |s| / 2 pi and -Re s / |s| of each pole pair with Im s > 0, by frequency.
    """
    model = servo_chain_model(params, joint_angles, kp, n_modes=n_modes,
                              damping_ratio=damping_ratio)
    poles = np.linalg.eigvals(model.a)
    upper = poles[poles.imag > 1e-9 * np.max(np.abs(poles))]
    order = np.argsort(np.abs(upper))
    upper = upper[order]
    return np.abs(upper) / (2 * math.pi), -upper.real / np.abs(upper)


def compare_chain_identification(identification, params: ChainParameters,
                                 joint_angles: Sequence[float], kp: Sequence[float], *,
                                 n_model_modes: int | None = None,
                                 damping_ratio: float = 0.0,
                                 metadata: Mapping[str, object] | None = None,
                                 ) -> Comparison:
    """Identified peaks and fits against the N-link closed loop at ``joint_angles``.

    Parameters
    ----------
    identification : flexarm.identify.Identification
    params : ChainParameters
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad].
    kp : sequence of N floats
        The servos' gains K_P [V/rad].
    n_model_modes : int, optional
        Free modes of the closed loop (the log header's ``n_modes``; default
        :data:`CONVERGED_MODES`).
    damping_ratio : float
        Structural damping of the closed loop's flexible modes [-] (the header's).
    metadata : mapping, optional
        The log header (its ``links`` must agree with ``params``).

    Returns
    -------
    Comparison
        ``theta2`` is theta2 (0 for one link, which has no joint angle: a note says so).
    """
    n_links = params.n_links
    angles = np.asarray(joint_angles, dtype=float).reshape(-1)
    gains = [float(k) for k in kp]
    links = None if metadata is None else metadata.get("links")
    if links is not None and links != n_links:
        raise ParameterError(f"{params.source}: {n_links} links, but the log header says "
                             f"links = {links}")
    peaks, fits = identification.peaks, identification.fits
    ident_hz = np.array([f.frequency_hz for f in fits] if fits
                        else [p.frequency_hz for p in peaks])
    n_loop = CONVERGED_MODES if n_model_modes is None else int(n_model_modes)
    loop_hz, loop_zeta = chain_closed_loop_hz(params, angles, gains, n_modes=n_loop,
                                              damping_ratio=damping_ratio)
    n = max(3, len(peaks))
    while n < loop_hz.size and ident_hz.size and np.nanmax(ident_hz) > 1.2 * loop_hz[n - 1]:
        n += 1
    config = angles.reshape(1, -1)
    clamped = chain_eigenfrequencies(params, config, n).frequency_hz[0]
    stiffness = [servo.servo_stiffness(params.motor(j + 1), g) for j, g in enumerate(gains)]
    hinged = chain_eigenfrequencies(params, config, n, joint_stiffness=stiffness
                                    ).frequency_hz[0]
    loop_of = match_modes(loop_hz, clamped)
    hinged_of = match_modes(hinged, clamped)
    reference = [clamped[j] if loop_of[j] is None else loop_hz[loop_of[j]] for j in range(n)]
    resonance_of = match_modes(ident_hz, np.array(reference))
    bin_hz = identification.estimate.resolution_hz
    rows, notes = [], []
    if n_links == 1:
        notes.append("one link: no joint angle (theta2_deg 0 stands for none)")
    for j in range(n):
        i = resonance_of[j]
        peak = None if i is None or i >= len(peaks) else float(peaks[i].frequency_hz)
        fit = None if i is None or i >= len(fits) else fits[i]
        loop = None if loop_of[j] is None else float(loop_hz[loop_of[j]])
        fit_f = None if fit is None else fit.frequency_hz
        rows.append({
            "mode": j + 1,
            "exact_clamped_hz": float(clamped[j]),
            "exact_spring_hinged_hz": (None if hinged_of[j] is None
                                       else float(hinged[hinged_of[j]])),
            "closed_loop_hz": loop,
            "closed_loop_damping_ratio": (None if loop_of[j] is None
                                          else float(loop_zeta[loop_of[j]])),
            "peak_hz": peak, "fit_hz": fit_f,
            "fit_ci95_hz": None if fit is None else list(fit.ci95_hz),
            "fit_damping_ratio": None if fit is None else fit.damping_ratio,
            "peak_vs_clamped": _errors(peak, float(clamped[j]), bin_hz),
            "fit_vs_clamped": _errors(fit_f, float(clamped[j]), bin_hz),
            "peak_vs_closed_loop": _errors(peak, loop, bin_hz),
            "fit_vs_closed_loop": _errors(fit_f, loop, bin_hz),
        })
        if i is None:
            notes.append(_unmatched_mode_note(identification, j, loop_of[j] is not None,
                                              float(reference[j])))
    resonances = _resonances(resonance_of, ident_hz, notes)
    loop_name = (f"closed loop of {n_links} link{'s' if n_links > 1 else ''}, a servo per "
                 f"joint (K_P = {', '.join(f'{g:g}' for g in gains)} V/rad), {n_loop} free "
                 f"modes{' as in the log header' if n_model_modes is not None else ''}, "
                 f"damping ratio {damping_ratio:g}")
    return Comparison(float(angles[0]) if angles.size else 0.0, gains[0], bin_hz, loop_name,
                      None, tuple(rows), tuple(resonances), tuple(notes),
                      gains[1] if n_links == 2 else None)
