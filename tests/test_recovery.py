"""The recovery law (``laws: {recovery: true}``, ``rodlift_drake.model.recovery``).

- Off, the law choice and the controller are the paper's (the same hashable choice,
  hence the same cached functions).
- At the reference (y = y*(t) of the flatness maps) the recovery law and its Jacobian
  in y are the paper's law's. Independent route: the paper's controller, a separate
  expression graph.
- Anywhere else it is the paper's law with the gains of its schedule written out:
  the saturation levels scaled, and in problem 2 the UAV loop's kp, kd computed here in
  NumPy from the controller's U_3d^cl and its derivative (n_d = U/|U|, w_d =
  n_d x U'/|U|, eps = (1 - n.n_d) + |Pi(n)(varpi - w_d)|^2 / (2 kp)). Independent route:
  the paper's law evaluated with those constant gains in its gain vector.
- It enlarges the region: from a rod and a UAV tilted 60 deg at rest the paper's law
  diverges while the recovery law meets 5 cm and 5 deg (fused engine, 30 s).
- The Diagram and the fused engine integrate the same recovery loop. Independent route:
  the two engines.
- Bad input: a non-boolean ``laws.recovery`` and, in problem 2, recovery with a
  backstepping UAV loop are refused naming ``laws.recovery``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers import random_y
from rodlift_drake.errors import InvalidInput, ScenarioError, SimulationAborted
from rodlift_drake.model import recovery
from rodlift_drake.model.functions import check_laws, controller_function, flatness_function
from rodlift_drake.model.gains import GAIN_FIELDS
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate_summary

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ("manipulator", "slung")
ON = {"recovery": True}


def _paper_and_recovery(problem: str, outputs: tuple[str, ...] = ("v",)):
    paper = controller_function(problem, check_laws(problem, None), True, outputs)
    rescue = controller_function(problem, check_laws(problem, ON), True, outputs)
    return paper, rescue


def _scenario(problem: str):
    return load_scenario({"problem": problem, "duration": 1.0})


def test_recovery_off_is_the_paper_law_choice():
    """``recovery: false`` gives the very law choice of no key (so the same cached
    controller), ``recovery: true`` a different one; the scenario keeps it only when on."""
    for problem in PROBLEMS:
        assert check_laws(problem, {"recovery": False}) == check_laws(problem, None)
        assert check_laws(problem, ON) == (*check_laws(problem, None), ("recovery", "on"))
        key = check_laws(problem, {"recovery": False})
        assert controller_function(problem, key) is controller_function(
            problem, check_laws(problem, None)
        )
        off = load_scenario({"problem": problem, "duration": 1.0, "laws": {"recovery": False}})
        on = load_scenario({"problem": problem, "duration": 1.0, "laws": ON})
        assert off.laws == _scenario(problem).laws and "recovery" not in off.laws
        assert on.laws["recovery"] == "on"


@pytest.mark.parametrize("problem", PROBLEMS)
def test_recovery_law_and_its_jacobian_are_the_papers_at_the_reference(problem):
    """At y*(t) (t = 0.3, 1.7, 5.2 s on the paper's reference) v and dv/dy of the
    recovery law equal the paper's (measured: 1.5e-16 and 8.5e-14 relative)."""
    import casadi as ca

    sc = _scenario(problem)
    paper, rescue = _paper_and_recovery(problem)
    y = ca.SX.sym("y", 18)
    jet, gv, pv = ca.SX.sym("jet", paper.size1_in(1)), sc.gains, sc.controller_params.vector()
    jac = [ca.Function("j", [y, jet], [ca.jacobian(f(y, jet, gv, pv), y)]) for f in (paper, rescue)]
    star = flatness_function(problem)
    for t in (0.3, 1.7, 5.2):
        jv = sc.reference.jet_vector(problem, t)
        ys = np.asarray(star(jv, pv)[0]).ravel()
        v0, v1 = (np.asarray(f(ys, jv, gv, pv)).ravel() for f in (paper, rescue))
        J0, J1 = (np.asarray(j(ys, jv)) for j in jac)
        assert np.max(np.abs(v1 - v0)) <= 1e-15 * max(1.0, np.max(np.abs(v0)))
        assert np.max(np.abs(J1 - J0)) <= 5e-13 * max(1.0, np.max(np.abs(J0)))


def _gain(gv: np.ndarray, name: str) -> int:
    return GAIN_FIELDS.index(name)


@pytest.mark.parametrize("problem", PROBLEMS)
def test_recovery_law_is_the_paper_law_with_its_schedule_written_out(problem):
    """At 20 random points of Y (r^T n > 0.2 in problem 2) and random times the
    recovery law equals the paper's law whose gain vector carries the scaled
    saturation levels and, in problem 2, the UAV loop's kp, kd of the schedule
    computed here (measured: equal, 0; the schedule's phi at the points: 0.64-0.99)."""
    sc = _scenario(problem)
    rng = np.random.default_rng(7)
    outputs = ("v", "U3d", "U3d_dot") if problem == "slung" else ("v",)
    paper, rescue = _paper_and_recovery(problem, outputs)
    gv, pv = sc.gains, sc.controller_params.vector()
    worst, phis = 0.0, []
    for _ in range(20):
        y = random_y(problem, rng)
        jv = sc.reference.jet_vector(problem, rng.uniform(0, 8))
        out = rescue(y, jv, gv, pv)
        got = [np.asarray(o).ravel() for o in (out if isinstance(out, tuple | list) else [out])]
        g = np.array(gv, dtype=float)
        g[_gain(g, "position.sp")] *= recovery.POSITION_SATURATION
        g[_gain(g, "position.sv")] *= recovery.VELOCITY_SATURATION
        if problem == "slung":
            U, Ud = got[1], got[2]
            n, varpi = y[12:15], y[15:18]
            nd = U / np.linalg.norm(U)
            wd = np.cross(nd, Ud) / np.linalg.norm(U)
            kp, kd = g[_gain(g, "uav_attitude.kp")], g[_gain(g, "uav_attitude.kd")]
            e = varpi - wd
            e = e - n * (n @ e)
            eps = (1 - n @ nd) + e @ e / (2 * kp)
            phi = eps / (eps + recovery.ENERGY_SCALE)
            phis.append(phi)
            g[_gain(g, "uav_attitude.kp")] = kp * (1 + (recovery.KP_RATIO - 1) * phi)
            g[_gain(g, "uav_attitude.kd")] = kd * (1 + (recovery.KD_RATIO - 1) * phi)
        want = paper(y, jv, g, pv)
        want = np.asarray(want[0] if isinstance(want, tuple | list) else want).ravel()
        worst = max(worst, np.max(np.abs(got[0] - want)) / max(1.0, np.max(np.abs(want))))
    assert worst <= 1e-14  # a few round-offs
    if problem == "slung":  # the points exercise the schedule, not only its ends
        assert min(phis) < 0.9 and max(phis) > 0.5


@pytest.mark.slow  # 14 s
def test_recovery_enlarges_the_region_from_60_deg_tilts():
    """Rod and UAV tilted 60 deg at rest (problem 2, paper's reference, 30 s): the
    paper's law diverges (measured: aborted at 0.09 s, r^T n below the guard); the
    recovery law ends within 5 cm and 5 deg over the last 2 s (measured: 5e-6 m,
    3e-5 deg)."""
    base = {
        "problem": "slung",
        "duration": 30.0,
        "engine": "fused",
        "initial_state": {"type": "paper", "rod_tilt_deg": 60, "uav_tilt_deg": 60},
        "integrator": {"scheme": "runge_kutta5", "accuracy": 1e-10, "max_step": 0.01},
        "guards": {"min_alignment": 0.05},
    }
    with pytest.raises(SimulationAborted):
        simulate_summary(base)
    m = simulate_summary({**base, "laws": ON}).summary
    assert m["duration_s"] == 30.0
    assert m["position_error_tail_max_m"] < 0.05 and m["rod_attitude_error_tail_max_deg"] < 5


@pytest.mark.slow
def test_the_two_engines_integrate_the_same_recovery_loop():
    """Problem 2, rod tilted 30 deg and UAV 10 deg at rest, recovery on, 1.5 s: the
    Diagram's and the fused engine's logged states agree (measured: 8.6e-9 of the
    state's scale)."""
    from rodlift_drake.simulation import simulate

    data = {
        "problem": "slung",
        "duration": 1.5,
        "laws": ON,
        "initial_state": {"type": "paper", "rod_tilt_deg": 30, "uav_tilt_deg": 10},
        "integrator": {"scheme": "runge_kutta5", "accuracy": 1e-10, "max_step": 0.01},
    }
    runs = {e: simulate({**data, "engine": e}) for e in ("diagram", "fused")}
    a, b = runs["diagram"], runs["fused"]
    assert np.array_equal(a.times, b.times)
    scale = max(1.0, float(np.max(np.abs(a.logs["x"]))))
    assert np.max(np.abs(a.logs["x"] - b.logs["x"])) / scale < 3e-8


def test_recovery_refuses_bad_values_and_a_backstepping_uav_loop():
    """A non-boolean value, and problem 2's schedule on a backstepping UAV loop."""
    with pytest.raises(ScenarioError, match="laws.recovery"):
        load_scenario({"problem": "slung", "duration": 1.0, "laws": {"recovery": "yes"}})
    with pytest.raises(InvalidInput, match="laws.recovery"):
        check_laws("slung", {"recovery": "yes"})
    with pytest.raises(InvalidInput, match="laws.recovery"):
        controller_function(
            "slung", check_laws("slung", {"recovery": True, "uav_attitude": "backstepping"})
        )


def test_the_goal_rate_at_rest_grows_with_the_rod_tilt():
    """docs/theory/recovery.md's table: |w_d(0)| = |S(n_d) U3d'| / |U3d| of the paper's
    law and of the recovery law at the rest states with the rod tilted 0-30 deg, UAV
    upright, computed here in NumPy from the controller's U_3d^cl and its exact
    derivative; the values written in the page are these, rounded as written."""
    import casadi as ca

    from rodlift_drake.model.functions import symbolic

    tilts = (0, 5, 10, 15, 20, 30)
    rows = {
        "paper's law": (None, (0.95, 2.75, 6.89, 13.42, 22.08, 42.76)),
        "recovery law": (ON, (0.11, 0.48, 1.09, 1.88, 2.84, 5.00)),
    }
    text = (ROOT / "docs" / "theory" / "recovery.md").read_text()
    x = ca.SX.sym("x", 36)
    for label, (laws, stated) in rows.items():
        row = " | ".join(f"{v:.2f}" for v in stated)
        assert f"| $\\lVert w_d(0)\\rVert$ (rad/s), {label} | {row} |" in text, label
        fn = controller_function("slung", check_laws("slung", laws), True, ("U3d", "U3d_dot"))
        for tilt, value in zip(tilts, stated, strict=True):
            initial = {"type": "paper", "rod_tilt_deg": tilt, "uav_tilt_deg": 0}
            sc = load_scenario({"problem": "slung", "duration": 1.0, "initial_state": initial})
            pv = sc.controller_params.vector()
            f = ca.Function("f", [x], [symbolic("slung").state_transform(x, pv)])
            y = np.asarray(f(sc.x0)).ravel()
            jet = sc.reference.jet_vector("slung", 0.0)
            U, Ud = (np.asarray(o).ravel() for o in fn(y, jet, sc.gains, pv))
            nd = U / np.linalg.norm(U)
            rate = np.linalg.norm(np.cross(nd, Ud)) / np.linalg.norm(U)
            assert abs(rate - value) <= 0.005 + 1e-9, (label, tilt, rate)


@pytest.mark.slow
def test_the_controller_fmu_takes_the_recovery_law():
    """The controller FMU of ``paper_slung_nominal`` with ``laws.recovery: true`` (built
    at -O0) equals ``feedback_function`` of the recovery law at 20 random states
    (r^T n >= 0.3) and times, u, V, W, the error and r^T n to 1e-11 relative (the
    tolerance of tests/test_fmu_slung_brief.py: the same CasADi graph in C); and it
    differs from the paper law's there (the schedule is in the FMU)."""
    from fmu_helpers import built_fmu, scenario
    from helpers import random_state
    from rodlift_drake.model.functions import feedback_function
    from rodlift_fmu.access import FmuInstance

    data = scenario("paper_slung_nominal", laws={"uav_attitude": "pd", "rod_axis": "pd", **ON})
    sc = load_scenario(data)
    fmu = built_fmu(data, "controller", opt="-O0")
    fb = feedback_function("slung", check_laws("slung", sc.laws), sc.cascade)
    paper = feedback_function("slung", check_laws("slung", None), sc.cascade)
    names = ("u", "V", "W", "position_error", "rTn")
    rng = np.random.default_rng(5)
    worst, moved, t = 0.0, 0.0, 0.0
    with FmuInstance(fmu, "cs", "slung") as c:
        c.start()
        for _ in range(20):
            x = random_state("slung", sc.controller_params, rng)
            c.set("x", x)
            got = np.concatenate([c.get(name) for name in names])
            args = (t, x, sc.reference.family_vector(), sc.gains, sc.controller_params.vector())
            want = np.concatenate([np.asarray(o).reshape(-1) for o in fb(*args)])
            other = np.concatenate([np.asarray(o).reshape(-1) for o in paper(*args)])
            scale = np.maximum(np.abs(want), 1e-6 * np.max(np.abs(want)))
            worst = max(worst, float(np.max(np.abs(got - want) / scale)))
            moved = max(moved, float(np.max(np.abs(got[:4] - other[:4]) / scale[:4])))
            h = float(rng.uniform(1e-3, 0.3))
            c.do_step(t, h)
            t += h
    assert worst <= 1e-11
    assert moved > 1e-3
