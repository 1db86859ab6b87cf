"""Control laws from the literature the paper recruits (Assumptions 12 and 20), as
read in the authors' companion files [39] (docs: theory/control), with exact
derivatives.

- ``double_integrator``: bounded double integrator with its Lyapunov function.
- ``sphere_backstepping``: two-step backstepping on S^2 (``TorqueBacksteppingController``).
- ``sphere_pd``: PD with feedforward on S^2 (``TorqueAttitudeControlPD``).
- ``Observer``, ``MassEstimator``, ``OffsetEstimator``: a disturbance observer (the
  robust loops' integral action), the masses' estimate from filtered regressors and
  problem 2's offset estimate
  (``rodlift_drake.model.robust``).
- ``thrust_propelled``: VTOL tracking p'' = U n - g e3, n' = S(w) n, w' = Pi(n) tau
  (the form of Y1 in (30a) and of the (p_c, v_c, r, w) part of (61)).

Each law returns its Lyapunov function V; the backstepping ones also the
stated W (dV/dt along the ideal closed loop), the PD ones have none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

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


def dead_zone(z: ca.SX, low: ca.SX, high: ca.SX) -> ca.SX:
    """psi: 0 on [low, high], the cube of the distance outside (C^2), per component."""
    return ca.if_else(z > high, (z - high) ** 3, ca.if_else(z < low, (z - low) ** 3, 0))


def integral_potential(z: ca.SX, k: ca.SX, s: ca.SX) -> ca.SX:
    """k sum(s sqrt(z^2 + s^2) - s^2): the potential of the force k sigma(z; s)."""
    return k * ca.sum1(s * ca.sqrt(z**2 + s**2) - s**2)


@dataclass(frozen=True)
class Observer:
    """A disturbance observer of a velocity-like signal s whose modelled rate is s_m'
    (the flow's block ``name`` holds chi): d_hat = L (s - chi), chi' = s_m' + d_hat, so
    that d_hat' = L (s' - s_m' - d_hat) = L (d - d_hat) for the true rate s' = s_m' + d.
    The law adds -d_hat (``force``) to the acceleration it commands. Along the model
    (d = 0) d_hat' = -L d_hat whatever the tracking error: the observer's error is
    decoupled from the loop it serves, whose linearization keeps its own poles and
    gains the observer's, -L (integral action with the integral's slow cubic replaced
    by a cascade). The force is not saturated: d_hat is a first-order filter of the
    disturbance itself, and any saturation that is not the identity at d would leave
    the floor sigma(d) - d. Its part of V is |d_hat|^2 / 2, whose rate along the model
    is -L |d_hat|^2."""

    name: str
    chi: ca.SX
    signal: ca.SX
    bandwidth: ca.SX
    held: tuple | None = None  # (z_h, L_h): the held part the laws use (``held_rate``)

    def estimate(self) -> ca.SX:
        return self.bandwidth * (self.signal - self.chi)

    def held_estimate(self) -> ca.SX:
        """The disturbance the laws take as held: z_h with the held filter, else d_hat."""
        return self.estimate() if self.held is None else self.held[0]

    def held_rate(self) -> ca.SX:
        """z_h' = L_h (d_hat - z_h): the slow part of the estimate, which the laws take
        as the held disturbance (``thrust_propelled``)."""
        z_h, rate = self.held
        return rate * (self.estimate() - z_h)

    def force(self) -> ca.SX:
        return -self.estimate()

    def rate(self, modelled: ca.SX) -> ca.SX:
        """chi' from the signal's modelled rate s_m' (with the force applied)."""
        return modelled + self.estimate()

    def potential(self) -> ca.SX:
        return ca.sumsqr(self.estimate()) / 2

    def model_power(self) -> ca.SX:
        """The potential's rate along the model (d = 0)."""
        return -self.bandwidth * ca.sumsqr(self.estimate())


