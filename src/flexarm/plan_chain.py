"""Experiment planning for an arm of N links: record length needed per closed-loop mode.

The N-link counterpart of :mod:`flexarm.plan`, over configurations (theta2 ... thetaN) x
resolutions x durations x seeds: for every configuration, record length and seed one virtual
record of :func:`flexarm.simulate_chain.simulate_chain_experiment` (a chosen channel, e.g. a
strain gauge), identified at every resolution by :func:`flexarm.plan.identify_record`; each
fitted resonance is matched (:func:`flexarm.compare.match_modes`) to the oscillatory poles of
the closed loop that made the record at that configuration
(:func:`flexarm.compare.chain.chain_closed_loop_hz`, with the records' own model: the poles
move with the joint angles, so the matching is per configuration); the error statistics and
the shortest length meeting the target are :func:`flexarm.plan.error_statistics` and
:func:`flexarm.plan.shortest_duration`, the criterion of :mod:`flexarm.plan`.

The plan runs in this process. The two-link plan's Dask runner (:func:`flexarm.plan.run_plan`)
is built on the two-link grid (:class:`flexarm.plan.PlanConfig`: elbow angles, the two-link
simulator and its reference modes), and the N-link simulator and reference poles are other
functions. Here the records run one after the other: on the three-link test arm at 100 Hz a
record of 120-1200 s takes 0.07-0.22 s to simulate and 0.3-0.7 s to identify at one
resolution (measured on a 2-core machine under load), so a configuration at the command's
defaults (4 durations up to 1200 s, 40 seeds) is about 1.5 min per resolution.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm._lazy import lazy_module
from flexarm.chain_parameters import ChainParameters
from flexarm.compare import match_modes
from flexarm.compare.chain import chain_closed_loop_hz
from flexarm.errors import IdentificationError, ParameterError
from flexarm.plan import error_statistics, identify_record, shortest_duration

if TYPE_CHECKING:
    import pandas

pd = lazy_module("pandas")

__all__ = ["ChainPlan", "plan_chain"]


@dataclass(frozen=True, eq=False)
class ChainPlan:
    """Per configuration, resolution, duration and mode, the error of the identified
    frequency over seeds; per mode the worst configuration.

    Attributes
    ----------
    joint_angles : ndarray
        The configurations, shape (n_configurations, N - 1): theta2 ... thetaN [rad]
        (no column for a single link).
    resolutions_hz : tuple of float
        Resolutions of the identification [Hz]; every one is applied to the same records.
    durations_s : tuple of float
        Record lengths [s].
    seeds : tuple of int
        The simulator's seed of record k, the same at every configuration and duration.
    reference_hz : ndarray
        Shape (n_configurations, n_modes): per configuration the closed loop's pole
        frequencies the records come from [Hz], the lowest in the searched band; NaN where a
        configuration has fewer poles in the band than the plan has modes.
    statistics : list
        ``statistics[c][r][d][m]``: :func:`flexarm.plan.error_statistics` of mode m at
        configuration c, resolution r and duration d.
    shortest_s : list
        ``shortest_s[c][r][m]``: the shortest duration meeting ``target`` [s] (None: none
        does).
    target : float
        Relative error target [-].
    notes : tuple of str
    """

    joint_angles: np.ndarray
    resolutions_hz: tuple[float, ...]
    durations_s: tuple[float, ...]
    seeds: tuple[int, ...]
    reference_hz: np.ndarray
    statistics: list[list[list[list[dict[str, float]]]]]
    shortest_s: list[list[list[float | None]]]
    target: float
    notes: tuple[str, ...]

    @property
    def worst(self) -> list[dict[str, Any]]:
        """Per mode (0-based list index) the configuration needing the longest record.

        Each configuration is counted at its best resolution (the one with the shortest
        duration meeting the target: every resolution reads the same records, so the
        choice is the analyst's, not the rig's). Returns one dict per mode:
        ``configuration`` (0-based row of :attr:`joint_angles`), ``resolution_hz`` and
        ``shortest_s`` [s] of that configuration, and ``never_met`` (the configurations
        where no duration and resolution meets the target). When ``never_met`` is not
        empty, ``configuration`` is its first and ``shortest_s`` and ``resolution_hz``
        are None: no record length of the plan meets the target everywhere.
        """
        out = []
        for m in range(self.reference_hz.shape[1]):
            best: list[tuple[float, float] | None] = []
            for per_resolution in self.shortest_s:
                met = [(s[m], r) for s, r in zip(per_resolution, self.resolutions_hz)
                       if s[m] is not None]
                best.append(min(met, key=lambda x: x[0]) if met else None)
            never = tuple(c for c, b in enumerate(best) if b is None)
            if never:
                out.append({"configuration": never[0], "resolution_hz": None,
                            "shortest_s": None, "never_met": never})
                continue
            c = max(range(len(best)), key=lambda i: best[i][0])
            out.append({"configuration": c, "resolution_hz": best[c][1],
                        "shortest_s": best[c][0], "never_met": ()})
        return out

    def _angles_deg(self, c: int) -> dict[str, float]:
        # degrees for people, rounded to 1e-9 deg (the radian round trip leaves 1e-14)
        return {f"theta{j + 2}_deg": round(math.degrees(float(a)), 9)
                for j, a in enumerate(self.joint_angles[c])}

    def to_dict(self) -> dict[str, Any]:
        """The JSON layout of ``flexarm plan`` for an N-link arm (1-based ``configuration``
        and ``mode``; angles in degrees; NaN and inf left to the writer)."""
        configurations = [{"configuration": c + 1, **self._angles_deg(c)}
                          for c in range(len(self.joint_angles))]
        rows = [{**configurations[c], "resolution_hz": res, "mode": m + 1,
                 "reference_hz": float(self.reference_hz[c, m]),
                 "shortest_duration_s": self.shortest_s[c][r][m],
                 "by_duration": [{"duration_s": d, **self.statistics[c][r][k][m]}
                                 for k, d in enumerate(self.durations_s)]}
                for c in range(len(configurations))
                for r, res in enumerate(self.resolutions_hz)
                for m in range(self.reference_hz.shape[1])]
        worst = [{"mode": m + 1, **configurations[w["configuration"]],
                  "resolution_hz": w["resolution_hz"], "shortest_duration_s": w["shortest_s"],
                  "never_met": [c + 1 for c in w["never_met"]]}
                 for m, w in enumerate(self.worst)]
        return {"durations_s": list(self.durations_s),
                "resolutions_hz": list(self.resolutions_hz), "seeds": list(self.seeds),
                "target": self.target, "configurations": configurations, "rows": rows,
                "worst": worst, "notes": list(self.notes)}

    def to_dataframe(self) -> pandas.DataFrame:
        """One row per configuration, resolution, mode and duration (angles in degrees)."""
        return pd.DataFrame([{**{k: v for k, v in row.items() if k != "by_duration"}, **cell}
                             for row in self.to_dict()["rows"] for cell in row["by_duration"]])


def plan_chain(params: ChainParameters, joint_angles: Sequence[float] | np.ndarray,
               kp: Sequence[float], durations_s: Sequence[float], n_seeds: int, *,
               resolutions_hz: Sequence[float] = (0.049,), n_peaks: int = 3,
               target: float = 0.005, sample_rate_hz: float = 100.0,
               band_hz: tuple[float, float] = (0.0, 20.0),
               search_band_hz: tuple[float, float] | None = None, channel: str | None = None,
               sensors: dict | None = None, n_modes: int = 8, base_seed: int = 0,
               damping_ratio: float = 0.0,
               progress: Callable[[float], None] | None = None) -> ChainPlan:
    """Simulate ``n_seeds`` records per configuration and duration, identify each at every
    resolution; the error per mode and the worst configuration.

    Parameters
    ----------
    params : ChainParameters
        The arm of N links.
    joint_angles : array_like
        The configurations: shape (n_configurations, N - 1), theta2 ... thetaN [rad] per
        row; a 1-D sequence of N - 1 angles is one configuration (``[]`` for one link).
    kp : sequence of float
        Every servo's gain [V/rad], the same at every configuration.
    durations_s : sequence of float
        Record lengths [s].
    n_seeds : int
        Records per configuration and duration. Record k has seed ``base_seed + k`` at
        every configuration and duration, and every resolution reads the same records
        (common random numbers: configurations and resolutions are compared on the same
        noise draws, so their differences are those of the arm, not of the draws; a
        configuration planned alone gives the same numbers).
    resolutions_hz : sequence of float
        Resolutions of the identification [Hz] (:func:`flexarm.plan.identify_record`).
    n_peaks : int
        Resonances identified, and the plan's modes: at each configuration the ``n_peaks``
        lowest closed-loop poles in the searched band.
    target : float
        Relative error whose 95th percentile a duration must meet [-].
    sample_rate_hz, band_hz
        Logging rate [Hz] and band of the injected noise [Hz].
    search_band_hz : tuple of float, optional
        Band the resonances are searched in [Hz]; the reference poles are those in it
        (default up to the Nyquist frequency).
    channel : str, optional
        The response identified (a name of ``sensors``); default the tip accelerometer.
    sensors : dict, optional
        As :func:`flexarm.simulate_chain.simulate_chain_experiment` takes them.
    n_modes : int
        Free modes of the simulated closed loop (and of its reference poles).
    base_seed : int
        Seed of record 0 (>= 0).
    damping_ratio : float
        Structural damping of the simulated flexible modes [-].
    progress : callable, optional
        Called with the fraction of the campaign's records done.

    Returns
    -------
    ChainPlan

    Raises
    ------
    ParameterError
        A malformed argument, or no closed-loop pole in the searched band at any
        configuration.

    Examples
    --------
    >>> import numpy as np
    >>> from flexarm.chain_parameters import load_chain_parameters
    >>> arm = load_chain_parameters("tests/data/three_link.toml")  # doctest: +SKIP
    >>> plan = plan_chain(arm, np.radians([[0, 0], [90, 0]]), [2, 2, 2], [40], 2,
    ...                   resolutions_hz=[0.1], n_peaks=2,
    ...                   search_band_hz=(1, 10))  # doctest: +SKIP
    >>> plan.reference_hz.round(2)  # doctest: +SKIP
    array([[1.6 , 4.9 ],
           [1.38, 4.86]])
    """
    from flexarm.simulate_chain import simulate_chain_experiment

    angles = _configurations(joint_angles, params.n_links)
    durations = _positive_values("durations_s", durations_s, "s")
    resolutions = _positive_values("resolutions_hz", resolutions_hz, "Hz")
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int) or n_seeds < 2:
        raise ParameterError(f"n_seeds = {n_seeds!r}: a whole number >= 2 (a spread needs two)")
    if isinstance(base_seed, bool) or not isinstance(base_seed, int) or base_seed < 0:
        raise ParameterError(f"base_seed = {base_seed!r}: a whole number >= 0")
    name = channel or "tip_accel_m_s2"
    if name != "tip_accel_m_s2" and name not in (sensors or {}):
        raise ParameterError(f"channel {name!r}: not one of the sensors "
                             f"({', '.join(sensors or {}) or 'none'})")
    lo, hi = search_band_hz if search_band_hz is not None else (0.0, 0.5 * sample_rate_hz)
    reference, notes = _references(params, angles, kp, (lo, hi), n_peaks, n_modes,
                                   damping_ratio)
    seeds = tuple(base_seed + k for k in range(n_seeds))
    n_ref = reference.shape[1]
    statistics, done, total = [], 0, len(angles) * len(durations) * n_seeds
    for c, configuration in enumerate(angles):
        fits = np.full((len(resolutions), len(durations), n_seeds, n_ref, 3), np.nan)
        for d, duration in enumerate(durations):
            for k, seed in enumerate(seeds):
                run = simulate_chain_experiment(params, configuration, kp, duration,
                                                sample_rate_hz, seed=seed, n_modes=n_modes,
                                                band_hz=band_hz, sensors=sensors,
                                                damping_ratio=damping_ratio)
                u, y = run.data["voltage_v"].to_numpy(), run.data[name].to_numpy()
                for r, resolution in enumerate(resolutions):
                    fits[r, d, k] = _matched_fits(u, y, sample_rate_hz, resolution, n_peaks,
                                                  search_band_hz, reference[c])
                done += 1
                if progress is not None:
                    progress(done / total)
        statistics.append([[[error_statistics(fits[r, d, :, m, 0], fits[r, d, :, m, 1],
                                              fits[r, d, :, m, 2], float(reference[c, m]))
                             for m in range(n_ref)] for d in range(len(durations))]
                           for r in range(len(resolutions))])
    shortest = [[[shortest_duration(durations, p95=[s[m]["p95"] for s in per_duration],
                                    coverage=[s[m]["coverage"] for s in per_duration],
                                    target=target)
                  for m in range(n_ref)] for per_duration in per_resolution]
                for per_resolution in statistics]
    plan = ChainPlan(angles, resolutions, durations, seeds, reference, statistics, shortest,
                     float(target), ())
    return replace(plan, notes=tuple(notes + _outcome_notes(plan)))


def _configurations(joint_angles, n_links: int) -> np.ndarray:
    """The configurations as an (n, N - 1) array [rad], a 1-D input being one."""
    try:
        angles = np.asarray(joint_angles, float)
    except (TypeError, ValueError):
        raise ParameterError("joint_angles: numbers [rad], one row of theta2 ... thetaN per "
                             "configuration") from None
    if angles.ndim == 1:
        angles = angles.reshape(1, -1)
    if angles.ndim != 2 or angles.shape[0] == 0 or angles.shape[1] != n_links - 1:
        raise ParameterError(f"joint_angles: shape {np.shape(joint_angles)}, expected "
                             f"(n_configurations, {n_links - 1}): theta2 ... theta{n_links} "
                             f"[rad] per configuration of an arm of {n_links} links")
    if not np.all(np.isfinite(angles)):
        raise ParameterError("joint_angles: every angle finite [rad]")
    return angles


def _positive_values(name: str, values: Sequence[float], unit: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not out or any(not (math.isfinite(v) and v > 0) for v in out):
        raise ParameterError(f"{name}: finite and > 0 [{unit}], at least one")
    if len(set(out)) != len(out):
        raise ParameterError(f"{name}: a value is listed twice")
    return out


def _where(angles: np.ndarray) -> str:
    """A configuration in words, in degrees (the notes are read by people)."""
    if angles.size == 0:
        return "the single link"
    return ", ".join(f"theta{j + 2} = {math.degrees(a):.6g} deg" for j, a in enumerate(angles))


def _references(params, angles, kp, band, n_peaks, n_modes, damping_ratio,
                ) -> tuple[np.ndarray, list[str]]:
    """Per configuration the ``n_peaks`` lowest closed-loop poles in ``band`` [Hz] (NaN
    where fewer), and the notes saying what they are and where one is missing."""
    lo, hi = band
    found = []
    for configuration in angles:
        loop_hz, _ = chain_closed_loop_hz(params, configuration, kp, n_modes=n_modes,
                                          damping_ratio=damping_ratio)
        found.append(loop_hz[(loop_hz >= lo) & (loop_hz <= hi)][:n_peaks])
    n_ref = max(f.size for f in found)
    if n_ref == 0:
        raise ParameterError(f"no closed-loop pole in the band {lo:g}-{hi:g} Hz at any "
                             "configuration")
    reference = np.full((len(angles), n_ref), np.nan)
    for c, f in enumerate(found):
        reference[c, :f.size] = f
    notes = [f"reference: at each configuration the {n_ref} lowest closed-loop poles in "
             f"{lo:g}-{hi:g} Hz of the model that made the records ({n_modes} free modes), "
             "matched to the fits there"]
    for c, f in enumerate(found):
        if f.size < n_ref:
            notes.append(f"{_where(angles[c])}: only {f.size} closed-loop pole(s) in "
                         f"{lo:g}-{hi:g} Hz; mode(s) {f.size + 1}-{n_ref} have no reference "
                         "there and count as not found")
    return reference, notes


def _matched_fits(u, y, sample_rate_hz, resolution_hz, n_peaks, search_band_hz, reference):
    """(n_modes, 3): frequency and 95 % interval [Hz] of the fit matched to each reference
    pole, NaN where none (a record the identification refuses finds nothing)."""
    out = np.full((reference.size, 3), np.nan)
    try:
        found = identify_record(u, y, sample_rate_hz, resolution_hz=resolution_hz,
                                n_peaks=n_peaks, band_hz=search_band_hz)
    except IdentificationError:
        return out
    if found:
        for m, i in enumerate(match_modes([f[0] for f in found], reference)):
            if i is not None:
                out[m] = found[i][:3]
    return out


def _outcome_notes(plan: ChainPlan) -> list[str]:
    """A mode never identified at a configuration, and a mode no configuration's record
    length meets everywhere, each named."""
    notes = []
    n_ref = plan.reference_hz.shape[1]
    for c, per_resolution in enumerate(plan.statistics):
        lost = [m + 1 for m in range(n_ref) if math.isfinite(plan.reference_hz[c, m])
                and all(s[m]["found"] == 0 for per_duration in per_resolution
                        for s in per_duration)]
        if lost:
            notes.append(f"{_where(plan.joint_angles[c])}: mode(s) "
                         f"{', '.join(map(str, lost))} never identified (no seed, duration "
                         "or resolution found them)")
    for m, w in enumerate(plan.worst):
        if w["never_met"]:
            where = "; ".join(_where(plan.joint_angles[c]) for c in w["never_met"])
            notes.append(f"mode {m + 1}: no duration meets the target {plan.target:g} at "
                         f"{len(w['never_met'])} of {len(plan.joint_angles)} "
                         f"configuration(s) ({where}): the worst case has no duration")
    return notes
