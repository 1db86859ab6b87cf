"""Symbolic geometry shared by every model formula (paper Sec. 2, notation).

S(a) is the skew matrix (S(a) b = a x b), Pi(a) = I - a a^T the projection
orthogonal to a unit vector, e3 = (0, 0, 1). Rotation matrices are stored
flattened row-major (numpy's default), as in the public state layout.
Quaternions are (w, x, y, z), Drake's order.
"""

from __future__ import annotations

import casadi as ca

E3 = ca.DM([0.0, 0.0, 1.0])
I3 = ca.DM.eye(3)


def skew(a: ca.SX) -> ca.SX:
    """S(a), so that S(a) b = a x b."""
    return ca.vertcat(
        ca.horzcat(0, -a[2], a[1]),
        ca.horzcat(a[2], 0, -a[0]),
        ca.horzcat(-a[1], a[0], 0),
    )


def proj(a: ca.SX) -> ca.SX:
    """Pi(a) = I - a a^T."""
    return I3 - a @ a.T


def cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return skew(a) @ b


def mat3(flat: ca.SX) -> ca.SX:
    """3x3 matrix from its 9 entries in row-major order."""
    return ca.reshape(flat, 3, 3).T


def flat3(mat: ca.SX) -> ca.SX:
    """The 9 entries of a 3x3 matrix in row-major order."""
    return ca.reshape(mat.T, 9, 1)


def quat_to_rotation(q: ca.SX) -> ca.SX:
    """Rotation matrix of the quaternion q / |q| (exactly orthonormal for any q != 0)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    return ca.vertcat(
        ca.horzcat(1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)),
        ca.horzcat(s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)),
        ca.horzcat(s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)),
    )


def quat_rate(q: ca.SX, omega_body: ca.SX) -> ca.SX:
    """q' = q (x) (0, omega) / 2 for a body-frame angular velocity; R' = R S(omega)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    ox, oy, oz = omega_body[0], omega_body[1], omega_body[2]
    return 0.5 * ca.vertcat(
        -x * ox - y * oy - z * oz,
        w * ox + y * oz - z * oy,
        w * oy - x * oz + z * ox,
        w * oz + x * oy - y * ox,
    )


def unit(a: ca.SX) -> ca.SX:
    return a / ca.norm_2(a)


def frame_with_axis(a: ca.SX) -> ca.SX:
    """A rotation whose third column is the unit vector a (a representative for
    the inverse maps h (24b), (47), which are defined up to rotations about the
    third axis). Minimal rotation from e3 for a_z > -1/2, else from -e3
    followed by a half-turn about e1, so it is smooth away from a_z = -1/2."""

    def minimal_from(b: ca.SX, target: ca.SX) -> ca.SX:
        k = cross(b, target)
        c = b.T @ target
        return I3 + skew(k) + skew(k) @ skew(k) / (1 + c)

    up = minimal_from(E3, a)
    down = minimal_from(-E3, a) @ ca.diag(ca.DM([1.0, -1.0, -1.0]))
    return ca.if_else(a[2] > -0.5, up, down)
