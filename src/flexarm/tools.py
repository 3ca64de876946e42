"""Small helpers shared by the modules: atomic output files that never replace an input."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from flexarm.errors import OutputError

__all__ = ["atomic_path", "atomic_write", "forget_inputs", "note_input"]

#: Resolved paths of every file this process has read as an input (logs, parameter files).
_INPUTS: set[Path] = set()


def note_input(path: str | Path) -> None:
    """Remember ``path`` as an input of this process: no output may then replace it.

    Readers (:func:`flexarm.logs.read_log`, :func:`flexarm.parameters.load_parameters`, ...)
    call this, so ``flexarm identify log.csv --csv log.csv`` is refused before anything is
    written.
    """
    _INPUTS.add(Path(path).resolve())


def forget_inputs() -> None:
    """Clear the record of inputs (for long-lived processes that read many files)."""
    _INPUTS.clear()


def _check_not_input(path: Path) -> None:
    resolved = path.resolve()
    if resolved in _INPUTS:
        raise OutputError(f"{path}: is an input of this run; refusing to write over it")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` only on success.

    Whatever writes to the yielded path (a plotting library, pandas, ...) leaves nothing
    behind under ``path`` when it fails: the temporary file is removed and ``path`` keeps its
    previous content, if any.
    """
    path = Path(path)
    _check_not_input(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix,
                               dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp creates the file private (0600); give it the mode a plain open() would
        os.chmod(tmp_path, 0o666 & ~_umask())
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", **open_kwargs) -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; rename it into place when done.

    Parameters
    ----------
    path : str or Path
        The final file.
    mode : str
        ``open`` mode, ``"w"`` (text, UTF-8, no newline translation) or ``"wb"``.
    **open_kwargs
        Passed to :func:`open`.
    """
    if "b" not in mode:
        open_kwargs.setdefault("encoding", "utf-8")
        open_kwargs.setdefault("newline", "")
    with atomic_path(path) as tmp, open(tmp, mode, **open_kwargs) as handle:
        yield handle
