"""The closed loop with the real vehicle at the hover equilibria (Theorems 14, 16, 21
with the rotors of ``rodlift_drake.model.vehicle``): where the motors sit, which
piece of the allocation is active, the motors in the quotient, and what the lag
does to the poles.

With a ``vehicle`` section the closed loop's state is s = (z, xi, f): the Plant's
z (20), the robust controller's xi (if any) and, for lagged motors, the four rotor
thrusts f with f_i' = (c_i - f_i)/T, c the allocation's commands (the same order
as the Diagram's continuous state and ``closed_loop_function``'s ``s``).

**Equilibria.** An equilibrium (z*, xi*) of the ideal loop whose wrench w* the
allocation makes exactly (no limit active) is one of the vehicle's loop, with the
motors at the commands, f* = c(s*) = A^-1 w* (``model.vehicle.thrusts_of_wrench``):
the plant receives A f* = w*. At hover with no torque that is a quarter of the weight
per rotor (``model.vehicle.hover_thrusts``); problem 1 with a tilted rod needs a UAV
torque against the joint motor's reaction, and the rotors differ. Where the allocation
gives way (a rotor or the joint motor at a limit), the ideal point is not an
equilibrium; Newton on the vehicle's loop looks for one nearby, and a branch has none
when, e.g., its UAV hangs inverted and would need a negative collective thrust.

**The active piece.** The allocation and the joint clip are piecewise linear; Drake's
AutoDiffXd and CasADi both differentiate the piece whose ``if_else`` condition holds
at the point (``model.vehicle``), so the linearization is that of the active piece:
A^-1 inside the band, zero rows for a clipped rotor or joint axis, the scaled pieces
when roll/pitch or yaw give way. At a corner (the wrench on a kink) the two sides'
derivatives differ and the verdict is one-sided: ``allocation_state`` finds kinks
by one-sided differences of the allocation and the caller warns.

**Quotient with motors.** The ideal loop's six neutral directions stay neutral, each
carried with the motor response it slaves (the equilibrium set's tangent,
df = -J_ff^-1 J_fs ds); a seventh is the motors' yaw-torque mode A^-1 e4, which
drives only the UAV's yaw rate (itself neutral; they form the lagged yaw loop
s^2 + s/T + k_psi/T). The quotient coordinates are the ideal ones plus three:
the motors' collective and roll/pitch torques less the commanded ones,
eta = Pi A (df - dc) = -T Pi A J_f ds (N, N m). ``reduce`` checks the invariance.

**The lag's prediction.** With exact lag compensation (``model.vehicle.lead``) the
error e = f - A^-1 w obeys e' = -e/T: in the coordinates (z, xi, e) the loop is
triangular, and its quotient poles are the ideal loop's plus -1/T three times (the
fourth, yaw, is removed). ``ideal_jacobian`` gives the ideal loop's A at the same
point (CasADi), the route of that comparison; ``critical_time_constant`` bisects
the motors' time constant where the first pole crosses the imaginary axis.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from rodlift_drake.analysis import report
from rodlift_drake.analysis.equilibria import Equilibrium, newton_equilibrium
from rodlift_drake.analysis.linearization import AutoDiffLoop
from rodlift_drake.analysis.loops import ClosedLoopData
from rodlift_drake.analysis.quotient import QuotientFrame, reduce
from rodlift_drake.errors import StateError
from rodlift_drake.model.embedding import INTERNAL_SIZE, INTERNAL_SLICES
from rodlift_drake.model.functions import (
    closed_loop_function,
    compensation_function,
    plant_functions,
    run_outputs_function,
    vehicle_functions,
)
from rodlift_drake.model.robust import state_size as robust_state_size
from rodlift_drake.model.vehicle import (
    ROTORS,
    VEHICLE_FIELDS,
    Vehicle,
    hover_thrusts,
    mixer,
    motor_state_size,
    thrusts_of_wrench,
    vehicle_kind,
)

#: The motor coordinates of the quotient (``motor_frame``): A (f - c).
MOTOR_LABELS = (
    "motors' collective - commanded (N)",
    "motors' roll torque - commanded (N m)",
    "motors' pitch torque - commanded (N m)",
    "motors' yaw torque - commanded (N m)",
)
YAW_RATE = "UAV yaw rate"
#: A kink of the allocation within this relative distance of the wrench is a corner.
CORNER_TOLERANCE = 1e-7
#: The range searched for the motors' critical time constant, seconds.
TIME_CONSTANT_RANGE = (1e-3, 1.0)
TIME_CONSTANT_INDEX = VEHICLE_FIELDS.index("time_constant_s")


def with_time_constant(vehicle: Vehicle, time_constant: float) -> Vehicle:
    return dataclasses.replace(vehicle, time_constant_s=float(time_constant))


def mixer_matrix(vehicle: Vehicle) -> np.ndarray:
    """A (4 x 4), w = (U, tau_x, tau_y, tau_z) = A f."""
    return np.asarray(mixer(vehicle.vector()), dtype=float)


# ---------------------------------------------------------------------------
# The CasADi route: the model's closed loop with the vehicle, and its Jacobian


@functools.cache
def _loop_with_jacobian(
    problem: str, laws: tuple, cascade: bool, robust, kind: str, jet_input: bool
) -> ca.Function:
    fn = closed_loop_function(problem, laws, cascade, jet_input, robust, kind)
    args = [ca.SX.sym(fn.name_in(i), fn.size1_in(i)) for i in range(fn.n_in())]
    state = args[0 if jet_input else 1]
    sdot = fn.call(args)[0]
    return ca.Function(
        f"{fn.name()}_jacobian", args, [sdot, ca.jacobian(sdot, state)], fn.name_in(), ["sdot", "A"]
    )


def casadi_loop(
    data: ClosedLoopData, vehicle: Vehicle | None, t: float, s: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """(s', ds'/ds) of ``closed_loop_function`` with the vehicle's kind at (t, s);
    None for the compensated kind with a reference outside the paper's family (its
    lead needs the reference as a function of time)."""
    kind = vehicle_kind(vehicle)
    jet_input = kind != "compensated"
    tail = [data.robust_gains] if data.robust.any else []
    tail += [vehicle.vector()] if vehicle is not None else []
    params = [data.gains, data.controller_params.vector(), data.plant_params.vector(), *tail]
    fn = _loop_with_jacobian(data.problem, data.laws, data.cascade, data.robust, kind, jet_input)
    if jet_input:
        out = fn(s, data.jet(t), *params)
    else:
        rp = data.reference.family_vector()
        if rp is None:
            return None
        out = fn(t, s, rp, *params)
    return np.asarray(out[0]).reshape(-1), np.asarray(out[1])


@functools.cache
def _wrench_jacobian(problem: str, laws: tuple, cascade: bool, robust) -> ca.Function:
    """(s, jet, gains, controller_params, plant_params[, robust_gains]) -> (w, dw/ds):
    the controller's rotor wrench w = (U, tau) at the loop's state s = (z, xi)."""
    outputs = run_outputs_function(problem, laws, cascade, robust, "ideal")
    nxi = robust_state_size(problem, robust)
    s = ca.SX.sym("s", INTERNAL_SIZE + nxi)
    jet = ca.SX.sym("jet", outputs.size1_in(1))
    gv, pc, pp = (ca.SX.sym(n, outputs.size1_in(i)) for i, n in ((2, "g"), (3, "pc"), (4, "pp")))
    rv = [ca.SX.sym("rv", outputs.size1_in(6))] if robust.any else []
    x = plant_functions(problem)["x_of_z"](s[:INTERNAL_SIZE], pp)
    extra = [s[INTERNAL_SIZE:], *rv] if robust.any else []
    w = outputs.call([x, jet, gv, pc, pp, *extra])[0][0:4]
    return ca.Function(
        f"wrench_jacobian_{problem}", [s, jet, gv, pc, pp, *rv], [w, ca.jacobian(w, s)]
    )


def wrench_jacobian(data: ClosedLoopData, t: float, s: np.ndarray) -> np.ndarray:
    """dw/ds (4 x (20 + xi)) of the controller's wrench at (t, z, xi), CasADi."""
    fn = _wrench_jacobian(data.problem, data.laws, data.cascade, data.robust)
    tail = [data.robust_gains] if data.robust.any else []
    pv = (data.controller_params.vector(), data.plant_params.vector())
    return np.asarray(fn(s, data.jet(t), data.gains, *pv, *tail)[1])


