"""Robust tracking under model errors: disturbance observers as integral action
and online estimates of the masses (the paper's conclusions name integral action
as the remedy for the mismatch of its Figs. 8 and 9; docs: theory/robust).

The controller gains a continuous state xi (``state_layout``):

- ``z_p`` (3): the position loop's disturbance observer (both problems,
  ``laws.Observer``): d_hat = L (v - z_p), z_p' = (the velocity's modelled rate)
  + d_hat, and the thrust vector gains -d_hat. Along the model
  d_hat' = -L d_hat whatever the tracking error, so the loop keeps the paper's poles
  and gains -L: an integral appended to the paper's PD cannot (the sum of a cubic's
  roots is -kv, the paper's).
- ``z_r`` (3): the same on the rod's angular velocity w, the rod torque gaining
  -Pi(r) d_w. Problem 1: modelled w' = Pi(r) tau_m; it holds the joint torque a
  wrong mass or inertia leaves uncancelled in (28b), which turns with the bodies.
  Problem 2: modelled w' is the rod's row of (60) at the UAV's actual axis (zero
  along the nominal loop, whatever the UAV's lag); it holds what no term of (60)
  has, such as the drag torque on the rod.
- The laws take the observers' estimates as held (``laws.thrust_propelled``): exact
  under a steady disturbance (a steady wind), and the poles are unchanged.
- ``mu`` (2), ``zeta_p``, ``zeta_P``, ``zeta_F`` (3 each) and in problem 1 ``zeta``,
  ``zeta_w``, ``zeta_tau`` (3 each): the masses m, M as ratios mu to the priors,
  estimated from the two bodies' equations through a first-order filter
  (``laws.MassEstimator``). The translational equation with the internal force
  cancelled gives the total m + M always (gravity excites it) and the split where
  the rod's axis accelerates; problem 1's rod equation gives m wherever the joint
  torque holds the rod tilted. Certainty equivalence: the controller's constants
  become (m_hat, M_hat) wherever it used them (f, ubar, the flatness maps, the laws).
- ``kappa``, ``zeta``, ``zeta_w`` (1 + 3 + 3, problem 2): the offset k = jxy/(l m)
  of the tracked point p - k r, estimated as k_hat = k_c kappa from the rod's Euler
  equation through the same filter (``laws.OffsetEstimator``); the controller uses
  jxy_hat = k_hat l m_hat.

The laws take the estimates as frozen (their derivatives do not carry the estimates'
rates: that would bring the estimates' second derivatives, hence the plant's
accelerations, into the backstepping); the estimates move only where the model is
wrong, and the logged W keeps their rates: it is the exact dV/dt of the closed loop.
From a start at rest with the constants right every robust state stays at its start
(the observers see no disturbance, the regressor identities hold with the priors),
and the run is the paper controller's.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from rodlift_drake.model.laws import MassEstimator, Observer, OffsetEstimator, Smoothing
from rodlift_drake.model.plant import PhysicalConstants
from rodlift_drake.model.problems import Problem, problem_of

#: Layout of the robust gain vector (its own input of the robust controller).
ROBUST_FIELDS = (
    "integral.bandwidth",
    "integral.rod_bandwidth",
    "integral.held_bandwidth",
    "estimation.filter",
    "estimation.gamma_total",
    "estimation.gamma_split",
    "estimation.rate_cap",
    "estimation.sigma",
    "estimation.leak",
    "estimation.m_min",
    "estimation.m_max",
    "estimation.M_min",
    "estimation.M_max",
    "estimation.offset_gamma",
    "estimation.offset_sigma",
    "estimation.offset_filter",
    "estimation.offset_min",
    "estimation.offset_max",
    "estimation.smoothing",
)
ROBUST_SIZE = len(ROBUST_FIELDS)


@dataclass(frozen=True)
class RobustSpec:
    """Which parts are on (hashable: it selects the generated functions)."""

    integral: bool = False
    estimation: bool = False
    smoothing: bool = False  # a second filter stage on the estimates' regressors
    held: bool = False  # the laws hold the position observer's estimate through a filter

    @property
    def any(self) -> bool:
        return self.integral or self.estimation


OFF = RobustSpec()


def robust_tag(spec: RobustSpec) -> str:
    """A suffix for the names of generated functions: ``""``, ``_i``, ``_e``, ``_ie``."""
    tag = ("i" if spec.integral else "") + ("e" if spec.estimation else "")
    tag += "s" if spec.estimation and spec.smoothing else ""
    tag += "h" if spec.integral and spec.held else ""
    return f"_{tag}" if tag else ""


def smoothed_signals(problem: str | Problem) -> tuple[str, ...]:
    """The regressors and measurements the smoothing stage filters (``laws``): the
    translation's Y_p, Y_P and the filtered thrust F; problem 1's rotation Y_S, Phi_w
    and the filtered torque tau; problem 2's offset Y and Phi."""
    prob = problem_of(problem)
    names = ("Y_p", "Y_P", "F")
    if prob.has_joint_torque:
        names += ("Y_S", "Phi_w", "tau")
    if prob.offset_estimate:
        names += ("Y", "Phi")
    return names


