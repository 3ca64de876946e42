"""The plan's answer: error statistics, the shortest duration that meets the target, the result.

The criterion is the package's (:mod:`flexarm.plan`, Notes): the :data:`QUANTILE` quantile of
|relative error| at most the target and the 95 % intervals' coverage at least
:data:`COVERAGE_MIN`, at this and every longer duration.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.parameters import ArmParameters
from flexarm.plan.grid import PlanConfig
from flexarm.simulate import DEFAULTS

if TYPE_CHECKING:
    from matplotlib.axes import Axes

pd = lazy_module("pandas")

__all__ = ["COVERAGE_MIN", "QUANTILE", "PlanResult", "error_statistics", "reference_frequencies",
           "shortest_duration", "summarise"]

#: The confidence of the criterion: the quantile of |relative error| that must meet the target.
QUANTILE = 0.95
#: Smallest fraction of seeds whose 95 % interval must contain the model frequency.
COVERAGE_MIN = 0.90


def error_statistics(estimate_hz: np.ndarray, ci_low_hz: np.ndarray, ci_high_hz: np.ndarray,
                     reference_hz: float) -> dict[str, float]:
    """Error distribution and interval coverage of one mode's estimates over seeds.

    Parameters
    ----------
    estimate_hz, ci_low_hz, ci_high_hz : array_like
        Fitted frequency and its 95 % interval per seed [Hz]; NaN where the mode was not
        identified (counted as an infinite error and as not covered).
    reference_hz : float
        The true (model) frequency [Hz].

    Returns
    -------
    dict
        ``n`` seeds, ``found`` fraction identified, ``bias`` mean and ``sigma`` standard
        deviation (ddof 1) of the relative error of the found ones [-], ``p95`` the
        :data:`QUANTILE` quantile of |relative error| over all seeds [-] (inf when more than
        5 % were not found), ``coverage`` fraction of seeds whose interval contains the
        reference [-], ``half_width`` median relative interval half-width [-].

    Examples
    --------
    >>> s = error_statistics([1.0, 1.01, float("nan")], [0.99, 1.0, float("nan")],
    ...                      [1.01, 1.02, float("nan")], 1.0)
    >>> s["found"], s["coverage"], s["p95"]
    (0.6666666666666666, 0.6666666666666666, inf)
    """
    f = np.asarray(estimate_hz, float)
    lo, hi = np.asarray(ci_low_hz, float), np.asarray(ci_high_hz, float)
    rel = (f - reference_hz) / reference_hz
    found = np.isfinite(rel)
    magnitude = np.where(found, np.abs(rel), np.inf)
    covered = found & (lo <= reference_hz) & (reference_hz <= hi)
    n = f.size
    kept = rel[found]
    p95 = float(np.quantile(magnitude, QUANTILE, method="higher")) if n else math.nan
    return {"n": n, "found": float(found.mean()) if n else math.nan,
            "bias": float(kept.mean()) if kept.size else math.nan,
            "sigma": float(kept.std(ddof=1)) if kept.size > 1 else math.nan,
            "p95": p95,
            "coverage": float(covered.mean()) if n else math.nan,
            "half_width": (float(np.median((hi - lo)[found] / 2 / reference_hz)) if kept.size
                           else math.nan)}


def shortest_duration(durations_s: Sequence[float], *, p95: Sequence[float],
                      coverage: Sequence[float], target: float) -> float | None:
    """The shortest duration from which on every duration meets the target, or None.

    A duration meets the target when ``p95 <= target`` and ``coverage >=``
    :data:`COVERAGE_MIN` (see the module's Notes).

    Parameters
    ----------
    durations_s : sequence of float
        Record lengths [s] (any order).
    p95, coverage : sequence of float
        :func:`error_statistics`' ``p95`` and ``coverage`` at each duration [-].
    target : float
        Target relative error [-].

    Returns
    -------
    float or None
        The duration [s].

    Examples
    --------
    >>> shortest_duration([150, 300, 600], p95=[0.02, 0.004, 0.003], coverage=[0.95, 0.92, 0.9],
    ...                   target=0.005)
    300.0
    >>> shortest_duration([150, 300], p95=[0.004, 0.02], coverage=[0.95, 0.95],
    ...                   target=0.005) is None
    True
    """
    order = np.argsort(np.asarray(durations_s, float))
    meets = [(float(p95[i]) <= target) and (float(coverage[i]) >= COVERAGE_MIN) for i in order]
    best = None
    for i, ok in zip(order[::-1], meets[::-1]):
        if not ok:
            break
        best = float(durations_s[i])
    return best


def reference_frequencies(params: ArmParameters, theta2_deg: float, *, kp: float,
                          n_modes: int) -> np.ndarray:
    """Closed-loop natural frequencies of modes 1..n_modes of the model the logs come from.

    The oscillatory closed-loop poles of :func:`flexarm.compare.model_frequencies` with the
    simulator's model (its default 5 free-hub modes, continuous servo, no structural damping),
    each matched to the clamped mode it belongs to, as ``flexarm identify`` does; NaN for a
    mode with no closed-loop pole.

    Parameters
    ----------
    params : ArmParameters
    theta2_deg : float
        Elbow angle [deg].
    kp : float
        Shoulder servo gain K_P [V/rad].
    n_modes : int
        Modes [-].

    Returns
    -------
    ndarray
        Frequencies [Hz].

    Examples
    --------
    >>> from flexarm.parameters import load_parameters
    >>> reference_frequencies(load_parameters(), 30.0, kp=8.7, n_modes=3).round(3)
    array([0.178, 0.855, 4.483])
    """
    from flexarm.compare import match_modes, model_frequencies

    model = model_frequencies(params, math.radians(theta2_deg), kp, n_modes=n_modes,
                              n_model_modes=DEFAULTS["n_modes"])
    of = match_modes(model.closed_loop_hz, model.clamped_hz)
    return np.array([math.nan if j is None else float(model.closed_loop_hz[j]) for j in of])

@dataclass(frozen=True, eq=False)
class PlanResult:
    """What a plan found: per mode, angle, resolution and duration, the error statistics.

    Attributes
    ----------
    config : PlanConfig
        The grid and the criterion.
    rows : list of dict
        One per (mode, theta2_deg, resolution_hz, duration_s): ``reference_hz`` and the
        fields of :func:`error_statistics`, plus ``meets`` (bool).
    shortest : list of dict
        One per (mode, theta2_deg, resolution_hz): ``shortest_duration_s`` (None: not met on
        this grid).
    records : list of dict
        The task records in the grid's order (:func:`run_task`).
    """

    config: PlanConfig
    rows: list[dict[str, Any]]
    shortest: list[dict[str, Any]]
    records: list[dict[str, Any]] = field(repr=False, default_factory=list)

    def to_dataframe(self) -> pd.DataFrame:
        """The rows as a DataFrame (the plan's CSV)."""
        return pd.DataFrame(self.rows)

    def to_dict(self) -> dict[str, Any]:
        """The JSON layout of ``flexarm plan --format json`` (NaN/inf left to the writer)."""
        return {"config": self.config.to_dict(), "quantile": QUANTILE,
                "coverage_min": COVERAGE_MIN,
                "criterion": (f"p{round(100 * QUANTILE)} of |relative error| <= target and "
                              f"interval coverage >= {COVERAGE_MIN:.0%}, at this and every "
                              "longer duration"),
                "shortest": self.shortest, "rows": self.rows}

    def plot(self, ax: Axes | None = None, *, mode: int | None = None) -> Axes:
        """Error (the :data:`QUANTILE` quantile of |relative error|) against duration, one
        line per angle and resolution, with the target line
        (:func:`flexarm.plan.figures.plot_error_vs_duration`).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Where to draw: every mode (or ``mode``) on these axes. None: a new
            :class:`matplotlib.figure.Figure` with one panel per mode (or one for ``mode``).
        mode : int, optional
            Only this mode (1-based).

        Returns
        -------
        matplotlib.axes.Axes
            The axes drawn on: with ``ax=None`` and several modes, the first panel (all of
            them are ``ax.figure.axes``; the legend is on the last).

        Examples
        --------
        >>> cfg = PlanConfig(theta2_deg=(30,), durations_s=(60, 120), n_seeds=1, n_modes=1)
        >>> rows = [{"mode": 1, "theta2_deg": 30.0, "resolution_hz": r, "duration_s": d,
        ...          "p95": 0.01 * 60 / d} for r in cfg.resolutions_hz for d in (60.0, 120.0)]
        >>> ax = PlanResult(config=cfg, rows=rows, shortest=[]).plot()
        >>> ax.get_title(), ax.get_xscale()
        ('mode 1', 'log')
        """
        from flexarm.plan.figures import plot_error_vs_duration

        return plot_error_vs_duration(self.rows, self.config.theta2_deg,
                                      self.config.resolutions_hz, self.config.target,
                                      quantile=QUANTILE, ax=ax, mode=mode)


def summarise(config: PlanConfig, params: ArmParameters,
              records: Sequence[Mapping[str, Any]]) -> PlanResult:
    """The plan's answer from its task records (any order): statistics and shortest durations.

    Each fitted resonance of a record is matched to the model mode nearest in ratio
    (:func:`flexarm.compare.match_modes`, within a factor 1.5, each used once).

    Parameters
    ----------
    config : PlanConfig
    params : ArmParameters
    records : sequence of dict
        :func:`run_task` records, one per task of ``config``.

    Returns
    -------
    PlanResult

    Examples
    --------
    >>> from flexarm.parameters import load_parameters
    >>> cfg = PlanConfig(theta2_deg=(30,), durations_s=(60,), resolutions_hz=(0.098,),
    ...                  n_seeds=1)
    >>> rec = {**cfg.tasks()[0], "results": [{"resolution_hz": 0.098,
    ...        "fits": [[0.8553, 0.85, 0.86, 0.01]]}]}
    >>> [r["found"] for r in summarise(cfg, load_parameters(), [rec]).rows]
    [0.0, 1.0, 0.0]
    """
    from flexarm.compare import match_modes

    by_point: dict[tuple, list] = {}
    for rec in records:
        for res in rec["results"]:
            by_point.setdefault((rec["theta2_deg"], res["resolution_hz"], rec["duration_s"]),
                                []).append((rec["seed_index"], res["fits"]))
    rows, shortest = [], []
    for theta in config.theta2_deg:
        reference = reference_frequencies(params, theta, kp=config.kp, n_modes=config.n_modes)
        for res_hz in config.resolutions_hz:
            per_mode: dict[int, list] = {m: [] for m in range(config.n_modes)}
            for duration in config.durations_s:
                seeds = sorted(by_point.get((theta, res_hz, duration), []))
                est = np.full((config.n_modes, len(seeds), 3), np.nan)
                for s, (_, fits) in enumerate(seeds):
                    fits = np.asarray(fits, float).reshape(-1, 4)
                    for m, i in enumerate(match_modes(fits[:, 0], reference)):
                        if i is not None:
                            est[m, s] = fits[i, :3]
                for m in range(config.n_modes):
                    stats = error_statistics(est[m, :, 0], est[m, :, 1], est[m, :, 2],
                                             reference[m])
                    meets = stats["p95"] <= config.target and stats["coverage"] >= COVERAGE_MIN
                    row = {"mode": m + 1, "theta2_deg": theta, "resolution_hz": res_hz,
                           "duration_s": duration, "reference_hz": float(reference[m]),
                           **stats, "meets": bool(meets)}
                    rows.append(row)
                    per_mode[m].append(row)
            for m, mode_rows in per_mode.items():
                shortest.append({"mode": m + 1, "theta2_deg": theta, "resolution_hz": res_hz,
                                 "shortest_duration_s": shortest_duration(
                                     [r["duration_s"] for r in mode_rows],
                                     p95=[r["p95"] for r in mode_rows],
                                     coverage=[r["coverage"] for r in mode_rows],
                                     target=config.target)})
    rows.sort(key=lambda r: (r["mode"], r["theta2_deg"], r["resolution_hz"], r["duration_s"]))
    shortest.sort(key=lambda r: (r["mode"], r["theta2_deg"], r["resolution_hz"]))
    return PlanResult(config=config, rows=rows, shortest=shortest, records=list(records))
