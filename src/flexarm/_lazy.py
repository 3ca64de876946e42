"""Deferred imports of the heavy libraries (python-control, pandas, scipy.signal), and the
modules that are also their entry point (:func:`callable_module`).

``control = lazy_module("control")`` at a module's top stands for ``import control``: the
library is imported on the first attribute access (``control.ss``), not when flexarm is
imported, so ``flexarm --help`` and ``flexarm modes`` do not pay for python-control, pandas
or scipy.signal they never use. The proxy never enters :data:`sys.modules`; once loaded it
forwards every attribute to the real module. Type hints name the real module under
``if TYPE_CHECKING:``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from types import ModuleType
from typing import Any

__all__ = ["callable_module", "lazy_module"]


class _LazyModule:
    """Stands for the module ``name`` and imports it on first attribute access."""

    __slots__ = ("_module", "_name")

    def __init__(self, name: str) -> None:
        self._name = name
        self._module: ModuleType | None = None

    def _load(self) -> ModuleType:
        if self._module is None:
            self._module = importlib.import_module(self._name)
        return self._module

    def __getattr__(self, attr: str) -> Any:
        return getattr(self._load(), attr)

    def __repr__(self) -> str:
        state = "loaded" if self._module is not None else "not yet imported"
        return f"<lazy module {self._name!r} ({state})>"


def lazy_module(name: str) -> Any:
    """A stand-in for ``import name`` that imports the module when first used.

    Parameters
    ----------
    name : str
        Absolute module name, e.g. ``"scipy.signal"``.

    Returns
    -------
    object
        A proxy whose attributes are those of the module, imported on first access.
    """
    return _LazyModule(name)


class _CallableModule(ModuleType):
    """A module that, called, calls its entry-point function (``__entry_point__``)."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.__entry_point__(*args, **kwargs)


def callable_module(name: str, entry_point: Callable[..., Any]) -> None:
    """Make the module ``name`` callable as ``entry_point``.

    ``flexarm.identify`` is the identification package and, on the front door, its arrays-in
    function: a package's submodule is an attribute of its parent once imported, so the
    function cannot take the name there; called, the module is the function
    (``flexarm.identify(u, y, sample_rate_hz)`` is ``flexarm.identify.identify(...)``), its
    attributes stay the package's.

    Parameters
    ----------
    name : str
        The module's name (its ``__name__``), already in :data:`sys.modules`.
    entry_point : callable
        What a call of the module calls; its docstring becomes the module's ``__call__``
        help.

    Returns
    -------
    None
    """
    module = sys.modules[name]
    module.__entry_point__ = entry_point
    module.__class__ = _CallableModule
