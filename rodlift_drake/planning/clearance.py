"""Distances between the carried bodies and axis-aligned boxes.

The bodies (the planner's task ``bodies``): the rod, a capsule, the segment from the
joint (the UAV's centre of mass P) along -r e3 of length L with radius rho; the UAV,
a sphere of radius R_u at P. The obstacles are axis-aligned boxes [lo, hi].

Two forms, for two uses:

- ``box_signed_distance``, ``segment_box_distance``, ``body_clearance`` (numpy):
  the exact signed distance (negative inside) for the dense check of a plan and of a
  flown log. The signed distance to a convex set is a convex function of the point,
  so along the segment q(s) = a + s (b - a) it is convex in s, and a golden-section
  search finds its minimum to round-off (``GOLDEN_STEPS`` steps shrink [0, 1] to
  0.618^80 ~ 2e-17).
- ``outside_distance_squared`` (CasADi or numpy): sum_k max(lo_k - q_k, 0)^2 +
  max(q_k - hi_k, 0)^2, the squared distance of a point outside the box, exact there
  and continuously differentiable everywhere (the square of a ramp): the planner's
  constraint d^2 >= (c + radius)^2 at points along the rod, with exact derivatives
  for IPOPT. Inside the box it is 0 (with a zero gradient), so the planner starts
  from a guess that leaves every box (``planner``); ``signed_distance_squared``
  adds minus the squared depth inside, which pushes a point out.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Golden-section steps of ``segment_box_distance``.
GOLDEN_STEPS = 80
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def box_signed_distance(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Signed distance of points ``q`` (..., 3) to the box [lo, hi] (3,): the Euclidean
    distance outside, minus the depth inside."""
    centre, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    w = np.abs(q - centre) - half
    outside = np.linalg.norm(np.maximum(w, 0.0), axis=-1)
    inside = np.minimum(np.max(w, axis=-1), 0.0)
    return outside + inside


def segment_box_distance(
    a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The least signed distance of the segments [a, b] (..., 3) to the box [lo, hi],
    and the parameter s in [0, 1] of the nearest point a + s (b - a) (golden section on
    the convex function s -> box_signed_distance(a + s (b - a)))."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    shape = np.broadcast_shapes(a.shape, b.shape)[:-1]
    left, right = np.zeros(shape), np.ones(shape)

    def at(s: np.ndarray) -> np.ndarray:
        return box_signed_distance(a + s[..., None] * (b - a), lo, hi)

    x1 = right - _INV_PHI * (right - left)
    x2 = left + _INV_PHI * (right - left)
    f1, f2 = at(x1), at(x2)
    for _ in range(GOLDEN_STEPS):
        go_left = f1 < f2  # convex: the minimum lies in [left, x2], else in [x1, right]
        right = np.where(go_left, x2, right)
        left = np.where(go_left, left, x1)
        new = np.where(go_left, right - _INV_PHI * (right - left), left + _INV_PHI * (right - left))
        f_new = at(new)
        x1, f1, x2, f2 = (
            np.where(go_left, new, x2),
            np.where(go_left, f_new, f2),
            np.where(go_left, x1, new),
            np.where(go_left, f1, f_new),
        )
    s = (left + right) / 2.0
    candidates = np.stack([s, np.zeros(shape), np.ones(shape)])
    values = np.stack([at(c) for c in candidates])
    k = np.argmin(values, axis=0)
    return np.take_along_axis(values, k[None], 0)[0], np.take_along_axis(candidates, k[None], 0)[0]


def body_clearance(
    joint: np.ndarray,
    axis: np.ndarray,
    boxes: list[tuple[np.ndarray, np.ndarray]],
    rod_length: float,
    rod_radius: float,
    uav_radius: float,
) -> dict[str, np.ndarray]:
    """Clearances of the rod (the capsule from ``joint`` along -``axis``) and of the UAV
    (the sphere at ``joint``) to every box, for N poses (joint, axis: (N, 3)):
    ``rod`` and ``uav`` (N, n_boxes), signed, in metres (negative: they overlap)."""
    joint, axis = np.atleast_2d(joint), np.atleast_2d(axis)
    n = joint.shape[0]
    rod = np.empty((n, len(boxes)))
    uav = np.empty((n, len(boxes)))
    tip = joint - rod_length * axis
    for j, (lo, hi) in enumerate(boxes):
        rod[:, j] = segment_box_distance(joint, tip, lo, hi)[0] - rod_radius
        uav[:, j] = box_signed_distance(joint, lo, hi) - uav_radius
    return {"rod": rod, "uav": uav}


def outside_distance_squared(q: Any, lo: Any, hi: Any, fmax: Any = np.maximum) -> Any:
    """sum_k max(lo_k - q_k, 0)^2 + max(q_k - hi_k, 0)^2 for a point q (3 entries): the
    squared distance to the box for a point outside it, C^1 in q; ``fmax`` is
    ``casadi.fmax`` for symbols."""
    return sum(fmax(lo[k] - q[k], 0.0) ** 2 + fmax(q[k] - hi[k], 0.0) ** 2 for k in range(3))


def signed_distance_squared(q: Any, lo: Any, hi: Any) -> Any:
    """The squared distance to the box [lo, hi] outside it (``outside_distance_squared``)
    and minus the squared depth inside it (the distance to the nearest face), for a
    CasADi point q: continuously differentiable, and pointing out of the box inside it
    (so that a guess which enters a box is pushed out through its nearest face)."""
    import casadi as ca

    depth = ca.fmin(
        ca.fmin(ca.fmin(q[0] - lo[0], hi[0] - q[0]), ca.fmin(q[1] - lo[1], hi[1] - q[1])),
        ca.fmin(q[2] - lo[2], hi[2] - q[2]),
    )
    return outside_distance_squared(q, lo, hi, ca.fmax) - ca.fmax(depth, 0.0) ** 2


__all__ = [
    "GOLDEN_STEPS",
    "body_clearance",
    "box_signed_distance",
    "outside_distance_squared",
    "segment_box_distance",
    "signed_distance_squared",
]
