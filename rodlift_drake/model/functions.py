"""Compiled (CasADi ``Function``) forms of the symbolic model, built once and cached.

Every consumer (numeric facade, Drake systems, analysis, FMU code generation)
takes its functions from here, so each formula is written once, in the
symbolic modules, and evaluated everywhere from the same graph.

Signatures (``pv`` the 9 constants, ``gv`` the gains, ``jet`` the reference jet
of the problem: problem 1 (p*, ..., p*^(4), r*, ..., r*^(4)), 30 numbers;
problem 2 (p*, ..., p*^(6)), 21 numbers):
  X(x, u, pv), T(x, u, pv), zdot(z, u, pv), x_of_z(z, pv)      plant (6a), (9b)
  f(x, pv) -> y, h(y, pv) -> x, ubar(x, v, pv, gv) -> u, Y(y, v, pv)
  flatness_<s1><s2>(jet, pv) -> (y*, v*)
  controller(y, jet, gv, pv) -> (v, V, W, W_stated, n_d, r_d)
  reference_jet(t, rp) -> jet                                  paper family
"""

from __future__ import annotations

import functools
from types import ModuleType

import casadi as ca

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model import embedding, manipulator, plant, recovery, references, slung
from rodlift_drake.model.calculus import Jet
from rodlift_drake.model.gains import GAIN_FIELDS, GAIN_SIZE, LAWS, paper_laws
from rodlift_drake.model.native import NumericFunction, compiled
from rodlift_drake.model.problems import MANIPULATOR, SLUNG, Problem, problem_of
from rodlift_drake.model.robust import (
    OFF,
    ROBUST_SIZE,
    RobustSpec,
    current_constants,
    robust_tag,
)
from rodlift_drake.model.robust import state_size as robust_state_size
from rodlift_drake.model.vehicle import (
    ROTORS,
    VEHICLE_SIZE,
    actuate,
    allocate,
    clip_joint_torque,
    lead,
    motor_rates,
    motor_state_size,
    plant_input,
    thrust_range_over_yaw,
)
from rodlift_drake.params import PARAM_SIZE

OPTIONS = {"cse": True}


@functools.lru_cache(maxsize=128)
def mapped(fn: ca.Function, n: int) -> ca.Function:
    """``fn`` evaluated on n columns at once (``Function.map``), built once per n."""
    return fn.map(n)


@functools.lru_cache(maxsize=128)
def mapped_numeric(fn: ca.Function, n: int) -> NumericFunction:
    """``mapped(fn, n)`` with buffered numeric evaluation (no DM conversions)."""
    return NumericFunction(mapped(fn, n), native=False)


#: The symbolic module that implements each problem (its transforms, flatness maps,
#: laws and feasibility margins).
SYMBOLIC: dict[str, ModuleType] = {MANIPULATOR.name: manipulator, SLUNG.name: slung}


def symbolic(problem: str | Problem) -> ModuleType:
    """The symbolic module of ``problem``."""
    return SYMBOLIC[problem_of(problem).name]


def stacked(jets: list[Jet]) -> ca.SX:
    return ca.vertcat(*(j.sym for j in jets))


def check_laws(problem: str, laws: dict[str, str] | None) -> tuple[tuple[str, str], ...]:
    """Complete and validate a law choice; returns a hashable form."""
    chosen = {**paper_laws(problem), **(laws or {})}
    rescue = recovery.choice(chosen.pop(recovery.KEY, False))
    unknown = sorted(set(chosen) - {"uav_attitude", "rod_axis"})
    if unknown:
        raise InvalidInput(f"laws: unknown loop(s) {unknown}; loops are uav_attitude, rod_axis")
    for loop, law in chosen.items():
        if law not in LAWS:
            raise InvalidInput(f"laws.{loop} must be one of {list(LAWS)}, got {law!r}")
    # the recovery law only when on, so that the paper's choice keeps its form
    return tuple(sorted(chosen.items())) + (((recovery.KEY, recovery.ON),) if rescue else ())


