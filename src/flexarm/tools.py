"""Small helpers shared by the modules: atomic output files that never replace an input.

Every output of flexarm goes through :func:`atomic_path` (or :func:`atomic_write` on top of
it), so every writer gets the same guarantees:

* the output is a regular file in a folder: a device (``/dev/null``, ``/dev/full``), a FIFO,
  a socket or a folder given as an output is refused before anything is written, and so is
  a file of this run's inputs (see :func:`note_input`);
* the content is written to a temporary file beside the target, named
  ``.NAME.flexarm-tmp.PID.RANDOM.SUFFIX`` (the suffix kept, so writers that choose the format
  from the name still see it), flushed to disk and moved onto the target only when complete;
* any operating-system error (read-only folder, missing folder, disk full, over quota,
  permission) becomes one :class:`~flexarm.errors.OutputError` line naming the file and the
  reason, with nothing half-written and no temporary file left;
* temporaries left by a process that was killed (``kill -9``, power loss) are removed by the
  next write of the same target, once their process is gone.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from flexarm.errors import LogFormatError, OutputError

try:  # POSIX; on other systems temporaries are told stale by their process id alone
    import fcntl
except ImportError:  # pragma: no cover - not reached on Linux or macOS
    fcntl = None

__all__ = [
    "LOG_SUFFIXES",
    "TMP_TAG",
    "atomic_path",
    "atomic_write",
    "check_not_input",
    "forget_inputs",
    "inputs_inside",
    "log_files",
    "note_input",
    "os_error_message",
    "output_error",
    "remove_stale_temporaries",
    "temporary_prefix",
]

#: Suffixes of the log files taken from a folder of logs (case ignored).
LOG_SUFFIXES = (".csv", ".tsv", ".txt")

#: The part of a temporary name that marks it as flexarm's: ``.NAME`` + TMP_TAG + ``PID.``
TMP_TAG = ".flexarm-tmp."

#: Resolved paths of every file this process has read as an input (logs, parameter files).
_INPUTS: set[Path] = set()
#: (device, inode) of the same files, so a hard link to an input is refused too.
_INPUT_IDS: set[tuple[int, int]] = set()

# Longest target name kept in a temporary name, and longest suffix kept (NAME_MAX is 255).
_NAME_KEEP = 150
_SUFFIX_KEEP = 16

# Kernel interfaces, not folders of the user's (/dev/shm is an ordinary tmpfs).
_KERNEL_FOLDERS = (Path("/dev"), Path("/proc"), Path("/sys"))
_USER_FOLDERS_UNDER_KERNEL = (Path("/dev/shm"),)


def note_input(path: str | Path) -> None:
    """Remember ``path`` as an input of this process: no output may then replace it.

    Readers (:func:`flexarm.logs.read_log`, :func:`flexarm.parameters.load_parameters`, ...)
    call this, so ``flexarm identify log.csv --csv log.csv`` is refused before anything is
    written.

    Parameters
    ----------
    path : str or Path
        The file read.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.errors import LogFormatError, OutputError
    >>> from flexarm.tools import atomic_write, forget_inputs, note_input
    >>> tmp = tempfile.TemporaryDirectory()
    >>> log = Path(tmp.name) / "log.csv"
    >>> _ = log.write_text("t,u\\n")
    >>> note_input(log)
    >>> try:
    ...     with atomic_write(log) as handle:
    ...         _ = handle.write("replaced")
    ... except OutputError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    is an input of this run; refusing to write over it
    >>> log.read_text()
    't,u\\n'
    >>> forget_inputs()
    >>> tmp.cleanup()
    """
    path = Path(path)
    _INPUTS.add(path.resolve())
    with contextlib.suppress(OSError):
        st = path.stat()
        _INPUT_IDS.add((st.st_dev, st.st_ino))


def forget_inputs() -> None:
    """Clear the record of inputs (for long-lived processes that read many files).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import forget_inputs, inputs_inside, note_input
    >>> tmp = tempfile.TemporaryDirectory()
    >>> note_input(Path(tmp.name) / "params.toml")
    >>> len(inputs_inside(tmp.name))
    1
    >>> forget_inputs()
    >>> inputs_inside(tmp.name)
    []
    >>> tmp.cleanup()
    """
    _INPUTS.clear()
    _INPUT_IDS.clear()


def os_error_message(exc: OSError) -> str:
    """The operating system's reason in one line, e.g. ``Read-only file system (EROFS)``.

    Parameters
    ----------
    exc : OSError
        The error raised by the operating system.

    Returns
    -------
    str
        The reason and, where known, the errno name in brackets.

    Examples
    --------
    >>> import errno, os
    >>> from flexarm.tools import os_error_message
    >>> os_error_message(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))
    'No space left on device (ENOSPC)'
    >>> os_error_message(OSError("no errno"))
    'no errno'
    """
    code = errno.errorcode.get(exc.errno) if exc.errno is not None else None
    reason = exc.strerror or (os.strerror(exc.errno) if exc.errno is not None else None)
    reason = reason or str(exc) or type(exc).__name__
    return f"{reason} ({code})" if code else reason


def log_files(folder: str | Path) -> list[Path]:
    """The logs of a folder: its regular files with a :data:`LOG_SUFFIXES` suffix, sorted,
    hidden files left out.

    Parameters
    ----------
    folder : str or Path
        The folder.

    Returns
    -------
    list of Path

    Raises
    ------
    LogFormatError
        One line naming the folder: it cannot be listed, or it holds no log.

    Examples
    --------
    >>> import tempfile
    >>> from flexarm.tools import log_files
    >>> tmp = Path(tempfile.mkdtemp())
    >>> for name in ("b.csv", "a.TSV", ".hidden.csv", "notes.md"):
    ...     _ = (tmp / name).write_text("")
    >>> [p.name for p in log_files(tmp)]
    ['a.TSV', 'b.csv']
    """
    folder = Path(folder)
    try:
        files = sorted(p for p in folder.iterdir() if p.suffix.lower() in LOG_SUFFIXES
                       and not p.name.startswith(".") and p.is_file())
    except OSError as exc:
        raise LogFormatError(f"{folder}: cannot list the folder: {os_error_message(exc)}") \
            from None
    if not files:
        raise LogFormatError(f"{folder}: no {'/'.join(LOG_SUFFIXES)} logs in this folder")
    return files


def output_error(path: str | Path, exc: OSError, doing: str = "cannot write") -> OutputError:
    """An :class:`OutputError` for ``path`` from the operating system's ``exc`` (one line).

    Parameters
    ----------
    path : str or Path
        The output the user asked for (named in the message, not a temporary name).
    exc : OSError
        The operating system's error.
    doing : str
        What could not be done, e.g. ``"cannot write"`` or ``"cannot create the folder"``.

    Returns
    -------
    OutputError
        The error to raise; its ``errno`` is that of ``exc``.

    Examples
    --------
    >>> import errno, os
    >>> from flexarm.tools import output_error
    >>> error = output_error("out/fit.csv", OSError(errno.EROFS, os.strerror(errno.EROFS)))
    >>> print(error)
    out/fit.csv: cannot write: Read-only file system (EROFS)
    >>> error.errno == errno.EROFS
    True
    """
    error = OutputError(f"{path}: {doing}: {os_error_message(exc)}")
    error.errno = exc.errno  # kept for callers; str() stays the one line above
    return error


def _plain_output_error(message: str) -> OutputError:
    # OutputError is an OSError: built from one argument, str() is that one line.
    return OutputError(message)


def check_not_input(path: str | Path) -> None:
    """Refuse (:class:`OutputError`) an output path that resolves to an input of this run.

    Parameters
    ----------
    path : str or Path
        The output.

    Raises
    ------
    OutputError
        When ``path`` resolves to an input noted by :func:`note_input` (or is a hard link to
        one).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.errors import LogFormatError, OutputError
    >>> from flexarm.tools import check_not_input, forget_inputs, note_input
    >>> tmp = tempfile.TemporaryDirectory()
    >>> log = Path(tmp.name) / "log.csv"
    >>> note_input(log)
    >>> check_not_input(Path(tmp.name) / "fit.csv")  # another file: accepted
    >>> try:
    ...     check_not_input(Path(tmp.name) / "." / "log.csv")
    ... except OutputError:
    ...     print("refused")
    refused
    >>> forget_inputs()
    >>> tmp.cleanup()
    """
    path = Path(path)
    if path.resolve() in _INPUTS:
        raise _plain_output_error(f"{path}: is an input of this run; refusing to write over it")
    try:
        st = path.stat()
    except OSError:
        return
    if (st.st_dev, st.st_ino) in _INPUT_IDS:
        raise _plain_output_error(
                f"{path}: is the same file as an input of this run (a link to it); "
                "refusing to write over it")


def inputs_inside(folder: str | Path) -> list[Path]:
    """The inputs of this run that lie inside ``folder`` (resolved paths, sorted).

    Parameters
    ----------
    folder : str or Path
        A folder about to be replaced as a whole.

    Returns
    -------
    list of Path
        The noted inputs equal to ``folder`` or below it.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import forget_inputs, inputs_inside, note_input
    >>> tmp = tempfile.TemporaryDirectory()
    >>> note_input(Path(tmp.name) / "results" / "log.csv")
    >>> [p.name for p in inputs_inside(Path(tmp.name) / "results")]
    ['log.csv']
    >>> inputs_inside(Path(tmp.name) / "other")
    []
    >>> forget_inputs()
    >>> tmp.cleanup()
    """
    root = Path(folder).resolve()
    return sorted(p for p in _INPUTS if p == root or root in p.parents)


def _check_target(path: Path) -> None:
    """Refuse an existing target that is not a regular file, and a kernel folder."""
    check_not_input(path)
    try:
        st = path.stat()  # follows a symbolic link: a link to a device is a device
    except (FileNotFoundError, NotADirectoryError):  # new file; the folder is checked next
        pass
    except OSError as exc:
        raise output_error(path, exc) from None
    else:
        if stat.S_ISDIR(st.st_mode):
            raise _plain_output_error(f"{path}: is a folder; give the name of a file")
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO" if stat.S_ISFIFO(st.st_mode) else
                    "a socket" if stat.S_ISSOCK(st.st_mode) else "a device")
            raise _plain_output_error(
                f"{path}: is {kind}, not a regular file; outputs are written to files")
    folder = path.parent.resolve()
    if any(folder == k or k in folder.parents for k in _KERNEL_FOLDERS) and not any(
            folder == u or u in folder.parents for u in _USER_FOLDERS_UNDER_KERNEL):
        raise _plain_output_error(
            f"{path}: {folder} is a system folder, not one for output files")


def _make_folder(folder: Path, target: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise _plain_output_error(f"{target}: {folder} exists and is not a folder") from None
    except NotADirectoryError:
        raise _plain_output_error(
            f"{target}: a part of {folder} is a file, not a folder") from None
    except OSError as exc:
        raise output_error(target, exc, f"cannot create the folder {folder}") from None


def temporary_prefix(path: str | Path) -> str:
    """The name prefix of this process's temporaries for ``path``: ``.NAME.flexarm-tmp.PID.``

    Parameters
    ----------
    path : str or Path
        The final file or folder.

    Returns
    -------
    str
        The prefix; the random part and the suffix follow it.

    Examples
    --------
    >>> import os
    >>> from flexarm.tools import temporary_prefix
    >>> temporary_prefix("out/fit.csv") == f".fit.csv.flexarm-tmp.{os.getpid()}."
    True
    """
    return f".{Path(path).name[:_NAME_KEEP]}{TMP_TAG}{os.getpid()}."


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return True  # not one of ours: keep it
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    except OSError:  # pragma: no cover - e.g. out of range on some systems
        return False
    return True


def _locked_by_someone(path: Path) -> bool:
    """Whether a live writer (possibly on another host sharing the folder) holds ``path``."""
    if fcntl is None or path.is_dir():
        return False
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # closing releases the probe's own lock
    return False


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporaries for ``path`` whose process has ended; returns what was removed.

    A temporary is ``.NAME.flexarm-tmp.PID.RANDOM[.SUFFIX]`` beside ``path`` (a file, or a
    folder for :func:`flexarm.experiments.reproduce.reproduce`). One whose PID is alive, or
    which a writer still holds locked, is kept. Errors are ignored: this is housekeeping.

    Parameters
    ----------
    path : str or Path
        The final file or folder.

    Returns
    -------
    list of Path
        The temporaries removed.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import remove_stale_temporaries, temporary_prefix
    >>> tmp = tempfile.TemporaryDirectory()
    >>> target = Path(tmp.name) / "fit.csv"
    >>> # left by a process that has ended (2**22 + 1 is above Linux's largest pid)
    >>> stale = target.with_name(f".fit.csv.flexarm-tmp.{2**22 + 1}.abc.csv")
    >>> _ = stale.write_text("half")
    >>> mine = target.with_name(temporary_prefix(target) + "xyz.csv")  # this process's: kept
    >>> _ = mine.write_text("in progress")
    >>> [p.name for p in remove_stale_temporaries(target)]
    ['.fit.csv.flexarm-tmp.4194305.abc.csv']
    >>> mine.exists()
    True
    >>> tmp.cleanup()
    """
    path = Path(path)
    head = f".{path.name[:_NAME_KEEP]}{TMP_TAG}"
    removed = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    for entry in entries:
        if not entry.name.startswith(head):
            continue
        pid_text = entry.name[len(head):].split(".", 1)[0]
        if not pid_text.isdigit():
            continue
        pid = int(pid_text)
        stale = Path(entry.path)
        if pid == os.getpid() or _pid_alive(pid) or _locked_by_someone(stale):
            continue
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(stale)
            else:
                stale.unlink()
        except OSError:
            continue
        removed.append(stale)
    return removed


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` only on success.

    Whatever writes to the yielded path (a plotting library, pandas, ...) leaves nothing
    behind under ``path`` when it fails: the temporary file is removed and ``path`` keeps its
    previous content, if any. An operating-system error while writing, flushing or moving
    becomes an :class:`~flexarm.errors.OutputError` naming ``path``.

    Parameters
    ----------
    path : str or Path
        The final file. Refused (OutputError) when it is an input of this run, a folder, a
        device, a FIFO or a socket, or lies in a system folder (/dev, /proc, /sys).

    Yields
    ------
    Path
        The temporary file to write (its suffix is that of ``path``).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import atomic_path
    >>> tmp = tempfile.TemporaryDirectory()
    >>> target = Path(tmp.name) / "plot.svg"
    >>> with atomic_path(target) as part:
    ...     _ = part.write_text("<svg/>")
    ...     print(part.suffix, target.exists())
    .svg False
    >>> target.read_text()
    '<svg/>'
    >>> try:
    ...     with atomic_path(target) as part:
    ...         _ = part.write_text("half")
    ...         raise RuntimeError("the writer failed")
    ... except RuntimeError:
    ...     pass
    >>> target.read_text(), sorted(p.name for p in Path(tmp.name).iterdir())
    ('<svg/>', ['plot.svg'])
    >>> tmp.cleanup()
    """
    path = Path(path)
    _check_target(path)
    _make_folder(path.parent, path)
    remove_stale_temporaries(path)
    suffix = path.suffix if len(path.suffix) <= _SUFFIX_KEEP else ""
    try:
        fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(path), suffix=suffix,
                                   dir=path.parent)
    except OSError as exc:
        raise output_error(path, exc) from None
    tmp_path = Path(tmp)
    try:
        if fcntl is not None:  # marks the temporary as in use for remove_stale_temporaries
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        try:
            yield tmp_path
        except OutputError:
            raise
        except OSError as exc:
            # the writer failed on the temporary (ENOSPC, EDQUOT, EIO, ...): name the output
            if exc.filename not in (None, str(tmp_path), tmp_path):
                raise
            raise output_error(path, exc) from None
        try:
            _check_target(path)  # the writer may have read it, or something replaced it
            # mkstemp creates the file private (0600); give it the mode a plain open() would
            os.chmod(tmp_path, 0o666 & ~_umask())
            _fsync(tmp_path)  # a full disk or quota shows here on delayed-allocation systems
            os.replace(tmp_path, path)
        except OutputError:
            raise
        except OSError as exc:
            raise output_error(path, exc) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp_path.unlink(missing_ok=True)
        raise
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", *, encoding: str | None = "utf-8",
                 newline: str | None = "") -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; rename it into place when done.

    Parameters
    ----------
    path : str or Path
        The final file (see :func:`atomic_path` for what is refused).
    mode : str
        ``open`` mode, ``"w"`` (text) or ``"wb"`` (binary).
    encoding : str, optional
        Text encoding (default UTF-8); ignored in binary mode.
    newline : str, optional
        Newline translation of :func:`open` (default ``""``: none); ignored in binary mode.

    Yields
    ------
    IO
        The open file object (text or binary as ``mode`` says).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import atomic_write
    >>> tmp = tempfile.TemporaryDirectory()
    >>> target = Path(tmp.name) / "modes.csv"
    >>> with atomic_write(target) as handle:
    ...     _ = handle.write("mode,frequency_hz\\n1,4.53\\n")
    >>> target.read_text().splitlines()
    ['mode,frequency_hz', '1,4.53']
    >>> tmp.cleanup()
    """
    text = "b" not in mode
    with atomic_path(path) as tmp:
        try:
            handle = (open(tmp, mode, encoding=encoding, newline=newline) if text
                      else open(tmp, mode))
        except OSError as exc:
            raise output_error(path, exc) from None
        with handle:
            yield handle
