"""The scenario schema: every key of a scenario file with its type, default, unit and
meaning (``SCHEMA``), and the defaults that depend on other keys (the paper's
constants, gains and laws of the chosen problem). The reference documentation's
scenario page is generated from this table; ``rodlift_drake.scenario`` validates
against it. Pure data: nothing here imports Drake.
"""

from __future__ import annotations

import copy
from typing import Any

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.estimator import DEFAULT_PROCESS
from rodlift_drake.model.gains import LAWS, LOOP_FIELDS, paper_gains, paper_laws
from rodlift_drake.model.plant import flat_output_offset
from rodlift_drake.model.problems import PROBLEMS as PROBLEM_OBJECTS
from rodlift_drake.model.vehicle import LAYOUTS
from rodlift_drake.model.vehicle import PRESETS as VEHICLE_PRESETS
from rodlift_drake.model.wind import LEVELS as WIND_LEVELS
from rodlift_drake.obstacles import bodies_section, obstacles_field
from rodlift_drake.params import UNITS, paper
from rodlift_drake.reference import PAPER_TILT_DEG
from rodlift_drake.schema import Field, Optional, Section, Switch, Variant
from rodlift_drake.waypoints import ENDS as WAYPOINT_ENDS

PROBLEMS = tuple(PROBLEM_OBJECTS)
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


def _uav_mass_bounds(ctx: dict, _siblings: dict) -> list[float]:
    M = ctx["controller_model"]["M"]
    return [0.5 * M, 2.0 * M]


def _offset_bounds(ctx: dict, _siblings: dict) -> list[float]:
    c = ctx["controller_model"]
    k = flat_output_offset(c["m"], c["jxy"], c["l"])
    return [0.25 * k, 4.0 * k]


def _sensor_default(name: str):
    def default(ctx: dict, _siblings: dict) -> float | None:
        sensors = ctx.get("sensors")
        if sensors is None or not sensors.get(name, 0.0) > 0.0:
            raise ScenarioError(
                f"estimator.noise.{name}: missing; its default is sensors.{name}, which "
                "is absent or 0 (the gain weighs every measurement by its deviation)"
            )
        return float(sensors[name])

    return default


def _accuracy_default(_ctx: dict, siblings: dict) -> float | None:
    return None if siblings["scheme"] in FIXED_STEP_SCHEMES else 1e-10


# --- the schema -------------------------------------------------------------------

#: One point of a ``waypoints`` reference.
_WAYPOINT = Section(
    {
        "t": Field("number", None, "time of the point", "s", required=True),
        "p": Field("vector", None, "p* at t", "m", size=3, required=True),
        "r": Field("vector", None, "problem 1: r* at t (normalised; optional)", size=3),
    },
    "a point of the reference",
)

#: One control point of a ``bspline`` reference.
_CONTROL_POINT = Section(
    {
        "p": Field("vector", None, "the control point of p*", "m", size=3, required=True),
        "r": Field("vector", None, "problem 1: the control point of the axis curve d", size=3),
    },
    "a control point of the reference's B-splines",
)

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


def _preset(key: str):
    return lambda ctx, _siblings: VEHICLE_PRESETS[ctx["preset"]][key]


