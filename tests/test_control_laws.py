"""Control laws (``rodlift_drake.model.laws``: the bounded double integrator, the
backstepping and PD laws on the sphere, the cascade of problem 1) and their Lyapunov
functions, checked by independent routes: the stated W against the exact derivative
of V through the plant's vector field X (not through Y), the backstepping torque
computed by Lie differentiation against its closed form written out by hand, and the
sign of the composite W of problem 1."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from helpers import random_state, worst_of
from rodlift_drake.model import laws
from rodlift_drake.model.calculus import Flow, Jet
from rodlift_drake.model.functions import (
    check_laws,
    controller_function,
    reference_jet_function,
    transform_functions,
)
from rodlift_drake.model.gains import gains_vector, paper_gains
from rodlift_drake.model.geometry import proj, skew
from rodlift_drake.model.plant import vector_field
from rodlift_drake.params import PARAM_SIZE, paper
from rodlift_drake.reference import PaperReference

VARIANTS = [
    ("manipulator", {}),
    ("manipulator", {"uav_attitude": "pd", "rod_axis": "pd"}),
    ("slung", {}),
    ("slung", {"uav_attitude": "backstepping", "rod_axis": "backstepping"}),
]


def test_double_integrator_W_is_dV_dt():
    """Independent route: W = dV/dt by exact differentiation of V along p'' = u, the
    gradient dV/dv by CasADi's gradient, and the bound |u_i| <= kp sp + kv sv by hand."""
    pe, ve = ca.SX.sym("pe", 3), ca.SX.sym("ve", 3)
    k = laws.DoubleIntegratorGains(kp=1.5, kv=1.7, sp=0.6, sv=0.4, beta=0.1)
    u, V, W, dV_dve = laws.double_integrator(pe, ve, k)
    exact = ca.jtimes(V, ca.vertcat(pe, ve), ca.vertcat(ve, u))
    fn = ca.Function("di", [pe, ve], [W - exact, dV_dve - ca.gradient(V, ve), u])
    rng = np.random.default_rng(0)
    worst_w = worst_grad = 0.0
    for _ in range(200):
        a, b = rng.normal(size=3) * 3, rng.normal(size=3) * 3
        d_w, d_grad, u_val = (np.asarray(z).reshape(-1) for z in fn(a, b))
        worst_w, worst_grad = (
            worst_of(worst_w, np.abs(d_w).max()),
            worst_of(worst_grad, np.abs(d_grad).max()),
        )
        assert np.all(np.abs(u_val) <= 1.5 * 0.6 + 1.7 * 0.4)  # bounded input
    print(f"\n[double integrator] |W - dV/dt| {worst_w:.3g}, |dV/dv - grad V| {worst_grad:.3g}")
    assert worst_w < 1.5e-14 and worst_grad < 8e-15  # measured 3.6e-15, 1.8e-15


SPHERE_TOL = {"tau": 6e-14, "W": 2e-10}  # absolute; measured 1.4e-14, 5.5e-11


def test_sphere_backstepping_matches_its_closed_form():
    """The two-step backstepping torque on the sphere (the authors' law of Assumption 12)
    equals its closed form, with tau_wc = tau_n - kp S(S(w_n) n_d) n - kp S(n_d) S(w) n,
    n_d = u/|u| for u(t) a jet, and its certificate W is dV/dt.

    Independent route: the closed form written out here by hand (chain rule done on
    paper) against the model's exact Lie differentiation of w_c along the flow; W
    against the exact derivative of V along n' = S(w) n, w' = Pi(n) tau."""
    n, w = ca.SX.sym("n", 3), ca.SX.sym("w", 3)
    jet = Jet("u", 3)
    flow = Flow([jet], {"n": n, "w": w}).with_rates(n=skew(w) @ n)
    k = laws.SphereGains(kp=3.0, kd=2.4, kVp=100.0, kVd=200.0, beta=0.1)
    out = laws.sphere_backstepping(flow, n, w, jet[0], k)
    u0, u1, u2 = jet[0], jet[1], jet[2]
    nu = ca.norm_2(u0)
    nd = u0 / nu
    w_n = skew(nd) @ u1 / nu
    w_c = w_n - k.kp * skew(nd) @ n
    tau_n = skew(nd) @ (u2 / nu - 2 * (u1.T @ u0) / nu**2 * u1 / nu)
    tau_wc = tau_n - k.kp * skew(skew(w_n) @ nd) @ n - k.kp * skew(nd) @ skew(w) @ n
    tau = proj(n) @ (
        tau_wc + (w_c.T @ n) * skew(n) @ w_c - k.kd * (w - w_c) + k.kVp / k.kVd * skew(n) @ nd
    )
    # the single loop's certificate: W = dV/dt for n' = S(w) n, w' = Pi(n) tau
    closed = flow.with_rates(w=proj(n) @ out.torque)
    fn = ca.Function("bs", [n, w, jet.sym], [out.torque - tau, closed.d(out.V) - out.W])
    rng = np.random.default_rng(1)
    worst_tau = worst_w = 0.0
    for _ in range(200):
        nn = rng.normal(size=3)
        nn /= np.linalg.norm(nn)
        ww = rng.normal(size=3)
        ww -= nn * (nn @ ww)
        d_tau, d_w = fn(nn, ww, rng.normal(size=12))
        worst_tau = worst_of(worst_tau, np.abs(np.asarray(d_tau)).max())
        worst_w = worst_of(worst_w, abs(float(d_w)))
    print(f"\n[sphere backstepping] |tau - closed form| {worst_tau:.3g}, |W - dV/dt| {worst_w:.3g}")
    assert worst_tau < SPHERE_TOL["tau"] and worst_w < SPHERE_TOL["W"]


