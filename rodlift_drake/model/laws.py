"""Control laws from the literature the paper recruits (Assumptions 12 and 20), as
read in the authors' companion files [39] (docs: theory/control), with exact
derivatives.

- ``double_integrator``: bounded double integrator with its Lyapunov function.
- ``sphere_backstepping``: two-step backstepping on S^2 (``TorqueBacksteppingController``).
- ``sphere_pd``: PD with feedforward on S^2 (``TorqueAttitudeControlPD``).
- ``thrust_propelled``: VTOL tracking p'' = U n - g e3, n' = S(w) n, w' = Pi(n) tau
  (the form of Y1 in (30a) and of the (p_c, v_c, r, w) part of (61)).

Each law returns its Lyapunov function V; the backstepping ones also the
stated W (dV/dt along the ideal closed loop), the PD ones have none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.calculus import Flow
from rodlift_drake.model.geometry import E3, proj, skew


def sat(x: ca.SX, s: ca.SX) -> ca.SX:
    """sigma(x; s) = s x / sqrt(s^2 + x^2), per component."""
    return s * x / ca.sqrt(s**2 + x**2)


def sat_slope(x: ca.SX, s: ca.SX) -> ca.SX:
    """d sigma / dx = s^3 / (s^2 + x^2)^(3/2)."""
    return s**3 / (s**2 + x**2) ** 1.5


@dataclass(frozen=True)
class DoubleIntegratorGains:
    kp: ca.SX
    kv: ca.SX
    sp: ca.SX
    sv: ca.SX
    beta: ca.SX


@dataclass(frozen=True)
class SphereGains:
    """kp, kd for both laws; kVp, kVd for backstepping; beta for PD."""

    kp: ca.SX
    kd: ca.SX
    kVp: ca.SX
    kVd: ca.SX
    beta: ca.SX


@dataclass(frozen=True)
class LawOutput:
    torque: ca.SX
    V: ca.SX
    W: ca.SX | None  # stated dV/dt; None where the law states none
    goal: ca.SX  # the unit vector tracked


def double_integrator(pe: ca.SX, ve: ca.SX, k: DoubleIntegratorGains):
    """u_DI = -kp sigma(pe; sp) - kv sigma(ve; sv) per axis; returns
    (u_DI, V, W, dV/dve) with W = -z^T Wm z, z = (sigma(pe), ve), summed over axes."""
    u = -k.kp * sat(pe, k.sp) - k.kv * sat(ve, k.sv)
    V = ca.sum1(
        k.kp * (k.sp * ca.sqrt(pe**2 + k.sp**2) - k.sp**2)
        + k.beta * sat(pe, k.sp) * sat(ve, k.sv)
        + ve**2 / 2
    )
    sq = ca.sqrt(ve**2 + k.sv**2)
    dsv, dsp = sat_slope(ve, k.sv), sat_slope(pe, k.sp)
    z1 = sat(pe, k.sp)
    w11 = k.kp * k.beta * sq / k.sv * dsv
    w12 = k.beta * k.kv * dsv / 2
    w22 = k.kv - k.beta * dsp
    W = -ca.sum1(k.sv / sq * (w11 * z1**2 + 2 * w12 * z1 * ve + w22 * ve**2))
    dV_dve = k.beta * sat(pe, k.sp) * dsv + ve
    return u, V, W, dV_dve


def sphere_backstepping(
    flow: Flow, n: ca.SX, w: ca.SX, u: ca.SX, k: SphereGains, cascade: ca.SX | None = None
) -> LawOutput:
    """n tracks n_d = u / |u| (u a function of the flow's state and jets).

    w_c = S(n_d) u'/|u| - kp S(n_d) n [+ (|u|/kVp) b], tau_wc = w_c' (exact);
    tau = Pi(n)(tau_wc + (w_c.n) S(n) w_c - kd (w - w_c) + (kVp/kVd) S(n) n_d);
    V = kVp (1 - n.n_d) + (kVd/2)|S(n)(w - w_c)|^2,
    W = -kVp kp |S(n) n_d|^2 - kVd kd |S(n)(w - w_c)|^2 (plus the outer loop's W
    when ``cascade`` = b = -S(n) dV_outer/dv couples the two)."""
    norm_u = ca.norm_2(u)
    n_d = u / norm_u
    w_c = skew(n_d) @ flow.d(u) / norm_u - k.kp * skew(n_d) @ n
    if cascade is not None:
        w_c = w_c + norm_u / k.kVp * cascade
    tau_wc = flow.d(w_c)
    e = w - w_c
    tau = proj(n) @ (
        tau_wc + (w_c.T @ n) * skew(n) @ w_c - k.kd * e + k.kVp / k.kVd * skew(n) @ n_d
    )
    misalign = skew(n) @ n_d
    rate_err = skew(n) @ e
    V = k.kVp * (1 - n.T @ n_d) + k.kVd / 2 * ca.sumsqr(rate_err)
    W = -k.kVp * k.kp * ca.sumsqr(misalign) - k.kVd * k.kd * ca.sumsqr(rate_err)
    return LawOutput(torque=tau, V=V, W=W, goal=n_d)


def sphere_pd(flow: Flow, n: ca.SX, w: ca.SX, u: ca.SX, k: SphereGains) -> LawOutput:
    """PD with feedforward: w_d = S(n_d) u'/|u|, tau_d = w_d' (exact),
    tau = Pi(n) tau_d + S(n) w (n.w_d) - kp S(n_d) n - kd Pi(n)(w - w_d),
    V = kp (1 - n.n_d) - beta n.S(n_d)(w - w_d) + |S(n)(w - w_d)|^2 / 2."""
    norm_u = ca.norm_2(u)
    n_d = u / norm_u
    w_d = skew(n_d) @ flow.d(u) / norm_u
    tau_d = flow.d(w_d)
    e = w - w_d
    tau = proj(n) @ tau_d + skew(n) @ w * (n.T @ w_d) - k.kp * skew(n_d) @ n - k.kd * proj(n) @ e
    V = k.kp * (1 - n.T @ n_d) - k.beta * n.T @ skew(n_d) @ e + ca.sumsqr(skew(n) @ e) / 2
    return LawOutput(torque=tau, V=V, W=None, goal=n_d)


@dataclass(frozen=True)
class ThrustPropelledOutput:
    thrust: ca.SX  # U, an acceleration
    torque: ca.SX
    V: ca.SX
    W: ca.SX | None
    goal: ca.SX  # n_d
    flow: Flow  # the flow with p', v', n' known (w' still open)


def thrust_propelled(
    flow: Flow,
    names: tuple[str, str, str, str],
    desired: tuple[ca.SX, ca.SX, ca.SX],
    g: ca.SX,
    di: DoubleIntegratorGains,
    attitude: SphereGains,
    law: str,
    cascade: bool,
    rates: Callable[[ca.SX], dict[str, ca.SX]],
) -> ThrustPropelledOutput:
    """VTOL tracking of (p_d, p_d', p_d'') on the flow's blocks ``names`` =
    (position, velocity, thrust direction, its angular velocity):
    u = u_DI(p - p_d, v - p_d') + p_d'' + g e3, U = u.n, n -> u/|u|.
    ``rates(U)`` gives the problem's transformed-field rows known once the
    thrust is (those of position, velocity and thrust direction)."""
    p, v, n, w = (flow.blocks[k] for k in names)
    pd0, pd1, pd2 = desired
    u_di, V_di, W_di, dV_dve = double_integrator(p - pd0, v - pd1, di)
    u = u_di + pd2 + g * E3
    U = u.T @ n
    flow = flow.with_rates(**rates(U))
    if law == "backstepping":
        b = -skew(n) @ dV_dve if cascade else None
        att = sphere_backstepping(flow, n, w, u, attitude, cascade=b)
        W = att.W + W_di if cascade else None
    elif law == "pd":
        att = sphere_pd(flow, n, w, u, attitude)
        W = None
    else:
        raise InvalidInput(f"attitude law must be 'backstepping' or 'pd', got {law!r}")
    return ThrustPropelledOutput(
        thrust=U, torque=att.torque, V=V_di + att.V, W=W, goal=att.goal, flow=flow
    )
