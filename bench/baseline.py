"""The plain-script baseline every speed figure of rodlift is a ratio to.

What a user would write in an afternoon: the closed loop of a scenario as one
CasADi function, composed from the model's public functions (reference jets,
f, v_cl, ubar, the plant on its internal state), integrated by scipy's
``solve_ivp`` (DOP853, rtol 1e-9, atol 1e-10) with the outputs on the log grid.
No Drake.

    python bench/baseline.py diagrams/paper_manipulator.yaml
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from rodlift_drake.metrics import summary_metrics
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.model.functions import (
    check_laws,
    controller_function,
    plant_functions,
    reference_jet_function,
    transform_functions,
)
from rodlift_drake.scenario import Scenario, load_scenario

RTOL, ATOL = 1e-9, 1e-10


def closed_loop(sc: Scenario) -> ca.Function:
    """z' = F(t, z): the scenario's closed loop, its constants substituted."""
    t, z = ca.SX.sym("t"), ca.SX.sym("z", 20)
    pc, pp = sc.controller_params.vector(), sc.plant_params.vector()
    jet = reference_jet_function(sc.problem)(t, sc.reference.family_vector())
    x = plant_functions(sc.problem)["x_of_z"](z, pp)
    f, ubar = transform_functions(sc.problem)["f"], transform_functions(sc.problem)["ubar"]
    law = controller_function(sc.problem, check_laws(sc.problem, sc.laws), sc.cascade, ("v",))
    v = law(f(x, pc), jet, sc.gains, pc)
    zdot = plant_functions(sc.problem)["zdot"](z, ubar(x, v, pc, sc.gains), pp)
    return ca.Function("closed_loop", [t, z], [zdot])


@dataclass
class BaselineRun:
    times: np.ndarray
    x: np.ndarray  # (36, N)
    wall_s: float  # solve_ivp alone
    evaluations: int


def run_baseline(scenario, F: ca.Function | None = None) -> BaselineRun:
    """Integrate ``scenario`` (path, mapping or Scenario) with DOP853; ``F`` may be
    a prebuilt ``closed_loop(sc)`` (building it is not part of the timing)."""
    sc = load_scenario(scenario)
    F = closed_loop(sc) if F is None else F
    times = sc.log_period * np.arange(int(round(sc.duration / sc.log_period)) + 1)
    z0 = state_to_internal(sc.x0, sc.plant_params.l)

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        return np.asarray(F(t, z)).ravel()

    start = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, sc.duration), z0, "DOP853", t_eval=times, rtol=RTOL, atol=ATOL)
    wall = time.perf_counter() - start
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    x_of_z = plant_functions(sc.problem)["x_of_z"].map(len(times))
    x = np.asarray(x_of_z(sol.y, sc.plant_params.vector()))
    return BaselineRun(sol.t, x, wall, int(sol.nfev))


def baseline_metrics(scenario) -> dict[str, float]:
    """The summary metrics of the baseline run (rodlift's metric definitions)."""
    sc = load_scenario(scenario)
    run = run_baseline(sc)
    jets = sc.reference.jet_matrix(sc.problem, run.times)
    return summary_metrics(sc.problem, sc.plant_params, run.times, run.x, jets)[1]


if __name__ == "__main__":
    for path in sys.argv[1:]:
        run = run_baseline(path)
        print(f"{path}: {run.wall_s:.3f} s, {run.evaluations} evaluations")
        print(baseline_metrics(path))
