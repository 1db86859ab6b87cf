"""Planning: ``rodlift plan TASK.yaml --out DIR`` finds a reference of the flat
outputs that carries the rod through axis-aligned obstacles within the vehicle's
limits (``task`` the task file, ``clearance`` the distances, ``planner`` the
optimisation, ``cli`` the command). Submodules load on first use."""

from __future__ import annotations

import importlib
from typing import Any

_SUBMODULES = ("cli", "clearance", "planner", "task")


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = list(_SUBMODULES)
