"""The atomic writer behind every output file."""

from __future__ import annotations

import errno
import os
import signal
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from flexarm.errors import OutputError
from flexarm.tools import (
    TMP_TAG,
    atomic_path,
    atomic_write,
    forget_inputs,
    note_input,
    remove_stale_temporaries,
)


def test_atomic_outputs_get_ordinary_permissions(tmp_path):
    target = tmp_path / "out.csv"
    with atomic_write(target) as handle:
        handle.write("a,b\n")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~mask
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError), atomic_write(target) as handle:
        handle.write("partial")
        raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


# --- outputs are regular files in a folder of the user's -------------------------------------

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _one_line(exc: BaseException) -> str:
    text = str(exc)
    assert "\n" not in text and "Traceback" not in text
    return text


@pytest.fixture
def full_device(tmp_path):
    """A private /dev/full (char 1:7), made with mknod (the tests run as root), so the test
    does not depend on the machine's /dev, which other processes may have damaged."""
    device = tmp_path / "full"
    try:
        os.mknod(device, stat.S_IFCHR | 0o666, os.makedev(1, 7))
    except PermissionError:
        pytest.skip("mknod needs root (CI runs as root)")
    return device


def test_a_device_is_refused_before_writing(full_device):
    before = os.stat(full_device)
    with pytest.raises(OutputError, match=r"full: is a device, not a regular file"), \
            atomic_write(full_device) as handle:
        handle.write("x")
    after = os.stat(full_device)
    # still the character device (as root, a replace would have made it a regular file)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev
    assert after.st_ino == before.st_ino


@pytest.mark.parametrize("device", ["/dev/null", "/dev/full"])
def test_the_system_devices_are_refused_and_untouched(device):
    before = os.lstat(device)
    with pytest.raises(OutputError, match=rf"^{device}: "), atomic_write(device) as handle:
        handle.write("x")
    after = os.lstat(device)
    assert (after.st_ino, after.st_mode, after.st_size) == (before.st_ino, before.st_mode,
                                                            before.st_size)


def test_a_fifo_is_refused(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match=r"pipe\.csv: is a FIFO"), atomic_write(fifo):
        pass
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe.csv"]


def test_a_folder_is_refused(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    with pytest.raises(OutputError, match="out: is a folder; give the name of a file"), \
            atomic_write(folder):
        pass
    assert list(folder.iterdir()) == [] and [p.name for p in tmp_path.iterdir()] == ["out"]


def test_a_link_to_a_device_is_a_device(tmp_path, full_device):
    link = tmp_path / "link.csv"
    link.symlink_to(full_device)
    with pytest.raises(OutputError, match="is a device"), atomic_write(link):
        pass
    assert link.is_symlink()


def test_an_input_is_refused_also_through_a_hard_link(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("data\n")
    alias = tmp_path / "alias.csv"
    os.link(log, alias)
    note_input(log)
    try:
        with pytest.raises(OutputError, match=r"alias\.csv: is the same file as an input"), \
                atomic_write(alias) as handle:
            handle.write("over")
        with pytest.raises(OutputError, match="is an input of this run"), atomic_write(log):
            pass
    finally:
        forget_inputs()
    assert log.read_text() == "data\n"


@pytest.mark.parametrize("target, reason", [
    ("/proc/x.csv", "system folder"),        # fails as root too
    ("/sys/x.csv", "system folder"),
    ("/dev/x.csv", "system folder"),         # as root this would create a file in devtmpfs
])
def test_system_folders_are_refused(target, reason):
    with pytest.raises(OutputError, match=reason) as info, atomic_write(target):
        pass
    assert _one_line(info.value).startswith(target)
    assert not os.path.exists(target)


def test_a_path_under_a_regular_file(tmp_path):
    plain = tmp_path / "plain.csv"
    plain.write_text("keep\n")
    with pytest.raises(OutputError, match="is a file, not a folder") as info, \
            atomic_write(plain / "sub" / "out.csv"):
        pass
    assert str(plain / "sub" / "out.csv") in _one_line(info.value)
    assert plain.read_text() == "keep\n"


def test_an_os_error_on_the_replace_is_one_line_and_leaves_nothing(tmp_path, monkeypatch):
    """Read-only folder, simulated: the tests run as root, which chmod does not stop."""
    target = tmp_path / "out.csv"
    target.write_text("earlier\n")

    def read_only(src, dst):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dst))

    monkeypatch.setattr(os, "replace", read_only)
    with pytest.raises(OutputError) as info, atomic_write(target) as handle:
        handle.write("new\n")
    assert _one_line(info.value) == (f"{target}: cannot write: "
                                     "Read-only file system (EROFS)")
    assert info.value.errno == errno.EROFS
    assert target.read_text() == "earlier\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EDQUOT, errno.EACCES, errno.EIO])
