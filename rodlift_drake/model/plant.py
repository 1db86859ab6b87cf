"""The UAV + rod plant: internal force T (6a)-(6b) and vector field X (9b)-(11).

State x = (p, r, P, R, v, omega, V, Omega) in R^36 (4), rotations row-major,
angular velocities in body frames. Inputs: UAV-manipulator u = (U, tau, tau_m)
(5); UAV-slung-manipulator u = (U, tau) with tau_m = 0 (15).

Optional external forces ``force`` = (F_u, F_r), inertial frame (drag, say): F_u
at the UAV's centre of mass (the joint, so no torque on the UAV), F_r at the
rod's centre of mass. They enter Newton's laws m v' = T + F_r - m g e3 and
M V' = U R e3 + F_u - T - M g e3, and through the constraint (3) the internal
force T: in (6a) the applied force difference (m/M) U R e3 becomes
(m/M)(U R e3 + F_u) - F_r. About the joint, F_r is a torque l r e3 x F_r on the
rod, which this centre-of-mass form carries through T. Without ``force`` every
expression is the paper's, node for node.
Symbolic (CasADi SX); the numeric facade is in ``rodlift_drake.model``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from rodlift_drake.model.geometry import E3, I3, flat3, frame_with_axis, mat3, proj, skew

STATE_SIZE = 36
#: name -> (start, stop) in x
STATE_SLICES = {
    "p": (0, 3),
    "r": (3, 12),
    "P": (12, 15),
    "R": (15, 24),
    "v": (24, 27),
    "omega": (27, 30),
    "V": (30, 33),
    "Omega": (33, 36),
}


def flat_output_offset(m, jxy, l):  # noqa: E741
    """k = jxy / (l m), the offset of problem 2's flat output p - k r (Remark 7), for
    symbols, numbers or arrays of them."""
    return jxy / (l * m)


@dataclass(frozen=True)
class PhysicalConstants:
    """Symbolic view of the parameter vector (layout ``rodlift_drake.params.FIELDS``)."""

    m: ca.SX
    M: ca.SX
    jxy: ca.SX
    jzz: ca.SX
    J: ca.SX  # 3x3 diagonal
    l: ca.SX  # noqa: E741
    g: ca.SX

    @classmethod
    def of(cls, pv: ca.SX) -> PhysicalConstants:
        return cls(m=pv[0], M=pv[1], jxy=pv[2], jzz=pv[3], J=ca.diag(pv[4:7]), l=pv[7], g=pv[8])

    @property
    def gamma(self) -> ca.SX:
        """(6b)."""
        return 1 + self.jxy / (self.m * self.l**2) * (self.m + self.M) / self.M

    @property
    def j(self) -> ca.SX:
        """Rod inertia (1)."""
        return ca.diag(ca.vertcat(self.jxy, self.jxy, self.jzz))

    @property
    def k(self) -> ca.SX:
        """k = jxy / (l m), offset of the flat output of problem 2 (Remark 7)."""
        return flat_output_offset(self.m, self.jxy, self.l)


@dataclass(frozen=True)
class StateParts:
    """Named blocks of x (rotation matrices as 3x3)."""

    p: ca.SX
    r: ca.SX
    P: ca.SX
    R: ca.SX
    v: ca.SX
    omega: ca.SX
    V: ca.SX
    Omega: ca.SX

    @classmethod
    def of(cls, x: ca.SX) -> StateParts:
        part = {k: x[a:b] for k, (a, b) in STATE_SLICES.items()}
        part["r"] = mat3(part["r"])
        part["R"] = mat3(part["R"])
        return cls(**part)

    def vector(self) -> ca.SX:
        return ca.vertcat(
            self.p, flat3(self.r), self.P, flat3(self.R), self.v, self.omega, self.V, self.Omega
        )

    @classmethod
    def from_axis_point(
        cls,
        c: ca.SX,
        c_rate: ca.SX,
        rod: ca.SX,
        rod_rate: ca.SX,
        uav: ca.SX,
        uav_rate: ca.SX,
        offsets: tuple[ca.SX, ca.SX],
    ) -> StateParts:
        """The state whose rod centre of mass is c + a r and UAV c + b r, (a, b) =
        ``offsets``, for a point c on the rod's axis moving at c_rate: rod axis r and
        inertial rate w (r^T w = 0), UAV axis n and rate varpi, each body frame a
        representative rotation with that third axis (``frame_with_axis``). The
        lever arm S(w) r carries the velocities: the inverse maps (24b), (47)."""
        a, b = offsets
        r_frame, n_frame = frame_with_axis(rod), frame_with_axis(uav)
        lever = skew(rod_rate) @ rod
        return cls(
            p=c + a * rod,
            r=r_frame,
            P=c + b * rod,
            R=n_frame,
            v=c_rate + a * lever,
            omega=r_frame.T @ rod_rate,
            V=c_rate + b * lever,
            Omega=n_frame.T @ uav_rate,
        )


def split_input(u: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(U, tau, tau_m) from u of length 7, or of length 4 with tau_m = 0 (15)."""
    if u.shape[0] == 7:
        return u[0], u[1:4], u[4:7]
    if u.shape[0] == 4:
        return u[0], u[1:4], ca.SX.zeros(3)
    raise ValueError(f"u must have 7 (manipulator) or 4 (slung) entries, got {u.shape[0]}")


