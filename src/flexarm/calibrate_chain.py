"""Calibrate one link's flexural rigidity EI of an N-link arm from identified frequencies.

A weighted least-squares fit of one parameter: the identified natural frequencies f_k
(with standard deviations s_k) against the model's, matched mode by mode at the start value
(:func:`flexarm.compare.match_modes`) and kept so. The model is the closed loop of
:func:`flexarm.chain_statespace.servo_chain_model` (its oscillatory poles' |s| / 2 pi, what
the identification's modal fit estimates), the arm with every joint held by its servo's
stiffness (``spring_hinged``, eq. A3) or every joint locked and the shoulder clamped
(``clamped``). The parameter is fitted as ln EI (it is positive); its standard deviation
is the Gauss-Newton one, 1 / sqrt(J^T W J) with J = d f / d EI at the estimate, and the
95 % interval EI_hat +- 1.96 std. When the frequencies disagree with the model beyond their
errors (chi-square p-value below ``alpha``), the interval is widened by sqrt(chi^2 / dof)
and a note says so; with one frequency there is no such check (a note says so).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm import servo, validation
from flexarm.chain import chain_eigenfrequencies
from flexarm.chain_parameters import ChainParameters
from flexarm.compare import match_modes
from flexarm.compare.chain import CONVERGED_MODES, chain_closed_loop_hz
from flexarm.errors import ModelError, ParameterError

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["CHAIN_MODELS", "ChainCalibration", "calibrate_chain_ei",
           "chain_frequencies_from_logs"]

#: The models a calibration can fit.
CHAIN_MODELS = ("closed_loop", "spring_hinged", "clamped")
_Z95 = 1.959963984540054


@dataclass(frozen=True)
class ChainCalibration:
    """A calibrated flexural rigidity and how well the frequencies support it.

    Attributes
    ----------
    link : int
        The link whose EI was fitted.
    start : float
        EI the fit started at (the parameter file's) [N m^2].
    estimate, std : float
        Fitted EI and its standard deviation [N m^2] (widened when the fit is rejected).
    ci95 : tuple of float
        estimate +- 1.96 std [N m^2].
    frequency_hz, frequency_std_hz : ndarray
        The identified frequencies fitted and their standard deviations [Hz].
    model_hz : ndarray
        The model's frequencies at the estimate [Hz], one per identified frequency.
    mode : tuple of int
        The model mode (1-based, in frequency order of the model) each was matched to.
    chi_square : float
        sum ((f_k - model_k) / s_k)^2 at the estimate.
    dof : int
        Frequencies less one.
    p_value : float or None
        P(chi^2_dof > chi_square); None without a degree of freedom.
    model : str
        One of :data:`CHAIN_MODELS`.
    notes : tuple of str
    """

    link: int
    start: float
    estimate: float
    std: float
    ci95: tuple[float, float]
    frequency_hz: np.ndarray
    frequency_std_hz: np.ndarray
    model_hz: np.ndarray
    mode: tuple[int, ...]
    chi_square: float
    dof: int
    p_value: float | None
    model: str
    notes: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """The JSON layout of ``flexarm calibrate`` for an N-link arm."""
        return {"parameter": f"link{self.link}.flexural_rigidity",
                "start": self.start, "estimate": self.estimate, "std": self.std,
                "ci95": list(self.ci95), "model": self.model,
                "frequencies": [{"mode": m, "frequency_hz": float(f),
                                 "frequency_std_hz": float(s), "model_hz": float(g)}
                                for m, f, s, g in zip(self.mode, self.frequency_hz,
                                                      self.frequency_std_hz, self.model_hz,
                                                      strict=True)],
                "chi_square": self.chi_square, "dof": self.dof, "p_value": self.p_value,
                "notes": list(self.notes)}

    def plot(self, ax: Axes | None = None) -> Axes:
        """Identified frequencies (with 95 % bars) over the model's at the estimate [%]."""
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(6, 3.5)).subplots()
        rel = 100 * (self.frequency_hz / self.model_hz - 1)
        bars = 100 * _Z95 * self.frequency_std_hz / self.model_hz
        ax.errorbar(self.mode, rel, yerr=bars, fmt="o", capsize=4, label="identified")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xticks(list(self.mode))
        ax.set_xlabel("model mode")
        ax.set_ylabel("identified / model - 1 [%]")
        half = 100 * _Z95 * self.std / self.estimate
        ax.set_title(f"EI{self.link} = {self.estimate:.6g} N m$^2$ $\\pm$ {half:.2g} % (95 %), "
                     f"start {self.start:.6g}")
        return ax


