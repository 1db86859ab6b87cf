"""What the fused engine's two loops (with and without flight conditions) share: the
log grid and the scenario's numbers their compiled functions take."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rodlift_drake.errors import ScenarioError

if TYPE_CHECKING:
    from rodlift_drake.scenario import Scenario


def log_times(duration: float, period: float) -> np.ndarray:
    """Multiples of the log period up to the duration, and the duration itself."""
    times = period * np.arange(int(np.floor(duration / period * (1 + 1e-12))) + 1)
    return times if duration - times[-1] <= 1e-9 * duration else np.append(times, duration)


def loop_parameters(sc: Scenario, reference: bool = True) -> list[np.ndarray]:
    """The reference family, gains, believed and true constants, and the robust gains
    and vehicle where the scenario has them, in the fused loops' order; a reference
    outside the paper's family is refused (the loops compile the family's jet).
    Without ``reference``: the same after the reference (a curve's loop takes its
    pieces' polynomials instead, ``rodlift_drake.engines.fused.curve_pieces``)."""
    family = sc.reference.family_vector()
    if reference and family is None:
        raise ScenarioError(
            "engine fused: under flight conditions (control, sensors, wind) the reference "
            "must be the paper's family (reference.type paper or hover), not a "
            f"{type(sc.reference).__name__}; use engine: diagram for it, or fly the curve "
            "on engine fused without control, sensors and wind"
        )
    parts = [family] if reference else []
    parts += [sc.gains, sc.controller_params.vector(), sc.plant_params.vector()]
    parts += [sc.robust_gains] if sc.robust.any else []
    parts += [sc.vehicle.vector()] if sc.vehicle is not None else []
    return [np.asarray(v, dtype=float).ravel() for v in parts]


__all__ = ["log_times", "loop_parameters"]