@functools.cache
def plant_functions(system: str) -> dict[str, ca.Function]:
    """X(x,u,p) (9b), T(x,u,p) (6a), and the internal z'(z,u,p), x(z,p)."""
    prob = problem_of(system)
    x = ca.SX.sym("x", plant.STATE_SIZE)
    u = ca.SX.sym("u", prob.input_size)
    z = ca.SX.sym("z", embedding.INTERNAL_SIZE)
    pv = ca.SX.sym("params", PARAM_SIZE)
    return {
        "X": ca.Function(
            "X", [x, u, pv], [plant.vector_field(x, u, pv)], ["x", "u", "params"], ["xdot"], OPTIONS
        ),
        "T": ca.Function(
            "T", [x, u, pv], [plant.tension(x, u, pv)], ["x", "u", "params"], ["T"], OPTIONS
        ),
        "zdot": ca.Function(
            "zdot",
            [z, u, pv],
            [embedding.internal_derivative(z, u, pv)],
            ["z", "u", "params"],
            ["zdot"],
            OPTIONS,
        ),
        "x_of_z": ca.Function(
            "x_of_z", [z, pv], [embedding.internal_to_state(z, pv)], ["z", "params"], ["x"], OPTIONS
        ),
    }


def _input_transform(prob: Problem, x: ca.SX, v: ca.SX, pv: ca.SX, gv: ca.SX) -> ca.SX:
    """u = ubar_x(v) (28), (48) with the gains it takes (the rod's spin damping acts
    through the joint torque, when there is one)."""
    idx = {name: i for i, name in enumerate(GAIN_FIELDS)}
    k_psi = gv[idx["yaw.k_psi"]]
    if prob.has_joint_torque:
        return symbolic(prob).input_transform(x, v, pv, k_psi, gv[idx["spin.k_spin"]])
    return symbolic(prob).input_transform(x, v, pv, k_psi)


@functools.cache
def transform_functions(problem: str) -> dict[str, ca.Function]:
    """f, h, ubar, Y and, for problem 2, r^T n, for ``problem``."""
    prob = problem_of(problem)
    mod = symbolic(prob)
    x = ca.SX.sym("x", plant.STATE_SIZE)
    y = ca.SX.sym("y", 18)
    v = ca.SX.sym("v", prob.input_size)
    pv = ca.SX.sym("params", PARAM_SIZE)
    gv = ca.SX.sym("gains", GAIN_SIZE)
    out = {
        "f": ca.Function(
            "f", [x, pv], [mod.state_transform(x, pv)], ["x", "params"], ["y"], OPTIONS
        ),
        "h": ca.Function(
            "h", [y, pv], [mod.inverse_transform(y, pv)], ["y", "params"], ["x"], OPTIONS
        ),
        "ubar": ca.Function(
            "ubar",
            [x, v, pv, gv],
            [_input_transform(prob, x, v, pv, gv)],
            ["x", "v", "params", "gains"],
            ["u"],
            OPTIONS,
        ),
        "Y": ca.Function(
            "Y",
            [y, v, pv],
            [mod.transformed_field(y, v, pv)],
            ["y", "v", "params"],
            ["ydot"],
            OPTIONS,
        ),
    }
    if prob.alignment_domain:
        out["alignment"] = ca.Function(
            "alignment", [x], [symbolic(prob).alignment(x)], ["x"], ["rTn"]
        )
    return out


@functools.cache
def flatness_function(
    problem: str, s1: int = 1, s2: int = 1, order: int | None = None
) -> ca.Function:
    """(jet, pv) -> (y*_{s1,s2}, v*); ``order`` the jet order (default: the problem's)."""
    prob = problem_of(problem)
    if s1 not in (1, -1) or s2 not in (1, -1):
        raise InvalidInput(f"sign pair must be +-1, got ({s1}, {s2})")
    jets = prob.jets(order)
    pv = ca.SX.sym("params", PARAM_SIZE)
    ys, vs = symbolic(prob).flatness(*jets, pv, s1, s2)
    return ca.Function(
        f"flatness_{problem}",
        [stacked(jets), pv],
        [ys, vs],
        ["jet", "params"],
        ["y_star", "v_star"],
        OPTIONS,
    )


CONTROLLER_OUTPUTS = ("v", "V", "W", "W_stated", "n_d", "r_d")


