"""Closed-loop co-simulation of a rodlift plant FMU and controller FMU (FMI 2.0 or
3.0) in an external master, the paper's error measures of the run, and its files.

Masters (``MASTERS``):

- ``fmpy``: our own master loop on fmpy's slaves, Gauss-Seidel (at each
  communication point: plant outputs x -> controller inputs, controller outputs u ->
  plant inputs, then both step), so the plant sees u(t_k, x_k): no delay, only the
  zero-order hold of u over the step. FMI 2.0 and 3.0.
- ``fmpy-me``: no co-simulation but the continuous loop: both FMUs in Model Exchange,
  the plant's states integrated by fmpy's CVode (BDF, relative tolerance ``ME_RTOL``),
  the controller evaluated at every right-hand side; ``step`` is then only the output
  interval. It reproduces the Drake loop without sampling error. FMI 2.0 and 3.0.
- ``libcosim`` (OSP libcosim, ``libcosimpy``; FMI 1.0/2.0 only) and ``ecos``
  (``ecospy``): their fixed-step algorithms exchange values Jacobi-style after each
  step, so the plant integrates [t_k, t_k+1] with the controller's output computed
  from x_{k-1}: a delay of one communication step on top of the hold.

``cosimulate(plant, controller, master)`` runs two FMUs, ``cosimulate_ssp(ssp,
master)`` the ``.ssp`` of ``rodlift export-ssp`` (libcosim and ecos read the SSP
themselves; the fmpy master runs its two FMUs). Each returns a ``CosimResult``
sampled every ``log_every`` communication steps. ``metrics(result)`` computes the
run's error measures with ``rodlift_drake.metrics.summary_metrics`` from nothing but
the FMUs: the plant FMU's constants and the controller FMU's built-in reference
(its ``reference.*`` start values: the paper's family, or a curve's pieces
``reference.piece_<i>.*``, ``reference.end``, evaluated by the jet function the FMU
compiled, ``reference_jets``). ``write_outputs(result, out)`` writes ``log.csv``
and ``summary.json`` as one set (``rodlift_drake.outputs.output_directory``); the
command ``rodlift cosim LOOP.ssp --master ... --out DIR`` does all of it.
``libcosimpy`` and ``ecospy`` are imported only when their master is used.

The FMUs of a scenario with a vehicle section (``rodlift_fmu.vehicle``) form the loop
cut at the rotors: every master connects ``LoopInfo.connections`` (plant x and, with
the lag compensation, the rotors' thrusts -> controller; the rotor commands and the
joint torque -> plant), logs the rotor signals (``CosimResult.signals``) and
summary.json gains ``simulate``'s vehicle entries (``vehicle_summary``).
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rodlift_drake.errors import InvalidInput, ToolError
from rodlift_drake.model.problems import problem_of_input_size
from rodlift_drake.outputs import output_directory
from rodlift_fmu.access import FmuInstance, Port, read_ports
from rodlift_fmu.variables import (
    CurveReference,
    input_names,
    loop_connections,
    port_scalars,
    state_names,
)

MASTERS = ("fmpy", "fmpy-me", "libcosim", "ecos")
#: Relative tolerance of fmpy's CVode in the Model Exchange loop.
ME_RTOL = 1e-10
DEFAULT_STEP = 1e-3
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"


@dataclass
class LoopInfo:
    """What the two FMUs say about the loop they form."""

    problem: str
    fmi_version: int
    plant_params: np.ndarray  # the plant FMU's constants m .. g
    reference: np.ndarray  # the controller FMU's reference parameters (start values)
    external_reference: bool  # the controller's use_external_reference start value
    x0: np.ndarray  # the plant's initial x (the controller's x start values)
    stop_time: float | None
    fmi3_arrays: bool  # FMI 3.0 with array variables (x, u as one variable each)
    vehicle: bool = False  # the FMUs of a scenario with a vehicle section
    joint: bool = False  # the vehicle's joint motor (problem 1)
    compensated: bool = False  # the controller takes the rotors' thrusts (lag compensation)
    thrust0: np.ndarray | None = None  # the rotors' thrusts at t = 0 (plant start values)
    curve: CurveReference | None = None  # the built-in curve reference (None: the family)

    def connections(self) -> list[tuple[str, str, str]]:
        """(from, to, variable) of the loop (``variables.loop_connections``)."""
        return loop_connections(self.vehicle, self.joint, self.compensated)

    def logged(self) -> list[tuple[str, str]]:
        """(component, variable) logged besides x and u: with the vehicle the rotor
        commands, the rotors' thrusts, the give-way flag and the joint torque."""
        if not self.vehicle:
            return []
        out = [("controller", "rotor_command"), ("plant", "rotor_thrust")]
        out += [("controller", "rotor_saturated")]
        return out + ([("controller", "joint_torque")] if self.joint else [])


