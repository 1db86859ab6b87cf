"""Problem 2's estimate of the tracked point's offset k = jxy/(l m)
(``rodlift_drake.model.laws.OffsetEstimator``, on with ``robust.estimation``).

Independent routes: the rod's Euler equation the estimate rests on, against Drake's
MultibodyPlant of the two bodies and the ball joint (its forward dynamics, not the
model's equations); the filtered regression Y = k Phi along a simulated run, from
numpy formulas written out here on the logged plant state and filter states, with
the plant's true k, which the controller never sees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers import worst_of
from rodlift_drake.model.robust import RobustSpec, state_layout
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.verify.multibody import build_oracle
from rodlift_drake.verify.sampling import constrained_state, random_input

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
E3 = np.array([0.0, 0.0, 1.0])


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _euler_residual(oracle, params, x: np.ndarray, u: np.ndarray) -> float:
    """|S(r)(p'' - k r'' + g e3)| from the MultibodyPlant's accelerations."""
    acc = oracle.accelerations(x, u)
    p_dd, omega_dot = acc[0:3], acc[3:6]
    rod, omega = x[3:12].reshape(3, 3), x[27:30]
    r_dd = rod @ (_skew(omega) @ _skew(omega) @ E3 + _skew(omega_dot) @ E3)
    k = params.jxy / (params.l * params.m)
    return float(np.abs(_skew(rod @ E3) @ (p_dd - k * r_dd + params.g * E3)).max())


def test_the_rod_euler_equation_holds_in_the_multibody_plant():
    """Without joint torque and without spin (problem 2's domain), the point p - k r
    accelerates along the rod: S(r)(p'' - k r'' + g e3) = 0 at 40 random states and
    inputs of the MultibodyPlant (measured 1.9e-14 against accelerations of order
    10). With the rod spinning the identity fails (gyroscopic torque; measured
    0.04), which is why the estimate needs e3^T omega = 0."""
    params = load_scenario(DIAGRAMS / "paper_slung.yaml").plant_params
    oracle = build_oracle(params)
    rng = np.random.default_rng(7)
    worst, spinning = 0.0, 0.0
    for _ in range(40):
        x = constrained_state(params, rng)
        u = random_input(params, 4, rng)
        spun = x.copy()
        x[29] = 0.0  # no spin: omega's third component
        x[30:33] = x[24:27] + params.l * x[3:12].reshape(3, 3) @ np.cross(x[27:30], E3)
        worst = worst_of(worst, _euler_residual(oracle, params, x, u))
        spinning = worst_of(spinning, _euler_residual(oracle, params, spun, u))
    print(f"\n[rod Euler equation] no spin {worst:.3g}, with spin {spinning:.3g}")
    # the oracle's accelerations are good to cond(M) eps |acc| = 5.7e3 eps 10 = 1.3e-11
    # (its mass matrix; test_plant_oracle sees at most 0.23 of that): 3e-12
    assert worst < 3e-12
    assert spinning > 1e-2


@pytest.mark.slow
def test_the_filtered_regression_holds_along_a_run_and_the_estimate_converges():
    """The paper's mismatch with both robust parts, 6 s: along the run, with the
    plant's true k, Y = lambda (S(r) v - zeta) equals k Phi = k lambda (w - zeta_w)
    up to the integration error (measured 1.9e-13 against |Phi| up to 0.79 rad/s^2),
    from the logged plant state and filter states; and k_hat, which starts 11 %
    short at the controller's prior, ends within 2e-4 of the true k (measured 9.1e-5
    relative at 6 s: the 2 m start excites it; the pull to the prior's bias is 1.1e-4
    on the circle)."""
    sc = load_scenario(DIAGRAMS / "paper_slung_robust.yaml")
    res = simulate({**sc.resolved, "duration": 6.0})
    params = sc.plant_params
    k_true = params.jxy / (params.l * params.m)
    lam = float(sc.resolved["robust"]["estimation"]["offset_filter"])
    layout = state_layout("slung", RobustSpec(True, True))
    x, xi = res.logs["x"], res.logs["xi"]
    zeta = xi[slice(*layout["zeta"])]
    zeta_w = xi[slice(*layout["zeta_w"])]
    worst, excitation = 0.0, 0.0
    for i in range(x.shape[1]):
        rod, v, omega = x[3:12, i].reshape(3, 3), x[24:27, i], x[27:30, i]
        r = rod @ E3
        w = np.cross(r, rod @ np.cross(omega, E3))  # S(r) r'
        Y = lam * (np.cross(r, v) - zeta[:, i])
        Phi = lam * (w - zeta_w[:, i])
        worst = worst_of(worst, float(np.abs(Y - k_true * Phi).max()))
        excitation = max(excitation, float(np.abs(Phi).max()))
    k_hat = res.logs["estimated_k"][0]
    print(
        f"\n[offset regression] |Y - k Phi| {worst:.3g} (|Phi| up to {excitation:.3g}); "
        f"k_hat(6 s) / k = {k_hat[-1] / k_true:.9f}, k_hat(0) / k = {k_hat[0] / k_true:.4f}"
    )
    assert excitation > 0.5
    assert worst < 1e-12
    assert abs(k_hat[0] / k_true - 0.8889) < 1e-3  # the prior: jxy_c / (l m_c)
    assert abs(k_hat[-1] / k_true - 1.0) < 2e-4


