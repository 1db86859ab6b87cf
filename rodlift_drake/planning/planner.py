"""The planner: a reference of the flat outputs through obstacles within the limits.

Problem 1's flat outputs are the centre of mass p_cm* of rod and UAV and the rod
axis r* ((24), Sec. 4): the controller can tilt the rod through an opening lower
than the rod is long. The plan is a ``waypoints`` reference (``rodlift_drake.
waypoints``): minimum-snap curves of order K = 4 ((32a): C^4) through points at
uniform normalised times tau_i = i / (n - 1) of a duration T, with rest ends. For
fixed tau_i the minimum-snap curve is linear in the points' values (its KKT system
has them on the right-hand side), and scaling the time scales the curve: the jet at
a sample tau_s is x^(k)(T tau_s) = T^-k sum_i B_k[s, i] x_i, with the matrices B_k
computed once from ``MinimumSnapSpline`` on unit values. The decision variables are
the free points' p_i, their axes d_i (|d_i| = 1, as a waypoint's r is normalised)
and, with ``duration: free``, T; r* = d/|d| with its exact jet (``unit_jet``).

Every constraint comes from the model's compiled maps, with exact derivatives
(CasADi), at ``samples`` interior times:

- the state the controller steers to, x* = h(y*_{+,+}) with (y*, v*) =
  flatness(jet) (``flatness_function``, ``transform_functions()["h"]``, the
  controller's constants): the UAV at its centre of mass P, the rod axis r e3, the
  velocities v, V and the UAV's thrust axis R e3;
- the clearance: at ``rod_points`` points along the rod (from P along -r e3) and at
  P, the squared distance to each box (``clearance.signed_distance_squared``) at
  least (clearance_m + radius)^2;
- the tilts (e3^T R e3 >= cos, e3^T r e3 >= cos), the speeds |v|, |V|;
- what the vehicle must do (``demand_function``, as ``rodlift check`` asks it of a
  reference): the least and the largest rotor thrust at any yaw within the rotors'
  band less ``limits.rotor_margin_N`` (at least the base's
  ``feasibility.rotor_margin_N``), the joint torque below its limit less
  ``limits.joint_torque_margin_Nm``, the body rate below the guards' limit.

The objective: T (``duration: free``, the least time) plus a small multiple of the
snap of the normalised curves (the path's smoothness), or the snap alone for a fixed
duration. IPOPT (CasADi's Opti) solves it from a guess through the obstacles: the
straight line (through the via points), with, at each point, the least rod tilt
towards or away from the direction of travel that clears every box in a static pose.
After solving, ``check_plan`` evaluates the resulting waypoint reference densely
(the exact signed distances of ``clearance``, ``rodlift_drake.demand.demand``) and
the planned scenario's own feasibility check runs on it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from rodlift_drake.demand import demand
from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.functions import (
    demand_function,
    flatness_function,
    transform_functions,
)
from rodlift_drake.model.plant import STATE_SLICES
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.references import unit_jet
from rodlift_drake.model.vehicle import VEHICLE_SIZE
from rodlift_drake.planning.clearance import body_clearance, signed_distance_squared
from rodlift_drake.planning.task import Task
from rodlift_drake.scenario import Scenario, load_scenario
from rodlift_drake.waypoints import MinimumSnapSpline, waypoint_reference

#: Samples per second of the dense check after solving.
CHECK_RATE_HZ = 1000.0
#: The body-rate bound of the plan, as a fraction of the guards' limit.
RATE_FRACTION = 0.8
#: Weight of the normalised snap in the least-time objective, and its largest share
#: of the objective at the start of a stage (``plan``).
SMOOTHNESS_WEIGHT = 1e-6
SMOOTHNESS_SHARE = 1e-3
#: The initial guess's free points off the straight line (m), their axes off (rad).
GUESS_OFFSET_M = 1e-3
#: Tilts (deg) tried at each point of the initial guess.
GUESS_TILTS_DEG = tuple(range(0, 86, 5))
#: The dense check's shortfall of clearance (m) that is accepted without a refinement.
REFINE_TOLERANCE_M = 5e-4
#: A dense value beyond its bound by more than this (relative to the bound; the
#: clearance rows' bound is 0: 1e-9 m^2 there) makes its worst time an extra sample
#: (``worst_taus``).
EXTRA_TOLERANCE = 1e-3
#: IPOPT's iterations for the fixed slow duration that warm-starts a least time (a
#: start needs no optimum: an iterate within the limits will do).
SLOW_ITERATIONS = 50
#: The least time after a slow start: at most TIME_STAGES solves, each bounded below
#: by TIME_STEP times the last duration.
TIME_STAGES = 6
TIME_STEP = 0.5
#: IPOPT's Hessian: exact (CasADi) or limited-memory.
HESSIAN = "exact"

_P = slice(*STATE_SLICES["P"])
_V = slice(*STATE_SLICES["V"])
_v = slice(*STATE_SLICES["v"])
_r0 = STATE_SLICES["r"][0]
_R0 = STATE_SLICES["R"][0]
_AXIS = [_r0 + 2, _r0 + 5, _r0 + 8]  # r e3: the third column of r (row-major)
_THRUST_Z = _R0 + 8  # e3^T R e3


@functools.cache
def state_function(problem: str) -> ca.Function:
    """(jet, pv) -> x* = h(y*_{+,+}): the state on the reference's (+,+) equilibrium
    trajectory (``flatness_function``, ``transform_functions()["h"]``)."""
    prob = problem_of(problem)
    jet = ca.SX.sym("jet", prob.jet_size)
    pv = ca.SX.sym("params", 9)
    y_star, _ = flatness_function(problem, 1, 1)(jet, pv)
    return ca.Function(
        f"state_{problem}", [jet, pv], [transform_functions(problem)["h"](y_star, pv)]
    )


@functools.cache
def _unit_jet_function(order: int) -> ca.Function:
    d = ca.SX.sym("d", 3 * (order + 1))
    return ca.Function("unit_jet", [d], [unit_jet(d, order)])


@dataclass
class Plan:
    """A plan: ``points`` the waypoints ({t, p, r}) of the reference, ``check`` the
    dense check of it (``check_plan``)."""

    status: str
    duration: float
    points: list[dict[str, Any]]
    solve_time: float
    iterations: int
    check: dict[str, Any] = field(default_factory=dict)
    message: str = ""
    allowance: float = 0.0
    samples: int = 0  # the times the constraints were imposed at (the last solve)
    rounds: int = 0  # the solves with the dense check's worst times added


def _basis(
    n_points: int, taus: np.ndarray, order: int, nodes: np.ndarray | None = None
) -> np.ndarray:
    """B[k, s, i]: the k-th derivative at taus[s] of the rest-ended minimum-snap curve
    through the unit value at point i (points at ``nodes``, by default i / (n - 1))."""
    nodes = np.linspace(0.0, 1.0, n_points) if nodes is None else np.asarray(nodes, float)
    out = np.zeros((order + 1, taus.size, n_points))
    for i in range(n_points):
        values = [[1.0 if j == i else 0.0] for j in range(n_points)]
        spline = MinimumSnapSpline(nodes, values, order, "rest")
        out[:, :, i] = spline.jets(taus, order)[:, :, 0].T
    return out


def _tilted(axis_of_travel: np.ndarray, tilt_deg: float) -> np.ndarray:
    th = math.radians(tilt_deg)
    return np.array([0.0, 0.0, math.cos(th)]) + math.sin(th) * axis_of_travel


class _Geometry:
    """The poses (joint, axis) of the state function at rest, for the guess and the
    task checks."""

    def __init__(self, task: Task, sc: Scenario):
        self.task = task
        self.pv = sc.controller_params.vector()
        self.state = state_function(task.problem)
        self.size = problem_of(task.problem).jet_size

    def static_clearance(self, p: np.ndarray, r: np.ndarray) -> tuple[float, str]:
        jet = np.zeros(self.size)
        jet[0:3] = p
        if problem_of(self.task.problem).has_axis_reference:
            jet[self.size // 2 : self.size // 2 + 3] = r
        x = np.asarray(self.state(jet, self.pv)).reshape(-1)
        c = body_clearance(
            x[_P],
            x[_AXIS],
            self.task.boxes,
            self.task.rod_length,
            self.task.rod_radius,
            self.task.uav_radius,
        )
        if not self.task.boxes:
            return math.inf, ""
        rod, uav = c["rod"][0], c["uav"][0]
        body, j = (
            ("rod", int(np.argmin(rod))) if rod.min() <= uav.min() else ("UAV", int(np.argmin(uav)))
        )
        return float(min(rod.min(), uav.min())), f"the {body} and obstacles.{j}"


def _check_task(task: Task, sc: Scenario, geo: _Geometry) -> None:
    """Refuse a task that contradicts its base or starts/ends in collision."""
    if task.problem != sc.problem:
        raise ScenarioError(
            f"problem: the task is {task.problem!r} but its base {task.base} is {sc.problem!r}"
        )
    l_rod = float(sc.plant_params.vector()[7])
    if not task.rod_length >= l_rod:
        raise ScenarioError(
            f"bodies.rod.length_m = {task.rod_length:g} m is shorter than the distance "
            f"from the joint to the rod's centre of mass in the base's plant, l = {l_rod:g} m"
        )
    for key in ("start", "goal"):
        pose = getattr(task, key)
        gap, what = geo.static_clearance(pose["p"], pose["r"])
        if gap < 0:
            raise ScenarioError(f"{key}: {what} overlap there ({-gap:.3g} m deep)")
        if gap < task.clearance:
            raise ScenarioError(
                f"{key}: {what} are {gap:.3g} m apart there, less than clearance_m = "
                f"{task.clearance:g} m"
            )
    for i, (lo, hi) in enumerate(task.boxes):
        for j in range(i):
            lo2, hi2 = task.boxes[j]
            gap_axes = np.maximum(np.maximum(lo - hi2, lo2 - hi), 0.0)
            gap = float(np.linalg.norm(gap_axes))
            need = 2 * task.rod_radius + 2 * task.clearance
            if 0 < gap < need and _path_crosses(task, lo, hi, lo2, hi2):
                raise ScenarioError(
                    f"obstacles.{j} and obstacles.{i}: the opening between them on the way "
                    f"from start to goal is {gap:.3g} m wide, narrower than the rod's diameter "
                    f"plus twice the clearance ({need:.3g} m): nothing of the rod fits through"
                )


def _guess_path(task: Task) -> list[np.ndarray]:
    return [task.start["p"], *[v["p"] for v in task.via], task.goal["p"]]


def _path_crosses(task: Task, lo, hi, lo2, hi2) -> bool:
    """Whether the guess's polyline passes through the region between two boxes."""
    between_lo = np.where(lo >= hi2, hi2, np.where(lo2 >= hi, hi, np.maximum(lo, lo2)))
    between_hi = np.where(lo >= hi2, lo, np.where(lo2 >= hi, lo2, np.minimum(hi, hi2)))
    if np.any(between_hi < between_lo):
        return False
    path = _guess_path(task)
    s = np.linspace(0.0, 1.0, 201)[:, None]
    for a, b in zip(path[:-1], path[1:], strict=True):
        q = a + s * (b - a)
        if np.any(np.all((q >= between_lo) & (q <= between_hi), axis=1)):
            return True
    return False


