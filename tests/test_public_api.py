"""Meta-test of the public API (issue 9): one vocabulary, typed and documented entry points.

Walks every name in ``flexarm.__all__`` and in each public module's ``__all__`` and fails on
- a result type (a frozen dataclass that a public function returns) without ``to_dataframe``;
- a public function without type hints (every parameter and the return) or without a numpydoc
  ``Examples`` section;
- a retired name anywhere in the API (names, parameter names, dataclass fields, attributes),
  in the CLI's option names, or in the keys of the CLI's JSON and the columns of its CSV.
It also runs every public module's Examples as doctests (ELLIPSIS | NORMALIZE_WHITESPACE).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import doctest
import importlib
import inspect
import io
import json
import re
from pathlib import Path

import pytest

import flexarm

PUBLIC_MODULES = [
    "flexarm.parameters", "flexarm.servo", "flexarm.dynamic_stiffness", "flexarm.modes",
    "flexarm.fem", "flexarm.printed", "flexarm.poles", "flexarm.statespace",
    "flexarm.excitation", "flexarm.simulate", "flexarm.simulate.engine", "flexarm.simulate.daq",
    "flexarm.simulate.budget", "flexarm.simulate.header", "flexarm.simulate.result",
    "flexarm.simulate.experiment", "flexarm.identify.records", "flexarm.identify",
    "flexarm.identify.spectra", "flexarm.identify.peaks", "flexarm.identify.modalfit",
    "flexarm.identify.pipeline", "flexarm.identify.exports", "flexarm.identify.figures",
    "flexarm.identify.shapes", "flexarm.identify.stabilisation", "flexarm.identify.ssi",
    "flexarm.identify.frfinput", "flexarm.identify.campaign", "flexarm.compare.shapes",
    "flexarm.compare.campaign",
    "flexarm.compare", "flexarm.identify.lscf", "flexarm.validation",
    "flexarm.tools", "flexarm.errors", "flexarm.experiments.reproduce",
    "flexarm.identify.records.daq", "flexarm.identify.records.frffile",
    "flexarm.identify.records.log", "flexarm.identify.records.writer",
    "flexarm.identify.records.text", "flexarm.identify.records.header",
    "flexarm.identify.records.units", "flexarm.identify.records.columns",
    "flexarm.identify.records.assemble", "flexarm.identify.impact", "flexarm.plan",
    "flexarm.plan.grid", "flexarm.plan.criterion", "flexarm.plan.runner", "flexarm.plan.figures",
    "flexarm.calibrate",
    "flexarm.calibrate.names", "flexarm.calibrate.model", "flexarm.calibrate.tables",
    "flexarm.calibrate.identifiability", "flexarm.calibrate.fit", "flexarm.calibrate.diagnosis",
    "flexarm.calibrate.result", "flexarm.calibrate.figures", "flexarm.calibrate.parameter_file",
    "flexarm.compare.matching",
    "flexarm.formatting",
    "flexarm.shaping", "flexarm.move",
    "flexarm.sensors", "flexarm.response",
]

#: Names retired by issue 9 (one name per quantity: frequency_hz, sample_rate_hz).
RETIRED = {"freq", "freq_hz", "frequencies_hz", "fs", "fs_hz", "DampedPoles"}
#: Retired by the layout's naming rules (max_damping_ratio; <quantity>_std; resolution_hz;
#: n_averages; guu, gyy, guy; the one FRF type; Experiment; theta2 / theta2_deg).
RETIRED |= {"max_damping", "damping_std", "std_hz", "sigma_hz", "std_damping", "uncertainty_hz",
            "n_segments", "suu", "syy", "suy", "FRFEstimate", "FRFMatrix", "SimulatedLog"}
#: Retired from Python names only: ``elbow_angle_deg`` stays the log header's key (and so a key
#: of the header a command prints), the angle in Python is theta2 [rad] or theta2_deg [deg].
RETIRED_IN_PYTHON = RETIRED | {"elbow_angle_deg"}


def _public_objects():
    """(qualified name, object) for flexarm.__all__ and every public module's __all__."""
    seen = {}
    for name in flexarm.__all__:
        seen.setdefault(id(getattr(flexarm, name)), (f"flexarm.{name}", getattr(flexarm, name)))
    for module_name in PUBLIC_MODULES:
        module = importlib.import_module(module_name)
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            seen.setdefault(id(obj), (f"{module_name}.{name}", obj))
    return list(seen.values())


