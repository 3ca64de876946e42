"""Experiment planning for an arm of N links: record length needed per closed-loop mode.

The N-link counterpart of :mod:`flexarm.plan`, run in-process (no Dask): for every record
length and seed one virtual record of :func:`flexarm.simulate_chain.simulate_chain_experiment`
(a chosen channel, e.g. a strain gauge), identified by :func:`flexarm.plan.identify_record`;
each fitted resonance is matched (:func:`flexarm.compare.match_modes`) to the oscillatory
poles of the closed loop that made the records (:func:`flexarm.compare.chain.chain_closed_loop_hz`,
with the records' own model); the error statistics and the shortest length meeting the
target are :func:`flexarm.plan.error_statistics` and :func:`flexarm.plan.shortest_duration`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexarm.chain_parameters import ChainParameters
from flexarm.compare import match_modes
from flexarm.compare.chain import chain_closed_loop_hz
from flexarm.errors import IdentificationError, ParameterError
from flexarm.plan import error_statistics, identify_record, shortest_duration

__all__ = ["ChainPlan", "plan_chain"]


@dataclass(frozen=True)
class ChainPlan:
    """Per duration and mode, the error of the identified frequency over seeds.

    Attributes
    ----------
    durations_s : tuple of float
        Record lengths [s].
    reference_hz : ndarray
        The closed loop's pole frequencies the records come from [Hz], searched band only.
    statistics : list of list of dict
        ``statistics[d][m]``: :func:`flexarm.plan.error_statistics` of mode m at duration d.
    shortest_s : list of float or None
        Per mode, the shortest duration meeting ``target`` (None: none does).
    target : float
        Relative error target [-].
    notes : tuple of str
    """

    durations_s: tuple[float, ...]
    reference_hz: np.ndarray
    statistics: list[list[dict[str, float]]]
    shortest_s: list[float | None]
    target: float
    notes: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """The JSON layout of ``flexarm plan`` for an N-link arm (1-based ``mode``)."""
        return {"durations_s": list(self.durations_s), "target": self.target,
                "modes": [{"mode": m + 1, "reference_hz": float(f),
                           "shortest_duration_s": self.shortest_s[m],
                           "by_duration": [{"duration_s": d, **self.statistics[k][m]}
                                           for k, d in enumerate(self.durations_s)]}
                          for m, f in enumerate(self.reference_hz)],
                "notes": list(self.notes)}


def plan_chain(params: ChainParameters, joint_angles: Sequence[float], kp: Sequence[float],
               durations_s: Sequence[float], n_seeds: int, *, resolution_hz: float = 0.049,
               n_peaks: int = 3, target: float = 0.005, sample_rate_hz: float = 100.0,
               band_hz: tuple[float, float] = (0.0, 20.0),
               search_band_hz: tuple[float, float] | None = None, channel: str | None = None,
               sensors: dict | None = None, n_modes: int = 8, base_seed: int = 0,
               damping_ratio: float = 0.0,
               progress: Callable[[float], None] | None = None) -> ChainPlan:
    """Simulate and identify ``n_seeds`` records per duration; the error per mode.

    Parameters
    ----------
    params, joint_angles, kp
        The arm, theta2 ... thetaN [rad] and every servo's gain [V/rad].
    durations_s : sequence of float
        Record lengths [s].
    n_seeds : int
        Records per duration (seeds ``base_seed + k``).
    resolution_hz, n_peaks
        Of the identification (:func:`flexarm.plan.identify_record`).
    target : float
        Relative error whose 95th percentile a duration must meet [-].
    sample_rate_hz, band_hz
        Logging rate [Hz] and band of the injected noise [Hz].
    search_band_hz : tuple of float, optional
        Band the resonances are searched in [Hz]; the reference poles are those in it.
    channel : str, optional
        The response identified (a name of ``sensors``); default the tip accelerometer.
    sensors : dict, optional
        As :func:`flexarm.simulate_chain.simulate_chain_experiment` takes them.
    n_modes : int
        Free modes of the simulated closed loop (and of its reference poles).
    base_seed : int
    damping_ratio : float
        Structural damping of the simulated flexible modes [-].
    progress : callable, optional
        Called with the fraction of records done.

    Returns
    -------
    ChainPlan
    """
    from flexarm.simulate_chain import simulate_chain_experiment

    durations = tuple(float(d) for d in durations_s)
    if not durations or any(not (math.isfinite(d) and d > 0) for d in durations):
        raise ParameterError("durations_s: finite and > 0 [s], at least one")
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, int) or n_seeds < 2:
        raise ParameterError(f"n_seeds = {n_seeds!r}: a whole number >= 2 (a spread needs two)")
    name = channel or "tip_accel_m_s2"
    if name != "tip_accel_m_s2" and name not in (sensors or {}):
        raise ParameterError(f"channel {name!r}: not one of the sensors "
                             f"({', '.join(sensors or {}) or 'none'})")
    loop_hz, _ = chain_closed_loop_hz(params, joint_angles, kp, n_modes=n_modes,
                                      damping_ratio=damping_ratio)
    lo, hi = search_band_hz if search_band_hz is not None else (0.0, 0.5 * sample_rate_hz)
    reference = loop_hz[(loop_hz >= lo) & (loop_hz <= hi)][:n_peaks]
    if reference.size == 0:
        raise ParameterError(f"no closed-loop pole in the band {lo:g}-{hi:g} Hz")
    notes = [f"reference: the {reference.size} lowest closed-loop poles in {lo:g}-{hi:g} Hz "
             f"of the model that made the records ({n_modes} free modes)"]
    stats, done, total = [], 0, len(durations) * n_seeds
    for duration in durations:
        fits = np.full((n_seeds, reference.size, 3), np.nan)
        for k in range(n_seeds):
            run = simulate_chain_experiment(params, joint_angles, kp, duration, sample_rate_hz,
                                            seed=base_seed + k, n_modes=n_modes,
                                            band_hz=band_hz, sensors=sensors,
                                            damping_ratio=damping_ratio)
            y = run.data[name].to_numpy()
            try:
                found = identify_record(run.data["voltage_v"].to_numpy(), y, sample_rate_hz,
                                        resolution_hz=resolution_hz, n_peaks=n_peaks,
                                        band_hz=search_band_hz)
            except IdentificationError:
                found = []
            if found:
                of = match_modes([f[0] for f in found], reference)
                for m, i in enumerate(of):
                    if i is not None:
                        fits[k, m] = found[i][:3]
            done += 1
            if progress is not None:
                progress(done / total)
        stats.append([error_statistics(fits[:, m, 0], fits[:, m, 1], fits[:, m, 2],
                                       float(reference[m])) for m in range(reference.size)])
    shortest = [shortest_duration(durations, p95=[s[m]["p95"] for s in stats],
                                  coverage=[s[m]["coverage"] for s in stats], target=target)
                for m in range(reference.size)]
    return ChainPlan(durations, reference, stats, shortest, float(target), tuple(notes))