def test_an_os_error_while_writing_names_the_output(tmp_path, code):
    target = tmp_path / "out.csv"
    with pytest.raises(OutputError) as info, atomic_path(target):
        raise OSError(code, os.strerror(code))  # as write() or close() raise it
    assert _one_line(info.value) == (
        f"{target}: cannot write: {os.strerror(code)} ({errno.errorcode[code]})")
    assert list(tmp_path.iterdir()) == []


def test_disk_full_from_a_real_write(tmp_path, monkeypatch):
    """ENOSPC as the kernel reports it on write(2), through a real file object."""
    target = tmp_path / "big.csv"
    real_open = open

    class Full:
        def __init__(self, handle):
            self.handle = handle

        def write(self, text):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.handle.close()

    monkeypatch.setattr("builtins.open", lambda *a, **k: Full(real_open(*a, **k)))
    with pytest.raises(OutputError, match=r"big.csv: cannot write: No space left on device "
                                          r"\(ENOSPC\)"), atomic_write(target) as handle:
        handle.write("x" * 100)
    assert list(tmp_path.iterdir()) == []


def test_an_uncreatable_folder_is_one_line(tmp_path, monkeypatch):
    def refuse(self, *args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)
    target = tmp_path / "new" / "out.csv"
    with pytest.raises(OutputError) as info, atomic_write(target):
        pass
    assert _one_line(info.value) == (f"{target}: cannot create the folder {target.parent}: "
                                     "Permission denied (EACCES)")


def test_the_temporary_keeps_the_suffix(tmp_path):
    """matplotlib and pandas infer the format from the name: the temporary ends in .png."""
    target = tmp_path / "plot.png"
    with atomic_path(target) as tmp:
        assert tmp.name.startswith(f".plot.png{TMP_TAG}{os.getpid()}.")
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        from matplotlib.figure import Figure

        Figure().savefig(tmp)  # no format given: taken from the name
    assert target.read_bytes().startswith(b"\x89PNG")


def test_a_very_long_name_still_gets_a_temporary(tmp_path):
    target = tmp_path / ("n" * 250 + ".csv")
    with atomic_write(target) as handle:
        handle.write("ok\n")
    assert target.read_text() == "ok\n"


