"""The controller FMU's built-in curve reference (``reference.type: waypoints``,
``bspline``, ``samples``): the curve's polynomial pieces, their starts, middles and
Taylor coefficients as tunable parameters ``reference.piece_<i>.*``, evaluated by
``rodlift_drake.model.references.piecewise_jet_function`` (generated C in the FMU).

Independent routes:
- the reference jet against Drake's trajectory derivatives: the waypoint curves as
  Drake ``PiecewisePolynomial`` (``MinimumSnapSpline.to_piecewise_polynomial``), a
  B-spline as Drake's ``BsplineTrajectory``, each through ``EvalDerivative`` (the
  pieces' coefficients come from the curves' own evaluation, not Drake's); before
  and after the curve, the hold is Drake's value at that end with every derivative 0;
- the FMU's command (FMI 2.0 and 3.0) against the Python controller
  ``feedback_function(..., jet_input=True)`` fed the curve's ``jet_vector``, and its
  exact derivatives in the curve's parameters against central differences of its
  own outputs;
- the closed loop of the plant and controller FMUs against the Drake Diagram run of
  ``diagrams/waypoints_manipulator.yaml`` (a sampled-data loop: the first-order bound
  of tests/test_fmu_cosim.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fmu_helpers import built_fmu, scenario
from helpers import random_state
from rodlift_drake.model.functions import check_laws, feedback_function
from rodlift_drake.model.problems import problem_of
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_fmu.access import FmuInstance
from rodlift_fmu.build import curve_reference
from rodlift_fmu.codegen import controller_reference

slow = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
WAYPOINTS = scenario("waypoints_manipulator")
#: relative to max(1, |jet|); measured 3.9e-12 (problem 1's waypoints), 5.1e-10 (problem
#: 2's, degree 13: the same against the curve's own evaluation, the Taylor polynomial
#: about a piece's middle losing digits in the high derivatives at the piece's ends) and
#: 3.1e-16 (B-spline)
JET_TOL = {"waypoints": 2e-11, "waypoints_slung": 2e-9, "bspline": 1e-15}
#: the FMU's command against the Python controller, relative; measured 3.7e-13 (the
#: pieces' Taylor polynomials against the waypoint curve's own evaluation)
COMMAND_TOL = 1.5e-12
#: exact derivatives against central differences (step 1e-6), relative; measured 4.6e-10
DERIVATIVE_TOL = 2e-9
OUTPUTS = ["u", "V", "W", "position_error"]


def _bspline_manipulator() -> dict:
    """Problem 1 on a B-spline of order 8 over [0, 10] (10 control points: two interior
    knots), the rod tilting on the way."""
    points = [[0, 0, 1]] * 4 + [[1, 0, 1.2], [2, 1, 1]] + [[2, 1, 1]] * 4
    axes = [[0, 0, 1]] * 4 + [[0.3, 0, 1], [0, 0.3, 1]] + [[0, 0, 1]] * 4
    return {
        "problem": "manipulator",
        "duration": 8.0,
        "reference": {
            "type": "bspline",
            "order": 8,
            "span": [0.0, 10.0],
            "control_points": [{"p": p, "r": r} for p, r in zip(points, axes, strict=True)],
        },
        "initial_state": {"type": "equilibrium"},
    }


def _drake_route(sc) -> tuple[TrajectoryReference, float, float]:
    """The scenario's curves as Drake trajectories (jets by ``EvalDerivative``) and
    their span."""
    ref = sc.reference
    curves = [c for c in (ref.position, ref.axis) if c is not None]
    if hasattr(ref.position, "to_piecewise_polynomial"):
        drake = [c.to_piecewise_polynomial() for c in curves]
    else:
        drake = [c.trajectory for c in curves]
    position, axis = drake[0], (drake[1] if len(drake) > 1 else None)
    return TrajectoryReference(position, axis), position.start_time(), position.end_time()


def _held(drake: TrajectoryReference, problem: str, t: float) -> np.ndarray:
    """The hold at the curve's end t: Drake's value there, every derivative 0."""
    order = problem_of(problem).jet_order
    values = [v for v in drake.jets(t, 0) if v is not None]
    jet = np.zeros((len(values), order + 1, 3))
    for i, v in enumerate(values):
        jet[i, 0] = v[0]
    return jet.reshape(-1)


@pytest.mark.parametrize("kind", ["waypoints", "waypoints_slung", "bspline"])
def test_built_in_curve_jet_equals_drake_derivatives(kind):
    """The jet function the controller FMU compiles, with the parameters it starts
    with, at times inside every piece, at the breaks and in the holds before and after
    the curve, against Drake's derivatives of the same curves (module docstring);
    problem 1 (p* and r*) on waypoints and a B-spline, problem 2 (p* to order 6,
    degree 13) on waypoints."""
    data = {
        "waypoints": WAYPOINTS,
        "waypoints_slung": scenario("waypoints_slung"),
        "bspline": _bspline_manipulator(),
    }[kind]
    sc = load_scenario(data)
    curve = curve_reference(sc)
    order = problem_of(sc.problem).jet_order
    fn = controller_reference(sc.problem, order, (curve.degree, curve.pieces))
    rp = curve.vector()
    drake, t0, t1 = _drake_route(sc)
    bounds = [*curve.starts, curve.end]
    assert np.allclose([bounds[0], bounds[-1]], [t0, t1])
    times = [
        a + f * (b - a)
        for a, b in zip(bounds[:-1], bounds[1:], strict=True)
        for f in (0.0, 0.1, 0.5, 0.93)
    ]
    times += [t1]
    holds = [t0 - 1.0, t0 - 1e-3, t1 + 1e-3, t1 + 3.0]
    worst = 0.0
    for t in times + holds:
        got = np.asarray(fn(t, rp)).reshape(-1)
        if t0 <= t <= t1:
            want = drake.jet_vector(sc.problem, t)
        else:
            want = _held(drake, sc.problem, t0 if t < t0 else t1)
        worst = max(worst, float(np.abs(got - want).max() / max(1.0, np.abs(want).max())))
    print(f"\n[{kind}] {curve.pieces} pieces of degree {curve.degree}: max rel |jet - Drake| "
          f"= {worst:.3g}")  # fmt: skip
    assert worst <= JET_TOL[kind]


@pytest.fixture(scope="module")
def waypoint_fmus():
    return {
        (c, v): built_fmu(WAYPOINTS, c, v)
        for c, v in (("controller", 2), ("controller", 3), ("plant", 2))
    }


def _python_outputs(sc, x: np.ndarray, jet: np.ndarray) -> np.ndarray:
    fb = feedback_function(sc.problem, check_laws(sc.problem, sc.laws), sc.cascade, jet_input=True)
    out = fb(x, jet, sc.gains, sc.controller_params.vector())
    return np.concatenate([np.asarray(o).reshape(-1) for o in out[:4]])


def _shift(inst: FmuInstance, names: list[str], delay: float) -> None:
    """Move the built-in curve ``delay`` later: every start, middle and the end."""
    for n in names:
        if n.endswith((".start", ".middle")) or n == "reference.end":
            inst.set(n, [inst.port(n).start[0] + delay])


@slow
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_controller_fmu_command_with_the_curve(waypoint_fmus, fmi_version):
    """The FMU's outputs (Model Exchange, its built-in curve) at random states and times
    in the holds and in every piece, against the Python controller fed the curve's jet;
    then with the curve moved 0.5 s later through its tunable parameters (the jet at
    t - 0.5); then the exact derivatives of u in piece 0's coefficients (directional;
    FMI 3.0 also adjoint) against central differences of the FMU's u."""
    sc = load_scenario(WAYPOINTS)
    rng = np.random.default_rng(7)
    path = waypoint_fmus[("controller", fmi_version)]
    worst = 0.0
    times = [0.0, 0.7, 1.0, 2.2, 3.9, 4.6, 6.0, 7.5, 9.0, 11.0]
    for delay in (0.0, 0.5):
        inst = FmuInstance(path, "me", f"curve{delay}")
        names = [n for n in inst.ports if n.startswith("reference.")]
        _shift(inst, names, delay)  # before initialization: a start value like any other
        inst.start()
        for t in times:
            x = random_state(sc.problem, sc.controller_params, rng)
            inst.set_time(t)
            inst.set("x", x)
            got = np.concatenate([inst.get(n) for n in OUTPUTS])
            want = _python_outputs(sc, x, sc.reference.jet_vector(sc.problem, t - delay))
            worst = max(worst, float(np.abs(got - want).max() / max(1.0, np.abs(want).max())))
        inst.close()
    print(f"\n[FMI {fmi_version}] max rel |FMU outputs - Python controller| = {worst:.3g}")
    assert worst <= COMMAND_TOL
    # exact derivatives in the curve's parameters at t = 2.2 s (piece 0, [1, 4] s)
    inst = FmuInstance(path, "cs", "curve_cs").start()
    inst.do_step(0.0, 2.2)  # Co-Simulation: tunable parameters may change between steps
    inst.set("x", random_state(sc.problem, sc.controller_params, rng))
    knowns = [n for n in names if n.startswith("reference.piece_0.c_")][::7]
    step, gap = 1e-6, 0.0
    jac = inst.jacobian(["u"], knowns)
    if fmi_version == 3:  # the adjoint products, row by row, as the Jacobian's rows
        n_u = jac.shape[0]
        rows = np.array([inst.adjoint(["u"], knowns, e) for e in np.eye(n_u)])
        jac = np.hstack([jac, rows])
        knowns = knowns + knowns
    for j, n in enumerate(knowns):
        value = inst.port(n).start[0]
        diffs = []
        for sign in (1.0, -1.0):
            inst.set(n, [value + sign * step])
            diffs.append(inst.get("u"))
        inst.set(n, [value])
        fd = (diffs[0] - diffs[1]) / (2 * step)
        gap = max(gap, float(np.abs(jac[:, j] - fd).max() / max(1.0, np.abs(fd).max())))
    print(f"[FMI {fmi_version}] max rel |du/d(reference) - central difference| = {gap:.3g}")
    assert gap <= DERIVATIVE_TOL
    inst.close()