@dataclass
class CosimResult:
    master: str
    times: np.ndarray
    x: np.ndarray  # (36, N)
    u: np.ndarray  # (nu, N)
    wall_time_s: float
    loop: LoopInfo
    info: dict[str, Any] = field(default_factory=dict)
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # LoopInfo.logged, (n, N)


def _md(path: str | Path) -> Any:
    from fmpy import read_model_description

    return read_model_description(str(path))


def loop_info(plant_fmu: str | Path, controller_fmu: str | Path) -> LoopInfo:
    """Check that the two FMUs are a rodlift plant and controller of one problem and FMI
    version, and read the loop's constants from their start values."""
    from rodlift_drake.params import FIELDS

    pmd, cmd = _md(plant_fmu), _md(controller_fmu)
    versions = {int(md.fmiVersion[0]) for md in (pmd, cmd)}
    if len(versions) != 1:
        raise InvalidInput("the plant and controller FMUs must be of the same FMI version")
    pp, cp = read_ports(pmd), read_ports(cmd)
    vehicle = "rotor_command" in pp
    for what, ports, need in (
        ("plant", pp, ("x", "rotor_command" if vehicle else "u", "z", "m")),
        ("controller", cp, ("x", "u", "use_external_reference")),
    ):
        if any(n not in ports for n in need):
            raise InvalidInput(f"{what} FMU: not a rodlift {what} (missing {need})")
    # the built-in reference: the curve's pieces, or the paper's family
    curve = CurveReference.from_values(
        {n: p.start[0] for n, p in cp.items() if n.startswith("reference.") and p.start}
    )
    if curve is None and "reference.omega" not in cp:
        raise InvalidInput(
            "controller FMU: not a rodlift controller (no built-in reference: neither the "
            "paper's family reference.* nor a curve's reference.piece_<i>.*)"
        )
    problem = problem_of_input_size(cp["u"].size).name
    if vehicle != ("rotor_command" in cp):
        raise InvalidInput(
            "the plant and controller FMUs must both be of a scenario with a vehicle section, "
            "or both without"
        )
    if not vehicle and cp["u"].size != pp["u"].size:
        raise InvalidInput("the plant and controller FMUs are of different problems")
    joint = vehicle and "joint_torque" in cp
    if vehicle and joint != ("joint_torque" in pp):
        raise InvalidInput("the plant and controller FMUs are of different problems")
    thrust0 = None
    if vehicle:
        motor = pp.get("motor")
        thrust0 = np.array(motor.start if motor else pp["rotor_command"].start, dtype=float)
    from rodlift_drake.model.references import REFERENCE_FIELDS

    if curve is None:
        reference = np.array([cp[f"reference.{n}"].start[0] for n in REFERENCE_FIELDS])
    else:
        reference = curve.vector()
    ext = cp["use_external_reference"].start
    return LoopInfo(
        problem=problem,
        fmi_version=versions.pop(),
        plant_params=np.array([pp[n].start[0] for n in FIELDS]),
        reference=reference,
        external_reference=bool(ext and ext[0]),
        x0=np.array(cp["x"].start, dtype=float),
        stop_time=_stop_time(pmd),
        fmi3_arrays=len(pp["x"].vrs) == 1,
        vehicle=vehicle,
        joint=joint,
        compensated=vehicle and "rotor_thrust" in cp,
        thrust0=thrust0,
        curve=curve,
    )


