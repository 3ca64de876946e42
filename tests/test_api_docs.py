"""Meta-test: every public function documents every parameter it takes (numpydoc names)."""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

MODULES = ["parameters", "servo", "dynamic_stiffness", "modes", "fem", "printed", "statespace",
           "excitation", "simulate", "identify.records", "identify", "identify.exports",
           "identify.figures", "identify.campaign", "compare", "compare.campaign", "tools",
           "calibrate", "identify.lscf", "identify.impact",
           "identify.shapes", "identify.stabilisation", "identify.ssi", "compare.shapes",
           "plan", "plan.figures", "poles", "validation",
           "shaping", "move",
           "sensors", "response"]


def _public_callables():
    for name in MODULES:
        module = importlib.import_module(f"flexarm.{name}")
        for attr in getattr(module, "__all__", []):
            obj = getattr(module, attr)
            if inspect.isfunction(obj):
                yield f"{name}.{attr}", obj


@pytest.mark.parametrize(("name", "func"), list(_public_callables()),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_every_parameter_is_documented(name, func):
    doc = inspect.getdoc(func) or ""
    assert doc, f"{name} has no docstring"
    missing = []
    for param in inspect.signature(func).parameters.values():
        if param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD):
            continue
        # numpydoc: "name : type" or grouped "a, b : type"; short helpers may name it in prose
        if not re.search(rf"(^|[\s,(`]){re.escape(param.name)}([\s,:`)]|$)", doc, re.M):
            missing.append(param.name)
    assert not missing, f"{name}: parameters not documented: {missing}"
