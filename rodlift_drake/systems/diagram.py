"""Closed-loop Diagram of the paper's Fig. 4, for either problem.

::

            +-------------------+ jet
            | FlatnessReference |-----------------+
            +-------------------+                 v
                                 y  +------------+  v   +----------------+  u
     +--------+ x  +----------------+   | Controller |----->| InputTransform |----+
  +->| Plant  |--->| StateTransform |-->+------------+      +----------------+    |
  |  +--------+ |  +----------------+                         ^ x                 |
  |             +---------------------------------------------+                   |
  +-------------------------------------------------------------------------------+

With a ``sensors`` section a Sensors block sits between the plant's x and every
block of the controller (they read x_meas); with ``wind`` a WindVelocity block and
a Drag block feed the drag forces into the plant's ``f_ext`` port
(``rodlift_drake.systems.sensors``, ``rodlift_drake.systems.wind``). Without them
the Diagram is the one above. With ``control`` a SampledController
(``rodlift_drake.systems.sampling``) replaces the Controller, the InputTransform and,
with a vehicle, the Allocation and the LagCompensation: it computes all of them at
the sample times and feeds the held, delayed commands to the plant (or the Rotors).
With ``estimator`` (which needs ``control``) an Estimator block
(``rodlift_drake.systems.estimator``) sits between the Sensors (or the plant's x) and
the SampledController: it reads x_meas, the held commands, the rotors' thrusts and
the controller's constants, and the controller's blocks read its x_hat.

The plant runs with the true constants; StateTransform, FlatnessReference,
Controller and InputTransform with the constants the controller believes
(``controller_params``, for mismatch studies). Loggers record x, u, y, y*,
the transformed error y - y* (controller's view), (V, W, W_stated) and the
internal force T at ``log_period``.
"""

from __future__ import annotations

import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Adder, LogVectorOutput, VectorLogSink

from rodlift_drake.errors import InvalidInput, ToolError
from rodlift_drake.model.embedding import hover_state, state_to_internal
from rodlift_drake.model.estimator import StateEstimator
from rodlift_drake.model.robust import OFF, RobustSpec
from rodlift_drake.model.sampling import SampledControl
from rodlift_drake.model.sensors import SensorNoise
from rodlift_drake.model.vehicle import Vehicle, hover_thrusts, vehicle_kind
from rodlift_drake.model.wind import Wind
from rodlift_drake.outputs import output_file
from rodlift_drake.params import Params
from rodlift_drake.reference import Reference
from rodlift_drake.systems.controller import Controller, FlatnessReference, StatelessController
from rodlift_drake.systems.estimator import Estimator
from rodlift_drake.systems.plant import Plant
from rodlift_drake.systems.sampling import SampledController
from rodlift_drake.systems.sensors import Sensors
from rodlift_drake.systems.tracking_error import TrackingError
from rodlift_drake.systems.transforms import InputTransform, StateTransform
from rodlift_drake.systems.vehicle import Allocation, LagCompensation, Rotors
from rodlift_drake.systems.wind import Drag, WindVelocity


@dataclass
class ClosedLoopConfig:
    """Everything the closed-loop Diagram is built from."""

    problem: str
    plant_params: Params
    controller_params: Params
    gains: np.ndarray
    reference: Reference
    laws: dict[str, str] = field(default_factory=dict)
    cascade: bool = True
    x0: np.ndarray | None = None
    log_period: float = 0.01
    robust: RobustSpec = OFF
    robust_gains: np.ndarray | None = None
    vehicle: Vehicle | None = None  # None: the paper's ideal vehicle (u acts as commanded)
    sensors: SensorNoise | None = None  # None: the controller reads the exact state
    wind: Wind | None = None  # None: still air
    control: SampledControl | None = None  # None: the continuous controller
    estimator: StateEstimator | None = None  # None: the controller reads x_meas


@dataclass
class ClosedLoop:
    diagram: Diagram
    plant: Plant
    controller: Controller
    loggers: dict[str, VectorLogSink]


LOGGED = ("x", "u", "y", "y_star", "error", "lyapunov", "tension")