def _stop_time(md: Any) -> float | None:
    exp = md.defaultExperiment
    return None if exp is None or exp.stopTime is None else float(exp.stopTime)


def _steps(duration: float, step: float) -> int:
    if not (step > 0 and np.isfinite(step)):
        raise InvalidInput(f"step must be finite and > 0, got {step!r}")
    n = int(round(duration / step))
    if n <= 0 or abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise InvalidInput(f"duration {duration} must be a whole number of steps {step}")
    return n


def _result(master: str, loop: LoopInfo, samples: list, wall: float, info: dict) -> CosimResult:
    """``samples``: (t, x, u[, the ``loop.logged()`` signals in order])."""
    times, xs, us, *rest = zip(*samples, strict=True)
    signals = {
        name: np.array(values, dtype=float).T
        for (_, name), values in zip(loop.logged(), rest, strict=True)
    }
    return CosimResult(
        master,
        np.array(times),
        np.array(xs, dtype=float).T,
        np.array(us, dtype=float).T,
        wall,
        loop,
        info,
        signals,
    )


def _exchange(loop: LoopInfo, parts: dict[str, FmuInstance]) -> None:
    """One Gauss-Seidel exchange: plant x -> controller (and the rotors' thrusts), then
    the controller's outputs -> plant, in the order of ``loop.connections``."""
    for src, dst, name in loop.connections():
        parts[dst].set(name, parts[src].get(name))


def _sample(loop: LoopInfo, parts: dict[str, FmuInstance], t: float) -> tuple:
    extra = [parts[comp].get(name) for comp, name in loop.logged()]
    return (t, parts["plant"].get("x"), parts["controller"].get("u"), *extra)


# --- fmpy: our own Gauss-Seidel master ------------------------------------------------------


def _run_fmpy(
    plant_fmu: Path, controller_fmu: Path, loop: LoopInfo, n: int, step: float, log_every: int
) -> CosimResult:
    duration = n * step
    plant = FmuInstance(plant_fmu, "cs", "plant")
    try:
        ctrl = FmuInstance(controller_fmu, "cs", "controller")
    except BaseException:
        plant.close()
        raise
    try:
        start = time.perf_counter()
        plant.start(0.0, duration)
        ctrl.start(0.0, duration)
        samples = []
        parts = {"plant": plant, "controller": ctrl}
        for k in range(n + 1):
            t = k * step
            _exchange(loop, parts)  # x -> controller first: its outputs are then current
            if k % log_every == 0 or k == n:
                samples.append(_sample(loop, parts, t))
            if k == n:
                break
            plant.do_step(t, step)
            ctrl.do_step(t, step)
        wall = time.perf_counter() - start
        for f in (plant, ctrl):
            f.fmu.terminate()
    finally:
        plant.close()
        ctrl.close()
    return _result("fmpy", loop, samples, wall, {"algorithm": "Gauss-Seidel (own loop)"})


# --- fmpy, Model Exchange: the continuous loop with fmpy's CVode -----------------------------


class _NoInput:
    """fmpy's solver applies an input object at its root checks; the loop has none."""

    def apply(self, t: float) -> None:
        pass


def _shifted(ptr: Any, offset: int) -> Any:
    """The C array ``ptr`` (a ctypes pointer to double) from entry ``offset`` on."""
    if offset == 0:
        return ptr
    address = ctypes.addressof(ptr.contents) + offset * ctypes.sizeof(ctypes.c_double)
    return ctypes.cast(address, ctypes.POINTER(ctypes.c_double))