def state_layout(problem: str | Problem, spec: RobustSpec) -> dict[str, tuple[int, int]]:
    """name -> (start, stop) of the controller state xi."""
    prob = problem_of(problem)
    names: list[tuple[str, int]] = []
    if spec.integral:
        names += [("z_p", 3), ("z_r", 3)]
        if spec.held:
            names.append(("z_h", 3))
    if spec.estimation:
        names += [("mu", 2), ("zeta_p", 3), ("zeta_P", 3), ("zeta_F", 3)]
        if prob.has_joint_torque:
            names += [("zeta", 3), ("zeta_w", 3), ("zeta_tau", 3)]
        if prob.offset_estimate:
            names += [("kappa", 1), ("zeta", 3), ("zeta_w", 3)]
        if spec.smoothing:
            names += [(f"eta_{name}", 3) for name in smoothed_signals(prob)]
    out, k = {}, 0
    for name, size in names:
        out[name] = (k, k + size)
        k += size
    return out


def state_size(problem: str | Problem, spec: RobustSpec) -> int:
    layout = state_layout(problem, spec)
    return max((b for _, b in layout.values()), default=0)


class RobustSymbols:
    """Symbolic view of the robust gain vector."""

    def __init__(self, rv: ca.SX):
        idx = {name: i for i, name in enumerate(ROBUST_FIELDS)}
        for name in ROBUST_FIELDS:
            setattr(self, name.replace(".", "_"), rv[idx[name]])


def estimated_constants(
    pc: ca.SX, mu: ca.SX, problem: str | Problem, kappa: ca.SX | float = 1.0
) -> ca.SX:
    """The controller's constants with m_hat = m_c mu_m, M_hat = M_c mu_M; problem 2
    also jxy_hat = k_hat l m_hat, so that its offset jxy/(l m) is k_hat = k_c kappa."""
    prior = PhysicalConstants.of(pc)
    m_hat, M_hat = prior.m * mu[0], prior.M * mu[1]
    jxy = prior.k * kappa * prior.l * m_hat if problem_of(problem).offset_estimate else prior.jxy
    return ca.vertcat(m_hat, M_hat, jxy, pc[3:])


def mass_estimator_of(
    blocks: dict, signals: dict, k: RobustSymbols, pc: ca.SX, problem: str | Problem
) -> MassEstimator:
    """``signals``: the measured v, V (and, problem 1, S(r) v and w) of the filters."""
    prior = pc[0:2]
    low = ca.vertcat(k.estimation_m_min, k.estimation_M_min) / prior
    high = ca.vertcat(k.estimation_m_max, k.estimation_M_max) / prior
    rotation = problem_of(problem).has_joint_torque
    names = ("zeta_p", "zeta_P", "zeta_F") + (("zeta", "zeta_w", "zeta_tau") if rotation else ())
    return MassEstimator(
        mu=blocks["mu"],
        prior=prior,
        filters={**{name: blocks[name] for name in names}, **signals},
        lam=k.estimation_filter,
        gains=(
            k.estimation_gamma_total,
            k.estimation_gamma_split,
            k.estimation_rate_cap,
            k.estimation_sigma,
            k.estimation_leak,
        ),
        low=low,
        high=high,
        rotation=PhysicalConstants.of(pc).jxy if rotation else None,
        smooth=smoothing_of(blocks, k),
    )


def smoothing_of(blocks: dict, k: RobustSymbols) -> Smoothing | None:
    """The second filter stage over the blocks ``eta_<signal>``, None when off."""
    states = {name[4:]: sym for name, sym in blocks.items() if name.startswith("eta_")}
    return Smoothing(states, k.estimation_smoothing) if states else None


