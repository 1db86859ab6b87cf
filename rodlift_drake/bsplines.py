"""B-spline references: a curve given as Drake's ``BsplineTrajectory``, or fitted to
timed samples from a file.

- ``reference: {type: bspline, order, knots | span, control_points: [{p, r?}, ...]}``
  is p*(t) (and, problem 1, the axis curve d(t), r* = d/|d|) in Drake's terms: a
  ``BsplineBasis`` of ``order`` (degree + 1) on the non-decreasing ``knots``, one
  control point per basis function (``len(knots) = len(control_points) + order``),
  or, with ``span: [t0, t1]`` instead of knots, Drake's clamped uniform knots over
  that span.
- ``reference: {type: samples, file, knot_spacing_s, tolerance_m}`` reads a CSV with
  columns ``t, p_x, p_y, p_z`` (problem 1 also ``r_x, r_y, r_z``) and fits p* (and
  d through the normalised r) by the least-squares B-spline of degree K + 2 on
  clamped knots ``knot_spacing_s`` apart (``scipy.interpolate.make_lsq_spline``); the
  knot spacing sets how much of the samples' noise the curve follows. The worst
  residual is reported (``describe``: ``fit_residual_m``, ``fit_residual_deg``) and a
  fit worse than ``tolerance_m`` is refused.

Smoothness. The control laws need the flat outputs in C^K, K = ``jet_order`` of the
problem: (32a) C^4 for problem 1, (62a) C^6 for problem 2. A B-spline of order k is
C^(k-1-mu) at an interior knot of multiplicity mu, so problem 1 needs order >= 6
and problem 2 order >= 8 with simple knots; ``bspline_reference`` refuses a curve
that is not smooth enough, naming the knot. Both curves exist on their knots' span
only: a run must lie within it (``check_reference`` says so otherwise).
"""

from __future__ import annotations

import csv
import hashlib
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.problems import problem_of
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.waypoints import check_axis_norm

if TYPE_CHECKING:  # Drake is loaded when a B-spline is built, not with the schema
    from pydrake.trajectories import BsplineTrajectory

#: The fitted curve's degree above the order K the problem needs (C^(K+1): the
#: vehicle's lead also takes the jet's rate, one derivative more).
FIT_EXTRA_DEGREE = 2