def _run_fmpy_me(
    plant_fmu: Path, controller_fmu: Path, loop: LoopInfo, n: int, step: float, log_every: int
) -> CosimResult:
    from fmpy.sundials import CVodeSolver

    duration = n * step
    plant = FmuInstance(plant_fmu, "me", "plant")
    try:
        ctrl = FmuInstance(controller_fmu, "me", "controller")
    except BaseException:
        plant.close()
        raise
    try:
        start = time.perf_counter()
        plant.start(0.0, duration)
        ctrl.start(0.0, duration)
        # one state vector: the plant's z, then the controller's (robust) state xi
        p = plant.fmu
        parts = [(plant, 0), (ctrl, plant.n_states)]
        nx = plant.n_states + ctrl.n_states
        evaluations = 0

        def each(ptr: Any, call: str) -> None:
            for inst, offset in parts:
                if inst.n_states:
                    getattr(inst.fmu, call)(_shifted(ptr, offset), inst.n_states)

        parts_by_name = {"plant": plant, "controller": ctrl}

        def feed() -> None:
            _exchange(loop, parts_by_name)

        def set_time(t: float) -> None:
            p.setTime(t)
            ctrl.fmu.setTime(t)

        def get_dx(dx: Any, size: int) -> None:
            nonlocal evaluations
            feed()
            each(dx, "getContinuousStateDerivatives" if plant.version == 3 else "getDerivatives")
            evaluations += 1

        nominals = "getNominalsOfContinuousStates"
        solver = CVodeSolver(
            nx=nx,
            nz=0,
            get_x=lambda x, size: each(x, "getContinuousStates"),
            set_x=lambda x, size: each(x, "setContinuousStates"),
            get_dx=get_dx,
            get_z=lambda z, size: None,
            get_nominals=lambda x, size: each(x, nominals),
            set_time=set_time,
            input=_NoInput(),
            startTime=0.0,
            relativeTolerance=ME_RTOL,
            maxNumSteps=1_000_000,
        )
        feed()
        samples = [_sample(loop, parts_by_name, 0.0)]
        t = 0.0
        for k in range(log_every, n + log_every, log_every):
            t_next = min(k, n) * step
            _, _, t = solver.step(t, t_next)
            set_time(t)
            p.completedIntegratorStep()
            if ctrl.n_states:
                ctrl.fmu.completedIntegratorStep()
            feed()
            samples.append(_sample(loop, parts_by_name, t))
        wall = time.perf_counter() - start
        for f in (plant, ctrl):
            f.fmu.terminate()
    finally:
        plant.close()
        ctrl.close()
    info = {
        "algorithm": f"Model Exchange, fmpy CVode (BDF, rtol {ME_RTOL:g})",
        "rhs_evaluations": evaluations,
        "output_interval_s": step * log_every,
    }
    return _result("fmpy-me", loop, samples, wall, info)


# --- libcosim ------------------------------------------------------------------------------


def _libcosim() -> Any:
    try:
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    except ImportError as exc:
        raise ToolError(
            f"the libcosim master needs libcosimpy ({exc}); install the co-simulation "
            "engines with: python -m pip install 'rodlift-drake[cosim]'"
        ) from exc
    log_output_level(CosimLogLevel.WARNING)  # it logs every FMI call by default (slow)
    import libcosimpy

    return libcosimpy


def _libcosim_error(what: str) -> ToolError:
    from libcosimpy._internal import get_last_error_message

    return ToolError(f"libcosim {what}: {get_last_error_message()}")


def _step_ns(step: float) -> int:
    step_ns = int(round(step * 1e9))
    if step_ns <= 0 or abs(step_ns - step * 1e9) > 1e-3:
        raise InvalidInput(f"libcosim needs a whole number of nanoseconds, got step {step}")
    return step_ns