def offset_estimator_of(blocks: dict, k: RobustSymbols, pc: ca.SX) -> OffsetEstimator:
    return OffsetEstimator(
        kappa=blocks["kappa"],
        zeta=blocks["zeta"],
        zeta_w=blocks["zeta_w"],
        prior=PhysicalConstants.of(pc).k,
        gamma=k.estimation_offset_gamma,
        sigma=k.estimation_offset_sigma,
        filter=k.estimation_offset_filter,
        leak=k.estimation_leak,
        d_min=k.estimation_offset_min,
        d_max=k.estimation_offset_max,
        smooth=smoothing_of(blocks, k),
    )


@dataclass(frozen=True)
class RobustParts:
    """What a problem's controller needs of the robust loops: the constants it uses
    (``params``: the estimates with estimation), the flow blocks of its own state,
    the symbols of its gains, and the observers (None when off)."""

    params: ca.SX
    blocks: dict
    gains: RobustSymbols | None
    position: Observer | None
    rod: Observer | None

    def frozen(self) -> dict:
        """Zero rates of the estimates and their filters: the laws' derivatives take
        them as constants (module doc)."""
        return {
            name: ca.SX.zeros(sym.shape[0])
            for name, sym in self.blocks.items()
            if name not in ("z_p", "z_r", "z_h")
        }

    def held_rates(self, y_blocks: dict, velocity: str, rod_rate: str) -> ca.SX:
        """The rate the observers add to the model's field of y, as a vector of y's
        ``y_blocks``: each observed signal's estimate held (the position observer's as
        the laws take it, z_h with the held filter, else d_hat; the rod's d_hat), zero
        elsewhere and without observers. Along y' + this the observers' estimates do
        not move (d_hat' = 0): the controller's best estimate of the true rate, which
        the lag compensation's predicted wrench rate follows (``functions``)."""
        held = {}
        if self.position is not None:
            held[velocity] = self.position.held_estimate()
        if self.rod is not None:
            held[rod_rate] = self.rod.held_estimate()
        return ca.vertcat(
            *(held.get(name, ca.SX.zeros(sym.shape[0])) for name, sym in y_blocks.items())
        )


def robust_parts(
    problem: str | Problem,
    spec: RobustSpec,
    xi: ca.SX | None,
    rv: ca.SX | None,
    pc: ca.SX,
    velocity: ca.SX | None = None,
    rod_rate: ca.SX | None = None,
) -> RobustParts:
    """``velocity`` and ``rod_rate``: the signals of the position observer (the tracked
    point's velocity block of y) and of the rod's (w, problem 1)."""
    if not spec.any:
        return RobustParts(pc, {}, None, None, None)
    k = RobustSymbols(rv)
    blocks = {name: xi[a:b] for name, (a, b) in state_layout(problem, spec).items()}
    position = rod = None
    if spec.integral:
        held = (blocks["z_h"], k.integral_held_bandwidth) if "z_h" in blocks else None
        position = Observer("z_p", blocks["z_p"], velocity, k.integral_bandwidth, held)
        rod = Observer("z_r", blocks["z_r"], rod_rate, k.integral_rod_bandwidth)
    params = current_constants(problem, spec, xi, pc)
    return RobustParts(params, blocks, k, position, rod)


def estimated_offset(blocks: dict) -> tuple:
    """(kappa,) when the blocks carry problem 2's offset estimate, else ()."""
    return (blocks["kappa"],) if "kappa" in blocks else ()


def moving_estimate(problem: str | Problem) -> str:
    """The estimate that moves the controller's coordinates f(x; p(.)): the centre of
    mass moves with (m_hat, M_hat) (problem 1, block ``mu``), the point p - k r with
    k_hat (problem 2)."""
    return "kappa" if problem_of(problem).offset_estimate else "mu"


def coordinate_motion(module, y: ca.SX, pc: ca.SX, blocks: dict, problem: str | Problem) -> dict:
    """d y / d e at fixed x, e the estimate of ``moving_estimate``: how the
    controller's coordinates f(x; p(e)) move when its estimate moves (per block of
    y, a 3 x dim(e) matrix, at x = h(y; p(e)))."""
    name = moving_estimate(problem)
    xs, e_s = ca.SX.sym("x", 36), ca.SX.sym(name, blocks[name].shape[0])
    moved = {**blocks, name: e_s}
    fx = module.state_transform(
        xs, estimated_constants(pc, moved["mu"], problem, *estimated_offset(moved))
    )
    dfe = ca.jacobian(fx, e_s)
    params = estimated_constants(pc, blocks["mu"], problem, *estimated_offset(blocks))
    dfe = ca.substitute(
        ca.substitute(dfe, e_s, blocks[name]), xs, module.inverse_transform(y, params)
    )
    return {b: dfe[3 * i : 3 * i + 3, :] for i, b in enumerate(module.BLOCKS)}


