"""Run a scenario: validate it, check its reference, integrate its closed loop with
its engine, derive the paper's error measures, and write the output set.

The data flows one way: scenario (pure data) -> engine (the plant state x on the
log grid, ``rodlift_drake.engines``) -> logs derived from x by the model's
functions (u, y, y*, the error, V, W, T: the same code for every engine) ->
metrics (``rodlift_drake.metrics``) -> files (``log.csv``, ``summary.json``,
``figure.png``, and ``animation.html`` when asked for), written as one set
(``rodlift_drake.outputs``).

A run stopped by a guard (``rodlift_drake.guards``) keeps its logs up to the
stop: the output set is written with ``aborted`` (the reason) in summary.json,
then ``SimulationAborted`` is raised with the result.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from rodlift_drake import engines
from rodlift_drake.errors import ScenarioError, SimulationAborted
from rodlift_drake.metrics import summary_metrics
from rodlift_drake.model.forced import FORCE_SIZE, forced_plant_functions
from rodlift_drake.model.functions import (
    check_laws,
    mapped_numeric,
    run_outputs_function,
    vehicle_functions,
)
from rodlift_drake.model.native import compiled
from rodlift_drake.model.plant import flat_output_offset
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.vehicle import vehicle_kind
from rodlift_drake.model.wind import drag_forces
from rodlift_drake.outputs import check_output_directory, output_directory
from rodlift_drake.result import SimulationResult, estimate_names, log_labels
from rodlift_drake.scenario import Scenario, load_scenario
from rodlift_drake.scenario_schema import ENGINES

__all__ = [
    "SimulationResult",
    "derived_logs",
    "log_labels",
    "simulate",
    "simulate_summary",
    "write_outputs",
]


def derived_logs(
    sc: Scenario,
    times: np.ndarray,
    x: np.ndarray,
    xi: np.ndarray | None = None,
    motors: np.ndarray | None = None,
    held: dict[str, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """u, y, y*, y - y*, (V, W, W_stated) and T at every sample of x (and of the
    controller state xi, and the motors' thrusts of a lagged vehicle), from the
    model's functions (what the Diagram's blocks compute at the same state); with
    estimation also the estimates (``estimate_names``), from the constants the
    controller uses; with a vehicle the rotor commands, the rotors' thrusts, the
    allocation's give-way flag and the input the plant received. With sensors the
    controller's quantities (u, y, the error, V, W, ...) are those at the measured
    state x_meas (logged as ``meas``), with a state estimator at its estimate of the
    last sample (``held["x_hat"]``, logged as ``est``); with wind also the wind, and T
    includes the drag (``_condition_logs``). With a sampled controller (``control``) ``held`` holds
    the commands in force at the samples (``RawRun.held``): u, the rotor commands and
    the give-way flag are those, not the continuous law's at the logged state, and the
    plant's input and T follow from them (``_held_logs``); y, the error, V, W stay the
    controller's quantities at the logged state (the continuous law's diagnostics)."""
    laws = check_laws(sc.problem, sc.laws)
    kind = vehicle_kind(sc.vehicle)
    fn = run_outputs_function(sc.problem, laws, sc.cascade, sc.robust, kind)
    outputs = compiled(fn, force=True)
    n = len(times)
    jets = sc.reference.jet_matrix(sc.problem, times)
    robust = [xi, sc.robust_gains] if sc.robust.any else []
    names = ("u", "y", "y_star", "lyapunov", "tension", "params_used")
    if sc.vehicle is not None:
        robust += [motors] if motors is not None else []
        robust += [sc.vehicle.vector()]
        robust += [sc.reference.jet_rate_matrix(sc.problem, times)] if kind == "compensated" else []
        names += ("rotor_command", "rotor_thrust", "saturated", "u_applied")
    # with sensors the controller's side is evaluated at the state it measured; with
    # an estimator at its estimate of the last sample (``held["x_hat"]``)
    measured = x if sc.sensors is None else sc.sensors.measured(times, x)
    estimated = held is not None and "x_hat" in held
    seen = held["x_hat"] if estimated else measured
    values = mapped_numeric(outputs, n)(
        seen, jets, sc.gains, sc.controller_params.vector(), sc.plant_params.vector(), *robust
    )
    logs = {k: v.reshape(-1, n) for k, v in zip(names, values, strict=True)}
    if held is not None:
        logs.update(_held_logs(sc, held, motors))
    if sc.sensors is not None or sc.wind is not None or held is not None:
        logs.update(_condition_logs(sc, times, x, measured, logs))
    if estimated:
        logs["est"] = seen
    logs["error"] = logs["y"] - logs["y_star"]
    used = logs.pop("params_used")
    if sc.robust.any:
        logs["xi"] = xi
    if sc.robust.estimation:
        logs["estimated_m"], logs["estimated_M"] = used[0:1], used[1:2]
    if "estimated_k" in estimate_names(sc.problem, sc.robust):
        logs["estimated_k"] = flat_output_offset(used[0:1], used[2:3], used[7:8])
    return logs


def _held_logs(
    sc: Scenario, held: dict[str, np.ndarray], motors: np.ndarray | None
) -> dict[str, np.ndarray]:
    """A sampled run's commands: u as held (the flight computer's wrench), and with a
    vehicle the held rotor commands and give-way flag, the rotors' thrusts (the lagged
    motors' states, else the commands) and the input the plant received from them
    and the held joint torque."""
    out = {"u": held["u"]}
    if sc.vehicle is None:
        return out
    commands = held["rotor_command"]
    thrusts = motors if sc.vehicle.has_lag else commands
    n = commands.shape[1]
    joint = problem_of(sc.problem).has_joint_torque
    tau_m = held["tau_m"] if joint else np.zeros((0, n))
    plant_input = mapped_numeric(vehicle_functions(sc.problem)["plant_input"], n)
    applied = plant_input(thrusts, tau_m, sc.vehicle.vector())[0].reshape(-1, n)
    out.update(
        rotor_command=commands, rotor_thrust=thrusts, saturated=held["saturated"], u_applied=applied
    )
    return out


def _condition_logs(
    sc: Scenario,
    times: np.ndarray,
    x: np.ndarray,
    seen: np.ndarray,
    logs: dict[str, np.ndarray],
) -> dict[str, np.ndarray]:
    """With sensors, wind or a sampled controller: the measured state (``meas``), the
    wind, and the internal force T at the true state with the input the plant
    received and the drag."""
    out: dict[str, np.ndarray] = {}
    if sc.sensors is not None:
        out["meas"] = seen
    applied = logs["u_applied"] if sc.vehicle is not None else logs["u"]
    force = np.zeros((FORCE_SIZE, len(times)))
    if sc.wind is not None:
        w = sc.wind
        out["wind"] = w.velocity(times)
        force = drag_forces(x, out["wind"], w.air_density, w.drag_uav_m2, w.drag_rod_m2)
    tension = mapped_numeric(forced_plant_functions(sc.problem)["T"], len(times))
    out["tension"] = tension(x, applied, force, sc.plant_params.vector())[0].reshape(3, -1)
    return out


def _conditions_summary(sc: Scenario) -> dict[str, Any]:
    """The seeds of the sensor noise and the turbulence, when they are on."""
    seeds = {}
    if sc.sensors is not None:
        seeds["sensors"] = sc.sensors.seed
    if sc.wind is not None:
        seeds["wind"] = sc.wind.seed
    return {"seeds": seeds} if seeds else {}


def _summary(
    sc: Scenario, raw: engines.RawRun, metrics: dict[str, float], logs: dict[str, np.ndarray]
) -> dict[str, Any]:
    lyapunov = logs["lyapunov"]
    return {
        "problem": sc.problem,
        "scenario": sc.name,
        "engine": sc.engine,
        "duration_s": float(raw.times[-1]),
        "requested_duration_s": sc.duration,
        **metrics,
        "lyapunov_final": float(lyapunov[0, -1]),
        **{k: float(logs[k][0, -1]) for k in estimate_names(sc.problem, sc.robust)},
        "wall_time_s": raw.wall_s,
        "tracked_point": problem_of(sc.problem).tracked_point,
        "metrics_constants": "plant (true) constants",
        "robust": {"integral": sc.robust.integral, "estimation": sc.robust.estimation},
        **_vehicle_summary(sc, logs),
        **_clearance_summary(sc, raw),
        **_conditions_summary(sc),
        **_fit_summary(sc),
        **raw.stats,
        "aborted": raw.aborted,
    }


def _clearance_summary(sc: Scenario, raw: engines.RawRun) -> dict[str, Any]:
    """With obstacles: the bodies' least clearance along the logged true state, when,
    which body, which box and where (``rodlift_drake.obstacles``)."""
    if sc.obstacles is None:
        return {}
    return sc.obstacles.least(raw.times, raw.x)


def _fit_summary(sc: Scenario) -> dict[str, Any]:
    """A reference fitted to samples: the file, its digest and the fit's residual."""
    info = sc.reference.describe()
    return {"reference_fit": info} if "fit_residual_m" in info else {}