def _child(code: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_killed_writer_leaves_a_temporary_that_the_next_write_removes(tmp_path):
    target = tmp_path / "log.csv"
    child = _child(f"""
        import time
        from flexarm.tools import atomic_write
        with atomic_write({str(target)!r}) as handle:
            handle.write("partial" * 1000)
            handle.flush()
            print("ready", flush=True)
            time.sleep(60)
    """)
    assert child.stdout.readline().strip() == "ready"
    child.send_signal(signal.SIGKILL)
    child.wait(10)
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(f".log.csv{TMP_TAG}{child.pid}.")
    with atomic_write(target) as handle:
        handle.write("complete\n")
    assert [p.name for p in tmp_path.iterdir()] == ["log.csv"]
    assert target.read_text() == "complete\n"


def test_a_live_writers_temporary_is_kept(tmp_path):
    """PID 1 is alive; a temporary of another target is not touched either."""
    mine = tmp_path / f".log.csv{TMP_TAG}1.abcd1234.csv"
    other = tmp_path / f".other.csv{TMP_TAG}999999999.abcd1234.csv"
    mine.write_text("in use")
    other.write_text("someone else's")
    assert remove_stale_temporaries(tmp_path / "log.csv") == []
    assert mine.exists() and other.exists()


def test_a_locked_temporary_is_kept_even_if_its_pid_is_unknown(tmp_path):
    """A writer on another host sharing the folder: its PID means nothing here, its lock does."""
    import fcntl

    stale = tmp_path / f".log.csv{TMP_TAG}999999999.abcd1234.csv"
    stale.write_text("writing")
    with open(stale) as held:
        fcntl.flock(held, fcntl.LOCK_EX)
        assert remove_stale_temporaries(tmp_path / "log.csv") == []
    assert remove_stale_temporaries(tmp_path / "log.csv") == [stale]


def test_sigterm_under_the_cli_handlers_removes_the_temporary(tmp_path):
    target = tmp_path / "log.csv"
    child = _child(f"""
        import sys, time
        from flexarm.cli import Terminated, terminate_on_signals
        from flexarm.tools import atomic_write
        try:
            with terminate_on_signals(), atomic_write({str(target)!r}) as handle:
                handle.write("partial")
                print("ready", flush=True)
                time.sleep(60)
        except Terminated as exc:
            sys.exit(128 + exc.signum)
    """)
    assert child.stdout.readline().strip() == "ready"
    assert len(list(tmp_path.iterdir())) == 1  # the temporary, while writing
    child.send_signal(signal.SIGTERM)
    assert child.wait(10) == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


# --- the output rule: staged outputs moved into place together -------------------------------

def test_a_failed_move_puts_every_earlier_output_back(tmp_path, monkeypatch):
    # three outputs, two of which replace files (--overwrite); the move of the third fails:
    # the first two are put back to their old content and the new file is not left
    from flexarm import tools

    a, b, c = (tmp_path / n for n in ("a.csv", "b.csv", "c.csv"))
    a.write_text("old a")
    b.write_text("old b")
    real = os.replace

    def fail_on_c(src, dst, *args, **kwargs):
        if Path(dst) == c:
            raise OSError(errno.EIO, os.strerror(errno.EIO), str(dst))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(tools.os, "replace", fail_on_c)
    with pytest.raises(OutputError, match=r"c\.csv: cannot write: Input/output error"), \
            tools.staged_outputs(overwrite=True):
        for path in (a, b, c):
            with atomic_write(path) as handle:
                handle.write(f"new {path.stem}")
    assert (a.read_text(), b.read_text(), c.exists()) == ("old a", "old b", False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv"]


def test_an_output_written_twice_or_existing_is_refused_in_a_stage(tmp_path):
    from flexarm import tools

    target = tmp_path / "out.csv"
    with pytest.raises(OutputError, match="written twice"), tools.staged_outputs():
        for _ in range(2):
            with atomic_write(target) as handle:
                handle.write("x")
    assert list(tmp_path.iterdir()) == []
    target.write_text("mine")
    with pytest.raises(OutputError, match="exists; refusing"), tools.staged_outputs(), \
            atomic_write(target) as handle:
        handle.write("x")
    assert target.read_text() == "mine" and len(list(tmp_path.iterdir())) == 1


def test_output_folder_that_is_holds_or_lies_inside_an_input(tmp_path):
    from flexarm import tools

    logs = tmp_path / "logs"
    (logs / "sub").mkdir(parents=True)
    try:
        note_input(logs)
        for folder, says in ((logs, "is an input"), (tmp_path, "holds .*an input"),
                             (logs / "sub", "lies inside the input folder")):
            with pytest.raises(OutputError, match=says):
                tools.check_output_folder(folder)
        tools.check_output_folder(tmp_path / "elsewhere")  # a sibling: accepted
        with pytest.raises(OutputError, match="lies inside the input folder"):
            tools.check_outputs([("--csv", logs / "fit.csv")])
    finally:
        forget_inputs()


def test_inputs_that_are_not_regular_files_are_refused_without_opening(tmp_path):
    from flexarm import tools
    from flexarm.errors import LogFormatError

    pipe = tmp_path / "pipe.csv"
    os.mkfifo(pipe)  # opening it for reading would block this test for good
    with pytest.raises(LogFormatError, match="is a FIFO"):
        tools.check_input_file(pipe)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * 101)
    with pytest.raises(LogFormatError, match="101 bytes, more than the 100 bytes"):
        tools.check_input_file(big, max_bytes=100)
    tools.check_input_file(big, max_bytes=101)