def build_closed_loop(
    config: ClosedLoopConfig,
    with_loggers: bool = True,
    exported_ports: bool = False,
    logged: tuple[str, ...] = LOGGED,
) -> ClosedLoop:
    """The Diagram Plant -> StateTransform -> Controller <- FlatnessReference;
    Controller -> InputTransform <- Plant; InputTransform -> Plant; with loggers,
    a TrackingError block y - y* and loggers on x, u, y, y*, the error, (V, W,
    W_stated) and T. With ``exported_ports``, the Diagram has an input
    ``u_perturbation`` added to the plant input (an ``Adder``) and an output ``y``
    (the controller's f(x)), for linear models with meaningful B, C, D."""
    problem, pc = config.problem, config.controller_params
    x0 = hover_state(config.plant_params) if config.x0 is None else config.x0
    builder = DiagramBuilder()
    forced = config.wind is not None
    plant = builder.AddNamedSystem("plant", Plant(problem, config.plant_params, x0, forced))
    x_port = plant.GetOutputPort("x")  # the state the controller's blocks read
    extra_ports = {}
    if config.sensors is not None:
        sensors = builder.AddNamedSystem("sensors", Sensors(config.sensors))
        builder.Connect(x_port, sensors.GetInputPort("x"))
        x_port = extra_ports["meas"] = sensors.GetOutputPort("x_meas")
    if forced:  # wind -> drag(x, wind) -> the plant's f_ext
        wind = builder.AddNamedSystem("wind", WindVelocity(config.wind))
        drag = builder.AddNamedSystem("drag", Drag(config.wind))
        builder.Connect(plant.GetOutputPort("x"), drag.GetInputPort("x"))
        builder.Connect(wind.GetOutputPort("wind"), drag.GetInputPort("wind"))
        builder.Connect(drag.GetOutputPort("f_ext"), plant.GetInputPort("f_ext"))
        extra_ports["wind"] = wind.GetOutputPort("wind")
    estimating = config.robust.estimation
    if config.estimator is not None and config.control is None:
        raise InvalidInput("estimator: the state estimator needs a sampled controller (control)")
    if config.control is not None:
        if exported_ports:  # linear models are of the continuous loop
            raise InvalidInput("control: the sampled controller has no linearization ports")
        return _build_sampled(config, builder, plant, x_port, extra_ports, with_loggers, logged)
    f = builder.AddNamedSystem("state_transform", StateTransform(problem, pc, estimating))
    ref = builder.AddNamedSystem(
        "flatness_reference", FlatnessReference(problem, config.reference, pc)
    )
    # the controller's configuration, which the lag compensation evaluates too
    law = (pc, config.gains, config.laws, config.cascade, config.robust, config.robust_gains)
    ctrl = builder.AddNamedSystem(
        "controller", (Controller if config.robust.any else StatelessController)(problem, *law)
    )
    ubar = builder.AddNamedSystem(
        "input_transform", InputTransform(problem, pc, config.gains, estimating)
    )
    if estimating:  # the estimate's constants feed f and ubar
        builder.Connect(ctrl.GetOutputPort("params"), f.GetInputPort("params"))
        builder.Connect(ctrl.GetOutputPort("params"), ubar.GetInputPort("params"))
    builder.Connect(x_port, f.GetInputPort("x"))
    builder.Connect(f.GetOutputPort("y"), ctrl.GetInputPort("y"))
    builder.Connect(ref.GetOutputPort("jet"), ctrl.GetInputPort("jet"))
    builder.Connect(ctrl.GetOutputPort("v"), ubar.GetInputPort("v"))
    builder.Connect(x_port, ubar.GetInputPort("x"))
    u_port = ubar.GetOutputPort("u")
    rotors = None
    if config.vehicle is not None:  # InputTransform -> Allocation -> Rotors -> Plant
        led = vehicle_kind(config.vehicle) == "compensated"
        alloc = builder.AddNamedSystem("allocation", Allocation(problem, config.vehicle, led))
        c = config.plant_params
        rotors = builder.AddNamedSystem(
            "rotors", Rotors(problem, config.vehicle, hover_thrusts(c.m, c.M, c.g))
        )
        builder.Connect(u_port, alloc.GetInputPort("u"))
        if led:  # the lag compensation: w + T w' from the state, the reference, the rotors
            comp = builder.AddNamedSystem(
                "lag_compensation", LagCompensation(problem, config.vehicle, *law)
            )
            builder.Connect(x_port, comp.GetInputPort("x"))
            builder.Connect(ref.GetOutputPort("jet"), comp.GetInputPort("jet"))
            builder.Connect(ref.GetOutputPort("jet_rate"), comp.GetInputPort("jet_rate"))
            if config.robust.any:
                builder.Connect(ctrl.GetOutputPort("xi"), comp.GetInputPort("xi"))
            builder.Connect(rotors.GetOutputPort("rotor_thrust"), comp.GetInputPort("rotor_thrust"))
            builder.Connect(comp.GetOutputPort("allocated"), alloc.GetInputPort("allocated"))
        builder.Connect(alloc.GetOutputPort("rotor_command"), rotors.GetInputPort("rotor_command"))
        if plant.get_input_port(0).size() > 4:
            builder.Connect(alloc.GetOutputPort("tau_m"), rotors.GetInputPort("tau_m"))
        u_port = rotors.GetOutputPort("u")
    if exported_ports:
        add = builder.AddNamedSystem(
            "u_plus_perturbation", Adder(2, plant.get_input_port(0).size())
        )
        builder.Connect(u_port, add.get_input_port(0))
        builder.Connect(add.get_output_port(0), plant.GetInputPort("u"))
        builder.ExportInput(add.get_input_port(1), "u_perturbation")
        builder.ExportOutput(f.GetOutputPort("y"), "y")
    else:
        builder.Connect(u_port, plant.GetInputPort("u"))
        blocks = (config.vehicle, config.sensors, config.wind, config.control)
        if not config.robust.any and all(b is None for b in blocks):
            # u = ubar(x, v(t, f(x))): the plant's state and t alone (no discrete states)
            plant.input_from_state()
    loggers = {}
    if with_loggers:
        parts = (plant, f, ref, ctrl, rotors, ubar.GetOutputPort("u"))
        loggers = _add_loggers(builder, config, parts, extra_ports, logged)
    diagram = builder.Build()
    diagram.set_name(f"rodlift_{problem}_closed_loop")
    return ClosedLoop(diagram=diagram, plant=plant, controller=ctrl, loggers=loggers)


