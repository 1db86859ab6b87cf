"""The controller FMU with the robust controller's state xi (observers, mass estimates
and their filters), under the figures' parameter mismatch, checked by independent routes:

- Model Exchange: the plant and controller FMUs integrated together by fmpy's CVode
  (xi a continuous state of the controller FMU) against the Drake closed loop of the
  same scenario (``rodlift_drake.simulate``, the fused engine: CVODES on the CasADi
  loop); FMI 3.0 against FMI 2.0 (the other wrapper);
- Co-Simulation: fmpy's Gauss-Seidel loop at 1 ms against a Python model of the
  sampled-data loop (CasADi model functions, RK4 for the plant with u held and for xi
  with x held, the same exchange order), and halving the step halves the deviation
  from the Drake run;
- the directional derivatives in xi against central differences of the FMU, and the
  estimates' d m_hat / d mu_m = m_c, d M_hat / d mu_M = M_c by hand;
- the closed-loop Jacobian from the two FMUs' directional derivatives against the
  augmented loop of ``rodlift stability`` (Drake ``Linearize`` of the Diagram);
- FMU state get/set/serialize carries xi.

Problem 1's robust pair is built once (both FMI 2.0 FMUs of
``diagrams/paper_manipulator_robust.yaml``); its variables, 0.5 s of co-simulation
against the Python loop, the directional derivatives and the FMU state are in the
fast suite, the long runs, problem 2 and the linearization are slow tests.
"""

from __future__ import annotations

import functools
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from fmpy import read_model_description

from fmu_helpers import built_fmu, scenario
from rodlift_drake.analysis.report import match
from rodlift_drake.analysis.stability import StabilityOptions, stability
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.model.functions import (
    check_laws,
    feedback_function,
    plant_functions,
    reference_jet_function,
)
from rodlift_drake.model.robust import initial_state, state_labels, state_size
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_fmu import cosim
from rodlift_fmu.access import FmuInstance
from rodlift_fmu.linearize import linearize

#: the long runs (20-30 s of the paper's reference, problem 2's controller, the
#: linearization) are slow tests, run by .ci/run after the fast suite; the fast suite
#: builds problem 1's robust controller once (about 7 s) for the short checks
slow = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
STEP = 1e-3
CS_DURATION = 5.0


def robust_pair(name: str, fmi_version: int = 2) -> tuple[Path, Path]:
    sc = scenario(name)
    return built_fmu(sc, "plant", fmi_version), built_fmu(sc, "controller", fmi_version)


@pytest.fixture(scope="module")
def drake_manipulator():
    return simulate(load_scenario(scenario("paper_manipulator_robust")))


def test_controller_variables_carry_the_robust_state():
    """The model description declares xi as continuous states with derivatives, the
    estimates as outputs, the robust gains as tunable parameters (route: the
    scenario's robust section and the state layout of the model)."""
    _, controller = robust_pair("paper_manipulator_robust")
    md = read_model_description(str(controller))
    names = {v.name: v for v in md.modelVariables}
    spec = load_scenario(scenario("paper_manipulator_robust")).robust
    states = [f"xi.{label}" for label in state_labels("manipulator", spec)]
    assert states[:8] == [
        "xi.z_p_x", "xi.z_p_y", "xi.z_p_z", "xi.z_r_x", "xi.z_r_y", "xi.z_r_z", "xi.mu_m",
        "xi.mu_M",
    ]  # fmt: skip
    assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in states]
    assert md.numberOfContinuousStates == len(states) == 26
    assert [float(names[s].start) for s in states] == initial_state("manipulator", spec)
    assert names["estimated_m"].causality == "output"
    assert names["estimated_M"].causality == "output"
    assert names["robust.integral.bandwidth"].variability == "tunable"
    assert float(names["robust.integral.bandwidth"].start) == 3.0