def ideal_jacobian(data: ClosedLoopData, t: float, s_ideal: np.ndarray) -> np.ndarray:
    """A of the ideal loop (no vehicle) at (t, z, xi), CasADi."""
    return casadi_loop(data, None, t, s_ideal)[1]


# ---------------------------------------------------------------------------
# The motors in the quotient


def motor_frame(frame: QuotientFrame, A: np.ndarray, vehicle: Vehicle) -> QuotientFrame:
    """The quotient frame of the loop with lagged motors (see the module docstring),
    from the frame of (z, xi) and the full A at the equilibrium: the UAV's yaw rate
    leaves the neutral directions for the quotient, which gains it and the four
    motors' deviations from their commands."""
    ns = A.shape[0] - ROTORS
    J_fs, J_ff = A[ns:, :ns], A[ns:, ns:]
    keep = [i for i, k in enumerate(frame.neutral_labels) if k != YAW_RATE]
    E = frame.E[:, keep]
    E = np.vstack([E, -np.linalg.solve(J_ff, J_fs @ E)])  # the motors slaved: f' = 0 along
    yaw_rate = np.zeros((1, ns + ROTORS))
    yaw_rate[0, INTERNAL_SLICES["Omega"][1] - 1] = 1.0  # e3^T Omega (body frame)
    eta = -vehicle.time_constant_s * (mixer_matrix(vehicle) @ A[ns:])  # A (df - dc)
    P = np.vstack([np.hstack([frame.P, np.zeros((frame.P.shape[0], ROTORS))]), yaw_rate, eta])
    return dataclasses.replace(
        frame,
        L=P,
        P=P,
        Q=np.linalg.pinv(P),
        E=E,
        controller_state=(*frame.controller_state, YAW_RATE, *MOTOR_LABELS),
        neutral_labels=tuple(frame.neutral_labels[i] for i in keep),
    )