def _run_libcosim(
    execution: Any,
    plant: int,
    ctrl: int,
    pports: dict[str, Port],
    cports: dict[str, Port],
    loop: LoopInfo,
    n: int,
    step: float,
    log_every: int,
) -> CosimResult:
    """The one libcosim runner (an execution built from two FMUs or read from an SSP)."""
    from libcosimpy.CosimObserver import CosimObserver

    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    p_x, c_u = pports["x"].vrs, cports["u"].vrs
    index = {"plant": (plant, pports), "controller": (ctrl, cports)}
    logged = [(index[comp][0], index[comp][1][name].vrs) for comp, name in loop.logged()]
    samples = []
    start = time.perf_counter()
    k = 0
    while k < n:
        chunk = min(log_every, n - k)
        if not execution.step(chunk):
            raise _libcosim_error(f"step failed at step {k}")
        if k == 0:  # values after initialisation are only observable after a step
            samples.append(_initial_sample(loop, len(c_u), pports))
        k += chunk
        extra = [observer.last_real_values(slave, vrs) for slave, vrs in logged]
        samples.append(
            (
                k * step,
                observer.last_real_values(plant, p_x),
                observer.last_real_values(ctrl, c_u),
                *extra,
            )
        )
    wall = time.perf_counter() - start
    execution.stop()
    return _result("libcosim", loop, samples, wall, {"algorithm": "fixed-step (Jacobi)"})


def _initial_sample(loop: LoopInfo, nu: int, pports: dict[str, Port]) -> tuple:
    """The sample at t = 0 of a master that cannot read the values after initialisation:
    x0 and, with the vehicle, what the plant starts with (its motors, and the
    controller's commands at t = 0 as its inputs' start values); the controller's u
    and give-way flag are unknown (NaN)."""
    extra = []
    for comp, name in loop.logged():
        if name == "rotor_thrust":
            extra.append(loop.thrust0)
        elif comp == "controller" and name in pports:  # the plant's inputs' start values
            extra.append(np.array(pports[name].start, dtype=float))
        else:
            extra.append(np.full(1, np.nan))
    return (0.0, loop.x0, np.full(nu, np.nan), *extra)


def _libcosim_fmus(
    plant_fmu: Path, controller_fmu: Path, loop: LoopInfo, n: int, step: float, log_every: int
) -> CosimResult:
    _libcosim()
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    pports, cports = read_ports(_md(plant_fmu)), read_ports(_md(controller_fmu))
    execution = CosimExecution.from_step_size(_step_ns(step))
    plant = execution.add_local_slave(CosimLocalSlave(str(plant_fmu), "plant"))
    ctrl = execution.add_local_slave(CosimLocalSlave(str(controller_fmu), "controller"))
    if plant < 0 or ctrl < 0:
        raise _libcosim_error("could not load the FMUs")
    slaves = {"plant": (plant, pports), "controller": (ctrl, cports)}
    for src, dst, port in loop.connections():
        (a, pa), (b, pb) = slaves[src], slaves[dst]
        for va, vb in zip(pa[port].vrs, pb[port].vrs, strict=True):
            execution.connect_real_variables(a, va, b, vb)
    return _run_libcosim(execution, plant, ctrl, pports, cports, loop, n, step, log_every)


def _libcosim_ssp(folder: Path, loop: LoopInfo, n: int, step: float, log_every: int) -> CosimResult:
    _libcosim()
    from libcosimpy.CosimExecution import CosimExecution

    execution = CosimExecution.from_ssp_file(str(folder), _step_ns(step))
    plant = execution.slave_index_from_instance_name("plant")
    ctrl = execution.slave_index_from_instance_name("controller")
    if plant < 0 or ctrl < 0:
        raise _libcosim_error("could not load the SSP")
    pports = read_ports(_md(folder / "resources" / "plant.fmu"))
    cports = read_ports(_md(folder / "resources" / "controller.fmu"))
    result = _run_libcosim(execution, plant, ctrl, pports, cports, loop, n, step, log_every)
    del execution
    return result


# --- ecos ----------------------------------------------------------------------------------


def _ecos() -> Any:
    try:
        import ecospy
    except (ImportError, OSError) as exc:  # OSError: the system library libtbb12 is missing
        raise ToolError(
            f"the ecos master needs ecospy and the system library libtbb12 ({exc}); "
            "python -m pip install 'rodlift-drake[cosim]' and apt-get install libtbb12"
        ) from exc
    return ecospy


