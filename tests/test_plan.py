"""Tests of flexarm.plan and ``flexarm plan``: determinism on dask, worker loss, resume, and
the 1/sqrt(T) law of the frequency error on a synthetic single-mode system."""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
from scipy import signal

from flexarm.cli import main
from flexarm.errors import OutputError, ParameterError
from flexarm.parameters import load_parameters
from flexarm.plan import (
    PlanConfig,
    error_statistics,
    identify_record,
    load_records,
    run_plan,
    run_task,
    shortest_duration,
    task_seed,
)

# The worker processes unpickle the test's task functions by value (this module is not on
# their import path).
cloudpickle.register_pickle_by_value(sys.modules[__name__])

# A tiny grid: 1 angle x 2 durations x 1 resolution x 2 seeds = 4 tasks of < 0.3 s each.
TINY = PlanConfig(theta2_deg=(30.0,), durations_s=(40.0, 80.0), resolutions_hz=(0.098,),
                  n_seeds=2)
PARAMS = load_parameters()


def _sorted(records):
    return sorted(records, key=lambda r: r["key"])


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The tiny grid on a LocalCluster of one worker: what every other run must reproduce."""
    out = tmp_path_factory.mktemp("plan1")
    return out, run_plan(TINY, PARAMS, out, n_workers=1)


@pytest.fixture(scope="module")
def two_workers():
    """One LocalCluster of two single-threaded worker processes, shared by the tests that
    run on two workers (each cluster start costs seconds)."""
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster:
        yield cluster.scheduler_address


def test_seed_is_a_pure_function_of_grid_point_and_index():
    seeds = {task_seed(0, theta2_deg=t, duration_s=d, seed_index=i)
             for t in (-30.0, 30.0) for d in (150.0, 300.0) for i in range(3)}
    assert len(seeds) == 12  # distinct for every grid point and index, negative angles too
    point = {"theta2_deg": 30.0, "duration_s": 150.0, "seed_index": 2}
    assert task_seed(0, **point) == task_seed(0, **point)
    assert task_seed(1, **point) != task_seed(0, **point)
    assert all(0 <= s < 2**63 for s in seeds)


def test_records_are_what_a_direct_call_gives(reference):
    _, result = reference
    task = TINY.tasks()[3]
    direct = run_task(task, PARAMS, TINY.to_dict())
    on_dask = next(r for r in result.records if r["key"] == task["key"])
    assert json.loads(json.dumps(direct)) == on_dask


def test_one_and_two_workers_give_identical_results(reference, two_workers, tmp_path):
    _, one = reference
    two = run_plan(TINY, PARAMS, tmp_path, scheduler=two_workers)
    assert _sorted(two.records) == _sorted(one.records)
    assert json.dumps(two.rows, default=str) == json.dumps(one.rows, default=str)


def _dies_once(flag: str):
    """A task function whose first call (over all workers) kills its worker process."""
    def task(task, params, config):
        try:
            os.close(os.open(flag, os.O_CREAT | os.O_EXCL))
        except FileExistsError:
            return run_task(task, params, config)
        os._exit(1)  # the worker process dies mid-task, as a crash or an OOM kill would
    return task


def test_a_killed_worker_is_replaced_and_the_result_is_identical(reference, two_workers,
                                                                tmp_path):
    _, one = reference
    flag = tmp_path / "killed"
    result = run_plan(TINY, PARAMS, tmp_path / "out", scheduler=two_workers,
                      task_function=_dies_once(str(flag)))
    assert flag.exists()  # a worker did die
    assert _sorted(result.records) == _sorted(one.records)


def _counting(folder: str):
    def task(task, params, config):
        Path(folder, f"{task['seed']}").touch()
        return run_task(task, params, config)
    return task


class _Stop(Exception):
    pass


def test_resume_after_an_interruption_computes_only_what_is_missing(reference, two_workers,
                                                                    tmp_path):
    _, one = reference
    out = tmp_path / "out"

    def stop_after_two(done, total):
        if done == 2:
            raise _Stop
    with pytest.raises(_Stop):
        run_plan(TINY, PARAMS, out, scheduler=two_workers, progress=stop_after_two)
    kept = load_records(out / "tasks.jsonl")
    assert len(kept) == 2
    with open(out / "tasks.jsonl", "a") as handle:  # a crash while a line was written
        handle.write('{"key": "theta2_deg=30.0 dur')
    with pytest.raises(OutputError, match="resume=True"):
        run_plan(TINY, PARAMS, out, scheduler=two_workers)
    with pytest.raises(OutputError, match="differs in n_seeds"):
        run_plan(PlanConfig(theta2_deg=(30.0,), durations_s=(40.0, 80.0),
                            resolutions_hz=(0.098,), n_seeds=3), PARAMS, out, resume=True)
    calls = tmp_path / "calls"
    calls.mkdir()
    result = run_plan(TINY, PARAMS, out, scheduler=two_workers, resume=True,
                      task_function=_counting(str(calls)))
    finished = {r["seed"] for r in kept.values()}
    computed = {int(p.name) for p in calls.iterdir()}
    assert computed == {t["seed"] for t in TINY.tasks()} - finished  # only the missing two
    assert _sorted(result.records) == _sorted(one.records)
    lines = (out / "tasks.jsonl").read_text().splitlines()
    assert len(lines) == 4 and all(json.loads(line) for line in lines)


def test_cli_writes_the_summary_of_a_finished_plan(reference, capsys):
    out, result = reference
    status = main(["plan", "--theta2", "30", "--durations", "40,80", "--resolutions", "0.098",
                   "--seeds", "2", "--out", str(out), "--resume", "--format", "json"])
    assert status == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["config"]["target"] == 0.005
    assert len(payload["shortest"]) == 3 and len(payload["rows"]) == 6
    for name in ("summary.csv", "summary.json", "error_vs_duration.png"):
        assert (out / name).stat().st_size > 0
    # Each row's p95, recomputed by hand: the fit nearest the model frequency (within 30 %)
    # of each record, a record without one an infinite error; with 2 seeds the "higher" 95th
    # percentile is the larger error. JSON writes inf as null.
    for row in payload["rows"]:
        errors = []
        for rec in result.records:
            if rec["duration_s"] != row["duration_s"]:
                continue
            rel = [abs(fit[0] / row["reference_hz"] - 1) for fit in rec["results"][0]["fits"]]
            errors.append(min([e for e in rel if e < 0.3], default=math.inf))
        expected = max(errors)
        if math.isinf(expected):
            assert row["p95"] is None
        else:
            assert row["p95"] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("argv, message", [
    (["--target", "5"], "did you mean 5%"),
    (["--target", "0%"], "between 0 and 100"),
    (["--durations", "0,10"], "must be > 0"),
    (["--durations", "10,10"], "listed twice"),
    (["--seeds", "0"], "whole number from 1 to 10000"),
], ids=["target-not-a-fraction", "target-zero", "duration-zero", "duration-twice", "seeds-0"])
def test_cli_misuse_is_one_line(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["plan", "--out", str(tmp_path / "x"), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_cli_refuses_a_folder_holding_a_plan(reference, capsys):
    out, _ = reference
    status = main(["plan", "--theta2", "30", "--durations", "40,80", "--resolutions", "0.098",
                   "--seeds", "2", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and "--resume" in err and len(err.splitlines()) == 1


def test_config_refuses_bad_values():
    with pytest.raises(ParameterError, match="durations_s"):
        PlanConfig(theta2_deg=(0,), durations_s=())
    with pytest.raises(ParameterError, match="target"):
        PlanConfig(theta2_deg=(0,), durations_s=(10,), target=0)


def test_error_statistics_by_hand():
    # errors +1 %, -2 %, +3 % and one not found: p95 is the 4th order statistic (inf);
    # intervals: the first two contain 1.0, the third does not.
    est = [1.01, 0.98, 1.03, math.nan]
    lo = [1.00, 0.97, 1.02, math.nan]
    hi = [1.02, 1.01, 1.04, math.nan]
    s = error_statistics(est, lo, hi, 1.0)
    assert s["found"] == 0.75 and s["coverage"] == 0.5 and s["p95"] == math.inf
    assert s["bias"] == pytest.approx(np.mean([0.01, -0.02, 0.03]), abs=1e-12)
    assert s["sigma"] == pytest.approx(np.std([0.01, -0.02, 0.03], ddof=1), abs=1e-12)
    s = error_statistics(est[:3], lo[:3], hi[:3], 1.0)
    assert s["p95"] == pytest.approx(0.03, abs=1e-12)  # "higher": the largest of three


def test_shortest_duration_needs_every_longer_duration_to_meet():
    assert shortest_duration([600, 150, 300], p95=[0.001, 0.02, 0.004], coverage=[0.9, 1, 1],
                             target=0.005) == 300
    # 300 s meets, 600 s does not (coverage 0.8): nothing is recommended below 600 s
    assert shortest_duration([150, 300, 600], p95=[0.02, 0.004, 0.003], coverage=[1, 1, 0.8],
                             target=0.005) is None


# --- the law: sigma_f ~ 1/sqrt(T) on a synthetic single-mode system -------------------------

F_HZ, ZETA, RATE_HZ = 2.0, 0.02, 20.0
NOISE_RATIO = 0.5  # output noise std / noise-free output std


def _synthetic(seed, duration_s):
    """White noise held over each sample into w²/(s² + 2ζws + w²) (ZOH: the discrete pole is
    exactly exp(p/RATE_HZ)), plus white output noise: the known pole and the known noise."""
    w = 2 * np.pi * F_HZ
    b, a = signal.cont2discrete(([w * w], [1, 2 * ZETA * w, w * w]), 1 / RATE_HZ)[:2]
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(round(duration_s * RATE_HZ))
    y = signal.lfilter(b.ravel(), a, u)
    return u, y + NOISE_RATIO * y.std() * rng.standard_normal(u.size)


def test_frequency_error_falls_as_one_over_sqrt_duration():
    # For a fixed excitation and noise the SNR per DFT bin does not depend on T and the
    # bins inside the half-power band grow as T, so sigma_f * sqrt(T) is constant. Two
    # durations a factor 2 apart: sigma must fall by sqrt(2). With 60 seeds each sigma is
    # known to ~1/sqrt(2*60) = 9 %, the ratio to ~13 %; the tolerance is 15 %.
    # (Shorter records at this resolution hold too few Welch segments for reliable peaks.)
    sigma = {}
    n_seeds = 60
    for duration in (100.0, 200.0):
        est = np.full((n_seeds, 3), np.nan)
        for seed in range(n_seeds):
            u, y = _synthetic([int(duration), seed], duration)
            # the one mode in the band: the most prominent maximum (the lowest can be a
            # wiggle of the estimate near 1 Hz, where the noise is of the response's size)
            fits = identify_record(u, y, RATE_HZ, resolution_hz=0.05, n_peaks=1,
                                   band_hz=(1.0, 3.0), select="prominent")
            if fits:
                est[seed] = fits[0][:3]
        stats = error_statistics(est[:, 0], est[:, 1], est[:, 2], F_HZ)
        assert stats["found"] == 1.0
        assert abs(stats["bias"]) < 3 * stats["sigma"] / math.sqrt(n_seeds)  # no bias
        sigma[duration] = stats["sigma"]
    ratio = sigma[100.0] / sigma[200.0]
    assert ratio == pytest.approx(math.sqrt(2.0), rel=0.15)


def _import_the_model_stack(x):
    import control  # noqa: F401  (what makes a worker slow to finalise: measured 2-12 s)
    import scipy.signal  # noqa: F401
    return x


def test_local_cluster_closes_without_killing_a_worker(capfd):
    """A finished run closes its local cluster without a warning or a traceback: the worker
    processes are given time to exit on their own (the nanny's default is 4 s, and a worker
    that imported python-control takes longer than that on a busy machine)."""
    from dask.distributed import Client, LocalCluster

    from flexarm.plan.runner import _close_local

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address="127.0.0.1:0")
    client = Client(cluster)
    assert client.submit(_import_the_model_stack, 3).result() == 3
    nannies = list(cluster.workers.values())
    client.close()
    _close_local(cluster)
    err = capfd.readouterr().err
    assert "killing" not in err and "Traceback" not in err, err
    assert all(nanny.process is None or not nanny.process.is_alive() for nanny in nannies)


def test_library_and_cli_name_resume_each_their_own_way(reference, capsys):
    out, _ = reference
    with pytest.raises(OutputError, match=r"pass resume=True to finish it") as info:
        run_plan(TINY, PARAMS, out)
    assert "--resume" not in str(info.value)


def test_plan_plot_returns_the_axes_it_drew_on():
    """One panel per mode on a new Figure (the first returned), one mode on its own, or
    everything on the axes given; never pyplot's figure."""
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from flexarm.plan import PlanResult

    config = PlanConfig(theta2_deg=(30.0,), durations_s=(50.0, 100.0),
                        resolutions_hz=(0.098,), n_seeds=1, n_modes=2)
    rows = [{"mode": m, "theta2_deg": 30.0, "resolution_hz": 0.098, "duration_s": d,
             "p95": 0.01 * m * 50.0 / d} for m in (1, 2) for d in (50.0, 100.0)]
    result = PlanResult(config=config, rows=rows, shortest=[])
    before = plt.get_fignums()
    ax = result.plot()
    assert isinstance(ax, Axes) and plt.get_fignums() == before
    assert [a.get_title() for a in ax.figure.axes] == ["mode 1", "mode 2"]
    (curve,) = [line for line in ax.get_lines() if "°" in str(line.get_label())]
    np.testing.assert_allclose(curve.get_ydata(), [1.0, 0.5])     # percent
    only = result.plot(mode=2)
    assert only.figure.axes == [only] and only.get_title() == "mode 2"
    given = Figure().subplots()
    assert result.plot(ax=given) is given
