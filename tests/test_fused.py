"""The fused engine and the FusedClosedLoop block against the modular Diagram.

Independent routes: the Diagram wires five LeafSystems in Drake and integrates
them with Drake's RK5; the fused engine composes the same model functions into
one CasADi function and integrates it with CVODES. The block's derivative and
linearization are compared with the Diagram's at the same state and time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import Linearize

from helpers import worst_of
from rodlift_drake.errors import SimulationAborted
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.diagram import build_closed_loop
from rodlift_drake.systems.fused import FusedClosedLoop
from rodlift_drake.verify.sampling import constrained_state

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
#: paper_slung_robust's Diagram takes a minute; test_robust compares its engines on
#: problem 1 and test_robust.test_slung_robust_engines on a short problem-2 run.
#: waypoints_*: compared with the Diagram in test_fused_curves.
SHIPPED = sorted(
    p.stem
    for p in DIAGRAMS.glob("*.yaml")
    if p.stem != "paper_slung_robust" and not p.stem.startswith("waypoints_")
)
#: |diagram - fused| <= floor + rel * max(|diagram|, |fused|), per metric. Both engines
#: integrate at integrator.accuracy = 1e-10 (Drake's RK5; CVODES at 1e-13, the engine's
#: TOLERANCE_RATIO), so they differ by their truncation errors e_D, e_F, measured per
#: scenario as the change of each metric when that engine is rerun at 1e-12 (|D - F|
#: tracks e_D + e_F; at 1e-12 the engines agree 5-100x closer). Each entry is about 3x
#: the measured max(|D - F|, e_D + e_F): the floors from the scenarios whose metric sits
#: at integrator accuracy (below 1e-6; the robust loop's spreads are absolute too, its
#: integral and estimate states set them), per family since the problems' integration
#: errors differ (paper_slung_nominal's metrics are 2e-11 .. 1.3e-9: its floors, 5e-12 ..
#: 9e-11, check them to their integrators' accuracy; only its final error, 2.6e-11 m
#: against a 7e-12 spread, is near its floor), the relative parts from the other metrics
#: (>= 1e-6). Measured (worst scenario: |D - F|, e_D, e_F):
#:   position_error_final_m     rel paper_slung 2.0e-12 (1.6e-11 rel), 1.8e-15, 1.9e-12;
#:     floors: paper_manipulator_nominal 9.3e-13, 6.6e-13, 1.8e-12; paper_slung_nominal
#:     6.9e-12, 8.1e-13, 5.7e-12; robust 5.6e-13, 2.9e-13, 3.6e-13
#:   position_error_tail_max_m  rel paper_slung 9.4e-13 (7.3e-12 rel), 1.2e-13, 9.9e-13;
#:     floors 1.4e-13, 1.8e-14, 2.6e-13; 1.6e-12, 7.9e-13, 6.7e-13; 1.4e-12, 1.5e-12, 1.7e-13
#:   position_error_tail_mean_m rel paper_slung 1.3e-12 (1.0e-11 rel), 1.2e-14, 1.3e-12;
#:     floors 2.8e-13, 2.7e-13, 7.0e-13; 3.5e-12, 6.8e-13, 2.7e-12; 1.2e-12, 7.5e-13, 7.6e-13
#:   rod_attitude_..._deg       rel paper_slung 6.0e-11 (1.2e-9 rel), 3.2e-12, 5.5e-11;
#:     floors 3.0e-12, 3.2e-13, 1.3e-13; 1.2e-11, 3.2e-12, 9.0e-12; 1.3e-9, 1.5e-9, 1.1e-10
#:   uav_attitude_..._deg       rel paper_slung 5.1e-11 (1.1e-9 rel), 1.3e-11, 3.4e-11;
#:     floors 3.8e-11, 8.3e-12, 2.8e-11; 2.9e-11, 9.3e-12, 1.7e-11; 5.9e-13, 2.0e-11, 2.7e-11
#:   distance_x_final           rel paper_slung 3.0e-12 (1.7e-11 rel), 9.1e-14, 2.8e-12;
#:     floors 2.5e-12, 2.5e-13, 3.0e-12; 5.6e-12, 1.3e-12, 3.9e-12; 3.6e-11, 3.0e-11, 5.8e-12
#:   distance_y_final           rel paper_slung 2.3e-12 (1.8e-11 rel), 6.9e-14, 2.1e-12;
#:     floors 1.8e-12, 1.7e-13, 2.1e-12; 4.4e-12, 9.5e-13, 3.1e-12; 3.4e-11, 2.8e-11, 6.3e-12
#: The robust scenarios (observers and the masses' estimate): paper_manipulator_robust
#: |D - F| 1.7e-10, 1.8e-9, 5.8e-10 m (final, tail max, tail mean), 1.0e-9 and
#: 1.9e-9 deg (rod, UAV), 7.0e-10 and 5.5e-10 (distances): the Diagram's RK5 error
#: (e_D 1.3e-10, 1.8e-9, 5.5e-10, 9.9e-10, 1.9e-9, 6.7e-10, 5.2e-10; e_F at most
#: 4.3e-13); paper_slung_robust at most 9.6e-12.
TOL = {  # metric: (rel, floor manipulator, floor slung, floor robust, floor vehicle)
    "position_error_final_m": (5e-11, 8e-12, 3e-11, 6e-10, 2.5e-10),
    "position_error_tail_max_m": (3e-11, 9e-13, 5e-12, 5e-9, 6e-11),
    "position_error_tail_mean_m": (4e-11, 3e-12, 2e-11, 2e-9, 4e-11),
    "rod_attitude_error_tail_max_deg": (4e-9, 1e-11, 4e-11, 5e-9, 3e-10),
    "uav_attitude_error_tail_max_deg": (4e-9, 2e-10, 9e-11, 6e-9, 3e-11),
    "distance_x_final": (6e-11, 1e-11, 2e-11, 2e-9, 2.5e-10),
    "distance_y_final": (6e-11, 7e-12, 2e-11, 1.5e-9, 2.5e-10),
}
#: The vehicle_* scenarios (the robust controller on the lag-compensated carrier) as
#: measured |D - F|: vehicle_slung_robust 8.0e-11, 2.0e-11, 1.2e-11 m (final, tail max,
#: tail mean), 3.5e-11 and 7.4e-12 deg, 7.6e-11 and 5.4e-11 (distances);
#: vehicle_manipulator_robust at most 9.4e-11 deg (rod), the others below 1e-11. A
#: Diagram run of them takes about a minute: slow tests.
METRICS = tuple(TOL)
FAMILIES = ("manipulator", "slung", "robust", "vehicle")


def family(name: str) -> str:
    """The floor's column of a scenario: the real vehicle's, the robust loops, else the
    problem."""
    if name.startswith("vehicle_"):
        return "vehicle"
    return "robust" if "robust" in name else ("slung" if "slung" in name else "manipulator")


def spread(name: str, key: str, a: float, b: float) -> float:
    """|a - b| in units of the metric's allowance for scenario ``name`` (<= 1 passes)."""
    rel, *floors = TOL[key]
    floor = dict(zip(FAMILIES, floors, strict=True))[family(name)]
    return abs(a - b) / (floor + rel * max(abs(a), abs(b)))