@dataclass(frozen=True)
class Smoothing:
    """A second first-order filter beta/(s + beta) on the estimators' regressors and
    filtered inputs, the same on both sides of each identity (so m Y_p + M Y_P = F
    still holds of the smoothed signals). The first stage, lambda (s/(s + lambda)),
    passes white measurement noise at gain lambda: noise of the rod's angular velocity
    enters both the split's regressor and its residual, and their correlated products
    bias the gradient (errors in the variables); the second stage cuts that noise's
    variance by about beta h / 2 for noise samples h apart. ``states`` maps each
    signal's name to its block eta."""

    states: dict
    bandwidth: ca.SX

    @property
    def signals(self) -> dict:
        return dict(self.states)

    def rates(self, raw: dict) -> dict:
        """eta' = beta (raw - eta), under the blocks' names ``eta_<signal>``."""
        return {
            f"eta_{name}": self.bandwidth * (raw[name] - eta)
            for name, eta in self.states.items()
            if name in raw
        }


@dataclass(frozen=True)
class MassEstimator:
    """The masses (m, M) from the two bodies' equations through a first-order filter
    lambda/(s + lambda) (no accelerations measured).

    Translation (the internal force cancels): m (v' + g e3) + M (V' + g e3) = f n, f the
    thrust, n its axis, v and V the rod's and the UAV's velocities. With
    zeta_p' = lambda (v - zeta_p) - g e3, zeta_P' = lambda (V - zeta_P) - g e3,
    zeta_F' = lambda (f n - zeta_F): Y_p = lambda (v - zeta_p), Y_P = lambda (V - zeta_P)
    and m Y_p + M Y_P = zeta_F, exact from a start at rest with empty filters (else up
    to exp(-lambda t)). Rotation (with a joint torque, ``rotation``; no spin):
    jxy w' = l m S(r)(v' + g e3) + Pi(r) tau, tau the joint torque on the rod (inertial
    frame); with problem 2's filters zeta (of S(r) v, with the drift S(r') v - g S(r) e3)
    and zeta_w (of w), and zeta_tau' = lambda (Pi(r) tau - zeta_tau):
    jxy Phi_w - l m Y_S = zeta_tau, used with the prior jxy for m.

    The estimates follow the normalised gradients of the residuals
    e_t = zeta_F - m Y_p - M Y_P and e_r = zeta_tau - jxy_c Phi_w + l m Y_S, in the
    coordinates total T = m + M (regressor Y_P) and split m (regressors
    D = Y_P - Y_p, the filtered l r'', and l Y_S): T' = g_T Y_P.e_t / (1 + g_T |Y_P|^2 / c),
    m' = -g_m (D.e_t + l Y_S.e_r) / (1 + g_m (|D|^2 + l^2 |Y_S|^2) / c) - sigma (m - m_c)
    (c the rate cap; the small pull sigma holds the split at its prior where nothing
    excites it, D = Y_S = 0), M = T - m, and the dead-zone leak into the bounds. The
    estimate's error does not pass through the tracking error: the regressors are the
    bodies' motion. ``mu`` holds the ratios to the priors (m, M)."""

    mu: ca.SX
    prior: ca.SX  # (m_c, M_c)
    filters: dict  # zeta_p, zeta_P, zeta_F[, zeta, zeta_w, zeta_tau] and the signals
    lam: ca.SX
    gains: tuple  # (g_T, g_m, cap, sigma, leak)
    low: ca.SX
    high: ca.SX
    rotation: ca.SX | None = None  # jxy_c, with a joint torque
    smooth: Smoothing | None = None  # the second filter stage, keys Y_p, Y_P, F[, ...]

    def estimates(self) -> ca.SX:
        return self.prior * self.mu

    def regressors(self) -> dict:
        """The first stage's regressors and filtered inputs (Y_p, Y_P, F and with the
        rotation Y_S, Phi_w, tau)."""
        lam, f = self.lam, self.filters
        out = {"Y_p": lam * (f["v"] - f["zeta_p"]), "Y_P": lam * (f["V"] - f["zeta_P"])}
        out["F"] = f["zeta_F"]
        if self.rotation is not None:
            out["Y_S"] = lam * (f["Srv"] - f["zeta"])
            out["Phi_w"] = lam * (f["w"] - f["zeta_w"])
            out["tau"] = f["zeta_tau"]
        return out

    def residuals(self, l: ca.SX) -> dict:  # noqa: E741
        """The regressors the gradients use (the smoothing stage's where it is on) and
        the residuals e_t (and e_r)."""
        m, M = self.prior[0] * self.mu[0], self.prior[1] * self.mu[1]
        raw = self.regressors()
        out = self.smooth.signals if self.smooth is not None else raw
        out = {**out, "raw": raw}
        out["e_t"] = out["F"] - m * out["Y_p"] - M * out["Y_P"]
        if self.rotation is not None:
            out["e_r"] = out["tau"] - self.rotation * out["Phi_w"] + l * m * out["Y_S"]
        return out

    def rates(self, l: ca.SX, force: ca.SX, g: ca.SX, drift=None, torque=None) -> dict:  # noqa: E741
        """The estimates' and filters' rates, from the thrust force f n, g and (with the
        rotation) the drift S(r') v - g S(r) e3 and the joint torque Pi(r) tau."""
        g_T, g_m, cap, sigma, leak = self.gains
        lam, f, res = self.lam, self.filters, self.residuals(l)
        raw = res["raw"]
        D = res["Y_P"] - res["Y_p"]
        grad_m, norm_m = ca.dot(D, res["e_t"]), ca.sumsqr(D)
        rates = {
            "zeta_p": raw["Y_p"] - g * E3,
            "zeta_P": raw["Y_P"] - g * E3,
            "zeta_F": lam * (force - f["zeta_F"]),
        }
        T_rate = g_T * ca.dot(res["Y_P"], res["e_t"]) / (1 + g_T * ca.sumsqr(res["Y_P"]) / cap)
        if self.rotation is not None:
            grad_m += l * ca.dot(res["Y_S"], res["e_r"])
            norm_m += l**2 * ca.sumsqr(res["Y_S"])
            rates["zeta"] = raw["Y_S"] + drift
            rates["zeta_w"] = raw["Phi_w"]
            rates["zeta_tau"] = lam * (torque - f["zeta_tau"])
        # the pull acts on the split, not on the total
        m_hat = self.prior[0] * self.mu[0]
        m_rate = -g_m * grad_m / (1 + g_m * norm_m / cap) - sigma * (m_hat - self.prior[0])
        est = ca.vertcat(m_rate, T_rate - m_rate)
        mu_rate = est / self.prior - leak * dead_zone(self.mu, self.low, self.high)
        if self.smooth is not None:
            rates.update(self.smooth.rates(raw))
        return {"mu": mu_rate, **rates}


