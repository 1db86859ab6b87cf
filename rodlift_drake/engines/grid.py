"""The log grid of the fused engine's runs (with and without flight conditions)."""

from __future__ import annotations

import numpy as np


def log_times(duration: float, period: float) -> np.ndarray:
    """Multiples of the log period up to the duration, and the duration itself."""
    times = period * np.arange(int(np.floor(duration / period * (1 + 1e-12))) + 1)
    return times if duration - times[-1] <= 1e-9 * duration else np.append(times, duration)


__all__ = ["log_times"]
