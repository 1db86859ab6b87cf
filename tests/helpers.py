"""Shared test helpers: random rotations, transformed states and plant states."""

from __future__ import annotations

import numpy as np

from rodlift_drake.model.functions import transform_functions
from rodlift_drake.params import Params

AXES = {
    "manipulator": {"n": 6, "varpi": 9, "r": 12, "w": 15},
    "slung": {"r": 6, "w": 9, "n": 12, "varpi": 15},
}


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, a, b, c = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (b * b + c * c), 2 * (a * b - w * c), 2 * (a * c + w * b)],
            [2 * (a * b + w * c), 1 - 2 * (a * a + c * c), 2 * (b * c - w * a)],
            [2 * (a * c - w * b), 2 * (b * c + w * a), 1 - 2 * (a * a + b * b)],
        ]
    )


def random_y(problem: str, rng: np.random.Generator) -> np.ndarray:
    """A random point of Y (unit n, r; varpi ⟂ n, w ⟂ r); r^T n > 0 for problem 2."""
    y = rng.normal(size=18)
    ax = AXES[problem]
    n = y[ax["n"] : ax["n"] + 3] / np.linalg.norm(y[ax["n"] : ax["n"] + 3])
    r = y[ax["r"] : ax["r"] + 3] / np.linalg.norm(y[ax["r"] : ax["r"] + 3])
    if problem == "slung" and r @ n < 0.2:
        n = (n + 2 * r) / np.linalg.norm(n + 2 * r)
    for key, axis in (("varpi", n), ("w", r)):
        vec = y[ax[key] : ax[key] + 3]
        y[ax[key] : ax[key] + 3] = vec - axis * (axis @ vec)
    y[ax["n"] : ax["n"] + 3] = n
    y[ax["r"] : ax["r"] + 3] = r
    return y


def random_state(
    problem: str, params: Params, rng: np.random.Generator, spin: bool | None = None
) -> np.ndarray:
    """A random constrained 36-number state (problem 2: no rod spin unless ``spin``)."""
    y = random_y(problem, rng)
    x = np.asarray(transform_functions(problem)["h"](y, params.vector())).reshape(-1)
    # move to another representative of [x] (12): rotate both bodies about their
    # third axes and add third body angular-velocity components
    rod_spin = rng.normal() if (spin if spin is not None else problem == "manipulator") else 0.0
    for rot, rate, axial in (
        (slice(3, 12), slice(27, 30), rod_spin),
        (slice(15, 24), slice(33, 36), rng.normal()),
    ):
        th = rng.uniform(-np.pi, np.pi)
        R3 = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
        x[rot] = (x[rot].reshape(3, 3) @ R3).ravel()
        x[rate] = R3.T @ (x[rate] + np.array([0.0, 0.0, axial]))
    return x


def rel(a: np.ndarray, ref: np.ndarray) -> float:
    a, ref = np.asarray(a, dtype=float), np.asarray(ref, dtype=float)
    return float(np.max(np.abs(a - ref)) / max(1.0, float(np.max(np.abs(ref)))))


E3 = np.array([0.0, 0.0, 1.0])


def skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def constrained_state(
    params: Params,
    rng: np.random.Generator,
    r: np.ndarray | None = None,
    R: np.ndarray | None = None,
) -> np.ndarray:
    """A random point of the constrained state space X (3), built directly (not
    through the model's h): P = p + l r e3, V = v + l r S(omega) e3."""
    r = random_rotation(rng) if r is None else r
    R = random_rotation(rng) if R is None else R
    p = rng.uniform(-3.0, 3.0, 3)
    v, omega, Omega = rng.normal(0.0, 1.5, 3), rng.normal(0.0, 2.0, 3), rng.normal(0.0, 2.0, 3)
    P = p + params.l * r @ E3
    V = v + params.l * r @ skew(omega) @ E3
    return np.concatenate([p, r.ravel(), P, R.ravel(), v, omega, V, Omega])


def random_input(params: Params, nu: int, rng: np.random.Generator) -> np.ndarray:
    """Random plant input with a thrust between 0.2 and 2 times the hover thrust."""
    u = rng.normal(0.0, 1.0, nu)
    u[0] = (params.m + params.M) * params.g * rng.uniform(0.2, 2.0)
    return u
