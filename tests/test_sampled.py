"""The sampled-data controller (``rodlift_drake.model.sampling``,
``rodlift_drake.systems.sampling``): the Diagram's sampled loop against a
hand-written sampled-data loop (scipy's solve_ivp of the plant's vector field X
(9b) between the switch times, the command from ``feedback_function`` held, the
robust state by linearly implicit Euler with a difference Jacobian, the commands
through a list as the delay), with and without the 1.7 kg carrier; a fast rate
without delay against the continuous loop (first order in the period); bad input."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from scipy.integrate import solve_ivp

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.functions import (
    check_laws,
    compensation_function,
    feedback_function,
    plant_functions,
    vehicle_functions,
)
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.sampling import SampledControl
from rodlift_drake.model.vehicle import hover_thrusts, vehicle_kind
from rodlift_drake.scenario import load_scenario
from rodlift_drake.systems.diagram import build_closed_loop

ROBUST_P1 = "diagrams/paper_manipulator_robust.yaml"
VEHICLE_P1 = "diagrams/vehicle_manipulator_robust.yaml"


def _scenario(path: str, duration: float, control: dict | None):
    data = {**load_scenario(path).resolved, "engine": "diagram", "duration": duration}
    if control is not None:
        data["control"] = control
    return load_scenario(data)


def _diagram_states(sc, times) -> tuple[np.ndarray, np.ndarray]:
    """The plant's x and the controller's xi at ``times`` (each a step end: the
    simulator is advanced to it), Drake's RK5 at accuracy 1e-11."""
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    sim = Simulator(loop.diagram)
    integrator = ResetIntegratorFromFlags(sim, "runge_kutta5", 0.01)
    integrator.set_target_accuracy(1e-11)
    sim.Initialize()
    root = sim.get_context()
    plant_ctx = loop.plant.GetMyContextFromRoot(root)
    ctrl_ctx = loop.controller.GetMyContextFromRoot(root)
    xs, xis = [], []
    for t in times:
        sim.AdvanceTo(t)
        xs.append(loop.plant.GetOutputPort("x").Eval(plant_ctx).copy())
        xis.append(ctrl_ctx.get_continuous_state_vector().CopyToVector())
    return np.array(xs), np.array(xis)


def _implicit_euler_rate(f, xi: np.ndarray, h: float) -> np.ndarray:
    """(xi_{k+1} - xi_k) / h of the linearly implicit Euler step xi_k + h (I - h J)^{-1}
    f(xi_k), with J by central differences of f (step 1e-6; not CasADi's Jacobian)."""
    f0 = f(xi)
    J = np.empty((xi.size, xi.size))
    for i in range(xi.size):
        e = np.zeros_like(xi)
        e[i] = 1e-6
        J[:, i] = (f(xi + e) - f(xi - e)) / 2e-6
    return np.linalg.solve(np.eye(xi.size) - h * J, f0)


