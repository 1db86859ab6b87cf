"""What the fused engine's two loops (with and without flight conditions) share: the
log grid, the scenario's numbers their compiled functions take, and a curve
reference's pieces between its breaks (each one polynomial, (32a), (62a))."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.problems import problem_of
from rodlift_drake.reference import TrajectoryReference

if TYPE_CHECKING:
    from rodlift_drake.scenario import Scenario


#: A curve's break this close to a log time (a fraction of the log period) is taken
#: as that log time: a waypoint's time given to the millisecond, say, and the log
#: grid's k * period, one rounding apart, need no step of 1e-16 s between them.
BREAK_SNAP = 1e-9


def log_times(duration: float, period: float) -> np.ndarray:
    """Multiples of the log period up to the duration, and the duration itself."""
    times = period * np.arange(int(np.floor(duration / period * (1 + 1e-12))) + 1)
    return times if duration - times[-1] <= 1e-9 * duration else np.append(times, duration)


def loop_parameters(sc: Scenario, reference: bool = True) -> list[np.ndarray]:
    """The reference family, gains, believed and true constants, and the robust gains
    and vehicle where the scenario has them, in the fused loops' order; a reference
    outside the paper's family is refused (the loops compile the family's jet).
    Without ``reference``: the same after the reference (a curve's loop takes its
    pieces' polynomials instead, ``curve_pieces``)."""
    family = sc.reference.family_vector()
    if reference and family is None:
        raise ScenarioError(
            "engine fused: the reference must be the paper's family (reference.type paper or "
            f"hover) or piecewise polynomial curves, not a {type(sc.reference).__name__}; use "
            "engine: diagram for it"
        )
    parts = [family] if reference else []
    parts += [sc.gains, sc.controller_params.vector(), sc.plant_params.vector()]
    parts += [sc.robust_gains] if sc.robust.any else []
    parts += [sc.vehicle.vector()] if sc.vehicle is not None else []
    return [np.asarray(v, dtype=float).ravel() for v in parts]


@dataclass(frozen=True)
class Pieces:
    """A curve reference cut at its breaks: the grid the run steps along (the log
    times and the breaks inside the run), which of its times are log times, the grid
    index where each piece ends, and each piece's origin and Taylor coefficients."""

    grid: np.ndarray
    logged: np.ndarray
    ends: np.ndarray
    origins: np.ndarray
    coefficients: np.ndarray


def curve_pieces(sc: Scenario, times: np.ndarray) -> tuple[int, Pieces]:
    """(degree, ``Pieces``) of ``sc``'s curve reference over the log ``times``: its
    breaks inside the run (a break within ``BREAK_SNAP`` of a log period of a log
    time is that log time) and each piece's polynomial from the curves themselves
    (``TrajectoryReference.span_coefficients``). A reference that is not piecewise
    polynomial is refused."""
    ref = sc.reference
    degree = ref.polynomial_degree() if isinstance(ref, TrajectoryReference) else None
    if degree is None:
        raise ScenarioError(
            "engine fused: the reference must be the paper's family (reference.type paper or "
            "hover) or piecewise polynomial curves (waypoints, bspline, samples, a Drake "
            f"PiecewisePolynomial or BsplineTrajectory), not a {type(ref).__name__} of "
            f"{', '.join(type(c).__name__ for c in (ref.position, ref.axis) if c is not None)}"
            if isinstance(ref, TrajectoryReference)
            else f"engine fused: the reference must be the paper's family or piecewise "
            f"polynomial curves, not a {type(ref).__name__}; use engine: diagram for it"
        )
    snap = BREAK_SNAP * sc.log_period
    breaks: set[float] = set()
    for tb in ref.break_times():
        if not 0.0 < tb < times[-1]:
            continue
        j = int(np.argmin(np.abs(times - tb)))
        if abs(times[j] - tb) > snap:
            breaks.add(float(tb))
        elif 0 < j < len(times) - 1:  # on a log time: its piece ends there
            breaks.add(float(times[j]))
    cuts = sorted(breaks)
    grid = np.union1d(times, cuts)
    logged = np.isin(grid, times)
    ends = np.searchsorted(grid, [*cuts, grid[-1]])
    bounds = grid[np.r_[0, ends]]
    prob = problem_of(sc.problem)
    origins, coefficients = ref.span_coefficients(bounds, degree, prob.has_axis_reference)
    return degree, Pieces(grid, logged, ends, origins, coefficients)


__all__ = ["BREAK_SNAP", "Pieces", "curve_pieces", "log_times", "loop_parameters"]
