"""Closed-loop co-simulation of the plant FMU and the controller FMU in external
masters, and the paper's error measures of the result.

- ``run_fmpy``: a master loop of our own on fmpy's ``FMU2Slave`` API, Gauss-Seidel
  (at each communication point: plant outputs x -> controller inputs, controller
  outputs u -> plant inputs, then both step), so the plant sees u(t_k, x_k): no
  delay, only the zero-order hold of u over the step.
- ``run_libcosim`` (OSP libcosim, ``libcosimpy``) and ``run_ecos`` (``ecospy``): their
  fixed-step algorithms exchange values Jacobi-style after each step, so the
  plant integrates [t_k, t_k+1] with the controller's output computed from
  x_{k-1}: a delay of one communication step on top of the hold.
- ``run_ssp_libcosim`` / ``run_ssp_ecos``: the same from an ``.ssp`` file.

Each returns a ``CosimResult`` sampled every ``log_every`` communication steps.
``libcosimpy`` and ``ecospy`` are imported only when their master is used.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rodlift_drake.errors import InvalidInput
from rodlift_drake.scenario import Scenario, load_scenario

TAIL_SECONDS = 2.0


@dataclass
class CosimResult:
    master: str
    times: np.ndarray
    x: np.ndarray  # (36, N)
    u: np.ndarray  # (nu, N)
    wall_time_s: float
    info: dict[str, Any] = field(default_factory=dict)


def _variables(fmu: str | Path) -> tuple[Any, dict[str, Any]]:
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    return md, {v.name: v for v in md.modelVariables}


def _x_names() -> list[str]:
    from rodlift_fmu.variables import state_names

    return state_names()


def _u_names(problem: str) -> list[str]:
    from rodlift_fmu.variables import input_names

    return input_names(problem)


def _problem_of(md: Any) -> str:
    """Problem 1 has the joint torque inputs/outputs u.tau_m_*."""
    names = {v.name for v in md.modelVariables}
    return "manipulator" if "u.tau_m_x" in names else "slung"


def _steps(duration: float, step: float) -> int:
    n = int(round(duration / step))
    if n <= 0 or abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise InvalidInput(f"duration {duration} must be a whole number of steps {step}")
    return n


def run_fmpy(
    plant_fmu: str | Path,
    controller_fmu: str | Path,
    duration: float,
    step: float = 1e-3,
    log_every: int = 10,
) -> CosimResult:
    """Our own Gauss-Seidel master on fmpy's FMU2Slave (see the module docstring)."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    n = _steps(duration, step)
    pmd, pvars = _variables(plant_fmu)
    cmd, cvars = _variables(controller_fmu)
    problem = _problem_of(pmd)
    xs, us = _x_names(), _u_names(problem)
    dirs = [extract(str(plant_fmu)), extract(str(controller_fmu))]
    try:
        plant = FMU2Slave(
            guid=pmd.guid,
            unzipDirectory=dirs[0],
            modelIdentifier=pmd.coSimulation.modelIdentifier,
            instanceName="plant",
        )
        ctrl = FMU2Slave(
            guid=cmd.guid,
            unzipDirectory=dirs[1],
            modelIdentifier=cmd.coSimulation.modelIdentifier,
            instanceName="controller",
        )
        p_x = [pvars[s].valueReference for s in xs]
        p_u = [pvars[s].valueReference for s in us]
        c_x = [cvars[s].valueReference for s in xs]
        c_u = [cvars[s].valueReference for s in us]
        start = time.perf_counter()
        for fmu in (plant, ctrl):
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0, stopTime=duration)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        times, x_log, u_log = [], [], []
        for k in range(n + 1):
            t = k * step
            x = plant.getReal(p_x)
            ctrl.setReal(c_x, x)
            u = ctrl.getReal(c_u)
            if k % log_every == 0 or k == n:
                times.append(t)
                x_log.append(x)
                u_log.append(u)
            if k == n:
                break
            plant.setReal(p_u, u)
            plant.doStep(t, step)
            ctrl.doStep(t, step)
        wall = time.perf_counter() - start
        for fmu in (plant, ctrl):
            fmu.terminate()
            fmu.freeInstance()
    finally:
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)
    return CosimResult(
        "fmpy",
        np.array(times),
        np.array(x_log).T,
        np.array(u_log).T,
        wall,
        {"algorithm": "Gauss-Seidel (own loop)", "steps": n},
    )


