"""The controller FMU of a sampled robust controller (a scenario's ``control`` section
with robust parts): the command at each communication point from the x given there,
and each doStep from t over h advances xi by the flight computer's linearly implicit
Euler step (``rodlift_drake.model.sampling.xi_update_function``) with h the step.

Independent routes:

- the Drake Diagram of the same scenario (``SampledController`` at 250 Hz without
  delay: the command and xi's step at the samples, xi linear between them, the plant
  by Drake's RK5 at accuracy 1e-10) against the plant and controller FMUs in a
  Gauss-Seidel loop in fmpy at the controller period (the plant FMU by RK4 in 1 ms
  substeps): both hold the command over the same periods, so they agree to the
  integrators' accuracy, in x and in xi;
- xi after one doStep against ``xi_update_function`` evaluated by CasADi in Python
  at the same inputs (its virtual machine, not the generated C), at the period and at
  another step; the command against ``feedback_function``;
- Model Exchange (the continuous controller): der(xi.*) against the same CasADi
  function's xi_dot;
- the compensated vehicle's jet (one order higher) split in the generated step
  against ``xi_update_function`` at the problem's jet of ``reference_jet_function``;
- bad input: a NaN in x refused (fmi2Error, logged), a step that overflows refused
  (fmi2Error, logged naming the state).

The fast tests need no build; the FMU builds (problem 1's sampled robust controller,
about 30 s from an empty compile cache, problem 2's about 10 minutes on two busy
cores) are slow tests.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_helpers import Logged, built_fmu, scenario
from helpers import require_tool
from rodlift_drake.model.functions import (
    check_laws,
    feedback_function,
    reference_jet_function,
)
from rodlift_drake.model.sampling import xi_update_function
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_fmu import codegen
from rodlift_fmu.access import FmuInstance
from rodlift_fmu.build import controller_layout_for, controller_step, sampled_robust
from rodlift_fmu.vehicle import jet_order, vehicle_layout

slow = pytest.mark.slow
RATE = {"rate_hz": 250}
PERIOD = 1.0 / 250
DURATION = 2.0


def _mapping(name: str) -> dict:
    return scenario(name, control=RATE, duration=DURATION)


def _sc(name: str = "paper_manipulator_robust"):
    return load_scenario(_mapping(name))


def _xi_update(sc) -> ca.Function:
    return xi_update_function(sc.problem, check_laws(sc.problem, sc.laws), sc.cascade, sc.robust)


# --- no build ------------------------------------------------------------------------


def test_layout_and_step_of_the_sampled_robust_controller():
    """The sampled robust controller's variables: the states xi (no RK4 substep
    parameter integrator.max_step), the default step the period (route: the
    scenario's control section; the same scenario without it keeps the RK4 step)."""
    sc = _sc()
    assert sampled_robust(sc) and not sampled_robust(sc.replace(control=None))
    names = controller_layout_for(sc).by_name()
    assert "integrator.max_step" not in names
    assert "xi.mu_m" in names and "der(xi.mu_m)" in names
    assert "integrator.max_step" in controller_layout_for(sc.replace(control=None)).by_name()
    assert controller_step(sc) == PERIOD


def test_the_generated_step_takes_the_lag_compensated_vehicles_jet():
    """With the lag compensation the FMU's jet is one order higher; the generated step
    (``codegen.controller_xi_update``) on that jet equals ``xi_update_function`` on the
    problem's jet (route: ``reference_jet_function`` evaluated at both orders, at a
    time where every derivative is non-zero)."""
    sc = load_scenario(scenario("vehicle_manipulator_robust", control=RATE))
    vehicle = vehicle_layout(sc)
    assert vehicle.compensated
    fn = codegen.controller_xi_update(sc.problem, sc.laws, sc.cascade, sc.robust, vehicle)
    t, ref = 1.3, sc.reference.family_vector()
    jet_up = reference_jet_function(sc.problem, jet_order(sc.problem, vehicle))(t, ref)
    assert jet_up.numel() > reference_jet_function(sc.problem).size1_out(0)
    jet = reference_jet_function(sc.problem)(t, ref)
    rng = np.random.default_rng(3)
    x = sc.x0 + rng.normal(0.0, 0.05, 36)
    xi = sc.xi0() + rng.normal(0.0, 0.05, sc.xi0().size)
    args = (sc.gains, sc.controller_params.vector(), xi, sc.robust_gains, PERIOD)
    mine = np.asarray(fn(x, jet_up, *args)).ravel()
    want = np.asarray(_xi_update(sc)(x, jet, *args)[0]).ravel()
    assert np.max(np.abs(mine - xi)) > 1e-4  # a step that moves xi
    gap = float(np.max(np.abs(mine - want)))
    print(f"\n|compensated jet's step - xi_update_function| = {gap:.3g}")
    assert gap <= 1e-15 * np.max(np.abs(want))  # measured 0 (the same expressions)


# --- the FMU of problem 1 ------------------------------------------------------------


def _controller(name: str = "paper_manipulator_robust", fmi_version: int = 2) -> Path:
    return built_fmu(_mapping(name), "controller", fmi_version)


def _plant(name: str = "paper_manipulator_robust") -> Path:
    return built_fmu(scenario(name), "plant")  # the plant does not see the sampling


def _python_step(sc, t: float, x: np.ndarray, xi: np.ndarray, h: float):
    """(u, xi_next, xi_dot) of the CasADi functions at (t, x, xi) with the scenario's
    built-in reference."""
    key = check_laws(sc.problem, sc.laws)
    jet = reference_jet_function(sc.problem)(t, sc.reference.family_vector())
    gv, pc, rv = sc.gains, sc.controller_params.vector(), sc.robust_gains
    fb = feedback_function(sc.problem, key, sc.cascade, jet_input=True, robust=sc.robust)
    u = np.asarray(fb(x, jet, gv, pc, xi, rv)[0]).ravel()
    xi_next, _, xi_dot = _xi_update(sc)(x, jet, gv, pc, xi, rv, h)
    return u, np.asarray(xi_next).ravel(), np.asarray(xi_dot).ravel()


def _perturbed(sc, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = sc.x0 + rng.normal(0.0, 0.05, 36)
    return x, sc.xi0() + rng.normal(0.0, 0.05, sc.xi0().size)


@slow
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_one_do_step_is_the_flight_computers_step(fmi_version):
    """At t = 1.3 s with a perturbed x and xi: u = the CasADi feedback, and xi after
    doStep over the period and then over 2.5 ms (the step the master gives is h) =
    ``xi_update_function`` evaluated by CasADi; not forward Euler (which differs
    from it by 1.8e-3 at the period)."""
    require_tool("fmpy", "the controller FMU's instance", module=True)
    sc = _sc()
    x, xi = _perturbed(sc)
    t0 = 1.3
    ctrl = FmuInstance(_controller(fmi_version=fmi_version), "cs", "controller")
    try:
        ctrl.set("xi", xi)  # a state: settable before initialization
        ctrl.start(t0)
        ctrl.set("x", x)
        t, want_xi = t0, xi
        for h in (PERIOD, 0.0025):
            u, step, xi_dot = _python_step(sc, t, x, want_xi, h)
            got_u = ctrl.get("u")
            # the generated C and CasADi's virtual machine: measured 0 (bit-identical)
            assert np.max(np.abs(got_u - u)) <= 1e-14 * np.max(np.abs(u))
            ctrl.do_step(t, h)
            got = ctrl.get("xi")
            gap = float(np.max(np.abs(got - step)))
            euler = float(np.max(np.abs(want_xi + h * xi_dot - step)))
            print(f"\n[FMI {fmi_version}, h {h:g}] |xi - xi_update| = {gap:.3g}; Euler {euler:.3g}")
            assert gap <= 1e-14 * max(1.0, np.max(np.abs(step)))  # measured 0
            assert euler > 1e-9  # the linearly implicit part is there
            t, want_xi = t + h, step
    finally:
        ctrl.close()


@slow
def test_model_exchange_is_the_continuous_controller():
    """The same FMU in Model Exchange: der(xi.*) = the continuous law's rate xi_dot
    (CasADi), at a perturbed x and xi; the sampling is the co-simulation's."""
    require_tool("fmpy", "the controller FMU's instance", module=True)
    sc = _sc()
    x, xi = _perturbed(sc, 7)
    ctrl = FmuInstance(_controller(), "me", "controller")
    try:
        ctrl.start(0.7)
        ctrl.set("x", x)
        ctrl.set_states(xi)
        _, _, xi_dot = _python_step(sc, 0.7, x, xi, PERIOD)
        got = ctrl.derivatives()
        assert np.max(np.abs(got - xi_dot)) <= 1e-14 * np.max(np.abs(xi_dot))  # measured 0
    finally:
        ctrl.close()


@slow
def test_bad_input_is_refused_with_a_message():
    """A NaN in x: fmi2Error and a message naming the variable, nothing stored; an x
    so large that the step overflows: doStep returns fmi2Error with a message naming
    the state that became non-finite (route: the FMU's log, IEEE overflow of 1e200^2)."""
    require_tool("fmpy", "the controller FMU's instance", module=True)
    sc = _sc()
    log = Logged()
    ctrl = FmuInstance(_controller(), "cs", "controller", logger=log)
    try:
        ctrl.start(0.0)
        bad = sc.x0.copy()
        bad[0] = math.nan
        with pytest.raises(FMICallException, match="status 3"):
            ctrl.set("x", bad)
        assert any("x.p_x" in m and "finite" in m for m in log.errors()), log.messages
        assert np.array_equal(ctrl.get("x"), sc.x0)
        log.clear()
        huge = sc.x0.copy()
        huge[[0, 24]] = 1e200  # the rod's position and velocity
        ctrl.set("x", huge)
        with pytest.raises(FMICallException, match="status 3"):
            ctrl.do_step(0.0, PERIOD)
        assert any(
            "doStep" in m and "became non-finite" in m and "xi." in m for m in log.errors()
        ), log.messages
    finally:
        ctrl.close()


def _gauss_seidel(plant: Path, controller: Path, duration: float, step: float, every: int):
    """fmpy's two slaves in a Gauss-Seidel loop (x -> controller, u -> plant, both
    step), logging (t, x, xi) every ``every`` steps."""
    p = FmuInstance(plant, "cs", "plant").start(0.0, duration)
    c = FmuInstance(controller, "cs", "controller").start(0.0, duration)
    times, xs, xis = [], [], []
    try:
        n = int(round(duration / step))
        for k in range(n + 1):
            t = k * step
            c.set("x", p.get("x"))
            p.set("u", c.get("u"))
            if k % every == 0:
                times.append(t)
                xs.append(p.get("x"))
                xis.append(c.get("xi"))
            if k == n:
                break
            p.do_step(t, step)
            c.do_step(t, step)
    finally:
        p.close()
        c.close()
    return np.array(times), np.array(xs).T, np.array(xis).T


@functools.cache
def _diagram(name: str):
    return simulate(_sc(name), engine="diagram")


def _against_diagram(name: str, controller: Path | None = None) -> tuple[float, float]:
    controller = _controller(name) if controller is None else controller
    times, x, xi = _gauss_seidel(_plant(name), controller, DURATION, PERIOD, 5)
    drake = _diagram(name)
    common = np.isin(np.round(drake.times, 9), np.round(times, 9))
    assert common.sum() == len(times)
    dx = float(np.max(np.abs(x - drake.logs["x"][:, common])))
    dxi = float(np.max(np.abs(xi - drake.logs["xi"][:, common])))
    moved = float(np.max(np.abs(drake.logs["xi"][:, -1] - drake.logs["xi"][:, 0])))
    print(f"\n[{name}, 250 Hz, {DURATION} s] |x - Diagram| = {dx:.3g}, |xi - Diagram| = "
          f"{dxi:.3g} (xi moved {moved:.3g})")  # fmt: skip
    assert moved > 1e-3  # the controller state does move
    return dx, dxi


@slow
def test_problem_1_co_simulation_is_the_diagrams_sampled_loop():
    """Problem 1 under the figures' mismatch, 250 Hz, 2 s: the FMU pair in fmpy at the
    period against the Diagram's sampled loop. The continuous robust controller's FMU
    (no control section: xi by RK4 over the step) in the same loop is far off: the
    flight computer's step is what the Diagram flies."""
    require_tool("fmpy", "the fmpy master", module=True)
    name = "paper_manipulator_robust"
    dx, dxi = _against_diagram(name)
    # measured 9.1e-12 in x: the plant FMU's RK4 in 1 ms substeps (2.6e-12 with 0.25 ms)
    assert dx <= 3e-11
    assert dxi <= 6e-11  # measured 2.0e-11 (|xi| up to 17)
    rk4, _ = _against_diagram(name, built_fmu(scenario(name), "controller"))
    assert rk4 > 1e-3  # measured 4.7e-3


@slow
def test_problem_2_co_simulation_is_the_diagrams_sampled_loop():
    """Problem 2 (the offset estimate's stiff mode) under the figures' mismatch,
    250 Hz, 2 s: the FMU pair in fmpy at the period against the Diagram."""
    require_tool("fmpy", "the fmpy master", module=True)
    dx, dxi = _against_diagram("paper_slung_robust")
    assert dx <= 5e-11  # measured 1.7e-11
    # measured 1.9e-10: x's gap through the estimates' gains (|xi| up to 17)
    assert dxi <= 6e-10
