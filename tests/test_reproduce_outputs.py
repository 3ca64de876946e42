"""``flexarm reproduce`` owns its output folder: written whole, locked, never mixed, and
checked (with --logs) before anything is simulated."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from flexarm import default_parameters
from flexarm.cli import main
from flexarm.experiments.reproduce import MARKER, output_folder
from flexarm.simulate import simulate_experiment
from flexarm.tools import TMP_TAG, forget_inputs

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _err_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return lines[0]


@pytest.fixture(autouse=True)
def _no_inputs_left():
    yield
    forget_inputs()  # main() records the logs it reads; keep tests independent


def _child(code: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)],
                            env={**os.environ, "PYTHONPATH": SRC}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_out_naming_a_file_is_one_line(capsys, tmp_path):
    target = tmp_path / "existing.csv"
    target.write_text("mine\n")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(target)]) == 2
    assert _err_line(capsys) == (f"flexarm reproduce: error: {target}: exists and is not a "
                                 "folder; --out names a folder (it is replaced as a whole)")
    assert _snapshot(tmp_path) == {"existing.csv": b"mine\n"}


def test_a_folder_of_the_users_is_not_replaced(capsys, tmp_path):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("keep")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 2
    assert "was not written by flexarm reproduce" in _err_line(capsys)
    assert _snapshot(tmp_path) == {"thesis/chapter1.tex": b"keep"}


def test_an_earlier_output_is_replaced_whole(tmp_path):
    out = tmp_path / "results"
    (out / "logs").mkdir(parents=True)
    (out / MARKER).write_text("{}")
    (out / "logs" / "virtual_theta45.0.csv").write_text("from the full run")
    with output_folder(out) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(f".results{TMP_TAG}")
        (tmp / "report.md").write_text("new")
    assert sorted(_snapshot(out)) == [MARKER, "report.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_failed_run_keeps_the_earlier_output(tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    (out / MARKER).write_text("{}")
    (out / "report.md").write_text("earlier")
    before = _snapshot(out)
    with pytest.raises(RuntimeError), output_folder(out) as tmp:
        (tmp / "report.md").write_text("half")
        raise RuntimeError("a study failed")
    assert _snapshot(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_second_concurrent_run_is_refused_by_name(capsys, tmp_path):
    out = tmp_path / "results"
    child = _child(f"""
        import time
        from flexarm.experiments.reproduce import output_folder
        with output_folder({str(out)!r}) as tmp:
            print("ready", flush=True)
            time.sleep(60)
    """)
    try:
        assert child.stdout.readline().strip() == "ready"
        assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 2
        assert _err_line(capsys) == (f"flexarm reproduce: error: {out}: another flexarm "
                                     f"reproduce is writing here (pid {child.pid})")
    finally:
        child.kill()
        child.wait(10)
    # the killed run left its temporary folder; the next run removes it and takes the lock
    assert any(TMP_TAG in p.name for p in tmp_path.iterdir())
    with output_folder(out) as tmp:
        (tmp / "report.md").write_text("second")
    assert sorted(p.name for p in tmp_path.iterdir() if TMP_TAG in p.name) == []
    assert (out / "report.md").read_text() == "second"


def _good_log(path: Path) -> Path:
    simulate_experiment(default_parameters(), math.radians(30), kp=8.7, duration_s=20.0,
                        sample_rate_hz=50.0,
                        seed=1).to_log(path)
    return path


@pytest.mark.parametrize("case", ["empty file", "no angle header", "empty folder",
                                  "only hidden files"])
def test_logs_are_checked_before_anything_is_simulated(capsys, tmp_path, case):
    logs = tmp_path / "mylogs"
    logs.mkdir()
    expected = {"empty file": "empty.csv", "no angle header": "no elbow_angle_deg",
                "empty folder": "no .csv/.tsv/.txt logs", "only hidden files": "no .csv"}[case]
    if case == "empty file":
        _good_log(logs / "a_good.csv")
        (logs / "empty.csv").write_text("")
    elif case == "no angle header":
        text = _good_log(logs / "rig.csv").read_text().splitlines(keepends=True)
        (logs / "rig.csv").write_text("".join(line for line in text
                                              if "elbow_angle_deg" not in line))
    elif case == "only hidden files":
        _good_log(logs / ".rig.csv.flexarm-tmp.1.abc.csv")
    before = _snapshot(tmp_path)
    start = time.perf_counter()
    code = main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path / "out"),
                 "--logs", str(logs)])
    seconds = time.perf_counter() - start
    assert code == 2
    line = _err_line(capsys)
    assert expected in line and line.startswith("flexarm reproduce: error: ")
    assert _snapshot(tmp_path) == before and not (tmp_path / "out").exists()
    assert seconds < 5  # the quick study takes ~20 s: nothing was simulated


def test_an_unreadable_logs_folder_is_one_line(capsys, tmp_path, monkeypatch):
    """EACCES simulated (root reads any folder)."""
    import errno

    logs = tmp_path / "mylogs"
    logs.mkdir()
    real = Path.iterdir

    def refuse(self):
        if self == logs:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return real(self)

    monkeypatch.setattr(Path, "iterdir", refuse)
    assert main(["reproduce", "--quick", "--quiet", "--out", str(tmp_path / "out"),
                 "--logs", str(logs)]) == 2
    assert _err_line(capsys) == (f"flexarm reproduce: error: {logs}: cannot list the folder: "
                                 "Permission denied (EACCES)")


def test_logs_inside_the_output_are_refused(capsys, tmp_path):
    out = tmp_path / "results"
    (out / "logs").mkdir(parents=True)
    (out / MARKER).write_text("{}")
    _good_log(out / "logs" / "virtual_theta30.0.csv")
    before = _snapshot(tmp_path)
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out), "--logs",
                 str(out / "logs")]) == 2
    assert re.search(r"results: --out holds .*results/logs, an input of this run",
                     _err_line(capsys))
    assert _snapshot(tmp_path) == before


def test_sigterm_leaves_no_temporary_folder(tmp_path):
    out = tmp_path / "results"
    child = subprocess.Popen([sys.executable, "-m", "flexarm", "reproduce", "--quick",
                              "--quiet", "--out", str(out)],
                             env={**os.environ, "PYTHONPATH": SRC},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not any((p / "logs").exists() for p in tmp_path.iterdir() if TMP_TAG in p.name):
        assert child.poll() is None and time.monotonic() < deadline
        time.sleep(0.05)
    child.send_signal(signal.SIGTERM)
    _, err = child.communicate(timeout=30)
    assert child.returncode == 128 + signal.SIGTERM
    assert err.strip() == "flexarm: stopped by SIGTERM"
    assert list(tmp_path.iterdir()) == []
