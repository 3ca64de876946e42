"""The result of a calibration: estimates, intervals, fit statistics, residuals.

:class:`CalibrationResult` is what :func:`flexarm.calibrate.calibrate` returns: a table of the
estimates (:meth:`~CalibrationResult.to_dataframe`), a JSON-ready summary
(:meth:`~CalibrationResult.to_dict`), the parameter file
(:meth:`~CalibrationResult.write_parameters`), the model's band on an angle grid
(:meth:`~CalibrationResult.band`) and its figures (:meth:`~CalibrationResult.plot`, drawn in
:mod:`flexarm.calibrate.figures`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy import stats

from flexarm.calibrate.diagnosis import Diagnosis
from flexarm.calibrate.model import model_frequencies_hz
from flexarm.calibrate.names import DAMPING, with_values
from flexarm.formatting import finite_json
from flexarm.parameters import ArmParameters

if TYPE_CHECKING:  # annotations only: matplotlib is imported where it is drawn
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["CalibrationResult"]


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """The outcome of :func:`calibrate`.

    Attributes
    ----------
    names : tuple of str
        Canonical free parameters (``link1.flexural_rigidity``, ..., ``damping_ratio``).
    labels : tuple of str
        Their short names (``EI1``, ...).
    start, estimate : numpy.ndarray
        Starting values and estimates [SI units of each parameter]; an estimate is NaN when
        the data cannot identify the parameter (see ``identifiability``).
    std_error : numpy.ndarray
        Standard errors, ``estimate * sigma_log`` with ``sigma_log`` from the covariance of
        the log-parameters (linearised; see ``covariance_scaled``; times ``widening`` when
        the fit is rejected).
    ci95 : numpy.ndarray, shape (n, 2)
        95% intervals ``estimate * exp(+-1.96 sigma_log)`` (normal in log-parameter space);
        when the fit is rejected, widened (``widened``, ``interval_note``).
    covariance_log : numpy.ndarray
        Covariance of the log-parameters ln p [-], (J_w^T J_w)^-1 with the weighted
        Jacobian J_w (times chi^2/dof when ``covariance_scaled``, times ``widening``^2 when
        widened); NaN in the rows and columns of an unidentified parameter.
    correlation : numpy.ndarray
        Correlation matrix of the estimates.
    singular_values : numpy.ndarray
        Singular values of the weighted Jacobian in relative parameter units, descending: a
        direction with singular value s is determined to a relative standard error 1/s.
    singular_vectors : numpy.ndarray
        Right singular vectors, one per column, in the order of ``singular_values``.
    identifiable : bool
        False when some direction is determined worse than ``max_relative_sigma``.
    identifiability : tuple of str
        One sentence per unidentified direction, naming the parameters involved.
    residuals : pandas.DataFrame
        Every input row with ``model_mode`` (1-based, <NA> when spurious), ``model_hz``,
        ``residual_hz`` (measured minus model), ``residual_percent``, ``residual_sigma``
        and ``status`` (``"fitted"`` or ``"spurious"``).
    missing_modes : tuple of (theta2_deg, kp, mode)
        Model modes up to the highest fitted mode with no measured frequency.
    chi_square : float
        sum of squared weighted residuals of the fitted rows at the estimate.
    dof : int
        Fitted rows minus free parameters.
    p_value : float
        P(chi^2_dof >= chi_square) (scipy.stats.chi2.sf).
    alpha : float
        Level below which the fit is rejected.
    verdict : str
        A sentence: whether the model explains the data, with chi^2, dof and p.
    params_start, params : ArmParameters
        The parameters before and after (unidentified ones left at their start values).
    model : str
        ``"exact"`` or ``"closed_loop"``.
    damping_ratio : float
        Structural damping ratio used (estimated when free).
    elbow_stiffness : float
        Elbow stiffness of the model [N m/rad].
    covariance_scaled : bool
        Whether the covariance was multiplied by chi^2/dof.
    n_model_evaluations : int
        Evaluations of the model at all configurations (Jacobian columns included).
    n_outer_iterations : int
        Match-then-fit rounds.
    n_modes : int
        Modes per configuration in the model.
    closed_loop_modes : int
        Free-hub modes in the closed-loop model.
    widened : bool
        True when the chi-square test rejects the model and the intervals are therefore
        widened by the fit's own evidence (docs/calibration.md, section 4).
    widening : float
        Factor applied to the standard errors: the Birge ratio sqrt(chi^2/dof) when widened
        (1 when not, or when ``covariance_scaled`` already applied it) [-].
    ci95_unwidened : numpy.ndarray, shape (n, 2)
        The statistical 95% intervals before widening (equal to ``ci95`` when not widened).
    interval_note : str
        How the intervals were obtained, in words.
    diagnosis : tuple of Diagnosis
        Parameters not freed, best first: how much freeing each would lower chi^2 (empty
        when the fit is accepted, unless asked for).
    notes : tuple of str
        What the fit assumed or left out, in words (the model chosen by ``auto``, a sigma
        floor, candidates the diagnosis could not try).
    sigma_floor : float
        Relative floor applied to the standard errors of the frequencies [-].
    score_p_value : float or None
        p-value of the best score test of the parameters not freed, Bonferroni-corrected
        over the parameters tried (None when the diagnosis did not run).
    """

    names: tuple[str, ...]
    labels: tuple[str, ...]
    start: np.ndarray
    estimate: np.ndarray
    std_error: np.ndarray
    ci95: np.ndarray
    covariance_log: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    singular_vectors: np.ndarray
    identifiable: bool
    identifiability: tuple[str, ...]
    residuals: pd.DataFrame
    missing_modes: tuple[tuple[float, float | None, int], ...]
    chi_square: float
    dof: int
    p_value: float
    alpha: float
    verdict: str
    params_start: ArmParameters
    params: ArmParameters
    model: str
    damping_ratio: float
    elbow_stiffness: float
    covariance_scaled: bool
    n_model_evaluations: int
    n_outer_iterations: int
    n_modes: int
    closed_loop_modes: int = 8
    widened: bool = False
    widening: float = 1.0
    ci95_unwidened: np.ndarray | None = None
    interval_note: str = "statistical: linearised covariance of the weighted fit"
    diagnosis: tuple[Diagnosis, ...] = ()
    notes: tuple[str, ...] = ()
    sigma_floor: float = 0.0
    score_p_value: float | None = None

    @property
    def fit_accepted(self) -> bool:
        """True when neither the chi-square test nor the score test of the parameters not
        freed (``score_p_value``) rejects the model at level ``alpha``."""
        return bool(self.p_value >= self.alpha
                    and (self.score_p_value is None or self.score_p_value >= self.alpha))

    @property
    def rejected(self) -> pd.DataFrame:
        """The input rows rejected as spurious (matching no model mode)."""
        return self.residuals[self.residuals["status"] == "spurious"]

    def to_dataframe(self) -> pd.DataFrame:
        """One row per free parameter: start, estimate, std_error, 95% interval, change, and
        ``interval`` (``"widened"`` when the chi-square test rejected the model, else
        ``"statistical"``)."""
        return pd.DataFrame({
            "parameter": self.labels, "name": self.names, "start": self.start,
            "estimate": self.estimate, "std_error": self.std_error,
            "ci95_low": self.ci95[:, 0], "ci95_high": self.ci95[:, 1],
            "change_percent": 100.0 * (self.estimate / self.start - 1.0),
            "interval": "widened" if self.widened else "statistical",
        })

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary (parameters, fit statistics, residuals, identifiability).

        The parameter and residual rows and the unwidened intervals give a missing or
        non-finite value as None; the correlation keeps NaN where a parameter is not
        identified (a JSON writer such as ``flexarm.cli``'s then says it wrote null).
        """
        return {"model": self.model, "parameters": _records(self.to_dataframe()),
                "correlation": self.correlation.tolist(),
                "singular_values": self.singular_values.tolist(),
                "identifiable": self.identifiable,
                "identifiability": list(self.identifiability),
                "chi_square": self.chi_square, "dof": self.dof, "p_value": self.p_value,
                "fit_accepted": self.fit_accepted, "score_p_value": self.score_p_value,
                "verdict": self.verdict,
                "covariance_scaled": self.covariance_scaled,
                "intervals": {"widened": self.widened, "widening": self.widening,
                              "method": self.interval_note,
                              "unwidened": finite_json(self._unwidened())[0]},
                "diagnosis": [d.to_dict() for d in self.diagnosis],
                "sigma_floor": self.sigma_floor, "calibration_notes": list(self.notes),
                "residuals": _records(self.residuals),
                "missing_modes": [list(m) for m in self.missing_modes],
                "n_model_evaluations": self.n_model_evaluations}

    def _unwidened(self) -> np.ndarray:
        return self.ci95 if self.ci95_unwidened is None else self.ci95_unwidened

    def parameter_changes(self) -> dict[str, dict[str, float]]:
        """The ArmParameters keys to write as a TOML-shaped mapping
        (:func:`flexarm.calibrate.parameter_file.parameter_changes`)."""
        from flexarm.calibrate.parameter_file import parameter_changes

        return parameter_changes(self)

    def write_parameters(self, path: str | Path, *, provenance: Sequence[str] = (),
                         accept_rejected: bool = False) -> Path:
        """Write a parameter TOML with the changed keys, atomically; refused for a rejected
        fit unless ``accept_rejected`` (:func:`flexarm.calibrate.parameter_file.
        write_parameter_file`, which documents ``path`` and ``provenance``)."""
        from flexarm.calibrate.parameter_file import write_parameter_file

        return write_parameter_file(self, path, provenance=provenance,
                                    accept_rejected=accept_rejected)

    def band(self, theta2: np.ndarray, kp: float | None = None, *, coverage: float = 0.95
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Model before, after, and the after-model's half-width band on an angle grid [Hz].

        The band is linearised: ``z sqrt(diag(J_theta C J_theta^T))`` with J_theta the
        derivative of the frequencies on the grid with respect to the log-parameters
        (forward differences, step 1e-6) and C = ``covariance_log`` (widened with it when
        the fit is rejected). When a parameter is unidentified (NaN in C) the band is NaN:
        its variance is unknown, not zero.

        Parameters
        ----------
        theta2 : array_like
            Elbow angles [rad].
        kp : float, optional
            Shoulder gain [V/rad]; None for the clamped shoulder.
        coverage : float
            Two-sided coverage of the band (0.95: z = 1.96).
        """
        theta2 = np.asarray(theta2, float)
        gains = None if kp is None else np.full(theta2.shape, float(kp))
        before = self._frequencies(self.params_start, self._start_zeta(), theta2, gains)
        x = np.log(np.where(np.isfinite(self.estimate), self.estimate, self.start))
        def at(x_log: np.ndarray) -> np.ndarray:
            return self._frequencies(*with_values(self.params_start, self.names, np.exp(x_log)),
                                     theta2, gains, default_zeta=self.damping_ratio)

        after = at(x)
        step = 1e-6
        jac = np.empty((*after.shape, x.size))
        for j in range(x.size):
            xs = x.copy()
            xs[j] += step
            jac[..., j] = (at(xs) - after) / step
        cov = self.covariance_log
        z = stats.norm.ppf(0.5 + coverage / 2)
        if not np.all(np.isfinite(cov)):
            # an unidentified parameter has no variance (not a zero one): the after-model's
            # uncertainty is unknown, and the band is NaN rather than too narrow
            return before, after, np.full(after.shape, np.nan)
        var = np.einsum("...i,ij,...j->...", jac, cov, jac)
        return before, after, z * np.sqrt(np.maximum(var, 0.0))

    def _start_zeta(self) -> float:
        if DAMPING in self.names:
            return float(self.start[self.names.index(DAMPING)])
        return self.damping_ratio

    def _frequencies(self, params, zeta, theta2, kp, default_zeta=None):
        zeta = default_zeta if zeta is None else zeta
        return model_frequencies_hz(params, theta2, kp, n_modes=self.n_modes, model=self.model,
                                    damping_ratio=0.0 if zeta is None else zeta,
                                    elbow_stiffness=self.elbow_stiffness,
                                    closed_loop_modes=self.closed_loop_modes)

    def plot(self, ax: Axes | None = None, *, n_angles: int = 46) -> Axes:
        """Frequency against elbow angle: measurements, model before and after, 95% band
        (:func:`flexarm.calibrate.plot_calibration`, on ``ax`` or a Figure of its own, over
        ``n_angles`` angles); returns the axes drawn on."""
        from flexarm.calibrate.figures import plot_calibration

        return plot_calibration(self, ax, n_angles=n_angles)

    def plot_figure(self, fig: Figure | None = None, *, n_angles: int = 46) -> Figure:
        """:meth:`plot` above, and per mode the deviation from the after-model in per cent
        below, where the error bars and the band (a fraction of a per cent) can be seen; on
        ``fig`` or a Figure of its own (Agg canvas, no pyplot state)."""
        from flexarm.calibrate.figures import plot_calibration_figure

        return plot_calibration_figure(self, fig, n_angles=n_angles)


def _records(frame: pd.DataFrame) -> list[dict[str, object]]:
    """The rows of ``frame`` as plain values, a missing or non-finite value as None."""
    rows = frame.astype(object).where(frame.notna(), None).to_dict("records")
    return finite_json(rows)[0]
