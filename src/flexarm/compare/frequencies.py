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

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.compare.matching import MAX_RATIO as _MATCH_RATIO
from flexarm.compare.matching import match_modes
from flexarm.formatting import plural
from flexarm.modes import eigenfrequencies
from flexarm.parameters import ArmParameters
from flexarm.servo import servo_stiffness

if TYPE_CHECKING:
    from flexarm.identify import Identification

pd = lazy_module("pandas")

__all__ = [
    "Comparison",
    "LogModel",
    "ModelFrequencies",
    "compare_identification",
    "model_frequencies",
]

_CONVERGED_MODES = 12  # the default n_model_modes of model_frequencies
# Fewer Welch segments than this: the coherence floor is high and the estimate noisy.
_FEW_SEGMENTS = 10
_EXTRA_MODES = 3  # model modes added at most to reach the highest identified resonance
_REACH = 1.2  # ... until the highest model mode is within this factor of it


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

    def to_dataframe(self) -> pd.DataFrame:
        """One row per exact mode: ``mode``, ``clamped_hz`` and, when the gain is known,
        ``spring_hinged_hz``; the closed-loop poles are in their own table
        (:attr:`closed_loop_hz`, :attr:`closed_loop_damping`).

        Examples
        --------
        >>> from flexarm import default_parameters
        >>> model_frequencies(default_parameters(), 0.0).to_dataframe().round(4)
           mode  clamped_hz
        0     1      0.1792
        1     2      0.9251
        2     3      4.5052
        """
        table = {"mode": np.arange(1, self.clamped_hz.size + 1), "clamped_hz": self.clamped_hz}
        if self.spring_hinged_hz is not None:
            table["spring_hinged_hz"] = self.spring_hinged_hz[:self.clamped_hz.size]
        return pd.DataFrame(table)


