"""Scenario files: everything a closed-loop run needs, validated before anything runs.

Schema (YAML or a dict; unknown keys are errors, every section but ``problem``
and ``duration`` optional)::

    problem: manipulator            # or slung
    duration: 20.0                  # s
    plant: {preset: paper, m: ..., M: ..., jxy: ..., jzz: ..., J: [..], l: ..., g: ...}
    controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}   # what the controller believes
    laws: {uav_attitude: backstepping, rod_axis: backstepping, cascade: true}
    gains: {position: {kp: ...}, uav_attitude: {...}, rod_axis: {...}, yaw: {k_psi: 1},
            spin: {k_spin: 0}}      # overrides of the authors' values
    reference: {type: paper, radius: 2, height: 0.2, z_amplitude: 0.2, period: 8,
                z_period: 4, tilt_deg: 49.1066, phase_deg: 0, center_xy: [0, 0]}
             | {type: hover, position: [0, 0, 0], axis: [0, 0, 1]}
             | a rodlift_drake.reference.Reference object (Python API only)
    feasibility: {dt: 0.001, min_relative: 0.1}
    initial_state: {type: paper}
             | {type: rest, rod_position: [..], rod_axis: [..], uav_axis: [..], rod_spin: 0}
             | {type: equilibrium, rod_spin: 0}   # on [x]*_{+,+}(0), plant constants
             | {type: full, x: [36 numbers]}
    integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
    output: {log_period: 0.01, animation: false}
    guards: {min_alignment: 0.05}   # problem 2: stop when r^T n falls below this
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.embedding import hover_state, state_to_internal
from rodlift_drake.model.functions import (
    check_laws,
    check_system,
    flatness_function,
    transform_functions,
)
from rodlift_drake.model.gains import LOOP_FIELDS, gains_vector, paper_gains
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.params import Params, paper
from rodlift_drake.reference import HoverReference, PaperReference, Reference, check_reference
from rodlift_drake.systems.diagram import ClosedLoopConfig

SECTIONS = {
    "problem",
    "duration",
    "plant",
    "controller_model",
    "laws",
    "gains",
    "reference",
    "feasibility",
    "initial_state",
    "integrator",
    "output",
    "guards",
    "name",
    "description",
}
INTEGRATORS = (
    "runge_kutta2",
    "runge_kutta3",
    "runge_kutta5",
    "radau3",
    "implicit_euler",
    "bogacki_shampine3",
)


def _keys(section: str, data: Any, allowed: set[str], required: set[str] = frozenset()) -> dict:
    if not isinstance(data, dict):
        raise ScenarioError(f"{section}: expected a mapping, got {type(data).__name__}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ScenarioError(f"{section}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
    missing = sorted(required - set(data))
    if missing:
        raise ScenarioError(f"{section}: missing key(s) {missing}")
    return data


def _number(
    section: str, key: str, value: Any, positive: bool = False, allow_inf: bool = False
) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{section}.{key}: expected a number, got {value!r}") from exc
    if math.isnan(out) or (math.isinf(out) and not allow_inf):
        raise ScenarioError(f"{section}.{key}: must be finite, got {value!r}")
    if positive and not out > 0:
        raise ScenarioError(f"{section}.{key}: must be > 0, got {value!r}")
    return out


def _vector(section: str, key: str, value: Any, size: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"{section}.{key}: expected {size} numbers, got {value!r}") from exc
    if arr.size != size or not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{section}.{key}: expected {size} finite numbers, got {value!r}")
    return arr


def _params(section: str, data: Any, base: Params) -> Params:
    data = dict(_keys(section, data or {}, {"preset", "m", "M", "jxy", "jzz", "J", "l", "g"}))
    preset = data.pop("preset", None)
    if preset not in (None, "paper"):
        raise ScenarioError(f"{section}.preset: only 'paper' is known, got {preset!r}")
    try:
        return Params.from_mapping(data, base=base)
    except ValueError as exc:
        raise ScenarioError(f"{section}: {exc}") from exc


REFERENCE_KEYS = {
    "paper": {
        "radius",
        "height",
        "z_amplitude",
        "period",
        "z_period",
        "tilt_deg",
        "phase_deg",
        "center_xy",
    },
    "hover": {"position", "axis"},
}
INITIAL_STATE_KEYS = {
    "paper": set(),
    "equilibrium": {"rod_spin"},
    "rest": {"rod_position", "rod_axis", "uav_axis", "rod_spin"},
    "full": {"x"},
}


def _variant(
    section: str, data: Any, variants: dict[str, set[str]], default: str
) -> tuple[str, dict]:
    """A section with a ``type`` key choosing among ``variants`` (each its allowed keys)."""
    data = _keys(section, data or {"type": default}, {"type"}.union(*variants.values()))
    kind = data.get("type", default)
    if kind not in variants:
        raise ScenarioError(f"{section}.type must be one of {sorted(variants)}, got {kind!r}")
    args = {k: v for k, v in data.items() if k != "type"}
    return kind, _keys(f"{section} ({kind})", args, variants[kind])


def _reference(data: Any) -> Reference:
    if isinstance(data, Reference):  # Python API: any Reference object
        return data
    kind, args = _variant("reference", data, REFERENCE_KEYS, "paper")
    try:
        if kind == "hover":
            return HoverReference(**args)
        for k in ("period", "z_period"):
            if k in args:
                args[k] = _number("reference", k, args[k], positive=True, allow_inf=True)
        return PaperReference(**args)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"reference: {exc}") from exc


def _gains(problem: str, laws: dict[str, str], data: Any) -> np.ndarray:
    gains = paper_gains(problem, laws)
    for loop, values in _keys("gains", data or {}, set(LOOP_FIELDS)).items():
        for name, value in _keys(f"gains.{loop}", values, set(LOOP_FIELDS[loop])).items():
            gains[loop][name] = _number(f"gains.{loop}", name, value)
    return gains_vector(gains)


def _unit(section: str, key: str, value: Any) -> np.ndarray:
    vec = _vector(section, key, value, 3)
    if np.linalg.norm(vec) < 1e-9:
        raise ScenarioError(f"{section}.{key}: must be a non-zero vector")
    return vec / np.linalg.norm(vec)


def _initial_state(data: Any, params: Params, problem: str, reference: Reference) -> np.ndarray:
    kind, args = _variant("initial_state", data, INITIAL_STATE_KEYS, "paper")
    if kind == "paper":
        return hover_state(params)
    if kind == "full":
        if "x" not in args:
            raise ScenarioError("initial_state (full): missing key(s) ['x']")
        return _vector("initial_state", "x", args["x"], STATE_SIZE)
    via = problem  # the problem whose h maps y to x
    if kind == "equilibrium":
        jet = reference.jet_vector(problem, 0.0)
        y = np.asarray(flatness_function(problem, 1, 1)(jet, params.vector())[0]).reshape(-1)
    else:  # rest: rod and UAV at rest with the given axes
        p = _vector("initial_state", "rod_position", args.get("rod_position", [0, 0, 0]), 3)
        r = _unit("initial_state", "rod_axis", args.get("rod_axis", [0, 0, 1]))
        n = _unit("initial_state", "uav_axis", args.get("uav_axis", [0, 0, 1]))
        zero = np.zeros(3)
        # the rest state of problem 1's y, mapped by its h: (24b) with p = p_cm - l M/(m+M) r
        p_cm = p + params.l * params.M / (params.m + params.M) * r
        y = np.concatenate([p_cm, zero, n, zero, r, zero])
        via = "manipulator"
    x = np.asarray(transform_functions(via)["h"](y, params.vector())).reshape(-1)
    x[29] = _number("initial_state", "rod_spin", args.get("rod_spin", 0.0))  # e3^T omega
    return x


@dataclass
class Scenario:
    """A validated scenario."""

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
    min_alignment: float
    feasibility: dict[str, float]
    source: dict[str, Any] = field(default_factory=dict)

    def check_feasibility(self) -> None:
        """Refuse the reference before any work, exactly as every command does: not
        smooth enough, or infeasible for the controller's constants ((32), (62)) on
        the grid ``feasibility.dt`` over [0, duration]; ``TrajectoryError`` names the
        condition and the first violating time."""
        check_reference(
            self.problem,
            self.reference,
            self.controller_params.vector(),
            self.duration,
            dt=self.feasibility["dt"],
            min_relative=self.feasibility["min_relative"],
        )

    def closed_loop_config(self) -> ClosedLoopConfig:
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
        )


def load_scenario(scenario: str | Path | dict[str, Any] | Scenario) -> Scenario:
    """Parse and validate a scenario (path to YAML, or a mapping)."""
    if isinstance(scenario, Scenario):
        return scenario
    name = "scenario"
    if isinstance(scenario, (str, Path)):
        path = Path(scenario)
        if not path.is_file():
            raise ScenarioError(f"scenario file not found: {path}")
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise ScenarioError(f"{path}: not valid YAML: {exc}") from exc
        name = path.stem
    else:
        data = copy.deepcopy(scenario)
    data = _keys("scenario", data, SECTIONS, {"problem", "duration"})
    try:
        problem = check_system(data["problem"]).name
    except ValueError as exc:
        raise ScenarioError(f"problem: {exc}") from exc
    duration = _number("scenario", "duration", data["duration"], positive=True)
    plant_params = _params("plant", data.get("plant"), paper(problem))
    controller_params = _params("controller_model", data.get("controller_model"), plant_params)
    laws_data = dict(_keys("laws", data.get("laws") or {}, {"uav_attitude", "rod_axis", "cascade"}))
    cascade = bool(laws_data.pop("cascade", True))
    try:
        laws = dict(check_laws(problem, laws_data))
    except ValueError as exc:
        raise ScenarioError(str(exc)) from exc
    integ = dict(
        _keys("integrator", data.get("integrator") or {}, {"scheme", "accuracy", "max_step"})
    )
    integ.setdefault("scheme", "runge_kutta5")
    if integ["scheme"] not in INTEGRATORS:
        raise ScenarioError(
            f"integrator.scheme must be one of {list(INTEGRATORS)}, got {integ['scheme']!r}"
        )
    integ["accuracy"] = _number("integrator", "accuracy", integ.get("accuracy", 1e-10), True)
    integ["max_step"] = _number("integrator", "max_step", integ.get("max_step", 0.01), True)
    out = _keys("output", data.get("output") or {}, {"log_period", "animation"})
    log_period = _number("output", "log_period", out.get("log_period", 0.01), positive=True)
    guards = _keys("guards", data.get("guards") or {}, {"min_alignment"})
    min_alignment = _number("guards", "min_alignment", guards.get("min_alignment", 0.05))
    if not 0 < min_alignment < 1:
        raise ScenarioError(f"guards.min_alignment must be in (0, 1), got {min_alignment}")
    feas = _keys("feasibility", data.get("feasibility") or {}, {"dt", "min_relative"})
    feasibility = {
        "dt": _number("feasibility", "dt", feas.get("dt", 1e-3), positive=True),
        "min_relative": _number(
            "feasibility", "min_relative", feas.get("min_relative", 0.1), positive=True
        ),
    }
    reference = _reference(data.get("reference"))
    x0 = _initial_state(data.get("initial_state"), plant_params, problem, reference)
    try:
        state_to_internal(x0, plant_params.l)
    except ValueError as exc:
        raise ScenarioError(f"initial_state: {exc}") from exc
    return Scenario(
        name=str(data.get("name", name)),
        problem=problem,
        duration=duration,
        plant_params=plant_params,
        controller_params=controller_params,
        laws=laws,
        cascade=cascade,
        gains=_gains(problem, laws, data.get("gains")),
        reference=reference,
        x0=x0,
        integrator=integ,
        log_period=log_period,
        animation=bool(out.get("animation", False)),
        min_alignment=min_alignment,
        feasibility=feasibility,
        source=data,
    )
