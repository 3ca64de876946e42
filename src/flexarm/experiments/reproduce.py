"""Run every study and write the report: the body of ``flexarm reproduce``.

The output folder is written as a whole: every file goes into a fresh temporary folder beside
``out_dir`` (``.NAME.flexarm-tmp.PID.RANDOM``), which replaces ``out_dir`` only when the run is
complete, so files of an earlier run never mix with a new one. A run marks its folder with the
file :data:`MARKER`; a non-empty folder without it is the user's and is refused, never
replaced. A lock beside the folder (``.NAME.flexarm-lock``, ``fcntl.flock``) refuses a second
run into the same folder while one is writing.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from flexarm._version import __version__
from flexarm.calibrate import DEFAULT_FREE
from flexarm.errors import OutputError
from flexarm.experiments import (
    Progress,
    calibration,
    elbow_servo,
    figure3,
    figure_a2,
    gain_map,
    printed_bcs,
    quiet,
    shaping_study,
)
from flexarm.experiments.report import summarise, write_report
from flexarm.parameters import ArmParameters
from flexarm.tools import (
    check_output_folder,
    folder_lock,
    output_error,
    remove_stale_temporaries,
    temporary_prefix,
    unstaged,
)

__all__ = ["MARKER", "Reproduction", "check_replaceable", "output_folder", "reproduce"]

#: The file that marks a folder as written by ``flexarm reproduce`` (so it may be replaced).
MARKER = ".flexarm-reproduce"


@dataclass(frozen=True)
class Reproduction:
    """Results of every study, the summary dict and the output folder."""

    out_dir: Path
    figure3: figure3.Figure3Result
    figure_a2: figure_a2.FigureA2Result
    gain_map: gain_map.GainMapResult
    printed: printed_bcs.PrintedResult
    summary: dict
    seconds: float
    elbow_servo: elbow_servo.ElbowServoResult | None = None
    shaping: shaping_study.ShapingResult | None = None


def _written_files(folder: Path) -> list[str]:
    """Every file under ``folder`` (relative paths, sorted): what a run wrote."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")
                  if not p.is_dir() and p.name != MARKER)


