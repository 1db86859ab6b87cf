"""The project's error types and the exit codes of the ``rodlift`` command.

Every error a user can cause or fix derives from ``RodliftError``; its message
names the key, parameter, time or condition at fault, and ``exit_code`` is what
the command-line tool returns for it. Anything else that escapes is a bug in
rodlift ("internal error", exit code 1). The data errors also derive from
``ValueError`` so that ``except ValueError`` in user code keeps working.

=========  ================================================================
exit code  meaning
=========  ================================================================
0          success
1          internal error (a bug: please report it; ``--debug`` shows why)
2          invalid input: scenario, parameters, reference, paths, options
3          the run was stopped by a guard; partial results were kept
4          a tool rodlift needs failed or is missing (C compiler, Graphviz)
130        interrupted (Ctrl-C)
=========  ================================================================
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_INVALID = 2
EXIT_ABORTED = 3
EXIT_TOOL = 4
EXIT_INTERRUPTED = 130


class RodliftError(Exception):
    """Base of every error a user can fix; the message says what and where."""

    exit_code = EXIT_INVALID


class InvalidInput(RodliftError, ValueError):
    """An argument of the wrong kind, size or value (the message names it)."""


class ParameterError(InvalidInput):
    """A non-physical, non-finite or mistyped physical constant or gain."""


class ScenarioError(InvalidInput):
    """A scenario that cannot run; the message names the key and the problem."""


class TrajectoryError(InvalidInput):
    """A reference trajectory that is not smooth enough or infeasible ((32), (62)),
    with the first violating time."""


class StateError(InvalidInput):
    """A state outside the plant's state space (not orthonormal, joint constraint
    violated, non-finite) or outside the controller's domain (problem 2: r^T n <= 0)."""


class OutputPathError(InvalidInput):
    """An output path rodlift must not or cannot write (an existing file where a
    folder is asked, a folder holding files rodlift did not write, no permission)."""


class ToolError(RodliftError):
    """A tool rodlift needs failed or is missing (C compiler, Graphviz ``dot``)."""

    exit_code = EXIT_TOOL


class SimulationAborted(RodliftError):
    """A guard stopped the run. ``result`` holds the logs up to the stop (its summary
    says ``aborted`` with the reason); the output set, if asked for, was written."""

    exit_code = EXIT_ABORTED

    def __init__(self, message: str, result: object = None):
        super().__init__(message)
        self.result = result


__all__ = [
    "EXIT_ABORTED",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_INVALID",
    "EXIT_OK",
    "EXIT_TOOL",
    "InvalidInput",
    "OutputPathError",
    "ParameterError",
    "RodliftError",
    "ScenarioError",
    "SimulationAborted",
    "StateError",
    "ToolError",
    "TrajectoryError",
]