def _initial_guess(task: Task, geo: _Geometry, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Points along the polyline start - via - goal (by arc length) and, at each, the
    least tilt that clears every box statically (the largest clearance if none does)."""
    path = np.array(_guess_path(task))
    lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]
    s = np.linspace(0.0, lengths[-1], n)
    p = np.array([np.interp(s, lengths, path[:, k]) for k in range(3)]).T
    travel = path[-1] - path[0]
    travel = np.r_[travel[0:2], 0.0]
    norm = np.linalg.norm(travel)
    travel = travel / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
    r = np.zeros((n, 3))
    r[0], r[-1] = task.start["r"], task.goal["r"]
    want = task.clearance + 0.05
    for i in range(1, n - 1):
        best, best_gap = None, -math.inf
        for tilt in GUESS_TILTS_DEG:
            if tilt > task.limits["rod_tilt_max_deg"]:
                break
            for sign in (1.0, -1.0):
                axis = _tilted(sign * travel, tilt)
                gap, _ = geo.static_clearance(p[i], axis)
                if gap > best_gap + 1e-9:
                    best, best_gap = axis, gap
            if best_gap >= want:
                break
        r[i] = best
    return p, r


def _raw_jets(basis: np.ndarray, p_all, d_all, inv_t) -> Any:
    """Symbolic jets (one column a sample) of p and of the axis curve d: derivative k
    of x(T tau) is T^-k (d/dtau)^k x."""
    order = basis.shape[0] - 1
    scale = [inv_t**k for k in range(order + 1)]
    p_parts = [scale[k] * (p_all @ basis[k].T) for k in range(order + 1)]
    if d_all is None:  # no axis reference: the rod's swing follows from p* by flatness
        return ca.vertcat(*p_parts)
    d_parts = [scale[k] * (d_all @ basis[k].T) for k in range(order + 1)]
    return ca.vertcat(*p_parts, *d_parts)


def sample_function(
    task: Task, sc: Scenario, allowance: float = 0.0
) -> tuple[ca.Function, np.ndarray, np.ndarray]:
    """(p jet, d jet) -> the constrained quantities at one sample, with their bounds:
    one SX function (the model's functions inlined, common subexpressions shared), so
    that the flatness map is evaluated once for the state and the demand."""
    prob = problem_of(task.problem)
    order = prob.jet_order
    raw = ca.SX.sym("jet", prob.jet_size)
    pv = sc.controller_params.vector()
    if prob.has_axis_reference:
        jet = ca.vertcat(raw[: 3 * (order + 1)], unit_jet(raw[3 * (order + 1) :], order))
    else:
        jet = raw
    fns = transform_functions(task.problem)
    y_star, _ = flatness_function(task.problem, 1, 1)(jet, pv)
    x = fns["h"](y_star, pv)
    lim = task.limits
    rows: list[tuple[Any, float, float]] = [
        (x[_THRUST_Z], math.cos(math.radians(lim["uav_tilt_max_deg"])), math.inf),
        (x[_AXIS[2]], math.cos(math.radians(lim["rod_tilt_max_deg"])), math.inf),
        (ca.sumsqr(x[_V]), -math.inf, lim["speed_max_m_s"] ** 2),
        (ca.sumsqr(x[_v]), -math.inf, lim["speed_max_m_s"] ** 2),
    ]
    vehicle = sc.vehicle
    vp = vehicle.vector() if vehicle is not None else np.ones(VEHICLE_SIZE)
    thrusts, joint, rate = demand_function(task.problem)(jet, sc.gains, pv, vp)
    rows.append((rate, -math.inf, RATE_FRACTION * sc.guards["max_body_rate_rad_s"]))
    if "alignment" in fns:  # r^T n of (56), kept above twice the guards' bound
        rows.append((fns["alignment"](x), 2 * sc.guards["min_alignment"], math.inf))
    if vehicle is not None:
        margin = max(lim["rotor_margin_N"], sc.feasibility["rotor_margin_N"])
        rows.append((thrusts[0], vehicle.thrust_min_N + margin, math.inf))
        rows.append((thrusts[1], -math.inf, vehicle.thrust_max_N - margin))
        cap = vehicle.joint_torque_max_Nm - lim["joint_torque_margin_Nm"]
        rows += [(joint[i], -math.inf, cap) for i in range(joint.shape[0])]
    if task.boxes:
        placed = x
        if not task.planner["swing"]:  # the bodies as if at rest at p*: the swing ignored
            rest = ca.vertcat(jet[0:3], ca.DM.zeros(prob.jet_size - 3))
            if prob.has_axis_reference:
                rest[3 * (order + 1) : 3 * (order + 1) + 3] = jet[
                    3 * (order + 1) : 3 * (order + 1) + 3
                ]
            placed = fns["h"](flatness_function(task.problem, 1, 1)(rest, pv)[0], pv)
        g = _clearance_function(task, allowance)(placed[_P], placed[_AXIS])
        rows += [(g[i], 0.0, math.inf) for i in range(g.shape[0])]
    expr = ca.vertcat(*[r[0] for r in rows])
    lower = np.array([r[1] for r in rows])[:, None]
    upper = np.array([r[2] for r in rows])[:, None]
    fn = ca.Function("plan_sample", [raw], [expr], {"cse": True})
    return fn, lower, upper


def plan(task: Task, scenario: Scenario | None = None) -> Plan:
    """Plan ``task`` (module doc). Raises ``ScenarioError`` for a task that cannot be
    planned as given; returns a ``Plan`` whose ``status`` is ``solved`` or names what
    failed (``check`` holds the dense check either way).

    The clearance is imposed at samples (times, points along the rod), between which
    the bodies may come a little closer: the constraints ask ``planner.allowance_m``
    more, and when the dense check still finds less than ``clearance_m``, the plan is
    solved again from its result with the allowance raised by the shortfall (at most
    ``planner.refinements`` times). Before that, while the dense check finds a limit
    broken (``binding``), the constraints are evaluated densely on the solved curves
    (``worst_taus``): where any leaves its bounds between the samples, its worst
    time is added as a sample and the plan solved again from its result (at most
    ``planner.sample_rounds`` rounds).
    ``solve_time`` and ``iterations`` add up every solve."""
    sc = scenario if scenario is not None else load_scenario(task.base)
    geo = _Geometry(task, sc)
    _check_task(task, sc, geo)
    allowance = task.planner["allowance_m"]
    spent, iterations = 0.0, 0
    start = task.planner["start"]
    if start == "auto":  # the swing that follows p* makes a least time from the guess diverge
        start = "direct" if problem_of(task.problem).has_axis_reference else "slow"
    if start == "slow" and task.duration is None:
        result = Plan(status="not tried", duration=0.0, points=[], solve_time=0.0, iterations=0)
    else:
        result = _solve(task, sc, geo, allowance, None)
        spent, iterations = result.solve_time, result.iterations
    if result.status != "solved" and task.duration is None:
        # the least time failed from the guess: first a fixed, slower duration (twice
        # the guess), then the least time from there
        slow = dataclasses.replace(task, duration=2.0 * _duration_guess(task))
        result = _solve(slow, sc, geo, allowance, None, max_iterations=SLOW_ITERATIONS)
        spent, iterations = spent + result.solve_time, iterations + result.iterations
        # then the least time in stages, each within TIME_STEP of the last duration
        # (the curves scale as T^-k: a long step in T throws IPOPT off)
        for _ in range(TIME_STAGES):
            if result.status not in ("solved", "Maximum_Iterations_Exceeded"):
                break  # an iterate that ran out of iterations still starts the next stage
            last = result.duration
            low = TIME_STEP * last
            stage = _solve(task, sc, geo, allowance, result, t_bounds=(low, last))
            spent, iterations = spent + stage.solve_time, iterations + stage.iterations
            if stage.status != "solved" and result.status == "solved":
                # keep the last stage solved: a plan, if not the least time
                result.message = (
                    f"the least time below {last:.4g} s was not found (IPOPT: {stage.status})"
                )
                break
            result = stage
            if result.duration > low * (1 + 1e-3):
                break  # the least time lies inside the stage
    # the dense check's worst times as extra samples, re-solved from the plan
    extra, rounds = np.empty(0), 0
    for _ in range(task.planner["sample_rounds"]):
        if result.status != "solved" or not binding(task, sc, result.check):
            break  # only a plan whose dense check breaks a limit gets more samples
        worst = worst_taus(task, sc, result, allowance)
        worst = worst[~np.isin(worst, extra)]
        if worst.size == 0:
            break
        extra = np.r_[extra, worst]
        again = _solve(task, sc, geo, allowance, result, extra)
        spent, iterations, rounds = (
            spent + again.solve_time,
            iterations + again.iterations,
            rounds + 1,
        )
        if again.status != "solved":  # keep the last plan solved (its dense check decides)
            break
        result = again
    for _ in range(task.planner["refinements"]):
        short = task.clearance - result.check.get("min_clearance_m", math.inf)
        if result.status != "solved" or short <= REFINE_TOLERANCE_M:
            break
        allowance += short + REFINE_TOLERANCE_M
        again = _solve(task, sc, geo, allowance, result, extra)
        spent, iterations = spent + again.solve_time, iterations + again.iterations
        if again.status != "solved":  # keep the last plan solved (its dense check decides)
            break
        result = again
    result.solve_time, result.iterations = spent, iterations
    result.allowance, result.rounds = allowance, rounds
    return result


def _duration_guess(task: Task) -> float:
    """``planner.duration_guess_s``, or 2.5 times the path's length at the speed limit
    (at least 2 s)."""
    path = np.array(_guess_path(task))
    distance = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    return task.planner["duration_guess_s"] or max(
        2.0, 2.5 * distance / task.limits["speed_max_m_s"]
    )


def _slots(task: Task) -> list[str]:
    """The points of the plan: start, the free ones spread between the via points, goal."""
    n_free, n_via = task.planner["points"], len(task.via)
    slots = ["start"]
    per_gap = [
        n_free // (n_via + 1) + (1 if g < n_free % (n_via + 1) else 0) for g in range(n_via + 1)
    ]
    for g in range(n_via + 1):
        slots += ["free"] * per_gap[g]
        if g < n_via:
            slots.append(f"via.{g}")
    slots.append("goal")
    return slots


def _nodes(task: Task, slots: list[str]) -> np.ndarray:
    """The points' normalised times: evenly spaced, or, with timed via points (a fixed
    duration), the via points at t / T and the free points evenly spaced between."""
    n = len(slots)
    if not task.via or task.via[0].get("t") is None:
        return np.linspace(0.0, 1.0, n)
    assert task.duration is not None  # the task's validation
    fixed = {0: 0.0, n - 1: 1.0}
    for i, slot in enumerate(slots):
        if slot.startswith("via."):
            fixed[i] = task.via[int(slot[4:])]["t"] / task.duration
    ends = sorted(fixed)
    nodes = np.zeros(n)
    for a, b in zip(ends[:-1], ends[1:], strict=True):
        nodes[a : b + 1] = np.linspace(fixed[a], fixed[b], b - a + 1)
    return nodes


def sample_taus(task: Task, extra: np.ndarray | None = None) -> np.ndarray:
    """The normalised times the constraints are imposed at: ``planner.samples``
    midpoints of equal intervals of [0, 1], and the ``extra`` ones (sorted)."""
    n_s = task.planner["samples"]
    taus = (np.arange(n_s) + 0.5) / n_s
    if extra is not None and len(extra):
        taus = np.unique(np.r_[taus, np.asarray(extra, float)])
    return taus


def _solve(
    task: Task,
    sc: Scenario,
    geo: _Geometry,
    allowance: float,
    warm: Plan | None,
    extra: np.ndarray | None = None,
    max_iterations: int | None = None,
    t_bounds: tuple[float, float] | None = None,
) -> Plan:
    """One solve, from the guess or from ``warm``'s points and duration, with the
    constraints at ``sample_taus(task, extra)``."""
    prob = problem_of(task.problem)
    order = prob.jet_order
    opts = task.planner
    slots = _slots(task)
    n = len(slots)
    taus = sample_taus(task, extra)
    n_s = taus.size
    nodes = _nodes(task, slots)
    basis = _basis(n, taus, order, nodes)
    p_guess, r_guess = _initial_guess(task, geo, n)
    # the free points off the straight line by GUESS_OFFSET_M and their axes by as
    # many radians, alternately: on it, with a constant axis, the body rates are
    # exactly zero, where the derivative of their norm is undefined (NaN)
    wiggle = GUESS_OFFSET_M * (-1.0) ** np.arange(1, n - 1)
    p_guess[1:-1, 1] += wiggle
    r_guess[1:-1, 1] += wiggle
    r_guess /= np.linalg.norm(r_guess, axis=1, keepdims=True)
    if warm is not None:
        p_guess = np.array([pt["p"] for pt in warm.points])
        if prob.has_axis_reference:
            r_guess = np.array([pt["r"] for pt in warm.points])
    for i, slot in enumerate(slots):
        if slot.startswith("via."):
            v = task.via[int(slot[4:])]
            p_guess[i] = v["p"]
            if v["r"] is not None:
                r_guess[i] = v["r"]

    opti = ca.Opti()
    axis_ref = prob.has_axis_reference
    p_cols, d_cols, free_d = [], [], []
    for i, slot in enumerate(slots):
        if slot == "free" and not axis_ref:
            pv_i = opti.variable(3)
            opti.set_initial(pv_i, p_guess[i])
            p_cols.append(pv_i)
        elif not axis_ref:
            p_cols.append(ca.DM(p_guess[i]))
        elif slot == "free":
            pv_i, dv_i = opti.variable(3), opti.variable(3)
            opti.set_initial(pv_i, p_guess[i])
            opti.set_initial(dv_i, r_guess[i])
            opti.subject_to(ca.sumsqr(dv_i) == 1)
            free_d.append(dv_i)
            p_cols.append(pv_i)
            d_cols.append(dv_i)
        elif slot.startswith("via.") and task.via[int(slot[4:])]["r"] is None:
            dv_i = opti.variable(3)
            opti.set_initial(dv_i, r_guess[i])
            opti.subject_to(ca.sumsqr(dv_i) == 1)
            p_cols.append(ca.DM(p_guess[i]))
            d_cols.append(dv_i)
        else:
            p_cols.append(ca.DM(p_guess[i]))
            d_cols.append(ca.DM(r_guess[i]))
    p_all = ca.horzcat(*p_cols)
    d_all = ca.horzcat(*d_cols) if axis_ref else None
    if task.duration is None:
        t_var = opti.variable()
        guess = _duration_guess(task)
        opti.set_initial(t_var, guess if warm is None else warm.duration)
        t_low, t_high = t_bounds or (0.2, 1000.0)
        opti.subject_to(opti.bounded(t_low, t_var, t_high))
        duration = t_var
    else:
        duration = task.duration
    raw_jet = _raw_jets(basis, p_all, d_all, 1 / duration)
    fn, lower, upper = sample_function(task, sc, allowance)
    # the jets as variables of their own, tied to the points by linear equations: each
    # sample's constraints then depend on its own 30 numbers (a block-diagonal Hessian)
    jets = opti.variable(*raw_jet.shape)
    opti.set_initial(jets, opti.value(raw_jet, opti.initial()))
    opti.subject_to(jets == raw_jet)
    values_at = fn.map(n_s)(jets)
    opti.subject_to(opti.bounded(np.tile(lower, (1, n_s)), values_at, np.tile(upper, (1, n_s))))
    # the snap on the equal intervals alone (the extra samples leave the objective)
    snap_basis = (
        _basis(n, sample_taus(task), 4, nodes)[4] if extra is not None and len(extra) else basis[4]
    )
    snap = ca.sumsqr(p_all @ snap_basis.T) / snap_basis.shape[0]
    if axis_ref:
        snap += ca.sumsqr(d_all @ snap_basis.T) / snap_basis.shape[0]
    if task.duration is None:
        weight = SMOOTHNESS_WEIGHT
        if t_bounds is not None:
            # a stage: the snap's weight at most SMOOTHNESS_SHARE of the duration at its
            # start (a problem-2 curve of order 6 through a via point has a snap of 1e8
            # and more: the least time would drown in it)
            t0, snap0 = (float(v) for v in opti.value(ca.vertcat(duration, snap), opti.initial()))
            weight = min(weight, SMOOTHNESS_SHARE * t0 / max(snap0, 1e-12))
        opti.minimize(duration + weight * snap)
    else:
        opti.minimize(snap / 1e4)
    opti.solver(
        "ipopt",
        {"print_time": False},
        {
            "print_level": 0,
            "sb": "yes",
            "max_iter": max_iterations or opts["max_iterations"],
            "tol": 1e-6,
            "mu_strategy": "adaptive",
            "hessian_approximation": HESSIAN,
        },
    )
    start = time.perf_counter()
    try:
        sol = opti.solve()
        status, values = "solved", sol.value
        stats = sol.stats()
    except RuntimeError:
        values = opti.debug.value
        stats = opti.stats()
        status = str(stats.get("return_status", "failed"))
    solve_time = time.perf_counter() - start
    t_final = float(values(duration)) if task.duration is None else float(task.duration)
    p_val = np.asarray(values(p_all)).reshape(3, n)
    times = t_final * nodes
    points = [{"t": float(times[i]), "p": p_val[:, i].tolist()} for i in range(n)]
    if axis_ref:
        d_val = np.asarray(values(d_all)).reshape(3, n)
        d_val = d_val / np.linalg.norm(d_val, axis=0)
        for i in range(n):
            points[i]["r"] = d_val[:, i].tolist()
    result = Plan(
        status=status,
        duration=t_final,
        points=points,
        solve_time=solve_time,
        iterations=int(stats.get("iter_count", -1)),
        samples=int(n_s),
    )
    result.check = check_plan(task, sc, result)
    return result


def worst_taus(
    task: Task, sc: Scenario, result: Plan, allowance: float, rate_hz: float = CHECK_RATE_HZ
) -> np.ndarray:
    """The normalised times where the plan's own constraints (``sample_function``,
    with ``allowance``), evaluated densely on the plan's curves, leave their bounds by
    more than ``EXTRA_TOLERANCE`` relative to the bound: in every
    interval of times where one of them does, the time it does most. Between the
    samples the curves' high derivatives (problem 2's demand follows p*'s sixth) can
    swing past the bounds; these times, added as samples, constrain them there."""
    prob = problem_of(task.problem)
    slots = _slots(task)
    n_dense = max(2, int(result.duration * rate_hz) + 1)
    taus = np.linspace(0.0, 1.0, n_dense)
    basis = _basis(len(slots), taus, prob.jet_order, _nodes(task, slots))
    p_val = ca.DM(np.array([pt["p"] for pt in result.points]).T)
    d_val = (
        ca.DM(np.array([pt["r"] for pt in result.points]).T) if prob.has_axis_reference else None
    )
    jets = np.asarray(_raw_jets(basis, p_val, d_val, 1.0 / result.duration))
    fn, lower, upper = sample_function(task, sc, allowance)
    values = np.asarray(fn.map(n_dense)(jets))
    tol = EXTRA_TOLERANCE * np.maximum(
        1e-6,
        np.maximum(
            np.abs(np.where(np.isfinite(lower), lower, 0)),
            np.abs(np.where(np.isfinite(upper), upper, 0)),
        ),
    )
    excess = np.maximum(lower - values, values - upper) - tol  # (rows, n_dense)
    picked: set[int] = set()
    for row in excess:
        bad = row > 0
        if not bad.any():
            continue
        # the contiguous runs of violated times, and each run's worst time
        edges = np.flatnonzero(np.diff(np.r_[0, bad.astype(int), 0]))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            picked.add(int(a + np.argmax(row[a:b])))
    # one time for each cluster closer than a quarter of the samples' spacing
    kept: list[float] = []
    for tau in sorted(taus[i] for i in picked):
        if not kept or tau - kept[-1] > 0.25 / task.planner["samples"]:
            kept.append(float(tau))
    return np.array(kept)


def _clearance_function(task: Task, allowance: float) -> ca.Function:
    """(P, axis) -> the clearance constraints of one pose, each >= 0."""
    joint, axis = ca.SX.sym("P", 3), ca.SX.sym("a", 3)
    out = []
    ks = np.linspace(0.0, 1.0, task.planner["rod_points"])
    for lo, hi in task.boxes:
        for s in ks:
            q = joint - s * task.rod_length * axis
            out.append(
                signed_distance_squared(q, lo, hi)
                - (task.clearance + allowance + task.rod_radius) ** 2
            )
        out.append(
            signed_distance_squared(joint, lo, hi)
            - (task.clearance + allowance + task.uav_radius) ** 2
        )
    return ca.Function("clearance", [joint, axis], [ca.vertcat(*out)])


def planned_reference(task: Task, result: Plan):
    """The waypoint reference of a plan."""
    return waypoint_reference(task.problem, result.points, "rest", where="plan")


def planned_states(task: Task, sc: Scenario, result: Plan, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n times over the plan and the state x* (36 x n) the controller steers to there."""
    ref = planned_reference(task, result)
    times = np.linspace(0.0, result.duration, n)
    jets = ref.jet_matrix(task.problem, times)
    x = np.asarray(state_function(task.problem).map(n)(jets, sc.controller_params.vector()))
    return times, x


