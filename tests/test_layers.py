"""The package's layers: identification imports nothing of the arm, and no module imports
itself back through others.

Three checks, each with a test that it can fail (on a small package written for the test, or
on a snippet that does what the check forbids):

* (a) importing every module of :mod:`flexarm.identify`, in a fresh interpreter, leaves no
  module of the arm in ``sys.modules`` (only ``flexarm.identify.*`` and the generic utilities
  of :data:`GENERIC`);
* (b) the static import graph of all flexarm modules has no cycle: every ``import`` and
  ``from ... import`` anywhere in a module (inside functions too, not under
  ``if TYPE_CHECKING:``), and ``lazy_module("flexarm...")`` / ``importlib.import_module``
  with a literal name, is an edge to the module it names (``from a import b`` names ``a.b``
  when that is a module, else ``a``). Importing a submodule also runs its packages'
  ``__init__``; that is not counted as an edge (a package's front re-exports its children by
  design). A strongly connected component of more than one module (or a module importing
  itself) is a cycle; the failure lists one cycle of it, each edge with its file and line;
* (c) the modules of :mod:`flexarm.identify` import, statically and anywhere (even under
  ``if TYPE_CHECKING:``), nothing but ``flexarm.identify.*`` and :data:`GENERIC`.

The strongly connected components are scipy's (``scipy.sparse.csgraph.connected_components``,
``connection="strong"``).
"""

from __future__ import annotations

import ast
import itertools
import json
import os
import subprocess
import sys
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

SRC = Path(__file__).resolve().parents[1] / "src"

#: The generic utilities below identification (layer 1): what flexarm.identify may import
#: besides itself.
GENERIC = frozenset({"flexarm.errors", "flexarm.validation", "flexarm.formatting",
                     "flexarm.tools", "flexarm._lazy", "flexarm._version", "flexarm.poles"})

#: Cycles tolerated, each the set of modules of one strongly connected component: none. The
#: test fails both on a cycle not listed and on a listed one that is gone.
KNOWN_CYCLES_TO_REMOVE: list[frozenset[str]] = []


# --- the static import graph -------------------------------------------------------------

