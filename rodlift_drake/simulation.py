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

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rodlift_drake import engines
from rodlift_drake.errors import InvalidInput, ScenarioError, SimulationAborted
from rodlift_drake.metrics import summary_metrics
from rodlift_drake.model.functions import check_laws, mapped_numeric, run_outputs_function
from rodlift_drake.model.native import compiled
from rodlift_drake.model.plant import flat_output_offset
from rodlift_drake.model.robust import OFF, RobustSpec
from rodlift_drake.model.robust import state_labels as robust_state_labels
from rodlift_drake.outputs import check_output_directory, output_directory
from rodlift_drake.scenario import ENGINES, Scenario, load_scenario


@dataclass
class SimulationResult:
    scenario: Scenario
    times: np.ndarray
    logs: dict[str, np.ndarray]  # each (rows, len(times))
    summary: dict[str, Any]
    files: list[str] = dataclasses.field(default_factory=list)  # written, relative to out_dir

    def columns(self) -> tuple[list[str], np.ndarray]:
        """CSV header and data (rows = samples)."""
        names, blocks = ["t"], [self.times[None, :]]
        for key, labels in log_labels(self.scenario.problem, self.scenario.robust).items():
            names += labels
            blocks.append(self.logs[key].reshape(len(labels), -1))
        return names, np.vstack(blocks).T


def _xyz(prefix: str) -> list[str]:
    return [f"{prefix}_{c}" for c in "xyz"]


def _mat(prefix: str) -> list[str]:
    return [f"{prefix}_{i}{j}" for i in range(1, 4) for j in range(1, 4)]


def estimate_names(problem: str, robust: RobustSpec) -> list[str]:
    """The estimates a run logs and summarizes: with estimation, the rod mass
    (``estimated_m``) and in problem 2 the tracked point's offset jxy/(l m)
    (``estimated_k``)."""
    if not robust.estimation:
        return []
    return ["estimated_m", "estimated_k"] if problem == "slung" else ["estimated_m"]


def log_labels(problem: str, robust: RobustSpec = OFF) -> dict[str, list[str]]:
    """Column names of every logged quantity, in the public layouts (with ``robust``,
    the controller's state xi and the rod mass it estimates)."""
    x = (
        _xyz("p")
        + _mat("r")
        + _xyz("P")
        + _mat("R")
        + _xyz("v")
        + _xyz("omega")
        + _xyz("V")
        + _xyz("Omega")
    )
    u = ["U"] + _xyz("tau") + (_xyz("tau_m") if problem == "manipulator" else [])
    blocks = (
        ("p_cm", "v_cm", "n", "varpi", "r", "w")
        if problem == "manipulator"
        else ("p_c", "v_c", "r", "w", "n", "varpi")
    )
    y = [f"y.{c}" for b in blocks for c in _xyz(b)]
    return {
        "x": x,
        "u": u,
        "y": y,
        "y_star": [f"y_star.{c[2:]}" for c in y],
        "error": [f"error.{c[2:]}" for c in y],
        "lyapunov": ["V", "W", "W_stated"],
        "tension": _xyz("T"),
        "position_error": _xyz("position_error"),
        "position_error_norm": ["position_error_norm"],
        "rod_attitude_error_deg": ["rod_attitude_error_deg"],
        "uav_attitude_error_deg": ["uav_attitude_error_deg"],
        "distance_x": ["distance_x"],
        "distance_y": ["distance_y"],
        **({"alignment": ["rTn"]} if problem == "slung" else {}),
        **({"xi": [f"xi.{n}" for n in robust_state_labels(problem, robust)]} if robust.any else {}),
        **{name: [name] for name in estimate_names(problem, robust)},
    }


def derived_logs(
    sc: Scenario, times: np.ndarray, x: np.ndarray, xi: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """u, y, y*, y - y*, (V, W, W_stated) and T at every sample of x (and of the
    controller state xi), from the model's functions (what the Diagram's blocks
    compute at the same state); with estimation also the estimates
    (``estimate_names``), from the constants the controller uses."""
    laws = check_laws(sc.problem, sc.laws)
    fn = run_outputs_function(sc.problem, laws, sc.cascade, sc.robust)
    outputs = compiled(fn, force=True)
    n = len(times)
    jets = sc.reference.jet_matrix(sc.problem, times)
    robust = [xi, sc.robust_gains] if sc.robust.any else []
    values = mapped_numeric(outputs, n)(
        x, jets, sc.gains, sc.controller_params.vector(), sc.plant_params.vector(), *robust
    )
    names = ("u", "y", "y_star", "lyapunov", "tension", "params_used")
    logs = {k: v.reshape(-1, n) for k, v in zip(names, values, strict=True)}
    logs["error"] = logs["y"] - logs["y_star"]
    used = logs.pop("params_used")
    if sc.robust.any:
        logs["xi"] = xi
    if sc.robust.estimation:
        logs["estimated_m"] = used[0:1]
    if "estimated_k" in estimate_names(sc.problem, sc.robust):
        logs["estimated_k"] = flat_output_offset(used[0:1], used[2:3], used[7:8])
    return logs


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
        "tracked_point": (
            "centre of mass (m p + M P)/(m + M)"
            if sc.problem == "manipulator"
            else "p - jxy/(l m) r e3"
        ),
        "metrics_constants": "plant (true) constants",
        "robust": {"integral": sc.robust.integral, "estimation": sc.robust.estimation},
        **raw.stats,
        "aborted": raw.aborted,
    }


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
    summary_only: bool = False,
) -> SimulationResult:
    """Run ``scenario`` (a YAML path, a mapping or a ``Scenario``) with its engine,
    or with ``engine`` ("diagram" or "fused") if given; write the output set to
    ``out_dir`` if given. Raises ``SimulationAborted`` (with the result) when a
    guard stopped the run.

    ``summary_only`` (campaigns): the logs hold x and the error series only; u, y,
    y*, V, W and T are evaluated at the last sample alone (for the summary's
    ``lyapunov_final``). It cannot be combined with ``out_dir``."""
    sc = load_scenario(scenario)
    if engine is not None:
        if engine not in ENGINES:
            raise ScenarioError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
        sc = dataclasses.replace(sc, engine=engine)
    if out_dir is not None:
        check_output_directory(out_dir)
    if summary_only and out_dir is not None:
        raise InvalidInput("simulate: summary_only runs write no files; drop out_dir")
    sc.check_feasibility()
    raw = engines.run(sc, progress)
    if summary_only:  # the derived logs at the last sample only
        last_xi = None if raw.xi is None else raw.xi[:, -1:]
        last = derived_logs(sc, raw.times[-1:], raw.x[:, -1:], last_xi)
        kept = ("lyapunov", *estimate_names(sc.problem, sc.robust))
        logs = {"x": raw.x, **{k: last[k] for k in kept}}
    else:
        logs = {"x": raw.x, **derived_logs(sc, raw.times, raw.x, raw.xi)}
    jets = sc.reference.jet_matrix(sc.problem, raw.times)
    series, metrics = summary_metrics(sc.problem, sc.plant_params, raw.times, raw.x, jets)
    logs.update({k: v for k, v in series.items() if k not in ("y", "y_star")})
    result = SimulationResult(sc, raw.times, logs, _summary(sc, raw, metrics, logs))
    if out_dir is not None:
        write_outputs(result, out_dir)
    if raw.aborted is not None:
        raise SimulationAborted(f"simulation of {sc.name!r} stopped: {raw.aborted}", result)
    return result
