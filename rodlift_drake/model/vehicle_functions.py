"""The closed loop with the real vehicle cut in two, controller and plant, as the
FMUs compile it: compositions of ``rodlift_drake.model.functions`` and
``rodlift_drake.model.vehicle`` (nothing retyped), evaluated on CasADi SX.

- ``vehicle_feedback_function``: the controller (20), (37), (66) as
  ``feedback_function`` evaluates it on an external jet, followed by the allocation
  (``vehicle.allocate``: the controller's wrench, or with the lag compensation
  ``compensation_function``'s led wrench w + T w') and the clipped joint torque
  (``vehicle.clip_joint_torque``). Its outputs are what the controller sends: the
  four rotor commands and (problem 1) the joint torque within its limit.
- ``vehicle_plant_function``: the plant (9b)-(11) on the internal state z (20) with
  the four motor states appended (``vehicle.motor_rates``, lagged kinds only), driven
  by ``vehicle.plant_input`` of the rotors' actual thrusts and the joint torque
  clipped again (idempotent for a command within the limit, and the plant's own
  limit for any other).

This is exactly the loop ``closed_loop_function(..., vehicle=kind)`` integrates, cut
at the rotor commands (and, for the lag compensation, at the measured rotor
thrusts): the same graphs, in the same order. The clipping is piecewise smooth; the
derivatives of these functions (CasADi's forward and reverse modes) are those of the
active piece, and at a corner (a value exactly at a limit) of the piece of the
``if_else``/``fmin``/``fmax`` branch taken there.
"""

from __future__ import annotations

import functools

import casadi as ca

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model import embedding
from rodlift_drake.model.functions import (
    OPTIONS,
    compensation_function,
    feedback_function,
    jet_rate_split,
    plant_functions,
    reference_jet_function,
)
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import OFF, RobustSpec
from rodlift_drake.model.vehicle import (
    ROTORS,
    VEHICLE_KINDS,
    VEHICLE_SIZE,
    VehicleSymbols,
    actuate,
    clip_joint_torque,
    motor_rates,
    motor_state_size,
    plant_input,
)
from rodlift_drake.params import PARAM_SIZE

Laws = tuple[tuple[str, str], ...]

#: The outputs the vehicle adds to the controller's, in order.
VEHICLE_OUTPUTS = ("rotor_command", "tau_m", "saturated")


def _check_kind(kind: str) -> None:
    if kind not in VEHICLE_KINDS or kind == "ideal":
        raise InvalidInput(
            f"vehicle kind must be one of {[k for k in VEHICLE_KINDS if k != 'ideal']}, "
            f"got {kind!r}"
        )


def feedback_jet_order(problem: str, kind: str) -> int:
    """The order of the jet the vehicle's controller takes: the problem's, or one more
    with the lag compensation (whose lead needs the reference's rate)."""
    return problem_of(problem).jet_order + (1 if kind == "compensated" else 0)


@functools.cache
def vehicle_feedback_function(
    problem: str,
    laws: Laws,
    cascade: bool = True,
    robust: RobustSpec = OFF,
    kind: str = "clipped",
) -> ca.Function:
    """The controller with the vehicle's allocation:
    (x, jet, gains, params[, xi, robust_gains], vehicle[, rotor_thrust]) ->
    (``feedback_function``'s outputs ..., rotor_command (4), tau_m (3 clipped;
    problem 1, else empty), saturated (1 where the allocation gave way)).

    ``jet`` is ``feedback_function``'s external jet, with ``compensated`` one order
    higher (``reference_jet_function(problem, order + 1)``'s layout: the jet and its
    rate, ``jet_rate_split``), and the inputs end with the rotors' measured thrusts,
    which the lead's prediction of w' needs (``compensation_function``)."""
    _check_kind(kind)
    prob = problem_of(problem)
    fb = feedback_function(problem, laws, cascade, jet_input=True, robust=robust)
    x = ca.SX.sym("x", fb.size1_in(0))
    order = feedback_jet_order(problem, kind)
    jet_in = ca.SX.sym("jet", reference_jet_function(problem, order).size1_out(0))
    if kind == "compensated":
        jet, jet_rate = jet_rate_split(problem, jet_in)
    else:
        jet, jet_rate = jet_in, None
    rest = [ca.SX.sym(fb.name_in(i), fb.sparsity_in(i)) for i in range(2, fb.n_in())]
    vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
    f = [ca.SX.sym("rotor_thrust", ROTORS)] if kind == "compensated" else []
    outs = fb.call([x, jet, *rest])
    u = outs[0]
    allocated = None
    if kind == "compensated":
        comp = compensation_function(problem, laws, cascade, robust)
        gv, pc, *extra = rest
        allocated = comp(x, jet, jet_rate, gv, pc, *extra, f[0], vp)
    # the controller's side of actuate: the commands and the clipped joint torque
    _, commands, _, gave_way, _ = actuate(u, None, vp, "clipped", prob.has_joint_torque, allocated)
    tau_m = clip_joint_torque(u[4:7], vp) if prob.has_joint_torque else ca.SX(0, 1)
    return ca.Function(
        f"{fb.name()}_{kind}",
        [x, jet_in, *rest, vp, *f],
        [*outs, commands, tau_m, gave_way],
        [*fb.name_in(), "vehicle", *(["rotor_thrust"] if f else [])],
        [*fb.name_out(), *VEHICLE_OUTPUTS],
        OPTIONS,
    )


@functools.cache
def vehicle_plant_function(problem: str, kind: str = "clipped") -> ca.Function:
    """The plant behind the rotors: (s, command, params, vehicle) -> (x, T,
    rotor_thrust, sdot) with s = (z, the motors' thrusts (lagged kinds)), command =
    (the four rotor commands, problem 1 the joint torque), x = x(z) (the outputs'
    state, quaternions normalised), T (6a) of the input the plant receives, the
    rotors' actual thrusts (the motor states, or the commands within their limits
    without lag) and s' (the motors' rate ``motor_rates``)."""
    _check_kind(kind)
    prob = problem_of(problem)
    joint = prob.has_joint_torque
    nm = motor_state_size(kind)
    s = ca.SX.sym("s", embedding.INTERNAL_SIZE + nm)
    command = ca.SX.sym("command", ROTORS + (3 if joint else 0))
    pv = ca.SX.sym("params", PARAM_SIZE)
    vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
    z = s[: embedding.INTERNAL_SIZE]
    c = VehicleSymbols(vp)  # the rotors' own limits:
    commands = ca.fmin(ca.fmax(command[0:ROTORS], c.thrust_min_N), c.thrust_max_N)
    thrusts = s[embedding.INTERNAL_SIZE :] if nm else commands
    rates = motor_rates(thrusts, commands, vp) if nm else ca.SX(0, 1)
    tau_m = clip_joint_torque(command[ROTORS:], vp) if joint else None
    u = plant_input(thrusts, tau_m, vp)
    fns = plant_functions(problem)
    x = fns["x_of_z"](z, pv)
    return ca.Function(
        f"vehicle_plant_{problem}_{kind}",
        [s, command, pv, vp],
        [x, fns["T"](x, u, pv), thrusts, ca.vertcat(fns["zdot"](z, u, pv), rates)],
        ["s", "command", "params", "vehicle"],
        ["x", "T", "rotor_thrust", "sdot"],
        OPTIONS,
    )
