"""Reference trajectories p*(t), r*(t) as the controller consumes them: jets.

- ``PaperReference``: the paper's family (Sec. 7), every number a parameter;
  exact derivatives of any order from ``rodlift_drake.model.references``.
- ``HoverReference``: fixed p*, fixed r* (the same family at rest).
- ``TrajectoryReference``: user trajectories, Drake ``Trajectory`` objects
  (``PiecewisePolynomial``, ``BsplineTrajectory``, ...) or any object with
  ``jet(t, order) -> (order+1, 3) array``; a non-unit axis trajectory d(t) is
  used as d/|d| with its exact jet.

``check_reference`` rejects, before a run, a reference that is not smooth
enough (C^4 for problem 1, C^6 for problem 2, (32a), (62a)) or infeasible
((32b); (62b), (62c)), naming the first violating time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from rodlift_drake.errors import TrajectoryError
from rodlift_drake.model.functions import (
    feasibility_function,
    feasibility_of_time_function,
    mapped_numeric,
    reference_jet_function,
)
from rodlift_drake.model.native import NumericFunction
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.references import REFERENCE_SIZE, family_jet_function, unit_jet

#: The largest grid ``check_reference`` evaluates (memory: ~100 numbers a sample).
MAX_CHECK_SAMPLES = 10_000_000
#: Where in a piece (fractions of its length) ``span_coefficients`` checks the
#: piece's polynomial against the curve, and the relative gap it allows.
CHECK_FRACTIONS = (0.05, 0.3, 0.7, 0.95)
MAX_RECONSTRUCTION_ERROR = 1e-7
#: The printed r* = (2/sqrt 7)(-sin, cos, cos(pi/6)) is this tilt from vertical.
PAPER_TILT_DEG = math.degrees(math.acos(math.sqrt(3.0 / 7.0)))


class Reference:
    """Base: ``jets(t, order)`` -> (p* jet (order+1, 3), r* jet (order+1, 3) or None)."""

    start_time = 0.0
    end_time = math.inf

    def jets(self, t: float, order: int) -> tuple[np.ndarray, np.ndarray | None]:
        raise NotImplementedError

    def jet_vector(self, problem: str, t: float) -> np.ndarray:
        """The controller's jet input for ``problem`` at time t."""
        prob = problem_of(problem)
        p_jet, r_jet = self.jets(t, prob.jet_order)
        if not prob.has_axis_reference:
            return p_jet.reshape(-1)
        if r_jet is None:
            raise TrajectoryError(
                "problem 'manipulator' needs an axis reference r*(t); this one has none"
            )
        return np.concatenate([p_jet.reshape(-1), r_jet.reshape(-1)])

    def jet_rate_vector(self, problem: str, t: float) -> np.ndarray:
        """The time derivative of ``jet_vector`` at t (one derivative more of each flat
        output), in the same layout."""
        prob = problem_of(problem)
        p_jet, r_jet = self.jets(t, prob.jet_order + 1)
        parts = [p_jet[1:]] + ([r_jet[1:]] if prob.has_axis_reference else [])
        return np.concatenate([np.asarray(p).reshape(-1) for p in parts])

    def jet_rate_matrix(self, problem: str, times: np.ndarray) -> np.ndarray:
        """``jet_rate_vector`` at many times, one column each."""
        return np.array([self.jet_rate_vector(problem, float(t)) for t in times]).T.reshape(
            -1, len(times)
        )

    def jet_matrix(self, problem: str, times: np.ndarray) -> np.ndarray:
        """The jets at many times, one column each (n_jet, len(times))."""
        return np.array([self.jet_vector(problem, float(t)) for t in times]).T.reshape(
            -1, len(times)
        )

    def family_vector(self) -> np.ndarray | None:
        """Parameters of the analytic family (FMU, code generation), if it is one."""
        return None

    def time_scale(self) -> float:
        """The shortest time over which the reference changes shape (a period, a
        segment), which a sampling of it must resolve; ``inf`` if unknown or constant."""
        return math.inf

    def describe(self) -> dict[str, Any]:
        return {"type": type(self).__name__}


