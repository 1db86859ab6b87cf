"""Problem 2, the UAV-slung-manipulator (paper Sec. 6, tau_m = 0, e3^T omega = 0):
y = (p_c, v_c, r, w, n, varpi), k = jxy / (l m).

- f (46), h (47) on the quotient (Assumption 18: no rod spin);
- T^cl (50, corrected), U_3d^cl (53), U^cl (56), input transform (59, corrected);
- the transformed field Y (60); (61) is an identity of it (tested, not used);
- the flatness maps, derived here since the paper's (63) is missing (docs:
  theory/flatness):
  a = p*'' + g e3, rho = a/|a|, q = K a + s1 rho'', K = (m+M)/(gamma l M),
  y* = (p*, p*', s1 rho, S(a)a'/|a|^2, s2 q/|q|, S(q)q'/|q|^2), v* = (s1|a|, varpi*');
- the closed-loop law v_cl (Assumption 20; docs: theory/control): VTOL tracking of p* with
  the rod axis as thrust direction, then the UAV axis n tracking U_3d^cl/|U_3d^cl|.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping

import casadi as ca

from rodlift_drake.model import recovery
from rodlift_drake.model.calculus import Flow, Jet
from rodlift_drake.model.gains import GainSymbols
from rodlift_drake.model.geometry import E3, proj, skew
from rodlift_drake.model.laws import sphere_law, thrust_propelled
from rodlift_drake.model.plant import PhysicalConstants, StateParts
from rodlift_drake.model.problems import SLUNG
from rodlift_drake.model.robust import (
    OFF,
    RobustSpec,
    apriori_rates,
    mass_estimator_of,
    offset_estimator_of,
    robust_parts,
    stack_rates,
)

BLOCKS = SLUNG.blocks
JET_ORDER = SLUNG.jet_order


def split(y: ca.SX) -> dict[str, ca.SX]:
    return {name: y[3 * i : 3 * i + 3] for i, name in enumerate(BLOCKS)}


def state_transform(x: ca.SX, pv: ca.SX) -> ca.SX:
    """f([x]) of (46)."""
    c = PhysicalConstants.of(pv)
    s = StateParts.of(x)
    r = s.r @ E3
    n = s.R @ E3
    return ca.vertcat(
        s.p - c.k * r,
        s.v - c.k * s.r @ skew(s.omega) @ E3,
        r,
        proj(r) @ s.r @ s.omega,
        n,
        proj(n) @ s.R @ s.Omega,
    )


def inverse_transform(y: ca.SX, pv: ca.SX) -> ca.SX:
    """A representative of h(y) (47), with e3^T omega = 0: rod at p_c + k r, UAV at
    p_c + (k + l) r."""
    c = PhysicalConstants.of(pv)
    b = split(y)
    return StateParts.from_axis_point(
        b["p_c"], b["v_c"], b["r"], b["w"], b["n"], b["varpi"], (c.k, c.k + c.l)
    ).vector()


def tension_cl(y: ca.SX, U_tp: ca.SX, tau_tp: ca.SX, pv: ca.SX) -> ca.SX:
    """T^cl(y_tp, v_tp) of (50), corrected: m (U_tp - k w^T w) r - (jxy/l) S(r) tau_tp."""
    c = PhysicalConstants.of(pv)
    b = split(y)
    return c.m * (U_tp - c.k * b["w"].T @ b["w"]) * b["r"] - c.jxy / c.l * skew(b["r"]) @ tau_tp


def tension_gain(pv: ca.SX) -> ca.SX:
    """A_T of (52), in the rod frame."""
    c = PhysicalConstants.of(pv)
    return (c.m + c.M) / c.m * ca.DM.eye(3) + c.M * c.l**2 / c.jxy * proj(E3)


def thrust_vector_cl(y: ca.SX, U_tp: ca.SX, tau_tp: ca.SX, pv: ca.SX) -> ca.SX:
    """U_3d^cl(y_tp, v_tp) of (53): the UAV thrust vector that makes T = T^cl,
    lM gamma (((m+M)/M) U_tp/(l gamma) - w^T w) r - S(r) tau_tp)."""
    c = PhysicalConstants.of(pv)
    b = split(y)
    return (
        c.l
        * c.M
        * c.gamma
        * (
            ((c.m + c.M) / c.M * U_tp / (c.l * c.gamma) - b["w"].T @ b["w"]) * b["r"]
            - skew(b["r"]) @ tau_tp
        )
    )


def thrust_cl(x: ca.SX, U_tp: ca.SX, pv: ca.SX) -> ca.SX:
    """U^cl(x, U_tp) of (56): ((m+M) U_tp - l M gamma w^T w) / ((r e3)^T (R e3))."""
    c = PhysicalConstants.of(pv)
    y = state_transform(x, pv)
    b = split(y)
    return ((c.m + c.M) * U_tp - c.l * c.M * c.gamma * b["w"].T @ b["w"]) / (b["r"].T @ b["n"])


def alignment(x: ca.SX) -> ca.SX:
    """r^T n = (r e3)^T (R e3); the controller's domain is r^T n > 0 (57), Assumption 20."""
    s = StateParts.of(x)
    return (s.r @ E3).T @ (s.R @ E3)


