"""Random points of the constrained state space X (3) and random plant inputs, built
directly from the constraint P = p + l r e3 and its rate V = v + l r S(omega) e3
(7), not through any transform of the model, for checks against the model."""

from __future__ import annotations

import numpy as np

from rodlift_drake.params import Params

E3 = np.array([0.0, 0.0, 1.0])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation matrix uniform on SO(3) (from a normalised Gaussian quaternion)."""
    q = rng.normal(size=4)
    w, a, b, c = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (b * b + c * c), 2 * (a * b - w * c), 2 * (a * c + w * b)],
            [2 * (a * b + w * c), 1 - 2 * (a * a + c * c), 2 * (b * c - w * a)],
            [2 * (a * c - w * b), 2 * (b * c + w * a), 1 - 2 * (a * a + b * b)],
        ]
    )


def constrained_state(
    params: Params,
    rng: np.random.Generator,
    r: np.ndarray | None = None,
    R: np.ndarray | None = None,
) -> np.ndarray:
    """A random 36-number state in X: positions within 3 m, speeds and body rates of
    order 1.5 to 2 (m/s, rad/s), uniform attitudes unless ``r``, ``R`` are given."""
    r = random_rotation(rng) if r is None else r
    R = random_rotation(rng) if R is None else R
    p = rng.uniform(-3.0, 3.0, 3)
    v, omega, Omega = rng.normal(0.0, 1.5, 3), rng.normal(0.0, 2.0, 3), rng.normal(0.0, 2.0, 3)
    P = p + params.l * r @ E3
    V = v + params.l * r @ np.cross(omega, E3)
    return np.concatenate([p, r.ravel(), P, R.ravel(), v, omega, V, Omega])


def random_input(params: Params, nu: int, rng: np.random.Generator) -> np.ndarray:
    """A random plant input (7 or 4 numbers) with a thrust between 0.2 and 2 times
    the hover thrust (m + M) g and torques of order 1 N m."""
    u = rng.normal(0.0, 1.0, nu)
    u[0] = (params.m + params.M) * params.g * rng.uniform(0.2, 2.0)
    return u