def _libcosim_quiet() -> None:
    """libcosim logs every FMI call at its default level (slow, and noisy)."""
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.WARNING)


def _libcosim_run(
    execution: Any,
    plant: int,
    ctrl: int,
    pvars: dict,
    cvars: dict,
    problem: str,
    n: int,
    step: float,
    log_every: int,
    x0: np.ndarray,
    master: str,
) -> CosimResult:
    from libcosimpy.CosimObserver import CosimObserver

    xs, us = _x_names(), _u_names(problem)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    p_x = [pvars[s].valueReference for s in xs]
    c_u = [cvars[s].valueReference for s in us]
    times, x_log, u_log = [], [], []
    start = time.perf_counter()
    k = 0
    while k < n:
        chunk = min(log_every, n - k)
        if not execution.step(chunk):
            from libcosimpy._internal import get_last_error_message

            raise RuntimeError(f"libcosim step failed at step {k}: {get_last_error_message()}")
        if k == 0:  # values after initialisation are only observable after a step
            times.append(0.0)
            x_log.append(np.asarray(x0, dtype=float))
            u_log.append(np.full(len(us), np.nan))
        k += chunk
        times.append(k * step)
        x_log.append(observer.last_real_values(plant, p_x))
        u_log.append(observer.last_real_values(ctrl, c_u))
    wall = time.perf_counter() - start
    execution.stop()
    return CosimResult(
        master,
        np.array(times),
        np.array(x_log, dtype=float).T,
        np.array(u_log, dtype=float).T,
        wall,
        {"algorithm": "fixed-step (Jacobi)", "steps": n},
    )