PD_GAINS = laws.SphereGains(kp=15.0, kd=0.8 * 15**0.5, kVp=1.0, kVd=1.0, beta=0.1)


def _sphere_pd_functions():
    """The PD law's torque and V minus their closed forms written out here, V, its
    exact derivative along n' = S(w) n, w' = Pi(n) tau, and the goal n_d."""
    n, w = ca.SX.sym("n", 3), ca.SX.sym("w", 3)
    jet = Jet("u", 3)
    flow = Flow([jet], {"n": n, "w": w}).with_rates(n=skew(w) @ n)
    k = PD_GAINS
    out = laws.sphere_pd(flow, n, w, jet[0], k)
    u0, u1, u2 = jet[0], jet[1], jet[2]
    nu = ca.norm_2(u0)
    nd = u0 / nu
    w_d = skew(nd) @ u1 / nu
    tau_d = skew(nd) @ (u2 / nu - 2 * (u1.T @ u0) / nu**2 * u1 / nu)
    tau = proj(n) @ tau_d + (n.T @ w_d) * skew(n) @ w - k.kp * skew(nd) @ n
    tau = tau - k.kd * proj(n) @ (w - w_d)
    e = w - w_d
    V = k.kp * (1 - n.T @ nd) - k.beta * n.T @ skew(nd) @ e + ca.sumsqr(skew(n) @ e) / 2
    dV = flow.with_rates(w=proj(n) @ out.torque).d(out.V)
    outputs = [out.torque - tau, out.V - V, out.V, dV, out.goal, w_d]
    return ca.Function("pd", [n, w, jet.sym], outputs)


def test_sphere_pd_matches_its_closed_form():
    """The PD-with-feedforward torque on the sphere and its V equal their closed
    forms. Independent route: the closed form written out here by hand (chain rule
    done on paper) against the model's exact Lie differentiation of w_d along the
    flow. Measured 7.1e-15 (torque) and 0 (V)."""
    fn = _sphere_pd_functions()
    rng = np.random.default_rng(11)
    worst_tau = worst_v = 0.0
    for _ in range(200):
        nn = rng.normal(size=3)
        nn /= np.linalg.norm(nn)
        ww = rng.normal(size=3)
        ww -= nn * (nn @ ww)
        d_tau, d_v, *_ = fn(nn, ww, rng.normal(size=12))
        worst_tau = worst_of(worst_tau, np.abs(np.asarray(d_tau)).max())
        worst_v = worst_of(worst_v, abs(float(d_v)))
    print(f"\n[sphere PD] |tau - closed form| {worst_tau:.3g}, |V - closed form| {worst_v:.3g}")
    assert worst_tau < PD_TOL["tau"] and worst_v < PD_TOL["V"]


PD_TOL = {"tau": 2e-14, "V": 1e-15}


