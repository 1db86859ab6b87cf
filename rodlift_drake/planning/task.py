"""The planning task file of ``rodlift plan TASK.yaml``: its schema and validation.

A task names a base scenario (the constants, the controller and the vehicle, a path
relative to the task file), the start and the goal of the flat outputs at rest
(problem 1: the reference's p*, the rod's centre of mass, and the rod axis r*, as a
``waypoints`` reference takes them; the centre of mass of rod and UAV that the
controller tracks is p* + l M/(m+M) r*, (31)), optional via points, the duration (``free``:
the least time within the limits), the limits, the bodies and the obstacles
(axis-aligned boxes). ``load_task`` validates it against ``TASK_SCHEMA`` (the
scenario schema's machinery) and refuses with ``ScenarioError`` naming the key:
a box with min > max, a start or a goal whose bodies are inside an obstacle or
closer to one than ``clearance_m``, a negative radius, a rod shorter than the
distance l from the joint to its centre of mass.

The bodies: the rod is the segment from the joint (the UAV's centre of mass, which
the paper puts at the joint) along -r of ``length_m`` with ``radius_m``; the plant
puts the rod's centre of mass at the distance l from the joint (the preset's l =
0.5 m), so a uniform rod has length 2 l (the shipped tasks: 1.0 m). The UAV is a
sphere of ``radius_m`` at its centre of mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.problems import problem_of
from rodlift_drake.obstacles import bodies_section, obstacles_field, parse_bodies, parse_boxes
from rodlift_drake.schema import Field, Section, check_mapping, load_yaml, resolve_section

_POSE = Section(
    {
        "p": Field(
            "vector",
            None,
            "the reference's p* (problem 1: the rod's centre)",
            "m",
            size=3,
            required=True,
        ),
        "r": Field("vector", None, "the rod axis (non-zero; problem 1, default e3)", size=3),
    },
    "a pose of the flat outputs, at rest",
)

TASK_SCHEMA = Section(
    {
        "name": Field("string", None, "the task's name (default: the file's stem)"),
        "problem": Field("string", None, "the problem (as the base scenario's)", required=True),
        "base": Field(
            "string", None, "the base scenario, relative to the task file", required=True
        ),
        "start": _POSE,
        "goal": _POSE,
        "via": Field(
            "records",
            [],
            "points to pass (in order; without times the planner places them)",
            item=Section(
                {
                    "p": Field("vector", None, "the reference's p*", "m", size=3, required=True),
                    "r": Field("vector", None, "rod axis (optional)", size=3),
                    "t": Field(
                        "number",
                        None,
                        "when to pass it (a fixed duration only; all via points or none)",
                        "s",
                        above=0,
                    ),
                }
            ),
        ),
        "limits": Section(
            {
                "uav_tilt_max_deg": Field(
                    "number", 40.0, "UAV thrust axis from vertical", "deg", above=0, below=90
                ),
                "rod_tilt_max_deg": Field(
                    "number", 85.0, "rod axis from vertical", "deg", above=0, below=90
                ),
                "speed_max_m_s": Field(
                    "number", 2.0, "speed of the UAV and of the rod's centre", "m/s", above=0
                ),
                "rotor_margin_N": Field(
                    "number",
                    0.5,
                    "kept from both rotor limits by the plan (tracking headroom)",
                    "N",
                    minimum=0,
                ),
                "joint_torque_margin_Nm": Field(
                    "number", 0.2, "kept below the joint motor's limit", "N m", minimum=0
                ),
            }
        ),
        "bodies": bodies_section(True),
        "obstacles": obstacles_field(),
        "clearance_m": Field("number", 0.05, "kept from every box", "m", minimum=0),
        "planner": Section(
            {
                "points": Field(
                    "integer", 7, "free waypoints between start and goal", minimum=1, below=40
                ),
                "samples": Field("integer", 80, "times the constraints are imposed at", minimum=4),
                "rod_points": Field(
                    "integer", 15, "points along the rod the clearance is imposed at", minimum=2
                ),
                "duration_guess_s": Field(
                    "number",
                    0.0,
                    "initial guess of a free duration (0: from the distance)",
                    "s",
                    minimum=0,
                ),
                "allowance_m": Field(
                    "number", 0.012, "asked beyond clearance_m at the samples", "m", minimum=0
                ),
                "refinements": Field(
                    "integer", 2, "re-solves with a larger allowance if short", minimum=0
                ),
                "start": Field(
                    "choice",
                    "auto",
                    "a free duration: solve the least time from the guess (direct), or a "
                    "fixed duration of twice the guess first and the least time from it "
                    "(slow); auto: direct when the rod's axis is a flat output (problem 1), "
                    "else slow (the rod's swing follows p*)",
                    choices=("auto", "direct", "slow"),
                ),
                "sample_rounds": Field(
                    "integer",
                    3,
                    "re-solves with the dense check's worst times added as samples",
                    minimum=0,
                ),
                "swing": Field(
                    "boolean",
                    True,
                    "place the bodies by the flatness maps (false: at rest at p*, the "
                    "rod's swing ignored; to show what the swing does)",
                ),
                "max_iterations": Field("integer", 500, "IPOPT's iteration limit", minimum=1),
                "hold_s": Field(
                    "number",
                    3.0,
                    "the flown scenario's time at the goal after the plan",
                    "s",
                    minimum=0,
                ),
            }
        ),
    }
)


@dataclass(frozen=True)
class Task:
    """A validated task (``load_task``)."""

    name: str
    problem: str
    base: Path
    start: dict[str, np.ndarray]
    goal: dict[str, np.ndarray]
    via: list[dict[str, np.ndarray | None]]
    duration: float | None  # None: free (minimum time)
    limits: dict[str, float]
    rod_length: float
    rod_radius: float
    uav_radius: float
    boxes: list[tuple[np.ndarray, np.ndarray]]
    clearance: float
    planner: dict[str, Any]
    raw: dict[str, Any] = field(default_factory=dict, repr=False)


def _unit(where: str, vec: list[float]) -> np.ndarray:
    v = np.asarray(vec, float)
    n = float(np.linalg.norm(v))
    if not n > 1e-9:
        raise ScenarioError(f"{where}: must be a non-zero vector, got {vec!r}")
    return v / n


def _duration(value: Any) -> float | None:
    if value is None or value == "free":
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"duration: expected 'free' or a number of seconds, got {value!r}")
    if not (0 < value < math.inf):
        raise ScenarioError(f"duration: must be finite and > 0 s, got {value!r}")
    return float(value)


def parse_task(data: Any, where: Path | None = None, name: str = "task") -> Task:
    """Validate a task mapping; ``where`` the folder ``base`` is relative to."""
    data = check_mapping("", data)
    duration = _duration(data.get("duration"))
    res = resolve_section("", {k: v for k, v in data.items() if k != "duration"}, TASK_SCHEMA, {})
    try:
        prob = problem_of(res["problem"])
    except Exception as exc:  # the problems module's own message
        raise ScenarioError(f"problem: {exc}") from None
    base = Path(res["base"])
    if not base.is_absolute() and where is not None:
        base = where / base
    if not base.is_file():
        raise ScenarioError(f"base: scenario file not found: {base}")
    poses = {}
    for key in ("start", "goal"):
        r = res[key]["r"]
        if r is not None and not prob.has_axis_reference:
            raise ScenarioError(f"{key}.r: problem {prob.name!r} has no axis reference")
        poses[key] = {"p": np.asarray(res[key]["p"]), "r": _unit(f"{key}.r", r or [0, 0, 1.0])}
    via = []
    for i, point in enumerate(res["via"]):
        r = None if point["r"] is None else _unit(f"via.{i}.r", point["r"])
        if r is not None and not prob.has_axis_reference:
            raise ScenarioError(f"via.{i}.r: problem {prob.name!r} has no axis reference")
        via.append({"p": np.asarray(point["p"]), "r": r, "t": point["t"]})
    timed = [v["t"] is not None for v in via]
    if any(timed):
        if duration is None:
            i = timed.index(True)
            raise ScenarioError(
                f"via.{i}.t: a via point's time needs a fixed duration (duration: free)"
            )
        if not all(timed):
            raise ScenarioError(f"via.{timed.index(False)}.t: give every via point a time or none")
        times = [0.0, *[v["t"] for v in via], duration]
        for i in range(len(via)):
            # the first via point not after the one before it (or not before the end)
            if not times[i] < times[i + 1] or (i == len(via) - 1 and not times[i + 1] < duration):
                raise ScenarioError(
                    f"via.{i}.t = {times[i + 1]:g} s: the via points' times must increase "
                    f"strictly within (0, duration = {duration:g} s)"
                )
    rod_length, rod_radius, uav_radius = parse_bodies(res["bodies"], None)
    boxes = parse_boxes(res["obstacles"])
    return Task(
        name=res["name"] or name,
        problem=prob.name,
        base=base,
        start=poses["start"],
        goal=poses["goal"],
        via=via,
        duration=duration,
        limits=dict(res["limits"]),
        rod_length=rod_length,
        rod_radius=rod_radius,
        uav_radius=uav_radius,
        boxes=boxes,
        clearance=float(res["clearance_m"]),
        planner=dict(res["planner"]),
        raw=data,
    )


def load_task(path: str | Path) -> Task:
    """Read and validate a task file (``ScenarioError`` naming the key)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"task file not found: {path}")
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: expected a mapping of keys, got {type(data).__name__}")
    return parse_task(data, path.parent, path.stem)


__all__ = ["TASK_SCHEMA", "Task", "load_task", "parse_task"]