OBJECTS = _public_objects()
FUNCTIONS = [(n, o) for n, o in OBJECTS if inspect.isfunction(o)]
CLASSES = [(n, o) for n, o in OBJECTS if inspect.isclass(o)]
FROZEN = {o.__name__: (n, o) for n, o in CLASSES
          if dataclasses.is_dataclass(o) and o.__dataclass_params__.frozen}


def _ids(value):
    return value if isinstance(value, str) else ""


#: The API's known gaps at the time of writing, one ``kind name`` per line (issue 9 is open
#: until this file is empty). A listed gap must still be a gap (fixing one fails the test
#: until its line is removed) and an unlisted item must meet the rule: the list can only
#: shrink, and nothing new joins it.
GAPS_FILE = Path(__file__).parent / "data" / "api_gaps.txt"
GAPS = {tuple(line.split(None, 1)) for line in GAPS_FILE.read_text().splitlines()
        if line.strip() and not line.startswith("#")}


def _judge(kind: str, name: str, ok: bool, message: str) -> None:
    if (kind, name) in GAPS:
        assert not ok, f"{kind} {name} now meets the rule: remove its line from {GAPS_FILE.name}"
    else:
        assert ok, message


@pytest.mark.parametrize(("name", "func"), FUNCTIONS, ids=_ids)
def test_public_function_is_fully_typed(name, func):
    sig = inspect.signature(func)
    untyped = [p.name for p in sig.parameters.values() if p.annotation is inspect.Parameter.empty]
    no_return = sig.return_annotation is inspect.Signature.empty
    _judge("typed", name, not untyped and not no_return,
           f"{name}: parameters without type hints: {untyped}; return hint missing: {no_return}")


def _every_public_module():
    """Every module of the package but the command line's and the private ones."""
    import pkgutil

    names = ["flexarm"]
    for info in pkgutil.walk_packages(flexarm.__path__, "flexarm."):
        parts = info.name.split(".")
        if parts[1] != "cli" and not any(part.startswith("_") for part in parts):
            names.append(info.name)
    return names


def _every_public_object():
    """(qualified name, object) for the ``__all__`` of every public module."""
    seen = {}
    for module_name in _every_public_module():
        module = importlib.import_module(module_name)
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            seen.setdefault(id(obj), (f"{module_name}.{name}", obj))
    return list(seen.values())


def _members_without_return_annotation(objects=None):
    """``module.Class.member`` for every public method and property of the public classes,
    and every public function, that has no return annotation."""
    objects = _every_public_object() if objects is None else objects
    missing = set()
    for name, func in objects:
        if inspect.isfunction(func) and \
                inspect.signature(func).return_annotation is inspect.Signature.empty:
            missing.add(name)
    for name, cls in [(n, o) for n, o in objects if inspect.isclass(o)]:
        for attr, member in vars(cls).items():
            if attr.startswith("_"):
                continue
            if isinstance(member, property):
                member = member.fget
            elif isinstance(member, (staticmethod, classmethod)):
                member = member.__func__
            if not inspect.isfunction(member):
                continue
            if inspect.signature(member).return_annotation is inspect.Signature.empty:
                missing.add(f"{name}.{attr}")
    return missing


def test_every_public_function_method_and_property_has_a_return_annotation():
    missing = _members_without_return_annotation()
    assert not missing, f"no return annotation: {sorted(missing)}"