#: the closed loop: a 5 s run (the hold, the first break at 1 s, piece [1, 4] s and the
#: break at 4 s), 1 ms steps, samples every 10 ms as Drake's log
LOOP_DURATION, LOOP_STEP, LOOP_LOG = 5.0, 1e-3, 10
#: the first-order bound of the sampled-data loop, max |e_h - e_Drake| <= C h
#: (tests/test_fmu_cosim.py measures C = 27 m/s on the paper's scenario, its 2 m initial
#: error); measured here 0.125 m/s (0.5 m initial error, a slow curve)
C_TOL = 0.4
#: max |x - x_Drake| over the 36 numbers at 1 ms (the same O(h)); measured 1.0e-3
X_TOL = 3e-3


def _gauss_seidel(plant_path, ctrl_path, step: float, n: int, every: int) -> np.ndarray:
    """The plant and controller FMUs (Co-Simulation) in a Gauss-Seidel loop: the plant's
    x at t_k to the controller, its u to the plant, both step. Returns the controller's
    position_error (3) and the plant's x (36) at every ``every``-th point."""
    plant = FmuInstance(plant_path, "cs", "plant").start()
    ctrl = FmuInstance(ctrl_path, "cs", "ctrl").start()
    out = []
    for k in range(n + 1):
        x = plant.get("x")
        ctrl.set("x", x)
        if k % every == 0:
            out.append(np.concatenate([ctrl.get("position_error"), x]))
        if k == n:
            break
        plant.set("u", ctrl.get("u"))
        t = k * step
        plant.do_step(t, step)
        ctrl.do_step(t, step)
    plant.close()
    ctrl.close()
    return np.array(out).T


