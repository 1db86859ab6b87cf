"""Obstacles and the carried bodies of a run: the schema of a scenario's (and a
planning task's) ``obstacles`` and ``bodies``, the clearance of a flown run and the
collision check of the guards.

The bodies: the rod, a capsule, the segment from the joint (the UAV's centre of mass
P; the paper puts the joint there) along -r e3 of ``length_m`` with ``radius_m``; the
UAV, a sphere of ``radius_m`` at P. The obstacles: axis-aligned boxes [min, max].
The distances are the exact signed distances of ``rodlift_drake.planning.clearance``
(negative: the body and the box overlap), on the true state x (the plant's).

The guards call ``Obstacles.first_collision`` after every integrator step (one
state: a bound first, the exact distance only near a box) and on the logged
samples; a run stops when a body comes closer to a box than
``guards.min_clearance_m`` (0 by default: when they touch).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.plant import STATE_SLICES
from rodlift_drake.planning.clearance import box_signed_distance, segment_box_distance
from rodlift_drake.schema import Field, Section

_P = slice(*STATE_SLICES["P"])
_r0 = STATE_SLICES["r"][0]
_AXIS = [_r0 + 2, _r0 + 5, _r0 + 8]  # r e3: the third column of r (row-major)

BOX = Section(
    {
        "min": Field("vector", None, "lower corner", "m", size=3, required=True),
        "max": Field("vector", None, "upper corner", "m", size=3, required=True),
    },
    "an axis-aligned box",
)


def obstacles_field(doc: str = "axis-aligned boxes") -> Field:
    """The ``obstacles`` key: a list of boxes."""
    return Field("records", [], doc, item=BOX)


def bodies_section(rod_length_required: bool) -> Section:
    """The ``bodies`` key: the rod's capsule and the UAV's sphere. In a scenario the
    rod's length defaults to 2 l (a uniform rod: the plant's l from the joint to the
    rod's centre of mass)."""
    return Section(
        {
            "rod": Section(
                {
                    "length_m": Field(
                        "number",
                        None,
                        "from the joint along -r",
                        "m",
                        required=rod_length_required,
                        default_doc=None if rod_length_required else "2 l (the plant's)",
                    ),
                    "radius_m": Field("number", 0.02, "the rod's radius", "m"),
                }
            ),
            "uav": Section({"radius_m": Field("number", 0.25, "the UAV's sphere", "m")}),
        },
        "the carried bodies' shapes for the clearance to the obstacles",
    )