def _robust_symbols(problem: str, robust: RobustSpec) -> tuple[list[ca.SX], list[str]]:
    if not robust.any:
        return [], []
    xi = ca.SX.sym("xi", robust_state_size(problem, robust))
    return [xi, ca.SX.sym("robust_gains", ROBUST_SIZE)], ["xi", "robust_gains"]


@functools.cache
def controller_expressions(
    problem: str, laws: tuple[tuple[str, str], ...], cascade: bool = True, robust: RobustSpec = OFF
) -> tuple[list[ca.SX], dict[str, ca.SX]]:
    """Symbolic inputs [y, jet, gv, pv] (and [xi, rv] with ``robust``) and outputs of
    v_cl (Assumptions 12, 20)."""
    prob = problem_of(problem)
    jets = prob.jets()
    y = ca.SX.sym("y", 18)
    pv = ca.SX.sym("params", PARAM_SIZE)
    gv = ca.SX.sym("gains", GAIN_SIZE)
    extra, _ = _robust_symbols(problem, robust)
    xi, rv = (extra + [None, None])[:2]
    out = symbolic(prob).controller(y, *jets, gv, pv, dict(laws), cascade, robust, xi, rv)
    return [y, stacked(jets), gv, pv, *extra], out


@functools.cache
def controller_function(
    problem: str,
    laws: tuple[tuple[str, str], ...],
    cascade: bool = True,
    outputs: tuple[str, ...] = CONTROLLER_OUTPUTS,
    robust: RobustSpec = OFF,
) -> ca.Function:
    """(y, jet, gv, pv[, xi, rv]) -> the chosen ``outputs`` of ``CONTROLLER_OUTPUTS``:
    v, V, W (dV/dt along Y), W_stated, n_d, r_d; with ``robust`` also xi_dot (the
    controller state's rate) and params_used (the constants it uses now); problem 2 also
    offers U3d, U3d_dot, U3d_ddot (U_3d^cl of (53) and its exact derivatives)."""
    inputs, out = controller_expressions(problem, laws, cascade, robust)
    _, names = _robust_symbols(problem, robust)
    return ca.Function(
        f"controller_{problem}{robust_tag(robust)}",
        inputs,
        [out[k] for k in outputs],
        ["y", "jet", "gains", "params", *names],
        list(outputs),
        OPTIONS,
    )


@functools.cache
def robust_constants_function(problem: str, robust: RobustSpec) -> ca.Function:
    """(xi, controller_params) -> the constants the controller uses now (m_hat)."""
    xi = ca.SX.sym("xi", robust_state_size(problem, robust))
    pc = ca.SX.sym("controller_params", PARAM_SIZE)
    return ca.Function(
        f"robust_constants_{problem}{robust_tag(robust)}",
        [xi, pc],
        [current_constants(problem, robust, xi, pc)],
        ["xi", "controller_params"],
        ["params_used"],
    )


@functools.cache
def feasibility_function(problem: str) -> ca.Function:
    """(jet, pv) -> margins: problem 1 (32b); problem 2 (62b), (62c) for s1 = +, -."""
    prob = problem_of(problem)
    jets = prob.jets()
    pv = ca.SX.sym("params", PARAM_SIZE)
    margins = symbolic(prob).feasibility_margins(*jets, pv)
    return ca.Function(
        f"feasibility_{problem}",
        [stacked(jets), pv],
        [margins],
        ["jet", "params"],
        ["margins"],
        OPTIONS,
    )


@functools.cache
def feasibility_of_time_function(problem: str) -> ca.Function:
    """(t, reference, params) -> the margins of ``feasibility_function`` on the paper's
    reference family at time t, compiled to native code (checked on fine grids)."""
    t = ca.SX.sym("t")
    rp = ca.SX.sym("reference", references.REFERENCE_SIZE)
    pv = ca.SX.sym("params", PARAM_SIZE)
    margins = feasibility_function(problem)(reference_jet_function(problem)(t, rp), pv)
    fn = ca.Function(
        f"feasibility_of_time_{problem}",
        [t, rp, pv],
        [margins],
        ["t", "reference", "params"],
        ["margins"],
        OPTIONS,
    )
    return compiled(fn, force=True)