ECOS_ARRAYS = (
    "ecos (ecospy 0.7) does not support FMI 3.0 array variables: it calls fmi3GetFloat64 and "
    "fmi3SetFloat64 with one value per value reference (it ignores <Dimension>) and goes on "
    "with stale values when the FMU refuses the call; export the FMUs with "
    "--fmi3-scalars (fmi3_arrays=False) to run FMI 3.0 in ecos"
)


def ecos_names(loop: LoopInfo) -> tuple[list[str], list[str]]:
    """The scalar variables ecos reads (x, u: the FMI 2.0 names)."""
    if loop.fmi3_arrays:
        raise InvalidInput(ECOS_ARRAYS)
    return state_names(), input_names(loop.problem)


def _run_ecos(sim: Any, loop: LoopInfo, n: int, step: float, log_every: int) -> CosimResult:
    xs, us = ecos_names(loop)
    logged = [(comp, port_scalars(loop.problem, name)) for comp, name in loop.logged()]
    start = time.perf_counter()
    sim.init()
    samples = []

    def sample(k: int) -> None:
        extra = [[sim.get_real(f"{comp}::{s}") for s in names] for comp, names in logged]
        samples.append(
            (
                k * step,
                [sim.get_real(f"plant::{s}") for s in xs],
                [sim.get_real(f"controller::{s}") for s in us],
                *extra,
            )
        )

    sample(0)
    k = 0
    while k < n:  # a step count, not step_until: ecos accumulates time in floating point
        chunk = min(log_every, n - k)
        sim.step(chunk)
        k += chunk
        sample(k)
    wall = time.perf_counter() - start
    final = sim.get_time()
    sim.terminate()
    return _result(
        "ecos", loop, samples, wall, {"algorithm": "fixed-step (Jacobi)", "final_time": final}
    )


def _ecos_fmus(
    plant_fmu: Path, controller_fmu: Path, loop: LoopInfo, n: int, step: float, log_every: int
) -> CosimResult:
    ecospy = _ecos()
    ss = ecospy.EcosSimulationStructure()
    try:
        ss.add_model("plant", os.fspath(plant_fmu))
        ss.add_model("controller", os.fspath(controller_fmu))
        ecos_names(loop)  # refuses FMI 3.0 arrays
        for src, dst, port in loop.connections():
            for s in port_scalars(loop.problem, port):
                ss.make_real_connection(f"{src}::{s}", f"{dst}::{s}")
        sim = ecospy.EcosSimulation(structure=ss, step_size=step)
        try:
            return _run_ecos(sim, loop, n, step, log_every)
        finally:
            sim.free()
    finally:
        ss.free()


def _ecos_ssp(ssp: Path, loop: LoopInfo, n: int, step: float, log_every: int) -> CosimResult:
    ecospy = _ecos()
    sim = ecospy.EcosSimulation(ssp_path=os.fspath(ssp), step_size=step)
    try:
        return _run_ecos(sim, loop, n, step, log_every)
    finally:
        sim.free()


# --- the public runners --------------------------------------------------------------------


def _check_master(master: str, loop: LoopInfo) -> None:
    if master not in MASTERS:
        raise InvalidInput(f"master must be one of {list(MASTERS)}, got {master!r}")
    if master == "libcosim" and loop.fmi_version != 2:
        raise InvalidInput(
            "libcosim runs FMI 1.0/2.0 Co-Simulation FMUs only; these are FMI 3.0 (use "
            "--master fmpy or ecos, or export with --fmi-version 2)"
        )
    if master == "ecos" and loop.fmi3_arrays:
        raise InvalidInput(ECOS_ARRAYS)


def _finish(result: CosimResult, n: int, step: float) -> CosimResult:
    if result.master != "fmpy-me":  # Model Exchange has no communication step
        result.info.update({"steps": n, "step_s": step})
    result.info["fmi_version"] = result.loop.fmi_version
    return result