def reduced(A: np.ndarray, frame: QuotientFrame, vehicle: Vehicle | None) -> np.ndarray:
    """A_q of A in ``frame`` (with the motor coordinates for a lagged vehicle)."""
    if vehicle is not None and vehicle.has_lag:
        frame = motor_frame(frame, A, vehicle)
    return frame.P @ A @ frame.Q


# ---------------------------------------------------------------------------
# The allocation at a point


@dataclass
class AllocationState:
    """What the allocation does with the controller's wrench at an equilibrium."""

    wrench: np.ndarray  # (U, tau) given to the allocation
    exact_thrusts: np.ndarray  # A^-1 w, the thrusts that make w exactly
    commands: np.ndarray  # the allocation's clipped commands
    gave_way: bool  # the allocation had to give way (its ``saturated`` flag)
    joint_torque: np.ndarray  # the commanded joint torque (problem 1, else empty)
    joint_clipped: list[int]  # the joint axes at their limit
    kinks: list[str]  # the wrench axes with a kink of the allocation at the point
    weight_share: np.ndarray  # a quarter of the weight of the UAV and the rod, per rotor

    @property
    def piece(self) -> str:
        if self.kinks:
            return "corner"
        return "limited" if self.gave_way or self.joint_clipped else "interior"

    def describe(self, vehicle: Vehicle) -> dict[str, Any]:
        lo, hi = vehicle.thrust_min_N, vehicle.thrust_max_N
        exact = self.exact_thrusts
        text = {
            "interior": "every rotor inside [thrust_min, thrust_max] and the joint inside its "
            "limit: the allocation is A^-1 there and the linearization exact",
            "limited": "a limit is active: the linearization is that of the active piece (a "
            "clipped rotor or joint axis contributes nothing; the scaled roll/pitch or yaw "
            "piece where the allocation gives way)",
            "corner": "the wrench sits on a kink of the allocation or the joint clip: the "
            "two sides' derivatives differ; Drake and CasADi take the piece whose "
            "condition holds at the point, so the verdict holds for that side only",
        }[self.piece]
        return {
            "piece": self.piece,
            "linearization": text,
            "wrench": self.wrench.tolist(),
            "exact_thrusts_N": self.exact_thrusts.tolist(),
            "rotor_commands_N": self.commands.tolist(),
            "thrust_band_N": [lo, hi],
            "rotor_margin_N": float(np.min(np.minimum(exact - lo, hi - exact))),
            "gave_way": self.gave_way,
            "weight_share_N": float(self.weight_share[0]),
            "joint_torque_Nm": self.joint_torque.tolist(),
            "joint_axes_at_limit": self.joint_clipped,
            "kinks": self.kinks,
        }


