"""Internal coordinates of the plant and their embedding in the 36-number state (4).

The plant integrates z = (p, q_r, q_R, v, omega, Omega) in R^20: rod position and
velocity, unit quaternions of the rod and the UAV, body angular velocities.
The embedding z -> x builds r, R from the normalised quaternions (orthonormal
by construction) and reconstructs the UAV's P = p + l r e3 and
V = v + l r S(omega) e3 (3), (7), so the joint constraint holds exactly.
z' is derived from X (9b): q' = q (x) (0, omega) / 2, the accelerations of (11).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from scipy.spatial.transform import Rotation

from rodlift_drake.errors import StateError
from rodlift_drake.model.geometry import E3, flat3, quat_rate, quat_to_rotation, skew
from rodlift_drake.model.plant import STATE_SLICES, PhysicalConstants, accelerations

if TYPE_CHECKING:
    from rodlift_drake.params import Params

INTERNAL_SIZE = 20
INTERNAL_SLICES = {
    "p": (0, 3),
    "q_r": (3, 7),
    "q_R": (7, 11),
    "v": (11, 14),
    "omega": (14, 17),
    "Omega": (17, 20),
}

#: Largest accepted deviation of a rotation from orthonormality, and of the
#: joint constraint, in a user-given 36-number state.
ORTHONORMALITY_TOLERANCE = 1e-6
CONSTRAINT_TOLERANCE = 1e-6


def _part(z: ca.SX, name: str) -> ca.SX:
    a, b = INTERNAL_SLICES[name]
    return z[a:b]


def internal_to_state(z: ca.SX, pv: ca.SX) -> ca.SX:
    """x(z): the embedding in the 36-number state."""
    c = PhysicalConstants.of(pv)
    p, v, omega, Omega = (_part(z, k) for k in ("p", "v", "omega", "Omega"))
    r = quat_to_rotation(_part(z, "q_r"))
    R = quat_to_rotation(_part(z, "q_R"))
    P = p + c.l * r @ E3
    V = v + c.l * r @ skew(omega) @ E3
    return ca.vertcat(p, flat3(r), P, flat3(R), v, omega, V, Omega)


def internal_derivative(z: ca.SX, u: ca.SX, pv: ca.SX, force: ca.SX | None = None) -> ca.SX:
    """z' = (v, q_r', q_R', v', omega', Omega') with the accelerations of (11)
    (with the external forces ``force`` = (F_u, F_r) if given, ``model.plant``)."""
    x = internal_to_state(z, pv)
    acc = accelerations(x, u, pv, force)
    return ca.vertcat(
        _part(z, "v"),
        quat_rate(_part(z, "q_r"), _part(z, "omega")),
        quat_rate(_part(z, "q_R"), _part(z, "Omega")),
        acc[0:3],
        acc[3:6],
        acc[9:12],
    )


# --- numeric: accepting a user's 36-number state ------------------------------


def hover_state(params: Params) -> np.ndarray:
    """The paper's x(0) = (0, I, l e3, I, 0, 0, 0, 0) (Sec. 7)."""
    x = np.zeros(36)
    x[3:12] = np.eye(3).ravel()
    x[12:15] = [0.0, 0.0, params.l]
    x[15:24] = np.eye(3).ravel()
    return x


def nearest_rotation(mat: np.ndarray, name: str) -> np.ndarray:
    """Project a nearly orthonormal matrix onto SO(3); reject anything worse."""
    deviation = np.max(np.abs(mat.T @ mat - np.eye(3)))
    if not np.isfinite(deviation) or deviation > ORTHONORMALITY_TOLERANCE:
        raise StateError(
            f"state rotation {name} is not orthonormal: max|{name}^T {name} - I| = "
            f"{deviation:.3g} > {ORTHONORMALITY_TOLERANCE:g}"
        )
    if np.linalg.det(mat) <= 0:
        raise StateError(f"state rotation {name} has det <= 0 (a reflection, not a rotation)")
    u_, _, vt = np.linalg.svd(mat)
    return u_ @ vt


def rotation_to_quat(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(rot).as_quat()  # scalar-last
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def state_to_internal(x: np.ndarray, l: float) -> np.ndarray:  # noqa: E741
    """z of a 36-number state: rotations projected onto SO(3) (deviation below
    1e-6), the joint constraint P = p + l r e3 and its rate V = v + l r S(omega) e3
    checked (to 1e-6, relative to max(1, |P|)); ``ValueError`` names the part."""
    x = np.asarray(x, dtype=float).reshape(-1)
    if x.size != 36:
        raise StateError(f"state x must have 36 entries, got {x.size}")
    bad = np.flatnonzero(~np.isfinite(x))
    if bad.size:
        raise StateError(f"state x has non-finite entries at indices {bad.tolist()}")
    blk = {k: x[a:b] for k, (a, b) in STATE_SLICES.items()}
    r = nearest_rotation(blk["r"].reshape(3, 3), "r")
    R = nearest_rotation(blk["R"].reshape(3, 3), "R")
    joint = blk["p"] + l * r[:, 2] - blk["P"]
    if np.linalg.norm(joint) > CONSTRAINT_TOLERANCE * max(1.0, np.linalg.norm(blk["P"])):
        raise StateError(
            f"state violates the joint constraint P = p + l r e3 (3): |p + l r e3 - P| = "
            f"{np.linalg.norm(joint):.3g}"
        )
    omega = blk["omega"]
    joint_rate = blk["v"] + l * r @ np.cross(omega, [0.0, 0.0, 1.0]) - blk["V"]
    if np.linalg.norm(joint_rate) > CONSTRAINT_TOLERANCE * max(1.0, np.linalg.norm(blk["V"])):
        raise StateError(
            "state violates the joint velocity constraint V = v + l r S(omega) e3 (7): "
            f"|v + l r S(omega) e3 - V| = {np.linalg.norm(joint_rate):.3g}"
        )
    return np.concatenate(
        [blk["p"], rotation_to_quat(r), rotation_to_quat(R), blk["v"], omega, blk["Omega"]]
    )