def tension(x: ca.SX, u: ca.SX, pv: ca.SX, force: ca.SX | None = None) -> ca.SX:
    """Internal force T(x, u) on the rod, inertial frame (6a); with ``force`` =
    (F_u, F_r) (6, inertial) the applied force difference includes them (module doc)."""
    c = PhysicalConstants.of(pv)
    s = StateParts.of(x)
    U, _, tau_m = split_input(u)
    w = s.omega
    axial = E3.T @ w
    applied = c.m / c.M * U * (s.r.T @ s.R @ E3)
    if force is not None:  # (m/M) F_u - F_r, in the rod frame
        applied = applied + s.r.T @ (c.m / c.M * force[0:3] - force[3:6])
    inner = (c.jxy / (c.m * c.l**2) * I3 + c.M / (c.m + c.M) * (E3 @ E3.T)) @ (
        applied + c.m * c.l * (w.T @ proj(E3) @ w) * E3
    ) + (skew(E3) @ tau_m - c.jzz * axial * (proj(E3) @ w)) / c.l
    return s.r @ inner / c.gamma


def accelerations(x: ca.SX, u: ca.SX, pv: ca.SX, force: ca.SX | None = None) -> ca.SX:
    """(v', omega', V', Omega') of (11), 12 numbers; with the external forces
    ``force`` = (F_u, F_r) if given (module doc)."""
    c = PhysicalConstants.of(pv)
    s = StateParts.of(x)
    U, tau, tau_m = split_input(u)
    T = tension(x, u, pv, force)
    j = c.j
    rod_force, uav_force = (T, U * s.R @ E3 - T) if force is None else (
        T + force[3:6], U * s.R @ E3 + force[0:3] - T
    )  # fmt: skip
    v_dot = rod_force / c.m - c.g * E3
    # j and J are diagonal: j^{-1} b is an entrywise division.
    omega_dot = (tau_m + c.l * skew(E3) @ s.r.T @ T - skew(s.omega) @ j @ s.omega) / ca.diag(j)
    V_dot = uav_force / c.M - c.g * E3
    Omega_dot = (tau - s.R.T @ s.r @ tau_m - skew(s.Omega) @ c.J @ s.Omega) / ca.diag(c.J)
    return ca.vertcat(v_dot, omega_dot, V_dot, Omega_dot)


def vector_field(x: ca.SX, u: ca.SX, pv: ca.SX, force: ca.SX | None = None) -> ca.SX:
    """X(x, u) of (9b): kinematics (10) and dynamics (11), 36 numbers (with the
    external forces ``force`` if given)."""
    s = StateParts.of(x)
    kinematics = ca.vertcat(s.v, flat3(s.r @ skew(s.omega)), s.V, flat3(s.R @ skew(s.Omega)))
    return ca.vertcat(kinematics, accelerations(x, u, pv, force))
