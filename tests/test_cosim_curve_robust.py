"""The robust controller (``robust: {integral: true, estimation: true}``, the figures'
mismatch m_c = 0.9 m, j_c = 0.8 j, as in ``diagrams/paper_manipulator_robust.yaml``)
with a curve as the controller FMU's built-in reference: problem 1 through the
waypoints of ``diagrams/waypoints_manipulator.yaml`` (cut to 2 s: the hold before the
first point at 1 s, the break there, the piece [1, 4] s).

Independent routes, the Drake Diagram of the same scenario (``build_closed_loop``:
FlatnessReference on the curve itself, the Controller block with its continuous state
xi, InputTransform), not the FMU's generated code:
- at a time, a state x and a robust state xi, the FMU's u, V, W, the estimates
  m_hat, M_hat and der(xi) (Model Exchange) against the Diagram's InputTransform u,
  the Controller's lyapunov and params outputs and its time derivatives, at times in
  the hold, at the break, in every piece and after the curve;
- the FMU's exact directional derivatives d(u, der(xi))/d xi against central
  differences of the Diagram's u and xi' in its controller state;
- a short closed loop: both FMUs in Model Exchange (fmpy's CVode) against the Diagram
  run, and fmpy's Gauss-Seidel co-simulation (its doStep integrates xi by RK4 with the
  curve at the substeps' times) converging to it at first order.

The FMUs are built once for the module at -O0 (the optimisation level does not change
what the code computes); the builds take 7-16 s, so the whole module is a slow test
(the fast suite checks the robust FMUs on the family, tests/test_fmu_robust.py, and
the curve's, tests/test_cosim_curve.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import built_fmu, scenario
from helpers import random_state
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.diagram import build_closed_loop
from rodlift_fmu import cosim
from rodlift_fmu.access import FmuInstance
from rodlift_fmu.build import curve_reference

pytestmark = pytest.mark.slow  # the FMU builds (module docstring)

DURATION = 2.0
MISMATCH = {"m": 0.27, "jxy": 0.0056, "jzz": 0.0008}
ROBUST = {"integral": True, "estimation": True}
#: the FMU against the Diagram at one point, relative to max(1, |outputs|): measured
#: 1.6e-13 (the pieces' Taylor polynomials against the curve's own evaluation)
POINT_TOL = 5e-13
#: directional derivatives against central differences of the Diagram (step 1e-6),
#: relative to max(1, |J|): measured 1.2e-10 (truncation h^2 and round-off eps/h)
FD_TOL = 5e-10
FD_STEP = 1e-6
#: the Model Exchange loop against the Diagram (both integrators at 1e-10): measured
#: 6.1e-9 in x over 2 s
ME_TOL = 3e-8
OUTPUTS = ("u", "V", "W", "estimated_m", "estimated_M")


def _data() -> dict:
    return scenario(
        "waypoints_manipulator", duration=DURATION, controller_model=MISMATCH, robust=ROBUST
    )


@pytest.fixture(scope="module")
def loop():
    data = _data()
    return {
        "sc": load_scenario(data),
        "controller": built_fmu(data, "controller", opt="-O0"),
        "plant": built_fmu(data, "plant", opt="-O0"),
        "diagram": simulate(data),
    }


class DiagramPoint:
    """The Diagram's blocks at a time t, plant state z (from x) and controller state xi."""

    def __init__(self, sc):
        self.sc = sc
        self.diagram = build_closed_loop(sc.closed_loop_config(), with_loggers=False).diagram
        self.ctx = self.diagram.CreateDefaultContext()
        names = ("plant", "controller", "input_transform")
        self.blocks = {n: self.diagram.GetSubsystemByName(n) for n in names}

    def _sub(self, name: str):
        return self.blocks[name].GetMyContextFromRoot(self.ctx)

    def _port(self, block: str, port: str) -> np.ndarray:
        return np.asarray(self.blocks[block].GetOutputPort(port).Eval(self._sub(block)))

    def set(self, t: float, x: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """Set the point; returns the plant's x there (x of z = state_to_internal(x))."""
        self.ctx.SetTime(t)
        plant = self.blocks["plant"].GetMyMutableContextFromRoot(self.ctx)
        plant.SetContinuousState(state_to_internal(x, self.sc.plant_params.l))
        self.blocks["controller"].GetMyMutableContextFromRoot(self.ctx).SetContinuousState(xi)
        return self._port("plant", "x")

    def u_and_rates(self) -> np.ndarray:
        ctrl = self.blocks["controller"]
        rates = ctrl.EvalTimeDerivatives(self._sub("controller")).CopyToVector()
        return np.concatenate([self._port("input_transform", "u"), rates])

    def outputs(self) -> np.ndarray:
        """u, V, W, m_hat, M_hat (``OUTPUTS``), then xi'."""
        u_rates = self.u_and_rates()
        nu = self.blocks["input_transform"].GetOutputPort("u").size()
        lyapunov, params = self._port("controller", "lyapunov"), self._port("controller", "params")
        return np.concatenate([u_rates[:nu], lyapunov[:2], params[:2], u_rates[nu:]])


def _points(sc, rng) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(t, x, xi): the start, then random states and controller states at times in the
    hold before the curve, at its first break, in its pieces and after it."""
    points = [(0.0, sc.x0, sc.xi0())]
    for t in (0.4, 1.0, 2.5, 4.0, 5.3, 7.7, 9.0, 11.0):
        x = random_state(sc.problem, sc.controller_params, rng)
        points.append((t, x, sc.xi0() + rng.normal(scale=0.05, size=sc.xi0().size)))
    return points


def test_robust_curve_controller_fmu_equals_the_diagram_at_a_point(loop):
    """The robust controller FMU's u, V, W, estimates and der(xi) at (t, x, xi) against
    the Diagram's blocks at the same point (module docstring)."""
    sc = loop["sc"]
    point = DiagramPoint(sc)
    worst = 0.0
    with FmuInstance(loop["controller"], "me", "c") as c:
        c.start()
        assert c.n_states == sc.xi0().size == 26
        for t, x, xi in _points(sc, np.random.default_rng(8)):
            x_drake = point.set(t, x, xi)
            want = point.outputs()
            c.set_time(t)
            c.set("x", x_drake)
            c.set_states(xi)
            got = np.concatenate([*(c.get(n) for n in OUTPUTS), c.derivatives()])
            worst = max(worst, float(np.max(np.abs(got - want)) / max(1.0, np.abs(want).max())))
    print(f"\nrobust curve controller FMU vs the Diagram: {worst:.3g}")
    assert worst <= POINT_TOL


def test_directional_derivatives_in_xi_equal_differences_of_the_diagram(loop):
    """d(u, der(xi))/d xi of the FMU (GetDirectionalDerivative) against central
    differences of the Diagram's u and xi' in the Controller's state, inside the
    curve's first piece and at a time after it."""
    sc = loop["sc"]
    point = DiagramPoint(sc)
    rng = np.random.default_rng(9)
    n = sc.xi0().size
    worst = 0.0
    with FmuInstance(loop["controller"], "me", "c") as c:
        c.start()
        for t in (2.3, 10.0):
            x = random_state(sc.problem, sc.controller_params, rng)
            xi = sc.xi0() + rng.normal(scale=0.05, size=n)
            x_drake = point.set(t, x, xi)
            c.set_time(t)
            c.set("x", x_drake)
            c.set_states(xi)
            J = c.jacobian(["u", "der(xi)"], ["xi"])
            fd = np.zeros_like(J)
            for j in range(n):
                step = FD_STEP * np.eye(n)[j]
                cols = []
                for sign in (1.0, -1.0):
                    point.set(t, x, xi + sign * step)
                    cols.append(point.u_and_rates())
                fd[:, j] = (cols[0] - cols[1]) / (2 * FD_STEP)
            worst = max(worst, float(np.max(np.abs(J - fd)) / max(1.0, np.abs(J).max())))
    print(f"\nd(u, der(xi))/d xi: FMU vs central differences of the Diagram {worst:.3g}")
    assert worst <= FD_TOL


def test_short_closed_loop_follows_the_diagram(loop):
    """2 s of the robust loop on the curve: both FMUs in Model Exchange reproduce the
    Diagram run's state; fmpy's co-simulation at 1 ms and 0.5 ms deviates from it by
    the sampling only (halving the step halves the deviation: measured 2.00)."""
    run = loop["diagram"]
    me = cosim.cosimulate(loop["plant"], loop["controller"], "fmpy-me")
    assert me.loop.curve == curve_reference(loop["sc"])
    dev_me = float(np.max(np.abs(me.x - run.logs["x"])))
    devs = []
    for step in (1e-3, 5e-4):
        cs = cosim.cosimulate(
            loop["plant"], loop["controller"], "fmpy", step=step,
            log_every=int(round(0.01 / step)),
        )  # fmt: skip
        devs.append(float(np.max(np.abs(cs.x - run.logs["x"]))))
    ratio = devs[0] / devs[1]
    print(f"\nrobust curve loop - Diagram: ME {dev_me:.3g}; co-simulation {devs[0]:.3g} (1 ms), "
          f"{devs[1]:.3g} (0.5 ms), ratio {ratio:.3f}")  # fmt: skip
    assert dev_me <= ME_TOL
    assert 1.8 <= ratio <= 2.2
    assert devs[0] <= 6e-4  # measured 1.9e-4 over 2 s at 1 ms (the first-order term)