def _hand_loop(sc, times) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The sampled-data loop written out: at t_k = k h the command from
    ``feedback_function`` (and with a vehicle the lead and the allocation) at
    (x(t_k), jet(t_k), xi_k); xi_{k+1} = xi_k + h (I - h J_k)^{-1} xi_dot_k (J_k by
    differences, ``_implicit_euler_rate``); the command of t_k in
    force on [t_k + d, t_{k+1} + d) (u_0 before d); solve_ivp (DOP853, rtol 1e-12)
    of X (9b) with the plant's constants, and the rotors' lag, between switch times.
    Returns x and xi at ``times`` and the commands in force there (rows, N): u, and
    with a vehicle rotor_command, tau_m (problem 1), saturated and the plant's input
    u_applied from the rotors' thrusts at that time. A time within 1e-12 of a switch
    sees the command switched there."""
    c: SampledControl = sc.control
    h, d = c.period, c.delay_s
    prob, laws = sc.problem, check_laws(sc.problem, sc.laws)
    pc, pp, gv, rv = (
        sc.controller_params.vector(),
        sc.plant_params.vector(),
        sc.gains,
        sc.robust_gains,
    )
    fb = feedback_function(prob, laws, sc.cascade, True, sc.robust)
    X = plant_functions(prob)["X"]
    veh = sc.vehicle
    kind = vehicle_kind(veh)
    joint = problem_of(prob).has_joint_torque
    if veh is not None:
        vf = vehicle_functions(prob)
        comp = compensation_function(prob, laws, sc.cascade, sc.robust)
        vp = veh.vector()
        f0 = hover_thrusts(sc.plant_params.m, sc.plant_params.M, sc.plant_params.g)

    def compute(t, x, xi, thrust):
        """(what the plant or the rotors receive, the rate of xi, what is logged)"""
        jet = sc.reference.jet_vector(prob, t)
        out = fb(x, jet, gv, pc, xi, rv)
        u, xi_dot = np.array(out[0]).ravel(), np.array(out[5]).ravel()
        xi_dot = _implicit_euler_rate(
            lambda z: np.array(fb(x, jet, gv, pc, z, rv)[5]).ravel(), xi, h
        )
        if veh is None:
            return u, xi_dot, {"u": u}
        jet_rate = sc.reference.jet_rate_matrix(prob, np.array([t])).reshape(-1)
        if kind == "compensated":
            w = comp(x, jet, jet_rate, gv, pc, xi, rv, thrust, vp)
            alloc = vf["allocate_led"](u, w, vp)
        else:
            alloc = vf["allocate"](u, vp)
        cmd = np.array(alloc[0]).ravel()
        tau = np.array(alloc[1]).ravel() if joint else np.zeros(0)
        logged = {"u": u, "rotor_command": cmd, "saturated": np.array(alloc[2]).ravel()}
        if joint:
            logged["tau_m"] = tau
        return np.concatenate([cmd, tau]), xi_dot, logged

    def rhs(_t, s, cmd):
        x = s[:36]
        if veh is None:
            return np.array(X(x, cmd, pp)).ravel()
        f = s[36:]
        u = np.array(vf["plant_input"](f, cmd[4:], vp)).ravel()
        fdot = np.array(vf["motors"](f, cmd[:4], vp)).ravel()
        return np.concatenate([np.array(X(x, u, pp)).ravel(), fdot])

    s = np.array(sc.x0, dtype=float)
    if veh is not None:
        s = np.concatenate([s, f0])
    xi = sc.xi0()
    t_end = float(times[-1])
    n_samples = int(np.floor(t_end / h + 1e-9)) + 1
    sample_t = h * np.arange(n_samples)
    cmds = []
    # events: (time, kind) with kind 0 a sample, 1 a switch; a switch at the time of a
    # sample applies the command of that sample when the delay is 0
    switch_t = sample_t + d
    events = sorted(
        [(t, 0, k) for k, t in enumerate(sample_t)] + [(t, 1, k) for k, t in enumerate(switch_t)],
        key=lambda e: (round(e[0] / h * 1e6), e[1]),
    )
    t_now, applied = 0.0, None
    out_x, out_xi, out_held = [], [], []
    todo = list(times)
    xi_rate = np.zeros_like(xi)

    def record():
        held = dict(applied[1])
        if veh is not None:  # the rotors' thrusts now (lagged) and the held joint torque
            f = s[36:] if veh.has_lag else applied[0][:4]
            held["u_applied"] = np.array(vf["plant_input"](f, applied[0][4:], vp)).ravel()
        out_x.append(s[:36].copy())
        out_xi.append(xi.copy())
        out_held.append(held)

    def advance(t_to, final=False):
        """To t_to, recording the times before it (up to it at the end)."""
        nonlocal s, t_now, xi
        while todo and (todo[0] <= t_to + 1e-12 if final else todo[0] < t_to - 1e-12):
            tq = todo.pop(0)
            if tq > t_now:
                sol = solve_ivp(
                    rhs, (t_now, tq), s, method="DOP853", rtol=1e-12, atol=1e-12, args=(applied[0],)
                )
                s = sol.y[:, -1]
                xi = xi + (tq - t_now) * xi_rate
                t_now = tq
            record()
        if t_to > t_now:
            sol = solve_ivp(
                rhs, (t_now, t_to), s, method="DOP853", rtol=1e-12, atol=1e-12, args=(applied[0],)
            )
            s = sol.y[:, -1]
            xi = xi + (t_to - t_now) * xi_rate
            t_now = t_to

    for t_ev, kind_ev, k in events:
        if t_ev > t_end + 1e-12:
            break
        if applied is not None:
            advance(t_ev)
        if kind_ev == 0:
            thrust = s[36:] if veh is not None else None
            cmd, rate, logged = compute(t_ev, s[:36], xi, thrust)
            cmds.append((cmd, logged))
            xi_rate = rate
            if applied is None:
                applied = cmds[0]  # u_0 until the first command arrives
        else:
            applied = cmds[k]
    advance(t_end, final=True)
    held = {key: np.array([r[key] for r in out_held]).T for key in out_held[0]}
    return np.array(out_x), np.array(out_xi), held


@pytest.mark.parametrize(
    ("path", "control", "tol"),
    [
        # 100 Hz, 13 ms: one whole period and a 3 ms remainder (two events per period)
        (ROBUST_P1, {"rate_hz": 100.0, "delay_s": 0.013}, 3e-10),
        # the carrier: the lead from the rotors' thrusts at the sample, held commands
        # (slow: the hand loop calls CasADi on every right-hand side, 13 s)
        pytest.param(
            VEHICLE_P1, {"rate_hz": 250.0, "delay_s": 0.002}, 1e-9, marks=pytest.mark.slow
        ),
    ],
)
def test_sampled_diagram_against_hand_loop(path, control, tol):
    """The Diagram's sampled loop (robust controller, the paper's mismatch) against
    the hand-written sampled-data loop of ``_hand_loop`` over 1 s: x at 0.25 s steps
    and xi. Both integrate the same piecewise-smooth loop (RK5 at 1e-11, DOP853 at
    1e-12); measured max |dx| 1.6e-11, |dxi| 9.4e-11 (no vehicle; the difference
    Jacobian's error in the hand loop's xi step), 2.9e-10 and 6.8e-11 (carrier, measured with the
    earlier robust controller and forward Euler); tolerance 3e-10 and 1e-9. The same
    loop without the delay ends 5.2e-2 (no vehicle) and 1.3e-2 (carrier) away."""
    sc = _scenario(path, 1.0, control)
    times = np.array([0.25, 0.5, 0.75, 1.0])
    x_d, xi_d = _diagram_states(sc, times)
    x_h, xi_h, _ = _hand_loop(sc, times)
    assert np.max(np.abs(x_d - x_h)) < tol
    assert np.max(np.abs(xi_d - xi_h)) < tol
    # the delay matters at this size: the loop without it is far off
    sc0 = _scenario(path, 1.0, {**control, "delay_s": 0.0})
    x_0, _ = _diagram_states(sc0, times[-1:])
    assert np.max(np.abs(x_0[-1] - x_d[-1])) > 1e3 * tol


@pytest.mark.parametrize(
    ("path", "slack"),
    [
        ("diagrams/paper_manipulator_robust.yaml", 0.02),
        pytest.param("diagrams/paper_slung_robust.yaml", 0.05, marks=pytest.mark.slow),
    ],
)
def test_fast_rate_converges_to_continuous_loop_first_order(path, slack):
    """Rates 250, 500, 1000, 2000 Hz without delay against the continuous Diagram over
    0.5 s (robust controller, the paper's mismatch; xi by the linearly implicit step):
    the state's distance at 0.5 s halves with the period, first order as the
    zero-order hold's O(h) error in u and the step's O(h) error in xi say. Problem 1:
    max |dx| 3.28e-3, 1.62e-3, 8.06e-4, 4.02e-4 (orders 1.016, 1.008, 1.004); problem 2
    (the offset estimate's stiff filters): 9.87e-3, 4.88e-3, 2.42e-3, 1.21e-3 (orders
    1.017, 1.008, 1.004); tolerances 0.02 and 0.05 on the order."""
    times = np.array([0.5])
    x_c, _ = _diagram_states(_scenario(path, 0.5, None), times)
    errs = []
    for rate in (250.0, 500.0, 1000.0, 2000.0):
        x_s, _ = _diagram_states(_scenario(path, 0.5, {"rate_hz": rate}), times)
        errs.append(np.max(np.abs(x_s[-1] - x_c[-1])))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(orders - 1.0) < slack), (errs, orders)


@pytest.mark.parametrize(
    ("control", "key"),
    [
        ({"rate_hz": 0.0}, "control.rate_hz"),
        ({"rate_hz": -250.0}, "control.rate_hz"),
        ({"rate_hz": 250.0, "delay_s": -0.001}, "control.delay_s"),
        ({"rate_hz": 250.0, "jitter": 0.1}, "jitter"),
    ],
)
def test_bad_control_section(control, key):
    """Rate not positive, negative delay, unknown key: ScenarioError naming the key."""
    data = {**load_scenario(ROBUST_P1).resolved, "engine": "diagram", "control": control}
    with pytest.raises(ScenarioError, match=key):
        load_scenario(data)


def test_delay_split():
    """d = n h + r: 2 ms at 500 Hz is one whole period (no remainder from rounding),
    13 ms at 100 Hz one period and 3 ms, 2 ms at 250 Hz none and 2 ms."""
    assert SampledControl(500.0, 0.002).split_delay() == (1, 0.0)
    n, r = SampledControl(100.0, 0.013).split_delay()
    assert n == 1 and r == pytest.approx(0.003, abs=1e-15)
    assert SampledControl(250.0, 0.002).split_delay() == (0, 0.002)


def test_predictor_against_solve_ivp():
    """The predictor (``predict``: the state at t_k + d + h/2) against solve_ivp
    (DOP853, rtol 1e-12) of X (9b) with the controller's constants and the commands
    read from the block's buffer: 100 Hz, 13 ms, so that the horizon of 18 ms holds
    the command of sample k-2 for 3 ms and that of k-1 after it (the newest one
    stands in for u_k past t_k + d). Measured max |dx| 1.2e-11 (RK4 in 2.5 ms steps);
    tolerance 5e-11, against 2.7e-2 that the prediction moves the state."""
    sc = _scenario(ROBUST_P1, 1.0, {"rate_hz": 100.0, "delay_s": 0.013, "predict": True})
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    sim = Simulator(loop.diagram)
    sim.Initialize()
    sim.AdvanceTo(0.5)  # a sample time; its update is not yet made
    root = sim.get_context()
    ctrl = loop.controller
    ctx = ctrl.GetMyContextFromRoot(root)
    x = ctrl.GetInputPort("x").Eval(ctx).copy()
    xi = ctx.get_continuous_state_vector().CopyToVector()
    laws = check_laws(sc.problem, sc.laws)
    fb = feedback_function(sc.problem, laws, sc.cascade, True, sc.robust)
    jet = sc.reference.jet_vector(sc.problem, 0.5)
    out = fb(x, jet, sc.gains, sc.controller_params.vector(), xi, sc.robust_gains)
    rate, pv = np.array(out[5]).ravel(), np.array(out[6]).ravel()
    x_pred, xi_pred, _, t_law = ctrl._predict(ctx, x, xi, rate, None)
    assert t_law == pytest.approx(0.518, abs=1e-12)
    sent = ctx.get_discrete_state(1).value()  # the buffer, newest first: u_{k-1}, u_{k-2}
    u1, u2 = sent[0:7], sent[7:14]
    X = plant_functions(sc.problem)["X"]

    def rhs(_t, s, u):
        return np.array(X(s, u, pv)).ravel()

    s = solve_ivp(rhs, (0.0, 0.003), x, "DOP853", rtol=1e-12, atol=1e-12, args=(u2,)).y[:, -1]
    s = solve_ivp(rhs, (0.003, 0.018), s, "DOP853", rtol=1e-12, atol=1e-12, args=(u1,)).y[:, -1]
    assert np.max(np.abs(x_pred - s)) < 5e-11
    assert np.max(np.abs(s - x)) > 1e-2
    assert np.max(np.abs(xi_pred - (xi + 0.018 * rate))) < 1e-15


@pytest.mark.parametrize(
    ("path", "control"),
    [
        # 100 Hz, 13 ms: the switches (3 ms after the samples) never fall on a log time
        (ROBUST_P1, {"rate_hz": 100.0, "delay_s": 0.013}),
        # 250 Hz, 4 ms: one whole period, every other log time is a switch time
        (ROBUST_P1, {"rate_hz": 250.0, "delay_s": 0.004}),
        # the carrier: held rotor commands, the give-way flag, the plant's input
        pytest.param(VEHICLE_P1, {"rate_hz": 250.0, "delay_s": 0.002}, marks=pytest.mark.slow),
    ],
)
def test_sampled_logs_are_the_held_commands(path, control):
    """``simulate``'s log of a sampled run (the diagram engine, steps ending at every
    log time, the commands in force read from the flight computer's block after the
    updates due then) against the hand-written sampled loop's held commands at the
    log times (``_hand_loop``), 0.3 s: u, and on the carrier the rotor commands, the
    give-way flag and the plant's input u_applied; x too. Measured max |du| 1.2e-11
    (100 Hz), 2.0e-12 (250 Hz), |dx| 3.2e-12, 2.5e-13 (the scenario's RK5 at 1e-10
    against DOP853 at 1e-12); carrier |du| 1.5e-9, |drotor_command| 7.9e-9,
    |du_applied| 1.5e-9, |dx| 5.0e-9, the flag equal; tolerance 3e-11 (2e-8
    carrier). The continuous law at the logged states (what the logs showed before)
    is 0.014, 0.0042 and 0.0035 away (asserted above 1e-4)."""
    from rodlift_drake.simulation import simulate

    sc = _scenario(path, 0.3, control)
    res = simulate(sc)
    x_h, _, held = _hand_loop(sc, res.times)
    tol = 2e-8 if sc.vehicle is not None else 3e-11
    assert np.max(np.abs(res.logs["x"] - x_h.T)) < tol
    assert np.max(np.abs(res.logs["u"] - held["u"])) < tol
    if sc.vehicle is not None:
        for key in ("rotor_command", "saturated", "u_applied"):
            assert np.max(np.abs(res.logs[key] - held[key])) < tol, key
    # the continuous law at the logged states is not what was flown
    laws = check_laws(sc.problem, sc.laws)
    law = feedback_function(sc.problem, laws, sc.cascade, True, sc.robust)
    jets = sc.reference.jet_matrix(sc.problem, res.times)
    cont = np.array(
        [
            np.array(
                law(
                    res.logs["x"][:, i],
                    jets[:, i],
                    sc.gains,
                    sc.controller_params.vector(),
                    res.logs["xi"][:, i],
                    sc.robust_gains,
                )[0]
            ).ravel()
            for i in range(len(res.times))
        ]
    ).T
    assert np.max(np.abs(cont - held["u"])) > 1e-4


ROBUST_P2 = "diagrams/paper_slung_robust.yaml"


def test_xi_update_is_the_linearly_implicit_step_where_euler_is_unstable():
    """``xi_update_function`` (CasADi's exact Jacobian and linear solve) against the
    step written out here, xi + h (I - h J)^{-1} xi_dot with J by central differences
    of ``feedback_function``'s xi_dot and numpy's solve, at problem 2's initial state
    with the rod turning at 1.24 rad/s, where the offset estimate is stiff at 250 Hz:
    h |d kappa'/d kappa| = h gamma |Phi|^2 = 3.50 (Phi = lambda w with the filters
    empty), so forward Euler's factor 1 + h J_kk = -2.50 would grow the error while
    the step's own, 1 / (1 - h J_kk), is 0.222. Measured max |d xi_next| 7.6e-10 (the
    differences' error), |d rate| 1.9e-7 (the same over h); tolerances 2e-9, 5e-7."""
    from rodlift_drake.model.robust import state_layout
    from rodlift_drake.model.sampling import xi_update_function

    sc = _scenario(ROBUST_P2, 1.0, {"rate_hz": 250.0})
    laws = check_laws(sc.problem, sc.laws)
    fb = feedback_function(sc.problem, laws, sc.cascade, True, sc.robust)
    step = xi_update_function(sc.problem, laws, sc.cascade, sc.robust)
    x = np.array(sc.x0, dtype=float)
    x[27:30] = [1.2, 0.3, 0.0]  # the rod's angular velocity
    jet = sc.reference.jet_vector(sc.problem, 0.3)
    gv, pc, rv, h = sc.gains, sc.controller_params.vector(), sc.robust_gains, 0.004
    xi = sc.xi0() + 0.01 * np.arange(len(sc.xi0()))  # off the priors a little
    got = step(x, jet, gv, pc, xi, rv, h)

    def f(z):
        return np.array(fb(x, jet, gv, pc, z, rv)[5]).ravel()

    rate = _implicit_euler_rate(f, xi, h)
    assert np.max(np.abs(np.array(got[0]).ravel() - (xi + h * rate))) < 2e-9
    assert np.max(np.abs(np.array(got[1]).ravel() - rate)) < 5e-7
    assert np.array_equal(np.array(got[2]).ravel(), f(xi))
    k = state_layout(sc.problem, sc.robust)["kappa"][0]
    e = np.zeros_like(xi)
    e[k] = 1e-6
    J_kk = (f(xi + e)[k] - f(xi - e)[k]) / 2e-6
    assert h * -J_kk > 3.0  # forward Euler: |1 + h J_kk| > 2
    assert 0.0 < 1.0 / (1.0 - h * J_kk) < 0.25


