"""``rodlift plan``: the clearances, the task's validation, the planner's curves and
a small plan, each against an independent route (named in each docstring)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import yaml

from rodlift_drake.cli import main
from rodlift_drake.errors import ScenarioError
from rodlift_drake.planning import planner
from rodlift_drake.planning.clearance import (
    body_clearance,
    box_signed_distance,
    segment_box_distance,
    signed_distance_squared,
)
from rodlift_drake.planning.task import load_task, parse_task
from rodlift_drake.scenario import load_scenario
from rodlift_drake.waypoints import waypoint_reference

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "diagrams" / "vehicle_manipulator_robust.yaml"
WINDOW = ROOT / "diagrams" / "tasks" / "window.yaml"
LO, HI = np.array([0.0, -0.5, 0.2]), np.array([1.0, 0.5, 2.0])


def _surface_points(lo: np.ndarray, hi: np.ndarray, n: int) -> np.ndarray:
    """A grid of n x n points on each of the box's six faces."""
    pts = []
    for k in range(3):
        i, j = [a for a in range(3) if a != k]
        u, v = np.meshgrid(np.linspace(lo[i], hi[i], n), np.linspace(lo[j], hi[j], n))
        for side in (lo[k], hi[k]):
            face = np.empty((u.size, 3))
            face[:, i], face[:, j], face[:, k] = u.ravel(), v.ravel(), side
            pts.append(face)
    return np.vstack(pts)


def test_segment_distance_against_brute_force_sampling():
    """Brute force: 801 points along each segment against a 201 x 201 grid on each face
    of the box (the least pairwise distance, by a k-d tree; a point inside the box has a negative
    distance, its depth, the least distance to the face grid). Measured: 1.5e-3 m at
    most, the grids' spacing (1 cm on the faces, up to 0.7 cm on the segments) with
    the sampled minimum always above the exact one."""
    rng = np.random.default_rng(3)
    from scipy.spatial import cKDTree

    surface = cKDTree(_surface_points(LO, HI, 201))
    a = rng.uniform(-1.5, 2.5, (40, 3))
    b = rng.uniform(-1.5, 2.5, (40, 3))
    exact, s = segment_box_distance(a, b, LO, HI)
    s_grid = np.linspace(0.0, 1.0, 801)
    errors, inside_cases = [], 0
    for i in range(len(a)):
        q = a[i] + s_grid[:, None] * (b[i] - a[i])
        inside = np.all((q > LO) & (q < HI), axis=1)
        d = surface.query(q)[0]  # each sampled point's least distance to the face grid
        d = np.where(inside, -d, d)
        brute = d.min()
        inside_cases += bool(inside.any())
        assert brute >= exact[i] - 1e-9  # sampling only finds points farther away
        errors.append(brute - exact[i])
        # the nearest point is where the exact distance is
        q_star = a[i] + s[i] * (b[i] - a[i])
        assert box_signed_distance(q_star, LO, HI) == pytest.approx(exact[i], abs=1e-12)
    assert 3 <= inside_cases < len(a)  # both kinds covered
    assert max(errors) < 4e-3  # measured 1.5e-3


def test_clearance_constraint_is_the_squared_distance_and_c1():
    """The constraint's smooth form against the exact signed distance (squared, signed)
    at random points, and its gradient against central finite differences (C^1: the
    one-sided limits agree, so differences of step 1e-6 match to 1e-6)."""
    rng = np.random.default_rng(5)
    q = ca.SX.sym("q", 3)
    g = ca.Function("g", [q], [signed_distance_squared(q, LO, HI)])
    dg = ca.Function("dg", [q], [ca.gradient(signed_distance_squared(q, LO, HI), q)])
    for point in rng.uniform(-1.0, 2.5, (300, 3)):
        d = box_signed_distance(point, LO, HI)
        assert float(g(point)) == pytest.approx(np.sign(d) * d**2, abs=1e-14)
        h = 1e-6
        fd = [(float(g(point + h * e)) - float(g(point - h * e))) / (2 * h) for e in np.eye(3)]
        assert np.allclose(np.asarray(dg(point)).ravel(), fd, atol=1e-6)