def parse_boxes(records: list[dict[str, Any]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """The resolved ``obstacles`` as (lo, hi) arrays; a box with min >= max in an axis
    is refused naming it."""
    boxes = []
    for i, box in enumerate(records):
        lo, hi = np.asarray(box["min"], float), np.asarray(box["max"], float)
        for k in range(3):
            if not lo[k] < hi[k]:
                raise ScenarioError(
                    f"obstacles.{i}: min[{k}] = {lo[k]:g} must be below max[{k}] = {hi[k]:g}"
                )
        boxes.append((lo, hi))
    return boxes


def parse_bodies(
    bodies: dict[str, Any], default_length: float | None
) -> tuple[float, float, float]:
    """(rod length, rod radius, UAV radius) of the resolved ``bodies``; negative sizes
    (or a rod of no length) refused naming the key."""
    rod, uav = bodies["rod"], bodies["uav"]
    length = rod["length_m"] if rod["length_m"] is not None else default_length
    for key, value in (
        ("bodies.rod.length_m", length),
        ("bodies.rod.radius_m", rod["radius_m"]),
        ("bodies.uav.radius_m", uav["radius_m"]),
    ):
        if not value >= 0:
            raise ScenarioError(f"{key}: must be >= 0, got {value!r}")
    if not length > 0:
        raise ScenarioError(f"bodies.rod.length_m: must be > 0, got {length!r}")
    return float(length), float(rod["radius_m"]), float(uav["radius_m"])


@dataclass(frozen=True)
class Obstacles:
    """A run's boxes and bodies (``Scenario.obstacles``; None without obstacles)."""

    boxes: tuple[tuple[np.ndarray, np.ndarray], ...]
    rod_length: float
    rod_radius: float
    uav_radius: float

    def clearances(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The signed clearance of the rod and of the UAV to every box along states x
        (36 x N): ``rod``, ``uav`` (N, boxes) and ``rod_s`` (N, boxes), the nearest
        point's fraction of the rod's length from the joint."""
        x = np.asarray(x, float).reshape(36, -1)
        joint, axis = x[_P].T, x[_AXIS].T
        tip = joint - self.rod_length * axis
        n, nb = joint.shape[0], len(self.boxes)
        rod, uav, rod_s = np.empty((n, nb)), np.empty((n, nb)), np.empty((n, nb))
        for j, (lo, hi) in enumerate(self.boxes):
            d, s = segment_box_distance(joint, tip, lo, hi)
            rod[:, j], rod_s[:, j] = d - self.rod_radius, s
            uav[:, j] = box_signed_distance(joint, lo, hi) - self.uav_radius
        return {"rod": rod, "uav": uav, "rod_s": rod_s}

    def least(self, times: np.ndarray, x: np.ndarray) -> dict[str, Any]:
        """The least clearance along a run, where and when: ``min_clearance_m``, its
        time, the body, the obstacle's index, the body's nearest point."""
        x = np.asarray(x, float).reshape(36, -1)
        c = self.clearances(x)
        rod_k, uav_k = (
            np.unravel_index(np.argmin(c["rod"]), c["rod"].shape),
            np.unravel_index(np.argmin(c["uav"]), c["uav"].shape),
        )
        if c["rod"][rod_k] <= c["uav"][uav_k]:
            (i, j), body = rod_k, "rod"
            point = x[_P, i] - c["rod_s"][i, j] * self.rod_length * x[_AXIS, i]
        else:
            (i, j), body = uav_k, "uav"
            point = x[_P, i]
        return {
            "min_clearance_m": float(c[body][i, j]),
            "min_clearance_t_s": float(times[i]),
            "min_clearance_body": body,
            "min_clearance_obstacle": int(j),
            "min_clearance_point_m": [float(v) for v in point],
            "min_clearance_rod_m": float(c["rod"][rod_k]),
            "min_clearance_uav_m": float(c["uav"][uav_k]),
        }

    def first_collision(
        self, times: np.ndarray, x: np.ndarray, limit: float = 0.0
    ) -> tuple[int, str | None]:
        """The first sample where a body comes closer than ``limit`` to a box, and what
        hit what when; (N, None) if none does. Every body point is within L/2 of the
        rod's middle, so a box farther than L/2 + radius + limit from the middle (and
        than the UAV's radius + limit from P) cannot be hit: only the samples near a
        box get the exact distance."""
        x = np.asarray(x, float).reshape(36, -1)
        n = x.shape[1]
        lo = np.array([b[0] for b in self.boxes])  # (boxes, 3)
        hi = np.array([b[1] for b in self.boxes])
        joint, axis = x[_P].T, x[_AXIS].T
        middle = joint - 0.5 * self.rod_length * axis
        d_mid = box_signed_distance(middle[:, None, :], lo, hi)
        d_uav = box_signed_distance(joint[:, None, :], lo, hi)
        near = np.any(d_mid <= 0.5 * self.rod_length + self.rod_radius + limit, axis=1)
        near |= np.any(d_uav <= self.uav_radius + limit, axis=1)
        idx = np.flatnonzero(near)
        if idx.size == 0:
            return n, None
        c = self.clearances(x[:, idx])
        hit = (c["rod"] < limit) | (c["uav"] < limit)
        rows = np.flatnonzero(hit.any(axis=1))
        if rows.size == 0:
            return n, None
        k = int(rows[0])
        i = int(idx[k])
        rod, uav = c["rod"][k], c["uav"][k]
        if rod.min() <= uav.min():
            body, j, d = "the rod", int(np.argmin(rod)), float(rod.min())
            point = joint[i] - c["rod_s"][k, j] * self.rod_length * axis[i]
        else:
            body, j, d = "the UAV", int(np.argmin(uav)), float(uav.min())
            point = joint[i]
        where = ", ".join(f"{v:.4g}" for v in point)
        what = "hit" if d < 0 else "came within"
        return i, (
            f"{body} {what} obstacles.{j} at t = {times[i]:.6g} s (signed distance {d:.4g} m "
            f"at [{where}] m, below guards.min_clearance_m = {limit:g})"
        )


def obstacles_of(resolved: dict[str, Any], default_length: float) -> Obstacles | None:
    """A scenario's ``Obstacles`` from its resolved ``obstacles`` and ``bodies``
    (None without boxes)."""
    boxes = parse_boxes(resolved.get("obstacles") or [])
    length, rod_radius, uav_radius = parse_bodies(resolved["bodies"], default_length)
    if not boxes:
        return None
    return Obstacles(tuple(boxes), length, rod_radius, uav_radius)


__all__ = [
    "BOX",
    "Obstacles",
    "bodies_section",
    "obstacles_field",
    "obstacles_of",
    "parse_bodies",
    "parse_boxes",
]
