"""The sampled-data controller's timing: a rate and a delay (a scenario's ``control``).

Not part of the paper, whose controller (20), (37), (66) acts in continuous time. A
flight computer computes the command at the sample times t_k = k h (h = 1 / rate_hz)
from the state measured at t_k, and the command reaches the actuators d = delay_s
later, held until the next one arrives (zero-order hold):

    u(t) = u_k    for t in [t_k + d, t_{k+1} + d),    u_k = the law at (x(t_k), t_k, xi_k).

The delay is d = n h + r with n = floor(d / h) whole periods and a remainder
0 <= r < h: the commands wait in a ring buffer of n + 1 samples, and the held output
switches at the times t_k + d, which are the sample times shifted by r (a delay that
is not a multiple of the period is honoured exactly, not rounded to one). Before
the first command arrives (t < d) the actuators hold u_0, the command at the initial
state, as if the computer had flown the vehicle there before t = 0.

Also the timing the held noise and turbulence samples share (``held_sample_index``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Holds of the command between samples (``first``: the research option, see docs).
HOLDS = ("zero", "first")


@dataclass(frozen=True)
class SampledControl:
    """A scenario's control section: the rate (Hz, > 0) and the delay (s, >= 0);
    ``hold``: ``zero`` (the command held) or ``first`` (extrapolated from the last two
    commands, the first-order hold); ``predict``: the command computed at the state
    the controller's model predicts for the middle of the interval the command will
    be held over, t_k + d + h/2, from the commands already sent (docs: guides/conditions,
    "Sampled control")."""

    rate_hz: float
    delay_s: float = 0.0
    hold: str = "zero"
    predict: bool = False
    # for the studies of which part is sensitive (not scenario keys): the plant
    # input's components computed continuously (ideal vehicle only), and xi
    # integrated continuously on the measured state instead of by forward Euler
    continuous_inputs: tuple[int, ...] = ()
    continuous_xi: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0.0):
            raise ValueError(f"control.rate_hz must be a positive number, got {self.rate_hz}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0.0):
            raise ValueError(f"control.delay_s must be at least 0, got {self.delay_s}")
        if self.hold not in HOLDS:
            raise ValueError(f"control.hold must be one of {list(HOLDS)}, got {self.hold!r}")

    @property
    def period(self) -> float:
        """h = 1 / rate_hz."""
        return 1.0 / self.rate_hz

    def split_delay(self) -> tuple[int, float]:
        """(n, r): d = n h + r, 0 <= r < h (a remainder within 1e-9 h of 0 or h
        counts as a whole period, so 2 ms at 500 Hz is one period, not 0.999...)."""
        h = self.period
        q = self.delay_s / h
        n = math.floor(q + 1e-9)
        r = self.delay_s - n * h
        if r < 1e-9 * h:
            r = 0.0
        return n, r


def held_sample_index(t: np.ndarray | float, rate_hz: float) -> np.ndarray:
    """The index of the sample in force at the times t, for samples held at rate_hz:
    sample k on (k, k + 1] / rate_hz and sample 0 on [0, 1 / rate_hz] (at a sample
    time, the one the step that ends there used, as the Diagram's loggers see it;
    1e-9 of a period absorbs the rounding of the times)."""
    k = np.ceil(np.asarray(t, dtype=float) * rate_hz - 1e-9).astype(np.int64) - 1
    return np.maximum(k, 0)


__all__ = ["HOLDS", "SampledControl", "held_sample_index"]
