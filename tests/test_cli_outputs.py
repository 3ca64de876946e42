"""Outputs through the command line: refusals are one line on stderr with exit status 2."""

from __future__ import annotations

import errno
import os
import stat

import pytest

from flexarm.cli import main

SIM = ["simulate", "--theta2", "30", "--duration", "20", "--seed", "1"]


def _err_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return lines[0]


def test_simulate_to_a_device_is_refused(capsys, tmp_path):
    device = tmp_path / "full"
    try:  # a private /dev/full (the machine's /dev may have been damaged by other processes)
        os.mknod(device, stat.S_IFCHR | 0o666, os.makedev(1, 7))
    except PermissionError:
        pytest.skip("mknod needs root (CI runs as root)")
    assert main([*SIM, "--out", str(device)]) == 2
    assert _err_line(capsys) == (f"flexarm simulate: error: {device}: is a device, not a "
                                 "regular file; outputs are written to files")
    assert stat.S_ISCHR(os.stat(device).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["full"]


@pytest.mark.parametrize("device", ["/dev/full", "/dev/null"])
def test_simulate_to_dev_full_or_null_is_refused(capsys, device):
    before = os.lstat(device)
    assert main([*SIM, "--out", device]) == 2
    assert _err_line(capsys).startswith(f"flexarm simulate: error: {device}: ")
    after = os.lstat(device)
    assert (after.st_ino, after.st_mode) == (before.st_ino, before.st_mode)


def test_simulate_to_a_folder_and_to_proc(capsys, tmp_path):
    assert main([*SIM, "--out", str(tmp_path)]) == 2
    assert "is a folder" in _err_line(capsys)
    assert main([*SIM, "--out", "/proc/x.csv"]) == 2
    assert "/proc/x.csv" in _err_line(capsys)
    assert list(tmp_path.iterdir()) == []


def test_simulate_into_a_read_only_folder(capsys, tmp_path, monkeypatch):
    """EROFS simulated (root ignores chmod): one line naming the file and the reason."""
    def read_only(src, dst):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(dst))

    monkeypatch.setattr(os, "replace", read_only)
    out = tmp_path / "log.csv"
    assert main([*SIM, "--out", str(out)]) == 2
    assert _err_line(capsys) == (f"flexarm simulate: error: {out}: cannot write: "
                                 "Read-only file system (EROFS)")
    assert list(tmp_path.iterdir()) == []


def test_an_os_error_nobody_named_is_still_one_line(capsys, monkeypatch):
    import flexarm.cli.modes as modes

    def broken(args):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), "/some/file")

    monkeypatch.setattr(modes, "run", broken)
    assert main(["modes", "--theta2", "0"]) == 2
    assert _err_line(capsys) == ("flexarm modes: error: /some/file: Permission denied "
                                 "(EACCES)")
