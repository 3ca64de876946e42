"""Diagnosis of a fit: which parameter not freed would explain the residuals.

Each parameter not freed is scored by the score (Lagrange-multiplier) test [1]: the drop of
chi^2 the Gauss-Newton step with it freed as well predicts, one model evaluation each. The
best are refitted with it freed, to give the chi^2 they actually reach
(docs/calibration.md, section 4).

References
----------
.. [1] Y. Bard, *Nonlinear Parameter Estimation*, Academic Press, 1974.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from flexarm.calibrate.names import (
    DAMPING,
    LINK_KEYS,
    MOTOR_KEYS,
    join_names,
    parameter_label,
    parameter_value,
    with_values,
)
from flexarm.errors import IdentificationError, ModelError, ParameterError, SolverError
from flexarm.formatting import finite_json
from flexarm.parameters import ArmParameters

if TYPE_CHECKING:
    from flexarm.calibrate.result import CalibrationResult

__all__ = ["Diagnosis"]

@dataclass(frozen=True)
class Diagnosis:
    """A parameter not freed, scored by how much freeing it would lower chi^2.

    Attributes
    ----------
    parameter : str
        Short name (``tip_inertia1``).
    name : str
        Canonical name (``link1.tip_inertia``, or ``damping_ratio``).
    model_value : float
        Its value in the fitted model [SI].
    chi_square_linear : float
        chi^2 the score test predicts with it freed (the Gauss-Newton step from the estimate,
        linearised) [-].
    value_linear : float
        The value that step gives it [SI].
    equivalent : tuple of str
        Other parameters not freed whose effect on these frequencies is the same (their
        columns of the weighted Jacobian are parallel): the data cannot tell them apart.
    chi_square_refit, dof_refit, p_value_refit : float, int, float or None
        chi^2, degrees of freedom and p-value of the fit refitted with it freed as well; None
        when not refitted.
    value_refit : float or None
        Its estimate in that refit [SI].
    refit_note : str or None
        Why a refit gave no result (the library's sentence).
    """

    parameter: str
    name: str
    model_value: float
    chi_square_linear: float
    value_linear: float
    equivalent: tuple[str, ...] = ()
    chi_square_refit: float | None = None
    dof_refit: int | None = None
    p_value_refit: float | None = None
    value_refit: float | None = None
    refit_note: str | None = None

    @property
    def chi_square_if_freed(self) -> float:
        """The refit's chi^2 when refitted, else the score test's prediction."""
        return self.chi_square_linear if self.chi_square_refit is None else \
            self.chi_square_refit

    def to_dict(self) -> dict[str, object]:
        """JSON-ready (NaN and None as None)."""
        return finite_json({
            "parameter": self.parameter, "name": self.name, "model_value": self.model_value,
            "chi_square_if_freed": self.chi_square_if_freed,
            "chi_square_linear": self.chi_square_linear, "value_linear": self.value_linear,
            "equivalent": list(self.equivalent), "refitted": self.chi_square_refit is not None,
            "chi_square_refit": self.chi_square_refit, "dof_refit": self.dof_refit,
            "p_value_refit": self.p_value_refit, "value_refit": self.value_refit,
            "refit_note": self.refit_note})[0]


def diagnosis_candidates(params: ArmParameters, free: Sequence[str], model: str, has_gain: bool,
                elbow_stiffness: float) -> tuple[list[str], list[str]]:
    """Parameters the diagnosis tries, and those left out because they are zero.

    Only what can enter the model's frequencies: the links' keys; the shoulder motor's where
    some configuration has a gain (it enters as the servo's spring and damper, eqs. A1-A3);
    the elbow hub inertia only with a finite elbow stiffness (with a locked elbow it
    multiplies a rotation that vanishes); the elbow motor never (the elbow is a locked joint or
    the given stiffness); the structural damping ratio with the closed-loop model.
    """
    names = [f"link{n}.{key}" for n in (1, 2) for key in LINK_KEYS]
    if has_gain:
        names += [f"motor1.{key}" for key in MOTOR_KEYS]
    if not math.isfinite(elbow_stiffness) and "link2.hub_inertia" in names:
        names.remove("link2.hub_inertia")
    if model == "closed_loop" and has_gain:
        names.append(DAMPING)
    names = [n for n in names if n not in free]
    zero = [n for n in names if n != DAMPING and not parameter_value(params, n) > 0]
    return [n for n in names if n not in zero], zero


def score_test(jac: np.ndarray, r: np.ndarray, columns: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Score (Lagrange-multiplier) test of adding each column to a least-squares fit.

    Parameters
    ----------
    jac : numpy.ndarray, shape (n, p)
        Weighted Jacobian of the fit at its solution.
    r : numpy.ndarray, shape (n,)
        Weighted residuals (model - data) / sigma there.
    columns : numpy.ndarray, shape (n, q)
        Weighted Jacobian columns of the candidates.

    Returns
    -------
    drop : numpy.ndarray, shape (q,)
        Decrease of chi^2 the Gauss-Newton step with the candidate freed predicts,
        (g_perp^T r)^2 / (g_perp^T g_perp), g_perp the column with the fitted directions
        projected out (NaN where g_perp vanishes: no effect, or none the free parameters
        cannot already give).
    step : numpy.ndarray, shape (q,)
        That step of the candidate, -(g_perp^T r) / (g_perp^T g_perp).
    perp : numpy.ndarray, shape (n, q)
        The projected columns g_perp.

    Notes
    -----
    The score test's statistic [1]: at the solution J^T r = 0, so freeing one more parameter
    with column g lowers the linearised chi^2 by exactly this amount.
    """
    q, _ = np.linalg.qr(jac)
    perp = columns - q @ (q.T @ columns)
    norm2 = np.sum(perp**2, axis=0)
    scale = np.sum(columns**2, axis=0)
    dot = perp.T @ r
    usable = norm2 > 1e-12 * np.maximum(scale, np.finfo(float).tiny)
    with np.errstate(invalid="ignore", divide="ignore"):
        drop = np.where(usable, dot**2 / norm2, np.nan)
        step = np.where(usable, -dot / norm2, np.nan)
    return drop, step, perp


def _parallel_groups(perp: np.ndarray, order: Sequence[int], tol: float = 1e-6
                     ) -> dict[int, list[int]]:
    """Candidates (indices in ``order``, best first) grouped by parallel projected columns."""
    unit = perp / np.maximum(np.linalg.norm(perp, axis=0), np.finfo(float).tiny)
    groups: dict[int, list[int]] = {}
    for i in order:
        for lead in groups:
            if abs(float(unit[:, lead] @ unit[:, i])) > 1 - tol:
                groups[lead].append(i)
                break
        else:
            groups[i] = []
    return groups


#: Absolute step of the structural damping ratio in the diagnosis (it is often zero) [-].
_DAMPING_STEP = 1e-3


def score_candidates(tried: Sequence[str], params_fit: ArmParameters, zeta_fit: float,
                      jac: np.ndarray, r0: np.ndarray, sigma_rows: np.ndarray,
                      model_rows: Callable[[ArmParameters, float | None], np.ndarray],
                      step: float) -> tuple[tuple[Diagnosis, ...], int, list[str]]:
    """Score test of each parameter in ``tried``: entries best first, how many were scored,
    notes."""
    notes: list[str] = []
    base = model_rows(params_fit, None)
    columns, kept, start = [], [], []
    failed, no_effect = [], []
    for name in tried:
        if name == DAMPING:
            value, arm, zeta, h = zeta_fit, params_fit, zeta_fit + _DAMPING_STEP, _DAMPING_STEP
        else:
            value = parameter_value(params_fit, name)
            arm, zeta, h = with_values(params_fit, [name], [value * math.exp(step)])[0], None, step
        try:
            hz = model_rows(arm, zeta)
        except (ParameterError, SolverError, ModelError):
            failed.append(parameter_label(name))
            continue
        if not np.all(np.isfinite(hz)):
            failed.append(parameter_label(name))
            continue
        columns.append((hz - base) / h / sigma_rows)
        kept.append(name)
        start.append(value)
    if failed:
        notes.append(f"diagnosis: {join_names(failed)} not scored (the model lost a mode when "
                     "each was changed)")
    if not kept:
        return (), 0, notes
    drop, gn_step, perp = score_test(jac, r0, np.column_stack(columns))
    chi_square = float(np.sum(r0**2))
    entries: dict[int, Diagnosis] = {}
    for i, name in enumerate(kept):
        if not np.isfinite(drop[i]):
            no_effect.append(parameter_label(name))
            continue
        if name == DAMPING:
            value = start[i] + gn_step[i]
            if value < 0:  # the step asks for negative damping: no physical improvement
                value, drop[i] = 0.0, 0.0
        else:
            value = start[i] * math.exp(gn_step[i])
        entries[i] = Diagnosis(parameter=parameter_label(name), name=name,
                               model_value=float(start[i]),
                               chi_square_linear=max(chi_square - float(drop[i]), 0.0),
                               value_linear=float(value))
    if no_effect:
        notes.append(f"diagnosis: {join_names(no_effect)}: no effect on these frequencies that the "
                     "free parameters cannot already give")
    order = sorted(entries, key=lambda i: -drop[i])
    ranked = [replace(entries[lead], equivalent=tuple(entries[i].parameter for i in others))
              for lead, others in _parallel_groups(perp, order).items()]
    return tuple(ranked), len(entries), notes


def refit_best(ranked: Sequence[Diagnosis], refit: Callable[[str, float], CalibrationResult],
                n_refits: int, progress: Callable[[str], None] | None
                ) -> tuple[tuple[Diagnosis, ...], CalibrationResult | None]:
    """Refit the best ``n_refits`` entries; the entries re-ranked (by the refit's chi^2
    where refitted), and the refit with the lowest chi^2 (None without one)."""
    ranked = list(ranked)
    refits: list[CalibrationResult] = []
    for k, entry in enumerate(ranked[:n_refits]):
        if entry.name == DAMPING and entry.value_linear <= 0:
            ranked[k] = replace(entry, refit_note="not refitted: the score test asks for "
                                "negative damping")
            continue
        if entry.name == DAMPING:
            first = entry.value_linear
        else:  # the Gauss-Newton step, at most a factor 5, as the refit's start
            ratio = min(max(entry.value_linear / entry.model_value, 0.2), 5.0)
            first = entry.model_value * ratio
        if progress is not None:
            progress(f"diagnosis: refit with {entry.parameter} free as well")
        try:
            result = refit(entry.name, first)
        except (IdentificationError, ParameterError, SolverError, ModelError) as exc:
            ranked[k] = replace(entry, refit_note=f"refit failed: {exc}")
            continue
        refits.append(result)
        ranked[k] = replace(entry, chi_square_refit=result.chi_square, dof_refit=result.dof,
                            p_value_refit=result.p_value,
                            value_refit=float(result.estimate[-1]))
    ranked.sort(key=lambda d: d.chi_square_if_freed)
    best = min(refits, key=lambda r: r.chi_square) if refits else None
    return tuple(ranked), best


def diagnosis_sentence(entry: Diagnosis, chi_square: float, alpha: float) -> str:
    """"the residual pattern is best explained by X: chi^2 A -> B if freed (...)"."""
    if entry.chi_square_refit is not None:
        value = entry.value_refit
        how = "refitted"
        if entry.p_value_refit is not None and entry.p_value_refit < alpha:
            how += ", still rejected"
    else:
        value, how = entry.value_linear, "score test, linearised"
    change = (f"{entry.parameter} {100 * (value / entry.model_value - 1):+.3g} %"
              if entry.model_value > 0 else f"{entry.parameter} = {value:.3g}")
    also = (f"; equally {join_names(list(entry.equivalent))}, which the data cannot tell from it"
            if entry.equivalent else "")
    return (f"the residual pattern is best explained by {entry.parameter}: chi^2 "
            f"{chi_square:.3g} -> {entry.chi_square_if_freed:.3g} if freed ({how}: {change}"
            f"{also})")