def _allocate(problem: str, u: np.ndarray, w: np.ndarray, vp: np.ndarray) -> np.ndarray:
    """Rotor commands and the clipped joint torque for the controller's u and the
    rotor wrench w given to the allocation (``allocate_led``)."""
    out = vehicle_functions(problem)["allocate_led"](u, w, vp)
    return np.concatenate([np.asarray(out[0]).reshape(-1), np.asarray(out[1]).reshape(-1)])


def allocation_state(
    data: ClosedLoopData, vehicle: Vehicle, t: float, z: np.ndarray, xi: np.ndarray, f
) -> AllocationState:
    """The allocation at (t, z, xi) with the rotors' thrusts f (lagged; else None)."""
    kind = vehicle_kind(vehicle)
    problem, vp = data.problem, vehicle.vector()
    pp, pc = data.plant_params.vector(), data.controller_params.vector()
    x = np.asarray(plant_functions(problem)["x_of_z"](z, pp)).reshape(-1)
    fn = run_outputs_function(problem, data.laws, data.cascade, data.robust, kind)
    args = [x, data.jet(t), data.gains, pc, pp]
    args += [xi, data.robust_gains] if data.robust.any else []
    args += [f] if motor_state_size(kind) else []
    args += [vp]
    if kind == "compensated":
        args.append(data.reference.jet_rate_vector(problem, t))
    out = fn(*args)
    names = fn.name_out()
    u = np.asarray(out[names.index("u")]).reshape(-1)
    commands = np.asarray(out[names.index("rotor_command")]).reshape(-1)
    gave_way = bool(float(out[names.index("saturated")]) > 0.5)
    w = u[0:4]
    if kind == "compensated":  # the lead w + T w' (w' = 0 at an equilibrium)
        comp = compensation_function(problem, data.laws, data.cascade, data.robust)
        cargs = [x, data.jet(t), data.reference.jet_rate_vector(problem, t), data.gains, pc]
        cargs += [xi, data.robust_gains] if data.robust.any else []
        w = np.asarray(comp(*cargs, f, vp)).reshape(-1)
    exact = np.asarray(thrusts_of_wrench(ca.DM(w), ca.DM(vp))).reshape(-1)
    joint = u[4:7]
    limit = vehicle.joint_torque_max_Nm
    clipped = [i for i in range(joint.size) if abs(joint[i]) >= limit]
    # kinks: one-sided differences of the allocation along each wrench axis and joint axis
    scale = max(1.0, float(np.abs(w).max()), float(np.abs(joint).max()) if joint.size else 0.0)
    h = CORNER_TOLERANCE * scale
    base = _allocate(problem, u, w, vp)
    kinks = []
    axes = ["U", "tau_x", "tau_y", "tau_z"] + [f"tau_m_{c}" for c in "xyz"[: joint.size]]
    for k, name in enumerate(axes):
        du, dw = np.zeros_like(u), np.zeros_like(w)
        if k < 4:
            dw[k] = h
        else:
            du[k] = h
        plus = _allocate(problem, u + du, w + dw, vp) - base
        minus = base - _allocate(problem, u - du, w - dw, vp)
        if np.abs(plus - minus).max() > 1e-3 * h:  # the slopes differ by more than round-off
            kinks.append(name)
    c = data.plant_params
    return AllocationState(
        wrench=w,
        exact_thrusts=exact,
        commands=commands,
        gave_way=gave_way,
        joint_torque=joint,
        joint_clipped=clipped,
        kinks=kinks,
        weight_share=hover_thrusts(c.m, c.M, c.g),
    )


# ---------------------------------------------------------------------------
# Equilibria with the vehicle


def settle_motors(loop: AutoDiffLoop, t: float, s: np.ndarray, tol: float = 1e-12) -> np.ndarray:
    """The motors' thrusts f with f' = 0 at the plant and controller state s (Newton
    on the last four rates: f = c(s, f), c depends on f only through the lead)."""
    f = np.full(ROTORS, 0.0)
    seed = np.vstack([np.zeros((s.size, ROTORS)), np.eye(ROTORS)])
    for _ in range(20):
        sdot, AS = loop(t, np.concatenate([s, f]), seed)
        rate = sdot[s.size :]
        if np.abs(rate).max() < tol:
            break
        f = f - np.linalg.solve(AS[s.size :], rate)
    return f