@dataclass(frozen=True)
class OffsetEstimator:
    """Problem 2's offset d = jxy/(l m) (the flat output p - d r), estimated from the
    rod's Euler equation without joint torque, S(r)(p'' - d r'' + g e3) = 0 (p the
    rod's centre of mass). With v = p' and w = S(r) r' it reads
    d/dt (S(r) v - d w) = S(r') v - g S(r) e3, so the filter lambda/(s + lambda) needs
    no acceleration: zeta' = lambda (S(r) v - zeta) + S(r') v - g S(r) e3 and
    zeta_w' = lambda (w - zeta_w) give Y = lambda (S(r) v - zeta) and
    Phi = lambda (w - zeta_w) with Y = d Phi, up to a transient exp(-lambda t).
    The estimate d_hat = prior kappa follows the gradient of the prediction error,
    kappa' = gamma Phi^T (Y - d_hat Phi) / prior - sigma (kappa - 1)
    - leak psi_[d_min, d_max](kappa) (the bounds as ratios to the prior): it
    converges where the rod's angular acceleration excites Phi (a moving reference),
    and the small sigma brings it back to the prior at hover."""

    kappa: ca.SX
    zeta: ca.SX
    zeta_w: ca.SX
    prior: ca.SX
    gamma: ca.SX
    sigma: ca.SX
    filter: ca.SX
    leak: ca.SX
    d_min: ca.SX
    d_max: ca.SX
    smooth: Smoothing | None = None  # keys Y, Phi

    def estimate(self) -> ca.SX:
        return self.prior * self.kappa

    def rates(self, Srv: ca.SX, drift: ca.SX, w: ca.SX) -> dict[str, ca.SX]:
        """kappa', zeta', zeta_w' from S(r) v, S(r') v - g S(r) e3 and w."""
        lam, d = self.filter, self.estimate()
        raw = {"Y": lam * (Srv - self.zeta), "Phi": lam * (w - self.zeta_w)}
        used = self.smooth.signals if self.smooth is not None else raw
        Y, Phi = used["Y"], used["Phi"]
        kappa_rate = (
            self.gamma * ca.dot(Phi, Y - d * Phi) / self.prior
            - self.sigma * (self.kappa - 1)
            - self.leak * dead_zone(self.kappa, self.d_min / self.prior, self.d_max / self.prior)
        )
        out = {"kappa": kappa_rate, "zeta": raw["Y"] + drift, "zeta_w": raw["Phi"]}
        if self.smooth is not None:
            out.update(self.smooth.rates(raw))
        return out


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
    rates: dict = field(default_factory=dict)  # of the law's own states (integrals)


