"""Problem 1, the UAV-manipulator (paper Sec. 5): y = (p_cm, v_cm, n, varpi, r, w).

- f (24a) and its inverse h (24b, row 1 corrected: p = p_cm - l M/(m+M) r);
- the input transform u = ubar_x(v) (28a)-(28c), tau_psi = -k_psi e3^T Omega
  (Remark 13), optional spin damping of the rod by the axial joint torque;
- the transformed field Y = (Y1, Y2) (29)-(30);
- the flatness maps (31), (33), (34): y*_{s1,s2}(t), v*(t) from the jets of p*, r*;
- the closed-loop law v_cl (Assumption 12; docs: theory/control): VTOL tracking of p_cm*
  with the UAV attitude on S^2, sphere tracking of r* by the joint torque.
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
from rodlift_drake.model.problems import MANIPULATOR
from rodlift_drake.model.robust import (
    OFF,
    RobustSpec,
    apriori_rates,
    mass_estimator_of,
    robust_parts,
    stack_rates,
)

BLOCKS = MANIPULATOR.blocks
JET_ORDER = MANIPULATOR.jet_order


def split(y: ca.SX) -> dict[str, ca.SX]:
    return {name: y[3 * i : 3 * i + 3] for i, name in enumerate(BLOCKS)}


def state_transform(x: ca.SX, pv: ca.SX) -> ca.SX:
    """f([x]) of (24a)."""
    c = PhysicalConstants.of(pv)
    s = StateParts.of(x)
    n = s.R @ E3
    r = s.r @ E3
    return ca.vertcat(
        (c.m * s.p + c.M * s.P) / (c.m + c.M),
        (c.m * s.v + c.M * s.V) / (c.m + c.M),
        n,
        proj(n) @ s.R @ s.Omega,
        r,
        proj(r) @ s.r @ s.omega,
    )


def inverse_transform(y: ca.SX, pv: ca.SX) -> ca.SX:
    """A representative of h(y) (24b, corrected row 1): rod at p_cm - l M/(m+M) r, UAV
    at p_cm + l m/(m+M) r."""
    c = PhysicalConstants.of(pv)
    b = split(y)
    offsets = (-c.l * c.M / (c.m + c.M), c.l * c.m / (c.m + c.M))
    return StateParts.from_axis_point(
        b["p_cm"], b["v_cm"], b["r"], b["w"], b["n"], b["varpi"], offsets
    ).vector()


def input_transform(x: ca.SX, v: ca.SX, pv: ca.SX, k_psi: ca.SX, k_spin: ca.SX) -> ca.SX:
    """u = ubar_x(v) = ubar_1 o ubar_2 (28a)-(28c), v = (U, tau, tau_m) transformed.

    tau_psi = -k_psi e3^T Omega (Remark 13). The axial joint torque, which
    ubar_2 leaves at 0, is -k_spin jzz e3^T omega (damps the rod's spin,
    Proposition 1; 0 in the paper); ubar_1 compensates it on the UAV like the rest."""
    c = PhysicalConstants.of(pv)
    s = StateParts.of(x)
    U, tau, tau_m = v[0], v[1:4], v[4:7]
    axial = E3.T @ s.omega
    # ubar_2 (28b)
    tau_m = (
        c.l**2 * c.m * c.M / (c.m + c.M) * c.gamma * proj(E3) @ s.r.T @ tau_m
        - skew(E3) @ (c.m * c.l * U * (s.r.T @ s.R @ E3) + c.jzz * axial * s.omega)
        - k_spin * c.jzz * axial * E3
    )
    # ubar_1 (28a)
    tau_psi = -k_psi * (E3.T @ s.Omega)
    yaw_rate = E3.T @ s.Omega
    tau_uav = (
        c.J @ (proj(E3) @ s.R.T @ tau + tau_psi * E3 + yaw_rate * skew(s.Omega) @ E3)
        + s.R.T @ s.r @ tau_m
        + skew(s.Omega) @ c.J @ s.Omega
    )
    return ca.vertcat((c.m + c.M) * U, tau_uav, tau_m)


def transformed_rates(
    y: ca.SX,
    pv: ca.SX,
    U: ca.SX | None = None,
    tau: ca.SX | None = None,
    tau_m: ca.SX | None = None,
) -> dict[str, ca.SX]:
    """The rows of Y (29)-(30) that the given inputs determine."""
    c = PhysicalConstants.of(pv)
    b = split(y)
    rates = {
        "p_cm": b["v_cm"],
        "n": skew(b["varpi"]) @ b["n"],
        "r": skew(b["w"]) @ b["r"],
    }
    if U is not None:
        rates["v_cm"] = U * b["n"] - c.g * E3
    if tau is not None:
        rates["varpi"] = proj(b["n"]) @ tau
    if tau_m is not None:
        rates["w"] = proj(b["r"]) @ tau_m
    return rates


def transformed_field(y: ca.SX, v: ca.SX, pv: ca.SX) -> ca.SX:
    """Y(y, v) of (29)-(30)."""
    rates = transformed_rates(y, pv, U=v[0], tau=v[1:4], tau_m=v[4:7])
    return ca.vertcat(*(rates[k] for k in BLOCKS))


def centre_of_mass(p: ca.SX, r: ca.SX, pv: ca.SX) -> ca.SX:
    """(31): the centre of mass of the rod (centre of mass p, axis r) and the UAV on
    its axis, p + l M/(m+M) r."""
    c = PhysicalConstants.of(pv)
    return p + c.l * c.M / (c.m + c.M) * r


def desired_cm(p_jet: Jet, r_jet: Jet, pv: ca.SX, k: int) -> ca.SX:
    """p_cm*^(k) = p*^(k) + l M/(m+M) r*^(k) (31), linear in (p*, r*)."""
    return centre_of_mass(p_jet[k], r_jet[k], pv)


def flatness(p_jet: Jet, r_jet: Jet, pv: ca.SX, s1: int, s2: int) -> tuple[ca.SX, ca.SX]:
    """(y*_{s1,s2}, v*_{s1}) of (33a)-(34b); s1 the UAV branch, s2 the rod branch."""
    c = PhysicalConstants.of(pv)
    flow = Flow([p_jet, r_jet], {})
    a = desired_cm(p_jet, r_jet, pv, 2) + c.g * E3
    norm_a = ca.norm_2(a)
    varpi = skew(a) @ flow.d(a) / norm_a**2
    r0, r1, r2 = r_jet[0], r_jet[1], r_jet[2]
    y = ca.vertcat(
        desired_cm(p_jet, r_jet, pv, 0),
        desired_cm(p_jet, r_jet, pv, 1),
        s1 * a / norm_a,
        varpi,
        s2 * r0,
        skew(r0) @ r1,
    )
    v = ca.vertcat(s1 * norm_a, flow.d(varpi), skew(r0) @ r2)
    return y, v


def feasibility_margins(p_jet: Jet, r_jet: Jet, pv: ca.SX) -> ca.SX:
    """(32b): |p_cm*'' + g e3|, which must stay away from 0."""
    c = PhysicalConstants.of(pv)
    return ca.norm_2(desired_cm(p_jet, r_jet, pv, 2) + c.g * E3)


def controller(
    y: ca.SX,
    p_jet: Jet,
    r_jet: Jet,
    gv: ca.SX,
    pv: ca.SX,
    laws: Mapping[str, str],
    cascade: bool = True,
    robust: RobustSpec = OFF,
    xi: ca.SX | None = None,
    rv: ca.SX | None = None,
) -> dict[str, ca.SX]:
    """v_cl(t, y) (Assumption 12) and its Lyapunov function; with ``robust``, the
    robust loops of ``rodlift_drake.model.robust`` on the controller state ``xi``
    (gains ``rv``).

    Returns v (7), xi_dot, V, W (exact dV/dt along the closed loop whose plant has
    the constants ``pv``: along Y(y, v_cl), or with estimation the plant pushed
    through f), W_stated (the backstepping certificate where the laws state one,
    else NaN), n_d, r_d and params (the constants the controller uses now)."""
    k = GainSymbols(gv)
    b = split(y)
    parts = robust_parts(MANIPULATOR, robust, xi, rv, pv, b["v_cm"], b["w"])
    ph = parts.params
    c = PhysicalConstants.of(ph)
    # the laws take the estimates (and their filters) as constants (robust module doc)
    flow = Flow([p_jet, r_jet], {**b, **parts.blocks}).with_rates(**parts.frozen())
    desired = tuple(desired_cm(p_jet, r_jet, ph, i) for i in range(3))

    # The rod loop first (it needs only r' and the reference).
    rod_flow = flow.with_rates(r=skew(b["w"]) @ b["r"])
    rod = sphere_law(
        laws["rod_axis"], "rod_axis", rod_flow, b["r"], b["w"], r_jet[0], k.rod_axis, parts.rod
    )
    flow = flow.with_rates(**transformed_rates(y, ph, tau_m=rod.torque), **rod.rates)
    tp = thrust_propelled(
        flow,
        ("p_cm", "v_cm", "n", "varpi"),
        desired,
        c.g,
        # the recovery law: wider saturations (docs: theory/recovery)
        recovery.position_gains(k.position) if recovery.enabled(laws) else k.position,
        k.uav_attitude,
        laws["uav_attitude"],
        cascade,
        lambda U: transformed_rates(y, ph, U=U),
        observer=parts.position,
    )
    v = ca.vertcat(tp.thrust, tp.torque, rod.torque)
    own = {**tp.rates, **rod.rates}
    if robust.estimation:

        def ubar(x, vv, p):
            return input_transform(x, vv, p, k.k_psi, k.k_spin)

        prior = PhysicalConstants.of(pv)
        x = inverse_transform(y, ph)
        s = StateParts.of(x)
        u = ubar(x, v, ph)
        r = b["r"]
        signals = {"v": s.v, "V": s.V, "Srv": skew(r) @ s.v, "w": b["w"]}
        estimator = mass_estimator_of(parts.blocks, signals, parts.gains, pv, MANIPULATOR)
        drift = skew(skew(b["w"]) @ r) @ s.v - prior.g * skew(r) @ E3
        own.update(estimator.rates(prior.l, u[0] * b["n"], prior.g, drift, proj(r) @ s.r @ u[4:7]))
        loop = apriori_rates(
            sys.modules[__name__], y, v, ph, pv, parts.blocks, own, MANIPULATOR, ubar
        )
    else:
        loop = transformed_rates(y, ph, U=v[0], tau=v[1:4], tau_m=v[4:7])
    closed = flow.with_rates(**own, **loop)
    V = tp.V + rod.V
    certified = tp.W is not None and rod.W is not None and not robust.estimation
    stated = tp.W + rod.W if certified else ca.SX(float("nan"))
    return {
        "v": v,
        "xi_dot": stack_rates(MANIPULATOR, robust, own),
        "V": V,
        "W": closed.d(V),
        "W_stated": stated,
        "n_d": tp.goal,
        "r_d": rod.goal,
        "params_used": ph,
        "held_rates": parts.held_rates(b, "v_cm", "w"),
    }