@pytest.mark.slow
def test_problem2_at_250hz_holds_with_the_step():
    """Problem 2, robust controller under the paper's mismatch, ideal vehicle, 250 Hz
    without delay, 2.2 s (the window 1.75-1.95 s where the offset estimate is stiff:
    with the robust controller before the disturbance observers, forward Euler of xi
    diverged there and stopped the run at 1.85 s; with the current one Euler holds
    too, so the contrast is no longer asserted): with the linearly implicit step the
    run ends and the estimate stays within its bounds [0.25, 4] (max |kappa| 2.03
    measured over the logged samples with the earlier controller)."""
    from rodlift_drake.model.robust import state_layout
    from rodlift_drake.simulation import simulate

    sc = _scenario(ROBUST_P2, 2.2, {"rate_hz": 250.0})
    k = state_layout(sc.problem, sc.robust)["kappa"][0]
    run = simulate(sc)
    assert run.times[-1] == pytest.approx(2.2)
    kappa = run.logs["xi"][k]
    assert np.all(np.isfinite(kappa)) and np.max(np.abs(kappa)) < 4.0


@pytest.mark.parametrize(
    ("section", "value", "key"),
    [
        ("control", {"rate_hz": 0}, "control.rate_hz"),
        ("control", {"rate_hz": 250, "delay_s": -0.002}, "control.delay_s"),
        ("control", {"rate_hz": 250, "hold": "second"}, "control.hold"),
        ("sensors", {"velocity_m_s": -0.01}, "sensors.velocity_m_s"),
        ("sensors", {"body_rate_rad_s": -0.01}, "sensors.body_rate_rad_s"),
        ("wind", {"turbulence": "gale"}, "wind.turbulence"),
        ("wind", {"mean_m_s": [1.0, 0.0, 0.0, 0.0]}, "wind.mean_m_s"),
    ],
)
def test_bad_condition_sections_exit_2_naming_the_key(tmp_path, capsys, section, value, key):
    """``rodlift check`` of a scenario file with a bad flight-condition key: exit
    status 2 and the key named on stderr (the CLI's handling of ScenarioError)."""
    import yaml

    from rodlift_drake.cli import main as cli_main

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"problem": "slung", "duration": 1.0, section: value}))
    assert cli_main(["check", str(path)]) == 2
    assert key in capsys.readouterr().err
