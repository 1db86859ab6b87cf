"""Shared test configuration.

``require_tool(name)``: a test that needs an external program skips without it,
unless ``RODLIFT_REQUIRE_TOOLS=1`` (set by CI), where a missing tool fails the test:
CI must never pass by skipping."""

from __future__ import annotations

import os
import shutil

import pytest


def require_tool(name: str, why: str = "") -> str:
    """The path of the program ``name``, or skip (fail under RODLIFT_REQUIRE_TOOLS=1)."""
    path = shutil.which(name)
    if path is None:
        message = f"{name} not found on PATH" + (f" ({why})" if why else "")
        if os.environ.get("RODLIFT_REQUIRE_TOOLS") == "1":
            pytest.fail(f"{message}; RODLIFT_REQUIRE_TOOLS=1 requires it")
        pytest.skip(message)
    return path


@pytest.fixture(autouse=True)
def _fresh_function_caches_under_mutation():
    """Under mutation testing, every test builds the model functions anew.

    The model's CasADi functions are memoised per process; mutmut forks each mutant's
    run from a process that already built them from the unmutated code, so without this
    a mutant would be tested against the original formulas."""
    if os.environ.get("MUTANT_UNDER_TEST"):
        import sys

        for name, module in list(sys.modules.items()):
            if not name.startswith("rodlift_drake"):
                continue
            for value in list(vars(module).values()):
                clear = getattr(value, "cache_clear", None)
                if callable(clear):
                    clear()
    yield
