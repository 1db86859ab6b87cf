"""Scenario files: everything a closed-loop run needs, validated before anything runs.

A scenario is pure data (YAML or a mapping) checked against ``SCHEMA``, the one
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

from rodlift_drake.errors import RodliftError, ScenarioError
from rodlift_drake.model.embedding import hover_state, state_to_internal
from rodlift_drake.model.functions import flatness_function, transform_functions
from rodlift_drake.model.gains import LAWS, LOOP_FIELDS, gains_vector, paper_gains, paper_laws
from rodlift_drake.model.plant import flat_output_offset
from rodlift_drake.model.robust import OFF, ROBUST_FIELDS, ROBUST_SIZE, RobustSpec
from rodlift_drake.model.robust import initial_state as robust_initial_state
from rodlift_drake.params import UNITS, Params, paper
from rodlift_drake.reference import (
    PAPER_TILT_DEG,
    HoverReference,
    PaperReference,
    Reference,
    check_reference,
)
from rodlift_drake.schema import (
    Field,
    Section,
    Switch,
    Variant,
    load_yaml,
    plain_data,
    resolve_section,
)

PROBLEMS = ("manipulator", "slung")
ENGINES = ("diagram", "fused")
#: Drake integrators by their ``ResetIntegratorFromFlags`` names; those in
#: ``FIXED_STEP_SCHEMES`` have no error control (fixed step = ``max_step``).
FIXED_STEP_SCHEMES = ("runge_kutta2",)
INTEGRATORS = (
    "runge_kutta2",
    "runge_kutta3",
    "runge_kutta5",
    "bogacki_shampine3",
    "radau3",
    "implicit_euler",
)
#: ``feasibility.dt`` must resolve the reference: at most its shortest time scale
#: (a period, a segment) divided by this.
FEASIBILITY_SAMPLES_PER_SCALE = 20
#: The largest log a run may keep in memory.
MAX_LOG_SAMPLES = 2_000_000


# --- defaults that depend on other keys -----------------------------------------


def _plant_default(name: str):
    def default(ctx: dict, _siblings: dict) -> Any:
        value = paper(ctx["problem"]).as_dict()
        if name == "J":
            return [value["Jxx"], value["Jyy"], value["Jzz"]]
        return value[name]

    return default


def _controller_default(name: str):
    def default(ctx: dict, _siblings: dict) -> Any:
        return copy.deepcopy(ctx["plant"][name])

    return default


def _law_default(loop: str):
    return lambda ctx, _s: paper_laws(ctx["problem"])[loop]


def _gain_default(loop: str, name: str):
    def default(ctx: dict, _siblings: dict) -> float:
        laws = {k: ctx["laws"][k] for k in ("uav_attitude", "rod_axis")}
        return paper_gains(ctx["problem"], laws)[loop][name]

    return default


def _mass_bounds(ctx: dict, _siblings: dict) -> list[float]:
    m = ctx["controller_model"]["m"]
    return [0.25 * m, 4.0 * m]


def _offset_bounds(ctx: dict, _siblings: dict) -> list[float]:
    c = ctx["controller_model"]
    k = flat_output_offset(c["m"], c["jxy"], c["l"])
    return [0.25 * k, 4.0 * k]


def _accuracy_default(_ctx: dict, siblings: dict) -> float | None:
    return None if siblings["scheme"] in FIXED_STEP_SCHEMES else 1e-10


# --- the schema -------------------------------------------------------------------

_PARAM_DOC = {
    "m": "rod mass",
    "M": "UAV mass",
    "jxy": "rod inertia about its transverse axes, j = diag(jxy, jxy, jzz) (1)",
    "jzz": "rod inertia about its own axis",
    "J": "UAV inertia diag(Jxx, Jyy, Jzz)",
    "l": "distance between the centres of mass (joint at the UAV's centre of mass)",
    "g": "gravity",
}


def _params_section(default_of, doc: str, preset: bool) -> Section:
    keys: dict[str, Any] = {}
    if preset:
        keys["preset"] = Field(
            "choice", "paper", "constants every omitted key takes", choices=("paper",)
        )
    for name in ("m", "M", "jxy", "jzz", "J", "l", "g"):
        if name == "J":
            keys[name] = Field(
                "vector",
                default_of(name),
                _PARAM_DOC[name],
                "kg.m2",
                size=3,
                default_doc="the paper's (0.01, 0.01, 0.2)" if preset else "the plant's",
            )
        else:
            keys[name] = Field(
                "number",
                default_of(name),
                _PARAM_DOC[name],
                UNITS[name],
                above=0.0,
                default_doc="the paper's (Sec. 7; l = 0.5 m for manipulator, 0.9 m for slung)"
                if preset
                else "the plant's",
            )
    return Section(keys, doc)


_GAIN_KEY_DOC = {
    "kp": "proportional gain",
    "kv": "velocity gain",
    "sp": "saturation level of the position term",
    "sv": "saturation level of the velocity term",
    "beta": "weight of the Lyapunov cross term (PD and double integrator)",
    "kd": "rate gain",
    "kVp": "backstepping: weight of the alignment term of V",
    "kVd": "backstepping: weight of the rate term of V",
    "k_psi": "yaw-rate damping",
    "k_spin": "rod spin damping (problem 1)",
}
_GAIN_DOC = {
    "position": "bounded double integrator of the tracked point: u = -kp sigma(e; sp) "
    "- kv sigma(e'; sv); beta weighs the cross term of its Lyapunov function",
    "uav_attitude": "the UAV thrust axis n on S^2 (backstepping: kp, kd, kVp, kVd; PD: kp, kd, "
    "beta)",
    "rod_axis": "the rod axis r on S^2 (same keys as uav_attitude)",
    "yaw": "tau_psi = -k_psi e3^T Omega (Remark 13)",
    "spin": "problem 1: the axial joint torque -k_spin jzz e3^T omega damps the rod's spin "
    "(Proposition 1); 0 in the paper",
}

SCHEMA = Section(
    {
        "name": Field(
            "string",
            lambda ctx, _s: ctx.get("_name", "scenario"),
            "name of the run (summary.json, figure titles)",
            default_doc="the file's stem",
        ),
        "description": Field("string", "", "free text"),
        "problem": Field(
            "choice",
            None,
            "manipulator: problem 1 (joint torque, Sec. 5); slung: problem 2 "
            "(no joint torque, Sec. 6)",
            choices=PROBLEMS,
            required=True,
        ),
        "duration": Field("number", None, "simulated time", "s", above=0.0, required=True),
        "engine": Field(
            "choice",
            "diagram",
            "diagram: the modular Drake Diagram of Fig. 4; fused: the whole "
            "closed loop as one compiled function (much faster, same results)",
            choices=ENGINES,
        ),
        "plant": _params_section(_plant_default, "the true constants of the plant", True),
        "controller_model": _params_section(
            _controller_default,
            "the constants the controller believes (a mismatch study changes some of them)",
            False,
        ),
        "laws": Section(
            {
                "uav_attitude": Field(
                    "choice",
                    _law_default("uav_attitude"),
                    "law of the UAV thrust axis",
                    choices=LAWS,
                    default_doc="manipulator: backstepping; slung: pd",
                ),
                "rod_axis": Field(
                    "choice",
                    _law_default("rod_axis"),
                    "law of the rod axis",
                    choices=LAWS,
                    default_doc="manipulator: backstepping; slung: pd",
                ),
                "cascade": Field(
                    "boolean",
                    True,
                    "backstepping: couple the attitude loop back "
                    "to the position loop's Lyapunov function",
                ),
            },
            "control laws of the two unit-vector loops",
        ),
        "gains": Section(
            {
                loop: Section(
                    {
                        name: Field(
                            "number",
                            _gain_default(loop, name),
                            _GAIN_KEY_DOC[name],
                            default_doc="the authors' value",
                        )
                        for name in names
                    },
                    _GAIN_DOC[loop],
                )
                for loop, names in LOOP_FIELDS.items()
            },
            "overrides of the authors' gains",
        ),
        "reference": Variant(
            {
                "paper": Section(
                    {
                        "radius": Field("number", 2.0, "radius of the circle", "m", minimum=0.0),
                        "height": Field("number", 0.2, "mean height z0", "m"),
                        "z_amplitude": Field("number", 0.2, "vertical amplitude", "m", minimum=0.0),
                        "period": Field(
                            "number", 8.0, "period of the circle", "s", above=0.0, allow_inf=True
                        ),
                        "z_period": Field(
                            "number",
                            4.0,
                            "period of the vertical oscillation",
                            "s",
                            above=0.0,
                            allow_inf=True,
                        ),
                        "tilt_deg": Field(
                            "number",
                            PAPER_TILT_DEG,
                            "tilt of r* from vertical (the printed formula's is arccos(sqrt(3/7)))",
                            "deg",
                        ),
                        "phase_deg": Field("number", 0.0, "phase of the circle at t = 0", "deg"),
                        "center_xy": Field(
                            "vector", [0.0, 0.0], "centre of the circle", "m", size=2
                        ),
                    },
                    "p*(t) = (cx + R cos th, cy + R sin th, z0 + A cos(2 pi t/Tz)), "
                    "th = 2 pi t/T + phi; r*(t) = (-sin a sin th, sin a cos th, cos a)",
                ),
                "hover": Section(
                    {
                        "position": Field("vector", [0.0, 0.0, 0.0], "p*", "m", size=3),
                        "axis": Field(
                            "vector", [0.0, 0.0, 1.0], "r* (normalised; non-zero)", size=3
                        ),
                    },
                    "constant p*, r*",
                ),
            },
            "paper",
            "the reference trajectory p*(t), r*(t)",
        ),
        "feasibility": Section(
            {
                "dt": Field(
                    "number",
                    1e-3,
                    "grid of the check, at most the run's duration and "
                    f"1/{FEASIBILITY_SAMPLES_PER_SCALE} of the reference's shortest time "
                    "scale",
                    "s",
                    above=0.0,
                ),
                "min_relative": Field(
                    "number",
                    0.1,
                    "margins (32b), (62b), (62c) must stay "
                    "above this fraction of their hover values",
                    above=0.0,
                    below=1.0,
                ),
            },
            "the reference check before a run",
        ),
        "initial_state": Variant(
            {
                "paper": Section(
                    {
                        "rod_tilt_deg": Field(
                            "number",
                            0.0,
                            "tilt of the rod axis from vertical",
                            "deg",
                            minimum=-180.0,
                            below=180.0,
                        ),
                        "uav_tilt_deg": Field(
                            "number",
                            0.0,
                            "tilt of the UAV thrust axis from vertical",
                            "deg",
                            minimum=-180.0,
                            below=180.0,
                        ),
                        "tilt_azimuth_deg": Field(
                            "number", 0.0, "direction of both tilts, from the x axis", "deg"
                        ),
                    },
                    "x(0) = (0, I, l e3, I, 0, 0, 0, 0) (Sec. 7): rod centre of mass at the "
                    "origin, UAV above it at the joint, at rest; optionally tilted",
                ),
                "rest": Section(
                    {
                        "rod_position": Field(
                            "vector", [0.0, 0.0, 0.0], "rod centre of mass", "m", size=3
                        ),
                        "rod_axis": Field("vector", [0.0, 0.0, 1.0], "rod axis (non-zero)", size=3),
                        "uav_axis": Field(
                            "vector", [0.0, 0.0, 1.0], "UAV thrust axis (non-zero)", size=3
                        ),
                        "rod_spin": Field("number", 0.0, "e3^T omega", "rad/s"),
                    },
                    "both bodies at rest with the given axes",
                ),
                "equilibrium": Section(
                    {"rod_spin": Field("number", 0.0, "e3^T omega", "rad/s")},
                    "on the stable equilibrium [x]*_{+,+}(0) of the reference (plant constants)",
                ),
                "full": Section(
                    {
                        "x": Field(
                            "vector",
                            None,
                            "the 36-number state (4), rotations row-major",
                            size=36,
                            required=True,
                        )
                    },
                    "any state (rotations within 1e-6 of orthonormal, joint constraint to 1e-6)",
                ),
            },
            "paper",
            "the plant's initial state",
        ),
        "integrator": Section(
            {
                "scheme": Field(
                    "choice",
                    "runge_kutta5",
                    "Drake integrator (runge_kutta2: fixed step max_step, no error control)",
                    choices=INTEGRATORS,
                ),
                "accuracy": Field(
                    "number",
                    _accuracy_default,
                    "target accuracy of the error-controlled schemes (refused for runge_kutta2)",
                    above=0.0,
                    below=1.0,
                    default_doc="1e-10 (none for runge_kutta2)",
                ),
                "max_step": Field(
                    "number", 0.01, "largest step (the step of runge_kutta2)", "s", above=0.0
                ),
            },
            "how the diagram engine integrates",
        ),
        "output": Section(
            {
                "log_period": Field(
                    "number", 0.01, "sampling of log.csv, at most the duration", "s", above=0.0
                ),
                "animation": Field("boolean", False, "also write animation.html (Meshcat)"),
            },
            "what a run writes",
        ),
        "robust": Section(
            {
                "cross_weight": Field(
                    "number",
                    1.0,
                    "with a robust part on: the weight of the cross term of the position "
                    "loop's Lyapunov function (the paper's beta is 0.1), which sets how fast "
                    "the position error drives the integral and the estimate; below kv",
                    above=0.0,
                ),
                "integral": Switch(
                    {
                        "k": Field(
                            "number",
                            4.0,
                            "gain of the position integral's force",
                            "1/s2",
                            above=0.0,
                        ),
                        "s": Field(
                            "number", 0.6, "saturation of the position integral", "m", above=0.0
                        ),
                        "leak": Field(
                            "number",
                            1.0,
                            "leak of the integral beyond its bound (against windup)",
                            minimum=0.0,
                        ),
                        "bound": Field("number", 2.0, "where the leak starts", "m", above=0.0),
                        "rod_k": Field(
                            "number",
                            200.0,
                            "problem 1: gain of the rod axis's S^2 "
                            "integral (its torque is rod_k/kVd sigma)",
                            above=0.0,
                        ),
                        "rod_s": Field(
                            "number", 2.0, "problem 1: its saturation", "rad", above=0.0
                        ),
                        "rod_leak": Field("number", 1.0, "problem 1: its leak", minimum=0.0),
                        "rod_bound": Field(
                            "number", 5.0, "problem 1: where its leak starts", "rad", above=0.0
                        ),
                    },  # fmt: skip
                    "bounded integral action on the position loop and (problem 1) the rod axis",
                ),
                "estimation": Switch(
                    {
                        "gamma": Field(
                            "number",
                            0.05,
                            "adaptation gain of the thrust scale",
                            "s3/m2",
                            above=0.0,
                        ),
                        "leak": Field(
                            "number", 10.0, "projection back into the bounds", minimum=0.0
                        ),
                        "bounds": Field(
                            "vector",
                            _mass_bounds,
                            "the rod mass's bounds [m_min, m_max] (projection)",
                            "kg",
                            size=2,
                            default_doc="0.25 and 4 times controller_model.m",
                        ),
                        "offset_gamma": Field(
                            "number",
                            200.0,
                            "problem 2: adaptation gain of the tracked point's offset "
                            "k = jxy/(l m), estimated from the rod's Euler equation",
                            "s3",
                            above=0.0,
                        ),
                        "offset_sigma": Field(
                            "number",
                            0.001,
                            "problem 2: pull of the offset's estimate back to its prior "
                            "where nothing excites it (hover)",
                            "1/s",
                            minimum=0.0,
                        ),
                        "offset_filter": Field(
                            "number",
                            2.0,
                            "problem 2: bandwidth of the filter that spares the offset's "
                            "estimate the accelerations",
                            "1/s",
                            above=0.0,
                        ),
                        "offset_bounds": Field(
                            "vector",
                            _offset_bounds,
                            "problem 2: the offset's bounds [k_min, k_max] (projection)",
                            "m",
                            size=2,
                            default_doc="0.25 and 4 times the controller's jxy/(l m)",
                        ),
                    },  # fmt: skip
                    "online estimate of the thrust scale, hence of the rod mass, used by every "
                    "block (certainty equivalence)",
                ),
            },
            "robust tracking of a rod of unknown mass (both parts off: the paper's controller)",
        ),
        "guards": Section(
            {
                "min_alignment": Field(
                    "number",
                    0.05,
                    "problem 2: stop when r^T n falls below this (U^cl (56) is undefined at 0)",
                    above=0.0,
                    below=1.0,
                ),
                "max_position_error_m": Field(
                    "number",
                    50.0,
                    "stop when the tracked point is farther than this from its reference",
                    "m",
                    above=0.0,
                    allow_inf=True,
                ),
                "max_speed_m_s": Field(
                    "number",
                    50.0,
                    "stop when the rod or the UAV moves faster than this",
                    "m/s",
                    above=0.0,
                    allow_inf=True,
                ),
                "max_body_rate_rad_s": Field(
                    "number",
                    100.0,
                    "stop when a body angular velocity exceeds this (the rod's spin about its "
                    "own axis excluded)",
                    "rad/s",
                    above=0.0,
                    allow_inf=True,
                ),
                "min_step_s": Field(
                    "number",
                    1e-9,
                    "stop when the error-controlled integrator needs steps shorter than this "
                    "(a collapsing step)",
                    "s",
                    minimum=0.0,
                ),
                "max_wall_s": Field(
                    "number",
                    600.0,
                    "stop when the run has taken this much wall-clock time",
                    "s",
                    above=0.0,
                    allow_inf=True,
                ),
            },
            "conditions that stop a run (the partial logs are kept, summary.json says "
            "aborted with the reason, exit code 3)",
        ),
    }
)


# --- the validated scenario -------------------------------------------------------


@dataclass
class Scenario:
    """A validated scenario (see ``SCHEMA``)."""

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
    resolved: dict[str, Any] = field(default_factory=dict)

    @property
    def min_alignment(self) -> float:
        return self.guards["min_alignment"]

    def xi0(self) -> np.ndarray:
        """The controller state's initial value (empty without robust parts)."""
        return np.array(robust_initial_state(self.problem, self.robust), dtype=float)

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
        )