class FamilyReference(Reference):
    """A member of the paper's analytic family, given by its parameter vector."""

    def __init__(self, vector: Sequence[float], description: dict[str, Any]):
        vec = np.asarray(vector, dtype=float).reshape(-1)
        if vec.size != REFERENCE_SIZE or not np.all(np.isfinite(vec)):
            raise TrajectoryError(f"reference parameters must be {REFERENCE_SIZE} finite numbers")
        self._vector = vec
        self._description = description
        self._jet_functions: dict[int, NumericFunction] = {}

    def jets(self, t: float, order: int) -> tuple[np.ndarray, np.ndarray]:
        if order not in self._jet_functions:
            self._jet_functions[order] = NumericFunction(family_jet_function(order))
        p, r = self._jet_functions[order](t, self._vector)
        return p.reshape(order + 1, 3), r.reshape(order + 1, 3)

    def jet_rate_matrix(self, problem: str, times: np.ndarray) -> np.ndarray:
        times = np.asarray(times, dtype=float).reshape(1, -1)
        order = problem_of(problem).jet_order + 1
        fn = mapped_numeric(reference_jet_function(problem, order), times.shape[1])
        jets = fn(times, self._vector)[0].reshape(-1, times.shape[1])
        n = 3 * (order + 1)  # each flat output's block: drop its value, keep the rates
        return np.vstack([jets[b + 3 : b + n] for b in range(0, jets.shape[0], n)])

    def jet_matrix(self, problem: str, times: np.ndarray) -> np.ndarray:
        times = np.asarray(times, dtype=float).reshape(1, -1)
        jets = mapped_numeric(reference_jet_function(problem), times.shape[1])(times, self._vector)
        return jets[0].reshape(-1, times.shape[1])

    def family_vector(self) -> np.ndarray:
        return self._vector.copy()

    def time_scale(self) -> float:
        omegas = [w for w in np.abs(self._vector[5:7]) if w > 0]
        return 2.0 * math.pi / max(omegas) if omegas else math.inf

    def describe(self) -> dict[str, Any]:
        return dict(self._description)


def _frequency(period: float, name: str) -> float:
    if not (period > 0):
        raise TrajectoryError(
            f"reference.{name} must be > 0 (use .inf for no motion), got {period!r}"
        )
    return 0.0 if math.isinf(period) else 2.0 * math.pi / period


class PaperReference(FamilyReference):
    """p*(t) = (c_x + R cos th, c_y + R sin th, z0 + A cos(2 pi t/Tz)), th = 2 pi t/T + phi;
    r*(t) = (-sin a sin th, sin a cos th, cos a), a = tilt (Sec. 7, printed formula:
    R = 2, z0 = 0.2, A = 0.2, T = 8, Tz = 4, a = 49.1066 deg)."""

    def __init__(
        self,
        radius: float = 2.0,
        height: float = 0.2,
        z_amplitude: float = 0.2,
        period: float = 8.0,
        z_period: float = 4.0,
        tilt_deg: float = PAPER_TILT_DEG,
        phase_deg: float = 0.0,
        center_xy: Sequence[float] = (0.0, 0.0),
    ):
        desc = {
            "type": "paper",
            "radius": radius,
            "height": height,
            "z_amplitude": z_amplitude,
            "period": period,
            "z_period": z_period,
            "tilt_deg": tilt_deg,
            "phase_deg": phase_deg,
            "center_xy": list(center_xy),
        }
        for name in ("radius", "height", "z_amplitude", "tilt_deg", "phase_deg"):
            if not math.isfinite(float(desc[name])):
                raise TrajectoryError(f"reference.{name} must be finite, got {desc[name]!r}")
        if radius < 0 or z_amplitude < 0:
            raise TrajectoryError("reference.radius and reference.z_amplitude must be >= 0")
        vec = [
            center_xy[0],
            center_xy[1],
            height,
            radius,
            z_amplitude,
            _frequency(period, "period"),
            _frequency(z_period, "z_period"),
            math.radians(tilt_deg),
            math.radians(phase_deg),
        ]
        super().__init__(vec, desc)


class HoverReference(FamilyReference):
    """Fixed p* and fixed unit r* (hover)."""

    def __init__(
        self, position: Sequence[float] = (0.0, 0.0, 0.0), axis: Sequence[float] = (0.0, 0.0, 1.0)
    ):
        pos = np.asarray(position, dtype=float).reshape(-1)
        ax = np.asarray(axis, dtype=float).reshape(-1)
        if pos.size != 3 or ax.size != 3 or not np.all(np.isfinite(np.r_[pos, ax])):
            raise TrajectoryError(
                "hover reference: position and axis must be 3 finite numbers each"
            )
        if np.linalg.norm(ax) < 1e-9:
            raise TrajectoryError("hover reference: axis must be a non-zero vector")
        ax = ax / np.linalg.norm(ax)
        tilt = math.acos(max(-1.0, min(1.0, ax[2])))
        phase = math.atan2(-ax[0], ax[1]) if np.hypot(ax[0], ax[1]) > 0 else 0.0
        vec = [pos[0], pos[1], pos[2], 0.0, 0.0, 0.0, 0.0, tilt, phase]
        super().__init__(vec, {"type": "hover", "position": pos.tolist(), "axis": ax.tolist()})