def _vehicle_summary(sc: Scenario, logs: dict[str, np.ndarray]) -> dict[str, float]:
    """With a vehicle: the rotors' actual thrusts' extremes over the run, the share of
    the log samples at which the allocation had to give way, and (problem 1) the
    largest joint torque the joint motor gave."""
    if sc.vehicle is None:
        return {}
    out = {
        "rotor_thrust_max_N": float(np.max(logs["rotor_thrust"])),
        "rotor_thrust_min_N": float(np.min(logs["rotor_thrust"])),
        "rotor_saturated_fraction": float(np.mean(logs["saturated"] > 0.5)),
    }
    if problem_of(sc.problem).has_joint_torque:
        out["joint_torque_max_Nm"] = float(np.max(np.abs(logs["u_applied"][4:7])))
    return out


def write_outputs(result: SimulationResult, out_dir: str | Path) -> None:
    """log.csv, summary.json, figure.png (and animation.html) in ``out_dir``, as one
    set (``rodlift_drake.outputs.output_directory``); sets ``result.files``."""
    from rodlift_drake.plotting import plot_result  # matplotlib only when writing

    names, data = result.columns()
    files = ["log.csv", "summary.json", "figure.png"]
    with output_directory(out_dir) as stage:
        np.savetxt(
            stage / "log.csv", data, delimiter=",", header=",".join(names), comments="", fmt="%.12g"
        )
        (stage / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        plot_result(result, stage / "figure.png")
        if result.scenario.animation:
            from rodlift_drake.animation import animation_html

            (stage / "animation.html").write_text(animation_html(result))
            files.append("animation.html")
    result.files = files


def simulate(
    scenario: str | Path | dict[str, Any] | Scenario,
    out_dir: str | Path | None = None,
    progress: bool = False,
    engine: str | None = None,
) -> SimulationResult:
    """Run ``scenario`` (a YAML path, a mapping or a ``Scenario``) with its engine,
    or with ``engine`` ("diagram" or "fused") if given; write the output set to
    ``out_dir`` if given. Raises ``SimulationAborted`` (with the result) when a
    guard stopped the run.

    Examples
    --------
    >>> from rodlift_drake import simulate
    >>> res = simulate({"problem": "slung", "duration": 0.5})  # doctest: +SKIP
    >>> res.column("position_error_norm")[-1]  # doctest: +SKIP
    """
    sc = _with_engine(load_scenario(scenario), engine)
    if out_dir is not None:
        check_output_directory(out_dir)
    sc.check_feasibility()
    raw = engines.run(sc, progress)
    logs = {"x": raw.x, **derived_logs(sc, raw.times, raw.x, raw.xi, raw.motors, raw.held)}
    result = _result(sc, raw, logs)
    if out_dir is not None:
        write_outputs(result, out_dir)
    _raise_if_aborted(sc, raw, result)
    return result


def simulate_summary(
    scenario: str | Path | dict[str, Any] | Scenario, engine: str | None = None
) -> SimulationResult:
    """Run ``scenario`` for its summary (campaigns): the logs hold x, the error
    series and, at the last sample alone, V, W and the estimates (for the summary's
    ``lyapunov_final`` and ``estimated_*``); u, y, y* and T are not evaluated. Writes
    no files; raises ``SimulationAborted`` like ``simulate``."""
    sc = _with_engine(load_scenario(scenario), engine)
    sc.check_feasibility()
    raw = engines.run(sc, False)
    if sc.vehicle is None:  # the derived logs at the last sample only
        last_xi = None if raw.xi is None else raw.xi[:, -1:]
        last_held = None if raw.held is None else {k: v[:, -1:] for k, v in raw.held.items()}
        last = derived_logs(sc, raw.times[-1:], raw.x[:, -1:], last_xi, held=last_held)
    else:  # the rotor metrics need every sample
        last = derived_logs(sc, raw.times, raw.x, raw.xi, raw.motors, raw.held)
    kept = ("lyapunov", *estimate_names(sc.problem, sc.robust))
    if sc.vehicle is not None:
        kept += ("rotor_thrust", "saturated", "u_applied")
    result = _result(sc, raw, {"x": raw.x, **{k: last[k] for k in kept}})
    _raise_if_aborted(sc, raw, result)
    return result


def _with_engine(sc: Scenario, engine: str | None) -> Scenario:
    if engine is None:
        return sc
    if engine not in ENGINES:
        raise ScenarioError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    return sc.replace(engine=engine)


def _result(sc: Scenario, raw: engines.RawRun, logs: dict[str, np.ndarray]) -> SimulationResult:
    jets = sc.reference.jet_matrix(sc.problem, raw.times)
    series, metrics = summary_metrics(sc.problem, sc.plant_params, raw.times, raw.x, jets)
    logs.update({k: v for k, v in series.items() if k not in ("y", "y_star")})
    return SimulationResult(sc, raw.times, logs, _summary(sc, raw, metrics, logs))


def _raise_if_aborted(sc: Scenario, raw: engines.RawRun, result: SimulationResult) -> None:
    if raw.aborted is not None:
        raise SimulationAborted(f"simulation of {sc.name!r} stopped: {raw.aborted}", result)