def rest_states(task: Task, sc: Scenario, ref, times: np.ndarray) -> np.ndarray:
    """The states (36 x N) of the bodies at rest at the reference's p* (and r*) at
    ``times``: every derivative of the jet set to zero (the swing ignored)."""
    prob = problem_of(task.problem)
    jets = ref.jet_matrix(task.problem, times)
    rest = np.zeros_like(jets)
    rest[0:3] = jets[0:3]
    if prob.has_axis_reference:
        k = 3 * (prob.jet_order + 1)
        rest[k : k + 3] = jets[k : k + 3]
    return np.asarray(
        state_function(task.problem).map(times.size)(rest, sc.controller_params.vector())
    )


def poses(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The joint (the UAV's centre of mass) and the rod axis r e3, (N, 3) each, of
    states x (36 x N)."""
    return x[_P].T, x[_AXIS].T


def clearance_of_states(task: Task, x: np.ndarray) -> dict[str, float]:
    """The least exact clearance of the rod and of the UAV to the task's boxes along
    states x (36 x N: a plan's x* or a flown log's true state), and its sample."""
    joint, axis = poses(x)
    c = body_clearance(joint, axis, task.boxes, task.rod_length, task.rod_radius, task.uav_radius)
    rod, uav = c["rod"].min(axis=1), c["uav"].min(axis=1)
    both = np.minimum(rod, uav)
    k = int(np.argmin(both))
    return {"min": float(both[k]), "index": k, "rod": float(rod.min()), "uav": float(uav.min())}


def check_plan(task: Task, sc: Scenario, result: Plan) -> dict[str, Any]:
    """The plan's reference evaluated densely (``CHECK_RATE_HZ``): the least clearance
    of each body (exact signed distances), the rotors' margin to their band, the joint
    torque, the tilts and speeds, and what binds least."""
    ref = planned_reference(task, result)
    n = max(2, int(result.duration * CHECK_RATE_HZ) + 1)
    times, x = planned_states(task, sc, result, n)
    pv = sc.controller_params.vector()
    out: dict[str, Any] = {"samples": n}
    if task.boxes:
        # the bodies where the planner places them: by the flatness maps, or (swing
        # false) at rest at p*, and then also where the flatness maps put them
        placed = x if task.planner["swing"] else rest_states(task, sc, ref, times)
        c = clearance_of_states(task, placed)
        out.update(
            min_clearance_m=c["min"],
            min_clearance_t_s=float(times[c["index"]]),
            min_clearance_rod_m=c["rod"],
            min_clearance_uav_m=c["uav"],
        )
        if not task.planner["swing"]:
            swing = clearance_of_states(task, x)
            out.update(
                min_clearance_with_swing_m=swing["min"],
                min_clearance_with_swing_t_s=float(times[swing["index"]]),
            )
    need = demand(task.problem, ref, sc.gains, pv, times, sc.vehicle)
    if sc.vehicle is not None:
        least, most = need["rotor_thrust_range"]
        out["rotor_margin_N"] = float(
            min((least - sc.vehicle.thrust_min_N).min(), (sc.vehicle.thrust_max_N - most).min())
        )
        out["rotor_thrust_range_N"] = [float(least.min()), float(most.max())]
        if need["joint_torque"].size:
            out["joint_torque_max_Nm"] = float(need["joint_torque"].max())
    out["body_rate_max_rad_s"] = float(need["body_rate"].max())
    out["uav_tilt_max_deg"] = float(np.degrees(np.arccos(np.clip(x[_THRUST_Z].min(), -1, 1))))
    out["rod_tilt_max_deg"] = float(np.degrees(np.arccos(np.clip(x[_AXIS[2]].min(), -1, 1))))
    out["speed_max_m_s"] = float(
        max(np.linalg.norm(x[_V], axis=0).max(), np.linalg.norm(x[_v], axis=0).max())
    )
    return out


def binding(task: Task, sc: Scenario, check: dict[str, Any]) -> list[str]:
    """The limits the checked plan violates, each named with its value."""
    lim, found = task.limits, []
    if "min_clearance_m" in check and check["min_clearance_m"] < task.clearance - 1e-3:
        found.append(
            f"clearance_m: the bodies come within {check['min_clearance_m']:.3g} m of an "
            f"obstacle at t = {check['min_clearance_t_s']:.3g} s (wanted {task.clearance:g} m)"
        )
    if sc.vehicle is not None and check.get("rotor_margin_N", 0.0) < 0:
        found.append(
            f"vehicle.rotors: a rotor must push {check['rotor_thrust_range_N']} N, beyond "
            f"[{sc.vehicle.thrust_min_N:g}, {sc.vehicle.thrust_max_N:g}] N"
        )
    if (
        sc.vehicle is not None
        and check.get("joint_torque_max_Nm", 0.0) > sc.vehicle.joint_torque_max_Nm
    ):
        found.append(
            f"vehicle.joint.torque_max_Nm: the joint must give {check['joint_torque_max_Nm']:.3g} "
            f"N m, beyond {sc.vehicle.joint_torque_max_Nm:g}"
        )
    for key in ("uav_tilt_max_deg", "rod_tilt_max_deg", "speed_max_m_s"):
        if check[key] > lim[key] * 1.01:
            found.append(f"limits.{key}: reaches {check[key]:.3g}, beyond {lim[key]:g}")
    return found


__all__ = [
    "Plan",
    "binding",
    "check_plan",
    "clearance_of_states",
    "plan",
    "planned_reference",
    "planned_states",
    "poses",
    "sample_function",
    "state_function",
]
