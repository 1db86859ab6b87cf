"""Self-contained 3-D animation of a run or a plan (Meshcat ``StaticHtml``, no server
needed to view).

The rod is a cylinder along its third axis (the rod frame's origin at its centre of
mass p): of length 2 l centred at p (as drawn in the paper's Fig. 2), or, with the
scenario's ``bodies``, the capsule's segment from the joint along -r e3; the UAV a
flat box with four rotor discs at P with attitude R (with ``bodies``, also its
clearance sphere, translucent); the reference p*(t) a small sphere and its whole
path a line; the ``obstacles`` translucent boxes. The animation is built from the
logged states after the run (``MeshcatAnimation``), so it does not slow the
simulation; it plays in real time (frames at ``FRAMES_PER_SECOND`` of simulated
time) with Meshcat's time slider, and the camera starts with the whole path and the
obstacles near it in view (``camera_pose``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatAnimation, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

if TYPE_CHECKING:
    from rodlift_drake.obstacles import Obstacles
    from rodlift_drake.result import SimulationResult

FRAMES_PER_SECOND = 30
#: Meshcat's default perspective camera's vertical field of view (degrees).
CAMERA_FOV_DEG = 75.0
#: The camera's direction from the scene's centre (x, y, z; normalised), and how far
#: an obstacle may reach beyond the path and still count for the view (m).
CAMERA_DIRECTION = (-0.25, -1.0, 0.9)
OBSTACLE_VIEW_MARGIN_M = 0.5


def _rotation(flat: np.ndarray) -> RotationMatrix:
    mat = flat.reshape(3, 3)
    u, _, vt = np.linalg.svd(mat)  # exact to round-off already; keep Drake's check happy
    return RotationMatrix(u @ vt)


def camera_pose(
    points: np.ndarray, obstacles: Obstacles | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(camera, target) in the world frame: the target the centre of the points (N, 3)
    and of the obstacles' parts within ``OBSTACLE_VIEW_MARGIN_M`` of their bounding
    box, the camera along ``CAMERA_DIRECTION`` far enough that the sphere around
    them fits the vertical field of view."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    if obstacles is not None:
        near_lo, near_hi = lo - OBSTACLE_VIEW_MARGIN_M, hi + OBSTACLE_VIEW_MARGIN_M
        for b_lo, b_hi in obstacles.boxes:
            c_lo, c_hi = np.maximum(b_lo, near_lo), np.minimum(b_hi, near_hi)
            if np.all(c_lo <= c_hi):
                lo, hi = np.minimum(lo, c_lo), np.maximum(hi, c_hi)
    target = (lo + hi) / 2.0
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.5)
    distance = 1.1 * radius / math.sin(math.radians(CAMERA_FOV_DEG) / 2.0)
    direction = np.asarray(CAMERA_DIRECTION) / np.linalg.norm(CAMERA_DIRECTION)
    return target + distance * direction, target


def scene_html(
    times: np.ndarray,
    x: np.ndarray,
    reference: np.ndarray,
    l: float,  # noqa: E741
    obstacles: Obstacles | None = None,
    meshcat: Meshcat | None = None,
) -> str:
    """The states x (36 x N) at ``times`` as one HTML file, the reference p* (3 x N)
    at the same times as a moving sphere and a line."""
    meshcat = meshcat or Meshcat()
    meshcat.Delete()
    if obstacles is None:
        length, radius, offset = 2 * l, 0.02, 0.0
    else:  # the capsule's segment from the joint (l above p along r e3) along -r e3
        length, radius = obstacles.rod_length, obstacles.rod_radius
        offset = l - length / 2.0
    meshcat.SetObject("rod/body", Cylinder(radius, length), Rgba(0.2, 0.4, 0.9, 1.0))
    meshcat.SetTransform("rod/body", RigidTransform([0.0, 0.0, offset]))
    meshcat.SetObject("uav/body", Box(0.3, 0.3, 0.05), Rgba(0.85, 0.2, 0.2, 1.0))
    for i, (dx, dy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        meshcat.SetObject(f"uav/rotor{i}", Cylinder(0.09, 0.01), Rgba(0.3, 0.3, 0.3, 0.8))
        meshcat.SetTransform(f"uav/rotor{i}", RigidTransform([0.18 * dx, 0.18 * dy, 0.04]))
    if obstacles is not None:
        meshcat.SetObject("uav/sphere", Sphere(obstacles.uav_radius), Rgba(0.85, 0.2, 0.2, 0.15))
        for j, (lo, hi) in enumerate(obstacles.boxes):
            meshcat.SetObject(f"obstacles/{j}", Box(*(hi - lo)), Rgba(0.45, 0.45, 0.5, 0.25))
            meshcat.SetTransform(f"obstacles/{j}", RigidTransform((lo + hi) / 2.0))
    meshcat.SetObject("reference", Sphere(0.04), Rgba(0.1, 0.7, 0.2, 0.6))
    meshcat.SetLine("path", np.asarray(reference, float), 2.0, Rgba(0.1, 0.7, 0.2, 1.0))
    camera, target = camera_pose(np.vstack([reference.T, x[12:15].T, x[0:3].T]), obstacles)
    meshcat.SetCameraPose(camera, target)
    anim = MeshcatAnimation(FRAMES_PER_SECOND)
    t0, t_end = float(times[0]), float(times[-1])
    # frames k / fps of simulated time (real time), the last one at the end
    frames = int(math.ceil((t_end - t0) * FRAMES_PER_SECOND - 1e-9))
    for frame in range(frames + 1):
        t = min(t0 + frame / FRAMES_PER_SECOND, t_end)
        i = min(int(np.searchsorted(times, t - 1e-12)), len(times) - 1)
        anim.SetTransform(frame, "rod", RigidTransform(_rotation(x[3:12, i]), x[0:3, i]))
        anim.SetTransform(frame, "uav", RigidTransform(_rotation(x[15:24, i]), x[12:15, i]))
        anim.SetTransform(frame, "reference", RigidTransform(reference[:, i]))
    meshcat.SetAnimation(anim)
    return meshcat.StaticHtml()


def animation_html(result: SimulationResult, meshcat: Meshcat | None = None) -> str:
    """The run as one HTML file (about 2 MB for 20 s), with the scenario's obstacles."""
    sc = result.scenario
    reference = sc.reference.jet_matrix(sc.problem, result.times)[0:3]
    return scene_html(
        result.times, result.logs["x"], reference, sc.plant_params.l, sc.obstacles, meshcat
    )