@pytest.mark.parametrize(
    "name",
    [pytest.param(n, marks=pytest.mark.slow) if n.startswith("vehicle_") else n for n in SHIPPED],
)
def test_fused_engine_gives_the_diagram_metrics(name):
    """Every shipped scenario: the summary metrics of both engines agree to their
    integrators' accuracy (the table TOL)."""
    diagram = simulate(DIAGRAMS / f"{name}.yaml", engine="diagram").summary
    fused = simulate(DIAGRAMS / f"{name}.yaml", engine="fused").summary
    assert fused["engine"] == "fused" and diagram["engine"] == "diagram"
    ratio = {k: spread(name, k, diagram[k], fused[k]) for k in METRICS}
    print(f"\n[{name}] |D - F| / allowance: " + ", ".join(f"{k} {v:.2g}" for k, v in ratio.items()))
    bad = {k: (diagram[k], fused[k]) for k, v in ratio.items() if v > 1.0}
    assert not bad, bad
    assert fused["duration_s"] == diagram["duration_s"]


def _diagram_and_block(problem: str):
    sc = load_scenario(DIAGRAMS / f"paper_{problem}.yaml")  # with the mismatch
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    block = FusedClosedLoop(
        sc.problem,
        sc.plant_params,
        sc.controller_params,
        sc.gains,
        sc.reference,
        sc.laws,
        sc.cascade,
        sc.x0,
    )
    return sc, loop, block


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_the_fused_block_has_the_diagram_s_derivative(problem):
    """z' of the one block equals z' of the five wired blocks at random states/times."""
    sc, loop, block = _diagram_and_block(problem)
    rng = np.random.default_rng(3)
    d_ctx, b_ctx = loop.diagram.CreateDefaultContext(), block.CreateDefaultContext()
    worst = 0.0
    for _ in range(20):
        x = constrained_state(sc.plant_params, rng)
        if problem == "slung":  # inside the controller's domain r^T n > 0
            x[15:24] = x[3:12]
            x[30:33] = x[24:27] + sc.plant_params.l * x[3:12].reshape(3, 3) @ np.cross(
                x[27:30], [0, 0, 1.0]
            )
            x[33:36] = x[27:30]
        t = rng.uniform(0, 8)
        z = state_to_internal(x, sc.plant_params.l)
        for ctx in (d_ctx, b_ctx):
            ctx.SetTime(t)
            ctx.SetContinuousState(z)
        a = loop.diagram.EvalTimeDerivatives(d_ctx).CopyToVector()
        b = block.EvalTimeDerivatives(b_ctx).CopyToVector()
        worst = worst_of(worst, np.abs(a - b).max() / max(1.0, np.abs(a).max()))
    assert worst < 1e-12, worst