@slow
def test_closed_loop_of_the_fmus_follows_the_drake_diagram(waypoint_fmus):
    """Plant FMU + controller FMU (its built-in waypoint curve) at a 1 ms step against
    the Drake Diagram run of the same scenario: the tracking error within the
    sampled-data loop's first-order bound C h, and halving h halves the deviation (the
    co-simulation converges to the Drake loop: what is left at 1 ms is the sampling)."""
    data = {**WAYPOINTS, "duration": LOOP_DURATION}
    drake = simulate(data)
    e0 = drake.logs["position_error_norm"].reshape(-1)
    n = int(round(LOOP_DURATION / LOOP_STEP))
    paths = waypoint_fmus[("plant", 2)], waypoint_fmus[("controller", 2)]
    devs = []
    for h, every in ((LOOP_STEP, LOOP_LOG), (LOOP_STEP / 2, 2 * LOOP_LOG)):
        run = _gauss_seidel(*paths, h, int(round(LOOP_DURATION / h)), every)
        assert run.shape[1] == e0.size == n // LOOP_LOG + 1
        e = np.linalg.norm(run[:3], axis=0)
        devs.append(float(np.max(np.abs(e - e0))))
        if h == LOOP_STEP:
            x_gap = float(np.max(np.abs(run[3:] - drake.logs["x"])))
    ratio = devs[0] / devs[1]
    print(f"\nmax |e - e_Drake| = {devs[0]:.4g} m at h = 1 ms ({devs[0] / LOOP_STEP:.3g} m/s "
          f"x h), {devs[1]:.4g} m at 0.5 ms (ratio {ratio:.3f}); max |x - x_Drake| = "
          f"{x_gap:.3g}; initial error {e0[0]:.3g} m")  # fmt: skip
    assert devs[0] <= C_TOL * LOOP_STEP
    assert x_gap <= X_TOL
    assert 1.8 <= ratio <= 2.2
