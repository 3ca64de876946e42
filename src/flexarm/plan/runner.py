"""The plan's campaign runner: the grid's tasks on dask, their records streamed to disk.

The grid runs on ``dask.distributed``: a ``LocalCluster`` of single-threaded worker processes
by default, or an existing scheduler. A task whose worker dies is rescheduled by the scheduler
(up to its ``allowed-failures``) and a task that raises is retried (``retries``). Results
stream to an append-only JSON-lines file as they finish, one line per task, flushed and
fsynced; a crash keeps what was done and ``resume=True`` skips it.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from flexarm import validation
from flexarm.errors import FlexarmError, OutputError, ParameterError
from flexarm.parameters import ArmParameters, parameters_digest
from flexarm.plan.criterion import PlanResult, summarise
from flexarm.plan.grid import PlanConfig, run_task
from flexarm.tools import atomic_write, unstaged

__all__ = ["load_records", "run_plan"]

#: File names inside a plan's output folder.
MANIFEST, RECORDS = "plan.json", "tasks.jsonl"
#: Longest wait for an existing scheduler to answer [s]: connection and handshake.
SCHEDULER_TIMEOUT_S = 30.0
_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})")
#: Retries of a task that raised (a worker that died is the scheduler's ``allowed-failures``).
RETRIES = 3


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