def test_sphere_pd_certificate_decays_near_the_goal():
    """V vanishes at the goal (n = n_d, w = w_d) and, within 0.1 of it, is positive
    and decays at least exponentially, dV/dt <= -0.15 V, for random goals and goal
    rates (the authors' gains kp = 15, kd = 0.8 sqrt(15), beta = 0.1).

    Independent route: the exact derivative of V along the closed sphere dynamics
    n' = S(w) n, w' = Pi(n) tau, sampled; a certificate, not a formula. Measured
    largest dV/dt / V = -0.199."""
    fn = _sphere_pd_functions()
    rng = np.random.default_rng(12)
    largest = -np.inf
    for _ in range(500):
        u = rng.normal(size=12)
        *_, nd, wd = (np.asarray(a).reshape(-1) for a in fn(np.eye(3)[0], np.zeros(3), u))
        _, _, v_goal, dv_goal, _, _ = (np.asarray(a).reshape(-1) for a in fn(nd, wd, u))
        assert abs(v_goal[0]) < 1e-14 and abs(dv_goal[0]) < 1e-13  # roundoff: 15 * eps
        nn = nd + 0.1 * rng.normal(size=3) / 3**0.5
        nn /= np.linalg.norm(nn)
        ww = wd + 0.1 * rng.normal(size=3) / 3**0.5
        ww -= nn * (nn @ ww)
        _, _, V, dV, _, _ = (float(np.asarray(a).reshape(-1)[0]) for a in fn(nn, ww, u))
        assert V > 0
        largest = worst_of(largest, dV / V)
    print(f"\n[sphere PD] largest dV/dt / V within 0.1 of the goal {largest:.3g}")
    assert largest <= -0.15


def _plant_route_lyapunov(problem, law_choice):
    """V(t, f(x)) and its exact derivative along the plant X(x, u_cl(t, x)), time
    entering through the reference family's analytic t (not the jet shift)."""
    t, x = ca.SX.sym("t"), ca.SX.sym("x", 36)
    rp, pv = ca.SX.sym("rp", 9), ca.SX.sym("pv", PARAM_SIZE)
    gv = ca.SX.sym("gv", len(gains_vector(paper_gains(problem))))
    fns = transform_functions(problem)
    key = check_laws(problem, law_choice)
    ctrl = controller_function(problem, key, True, outputs=("v", "V", "W", "W_stated"))
    jet = reference_jet_function(problem)(t, rp)
    y = fns["f"](x, pv)
    v, V, W, W_stated = ctrl(y, jet, gv, pv)
    u = fns["ubar"](x, v, pv, gv)
    dV = ca.jtimes(V, x, vector_field(x, u, pv)) + ca.jacobian(V, t)
    return ca.Function("lyap", [t, x, rp, gv, pv], [V, W, W_stated, dV])


W_TOL = 3e-13  # relative to max(1, |dV/dt|); measured 6.3e-14 (worst variant)


@pytest.mark.parametrize("problem,law_choice", VARIANTS)
def test_W_is_the_derivative_of_V_through_the_plant(problem, law_choice):
    """The controller's W equals dV/dt along the closed loop (and W_stated, the
    authors' closed form, does too where it is defined: backstepping).

    Independent route: exact differentiation of V(t, f(x)) along the plant's X(x, u)
    (9b) with u through the input transform, time entering through the reference's
    analytic t (not the jet shift the controller uses)."""
    params = paper(problem)
    fn = _plant_route_lyapunov(problem, law_choice)
    gv = gains_vector(paper_gains(problem, law_choice))
    rp = PaperReference().family_vector()
    rng = np.random.default_rng(2)
    backstepping = all(law == "backstepping" for _, law in check_laws(problem, law_choice))
    worst = worst_stated = 0.0
    for i in range(60):
        x = random_state(problem, params, rng)
        V, W, W_stated, dV = (float(a) for a in fn(0.37 * i, x, rp, gv, params.vector()))
        worst = worst_of(worst, abs(W - dV) / max(1.0, abs(dV)))
        if backstepping:
            worst_stated = worst_of(worst_stated, abs(W_stated - dV) / max(1.0, abs(dV)))
        else:
            assert np.isnan(W_stated)
    print(f"\n[W = dV/dt] {problem} {law_choice}: W {worst:.3g}, W_stated {worst_stated:.3g}")
    assert worst < W_TOL and worst_stated < W_TOL


def test_backstepping_certificate_is_negative_for_problem_1():
    """With the cascade term the composite W of problem 1 is <= 0 everywhere.

    Independent route: the sign of W = dV/dt (checked against the plant route above)
    sampled on random states: a Lyapunov certificate, not a formula."""
    params = paper("manipulator")
    fn = _plant_route_lyapunov("manipulator", {})
    gv = gains_vector(paper_gains("manipulator"))
    rp = PaperReference().family_vector()
    rng = np.random.default_rng(3)
    largest = -np.inf
    for i in range(100):
        x = random_state("manipulator", params, rng)
        _, W, _, _ = (float(a) for a in fn(0.1 * i, x, rp, gv, params.vector()))
        largest = worst_of(largest, W)
    print(f"\n[W <= 0] largest W over 100 states {largest:.3g}")
    assert largest <= 0.0  # measured -297