@dataclass
class VehicleEquilibrium:
    equilibrium: Equilibrium | None  # None: the vehicle's loop has none near the ideal one
    ideal: Equilibrium  # the ideal loop's
    allocation: AllocationState  # at the ideal equilibrium
    moved: bool  # Newton moved the point (a limit active there)
    reason: str = ""  # why there is none


def vehicle_equilibrium(
    data: ClosedLoopData,
    vehicle: Vehicle,
    loop: AutoDiffLoop,
    ideal: Equilibrium,
    t: float = 0.0,
    tol: float = 1e-11,
) -> VehicleEquilibrium:
    """The vehicle loop's equilibrium at (or near) the ideal equilibrium ``ideal``;
    ``loop`` the AutoDiffXd Diagram with the vehicle."""
    kind = vehicle_kind(vehicle)
    s = ideal.state
    f = settle_motors(loop, t, s) if motor_state_size(kind) else np.zeros(0)
    alloc = allocation_state(data, vehicle, t, ideal.z, ideal.xi, f if f.size else None)
    residual = float(np.abs(loop.value(t, np.concatenate([s, f]))).max())
    if residual < tol:
        eq = dataclasses.replace(ideal, motors=f, residual=residual)
        return VehicleEquilibrium(eq, ideal, alloc, moved=False)
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging Newton: none here
            y, z, rest, its = newton_equilibrium(
                data.problem,
                loop,
                ideal.y,
                data.plant_params,
                t=t,
                tol=tol,
                xi0=np.concatenate([ideal.xi, f]),
            )
    except (RuntimeError, np.linalg.LinAlgError, StateError) as err:  # diverged: none here
        lo, hi = vehicle.thrust_min_N, vehicle.thrust_max_N
        why = (
            f"no equilibrium of the vehicle's loop here: at the ideal equilibrium the "
            f"controller commands (U, tau) = {np.round(alloc.wrench, 4).tolist()}, which needs "
            f"rotor thrusts {np.round(alloc.exact_thrusts, 4).tolist()} N against "
            f"[{lo:g}, {hi:g}] N"
        )
        if alloc.joint_clipped:
            why += f" and a joint torque {np.round(alloc.joint_torque, 4).tolist()} N m beyond "
            why += f"+-{vehicle.joint_torque_max_Nm:g}"
        why += f"; the vehicle's loop there has |s'| = {residual:.3g}, and Newton from it: {err}"
        return VehicleEquilibrium(None, ideal, alloc, moved=False, reason=why)
    nxi = ideal.xi.size
    state = np.concatenate([z, rest])
    eq = Equilibrium(
        branch=ideal.branch,
        y=y,
        z=z,
        residual=float(np.abs(loop.value(t, state)).max()),
        flatness_residual=ideal.flatness_residual,
        shift=ideal.shift + float(np.linalg.norm(y - ideal.y)),
        newton_iterations=ideal.newton_iterations + its,
        xi=rest[:nxi],
        motors=rest[nxi:],
    )
    moved_alloc = allocation_state(data, vehicle, t, z, rest[:nxi], rest[nxi:] if f.size else None)
    return VehicleEquilibrium(eq, ideal, moved_alloc, moved=True)


# ---------------------------------------------------------------------------
# The lag's effect on the poles


def quotient_poles(
    data: ClosedLoopData, vehicle: Vehicle | None, frame: QuotientFrame, t: float, s: np.ndarray
) -> np.ndarray | None:
    """The quotient poles of the CasADi loop with ``vehicle`` at (t, s) (``frame``:
    the frame of (z, xi))."""
    out = casadi_loop(data, vehicle, t, s)
    if out is None:
        return None
    return np.linalg.eigvals(reduced(out[1], frame, vehicle))