def cosimulate(
    plant_fmu: str | Path,
    controller_fmu: str | Path,
    master: str = "fmpy",
    duration: float | None = None,
    step: float = DEFAULT_STEP,
    log_every: int = 10,
) -> CosimResult:
    """Run the loop of two FMUs in ``master`` for ``duration`` (default: the plant FMU's
    default experiment) at the communication step ``step``."""
    plant_fmu, controller_fmu = Path(plant_fmu), Path(controller_fmu)
    loop = loop_info(plant_fmu, controller_fmu)
    _check_master(master, loop)
    duration = loop.stop_time if duration is None else duration
    n = _steps(duration, step)
    run = {
        "fmpy": _run_fmpy,
        "fmpy-me": _run_fmpy_me,
        "libcosim": _libcosim_fmus,
        "ecos": _ecos_fmus,
    }[master]
    return _finish(run(plant_fmu, controller_fmu, loop, n, step, log_every), n, step)


def ssp_experiment(folder: Path) -> tuple[float | None, float | None]:
    """(stop time, OSP base step) of an extracted SSP's default experiment."""
    root = ET.parse(folder / "SystemStructure.ssd").getroot()
    exp = root.find(f"{{{SSD}}}DefaultExperiment")
    if exp is None:
        return None, None
    stop = exp.get("stopTime")
    alg = exp.find(f".//{{{OSP}}}FixedStepAlgorithm")
    base = None if alg is None else alg.get("baseStepSize")
    return (None if stop is None else float(stop)), (None if base is None else float(base))


def cosimulate_ssp(
    ssp: str | Path,
    master: str = "fmpy",
    duration: float | None = None,
    step: float | None = None,
    log_every: int = 10,
) -> CosimResult:
    """Run an ``.ssp`` of ``rodlift export-ssp`` in ``master``. Duration and step default
    to the SSP's default experiment (stop time, OSP fixed step)."""
    ssp = Path(ssp)
    if not ssp.is_file():
        raise InvalidInput(f"SSP file not found: {ssp}")
    tmp = Path(tempfile.mkdtemp(prefix="rodlift_ssp_"))
    try:
        try:
            with zipfile.ZipFile(ssp) as zf:
                zf.extractall(tmp)
        except zipfile.BadZipFile as exc:
            raise InvalidInput(f"{ssp} is not an SSP (zip) file: {exc}") from exc
        plant, ctrl = tmp / "resources" / "plant.fmu", tmp / "resources" / "controller.fmu"
        if not (tmp / "SystemStructure.ssd").is_file() or not plant.is_file() or not ctrl.is_file():
            raise InvalidInput(
                f"{ssp}: not a rodlift SSP (needs SystemStructure.ssd, resources/plant.fmu and "
                "resources/controller.fmu)"
            )
        loop = loop_info(plant, ctrl)
        _check_master(master, loop)
        stop, base = ssp_experiment(tmp)
        duration = duration if duration is not None else stop
        step = step if step is not None else (base or DEFAULT_STEP)
        if duration is None:
            raise InvalidInput(f"{ssp} has no default experiment: give the duration")
        n = _steps(duration, step)
        if master in ("fmpy", "fmpy-me"):
            run = _run_fmpy if master == "fmpy" else _run_fmpy_me
            result = run(plant, ctrl, loop, n, step, log_every)
        elif master == "libcosim":
            result = _libcosim_ssp(tmp, loop, n, step, log_every)
        else:
            result = _ecos_ssp(ssp, loop, n, step, log_every)
        result.info["ssp"] = str(ssp)
        return _finish(result, n, step)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# --- metrics and files ---------------------------------------------------------------------


def reference_jets(loop: LoopInfo, times: np.ndarray) -> np.ndarray:
    """The controller FMU's built-in reference jet at ``times`` (n_jet x N, the
    problem's jet order): the function the FMU compiled (``codegen.controller_reference``,
    the paper's family or the curve's pieces) on the FMU's reference parameters."""
    from rodlift_drake.model.problems import problem_of
    from rodlift_fmu.codegen import controller_reference

    if loop.external_reference:
        raise InvalidInput(
            "the controller FMU takes its reference from its jet.* inputs: the run's "
            "reference is not known to the FMUs"
        )
    shape = None if loop.curve is None else (loop.curve.degree, loop.curve.pieces)
    order = problem_of(loop.problem).jet_order
    fn = controller_reference(loop.problem, order, shape).map(len(times))
    return np.asarray(fn(np.asarray(times)[None, :], np.tile(loop.reference, (len(times), 1)).T))


