"""Build the controller and plant FMUs (FMI 2.0 or 3.0, Model Exchange and
Co-Simulation in one ``.fmu``) from a scenario.

The FMU holds ``modelDescription.xml``, ``binaries/<platform>/<id>.so`` (built here
with the system C compiler), ``sources/`` (the hand-written wrapper of
``rodlift_fmu/c`` for the FMI version over the shared core, the generated
``rodlift_config.h`` and the CasADi-generated model code; listed in
``<SourceFiles>`` (FMI 2.0) or ``sources/buildDescription.xml`` (FMI 3.0) so
importers such as ``fmpy compile`` rebuild the binary) and
``documentation/index.html`` (the variable table). The FMI headers are taken at
build time from the installed fmpy (``fmpy/c-code``) and are not shipped.

Builds are deterministic: the tag of the generated symbols and the GUID are
hashes of the content, so the same scenario gives the same FMU, and FMUs that
differ in anything (start values included) get different GUIDs (libcosim
unpacks FMUs by GUID) and different symbol names.
"""

from __future__ import annotations

import fcntl
import hashlib
import html
import json
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from rodlift_drake.errors import InvalidInput, OutputPathError, ScenarioError, ToolError
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import robust_tag, state_labels
from rodlift_drake.outputs import check_output_file, output_file
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.scenario import Scenario, load_scenario
from rodlift_fmu import codegen
from rodlift_fmu.model_description import (
    build_description3,
    c_config,
    model_description,
    model_description3,
)
from rodlift_fmu.variables import (
    CurveReference,
    Layout,
    RobustLayout,
    controller_layout,
    plant_layout,
)
from rodlift_fmu.vehicle import VehicleLayout, jet_order, vehicle_layout

VERSION = "0.2.0"
C_DIR = Path(__file__).resolve().parent / "c"
#: The wrapper of each FMI version; both include the same core and component model.
WRAPPERS = {2: "rodlift_fmi2.c", 3: "rodlift_fmi3.c"}
COMMON_SOURCES = ("rodlift_core.h", "rodlift_types.h")
COMPONENT_SOURCES = {"controller": "rodlift_controller.h", "plant": "rodlift_plant.h"}
COMPONENTS = ("controller", "plant")
FMI_VERSIONS = (2, 3)
FMU_SUFFIXES = (".fmu",)
#: The optimisation level of the generated derivative code, which is several times larger
#: than the model's values (slung controller: about 190,000 CasADi instructions against
#: 35,000), and gcc -O1 on it takes minutes where -O0 takes seconds; derivatives are
#: evaluated rarely (linearization, sensitivities), so speed matters less there.
DERIVATIVE_OPT = "-O0"
#: The fixed timestamp of every zip entry (builds are byte-for-byte reproducible).
ZIP_DATE = (2020, 1, 1, 0, 0, 0)
DEFAULT_STEP = 1e-3
DEFAULT_PLANT_MAX_STEP = 1e-3


class BuildError(ToolError):
    """The C compiler failed or is missing. The message is one line (the command's first
    error line); ``output`` holds the command and its whole output."""

    def __init__(self, message: str, output: str = ""):
        super().__init__(message)
        self.output = output


def fmi_include_dir() -> Path:
    """The FMI 2.0 and 3.0 headers of the installed fmpy."""
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    for header in ("fmi2Functions.h", "fmi3Functions.h"):
        if not (path / header).is_file():
            raise BuildError(f"FMI header {header} not found in the installed fmpy ({path})")
    return path


def platform_binary(fmi_version: int = 2) -> tuple[str, str]:
    """(binaries/ folder name, shared library suffix) of this machine: the FMI 2.0
    platform name (linux64) or the FMI 3.0 platform tuple (x86_64-linux)."""
    import fmpy

    if fmpy.system == "windows":
        raise BuildError(
            "building the FMU binary needs gcc or clang (Linux or macOS); the "
            "sources/ of an FMU built elsewhere can be compiled with `fmpy compile`"
        )
    return (fmpy.platform if fmi_version == 2 else fmpy.platform_tuple), fmpy.sharedLibraryExtension