def double_integrator(pe: ca.SX, ve: ca.SX, k: DoubleIntegratorGains, cross: ca.SX | None = None):
    """u_DI = -kp sigma(pe; sp) - kv sigma(ve; sv) per axis; returns
    (u_DI, V, W, dV/dve) with W = -z^T Wm z, z = (sigma(pe), ve), summed over axes.
    ``cross`` replaces beta, the weight of V's cross term (the robust loop's)."""
    beta = k.beta if cross is None else cross
    k = DoubleIntegratorGains(kp=k.kp, kv=k.kv, sp=k.sp, sv=k.sv, beta=beta)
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
    flow: Flow,
    n: ca.SX,
    w: ca.SX,
    u: ca.SX,
    k: SphereGains,
    cascade: ca.SX | None = None,
    observer: Observer | None = None,
    modelled: ca.SX | None = None,
) -> LawOutput:
    """n tracks n_d = u / |u| (u a function of the flow's state and jets).

    w_c = S(n_d) u'/|u| - kp S(n_d) n [+ (|u|/kVp) b], tau_wc = w_c' (exact);
    tau = Pi(n)(tau_wc + (w_c.n) S(n) w_c - kd (w - w_c) + (kVp/kVd) S(n) n_d);
    V = kVp (1 - n.n_d) + (kVd/2)|S(n)(w - w_c)|^2,
    W = -kVp kp |S(n) n_d|^2 - kVd kd |S(n)(w - w_c)|^2 (plus the outer loop's W
    when ``cascade`` = b = -S(n) dV_outer/dv couples the two). With ``observer``
    (of w, modelled w' = Pi(n) tau unless ``modelled`` gives the problem's own row):
    tau gains Pi(n) F, F = -d_hat, V gains |d_hat|^2 / 2 and W the terms
    kVd (w - w_c)^T Pi(n) F - L |d_hat|^2 of the model."""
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
    rates = {}
    if observer is not None:
        push = proj(n) @ observer.force()
        tau = tau + push
        rates[observer.name] = observer.rate(proj(n) @ tau if modelled is None else modelled)
        V = V + observer.potential()
        W = W + k.kVd * e.T @ push + observer.model_power()
    return LawOutput(torque=tau, V=V, W=W, goal=n_d, rates=rates)


def sphere_pd(
    flow: Flow,
    n: ca.SX,
    w: ca.SX,
    u: ca.SX,
    k: SphereGains,
    observer: Observer | None = None,
    modelled: ca.SX | None = None,
) -> LawOutput:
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
    rates = {}
    if observer is not None:  # as for backstepping
        tau = tau + proj(n) @ observer.force()
        rates[observer.name] = observer.rate(proj(n) @ tau if modelled is None else modelled)
        V = V + observer.potential()
    return LawOutput(torque=tau, V=V, W=None, goal=n_d, rates=rates)


@dataclass(frozen=True)
class ThrustPropelledOutput:
    thrust: ca.SX  # U, an acceleration
    torque: ca.SX
    V: ca.SX
    W: ca.SX | None
    goal: ca.SX  # n_d
    flow: Flow  # the flow with p', v', n' and the loop's own states known (w' still open)
    thrust_vector: ca.SX  # u, the desired thrust acceleration
    rates: dict = field(default_factory=dict)  # of the loop's own states