def metrics(result: CosimResult) -> tuple[dict[str, np.ndarray], dict[str, float]]:
    """``summary_metrics`` of the run (plant FMU's constants, controller FMU's reference)."""
    from rodlift_drake.metrics import summary_metrics
    from rodlift_drake.params import Params

    loop = result.loop
    jets = reference_jets(loop, result.times)
    params = Params.from_vector(loop.plant_params)
    return summary_metrics(loop.problem, params, result.times, result.x, jets)


SERIES = (
    "position_error_norm",
    "rod_attitude_error_deg",
    "uav_attitude_error_deg",
    "distance_x",
    "distance_y",
)


def vehicle_summary(result: CosimResult) -> dict[str, float]:
    """With the vehicle, the entries ``rodlift simulate`` writes, from the logged
    samples: the rotors' actual thrusts' extremes, the share of the samples at which
    the allocation gave way and (problem 1) the largest joint torque applied. Samples
    a master could not read (NaN: libcosim's controller outputs at t = 0) are left out."""
    if not result.loop.vehicle:
        return {}
    sig = result.signals
    flag = sig["rotor_saturated"][0]
    known = np.isfinite(flag)
    out = {
        "rotor_thrust_max_N": float(np.nanmax(sig["rotor_thrust"])),
        "rotor_thrust_min_N": float(np.nanmin(sig["rotor_thrust"])),
        "rotor_saturated_fraction": float(np.mean(flag[known] > 0.5)),
    }
    if result.loop.joint:
        out["joint_torque_max_Nm"] = float(np.nanmax(np.abs(sig["joint_torque"])))
    return out


def summary(result: CosimResult, scalars: dict[str, float]) -> dict[str, Any]:
    """The content of ``summary.json``."""
    return {
        "problem": result.loop.problem,
        "master": result.master,
        **result.info,
        "duration_s": float(result.times[-1]),
        "wall_time_s": result.wall_time_s,
        **scalars,
        **vehicle_summary(result),
        "metrics_constants": "the plant FMU's constants (start values)",
        "reference": "the controller FMU's built-in reference (reference.* start values: "
        + ("the paper's family)" if result.loop.curve is None else "a curve's pieces)"),
        "note": "a co-simulation is a sampled-data loop: u is held over each step (and "
        "delayed by one step in Jacobi masters), so it deviates from the continuous loop by "
        "O(step)",
    }


def write_outputs(result: CosimResult, out: str | Path) -> list[str]:
    """``log.csv`` (t, x.*, u.*, with the vehicle rotor_command_1..4 and
    rotor_thrust_1..4, the error series) and ``summary.json`` in ``out``, whole or not
    at all. Returns the file names."""
    from rodlift_drake.analysis.report import json_safe

    series, scalars = metrics(result)
    names = ["t", *state_names(), *input_names(result.loop.problem)]
    cols = [result.times[None, :], result.x, result.u]
    for name in ("rotor_command", "rotor_thrust"):  # the columns of simulate's log.csv
        if name in result.signals:
            names += port_scalars(result.loop.problem, name)
            cols.append(result.signals[name])
    keys = [*SERIES, *(["alignment"] if "alignment" in series else [])]
    names += ["rTn" if k == "alignment" else k for k in keys]
    cols += [np.asarray(series[k]).reshape(1, -1) for k in keys]
    data = np.vstack(cols).T
    with output_directory(out) as stage:
        np.savetxt(
            stage / "log.csv", data, delimiter=",", header=",".join(names), comments="", fmt="%.12g"
        )
        (stage / "summary.json").write_text(
            json.dumps(json_safe(summary(result, scalars)), indent=2) + "\n"
        )
    return ["log.csv", "summary.json"]
