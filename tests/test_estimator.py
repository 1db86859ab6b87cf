"""The state estimator (``rodlift_drake.model.estimator``, ``rodlift_drake.systems.estimator``):
one step against a hand-written numpy step, the hover linearization against finite
differences, the gains against the Riccati recursion iterated by hand, the noise
reduction against the linear theory's Lyapunov equation, the estimate of an exact
model without noise against the true state, the Diagram against the fused engine,
bad input, and the target run of the conditions guide."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from helpers import GUIDE_NOISE, constrained_state, skew
from rodlift_drake import engines
from rodlift_drake.errors import ScenarioError
from rodlift_drake.metrics import summary_metrics
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.model.estimator import (
    ERROR_SIZE,
    GAIN_SIZE,
    MEASURED_SIZE,
    PREDICTION_STEPS,
    StateEstimator,
    command_size,
    coupled_gain,
    estimator_function,
    hover_linearization,
    steady_state_gain,
)
from rodlift_drake.model.functions import plant_functions
from rodlift_drake.model.native import NumericFunction
from rodlift_drake.model.numeric import vector_field
from rodlift_drake.model.sensors import SensorNoise, measure
from rodlift_drake.model.vehicle import PRESETS, Vehicle
from rodlift_drake.params import paper
from rodlift_drake.scenario import load_scenario

DIAGRAMS = "diagrams/"
NOISE = {k: v for k, v in GUIDE_NOISE.items() if k != "seed"}
CARRIER = Vehicle(**{k: v for k, v in PRESETS["carrier_1_7kg"].items()})


def _mixer(vehicle: Vehicle) -> np.ndarray:
    """A of w = A f, written out from the vehicle module's conventions (rotor i at
    theta_1 + 90 deg (i - 1), drag torque senses +, -, +, -)."""
    theta = np.radians(45.0 + 90.0 * np.arange(4))
    return np.vstack(
        [
            np.ones(4),
            vehicle.arm_m * np.sin(theta),
            -vehicle.arm_m * np.cos(theta),
            vehicle.torque_per_thrust_m * np.array([1.0, -1.0, 1.0, -1.0]),
        ]
    )


def _hand_step(problem, kind, x, f, first, second, h, r, x_meas, params, K):
    """One estimator step by hand: the 36-number state (and the motors) integrated by
    scipy's DOP853 under the two held commands, then the innovation with scipy's
    rotation logarithm and the correction K nu with its exponential."""
    pv = params
    joint = problem == "manipulator"
    T = CARRIER.time_constant_s
    A = _mixer(CARRIER)

    def rhs(_t, s, cmd):
        xs, fs = s[:36], s[36:]
        if kind == "ideal":
            return np.concatenate([vector_field(xs, cmd, pv), []])
        u = A @ fs if kind == "compensated" else A @ cmd[:4]
        if joint:
            u = np.concatenate([u, cmd[4:7]])
        fdot = (cmd[:4] - fs) / T if kind == "compensated" else []
        return np.concatenate([vector_field(xs, u, pv), fdot])

    s = np.concatenate([x, f])
    for t0, t1, cmd in ((0.0, min(r, h), first), (min(r, h), h, second)):
        if t1 > t0:
            s = solve_ivp(rhs, (t0, t1), s, args=(cmd,), method="DOP853", rtol=1e-13, atol=1e-13).y[
                :, -1
            ]
    xp = s[:36]
    rot = {name: xp[a:b].reshape(3, 3) for name, a, b in (("r", 3, 12), ("R", 15, 24))}
    meas_rot = {name: x_meas[a:b].reshape(3, 3) for name, a, b in (("r", 3, 12), ("R", 15, 24))}
    log = {n: rot[n] @ Rotation.from_matrix(rot[n].T @ meas_rot[n]).as_rotvec() for n in rot}
    nu = np.concatenate(
        [
            x_meas[0:3] - xp[0:3],
            log["r"],
            x_meas[12:15] - xp[12:15],
            log["R"],
            x_meas[24:27] - xp[24:27],
            rot["r"] @ (x_meas[27:30] - xp[27:30]),
            x_meas[30:33] - xp[30:33],
            rot["R"] @ (x_meas[33:36] - xp[33:36]),
        ]
    )
    d = K @ nu
    p = xp[0:3] + d[0:3]
    r = scipy.linalg.expm(skew(d[3:6])) @ rot["r"]
    R = scipy.linalg.expm(skew(d[6:9])) @ rot["R"]
    v = xp[24:27] + d[9:12]
    omega = xp[27:30] + rot["r"].T @ d[12:15]
    Omega = xp[33:36] + rot["R"].T @ d[15:18]
    ell = pv.l
    P = p + ell * r[:, 2]
    V = v + ell * r @ np.cross(omega, [0.0, 0.0, 1.0])
    return np.concatenate([p, r.ravel(), P, R.ravel(), v, omega, V, Omega])


@pytest.mark.parametrize(
    ("problem", "kind"), [("slung", "ideal"), ("slung", "compensated"), ("manipulator", "ideal")]
)
def test_step_against_hand_written(problem, kind):
    """One step (2.6 ms after the last sample, the command switching at 1.5 ms) of
    ``estimator_function`` from a random state against ``_hand_step``: x(z) of the
    36-number field by DOP853 (rtol 1e-13) instead of RK4 on the quaternions, the
    rotations' logarithm and exponential by scipy, a random gain (18 x 24) on a
    measurement 0.05 off. Measured 8.7e-11 (problem 2), 1.5e-11 (problem 2 with the
    carrier's motors), 1.7e-10 (problem 1, body rates of 2 rad/s): the error of RK4
    with ``PREDICTION_STEPS`` steps per piece; tolerance 5e-10."""
    rng = np.random.default_rng(11)
    pv = paper(problem)
    x = constrained_state(pv, rng)
    nc = command_size(problem, kind)
    base = np.full(nc, 0.0)
    if kind == "ideal":
        base[0] = (pv.m + pv.M) * pv.g
    else:
        base[:4] = (pv.m + pv.M) * pv.g / 4
    first = base + rng.normal(0.0, 0.3, nc)
    second = base + rng.normal(0.0, 0.3, nc)
    f = (pv.m + pv.M) * pv.g / 4 + rng.normal(0.0, 0.2, 4) if kind == "compensated" else []
    x_meas = measure(x, rng.normal(0.0, 0.05, 24))
    K = rng.normal(0.0, 0.1, (ERROR_SIZE, MEASURED_SIZE))
    h, r = 0.0026, 0.0015
    step = estimator_function(problem, kind)
    z = state_to_internal(x, pv.l)
    vp = CARRIER.vector()
    out = step(z, f, first, second, h, r, x_meas, pv.vector(), vp, K.reshape(-1))
    got = np.asarray(out[1]).ravel()
    want = _hand_step(problem, kind, x, np.asarray(f, float), first, second, h, r, x_meas, pv, K)
    assert PREDICTION_STEPS == 2
    assert np.max(np.abs(got - want)) < 5e-10, np.max(np.abs(got - want))


def test_hover_linearization_against_differences():
    """A and H of ``hover_linearization`` (CasADi's exact derivatives) against central
    differences (step 1e-6) of the step's prediction and innovation in the same chart,
    problem 2 on the carrier at 250 Hz: measured 2.5e-14 (A) and 2.9e-11 (H), the
    differences' own error; tolerances 1e-13 and 1e-10."""
    from rodlift_drake.model.embedding import internal_to_state
    from rodlift_drake.model.estimator import _error_part, apply_correction, innovation

    pv = paper("slung").vector()
    vp = CARRIER.vector()
    A, H = hover_linearization("slung", "compensated", pv, vp, 0.004)
    z_h = np.zeros(20)
    z_h[3] = z_h[7] = 1.0
    x_h = np.asarray(internal_to_state(z_h, pv)).ravel()
    weight = (pv[0] + pv[1]) * pv[8]
    step = estimator_function("slung", "compensated")
    cmd, f = np.full(4, weight / 4), np.full(4, weight / 4)
    zero = np.zeros(GAIN_SIZE)

    def error_of(z):
        x = internal_to_state(z, pv)
        return np.asarray(_error_part(innovation(z_h, x, pv))).ravel()

    def predicted(delta):
        z = np.asarray(apply_correction(z_h, delta)).ravel()
        moved = np.asarray(step(z, f, cmd, cmd, 0.004, 0.0, x_h, pv, vp, zero)[0]).ravel()
        return error_of(moved)

    def nu(delta):
        return np.asarray(innovation(apply_correction(z_h, delta), x_h, pv)).ravel()

    eps = 1e-6
    cols_a, cols_h = [], []
    for i in range(ERROR_SIZE):
        e = np.zeros(ERROR_SIZE)
        e[i] = eps
        cols_a.append((predicted(e) - predicted(-e)) / (2 * eps))
        cols_h.append(-(nu(e) - nu(-e)) / (2 * eps))
    assert np.max(np.abs(np.array(cols_a).T - A)) < 1e-13
    assert np.max(np.abs(np.array(cols_h).T - H)) < 1e-10


def test_gains_against_the_riccati_recursion():
    """The steady-state gains against the Kalman filter's covariance recursion iterated
    by hand until it stops moving (P <- A P A^T + Q, K = P H^T (H P H^T + R)^-1,
    P <- (I - K H) P, from P = I): the per-channel 2x2 gain of a double integrator and
    the coupled 18 x 24 gain (its A, H, Q, R rebuilt: Q by Van Loan's exponential of
    the block matrix written out). Measured 8.8e-15 and 9.3e-13 (the iteration's own
    convergence); tolerances 5e-14 and 5e-12."""
    h = 0.004
    est = StateEstimator(0.01, 0.003, 1e-4, **NOISE)
    K2 = steady_state_gain(0.002, 0.01, 0.003, h)[0]
    F = np.array([[1.0, h], [0.0, 1.0]])
    Q = 0.003**2 * np.array([[h**3 / 3, h**2 / 2], [h**2 / 2, h]])
    R = np.diag([0.002**2, 0.01**2])
    P = np.eye(2)
    for _ in range(200_000):
        Pp = F @ P @ F.T + Q
        K = Pp @ np.linalg.inv(Pp + R)
        P_new = (np.eye(2) - K) @ Pp
        if np.max(np.abs(P_new - P)) < 1e-22:
            break
        P = P_new
    assert np.max(np.abs(K - K2)) < 5e-14

    pv = paper("slung").vector()
    vp = CARRIER.vector()
    Kc = coupled_gain(est, "slung", "compensated", pv, vp, h)[0]
    A, H = hover_linearization("slung", "compensated", pv, vp, h)
    dev = [0.001, 0.002, 0.001, 0.002, 0.01, 0.01, 0.01, 0.01]
    Rm = np.diag(np.repeat(np.square(dev), 3))
    dens = np.zeros(18)
    dens[9:12], dens[12:15], dens[15:18] = 0.01**2, 0.003**2, 1e-4**2
    Ac = np.real(scipy.linalg.logm(A)) / h
    block = np.block([[-Ac, np.diag(dens)], [np.zeros((18, 18)), Ac.T]])
    E = scipy.linalg.expm(block * h)
    Qd = E[18:, 18:].T @ E[:18, 18:]
    P = np.eye(18) * 1e-6
    for _ in range(400_000):
        Pp = A @ P @ A.T + Qd
        K = Pp @ H.T @ np.linalg.inv(H @ Pp @ H.T + Rm)
        P_new = (np.eye(18) - K @ H) @ Pp
        if np.max(np.abs(P_new - P)) < 1e-24:
            break
        P = P_new
    assert np.max(np.abs(K - Kc)) < 5e-12, np.max(np.abs(K - Kc))


def test_noise_reduction_against_lyapunov():
    """At the hover of problem 2 (ideal vehicle, exact model, the state at rest) fed
    10,000 noisy measurements of the guide's deviations (the gain of q = 0.3 for
    every channel, whose errors decorrelate within a few dozen samples): the sample variance of each
    estimate error (18 error coordinates) against the stationary covariance of the
    linear theory with no process noise, Sigma = A_cl Sigma A_cl^T + K R K^T,
    A_cl = (I - K H) A (``scipy.linalg.solve_discrete_lyapunov``). Tolerance per
    coordinate: 5 standard deviations of a variance estimated from N correlated
    samples, sqrt(2 sum_k rho_k^2 / N), rho_k = (A_cl^k Sigma)_ii / Sigma_ii (1.4 % to
    9.4 %); measured worst 2.4 of them. The estimate's deviation is below the
    measurement's in every coordinate (measured ratios 0.10 to 0.83)."""
    pv = paper("slung").vector()
    vp = np.zeros(8)
    h = 0.004
    est = StateEstimator(0.3, 0.3, 0.3, **NOISE)
    K = est.gain("slung", "ideal", pv, vp, h)
    A, H = hover_linearization("slung", "ideal", pv, vp, h)
    Rm = np.diag(np.repeat(np.square([0.001, 0.002, 0.001, 0.002, 0.01, 0.01, 0.01, 0.01]), 3))
    Acl = (np.eye(18) - K @ H) @ A
    Sigma = scipy.linalg.solve_discrete_lyapunov(Acl, K @ Rm @ K.T)
    from rodlift_drake.model.embedding import internal_to_state
    from rodlift_drake.model.estimator import _error_part, innovation

    z_h = np.zeros(20)
    z_h[3] = z_h[7] = 1.0
    x_h = np.asarray(internal_to_state(z_h, pv)).ravel()
    u = np.array([(pv[0] + pv[1]) * pv[8], 0.0, 0.0, 0.0])
    noise = SensorNoise(seed=5, **NOISE)
    n, skip = 10_000, 500
    x_meas = measure(
        np.repeat(x_h[:, None], n + skip, axis=1), noise.samples(np.arange(n + skip)).T
    )
    step = NumericFunction(estimator_function("slung", "ideal"), native=False)
    z, zs, Kv = z_h.copy(), np.empty((20, n)), K.reshape(-1)
    for k in range(n + skip):
        z = step(z, np.zeros(0), u, u, h, 0.0, x_meas[:, k], pv, vp, Kv)[0]
        if k >= skip:
            zs[:, k - skip] = z
    xs = np.asarray(plant_functions("slung")["x_of_z"].map(n)(zs, pv))
    errors = np.asarray(
        ca.Function("e", [xx := ca.SX.sym("x", 36)], [_error_part(innovation(z_h, xx, pv))]).map(n)(
            xs
        )
    ).T
    var = errors.var(axis=0)
    sig = np.diag(Sigma)
    # the variance estimate's spread from the errors' autocorrelation (linear theory)
    rho2 = np.zeros(18)
    M = Sigma.copy()
    for _ in range(4000):
        rho2 += (np.diag(M) / sig) ** 2
        M = Acl @ M
    spread = np.sqrt(2.0 * (2.0 * rho2 - 1.0) / n)
    ratio = np.abs(var / sig - 1.0) / spread
    assert np.max(ratio) < 5.0, ratio
    meas_var = np.square(np.repeat([0.001, 0.002, 0.002, 0.01, 0.01, 0.01], 3))
    assert np.all(np.sqrt(var / meas_var) < 1.0), np.sqrt(var / meas_var)


def _carrier_scenario(**keys):
    sc = load_scenario(DIAGRAMS + "vehicle_slung_robust.yaml")
    return sc.replace(control={"rate_hz": 250, "delay_s": 0.002}, **keys)


def _sample_times(times: np.ndarray, period: float) -> np.ndarray:
    k = times / period
    return np.abs(k - np.round(k)) < 1e-6


def test_exact_model_without_noise():
    """No noise, the controller's constants the plant's (the paper controller on the
    carrier at 250 Hz with 2 ms, 1 s, fused engine): the estimate at every log time
    that is a sample against the true state there: measured 8.8e-10 (the UAV's body
    rate; the positions 6.5e-13), the prediction's RK4 steps of 1 ms against the
    engine's of 0.6 ms; tolerance 5e-9. The gain is not the identity: the estimate
    is the model's prediction corrected by a few per cent of the innovation."""
    plant = {"m": 0.3, "jxy": 0.007, "jzz": 0.001}
    sc = _carrier_scenario(
        duration=1.0,
        controller_model=plant,
        robust={"estimation": False},
        estimator={"noise": NOISE},
    )
    raw = engines.run(sc, False)
    at = _sample_times(raw.times, 0.004)
    err = np.max(np.abs(raw.held["x_hat"][:, at] - raw.x[:, at]))
    assert err < 5e-9, err
    K = sc.estimator.gain(
        "slung", "compensated", sc.controller_params.vector(), sc.vehicle.vector(), 0.004
    )
    assert 0.0 < K[0, 0] < 0.05


@pytest.mark.slow
def test_diagram_against_fused():
    """The robust controller on the carrier under the guide's noise with the estimator,
    0.3 s, the Diagram (RK5 at accuracy 1e-10) against the fused engine: the state,
    xi, the held commands and the logged estimate. Measured 4.6e-11 (x), 6.2e-10 (xi),
    1.6e-11 (u), 6.3e-11 (the estimate) with ``uav_rotation: 1e-5``; 4.5e-11, 4.1e-11,
    1.6e-12, 2.4e-11 with the defaults; tolerance 5 times the larger."""
    sc = _carrier_scenario(duration=0.3, sensors=GUIDE_NOISE, estimator={"uav_rotation": 1e-5})
    fused = engines.run(sc.replace(engine="fused"), False)
    diagram = engines.run(sc.replace(engine="diagram"), False)
    assert np.array_equal(fused.times, diagram.times)
    assert np.max(np.abs(fused.x - diagram.x)) < 2.5e-10
    assert np.max(np.abs(fused.xi - diagram.xi)) < 3e-9
    assert np.max(np.abs(fused.held["u"] - diagram.held["u"])) < 8e-11
    assert np.max(np.abs(fused.held["x_hat"] - diagram.held["x_hat"])) < 3e-10


def _tail(sc) -> tuple[float, float]:
    raw = engines.run(sc, False)
    jets = sc.reference.jet_matrix(sc.problem, raw.times)
    m = summary_metrics(sc.problem, sc.plant_params, raw.times, raw.x, jets)[1]
    return m["position_error_tail_max_m"], m["position_error_tail_mean_m"]


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "measured"), [(7, 3.89e-3), (8, 4.43e-3)])
def test_target_run(seed, measured):
    """The conditions guide's target: the robust controller under the paper's mismatch
    on the carrier at 250 Hz with 2 ms and the guide's noise, 30 s, fused engine, with
    the estimator trusting the model of the UAV's rotation (``uav_rotation: 1e-5``)
    and the offset estimate's gain at 20 (``robust.estimation.offset_gamma``): the
    tracked point within 5 mm over the last 2 s. Measured 3.89 mm (seed 7) and
    4.43 mm (seed 8); without the estimator 30.98 mm and 43.96 mm, with it and the
    default offset gain 3.86 mm and 7.15 mm."""
    sc = _carrier_scenario(
        sensors={**GUIDE_NOISE, "seed": seed},
        estimator={"uav_rotation": 1e-5},
        robust={"estimation": {"offset_gamma": 20.0}},
    )
    tail_max, _ = _tail(sc)
    assert tail_max < 5e-3, (tail_max, measured)


