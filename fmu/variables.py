"""The variables of the two FMUs: names, value references, causality, units, start values.

Names follow the public layouts of ``rodlift_drake`` (and the columns of ``log.csv``):

- state x (36, paper (4)): ``x.p_x .. x.p_z``, ``x.r_11 .. x.r_33`` (row-major),
  ``x.P_*``, ``x.R_11 .. x.R_33``, ``x.v_*``, ``x.omega_*`` (rod body frame),
  ``x.V_*``, ``x.Omega_*`` (UAV body frame);
- input u: ``u.U``, ``u.tau_x .. u.tau_z`` and, problem 1 only, ``u.tau_m_x .. u.tau_m_z``;
- constants (``rodlift_drake.params.FIELDS``): ``m, M, jxy, jzz, Jxx, Jyy, Jzz, l, g``;
- gains (``rodlift_drake.model.gains.GAIN_FIELDS``): ``gains.position.kp`` etc.;
- built-in reference: the paper's family (``rodlift_drake.model.references.REFERENCE_FIELDS``):
  ``reference.center_x`` etc.; or a curve reference (waypoints, B-splines; ``CurveReference``):
  ``reference.piece_<i>.start``, ``reference.piece_<i>.middle``,
  ``reference.piece_<i>.c_<p or d>_<x, y, z>_<j>`` (Taylor coefficients), ``reference.end``;
- reference jet (controller inputs, used when ``use_external_reference`` is true):
  ``jet.p_star_d{k}_{x,y,z}`` = d^k p*/dt^k, k = 0..4 (problem 1) or 0..6 (problem 2),
  and, problem 1, ``jet.r_star_d{k}_{x,y,z}`` = d^k r*/dt^k, k = 0..4;
- plant internal state z (20): ``z.p_*``, ``z.q_r_{w,x,y,z}``, ``z.q_R_{w,x,y,z}``,
  ``z.v_*``, ``z.omega_*``, ``z.Omega_*`` and derivatives ``der(z.p_x)`` etc.

Real value references are 0..n-1 in the order of ``ModelVariables``; the Boolean
``use_external_reference`` has Boolean value reference 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.embedding import INTERNAL_SLICES
from rodlift_drake.model.gains import GAIN_FIELDS
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.references import REFERENCE_FIELDS, REFERENCE_UNITS
from rodlift_drake.params import FIELDS, UNITS

# C-side roles and checks (c/rodlift_types.h)
ROLE = {
    "input": "RL_INPUT",
    "output": "RL_OUTPUT",
    "parameter": "RL_PARAMETER",
    "state": "RL_STATE",
    "derivative": "RL_DERIVATIVE",
}
VARIABILITY = {"continuous": "RL_CONTINUOUS", "fixed": "RL_FIXED", "tunable": "RL_TUNABLE"}
CHECK = {
    None: "RL_CHECK_NONE",
    "finite": "RL_CHECK_FINITE",
    "positive": "RL_CHECK_POSITIVE",
    "nonneg": "RL_CHECK_NONNEG",
    "unit": "RL_CHECK_UNIT",
}

#: Unit definitions (FMI 2.0 BaseUnit exponents) of every unit used.
UNIT_DEFINITIONS: dict[str, dict[str, int]] = {
    "m": {"m": 1},
    "s": {"s": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "m/s3": {"m": 1, "s": -3},
    "m/s4": {"m": 1, "s": -4},
    "m/s5": {"m": 1, "s": -5},
    "m/s6": {"m": 1, "s": -6},
    "m/s7": {"m": 1, "s": -7},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "1/s": {"s": -1},
    "1/s2": {"s": -2},
    "1/s3": {"s": -3},
    "1/s4": {"s": -4},
    "1/s5": {"s": -5},
    "N/s": {"kg": 1, "m": 1, "s": -3},
    "kg/m3": {"kg": 1, "m": -3},
    "m2": {"m": 2},
}
# the Taylor coefficients of a curve reference's pieces, up to degree 13 (problem 2's
# minimum-snap curves)
UNIT_DEFINITIONS.update({f"m/s{k}": {"m": 1, "s": -k} for k in range(8, 14)})
UNIT_DEFINITIONS.update({f"1/s{k}": {"s": -k} for k in range(6, 14)})

XYZ = ("x", "y", "z")
IJ = tuple(f"{i}{j}" for i in range(1, 4) for j in range(1, 4))


@dataclass
class Variable:
    name: str
    role: str  # input, output, parameter, state, derivative
    description: str
    start: float | bool | None = None
    unit: str | None = None
    variability: str = "continuous"  # continuous, fixed, tunable
    check: str | None = "finite"
    type: str = "Real"
    vr: int = -1
    index: int = -1  # 1-based ScalarVariable index
    derivative_of: str | None = None  # name of the state (derivatives)

    @property
    def causality(self) -> str:
        return {"state": "local", "derivative": "local"}.get(self.role, self.role)

    @property
    def initial(self) -> str | None:
        if self.role in ("output", "derivative"):
            return "calculated"
        if self.role in ("parameter", "state"):
            return "exact"
        return None


@dataclass
class Layout:
    """The variables of one FMU and the offsets the C code needs."""

    component: str
    problem: str
    variables: list[Variable] = field(default_factory=list)
    offsets: dict[str, int] = field(default_factory=dict)  # C macros RL_VR_* -> vr

    @property
    def reals(self) -> list[Variable]:
        return [v for v in self.variables if v.type == "Real"]

    @property
    def booleans(self) -> list[Variable]:
        return [v for v in self.variables if v.type == "Boolean"]

    def by_name(self) -> dict[str, Variable]:
        return {v.name: v for v in self.variables}

    def names(self, role: str) -> list[str]:
        return [v.name for v in self.variables if v.role == role]

    def add(self, var: Variable, macro: str | None = None) -> Variable:
        if var.type == "Real":
            var.vr = len(self.reals)
        else:
            var.vr = len(self.booleans)
        self.variables.append(var)
        var.index = len(self.variables)
        if macro is not None:
            self.offsets[macro] = var.vr
        return var

    def finish(self) -> Layout:
        """Reals first (value reference = position), then the Booleans."""
        self.variables = self.reals + self.booleans
        for i, v in enumerate(self.variables):
            v.index = i + 1
        return self


STATE_BLOCKS = (
    ("p", "rod position (centre of mass), inertial", "m", XYZ),
    ("r", "rod attitude r (rotation matrix, row-major), entry", None, IJ),
    ("P", "UAV position, inertial", "m", XYZ),
    ("R", "UAV attitude R (rotation matrix, row-major), entry", None, IJ),
    ("v", "rod velocity, inertial", "m/s", XYZ),
    ("omega", "rod angular velocity, rod body frame", "rad/s", XYZ),
    ("V", "UAV velocity, inertial", "m/s", XYZ),
    ("Omega", "UAV angular velocity, UAV body frame", "rad/s", XYZ),
)


def state_names() -> list[str]:
    return [f"x.{b}_{c}" for b, _, _, comps in STATE_BLOCKS for c in comps]


def _state_variables(role: str, x0: np.ndarray | None) -> list[Variable]:
    out, k = [], 0
    for block, desc, unit, comps in STATE_BLOCKS:
        for c in comps:
            start = None if x0 is None else float(x0[k])
            out.append(Variable(f"x.{block}_{c}", role, f"x[{k + 1}]: {desc} {c}", start, unit))
            k += 1
    return out


def input_names(problem: str) -> list[str]:
    return [f"u.{name}" for name in problem_of(problem).input_names]


def _input_variables(problem: str, role: str, start: np.ndarray | None) -> list[Variable]:
    return [
        Variable(
            f"u.{entry.name}",
            role,
            entry.description,
            None if start is None else float(start[i]),
            entry.unit,
        )
        for i, entry in enumerate(problem_of(problem).inputs)
    ]


PARAM_DESCRIPTIONS = {
    "m": "rod mass m",
    "M": "UAV mass M",
    "jxy": "rod inertia j_xy (about its 1st and 2nd axes)",
    "jzz": "rod inertia j_zz (about its axis)",
    "Jxx": "UAV inertia J_xx",
    "Jyy": "UAV inertia J_yy",
    "Jzz": "UAV inertia J_zz",
    "l": "distance joint (UAV centre of mass) to rod centre of mass",
    "g": "gravity",
}


def _param_variables(values: np.ndarray, variability: str, whose: str) -> list[Variable]:
    return [
        Variable(
            name,
            "parameter",
            f"{PARAM_DESCRIPTIONS[name]} ({whose})",
            float(values[i]),
            UNITS[name],
            variability,
            "positive",
        )
        for i, name in enumerate(FIELDS)
    ]


GAIN_LOOPS = {
    "position": "position loop (bounded double integrator of the tracked point)",
    "uav_attitude": "UAV attitude loop (on the sphere of the thrust axis)",
    "rod_axis": "rod axis loop (on the sphere of the rod axis)",
    "yaw": "UAV yaw-rate damping e3^T Omega' = -k_psi e3^T Omega (Remark 13)",
    "spin": "optional rod spin damping by the axial joint torque (problem 1; 0 in the paper)",
}


def _gain_description(name: str) -> str:
    loop, gain = name.split(".")
    return f"{GAIN_LOOPS[loop]}, gain {gain}"


def jet_names(problem: str, order: int | None = None) -> list[str]:
    """The jet inputs (``order`` the highest derivative; default: the problem's)."""
    prob = problem_of(problem)
    order = prob.jet_order if order is None else order
    blocks = ["p_star"] + (["r_star"] if prob.has_axis_reference else [])
    return [f"jet.{b}_d{k}_{c}" for b in blocks for k in range(order + 1) for c in XYZ]


def _jet_units(block: str, k: int) -> str | None:
    if block == "p_star":
        return "m" if k == 0 else ("m/s" if k == 1 else f"m/s{k}")
    return None if k == 0 else ("1/s" if k == 1 else f"1/s{k}")


ROTOR_INDICES = (1, 2, 3, 4)


def rotor_command_names() -> list[str]:
    return [f"rotor_command_{i}" for i in ROTOR_INDICES]


def rotor_thrust_names() -> list[str]:
    return [f"rotor_thrust_{i}" for i in ROTOR_INDICES]


def joint_torque_names() -> list[str]:
    return [f"joint_torque_{c}" for c in XYZ]


def _vehicle_parameters(lay: Layout, vehicle, variability: str, whose: str) -> None:
    """The vehicle's numbers that are parameters (``rodlift_fmu.vehicle``), one run."""
    from rodlift_fmu.vehicle import FIELD_CHECKS, FIELD_DESCRIPTIONS, FIELD_UNITS

    for i, (name, value) in enumerate(zip(vehicle.fields, vehicle.values, strict=True)):
        lay.add(
            Variable(
                f"vehicle.{name}",
                "parameter",
                f"vehicle ({whose}): {FIELD_DESCRIPTIONS[name]}",
                float(value),
                FIELD_UNITS[name],
                variability,
                FIELD_CHECKS.get(name, "positive"),
            ),
            "RL_VR_VEHICLE" if i == 0 else None,
        )


def _wind_parameters(lay: Layout, wind) -> None:
    """The mean wind and the drag's constants (a ``rodlift_drake.model.wind.Wind``), in
    ``rodlift_fmu.codegen.WIND_PARAMETERS``' order."""
    rows = [
        *(
            (f"wind.mean_{c}", f"mean wind velocity, inertial {c}", v, "m/s", "finite")
            for c, v in zip(XYZ, wind.mean, strict=True)
        ),
        ("wind.air_density", "air density rho of the drag", wind.air_density, "kg/m3", "positive"),
        (
            "wind.drag_uav_m2",
            "C_d A of the UAV: its drag -1/2 rho C_d A |V - wind| (V - wind)",
            wind.drag_uav_m2,
            "m2",
            "nonneg",
        ),
        (
            "wind.drag_rod_m2",
            "C_d A of the rod: its drag -1/2 rho C_d A |v - wind| (v - wind)",
            wind.drag_rod_m2,
            "m2",
            "nonneg",
        ),
    ]
    for name, desc, value, unit, check in rows:
        lay.add(Variable(name, "parameter", desc, float(value), unit, "fixed", check))


def _controller_vehicle_outputs(lay: Layout, vehicle) -> None:
    for i, name in enumerate(rotor_command_names()):
        lay.add(
            Variable(
                name,
                "output",
                f"rotor {i + 1}'s thrust command: the allocation of the controller's wrench "
                "within [thrust_min, thrust_max] (collective kept, roll/pitch next, yaw "
                "given up first)",
                unit="N",
            ),
            "RL_VR_ROTOR_COMMAND" if i == 0 else None,
        )
    if vehicle.joint:
        for name, c in zip(joint_torque_names(), XYZ, strict=True):
            lay.add(
                Variable(
                    name,
                    "output",
                    f"joint torque tau_m_{c} within the joint motor's limit (rod body frame)",
                    unit="N.m",
                )
            )
    lay.add(
        Variable(
            "rotor_saturated",
            "output",
            "1 where the allocation had to give way (a rotor command at a limit), else 0",
        )
    )
    lay.offsets["RL_N_VEHICLE_OUT"] = len(rotor_command_names()) + (3 if vehicle.joint else 0) + 1


#: Checks of the robust gains (``rodlift_drake.model.robust.ROBUST_FIELDS``).
ROBUST_CHECKS = {
    "sigma": "nonneg",
    "leak": "nonneg",
    "offset_sigma": "nonneg",
    "smoothing": "nonneg",
}
ROBUST_DESCRIPTIONS = {
    "integral.bandwidth": "bandwidth of the position loop's disturbance observer",
    "integral.rod_bandwidth": "bandwidth of the rod's angular-velocity observer",
    "integral.held_bandwidth": "bandwidth of the filter through which the laws hold the "
    "position observer's estimate (the filter exists only in an FMU exported with it above 0)",
    "estimation.filter": "bandwidth of the mass estimate's regressor filter",
    "estimation.gamma_total": "adaptation gain of the total mass m + M",
    "estimation.gamma_split": "adaptation gain of the rod mass m (the split)",
    "estimation.rate_cap": "cap on each estimate's adaptation rate (normalisation)",
    "estimation.sigma": "pull of the split (the rod mass) to its prior",
    "estimation.leak": "projection of the estimates back into their bounds",
    "estimation.m_min": "lower bound of the estimated rod mass",
    "estimation.m_max": "upper bound of the estimated rod mass",
    "estimation.M_min": "lower bound of the estimated UAV mass",
    "estimation.M_max": "upper bound of the estimated UAV mass",
    "estimation.offset_gamma": "problem 2: adaptation gain of the offset jxy/(l m)",
    "estimation.offset_sigma": "problem 2: pull of the offset's estimate to its prior",
    "estimation.offset_filter": "problem 2: bandwidth of the offset's regressor filter",
    "estimation.offset_min": "problem 2: lower bound of the estimated offset",
    "estimation.offset_max": "problem 2: upper bound of the estimated offset",
    "estimation.smoothing": "bandwidth of the regressors' second filter stage (the stage "
    "exists only in an FMU exported with it above 0)",
}


@dataclass(frozen=True)
class RobustLayout:
    """The robust controller's part of the controller FMU: the state xi (labels and
    start values), the gain vector and whether the estimate is on (an output).
    ``sampled``: a scenario with a ``control`` section, whose flight computer steps xi
    once per period (``rodlift_drake.model.sampling.xi_update_function``): doStep
    takes that step over its communication step, and there is no
    ``integrator.max_step`` (no RK4 substeps)."""

    labels: tuple[str, ...]
    xi0: tuple[float, ...]
    gains: tuple[float, ...]
    estimation: bool
    max_step: float = 1e-3
    sampled: bool = False


@dataclass(frozen=True)
class CurveReference:
    """The controller FMU's built-in curve reference: polynomial pieces of ``degree``
    (``rodlift_drake.model.references.piecewise_jet_function``), each its start, its
    middle and its Taylor coefficients there (per component c_0 .. c_degree of p*, then,
    with ``axis``, of the axis curve d before normalisation), and the last piece's end."""

    degree: int
    axis: bool
    starts: tuple[float, ...]
    middles: tuple[float, ...]
    coefficients: tuple[tuple[float, ...], ...]
    end: float

    @property
    def pieces(self) -> int:
        return len(self.starts)

    def vector(self) -> np.ndarray:
        """The parameters in ``piecewise_jet_function``'s layout."""
        rows = [
            [s, m, *c] for s, m, c in zip(self.starts, self.middles, self.coefficients, strict=True)
        ]
        return np.array([v for row in rows for v in row] + [self.end], dtype=float)

    def names(self) -> list[str]:
        """The FMU's parameter names of ``vector``'s entries, in its order."""
        return curve_parameter_names(self.degree, self.pieces, self.axis)

    @classmethod
    def from_values(cls, values: dict[str, float]) -> CurveReference | None:
        """The curve a controller FMU's parameters hold (``values``: name -> value, e.g.
        its start values), None if it has none (the paper's family). The shape comes
        from the names: the pieces ``reference.piece_<i>.start``, the degree the
        coefficients ``c_p_x_<j>`` of piece 0, the axis curve from ``c_d_*``."""
        pieces = 0
        while f"reference.piece_{pieces}.start" in values:
            pieces += 1
        if pieces == 0:
            return None
        degree = -1
        while f"reference.piece_0.c_p_x_{degree + 1}" in values:
            degree += 1
        axis = "reference.piece_0.c_d_x_0" in values
        names = curve_parameter_names(max(degree, 0), pieces, axis)
        missing = [n for n in names if n not in values]
        if missing:
            raise InvalidInput(
                f"the controller FMU's curve reference is incomplete: no {missing[:3]}"
            )
        vector = [float(values[n]) for n in names]
        stride = len(vector[:-1]) // pieces
        rows = [vector[i * stride : (i + 1) * stride] for i in range(pieces)]
        return cls(
            degree=degree,
            axis=axis,
            starts=tuple(r[0] for r in rows),
            middles=tuple(r[1] for r in rows),
            coefficients=tuple(tuple(r[2:]) for r in rows),
            end=vector[-1],
        )


def curve_parameter_names(degree: int, pieces: int, axis: bool) -> list[str]:
    """The names of a built-in curve reference's parameters in the order of
    ``piecewise_jet_function``'s vector: per piece its start, middle and the Taylor
    coefficients ``c_p_<x, y, z>_<0..degree>`` (then, with ``axis``, ``c_d_...``), then
    ``reference.end``."""
    blocks = ("p", "d") if axis else ("p",)
    names = []
    for i in range(pieces):
        head = f"reference.piece_{i}"
        names += [f"{head}.start", f"{head}.middle"]
        names += [f"{head}.c_{b}_{c}_{j}" for b in blocks for c in XYZ for j in range(degree + 1)]
    return names + ["reference.end"]


def _curve_reference_variables(lay: Layout, curve: CurveReference) -> None:
    """``reference.piece_<i>.*`` and ``reference.end`` in ``CurveReference.vector``'s order."""
    curves = [("p", "p*", "m", "m/s")] + (
        [("d", "the axis curve d", None, "1/s")] if curve.axis else []
    )
    first = True
    for i in range(curve.pieces):
        head = f"reference.piece_{i}"
        rule = f"until piece {i + 1}'s start" if i + 1 < curve.pieces else "until reference.end"
        if i == 0:
            rule += "; before it the reference holds still at the piece's value there"
        rows = [
            (f"{head}.start", f"start of piece {i} of the built-in curve reference (it "
             f"applies from there {rule})", curve.starts[i], "s"),
            (f"{head}.middle", f"origin of piece {i}'s Taylor coefficients (its middle)",
             curve.middles[i], "s"),
        ]  # fmt: skip
        k = 0
        for short, sym, unit0, rate in curves:
            for c in XYZ:
                for j in range(curve.degree + 1):
                    unit = unit0 if j == 0 else (rate if j == 1 else f"{rate}{j}")
                    rows.append(
                        (
                            f"{head}.c_{short}_{c}_{j}",
                            f"piece {i}: Taylor coefficient of (t - middle)^{j} of {sym} {c} "
                            f"(d^{j}/dt^{j} {sym} {c} at the middle / {j}!)"
                            + ("; r* = d/|d|" if short == "d" else ""),
                            curve.coefficients[i][k],
                            unit,
                        )
                    )
                    k += 1
        for name, desc, value, unit in rows:
            lay.add(
                Variable(name, "parameter", f"built-in reference: {desc}", float(value), unit,
                         "tunable", "finite"),
                "RL_VR_REFERENCE" if first else None,
            )  # fmt: skip
            first = False
    lay.add(
        Variable(
            "reference.end",
            "parameter",
            "built-in reference: end of the last piece; after it the reference holds still "
            "at the last piece's value there",
            float(curve.end),
            "s",
            "tunable",
            "finite",
        )
    )


def _state_meaning(label: str) -> str:
    if label.startswith("mu_"):
        return f"estimate of {label[3:]} as a ratio to its prior"
    if label == "kappa":
        return "problem 2: offset estimate kappa = k_hat / k_c"
    if label.startswith("zeta"):
        return f"filter state {label} of the estimates' regressors"
    return f"disturbance observer state {label}"


def _robust_variables(lay: Layout, robust: RobustLayout) -> None:
    states = []
    step = (
        " (Co-Simulation: one linearly implicit Euler step per doStep, over its step)"
        if robust.sampled
        else ""
    )
    for i, (label, start) in enumerate(zip(robust.labels, robust.xi0, strict=True)):
        meaning = _state_meaning(label)
        states.append(
            lay.add(
                Variable(
                    f"xi.{label}", "state", f"robust controller state: {meaning}{step}", start
                ),
                "RL_VR_STATES" if i == 0 else None,
            )
        )
    rate = " (the continuous law's; Model Exchange integrates it)" if robust.sampled else ""
    for i, st in enumerate(states):
        lay.add(
            Variable(
                f"der({st.name})", "derivative", f"time derivative of {st.name}{rate}",
                derivative_of=st.name,
            ),
            "RL_VR_DERIVATIVES" if i == 0 else None,
        )  # fmt: skip
    lay.offsets["RL_N_STATES"] = len(states)
    lay.offsets["RL_SAMPLED"] = 1 if robust.sampled else 0


def _robust_gain_variables(lay: Layout, robust: RobustLayout) -> None:
    from rodlift_drake.model.robust import ROBUST_FIELDS

    for i, name in enumerate(ROBUST_FIELDS):
        short = name.split(".")[-1]
        lay.add(
            Variable(
                f"robust.{name}",
                "parameter",
                f"robust controller: {ROBUST_DESCRIPTIONS[name]}",
                float(robust.gains[i]),
                {
                    "m_min": "kg",
                    "m_max": "kg",
                    "M_min": "kg",
                    "M_max": "kg",
                    "offset_min": "m",
                    "offset_max": "m",
                }.get(short),
                "tunable",
                ROBUST_CHECKS.get(short, "positive"),
            ),
            "RL_VR_ROBUST_GAINS" if i == 0 else None,
        )
    if robust.sampled:  # the flight computer's step: no substeps
        lay.offsets["RL_VR_MAX_STEP"] = -1
        return
    lay.add(
        Variable(
            "integrator.max_step",
            "parameter",
            "Co-Simulation: largest RK4 substep of the robust controller's state; a "
            "communication step h is integrated in max(1, ceil(h/max_step - 1e-6)) equal "
            "substeps (unused in Model Exchange)",
            float(robust.max_step),
            "s",
            "tunable",
            "positive",
        ),
        "RL_VR_MAX_STEP",
    )


def controller_layout(
    problem: str,
    x0: np.ndarray,
    jet0: np.ndarray,
    controller_params: np.ndarray,
    gains: np.ndarray,
    reference: np.ndarray,
    min_alignment: float,
    robust: RobustLayout | None = None,
    vehicle=None,
    curve: CurveReference | None = None,
) -> Layout:
    """Inputs x (36) and the jet, outputs u then V, W, position_error (3) and, problem 2,
    rTn (and with the estimate, estimated_m, estimated_M, problem 2 also estimated_k); with
    ``robust`` the states xi and their
    derivatives; parameters: constants, gains, reference family, (problem 2)
    min_alignment, the robust gains; Boolean parameter use_external_reference.

    With a ``vehicle`` (``rodlift_fmu.vehicle.VehicleLayout``): the jet one order
    higher with the lag compensation, which also takes the inputs rotor_thrust_1..4;
    the outputs rotor_command_1..4, (problem 1) joint_torque_x..z and rotor_saturated
    after the others; the parameters vehicle.* after the others.

    With a ``curve`` the built-in reference is that curve (``reference`` unused): its
    parameters ``reference.piece_<i>.*`` and ``reference.end`` replace the family's."""
    from rodlift_fmu.vehicle import jet_order

    prob = problem_of(problem)
    lay = Layout("controller", problem)
    for i, v in enumerate(_state_variables("input", x0)):
        v.description = "measured state " + v.description
        lay.add(v, "RL_VR_X" if i == 0 else None)
    names = jet_names(problem, jet_order(problem, vehicle))
    for i, name in enumerate(names):
        block, rest = name[4:].split("_d")
        k = int(rest.split("_")[0])
        sym = "p*" if block == "p_star" else "r*"
        lay.add(
            Variable(
                name,
                "input",
                f"external reference: d^{k}/dt^{k} {sym} {name[-1]} (used if "
                "use_external_reference)",
                float(jet0[i]),
                _jet_units(block, k),
            ),
            "RL_VR_JET" if i == 0 else None,
        )
    lay.offsets["RL_VR_ROTOR_THRUST"] = -1
    if vehicle is not None and vehicle.compensated:
        for i, name in enumerate(rotor_thrust_names()):
            lay.add(
                Variable(
                    name,
                    "input",
                    f"rotor {i + 1}'s measured thrust (the plant's rotor_thrust_{i + 1}), "
                    "which the lag compensation's lead needs",
                    vehicle.thrust0[i],
                    "N",
                ),
                "RL_VR_ROTOR_THRUST" if i == 0 else None,
            )
    for i, v in enumerate(_input_variables(problem, "output", None)):
        lay.add(v, "RL_VR_U" if i == 0 else None)
    lay.offsets["RL_VR_OUTPUTS"] = lay.offsets["RL_VR_U"]
    lay.add(Variable("V", "output", "Lyapunov function V of the tracking error"), "RL_VR_LYAPUNOV")
    lay.add(
        Variable("W", "output", "W = dV/dt along the transformed field Y"), "RL_VR_LYAPUNOV_RATE"
    )
    prob = problem_of(problem)
    point = prob.tracked_point
    for i, c in enumerate(XYZ):
        lay.add(
            Variable(
                f"position_error_{c}",
                "output",
                f"tracked point's error y[0:3] - y*[0:3], {c} (tracked point: {point}, "
                "with the controller's constants)",
                unit="m",
            ),
            "RL_VR_POSITION_ERROR" if i == 0 else None,
        )
    if prob.alignment_domain:
        lay.add(
            Variable(
                "rTn",
                "output",
                "r^T n = (r e3)^T (R e3); the controller's domain is r^T n > min_alignment",
            ),
            "RL_VR_RTN",
        )
    else:
        lay.offsets["RL_VR_RTN"] = -1
    if robust is not None and robust.estimation:
        lay.add(
            Variable(
                "estimated_m",
                "output",
                "the rod mass the controller uses now, m_hat (its estimate)",
                unit="kg",
            ),
            "RL_VR_ESTIMATED_M",
        )
        lay.add(  # the next value reference: the feedback writes the estimates together
            Variable(
                "estimated_M",
                "output",
                "the UAV mass the controller uses now, M_hat (its estimate)",
                unit="kg",
            )
        )
        if prob.offset_estimate:  # the next value reference: the feedback writes both
            lay.add(
                Variable(
                    "estimated_k",
                    "output",
                    "the offset of the tracked point p - k r the controller uses now, "
                    "k_hat = jxy_hat / (l m_hat) (its estimate)",
                    unit="m",
                )
            )
    else:
        lay.offsets["RL_VR_ESTIMATED_M"] = -1
    if vehicle is not None:
        _controller_vehicle_outputs(lay, vehicle)
    lay.offsets["RL_N_OUTPUTS"] = len(lay.reals) - lay.offsets["RL_VR_OUTPUTS"]
    lay.offsets["RL_N_STATES"] = 0
    lay.offsets["RL_VR_STATES"] = 0
    lay.offsets["RL_VR_DERIVATIVES"] = 0
    if robust is not None:
        _robust_variables(lay, robust)
    for i, v in enumerate(
        _param_variables(controller_params, "tunable", "believed by the controller")
    ):
        lay.add(v, "RL_VR_PARAMS" if i == 0 else None)
    for i, name in enumerate(GAIN_FIELDS):
        lay.add(
            Variable(
                f"gains.{name}",
                "parameter",
                f"controller gain {name}: {_gain_description(name)}",
                float(gains[i]),
                None,
                "tunable",
                "finite",
            ),
            "RL_VR_GAINS" if i == 0 else None,
        )
    ref_desc = {
        "center_x": "circle centre x",
        "center_y": "circle centre y",
        "height": "mean height z0",
        "radius": "circle radius (>= 0)",
        "z_amplitude": "vertical oscillation amplitude (>= 0)",
        "omega": "angular rate 2 pi / period of the circle",
        "omega_z": "angular rate 2 pi / z_period",
        "tilt": "tilt of r* from vertical",
        "phase": "phase of the circle",
    }
    for i, name in enumerate(REFERENCE_FIELDS if curve is None else ()):
        check = "nonneg" if name in ("radius", "z_amplitude") else "finite"
        lay.add(
            Variable(
                f"reference.{name}",
                "parameter",
                f"built-in reference (the paper's family): {ref_desc[name]}",
                float(reference[i]),
                REFERENCE_UNITS[i],
                "tunable",
                check,
            ),
            "RL_VR_REFERENCE" if i == 0 else None,
        )
    if curve is not None:
        _curve_reference_variables(lay, curve)
    if problem_of(problem).alignment_domain:
        lay.add(
            Variable(
                "min_alignment",
                "parameter",
                "evaluation refused (Error in Co-Simulation, Discard in Model Exchange) when "
                "r^T n <= min_alignment "
                "(0 is the mathematical domain r^T n > 0)",
                float(min_alignment),
                None,
                "tunable",
                "unit",
            ),
            "RL_VR_MIN_ALIGNMENT",
        )
    else:
        lay.offsets["RL_VR_MIN_ALIGNMENT"] = -1
    if robust is not None:
        _robust_gain_variables(lay, robust)
    else:
        lay.offsets["RL_VR_ROBUST_GAINS"] = -1
    if vehicle is not None:
        _vehicle_parameters(lay, vehicle, "tunable", "the controller's allocation")
        lay.offsets["RL_VEHICLE"] = 1
        # the feedback's output of the vehicle block: after u, V, W, position_error,
        # rTn and (robust) xi', the estimates
        lay.offsets["RL_FB_VEHICLE_OUT"] = (
            5 + (1 if robust is not None else 0) + (1 if robust and robust.estimation else 0)
        )
    lay.add(
        Variable(
            "use_external_reference",
            "parameter",
            "true: the reference jet comes from the jet.* inputs; false: the built-in "
            "reference (reference.* parameters: "
            + ("the paper's family)" if curve is None else "the curve's pieces)"),
            False,
            None,
            "tunable",
            None,
            type="Boolean",
        ),
        "RL_VB_USE_EXTERNAL_REFERENCE",
    )
    lay.offsets["RL_N_JET"] = len(names)
    lay.offsets["RL_N_U"] = prob.input_size
    return lay.finish()


Z_BLOCKS = (
    ("p", "rod position, inertial", "m", XYZ, "m/s"),
    ("q_r", "rod attitude unit quaternion", None, ("w", "x", "y", "z"), "1/s"),
    ("q_R", "UAV attitude unit quaternion", None, ("w", "x", "y", "z"), "1/s"),
    ("v", "rod velocity, inertial", "m/s", XYZ, "m/s2"),
    ("omega", "rod angular velocity, rod body frame", "rad/s", XYZ, "rad/s2"),
    ("Omega", "UAV angular velocity, UAV body frame", "rad/s", XYZ, "rad/s2"),
)


def plant_layout(
    problem: str,
    z0: np.ndarray,
    u0: np.ndarray,
    plant_params: np.ndarray,
    max_step: float,
    vehicle=None,
    wind=None,
) -> Layout:
    """Outputs x (36) then T (3); inputs u; states z (20) and their derivatives;
    parameters: the constants and integrator.max_step (Co-Simulation).

    With a ``vehicle`` (``rodlift_fmu.vehicle.VehicleLayout``): outputs x, T, then
    rotor_thrust_1..4; inputs rotor_command_1..4 and (problem 1) joint_torque_x..z
    (start values ``u0``) instead of u; states z then, with a motor lag,
    motor.thrust_1..4 (starting at hover); parameters: the constants then vehicle.*
    (one run), integrator.max_step."""
    prob = problem_of(problem)
    lay = Layout("plant", problem)
    for i, v in enumerate(_state_variables("output", None)):
        v.description = "state " + v.description
        lay.add(v, "RL_VR_XOUT" if i == 0 else None)
    lay.offsets["RL_VR_OUTPUTS"] = 0
    for i, c in enumerate(XYZ):
        lay.add(
            Variable(
                f"T_{c}",
                "output",
                f"internal force T of (6a) at the joint, inertial, {c}",
                unit="N",
            ),
            "RL_VR_TENSION" if i == 0 else None,
        )
    if vehicle is not None:
        for i, name in enumerate(rotor_thrust_names()):
            lay.add(
                Variable(
                    name,
                    "output",
                    f"rotor {i + 1}'s actual thrust (its motor state with a lag, else its "
                    "command within [thrust_min, thrust_max])",
                    unit="N",
                )
            )
    lay.offsets["RL_N_OUTPUTS"] = len(lay.reals)
    held = " (held over a Co-Simulation step; start: the scenario's controller output at t = 0)"
    if vehicle is None:
        inputs = _input_variables(problem, "input", u0)
    else:
        inputs = [
            Variable(
                name,
                "input",
                f"rotor {i + 1}'s thrust command (clipped to [thrust_min, thrust_max])",
                float(u0[i]),
                "N",
            )
            for i, name in enumerate(rotor_command_names())
        ]
        if vehicle.joint:
            inputs += [
                Variable(
                    name,
                    "input",
                    f"joint torque tau_m_{c} on the rod (rod body frame; clipped to the joint "
                    "motor's limit)",
                    float(u0[4 + k]),
                    "N.m",
                )
                for k, (name, c) in enumerate(zip(joint_torque_names(), XYZ, strict=True))
            ]
    for i, v in enumerate(inputs):
        v.description += held
        lay.add(v, "RL_VR_U" if i == 0 else None)
    states = []
    k = 0
    assert [b for b, *_ in Z_BLOCKS] == list(INTERNAL_SLICES)
    for block, desc, unit, comps, _ in Z_BLOCKS:
        for c in comps:
            states.append(
                lay.add(
                    Variable(
                        f"z.{block}_{c}", "state", f"z[{k + 1}]: {desc} {c}", float(z0[k]), unit
                    ),
                    "RL_VR_STATES" if k == 0 else None,
                )
            )
            k += 1
    if vehicle is not None and vehicle.lagged:
        for i in ROTOR_INDICES:
            states.append(
                lay.add(
                    Variable(
                        f"motor.thrust_{i}",
                        "state",
                        f"rotor {i}'s thrust, lagging its command (start: hover, a quarter "
                        "of the weight)",
                        vehicle.thrust0[i - 1],
                        "N",
                    )
                )
            )
    k = 0
    for _block, _desc, _unit, comps, dunit in Z_BLOCKS:
        for _c in comps:
            s = states[k]
            lay.add(
                Variable(
                    f"der({s.name})",
                    "derivative",
                    f"time derivative of {s.name}",
                    None,
                    dunit,
                    derivative_of=s.name,
                ),
                "RL_VR_DERIVATIVES" if k == 0 else None,
            )
            k += 1
    for s in states[k:]:
        lay.add(
            Variable(
                f"der({s.name})",
                "derivative",
                f"time derivative of {s.name}",
                None,
                "N/s",
                derivative_of=s.name,
            )
        )
    for i, v in enumerate(_param_variables(plant_params, "fixed", "plant")):
        lay.add(v, "RL_VR_PARAMS" if i == 0 else None)
    if vehicle is not None:  # right after the constants: the model takes both as one run
        _vehicle_parameters(lay, vehicle, "fixed", "the rotors and motors")
        lay.offsets["RL_VEHICLE"] = 1
    if wind is not None:  # the same: the model takes the constants and the wind as one
        _wind_parameters(lay, wind)
    lay.add(
        Variable(
            "integrator.max_step",
            "parameter",
            "Co-Simulation: largest RK4 substep; a communication step h is integrated in "
            "max(1, ceil(h/max_step - 1e-6)) equal substeps (unused in Model Exchange)",
            float(max_step),
            "s",
            "tunable",
            "positive",
        ),
        "RL_VR_MAX_STEP",
    )
    lay.offsets["RL_N_STATES"] = len(states)
    lay.offsets["RL_N_U"] = prob.input_size
    lay.offsets["RL_Z_QR"] = INTERNAL_SLICES["q_r"][0]
    lay.offsets["RL_Z_QUAV"] = INTERNAL_SLICES["q_R"][0]
    return lay.finish()


# --- FMI 3.0: arrays ---------------------------------------------------------------


@dataclass
class Variable3:
    """An FMI 3.0 variable: a scalar, or an array over consecutive FMI 2.0 variables of
    the layout (the same Real or Boolean storage, so both versions share the C model)."""

    name: str
    vr: int
    type: str  # Float64, Boolean
    elements: list[Variable]  # the layout's variables, in order
    description: str

    @property
    def first(self) -> Variable:
        return self.elements[0]

    @property
    def count(self) -> int:
        return len(self.elements)

    @property
    def is_array(self) -> bool:
        return self.name in ARRAY_DESCRIPTIONS and self.name != self.first.name

    @property
    def unit(self) -> str | None:
        units = {v.unit for v in self.elements}
        return units.pop() if len(units) == 1 else None


#: The FMI 3.0 arrays by name, with their descriptions (the element order is that of
#: the FMI 2.0 names).
ARRAY_DESCRIPTIONS = {
    "x": "state x (36, paper (4)): p, r (row-major), P, R (row-major), v, omega (rod body "
    "frame), V, Omega (UAV body frame)",
    "jet": "external reference jet (used if use_external_reference): d^k p*/dt^k, k = 0.."
    "(4 or 6), then (problem 1) d^k r*/dt^k, k = 0..4, each x, y, z",
    "u": "plant input u: total thrust U, UAV body torque tau (3) and, problem 1, the joint "
    "torque tau_m (3, rod body frame)",
    "position_error": "tracked point's error y[0:3] - y*[0:3]",
    "T": "internal force T of (6a) at the joint, inertial",
    "z": "internal state z (20): p, unit quaternions q_r, q_R (w, x, y, z), v, omega, Omega",
    "der(z)": "time derivative of z",
    "xi": "robust controller state xi: the integrals z_p (3) and, problem 1, z_r, then the "
    "thrust-scale estimate a (those of the parts that are on)",
    "der(xi)": "time derivative of xi",
    "rotor_command": "the four rotor thrust commands (the allocation's, within the rotor "
    "limits), N",
    "rotor_thrust": "the four rotors' actual thrusts (the plant's) or, controller input, "
    "their measurement, N",
    "joint_torque": "problem 1: the joint torque within the joint motor's limit, rod body frame",
    "motor": "the four motors' thrust states (first-order lag)",
    "der(motor)": "time derivative of the motors' thrusts",
}


def fmi3_name(name: str) -> str:
    """The FMI 3.0 variable an FMI 2.0 variable belongs to (arrays by prefix)."""
    for state in ("z", "xi", "motor"):
        if name.startswith(f"der({state}."):
            return f"der({state})"
    for prefix in ("x.", "jet.", "u.", "z.", "xi.", "motor."):
        if name.startswith(prefix):
            return prefix[:-1]
    for prefix in ("rotor_command_", "rotor_thrust_", "joint_torque_"):
        if name.startswith(prefix):
            return prefix[:-1]
    if name.startswith("position_error_"):
        return "position_error"
    if name in ("T_x", "T_y", "T_z"):
        return "T"
    return name


def fmi3_variables(layout: Layout, arrays: bool = True) -> list[Variable3]:
    """Group the layout into FMI 3.0 variables (``arrays`` false: every variable a
    scalar, named as in FMI 2.0, for importers without array support). Value reference
    0 is ``time``; then the Float64 variables in storage order, then the Booleans."""
    groups: list[Variable3] = []
    for v in layout.variables:
        name = fmi3_name(v.name) if arrays else v.name
        if groups and groups[-1].name == name and groups[-1].type == "Float64" == _t3(v):
            groups[-1].elements.append(v)
            continue
        desc = ARRAY_DESCRIPTIONS.get(name, v.description)
        groups.append(Variable3(name, len(groups) + 1, _t3(v), [v], desc))
    for g in groups:
        kinds = {(v.role, v.variability, v.type) for v in g.elements}
        assert len(kinds) == 1, (g.name, kinds)
        if g.is_array:
            g.description = (
                f"{g.description}; elements: " + " ".join(v.name for v in g.elements) + ""
            )
    return groups


def _t3(v: Variable) -> str:
    return "Float64" if v.type == "Real" else "Boolean"


# --- the closed loop's connections ---------------------------------------------------------


def loop_connections(
    vehicle: bool = False, joint: bool = False, compensated: bool = False
) -> list[tuple[str, str, str]]:
    """The loop's connections (from, to, FMI 3.0 variable name; the same name on both
    sides): plant x -> controller; controller u -> plant, or with the vehicle the rotor
    commands (and problem 1 the joint torque) -> plant and, with the lag compensation,
    the plant's rotor thrusts -> controller. The plant's outputs come first (a
    Gauss-Seidel master exchanges them in this order)."""
    if not vehicle:
        return [("plant", "controller", "x"), ("controller", "plant", "u")]
    out = [("plant", "controller", "x")]
    out += [("plant", "controller", "rotor_thrust")] if compensated else []
    out += [("controller", "plant", "rotor_command")]
    return out + ([("controller", "plant", "joint_torque")] if joint else [])


def port_scalars(problem: str, port: str) -> list[str]:
    """The FMI 2.0 scalar names of a loop variable (``loop_connections``, and the
    logged ``rotor_saturated``)."""
    return {
        "x": state_names,
        "u": lambda: input_names(problem),
        "rotor_command": rotor_command_names,
        "rotor_thrust": rotor_thrust_names,
        "joint_torque": joint_torque_names,
        "rotor_saturated": lambda: ["rotor_saturated"],
    }[port]()
