"""Robust tracking: bounded integral action and the thrust-scale estimate
(``rodlift_drake.model.robust``), through the fused engine, the Diagram and Drake's
Linearize.

Independent routes: the logged V differenced in time against the exact W (both
computed by the controller, V only as a value); the Diagram (five Drake blocks,
RK5) against the fused engine (one CasADi function, CVODES); the estimate against
the plant's true mass, which the controller never sees; the shipped results;
Drake's Linearize against central differences of the Diagram's derivatives."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.primitives import Linearize

from rodlift_drake.model.robust import RobustSpec
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.diagram import build_closed_loop

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
RESULTS = DIAGRAMS / "results"
BOTH = {"integral": True, "estimation": True}


def nominal(problem: str, **extra) -> dict:
    return {"problem": problem, "duration": 2.0, "engine": "fused", **extra}


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
@pytest.mark.parametrize(
    "robust", [{"integral": True}, {"estimation": True}, BOTH], ids=["integral", "estimate", "both"]
)
def test_W_is_dV_dt_along_the_nominal_closed_loop(problem, robust):
    """Nominal plant (its constants are the controller's prior): central differences
    of the logged V (with the integrals' and the estimate's terms) match the logged
    W, the exact derivative along the loop with the a priori plant."""
    res = simulate(nominal(problem, robust=robust, output={"log_period": 0.0005}))
    t, V, W = res.times, res.logs["lyapunov"][0], res.logs["lyapunov"][1]
    dV = (V[2:] - V[:-2]) / (t[2:] - t[:-2])
    err = np.abs(dV - W[1:-1]) / np.maximum(1.0, np.abs(W[1:-1]))
    # the differences' own O(h^2) error: measured up to 1.1e-3 (it falls 16-fold from
    # h = 2 ms to 0.5 ms at the sharpest turn of W, t = 0.97 s in problem 2)
    assert err.max() < 3e-3, err.max()


def test_the_integral_certificate_is_exact():
    """Problem 1 with backstepping on both loops and the integral: the stated W
    (the loops' certificates with the integrals' leak terms) equals the exact W."""
    res = simulate(nominal("manipulator", robust={"integral": True}))
    W, stated = res.logs["lyapunov"][1], res.logs["lyapunov"][2]
    assert np.allclose(stated, W, rtol=1e-8, atol=1e-9)
    assert np.all(stated <= 1e-9)  # a certificate: V never grows


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_shipped_robust_scenarios_reproduce_their_results(problem):
    """The paper's mismatch with both parts on, against the shipped summary (the
    README's table); the estimate ends within 2 % of the plant's true rod mass."""
    res = simulate(DIAGRAMS / f"paper_{problem}_robust.yaml").summary
    shipped = json.loads((RESULTS / f"paper_{problem}_robust" / "summary.json").read_text())
    for key in ("position_error_tail_max_m", "rod_attitude_error_tail_max_deg", "estimated_m"):
        assert res[key] == pytest.approx(shipped[key], rel=1e-6), key
    assert abs(res["estimated_m"] - 0.3) < 0.02 * 0.3
    target = {"manipulator": (2e-3, 0.2), "slung": (3.5e-3, None)}[problem]
    assert res["position_error_tail_max_m"] <= target[0]
    if target[1] is not None:
        assert res["rod_attitude_error_tail_max_deg"] <= target[1]


def test_the_diagram_carries_the_controller_state_like_the_fused_engine():
    """Problem 1, both parts, 6 s of the paper's mismatch: the Controller block's
    continuous state and its params port (the estimate) feeding StateTransform and
    InputTransform give the fused engine's run."""
    sc = load_scenario(DIAGRAMS / "paper_manipulator_robust.yaml").resolved
    runs = [simulate({**sc, "duration": 6.0}, engine=e) for e in ("diagram", "fused")]
    d, f = (r.logs for r in runs)
    assert np.abs(d["xi"] - f["xi"]).max() < 1e-6
    assert np.abs(d["estimated_m"] - f["estimated_m"]).max() < 1e-8
    assert np.abs(d["x"] - f["x"]).max() < 1e-6


def test_slung_robust_engines():
    """Problem 2, both parts, 2 s of the paper's mismatch: Diagram and fused engine."""
    sc = load_scenario(DIAGRAMS / "paper_slung_robust.yaml").resolved
    runs = [simulate({**sc, "duration": 2.0}, engine=e) for e in ("diagram", "fused")]
    d, f = (r.logs for r in runs)
    assert np.abs(d["xi"] - f["xi"]).max() < 1e-6
    assert np.abs(d["x"] - f["x"]).max() < 1e-6


def test_linearize_of_the_augmented_loop_matches_finite_differences():
    """Drake's Linearize of the robust Diagram (plant and controller states) at the
    nominal hover equilibrium (integrals empty, estimate at the truth), through
    every block's AutoDiffXd conversion, against central differences of the
    Diagram's own derivatives; the augmented (+,+) hover is stable up to the
    neutral directions."""
    sc = load_scenario(
        {
            "problem": "manipulator",
            "duration": 1.0,
            "reference": {"type": "hover", "position": [1, 0, 1], "axis": [0.3, 0, 1]},
            "initial_state": {"type": "equilibrium"},
            "robust": BOTH,
        }
    )
    assert sc.robust == RobustSpec(True, True)
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    ctx = loop.diagram.CreateDefaultContext()
    s0 = ctx.get_continuous_state_vector().CopyToVector()
    lin = Linearize(loop.diagram, ctx, equilibrium_check_tolerance=1e-8)
    A = lin.A()
    assert A.shape == (20 + 5, 20 + 5)
    fd = np.zeros_like(A)
    h = 1e-6
    for j in range(len(s0)):
        for sign in (1, -1):
            ds = np.zeros(len(s0))
            ds[j] = sign * h
            ctx.SetContinuousState(s0 + ds)
            fd[:, j] += sign * loop.diagram.EvalTimeDerivatives(ctx).CopyToVector() / (2 * h)
    assert np.abs(A - fd).max() < 1e-6 * max(1.0, np.abs(A).max())
    ev = np.linalg.eigvals(A)
    assert ev.real.max() < 1e-6  # the neutral directions (norms, spin, yaw) sit at 0