def input_transform(x: ca.SX, v: ca.SX, pv: ca.SX, k_psi: ca.SX) -> ca.SX:
    """u = ubar_x(v) of (59), corrected, v = (U_tp, tau), tau_psi = -k_psi e3^T Omega."""
    c = PhysicalConstants.of(pv)
    s = StateParts.of(x)
    U_tp, tau = v[0], v[1:4]
    yaw_rate = E3.T @ s.Omega
    tau_uav = (
        c.J @ (proj(E3) @ s.R.T @ tau - k_psi * yaw_rate * E3 + yaw_rate * skew(s.Omega) @ E3)
        + skew(s.Omega) @ c.J @ s.Omega
    )
    return ca.vertcat(thrust_cl(x, U_tp, pv), tau_uav)


def transformed_rates(
    y: ca.SX, pv: ca.SX, U_tp: ca.SX | None = None, tau: ca.SX | None = None
) -> dict[str, ca.SX]:
    """The rows of Y (60) that the given inputs determine."""
    c = PhysicalConstants.of(pv)
    b = split(y)
    rates = {
        "p_c": b["v_c"],
        "r": skew(b["w"]) @ b["r"],
        "n": skew(b["varpi"]) @ b["n"],
    }
    if U_tp is not None:
        rates["v_c"] = U_tp * b["r"] - c.g * E3
        star = ((c.m + c.M) / (c.gamma * c.l * c.M) * U_tp - b["w"].T @ b["w"]) / (
            b["r"].T @ b["n"]
        )
        rates["w"] = star * skew(b["r"]) @ b["n"]
    if tau is not None:
        rates["varpi"] = proj(b["n"]) @ tau
    return rates


def transformed_field(y: ca.SX, v: ca.SX, pv: ca.SX) -> ca.SX:
    """Y(y, v) of (60)."""
    rates = transformed_rates(y, pv, U_tp=v[0], tau=v[1:4])
    return ca.vertcat(*(rates[k] for k in BLOCKS))


def axis_jet_terms(p_jet: Jet, pv: ca.SX) -> dict[str, ca.SX]:
    """a = p*'' + g e3, rho = a/|a| and its derivatives, exact on the jet."""
    c = PhysicalConstants.of(pv)
    flow = Flow([p_jet], {})
    a = p_jet[2] + c.g * E3
    rho = a / ca.norm_2(a)
    rho1 = flow.d(rho)
    return {"a": a, "rho": rho, "rho1": rho1, "rho2": flow.d(rho1), "flow": flow}


def flatness(p_jet: Jet, pv: ca.SX, s1: int, s2: int) -> tuple[ca.SX, ca.SX]:
    """(y*_{s1,s2}, v*_{s1}); s1 the rod branch, s2 the UAV branch."""
    c = PhysicalConstants.of(pv)
    t = axis_jet_terms(p_jet, pv)
    flow = t["flow"]
    a = t["a"]
    q = (c.m + c.M) / (c.gamma * c.l * c.M) * a + s1 * t["rho2"]
    varpi = skew(q) @ flow.d(q) / ca.sumsqr(q)
    y = ca.vertcat(
        p_jet[0],
        p_jet[1],
        s1 * t["rho"],
        skew(a) @ flow.d(a) / ca.sumsqr(a),
        s2 * q / ca.norm_2(q),
        varpi,
    )
    v = ca.vertcat(s1 * ca.norm_2(a), flow.d(varpi))
    return y, v


def feasibility_margins(p_jet: Jet, pv: ca.SX) -> ca.SX:
    """(62b) |p*'' + g e3| and (62c) |U_3d^cl(y*, v*)| / (gamma l M) = |q_{s1}| for
    s1 = + and s1 = - (the bracket of (62c) equals |q|^2; docs: theory/deviations,
    dev-62c)."""
    c = PhysicalConstants.of(pv)
    t = axis_jet_terms(p_jet, pv)
    K = (c.m + c.M) / (c.gamma * c.l * c.M)
    return ca.vertcat(
        ca.norm_2(t["a"]), ca.norm_2(K * t["a"] + t["rho2"]), ca.norm_2(K * t["a"] - t["rho2"])
    )