def check_fmi_version(fmi_version: int) -> int:
    if fmi_version not in FMI_VERSIONS:
        raise InvalidInput(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    return int(fmi_version)


@dataclass
class FmuSpec:
    """Everything an FMU is built from (no file written yet)."""

    component: str
    scenario: Scenario
    layout: Layout
    model_identifier: str
    functions: dict[str, ca.Function]
    dependencies: dict[str, dict[str, set[int]]]
    description: str


def _index_sets(
    layout: Layout,
    rows: dict[str, list[set[int]]],
    row_names: list[str],
    blocks: dict[str, list[str]],
) -> dict[str, set[int]]:
    """Per row name, the ScalarVariable indices of the variables it depends on;
    ``blocks`` maps each sparsity block to the variable names of its columns."""
    by_name = layout.by_name()
    out: dict[str, set[int]] = {}
    for i, name in enumerate(row_names):
        deps: set[int] = set()
        for block, names in blocks.items():
            deps |= {by_name[names[j]].index for j in rows[block][i]}
        out[name] = deps
    return out


def curve_reference(sc: Scenario) -> CurveReference | None:
    """The controller FMU's built-in curve reference of ``sc`` (None for the paper's
    family): the curves' pieces between their breaks, from their first to their last
    finite time (the curves' span, or their first and last break where they hold still
    outside), each as its Taylor polynomial about its middle
    (``TrajectoryReference.span_coefficients``, which checks it against the curves).
    A reference that is not piecewise polynomial is refused."""
    ref = sc.reference
    if ref.family_vector() is not None:
        return None
    degree = ref.polynomial_degree() if isinstance(ref, TrajectoryReference) else None
    if degree is None:
        raise ScenarioError(
            "reference: the controller FMU's built-in reference is the paper's family "
            "(reference.type paper or hover) or a piecewise polynomial curve (waypoints, "
            "bspline, samples), not this one; feed it through the jet.* inputs with "
            "use_external_reference = true"
        )
    ends = [b for b in (ref.start_time, ref.end_time) if np.isfinite(b)]
    bounds = np.unique([*ref.break_times(), *ends])
    if bounds.size < 2:
        raise ScenarioError(
            "reference: the curve has fewer than two finite breaks; the controller FMU's "
            "built-in reference needs at least one polynomial piece"
        )
    axis = problem_of(sc.problem).has_axis_reference
    middles, coefficients = ref.span_coefficients(bounds, degree, axis)
    return CurveReference(
        degree=degree,
        axis=axis,
        starts=tuple(map(float, bounds[:-1])),
        middles=tuple(map(float, middles)),
        coefficients=tuple(tuple(map(float, row)) for row in coefficients),
        end=float(bounds[-1]),
    )


def _curve_shape(sc: Scenario) -> tuple[int, int] | None:
    """(degree, pieces) of the built-in curve reference, None for the family."""
    curve = curve_reference(sc)
    return None if curve is None else (curve.degree, curve.pieces)


def controller_layout_for(sc: Scenario) -> Layout:
    """The controller FMU's variables for a scenario: its x0, reference jet at t = 0,
    believed constants, gains, built-in reference (the family or a curve,
    ``curve_reference``), min_alignment and robust parts."""
    robust = (
        RobustLayout(
            labels=tuple(state_labels(sc.problem, sc.robust)),
            xi0=tuple(map(float, sc.xi0())),
            gains=tuple(map(float, sc.robust_gains)),
            estimation=sc.robust.estimation,
            sampled=sc.control is not None,
        )
        if sc.robust.any
        else None
    )
    vehicle = vehicle_layout(sc)
    return controller_layout(
        sc.problem,
        sc.x0,
        _jet0(sc, jet_order(sc.problem, vehicle)),
        sc.controller_params.vector(),
        sc.gains,
        sc.reference.family_vector(),
        sc.min_alignment,
        robust,
        vehicle,
        curve_reference(sc),
    )


def _jet0(sc: Scenario, order: int) -> np.ndarray:
    """The reference's jet at t = 0 to ``order`` (the jet inputs' start values)."""
    if order == problem_of(sc.problem).jet_order:
        return sc.reference.jet_vector(sc.problem, 0.0)
    p_jet, r_jet = sc.reference.jets(0.0, order)
    parts = [p_jet] + ([r_jet] if problem_of(sc.problem).has_axis_reference else [])
    return np.concatenate([np.asarray(q).reshape(-1) for q in parts])


def check_conditions(sc: Scenario, component: str) -> None:
    """Refuse the flight conditions an FMU of ``component`` does not model (exit 2,
    naming the key). In a co-simulation the master provides the measurement and
    the connections' delays: the controller FMU computes the command from the x it
    is given at each communication point, held by the master until the next one; it
    models the sampling (its default step is the controller period; with robust parts
    each doStep advances xi by the flight computer's step,
    ``rodlift_drake.model.sampling.xi_update_function``) but not the state estimator
    (``estimator``), the sensor noise (``sensors``), the delay (``control.delay_s``),
    the first-order hold (``control.hold``) or the predictor (``control.predict``).
    The plant FMU takes a mean wind's drag (parameters ``wind.*``), not the
    turbulence, and not with a vehicle. What a component does not see (the wind for
    the controller; the sensors and the sampling for the plant) is not refused."""
    control = sc.control
    if component == "controller":
        if sc.estimator is not None:
            raise ScenarioError(
                "estimator: the controller FMU does not carry the state estimator; in a "
                "co-simulation the master provides the x the controller reads (an "
                "estimator block between the plant's x and the controller's); remove the "
                "section to export"
            )
        if sc.sensors is not None:
            raise ScenarioError(
                "sensors: the controller FMU does not model sensor noise; in a co-simulation "
                "the master provides the measured x (a noise block between the plant's x and "
                "the controller's); remove the section to export"
            )
        if control is not None:
            if control.delay_s > 0.0:
                raise ScenarioError(
                    f"control.delay_s = {control.delay_s:g}: the controller FMU does not model "
                    "the delay; the co-simulation master provides it (a delayed connection "
                    "of u); set it to 0 to export"
                )
            if control.hold != "zero":
                raise ScenarioError(
                    f"control.hold = {control.hold}: the controller FMU's output is held by the "
                    "master between communication points (zero-order hold); set hold: zero"
                )
            if control.predict:
                raise ScenarioError(
                    "control.predict: the controller FMU does not model the delay predictor; "
                    "set predict: false to export"
                )
    elif sc.wind is not None:
        if sc.wind.turbulent:
            raise ScenarioError(
                f"wind.turbulence = {sc.wind.turbulence}: the plant FMU takes the mean wind "
                "(parameters wind.*), not the turbulence; set turbulence: none to export"
            )
        if sc.vehicle is not None:
            raise ScenarioError(
                "wind: the plant FMU with a vehicle has no external forces; remove the "
                "wind or the vehicle section to export"
            )


#: What a sampled robust controller FMU does with xi (its model description and
#: documentation say it).
SAMPLED_XI_TEXT = (
    "; the robust controller's state xi: each doStep from t over h takes the flight "
    "computer's step xi <- xi + h (I - h J)^-1 xi'(x, t, xi) (J = d xi'/d xi, "
    "rodlift_drake.model.sampling.xi_update_function) with the x given at t and the "
    "reference at t, h the step the master gives (the controller period at the default "
    "step; another step samples at that rate); Model Exchange is the continuous "
    "controller (xi continuous states, der(xi.*) the law's rate), as without sampling; "
    "the directional derivatives are those of the outputs at the communication point "
    "(in x, the jet, xi and the parameters), not of the step"
)


def sampled_robust(sc: Scenario) -> bool:
    """Whether the controller FMU of ``sc`` steps xi as the flight computer does (a
    ``control`` section and robust parts)."""
    return sc.control is not None and sc.robust.any


def controller_step(sc: Scenario) -> float:
    """The controller FMU's default communication step: the controller period
    1 / control.rate_hz with a ``control`` section, else ``DEFAULT_STEP``."""
    return sc.control.period if sc.control is not None else DEFAULT_STEP


def controller_spec(sc: Scenario) -> FmuSpec:
    problem = sc.problem
    check_conditions(sc, "controller")
    curve = _curve_shape(sc)
    vehicle = vehicle_layout(sc)
    layout = controller_layout_for(sc)
    robust = sc.robust.any
    rows = codegen.controller_dependencies(problem, sc.laws, sc.cascade, sc.robust, vehicle, curve)
    outputs, derivatives = layout.names("output"), layout.names("derivative")
    inputs = layout.names("input")
    x_names = inputs[:36]
    jet_names = [n for n in inputs if n.startswith("jet.")]
    params = [v.name for v in layout.variables if v.role == "parameter"]
    consts, gains = params[:9], params[9:26]
    refs = [p for p in params if p.startswith("reference.")]
    knowns = {"x": x_names, "jet": jet_names}
    every = {**knowns, "gains": gains, "params": consts, "reference": refs}
    if robust:
        knowns["xi"] = layout.names("state")
        every["xi"] = knowns["xi"]
        every["robust_gains"] = [p for p in params if p.startswith("robust.")]
    if vehicle is not None:
        every["vehicle"] = [p for p in params if p.startswith("vehicle.")]
        if vehicle.compensated:
            knowns["rotor_thrust"] = [n for n in inputs if n.startswith("rotor_thrust_")]
            every["rotor_thrust"] = knowns["rotor_thrust"]
    row_names = outputs + derivatives
    known_deps = _index_sets(layout, rows, row_names, knowns)
    init_deps = _index_sets(layout, rows, row_names, every)
    by_name = layout.by_name()
    always = [by_name["use_external_reference"].index]
    if problem_of(problem).alignment_domain:
        always.append(by_name["min_alignment"].index)  # the domain check affects every output
    for deps in init_deps.values():
        deps.update(always)
    laws = ", ".join(f"{k} {v}" for k, v in sorted(sc.laws.items()))
    parts = [k for k in ("integral", "estimation") if getattr(sc.robust, k)]
    robust_text = f"; robust: {' and '.join(parts)} (states xi.*)" if parts else ""
    vehicle_text = (
        ""
        if vehicle is None
        else f"; vehicle {vehicle.kind}: u allocated to rotor_command_1..4"
        + (" (led by the motor lag's compensation)" if vehicle.compensated else "")
    )
    sampled_text = (
        ""
        if sc.control is None
        else f"; sampled at {sc.control.rate_hz:g} Hz (control.rate_hz): the Co-Simulation "
        f"step defaults to the controller period {sc.control.period:g} s (DefaultExperiment "
        "stepSize), u computed from the x given at each communication point and held by the "
        "master until the next; the master provides the measurement and any delay (no sensor "
        "noise or delay modelled here)" + (SAMPLED_XI_TEXT if robust else "")
    )
    desc = (
        f"rodlift controller, problem '{problem}' ({laws}, cascade {sc.cascade}{robust_text}"
        f"{vehicle_text}): u = ubar_x(v_cl(t, f(x))) (Pereira & Dimarogonas, (20), (37), "
        f"(66)){sampled_text}; scenario {sc.name}"
    )
    return FmuSpec(
        "controller",
        sc,
        layout,
        f"rodlift_controller_{problem}",
        codegen.model_functions(
            "controller",
            problem,
            sc.laws,
            sc.cascade,
            sc.robust,
            vehicle,
            curve=curve,
            sampled=sampled_robust(sc),
        ),
        {
            "outputs": {k: known_deps[k] for k in outputs},
            "derivatives": {k: known_deps[k] for k in derivatives},
            "initial": init_deps,
        },
        desc,
    )


def plant_spec(sc: Scenario, max_step: float = DEFAULT_PLANT_MAX_STEP) -> FmuSpec:
    problem = sc.problem
    check_conditions(sc, "plant")
    if not (np.isfinite(max_step) and max_step > 0):
        raise InvalidInput(f"plant max_step must be finite and > 0, got {max_step!r}")
    z0 = state_to_internal(sc.x0, sc.plant_params.l)
    ref = sc.reference.family_vector()
    vehicle = vehicle_layout(sc)
    if vehicle is not None:
        u0 = _vehicle_command0(sc, vehicle)
    elif ref is not None:
        u0 = codegen.evaluate_controller_u0(
            problem, sc.laws, sc.cascade, sc.x0, ref, sc.gains, sc.controller_params.vector()
        )
    elif curve_reference(sc) is not None:  # the command for the curve's jet at t = 0
        fb = codegen.controller_feedback(problem, sc.laws, sc.cascade)
        jet0 = _jet0(sc, problem_of(problem).jet_order)
        u0 = np.asarray(fb(sc.x0, jet0, sc.gains, sc.controller_params.vector())[0]).reshape(-1)
    else:
        u0 = np.zeros(problem_of(problem).input_size)
    wind = sc.wind
    layout = plant_layout(problem, z0, u0, sc.plant_params.vector(), max_step, vehicle, wind)
    rows = codegen.plant_dependencies(problem, vehicle, wind is not None)
    by_role = {r: layout.names(r) for r in ("output", "input", "state", "derivative")}
    params = [v.name for v in layout.variables if v.role == "parameter"]
    params = [p for p in params if p != "integrator.max_step"]  # the constants (and vehicle.*)
    row_names = by_role["output"] + by_role["derivative"]
    known = _index_sets(layout, rows, row_names, {"z": by_role["state"], "u": by_role["input"]})
    init = _index_sets(
        layout, rows, row_names, {"z": by_role["state"], "u": by_role["input"], "params": params}
    )
    vehicle_text = (
        ""
        if vehicle is None
        else f"; vehicle {vehicle.kind}: driven by rotor_command_1..4 through the rotor limits"
        + (" and the motors' first-order lag (states motor.thrust_*)" if vehicle.lagged else "")
    )
    wind_text = (
        ""
        if wind is None
        else "; wind: the drag -1/2 rho C_d A |v_rel| v_rel of the mean wind (parameters "
        "wind.*) on the UAV and the rod, at their centres of mass (no turbulence)"
    )
    desc = (
        f"rodlift plant, problem '{problem}': UAV + rod on a ball joint (Pereira & "
        "Dimarogonas (9b)-(11), (6a)) on the internal state z = (p, q_r, q_R, v, omega, Omega)"
        f"{vehicle_text}{wind_text}; Co-Simulation: RK4, zero-order-hold input; scenario "
        f"{sc.name}"
    )
    return FmuSpec(
        "plant",
        sc,
        layout,
        f"rodlift_plant_{problem}",
        codegen.model_functions("plant", problem, vehicle=vehicle, wind=wind is not None),
        {
            "outputs": {k: known[k] for k in by_role["output"]},
            "derivatives": {k: known[k] for k in by_role["derivative"]},
            "initial": init,
        },
        desc,
    )


def _vehicle_command0(sc: Scenario, vehicle: VehicleLayout) -> np.ndarray:
    """The controller FMU's rotor commands (and joint torque) at t = 0 from x0 and the
    built-in reference's jet there (the family's or the curve's), with the motors at
    hover (the plant FMU's input start values)."""
    fb = codegen.controller_feedback(sc.problem, sc.laws, sc.cascade, sc.robust, vehicle)
    args = [sc.x0, _jet0(sc, jet_order(sc.problem, vehicle)), sc.gains]
    args += [sc.controller_params.vector()]
    args += [sc.xi0(), sc.robust_gains] if sc.robust.any else []
    args += [np.array(vehicle.values)]
    args += [np.array(vehicle.thrust0)] if vehicle.compensated else []
    block = np.asarray(fb(*args)[-1]).reshape(-1)
    return block[: 4 + (3 if vehicle.joint else 0)]


def _tag(spec: FmuSpec) -> str:
    """The prefix of the generated model symbols: a hash of what the generated model
    code depends on (not of start values or the FMI version), so that FMUs of one
    problem and law choice share it, and their compiled model objects
    (``_cached_object``); FMUs whose model code differs get different symbols."""
    data = {
        "component": spec.component,
        "problem": spec.scenario.problem,
        "laws": spec.scenario.laws,
        "cascade": spec.scenario.cascade,
        **({"robust": robust_tag(spec.scenario.robust)} if spec.scenario.robust.any else {}),
        **(
            {"sampled": True}
            if spec.component == "controller" and sampled_robust(spec.scenario)
            else {}
        ),
        **({"vehicle": v.tag()} if (v := vehicle_layout(spec.scenario)) is not None else {}),
        **({"wind": True} if spec.component == "plant" and spec.scenario.wind else {}),
        **(
            {"curve": list(shape)}
            if spec.component == "controller" and (shape := _curve_shape(spec.scenario))
            else {}
        ),
        "version": VERSION,
        "casadi": ca.__version__,
    }
    digest = hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()
    return "rl" + digest[:10]


def _documentation(spec: FmuSpec, guid: str, fmi_version: int) -> str:
    rows = "\n".join(
        f"<tr><td>{v.vr if v.type == 'Real' else 'B' + str(v.vr)}</td>"
        f"<td><code>{html.escape(v.name)}"
        f"</code></td><td>{v.causality}</td><td>{v.variability}</td><td>{v.unit or ''}</td>"
        f"<td>{'' if v.start is None else html.escape(repr(v.start))}</td>"
        f"<td>{html.escape(v.description)}</td></tr>"
        for v in spec.layout.variables
    )
    integrator = (
        "<p>Co-Simulation: classical Runge-Kutta 4 with the inputs held over the "
        "communication step, in max(1, ceil(h / integrator.max_step - 1e-6)) equal "
        "substeps; quaternions renormalised after each substep.</p>"
        if spec.component == "plant"
        else "<p>Direct feedthrough with the robust controller's state xi: after setting "
        "the inputs at a communication point, the outputs are u for those inputs, that time "
        "and that xi. Co-Simulation (the flight computer): DoStep from t over h advances xi "
        "by one linearly implicit Euler step, xi + h (I - h J)^-1 xi'(x, t, xi) with J = "
        "d xi'/d xi, the x given at t and the reference at t held "
        "(rodlift_drake.model.sampling.xi_update_function); h is the step the master "
        "gives: the controller period at the DefaultExperiment step, another step samples "
        "at that rate. Model Exchange: the continuous controller, xi continuous states with "
        "derivatives der(xi.*) (the sampling is the co-simulation's). Directional "
        "derivatives: of the outputs at the communication point (x, jet, xi, parameters "
        "known), not of the step.</p>"
        if sampled_robust(spec.scenario)
        else "<p>Direct feedthrough with the robust controller's state xi: after setting "
        "the inputs at a communication point, the outputs are u for those inputs, that time "
        "and that xi. Model Exchange: xi are continuous states with derivatives der(xi.*). "
        "Co-Simulation: DoStep integrates xi by classical Runge-Kutta 4 with the measured "
        "state x held over the step and the reference at the substeps' times, in "
        "max(1, ceil(h / integrator.max_step - 1e-6)) equal substeps.</p>"
        if spec.scenario.robust.any
        else "<p>Stateless and direct feedthrough: after setting the inputs at a "
        "communication point, the outputs are u for those inputs at that time. "
        "DoStep only advances time.</p>"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{spec.model_identifier}"
        f"</title></head><body><h1>{spec.model_identifier}</h1><p>{html.escape(spec.description)}"
        f"</p><p>GUID {guid}; FMI {fmi_version}.0 Model Exchange and Co-Simulation; exact "
        f"directional{' and adjoint' if fmi_version == 3 else ''} derivatives.</p>{integrator}"
        "<table border='1'><tr><th>vr</th><th>name</th><th>causality</th><th>variability</th>"
        f"<th>unit</th><th>start</th><th>description</th></tr>{rows}</table></body></html>\n"
    )


def _compile(src: Path, sources: list[tuple[str, str, bool]], target: Path, cc: str | None) -> None:
    """Compile each (source, optimisation flag, cacheable) of ``src`` and link them into
    ``target``. Cacheable sources (the generated model code, which does not depend on
    start values) are compiled once per machine (``_cached_object``)."""
    compiler = cc or os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        raise BuildError("no C compiler found (install gcc, or set CC)")
    target.parent.mkdir(parents=True, exist_ok=True)
    flags = ["-fPIC", "-std=gnu99", "-fvisibility=hidden", f"-I{src}", f"-I{fmi_include_dir()}"]
    with tempfile.TemporaryDirectory(prefix="rodlift_obj_") as obj_dir:
        objects = []
        for name, opt, cacheable in sources:
            command = [compiler, "-c", opt, *flags]
            if cacheable:
                objects.append(str(_cached_object(command, src / name, compiler)))
                continue
            obj = str(Path(obj_dir) / f"{name}.o")
            _run([*command, str(src / name), "-o", obj], compiler)
            objects.append(obj)
        _run(
            [compiler, "-shared", "-Wl,--no-undefined", *objects, "-o", str(target), "-lm"],
            compiler,
        )


def _object_cache() -> Path:
    return Path(os.environ.get("RODLIFT_CACHE", Path.home() / ".cache" / "rodlift")) / "fmu"


def _cached_object(command: list[str], source: Path, compiler: str) -> Path:
    """The object file of ``source`` compiled by ``command``, from the per-machine cache
    (keyed by the source text, every header beside it, and the command with the
    build's temporary source folder left out; built under a file lock, so concurrent
    builds compile it once)."""
    text = source.read_bytes()
    for header in sorted(source.parent.glob("*.h")):
        text += header.name.encode() + header.read_bytes()
    folder = f"-I{source.parent}"
    stable = ["-I<sources>" if part == folder else part for part in command]
    key = hashlib.sha256(text + " ".join(stable).encode()).hexdigest()[:24]
    cache = _object_cache()
    obj = cache / f"{source.stem}_{key}.o"
    if obj.exists():
        return obj
    cache.mkdir(parents=True, exist_ok=True)
    with open(cache / f"{obj.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not obj.exists():
            with tempfile.TemporaryDirectory(dir=cache) as tmp:
                part = Path(tmp) / obj.name
                _run([*command, str(source), "-o", str(part)], compiler)
                os.replace(part, obj)
    return obj


def _run(cmd: list[str], compiler: str) -> None:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise BuildError(f"the C compiler {compiler!r} could not be run: {exc}") from exc
    if proc.returncode != 0:
        text = (proc.stdout + proc.stderr).strip()
        first = next((ln for ln in text.splitlines() if "error" in ln.lower()), None)
        first = first or (text.splitlines()[0] if text else "no output")
        raise BuildError(
            f"compiling the FMU failed ({compiler} exit {proc.returncode}): {first.strip()}",
            f"{' '.join(cmd)}\n{text}",
        )


def write_zip(out: Path, entries: Iterable[tuple[str, bytes, bool]]) -> None:
    """A deterministic zip at ``out``: the entries (name, data, compress) in the given
    order, fixed timestamps and permissions. Used for the FMU and the SSP alike."""
    with zipfile.ZipFile(out, "w") as zf:
        for name, data, compress in entries:
            info = zipfile.ZipInfo(name, ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)


def folder_entries(folder: Path) -> list[tuple[str, bytes, bool]]:
    """Every file below ``folder`` as a zip entry, sorted by name, compressed."""
    return [
        (path.relative_to(folder).as_posix(), path.read_bytes(), True)
        for path in sorted(p for p in folder.rglob("*") if p.is_file())
    ]


def check_build_dir(build_dir: str | Path) -> Path:
    """Refuse a ``build_dir`` that is a file or a non-empty folder (nothing the user
    has is ever deleted or overwritten)."""
    root = Path(build_dir)
    if root.exists() and not root.is_dir():
        raise OutputPathError(f"build_dir {root} is an existing file; give a new or empty folder")
    if root.is_dir() and any(root.iterdir()):
        raise OutputPathError(
            f"build_dir {root} exists and is not empty; give a new or empty folder (rodlift "
            "never deletes or overwrites what is there)"
        )
    return root


def _build_root(build_dir: str | Path | None, tmp: str) -> Path:
    """The folder the FMU's tree is built in: a fresh temporary one, or the user's
    ``build_dir`` if it is new or empty (it is kept, for inspection)."""
    if build_dir is None:
        return Path(tmp)
    root = check_build_dir(build_dir)
    root.mkdir(parents=True, exist_ok=True)
    return root


def build_fmu(
    spec: FmuSpec,
    out: str | Path,
    *,
    fmi_version: int = 2,
    fmi3_arrays: bool = True,
    cc: str | None = None,
    opt: str = "-O2",
    build_dir: str | Path | None = None,
    stop_time: float | None = None,
    step_size: float = DEFAULT_STEP,
) -> Path:
    """Generate, compile and zip ``spec`` into ``out`` (written whole or not at all,
    ``rodlift_drake.outputs.output_file``); returns the path."""
    fmi_version = check_fmi_version(fmi_version)
    out = check_output_file(out, FMU_SUFFIXES)
    with tempfile.TemporaryDirectory(prefix="rodlift_fmu_") as tmp:
        root = _build_root(build_dir, tmp)
        src = root / "sources"
        src.mkdir()
        tag = _tag(spec)
        model_c, model_h = codegen.generate(spec.functions, tag, src)
        wrapper = WRAPPERS[fmi_version]
        for name in (wrapper, *COMMON_SOURCES, COMPONENT_SOURCES[spec.component]):
            shutil.copyfile(C_DIR / name, src / name)
        source_files = [wrapper, *model_c]
        sc = spec.scenario
        common = {
            "model_identifier": spec.model_identifier,
            "description": spec.description,
            "version": VERSION,
            "generation_tool": f"rodlift_fmu {VERSION} (CasADi {ca.__version__})",
            "stop_time": sc.duration if stop_time is None else stop_time,
            "step_size": step_size,
            "output_dependencies": spec.dependencies["outputs"],
            "derivative_dependencies": spec.dependencies.get("derivatives", {}),
            "initial_dependencies": spec.dependencies["initial"],
        }

        def md(guid: str) -> str:
            if fmi_version == 3:
                return model_description3(spec.layout, token=guid, arrays=fmi3_arrays, **common)
            return model_description(spec.layout, guid=guid, source_files=source_files, **common)

        def config(guid: str) -> str:
            return c_config(
                spec.layout,
                guid=guid,
                model_name=spec.model_identifier,
                tag=tag,
                headers=model_h,
                fmi_version=fmi_version,
                arrays=fmi3_arrays,
            )

        if fmi_version == 3:
            (src / "buildDescription.xml").write_text(
                build_description3(spec.model_identifier, source_files)
            )
        digest = hashlib.sha256()
        for name in sorted(p.name for p in src.iterdir()):
            digest.update(name.encode() + b"\0" + (src / name).read_bytes())
        digest.update(md("{GUID}").encode() + config("{GUID}").encode())
        guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=4)) + "}"
        (src / "rodlift_config.h").write_text(config(guid))
        (root / "modelDescription.xml").write_text(md(guid))
        doc = root / "documentation"
        doc.mkdir()
        (doc / "index.html").write_text(_documentation(spec, guid, fmi_version))
        plat, ext = platform_binary(fmi_version)
        compiled = [
            (wrapper, opt, False),
            (model_c[0], opt, True),
            (model_c[1], DERIVATIVE_OPT, True),
        ]
        _compile(src, compiled, root / "binaries" / plat / f"{spec.model_identifier}{ext}", cc)
        with output_file(out, FMU_SUFFIXES) as part:
            write_zip(part, folder_entries(root))
    return out