def _build_sampled(
    config: ClosedLoopConfig,
    builder: DiagramBuilder,
    plant: Plant,
    x_port,
    extra_ports: dict,
    with_loggers: bool,
    logged: tuple[str, ...],
) -> ClosedLoop:
    """The rest of ``build_closed_loop`` with a sampled controller: x_meas ->
    SampledController (<- FlatnessReference; <- Rotors' thrusts when it leads) ->
    the plant's u, or the Rotors' commands with a vehicle. StateTransform stays for
    the y and error loggers (and the diagnostics)."""
    problem, pc = config.problem, config.controller_params
    estimating = config.robust.estimation
    f = builder.AddNamedSystem("state_transform", StateTransform(problem, pc, estimating))
    ref = builder.AddNamedSystem(
        "flatness_reference", FlatnessReference(problem, config.reference, pc)
    )
    law = (pc, config.gains, config.laws, config.cascade, config.robust, config.robust_gains)
    ctrl = builder.AddNamedSystem(
        "controller", SampledController(problem, *law, config.control, config.vehicle)
    )
    ctrl.set_reference(config.reference, problem)
    est = None
    if config.estimator is not None:  # x_meas -> Estimator -> x_hat, read by the controller
        x0 = hover_state(config.plant_params) if config.x0 is None else config.x0
        z0 = state_to_internal(x0, config.plant_params.l)
        est = builder.AddNamedSystem(
            "estimator",
            Estimator(
                problem,
                config.estimator,
                pc,
                config.control,
                z0,
                config.vehicle,
                params_input=config.robust.any,
            ),
        )
        builder.Connect(x_port, est.GetInputPort("x_meas"))
        if config.robust.any:
            builder.Connect(ctrl.GetOutputPort("params"), est.GetInputPort("params"))
        if config.vehicle is None:
            builder.Connect(ctrl.GetOutputPort("u"), est.GetInputPort("u"))
        else:
            builder.Connect(ctrl.GetOutputPort("rotor_command"), est.GetInputPort("rotor_command"))
            if plant.get_input_port(0).size() > 4:
                builder.Connect(ctrl.GetOutputPort("tau_m"), est.GetInputPort("tau_m"))
        x_port = est.GetOutputPort("x_hat")
    if estimating:
        builder.Connect(ctrl.GetOutputPort("params"), f.GetInputPort("params"))
    builder.Connect(x_port, f.GetInputPort("x"))
    builder.Connect(x_port, ctrl.GetInputPort("x"))
    builder.Connect(ref.GetOutputPort("jet"), ctrl.GetInputPort("jet"))
    builder.Connect(f.GetOutputPort("y"), ctrl.GetInputPort("y"))
    u_port = ctrl.GetOutputPort("u")
    rotors = None
    if config.vehicle is not None:  # the held rotor commands -> Rotors -> Plant
        c = config.plant_params
        rotors = builder.AddNamedSystem(
            "rotors", Rotors(problem, config.vehicle, hover_thrusts(c.m, c.M, c.g))
        )
        if vehicle_kind(config.vehicle) == "compensated":
            builder.Connect(ref.GetOutputPort("jet_rate"), ctrl.GetInputPort("jet_rate"))
            builder.Connect(rotors.GetOutputPort("rotor_thrust"), ctrl.GetInputPort("rotor_thrust"))
        if est is not None and config.vehicle.has_lag:
            builder.Connect(rotors.GetOutputPort("rotor_thrust"), est.GetInputPort("rotor_thrust"))
        builder.Connect(ctrl.GetOutputPort("rotor_command"), rotors.GetInputPort("rotor_command"))
        if plant.get_input_port(0).size() > 4:
            builder.Connect(ctrl.GetOutputPort("tau_m"), rotors.GetInputPort("tau_m"))
        u_port = rotors.GetOutputPort("u")
    builder.Connect(u_port, plant.GetInputPort("u"))
    loggers = {}
    if with_loggers:
        parts = (plant, f, ref, ctrl, rotors, ctrl.GetOutputPort("u"))
        loggers = _add_loggers(builder, config, parts, extra_ports, logged)
    diagram = builder.Build()
    diagram.set_name(f"rodlift_{problem}_sampled_loop")
    return ClosedLoop(diagram=diagram, plant=plant, controller=ctrl, loggers=loggers)