def controller(
    y: ca.SX,
    p_jet: Jet,
    gv: ca.SX,
    pv: ca.SX,
    laws: Mapping[str, str],
    cascade: bool = True,
    robust: RobustSpec = OFF,
    xi: ca.SX | None = None,
    rv: ca.SX | None = None,
) -> dict[str, ca.SX]:
    """v_cl(t, y) (Assumption 20); with ``robust``, the robust loops of
    ``rodlift_drake.model.robust`` on the controller state ``xi`` (gains ``rv``).

    Returns v = (U_tp, tau), xi_dot, U_3d (53) and its exact first and second time
    derivatives along the closed loop, V, W (exact dV/dt along the closed loop whose
    plant has the constants ``pv``: along Y(y, v_cl), or with estimation the plant
    pushed through f), W_stated (backstepping on both loops: the layers'
    certificates plus the interconnection term, else NaN), n_d, r_d, params."""
    k = GainSymbols(gv)
    rescue = recovery.enabled(laws)  # the recovery law (docs: theory/recovery)
    b = split(y)
    parts = robust_parts(SLUNG, robust, xi, rv, pv, b["v_c"], b["w"])
    ph = parts.params
    c = PhysicalConstants.of(ph)
    # the laws take the estimates as constants (robust module doc): k_hat's motion
    # moves p_c along r and would drag w', then the UAV torque, into their own
    # derivatives; the exact closed loop below, and W, keep the estimates' rates
    flow = Flow([p_jet], {**b, **parts.blocks}).with_rates(**parts.frozen())
    desired = (p_jet[0], p_jet[1], p_jet[2])
    tp = thrust_propelled(
        flow,
        ("p_c", "v_c", "r", "w"),
        desired,
        c.g,
        recovery.position_gains(k.position) if rescue else k.position,
        k.rod_axis,
        laws["rod_axis"],
        cascade,
        lambda U_tp: transformed_rates(y, ph, U_tp=U_tp),
        observer=parts.position,
        axis_observer=parts.rod,
    )
    U_tp, tau_tp = tp.thrust, tp.torque
    U3d = thrust_vector_cl(y, U_tp, tau_tp, ph)
    uav = (recovery.scheduled_sphere_law if rescue else sphere_law)(
        laws["uav_attitude"], "uav_attitude", tp.flow, b["n"], b["varpi"], U3d, k.uav_attitude
    )
    v = ca.vertcat(U_tp, uav.torque)
    own = dict(tp.rates)
    if robust.estimation:
        prior = PhysicalConstants.of(pv)
        x = inverse_transform(y, ph)
        rod = StateParts.of(x)  # v: the rod's centre of mass
        r, r_rate = b["r"], skew(b["w"]) @ b["r"]
        drift = skew(r_rate) @ rod.v - prior.g * skew(r) @ E3
        offset = offset_estimator_of(parts.blocks, parts.gains, pv)
        own.update(offset.rates(skew(r) @ rod.v, drift, b["w"]))
        estimator = mass_estimator_of(
            parts.blocks, {"v": rod.v, "V": rod.V}, parts.gains, pv, SLUNG
        )
        own.update(estimator.rates(prior.l, thrust_cl(x, U_tp, ph) * b["n"], prior.g))
    if robust.estimation:
        loop = apriori_rates(
            sys.modules[__name__],
            y,
            v,
            ph,
            pv,
            parts.blocks,
            own,
            SLUNG,
            lambda x, vv, p: input_transform(x, vv, p, k.k_psi),
        )
    else:
        loop = transformed_rates(y, ph, U_tp=U_tp, tau=uav.torque)
    closed = flow.with_rates(**own, **loop)
    V = tp.V + uav.V
    if tp.W is not None and uav.W is not None and not robust.estimation:
        # the rod layer assumed w' = Pi(r) tau_tp; the rest of (61) couples the loops
        coupling = closed.rates["w"] - proj(b["r"]) @ tau_tp
        # (the axis observer's potential has its whole rate in tp.W already)
        tracking = tp.V - (parts.rod.potential() if parts.rod is not None else 0)
        stated = tp.W + uav.W + ca.jtimes(tracking, b["w"], coupling)
        # the UAV layer's flow is the laws' (v_c' and w' with the observers' estimates)
        for block in ("v_c", "w"):
            stated += ca.jtimes(uav.V, b[block], closed.rates[block] - tp.flow.rates[block])
    else:
        stated = ca.SX(float("nan"))
    U3d_dot = tp.flow.d(U3d)
    return {
        "v": v,
        "xi_dot": stack_rates(SLUNG, robust, own),
        "U3d": U3d,
        "V": V,
        "W": closed.d(V),
        "W_stated": stated,
        "n_d": uav.goal,
        "r_d": tp.goal,
        "params_used": ph,
        "held_rates": parts.held_rates(b, "v_c", "w"),
        "U3d_dot": U3d_dot,
        "U3d_ddot": tp.flow.d(U3d_dot),  # for diagnostics
    }