class BsplineCurve:
    """A Drake ``BsplineTrajectory`` with its derivative curves made once, evaluated
    at many times together (``jets``), as ``TrajectoryReference`` takes curves."""

    def __init__(self, trajectory: BsplineTrajectory):
        self.trajectory = trajectory
        self._derivatives = [trajectory]
        self.knots = np.asarray(trajectory.basis().knots(), dtype=float)

    def _derivative(self, k: int) -> BsplineTrajectory:
        while len(self._derivatives) <= k:
            self._derivatives.append(self._derivatives[-1].MakeDerivative(1))
        return self._derivatives[k]

    def start_time(self) -> float:
        return float(self.trajectory.start_time())

    def end_time(self) -> float:
        return float(self.trajectory.end_time())

    def get_segment_times(self) -> list[float]:
        """The distinct knots: where the curve may be less smooth."""
        return [float(t) for t in np.unique(self.knots)]

    def jet(self, t: float, order: int) -> np.ndarray:
        """Derivatives 0..order at t, (order+1, 3)."""
        return self.jets(np.array([t], dtype=float), order)[0]

    def jets(self, times: np.ndarray, order: int) -> np.ndarray:
        """``jet`` at many times, (len(times), order+1, 3)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        return np.stack(
            [np.asarray(self._derivative(k).vector_values(times)).T for k in range(order + 1)],
            axis=1,
        )


class BsplineReference(TrajectoryReference):
    """p*(t) and (problem 1) r*(t) = d/|d| from ``BsplineCurve`` curves."""

    def __init__(self, position: BsplineCurve, axis: BsplineCurve | None, info: dict):
        super().__init__(position, axis)
        self._info = info

    def describe(self) -> dict[str, Any]:
        return dict(self._info)


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where}: must be a finite number, got {value!r}")
    return float(value)


def _vector(where: str, value: Any) -> np.ndarray:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Sequence):
        raise ScenarioError(f"{where}: expected a list of 3 numbers, got {value!r}")
    if len(value) != 3:
        raise ScenarioError(f"{where}: expected 3 numbers, got {len(value)} ({value!r})")
    return np.array([_number(f"{where}[{i}]", v) for i, v in enumerate(value)])


def _check_smoothness(knots: np.ndarray, order: int, need: int, where: str) -> None:
    """Refuse a basis that is not C^need inside its span (order and multiplicities)."""
    if order - 2 < need:
        raise ScenarioError(
            f"{where}.order: {order} gives at most C^{order - 2} at a knot; the problem needs "
            f"C^{need}, order {need + 2} or more"
        )
    inner = knots[order:-order]
    values, counts = np.unique(inner, return_counts=True)
    for value, mu in zip(values, counts, strict=True):
        if order - 1 - mu < need:
            raise ScenarioError(
                f"{where}.knots: the knot {value:g} appears {mu} times, which leaves the curve "
                f"C^{order - 1 - mu} there; the problem needs C^{need}"
            )


def bspline_reference(
    problem: str, data: Mapping[str, Any], where: str = "reference"
) -> BsplineReference:
    """The ``type: bspline`` reference (module doc) of ``data`` (keys ``order``,
    ``knots`` or ``span``, ``control_points``); ``ScenarioError`` names the key."""
    from pydrake.math import BsplineBasis, KnotVectorType
    from pydrake.trajectories import BsplineTrajectory

    prob = problem_of(problem)
    order = data["order"]
    points = data["control_points"]
    count = len(points)
    if (data.get("knots") is None) == (data.get("span") is None):
        raise ScenarioError(f"{where}: give exactly one of knots and span")
    if data.get("span") is not None:
        t0, t1 = (_number(f"{where}.span[{i}]", v) for i, v in enumerate(data["span"]))
        if not t1 > t0:
            raise ScenarioError(f"{where}.span: must be [t0, t1] with t1 > t0, got {data['span']}")
        if count < order:
            raise ScenarioError(
                f"{where}.control_points: order {order} needs at least {order} control points "
                f"on clamped uniform knots, got {count}"
            )
        basis = BsplineBasis(order, count, KnotVectorType.kClampedUniform, t0, t1)
    else:
        knots = np.array([_number(f"{where}.knots.{i}", v) for i, v in enumerate(data["knots"])])
        if knots.size != count + order:
            raise ScenarioError(
                f"{where}.knots: {knots.size} knots for {count} control points of order {order}; "
                f"Drake's B-splines need len(knots) = len(control_points) + order = {count + order}"
            )
        if not np.all(np.diff(knots) >= 0):
            i = int(np.flatnonzero(np.diff(knots) < 0)[0]) + 1
            raise ScenarioError(f"{where}.knots.{i}: the knots must be non-decreasing")
        if not knots[count] > knots[order - 1]:
            raise ScenarioError(f"{where}.knots: the curve's span [t_(order-1), t_n] is empty")
        basis = BsplineBasis(order, knots.tolist())
    knots = np.asarray(basis.knots(), dtype=float)
    _check_smoothness(knots, order, prob.jet_order, where)
    ps, rs = [], []
    for i, point in enumerate(points):
        here = f"{where}.control_points.{i}"
        ps.append(_vector(f"{here}.p", point["p"]))
        r = point.get("r")
        if r is not None and not prob.has_axis_reference:
            raise ScenarioError(
                f"{here}.r: problem {prob.name!r} has no axis reference (the rod's axis follows "
                "from the tracked point by flatness); remove r"
            )
        if prob.has_axis_reference:
            if r is None:
                raise ScenarioError(f"{here}.r: problem {prob.name!r} needs the axis curve's r")
            rs.append(_vector(f"{here}.r", r))
    position = BsplineCurve(BsplineTrajectory(basis, [p.reshape(3, 1) for p in ps]))
    axis = None
    if prob.has_axis_reference:
        axis = BsplineCurve(BsplineTrajectory(basis, [r.reshape(3, 1) for r in rs]))
        check_axis_norm(
            axis, np.unique(knots[order - 1 : count + 1]), f"{where}.control_points", "knots"
        )
    info = {"type": "bspline", "order": int(order), "control_points": count}
    info["span_s"] = [position.start_time(), position.end_time()]
    return BsplineReference(position, axis, info)


def read_samples(path: Path, with_axis: bool, where: str) -> tuple[np.ndarray, ...]:
    """(t, p, r or None) of the CSV at ``path``: a header row naming the columns, one
    sample a row, times strictly increasing; errors name the file, row and column."""
    need = ["t", "p_x", "p_y", "p_z"] + (["r_x", "r_y", "r_z"] if with_axis else [])
    try:
        with path.open(newline="") as handle:
            rows = list(csv.reader(handle))
    except OSError as exc:
        raise ScenarioError(f"{where}.file: cannot read {path}: {exc.strerror}") from exc
    if not rows:
        raise ScenarioError(f"{where}.file: {path} is empty")
    header = [h.strip() for h in rows[0]]
    missing = [c for c in need if c not in header]
    if missing:
        raise ScenarioError(f"{where}.file: {path} lacks the column(s) {missing}; has {header}")
    cols = [header.index(c) for c in need]
    data = np.empty((len(rows) - 1, len(need)))
    for i, row in enumerate(rows[1:]):
        line = i + 2
        for j, c in enumerate(cols):
            try:
                value = float(row[c])
            except (IndexError, ValueError):
                raise ScenarioError(
                    f"{where}.file: {path} line {line}, column {need[j]}: not a number "
                    f"({row[c] if c < len(row) else 'missing'!r})"
                ) from None
            if not math.isfinite(value):
                raise ScenarioError(
                    f"{where}.file: {path} line {line}, column {need[j]}: not finite ({value})"
                )
            data[i, j] = value
    t = data[:, 0]
    if not np.all(np.diff(t) > 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ScenarioError(
            f"{where}.file: {path} line {i + 3}: the times must be strictly increasing "
            f"(t = {t[i + 1]:g} after {t[i]:g})"
        )
    r = None
    if with_axis:
        r = data[:, 4:7]
        norms = np.linalg.norm(r, axis=1)
        if not np.all(norms > 1e-9):
            i = int(np.flatnonzero(~(norms > 1e-9))[0])
            raise ScenarioError(f"{where}.file: {path} line {i + 2}: the axis r is zero")
        r = r / norms[:, None]
    return t, data[:, 1:4], r


def _fit(t: np.ndarray, values: np.ndarray, knots: np.ndarray, degree: int) -> BsplineCurve:
    from pydrake.math import BsplineBasis
    from pydrake.trajectories import BsplineTrajectory
    from scipy.interpolate import make_lsq_spline

    spline = make_lsq_spline(t, values, knots, k=degree)
    basis = BsplineBasis(degree + 1, knots.tolist())
    count = len(knots) - degree - 1
    return BsplineCurve(BsplineTrajectory(basis, [c.reshape(3, 1) for c in spline.c[:count]]))


def samples_reference(
    problem: str, data: Mapping[str, Any], base: Path, where: str = "reference"
) -> BsplineReference:
    """The ``type: samples`` reference (module doc): ``data["file"]`` relative to
    ``base``, fitted on knots ``knot_spacing_s`` apart, refused when a sample is
    farther than ``tolerance_m`` from the curve."""
    prob = problem_of(problem)
    path = Path(data["file"])
    path = path if path.is_absolute() else base / path
    t, p, r = read_samples(path, prob.has_axis_reference, where)
    degree = prob.jet_order + FIT_EXTRA_DEGREE
    spacing = float(data["knot_spacing_s"])
    span = t[-1] - t[0]
    intervals = max(1, int(round(span / spacing)))
    inner = t[0] + span * np.arange(1, intervals) / intervals
    knots = np.concatenate([[t[0]] * (degree + 1), inner, [t[-1]] * (degree + 1)])
    if t.size < intervals + degree:
        raise ScenarioError(
            f"{where}: {t.size} samples cannot fix a degree-{degree} spline on {intervals} "
            f"knot intervals ({intervals + degree} coefficients); raise knot_spacing_s"
        )
    try:
        position = _fit(t, p, knots, degree)
        axis = _fit(t, r, knots, degree) if r is not None else None
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ScenarioError(
            f"{where}.knot_spacing_s: the samples do not fix the spline on knots "
            f"{spacing:g} s apart ({exc}); raise knot_spacing_s"
        ) from None
    residual = float(np.linalg.norm(position.jets(t, 0)[:, 0] - p, axis=1).max())
    if not residual <= data["tolerance_m"]:
        i = int(np.argmax(np.linalg.norm(position.jets(t, 0)[:, 0] - p, axis=1)))
        raise ScenarioError(
            f"{where}.tolerance_m: the fitted curve passes {residual:.3g} m from the sample at "
            f"t = {t[i]:g} s, more than {data['tolerance_m']:g} m; lower knot_spacing_s or raise "
            "the tolerance"
        )
    info = {
        "type": "samples",
        "file": str(path),
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "samples": int(t.size),
        "degree": degree,
        "knot_spacing_s": span / intervals,
        "fit_residual_m": residual,
    }
    if axis is not None:
        check_axis_norm(axis, np.unique(knots), f"{where}.file", "knots")
        d = axis.jets(t, 0)[:, 0]
        cos = np.sum(d * r, axis=1) / np.linalg.norm(d, axis=1)
        info["fit_residual_deg"] = float(np.degrees(np.arccos(np.clip(cos, -1, 1))).max())
    return BsplineReference(position, axis, info)


__all__ = ["BsplineCurve", "BsplineReference", "bspline_reference", "samples_reference"]