def test_the_fused_block_linearizes_like_the_diagram():
    """Drake's Linearize of the block at the hover equilibrium equals that of the
    modular Diagram (every block through its AutoDiffXd conversion)."""
    sc = load_scenario(DIAGRAMS / "hover_manipulator_nominal.yaml")
    sc = load_scenario({**sc.resolved, "initial_state": {"type": "equilibrium"}})
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    block = FusedClosedLoop(
        sc.problem, sc.plant_params, sc.controller_params, sc.gains, sc.reference, sc.laws
    )
    z = state_to_internal(sc.x0, sc.plant_params.l)
    A = []
    for system in (loop.diagram, block):
        ctx = system.CreateDefaultContext()
        ctx.SetContinuousState(z)
        lin = Linearize(system, ctx, equilibrium_check_tolerance=1e-8)
        A.append(lin.A())
    assert np.abs(A[0] - A[1]).max() < 1e-9 * np.abs(A[0]).max()


def test_the_fused_block_simulates_in_drake_like_the_engine():
    """The block in Drake's Simulator (RK5) reaches the fused engine's final state."""
    sc, _, block = _diagram_and_block("manipulator")
    sim = Simulator(block)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)
    sim.AdvanceTo(2.0)
    x_block = block.GetOutputPort("x").Eval(sim.get_context())
    run = simulate({**sc.resolved, "duration": 2.0}, engine="fused")
    assert np.abs(x_block - run.logs["x"][:, -1]).max() < 1e-7


def test_fused_guards_and_failures():
    """A diverging loop stops on its guard; CVODES refused steps stops with the
    collapsing-step reason; a user's Drake trajectory runs (independent route: the
    Diagram engine)."""
    diverging = {
        "problem": "manipulator",
        "duration": 10.0,
        "engine": "fused",
        "gains": {"uav_attitude": {"kp": -3.0, "kd": -2.4}},
    }
    with pytest.raises(SimulationAborted, match=r"a body turns at .* rad/s at t = "):
        simulate(diverging)
    stiff = {"problem": "slung", "duration": 2.0, "engine": "fused", "guards": {"min_step_s": 0.3}}
    with pytest.raises(SimulationAborted, match=r"step collapsed: CVODES could not advance"):
        simulate(stiff)
    sc = load_scenario({"problem": "manipulator", "duration": 1.0, "engine": "fused"})
    from pydrake.trajectories import PiecewisePolynomial

    line = PiecewisePolynomial.LagrangeInterpolatingPolynomial(
        np.linspace(0, 1, 9), np.outer([0.1, 0.0, 0.0], np.linspace(0, 1, 9))
    )
    sc = sc.replace(
        reference=TrajectoryReference(line, PiecewisePolynomial(np.array([[0.0], [0], [1]])))
    )
    # a user's Drake PiecewisePolynomial (degree 8 and 0) runs piece by piece, as the
    # Diagram runs it (test_fused_curves has the refusal of a curve that is not one)
    fused = simulate(sc)
    diagram = simulate(sc.replace(engine="diagram"))
    gap = np.abs(fused.logs["x"] - diagram.logs["x"]).max()
    print(f"\n[user PiecewisePolynomial] |x_fused - x_diagram| = {gap:.3g}")
    assert gap < 3e-12  # measured 7.7e-13


@pytest.mark.slow  # 7 s
def test_native_cache_is_safe_under_two_concurrent_processes(tmp_path):
    """Two processes on an empty cache at once: one library is built, both load it
    and get the same bits."""
    code = (
        "import json, numpy as np, rodlift_drake as r;"
        "s = r.simulate({'problem': 'manipulator', 'duration': 0.5, 'engine': 'fused'}).summary;"
        "print(json.dumps(s['position_error_final_m']))"
    )
    env = {**os.environ, "RODLIFT_CACHE": str(tmp_path / "cache")}
    procs = [
        subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert json.loads(outs[0]) == json.loads(outs[1])
    libs = sorted(p.name for p in (tmp_path / "cache").glob("*.so"))
    assert len(libs) == len(set(libs)) >= 2 and not list((tmp_path / "cache").glob("tmp*"))
