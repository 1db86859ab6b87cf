"""State/input transforms and transformed fields of both problems, checked by
independent routes: f o h = id, h o f ~ id (12), and Df X(x, ubar_x(v)) = Y(f(x), v)
by exact differentiation of f along the plant's vector field X (9b)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from helpers import random_state, random_y, rel
from rodlift_drake.model import plant, slung
from rodlift_drake.model.functions import plant_functions, transform_functions
from rodlift_drake.model.gains import gains_vector, paper_gains
from rodlift_drake.params import PARAM_SIZE, paper

PROBLEMS = ("manipulator", "slung")
N = 100


def equivalent(x1: np.ndarray, x2: np.ndarray, tol: float = 1e-12) -> bool:
    """x1 ~ x2 per (12): same positions and linear velocities, rotations equal up to
    a rotation about e3 on the right, body angular velocities up to it and e3 terms."""
    same = np.allclose(
        x1[[*range(3), *range(12, 15), *range(24, 27), *range(30, 33)]],
        x2[[*range(3), *range(12, 15), *range(24, 27), *range(30, 33)]],
        atol=tol,
    )
    for rot, rate in ((slice(3, 12), slice(27, 30)), (slice(15, 24), slice(33, 36))):
        a, b = x1[rot].reshape(3, 3), x2[rot].reshape(3, 3)
        R3 = b.T @ a
        same &= np.allclose(R3[2], [0, 0, 1], atol=tol) and np.allclose(
            R3[:, 2], [0, 0, 1], atol=tol
        )
        diff = x1[rate] - R3.T @ x2[rate]
        same &= np.allclose(diff[:2], 0, atol=tol)
    return bool(same)


@pytest.mark.parametrize("problem", PROBLEMS)
def test_f_of_h_is_identity_and_h_lands_in_X(problem):
    rng = np.random.default_rng(1)
    params = paper(problem)
    fns = transform_functions(problem)
    worst = 0.0
    for _ in range(N):
        y = random_y(problem, rng)
        x = np.asarray(fns["h"](y, params.vector())).reshape(-1)
        worst = max(worst, rel(np.asarray(fns["f"](x, params.vector())).reshape(-1), y))
        r, R = x[3:12].reshape(3, 3), x[15:24].reshape(3, 3)
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-14)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.allclose(x[0:3] + params.l * r[:, 2], x[12:15], atol=1e-14)  # (3)
        assert np.allclose(
            x[24:27] + params.l * r @ np.cross(x[27:30], [0, 0, 1]), x[30:33], atol=1e-13
        )  # (7)
        if problem == "slung":
            assert abs(x[29]) < 1e-14  # Assumption 18
    assert worst < 1e-13


@pytest.mark.parametrize("problem", PROBLEMS)
def test_h_of_f_is_identity_on_the_quotient(problem):
    rng = np.random.default_rng(2)
    params = paper(problem)
    fns = transform_functions(problem)
    for _ in range(N):
        x = random_state(problem, params, rng)
        back = np.asarray(fns["h"](fns["f"](x, params.vector()), params.vector())).reshape(-1)
        assert equivalent(back, x)
    # and f really sees the quotient: a representative change leaves f unchanged
    x = random_state(problem, params, rng)
    y = np.asarray(fns["f"](x, params.vector())).reshape(-1)
    other = np.asarray(fns["h"](y, params.vector())).reshape(-1)
    assert not np.allclose(other, x) and equivalent(other, x)


def _transformed_field_residual(problem):
    """Df(x) X(x, ubar_x(v)) - Y(f(x), v), exactly (forward AD of f along X)."""
    x = ca.SX.sym("x", 36)
    pv = ca.SX.sym("pv", PARAM_SIZE)
    nv = 7 if problem == "manipulator" else 4
    v = ca.SX.sym("v", nv)
    gv = ca.SX.sym("gv", len(gains_vector(paper_gains(problem))))
    fns = transform_functions(problem)
    u = fns["ubar"](x, v, pv, gv)
    X = plant.vector_field(x, u, pv)
    y = fns["f"](x, pv)
    residual = ca.jtimes(y, x, X) - fns["Y"](y, v, pv)
    return ca.Function("residual", [x, v, pv, gv], [residual, u])


@pytest.mark.parametrize("problem", PROBLEMS)
def test_transformed_field_equals_Df_X(problem):
    rng = np.random.default_rng(3)
    params = paper(problem)
    gv = gains_vector(paper_gains(problem))
    fn = _transformed_field_residual(problem)
    nv = 7 if problem == "manipulator" else 4
    worst = 0.0
    for _ in range(N):
        x = random_state(problem, params, rng)
        v = rng.normal(size=nv) * np.r_[5.0, np.ones(nv - 1)]
        residual, _ = fn(x, v, params.vector(), gv)
        worst = max(worst, float(np.max(np.abs(np.asarray(residual)))))
    assert worst < 1e-11, worst


def test_slung_field_outside_assumption_18_is_not_Y():
    """With rod spin the transformed field is not Y: the controller's domain needs
    e3^T omega = 0 (Assumption 18)."""
    rng = np.random.default_rng(4)
    params = paper("slung")
    fn = _transformed_field_residual("slung")
    x = random_state("slung", params, rng, spin=True)
    v = rng.normal(size=4)
    gv = gains_vector(paper_gains("slung"))
    residual, _ = fn(x, v, params.vector(), gv)
    x[29] = 0.0  # the same state without the spin (V does not depend on e3^T omega)
    no_spin, _ = fn(x, v, params.vector(), gv)
    assert float(np.max(np.abs(np.asarray(no_spin)))) < 1e-11
    assert float(np.max(np.abs(np.asarray(residual)))) > 1e-4, residual


def test_yaw_rate_obeys_remark_13():
    """e3^T Omega' = tau_psi = -k_psi e3^T Omega under the input transform (28a)."""
    rng = np.random.default_rng(5)
    for problem in PROBLEMS:
        params = paper(problem)
        gains = paper_gains(problem)
        gains["yaw"]["k_psi"] = 2.5
        gv = gains_vector(gains)
        fns = transform_functions(problem)
        X = plant_functions(problem)["X"]
        for _ in range(20):
            x = random_state(problem, params, rng)
            v = rng.normal(size=7 if problem == "manipulator" else 4)
            u = fns["ubar"](x, v, params.vector(), gv)
            xdot = np.asarray(X(x, u, params.vector())).reshape(-1)
            assert abs(xdot[35] + 2.5 * x[35]) < 1e-10


