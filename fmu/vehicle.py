"""The vehicle section in the FMUs: which of the vehicle's numbers are FMU parameters,
and the CasADi functions the two FMUs compile with it.

A scenario with a ``vehicle`` section exports a controller FMU that ends in the
allocation (and, ``compensated``, the lag compensation) and a plant FMU that starts
with the rotors (``rodlift_drake.model.vehicle_functions``):

- controller: inputs x (36), the jet (one order higher with the lag compensation:
  ``jet.p_star_d5_*`` in problem 1, ``d7`` in problem 2) and, compensated, the rotors'
  measured thrusts ``rotor_thrust_1..4``; outputs u (the controller's wrench, as
  without the vehicle), ``rotor_command_1..4`` (the allocation's commands within the
  rotor limits, N), problem 1 ``joint_torque_x..z`` (tau_m within the joint motor's
  limit, N.m, rod body frame) and ``rotor_saturated`` (1 where the allocation had to
  give way, else 0);
- plant: inputs ``rotor_command_1..4`` and problem 1 ``joint_torque_x..z``; states z
  (20) and, with a motor lag, ``motor.thrust_1..4`` (starting at hover, each a
  quarter of the weight, as in the Diagram); outputs x, T and ``rotor_thrust_1..4``
  (the rotors' actual thrusts).

Both take the vehicle's numbers as parameters ``vehicle.<field>``
(``rodlift_drake.model.vehicle.VEHICLE_FIELDS``), except those the structure fixes:
``time_constant_s`` is no parameter without motor states (it is 0 there) and
``joint_torque_max_Nm`` none where it is infinite or the problem has no joint motor,
``thrust_feedback`` none without the lag compensation;
the functions get those as constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from rodlift_drake.model.functions import OPTIONS
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import RobustSpec
from rodlift_drake.model.vehicle import (
    VEHICLE_FIELDS,
    Vehicle,
    hover_thrusts,
    motor_state_size,
    vehicle_kind,
)
from rodlift_drake.model.vehicle_functions import (
    feedback_jet_order,
    vehicle_feedback_function,
    vehicle_plant_function,
)

#: Units and checks (``rodlift_fmu.variables.CHECK``) of the vehicle's parameters.
FIELD_UNITS = {
    "arm_m": "m",
    "torque_per_thrust_m": "m",
    "thrust_min_N": "N",
    "thrust_max_N": "N",
    "time_constant_s": "s",
    "joint_torque_max_Nm": "N.m",
    "first_rotor_deg": None,
    "thrust_feedback": None,
}
FIELD_CHECKS = {"thrust_min_N": "nonneg", "first_rotor_deg": "finite", "thrust_feedback": "nonneg"}
FIELD_DESCRIPTIONS = {
    "arm_m": "distance of each rotor from the UAV's centre of mass",
    "torque_per_thrust_m": "rotor drag torque per thrust k (k_m / k_f)",
    "thrust_min_N": "least thrust of each rotor",
    "thrust_max_N": "largest thrust of each rotor",
    "time_constant_s": "first-order motor lag f' = (c - f) / time_constant",
    "joint_torque_max_Nm": "problem 1: the joint motor's torque limit, per axis",
    "first_rotor_deg": "angle of rotor 1 in the UAV body frame (45 layout x, 0 plus); "
    "rotor i is 90 deg (i - 1) further",
    "thrust_feedback": "gain K of the lag compensation on the measured thrusts' error "
    "(w + T w' + K (w - A f))",
}


@dataclass(frozen=True)
class VehicleLayout:
    """The vehicle's part of an FMU: its kind (``vehicle_kind``), the fields that are
    parameters and their values, the constants of the others, whether the problem has
    a joint motor, and the motors' start (hover thrusts of the plant's constants)."""

    kind: str
    fields: tuple[str, ...]
    values: tuple[float, ...]
    constants: tuple[tuple[str, float], ...]
    joint: bool
    thrust0: tuple[float, ...]

    @property
    def lagged(self) -> bool:
        return motor_state_size(self.kind) > 0

    @property
    def compensated(self) -> bool:
        return self.kind == "compensated"

    def expand(self, vp: ca.SX) -> ca.SX:
        """The full vehicle vector (``VEHICLE_FIELDS``) from the FMU's parameters."""
        given = dict(zip(self.fields, ca.vertsplit(vp), strict=True))
        fixed = dict(self.constants)
        return ca.vertcat(*(given[f] if f in given else fixed[f] for f in VEHICLE_FIELDS))

    def tag(self) -> dict[str, object]:
        """What the generated code depends on (the kind and which fields are inputs)."""
        return {"kind": self.kind, "fields": list(self.fields), "constants": self.constants}