def test_the_annotation_walk_can_fail():
    """The walk sees methods and properties (a class without annotations is caught)."""
    class Bare:
        def method(self):
            return 1

        @property
        def value(self):
            return 2

    def bare():
        return 3

    found = _members_without_return_annotation([("test.Bare", Bare), ("test.bare", bare)])
    assert found == {"test.Bare.method", "test.Bare.value", "test.bare"}
    assert "flexarm.chain" in _every_public_module()     # not only the doctested list


@pytest.mark.parametrize(("name", "func"), FUNCTIONS, ids=_ids)
def test_public_function_has_examples(name, func):
    doc = inspect.getdoc(func) or ""
    found = re.search(r"^Examples\n-{8,}\n(?:[^\n]*\n)*?\s*>>> ", doc, re.M)  # prose may lead
    _judge("examples", name, bool(found),
           f"{name}: no numpydoc Examples section with a runnable '>>>' line")


#: Frozen dataclasses returned by public functions that are not results (no table to give).
NOT_RESULTS = {
    "ArmParameters",  # an input: its table form is the TOML layout (to_dict)
    "FEMatrices",  # the assembled M, K matrices: a matrix pair, not a table
    "Reproduction",  # a bundle of the studies' results, each its own result type
}


def _returned_result_types():
    """Frozen public dataclasses named in the return annotation of a public function."""
    found = {}
    for name, func in FUNCTIONS:
        annotation = inspect.signature(func).return_annotation
        text = annotation if isinstance(annotation, str) else getattr(
            annotation, "__name__", str(annotation))
        for word in re.findall(r"\w+", str(text)):
            if word in FROZEN and word not in NOT_RESULTS:
                found.setdefault(FROZEN[word][0], (FROZEN[word][1], name))
    return sorted(found.items())


@pytest.mark.parametrize(("name", "entry"), _returned_result_types(), ids=_ids)
def test_result_type_has_to_dataframe(name, entry):
    cls, returned_by = entry
    _judge("to_dataframe", name, callable(getattr(cls, "to_dataframe", None)),
           f"{name} (returned by {returned_by}) has no to_dataframe()")


def test_the_result_type_walk_finds_the_known_results():
    """Guard: the walk sees the results issue 9 names, so an empty list cannot pass silently."""
    names = {n.rsplit(".", 1)[1] for n, _ in _returned_result_types()}
    assert {"Eigenfrequencies", "SystemModes", "Poles"} <= names, names


def _api_names():
    """(where, name) for every public name, parameter, dataclass field and class attribute."""
    for name, _ in OBJECTS:
        yield name, name.rsplit(".", 1)[1]
    for name, func in FUNCTIONS:
        for param in inspect.signature(func).parameters:
            yield f"{name}({param})", param
    for name, cls in CLASSES:
        if dataclasses.is_dataclass(cls):
            for f in dataclasses.fields(cls):
                yield f"{name}.{f.name}", f.name
        for attr in vars(cls):
            if not attr.startswith("_"):
                yield f"{name}.{attr}", attr
                member = vars(cls)[attr]
                if inspect.isfunction(member):
                    for param in inspect.signature(member).parameters:
                        yield f"{name}.{attr}({param})", param


def test_no_retired_name_in_the_api():
    hits = sorted({where for where, word in _api_names() if word in RETIRED_IN_PYTHON})
    assert not hits, f"retired names in the API: {hits}"


def test_no_retired_module_attribute():
    hits = [f"{m}.{name}" for m in PUBLIC_MODULES for name in RETIRED_IN_PYTHON
            if hasattr(importlib.import_module(m), name)]
    assert not hits, f"retired names still defined: {hits}"


def test_fe_modes_has_no_shapes():
    from flexarm.fem import FEModes

    names = {f.name for f in dataclasses.fields(FEModes)} | set(dir(FEModes))
    assert "shapes" not in names, "FEModes.shapes is retired: use dof_vectors (n_modes, n_dofs)"


# --- the CLI's edge: option names, JSON keys, CSV columns -----------------------------------