def moving_rates(rates: dict, motion: dict, e_rate: ca.SX) -> dict:
    """``rates`` of the blocks of y plus their motion with the estimate (d y/d e e')."""
    return {k: v + motion[k] @ e_rate if k in motion else v for k, v in rates.items()}


def apriori_rates(
    module,
    y: ca.SX,
    v: ca.SX,
    params: ca.SX,
    pc: ca.SX,
    blocks: dict,
    own: dict,
    problem: str | Problem,
    ubar,
) -> dict:
    """y' along the closed loop whose plant has the a priori constants ``pc`` while
    the controller uses ``params`` = p(e), e its estimates (``blocks``, their rates
    ``own``): D_x f(x; p(e)) X(x, ubar(x, v; p(e)); pc) + e' d f/d e at x = h(y; p(e))
    (independent of the representative: the loop is equivariant under the rod's spin
    and the UAV's yaw)."""
    from rodlift_drake.model.plant import vector_field

    xs = ca.SX.sym("x", 36)
    xdot = vector_field(xs, ubar(xs, v, params), pc)
    ydot = ca.jtimes(module.state_transform(xs, params), xs, xdot)
    ydot = ca.substitute(ydot, xs, module.inverse_transform(y, params))
    rates = {name: ydot[3 * i : 3 * i + 3] for i, name in enumerate(module.BLOCKS)}
    motion = coordinate_motion(module, y, pc, blocks, problem)
    return moving_rates(rates, motion, own[moving_estimate(problem)])


def stack_rates(problem: str | Problem, spec: RobustSpec, rates: dict) -> ca.SX:
    """xi' in the layout of ``state_layout`` from the laws' rates by block."""
    layout = state_layout(problem, spec)
    return ca.vertcat(*(rates[name] for name in layout)) if layout else ca.SX(0, 1)


def current_constants(
    problem: str | Problem, spec: RobustSpec, xi: ca.SX | None, pc: ca.SX
) -> ca.SX:
    """The constants the controller uses now: ``pc``, or with estimation those of the
    estimates in xi (every composition's f, ubar and flatness use these)."""
    if not spec.estimation:
        return pc
    blocks = {name: xi[a:b] for name, (a, b) in state_layout(problem, spec).items()}
    return estimated_constants(pc, blocks["mu"], problem, *estimated_offset(blocks))


def initial_state(problem: str | Problem, spec: RobustSpec) -> list[float]:
    """xi(0): the observers and filters empty (consistent with a start at rest), the
    estimates at their priors mu = 1 (m_hat = m_c, M_hat = M_c) and
    kappa = 1 (k_hat = k_c)."""
    xi = []
    for name, (a, b) in state_layout(problem, spec).items():
        xi += [1.0] * (b - a) if name in ("mu", "kappa") else [0.0] * (b - a)
    return xi


def state_labels(problem: str | Problem, spec: RobustSpec) -> list[str]:
    """Names of the entries of xi, for logs."""
    out = []
    for name, (a, b) in state_layout(problem, spec).items():
        if name == "mu":
            out += ["mu_m", "mu_M"]
        else:
            out += [f"{name}_{c}" for c in "xyz"[: b - a]] if b - a == 3 else [name]
    return out


def hover_guess(
    problem: str | Problem, spec: RobustSpec, pc: np.ndarray, gains: np.ndarray
) -> np.ndarray:
    """A start for an equilibrium search of the augmented loop at a hover: xi(0) with
    the translational filters where a hover at rest holds them (zeta_p = zeta_P =
    -(g/lambda) e3, zeta_F = (m_c + M_c) g e3). From the run's start (empty filters)
    the regressors vanish and the total mass has no pole: Newton's Jacobian is
    singular there."""
    xi = np.array(initial_state(problem, spec), dtype=float)
    if spec.estimation:
        layout = state_layout(problem, spec)
        lam = float(gains[ROBUST_FIELDS.index("estimation.filter")])
        m, M, g = float(pc[0]), float(pc[1]), float(pc[8])
        for name, value in (("zeta_p", -g / lam), ("zeta_P", -g / lam), ("zeta_F", (m + M) * g)):
            xi[layout[name][0] + 2] = value
        # the smoothing stage holds the hover's regressors g e3 and thrust (m + M) g e3
        for name, value in (("eta_Y_p", g), ("eta_Y_P", g), ("eta_F", (m + M) * g)):
            if name in layout:
                xi[layout[name][0] + 2] = value
    return xi
