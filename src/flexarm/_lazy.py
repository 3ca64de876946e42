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
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

__all__ = ["callable_module", "lazy_exports", "lazy_module"]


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

    @property
    def __entry_point__(self) -> Callable[..., Any]:
        return getattr(self, self.__entry_name__)

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.__entry_point__(*args, **kwargs)


def callable_module(name: str, entry_point: str) -> None:
    """Make the module ``name`` callable as its attribute ``entry_point``.

    ``flexarm.identify`` is the identification package and, on the front door, its arrays-in
    function: a package's submodule is an attribute of its parent once imported, so the
    function cannot take the name there; called, the module is the function
    (``flexarm.identify(u, y, sample_rate_hz)`` is ``flexarm.identify.identify(...)``), its
    attributes stay the package's.

    Parameters
    ----------
    name : str
        The module's name (its ``__name__``), already in :data:`sys.modules`.
    entry_point : str
        The name of the module's attribute a call of the module calls, looked up at each call
        (so a package front that imports its names on first use stays light).

    Returns
    -------
    None
    """
    module = sys.modules[name]
    module.__entry_name__ = entry_point
    module.__class__ = _CallableModule


def lazy_exports(package: str, homes: Mapping[str, str]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package front's ``__getattr__`` and ``__dir__`` (PEP 562) for names imported on use.

    Parameters
    ----------
    package : str
        The package's name (``__name__``): the error message names it, and a name once
        imported is kept in its namespace (later look-ups skip ``__getattr__``).
    homes : mapping of str to str
        Public name -> the module that defines it; a name whose home is the package's own
        submodule of that name (``"identify": "flexarm.identify"``) is that module.

    Returns
    -------
    getattr, dir : callable
        Assign them to the package's ``__getattr__`` and ``__dir__``.

    Examples
    --------
    >>> import types
    >>> front = types.ModuleType("front")
    >>> front.__getattr__, front.__dir__ = lazy_exports("front", {"sqrt": "math"})
    >>> front.__getattr__("sqrt")(4.0), "sqrt" in front.__dir__()
    (2.0, True)
    """
    def __getattr__(name: str) -> Any:
        try:
            home = homes[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        module = importlib.import_module(home)
        # a subpackage that is also its entry point (:func:`callable_module`) is the module
        value = module if home == f"{package}.{name}" else getattr(module, name)
        if package in sys.modules:
            setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        namespace = vars(sys.modules[package]) if package in sys.modules else {}
        return sorted({*namespace, *homes})

    return __getattr__, __dir__