def vehicle_layout(sc) -> VehicleLayout | None:
    """The ``VehicleLayout`` of a scenario (None without a vehicle section)."""
    vehicle: Vehicle | None = sc.vehicle
    if vehicle is None:
        return None
    kind = vehicle_kind(vehicle)
    joint = problem_of(sc.problem).has_joint_torque
    values = dict(zip(VEHICLE_FIELDS, map(float, vehicle.vector()), strict=True))
    dropped = set()
    if motor_state_size(kind) == 0:
        dropped.add("time_constant_s")
    if kind != "compensated":
        dropped.add("thrust_feedback")
    if not joint or not math.isfinite(values["joint_torque_max_Nm"]):
        dropped.add("joint_torque_max_Nm")
    fields = tuple(f for f in VEHICLE_FIELDS if f not in dropped)
    c = sc.plant_params
    return VehicleLayout(
        kind=kind,
        fields=fields,
        values=tuple(values[f] for f in fields),
        constants=tuple((f, values[f]) for f in VEHICLE_FIELDS if f in dropped),
        joint=joint,
        thrust0=tuple(map(float, hover_thrusts(c.m, c.M, c.g))),
    )


def jet_order(problem: str, vehicle: VehicleLayout | None) -> int:
    """The order of the controller FMU's jet."""
    if vehicle is None:
        return problem_of(problem).jet_order
    return feedback_jet_order(problem, vehicle.kind)


def controller_function(
    problem: str,
    laws: tuple[tuple[str, str], ...],
    cascade: bool,
    robust: RobustSpec,
    vehicle: VehicleLayout,
) -> ca.Function:
    """``vehicle_feedback_function`` with the FMU's vehicle parameters: (x, jet, gains,
    params[, xi, robust_gains], vehicle (the FMU's fields)[, rotor_thrust]) -> the
    same outputs."""
    fn = vehicle_feedback_function(problem, laws, cascade, robust, vehicle.kind)
    sym = fn.sx_in()
    k = fn.name_in().index("vehicle")
    vp = ca.SX.sym("vehicle", len(vehicle.fields))
    args = [*sym[:k], vehicle.expand(vp), *sym[k + 1 :]]
    return ca.Function(
        f"{fn.name()}_fmu",
        [*sym[:k], vp, *sym[k + 1 :]],
        fn.call(args),
        fn.name_in(),
        fn.name_out(),
        OPTIONS,
    )


def plant_outputs_function(problem: str, vehicle: VehicleLayout) -> ca.Function:
    """(s, command, params) -> (x, (T, rotor_thrust), s'): ``vehicle_plant_function``
    with ``params`` the plant's 9 constants followed by the FMU's vehicle fields (one
    run of parameters in the FMU), T and the rotors' thrusts one output (consecutive
    outputs of the FMU)."""
    from rodlift_drake.params import PARAM_SIZE

    fn = vehicle_plant_function(problem, vehicle.kind)
    s, command, _, _ = fn.sx_in()
    params = ca.SX.sym("params", PARAM_SIZE + len(vehicle.fields))
    x, T, thrust, sdot = fn(s, command, params[:PARAM_SIZE], vehicle.expand(params[PARAM_SIZE:]))
    return ca.Function(
        "plant_outputs",
        [s, command, params],
        [x, ca.vertcat(T, thrust), sdot],
        ["s", "command", "params"],
        ["x", "tension", "sdot"],
        OPTIONS,
    )


def plant_model_functions(problem: str, vehicle: VehicleLayout) -> dict[str, ca.Function]:
    """The plant's generated functions with the vehicle, by the C model's names:
    ``zdot`` (s, command, params) -> s', ``x_of_z`` (s, params) -> x, ``tension``
    (s, command, params) -> (T, rotor_thrust)."""
    outputs = plant_outputs_function(problem, vehicle)
    s, command, params = outputs.sx_in()
    x, tension, sdot = outputs(s, command, params)
    return {
        "zdot": ca.Function("zdot", [s, command, params], [sdot], OPTIONS),
        "x_of_z": ca.Function("x_of_z", [s, params], [x], OPTIONS),
        "tension": ca.Function("tension", [s, command, params], [tension], OPTIONS),
        "outputs": outputs,
    }