@pytest.mark.parametrize(
    ("keys", "key"),
    [
        ({"estimator": {"translation": -0.1}}, "estimator.translation"),
        ({"estimator": {"uav_rotation": 0.0}}, "estimator.uav_rotation"),
        ({"estimator": {"gain": 0.1}}, "estimator: unknown key"),
        ({"estimator": {"noise": {"attitude_rad": 0.0}}}, "estimator.noise.attitude_rad"),
        ({"estimator": {}, "sensors": None}, "estimator.noise.position_m"),
        ({"estimator": {}, "control": None}, "estimator: the state estimator"),
        ({"estimator": {}, "control": {"rate_hz": 250.0, "hold": "first"}}, "control.hold"),
    ],
)
def test_bad_estimator_input(keys, key):
    """Bad input: ScenarioError (exit 2) naming the key."""
    sc = load_scenario(DIAGRAMS + "vehicle_slung_robust.yaml")
    data = {**sc.resolved, "control": {"rate_hz": 250.0}, "sensors": GUIDE_NOISE, **keys}
    data = {k: v for k, v in data.items() if v is not None}
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as info:
        load_scenario(data)
    assert info.value.exit_code == 2


def test_absent_section_changes_nothing():
    """Without the section the resolved scenario has no ``estimator`` key and the
    Diagram no estimator block; with it the block sits between the sensors and the
    controller, and the resolved mapping round-trips."""
    from rodlift_drake.systems.diagram import build_closed_loop

    sc = _carrier_scenario(duration=0.1, sensors=GUIDE_NOISE)
    assert "estimator" not in sc.resolved and sc.estimator is None
    names = {s.get_name() for s in build_closed_loop(sc.closed_loop_config()).diagram.GetSystems()}
    assert "estimator" not in names
    with_est = sc.replace(estimator={})
    assert load_scenario(with_est.resolved).estimator == with_est.estimator
    loop = build_closed_loop(with_est.closed_loop_config(), with_loggers=False)
    est = loop.diagram.GetSubsystemByName("estimator")
    assert est.GetInputPort("x_meas").size() == 36
    assert est.GetInputPort("rotor_thrust").size() == 4
