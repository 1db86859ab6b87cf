"""Shared helpers of the FMU tests: log callbacks (FMI 2.0 and 3.0) that keep the FMU's
messages, external tools that must be there in CI, and FMUs built once per session."""

from __future__ import annotations

import atexit
import copy
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

FMI_ERROR, FMI_DISCARD = 3, 2
ROOT = Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"


class Logged:
    """Callbacks that keep the FMU's log messages as (status, category, text): FMI 2.0
    ``callbacks`` (with fmpy's allocator) and the FMI 3.0 ``log_message``."""

    def __init__(self):
        self.messages: list[tuple[int, str, str]] = []
        cb = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        cb.logger = self._logger
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks = cb

    def _log(self, env, name, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def log_message(self, env, status, category, message):
        """The FMI 3.0 logMessage callback (fmpy wraps it)."""
        self.messages.append((status, category.decode(), message.decode()))

    def errors(self) -> list[str]:
        """Texts of the messages logged with Discard or worse."""
        return [m for s, _, m in self.messages if s >= FMI_DISCARD]

    def clear(self) -> None:
        self.messages.clear()


def require_tool(available: bool, what: str) -> None:
    """Skip without ``what``; fail instead when RODLIFT_REQUIRE_TOOLS=1 (CI sets it), so a
    missing tool cannot turn a test into a silent pass."""
    if available:
        return
    if os.environ.get("RODLIFT_REQUIRE_TOOLS") == "1":
        pytest.fail(f"{what} is required (RODLIFT_REQUIRE_TOOLS=1) but missing")
    pytest.skip(f"{what} not available")


def have(tool: str) -> bool:
    return shutil.which(tool) is not None


def ecos_available() -> tuple[bool, str]:
    """ecospy imports (it needs the system library libtbb12)."""
    try:
        import ecospy  # noqa: F401
    except (ImportError, OSError) as exc:
        return False, f"ecospy ({exc})"
    return True, "ecospy"


def scenario(name: str, **changes: Any) -> dict:
    """A scenario of ``diagrams/`` as a mapping, with top-level keys replaced."""
    data = copy.deepcopy(yaml.safe_load((DIAGRAMS / f"{name}.yaml").read_text()))
    data.update(changes)
    return data


_CACHE: dict[str, Path] = {}
_CACHE_DIR = Path(tempfile.mkdtemp(prefix="rodlift_fmu_tests_"))
atexit.register(shutil.rmtree, _CACHE_DIR, True)


def built_fmu(sc: dict, component: str, fmi_version: int = 2, **options: Any) -> Path:
    """The FMU of ``component`` for the scenario mapping ``sc``, built once per test
    session (the slung controller takes about a minute to compile). Read only: tests
    that modify an FMU work on a copy."""
    from rodlift_fmu.build import export_fmu

    key = json.dumps([sc, component, fmi_version, options], sort_keys=True)
    if key not in _CACHE:
        out = _CACHE_DIR / f"{len(_CACHE)}_{component}_fmi{fmi_version}.fmu"
        _CACHE[key] = export_fmu(sc, out, component, fmi_version=fmi_version, **options)
    return _CACHE[key]
