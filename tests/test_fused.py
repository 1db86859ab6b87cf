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
from rodlift_drake.errors import ScenarioError, SimulationAborted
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
SHIPPED = sorted(p.stem for p in DIAGRAMS.glob("*.yaml") if p.stem != "paper_slung_robust")
METRICS = (
    "position_error_final_m",
    "position_error_tail_max_m",
    "position_error_tail_mean_m",
    "rod_attitude_error_tail_max_deg",
    "uav_attitude_error_tail_max_deg",
    "distance_x_final",
    "distance_y_final",
)
ROUND_OFF = {"m": 1e-9, "deg": 1e-7}


def agree(key: str, a: float, b: float) -> bool:
    """Three significant digits, or both at round-off (1e-9 m, 1e-7 degree)."""
    floor = ROUND_OFF["deg"] if key.endswith("_deg") else ROUND_OFF["m"]
    return (abs(a) < floor and abs(b) < floor) or abs(a - b) <= 5e-4 * max(abs(a), abs(b))


@pytest.mark.parametrize("name", SHIPPED)
def test_fused_engine_gives_the_diagram_metrics(name):
    """Every shipped scenario: the summary metrics of both engines agree."""
    diagram = simulate(DIAGRAMS / f"{name}.yaml", engine="diagram").summary
    fused = simulate(DIAGRAMS / f"{name}.yaml", engine="fused").summary
    assert fused["engine"] == "fused" and diagram["engine"] == "diagram"
    bad = {k: (diagram[k], fused[k]) for k in METRICS if not agree(k, diagram[k], fused[k])}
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
    collapsing-step reason; a user trajectory is refused with a clear message."""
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
    sc.reference = TrajectoryReference(line, PiecewisePolynomial(np.array([[0.0], [0], [1]])))
    with pytest.raises(ScenarioError, match=r"engine fused: the reference must be the paper"):
        simulate(sc)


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
