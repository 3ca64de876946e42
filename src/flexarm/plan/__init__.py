"""Experiment planning: how long to record at each angle to identify each mode within X %.

A campaign's question before it starts: at each elbow angle, at which resolution and for how
long must the arm be excited so that each resonance is identified within a target relative
error at 95 % confidence? :func:`run_plan` answers it by running the virtual experiment
(:func:`flexarm.simulate.simulate_experiment`) over a grid of angles × durations × seeds,
identifying every record at every resolution (:func:`flexarm.identify.identify`) and
comparing the fitted natural frequencies with the closed-loop model the records were made
from (:func:`flexarm.compare.model_frequencies`).

One module per job:

* :mod:`~flexarm.plan.grid`: the grid (:class:`PlanConfig`) and its tasks, each a pure function
  of its grid point and seed index (:func:`task_seed` derives the simulator's seed with
  ``numpy.random.SeedSequence``), so a rerun gives identical numbers whatever the number of
  workers; :func:`run_task` simulates one record and identifies it (:func:`identify_record`);
* :mod:`~flexarm.plan.runner`: the campaign runner on ``dask.distributed`` (:func:`run_plan`),
  retries, the append-only ``tasks.jsonl`` and ``resume=True``;
* :mod:`~flexarm.plan.criterion`: the answer (:func:`error_statistics`,
  :func:`shortest_duration`, :func:`summarise`, :class:`PlanResult`);
* :mod:`~flexarm.plan.figures`: the figure of error against duration.

Notes
-----
**The criterion.** For mode *m*, angle θ₂, resolution and duration *T*, let
:math:`e_i = (\\hat f_i - f_m)/f_m` over the seeds *i*, where :math:`f_m` is the closed-loop
natural frequency of the model the log came from and :math:`\\hat f_i` the fitted one (a mode
the identification did not find counts as :math:`|e_i| = \\infty`). The duration *meets the
target* when the 95th percentile of :math:`|e_i|` is at most the target **and** the fits' 95 %
intervals contain :math:`f_m` for at least 90 % of the seeds (the interval is then honest at
that length). The *shortest duration* is the shortest grid duration that meets the target and
from which every longer grid duration meets it too (None if there is none). With *n* seeds the
95th percentile is itself an estimate (40 seeds: the 38th-39th order statistic).

**The law the estimator predicts.** The modal fit of :mod:`flexarm.identify` is a least-squares
fit to the DFT bins of the whole record (bin width 1/T). For a fixed excitation and noise the
signal-to-noise ratio per bin does not depend on *T*, while the number of bins inside the
resonance's half-power band, :math:`2\\zeta f_m T`, grows ∝ T (for the Welch estimate at a
fixed resolution, likewise, the number of averaged segments grows ∝ T). The Gauss-Newton
variance of :math:`\\hat f` is inversely proportional to the number of independent bins, so
:math:`\\sigma_f \\propto 1/\\sqrt{T}`; tests/test_plan.py checks it on a synthetic
single-mode system.
"""

from __future__ import annotations

from flexarm.plan.criterion import (
    COVERAGE_MIN,
    QUANTILE,
    PlanResult,
    error_statistics,
    reference_frequencies,
    shortest_duration,
    summarise,
)
from flexarm.plan.grid import PlanConfig, identify_record, run_task, task_seed
from flexarm.plan.runner import MANIFEST, check_scheduler_address, load_records, run_plan

__all__ = [
    "COVERAGE_MIN",
    "MANIFEST",
    "QUANTILE",
    "PlanConfig",
    "PlanResult",
    "check_scheduler_address",
    "error_statistics",
    "identify_record",
    "load_records",
    "reference_frequencies",
    "run_plan",
    "run_task",
    "shortest_duration",
    "summarise",
    "task_seed",
]