@functools.cache
def reference_jet_function(problem: str, order: int | None = None) -> ca.Function:
    """(t, rp) -> jet of the paper's reference family, in the problem's jet layout."""
    prob = problem_of(problem)
    k = prob.jet_order if order is None else order
    fam = references.family_jet_function(k)
    t = ca.SX.sym("t")
    rp = ca.SX.sym("reference", references.REFERENCE_SIZE)
    p_jet, r_jet = fam(t, rp)
    jet = ca.vertcat(p_jet, r_jet) if prob.has_axis_reference else p_jet
    return ca.Function(f"reference_{problem}", [t, rp], [jet], ["t", "reference"], ["jet"], OPTIONS)


@functools.cache
def feedback_function(
    problem: str,
    laws: tuple[tuple[str, str], ...],
    cascade: bool = True,
    jet_input: bool = False,
    robust: RobustSpec = OFF,
) -> ca.Function:
    """The whole controller, measured state in, plant input out (20), (37), (66):
    u = ubar_x(v_cl(t, f([x]))), with its diagnostics.

    Inputs: (t, x, rp, gv, pv) with the paper's reference family of parameters
    ``rp``; or, with ``jet_input``, (x, jet, gv, pv) for an external reference.
    Outputs: u, V, W (dV/dt along Y), the tracked point's error y[0:3] - y*[0:3],
    and r^T n = (r e3)^T (R e3) (the domain of problem 2 is r^T n > 0).

    With ``robust`` parts (as the controller FMU evaluates them; an external jet
    only): the inputs gain (xi, robust_gains) and the outputs (xi_dot, params_used),
    the controller state's rate and the constants of the current estimate, which f,
    v_cl, ubar and y* use."""
    prob = problem_of(problem)
    if robust.any and not jet_input:
        raise InvalidInput("feedback_function: the robust controller takes an external jet")
    x = ca.SX.sym("x", plant.STATE_SIZE)
    pv = ca.SX.sym("params", PARAM_SIZE)
    gv = ca.SX.sym("gains", GAIN_SIZE)
    if jet_input:
        jet = ca.SX.sym("jet", prob.jet_size)
        head, names = [x, jet, gv, pv], ["x", "jet", "gains", "params"]
    else:
        t = ca.SX.sym("t")
        rp = ca.SX.sym("reference", references.REFERENCE_SIZE)
        jet = reference_jet_function(problem)(t, rp)
        head, names = [t, x, rp, gv, pv], ["t", "x", "reference", "gains", "params"]
    extra, extra_names = _robust_symbols(problem, robust)
    xi = extra[0] if extra else None
    ph = current_constants(problem, robust, xi, pv)
    fns = transform_functions(problem)
    y = fns["f"](x, ph)
    rows = ("v", "V", "W", "xi_dot") if robust.any else ("v", "V", "W")
    v, V, W, *xi_dot = controller_function(problem, laws, cascade, rows, robust)(
        y, jet, gv, pv, *extra
    )
    u = fns["ubar"](x, v, ph, gv)
    y_star = flatness_function(problem, 1, 1)(jet, ph)[0]
    tail, tail_names = ([*xi_dot, ph], ["xi_dot", "params_used"]) if robust.any else ([], [])
    return ca.Function(
        f"robust_feedback_{problem}{robust_tag(robust)}" if robust.any else f"feedback_{problem}",
        [*head, *extra],
        [u, V, W, y[0:3] - y_star[0:3], slung.alignment(x), *tail],
        [*names, *extra_names],
        ["u", "V", "W", "position_error", "rTn", *tail_names],
        OPTIONS,
    )