def test_slung_tension_decomposition_and_matrix_forms():
    """(52)-(54), (56) and the equivalent form (61) of the w row of (60)."""
    rng = np.random.default_rng(6)
    params = paper("slung")
    pv = ca.SX.sym("pv", PARAM_SIZE)
    x = ca.SX.sym("x", 36)
    U_tp, tau_tp = ca.SX.sym("U_tp"), ca.SX.sym("tau_tp", 3)
    y = slung.state_transform(x, pv)
    U = slung.thrust_cl(x, U_tp, pv)
    u = ca.vertcat(U, ca.SX.zeros(3))
    s = plant.StateParts.of(x)
    U3d = slung.thrust_vector_cl(y, U_tp, tau_tp, pv)
    T = plant.tension(x, u, pv)
    A_T = slung.tension_gain(pv)
    n = s.R @ ca.DM([0, 0, 1])
    T54 = slung.tension_cl(y, U_tp, tau_tp, pv) + s.r @ ca.solve(A_T, s.r.T @ (U * n - U3d))
    c = plant.PhysicalConstants.of(pv)
    rates = slung.transformed_rates(y, pv, U_tp=U_tp)
    r_ax = y[6:9]
    proj_r = ca.DM.eye(3) - r_ax @ r_ax.T
    w61 = proj_r @ tau_tp - proj_r @ ca.skew(n) @ U3d / (c.gamma * c.l * c.M * (r_ax.T @ n))
    check = ca.Function(
        "check",
        [x, U_tp, tau_tp, pv],
        [T - T54, (r_ax.T @ U3d) / (r_ax.T @ n) - U, rates["w"] - w61],
    )
    for _ in range(50):
        xn = random_state("slung", params, rng)
        d54, d56, d61 = check(xn, rng.normal() * 5, rng.normal(size=3), params.vector())
        assert float(np.max(np.abs(np.asarray(d54)))) < 1e-11
        assert abs(float(d56)) < 1e-11
        assert float(np.max(np.abs(np.asarray(d61)))) < 1e-11
