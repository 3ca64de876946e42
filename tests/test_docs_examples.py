"""The docs' command examples run as printed, and README.md and docs/ carry no development
history (references to issues, sessions, earlier machines or commit ids)."""

from __future__ import annotations

import contextlib
import io
import json
import re
import shlex
from pathlib import Path

import pytest

from flexarm.cli import main
from flexarm.cli._common import join_negative_values

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md"),
                ROOT / "experiments" / "README.md"])

#: What development history looks like in prose; each pattern with the kind it catches.
HISTORY = {
    "an issue reference": r"\bissue(?:s|'s)?\b|(?<![\w&/])#\d+\b|\bPR\s*#?\d+",
    "a session": r"\b(?:this|that|previous|earlier|last|next) session\b|\bsession's\b",
    "an earlier machine": r"\b(?:earlier|previous|older|former|faster|slower|other|old)\s+"
                          r"(?:\w+\s+)?machine\b",
    "a commit id": r"\bcommits?\b|\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b",
    "a previous version": r"\b(?:previous|earlier|old) version\b|\bpreviously\b",
}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_development_history(page):
    found = []
    for number, line in enumerate(page.read_text(encoding="utf-8").splitlines(), start=1):
        for kind, pattern in HISTORY.items():
            for match in re.finditer(pattern, line, flags=re.IGNORECASE):
                found.append(f"line {number}: {kind}: {match.group()!r}")
    assert not found, "\n".join(found)


@pytest.mark.parametrize("text, kind", [
    ("as the issue asks", "an issue reference"), ("see #21", "an issue reference"),
    ("on the previous session's machine", "a session"),
    ("measured on an earlier machine", "an earlier machine"),
    ("the same script on d418140", "a commit id"), ("unlike the previous version", "a "
                                                    "previous version"),
])
def test_history_patterns_catch_what_they_name(text, kind):
    assert re.search(HISTORY[kind], text, flags=re.IGNORECASE)


@pytest.mark.parametrize("text", ["params_sha256: " + "3f740d98" * 8, "f = 1.875104069 Hz",
                                  "a 2-core machine, idle", "# Heading"])
def test_history_patterns_leave_facts_alone(text):
    assert not any(re.search(p, text, flags=re.IGNORECASE) for p in HISTORY.values())


def _section_commands(page: str, heading: str) -> list[str]:
    text = (ROOT / "docs" / page).read_text(encoding="utf-8")
    section = text.split(heading, 1)[1].split("\n#", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, flags=re.S).group(1)
    return [line for line in block.replace("\\\n", " ").splitlines() if line.strip()]


def test_several_channel_example_runs_as_printed(tmp_path, monkeypatch):
    """docs/identification.md, "Several response channels": the simulate line and both
    identify lines, in an empty folder, as printed; the MAC of modes 1-3 is >= 0.99 either
    way and the two identifications agree."""
    monkeypatch.chdir(tmp_path)
    commands = _section_commands("identification.md", "### Several response channels")
    assert [c.split()[1] for c in commands] == ["simulate", "identify", "identify"]
    macs = []
    for line in commands:
        argv = join_negative_values(shlex.split(line)[1:])
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(io.StringIO()):
            assert main([*argv, "--format", "json"]) == 0, line
        if argv[0] == "identify":
            modes = json.loads(buffer.getvalue())["mode_shapes"]["modes"]
            macs.append({m["model_mode"]: m["mac"] for m in modes if m["model_mode"]})
    for k in (1, 2, 3):
        assert macs[0][k] >= 0.99 and macs[0][k] == pytest.approx(macs[1][k], abs=1e-12)
    assert (tmp_path / "shapes.csv").exists() and (tmp_path / "shapes_by_options.csv").exists()