class TrajectoryReference(Reference):
    """User trajectories: ``position`` p*(t) and, for problem 1, ``axis`` r*(t)
    (normalised; its jet is that of d/|d|). Each is a Drake ``Trajectory`` or an
    object with ``jet(t, order)``."""

    def __init__(self, position: Any, axis: Any | None = None):
        self.position = position
        self.axis = axis
        starts, ends = [], []
        for traj in (position, axis):
            if traj is not None and hasattr(traj, "start_time"):
                starts.append(float(traj.start_time()))
                ends.append(float(traj.end_time()))
        self.start_time = max(starts, default=-math.inf)
        self.end_time = min(ends, default=math.inf)
        self._normalise: dict[int, ca.Function] = {}
        self._unit_maps: dict[tuple[int, int], ca.Function] = {}

    @staticmethod
    def _jet_of(traj: Any, t: float, order: int) -> np.ndarray:
        if hasattr(traj, "jet"):
            jet = np.asarray(traj.jet(t, order), dtype=float)
        else:
            jet = np.array(
                [
                    np.asarray(traj.EvalDerivative(t, k)).reshape(-1)
                    if k
                    else np.asarray(traj.value(t)).reshape(-1)
                    for k in range(order + 1)
                ]
            )
        if jet.shape != (order + 1, 3):
            raise TrajectoryError(
                f"trajectory jet must have shape ({order + 1}, 3), got {jet.shape}"
            )
        return jet

    def jets(self, t: float, order: int) -> tuple[np.ndarray, np.ndarray | None]:
        p_jet = self._jet_of(self.position, t, order)
        if self.axis is None:
            return p_jet, None
        d_jet = self._jet_of(self.axis, t, order)
        if np.linalg.norm(d_jet[0]) < 1e-9:
            raise TrajectoryError(f"axis reference r*(t) vanishes at t = {t:.6g} s")
        if order not in self._normalise:
            sym = ca.SX.sym("d", 3 * (order + 1))
            self._normalise[order] = ca.Function("unit_jet", [sym], [unit_jet(sym, order)])
        r_jet = np.asarray(self._normalise[order](d_jet.reshape(-1))).reshape(order + 1, 3)
        return p_jet, r_jet

    def jet_matrix(self, problem: str, times: np.ndarray) -> np.ndarray:
        """The jets at many times, one column each; curves with a batched
        ``jets(times, order)`` (waypoint and B-spline curves) are evaluated together
        and the axis normalised by one mapped call."""
        prob = problem_of(problem)
        curves = [self.position] + ([self.axis] if prob.has_axis_reference else [])
        if not all(c is not None and hasattr(c, "jets") for c in curves):
            return super().jet_matrix(problem, times)  # the base's errors and loop
        times = np.asarray(times, dtype=float).reshape(-1)
        order = prob.jet_order
        parts = [self.position.jets(times, order).reshape(times.size, -1)]
        if prob.has_axis_reference:
            d = self.axis.jets(times, order).reshape(times.size, -1)
            key = (order, times.size)
            if key not in self._unit_maps:
                sym = ca.SX.sym("d", 3 * (order + 1))
                fn = ca.Function("unit_jet", [sym], [unit_jet(sym, order)])
                self._unit_maps = {key: fn.map(times.size)}  # the last size only
            parts.append(np.asarray(self._unit_maps[key](d.T)).T)
        return np.hstack(parts).T

    def break_times(self) -> list[float]:
        """Interior times where a piecewise trajectory may lose smoothness."""
        times: set[float] = set()
        for traj in (self.position, self.axis):
            if traj is None:
                continue
            if hasattr(traj, "get_segment_times"):
                times.update(float(s) for s in traj.get_segment_times())
            elif hasattr(traj, "basis"):
                times.update(float(s) for s in traj.basis().knots())
        return sorted(s for s in times if self.start_time < s < self.end_time)

    def polynomial_degree(self) -> int | None:
        """The largest polynomial degree of the curves' pieces (``curve_degree``), or
        None if a curve is not known to be piecewise polynomial."""
        degrees = [curve_degree(c) for c in (self.position, self.axis) if c is not None]
        return None if None in degrees else max(degrees)

    def span_coefficients(
        self, bounds: Sequence[float], degree: int, axis: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each piece [bounds[i], bounds[i+1]] (between two breaks, ``break_times``) as
        one polynomial: (origins, coefficients), the origin the piece's middle and row i
        the Taylor coefficients there, c_j = x^(j)(origin) / j! for j = 0..``degree``,
        of p* per component, then (``axis``) of the axis curve d before normalisation:
        the layout of ``rodlift_drake.model.references.polynomial_jet_function``.

        The derivatives are the curves' own (Drake's ``EvalDerivative`` for a Drake
        trajectory, ``MakeDerivative`` curves for a B-spline, the spline's table for a
        waypoint curve); about the middle, no point of the piece is farther than half
        its length from the origin. Each piece's polynomial is checked against the
        curves at ``CHECK_FRACTIONS`` of the piece (values and derivatives to the
        degree, relative ``MAX_RECONSTRUCTION_ERROR``): a curve that is not one
        polynomial of at most that degree there is refused, naming the piece."""
        bounds = np.asarray(bounds, dtype=float).reshape(-1)
        curves = [self.position] + ([self.axis] if axis else [])
        if axis and self.axis is None:
            raise TrajectoryError("this problem needs an axis reference r*(t); this one has none")
        factorials = np.array([math.factorial(j) for j in range(degree + 1)], dtype=float)
        powers = np.arange(degree + 1)
        origins = 0.5 * (bounds[:-1] + bounds[1:])
        rows = []
        for a, b, origin in zip(bounds[:-1], bounds[1:], origins, strict=True):
            row = []
            for curve in curves:
                c = self._jet_of(curve, float(origin), degree) / factorials[:, None]
                for frac in CHECK_FRACTIONS:
                    t = a + frac * (b - a)
                    want = self._jet_of(curve, float(t), degree)
                    tau = t - origin
                    # derivative k of sum_j c_j tau^j: sum_j c_j j!/(j-k)! tau^(j-k)
                    got = np.array(
                        [
                            (c[k:] * (factorials[k:] / factorials[: degree + 1 - k])[:, None]
                             * (tau ** powers[: degree + 1 - k])[:, None]).sum(axis=0)
                            for k in range(degree + 1)
                        ]
                    )  # fmt: skip
                    gap = np.abs(got - want).max(axis=1) / np.maximum(1.0, np.abs(want).max(axis=1))
                    if not gap.max() <= MAX_RECONSTRUCTION_ERROR:
                        raise TrajectoryError(
                            f"the reference's {type(curve).__name__} is not one polynomial of "
                            f"degree {degree} on [{a:.6g}, {b:.6g}] s: at t = {t:.6g} s its "
                            f"derivative {int(np.argmax(gap))} differs by {gap.max():.3g} "
                            "(relative) from the piece's Taylor polynomial"
                        )
                row.append(c.T.reshape(-1))  # per component: c_0 .. c_degree
            rows.append(np.concatenate(row))
        return origins, np.array(rows)

    def time_scale(self) -> float:
        knots = [self.start_time, *self.break_times(), self.end_time]
        gaps = [b - a for a, b in zip(knots, knots[1:], strict=False) if math.isfinite(b - a)]
        return min(gaps) if gaps else math.inf

    def describe(self) -> dict[str, Any]:
        return {
            "type": "trajectory",
            "position": type(self.position).__name__,
            "axis": None if self.axis is None else type(self.axis).__name__,
        }


def curve_degree(curve: Any) -> int | None:
    """The polynomial degree of a piecewise polynomial curve: a waypoint curve's
    ``degree``, a B-spline's order - 1 (``BsplineCurve`` or Drake's
    ``BsplineTrajectory``), a Drake ``PiecewisePolynomial``'s largest segment degree;
    None for any other curve."""
    degree = getattr(curve, "degree", None)
    if isinstance(degree, int):
        return degree
    traj = getattr(curve, "trajectory", curve)
    if hasattr(traj, "basis"):
        return int(traj.basis().order()) - 1
    if hasattr(traj, "getSegmentPolynomialDegree"):
        return max(
            int(traj.getSegmentPolynomialDegree(i, r, c))
            for i in range(traj.get_number_of_segments())
            for r in range(traj.rows())
            for c in range(traj.cols())
        )
    return None


def _one_sided_jets(
    reference: TrajectoryReference, problem: str, tb: float
) -> tuple[np.ndarray, np.ndarray]:
    """The jet's limits at ``tb`` from the left and from the right: the jets 1e-7 s
    either side carried to ``tb`` along their own next derivative (first-order
    Taylor), so that a smooth curve's slope there is not read as a jump; what is left
    is eps^2/2 times the derivative after next, ~1e-14 relative."""
    eps = 1e-7 * max(1.0, abs(tb))
    out = []
    for side in (-1.0, 1.0):
        t = tb + side * eps
        out.append(
            reference.jet_vector(problem, t) - side * eps * reference.jet_rate_vector(problem, t)
        )
    return out[0], out[1]


def check_reference(
    problem: str,
    reference: Reference,
    params_vector: np.ndarray,
    duration: float,
    dt: float = 1e-3,
    min_relative: float = 0.1,
) -> None:
    """Reject ``reference`` before a run of ``duration`` seconds.

    Smoothness: the jet up to the problem's order must be continuous at every
    break of a piecewise trajectory (its one-sided limits, ``_one_sided_jets``, may
    differ by at most 1e-5 relative). Feasibility, on a
    grid of step ``dt``: (32b) |p_cm*'' + g e3| (problem 1), (62b) |p*'' + g e3|
    and (62c) |U_3d^cl(y*_+, v*_+)| / (gamma l M) (problem 2) must stay above
    ``min_relative`` times their hover values (g, and g (m+M)/(gamma l M))."""
    prob = problem_of(problem)
    if not (duration > 0 and math.isfinite(duration)):
        raise TrajectoryError(f"duration must be finite and > 0, got {duration!r}")
    if reference.start_time > 0 or reference.end_time < duration:
        raise TrajectoryError(
            f"reference is defined on [{reference.start_time:g}, {reference.end_time:g}] s, "
            f"which does not cover the run [0, {duration:g}] s"
        )
    if isinstance(reference, TrajectoryReference):
        for tb in reference.break_times():
            if tb > duration:
                break
            left, right = _one_sided_jets(reference, problem, tb)
            jump = np.abs(left - right).max() / max(1.0, np.abs(left).max())
            if not jump < 1e-5:
                raise TrajectoryError(
                    f"reference is not smooth enough for problem {problem!r}: its derivatives "
                    f"up to order {prob.jet_order} jump at t = {tb:.6g} s (relative jump "
                    f"{jump:.3g}); (32a)/(62a) need C^{prob.jet_order}"
                )
    if duration / dt > MAX_CHECK_SAMPLES:
        raise TrajectoryError(
            f"the feasibility grid would have {duration / dt:.3g} samples (duration "
            f"{duration:g} s, dt {dt:g} s), more than {MAX_CHECK_SAMPLES:.0e}; raise feasibility.dt"
        )
    times = np.arange(0.0, duration + 0.5 * dt, dt)
    family = reference.family_vector()
    if family is not None:  # the fine grid in one compiled call
        fn = mapped_numeric(feasibility_of_time_function(problem), len(times))
        margins = fn(times[None, :], family, params_vector)[0]
    else:
        jets = reference.jet_matrix(problem, times)
        if not np.all(np.isfinite(jets)):
            bad = times[np.flatnonzero(~np.all(np.isfinite(jets), axis=0))[0]]
            raise TrajectoryError(f"reference jet is not finite at t = {bad:.6g} s")
        margins = mapped_numeric(feasibility_function(problem), len(times))(jets, params_vector)[0]
    margins = margins.reshape(-1, len(times))
    # the margins at hover set the scale; the rows checked are the (+) branch's
    hover = np.asarray(feasibility_function(problem)(prob.hover_jet(), params_vector)).reshape(-1)
    hover = hover[: len(prob.feasibility_names)]
    for row, (name, scale) in enumerate(zip(prob.feasibility_names, hover, strict=True)):
        low = np.flatnonzero(~(margins[row] >= min_relative * scale))  # NaN counts as low
        if low.size:
            i = low[0]
            raise TrajectoryError(
                f"infeasible reference: {name} = {margins[row, i]:.4g} at t = {times[i]:.6g} s, "
                f"below {min_relative:g} x its hover value {scale:.4g}"
            )