def _params(section: str, values: dict[str, Any]) -> Params:
    data = {k: v for k, v in values.items() if k != "preset"}
    try:
        return Params.from_mapping(data)
    except ValueError as exc:
        raise ScenarioError(f"{section}: {exc}") from exc


def _reference(data: dict[str, Any]) -> Reference:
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


def _tilted(tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    return np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])


def _rest_state(params: Params, p: np.ndarray, r: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Both bodies at rest, rod centre of mass at p, axes r and n: the rest point of
    problem 1's y mapped by its h (24b)."""
    p_cm = p + params.l * params.M / (params.m + params.M) * r
    zero = np.zeros(3)
    y = np.concatenate([p_cm, zero, n, zero, r, zero])
    return np.asarray(transform_functions("manipulator")["h"](y, params.vector())).reshape(-1)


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
            r, n = _tilted(data["rod_tilt_deg"], az), _tilted(data["uav_tilt_deg"], az)
            x = _rest_state(params, np.zeros(3), r, n)
    elif kind == "equilibrium":
        try:
            jet = reference.jet_vector(problem, 0.0)
        except RodliftError as exc:
            raise ScenarioError(f"initial_state (equilibrium): {exc}") from exc
        y = np.asarray(flatness_function(problem, 1, 1)(jet, params.vector())[0]).reshape(-1)
        x = np.asarray(transform_functions(problem)["h"](y, params.vector())).reshape(-1)
    else:  # rest
        x = _rest_state(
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


def _robust(data: dict[str, Any], controller: Params) -> tuple[RobustSpec, np.ndarray]:
    integral, estimation = data["integral"], data["estimation"]
    m_min, m_max = estimation["bounds"]
    if estimation["enabled"] and not 0 < m_min < controller.m < m_max:
        raise ScenarioError(
            f"robust.estimation.bounds = [{m_min:g}, {m_max:g}] kg must satisfy "
            f"0 < m_min < controller_model.m = {controller.m:g} < m_max"
        )
    k_min, k_max = estimation["offset_bounds"]
    k_c = flat_output_offset(controller.m, controller.jxy, controller.l)
    if estimation["enabled"] and not 0 < k_min < k_c < k_max:
        raise ScenarioError(
            f"robust.estimation.offset_bounds = [{k_min:g}, {k_max:g}] m must satisfy "
            f"0 < k_min < jxy/(l m) = {k_c:g} m of controller_model < k_max"
        )
    values = {
        "cross_weight": data["cross_weight"],
        **{f"integral.{k}": integral[k] for k in integral if k != "enabled"},
        "estimation.gamma": estimation["gamma"],
        "estimation.leak": estimation["leak"],
        "estimation.m_min": m_min,
        "estimation.m_max": m_max,
        **{
            f"estimation.offset_{k}": estimation[f"offset_{k}"]
            for k in ("gamma", "sigma", "filter")
        },
        "estimation.offset_min": k_min,
        "estimation.offset_max": k_max,
    }
    gains = np.array([float(values[name]) for name in ROBUST_FIELDS])
    return RobustSpec(integral["enabled"], estimation["enabled"]), gains


def _read(scenario: str | Path | dict[str, Any]) -> tuple[dict[str, Any], str]:
    if isinstance(scenario, (str, Path)):
        path = Path(scenario)
        if not path.is_file():
            raise ScenarioError(f"scenario file not found: {path}")
        data = load_yaml(path)
        if not isinstance(data, dict):
            raise ScenarioError(f"{path}: expected a mapping of keys, got {type(data).__name__}")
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
        reference = _reference(res["reference"])
    _check_consistency(raw, res, reference)
    problem = res["problem"]
    plant_params = _params("plant", res["plant"])
    controller_params = _params("controller_model", res["controller_model"])
    laws = {k: res["laws"][k] for k in ("uav_attitude", "rod_axis")}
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
        resolved=res,
    )


__all__ = ["SCHEMA", "Scenario", "ScenarioError", "load_scenario"]
