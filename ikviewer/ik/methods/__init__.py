"""IK methods, one per module in this package, found and registered here in one place.

A module of this package that defines ``METHOD = MethodInfo(...)`` is a method: adding one is
adding one file. `METHODS` maps names to their `MethodInfo` (sorted by ``order``);
`MethodName` is the enum of those names; `make_method` builds one.
"""

from __future__ import annotations

import importlib
import pkgutil
from enum import Enum

from ikviewer.errors import SolverParamsError
from ikviewer.ik.methods.base import Method, MethodInfo, StackedSystem


def _discover() -> dict[str, MethodInfo]:
    found = []
    for module in pkgutil.iter_modules(__path__):
        info = getattr(importlib.import_module(f"{__name__}.{module.name}"), "METHOD", None)
        if isinstance(info, MethodInfo):
            found.append(info)
    return {info.name: info for info in sorted(found, key=lambda i: i.order)}


METHODS: dict[str, MethodInfo] = _discover()

MethodName = Enum("MethodName", {name.upper(): name for name in METHODS}, type=str)  # type: ignore[misc]
MethodName.__doc__ = "The IK methods, selectable by name (their `MethodInfo.name`)."


def make_method(name: str | Enum) -> Method:
    """A method instance by name (`SolverParamsError` listing the names on an unknown one)."""
    key = name.value if isinstance(name, Enum) else name
    if key not in METHODS:
        raise SolverParamsError(f"unknown solver {name!r}; choose one of {', '.join(METHODS)}")
    return METHODS[key].factory()


__all__ = ["METHODS", "Method", "MethodInfo", "MethodName", "StackedSystem", "make_method"]