def _model_hz(params: ChainParameters, angles: np.ndarray, kp, model: str, n: int,
              n_modes: int, damping_ratio: float) -> np.ndarray:
    if model == "closed_loop":
        hz, _ = chain_closed_loop_hz(params, angles, kp, n_modes=n_modes,
                                     damping_ratio=damping_ratio)
        return hz[:n]
    stiffness = None
    if model == "spring_hinged":
        stiffness = [servo.servo_stiffness(params.motor(j + 1), g) for j, g in enumerate(kp)]
    return chain_eigenfrequencies(params, angles.reshape(1, -1), n,
                                  joint_stiffness=stiffness).frequency_hz[0]


def calibrate_chain_ei(frequency_hz: Sequence[float], frequency_std_hz: Sequence[float],
                       params: ChainParameters, joint_angles: Sequence[float],
                       kp: Sequence[float] | None = None, *, link: int = 1,
                       model: str = "closed_loop", n_modes: int = CONVERGED_MODES,
                       damping_ratio: float = 0.0, alpha: float = 0.01) -> ChainCalibration:
    """Fit link ``link``'s EI to identified natural frequencies.

    Parameters
    ----------
    frequency_hz, frequency_std_hz : sequence of float
        Identified natural frequencies [Hz] and their standard deviations [Hz] (> 0).
    params : ChainParameters
        The arm; the fit starts at its EI of ``link``.
    joint_angles : sequence of N - 1 floats
        theta2 ... thetaN [rad] of the records.
    kp : sequence of N floats, optional
        The servos' gains [V/rad]; needed for ``closed_loop`` and ``spring_hinged``.
    link : int
        The link whose EI is fitted (1 to N).
    model : {"closed_loop", "spring_hinged", "clamped"}
    n_modes : int
        Free modes of the closed loop (its log's header ``n_modes``).
    damping_ratio : float
        The closed loop's structural damping [-].
    alpha : float
        Significance of the chi-square check, below which the interval is widened.

    Returns
    -------
    ChainCalibration

    Raises
    ------
    ParameterError
        Bad arguments (lengths, a non-positive std, an unknown model).
    ModelError
        A frequency matches no model mode, or the fit does not converge.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.chain_parameters import ChainParameters
    >>> from flexarm import default_parameters
    >>> arm = ChainParameters.from_arm(default_parameters())
    >>> truth = arm.replace_link(1, flexural_rigidity=0.18)
    >>> f = chain_eigenfrequencies(truth, np.zeros((1, 1)), 2).frequency_hz[0]
    >>> fit = calibrate_chain_ei(f, 1e-3 * f, arm, [0.0], model="clamped")
    >>> round(fit.estimate, 4)
    0.18
    """
    if model not in CHAIN_MODELS:
        raise ParameterError(f"model = {model!r}: one of {', '.join(CHAIN_MODELS)}")
    f = np.asarray(frequency_hz, dtype=float).reshape(-1)
    s = np.asarray(frequency_std_hz, dtype=float).reshape(-1)
    if f.size == 0 or f.size != s.size:
        raise ParameterError(f"{f.size} frequencies and {s.size} standard deviations: give "
                             "one std per frequency, at least one")
    if not (np.all(np.isfinite(f)) and np.all(f > 0) and np.all(np.isfinite(s))
            and np.all(s > 0)):
        raise ParameterError("frequencies and their standard deviations: finite and > 0 [Hz]")
    n_links = params.n_links
    params.link(link)  # refuses a link not on the arm
    angles = np.asarray(joint_angles, dtype=float).reshape(-1)
    if angles.size != n_links - 1:
        raise ParameterError(f"joint_angles: {angles.size} for {n_links} links")
    if model != "clamped":
        if kp is None or len(kp) != n_links:
            raise ParameterError(f"kp: the {model} model needs {n_links} servo gains")
        kp = [validation.nonnegative(f"kp[{j}]", k, "V/rad") for j, k in enumerate(kp)]
    start = params.link(link).flexural_rigidity
    n_model = max(f.size + 2, 4)

    def freqs(ei: float, n: int = n_model) -> np.ndarray:
        return _model_hz(params.replace_link(link, flexural_rigidity=ei), angles, kp, model,
                         n, n_modes, damping_ratio)

    at_start = freqs(start)
    of = match_modes(at_start, f)  # for each identified frequency, its model mode
    missing = [f"{f[k]:.4g} Hz" for k, i in enumerate(of) if i is None]
    if missing:
        raise ModelError(f"identified {', '.join(missing)}: no model mode within a "
                               f"factor 1.5 at EI{link} = {start:g} N m^2 ({model})")
    index = np.array(of, dtype=int)
    n_need = int(index.max()) + 1

    def residual(x: float) -> np.ndarray:
        return (freqs(start * math.exp(x), max(n_need, 1))[index] - f) / s

    from scipy.optimize import least_squares

    sol = least_squares(lambda x: residual(float(x[0])), x0=[0.0], method="lm",
                        x_scale=[0.1], xtol=1e-12, ftol=1e-12)
    if not sol.success:
        raise ModelError(f"EI{link}: the fit did not converge ({sol.message})")
    estimate = start * math.exp(float(sol.x[0]))
    step = 1e-5
    jac = (freqs(estimate * (1 + step), n_need)[index]
           - freqs(estimate * (1 - step), n_need)[index]) / (2 * step * estimate)
    info = float(np.sum((jac / s) ** 2))
    if info <= 0:
        raise ModelError(f"EI{link}: the frequencies do not depend on it here")
    std = 1.0 / math.sqrt(info)
    model_hz = freqs(estimate, n_need)[index]
    chi = float(np.sum(((model_hz - f) / s) ** 2))
    dof = f.size - 1
    notes = []
    p_value = None
    if dof > 0:
        from scipy.stats import chi2

        p_value = float(chi2.sf(chi, dof))
        if p_value < alpha:
            std *= math.sqrt(chi / dof)
            notes.append(f"chi-square {chi:.3g} on {dof} degrees of freedom (p = "
                         f"{p_value:.2g} < {alpha:g}): the frequencies disagree with the "
                         f"model beyond their errors; the interval is widened by "
                         f"sqrt(chi^2 / dof) = {math.sqrt(chi / dof):.3g}")
    else:
        notes.append("one frequency: no degree of freedom to check the model against "
                     "(the interval assumes it is right)")
    return ChainCalibration(link, start, estimate, std, (estimate - _Z95 * std,
                                                         estimate + _Z95 * std),
                            f, s, model_hz, tuple(int(i) + 1 for i in index), chi, dof,
                            p_value, model, tuple(notes))


