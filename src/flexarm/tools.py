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

The command-line tool adds one rule for every command on top (:func:`check_outputs`,
:func:`check_output_folder`, :func:`staged_outputs`, :func:`folder_lock`): an existing output
is refused unless ``--overwrite``; an output folder that is, holds or lies inside an input is
refused; two outputs of one run may not be the same file; all outputs are checked before any
work and moved into place together at the end (a failure leaves none of them); a command that
writes a folder holds a lock on it. Inputs are checked to be regular files of bounded size
before anything opens them (:func:`check_input_file`).
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, TYPE_CHECKING

from flexarm.errors import LogFormatError, OutputError

if TYPE_CHECKING:  # annotations only: matplotlib is the caller's
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

try:  # POSIX; on other systems temporaries are told stale by their process id alone
    import fcntl
except ImportError:  # pragma: no cover - not reached on Linux or macOS
    fcntl = None

__all__ = [
    "LOG_SUFFIXES",
    "MAX_PARAMETER_FILE_BYTES",
    "MAX_TABLE_FILE_BYTES",
    "TMP_TAG",
    "atomic_path",
    "atomic_write",
    "check_input_file",
    "check_not_input",
    "check_output_folder",
    "check_outputs",
    "commit_outputs",
    "discard_outputs",
    "file_digest",
    "folder_lock",
    "forget_inputs",
    "inputs_inside",
    "log_files",
    "new_axes",
    "note_input",
    "os_error_message",
    "output_error",
    "remove_stale_temporaries",
    "save_figure",
    "staged_outputs",
    "temporary_prefix",
    "unstaged",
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

    Readers (:func:`flexarm.identify.records.read_log`, :func:`flexarm.parameters.load_parameters`,
    ...)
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
    stage = _STAGE[-1] if _STAGE else None
    if stage is not None:
        stage.claim(path)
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
            if stage is not None:
                stage.pending.append((tmp_path, path))  # moved into place at the commit
            else:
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


def new_axes(ax: Axes | None = None, **figure_options: object) -> Axes:
    """``ax``, or the axes of a new figure of its own: where a ``plot(ax=None)`` draws.

    The new figure is a :class:`matplotlib.figure.Figure` (object-oriented, never pyplot's
    global state), so that drawing a result in a script or a test leaves no figure open.

    Parameters
    ----------
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; returned as they are.
    **figure_options
        Passed to :class:`~matplotlib.figure.Figure` for a new one (``figsize``,
        ``layout``).

    Returns
    -------
    matplotlib.axes.Axes

    Examples
    --------
    >>> from flexarm.tools import new_axes
    >>> ax = new_axes(figsize=(4, 3))
    >>> new_axes(ax) is ax, ax.figure.get_size_inches().tolist()
    (True, [4.0, 3.0])
    """
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    return Figure(**figure_options).subplots()


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Write a matplotlib figure atomically (:func:`atomic_path`), in the format of the suffix.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (on any canvas; nothing of pyplot's state is used).
    path : str or Path
        Output file: ``.png`` (also the format of any other suffix), ``.pdf`` or ``.svg``.
    dpi : int
        Resolution of a raster format [dots per inch].

    Returns
    -------
    Path
        The file written (``path``).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from matplotlib.figure import Figure
    >>> from flexarm.tools import save_figure
    >>> tmp = tempfile.TemporaryDirectory()
    >>> fig = Figure()
    >>> _ = fig.add_subplot().plot([0, 1], [1, 0])
    >>> png = save_figure(fig, Path(tmp.name) / "line.png", dpi=40)
    >>> png.read_bytes()[:4], (Path(tmp.name) / "line.svg").exists()
    (b'\x89PNG', False)
    >>> save_figure(fig, Path(tmp.name) / "line.svg").read_text()[:5]
    '<?xml'
    >>> tmp.cleanup()
    """
    path = Path(path)
    image_format = path.suffix.lower().lstrip(".")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=image_format if image_format in ("pdf", "svg")
                    else "png")
    return path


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


# --------------------------------------------------------------------------------------------
# The output rule of every command (docs/log-format.md, "Outputs and bounds")

#: Largest parameter file read [bytes]: Table 2 in TOML is 1.5 kB; a file past this is not a
#: parameter file (and /dev/zero or a FIFO never ends).
MAX_PARAMETER_FILE_BYTES = 1 << 20
#: Largest frequency table read [bytes]: 16 MiB is about 300 000 rows.
MAX_TABLE_FILE_BYTES = 16 << 20

#: The open stages of :func:`staged_outputs` (the innermost last).
_STAGE: list[_Stage] = []


def check_input_file(path: str | Path, error: type[Exception] = LogFormatError, *,
                     max_bytes: int | None = None) -> None:
    """Refuse an input that is not a regular file, or is larger than ``max_bytes``, before
    anything opens it.

    A FIFO blocks a reader for good, ``/dev/zero`` and ``/dev/urandom`` never end: they are
    told from the file's ``stat`` alone (which never blocks). A missing file or a folder is
    left to the caller, which names it in its own terms.

    Parameters
    ----------
    path : str or Path
        The input.
    error : type
        The exception raised (:class:`~flexarm.errors.LogFormatError` for a record,
        :class:`~flexarm.errors.ParameterError` for a parameter file).
    max_bytes : int, optional
        Largest size accepted [bytes]; None: any size.

    Raises
    ------
    error
        One line naming the file and what it is.

    Examples
    --------
    >>> from flexarm.errors import ParameterError
    >>> from flexarm.tools import check_input_file
    >>> try:
    ...     check_input_file("/dev/zero", ParameterError, max_bytes=1 << 20)
    ... except ParameterError as exc:
    ...     print(exc)
    /dev/zero: is a device, not a regular file; an input must be a file
    """
    try:
        st = os.stat(path)  # follows a link: a link to a FIFO is a FIFO
    except OSError:
        return
    mode = st.st_mode
    if stat.S_ISDIR(mode):
        return
    if not stat.S_ISREG(mode):
        kind = ("a FIFO" if stat.S_ISFIFO(mode) else
                "a socket" if stat.S_ISSOCK(mode) else "a device")
        raise error(f"{path}: is {kind}, not a regular file; an input must be a file")
    if max_bytes is not None and st.st_size > max_bytes:
        raise error(f"{path}: {st.st_size} bytes, more than the {max_bytes} bytes this input "
                    "may have")


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's content (hex): tells a copy of a record from another record.

    Parameters
    ----------
    path : str or Path
        The file, read in blocks of 1 MiB.

    Returns
    -------
    str
        64 lower-case hex digits.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import file_digest
    >>> tmp = tempfile.TemporaryDirectory()
    >>> a, b = Path(tmp.name) / "a.csv", Path(tmp.name) / "b.csv"
    >>> _ = a.write_text("t,u\\n"), b.write_text("t,u\\n")
    >>> file_digest(a) == file_digest(b)
    True
    >>> tmp.cleanup()
    """
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _input_folder_holding(path: Path) -> Path | None:
    """The input (a folder) that ``path`` lies inside, if any."""
    resolved = path.resolve()
    return next((p for p in sorted(_INPUTS) if p in resolved.parents), None)


def _exists_error(path: Path, overwrite_option: bool = True) -> OutputError:
    return _plain_output_error(
        f"{path}: exists; refusing to replace it (choose another name"
        + (", or pass --overwrite to replace it)" if overwrite_option else ")"))


def check_output_folder(folder: str | Path, option: str = "--out") -> None:
    """Refuse an output folder that is, holds or lies inside an input of this run.

    Parameters
    ----------
    folder : str or Path
        The folder the run writes into.
    option : str
        The option that named it, for the message.

    Raises
    ------
    OutputError
        One line naming the folder and the input.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.errors import OutputError
    >>> from flexarm.tools import check_output_folder, forget_inputs, note_input
    >>> tmp = tempfile.TemporaryDirectory()
    >>> logs = Path(tmp.name) / "rig_logs"
    >>> note_input(logs)
    >>> try:
    ...     check_output_folder(logs)
    ... except OutputError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    --out is an input of this run; its outputs would be read as inputs by the next run
    >>> forget_inputs()
    >>> tmp.cleanup()
    """
    folder = Path(folder)
    root = folder.resolve()
    if root in _INPUTS:
        raise _plain_output_error(f"{folder}: {option} is an input of this run; its outputs "
                                  "would be read as inputs by the next run")
    inside = inputs_inside(folder)
    if inside:
        shown = folder / inside[0].relative_to(root)
        raise _plain_output_error(f"{folder}: {option} holds {shown}, an input of this run; "
                                  "choose a folder of its own")
    holder = _input_folder_holding(folder)
    if holder is not None:
        raise _plain_output_error(f"{folder}: {option} lies inside the input folder {holder}; "
                                  "its outputs would be read as inputs by the next run")
    if folder.exists() and not folder.is_dir():
        raise _plain_output_error(f"{folder}: exists and is not a folder; {option} names a "
                                  "folder")


def check_outputs(files: Iterable[tuple[str, str | Path | None]], *,
                  overwrite: bool = False) -> None:
    """Check every output file of a run before any work: the one rule of every command.

    Each output must be a file (not a folder, device or FIFO) outside the system folders;
    it may not be an input of this run (:func:`note_input`, links included), nor lie inside
    an input folder; an existing file is refused unless ``overwrite``; and two outputs may
    not be the same file.

    Parameters
    ----------
    files : iterable of (str, path or None)
        (option, file) of each output asked for; None entries (not asked) are skipped.
    overwrite : bool
        Whether an existing output file may be replaced (``--overwrite``).

    Raises
    ------
    OutputError
        One line naming the file and the option.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.errors import OutputError
    >>> from flexarm.tools import check_outputs
    >>> tmp = tempfile.TemporaryDirectory()
    >>> out = Path(tmp.name) / "out.csv"
    >>> try:
    ...     check_outputs([("--csv", out), ("--frf-csv", out)])
    ... except OutputError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    given as --csv and as --frf-csv; two outputs of one run must be different files
    >>> _ = out.write_text("mine")
    >>> try:
    ...     check_outputs([("--csv", out)])
    ... except OutputError as exc:
    ...     print(str(exc).split(": ", 1)[1])
    exists; refusing to replace it (choose another name, or pass --overwrite to replace it)
    >>> check_outputs([("--csv", out)], overwrite=True)
    >>> tmp.cleanup()
    """
    seen: dict[object, str] = {}
    for option, path in files:
        if path is None:
            continue
        path = Path(path)
        _check_target(path)
        holder = _input_folder_holding(path)
        if holder is not None:
            raise _plain_output_error(
                f"{path}: {option} lies inside the input folder {holder}; the next run "
                "reading that folder would take it for an input")
        if not overwrite and os.path.lexists(path):
            raise _exists_error(path)
        keys = [path.resolve()]
        with contextlib.suppress(OSError):
            st = path.stat()
            keys.append((st.st_dev, st.st_ino))
        for key in keys:
            if key in seen:
                raise _plain_output_error(f"{path}: given as {seen[key]} and as {option}; "
                                          "two outputs of one run must be different files")
        for key in keys:
            seen[key] = option


class _Stage:
    """The outputs written so far in a :func:`staged_outputs` block, not yet in place."""

    def __init__(self, overwrite: bool) -> None:
        self.overwrite = overwrite
        self.pending: list[tuple[Path, Path]] = []  # (temporary, target)
        self.targets: set[Path] = set()

    def claim(self, path: Path) -> None:
        key = path.resolve()
        if key in self.targets:
            raise _plain_output_error(f"{path}: written twice by this run; two outputs must "
                                      "be different files")
        if not self.overwrite and os.path.lexists(path):
            raise _exists_error(path)
        self.targets.add(key)

    def discard(self) -> None:
        for tmp, _ in self.pending:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
        self.pending = []

    def commit(self) -> None:
        """Move every staged output into place; on a failure none of them is left."""
        pending, self.pending = self.pending, []
        moved: list[tuple[Path, Path | None]] = []
        backups: list[Path] = []
        try:
            for _, target in pending:
                _check_target(target)
                if not self.overwrite and os.path.lexists(target):
                    raise _exists_error(target)  # created by someone else meanwhile
            for tmp, target in pending:
                backup = None
                if os.path.lexists(target):  # kept until all are in place (a hard link)
                    backup = target.with_name(f"{temporary_prefix(target)}old")
                    try:
                        os.link(target, backup, follow_symlinks=False)
                        backups.append(backup)
                    except OSError:
                        backup = None
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise output_error(target, exc) from None
                moved.append((target, backup))
        except BaseException:
            for target, backup in reversed(moved):
                with contextlib.suppress(OSError):
                    if backup is not None:
                        os.replace(backup, target)
                    else:
                        target.unlink()
            for tmp, _ in pending:
                with contextlib.suppress(OSError):
                    tmp.unlink(missing_ok=True)
            raise
        finally:
            for backup in backups:
                with contextlib.suppress(OSError):
                    backup.unlink(missing_ok=True)


@contextlib.contextmanager
def staged_outputs(*, overwrite: bool = False) -> Iterator[_Stage]:
    """Hold back every :func:`atomic_path` in the block; move them into place together at
    the end, or remove them all when the block fails.

    Inside the block an output that exists is refused unless ``overwrite``, and a file
    written twice is refused. ``stage.commit()`` moves what is staged so far (a command
    holding a folder lock commits before it lets go of the lock).

    Parameters
    ----------
    overwrite : bool
        Whether existing outputs may be replaced (``--overwrite``).

    Yields
    ------
    _Stage
        The stage; its ``commit()`` moves the outputs into place.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import atomic_write, staged_outputs
    >>> tmp = tempfile.TemporaryDirectory()
    >>> a, b = Path(tmp.name) / "a.csv", Path(tmp.name) / "b.csv"
    >>> try:
    ...     with staged_outputs():
    ...         with atomic_write(a) as handle:
    ...             _ = handle.write("first")
    ...         raise RuntimeError("the second output failed")
    ... except RuntimeError:
    ...     pass
    >>> sorted(p.name for p in Path(tmp.name).iterdir())  # nothing left
    []
    >>> with staged_outputs():
    ...     for path in (a, b):
    ...         with atomic_write(path) as handle:
    ...             _ = handle.write("done")
    ...     print(a.exists())
    False
    >>> sorted(p.name for p in Path(tmp.name).iterdir())
    ['a.csv', 'b.csv']
    >>> tmp.cleanup()
    """
    stage = _Stage(overwrite)
    _STAGE.append(stage)
    try:
        yield stage
        stage.commit()
    except BaseException:
        stage.discard()
        raise
    finally:
        _STAGE.remove(stage)


def commit_outputs() -> None:
    """Move the outputs staged so far (:func:`staged_outputs`) into place now, e.g. before a
    command lets go of its folder lock; nothing happens outside a stage.

    Raises
    ------
    OutputError
        A move failed; the outputs moved before it are put back (none is left).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import atomic_write, commit_outputs, staged_outputs
    >>> tmp = tempfile.TemporaryDirectory()
    >>> with staged_outputs():
    ...     with atomic_write(Path(tmp.name) / "a.csv") as handle:
    ...         _ = handle.write("done")
    ...     commit_outputs()
    ...     print(sorted(p.name for p in Path(tmp.name).iterdir()))
    ['a.csv']
    >>> tmp.cleanup()
    """
    if _STAGE:
        _STAGE[-1].commit()


def discard_outputs() -> None:
    """Remove the temporaries staged so far (:func:`staged_outputs`), e.g. before a command
    removes the folder it created for them; nothing happens outside a stage.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import atomic_write, discard_outputs, staged_outputs
    >>> tmp = tempfile.TemporaryDirectory()
    >>> with staged_outputs():
    ...     with atomic_write(Path(tmp.name) / "a.csv") as handle:
    ...         _ = handle.write("not wanted")
    ...     discard_outputs()
    >>> sorted(p.name for p in Path(tmp.name).iterdir())
    []
    >>> tmp.cleanup()
    """
    if _STAGE:
        _STAGE[-1].discard()


@contextlib.contextmanager
def unstaged() -> Iterator[None]:
    """Write immediately inside a :func:`staged_outputs` block (a plan's manifest, which
    must exist before its task records do; a folder built whole in a temporary folder).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import atomic_write, staged_outputs, unstaged
    >>> tmp = tempfile.TemporaryDirectory()
    >>> with staged_outputs():
    ...     with unstaged(), atomic_write(Path(tmp.name) / "plan.json") as handle:
    ...         _ = handle.write("{}")
    ...     print((Path(tmp.name) / "plan.json").exists())
    True
    >>> tmp.cleanup()
    """
    saved = list(_STAGE)
    _STAGE.clear()
    try:
        yield
    finally:
        _STAGE[:] = saved


def _lock_path(folder: Path) -> Path:
    return folder.parent / f".{folder.name}.flexarm-lock"


@contextlib.contextmanager
def folder_lock(folder: str | Path, command: str = "flexarm") -> Iterator[None]:
    """Hold ``.NAME.flexarm-lock`` beside ``folder`` (``fcntl.flock``); refuse the folder
    while another process holds it.

    Every command that writes a folder (``reproduce``, ``calibrate --out``, ``plan --out``)
    takes this lock, so two runs never mix their files in one folder.

    Parameters
    ----------
    folder : str or Path
        The output folder (its parent must exist).
    command : str
        The command taking the lock, e.g. ``"flexarm calibrate"``: written into the lock file
        and named to a second run.

    Raises
    ------
    OutputError
        ``{folder}: another flexarm COMMAND is writing here (pid N)``, or the lock file
        cannot be created.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from flexarm.tools import folder_lock
    >>> tmp = tempfile.TemporaryDirectory()
    >>> with folder_lock(Path(tmp.name) / "out", "flexarm calibrate"):
    ...     print(sorted(p.name for p in Path(tmp.name).iterdir()))
    ['.out.flexarm-lock']
    >>> sorted(p.name for p in Path(tmp.name).iterdir())
    []
    >>> tmp.cleanup()
    """
    folder = Path(folder)
    path = _lock_path(folder)
    if fcntl is None:  # pragma: no cover - no advisory locks on this system
        yield
        return
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise output_error(folder, exc, "cannot create its lock file") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            text = os.read(fd, 200).decode("utf-8", "replace").split()
            os.close(fd)
            pid = text[0] if text else "unknown"
            holder = " ".join(text[1:]) or "flexarm run"
            raise OutputError(f"{folder}: another {holder} is writing here "
                              f"(pid {pid})") from None
        # the holder before us may have removed the file after we opened it: lock anew
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {command}\n".encode())
        yield
    finally:
        with contextlib.suppress(OSError):
            path.unlink()  # while still locked: a waiter re-checks the inode
        os.close(fd)
