"""The fit: free parameters of the arm by weighted nonlinear least squares on frequencies.

    minimise  chi^2(x) = sum_i ((f_model,i(p(x)) - f_i) / sigma_i)^2,    p_j = p_start,j exp(x_j)

Mode matching (:func:`flexarm.compare.match_modes`) pairs each row with a model mode and is
redone after every fit until the accepted set repeats; the covariance, the chi-square test,
the identifiability check (:mod:`~flexarm.calibrate.identifiability`), the diagnosis of a
rejected fit (:mod:`~flexarm.calibrate.diagnosis`) and the widening of its intervals (the
Birge ratio and the best refit) follow. docs/calibration.md explains each step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from scipy import optimize, stats

from flexarm.calibrate.diagnosis import (
    Diagnosis,
    diagnosis_candidates,
    diagnosis_sentence,
    refit_best,
    score_candidates,
)
from flexarm.calibrate.identifiability import identifiability
from flexarm.calibrate.model import choose_model, model_frequencies_hz
from flexarm.calibrate.names import (
    DAMPING,
    join_names,
    parameter_label,
    parameter_value,
    resolve_parameter,
    with_values,
)
from flexarm.calibrate.result import CalibrationResult
from flexarm.calibrate.tables import check_table
from flexarm.compare import match_modes
from flexarm.errors import IdentificationError, ParameterError, SolverError
from flexarm.parameters import ArmParameters

__all__ = ["calibrate"]

#: Free parameters stay within a factor 20 of their start values (in ln p).
#: Free parameters stay within a factor 20 of their start values (in ln p).
_LOG_BOUND = math.log(20.0)


def calibrate(table: pd.DataFrame, free: Sequence[str], params: ArmParameters, *,
              model: str = "auto", start: Mapping[str, float] | None = None,
              damping_ratio: float = 0.0, elbow_stiffness: float = math.inf,
              k_sigma: float = 5.0, rel_window: float = 0.05, max_ratio: float = 1.5,
              alpha: float = 0.01, max_relative_sigma: float = 1.0,
              scale_covariance: bool = False, on_unidentifiable: str = "raise",
              closed_loop_modes: int = 8, max_outer: int = 8, diff_step: float = 1e-6,
              sigma_floor: float = 0.0, diagnose: bool | None = None,
              diagnose_refits: int = 1, candidates: Sequence[str] | None = None,
              progress: Callable[[str], None] | None = None) -> CalibrationResult:
    """Estimate free parameters of the arm from identified frequencies (weighted NLS).

    Parameters
    ----------
    table : pandas.DataFrame
        Columns :data:`TABLE_COLUMNS` (see :func:`read_frequency_table`): elbow angle [deg],
        shoulder gain [V/rad] (NaN: clamped shoulder), model mode number (1-based; <NA>:
        unknown), frequency [Hz] and its standard error [Hz].
    free : sequence of str
        Parameters to estimate, by any name :func:`resolve_parameter` accepts.
    params : ArmParameters
        The model; its values are the starting point and hold the fixed parameters.
    model : {"auto", "exact", "closed_loop"}
        Model of configurations with a known gain (see :func:`model_frequencies_hz`).
        ``"auto"`` (default, as ``flexarm calibrate``): ``"closed_loop"`` when some row has
        a gain (what a servo-driven rig measures), else ``"exact"``; ``notes`` says which.
    start : mapping, optional
        Starting values of some free parameters (by any accepted name), overriding
        ``params`` (and ``damping_ratio``).
    damping_ratio : float
        Structural modal damping of the closed-loop model (start value when freed) [-].
    elbow_stiffness : float
        Elbow stiffness of the model [N m/rad]; inf locks the elbow.
    k_sigma, rel_window : float
        Gate of the mode matching (:func:`flexarm.compare.match_modes`): a frequency f
        matches a model mode f_model when |ln(f / f_model)| <= ln(1 + rel_window) +
        k_sigma * frequency_std_hz / f, about ``k_sigma * frequency_std_hz + rel_window *
        f_model`` in Hz.
    max_ratio : float
        Gate of the first match from the starting values (frequency ratio), before the robust
        pre-fit; wide so that starting values tens of per cent off still pair the modes.
    alpha : float
        Level of the chi-square test: the fit is rejected when p < alpha.
    max_relative_sigma : float
        A direction of the log-parameters whose standard error exceeds this is not
        identified (1.0: not even the factor e is known).
    scale_covariance : bool
        Multiply the covariance by chi^2/dof (for standard errors that are known only up to a
        common factor). Default False: ``frequency_std_hz`` are taken as the true standard errors.
    on_unidentifiable : {"raise", "report"}
        ``"raise"``: refuse with an IdentificationError whose message is the sentence naming
        the inseparable parameters. ``"report"``: return a result with NaN for them.
    closed_loop_modes : int
        Free-hub modes in the closed-loop model.
    max_outer : int
        Most match-then-fit rounds.
    diff_step : float
        Forward-difference step of the Jacobian in log-parameters (relative step) [-].
    sigma_floor : float
        Relative floor of the standard errors: each ``frequency_std_hz`` is raised to at least
        ``sigma_floor * frequency_hz`` (0.001 for 0.1 %; default 0: the table's values) [-].
    diagnose : bool, optional
        Rank the parameters not freed by how much freeing each would lower chi^2
        (``diagnosis``, a score test: one model evaluation each). Default None: the score
        test always (a significant one, Bonferroni over the parameters tried, rejects the
        model as the chi-square test does), the refits only when the model is rejected.
        True: refit even when accepted; False: no diagnosis.
    diagnose_refits : int
        How many of the best-ranked parameters are refitted (freed along with ``free``) to
        give the chi^2 they actually reach; the others carry the score test's prediction.
    candidates : sequence of str, optional
        Parameters the diagnosis tries; default every parameter that can enter the model's
        frequencies and is not zero (the links' keys, the shoulder motor's where a gain is
        known, the damping ratio in the closed-loop model).
    progress : callable, optional
        Called with one line of text per round.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ParameterError
        An unknown parameter name, a parameter freed twice, a zero start value (log space),
        the damping ratio freed with the exact model, or a bad option.
    IdentificationError
        Too few matched frequencies for the free parameters, a parameter that drives the
        model out of its physical range, or (``on_unidentifiable="raise"``) parameters the
        data cannot separate.

    Notes
    -----
    The fit is ``scipy.optimize.least_squares`` (trust region reflective) on
    x = ln(p / p_start), with residuals (f_model - f) / sigma. Matching first pairs each row
    with a model mode at the starting values (numbered rows with their own mode, others with
    the nearest mode within a factor ``max_ratio``) and runs a robust pre-fit (``soft_l1``,
    scale 3 sigma) so that a wrong pairing or a spurious peak cannot pull it far; then rows
    are re-matched with the strict gate and refitted with the ordinary quadratic loss until
    the accepted set repeats. The covariance, chi-square and p-value are those of the last,
    ordinary weighted least-squares fit on the accepted rows, so they have their textbook
    meaning.

    When the chi-square test rejects the model, the statistical intervals are known to be
    too narrow: the standard errors are multiplied by the Birge ratio sqrt(chi^2/dof), the
    parameters not freed are ranked by the score test (the drop of chi^2 the Gauss-Newton
    step with each one freed predicts; the best ``diagnose_refits`` refitted), and each
    interval is extended to cover the interval of the best refit: the estimate if the missing
    parameter the residuals point to were freed. ``widened`` and ``interval_note`` say so.

    Examples
    --------
    >>> import numpy as np
    >>> import pandas as pd
    >>> from flexarm import default_parameters
    >>> from flexarm.calibrate import calibrate, model_frequencies_hz

    A rig whose link 1 is 5 % softer and whose payload is 10 % heavier than Table 2, measured
    at three angles (clamped shoulder) with a standard error of 0.1 % on each frequency:

    >>> table2 = default_parameters()
    >>> rig = table2.replace(link1__flexural_rigidity=0.95 * table2.link1.flexural_rigidity,
    ...                      link2__tip_mass=1.10 * table2.link2.tip_mass)
    >>> angles_deg = [0.0, 45.0, 90.0]
    >>> f = model_frequencies_hz(rig, np.radians(angles_deg), n_modes=3).ravel()
    >>> sigma = 1e-3 * f
    >>> measured = f + sigma * np.random.default_rng(0).standard_normal(f.size)
    >>> table = pd.DataFrame({"theta2_deg": np.repeat(angles_deg, 3), "kp_v_per_rad": np.nan,
    ...                       "mode": np.tile([1, 2, 3], 3), "frequency_hz": measured,
    ...                       "frequency_std_hz": sigma})
    >>> result = calibrate(table, ["EI1", "payload"], table2)
    >>> result.to_dataframe()[["parameter", "change_percent"]].round(1)
       parameter  change_percent
    0        EI1            -5.0
    1  tip_mass2             9.9
    >>> (100 * result.std_error / result.estimate).round(1)  # relative standard errors [%]
    array([0.2, 0.4])
    >>> result.fit_accepted, result.dof, round(result.chi_square, 1)
    (True, 7, 3.1)
    >>> columns = ["theta2_deg", "model_mode", "residual_sigma", "status"]
    >>> result.residuals[columns].head(3).round(1)
       theta2_deg  model_mode  residual_sigma  status
    0         0.0           1            -0.4  fitted
    1         0.0           2            -0.3  fitted
    2         0.0           3             0.6  fitted

    A parameter the data cannot see (the shoulder motor's torque constant, with the shoulder
    clamped) is refused before any fit, in words:

    >>> calibrate(table, ["EI1", "torque_constant1"], table2)
    Traceback (most recent call last):
    ...
    flexarm.errors.IdentificationError: not identifiable: the frequencies do not depend on
    torque_constant1 (in this model and these configurations): it cannot be estimated; fix it
    """
    if on_unidentifiable not in ("raise", "report"):
        raise ParameterError(f"on_unidentifiable = {on_unidentifiable!r}: must be 'raise' or "
                             "'report'")
    if not (math.isfinite(sigma_floor) and 0.0 <= sigma_floor < 1.0):
        raise ParameterError(f"sigma_floor = {sigma_floor!r}: must be a fraction in [0, 1) "
                             "(0.001 for 0.1 %)")
    if not (isinstance(diagnose_refits, int) and diagnose_refits >= 0):
        raise ParameterError(f"diagnose_refits = {diagnose_refits!r}: must be a whole "
                             "number >= 0")
    table = check_table(table)
    has_gain = bool(table["kp_v_per_rad"].notna().any())
    model, model_note = choose_model(model, has_gain)
    notes: list[str] = [] if model_note is None else [model_note]
    if sigma_floor > 0:
        notes.append(_apply_sigma_floor(table, sigma_floor))
    names = _free_names(free, model)
    labels = tuple(parameter_label(n) for n in names)
    overrides = {resolve_parameter(k): float(v) for k, v in (start or {}).items()}
    for key in overrides:
        if key not in names:
            raise ParameterError(f"start: {key} is not a free parameter")
    if DAMPING in overrides:
        damping_ratio = overrides.pop(DAMPING)
    params0, _ = with_values(params, list(overrides), list(overrides.values()))
    p_start = np.array([damping_ratio if n == DAMPING else parameter_value(params0, n)
                        for n in names])
    for label, value in zip(labels, p_start):
        if not value > 0:
            raise ParameterError(f"free: {label} starts at {float(value)!r}; parameters are "
                                 "fitted as logarithms, give a positive start value")

    theta = np.radians(table["theta2_deg"].to_numpy())
    gains = table["kp_v_per_rad"].to_numpy()
    configs = pd.DataFrame({"t": theta, "k": np.nan_to_num(gains, nan=-1.0)})
    keys, groups = np.unique(configs.to_numpy(), axis=0, return_inverse=True)
    groups = groups.ravel()
    cfg_theta = keys[:, 0]
    cfg_kp = np.where(keys[:, 1] < 0, np.nan, keys[:, 1])
    numbered = table["mode"].dropna()
    # one model mode beyond the data, for unnumbered rows to be matched against (and not
    # forced onto the highest mode); numbered rows need only their own modes
    top_numbered = int(numbered.max()) if len(numbered) else 0
    n_modes = top_numbered if len(numbered) == len(table) else max(top_numbered, 3) + 1
    f = table["frequency_hz"].to_numpy()
    sigma = table["frequency_std_hz"].to_numpy()
    counter = [0]

    def frequencies(x: np.ndarray) -> np.ndarray:
        counter[0] += 1
        values = p_start * np.exp(x)
        try:
            arm, zeta = with_values(params0, names, values)
            return model_frequencies_hz(arm, cfg_theta, cfg_kp, n_modes=n_modes, model=model,
                                        damping_ratio=damping_ratio if zeta is None else zeta,
                                        elbow_stiffness=elbow_stiffness,
                                        closed_loop_modes=closed_loop_modes)
        except (ParameterError, SolverError) as exc:
            detail = ", ".join(f"{lb} = {v:.4g}" for lb, v in zip(labels, values))
            raise IdentificationError(f"the model became unphysical during the fit at {detail}: "
                                      f"{exc}") from None

    def residual_fn(rows: np.ndarray, modes: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
        def fn(x: np.ndarray) -> np.ndarray:
            model_hz = frequencies(x)[groups[rows], modes]
            if not np.all(np.isfinite(model_hz)):
                bad = rows[~np.isfinite(model_hz)][0]
                raise IdentificationError(
                    f"row {bad + 1}: the {model} model lost mode {modes[rows == bad][0] + 1} at "
                    f"theta2 = {table['theta2_deg'].iloc[bad]:g} deg during the fit")
            return (model_hz - f[rows]) / sigma[rows]
        return fn

    def jacobian(fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray,
                 r0: np.ndarray | None = None) -> np.ndarray:
        """Forward differences in ln p: one model evaluation per free parameter."""
        r0 = fn(x) if r0 is None else r0
        return np.column_stack([(fn(x + diff_step * e) - r0) / diff_step
                                for e in np.eye(x.size)])

    def cached(fn: Callable[[np.ndarray], np.ndarray]):
        """fn and its Jacobian, sharing the evaluation at x (least_squares asks for both)."""
        last: dict[str, Any] = {}

        def value(x):
            last["x"], last["r"] = np.array(x, float), fn(x)
            return last["r"]

        def jac(x):
            same = "x" in last and np.array_equal(last["x"], x)
            return jacobian(fn, x, last["r"] if same else None)
        return value, jac

    def fit(x0: np.ndarray, assigned: np.ndarray, loss: str) -> optimize.OptimizeResult:
        # the robust pre-fit only has to bring the model near enough for the strict match
        tol = 1e-3 if loss != "linear" else 1e-8
        rows = np.flatnonzero(assigned >= 0)
        if rows.size <= len(names):
            if first_match[0] is not None and np.sum(first_match[0] >= 0) > len(names):
                raise IdentificationError(
                    f"only {rows.size} of {len(table)} frequencies stay within the matching "
                    f"gate of a model mode with {', '.join(labels)} free: the model cannot "
                    "come near the data with these parameters (free others, or check that "
                    "the frequencies are this arm's)")
            raise IdentificationError(
                f"{rows.size} matched frequencies for {len(names)} free parameter(s) "
                f"({', '.join(labels)}): need more frequencies than unknowns")
        value, jac = cached(residual_fn(rows, assigned[rows]))
        # robust scale: the median residual at the start (at least 3 sigma), so that the
        # pre-fit is least squares for the bulk of the rows and L1 for the outliers
        scale = max(3.0, float(np.median(np.abs(value(x0))))) if loss != "linear" else 1.0
        limit = np.full(x0.size, _LOG_BOUND)  # a factor 20 either way from the start
        return optimize.least_squares(value, x0, jac=jac, bounds=(-limit, limit), loss=loss,
                                      f_scale=scale, method="trf", x_scale=1.0, xtol=tol,
                                      ftol=tol, gtol=tol, max_nfev=100)

    first_match: list[np.ndarray | None] = [None]  # the wide first pairing, for messages

    def at_bound(x: np.ndarray) -> None:
        if np.any(np.abs(x) > _LOG_BOUND * (1 - 1e-6)):
            j = int(np.argmax(np.abs(x)))
            raise IdentificationError(
                f"{labels[j]} ran to a factor 20 from its start value: the model cannot fit "
                "the data physically with these parameters")

    # first pairing at the starting values, wide gate, then a robust pre-fit
    x = np.zeros(len(names))
    model0 = frequencies(x)
    assigned = _match(table, model0, groups, max_ratio=max_ratio, k_sigma=0.0)
    first_match[0] = assigned
    if on_unidentifiable == "raise":
        # the weighted Jacobian depends on the parameters and the sigmas, not on the measured
        # values: an exact invariance (a scaling, a parameter without effect) shows at the
        # start already, and is refused before a fit that could only wander along it
        rows0 = np.flatnonzero(assigned >= 0)
        if rows0.size > len(names):
            sentences = identifiability(jacobian(residual_fn(rows0, assigned[rows0]), x),
                                        labels, max_relative_sigma).sentences
            if sentences:
                raise IdentificationError("not identifiable: " + "; ".join(sentences))
    strict = _match(table, model0, groups, max_ratio=1.0 + rel_window, k_sigma=k_sigma)
    if not np.array_equal(assigned, strict):  # some pairing is in doubt: robust pre-fit
        x = fit(x, assigned, "soft_l1").x
        at_bound(x)  # before the strict match, which a runaway parameter would empty
    assigned = _match(table, frequencies(x), groups, max_ratio=1.0 + rel_window,
                      k_sigma=k_sigma)
    for outer in range(1, max_outer + 1):
        sol = fit(x, assigned, "linear")
        x = sol.x
        rematched = _match(table, frequencies(x), groups, max_ratio=1.0 + rel_window,
                           k_sigma=k_sigma)
        if progress is not None:
            progress(f"round {outer}: {int(np.sum(assigned >= 0))} frequencies fitted, "
                     f"chi^2 = {2 * sol.cost:.4g}")
        if np.array_equal(rematched, assigned):
            break
        assigned = rematched
    at_bound(x)

    rows = np.flatnonzero(assigned >= 0)
    # the Jacobian at the solution itself (least_squares' own may date from an earlier
    # iterate): forward differences in ln p
    fn = residual_fn(rows, assigned[rows])
    r0 = fn(x)
    jac = jacobian(fn, x)
    chi_square = float(np.sum(r0**2))
    dof = int(rows.size - len(names))
    p_value = float(stats.chi2.sf(chi_square, dof))
    ident = identifiability(jac, labels, max_relative_sigma)
    s, vt, sentences, involved = ident.singular_values, ident.vt, ident.sentences, ident.involved
    if sentences and on_unidentifiable == "raise":
        raise IdentificationError("not identifiable: " + "; ".join(sentences))
    cov = ident.covariance_log()
    scale = chi_square / dof if scale_covariance and dof > 0 else 1.0
    cov = cov * scale
    sd_log = np.sqrt(np.diag(cov))
    values = p_start * np.exp(x)
    nan_mask = np.zeros(len(names), bool)
    nan_mask[list(involved)] = True
    estimate = np.where(nan_mask, np.nan, values)

    kept = np.where(nan_mask, p_start, values)
    params_after, zeta_after = with_values(params0, names, kept)
    final_hz = frequencies(x)
    residuals = _residual_frame(table, groups, assigned, final_hz)
    missing = []
    top = int(assigned.max()) + 1 if rows.size else 0
    for g in range(len(keys)):
        have = set(assigned[(groups == g) & (assigned >= 0)])
        for m in range(top):
            if m not in have:
                kp = None if np.isnan(cfg_kp[g]) else float(cfg_kp[g])
                missing.append((float(np.degrees(cfg_theta[g])), kp, m + 1))
    verdict = _verdict(chi_square, dof, p_value, alpha, residuals)

    # diagnosis: the score test of every parameter not freed (cheap: one model evaluation
    # each); a significant one rejects the model even when the overall chi^2 test does not
    diagnosis: tuple[Diagnosis, ...] = ()
    best_refit: CalibrationResult | None = None
    score_p = None
    if diagnose is not False and sentences:
        notes.append("diagnosis: not run, some free parameters are not identified")
    elif diagnose is not False:
        params_fit, zeta_fit = with_values(params0, names, values)
        zeta_fit = damping_ratio if zeta_fit is None else zeta_fit

        def model_rows(arm: ArmParameters, zeta: float | None) -> np.ndarray:
            counter[0] += 1
            hz = model_frequencies_hz(
                arm, cfg_theta, cfg_kp, n_modes=n_modes, model=model,
                damping_ratio=zeta_fit if zeta is None else zeta,
                elbow_stiffness=elbow_stiffness, closed_loop_modes=closed_loop_modes)
            return hz[groups[rows], assigned[rows]]

        if candidates is None:
            tried, zero = diagnosis_candidates(params_fit, names, model, has_gain, elbow_stiffness)
            if zero:
                notes.append("diagnosis: " + join_names([parameter_label(n) for n in zero])
                             + " not tried (zero in the model: no relative change)")
        else:
            tried = [n for n in dict.fromkeys(resolve_parameter(c) for c in candidates)
                     if n not in names]
        if progress is not None:
            progress(f"diagnosis: score test of {len(tried)} parameters not freed")
        diagnosis, n_scored, more = score_candidates(tried, params_fit, zeta_fit, jac, r0,
                                                      sigma[rows], model_rows, diff_step)
        notes += more
        if diagnosis:
            # Bonferroni over the parameters scored: under a right model each drop of chi^2
            # is chi^2 with 1 dof
            score_best = diagnosis[0]
            best_drop = chi_square - score_best.chi_square_linear
            score_p = min(1.0, n_scored * float(stats.chi2.sf(best_drop, 1)))
    rejected = p_value < alpha or (score_p is not None and score_p < alpha)
    if diagnosis and (rejected or diagnose):
        def refit(name: str, value: float) -> CalibrationResult:
            first = dict(zip(names, values, strict=True))
            return calibrate(
                table, [*names, name], params0, model=model, start={**first, name: value},
                damping_ratio=damping_ratio, elbow_stiffness=elbow_stiffness,
                k_sigma=k_sigma, rel_window=rel_window, max_ratio=max_ratio, alpha=alpha,
                max_relative_sigma=max_relative_sigma, scale_covariance=scale_covariance,
                closed_loop_modes=closed_loop_modes, max_outer=max_outer,
                diff_step=diff_step, diagnose=False, progress=None)

        diagnosis, best_refit = refit_best(diagnosis, refit, diagnose_refits, progress)

    # a rejected fit: the frequency_std_hz do not describe the misfit; widen by the fit's own
    # evidence, at least the Birge ratio
    widening = (max(1.0, math.sqrt(chi_square / dof)) if rejected and not scale_covariance
                else 1.0)
    cov = cov * widening**2
    z95 = 1.959963984540054
    ci95_unwidened = np.column_stack([estimate * np.exp(-z95 * sd_log),
                                      estimate * np.exp(z95 * sd_log)])
    sd_log = sd_log * widening
    std_error = np.where(nan_mask, np.nan, values * sd_log)
    ci95 = np.column_stack([estimate * np.exp(-z95 * sd_log), estimate * np.exp(z95 * sd_log)])
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd_log, sd_log)
    corr[nan_mask, :] = np.nan
    corr[:, nan_mask] = np.nan
    cov[nan_mask, :] = np.nan
    cov[:, nan_mask] = np.nan

    interval_note = "statistical: linearised covariance of the weighted fit" + (
        ", scaled by chi^2/dof" if scale_covariance else "")
    if rejected:
        why = ("the chi-square test rejects the model" if p_value < alpha else
               f"freeing {score_best.parameter} would lower chi^2 by "
               f"{best_drop:.3g} (score test, p = "
               f"{score_p:.2g} over the {n_scored} parameters tried): the model lacks it")
        if p_value >= alpha:
            verdict = (f"chi^2 = {chi_square:.4g} for {dof} degrees of freedom (p = "
                       f"{p_value:.3g}) passes the chi-square test, but {why}")
        ci95, interval_note, verdict = _widened(
            ci95, why, verdict, widening=widening, scale_covariance=scale_covariance,
            best_refit=best_refit, diagnosis=diagnosis, chi_square=chi_square, alpha=alpha)
    return CalibrationResult(
        names=tuple(names), labels=labels, start=p_start, estimate=estimate,
        std_error=std_error, ci95=ci95, covariance_log=cov, correlation=corr,
        singular_values=s, singular_vectors=vt.T, identifiable=not sentences,
        identifiability=tuple(sentences), residuals=residuals, missing_modes=tuple(missing),
        chi_square=chi_square, dof=dof, p_value=p_value, alpha=alpha, verdict=verdict,
        params_start=params0, params=params_after, model=model,
        damping_ratio=damping_ratio if zeta_after is None else zeta_after,
        elbow_stiffness=float(elbow_stiffness), covariance_scaled=bool(scale_covariance),
        n_model_evaluations=counter[0], n_outer_iterations=outer, n_modes=n_modes,
        closed_loop_modes=closed_loop_modes, widened=bool(rejected), widening=widening,
        score_p_value=score_p,
        ci95_unwidened=ci95_unwidened, interval_note=interval_note, diagnosis=diagnosis,
        notes=tuple(notes), sigma_floor=float(sigma_floor))


def _residual_frame(table: pd.DataFrame, groups: np.ndarray, assigned: np.ndarray,
                    model_hz: np.ndarray) -> pd.DataFrame:
    out = table.copy()
    ok = assigned >= 0
    mhz = np.full(len(table), np.nan)
    mhz[ok] = model_hz[groups[ok], assigned[ok]]
    out["model_mode"] = pd.array(np.where(ok, assigned + 1, 0), dtype="Int64")
    out.loc[~ok, "model_mode"] = pd.NA
    out["model_hz"] = mhz
    out["residual_hz"] = out["frequency_hz"] - mhz
    out["residual_percent"] = 100.0 * out["residual_hz"] / mhz
    out["residual_sigma"] = out["residual_hz"] / out["frequency_std_hz"]
    out["status"] = np.where(ok, "fitted", "spurious")
    return out


def _verdict(chi_square: float, dof: int, p_value: float, alpha: float,
             residuals: pd.DataFrame) -> str:
    head = f"chi^2 = {chi_square:.4g} for {dof} degrees of freedom (p = {p_value:.3g})"
    fitted = residuals[residuals["status"] == "fitted"]
    if p_value >= alpha:
        return f"{head}: the model explains the data within their standard errors"
    worst = fitted.loc[fitted["residual_sigma"].abs().idxmax()]
    return (f"{head}: the model cannot explain the data (rejected at the {alpha:g} level; "
            f"chi^2/dof = {chi_square / max(dof, 1):.3g}); the largest residual is "
            f"{worst['residual_sigma']:+.3g} sigma ({worst['residual_percent']:+.3g} %) for "
            f"mode {int(worst['model_mode'])} at theta2 = {worst['theta2_deg']:g} deg: a feature "
            "the model lacks, or standard errors that are too small")


def _match(table: pd.DataFrame, model_hz: np.ndarray, groups: np.ndarray, *,
           max_ratio: float, k_sigma: float) -> np.ndarray:
    """Model mode index (0-based) of each row, -1 where spurious.

    Per configuration, :func:`flexarm.compare.match_modes` (closest first within the gate
    ln(max_ratio) + k_sigma sigma / f; a numbered row only with its own mode, and before the
    unnumbered ones; each model mode takes one row at most).
    """
    f = table["frequency_hz"].to_numpy()
    sigma = table["frequency_std_hz"].to_numpy()
    stated = [None if pd.isna(m) else int(m) for m in table["mode"]]
    assigned = np.full(f.size, -1)
    for g in np.unique(groups):
        rows = np.flatnonzero(groups == g)
        of = match_modes(f[rows], model_hz[g], max_ratio=max_ratio,
                         frequency_std_hz=sigma[rows], k_sigma=k_sigma,
                         modes=[stated[i] for i in rows])
        for j, i in enumerate(of):
            if i is not None:
                assigned[rows[i]] = j
    return assigned


def _apply_sigma_floor(table: pd.DataFrame, sigma_floor: float) -> str:
    """Raise each standard error of ``table`` (in place) to ``sigma_floor`` times its
    frequency; the note that says what changed."""
    floor = sigma_floor * table["frequency_hz"].to_numpy()
    sigma = table["frequency_std_hz"].to_numpy()
    raised = sigma < floor
    if not np.any(raised):
        return f"sigma floor {100 * sigma_floor:g} %: no standard error below it"
    factor = float(np.max(floor[raised] / sigma[raised]))
    table["frequency_std_hz"] = np.maximum(sigma, floor)
    return (f"sigma floor {100 * sigma_floor:g} %: {int(raised.sum())} of {len(table)} "
            f"standard errors raised to {100 * sigma_floor:g} % of their frequency (by up to a "
            f"factor {factor:.3g})")


def _free_names(free: Sequence[str], model: str) -> list[str]:
    """The canonical names of the free parameters, each once, checked against the model."""
    names = [resolve_parameter(n) for n in free]
    if not names:
        raise ParameterError("free: no parameter to estimate")
    dupes = {n for n in names if names.count(n) > 1}
    if dupes:
        raise ParameterError(f"free: {', '.join(sorted(dupes))} given twice")
    if DAMPING in names and model != "closed_loop":
        raise ParameterError("free: damping_ratio enters only model='closed_loop'")
    return names


def _widened(ci95: np.ndarray, why: str, verdict: str, *, widening: float,
             scale_covariance: bool, best_refit: CalibrationResult | None,
             diagnosis: Sequence[Diagnosis], chi_square: float, alpha: float
             ) -> tuple[np.ndarray, str, str]:
    """A rejected fit's intervals extended to the best refit's, the note saying how they
    were widened, and the verdict with the diagnosis."""
    parts = []
    if widening > 1:
        parts.append(f"standard errors multiplied by the Birge ratio sqrt(chi^2/dof) = "
                     f"{widening:.3g}")
    elif scale_covariance:
        parts.append("standard errors already scaled by chi^2/dof")
    if best_refit is not None:
        k = ci95.shape[0]
        ci95 = np.column_stack([np.fmin(ci95[:, 0], best_refit.ci95[:k, 0]),
                                np.fmax(ci95[:, 1], best_refit.ci95[:k, 1])])
        parts.append(f"each 95 % interval extended to cover that of the refit with "
                     f"{best_refit.labels[-1]} free (chi^2 = {best_refit.chi_square:.4g} "
                     f"for {best_refit.dof} dof)")
    interval_note = f"widened, because {why}: " + "; ".join(parts or ["none"])
    if diagnosis:
        verdict += "; " + diagnosis_sentence(diagnosis[0], chi_square, alpha)
    verdict += "; intervals widened (" + ", ".join(
        (["Birge ratio"] if widening > 1 else [])
        + ([f"the refit with {best_refit.labels[-1]} free"] if best_refit is not None
           else [])) + ")"
    return ci95, interval_note, verdict