def chain_frequencies_from_logs(paths: Iterable[str | Path], *, channel: str | None = None,
                                band: tuple[float, float] | None = None, n_peaks: int = 3,
                                resolution_hz: float | None = None,
                                ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Identified natural frequencies of the records (averaged) and their std [Hz].

    Parameters
    ----------
    paths : iterable of path
        Logs of one configuration (``flexarm simulate`` writes them).
    channel : str, optional
        The response column (e.g. a strain gauge's); default the tip accelerometer.
    band, n_peaks, resolution_hz
        As in :func:`flexarm.identify.identify_records`.

    Returns
    -------
    frequency_hz, frequency_std_hz : ndarray
        Of each fitted mode with a finite interval (std = half its 95 % width / 1.96).
    notes : list of str
    """
    from flexarm.identify import identify_records
    from flexarm.identify.records import read_log

    logs = [read_log(p) for p in paths]
    if not logs:
        raise ParameterError("no records")
    name = channel or "tip_accel_m_s2"
    records = []
    for log in logs:
        if name == "tip_accel_m_s2":
            y = log.tip_accel_m_s2
        elif name in log.channels:
            y = log.channels[name]
        else:
            raise ParameterError(f"{log.source}: no channel {name!r} (channels: "
                                 f"{', '.join(log.channels) or 'tip_accel_m_s2'})")
        records.append((log.voltage_v, np.asarray(y, float)))
    ident = identify_records(records, logs[0].sample_rate_hz, resolution_hz=resolution_hz,
                             n_peaks=n_peaks, band=band, output_name=name,
                             anti_alias_hz=None)
    f, s, notes = [], [], list(ident.notes)
    for fit in ident.fits:
        lo, hi = fit.ci95_hz
        if fit.frequency_hz is None or not (math.isfinite(lo) and math.isfinite(hi)):
            notes.append(f"fit at {fit.frequency_hz} Hz has no interval: left out")
            continue
        f.append(fit.frequency_hz)
        s.append((hi - lo) / (2 * _Z95))
    return np.array(f), np.array(s), notes
