"""The four equilibria of a constant (hover) reference (Theorems 14, 16, 21).

For fixed p* (and fixed r*, problem 1) the flatness maps give
y*_{s1,s2} (problem 1: s1 the UAV branch n = s1 a/|a|, s2 the rod branch r = s2 r*;
problem 2: s1 the rod branch r = s1 a/|a|, s2 the UAV branch), lifted to the
plant by a representative of h (24b), (47) and to the internal state z.

With the controller's constants equal to the plant's these points are exact
equilibria of the closed-loop Diagram. Under parameter mismatch the equilibrium
moves: ``newton_equilibrium`` finds it by Newton's method on the Diagram's time
derivatives restricted to the quotient (residual xi' = P zdot, Jacobian
P A Q from Drake's AutoDiffXd), stepping on Y and lifting again by h.

With the robust controller the unknowns are (y, xi), xi the controller's state
(integrals, thrust-scale estimate) starting from its initial value; the residual
is (P z', xi'). Under mismatch the integrals and the estimate settle where they
cancel the model error (with estimation: a = (m + M)/(m_c + M), the true rod mass).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import block_diag

from rodlift_drake.analysis.linearization import AutoDiffLoop
from rodlift_drake.analysis.quotient import quotient_frame, retract
from rodlift_drake.model.embedding import INTERNAL_SIZE, state_to_internal
from rodlift_drake.model.functions import flatness_function, transform_functions
from rodlift_drake.params import Params

BRANCHES = {"++": (1, 1), "-+": (-1, 1), "+-": (1, -1), "--": (-1, -1)}


def branch_name(s1: int, s2: int) -> str:
    return ("+" if s1 > 0 else "-") + ("+" if s2 > 0 else "-")


def flatness_point(
    problem: str, jet: np.ndarray, params: Params, branch: str
) -> tuple[np.ndarray, np.ndarray]:
    """(y*, v*) of the sign pair ``branch`` for the reference jet."""
    s1, s2 = BRANCHES[branch]
    ys, vs = flatness_function(problem, s1, s2)(jet, params.vector())
    return np.asarray(ys).reshape(-1), np.asarray(vs).reshape(-1)


def lift(problem: str, y: np.ndarray, plant_params: Params) -> np.ndarray:
    """z of the representative h_p(y) (e3^T omega = e3^T Omega = 0)."""
    x = np.asarray(transform_functions(problem)["h"](y, plant_params.vector())).reshape(-1)
    return state_to_internal(x, plant_params.l)


@dataclass
class Equilibrium:
    branch: str
    y: np.ndarray  # 18, on Y (plant's f)
    z: np.ndarray  # 20, internal state of the Plant
    residual: float  # max |zdot| of the closed-loop Diagram at z
    flatness_residual: float  # the same at the flatness point (before Newton)
    shift: float  # |y - y*_flatness|
    newton_iterations: int
    xi: np.ndarray = field(default_factory=lambda: np.zeros(0))  # controller state (robust)
    motors: np.ndarray = field(default_factory=lambda: np.zeros(0))  # lagged rotors' thrusts

    @property
    def state(self) -> np.ndarray:
        """The closed loop's continuous state s = (z, xi, f), f the lagged motors'."""
        return np.concatenate([self.z, self.xi, self.motors])


def newton_equilibrium(
    problem: str,
    loop: AutoDiffLoop,
    y0: np.ndarray,
    plant_params: Params,
    t: float = 0.0,
    tol: float = 1e-11,
    max_iterations: int = 30,
    xi0: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Zero of the Diagram's derivatives near (y0, xi0), in quotient coordinates.
    Returns (y, z, xi, iterations); raises ``RuntimeError`` without convergence."""
    pv = plant_params.vector()
    y = retract(y0)
    xi = np.zeros(0) if xi0 is None else np.array(xi0, dtype=float)
    n = xi.size
    for it in range(max_iterations + 1):
        z = lift(problem, y, plant_params)
        frame = quotient_frame(problem, z, pv)
        seed = block_diag(frame.Q, np.eye(n))
        sdot, AS = loop(t, np.concatenate([z, xi]), seed)
        if np.abs(sdot).max() < tol:
            return y, z, xi, it
        residual = np.concatenate([frame.P @ sdot[:INTERNAL_SIZE], sdot[INTERNAL_SIZE:]])
        jacobian = np.vstack([frame.P @ AS[:INTERNAL_SIZE], AS[INTERNAL_SIZE:]])
        step = np.linalg.solve(jacobian, -residual)
        y = retract(y + frame.B @ step[: step.size - n])
        xi = xi + step[step.size - n :]
    raise RuntimeError(
        f"Newton on the quotient did not converge in {max_iterations} iterations "
        f"(|sdot| = {np.abs(sdot).max():.3g})"
    )


def equilibria(
    problem: str,
    loop: AutoDiffLoop,
    jet: np.ndarray,
    plant_params: Params,
    controller_params: Params,
    t: float = 0.0,
    tol: float = 1e-11,
    xi0: np.ndarray | None = None,
) -> list[Equilibrium]:
    """The four equilibria for the constant reference ``jet`` of the Diagram
    ``loop`` (controller constants ``controller_params``, plant ``plant_params``;
    ``xi0`` the robust controller's initial state, where Newton starts xi).
    The flatness maps use the controller's constants (that is where the
    controller steers); Newton moves the point when they differ from the plant's."""
    out = []
    xi0 = np.zeros(0) if xi0 is None else np.asarray(xi0, dtype=float)
    for branch in BRANCHES:
        y_flat, _ = flatness_point(problem, jet, controller_params, branch)
        # where the controller believes the equilibrium is: f_c(x) = y*_c, x = h_c(y*_c)
        z_flat = lift(problem, y_flat, controller_params)
        frame = quotient_frame(problem, z_flat, plant_params.vector())
        flat_res = float(np.abs(loop.value(t, np.concatenate([z_flat, xi0]))).max())
        y, z, xi, its = newton_equilibrium(
            problem, loop, frame.y, plant_params, t=t, tol=tol, xi0=xi0
        )
        out.append(
            Equilibrium(
                branch=branch,
                y=y,
                z=z,
                residual=float(np.abs(loop.value(t, np.concatenate([z, xi]))).max()),
                flatness_residual=flat_res,
                shift=float(np.linalg.norm(y - frame.y)),
                newton_iterations=its,
                xi=xi,
            )
        )
    return out