def module_files(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` of ``package`` under ``root``."""
    out = {}
    for path in sorted((root / package.replace(".", "/")).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes under ``if TYPE_CHECKING:`` (or ``typing.TYPE_CHECKING``)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = test.id if isinstance(test, ast.Name) else (
                test.attr if isinstance(test, ast.Attribute) else None)
            if name == "TYPE_CHECKING":
                for child in node.body:
                    skip.update(id(n) for n in ast.walk(child))
    return skip


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of ``name`` that is one of ``modules``."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        candidate = ".".join(parts[:k])
        if candidate in modules:
            return candidate
    return None


def imports_of(module: str, modules: dict[str, Path], *, type_checking: bool = False
               ) -> list[tuple[str, int]]:
    """(imported module, line) for every import of ``module`` that names one of ``modules``.

    ``type_checking``: also the imports under ``if TYPE_CHECKING:``.
    """
    path = modules[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    skip = set() if type_checking else _type_checking_nodes(tree)
    is_package = path.name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".")
                anchor = anchor if is_package else anchor[:-1]
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                     for alias in node.names]
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and (getattr(node.func, "id", None) or getattr(node.func, "attr", None))
              in ("lazy_module", "import_module")):
            names = [node.args[0].value]
        for name in names:
            target = _resolve(name, modules)
            if target is not None:
                out.append((target, node.lineno))
    return out


def import_graph(root: Path, package: str) -> tuple[list[str], dict[str, dict[str, int]]]:
    """Modules and edges ``{importer: {imported: first line}}`` (TYPE_CHECKING ones left out)."""
    modules = module_files(root, package)
    edges: dict[str, dict[str, int]] = {m: {} for m in modules}
    for m in modules:
        for target, line in imports_of(m, modules):
            edges[m].setdefault(target, line)
    return sorted(modules), edges


def _one_cycle(members: set[str], edges: dict[str, dict[str, int]]) -> list[str]:
    """A shortest cycle through the first member, within the component (breadth first)."""
    start = min(members)
    parent: dict[str, str | None] = {start: None}
    queue = deque([start])
    while queue:
        m = queue.popleft()
        for t in sorted(edges[m]):
            if t == start:
                path = [m]
                while parent[path[-1]] is not None:
                    path.append(parent[path[-1]])
                return [*reversed(path), start]
            if t in members and t not in parent:
                parent[t] = m
                queue.append(t)
    raise AssertionError(f"no cycle through {start}")  # a component always has one


def cycles(root: Path, package: str) -> list[tuple[frozenset[str], str]]:
    """Each strongly connected component of more than one module (or a self-import), with
    one of its cycles spelled out edge by edge (file:line)."""
    modules, edges = import_graph(root, package)
    files = module_files(root, package)
    index = {m: i for i, m in enumerate(modules)}
    rows = [index[m] for m in modules for _ in edges[m]]
    cols = [index[t] for m in modules for t in edges[m]]
    graph = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(modules),) * 2)
    _, label = connected_components(graph, directed=True, connection="strong")
    found = []
    for c in np.unique(label):
        members = {modules[i] for i in np.flatnonzero(label == c)}
        if len(members) == 1 and (m := next(iter(members))) not in edges[m]:
            continue
        path = _one_cycle(members, edges)
        steps = [f"{a} -> {b} ({files[a].relative_to(root)}:{edges[a][b]})"
                 for a, b in itertools.pairwise(path)]
        found.append((frozenset(members), "\n    ".join(steps)))
    return found


def unknown_and_gone(found, known) -> tuple[list[str], list[frozenset[str]]]:
    """Cycles not in ``known`` (spelled out), and entries of ``known`` no longer found."""
    unknown = [f"{len(members)} modules: {', '.join(sorted(members))}\n    {text}"
               for members, text in found if members not in known]
    gone = [k for k in known if k not in {members for members, _ in found}]
    return unknown, gone


def foreign_imports(root: Path, package: str, inner: str, allowed: frozenset[str]
                    ) -> list[str]:
    """Imports, anywhere in the modules of ``inner`` (TYPE_CHECKING ones too), of a module of
    ``package`` that is neither in ``inner`` nor ``allowed``: "file:line imports module"."""
    modules = module_files(root, package)
    bad = []
    for m, path in modules.items():
        if m != inner and not m.startswith(inner + "."):
            continue
        for target, line in imports_of(m, modules, type_checking=True):
            if not (target == inner or target.startswith(inner + ".") or target in allowed):
                bad.append(f"{path.relative_to(root)}:{line} imports {target}")
    return bad


# --- (a) importing flexarm.identify loads nothing of the arm ---------------------------------

_PROBE = """
import importlib, json, sys
for name in {modules!r}:
    importlib.import_module(name)
print(json.dumps(sorted(m for m in sys.modules if m == "flexarm" or m.startswith("flexarm."))))
"""


def loaded_after_importing(root: Path, modules: list[str]) -> list[str]:
    """The flexarm modules in ``sys.modules`` after a fresh interpreter imports ``modules``."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(root), *filter(None, [os.environ.get("PYTHONPATH")])])}
    run = subprocess.run([sys.executable, "-c", _PROBE.format(modules=modules)],
                         capture_output=True, text=True, env=env, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout.splitlines()[-1])


def _outside_identify(loaded: list[str]) -> list[str]:
    return [m for m in loaded if m != "flexarm" and m not in GENERIC
            and not (m == "flexarm.identify" or m.startswith("flexarm.identify."))]


def test_importing_identify_loads_no_module_of_the_arm():
    modules = sorted(module_files(SRC, "flexarm.identify"))
    assert "flexarm.identify.ssi" in modules and "flexarm.identify.records.text" in modules
    loaded = loaded_after_importing(SRC, modules)
    assert set(modules) <= set(loaded)             # the probe did import them all
    assert _outside_identify(loaded) == [], (
        "importing flexarm.identify loaded modules of the arm: "
        + ", ".join(_outside_identify(loaded)))


def test_the_import_probe_can_fail():
    """The probe sees an arm module that a snippet loads (so an empty list means something)."""
    loaded = loaded_after_importing(SRC, ["flexarm.identify.lscf", "flexarm.parameters"])
    assert _outside_identify(loaded) == ["flexarm.parameters"]


# --- (b) no import cycle ----------------------------------------------------------------------

def test_no_import_cycle_among_the_modules():
    unknown, gone = unknown_and_gone(cycles(SRC, "flexarm"), KNOWN_CYCLES_TO_REMOVE)
    assert not unknown, "import cycles (a -> b: a imports b, file:line):\n" + "\n".join(unknown)
    assert not gone, ("cycles in KNOWN_CYCLES_TO_REMOVE that are gone, remove them from the "
                      "list: " + "; ".join(", ".join(sorted(k)) for k in gone))


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def test_the_cycle_check_can_fail(tmp_path):
    """A function-level import closing a loop is a cycle; a TYPE_CHECKING one is not; the
    message spells the cycle out with file and line."""
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "from pkg import b\n",
        "pkg/b.py": "def f():\n    from pkg.c import g\n",
        "pkg/c.py": "from pkg.a import x\n",
        "pkg/d.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import e\n",
        "pkg/e.py": "from . import d\n",
        "pkg/f.py": "from flexarm._lazy import lazy_module\nh = lazy_module('pkg.f')\n",
    })
    found = cycles(tmp_path, "pkg")
    assert sorted(sorted(members) for members, _ in found) == [["pkg.a", "pkg.b", "pkg.c"],
                                                                ["pkg.f"]]
    text = dict(found)[frozenset({"pkg.a", "pkg.b", "pkg.c"})]
    assert text == ("pkg.a -> pkg.b (pkg/a.py:1)\n    pkg.b -> pkg.c (pkg/b.py:2)\n"
                    "    pkg.c -> pkg.a (pkg/c.py:1)")
    unknown, gone = unknown_and_gone(found, [frozenset({"pkg.a", "pkg.b", "pkg.c"}),
                                             frozenset({"pkg.x", "pkg.y"})])
    assert len(unknown) == 1 and unknown[0].startswith("1 modules: pkg.f")
    assert gone == [frozenset({"pkg.x", "pkg.y"})]


# --- (c) identify's modules name nothing of the arm ----------------------------------------

def test_identify_imports_nothing_of_the_arm_statically():
    bad = foreign_imports(SRC, "flexarm", "flexarm.identify", GENERIC)
    assert bad == [], "flexarm.identify imports the arm:\n" + "\n".join(bad)


@pytest.mark.parametrize("line", [
    "def f():\n    from pkg.arm import x\n",
    "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import pkg.arm\n",
    "from pkg import arm\n",
    "import importlib\nm = importlib.import_module('pkg.arm.deep')\n",
])
def test_the_foreign_import_check_can_fail(tmp_path, line):
    _write(tmp_path, {"pkg/__init__.py": "", "pkg/arm.py": "", "pkg/util.py": "",
                      "pkg/inner/__init__.py": "from pkg.inner import mod\n",
                      "pkg/inner/mod.py": "from pkg import util\nfrom .. import util\n" + line})
    assert foreign_imports(tmp_path, "pkg", "pkg.inner", frozenset({"pkg.util"})) == [
        f"pkg/inner/mod.py:{2 + line.count(chr(10))} imports pkg.arm"]


# --- (d) the layers of docs/api.md: no module imports a layer above its own ------------------

def test_no_module_imports_a_layer_above_its_own():
    """``python .ci/layers.py --check``: the layers of docs/api.md (utilities, identification,
    arm model, simulation, comparison, calibration/planning/shaping/studies, command line),
    every module in one, none importing a higher one (the command line and the front door
    excepted), no cycle."""
    script = Path(__file__).resolve().parents[1] / ".ci" / "layers.py"
    run = subprocess.run([sys.executable, str(script), "--check", str(SRC)],
                         capture_output=True, text=True, timeout=60, check=False)
    assert run.returncode == 0, run.stdout + run.stderr


def test_the_layer_check_can_fail(tmp_path):
    """A package whose identification imports the arm model is refused by the same script."""
    _write(tmp_path, {"flexarm/__init__.py": "", "flexarm/identify/__init__.py":
                      "from flexarm.modes import eigenfrequencies\n",
                      "flexarm/modes.py": "def eigenfrequencies():\n    pass\n"})
    script = Path(__file__).resolve().parents[1] / ".ci" / "layers.py"
    run = subprocess.run([sys.executable, str(script), "--check", str(tmp_path)],
                         capture_output=True, text=True, timeout=60, check=False)
    assert run.returncode == 1
    assert "upward import: flexarm.identify imports flexarm.modes" in run.stdout