def export_fmu(
    scenario: str | Path | dict[str, Any] | Scenario,
    out: str | Path,
    component: str = "controller",
    *,
    fmi_version: int = 2,
    fmi3_arrays: bool = True,
    plant_max_step: float = DEFAULT_PLANT_MAX_STEP,
    cc: str | None = None,
    opt: str = "-O2",
    build_dir: str | Path | None = None,
) -> Path:
    """Export the ``component`` ("controller" or "plant") of ``scenario`` as an FMU
    (``fmi_version`` 2 or 3; Model Exchange and Co-Simulation in one file). FMI 3.0
    declares x, u, z ... as arrays, or with ``fmi3_arrays=False`` as the FMI 2.0
    scalars (for importers without array support, such as ecos 0.7).

    Start values come from the scenario: the controller's constants
    (``controller_model``), gains, built-in reference (the family or the curve) and x0
    (inputs); the
    plant's constants and z0 = state_to_internal(x0). Before any work ``out`` is
    checked (an ``.fmu`` path that may be written; an existing file is replaced
    only when the new one is complete), ``build_dir`` must be new or empty, and
    the scenario's reference must pass ``Scenario.check_feasibility``. Returns
    ``out``."""
    if component not in COMPONENTS:
        raise InvalidInput(f"component must be one of {list(COMPONENTS)}, got {component!r}")
    fmi_version = check_fmi_version(fmi_version)
    out = check_output_file(out, FMU_SUFFIXES)
    if build_dir is not None:
        check_build_dir(build_dir)
    sc = load_scenario(scenario)
    sc.check_feasibility()
    spec = controller_spec(sc) if component == "controller" else plant_spec(sc, plant_max_step)
    return build_fmu(
        spec,
        out,
        fmi_version=fmi_version,
        fmi3_arrays=fmi3_arrays,
        cc=cc,
        opt=opt,
        build_dir=build_dir,
        step_size=controller_step(sc) if component == "controller" else DEFAULT_STEP,
    )