@slow
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_model_exchange_loop_matches_the_drake_run(drake_manipulator, fmi_version):
    """20 s of the paper's reference: the FMUs integrated by CVode reproduce the Drake
    run's state to 7.5e-9 (measured; fmpy's CVode at rtol 1e-10 against CVODES) and its
    summary metrics; FMI 3.0 gives the FMI 2.0 trajectory exactly."""
    plant, controller = robust_pair("paper_manipulator_robust", fmi_version)
    result = cosim.cosimulate(plant, controller, "fmpy-me", 20.0, STEP, 10)
    drake = drake_manipulator
    dev = float(np.max(np.abs(result.x - drake.logs["x"])))
    _, metrics = cosim.metrics(result)
    print(f"\n[robust ME, FMI {fmi_version}] max |x - x_Drake| = {dev:.3g}")
    assert dev < 2e-7
    for key in ("position_error_tail_max_m", "rod_attitude_error_tail_max_deg"):
        assert abs(metrics[key] - drake.summary[key]) < 1e-6 * max(1.0, drake.summary[key])
    assert drake.summary["position_error_tail_max_m"] < 3e-4  # the robust controller's result
    if fmi_version == 3:
        two = cosim.cosimulate(*robust_pair("paper_manipulator_robust"), "fmpy-me", 20.0, STEP, 10)
        assert np.array_equal(result.x, two.x)


def discrete_loop(sc, step: float, n: int) -> np.ndarray:
    """The sampled-data loop in Python (CasADi): at t_k, u = K(t_k, x_k, xi_k); the
    plant by RK4 with u held, xi by RK4 with x_k held and the reference at the stages'
    times; quaternions renormalised. Returns x at t_0 .. t_n (36 x (n+1))."""
    key = check_laws(sc.problem, sc.laws)
    fb = feedback_function(sc.problem, key, sc.cascade, jet_input=True, robust=sc.robust)
    jet = reference_jet_function(sc.problem)
    pf = plant_functions(sc.problem)
    pp, pc = ca.DM(sc.plant_params.vector()), ca.DM(sc.controller_params.vector())
    rp, gv, rv = sc.reference.family_vector(), sc.gains, sc.robust_gains
    nxi = sc.xi0().size
    z, xi, t = ca.SX.sym("z", 20), ca.SX.sym("xi", nxi), ca.SX.sym("t")
    x = pf["x_of_z"](z, pp)

    def controller(tau, state):
        out = fb(x, jet(tau, rp), gv, pc, state, rv)
        return out[0], out[5]

    u = controller(t, xi)[0]

    def rk4(f, y):
        k1 = f(0.0, y)
        k2 = f(0.5 * step, y + 0.5 * step * k1)
        k3 = f(0.5 * step, y + 0.5 * step * k2)
        k4 = f(step, y + step * k3)
        return y + step / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    zn = rk4(lambda _, zz: pf["zdot"](zz, u, pp), z)
    zn = ca.vertcat(
        zn[0:3], zn[3:7] / ca.norm_2(zn[3:7]), zn[7:11] / ca.norm_2(zn[7:11]), zn[11:20]
    )
    xin = rk4(lambda dt, s: controller(t + dt, s)[1], xi)
    carry = ca.vertcat(z, xi)
    one = ca.Function("one", [carry, t], [ca.vertcat(zn, xin), x])
    carries, xs = one.mapaccum("loop", n)(
        np.concatenate([state_to_internal(sc.x0, sc.plant_params.l), sc.xi0()]),
        np.arange(n) * step,
    )
    x_end = pf["x_of_z"](carries[:20, -1], pp)
    return np.hstack([np.asarray(xs), np.asarray(x_end)])


@functools.cache
def _fmpy_run(duration: float, step: float) -> cosim.CosimResult:
    """fmpy's Gauss-Seidel loop of the robust pair, logged every 10 ms."""
    plant, controller = robust_pair("paper_manipulator_robust")
    return cosim.cosimulate(plant, controller, "fmpy", duration, step, int(round(0.01 / step)))