def model_frequencies(params: ArmParameters, theta2: float, kp: float | None = None, *,
                      n_modes: int = 3, n_model_modes: int = 12,
                      servo_rate_hz: float | None = None,
                      damping_ratio: float = 0.0,
                      kp2: float | None = None) -> ModelFrequencies:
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
        Free-hub modes kept in the closed-loop model (12 converge modes 1-3 to < 1e-6; a
        log's header names the number its simulation used).
    servo_rate_hz : float, optional
        Rate of a sampled servo [Hz]; None: continuous (see ``statespace.closed_loop``).
    damping_ratio : float
        Modal damping ratio of the structure in the closed-loop model [-].
    kp2 : float, optional
        Elbow servo gain K_P2 [V/rad]: both joints servo-driven (the two-servo loop of
        :func:`flexarm.statespace.two_servo_loop`, ``n_model_modes`` counting both
        rigid-body modes; the spring-hinged reference has both joint springs). None (default):
        the elbow locked.

    Returns
    -------
    ModelFrequencies

    Examples
    --------
    >>> from flexarm import default_parameters
    >>> model_frequencies(default_parameters(), 0.0).clamped_hz.round(3)
    array([0.179, 0.925, 4.505])
    >>> model_frequencies(default_parameters(), 0.0, 8.7, kp2=43.9).closed_loop_hz.round(3)
    array([0.173, 0.9  , 4.505, 6.241])
    """
    clamped = eigenfrequencies(params, theta2, n_modes).frequency_hz[0]
    if kp is None:
        return ModelFrequencies(theta2, None, clamped, None, None, None)
    from flexarm.statespace import closed_loop, closed_loop_poles  # the servo layer

    elbow = math.inf if kp2 is None else servo_stiffness(params.motor2, kp2)
    hinged = eigenfrequencies(params, theta2, n_modes + 1,
                              shoulder_stiffness=servo_stiffness(params.motor1, kp),
                              elbow_stiffness=elbow)
    poles = closed_loop_poles(closed_loop(params, theta2, kp if kp2 is None else (kp, kp2),
                                          n_modes=n_model_modes,
                                          servo_rate_hz=servo_rate_hz,
                                          damping_ratio=damping_ratio))
    keep = poles.frequency_hz <= 1.5 * clamped[-1]
    return ModelFrequencies(theta2, kp, clamped, hinged.frequency_hz[0],
                            poles.frequency_hz[keep], poles.damping_ratio[keep])


def _errors(value: float | None, reference: float | None, bin_hz: float) -> dict:
    if value is None or reference is None or not math.isfinite(reference):
        return {"hz": None, "percent": None, "bins": None}
    diff = value - reference
    return {"hz": diff, "percent": 100.0 * diff / reference, "bins": diff / bin_hz}


@dataclass(frozen=True)
class LogModel:
    """The closed-loop model a log was simulated with, as its header states it.

    Attributes
    ----------
    n_modes : int
        Free-hub modes kept (header ``n_modes``).
    servo_rate_hz : float or None
        Sampled-servo rate [Hz]; None: continuous (header ``servo_rate_hz: continuous``).
    damping_ratio : float
        Modal damping ratio of the structure [-] (header ``damping_ratio``, default 0).
    """

    n_modes: int
    servo_rate_hz: float | None = None
    damping_ratio: float = 0.0

    @classmethod
    def from_metadata(cls, metadata) -> LogModel | None:
        """The model of a log header (``Log.metadata``), or None when it names none.

        Parameters
        ----------
        metadata : mapping
            The header's ``key: value`` pairs.
        """
        n_modes = metadata.get("n_modes")
        if isinstance(n_modes, bool) or not isinstance(n_modes, int) or n_modes < 1:
            return None
        rate = metadata.get("servo_rate_hz", "continuous")
        rate = (float(rate) if isinstance(rate, int | float) and not isinstance(rate, bool)
                and math.isfinite(rate) and rate > 0 else None)
        zeta = metadata.get("damping_ratio", 0.0)
        zeta = (float(zeta) if isinstance(zeta, int | float) and not isinstance(zeta, bool)
                and math.isfinite(zeta) and zeta >= 0 else 0.0)
        return cls(n_modes, rate, zeta)

    def describe(self) -> str:
        """One phrase for the table and the JSON."""
        servo = ("continuous servo" if self.servo_rate_hz is None
                 else f"servo sampled at {self.servo_rate_hz:g} Hz")
        return (f"closed loop, {plural(self.n_modes, 'mode')} as in the log header ({servo}, "
                f"damping ratio {self.damping_ratio:g})")


def _unmatched_reason(identification, frequency_hz: float) -> str:
    """The likely reason why no resonance was found near a model mode at ``frequency_hz``."""
    est = identification.estimate
    band = getattr(identification, "band_hz", None)
    reasons = []
    if band is not None and not band[0] <= frequency_hz <= band[1]:
        reasons.append(f"outside the band searched, {band[0]:.4g}-{band[1]:.4g} Hz")
    first_bin = 2 * est.resolution_hz
    if frequency_hz < first_bin:
        reasons.append(f"below the resolution: peaks are read from bin 2 "
                       f"({first_bin:.4g} Hz) up at {est.resolution_hz:.4g} Hz bins")
    # a maximum near the mode that the picking skipped or passed over, and why: the nearest
    # in ratio within the matching factor (a leaking peak sits up to a few bins off)
    near = [(abs(math.log(p.frequency_hz / frequency_hz)), p.frequency_hz, reason)
            for p, reason in [*((q, "skipped") for q in getattr(identification, "skipped", ())),
                              *((q, q.reason) for q in getattr(identification, "passed_over",
                                                              ()))]
            if p.frequency_hz > 0 and abs(math.log(p.frequency_hz / frequency_hz))
            <= math.log(_MATCH_RATIO)]
    floor = getattr(identification, "coherence_floor", None)
    asked = getattr(identification, "n_peaks_requested", None)
    if near and not reasons:
        _, f, why = min(near)
        if why == "coherence":
            k = int(np.argmin(np.abs(np.asarray(est.frequency_hz) - f)))
            reasons.append(f"the maximum at {f:.4g} Hz was passed over: its coherence "
                           f"{float(est.siso().coherence[k]):.2g} is below the floor "
                           f"{floor:.2g} (min_coherence lowers it)")
        elif why == "skipped":
            reasons.append(f"the peak at {f:.4g} Hz was skipped: below the lowest frequency "
                           "the modal fit supports on this record (a longer record)")
        elif asked is not None:
            reasons.append(f"the maximum at {f:.4g} Hz is not among the "
                           f"{plural(asked, 'peak')} asked for (n_peaks)")
    if not reasons and floor is not None:
        k = int(np.argmin(np.abs(np.asarray(est.frequency_hz) - frequency_hz)))
        coherence = float(est.siso().coherence[k])
        if not coherence >= floor:
            reasons.append(f"low coherence there ({coherence:.2g} < {floor:.2g})")
    method = getattr(identification, "method", "peaks")
    if method == "lscf" and not reasons:
        reasons.append("the stabilisation diagram selected no pole near it")
    n_averages = getattr(est, "n_averages", None)
    if n_averages is not None and n_averages < _FEW_SEGMENTS:
        reasons.append(f"too few averages ({plural(n_averages, 'segment')}; a longer "
                       "record or a coarser resolution gives more)")
    if (not reasons and method != "lscf" and asked is not None
            and len(identification.peaks) >= asked):
        reasons.append(f"not among the {plural(asked, 'peak')} asked for (n_peaks)")
    if not reasons:
        reasons.append(f"no maximum of |H| with enough prominence within a factor "
                       f"{_MATCH_RATIO:g} of it")
    return "; ".join(reasons)


def _parameters_note(params: ArmParameters, metadata) -> str | None:
    """A note when the header's parameter digest differs from ``params``' own."""
    stated = metadata.get("params_sha256") if metadata else None
    if stated is None:
        return None
    from flexarm import parameters as parameters_module

    digest = getattr(parameters_module, "parameters_digest", None)
    if digest is None:  # the digest function arrives with the simulate header change
        return None
    own = digest(params)
    if str(stated).strip().lower() == own:
        return None
    return (f"the log header's params_sha256 {str(stated)[:12]}... differs from that of the "
            f"parameters compared with ({own[:12]}...): the log was made with other "
            "parameters")


@dataclass(frozen=True)
class Comparison:
    """Identified resonances set beside the model at one elbow angle.

    Attributes
    ----------
    theta2 : float
        Elbow angle of the record [rad].
    kp : float or None
        Shoulder servo gain K_P [V/rad] (None: unknown, only the clamped reference).
    resolution_hz : float
        Frequency bin of the estimate [Hz]; the ``bins`` errors are in this unit.
    closed_loop_model : str or None
        The closed-loop model of the closed-loop columns (None without a gain).
    closed_loop_converged_model : str or None
        The converged model given beside it when the log header names another one.
    modes : tuple of dict
        One row per model mode: ``mode``, ``exact_clamped_hz``, ``exact_spring_hinged_hz``,
        ``closed_loop_hz``, ``closed_loop_damping_ratio``, ``peak_hz``, ``fit_hz``,
        ``fit_ci95_hz``, ``fit_damping_ratio`` and the errors ``peak_vs_clamped``,
        ``fit_vs_clamped``, ``peak_vs_closed_loop``, ``fit_vs_closed_loop`` (and
        ``closed_loop_converged_hz``, ``fit_vs_closed_loop_converged`` with a header model),
        each error ``{"hz", "percent", "bins"}``.
    resonances : tuple of dict
        One per identified resonance: ``mode`` (its number, from 1, as in the
        identification's fits), ``model_mode`` (or None) and ``label``.
    notes : tuple of str
        Model modes not found (with the likely reason), resonances matching no mode, a
        parameter digest that differs from the log header's.
    kp2 : float or None
        Elbow servo gain K_P2 [V/rad] of the two-servo closed loop compared with (None: the
        elbow locked).
    """

    theta2: float
    kp: float | None
    resolution_hz: float
    closed_loop_model: str | None
    closed_loop_converged_model: str | None
    modes: tuple[dict, ...]
    resonances: tuple[dict, ...]
    notes: tuple[str, ...]
    kp2: float | None = None

    def to_dict(self) -> dict:
        """The JSON layout of ``flexarm identify`` (``theta2_deg`` in degrees).

        Examples
        --------
        >>> c = Comparison(0.0, None, 0.05, None, None, (), (), ("a note",))
        >>> c.to_dict()["theta2_deg"], c.to_dict()["notes"]
        (0.0, ['a note'])
        """
        return {"theta2_deg": math.degrees(self.theta2), "kp_v_per_rad": self.kp,
                "kp2_v_per_rad": self.kp2, "resolution_hz": self.resolution_hz,
                "closed_loop_model": self.closed_loop_model,
                "closed_loop_converged_model": self.closed_loop_converged_model,
                "modes": copy.deepcopy(list(self.modes)),
                "resonances": copy.deepcopy(list(self.resonances)),
                "notes": list(self.notes)}

    def to_dataframe(self) -> pd.DataFrame:
        """One row per model mode; each error ``X_vs_Y`` flattened to ``X_vs_Y_hz``,
        ``X_vs_Y_percent`` and ``X_vs_Y_bins``, and ``fit_ci95_hz`` to ``fit_ci95_low_hz``,
        ``fit_ci95_high_hz``; None becomes NaN.

        Examples
        --------
        >>> row = {"mode": 1, "exact_clamped_hz": 0.9, "fit_ci95_hz": [0.8, 1.0],
        ...        "fit_vs_clamped": {"hz": 0.05, "percent": 5.6, "bins": 1.0}}
        >>> table = Comparison(0.0, None, 0.05, None, None, (row,), (), ()).to_dataframe()
        >>> table.loc[0, ["fit_ci95_high_hz", "fit_vs_clamped_percent"]].tolist()
        [1.0, 5.6]
        """
        rows = []
        for mode in self.modes:
            row: dict[str, object] = {}
            for key, value in mode.items():
                if isinstance(value, dict):
                    row.update({f"{key}_{unit}": value[unit] for unit in value})
                elif key == "fit_ci95_hz":
                    low, high = (None, None) if value is None else value
                    row.update(fit_ci95_low_hz=low, fit_ci95_high_hz=high)
                else:
                    row[key] = value
            rows.append(row)
        return pd.DataFrame(rows).fillna(np.nan).infer_objects()


def _unmatched_mode_note(identification, j: int, closed_loop: bool, reference_hz: float
                         ) -> str:
    """The note of model mode ``j`` (0-based) that matches no identified resonance."""
    kind = "closed loop" if closed_loop else "exact clamped"
    reason = _unmatched_reason(identification, reference_hz)
    return (f"model mode {j + 1} ({kind} {reference_hz:.4g} Hz) matches "
            f"no identified resonance: {reason}")


def _resonances(resonance_of: Sequence[int | None], ident_hz: np.ndarray,
                notes: list[str]) -> list[dict]:
    """Each identified resonance with the model mode matched to it (``resonance_of[j]``:
    the resonance of model mode j), labelled; a note (appended) for each unmatched one."""
    matched = {i: j for j, i in enumerate(resonance_of) if i is not None}
    resonances = [{"mode": i + 1, "model_mode": None if i not in matched else matched[i] + 1,
                   "label": "unmatched" if i not in matched else f"mode {matched[i] + 1}"}
                  for i in range(ident_hz.size)]
    for r in resonances:
        if r["model_mode"] is None:
            notes.append(f"identified resonance {r['mode']} at {ident_hz[r['mode'] - 1]:.4g} "
                         "Hz matches no model mode within a factor 1.5")
    return resonances


def compare_identification(identification: Identification, params: ArmParameters,
                           theta2: float, *, kp: float | None = None,
                           n_modes: int | None = None, log_model: LogModel | None = None,
                           metadata: Mapping[str, object] | None = None,
                           kp2: float | None = None) -> Comparison:
    """Identified peaks and fits against the model at ``theta2`` [rad].

    Each identified resonance is labelled by the model mode it matches (nearest in ratio,
    within a factor 1.5, each used once; the closed-loop frequency when known, else the
    clamped one), or "unmatched"; a model mode that no resonance matches gets a note with
    the likely reason.

    Parameters
    ----------
    identification : flexarm.identify.Identification
    params : ArmParameters
    theta2 : float
        Elbow angle of the record [rad].
    kp : float, optional
        Shoulder servo gain of the record [V/rad]; without it only the clamped reference.
    n_modes : int, optional
        Model modes to compare (default: the number of identified peaks, at least 3, and
        up to 3 more to reach the highest identified resonance).
    log_model : LogModel, optional
        The closed-loop model the log was made with (its header); the closed-loop columns
        then use it, and the converged model is given beside it. Default: the converged
        model (12 modes, continuous servo, no structural damping).
    metadata : mapping, optional
        The log header, for the parameter digest check (``params_sha256``).
    kp2 : float, optional
        Elbow servo gain of the record [V/rad] (header ``kp2_v_per_rad``): the closed-loop
        columns are then the two-servo loop's (both joints servo-driven); None: the elbow
        locked.

    Returns
    -------
    Comparison
        The per-mode rows, the labels of the resonances and the notes;
        :meth:`Comparison.to_dict` gives the JSON layout of ``flexarm identify``.

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> from flexarm import default_parameters
    >>> from flexarm.identify import identify
    >>> rng = np.random.default_rng(2)
    >>> u = rng.standard_normal(20_000)       # a one-mode record near the arm's mode 3
    >>> wn, zeta = 2 * np.pi * 4.4, 0.02
    >>> z = np.exp(wn * (-zeta + 1j * np.sqrt(1 - zeta**2)) / 100.0)
    >>> y = signal.lfilter([1.0, -2.0, 1.0], [1.0, -2 * z.real, abs(z) ** 2], u)
    >>> result = identify(u, y, 100.0, n_peaks=1, band=(2.0, 20.0))
    >>> table = compare_identification(result, default_parameters(), 0.0)
    >>> [r["label"] for r in table.resonances]
    ['mode 3']
    """
    peaks = identification.peaks
    fits = identification.fits
    # One resonance = peak i and fit i (fits are in the order of the peaks).
    ident_hz = np.array([f.frequency_hz for f in fits] if fits
                        else [p.frequency_hz for p in peaks])
    n = n_modes or max(3, len(peaks))
    two = {} if kp2 is None or kp is None else {"kp2": kp2}
    converged = model_frequencies(params, theta2, kp, n_modes=n, **two)
    # Without a given n_modes, enough model modes to reach the highest resonance (a
    # resonance above the third model mode is labelled by its own mode, not "unmatched").
    while (n_modes is None and ident_hz.size and n < len(peaks) + _EXTRA_MODES
           and np.nanmax(ident_hz) > _REACH * converged.clamped_hz[-1]):
        n += 1
        converged = model_frequencies(params, theta2, kp, n_modes=n, **two)
    servos = f", both joints servo-driven (K_P2 = {kp2:g} V/rad)" if two else ""
    if log_model is not None and kp is not None:
        model = model_frequencies(params, theta2, kp, n_modes=n,
                                  n_model_modes=log_model.n_modes,
                                  servo_rate_hz=log_model.servo_rate_hz,
                                  damping_ratio=log_model.damping_ratio, **two)
        loop_name = log_model.describe() + servos
    else:
        model = converged
        loop_name = (None if kp is None
                     else f"closed loop, converged {_CONVERGED_MODES} modes (continuous servo, "
                          f"no structural damping){servos}")
    bin_hz = identification.estimate.resolution_hz

    def references(m: ModelFrequencies):
        of = (match_modes(m.closed_loop_hz, m.clamped_hz) if m.closed_loop_hz is not None
              else [None] * n)
        return of, [m.clamped_hz[j] if of[j] is None else m.closed_loop_hz[of[j]]
                    for j in range(n)]

    loop_of, reference = references(model)
    conv_of, _ = references(converged)
    hinged_of = (match_modes(model.spring_hinged_hz, model.clamped_hz)
                 if model.spring_hinged_hz is not None else [None] * n)
    resonance_of = match_modes(ident_hz, np.array(reference))
    rows, notes = [], []
    for j in range(n):
        i = resonance_of[j]
        peak = None if i is None or i >= len(peaks) else float(peaks[i].frequency_hz)
        fit = None if i is None or i >= len(fits) else fits[i]
        loop = None if loop_of[j] is None else float(model.closed_loop_hz[loop_of[j]])
        hinged = (None if hinged_of[j] is None
                  else float(model.spring_hinged_hz[hinged_of[j]]))
        clamped = float(model.clamped_hz[j])
        fit_f = None if fit is None else fit.frequency_hz
        row = {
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
        }
        if model is not converged:
            conv = None if conv_of[j] is None else float(converged.closed_loop_hz[conv_of[j]])
            row["closed_loop_converged_hz"] = conv
            row["fit_vs_closed_loop_converged"] = _errors(fit_f, conv, bin_hz)
        rows.append(row)
        if i is None:
            notes.append(_unmatched_mode_note(identification, j, loop_of[j] is not None,
                                              float(reference[j])))
    resonances = _resonances(resonance_of, ident_hz, notes)
    digest_note = _parameters_note(params, metadata)
    if digest_note is not None:
        notes.append(digest_note)
    return Comparison(theta2, kp, bin_hz, loop_name,
                      None if model is converged else
                      f"closed loop, converged {_CONVERGED_MODES} modes",
                      tuple(rows), tuple(resonances), tuple(notes),
                      None if not two else float(kp2))