@functools.cache
def run_outputs_function(
    problem: str,
    laws: tuple[tuple[str, str], ...],
    cascade: bool = True,
    robust: RobustSpec = OFF,
    vehicle: str = "ideal",
) -> ca.Function:
    """What a run logs at each sample, from the plant state and the reference jet:
    (x, jet, gains, controller_params, plant_params[, xi, robust_gains]) -> u
    (20)/(37)/(66), y = f(x) and y* = y*_{+,+} (the controller's view, the constants
    it uses), (V, W, W_stated), the internal force T (6a) with the plant's
    constants, and the constants the controller uses (its estimate).

    With a ``vehicle`` (not ``ideal``) the inputs gain the motors' thrusts (lagged
    only) and the vehicle's numbers, the outputs the rotor commands, the rotors'
    thrusts, the allocation's give-way flag and the input the plant receives (the
    rotors' wrench and the clipped joint torque); T is then that of this input."""
    prob = problem_of(problem)
    x = ca.SX.sym("x", plant.STATE_SIZE)
    jet = ca.SX.sym("jet", prob.jet_size)
    gv = ca.SX.sym("gains", GAIN_SIZE)
    pc = ca.SX.sym("controller_params", PARAM_SIZE)
    pp = ca.SX.sym("plant_params", PARAM_SIZE)
    extra, extra_names = _robust_symbols(problem, robust)
    xi = extra[0] if extra else None
    ph = current_constants(problem, robust, xi, pc)
    fns = transform_functions(problem)
    y = fns["f"](x, ph)
    v, V, W, W_stated = controller_function(
        problem, laws, cascade, ("v", "V", "W", "W_stated"), robust
    )(y, jet, gv, pc, *extra)
    u = fns["ubar"](x, v, ph, gv)
    y_star = flatness_function(problem, 1, 1)(jet, ph)[0]
    u_plant, rotor_rows, rotor_names = u, [], []
    if vehicle != "ideal":
        lagged = motor_state_size(vehicle) > 0
        motors = [ca.SX.sym("motors", motor_state_size(vehicle))] if lagged else []
        vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
        allocated, rate_in = None, []
        if vehicle == "compensated":
            rate_in = [ca.SX.sym("jet_rate", prob.jet_size)]
            comp = compensation_function(problem, laws, cascade, robust)
            allocated = comp(x, jet, rate_in[0], gv, pc, *extra, motors[0], vp)
        u_plant, commands, thrusts, gave_way, _ = actuate(
            u, motors[0] if motors else None, vp, vehicle, prob.has_joint_torque, allocated
        )
        extra = [*extra, *motors, vp, *rate_in]
        extra_names = [
            *extra_names,
            *(["motors"] if motors else []),
            "vehicle",
            *(["jet_rate"] if rate_in else []),
        ]
        rotor_rows = [commands, thrusts, gave_way, u_plant]
        rotor_names = ["rotor_command", "rotor_thrust", "saturated", "u_applied"]
    T = plant_functions(problem)["T"](x, u_plant, pp)
    suffix = "" if vehicle == "ideal" else f"_{vehicle}"
    return ca.Function(
        f"run_outputs_{problem}{robust_tag(robust)}{suffix}",
        [x, jet, gv, pc, pp, *extra],
        [u, y, y_star, ca.vertcat(V, W, W_stated), T, ph, *rotor_rows],
        ["x", "jet", "gains", "controller_params", "plant_params", *extra_names],
        ["u", "y", "y_star", "lyapunov", "tension", "params_used", *rotor_names],
        OPTIONS,
    )


@functools.cache
def envelope_function(problem: str) -> ca.Function:
    """The quantities the run's guards bound, with the plant's constants:
    (x, jet, params) -> (|tracked point - its reference|, max(|v|, |V|),
    max(|omega without the rod's spin|, |Omega|), r^T n)."""
    prob = problem_of(problem)
    x = ca.SX.sym("x", plant.STATE_SIZE)
    jet = ca.SX.sym("jet", prob.jet_size)
    pv = ca.SX.sym("params", PARAM_SIZE)
    s = plant.StateParts.of(x)
    y = transform_functions(problem)["f"](x, pv)
    y_star = flatness_function(problem, 1, 1)(jet, pv)[0]
    speed = ca.fmax(ca.norm_2(s.v), ca.norm_2(s.V))
    rate = ca.fmax(ca.norm_2(s.omega[0:2]), ca.norm_2(s.Omega))
    return ca.Function(
        f"envelope_{problem}",
        [x, jet, pv],
        [ca.vertcat(ca.norm_2(y[0:3] - y_star[0:3]), speed, rate, slung.alignment(x))],
        ["x", "jet", "params"],
        ["envelope"],
        OPTIONS,
    )