def _run_cli(argv):
    from flexarm.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    assert status == 0, f"flexarm {' '.join(argv)}: exit {status}: {err.getvalue()}"
    return out.getvalue()


def _keys(payload):
    if isinstance(payload, dict):
        for key, value in payload.items():
            yield str(key)
            yield from _keys(value)
    elif isinstance(payload, list):
        for value in payload:
            yield from _keys(value)


def _retired_in(words):
    return sorted({w for w in words if w in RETIRED or w.split(".")[0] in RETIRED})


@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("log") / "log.csv"
    simulate = ["simulate", "--theta2", "30", "--duration", "60", "--seed", "1",
                "--out", str(path)]
    _run_cli(simulate)
    return path


JSON_COMMANDS = {
    "modes": ["modes", "--theta2", "0,30", "--format", "json"],
    "modes-kp": ["modes", "--theta2", "30", "--kp", "8.7", "--format", "json"],
    "modes-fem": ["modes", "--theta2", "30", "--method", "fem", "--n-elements", "8",
                  "--format", "json"],
    "model": ["model", "--theta2", "30", "--format", "json"],
    "shape": ["shape", "--theta2", "30", "--format", "json"],
    "simulate": None,  # needs an output path: built in the test
    "identify": None,  # needs a log: built in the test
}


@pytest.mark.parametrize("command", JSON_COMMANDS)
def test_no_retired_key_in_cli_json(command, small_log, tmp_path):
    argv = JSON_COMMANDS[command]
    if command == "simulate":
        argv = ["simulate", "--theta2", "30", "--duration", "10", "--seed", "2",
                "--out", str(tmp_path / "s.csv"), "--format", "json"]
    elif command == "identify":
        argv = ["identify", str(small_log), "--theta2", "30", "--kp", "8.7",
                "--format", "json"]
    payload = json.loads(_run_cli(argv))
    assert not _retired_in(_keys(payload)), f"flexarm {command} JSON keys"


def test_no_retired_column_in_cli_csv(small_log, tmp_path):
    columns = next(csv.reader(io.StringIO(
        _run_cli(["modes", "--theta2", "0,30", "--format", "csv"]))))
    _run_cli(["identify", str(small_log), "--csv", str(tmp_path / "fit.csv")])
    with open(tmp_path / "fit.csv", newline="", encoding="utf-8") as handle:
        columns += next(csv.reader(handle))
    with open(small_log, newline="", encoding="utf-8") as handle:
        columns += next(row for row in csv.reader(handle) if row and not row[0].startswith("#"))
    assert not _retired_in(columns), f"CSV columns: {columns}"


def test_no_retired_cli_option():
    from flexarm.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.choices and "modes" in a.choices)
    hits = []
    for command, subparser in sub.choices.items():
        for action in subparser._actions:
            words = [action.dest, *(s.lstrip("-").replace("-", "_") for s in action.option_strings)]
            hits += [f"{command} {w}" for w in _retired_in(words)]
    assert not hits, f"retired CLI options: {hits}"


# --- Examples run as doctests ------------------------------------------------------------

@pytest.mark.parametrize("module_name", ["flexarm", *PUBLIC_MODULES])
def test_examples_run_as_doctests(module_name):
    module = importlib.import_module(module_name)
    flags = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    result = doctest.testmod(module, optionflags=flags, report=True, verbose=False)
    assert result.failed == 0, f"{module_name}: {result.failed} of {result.attempted} failed"


def test_the_package_is_marked_typed_and_ships_the_marker():
    """PEP 561: ``py.typed`` beside the package, and in the package data of pyproject.toml
    so that a wheel carries it (checked with ``pip wheel . --no-deps``: flexarm/py.typed)."""
    import tomllib

    assert (Path(flexarm.__file__).parent / "py.typed").is_file()
    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    data = tomllib.loads(pyproject.read_text(encoding="utf-8"))
    assert "py.typed" in data["tool"]["setuptools"]["package-data"]["flexarm"]