def sphere_law(
    law: str,
    loop: str,
    flow: Flow,
    n: ca.SX,
    w: ca.SX,
    u: ca.SX,
    k: SphereGains,
    observer: Observer | None = None,
) -> LawOutput:
    """The sphere law ``law`` ("backstepping" or "pd") of the loop called ``loop`` (for
    the error message): n tracks u/|u| with the gains ``k``."""
    if law == "backstepping":
        return sphere_backstepping(flow, n, w, u, k, None, observer)
    if law == "pd":
        return sphere_pd(flow, n, w, u, k, observer)
    raise InvalidInput(f"{loop} law must be 'backstepping' or 'pd', got {law!r}")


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
    observer: Observer | None = None,
    axis_observer: Observer | None = None,
) -> ThrustPropelledOutput:
    """VTOL tracking of (p_d, p_d', p_d'') on the flow's blocks ``names`` =
    (position, velocity, thrust direction, its angular velocity):
    u = u_DI(p - p_d, v - p_d') [- d_hat] + p_d'' + g e3, U = u.n, n -> u/|u|.
    ``rates(U)`` gives the problem's transformed-field rows known once the thrust is
    (those of position, velocity and thrust direction). ``observer`` (block ``z_p``, of
    the velocity): the robust loop's disturbance observer
    (``rodlift_drake.model.robust``); ``axis_observer`` (block ``z_r``, of the thrust
    direction's angular velocity, modelled by the problem's row of ``rates``, problem
    2): the same on the axis loop, whose torque gains -Pi(n) d_hat."""
    p, v, n, w = (flow.blocks[k] for k in names)
    pd0, pd1, pd2 = desired
    u_di, V_di, W_di, dV_dve = double_integrator(p - pd0, v - pd1, di)
    u = u_di + pd2 + g * E3
    own: dict[str, ca.SX] = {}
    if observer is not None:
        u = u + observer.force()
    U = u.T @ n
    known = rates(U)
    if observer is not None:
        # The laws differentiate u along v' = (modelled rate) + d_hat, their best
        # estimate of the true rate; chi' is the same, so d_hat' = 0 along them. Along
        # the model alone a held d_hat reads as decaying (d_hat' = -L d_hat) and v' as
        # off by -d_hat: under a steady disturbance both feed a rate into n_d that
        # n cannot follow, and the attitude rests away from n_d (docs: theory/robust).
        own[observer.name] = observer.rate(known[names[1]])
        held = observer.held_estimate()
        if observer.held is not None:
            # Held through a filter: the laws' v' carries z_h, the slow part of d_hat,
            # and chi' its true rate, so that along them d_hat' = L (z_h - d_hat): a
            # steady disturbance is held exactly, one that comes and goes with the
            # samples (the hold's, the delay's) is read as decaying.
            own["z_h"] = observer.held_rate()
        known = {**known, names[1]: known[names[1]] + held}
    flow = flow.with_rates(**own, **known)
    modelled = None
    if axis_observer is not None:
        if names[3] not in known:
            raise ValueError(f"the axis observer needs the modelled rate of {names[3]}")
        modelled = known[names[3]]
    if law == "backstepping":
        b = -skew(n) @ dV_dve if cascade else None
        att = sphere_backstepping(flow, n, w, u, attitude, b, axis_observer, modelled)
        # The certificate along the laws' flow (where the observer's force cancels
        # its estimate in v', the paper's cascade form), moved to the model's flow
        # (v' without d_hat) by the rate the laws' v' adds, plus the observer's own.
        W = att.W + W_di if cascade else None
        if W is not None and observer is not None and observer.held is None:
            W = W + ca.jtimes(V_di + att.V, v, -held) + observer.model_power()
        elif W is not None and observer is not None:  # V_DI sees -d_hat, the laws z_h
            W = W + ca.jtimes(att.V, v, -held) + dV_dve.T @ observer.force()
            W = W + observer.model_power()
    elif law == "pd":
        att = sphere_pd(flow, n, w, u, attitude, axis_observer, modelled)
        W = None
    else:
        raise InvalidInput(f"attitude law must be 'backstepping' or 'pd', got {law!r}")
    if axis_observer is not None:  # as for the position's observer above
        rate = att.rates[axis_observer.name]
        own[axis_observer.name] = rate
        flow = flow.with_rates(**{axis_observer.name: rate, names[3]: rate})
    if observer is not None:
        V_di = V_di + observer.potential()
    return ThrustPropelledOutput(
        thrust=U,
        torque=att.torque,
        V=V_di + att.V,
        W=W,
        goal=att.goal,
        flow=flow,
        thrust_vector=u,
        rates=own,
    )