@functools.cache
def vehicle_functions(problem: str) -> dict[str, ca.Function]:
    """The vehicle's blocks (``rodlift_drake.model.vehicle``) for ``problem``:
    ``allocate`` (u, vehicle) -> (rotor_command (4), tau_m (3, clipped; problem 1,
    else empty), saturated), ``allocate_led`` the same with the rotor wrench given
    apart (the lag compensation's), ``motors`` (rotor_thrust, rotor_command, vehicle) ->
    the thrusts' rates (lagged motors), ``plant_input`` (rotor_thrust, tau_m,
    vehicle) -> u of the plant."""
    prob = problem_of(problem)
    u = ca.SX.sym("u", prob.input_size)
    vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
    f = ca.SX.sym("rotor_thrust", ROTORS)
    c = ca.SX.sym("rotor_command", ROTORS)
    joint = prob.has_joint_torque
    tau_m = ca.SX.sym("tau_m", 3 if joint else 0)
    commands, gave_way = allocate(u[0:4], vp)
    clipped = clip_joint_torque(u[4:7], vp) if joint else ca.SX(0, 1)
    w = ca.SX.sym("allocated", ROTORS)
    led, led_gave_way = allocate(w, vp)
    return {
        "allocate": ca.Function(
            "allocate",
            [u, vp],
            [commands, clipped, gave_way],
            ["u", "vehicle"],
            ["rotor_command", "tau_m", "saturated"],
            OPTIONS,
        ),
        "allocate_led": ca.Function(
            "allocate_led",
            [u, w, vp],
            [led, clipped, led_gave_way],
            ["u", "allocated", "vehicle"],
            ["rotor_command", "tau_m", "saturated"],
            OPTIONS,
        ),
        "motors": ca.Function(
            "motors",
            [f, c, vp],
            [motor_rates(f, c, vp)],
            ["rotor_thrust", "rotor_command", "vehicle"],
            ["rotor_thrust_dot"],
            OPTIONS,
        ),
        "plant_input": ca.Function(
            "plant_input",
            [f, tau_m, vp],
            [plant_input(f, tau_m if joint else None, vp)],
            ["rotor_thrust", "tau_m", "vehicle"],
            ["u"],
            OPTIONS,
        ),
    }