@pytest.mark.parametrize("duration", [0.5, pytest.param(CS_DURATION, marks=slow)])
def test_co_simulation_is_the_sampled_data_loop(duration):
    """fmpy's Gauss-Seidel loop runs the robust controller FMU (and the plant FMU)
    exactly as the Python sampled-data loop with the Python robust controller
    (``discrete_loop``: ``feedback_function(robust=...)``, RK4): 0.5 s in the fast suite,
    5 s in the slow one (measured 3.1e-15 over 5 s)."""
    sc = load_scenario(scenario("paper_manipulator_robust"))
    n = int(round(duration / STEP))
    result = _fmpy_run(duration, STEP)
    gap = float(np.max(np.abs(result.x - discrete_loop(sc, STEP, n)[:, ::10])))
    print(f"\n[robust CS, {duration} s] |x - discrete loop| = {gap:.3g}")
    assert result.x.shape == (36, n // 10 + 1)
    # the FMUs' C against CasADi's virtual machine: an eps |x| (|x| <= 3) of round-off
    # per 1 ms step, a random walk in the loop's neutral directions (spin, yaw angle: not
    # contracted) over 5000 steps: sqrt(5000) eps 3 = 4.7e-14
    assert gap < 1e-13


@slow
def test_co_simulation_converges_to_the_drake_run():
    """The deviation of fmpy's loop from the Drake run (``simulate``) is the sampling:
    halving the step halves it (measured ratio 2.0)."""
    drake = simulate(load_scenario(scenario("paper_manipulator_robust", duration=CS_DURATION)))
    runs = (_fmpy_run(CS_DURATION, STEP), _fmpy_run(CS_DURATION, STEP / 2))
    dev = [float(np.max(np.abs(r.x - drake.logs["x"]))) for r in runs]
    print(f"\n[robust CS] deviation from Drake at h and h/2: {dev}")
    assert 1.8 <= dev[0] / dev[1] <= 2.2


def _me_instance(controller: Path) -> FmuInstance:
    inst = FmuInstance(controller, "me", "controller")
    inst.start(0.0)
    return inst


def test_directional_derivatives_in_the_controller_state():
    """d(u, der(xi), estimated_m, estimated_M)/d xi from the FMU's
    GetDirectionalDerivative against central differences of the FMU's own values (step
    1e-6; measured 5.7e-11 relative), and d estimated_m / d mu_m = m_c,
    d estimated_M / d mu_M = M_c (m_hat = m_c mu_m, M_hat = M_c mu_M, by hand)."""
    data = scenario("paper_manipulator_robust")
    sc = load_scenario(data)
    controller = built_fmu(data, "controller")
    rng = np.random.default_rng(5)
    unknowns = ["u", "der(xi)", "estimated_m", "estimated_M"]
    labels = state_labels("manipulator", sc.robust)
    n = len(labels)
    i_m, i_big = labels.index("mu_m"), labels.index("mu_M")
    with _me_instance(controller) as c:
        c.set_time(1.3)
        c.set("x", sc.x0)
        worst = 0.0
        for _ in range(3):
            xi = sc.xi0() + rng.normal(scale=0.05, size=n)
            c.set_states(xi)
            J = c.jacobian(unknowns, ["xi"])
            fd = np.zeros_like(J)
            for j in range(n):
                cols = []
                for sign in (1, -1):
                    c.set_states(xi + sign * 1e-6 * np.eye(n)[j])
                    cols.append(
                        np.concatenate([c.get("u"), c.derivatives(), c.get("estimated_m"),
                                        c.get("estimated_M")])
                    )  # fmt: skip
                fd[:, j] = (cols[0] - cols[1]) / 2e-6
            c.set_states(xi)
            worst = max(worst, float(np.max(np.abs(J - fd)) / max(1.0, np.abs(J).max())))
            m_c, big_m = sc.controller_params.m, sc.controller_params.M
            # a product by a constant: exact up to an ulp
            assert abs(J[-2, i_m] - m_c) < 1e-15 and abs(J[-1, i_big] - big_m) < 1e-15
            assert np.count_nonzero(J[-2:]) == 2
    print(f"\n[robust FMU] directional derivatives vs central differences: {worst:.3g}")
    assert worst < 5e-10


@slow
def test_closed_loop_jacobian_matches_the_augmented_stability_analysis():
    """At the (+,+) hover equilibrium of the robust loop under mismatch (z and xi from
    ``rodlift stability``), the Jacobian the importer builds from the two FMUs has the
    spectrum of the Drake Diagram's reduced linearization (measured 1.2e-7, the
    defective filter poles), the equilibrium residual vanishes and the verdict is
    stable."""
    data = scenario("hover_manipulator", robust={"integral": True, "estimation": True})
    model = stability(data, options=StabilityOptions(floquet=False)).models["++"]
    lin = linearize(
        built_fmu(data, "plant"), built_fmu(data, "controller"), z=model["z"], xi=model["xi"]
    )
    diff = match(lin.quotient_eigenvalues, np.linalg.eigvals(model["A"]))
    print(f"\n[robust FMU linearization] eigenvalues vs stability {diff:.3g}")
    n = 20 + state_size("manipulator", load_scenario(data).robust)
    assert lin.A.shape == (n, n) and lin.jacobian.equilibrium_residual < 1e-12
    # two Jacobians equal to ~8 eps |J|: the filters' many-fold pole -lambda is
    # defective (Jordan chains through the estimate), and its eigenvalues move by about
    # the square root of that (measured 1.2e-7 with the laws taking the observers'
    # estimates as held, 1.0e-8 before; the other poles as before, 1e-13); the
    # invariance ~1e2 eps of |A| = 2e-14
    assert diff < 4e-7 and lin.spectrum.invariance_error < 2e-14 and lin.stable


def test_fmu_state_round_trip_carries_the_controller_state():
    """Co-Simulation: after getFMUstate, steps that change xi are undone by setFMUstate,
    and a serialized state restores xi in a fresh instance, which then steps exactly
    as the original (route: the values before and after)."""
    _, controller = robust_pair("paper_manipulator_robust")
    sc = load_scenario(scenario("paper_manipulator_robust"))
    with FmuInstance(controller, "cs", "a") as a, FmuInstance(controller, "cs", "b") as b:
        a.start(0.0)
        b.start(0.0)
        a.set("x", sc.x0)
        for k in range(20):
            a.do_step(k * 0.01, 0.01)
        xi_then = a.get("xi")
        state = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(state)
        for k in range(20, 30):
            a.do_step(k * 0.01, 0.01)
        assert not np.array_equal(a.get("xi"), xi_then)
        a.fmu.setFMUstate(state)
        assert np.array_equal(a.get("xi"), xi_then)
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
        assert np.array_equal(b.get("xi"), xi_then)
        for inst in (a, b):
            inst.do_step(0.2, 0.05)
        assert np.array_equal(a.get("xi"), b.get("xi"))
        assert np.array_equal(a.get("u"), b.get("u"))


@slow
def test_slung_model_exchange_loop_matches_the_drake_run():
    """Problem 2 (30 s, integral and estimate): as for problem 1, the FMUs integrated
    by CVode against the Drake run (measured 2.0e-7 in x; the tail error agrees to 2.2e-10)."""
    plant, controller = robust_pair("paper_slung_robust")
    result = cosim.cosimulate(plant, controller, "fmpy-me", 30.0, STEP, 10)
    drake = simulate(load_scenario(scenario("paper_slung_robust")))
    dev = float(np.max(np.abs(result.x - drake.logs["x"])))
    _, metrics = cosim.metrics(result)
    key = "position_error_tail_max_m"
    diff = abs(metrics[key] - drake.summary[key])
    print(f"\n[robust slung ME] max |x - x_Drake| = {dev:.3g}, tail max differs by {diff:.3g}")
    assert dev < 1e-5
    assert diff < 2e-9


@slow
def test_slung_estimates_are_outputs_with_their_derivatives():
    """Problem 2's controller FMU outputs the estimates the controller uses: at random
    states mu_m, mu_M, kappa, estimated_m = m_c mu_m, estimated_M = M_c mu_M and
    estimated_k = kappa k_c with k_c = jxy_c / (l m_c) (by hand, from the scenario's
    controller_model), and the directional derivatives d estimated_k / d (mu_m, kappa)
    = (0, k_c) (measured exact to 1e-17)."""
    data = scenario("paper_slung_robust")
    sc = load_scenario(data)
    controller = built_fmu(data, "controller")
    md = read_model_description(str(controller))
    order = [v.variable.name for v in md.derivatives]
    i_m, i_big = order.index("der(xi.mu_m)"), order.index("der(xi.mu_M)")
    i_kappa = order.index("der(xi.kappa)")
    c_p = sc.controller_params
    k_c = c_p.jxy / (c_p.l * c_p.m)
    rng = np.random.default_rng(11)
    with _me_instance(controller) as c:
        c.set_time(0.7)
        c.set("x", sc.x0)
        for _ in range(3):
            xi = sc.xi0()
            xi[i_m], xi[i_big] = rng.uniform(0.95, 1.05), rng.uniform(0.95, 1.05)
            xi[i_kappa] = rng.uniform(0.8, 1.2)
            c.set_states(xi)
            # products by constants: an ulp of 0.3, 1.4 and 0.03
            assert abs(float(c.get("estimated_m")[0]) - xi[i_m] * c_p.m) < 1e-16
            assert abs(float(c.get("estimated_M")[0]) - xi[i_big] * c_p.M) < 3e-16
            assert abs(float(c.get("estimated_k")[0]) - xi[i_kappa] * k_c) < 1e-16
            J = c.jacobian(["estimated_k"], ["xi"])
            assert abs(J[0, i_kappa] - k_c) < 1e-15 and abs(J[0, i_m]) < 1e-15