def critical_time_constant(
    data: ClosedLoopData,
    vehicle: Vehicle,
    frame: QuotientFrame,
    t: float,
    s: np.ndarray,
    span: tuple[float, float] = TIME_CONSTANT_RANGE,
    points: int = 61,
) -> dict[str, Any]:
    """The smallest motor time constant in ``span`` at which a quotient pole of the
    equilibrium s (its motors at the commands, which do not depend on T) reaches
    the imaginary axis, by a logarithmic scan and bisection (relative 1e-9) on the
    CasADi loop's reduced A; the equilibrium's allocation must be interior."""

    def max_re(T: float) -> float:
        poles = quotient_poles(data, with_time_constant(vehicle, T), frame, t, s)
        return float(poles.real.max())

    if casadi_loop(data, vehicle, t, s) is None:
        return {"critical_time_constant_s": None, "note": "needs the paper's reference family"}
    grid = np.geomspace(*span, points)
    previous = None
    for T in grid:
        if max_re(T) > report.STABILITY_MARGIN:
            if previous is None:
                return {
                    "critical_time_constant_s": None,
                    "note": f"unstable already at the smallest time constant {span[0]:g} s",
                }
            lo, hi = previous, float(T)
            while hi - lo > 1e-9 * hi:
                mid = math.sqrt(lo * hi)
                lo, hi = (mid, hi) if max_re(mid) <= report.STABILITY_MARGIN else (lo, mid)
            poles = quotient_poles(data, with_time_constant(vehicle, hi), frame, t, s)
            crossing = poles[np.argmax(poles.real)]
            return {
                "critical_time_constant_s": hi,
                "crossing_pole": [float(crossing.real), float(abs(crossing.imag))],
                "method": "logarithmic scan of T over "
                f"[{span[0]:g}, {span[1]:g}] s ({points} points), bisection to 1e-9 "
                "relative, on the CasADi loop's reduced A at this equilibrium",
            }
        previous = float(T)
    return {
        "critical_time_constant_s": None,
        "note": f"stable for every time constant in [{span[0]:g}, {span[1]:g}] s",
    }


def ideal_state(eq: Equilibrium) -> np.ndarray:
    """(z, xi) of an equilibrium, without the motors."""
    return np.concatenate([eq.z, eq.xi])


def lag_entry(
    data: ClosedLoopData,
    vehicle: Vehicle,
    frame: QuotientFrame,
    veq: VehicleEquilibrium,
    poles: np.ndarray,
    t: float,
    critical: bool,
) -> dict[str, Any]:
    """The ``vehicle`` block of an equilibrium's entry: where the motors sit, the
    allocation's piece, the ideal loop's poles at the same point and the lag's
    prediction (ideal plus -1/T three times, exact for the compensated lag)."""
    eq = veq.equilibrium
    kind = vehicle_kind(vehicle)
    T = vehicle.time_constant_s
    red = reduce(ideal_jacobian(data, t, ideal_state(eq)), frame)
    ideal = np.linalg.eigvals(red.A_q)
    yaw = [r["eigenvalue"] for r in red.removed() if r["direction"] == YAW_RATE]
    lagged = motor_state_size(kind) > 0
    predicted = np.concatenate([ideal, yaw, np.full(ROTORS, -1.0 / T)]) if lagged else ideal
    slow = np.concatenate([ideal, yaw])
    out: dict[str, Any] = {
        "kind": kind,
        "time_constant_s": T,
        "rotor_thrusts_N": eq.motors.tolist() if lagged else veq.allocation.commands.tolist(),
        "allocation": veq.allocation.describe(vehicle),
        "equilibrium_moved": veq.moved,
        "ideal_poles": report.complex_pairs(ideal),
        "ideal_yaw_rate_eigenvalue": yaw[0] if lagged else None,
        "ideal_max_real_part": float(ideal.real.max()),
        "prediction": {
            "statement": (
                "the ideal loop's quotient poles, its yaw-rate eigenvalue -k_psi and -1/T "
                "four times (the motors; exact for the compensated lag: e = f - A^-1 w "
                "obeys e' = -e/T)"
                if lagged
                else "the ideal loop's quotient poles (no lag: the plant receives A c = w)"
            ),
            "max_difference": report.match(poles, predicted),
            "slow_pole_shift": report.match(poles[np.abs(poles) < 0.5 / T], slow)
            if lagged and np.sum(np.abs(poles) < 0.5 / T) == slow.size
            else None,
        },
    }
    # T moves the equilibrium only through a lead the controller mispredicts (mismatch)
    fixed = kind == "lagged" or data.nominal
    if critical and lagged and veq.allocation.piece == "interior" and not veq.moved and fixed:
        out["critical"] = critical_time_constant(data, vehicle, frame, t, eq.state)
    return out
