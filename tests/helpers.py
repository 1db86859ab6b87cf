"""Shared test helpers: the one way to require an external tool (``require_tool``),
random rotations, transformed states and plant states, and the hover poles of
problem 1's rod-axis loop derived by hand."""

from __future__ import annotations

import importlib
import os
import shutil
from typing import Any, NoReturn

import numpy as np
import pytest

from rodlift_drake.model.functions import transform_functions
from rodlift_drake.params import Params
from rodlift_drake.verify.sampling import constrained_state, random_input, random_rotation

__all__ = ["constrained_state", "random_input", "random_rotation"]  # re-exported samplers

#: set by CI (.ci/run): a missing tool fails the test instead of skipping it
REQUIRE_TOOLS = "RODLIFT_REQUIRE_TOOLS"


def _missing(message: str) -> NoReturn:
    if os.environ.get(REQUIRE_TOOLS) == "1":
        pytest.fail(f"{message}; {REQUIRE_TOOLS}=1 requires it")
    pytest.skip(message)


def require_tool(
    name: str, why: str = "", *, module: bool = False, available: bool | None = None
) -> Any:
    """The external tool ``name`` a test needs, or skip the test without it; under
    RODLIFT_REQUIRE_TOOLS=1 (CI) a missing tool fails the test, so CI can never pass
    by skipping.

    ``name`` is a program on PATH (returns its path), or with ``module=True`` a
    Python module (returns it imported; an ``OSError`` counts as missing: ecospy
    needs the system library libtbb12). ``available`` gives the answer of a check
    made by the caller (a compiler feature, say) instead of looking ``name`` up;
    then ``None`` is returned. ``why`` says what the test needs it for."""
    note = f" ({why})" if why else ""
    if available is not None:
        if not available:
            _missing(f"{name} not available{note}")
        return None
    if module:
        try:
            return importlib.import_module(name)
        except (ImportError, OSError) as exc:
            _missing(f"the Python module {name} cannot be imported{note}: {exc}")
    path = shutil.which(name)
    if path is None:
        _missing(f"{name} not found on PATH{note}")
    return path


AXES = {
    "manipulator": {"n": 6, "varpi": 9, "r": 12, "w": 15},
    "slung": {"r": 6, "w": 9, "n": 12, "varpi": 15},
}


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


def sphere_loop_poles(sign: int, kp: float, kd: float, kVp_over_kVd: float | None = None):
    """Hover poles of a unit-vector loop n' = S(w) n, w' = Pi(n) tau with a constant goal
    n_d, derived by hand (each is a double pole: one per tangent axis).

    Linearised at n = s n_d + delta (s = ``sign``), with eta = S(n_d) delta in the tangent
    plane: n' = S(w) n gives eta' = s w. PD law: e_n = S(n_d) n = eta, tau = -kp eta -
    kd w, so eta'' + kd eta' + s kp eta = 0. Backstepping: w_c = -kp eta, tau_wc = -s kp w,
    the alignment term (kVp/kVd) S(n) n_d = -(kVp/kVd) eta, so w' = -(s kp + kd) w -
    (kp kd + kVp/kVd) eta and eta'' + (s kp + kd) eta' + s (kp kd + kVp/kVd) eta = 0."""
    if kVp_over_kVd is None:
        return np.roots([1.0, kd, sign * kp])
    return np.roots([1.0, sign * kp + kd, sign * (kp * kd + kVp_over_kVd)])


def hover_poles(problem: str, branch: str) -> list[tuple[complex, int]]:
    """(pole, multiplicity) of the hover equilibrium ``branch`` derived by hand, for the
    authors' gains. The bounded double integrator linearised at 0 (sigma'(0) = 1) gives
    e'' + kv e' + kp e = 0 per axis (kp = 1.5, kv = sqrt 3). Problem 1: the vertical axis
    of the position loop (the other two are coupled to the UAV attitude through the
    cascade term) and the rod-axis backstepping loop (kp = 1.5, kd = 1.73, kVp/kVd =
    0.5), sign = the rod branch (second sign); 6 of the 14 poles. Problem 2: the cascade
    position -> rod axis -> UAV attitude is triangular at hover, so all 14 poles are
    known: the position loop on three axes, the rod axis by PD (kp = 4, kd = 2 sqrt 2,
    sign = first sign), the UAV attitude by PD (kp = 15, kd = 0.8 sqrt 15, second
    sign)."""
    signs = [1 if c == "+" else -1 for c in branch]
    position = np.roots([1.0, np.sqrt(3.0), 1.5])
    if problem == "manipulator":
        rod = sphere_loop_poles(signs[1], 1.5, 1.73, 0.5)
        return [(p, 1) for p in position] + [(p, 2) for p in rod]
    rod = sphere_loop_poles(signs[0], 4.0, 2.0 * np.sqrt(2.0))
    uav = sphere_loop_poles(signs[1], 15.0, 0.8 * np.sqrt(15.0))
    return [(p, 3) for p in position] + [(p, 2) for p in (*rod, *uav)]


def worst_of(*values) -> float:
    """The largest of ``values`` (numbers, arrays or one iterable of them), failing on
    NaN: Python's ``max`` silently drops a NaN that is not its first argument, which
    would let a broken formula pass an error bound."""
    if len(values) == 1 and not np.isscalar(values[0]) and not isinstance(values[0], np.ndarray):
        values = tuple(values[0])
    flat = np.concatenate([np.ravel(np.asarray(v, dtype=float)) for v in values])
    assert not np.isnan(flat).any(), "a compared error is NaN"
    return float(flat.max())


def has_poles(poles: np.ndarray, expected: list[tuple[complex, int]], tol: float) -> float:
    """Each expected pole appears in ``poles`` at least its multiplicity times, to
    ``tol``; asserts it and returns the worst distance."""
    poles = np.asarray(poles, dtype=complex)
    worst = 0.0
    for target, mult in expected:
        worst = worst_of(worst, float(np.sort(np.abs(poles - target))[mult - 1]))
    assert worst < tol, (expected, np.sort_complex(poles))
    return worst


#: The conditions guide's sensor noise (standard deviations per axis) and light
#: turbulence in a 3 m/s mean wind with both bodies' drag, shared by the tests.
GUIDE_NOISE = {
    "seed": 7,
    "position_m": 0.001,
    "velocity_m_s": 0.01,
    "attitude_rad": 0.002,
    "body_rate_rad_s": 0.01,
}
GUIDE_WIND = {
    "mean_m_s": [3.0, 0.0, 0.0],
    "turbulence": "light",
    "seed": 3,
    "drag": {"uav_m2": 0.04, "rod_m2": 0.01},
}
