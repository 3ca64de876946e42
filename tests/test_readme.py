"""README.md tells the truth: its Python runs as written and its commands parse."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from flexarm.cli import build_parser
from flexarm.cli._common import join_negative_values

README = Path(__file__).resolve().parent.parent / "README.md"
TEXT = README.read_text(encoding="utf-8")


def _blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", TEXT, flags=re.M | re.S)


def _commands() -> list[str]:
    """Every ``flexarm ...`` line of the sh blocks, continuation lines joined."""
    lines = []
    for block in _blocks("sh"):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith("flexarm "):
                lines.append(line)
    return lines


def _env() -> dict[str, str]:
    """The test's own import path for the subprocess, so it runs the sources under test."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def test_readme_has_python_and_commands():
    assert _blocks("python") and len(_commands()) >= 8


@pytest.mark.parametrize("index", range(len(_blocks("python"))),
                         ids=lambda i: f"python-block-{i + 1}")
def test_python_block_runs_as_written(tmp_path, index):
    # a fresh interpreter in an empty folder: nothing from this test's namespace or working
    # directory can make the example pass
    code = _blocks("python")[index]
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=_env(),
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr


def test_python_block_uses_what_it_imports():
    # an import that the example never calls is a promise it does not keep
    for code in _blocks("python"):
        names = re.findall(r"^from \S+ import (.+)$", code, flags=re.M)
        body = re.sub(r"^(from|import) .*$", "", code, flags=re.M)
        for name in (n.strip() for group in names for n in group.split(",")):
            assert re.search(rf"\b{name}\b", body), f"README imports {name} and never uses it"
        assert not re.search(r"^(sys|os|np|json)\s*=", code, flags=re.M), "shadows a module"


@pytest.mark.parametrize("line", _commands(), ids=lambda c: " ".join(c.split()[:3]))
def test_command_line_parses(line):
    # "[--quick] [--logs MY_LOGS/]" in the README are optional parts: parse without them
    argv = shlex.split(re.sub(r"\[[^\]]*\]", "", line))[1:]
    args = build_parser().parse_args(join_negative_values(argv))
    assert args.command == argv[0]


@pytest.mark.parametrize("command", ["modes", "model", "simulate", "identify", "reproduce"])
def test_every_command_takes_format_json(command):
    # README: "Every command takes --format json for machines"
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    fmt = [a for a in sub._actions if "--format" in a.option_strings]
    assert fmt and "json" in fmt[0].choices, f"flexarm {command} has no --format json"
    assert fmt[0].help, f"flexarm {command} --format has no help"


def test_readme_band_syntax_is_lo_hi():
    for line in _commands():
        assert not re.search(r"--band \d+(\.\d+)? \d", line), line


@pytest.mark.parametrize("page", sorted([README, *README.parent.joinpath("docs").glob("*.md")]),
                         ids=lambda p: p.name)
def test_docs_stand_alone(page):
    """The README and docs/ point to no file outside the repository (the model page the
    project was built from lives outside it; docs/model.md is the project's own)."""
    text = page.read_text(encoding="utf-8")
    assert "MODEL.md" not in text and "STYLE.md" not in text
    assert not re.search(r"(?<![.\w])\.\./", text)       # no path out of the repository
