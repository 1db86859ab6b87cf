"""Shared helpers of the FMU tests: fmpy callbacks that keep the FMU's log."""

from __future__ import annotations

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

FMI_ERROR, FMI_DISCARD = 3, 2


class Logged:
    """fmpy callbacks that keep the FMU's log messages as (status, category, text)."""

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

    def errors(self) -> list[str]:
        """Texts of the messages logged with fmi2Discard or worse."""
        return [m for s, _, m in self.messages if s >= FMI_DISCARD]

    def clear(self) -> None:
        self.messages.clear()