def jet_rate_split(problem: str, jet_next: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(the jet to the problem's order, its time derivative) from a jet one order
    higher (``reference_jet_function(problem, order + 1)``'s layout)."""
    prob = problem_of(problem)
    n = 3 * (prob.jet_order + 2)
    blocks = [jet_next[i * n : (i + 1) * n] for i in range(2 if prob.has_axis_reference else 1)]
    return ca.vertcat(*(b[: n - 3] for b in blocks)), ca.vertcat(*(b[3:] for b in blocks))


@functools.cache
def compensation_function(
    problem: str, laws: tuple[tuple[str, str], ...], cascade: bool, robust: RobustSpec = OFF
) -> ca.Function:
    """The rotor wrench a lag-compensating controller gives the allocation:
    (x, jet, jet_rate, gains, params[, xi, robust_gains], rotor_thrust, vehicle) ->
    w + T w' + K (w - A f) (``rodlift_drake.model.vehicle.lead``), w the controller's
    (U, tau), f the rotors' measured thrusts, and
    w' its exact rate along the closed loop as the controller predicts it: the
    plant's field with the constants it uses now, driven by the rotors' thrusts
    (measured, as from the motors' speed telemetry) and the clipped joint torque,
    its own state's rate, and the reference's rate ``jet_rate``."""
    prob = problem_of(problem)
    x = ca.SX.sym("x", plant.STATE_SIZE)
    jet = ca.SX.sym("jet", prob.jet_size)
    jet_rate = ca.SX.sym("jet_rate", prob.jet_size)
    gv = ca.SX.sym("gains", GAIN_SIZE)
    pc = ca.SX.sym("params", PARAM_SIZE)
    f = ca.SX.sym("rotor_thrust", ROTORS)
    vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
    extra, extra_names = _robust_symbols(problem, robust)
    xi = extra[0] if extra else ca.SX(0, 1)
    ph = current_constants(problem, robust, extra[0] if extra else None, pc)
    fns = transform_functions(problem)
    rows = ("v", "xi_dot") if robust.any else ("v",)
    rows += ("held_rates",) if robust.integral else ()
    y = fns["f"](x, ph)
    v, *xi_dot = controller_function(problem, laws, cascade, rows, robust).call(
        [y, jet, gv, pc, *extra]
    )
    u = fns["ubar"](x, v, ph, gv)
    tau_m = clip_joint_torque(u[4:7], vp) if prob.has_joint_torque else None
    x_dot = plant_functions(problem)["X"](x, plant_input(f, tau_m, vp), ph)
    if robust.integral:
        # along the observers' held estimates, as the laws' own derivatives: along the
        # model alone a steady disturbance the observers hold reads as a wrench rate,
        # and the lead T w' turns it into a steady error of the rotors' wrench
        held = xi_dot.pop()
        x_dot = x_dot + _inverse_transform_rate(problem)(y, held, ph)
    rates = ca.vertcat(x_dot, *xi_dot, jet_rate)
    w_dot = ca.jtimes(u[0:4], ca.vertcat(x, xi, jet), rates)
    return ca.Function(
        f"compensation_{problem}{robust_tag(robust)}",
        [x, jet, jet_rate, gv, pc, *extra, f, vp],
        [lead(u[0:4], w_dot, f, vp)],
        ["x", "jet", "jet_rate", "gains", "params", *extra_names, "rotor_thrust", "vehicle"],
        ["allocated"],
        OPTIONS,
    )


@functools.cache
def _inverse_transform_rate(problem: str) -> ca.Function:
    """(y, y_rate, params) -> the rate of x = h(y) along y_rate (h of (5)/(40))."""
    y = ca.SX.sym("y", 18)
    y_rate = ca.SX.sym("y_rate", 18)
    pv = ca.SX.sym("params", PARAM_SIZE)
    h = transform_functions(problem)["h"](y, pv)
    return ca.Function(
        f"inverse_transform_rate_{problem}", [y, y_rate, pv], [ca.jtimes(h, y, y_rate)]
    )


@functools.cache
def demand_function(problem: str) -> ca.Function:
    """What a reference asks of the vehicle on its (+,+) equilibrium trajectory, with
    the controller's constants: (jet, gains, params, vehicle) -> (the least and the
    largest rotor thrust of the wrench u* = ubar_{x*}(v*) at x* = h(y*_{+,+}) at any
    yaw of the UAV (2; the yaw is not part of y, and the body-frame torques turn
    with it), the joint torque's largest component at any spin of the rod,
    (|tau_m,xy|, |tau_m,z|) (2; problem 1, else empty), and the largest body rate
    of x*, max(|omega without the rod's spin|, |Omega|), as the guards measure it)."""
    prob = problem_of(problem)
    jet = ca.SX.sym("jet", prob.jet_size)
    gv = ca.SX.sym("gains", GAIN_SIZE)
    pv = ca.SX.sym("params", PARAM_SIZE)
    vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
    fns = transform_functions(problem)
    y_star, v_star = flatness_function(problem, 1, 1)(jet, pv)
    x_star = fns["h"](y_star, pv)
    u_star = fns["ubar"](x_star, v_star, pv, gv)
    s = plant.StateParts.of(x_star)
    rate = ca.fmax(ca.norm_2(s.omega[0:2]), ca.norm_2(s.Omega))
    joint = ca.SX(0, 1)
    if prob.has_joint_torque:
        tau_m = u_star[4:7]
        joint = ca.vertcat(ca.norm_2(tau_m[0:2]), ca.fabs(tau_m[2]))
    return ca.Function(
        f"demand_{problem}",
        [jet, gv, pv, vp],
        [ca.vertcat(*thrust_range_over_yaw(u_star[0:4], vp)), joint, rate],
        ["jet", "gains", "params", "vehicle"],
        ["rotor_thrusts", "joint_torque", "body_rate"],
        OPTIONS,
    )


@functools.cache
def closed_loop_function(
    problem: str,
    laws: tuple[tuple[str, str], ...],
    cascade: bool = True,
    jet_input: bool = False,
    robust: RobustSpec = OFF,
    vehicle: str = "ideal",
) -> ca.Function:
    """The whole closed loop of Fig. 4 on the plant's internal state z (20) as one
    function: z' = zdot(z, ubar_x(v_cl(t, f([x(z)])))) with the controller's
    constants in f, v_cl, ubar and the plant's in x(z), zdot. With ``robust`` the
    state is s = (z, xi), xi the controller's (``rodlift_drake.model.robust``), and
    the controller's constants are those it uses now (its estimate). With a
    ``vehicle`` (``rodlift_drake.model.vehicle.VEHICLE_KINDS``) the wrench goes
    through the allocation and the limits, and a lagged vehicle appends the rotors'
    four thrusts to s; its numbers are the last input, ``vehicle``.

    Inputs: (t, z or s, reference, gains, controller_params, plant_params[,
    robust_gains][, vehicle]) with the paper's reference family; or, with
    ``jet_input``, (z or s, jet, gains, ...) for any reference, and with the lag
    compensation (z or s, jet, jet_rate, gains, ...), ``jet_rate`` the jet's time
    derivative (``jet_rate_split``). Output: ``zdot`` (or ``sdot``)."""
    prob = problem_of(problem)
    nxi = robust_state_size(problem, robust)
    nm = motor_state_size(vehicle)
    big = nxi + nm > 0
    s = ca.SX.sym("s" if big else "z", embedding.INTERNAL_SIZE + nxi + nm)
    z = s[: embedding.INTERNAL_SIZE]
    xi = s[embedding.INTERNAL_SIZE : embedding.INTERNAL_SIZE + nxi]
    motors = s[embedding.INTERNAL_SIZE + nxi :] if nm else None
    gv = ca.SX.sym("gains", GAIN_SIZE)
    pc = ca.SX.sym("controller_params", PARAM_SIZE)
    pp = ca.SX.sym("plant_params", PARAM_SIZE)
    rv = ca.SX.sym("robust_gains", ROBUST_SIZE)
    state_name = "s" if big else "z"
    if jet_input:
        jet = ca.SX.sym("jet", prob.jet_size)
        head, names = [s, jet], [state_name, "jet"]
        if vehicle == "compensated":  # the lead takes the reference's rate too
            jet_rate = ca.SX.sym("jet_rate", prob.jet_size)
            head, names = [*head, jet_rate], [*names, "jet_rate"]
    else:
        t = ca.SX.sym("t")
        rp = ca.SX.sym("reference", references.REFERENCE_SIZE)
        jet = reference_jet_function(problem)(t, rp)
        head, names = [t, s, rp], ["t", state_name, "reference"]
    x = plant_functions(problem)["x_of_z"](z, pp)
    fns = transform_functions(problem)
    ph = current_constants(problem, robust, xi, pc)
    law = controller_function(problem, laws, cascade, ("v", "xi_dot"), robust)
    v, xi_dot = law(fns["f"](x, ph), jet, gv, pc, *([xi, rv] if robust.any else []))
    u = fns["ubar"](x, v, ph, gv)
    tail, tail_names = ([rv], ["robust_gains"]) if robust.any else ([], [])
    motor_dot = ca.SX(0, 1)
    if vehicle != "ideal":
        vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
        allocated = None
        if vehicle == "compensated":  # the lead needs the reference's rate: from t
            if not jet_input:
                jet_next = reference_jet_function(problem, prob.jet_order + 1)(t, rp)
                jet_rate = jet_rate_split(problem, jet_next)[1]
            comp = compensation_function(problem, laws, cascade, robust)
            robust_args = [xi, rv] if robust.any else []
            allocated = comp(x, jet, jet_rate, gv, pc, *robust_args, motors, vp)
        u, *_, motor_dot = actuate(u, motors, vp, vehicle, prob.has_joint_torque, allocated)
        tail, tail_names = [*tail, vp], [*tail_names, "vehicle"]
    zdot = plant_functions(problem)["zdot"](z, u, pp)
    suffix = "" if vehicle == "ideal" else f"_{vehicle}"
    return ca.Function(
        f"closed_loop_{problem}{robust_tag(robust)}{suffix}",
        [*head, gv, pc, pp, *tail],
        [ca.vertcat(zdot, xi_dot, motor_dot)],
        [*names, "gains", "controller_params", "plant_params", *tail_names],
        ["sdot" if big else "zdot"],
        OPTIONS,
    )