def render_block_diagram(diagram: Diagram, path: str | Path, max_depth: int = 1) -> Path:
    """Write the Diagram's block diagram to ``path``: Graphviz source for ``.dot``,
    else rendered by Graphviz's ``dot`` (``.svg``, ``.png``, ``.pdf``), atomically."""
    target = Path(path)
    source = diagram.GetGraphvizString(max_depth=max_depth)
    with output_file(target, (".svg", ".png", ".pdf", ".dot")) as tmp:
        if target.suffix.lower() == ".dot":
            tmp.write_text(source)
            return target
        dot = shutil.which("dot")
        if dot is None:
            raise ToolError(
                "rendering needs Graphviz's 'dot' (Debian package graphviz); or write a .dot file"
            )
        proc = subprocess.run(
            [dot, f"-T{target.suffix.lstrip('.').lower()}", "-o", str(tmp)],
            input=source.encode(),
            capture_output=True,
            check=False,
        )
        if proc.returncode != 0:
            raise ToolError(f"Graphviz dot failed: {proc.stderr.decode(errors='replace').strip()}")
    return target


def _add_loggers(
    builder: DiagramBuilder,
    config: ClosedLoopConfig,
    parts: tuple,
    extra_ports: dict,
    logged: tuple[str, ...],
) -> dict:
    """The TrackingError block and a LogVectorOutput per ``logged`` signal, for either
    loop: ``parts`` = (plant, state transform, flatness reference, controller, rotors
    or None, the port of the controller's wrench u)."""
    plant, f, ref, ctrl, rotors, u_port = parts
    error = builder.AddNamedSystem("tracking_error", TrackingError())
    builder.Connect(f.GetOutputPort("y"), error.GetInputPort("y"))
    builder.Connect(ref.GetOutputPort("y_star"), error.GetInputPort("y_star"))
    ports = {
        "x": plant.GetOutputPort("x"),
        "u": u_port,
        "y": f.GetOutputPort("y"),
        "y_star": ref.GetOutputPort("y_star"),
        "error": error.GetOutputPort("error"),
        "lyapunov": ctrl.GetOutputPort("lyapunov"),
        "tension": plant.GetOutputPort("tension"),
        **({"xi": ctrl.GetOutputPort("xi")} if config.robust.any else {}),
        **({"rotor_thrust": rotors.GetOutputPort("rotor_thrust")} if rotors else {}),
        **extra_ports,
    }
    unknown = sorted(set(logged) - set(ports))
    if unknown:
        raise InvalidInput(f"logged: unknown signal(s) {unknown}; known: {list(ports)}")
    loggers = {}
    for name in logged:
        sink = LogVectorOutput(ports[name], builder, config.log_period)
        sink.set_name(f"log_{name}")
        loggers[name] = sink
    return loggers
