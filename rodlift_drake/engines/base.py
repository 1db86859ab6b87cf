"""What every engine shares: the raw run it returns and its progress line."""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rodlift_drake.scenario import Scenario


@dataclass
class RawRun:
    """What an engine returns: samples up to the end or the stop."""

    times: np.ndarray  # (N,)
    x: np.ndarray  # (36, N)
    wall_s: float  # the integration alone
    stats: dict[str, Any] = field(default_factory=dict)
    aborted: str | None = None
    xi: np.ndarray | None = None  # (n_xi, N): the controller's state, if it has one
    motors: np.ndarray | None = None  # (4, N): a lagged vehicle's rotor thrusts
    # a sampled controller's commands in force at the samples (name -> (rows, N)):
    # u, and with a vehicle rotor_command, tau_m (problem 1), saturated
    held: dict[str, np.ndarray] | None = None


class Progress:
    """``simulating NAME: t = ... / T s (..%), ETA ..`` on stderr, at most 20 times."""

    def __init__(self, scenario: Scenario, enabled: bool, clock: Callable[[], float]):
        self.scenario, self.enabled, self.clock = scenario, enabled, clock
        self.next_report = 0.0
        self._tty = sys.stderr.isatty()

    def __call__(self, t: float) -> None:
        if not self.enabled or t < self.next_report:
            return
        duration = self.scenario.duration
        frac = t / duration
        elapsed = self.clock()
        eta = f", ETA {elapsed * (1 - frac) / frac:5.1f} s" if frac > 0.02 else ""
        print(
            f"  simulating {self.scenario.name}: t = {t:7.3f} / {duration:g} s "
            f"({100 * frac:5.1f} %){eta}",
            end="\r" if self._tty else "\n",
            file=sys.stderr,
            flush=True,
        )
        self.next_report += duration / 20

    def done(self) -> None:
        if self.enabled and self._tty:
            print(file=sys.stderr)
