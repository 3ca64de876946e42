"""The package's layers as its imports draw them: files, lines, and which layer imports which.

    python .ci/layers.py [SRC_DIR]          # a Markdown table (docs/api.md holds its output)
    python .ci/layers.py --check [SRC_DIR]  # exit 1 on an upward import or an import cycle

Every import counts, at module level or inside a function, except those under
``if TYPE_CHECKING:`` (they are never run). A module's layer is the first rule of ``LAYERS``
whose prefix names it.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

#: (layer name, module prefixes), bottom first. A module may import its own layer or below.
LAYERS = [
    ("utilities", ("errors", "validation", "formatting", "tools", "_lazy", "_version", "poles")),
    ("identification", ("identify",)),
    ("arm model", ("paper", "parameters", "servo", "dynamic_stiffness", "modes", "chain",
                   "fem", "printed", "statespace", "response", "sensors")),
    ("simulation", ("simulate", "excitation")),
    ("comparison", ("compare",)),
    ("calibration, planning, shaping, studies", ("calibrate", "plan", "shaping", "move",
                                                  "experiments")),
    ("command line", ("cli", "__main__")),
    ("front door", ("__init__",)),
]


def modules(src: Path) -> dict[str, Path]:
    """Dotted module name (without ``flexarm.``) -> file, for every module of the package."""
    root = src / "flexarm"
    found = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def layer_of(name: str) -> int:
    for index, (_, prefixes) in enumerate(LAYERS):
        if any(name == p or name.startswith(p + ".") or name.startswith(p + "_")
               for p in prefixes):
            return index
    raise SystemExit(f"layers.py: module flexarm.{name} is in no layer; add it to LAYERS")


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports(path: Path, name: str, known: set[str]) -> set[str]:
    """The package modules that ``name`` (file ``path``) imports when it runs."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()

    def resolve(dotted: str) -> str | None:
        while dotted and dotted not in known:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child):
                for other in child.orelse:
                    visit(other)
                continue
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.startswith("flexarm."):
                        target = resolve(alias.name.removeprefix("flexarm."))
                        if target:
                            out.add(target)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".") if package else []
                    base = base[:len(base) - child.level + 1]
                    stem = ".".join([*base, child.module] if child.module else base)
                elif child.module and (child.module == "flexarm"
                                       or child.module.startswith("flexarm.")):
                    stem = child.module.removeprefix("flexarm").removeprefix(".")
                else:
                    stem = None
                if stem is not None:
                    for alias in child.names:
                        target = resolve(f"{stem}.{alias.name}".strip("."))
                        if target is None:  # a name defined in the module itself
                            target = resolve(stem) if stem else "__init__"
                        if target:
                            out.add(target)
            visit(child)

    visit(tree)
    out.discard(name)
    return out


def graph(src: Path) -> tuple[dict[str, Path], dict[str, set[str]]]:
    found = modules(src)
    known = set(found) | {""}
    edges = {name: {t for t in imports(path, name, known) if t} for name, path in found.items()}
    return found, edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    sys.setrecursionlimit(10_000)
    for v in sorted(edges):
        if v not in index:
            strong(v)
    return out


def upward(edges: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Imports from a module to one of a higher layer (the front door is exempt: it names
    everything, lazily)."""
    return sorted((a, b) for a, targets in edges.items() for b in targets
                  if layer_of(b) > layer_of(a) and not a.startswith("cli"))


def table(src: Path) -> str:
    found, edges = graph(src)
    rows: dict[int, list[str]] = defaultdict(list)
    lines: dict[int, int] = defaultdict(int)
    below: dict[int, set[int]] = defaultdict(set)
    for name, path in found.items():
        layer = layer_of(name)
        rows[layer].append(name)
        lines[layer] += len(path.read_text(encoding="utf-8").splitlines())
        below[layer] |= {layer_of(t) for t in edges[name]} - {layer}
    out = ["| layer | files | lines | imports from layers | modules |", "|---|---|---|---|---|"]
    for layer in sorted(rows):
        names = ", ".join(sorted(rows[layer]))
        uses = ", ".join(str(i + 1) for i in sorted(below[layer])) or "-"
        out.append(f"| {layer + 1}. {LAYERS[layer][0]} | {len(rows[layer])} | {lines[layer]} "
                   f"| {uses} | {names} |")
    return "\n".join(out)


def main(argv: list[str]) -> int:
    check = "--check" in argv
    rest = [a for a in argv if a != "--check"]
    src = Path(rest[0]) if rest else Path(__file__).resolve().parents[1] / "src"
    if not check:
        print(table(src))
        return 0
    _, edges = graph(src)
    problems = [f"cycle: {' -> '.join(c)}" for c in cycles(edges)]
    problems += [f"upward import: flexarm.{a} imports flexarm.{b}" for a, b in upward(edges)]
    print("\n".join(problems) or "layers: no cycle, no upward import")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
