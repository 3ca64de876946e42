"""The plan's grid and its tasks: one record simulated and identified at every resolution.

A task is a pure function of its grid point and seed index (:func:`task_seed`), so a rerun
gives the same numbers whatever the number of workers (:mod:`flexarm.plan.runner` runs them).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm import paper, validation
from flexarm.errors import IdentificationError, ParameterError
from flexarm.parameters import ArmParameters
from flexarm.simulate import DEFAULTS, simulate_experiment

if TYPE_CHECKING:
    from flexarm.modes import SystemModes

__all__ = ["PlanConfig", "identify_record", "run_task", "task_seed"]

#: Most tasks (angles x durations x seeds) of one plan: the task list is built in memory
#: (about 1 kB a task) and every task simulates a record.
MAX_TASKS = 100_000
#: Fewest and most samples of one record of a plan: a record shorter than 64 samples has no
#: spectrum to read a peak from; one of 1e7 samples (28 h at 100 Hz) needs about 0.5 GB on a
#: worker while it is simulated and identified.
MIN_RECORD_SAMPLES, MAX_RECORD_SAMPLES = 64, 1e7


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

    A 2 Hz oscillator (damping ratio 0.02) driven by 1000 s of white noise at 20 Hz:

    >>> omega = 2 * np.pi * 2.0
    >>> oscillator = signal.StateSpace([[0.0, 1.0], [-omega**2, -0.04 * omega]],
    ...                                [[0.0], [omega**2]], [[1.0, 0.0]], [[0.0]])
    >>> noise = np.random.default_rng(0).standard_normal(20_000)
    >>> _, response, _ = signal.dlsim(oscillator.to_discrete(0.05), noise)
    >>> fits = identify_record(noise, response.ravel(), 20.0, resolution_hz=0.02, n_peaks=1,
    ...                        band_hz=(1, 3), select="prominent")
    >>> [round(f, 2) for f, *_ in fits]
    [2.0]
    """
    from flexarm.identify import identify  # the identification layer, on first use

    ident = identify(np.asarray(voltage_v, float), np.asarray(tip_accel_m_s2, float),
                     float(sample_rate_hz), resolution_hz=resolution_hz, n_peaks=n_peaks,
                     band=band_hz, select=select)
    return [(float(f.frequency_hz), float(f.ci95_hz[0]), float(f.ci95_hz[1]),
             float(f.damping_ratio)) for f in ident.fits]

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
                 "seed": task_seed(self.base_seed, theta2_deg=t, duration_s=d,
                                   seed_index=i)}
                for t in self.theta2_deg for d in self.durations_s for i in range(self.n_seeds)]


def _task_key(theta2_deg: float, duration_s: float, seed_index: int) -> str:
    return f"theta2_deg={theta2_deg!r} duration_s={duration_s!r} seed_index={seed_index}"


def task_seed(base_seed: int, *, theta2_deg: float, duration_s: float, seed_index: int) -> int:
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
    >>> point = {"theta2_deg": 30.0, "duration_s": 150.0}
    >>> task_seed(0, **point, seed_index=0) == task_seed(0, **point, seed_index=0)
    True
    >>> task_seed(0, **point, seed_index=0) == task_seed(0, **point, seed_index=1)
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
    exp = simulate_experiment(params, math.radians(task["theta2_deg"]), kp=config["kp_v_per_rad"],
                              duration_s=task["duration_s"],
                              sample_rate_hz=config["sample_rate_hz"], seed=task["seed"],
                              theta2_deg=task["theta2_deg"],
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
def _log_modes(params: ArmParameters, theta2_deg: float) -> SystemModes:
    """The free-hub modes ``simulate_experiment`` would solve for this angle, solved once per
    worker process and angle (the same numbers: a pure function of its arguments; the exact
    solve is about a fifth of a task's time)."""
    from flexarm.modes import system_modes

    return system_modes(params, math.radians(theta2_deg), DEFAULTS["n_modes"],
                        shoulder_stiffness=0.0)
