"""``rodlift plan TASK.yaml --out DIR``: plan a task (``rodlift_drake.planning.
planner``) and write DIR/scenario.yaml (the base scenario flying the planned
reference, from the task's start at rest: ``rodlift simulate`` runs it),
DIR/plan.json (``status``, ``duration_s``, ``min_clearance_m`` and ``rotor_margin_N``
along the planned reference, ``solve_time_s`` and the dense check), DIR/plan.png and
DIR/animation.html (Meshcat: the planned bodies and the obstacles), whole or not at
all. Exit code 0 when planned, 2 on invalid input or when no plan
meets the task (the message names what binds).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rodlift_drake.cli_common import Formatter, written_files

PLAN_EXAMPLES = """\
examples:
  rodlift plan diagrams/tasks/window.yaml --out out/window
  rodlift simulate out/window/scenario.yaml --out out/window_flown
"""

#: The figure's samples along the plan.
FIGURE_SAMPLES = 600
#: The least integrator accuracy of the planned scenario (``planned_scenario``).
PLANNED_ACCURACY = 1e-8


def planned_scenario(task, result) -> dict[str, Any]:
    """The base scenario's file, its reference the plan's waypoints (rest ends), its
    initial state the reference's equilibrium at t = 0 (the start, at rest), its
    duration the plan's and ``planner.hold_s`` at the goal, on the diagram engine
    (the fused engine takes the paper's family only), with the task's obstacles and
    bodies (the run's summary reports the flown clearance; the guards stop a
    collision), its integrator's accuracy at least ``PLANNED_ACCURACY``."""
    from rodlift_drake.schema import load_yaml

    data = load_yaml(task.base)
    data["name"] = f"{task.name}_planned"
    data["engine"] = "diagram"
    data["duration"] = round(result.duration + task.planner["hold_s"], 9)
    data["reference"] = {"type": "waypoints", "ends": "rest", "points": result.points}
    data["initial_state"] = {"type": "equilibrium"}
    # the plan is smooth to the order K the laws need, its (K+1)-th derivative jumps
    # at its points, and the vehicle's lag compensation differentiates the command
    # once more: the loop's right-hand side jumps there, and an error control of
    # 1e-10 asks for steps below the guards' least step to cross the jump
    integrator = dict(data.get("integrator") or {})
    integrator["accuracy"] = max(float(integrator.get("accuracy", 0.0)), PLANNED_ACCURACY)
    data["integrator"] = integrator
    data["obstacles"] = [{"min": lo.tolist(), "max": hi.tolist()} for lo, hi in task.boxes]
    data["bodies"] = {
        "rod": {"length_m": task.rod_length, "radius_m": task.rod_radius},
        "uav": {"radius_m": task.uav_radius},
    }
    return data


def run_plan(task_path: str | Path, out: str | Path, quiet: bool = False) -> dict[str, Any]:
    """Plan, check and write (the module doc); returns plan.json's content."""
    import yaml

    from rodlift_drake.errors import TrajectoryError
    from rodlift_drake.outputs import check_output_directory, output_directory
    from rodlift_drake.planning import planner
    from rodlift_drake.planning.figure import plot_plan
    from rodlift_drake.planning.task import load_task
    from rodlift_drake.scenario import load_scenario

    check_output_directory(out)
    task = load_task(task_path)
    base = load_scenario(task.base)
    result = planner.plan(task, base)
    found = planner.binding(task, base, result.check)
    if result.status != "solved" or found:
        why = "; ".join(found) or "the solver found no point within the limits"
        raise TrajectoryError(
            f"{task.name}: no plan meets the task (IPOPT: {result.status}, "
            f"{result.iterations} iterations): {why}"
        )
    scenario = planned_scenario(task, result)
    flown = load_scenario(scenario)
    flown.check_feasibility()  # the check every run makes, on the planned reference
    summary = {
        "status": result.status,
        "duration_s": result.duration,
        "min_clearance_m": result.check.get("min_clearance_m"),
        "rotor_margin_N": result.check.get("rotor_margin_N"),
        "solve_time_s": result.solve_time,
        "iterations": result.iterations,
        "samples": result.samples,
        "sample_rounds": result.rounds,
        "note": result.message,
        "check": result.check,
    }
    times, x = planner.planned_states(task, base, result, FIGURE_SAMPLES)
    joint, axis = planner.poses(x)
    header = (
        f"# planned by rodlift plan from {Path(task_path).name} (base {task.base.name}): "
        f"{result.duration:.3f} s, clearance {summary['min_clearance_m']:.4f} m along the plan\n"
    )
    with output_directory(out) as staging:
        (staging / "scenario.yaml").write_text(
            header + yaml.safe_dump(scenario, sort_keys=False, default_flow_style=None)
        )
        (staging / "plan.json").write_text(json.dumps(summary, indent=2) + "\n")
        plot_plan(task, times, joint, axis, staging / "plan.png")
        (staging / "animation.html").write_text(plan_animation(task, base, result))
    return summary


def plan_animation(task, base, result) -> str:
    """The planned reference's bodies (the state x* = h(y*) the controller steers to)
    with the task's obstacles, as a Meshcat page (``rodlift_drake.animation``)."""
    from rodlift_drake.animation import FRAMES_PER_SECOND, scene_html
    from rodlift_drake.obstacles import Obstacles
    from rodlift_drake.planning import planner

    n = int(result.duration * FRAMES_PER_SECOND) + 2
    times, x = planner.planned_states(task, base, result, n)
    ref = planner.planned_reference(task, result).jet_matrix(task.problem, times)[0:3]
    bodies = Obstacles(tuple(task.boxes), task.rod_length, task.rod_radius, task.uav_radius)
    return scene_html(times, x, ref, float(base.plant_params.l), bodies)


def _run(args: argparse.Namespace) -> int:
    summary = run_plan(args.task, args.out, args.quiet)
    if not args.quiet:
        print(
            f"planned in {summary['solve_time_s']:.1f} s: {summary['duration_s']:.3f} s, "
            f"clearance {summary['min_clearance_m']:.4f} m, rotor margin "
            f"{summary['rotor_margin_N']:.3f} N"
        )
    print(written_files(args.out, ["scenario.yaml", "plan.json", "plan.png", "animation.html"]))
    return 0


def add_parsers(subparsers, parents) -> None:
    """Register ``rodlift plan`` (the ``add_parsers(subparsers, parents)`` plugin
    signature of ``rodlift_drake.cli``)."""
    p = subparsers.add_parser(
        "plan",
        parents=parents,
        help="plan a reference through obstacles within the vehicle's limits",
        description=__doc__,
        epilog=PLAN_EXAMPLES,
        formatter_class=Formatter,
    )
    p.add_argument("task", help="task YAML (e.g. diagrams/tasks/window.yaml)")
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--quiet", action="store_true", help="only the closing line")
    p.set_defaults(run=_run)


__all__ = ["add_parsers", "plan_animation", "planned_scenario", "run_plan"]