def test_body_clearance_subtracts_the_radii():
    """A hand-placed pose: the joint 0.5 m above a floor box, the rod hanging 0.3 m: the
    rod's tip is 0.2 m above it, less its radius; the UAV's centre 0.5 m, less its."""
    box = (np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 0.0]))
    c = body_clearance(
        np.array([[0.0, 0.0, 0.5]]), np.array([[0.0, 0.0, 1.0]]), [box], 0.3, 0.02, 0.25
    )
    assert c["rod"][0, 0] == pytest.approx(0.2 - 0.02, abs=1e-12)
    assert c["uav"][0, 0] == pytest.approx(0.5 - 0.25, abs=1e-12)


def _task(**changes) -> dict:
    data = yaml.safe_load(WINDOW.read_text())
    data["base"] = str(BASE)
    for key, value in changes.items():
        data[key] = value
    return data


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"obstacles": [{"min": [1.0, 0.0, 0.0], "max": [0.5, 1.0, 1.0]}]}, "obstacles.0: min[0]"),
        ({"bodies": {"rod": {"length_m": 1.0, "radius_m": -0.01}}}, "bodies.rod.radius_m"),
        ({"bodies": {"rod": {"length_m": 1.0}, "uav": {"radius_m": -1}}}, "bodies.uav.radius_m"),
        ({"clearance_m": -0.1}, "clearance_m"),
        ({"duration": "soon"}, "duration"),
        ({"start": {"p": [0.0, 0.0]}}, "start.p"),
        ({"limits": {"rod_tilt_max_deg": 95}}, "limits.rod_tilt_max_deg"),
        ({"base": "/nonexistent.yaml"}, "base"),
    ],
)
def test_bad_task_names_the_key(changes, key):
    """Each malformed entry is refused with its key in the message (the message read
    directly)."""
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.").replace("[", r"\[")):
        parse_task(_task(**changes))


def test_start_inside_an_obstacle_and_short_rod_are_refused():
    """The start's bodies (placed by h, as the controller places them) inside a box, a
    goal too close to one and a rod shorter than the plant's l: refused before any
    solve, naming the key."""
    sc = load_scenario(BASE)
    box = {"min": [-0.3, -0.3, 0.0], "max": [0.3, 0.3, 0.6]}  # the hanging rod's lower half
    with pytest.raises(ScenarioError, match=r"start: the rod and obstacles\.0 overlap"):
        planner.plan(parse_task(_task(obstacles=[box])), sc)
    near = {"min": [4.27, -1.0, 0.0], "max": [5.0, 1.0, 3.0]}  # 0.02 m from the UAV
    with pytest.raises(ScenarioError, match=r"goal: the UAV and obstacles\.0 are 0\.02 m"):
        planner.plan(parse_task(_task(obstacles=[near])), sc)
    short = {"rod": {"length_m": 0.4}}
    with pytest.raises(ScenarioError, match=r"bodies\.rod\.length_m = 0\.4 m is shorter"):
        planner.plan(parse_task(_task(bodies=short)), sc)


def test_too_narrow_an_opening_exits_2_naming_it(tmp_path, capsys):
    """A window 0.1 m wide (less than the rod's 0.04 m diameter plus twice 0.05 m): exit
    2, nothing written, the message names the boxes and both widths."""
    data = _task()
    data["obstacles"][0]["max"][1] = -0.05
    data["obstacles"][1]["min"][1] = 0.05
    path = tmp_path / "narrow.yaml"
    path.write_text(yaml.safe_dump(data))
    code = main(["plan", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert "obstacles.0 and obstacles.1" in err and "0.1 m wide" in err and "0.14 m" in err
    assert not (tmp_path / "out").exists()


def test_the_curves_are_the_waypoint_reference_scaled_in_time():
    """The planner's jets (the unit-value basis on normalised times, scaled by T^-k)
    against ``waypoint_reference`` built directly on the same points at times T tau_i
    (its own spline solve): equal to 1e-9 relative (measured 3e-12)."""
    rng = np.random.default_rng(11)
    n, duration = 6, 3.7
    taus = (np.arange(25) + 0.5) / 25
    basis = planner._basis(n, taus, 4)
    p = rng.normal(size=(3, n))
    d = rng.normal(size=(3, n)) * 0.2 + np.array([[0.0], [0.0], [1.0]])
    d /= np.linalg.norm(d, axis=0)
    raw = np.asarray(planner._raw_jets(basis, ca.DM(p), ca.DM(d), 1 / duration))
    points = [{"t": duration * i / (n - 1), "p": p[:, i], "r": d[:, i]} for i in range(n)]
    ref = waypoint_reference("manipulator", points)
    mine_p = raw[:15].T.reshape(-1, 5, 3)
    theirs_p = ref.position.jets(duration * taus, 4)
    theirs_d = ref.axis.jets(duration * taus, 4)
    scale = np.abs(theirs_p).max(axis=(0, 2))[None, :, None]
    assert np.max(np.abs(mine_p - theirs_p) / scale) < 1e-9
    assert np.max(np.abs(raw[15:].T.reshape(-1, 5, 3) - theirs_d)) < 1e-9


SMALL = {
    "name": "small",
    "problem": "manipulator",
    "base": str(BASE),
    "start": {"p": [0.0, 0.0, 1.0]},
    "goal": {"p": [2.5, 0.0, 1.0]},
    "duration": "free",
    "bodies": {"rod": {"length_m": 1.0}},
    "obstacles": [  # a 0.9 m high slot in a wall at x = 1.25 (y unbounded here: a slab)
        {"min": [1.2, -3.0, 0.0], "max": [1.3, 3.0, 0.55]},
        {"min": [1.2, -3.0, 1.45], "max": [1.3, 3.0, 3.0]},
    ],
    "planner": {"points": 5, "samples": 32, "rod_points": 8, "refinements": 1},
}


@pytest.fixture(scope="module")
def small_plan():
    task = parse_task(SMALL)
    sc = load_scenario(BASE)
    return task, sc, planner.plan(task, sc)


def test_a_small_plan_solves_and_meets_its_limits_densely(small_plan):
    """A slot lower than the rod (0.9 m against 1.25 m of rod and UAV hanging): IPOPT
    solves, and the planned reference re-checked by independent routes on a 1 kHz grid
    of its own evaluation (``WaypointReference``, not the planner's basis): the exact
    golden-section clearance of the rod and the UAV to both boxes, the scenario's own
    feasibility check (``check_demand``: rotors, joint, body rates; the paper's
    conditions), and the tilts and speeds of the state h(y*). Measured: T 2.6 s,
    clearance 0.051 m, rod tilt 49 deg, rotor margin 1.15 N."""
    task, sc, result = small_plan
    assert result.status == "solved"
    c = result.check
    assert c["min_clearance_m"] >= task.clearance - planner.REFINE_TOLERANCE_M
    assert c["rod_tilt_max_deg"] > 40  # it had to tilt: 0.9 m < 1.25 m
    assert c["rotor_margin_N"] >= task.limits["rotor_margin_N"] - 0.05
    assert c["uav_tilt_max_deg"] <= task.limits["uav_tilt_max_deg"] * 1.01
    assert c["speed_max_m_s"] <= task.limits["speed_max_m_s"] * 1.01
    assert planner.binding(task, sc, c) == []
    # the run's own check, on the written scenario
    from rodlift_drake.planning.cli import planned_scenario

    load_scenario(planned_scenario(task, result)).check_feasibility()


def test_the_state_puts_the_bodies_where_the_reference_says(small_plan):
    """The state h(y*) the clearance is measured on, against the reference read
    directly: its rod axis is r* (the jet's r block), the rod's centre of mass
    P - l r e3 is p*, at 50 times (to 1e-12)."""
    task, sc, result = small_plan
    times, x = planner.planned_states(task, sc, result, 50)
    joint, axis = planner.poses(x)
    ref = planner.planned_reference(task, result)
    jets = ref.jet_matrix("manipulator", times)
    l_rod = sc.controller_params.vector()[7]
    assert np.max(np.abs(axis - jets[15:18].T)) < 1e-12
    assert np.max(np.abs(joint - l_rod * axis - jets[0:3].T)) < 1e-12


def _flown(log: Path) -> dict[str, np.ndarray]:
    with log.open() as fh:
        rows = list(csv.reader(fh))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(head)}


@pytest.mark.slow
def test_the_window_task_planned_and_flown(tmp_path):
    """``rodlift plan`` on the shipped window task, then ``rodlift simulate`` of its
    scenario (the robust controller on the 1.7 kg carrier, the diagram engine): the
    true state's bodies (the plant's log, not the plan) keep a positive clearance from
    the wall (exact distances), every rotor within [thrust_min, thrust_max], and the
    rod's centre of mass ends within 1 cm of the goal; the run's own summary reports
    the same least clearance; the plan's animation, opened in headless Chromium,
    shows the four boxes and lasts the plan. Measured: plan 4.23 s long, planned
    clearance 0.0555 m; flown clearance 0.0557 m, rotors 2.4 to 6.5 N of [0, 8.5],
    final error 0.22 mm."""
    out = tmp_path / "plan"
    assert main(["plan", str(WINDOW), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "plan.json").read_text())
    assert summary["status"] == "solved"
    assert summary["min_clearance_m"] >= 0.05 - planner.REFINE_TOLERANCE_M
    assert (out / "plan.png").stat().st_size > 10_000
    flown = tmp_path / "flown"
    assert main(["simulate", str(out / "scenario.yaml"), "--out", str(flown), "--quiet"]) == 0
    log = _flown(flown / "log.csv")
    task = load_task(WINDOW)
    joint = np.stack([log[f"P_{c}"] for c in "xyz"], axis=1)
    axis = np.stack([log[f"r_{i}3"] for i in (1, 2, 3)], axis=1)
    c = body_clearance(joint, axis, task.boxes, task.rod_length, task.rod_radius, task.uav_radius)
    assert min(c["rod"].min(), c["uav"].min()) > 0.0  # measured 0.0557 m
    run = json.loads((flown / "summary.json").read_text())
    assert run["min_clearance_m"] == pytest.approx(min(c["rod"].min(), c["uav"].min()), abs=1e-6)
    from browser_scene import in_view, open_scene

    scene = open_scene(out / "animation.html", tmp_path / "plan.png")
    assert scene["errors"] == [] and scene["names"]["obstacles"] == ["0", "1", "2", "3"]
    # the camera frames the path and the obstacles' parts near it: the three boxes
    # around the opening whole, the 2.6 m side wall in part (measured 8, 8, 8 and 4 of
    # 8 corners in view), the path whole
    in_sight = [sum(in_view(c) for c in box) for box in scene["obstacles_ndc"]]
    assert min(in_sight) >= 1 and sorted(in_sight)[1:] == [8, 8, 8]
    assert all(in_view(v) for v in scene["path_ndc"])
    assert abs(scene["duration"] - summary["duration_s"]) < 2.0 / 30
    rotors = np.stack([log[f"rotor_thrust_{i}"] for i in range(1, 5)])
    vehicle = load_scenario(BASE).vehicle
    assert rotors.min() >= vehicle.thrust_min_N and rotors.max() <= vehicle.thrust_max_N
    final = np.array([log[f"p_{c}"][-1] for c in "xyz"])
    assert np.linalg.norm(final - task.goal["p"]) < 0.01  # measured 4.0e-4 m


SLUNG_GAP = ROOT / "diagrams" / "tasks" / "slung_gap.yaml"


@pytest.mark.slow
def test_the_slung_gap_planned_and_flown_and_the_swing_matters(tmp_path):
    """Problem 2, the slung rod 0.13 m in front of a wall behind it
    (``diagrams/tasks/slung_gap.yaml``): ``rodlift plan`` solves within the limits
    (its dense check: the clearance, the rotors), and flown by the robust controller
    with the recovery law on the 1.7 kg carrier (the diagram engine) the true bodies keep a positive
    clearance (the run's summary, re-computed here from the plant's log by
    ``body_clearance``), every rotor within its band, the tracked point within 1 cm
    of the goal. The same task planned with the bodies placed at rest at p*
    (``planner.swing: false``): its own dense check finds the bodies clear, the
    flatness maps' placement (the swing) puts the rod into the wall, and flown, the
    collision guard stops the run (exit 3) naming the rod and the wall. Measured:
    plan 3.33 s long, clearance 0.062 m; flown 0.0615 m, rotors 2.2 to 6.27 N, final
    error 3.3 mm (the recovery law of the base); the swing ignored: 2.73 s,
    0.13 m believed, -0.075 m with the swing at 0.47 s, flown stopped at 0.347 s."""
    out = tmp_path / "plan"
    assert main(["plan", str(SLUNG_GAP), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "plan.json").read_text())
    assert summary["status"] == "solved"
    assert summary["min_clearance_m"] >= 0.05 - planner.REFINE_TOLERANCE_M
    assert summary["rotor_margin_N"] >= 0.0
    flown = tmp_path / "flown"
    assert main(["simulate", str(out / "scenario.yaml"), "--out", str(flown), "--quiet"]) == 0
    run = json.loads((flown / "summary.json").read_text())
    assert run["aborted"] is None and run["min_clearance_m"] > 0.0
    task = load_task(SLUNG_GAP)
    log = _flown(flown / "log.csv")
    joint = np.stack([log[f"P_{c}"] for c in "xyz"], axis=1)
    axis = np.stack([log[f"r_{i}3"] for i in (1, 2, 3)], axis=1)
    c = body_clearance(joint, axis, task.boxes, task.rod_length, task.rod_radius, task.uav_radius)
    assert min(c["rod"].min(), c["uav"].min()) == pytest.approx(run["min_clearance_m"], abs=1e-6)
    vehicle = load_scenario(task.base).vehicle
    assert run["rotor_thrust_min_N"] >= vehicle.thrust_min_N
    assert run["rotor_thrust_max_N"] <= vehicle.thrust_max_N
    assert run["position_error_final_m"] < 0.01
    # the swing ignored
    data = yaml.safe_load(SLUNG_GAP.read_text())
    data["base"] = str(SLUNG_GAP.parent / data["base"])
    data["planner"] = {**data.get("planner", {}), "swing": False}
    rest = parse_task(data)
    ignored = planner.plan(rest, load_scenario(rest.base))
    assert ignored.status == "solved"
    assert ignored.check["min_clearance_m"] >= 0.05 - planner.REFINE_TOLERANCE_M
    assert ignored.check["min_clearance_with_swing_m"] < 0.0
    from rodlift_drake.planning.cli import planned_scenario

    path = tmp_path / "ignored.yaml"
    path.write_text(yaml.safe_dump(planned_scenario(rest, ignored)))
    code = main(["simulate", str(path), "--out", str(tmp_path / "ignored"), "--quiet"])
    assert code == 3
    why = json.loads((tmp_path / "ignored" / "summary.json").read_text())["aborted"]
    assert why.startswith("the rod hit obstacles.0 at t = ")


def test_timed_via_points_are_passed_at_their_times():
    """A fixed 4 s move with a via point to pass at t = 1.5 s (no obstacles, 2 free
    points, 16 samples): the planned reference, evaluated by ``WaypointReference``
    (its own spline solve on the plan's points), passes the via point at 1.5 s (to
    1e-9 m, measured 1e-15) and is at rest at both ends; a timed via point with a free
    duration, times out of order and a mix of timed and untimed points are refused
    naming the key."""
    data = {
        "name": "via",
        "problem": "manipulator",
        "base": str(BASE),
        "start": {"p": [0.0, 0.0, 1.0]},
        "goal": {"p": [2.0, 0.0, 1.0]},
        "via": [{"p": [0.8, 0.6, 1.3], "t": 1.5}],
        "duration": 4.0,
        "bodies": {"rod": {"length_m": 1.0}},
        "planner": {"points": 2, "samples": 16},
    }
    task = parse_task(data)
    result = planner.plan(task, load_scenario(BASE))
    assert result.status == "solved"
    ref = planner.planned_reference(task, result)
    jets = ref.jet_matrix("manipulator", np.array([0.0, 1.5, 4.0]))
    assert np.allclose(jets[0:3, 1], [0.8, 0.6, 1.3], atol=1e-9)
    assert np.allclose(jets[0:3, 0], [0.0, 0.0, 1.0], atol=1e-9)
    assert np.allclose(jets[3:15, [0, 2]], 0.0, atol=1e-9)  # at rest at the ends
    assert [pt["t"] for pt in result.points][2] == pytest.approx(1.5)
    with pytest.raises(ScenarioError, match=r"via\.0\.t: a via point's time needs a fixed"):
        parse_task({**data, "duration": "free"})
    two = [{"p": [0.5, 0, 1], "t": 2.0}, {"p": [1, 0, 1], "t": 1.0}]
    with pytest.raises(ScenarioError, match=r"via\.1\.t = 1 s: the via points' times must"):
        parse_task({**data, "via": two})
    mixed = [{"p": [0.5, 0, 1], "t": 2.0}, {"p": [1, 0, 1]}]
    with pytest.raises(ScenarioError, match=r"via\.1\.t: give every via point a time or none"):
        parse_task({**data, "via": mixed})
