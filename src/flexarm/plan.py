"""Experiment planning: how long to record at each angle to identify each mode within X %.

A campaign's question before it starts: at each elbow angle, at which resolution and for how
long must the arm be excited so that each resonance is identified within a target relative
error at 95 % confidence? :func:`run_plan` answers it by running the virtual experiment
(:func:`flexarm.simulate.simulate_experiment`) over a grid of angles × durations × seeds,
identifying every record at every resolution (:func:`flexarm.identify.identify_log`) and
comparing the fitted natural frequencies with the closed-loop model the records were made
from (:func:`flexarm.compare.model_frequencies`).

The grid runs on ``dask.distributed``: a ``LocalCluster`` of single-threaded worker processes
by default, or an existing scheduler. Each task is a pure function of its grid point and
seed index (:func:`task_seed` derives the simulator's seed with ``numpy.random.SeedSequence``),
so a rerun gives identical numbers whatever the number of workers. A task whose worker dies is
rescheduled by the scheduler (up to its ``allowed-failures``) and a task that raises is retried
(``retries``). Results stream to an append-only JSON-lines file as they finish, one line per
task, flushed and fsynced; a crash keeps what was done and ``resume=True`` skips it.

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

import contextlib
import functools
import json
import math
import os
import re
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flexarm import paper, validation
from flexarm._lazy import lazy_module
from flexarm.errors import FlexarmError, IdentificationError, OutputError, ParameterError
from flexarm.parameters import ArmParameters, parameters_digest
from flexarm.tools import atomic_write, unstaged

pd = lazy_module("pandas")

__all__ = [
    "COVERAGE_MIN",
    "QUANTILE",
    "PlanConfig",
    "PlanResult",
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

#: The confidence of the criterion: the quantile of |relative error| that must meet the target.
QUANTILE = 0.95
#: Smallest fraction of seeds whose 95 % interval must contain the model frequency.
COVERAGE_MIN = 0.90
#: File names inside a plan's output folder.
MANIFEST, RECORDS = "plan.json", "tasks.jsonl"
#: Longest wait for an existing scheduler to answer [s]: connection and handshake.
SCHEDULER_TIMEOUT_S = 30.0
#: Most tasks (angles x durations x seeds) of one plan: the task list is built in memory
#: (about 1 kB a task) and every task simulates a record.
MAX_TASKS = 100_000
_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")
#: Fewest and most samples of one record of a plan: a record shorter than 64 samples has no
#: spectrum to read a peak from; one of 1e7 samples (28 h at 100 Hz) needs about 0.5 GB on a
#: worker while it is simulated and identified.
MIN_RECORD_SAMPLES, MAX_RECORD_SAMPLES = 64, 1e7
#: Retries of a task that raised (a worker that died is the scheduler's ``allowed-failures``).
RETRIES = 3
_LOG_MODES = 5  # free-hub modes of the simulated logs (flexarm.simulate.DEFAULTS["n_modes"])


# --- the one adapter onto the identification ---------------------------------------------

def identify_record(voltage_v: np.ndarray, tip_accel_m_s2: np.ndarray, sample_rate_hz: float,
                    *, resolution_hz: float, n_peaks: int,
                    band_hz: tuple[float, float] | None = None, select: str = "lowest"
                    ) -> list[tuple[float, float, float, float]]:
    """Identify one record given as arrays: ``[(frequency_hz, ci_low_hz, ci_high_hz,
    damping_ratio), ...]``, one per fitted resonance, in the identification's order.

    The planner's one call into :mod:`flexarm.identify` (its layout may change: only this
    function then needs to follow).

    Parameters
    ----------
    voltage_v, tip_accel_m_s2 : ndarray
        Input [V] and output [m/s²] samples.
    sample_rate_hz : float
        Sample rate [Hz].
    resolution_hz : float
        Requested bin width of the Welch estimate the peaks are read from [Hz].
    n_peaks : int
        Resonances to look for: the lowest in frequency (in ``band_hz`` when given), or
        the most prominent with ``select="prominent"``.
    band_hz : tuple of float, optional
        Band searched and fitted [Hz]; None: the estimate's default band.
    select : {"lowest", "prominent"}, optional
        The selection rule of :func:`flexarm.identify.pick_peaks`.

    Returns
    -------
    list of tuple of float
        Natural frequency [Hz], its 95 % interval [Hz] and the damping ratio [-].

    Examples
    --------
    >>> import numpy as np
    >>> from scipy import signal
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(20_000)
    >>> w = 2 * np.pi * 2.0
    >>> b, a = signal.cont2discrete(([w * w], [1, 2 * 0.02 * w, w * w]), 0.05)[:2]
    >>> y = signal.lfilter(b.ravel(), a, u) + 1e-3 * rng.standard_normal(u.size)
    >>> fits = identify_record(u, y, 20.0, resolution_hz=0.02, n_peaks=1, band_hz=(1, 3),
    ...                        select="prominent")
    >>> [round(f, 2) for f, *_ in fits]
    [2.0]
    """
    from flexarm.identify import identify_log  # the identification layer, on first use
    from flexarm.identify.records import Log

    data = pd.DataFrame({"time_s": np.arange(len(voltage_v)) / sample_rate_hz,
                         "voltage_v": np.asarray(voltage_v, float),
                         "tip_accel_m_s2": np.asarray(tip_accel_m_s2, float)})
    ident = identify_log(Log(data=data, sample_rate_hz=float(sample_rate_hz)),
                         resolution_hz=resolution_hz, n_peaks=n_peaks, band=band_hz,
                         select=select)
    return [(float(f.frequency_hz), float(f.ci95_hz[0]), float(f.ci95_hz[1]),
             float(f.damping_ratio)) for f in ident.fits]


# --- the grid ------------------------------------------------------------------------------

@dataclass(frozen=True)
class PlanConfig:
    """A planning grid and its criterion.

    Attributes
    ----------
    theta2_deg : tuple of float
        Elbow angles [deg].
    durations_s : tuple of float
        Record lengths [s].
    resolutions_hz : tuple of float
        Requested resolutions of the estimate the peaks are read from [Hz].
    n_seeds : int
        Records per angle and duration (each identified at every resolution).
    target : float
        Target relative error of each mode's natural frequency [-] (0.005 for 0.5 %).
    base_seed : int
        Seed of the whole plan; :func:`task_seed` derives each record's seed from it.
    n_modes : int
        Modes to identify and report.
    kp : float
        Shoulder servo gain K_P [V/rad].
    sample_rate_hz : float
        Logging rate [Hz].
    """

    theta2_deg: tuple[float, ...]
    durations_s: tuple[float, ...]
    resolutions_hz: tuple[float, ...] = tuple(paper.RESOLUTIONS_HZ)
    n_seeds: int = 40
    target: float = 0.005
    base_seed: int = 0
    n_modes: int = 3
    kp: float = paper.SHOULDER_KP_V_PER_RAD
    sample_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        for name in ("theta2_deg", "durations_s", "resolutions_hz"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values:
                raise ParameterError(f"{name}: an empty list")
            if len(set(values)) != len(values):
                raise ParameterError(f"{name}: a value is listed twice ({list(values)})")
            object.__setattr__(self, name, values)
        for i, value in enumerate(self.theta2_deg):
            validation.finite(f"theta2_deg[{i}]", value, "deg")
        for i, value in enumerate(self.durations_s):
            validation.positive(f"durations_s[{i}]", value, "s")
            samples = value * self.sample_rate_hz
            if not MIN_RECORD_SAMPLES <= samples <= MAX_RECORD_SAMPLES:
                raise ParameterError(
                    f"durations_s[{i}] = {value:g}: {samples:.3g} samples at "
                    f"{self.sample_rate_hz:g} Hz; a record of the plan holds "
                    f"{MIN_RECORD_SAMPLES} to {MAX_RECORD_SAMPLES:g} samples "
                    f"({MIN_RECORD_SAMPLES / self.sample_rate_hz:g} to "
                    f"{MAX_RECORD_SAMPLES / self.sample_rate_hz:g} s)")
        for i, value in enumerate(self.resolutions_hz):
            validation.positive(f"resolutions_hz[{i}]", value, "Hz")
        validation.count("n_seeds", self.n_seeds)
        n_tasks = len(self.theta2_deg) * len(self.durations_s) * self.n_seeds
        if n_tasks > MAX_TASKS:
            raise ParameterError(f"n_seeds = {self.n_seeds}: {n_tasks} tasks ("
                                 f"{len(self.theta2_deg)} angles x {len(self.durations_s)} "
                                 f"durations x {self.n_seeds} seeds); a plan has at most "
                                 f"{MAX_TASKS}")
        validation.within("target", self.target, 0.0, 1.0)
        if self.target == 0:
            raise ParameterError("target = 0: expected a relative error > 0 (0.005 for 0.5 %)")
        validation.count("base_seed", self.base_seed, lo=0)
        validation.count("n_modes", self.n_modes)
        validation.nonnegative("kp", self.kp, "V/rad")
        validation.positive("sample_rate_hz", self.sample_rate_hz, "Hz")

    def to_dict(self) -> dict[str, Any]:
        """The configuration as plain JSON values (the manifest ``plan.json``)."""
        return {"theta2_deg": list(self.theta2_deg), "durations_s": list(self.durations_s),
                "resolutions_hz": list(self.resolutions_hz), "n_seeds": self.n_seeds,
                "target": self.target, "base_seed": self.base_seed, "n_modes": self.n_modes,
                "kp_v_per_rad": self.kp, "sample_rate_hz": self.sample_rate_hz}

    def tasks(self) -> list[dict[str, Any]]:
        """One task per (angle, duration, seed index), in a fixed order."""
        return [{"key": _task_key(t, d, i), "theta2_deg": t, "duration_s": d, "seed_index": i,
                 "seed": task_seed(self.base_seed, t, d, i)}
                for t in self.theta2_deg for d in self.durations_s for i in range(self.n_seeds)]


def _task_key(theta2_deg: float, duration_s: float, seed_index: int) -> str:
    return f"theta2_deg={theta2_deg!r} duration_s={duration_s!r} seed_index={seed_index}"


def task_seed(base_seed: int, theta2_deg: float, duration_s: float, seed_index: int) -> int:
    """The simulator's seed of one record: a pure function of the grid point and seed index.

    ``numpy.random.SeedSequence`` of (base_seed, angle in µdeg, duration in µs, seed index)
    (the angle zigzag-coded so that negative angles map to distinct non-negative integers),
    reduced to 63 bits. It does not depend on the resolution: every resolution is applied to
    the same record (common random numbers, so resolutions are compared on the same data).

    Parameters
    ----------
    base_seed : int
        The plan's seed (>= 0).
    theta2_deg, duration_s : float
        Elbow angle [deg] and record length [s].
    seed_index : int
        Index of the record at this grid point (>= 0).

    Returns
    -------
    int
        A seed in [0, 2^63).

    Examples
    --------
    >>> task_seed(0, 30.0, 150.0, 0) == task_seed(0, 30.0, 150.0, 0)
    True
    >>> task_seed(0, 30.0, 150.0, 0) == task_seed(0, 30.0, 150.0, 1)
    False
    """
    micro_deg = round(theta2_deg * 1e6)
    zigzag = 2 * micro_deg if micro_deg >= 0 else -2 * micro_deg - 1
    entropy = [int(base_seed), zigzag, round(duration_s * 1e6), int(seed_index)]
    state = np.random.SeedSequence(entropy).generate_state(1, np.uint64)[0]
    return int(state >> np.uint64(1))


def run_task(task: Mapping[str, Any], params: ArmParameters,
             config: Mapping[str, Any]) -> dict[str, Any]:
    """Simulate one record and identify it at every resolution: one line of ``tasks.jsonl``.

    Parameters
    ----------
    task : mapping
        An element of :meth:`PlanConfig.tasks`.
    params : ArmParameters
        Arm and servo parameters.
    config : mapping
        :meth:`PlanConfig.to_dict`.

    Returns
    -------
    dict
        The task's fields and ``results``: per resolution, ``{"resolution_hz", "fits":
        [[frequency_hz, ci_low_hz, ci_high_hz, damping_ratio], ...], "error"}`` with
        ``error`` the identification's message when it could not identify the record (its
        modes then count as not found), else None.

    Examples
    --------
    >>> from flexarm.parameters import load_parameters
    >>> cfg = PlanConfig(theta2_deg=(30,), durations_s=(150,), resolutions_hz=(0.049,),
    ...                  n_seeds=1)
    >>> record = run_task(cfg.tasks()[0], load_parameters(), cfg.to_dict())
    >>> [round(f[0], 2) for f in record["results"][0]["fits"]]
    [0.18, 0.86, 4.48]
    """
    from flexarm.simulate import simulate_experiment  # the simulation layer, on first use

    exp = simulate_experiment(params, math.radians(task["theta2_deg"]), config["kp_v_per_rad"],
                              task["duration_s"], config["sample_rate_hz"], seed=task["seed"],
                              elbow_angle_deg=task["theta2_deg"],
                              modes=_log_modes(params, float(task["theta2_deg"])))
    u = exp.data["voltage_v"].to_numpy()
    y = exp.data["tip_accel_m_s2"].to_numpy()
    results = []
    for r in config["resolutions_hz"]:
        # A record too short to identify is an outcome of the plan, not a failure of it.
        try:
            fits, error = identify_record(u, y, config["sample_rate_hz"], resolution_hz=r,
                                          n_peaks=config["n_modes"]), None
        except IdentificationError as exc:
            fits, error = [], str(exc)
        results.append({"resolution_hz": r, "fits": [list(fit) for fit in fits],
                        "error": error})
    return {**dict(task), "results": results}


@functools.lru_cache(maxsize=64)
def _log_modes(params: ArmParameters, theta2_deg: float):
    """The free-hub modes ``simulate_experiment`` would solve for this angle, solved once per
    worker process and angle (the same numbers: a pure function of its arguments; the exact
    solve is about a fifth of a task's time)."""
    from flexarm.modes import system_modes

    return system_modes(params, math.radians(theta2_deg), _LOG_MODES, shoulder_stiffness=0.0)


# --- the answer, from arrays ----------------------------------------------------------------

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


def shortest_duration(durations_s: Sequence[float], p95: Sequence[float],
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
    >>> shortest_duration([150, 300, 600], [0.02, 0.004, 0.003], [0.95, 0.92, 0.9], 0.005)
    300.0
    >>> shortest_duration([150, 300], [0.004, 0.02], [0.95, 0.95], 0.005) is None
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


def reference_frequencies(params: ArmParameters, theta2_deg: float, kp: float,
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
    >>> reference_frequencies(load_parameters(), 30.0, 8.7, 3).round(3)
    array([0.178, 0.855, 4.483])
    """
    from flexarm.compare import match_modes, model_frequencies

    model = model_frequencies(params, math.radians(theta2_deg), kp, n_modes=n_modes,
                              n_model_modes=_LOG_MODES)
    of = match_modes(model.closed_loop_hz, model.clamped_hz)
    return np.array([math.nan if j is None else float(model.closed_loop_hz[j]) for j in of])


# --- records on disk ------------------------------------------------------------------------

def load_records(path: str | Path) -> dict[str, dict[str, Any]]:
    """The finished tasks of a ``tasks.jsonl``, by key.

    A last line without its newline (a run killed while writing it) is ignored; any other
    line that is not a task record is an error.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    dict
        Task key → record of :func:`run_task`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "tasks.jsonl"
    >>> _ = p.write_text('{"key": "a", "results": []}\\n{"key": "b", "resu')
    >>> list(load_records(p))
    ['a']
    """
    path = Path(path)
    if not path.exists():
        return {}
    records: dict[str, dict[str, Any]] = {}
    with open(path, "rb") as handle:
        lines = handle.read().split(b"\n")
    # After the last "\n" comes either nothing or a line cut off by a crash.
    for number, raw in enumerate(lines[:-1], start=1):
        try:
            record = json.loads(raw)
            key = record["key"]
        except (ValueError, TypeError, KeyError):
            raise OutputError(f"{path}: line {number} is not a task record; remove it or run "
                              "the plan into another folder") from None
        records[key] = record
    return records


def _drop_partial_line(path: Path) -> None:
    """Cut a last line that a crash left without its newline (appends then start whole)."""
    if not path.exists():
        return
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end != len(data):
        with open(path, "r+b") as handle:
            handle.truncate(end)


def _check_manifest(out_dir: Path, manifest: dict[str, Any], resume: bool) -> None:
    path = out_dir / MANIFEST
    if path.exists():
        if not resume:
            raise OutputError(f"{path}: a plan was already run into this folder; pass "
                              "resume=True to finish it, or choose another folder")
        try:
            previous = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            raise OutputError(f"{path}: not a plan manifest (invalid JSON)") from None
        if previous != manifest:
            changed = sorted(k for k in set(previous) | set(manifest)
                             if previous.get(k) != manifest.get(k))
            raise OutputError(f"{path}: the plan in this folder differs in "
                              f"{', '.join(changed)}; resume it with the same options, or "
                              "choose another folder")
        return
    if (out_dir / RECORDS).exists():
        raise OutputError(f"{out_dir / RECORDS}: task records without a {MANIFEST}; choose "
                          "another folder")
    with unstaged(), atomic_write(path) as handle:  # before any record: --resume needs it
        json.dump(manifest, handle, indent=2)
        handle.write("\n")


# --- running on dask ------------------------------------------------------------------------

def check_scheduler_address(scheduler: str) -> str:
    """Refuse a scheduler address that is not ``tcp://HOST:PORT`` (or ``tls://``), one line.

    Examples
    --------
    >>> check_scheduler_address("tcp://10.0.0.5:8786")
    'tcp://10.0.0.5:8786'
    >>> try:
    ...     check_scheduler_address("10.0.0.5")
    ... except ParameterError as exc:
    ...     print(exc)
    scheduler '10.0.0.5': expected an address tcp://HOST:PORT (or tls://HOST:PORT)
    """
    match = _ADDRESS.fullmatch(scheduler.strip())
    if match is None:
        raise ParameterError(f"scheduler {scheduler!r}: expected an address tcp://HOST:PORT "
                             "(or tls://HOST:PORT)")
    if not 1 <= int(match.group(3)) <= 65535:
        raise ParameterError(f"scheduler {scheduler!r}: port {match.group(3)} is not "
                             "1 to 65535")
    return scheduler.strip()


def _probe_scheduler(address: str) -> None:
    """Refuse, within :data:`SCHEDULER_TIMEOUT_S`, a ``tcp://`` address that is no dask
    scheduler: nothing listening, or a port that accepts and never answers (dask's own
    client would wait on that one for good). A scheduler sends its handshake as soon as it
    accepts; TLS addresses (where the client speaks first) are left to dask."""
    import socket

    if not address.startswith("tcp://"):
        return
    host, port = address.removeprefix("tcp://").rsplit(":", 1)
    host = host.strip("[]")
    try:
        with socket.create_connection((host, int(port)), timeout=SCHEDULER_TIMEOUT_S) as sock:
            sock.settimeout(SCHEDULER_TIMEOUT_S)
            if not sock.recv(1):
                raise OutputError(f"scheduler {address}: closed the connection without a "
                                  "word; not a dask scheduler")
    except TimeoutError:
        raise OutputError(f"scheduler {address}: no answer within {SCHEDULER_TIMEOUT_S:g} s "
                          "(a dask scheduler answers at once); is it a dask scheduler's "
                          "port?") from None
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"scheduler {address}: cannot connect "
                          f"({exc.strerror or exc})") from None


def _client(scheduler: str | None, n_workers: int | None):
    """A dask client and the LocalCluster it owns (None for an existing scheduler).

    An existing scheduler must answer within :data:`SCHEDULER_TIMEOUT_S` (a port that
    accepts and never answers is refused then, not waited on for good). The local cluster's
    workers log only errors of their own (a task's refusal reaches the caller as its one
    line, not as the workers' "Compute Failed" blocks).
    """
    import logging

    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        address = check_scheduler_address(scheduler)
        _probe_scheduler(address)
        try:
            return Client(address, timeout=f"{SCHEDULER_TIMEOUT_S:g}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            detail = " ".join(str(exc).split())[:160] or type(exc).__name__
            raise OutputError(f"scheduler {scheduler}: cannot connect within "
                              f"{SCHEDULER_TIMEOUT_S:g} s ({detail})") from None
    n = ((os.cpu_count() or 1) if n_workers is None
         else validation.count("n_workers", n_workers))
    # Loopback only; the scheduler's HTTP server (health routes) on a free port, not 8787.
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address="127.0.0.1:0",
                           silence_logs=logging.CRITICAL)
    return Client(cluster), cluster


def run_plan(config: PlanConfig, params: ArmParameters, out_dir: str | Path, *,
             scheduler: str | None = None, n_workers: int | None = None,
             resume: bool = False, retries: int = RETRIES,
             progress: Callable[[int, int], None] | None = None,
             task_function: Callable[..., dict[str, Any]] = run_task) -> PlanResult:
    """Run the plan's grid on dask, streaming each finished task to ``out_dir/tasks.jsonl``.

    Parameters
    ----------
    config : PlanConfig
        The grid and the criterion.
    params : ArmParameters
        Arm and servo parameters.
    out_dir : str or Path
        Folder of the run (created): ``plan.json`` (the configuration and the parameters'
        digest) and ``tasks.jsonl`` (one line per finished task, in completion order).
    scheduler : str, optional
        Address of an existing dask scheduler (``tcp://HOST:PORT``); None: a LocalCluster.
    n_workers : int, optional
        Worker processes of the LocalCluster (one thread each); default the core count.
    resume : bool
        Finish a plan already started in ``out_dir`` (same configuration), skipping the
        tasks in its ``tasks.jsonl``. Without it an existing plan in ``out_dir`` is refused.
    retries : int
        Retries of a task that raised; a task whose worker died is rescheduled by the
        scheduler (``distributed.scheduler.allowed-failures``, 3 by default).
    progress : callable, optional
        Called with (tasks done, total) after each finished task and once at the start.
    task_function : callable
        ``f(task, params, config) -> record``; :func:`run_task` (tests substitute one).

    Returns
    -------
    PlanResult
        The summary, from the records sorted in the grid's order.

    Raises
    ------
    OutputError
        ``out_dir`` cannot be written, holds another plan, or the scheduler is unreachable.
    FlexarmError
        A task failed (its own error) or killed its workers too often.

    Examples
    --------
    >>> import tempfile
    >>> from flexarm.parameters import load_parameters
    >>> cfg = PlanConfig(theta2_deg=(30,), durations_s=(60, 120), n_seeds=2)
    >>> result = run_plan(cfg, load_parameters(), tempfile.mkdtemp(),
    ...                   n_workers=2)  # doctest: +SKIP
    >>> result.to_dataframe().columns[:4].tolist()  # doctest: +SKIP
    ['mode', 'theta2_deg', 'resolution_hz', 'duration_s']
    """
    out_dir = Path(out_dir)
    if scheduler is not None:
        check_scheduler_address(scheduler)
    created = not out_dir.exists()
    had_manifest = (out_dir / MANIFEST).exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out_dir}: cannot create the folder ({exc.strerror})") from None
    try:
        return _run_plan(config, params, out_dir, scheduler=scheduler, n_workers=n_workers,
                         resume=resume, retries=retries, progress=progress,
                         task_function=task_function)
    except BaseException:
        if not had_manifest:
            _remove_unstarted(out_dir, created)
        raise


def _remove_unstarted(out_dir: Path, created: bool) -> None:
    """After a failed run that finished no task: its manifest and empty record file
    removed (a plain rerun is then not refused), and the folder if this run created it."""
    records = out_dir / RECORDS
    with contextlib.suppress(OSError):
        if records.exists() and records.stat().st_size:
            return  # finished tasks are kept for --resume
        records.unlink(missing_ok=True)
        (out_dir / MANIFEST).unlink(missing_ok=True)
        if created:
            out_dir.rmdir()


def _run_plan(config: PlanConfig, params: ArmParameters, out_dir: Path, *, scheduler,
              n_workers, resume, retries, progress, task_function) -> PlanResult:
    cfg = config.to_dict()
    _check_manifest(out_dir, {**cfg, "params_sha256": parameters_digest(params)}, resume)
    records_path = out_dir / RECORDS
    _drop_partial_line(records_path)
    done = load_records(records_path)
    tasks = config.tasks()
    keys = {t["key"] for t in tasks}
    stray = sorted(set(done) - keys)
    if stray:
        raise OutputError(f"{records_path}: task {stray[0]!r} is not in this plan's grid")
    todo = [t for t in tasks if t["key"] not in done]
    total = len(tasks)
    if progress is not None and not todo:
        progress(len(done), total)
    if todo:  # the first progress report once the cluster answers
        _compute(todo, params, cfg, records_path, done, total, scheduler=scheduler,
                 n_workers=n_workers, retries=retries, progress=progress,
                 task_function=task_function)
    return summarise(config, params, [done[t["key"]] for t in tasks])


def _compute(todo, params, cfg, records_path: Path, done: dict, total: int, *, scheduler,
             n_workers, retries, progress, task_function) -> None:
    from dask.distributed import KilledWorker, as_completed

    client, cluster = _client(scheduler, n_workers)
    if progress is not None:
        progress(len(done), total)
    try:
        run = uuid.uuid4().hex[:8]  # keys unique to this run on a shared scheduler
        futures = client.map(task_function, todo, params=params, config=cfg,
                             key=[f"flexarm-plan-{run}-{t['key']}" for t in todo],
                             retries=retries, pure=False)
        try:
            with open(records_path, "a", encoding="utf-8") as handle:
                for future in as_completed(futures):
                    record = future.result()
                    handle.write(json.dumps(record, allow_nan=False) + "\n")
                    handle.flush()
                    os.fsync(handle.fileno())
                    done[record["key"]] = record
                    if progress is not None:
                        progress(len(done), total)
        except KilledWorker as exc:
            raise FlexarmError(f"a task killed its workers too often ({exc}); "
                               f"{len(done)} of {total} tasks are kept in {records_path}, "
                               "run it again with resume=True to finish") from None
        except OSError as exc:
            raise OutputError(f"{records_path}: cannot append ({exc.strerror})") from None
        finally:
            client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            _close_local(cluster)


#: Seconds a worker process of the local cluster is given to exit before it is killed. A
#: worker that has imported scipy, pandas and python-control takes 2-12 s to finalise on a
#: busy 2-core machine (measured), more than the 4 s the nanny allows by default on close
#: (it then kills it and logs "Worker process still alive ... killing", or a traceback).
_WORKER_EXIT_S = 60.0


async def _close_workers(nannies, timeout: float) -> None:
    import asyncio

    await asyncio.gather(*(nanny.close(timeout=timeout) for nanny in nannies))


def _close_local(cluster) -> None:
    """Close the local cluster: its worker processes first, each given
    :data:`_WORKER_EXIT_S` to exit on its own, then the scheduler (the client is closed
    before): nothing is killed after a finished run, and nothing is logged."""
    cluster.sync(_close_workers, list(cluster.workers.values()), _WORKER_EXIT_S)
    cluster.close()


# --- the summary ----------------------------------------------------------------------------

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

    def plot(self, ax=None):
        """Error (95th percentile of |relative error|) against duration, one line per mode,
        angle and resolution, one panel per mode, with the target line.

        Returns the matplotlib Figure (a new one when ``ax`` is None; else ``ax``'s figure,
        everything drawn on that one Axes).
        """
        from matplotlib.figure import Figure

        modes = sorted({r["mode"] for r in self.rows})
        if ax is None:
            fig = Figure(figsize=(4.0 * len(modes), 3.4), layout="constrained")
            axes = fig.subplots(1, len(modes), squeeze=False)[0]
        else:
            fig, axes = ax.figure, [ax] * len(modes)
        markers, styles = "osD^vP*Xh", ("-", "--", ":", "-.")
        for axis, mode in zip(axes, modes):
            missing_label = "no estimate (mode not found)"
            for i, theta in enumerate(self.config.theta2_deg):
                for j, res in enumerate(self.config.resolutions_hz):
                    sel = [r for r in self.rows if r["mode"] == mode and
                           r["theta2_deg"] == theta and r["resolution_hz"] == res]
                    x = [r["duration_s"] for r in sel]
                    y = [r["p95"] if math.isfinite(r["p95"]) else math.nan for r in sel]
                    # a marker per angle and a line style per resolution, open markers
                    # growing with the curve's index: curves that coincide stay apart
                    (line,) = axis.loglog(x, [100 * v for v in y],
                                          marker=markers[i % len(markers)],
                                          ms=3 + 1.5 * ((i + j) % 3), mfc="none",
                                          ls=styles[j % len(styles)], lw=1,
                                          label=f"{theta:g}° / {res:g} Hz")
                    gone = [d for d, v in zip(x, y, strict=True) if not math.isfinite(v)]
                    if gone:  # marked on the axis's floor, in the curve's colour
                        axis.plot(gone, [0.03] * len(gone), "x", color=line.get_color(),
                                  ms=7, mew=1.5, transform=axis.get_xaxis_transform(),
                                  clip_on=False, label=missing_label)
                        missing_label = None
            axis.axhline(100 * self.config.target, color="k", ls="--", lw=1, label="target")
            axis.set_title(f"mode {mode}")
            axis.set_xlabel("record length [s]")
            axis.set_ylabel(f"p{round(100 * QUANTILE)} |error| [%]")
        axes[-1].legend(fontsize=6, ncol=2)
        return fig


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
        reference = reference_frequencies(params, theta, config.kp, config.n_modes)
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
                                     [r["p95"] for r in mode_rows],
                                     [r["coverage"] for r in mode_rows], config.target)})
    rows.sort(key=lambda r: (r["mode"], r["theta2_deg"], r["resolution_hz"], r["duration_s"]))
    shortest.sort(key=lambda r: (r["mode"], r["theta2_deg"], r["resolution_hz"]))
    return PlanResult(config=config, rows=rows, shortest=shortest, records=list(records))