def run_libcosim(
    plant_fmu: str | Path,
    controller_fmu: str | Path,
    duration: float,
    step: float = 1e-3,
    log_every: int = 10,
) -> CosimResult:
    """OSP libcosim's fixed-step master (times in integer nanoseconds)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave

    _libcosim_quiet()
    n = _steps(duration, step)
    step_ns = int(round(step * 1e9))
    if step_ns <= 0 or abs(step_ns - step * 1e9) > 1e-3:
        raise InvalidInput(f"libcosim needs a whole number of nanoseconds, got step {step}")
    pmd, pvars = _variables(plant_fmu)
    _, cvars = _variables(controller_fmu)
    problem = _problem_of(pmd)
    execution = CosimExecution.from_step_size(step_ns)
    plant = execution.add_local_slave(CosimLocalSlave(str(plant_fmu), "plant"))
    ctrl = execution.add_local_slave(CosimLocalSlave(str(controller_fmu), "controller"))
    if plant < 0 or ctrl < 0:
        from libcosimpy._internal import get_last_error_message

        raise RuntimeError(f"libcosim could not load the FMUs: {get_last_error_message()}")
    for s in _x_names():
        execution.connect_real_variables(
            plant, pvars[s].valueReference, ctrl, cvars[s].valueReference
        )
    for s in _u_names(problem):
        execution.connect_real_variables(
            ctrl, cvars[s].valueReference, plant, pvars[s].valueReference
        )
    x0 = np.array([cvars[s].start for s in _x_names()], dtype=float)
    return _libcosim_run(
        execution, plant, ctrl, pvars, cvars, problem, n, step, log_every, x0, "libcosim"
    )


def run_ssp_libcosim(
    ssp: str | Path, duration: float, step: float = 1e-3, log_every: int = 10
) -> CosimResult:
    """The ``.ssp`` of ``export_ssp`` in libcosim (instances ``plant`` and ``controller``)."""
    from libcosimpy.CosimExecution import CosimExecution

    _libcosim_quiet()
    n = _steps(duration, step)
    tmp = tempfile.mkdtemp(prefix="rodlift_ssp_")
    try:
        with zipfile.ZipFile(ssp) as zf:
            zf.extractall(tmp)
        execution = CosimExecution.from_ssp_file(tmp, int(round(step * 1e9)))
        plant = execution.slave_index_from_instance_name("plant")
        ctrl = execution.slave_index_from_instance_name("controller")
        pmd, pvars = _variables(Path(tmp) / "resources" / "plant.fmu")
        _, cvars = _variables(Path(tmp) / "resources" / "controller.fmu")
        x0 = np.array([cvars[s].start for s in _x_names()], dtype=float)
        result = _libcosim_run(
            execution,
            plant,
            ctrl,
            pvars,
            cvars,
            _problem_of(pmd),
            n,
            step,
            log_every,
            x0,
            "libcosim (SSP)",
        )
        del execution
        return result
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _ecos_run(
    sim: Any, problem: str, n: int, step: float, log_every: int, master: str
) -> CosimResult:
    xs, us = _x_names(), _u_names(problem)
    start = time.perf_counter()
    sim.init()
    times, x_log, u_log = [], [], []

    def sample(k: int) -> None:
        times.append(k * step)
        x_log.append([sim.get_real(f"plant::{s}") for s in xs])
        u_log.append([sim.get_real(f"controller::{s}") for s in us])

    sample(0)
    k = 0
    while k < n:  # a step count, not step_until: ecos accumulates time in floating point
        chunk = min(log_every, n - k)
        sim.step(chunk)
        k += chunk
        sample(k)
    wall = time.perf_counter() - start
    sim.terminate()
    return CosimResult(
        master,
        np.array(times),
        np.array(x_log, dtype=float).T,
        np.array(u_log, dtype=float).T,
        wall,
        {"algorithm": "fixed-step (Jacobi)", "steps": n, "final_time": sim.get_time()},
    )


def run_ecos(
    plant_fmu: str | Path,
    controller_fmu: str | Path,
    duration: float,
    step: float = 1e-3,
    log_every: int = 10,
) -> CosimResult:
    """The ecos fixed-step master (needs the system library libtbb12)."""
    from ecospy import EcosSimulation, EcosSimulationStructure

    n = _steps(duration, step)
    pmd, _ = _variables(plant_fmu)
    problem = _problem_of(pmd)
    ss = EcosSimulationStructure()
    ss.add_model("plant", os.fspath(plant_fmu))
    ss.add_model("controller", os.fspath(controller_fmu))
    for s in _x_names():
        ss.make_real_connection(f"plant::{s}", f"controller::{s}")
    for s in _u_names(problem):
        ss.make_real_connection(f"controller::{s}", f"plant::{s}")
    sim = EcosSimulation(structure=ss, step_size=step)
    try:
        return _ecos_run(sim, problem, n, step, log_every, "ecos")
    finally:
        sim.free()
        ss.free()


def run_ssp_ecos(
    ssp: str | Path, duration: float, step: float = 1e-3, log_every: int = 10
) -> CosimResult:
    """The ``.ssp`` of ``export_ssp`` in ecos."""
    from ecospy import EcosSimulation

    n = _steps(duration, step)
    with zipfile.ZipFile(ssp) as zf:
        tmp = tempfile.mkdtemp(prefix="rodlift_ssp_")
        zf.extract("resources/plant.fmu", tmp)
    try:
        pmd, _ = _variables(Path(tmp) / "resources" / "plant.fmu")
        problem = _problem_of(pmd)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    sim = EcosSimulation(ssp_path=os.fspath(ssp), step_size=step)
    try:
        return _ecos_run(sim, problem, n, step, log_every, "ecos (SSP)")
    finally:
        sim.free()


def error_metrics(
    scenario: str | Path | dict | Scenario, times: np.ndarray, x: np.ndarray
) -> dict[str, Any]:
    """The paper's error measures of a logged run (as in ``rodlift_drake.simulate``),
    with the plant's true constants: the series ``position_error_norm``,
    ``rod_attitude_error_deg``, ``uav_attitude_error_deg`` and the tail/final summary."""
    from rodlift_drake.metrics import tracking_errors

    sc = load_scenario(scenario)
    jets = np.array([sc.reference.jet_vector(sc.problem, t) for t in times]).T
    err = tracking_errors(sc.problem, sc.plant_params, x, jets)
    tail = times >= times[-1] - TAIL_SECONDS
    return {
        "position_error_norm": err["position_error_norm"],
        "rod_attitude_error_deg": err["rod_attitude_error_deg"],
        "uav_attitude_error_deg": err["uav_attitude_error_deg"],
        "position_error_final_m": float(err["position_error_norm"][-1]),
        "position_error_tail_max_m": float(np.max(err["position_error_norm"][tail])),
        "rod_attitude_error_tail_max_deg": float(np.max(err["rod_attitude_error_deg"][tail])),
        "uav_attitude_error_tail_max_deg": float(np.max(err["uav_attitude_error_deg"][tail])),
    }
