"""Control laws (CONTROL.md) and their Lyapunov functions, checked by independent
routes: the stated W against the exact derivative of V through the plant's vector
field X (not through Y), against finite differences along a simulated closed
loop, and the backstepping torque against CONTROL.md's closed-form expressions."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from helpers import random_state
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
    pe, ve = ca.SX.sym("pe", 3), ca.SX.sym("ve", 3)
    k = laws.DoubleIntegratorGains(kp=1.5, kv=1.7, sp=0.6, sv=0.4, beta=0.1)
    u, V, W, dV_dve = laws.double_integrator(pe, ve, k)
    exact = ca.jtimes(V, ca.vertcat(pe, ve), ca.vertcat(ve, u))
    fn = ca.Function("di", [pe, ve], [W - exact, dV_dve - ca.gradient(V, ve), u])
    rng = np.random.default_rng(0)
    for _ in range(200):
        a, b = rng.normal(size=3) * 3, rng.normal(size=3) * 3
        d_w, d_grad, u_val = (np.asarray(z).reshape(-1) for z in fn(a, b))
        assert np.abs(d_w).max() < 1e-12 and np.abs(d_grad).max() < 1e-13
        assert np.all(np.abs(u_val) <= 1.5 * 0.6 + 1.7 * 0.4)  # bounded input


def test_sphere_backstepping_matches_the_closed_form_of_CONTROL_md():
    """tau_wc computed by exact Lie differentiation equals CONTROL.md's
    tau_n - kp S(S(w_n) n_d) n - kp S(n_d) S(w) n, with n_d = u/|u| for u(t) a jet."""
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
    for _ in range(200):
        nn = rng.normal(size=3)
        nn /= np.linalg.norm(nn)
        ww = rng.normal(size=3)
        ww -= nn * (nn @ ww)
        d_tau, d_w = fn(nn, ww, rng.normal(size=12))
        assert np.abs(np.asarray(d_tau)).max() < 1e-11
        assert abs(float(d_w)) < 1e-10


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


@pytest.mark.parametrize("problem,law_choice", VARIANTS)
def test_W_is_the_derivative_of_V_through_the_plant(problem, law_choice):
    params = paper(problem)
    fn = _plant_route_lyapunov(problem, law_choice)
    gv = gains_vector(paper_gains(problem, law_choice))
    rp = PaperReference().family_vector()
    rng = np.random.default_rng(2)
    backstepping = all(law == "backstepping" for _, law in check_laws(problem, law_choice))
    for i in range(60):
        x = random_state(problem, params, rng)
        V, W, W_stated, dV = (float(a) for a in fn(0.37 * i, x, rp, gv, params.vector()))
        assert abs(W - dV) <= 1e-9 * max(1.0, abs(dV)), (W, dV)
        if backstepping:
            assert abs(W_stated - dV) <= 1e-9 * max(1.0, abs(dV)), (W_stated, dV)
        else:
            assert np.isnan(W_stated)


def test_backstepping_certificate_is_negative_for_problem_1():
    """With the cascade term the composite W of problem 1 is <= 0 everywhere."""
    params = paper("manipulator")
    fn = _plant_route_lyapunov("manipulator", {})
    gv = gains_vector(paper_gains("manipulator"))
    rp = PaperReference().family_vector()
    rng = np.random.default_rng(3)
    for i in range(100):
        x = random_state("manipulator", params, rng)
        _, W, _, _ = (float(a) for a in fn(0.1 * i, x, rp, gv, params.vector()))
        assert W <= 1e-12
