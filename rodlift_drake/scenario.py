"""Scenario files: everything a closed-loop run needs, validated before anything runs.

A scenario is pure data (YAML or a mapping) checked against ``scenario_schema.SCHEMA``, the one
table of every key with its type, default, unit and meaning (the reference
documentation is generated from it). ``load_scenario`` returns a ``Scenario``:
the validated values, the constants as ``Params``, the reference as a
``Reference``, the initial state x0, and ``resolved``, the complete mapping with
every default filled in (``load_scenario(s.resolved)`` gives the same scenario).
Only ``problem`` and ``duration`` are required; everything else defaults to the
paper (Sec. 7). Nothing here imports Drake.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rodlift_drake.bsplines import bspline_reference, samples_reference
from rodlift_drake.demand import check_demand
from rodlift_drake.errors import ParameterError, RodliftError, ScenarioError
from rodlift_drake.model.embedding import hover_state, state_to_internal
from rodlift_drake.model.estimator import StateEstimator
from rodlift_drake.model.gains import gains_vector
from rodlift_drake.model.initial_states import equilibrium_state, rest_state, tilted_axis
from rodlift_drake.model.plant import flat_output_offset
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import OFF, ROBUST_FIELDS, ROBUST_SIZE, RobustSpec
from rodlift_drake.model.robust import initial_state as robust_initial_state
from rodlift_drake.model.sampling import SampledControl
from rodlift_drake.model.sensors import SensorNoise
from rodlift_drake.model.vehicle import PRESETS as VEHICLE_PRESETS
from rodlift_drake.model.vehicle import Vehicle
from rodlift_drake.model.wind import Wind
from rodlift_drake.obstacles import Obstacles, obstacles_of
from rodlift_drake.params import Params
from rodlift_drake.reference import HoverReference, PaperReference, Reference, check_reference
from rodlift_drake.scenario_schema import (
    FEASIBILITY_SAMPLES_PER_SCALE,
    FIXED_STEP_SCHEMES,
    MAX_LOG_SAMPLES,
    SCHEMA,
)
from rodlift_drake.schema import load_yaml, plain_data, resolve_section
from rodlift_drake.waypoints import waypoint_reference

# --- the validated scenario -------------------------------------------------------


#: Fields that are one key of the resolved mapping each, checked against it.
_SCALAR_KEYS = {"name": "name", "problem": "problem", "duration": "duration", "engine": "engine"}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (see ``SCHEMA``), immutable: ``replace(**keys)`` gives a
    changed copy, validated again, so ``resolved`` always describes the scenario.
    Its arrays are read-only."""

    name: str
    problem: str
    duration: float
    plant_params: Params
    controller_params: Params
    laws: dict[str, str]
    cascade: bool
    gains: np.ndarray
    reference: Reference
    x0: np.ndarray
    integrator: dict[str, Any]
    log_period: float
    animation: bool
    feasibility: dict[str, float]
    guards: dict[str, float]
    engine: str = "diagram"
    robust: RobustSpec = OFF
    robust_gains: np.ndarray = field(default_factory=lambda: np.zeros(ROBUST_SIZE))
    vehicle: Vehicle | None = None  # None: the paper's ideal vehicle
    sensors: SensorNoise | None = None  # None: the controller reads the exact state
    wind: Wind | None = None  # None: still air
    control: SampledControl | None = None  # None: the continuous controller
    obstacles: Obstacles | None = None  # None: no obstacles
    estimator: StateEstimator | None = None  # None: the controller reads the measurement
    _resolved: dict[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        for name in ("gains", "x0", "robust_gains"):
            value = np.array(getattr(self, name), dtype=float)
            value.flags.writeable = False
            object.__setattr__(self, name, value)
        res = self._resolved
        stale = [k for f, k in _SCALAR_KEYS.items() if res and res.get(k) != getattr(self, f)]
        if stale:  # dataclasses.replace on a field: the mapping would no longer match
            raise ScenarioError(
                f"Scenario {stale} differ from its resolved mapping: change a scenario "
                "with scenario.replace(key=value), which validates it again"
            )

    @property
    def resolved(self) -> dict[str, Any]:
        """The complete mapping with every default filled in (a copy):
        ``load_scenario(s.resolved)`` gives the same scenario."""
        return copy.deepcopy(self._resolved)

    def replace(self, **keys: Any) -> Scenario:
        """A copy with top-level keys of the mapping changed (``engine="fused"``,
        ``duration=5.0``, ``reference={...}``), validated like a new file."""
        return load_scenario({**self._resolved, **keys})

    @property
    def min_alignment(self) -> float:
        return self.guards["min_alignment"]

    def xi0(self) -> np.ndarray:
        """The controller state's initial value (empty without robust parts)."""
        return np.array(robust_initial_state(self.problem, self.robust), dtype=float)

    def check_feasibility(self) -> None:
        """Refuse the reference before any work, exactly as every command does: not
        smooth enough, or infeasible for the controller's constants ((32), (62)) on
        the grid ``feasibility.dt`` over [0, duration], or asking more of the vehicle
        than it has (``rodlift_drake.demand``: rotor thrusts, the joint torque, the
        body rates the guards allow); ``TrajectoryError`` names the condition and the
        first violating time."""
        check_reference(
            self.problem,
            self.reference,
            self.controller_params.vector(),
            self.duration,
            dt=self.feasibility["dt"],
            min_relative=self.feasibility["min_relative"],
        )
        check_demand(
            self.problem,
            self.reference,
            self.gains,
            self.controller_params.vector(),
            self.duration,
            dt=self.feasibility["dt"],
            max_body_rate=self.guards["max_body_rate_rad_s"],
            vehicle=self.vehicle,
            rotor_margin=self.feasibility["rotor_margin_N"],
        )

    def closed_loop_config(self):
        """The ``rodlift_drake.systems.diagram.ClosedLoopConfig`` of this scenario."""
        from rodlift_drake.systems.diagram import ClosedLoopConfig  # Drake only when asked

        return ClosedLoopConfig(
            problem=self.problem,
            plant_params=self.plant_params,
            controller_params=self.controller_params,
            gains=self.gains,
            reference=self.reference,
            laws=self.laws,
            cascade=self.cascade,
            x0=self.x0,
            log_period=self.log_period,
            robust=self.robust,
            robust_gains=self.robust_gains,
            vehicle=self.vehicle,
            sensors=self.sensors,
            wind=self.wind,
            control=self.control,
            estimator=self.estimator,
        )


def _sensors(data: dict[str, Any] | None) -> SensorNoise | None:
    """The sensors section as a ``SensorNoise`` (None when absent)."""
    return None if data is None else SensorNoise(**data)


def _wind(data: dict[str, Any] | None, x0: np.ndarray) -> Wind | None:
    """The wind section as a ``Wind`` (None when absent), its turbulence at the
    UAV's initial height (``rodlift_drake.model.wind``)."""
    if data is None:
        return None
    return Wind(
        mean=tuple(float(c) for c in data["mean_m_s"]),
        turbulence=data["turbulence"],
        seed=data["seed"],
        drag_uav_m2=data["drag"]["uav_m2"],
        drag_rod_m2=data["drag"]["rod_m2"],
        air_density=data["air_density_kg_m3"],
        rate_hz=data["rate_hz"],
        altitude_m=float(x0[14]),
    )


def _control(data: dict[str, Any] | None) -> SampledControl | None:
    """The control section as a ``SampledControl`` (None when absent)."""
    if data is None:
        return None
    return SampledControl(
        rate_hz=float(data["rate_hz"]),
        delay_s=float(data["delay_s"]),
        hold=data["hold"],
        predict=bool(data["predict"]),
    )


def _estimator(res: dict[str, Any]) -> StateEstimator | None:
    """The estimator section as a ``StateEstimator`` (None when absent): it runs at
    the sampled controller's samples and predicts with each command held."""
    data = res.get("estimator")
    if data is None:
        return None
    control = res.get("control")
    if control is None:
        raise ScenarioError(
            "estimator: the state estimator runs at the sampled controller's samples; "
            "add a control section (control: {rate_hz: ...})"
        )
    if control["hold"] != "zero":
        raise ScenarioError(
            f"estimator: its prediction holds each command (control.hold: zero), got "
            f"control.hold: {control['hold']}"
        )
    try:
        return StateEstimator(
            translation=data["translation"],
            rod_rotation=data["rod_rotation"],
            uav_rotation=data["uav_rotation"],
            coupled=data["coupled"],
            **data["noise"],
        )
    except ValueError as exc:
        raise ScenarioError(str(exc)) from exc


def _check_engine_conditions(res: dict[str, Any]) -> None:
    """What the fused engine does not model under flight conditions: the delay
    predictor (``control.predict``)."""
    if res["engine"] != "fused":
        return
    control = res.get("control")
    if control is not None and control.get("predict"):
        raise ScenarioError(
            "control.predict: engine fused does not model the delay predictor; use "
            "engine: diagram, or set predict: false"
        )


def _params(section: str, values: dict[str, Any]) -> Params:
    data = {k: v for k, v in values.items() if k != "preset"}
    try:
        return Params.from_mapping(data)
    except ValueError as exc:
        raise ScenarioError(f"{section}: {exc}") from exc


def _reference(data: dict[str, Any], problem: str) -> Reference:
    if data["type"] == "waypoints":  # its errors name reference.points.<i>.<key>
        return waypoint_reference(problem, data["points"], data["ends"], where="reference")
    if data["type"] == "bspline":
        return bspline_reference(problem, data)
    if data["type"] == "samples":  # the path is absolute by now (anchor_reference_file)
        return samples_reference(problem, data, Path.cwd())
    args = {k: v for k, v in data.items() if k != "type"}
    try:
        if data["type"] == "hover":
            return HoverReference(**args)
        return PaperReference(**args)
    except RodliftError as exc:
        raise ScenarioError(f"reference: {exc}") from exc


def _unit(path: str, vec: list[float]) -> np.ndarray:
    arr = np.asarray(vec, dtype=float)
    norm = float(np.linalg.norm(arr))
    if not norm > 1e-9:
        raise ScenarioError(f"{path}: must be a non-zero vector, got {vec!r}")
    return arr / norm


def _initial_state(
    data: dict[str, Any], params: Params, problem: str, reference: Reference
) -> np.ndarray:
    kind = data["type"]
    if kind == "full":
        x = np.asarray(data["x"], dtype=float)
    elif kind == "paper":
        if data["rod_tilt_deg"] == 0 and data["uav_tilt_deg"] == 0:
            x = hover_state(params)
        else:
            az = data["tilt_azimuth_deg"]
            r, n = tilted_axis(data["rod_tilt_deg"], az), tilted_axis(data["uav_tilt_deg"], az)
            x = rest_state(params, np.zeros(3), r, n)
    elif kind == "equilibrium":
        try:
            jet = reference.jet_vector(problem, 0.0)
        except RodliftError as exc:
            raise ScenarioError(f"initial_state (equilibrium): {exc}") from exc
        x = equilibrium_state(problem, jet, params)
    else:  # rest
        x = rest_state(
            params,
            np.asarray(data["rod_position"]),
            _unit("initial_state.rod_axis", data["rod_axis"]),
            _unit("initial_state.uav_axis", data["uav_axis"]),
        )
    if kind != "full":
        x[29] = data.get("rod_spin", 0.0)  # e3^T omega
    try:
        state_to_internal(x, params.l)
    except RodliftError as exc:
        raise ScenarioError(f"initial_state: {exc}") from exc
    return x


def _check_consistency(raw: dict[str, Any], res: dict[str, Any], reference: Reference) -> None:
    """Checks that involve several keys."""
    duration = res["duration"]
    if duration / res["output"]["log_period"] > MAX_LOG_SAMPLES:
        raise ScenarioError(
            f"output.log_period = {res['output']['log_period']:g} s gives "
            f"{duration / res['output']['log_period']:.3g} samples over {duration:g} s, more than "
            f"{MAX_LOG_SAMPLES:.0e}: raise it (each sample is ~150 numbers in memory)"
        )
    if res["output"]["log_period"] > duration:
        raise ScenarioError(
            f"output.log_period = {res['output']['log_period']:g} s is longer than the run "
            f"(duration {duration:g} s)"
        )
    dt = res["feasibility"]["dt"]
    if dt > duration:
        raise ScenarioError(
            f"feasibility.dt = {dt:g} s is longer than the run (duration {duration:g} s)"
        )
    scale = reference.time_scale()
    if dt > scale / FEASIBILITY_SAMPLES_PER_SCALE:
        raise ScenarioError(
            f"feasibility.dt = {dt:g} s is too coarse for the reference, whose shortest time "
            f"scale is {scale:.4g} s: use at most {scale / FEASIBILITY_SAMPLES_PER_SCALE:.4g} s"
        )
    scheme = res["integrator"]["scheme"]
    given = raw.get("integrator") or {}
    if scheme in FIXED_STEP_SCHEMES and isinstance(given, dict) and "accuracy" in given:
        raise ScenarioError(
            f"integrator.accuracy: {scheme} is a fixed-step scheme without error control "
            "(its step is integrator.max_step); remove accuracy, or choose an "
            "error-controlled scheme such as runge_kutta3 or runge_kutta5"
        )


def _vehicle(data: dict[str, Any] | None, problem: str, plant: Params) -> Vehicle | None:
    """The vehicle section as a ``Vehicle`` (None when absent), checked: its keys'
    ranges, a joint section only where there is a joint motor, and four rotors that
    can lift the plant's UAV and rod."""
    if data is None:
        return None
    has_joint = problem_of(problem).has_joint_torque
    if "joint" in data and not has_joint:
        raise ScenarioError(
            f"vehicle.joint: problem {problem!r} has no joint motor (tau_m = 0); remove the section"
        )
    joint = data.get("joint", {}).get(
        "torque_max_Nm", VEHICLE_PRESETS[data["preset"]]["joint_torque_max_Nm"]
    )
    try:
        vehicle = Vehicle(
            **data["rotors"],
            joint_torque_max_Nm=joint if has_joint else math.inf,
            lag_compensation=data["lag_compensation"],
            thrust_feedback=data["thrust_feedback"],
        )
        vehicle.check_lift((plant.m + plant.M) * plant.g)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from exc
    return vehicle


def _robust(data: dict[str, Any], controller: Params) -> tuple[RobustSpec, np.ndarray]:
    integral, estimation = data["integral"], data["estimation"]
    bounds = {}
    for key, name, prior, unit in (
        ("bounds", "m", controller.m, "kg"),
        ("uav_bounds", "M", controller.M, "kg"),
    ):
        low, high = estimation[key]
        if estimation["enabled"] and not 0 < low < prior < high:
            raise ScenarioError(
                f"robust.estimation.{key} = [{low:g}, {high:g}] {unit} must satisfy "
                f"0 < {name}_min < controller_model.{name} = {prior:g} < {name}_max"
            )
        bounds[f"estimation.{name}_min"], bounds[f"estimation.{name}_max"] = low, high
    k_min, k_max = estimation["offset_bounds"]
    k_c = flat_output_offset(controller.m, controller.jxy, controller.l)
    if estimation["enabled"] and not 0 < k_min < k_c < k_max:
        raise ScenarioError(
            f"robust.estimation.offset_bounds = [{k_min:g}, {k_max:g}] m must satisfy "
            f"0 < k_min < jxy/(l m) = {k_c:g} m of controller_model < k_max"
        )
    values = {
        **{f"integral.{k}": integral[k] for k in integral if k != "enabled"},
        **{
            f"estimation.{k}": estimation[k]
            for k in ("filter", "gamma_total", "gamma_split", "rate_cap")
        },
        "estimation.sigma": estimation["sigma"],
        "estimation.leak": estimation["leak"],
        **bounds,
        **{
            f"estimation.offset_{k}": estimation[f"offset_{k}"]
            for k in ("gamma", "sigma", "filter")
        },
        "estimation.offset_min": k_min,
        "estimation.offset_max": k_max,
        "estimation.smoothing": estimation["smoothing"],
    }
    gains = np.array([float(values[name]) for name in ROBUST_FIELDS])
    smoothing = estimation["enabled"] and estimation["smoothing"] > 0
    held = integral["enabled"] and integral["held_bandwidth"] > 0
    return RobustSpec(integral["enabled"], estimation["enabled"], smoothing, held), gains


def anchor_reference_file(data: dict[str, Any], folder: Path) -> None:
    """Make a ``samples`` reference's relative ``file`` absolute, from ``folder`` (the
    folder of the file that names it), so that the resolved scenario written anywhere
    (a run's outputs, a campaign's cases) still finds it."""
    ref = data.get("reference")
    if isinstance(ref, dict) and ref.get("type") == "samples" and isinstance(ref.get("file"), str):
        path = Path(ref["file"])
        ref["file"] = str((path if path.is_absolute() else folder / path).resolve())


def _read(scenario: str | Path | dict[str, Any]) -> tuple[dict[str, Any], str]:
    if isinstance(scenario, (str, Path)):
        path = Path(scenario)
        if not path.is_file():
            raise ScenarioError(f"scenario file not found: {path}")
        data = load_yaml(path)
        if not isinstance(data, dict):
            raise ScenarioError(f"{path}: expected a mapping of keys, got {type(data).__name__}")
        anchor_reference_file(data, path.parent)
        return data, path.stem
    if not isinstance(scenario, dict):
        raise ScenarioError(
            f"a scenario is a YAML path, a mapping or a Scenario, got {type(scenario).__name__}"
        )
    reference = scenario.get("reference")
    data = plain_data({k: v for k, v in scenario.items() if k != "reference"})
    if "reference" in scenario:
        data["reference"] = (
            reference if isinstance(reference, Reference) else copy.deepcopy(reference)
        )
    anchor_reference_file(data, Path.cwd())
    return data, "scenario"


def load_scenario(scenario: str | Path | dict[str, Any] | Scenario) -> Scenario:
    """Parse and validate a scenario (a YAML path, a mapping, or a ``Scenario``).

    Raises ``ScenarioError`` naming the key and the problem."""
    if isinstance(scenario, Scenario):
        return scenario
    raw, name = _read(scenario)
    reference_object = raw.get("reference") if isinstance(raw.get("reference"), Reference) else None
    schema_input = {k: v for k, v in raw.items() if k != "reference" or reference_object is None}
    res = resolve_section("", schema_input, SCHEMA, {"_name": name})
    if reference_object is not None:
        res["reference"] = reference_object
        reference = reference_object
    else:
        reference = _reference(res["reference"], res["problem"])
    _check_consistency(raw, res, reference)
    _check_engine_conditions(res)
    problem = res["problem"]
    plant_params = _params("plant", res["plant"])
    controller_params = _params("controller_model", res["controller_model"])
    laws = {k: res["laws"][k] for k in ("uav_attitude", "rod_axis")}
    if res["laws"]["recovery"]:  # absent when off: the paper's law choice unchanged
        laws["recovery"] = "on"
    try:
        gains = gains_vector(res["gains"])
    except ValueError as exc:
        raise ScenarioError(f"gains: {exc}") from exc
    x0 = _initial_state(res["initial_state"], plant_params, problem, reference)
    integrator = dict(res["integrator"])
    robust, robust_gains = _robust(res["robust"], controller_params)
    return Scenario(
        name=res["name"],
        problem=problem,
        duration=float(res["duration"]),
        plant_params=plant_params,
        controller_params=controller_params,
        laws=laws,
        cascade=res["laws"]["cascade"],
        gains=gains,
        reference=reference,
        x0=x0,
        integrator=integrator,
        log_period=float(res["output"]["log_period"]),
        animation=res["output"]["animation"],
        feasibility=dict(res["feasibility"]),
        guards=dict(res["guards"]),
        engine=res["engine"],
        robust=robust,
        robust_gains=robust_gains,
        vehicle=_vehicle(res.get("vehicle"), problem, plant_params),
        sensors=_sensors(res.get("sensors")),
        wind=_wind(res.get("wind"), x0),
        control=_control(res.get("control")),
        obstacles=obstacles_of(res, 2.0 * float(plant_params.l)),
        estimator=_estimator(res),
        _resolved=res,
    )


__all__ = ["Scenario", "anchor_reference_file", "load_scenario"]