@pytest.mark.slow
def test_W_is_dV_dt_with_the_offset_estimate_moving():
    """The logged W is the exact dV/dt of the closed loop whose plant has the
    controller's a priori constants, also while the offset's estimate moves (the laws
    take it as frozen; W keeps its rate). Here the plant is the a priori one and the
    estimate starts 5 % off it, so kappa moves: the loop s = (z, xi) integrated by
    SciPy (DOP853, rtol 1e-12), V and W evaluated on the samples, central differences
    of V against W: the difference is the stencil's own O(h^2) error (measured at
    most 4.1e-3 at h = 1 ms and 1.2e-3 at 0.5 ms, at W's sharpest turn, t = 0.97 s;
    median 6.2e-6 and 1.6e-6), so it falls about four-fold when h halves."""
    import casadi as ca
    from scipy.integrate import solve_ivp

    from rodlift_drake.model.embedding import state_to_internal
    from rodlift_drake.model.functions import (
        check_laws,
        closed_loop_function,
        controller_function,
        plant_functions,
        transform_functions,
    )
    from rodlift_drake.model.robust import current_constants

    sc = load_scenario(DIAGRAMS / "paper_slung_robust.yaml")
    spec, prior = sc.robust, sc.controller_params
    laws = check_laws("slung", sc.laws)
    loop = closed_loop_function("slung", laws, sc.cascade, jet_input=True, robust=spec)
    law = controller_function("slung", laws, sc.cascade, ("V", "W"), spec)
    f = transform_functions("slung")["f"]
    x_of_z = plant_functions("slung")["x_of_z"]
    n_xi = len(sc.xi0())
    xi_sym = ca.SX.sym("xi", n_xi)
    constants = current_constants("slung", spec, xi_sym, ca.DM(prior.vector()))
    used = ca.Function("used", [xi_sym], [constants])
    layout = state_layout("slung", spec)
    xi0 = sc.xi0()
    xi0[layout["kappa"][0]] = 1.05
    s0 = np.concatenate([state_to_internal(sc.x0, prior.l), xi0])
    nz = s0.size - n_xi
    args = (sc.gains, prior.vector(), prior.vector(), sc.robust_gains)

    def rate(t, s):
        jet = sc.reference.jet_vector("slung", t)
        return np.ravel(loop(s, jet, *args))

    def worst_difference(h: float) -> tuple[float, float]:
        times = np.arange(0.0, 2.0 + 1e-9, h)
        sol = solve_ivp(rate, (0.0, 2.0), s0, t_eval=times, method="DOP853", rtol=1e-12, atol=1e-13)
        assert sol.success
        V, W, kappa = [], [], []
        for t, s in zip(sol.t, sol.y.T, strict=True):
            xi = s[nz:]
            y = f(x_of_z(s[:nz], prior.vector()), used(xi))
            jet = sc.reference.jet_vector("slung", t)
            out = law(y, jet, sc.gains, prior.vector(), xi, sc.robust_gains)
            V.append(float(out[0]))
            W.append(float(out[1]))
            kappa.append(xi[layout["kappa"][0]])
        V, W = np.array(V), np.array(W)
        dV = (V[2:] - V[:-2]) / (2 * h)
        err = np.abs(dV - W[1:-1]) / np.maximum(1.0, np.abs(W[1:-1]))
        return float(err.max()), float(np.ptp(kappa))

    coarse, moved = worst_difference(1e-3)
    fine, _ = worst_difference(5e-4)
    print(f"\n[W, offset estimate moving] |dV/dt - W| {coarse:.3g} (h 1 ms), {fine:.3g} (0.5 ms)")
    assert moved > 1e-3  # kappa did move
    assert fine < 3e-3
    assert coarse / fine > 3.0  # the differences' O(h^2) error, not a wrong W