_ROTOR_KEYS = (
    ("arm_m", "distance of each rotor from the UAV's centre of mass (> 0)", "m"),
    ("torque_per_thrust_m", "rotor drag torque per unit thrust, k_m / k_f (> 0)", "m"),
    ("thrust_min_N", "least thrust of one rotor", "N"),
    ("thrust_max_N", "largest thrust of one rotor (above thrust_min_N)", "N"),
    ("time_constant_s", "first-order lag of each motor's thrust (0: none)", "s"),
)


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
                "recovery": Field(
                    "boolean",
                    False,
                    "the recovery law for a larger region of attraction: wider position "
                    "saturations and, in problem 2, a gain schedule of the UAV attitude "
                    "loop (pd) far from its goal (docs: theory/recovery); false keeps "
                    "the paper's law",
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
                "waypoints": Section(
                    {
                        "points": Field(
                            "records",
                            None,
                            "the points the curves pass through, at least 2, times strictly "
                            "increasing: `t` (s) the time, `p` (m) p* there (problem 1: the "
                            "centre of mass of rod and UAV; problem 2: the tracked point), `r` "
                            "problem 1 "
                            "only and optional at a point: the rod axis r* there (normalised; "
                            "non-zero)",
                            required=True,
                            item=_WAYPOINT,
                        ),
                        "ends": Field(
                            "choice",
                            "rest",
                            "rest: every derivative the problem needs (4; problem 2: 6) is "
                            "zero at the first and last point and the reference holds still "
                            "before and after them; free: no end conditions, the reference "
                            "exists between the first and last time only",
                            choices=WAYPOINT_ENDS,
                        ),
                    },
                    "minimum-snap splines through the points: "
                    "p* and the axis curve d (r* = d/|d|) are C^4 (problem 2: p* C^6) and "
                    "minimise the integrated squared snap",
                ),
                "bspline": Section(
                    {
                        "order": Field(
                            "integer",
                            None,
                            "Drake's order of the basis, degree + 1 (problem 1 needs 6 or "
                            "more, problem 2 8 or more, for C^4 and C^6 at simple knots)",
                            required=True,
                            minimum=1,
                        ),
                        "knots": Field(
                            "vector",
                            None,
                            "the knot vector, non-decreasing, len(control_points) + order long "
                            "(or give span)",
                            "s",
                        ),
                        "span": Field(
                            "vector",
                            None,
                            "[t0, t1]: Drake's clamped uniform knots over it, instead of knots",
                            "s",
                            size=2,
                        ),
                        "control_points": Field(
                            "records",
                            None,
                            "one per basis function: `p` (m) of p*, `r` problem 1 only and "
                            "required: of the axis curve d (r* = d/|d|)",
                            required=True,
                            item=_CONTROL_POINT,
                        ),
                    },
                    "p* and (problem 1) the axis curve d as Drake BsplineTrajectory curves; the "
                    "run must lie within their span",
                ),
                "samples": Section(
                    {
                        "file": Field(
                            "string",
                            None,
                            "CSV with a header row and columns t, p_x, p_y, p_z (problem 1 "
                            "also r_x, r_y, r_z), times strictly increasing; a relative path "
                            "is taken from the scenario file's folder",
                            required=True,
                        ),
                        "knot_spacing_s": Field(
                            "number",
                            0.5,
                            "spacing of the fitted spline's knots: larger follows less noise",
                            "s",
                            above=0.0,
                        ),
                        "tolerance_m": Field(
                            "number",
                            0.01,
                            "a fit farther than this from any sample's p is refused",
                            "m",
                            above=0.0,
                        ),
                    },
                    "a least-squares B-spline of degree K + 2 (C^(K+1)) through timed samples; "
                    "the run must lie within their times",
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
                "rotor_margin_N": Field(
                    "number",
                    0.0,
                    "with a vehicle: the thrust each rotor must keep from its limits along "
                    "the reference",
                    "N",
                    minimum=0.0,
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
                "integral": Switch(
                    {
                        "bandwidth": Field(
                            "number",
                            3.0,
                            "bandwidth L of the position loop's disturbance observer (its "
                            "pole, decoupled from the paper's loop)",
                            "1/s",
                            above=0.0,
                        ),
                        "rod_bandwidth": Field(
                            "number",
                            4.0,
                            "bandwidth of the rod's angular-velocity observer (problem 1's "
                            "joint-torque loop; problem 2's rod axis, the thrust direction)",
                            "1/s",
                            above=0.0,
                        ),
                        "held_bandwidth": Field(
                            "number",
                            0.0,
                            "the laws take the position observer's estimate as a held "
                            "disturbance through a filter of this bandwidth (0: at once); "
                            "a sampled controller with the delay predictor needs it",
                            "1/s",
                            minimum=0.0,
                        ),
                    },  # fmt: skip
                    "integral action as disturbance observers on the position loop and "
                    "the rod axis",
                ),
                "estimation": Switch(
                    {
                        "filter": Field(
                            "number",
                            2.0,
                            "bandwidth of the filter that spares the mass estimate the "
                            "accelerations",
                            "1/s",
                            above=0.0,
                        ),
                        "gamma_total": Field(
                            "number",
                            0.05,
                            "adaptation gain of the total mass m + M (gravity excites it)",
                            "s2/kg",
                            above=0.0,
                        ),
                        "gamma_split": Field(
                            "number",
                            200.0,
                            "adaptation gain of the split, the rod mass m (excited where "
                            "the rod's axis accelerates, and in problem 1 where the joint "
                            "holds the rod tilted)",
                            "s2/kg",
                            above=0.0,
                        ),
                        "rate_cap": Field(
                            "number",
                            20.0,
                            "the normalisation's cap on each estimate's adaptation rate",
                            "1/s",
                            above=0.0,
                        ),
                        "sigma": Field(
                            "number",
                            0.001,
                            "pull of the split (the rod mass) back to its prior where nothing "
                            "excites it (hover)",
                            "1/s",
                            minimum=0.0,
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
                        "uav_bounds": Field(
                            "vector",
                            _uav_mass_bounds,
                            "the UAV mass's bounds [M_min, M_max] (projection)",
                            "kg",
                            size=2,
                            default_doc="0.5 and 2 times controller_model.M",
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
                        "smoothing": Field(
                            "number",
                            0.0,
                            "bandwidth of a second filter stage on the estimates' "
                            "regressors, against measurement noise (0: none, the "
                            "first stage only)",
                            "1/s",
                            minimum=0.0,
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
                    "online estimates of the masses m and M (problem 2 also the offset "
                    "jxy/(l m)) from the bodies' equations, used by every block (certainty "
                    "equivalence)",
                ),
            },
            "robust tracking of a rod and a UAV of uncertain masses (both parts off: the "
            "paper's controller)",
        ),
        "vehicle": Optional(
            Section(
                {
                    "preset": Field(
                        "choice",
                        "carrier_1_7kg",
                        "vehicle class whose numbers every omitted key takes",
                        choices=tuple(VEHICLE_PRESETS),
                    ),
                    "rotors": Section(
                        {
                            "layout": Field(
                                "choice",
                                _preset("layout"),
                                "x: rotor 1 at 45 deg from body x; plus: rotor 1 on body x "
                                "(then every 90 deg, counter-clockwise)",
                                choices=tuple(LAYOUTS),
                                default_doc="the preset's",
                            ),
                            **{
                                key: Field(
                                    "number",
                                    _preset(key),
                                    doc,
                                    unit,
                                    minimum=0.0,
                                    default_doc="the preset's",
                                )
                                for key, doc, unit in _ROTOR_KEYS
                            },
                        },
                        "the four rotors: geometry, thrust limits, motor lag",
                    ),
                    "lag_compensation": Field(
                        "boolean",
                        True,
                        "the controller leads its rotor wrench by the motors' time constant "
                        "(w + T w', w' its exact rate along the loop, from the rotors' "
                        "measured thrusts), so that the lagged rotors make the wrench it wants",
                    ),
                    "thrust_feedback": Field(
                        "number",
                        0.0,
                        "gain K of the lag compensation on the rotors' measured thrust error: "
                        "the allocation is given w + T w' + K (w - A f), which divides what a "
                        "wrong prediction of w' leaves by 1 + K (docs: guides/vehicle); "
                        "needs the lag compensation",
                        minimum=0.0,
                    ),
                    "joint": Optional(
                        Section(
                            {
                                "torque_max_Nm": Field(
                                    "number",
                                    _preset("joint_torque_max_Nm"),
                                    "limit of the joint motor's torque, per axis",
                                    "N.m",
                                    above=0.0,
                                    allow_inf=True,
                                    default_doc="the preset's",
                                )
                            },
                            "problem 1 (manipulator) only: the joint motor; absent, the "
                            "preset's limit",
                        )
                    ),
                },
                "the real vehicle: rotors with limits and lag, the joint motor's limit; "
                "absent, the paper's ideal vehicle (the wrench acts as commanded)",
            )
        ),
        "sensors": Optional(
            Section(
                {
                    "seed": Field("integer", 0, "seed of the noise sequence", minimum=0),
                    "position_m": Field(
                        "number",
                        0.0,
                        "standard deviation of the white noise on p and P, per axis",
                        "m",
                        minimum=0.0,
                    ),
                    "velocity_m_s": Field(
                        "number",
                        0.0,
                        "standard deviation of the white noise on v and V, per axis",
                        "m/s",
                        minimum=0.0,
                    ),
                    "attitude_rad": Field(
                        "number",
                        0.0,
                        "standard deviation, per axis, of the small rotation exp(S(delta)) "
                        "that multiplies r and R (about a random axis)",
                        "rad",
                        minimum=0.0,
                    ),
                    "body_rate_rad_s": Field(
                        "number",
                        0.0,
                        "standard deviation of the white noise on omega and Omega, per axis",
                        "rad/s",
                        minimum=0.0,
                    ),
                    "rate_hz": Field(
                        "number",
                        1000.0,
                        "rate of the noise samples, each held until the next",
                        "Hz",
                        above=0.0,
                    ),
                },
                "measurement noise on the state the controller reads (the metrics stay on "
                "the true state); absent, the controller reads the exact state",
            )
        ),
        "wind": Optional(
            Section(
                {
                    "mean_m_s": Field(
                        "vector",
                        [0.0, 0.0, 0.0],
                        "mean wind velocity, inertial frame",
                        "m/s",
                        size=3,
                    ),
                    "turbulence": Field(
                        "choice",
                        "none",
                        "Dryden turbulence (MIL-F-8785C low altitude) at the UAV's initial "
                        "height (at least 10 ft): none, light, moderate or severe",
                        choices=WIND_LEVELS,
                    ),
                    "seed": Field("integer", 0, "seed of the turbulence", minimum=0),
                    "drag": Section(
                        {
                            "uav_m2": Field(
                                "number", 0.0, "drag area C_d A of the UAV", "m2", minimum=0.0
                            ),
                            "rod_m2": Field(
                                "number", 0.0, "drag area C_d A of the rod", "m2", minimum=0.0
                            ),
                        },
                        "quadratic drag -1/2 rho C_d A |v_rel| v_rel at each body's centre "
                        "of mass, v_rel its velocity relative to the air",
                    ),
                    "air_density_kg_m3": Field(
                        "number", 1.225, "air density rho", "kg/m3", above=0.0
                    ),
                    "rate_hz": Field(
                        "number",
                        100.0,
                        "rate of the turbulence samples, each held until the next",
                        "Hz",
                        above=0.0,
                    ),
                },  # fmt: skip
                "wind (mean plus turbulence) and the drag it makes on the UAV and the rod; "
                "absent, still air",
            )
        ),
        "control": Optional(
            Section(
                {
                    "rate_hz": Field(
                        "number",
                        250.0,
                        "rate of the flight computer: the controller (and, with a vehicle, "
                        "the allocation and the lag compensation) computed at each sample, "
                        "the command held until the next (zero-order hold)",
                        "Hz",
                        above=0.0,
                    ),
                    "delay_s": Field(
                        "number",
                        0.0,
                        "computation and transport delay from the sample to the actuators "
                        "(it may exceed one period; any value, not rounded to periods)",
                        "s",
                        minimum=0.0,
                    ),
                    "hold": Field(
                        "choice",
                        "zero",
                        "zero: each command held; first: extrapolated along the last two "
                        "commands' slope (first-order hold)",
                        choices=("zero", "first"),
                    ),
                    "predict": Field(
                        "boolean",
                        False,
                        "compute each command at the state the controller's model predicts "
                        "for the middle of its hold, delay + half a period ahead, from the "
                        "commands already sent",
                    ),
                },
                "the sampled-data controller; absent, the continuous controller",
            )
        ),
        "estimator": Optional(
            Section(
                {
                    "translation": Field(
                        "number",
                        DEFAULT_PROCESS["translation"],
                        "process noise of the rod's position and velocity: the density q "
                        "of the white unmodelled acceleration the gain assumes on v",
                        "m/s^2/sqrt(Hz)",
                        above=0.0,
                    ),
                    "rod_rotation": Field(
                        "number",
                        DEFAULT_PROCESS["rod_rotation"],
                        "process noise of the rod's attitude and body rate: the density "
                        "of the unmodelled angular acceleration on omega",
                        "rad/s^2/sqrt(Hz)",
                        above=0.0,
                    ),
                    "uav_rotation": Field(
                        "number",
                        DEFAULT_PROCESS["uav_rotation"],
                        "process noise of the UAV's attitude and body rate (on Omega); "
                        "the smaller, the more the estimate trusts the model of the UAV's "
                        "rotation (docs: guides/conditions)",
                        "rad/s^2/sqrt(Hz)",
                        above=0.0,
                    ),
                    "coupled": Field(
                        "boolean",
                        True,
                        "true: the steady-state Kalman gain of the hover linearization, "
                        "every measurement correcting every estimate through the joint; "
                        "false: each channel's own gain (a double integrator per axis)",
                    ),
                    "noise": Section(
                        {
                            name: Field(
                                "number",
                                _sensor_default(name),
                                f"the deviation of the {what} measurements the gain is "
                                "designed for",
                                unit,
                                above=0.0,
                                default_doc=f"sensors.{name} (required without it)",
                            )
                            for name, what, unit in (
                                ("position_m", "position (p, P)", "m"),
                                ("velocity_m_s", "velocity (v, V)", "m/s"),
                                ("attitude_rad", "attitude (r, R; per axis)", "rad"),
                                ("body_rate_rad_s", "body rate (omega, Omega)", "rad/s"),
                            )
                        },
                        "the measurement deviations of the gain's design",
                    ),
                },
                "a state estimator at the sampled controller's samples (needs a control "
                "section): the model's prediction from the last estimate under the commands "
                "held, corrected towards the measurement with a steady-state Kalman gain; "
                "the controller reads the estimate. Absent, it reads the measurement",
            )
        ),
        "obstacles": obstacles_field(
            "axis-aligned boxes ({min, max}): the summary reports the bodies' least clearance "
            "to them, and the guards stop a run whose bodies hit one"
        ),
        "bodies": bodies_section(False),
        "guards": Section(
            {
                "min_clearance_m": Field(
                    "number",
                    0.0,
                    "with obstacles: stop when the rod or the UAV comes closer than this to "
                    "one (0: when they touch)",
                    "m",
                ),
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


__all__ = [
    "ENGINES",
    "FEASIBILITY_SAMPLES_PER_SCALE",
    "FIXED_STEP_SCHEMES",
    "INTEGRATORS",
    "MAX_LOG_SAMPLES",
    "PROBLEMS",
    "SCHEMA",
]