def check_replaceable(out: Path, overwrite: bool) -> None:
    """Refuse an ``out`` that is not a folder, a non-empty folder this tool did not write, an
    earlier run's folder without ``overwrite``, one holding a file the earlier run did not
    write (a file of the user's, which replacing the folder would delete) and one that is,
    holds or lies inside an input.

    Examples
    --------
    >>> import json, tempfile
    >>> from pathlib import Path
    >>> from flexarm.errors import OutputError
    >>> from flexarm.experiments.reproduce import MARKER, check_replaceable
    >>> out = Path(tempfile.mkdtemp()) / "results"
    >>> out.mkdir()
    >>> _ = (out / MARKER).write_text(json.dumps({"files": ["report.md"]}))
    >>> _ = (out / "report.md").write_text("# report")
    >>> check_replaceable(out, overwrite=True)  # an earlier run's folder: replaceable
    >>> _ = (out / "notes.txt").write_text("mine")
    >>> try:
    ...     check_replaceable(out, overwrite=True)
    ... except OutputError as exc:
    ...     print(str(exc).split(", ")[0].rsplit("/", 1)[1])
    notes.txt
    """
    try:
        if out.is_symlink() or (out.exists() and not out.is_dir()):
            raise OutputError(f"{out}: exists and is not a folder; --out names a folder "
                              "(it is replaced as a whole)")
        check_output_folder(out)
        if not out.exists():
            return
        entries = [p.name for p in out.iterdir()]
        if not entries:
            return
        if MARKER not in entries:
            raise OutputError(f"{out}: folder is not empty and was not written by flexarm "
                              "reproduce; choose a new folder or empty this one")
        if not overwrite:
            raise OutputError(f"{out}: holds the output of an earlier run; pass --overwrite "
                              "to replace it as a whole, or choose another folder")
        try:
            listed = json.loads((out / MARKER).read_text(encoding="utf-8")).get("files")
        except (ValueError, AttributeError):
            listed = None
        if isinstance(listed, list):  # markers of older versions list no files: all theirs
            extra = sorted(set(_written_files(out)) - set(map(str, listed)))
            if extra:
                raise OutputError(f"{out}: holds {out / extra[0]}, which the earlier run did "
                                  "not write; replacing the folder would delete it: move it "
                                  "out or choose another folder")
    except OutputError:
        raise
    except OSError as exc:
        raise output_error(out, exc, "cannot read the folder") from None


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def output_folder(out_dir: str | Path, *, overwrite: bool = True) -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``out_dir``; it replaces ``out_dir`` on success.

    Refuses (:class:`OutputError`, before anything is written) an ``out_dir`` that is a file,
    a non-empty folder without the :data:`MARKER` of an earlier run, an earlier run's folder
    when ``overwrite`` is false or when it holds a file that run did not write (the marker
    lists what it wrote), a folder that is, holds or lies inside an input of this run, or one
    another run is writing (:func:`flexarm.tools.folder_lock`). On any exception, SIGTERM
    included (under the CLI), the temporary folder is removed and ``out_dir`` keeps its
    earlier content.

    Parameters
    ----------
    out_dir : str or Path
        The output folder.
    overwrite : bool
        Whether an earlier run's folder may be replaced (``flexarm reproduce --overwrite``;
        the API's default True).

    Yields
    ------
    Path
        The temporary folder to write into.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.experiments.reproduce import MARKER, output_folder
    >>> tmp = tempfile.TemporaryDirectory()
    >>> out = Path(tmp.name) / "results"
    >>> with output_folder(out) as folder:
    ...     _ = (folder / "report.md").write_text("# report\\n")
    ...     print(out.exists())
    False
    >>> sorted(p.name for p in out.iterdir()) == sorted([MARKER, "report.md"])
    True

    A run that fails leaves the earlier results in place:

    >>> try:
    ...     with output_folder(out) as folder:
    ...         _ = (folder / "report.md").write_text("half")
    ...         raise RuntimeError("a study failed")
    ... except RuntimeError:
    ...     pass
    >>> (out / "report.md").read_text()
    '# report\\n'
    >>> tmp.cleanup()
    """
    out = Path(out_dir)
    check_replaceable(out, overwrite)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(out, exc, f"cannot create the folder {out.parent}") from None
    with folder_lock(out, "flexarm reproduce"), unstaged():  # the folder is replaced whole
        check_replaceable(out, overwrite)  # again, now that no other run can change it
        remove_stale_temporaries(out)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=temporary_prefix(out), dir=out.parent))
        except OSError as exc:
            raise output_error(out, exc) from None
        old = None
        try:
            yield tmp
            try:
                marker = {"tool": "flexarm reproduce", "version": __version__,
                          "pid": os.getpid(), "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
                          "files": _written_files(tmp)}
                (tmp / MARKER).write_text(json.dumps(marker) + "\n", encoding="utf-8")
                os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private
                if out.exists():
                    old = Path(tempfile.mkdtemp(prefix=temporary_prefix(out),
                                                dir=out.parent))
                    os.replace(out, old)  # an empty placeholder is replaced by the old run
                os.replace(tmp, out)
            except OSError as exc:
                if old is not None and not out.exists():
                    with contextlib.suppress(OSError):
                        os.replace(old, out)  # put the earlier run back
                        old = None
                raise output_error(out, exc) from None
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)


def reproduce(params: ArmParameters, out_dir: str | Path, *, quick: bool = False,
              logs_dir: str | Path | None = None, seed: int | None = None,
              calibrate: Sequence[str] | None = DEFAULT_FREE,
              progress: Progress = quiet, overwrite: bool = True) -> Reproduction:
    """Reproduce the paper's results into ``out_dir`` (figures, tables, report).

    ``logs_dir`` is read and checked first; then every study writes into a temporary folder
    that replaces ``out_dir`` as a whole at the end (see :func:`output_folder`).

    Parameters
    ----------
    params : ArmParameters
    out_dir : path
        Output folder: new, empty, or the output of an earlier run (replaced whole).
    quick : bool
        Use each study's ``QUICK`` settings (coarser grids, shorter logs) instead of ``FULL``.
    logs_dir : path, optional
        Folder of the user's own logs, identified and overlaid on Figure 3 and compared in
        the report.
    seed : int, optional
        Base seed of the virtual experiment (default: the study's own).
    calibrate : sequence of str, optional
        Parameters calibrated on the user logs (:mod:`flexarm.experiments.calibration`);
        None or empty: no calibration. Ignored without ``logs_dir``.
    progress : callable
        Receives one line per step.
    overwrite : bool
        Whether the folder of an earlier run may be replaced (see :func:`output_folder`).

    Returns
    -------
    Reproduction
        Every study's result, the summary that ``report.md`` is written from, and the time.

    Raises
    ------
    OutputError
        ``out_dir`` cannot be replaced (see :func:`output_folder`); checked before any study
        runs.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm import OutputError, default_parameters, reproduce
    >>> tmp = tempfile.TemporaryDirectory()

    A folder of someone else's files is refused before any study runs:

    >>> _ = (Path(tmp.name) / "notes.txt").write_text("mine")
    >>> try:
    ...     reproduce(default_parameters(), tmp.name, quick=True)
    ... except OutputError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    folder is not empty and was not written by flexarm reproduce; choose a new folder or
    empty this one

    The quick run itself takes about 40 s:

    >>> result = reproduce(default_parameters(), Path(tmp.name) / "out",
    ...                    quick=True)  # doctest: +SKIP
    >>> (result.out_dir / "report.md").exists()  # doctest: +SKIP
    True
    >>> tmp.cleanup()
    """
    start = time.perf_counter()
    out = Path(out_dir)
    pick = "QUICK" if quick else "FULL"
    s3 = getattr(figure3, pick)
    if seed is not None:
        s3 = replace(s3, seed=seed)
    user_logs = None if logs_dir is None else figure3.read_user_logs(logs_dir, s3)
    with output_folder(out, overwrite=overwrite) as tmp:
        r3 = figure3.run(params, s3, tmp, user_logs=user_logs, progress=progress)
        ra2 = figure_a2.run(params, getattr(figure_a2, pick), tmp, progress=progress)
        rg = gain_map.run(params, getattr(gain_map, pick), tmp, progress=progress)
        rp = printed_bcs.run(params, getattr(printed_bcs, pick), tmp, progress=progress)
        re = elbow_servo.run(params, getattr(elbow_servo, pick), tmp, progress=progress)
        rs = shaping_study.run(params, getattr(shaping_study, pick), tmp, progress=progress)
        summary = summarise(params, r3, ra2, rg, rp, elbow=re)
        summary["shaping"] = shaping_study.summary(rs)
        if user_logs and calibrate:
            summary["calibration"] = calibration.run(params, s3, user_logs, tmp,
                                                     free=calibrate, progress=progress)
        write_report(summary, r3, tmp)
    # the files now live under out, not the temporary folder
    r3 = replace(r3, log_paths=[out / p.relative_to(tmp) for p in r3.log_paths])
    seconds = time.perf_counter() - start
    progress(f"report written to {out / 'report.md'} ({seconds:.1f} s)")
    return Reproduction(out, r3, ra2, rg, rp, summary, seconds, re, rs)
