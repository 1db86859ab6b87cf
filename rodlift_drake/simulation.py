"""Run a scenario: the closed-loop Diagram in Drake's Simulator, then the paper's
error measures, a summary, and the files ``log.csv``, ``summary.json``,
``figure.png`` (and ``animation.html`` when asked for) in an output folder.

Files are written only after the scenario validated and the reference passed
its checks, each through a temporary file renamed into place. A run stopped by
a guard (problem 2: r^T n below ``guards.min_alignment``; a non-finite state)
still writes what was logged up to the stop, then raises ``SimulationAborted``.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from rodlift_drake.errors import ScenarioError, SimulationAborted
from rodlift_drake.metrics import summary_metrics
from rodlift_drake.model.functions import transform_functions
from rodlift_drake.outputs import output_directory
from rodlift_drake.scenario import Scenario, load_scenario
from rodlift_drake.systems.diagram import build_closed_loop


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
        for key, labels in log_labels(self.scenario.problem).items():
            names += labels
            blocks.append(self.logs[key].reshape(len(labels), -1))
        return names, np.vstack(blocks).T


def _xyz(prefix: str) -> list[str]:
    return [f"{prefix}_{c}" for c in "xyz"]


def _mat(prefix: str) -> list[str]:
    return [f"{prefix}_{i}{j}" for i in range(1, 4) for j in range(1, 4)]


def log_labels(problem: str) -> dict[str, list[str]]:
    """Column names of every logged quantity, in the public layouts."""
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
    }


class _Monitor:
    """Progress on the terminal, and the run's guards."""

    def __init__(self, scenario: Scenario, plant, diagram, progress: bool):
        self.scenario, self.plant, self.diagram = scenario, plant, diagram
        self.progress = progress
        self.next_report = 0.0
        self.reason: str | None = None
        self._alignment = (
            transform_functions("slung")["alignment"] if scenario.problem == "slung" else None
        )
        self._tty = sys.stderr.isatty()

    def __call__(self, root_context) -> EventStatus:
        t = root_context.get_time()
        if self.progress and t >= self.next_report:
            frac = t / self.scenario.duration
            end = "\r" if self._tty else "\n"
            print(
                f"  simulating {self.scenario.name}: t = {t:7.3f} / "
                f"{self.scenario.duration:g} s ({100 * frac:5.1f} %)",
                end=end,
                file=sys.stderr,
                flush=True,
            )
            self.next_report += self.scenario.duration / 20
        x = self.plant.GetOutputPort("x").Eval(self.plant.GetMyContextFromRoot(root_context))
        if not np.all(np.isfinite(x)):
            self.reason = f"the state became non-finite at t = {t:.6g} s"
            return EventStatus.ReachedTermination(self.diagram, self.reason)
        if self._alignment is not None:
            rtn = float(self._alignment(x))
            if rtn < self.scenario.min_alignment:
                self.reason = (
                    f"r^T n = {rtn:.4g} fell below guards.min_alignment = "
                    f"{self.scenario.min_alignment:g} at t = {t:.6g} s: the rod axis is nearly "
                    "orthogonal to the UAV thrust axis, where U^cl (56) is undefined"
                )
                return EventStatus.ReachedTermination(self.diagram, self.reason)
        return EventStatus.Succeeded()


def _summary(
    scenario: Scenario,
    times: np.ndarray,
    metrics: dict[str, float],
    lyapunov: np.ndarray,
    wall: float,
    stats: dict[str, Any],
) -> dict[str, Any]:
    return {
        "problem": scenario.problem,
        "scenario": scenario.name,
        "duration_s": float(times[-1]),
        "requested_duration_s": scenario.duration,
        **metrics,
        "lyapunov_final": float(lyapunov[0, -1]),
        "wall_time_s": wall,
        "tracked_point": (
            "centre of mass (m p + M P)/(m + M)"
            if scenario.problem == "manipulator"
            else "p - jxy/(l m) r e3"
        ),
        "metrics_constants": "plant (true) constants",
        **stats,
    }


def write_outputs(result: SimulationResult, out_dir: Path, animation_html: str | None) -> None:
    """log.csv, summary.json, figure.png (and animation.html) in ``out_dir``, as one
    set (``rodlift_drake.outputs.output_directory``)."""
    from rodlift_drake.plotting import plot_result  # matplotlib only when writing

    names, data = result.columns()
    with output_directory(out_dir) as stage:
        np.savetxt(
            stage / "log.csv", data, delimiter=",", header=",".join(names), comments="", fmt="%.12g"
        )
        (stage / "summary.json").write_text(json.dumps(result.summary, indent=2) + "\n")
        plot_result(result, stage / "figure.png")
        files = ["log.csv", "summary.json", "figure.png"]
        if animation_html is not None:
            (stage / "animation.html").write_text(animation_html)
            files.append("animation.html")
    result.files = files


def simulate(
    scenario: str | Path | dict[str, Any] | Scenario,
    out_dir: str | Path | None = None,
    progress: bool = False,
    engine: str | None = None,
) -> SimulationResult:
    """Run ``scenario`` (path, mapping or ``Scenario``); write files to ``out_dir`` if given."""
    sc = load_scenario(scenario)
    if engine not in (None, "diagram"):
        raise ScenarioError(f"engine {engine!r} is not available; use 'diagram'")
    sc.check_feasibility()
    loop = build_closed_loop(sc.closed_loop_config())
    simulator = Simulator(loop.diagram)
    integrator = ResetIntegratorFromFlags(
        simulator, sc.integrator["scheme"], sc.integrator["max_step"]
    )
    integrator.set_target_accuracy(sc.integrator["accuracy"])  # ignored by fixed-step schemes
    monitor = _Monitor(sc, loop.plant, loop.diagram, progress)
    simulator.set_monitor(monitor)
    start = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(sc.duration)
    wall = time.perf_counter() - start
    if progress:
        print(file=sys.stderr)
    context = simulator.get_context()
    logs, times = {}, None
    for name, sink in loop.loggers.items():
        log = sink.FindLog(context)
        times = log.sample_times()
        logs[name] = log.data()
    jets = np.array([sc.reference.jet_vector(sc.problem, t) for t in times]).T
    series, metrics = summary_metrics(sc.problem, sc.plant_params, times, logs["x"], jets)
    logs.update({k: v for k, v in series.items() if k not in ("y", "y_star")})
    stats = {
        "integrator": sc.integrator["scheme"],
        "integrator_accuracy": sc.integrator["accuracy"],
        "steps": int(integrator.get_num_steps_taken()),
        "derivative_evaluations": int(integrator.get_num_derivative_evaluations()),
        "aborted": monitor.reason,
    }
    summary = _summary(sc, times, metrics, logs["lyapunov"], wall, stats)
    result = SimulationResult(sc, times, logs, summary)
    if out_dir is not None:
        html = None
        if sc.animation:
            from rodlift_drake.animation import animation_html

            html = animation_html(result)
        write_outputs(result, Path(out_dir), html)
    if monitor.reason is not None:
        raise SimulationAborted(f"simulation of {sc.name!r} stopped: {monitor.reason}", result)
    return result
