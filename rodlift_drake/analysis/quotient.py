"""Reduction of the closed loop's linearization to the quotient X/~ (paper (12), Prop. 1, 3).

The Plant integrates z = (p, q_r, q_R, v, omega, Omega) in R^20 (18 physical
dimensions plus two quaternion norms). Six directions of T_z R^20 are neutral
for the closed loop, the columns of ``neutral_basis`` (in this order):

- ``|q_r|``, ``|q_R|``: the quaternion norms (the embedding x(z) normalises;
  redundant internal coordinates);
- ``rod spin angle``: r -> r R3(theta), omega -> R3(theta)^T omega, and
  ``rod spin rate`` e3^T omega: conserved by the closed loop (Prop. 1, the axial
  joint torque is zero; -k_spin if the optional spin damping is on);
- ``UAV yaw angle``: R -> R R3(theta), Omega -> R3(theta)^T Omega, and
  ``UAV yaw rate`` e3^T Omega, which decays with rate k_psi (Remark 13).

They span the kernel of L = d f_p(x(z)) / dz, the differential of the quotient
map z -> y. The quotient coordinates are xi = B(y)^T L dz, B(y) an orthonormal
basis of the tangent space of Y at y (``tangent_basis``: n^T n = 1, n^T varpi = 0,
r^T r = 1, r^T w = 0; 14 columns). With Q = pinv(B^T L) (20 x 14, Q perp E),
the reduced (quotient) system is A_q = B^T L A Q, provided A E = E A_n
(``reduce`` checks it, and returns A_n, the removed block). When instead the
quotient's span is invariant (A Q = Q A_q: some neutral directions drive the
quotient one way, as the yaw rate does with lagged motors, ``analysis.vehicle``)
the spectrum splits exactly too, and ``reduce`` reports that as well.

With the robust controller the closed loop also carries the controller's state
xi (integrals, the thrust-scale estimate). It is observed directly, so
``with_controller_state`` appends it to the quotient coordinates unchanged:
P = diag(B^T L, I), Q = diag(pinv(B^T L), I), E = (E, 0); xi' depends on the plant
only through y, so the neutral directions stay neutral.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag

from rodlift_drake.analysis.loops import quotient_map
from rodlift_drake.model.embedding import INTERNAL_SLICES

#: y blocks of the two unit vectors (and their rates 3 entries later), same in both problems.
UNIT_BLOCKS = (6, 12)
NEUTRAL_LABELS = (
    "|q_r|",
    "|q_R|",
    "rod spin angle",
    "rod spin rate",
    "UAV yaw angle",
    "UAV yaw rate",
)
REDUCED_SIZE = 14


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _quat_rate(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """q (x) (0, w) / 2."""
    a, b, c, d = q
    x, y, z = w
    return 0.5 * np.array(
        [
            -b * x - c * y - d * z,
            a * x + c * z - d * y,
            a * y - b * z + d * x,
            a * z + b * y - c * x,
        ]
    )


def _block(name: str) -> slice:
    a, b = INTERNAL_SLICES[name]
    return slice(a, b)


def neutral_basis(z: np.ndarray) -> np.ndarray:
    """The six neutral directions at z (20 x 6), columns as ``NEUTRAL_LABELS``."""
    z = np.asarray(z, dtype=float)
    e3 = np.array([0.0, 0.0, 1.0])
    cols = np.zeros((z.size, 6))
    cols[_block("q_r"), 0] = z[_block("q_r")]
    cols[_block("q_R"), 1] = z[_block("q_R")]
    cols[_block("q_r"), 2] = _quat_rate(z[_block("q_r")], e3)
    cols[_block("omega"), 2] = -_skew(e3) @ z[_block("omega")]
    cols[_block("omega"), 3] = e3
    cols[_block("q_R"), 4] = _quat_rate(z[_block("q_R")], e3)
    cols[_block("Omega"), 4] = -_skew(e3) @ z[_block("Omega")]
    cols[_block("Omega"), 5] = e3
    return cols


def tangent_constraints(y: np.ndarray) -> np.ndarray:
    """Jacobian (4 x 18) of (n^T n, n^T varpi, r^T r, r^T w) (either problem's order)."""
    y = np.asarray(y, dtype=float)
    rows = []
    for a in UNIT_BLOCKS:
        u, w = y[a : a + 3], y[a + 3 : a + 6]
        g1 = np.zeros(18)
        g1[a : a + 3] = 2 * u
        g2 = np.zeros(18)
        g2[a : a + 3], g2[a + 3 : a + 6] = w, u
        rows += [g1, g2]
    return np.array(rows)


def tangent_basis(y: np.ndarray) -> np.ndarray:
    """Orthonormal basis (18 x 14) of the tangent space of Y at y."""
    _, _, vt = np.linalg.svd(tangent_constraints(y))
    return vt[4:].T


def retract(y: np.ndarray) -> np.ndarray:
    """The nearest point of Y: unit vectors normalised, their rates projected."""
    y = np.array(y, dtype=float)
    for a in UNIT_BLOCKS:
        u = y[a : a + 3] / np.linalg.norm(y[a : a + 3])
        y[a : a + 3] = u
        y[a + 3 : a + 6] -= (u @ y[a + 3 : a + 6]) * u
    return y


@dataclass
class QuotientFrame:
    """The quotient coordinates at z: xi = P dz with P = B^T L (14 x 20), P E = 0."""

    z: np.ndarray
    y: np.ndarray
    B: np.ndarray  # 18 x 14, tangent basis of Y at y
    L: np.ndarray  # 18 x 20, d y / d z
    P: np.ndarray  # 14 x 20, quotient projection
    Q: np.ndarray  # 20 x 14, right inverse of P, orthogonal to E
    E: np.ndarray  # 20 x 6, neutral directions
    controller_state: tuple[str, ...] = ()  # labels of xi appended to z (robust controller)
    neutral_labels: tuple[str, ...] = NEUTRAL_LABELS  # E's columns (more with lagged motors)

    @property
    def size(self) -> int:
        """Dimension of the quotient coordinates (14 plus the controller state)."""
        return self.P.shape[0]


def with_controller_state(frame: QuotientFrame, labels: tuple[str, ...]) -> QuotientFrame:
    """The frame of the closed loop on s = (z, xi): xi appended unchanged."""
    n = len(labels)
    if not n:
        return frame
    return dataclasses.replace(
        frame,
        L=block_diag(frame.L, np.eye(n)),
        P=block_diag(frame.P, np.eye(n)),
        Q=block_diag(frame.Q, np.eye(n)),
        E=np.vstack([frame.E, np.zeros((n, frame.E.shape[1]))]),
        controller_state=tuple(labels),
    )


def quotient_frame(
    problem: str, z: np.ndarray, plant_params: np.ndarray, B: np.ndarray | None = None
) -> QuotientFrame:
    """Quotient coordinates at z (B: reuse a tangent basis, e.g. at the same y on
    a periodic orbit)."""
    z = np.asarray(z, dtype=float)
    y, L = (np.asarray(v) for v in quotient_map(problem)(z, plant_params))
    y = y.reshape(-1)
    B = tangent_basis(y) if B is None else B
    P = B.T @ L
    return QuotientFrame(z=z, y=y, B=B, L=L, P=P, Q=np.linalg.pinv(P), E=neutral_basis(z))


@dataclass
class Reduction:
    """A = [Q E] [[A_q, 0], [C, A_n]] [Q E]^-1 in block form."""

    A_q: np.ndarray  # 14 x 14 (plus the controller state), the quotient system
    A_n: np.ndarray  # 6 x 6, the neutral block (A E = E A_n)
    invariance_error: float  # |A E - E A_n| / max(1, |A|)
    kernel_error: float  # |P E| (neutral directions lie in ker of the quotient map)
    rank: int  # rank of L (14 expected, plus the controller state)
    removed_eigenvalues: np.ndarray
    full_eigenvalues: np.ndarray
    labels: tuple[str, ...] = NEUTRAL_LABELS  # the neutral directions, A_n's order
    complement_error: float = 0.0  # |A Q - Q A_q| / max(1, |A|): the quotient's span invariant
    column_errors: np.ndarray | None = None  # |A e - E A_n e| per neutral direction

    def leaking(self, tol: float = 1e-8) -> list[str]:
        """The neutral directions that A maps out of the neutral subspace."""
        if self.column_errors is None:
            return []
        return [k for k, v in zip(self.labels, self.column_errors, strict=True) if v > tol]

    def removed(self) -> list[dict]:
        """Removed eigenvalues with the reason: the diagonal of the (upper
        triangular, up to the spin/yaw angle-rate pairs) neutral block."""
        out = []
        for i, label in enumerate(self.labels):
            out.append(
                {"direction": label, "eigenvalue": float(self.A_n[i, i]), "reason": _REASONS[label]}
            )
        return out


_REASONS = {
    "|q_r|": "redundant internal coordinate (the embedding normalises the rod quaternion)",
    "|q_R|": "redundant internal coordinate (the embedding normalises the UAV quaternion)",
    "rod spin angle": "symmetry of the closed loop (equivalence (12)): the spin angle "
    "about r e3 is not observed by f",
    "rod spin rate": "Proposition 1: e3^T omega' = e3^T tau_m / jzz = 0 (or -k_spin with "
    "the optional spin damping)",
    "UAV yaw angle": "symmetry of the closed loop (equivalence (12)): the yaw angle "
    "about R e3 is not observed by f",
    "UAV yaw rate": "Remark 13: e3^T Omega' = tau_psi = -k_psi e3^T Omega",
}


def reduce(A: np.ndarray, frame: QuotientFrame) -> Reduction:
    """Split A (20 x 20 at an equilibrium, plus the controller state) into the
    quotient and neutral parts."""
    E, P, Q = frame.E, frame.P, frame.Q
    A_n = np.linalg.lstsq(E, A @ E, rcond=None)[0]
    scale = max(1.0, float(np.abs(A).max()))
    residual = A @ E - E @ A_n
    inv_err = float(np.abs(residual).max() / scale)
    A_q = P @ A @ Q
    return Reduction(
        A_q=A_q,
        complement_error=float(np.abs(A @ Q - Q @ A_q).max() / scale),
        column_errors=np.abs(residual).max(axis=0) / scale,
        A_n=A_n,
        invariance_error=inv_err,
        kernel_error=float(np.abs(P @ E).max()),
        rank=int(np.linalg.matrix_rank(frame.L, tol=1e-9 * max(1.0, np.abs(frame.L).max()))),
        removed_eigenvalues=np.linalg.eigvals(A_n),
        full_eigenvalues=np.linalg.eigvals(A),
        labels=frame.neutral_labels,
    )
