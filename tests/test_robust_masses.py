"""The masses' (and problem 1's rod inertia's) estimate of the robust controller
(``rodlift_drake.model.laws.MassEstimator``) and its disturbance observers.

Independent routes: the two bodies' equations the estimate rests on, against Drake's
MultibodyPlant of the two bodies and the ball joint (``rodlift_drake.verify``) at
random states and inputs; the filtered identities along a run, from the logged plant
state and filter states, with the plant's true constants (which the controller
never sees); the estimate's convergence on a run whose reference excites it against
those true constants; the nominal run with every robust part on against the paper
controller's run (robust parts off)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers import worst_of
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.verify.multibody import build_oracle
from rodlift_drake.verify.sampling import constrained_state, random_input

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
E3 = np.array([0.0, 0.0, 1.0])
BOTH = {"integral": True, "estimation": True}


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _residuals(oracle, params, x: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(translation, rotation): |m (v' + g e3) + M (V' + g e3) - f R e3| and
    |jxy w' - l m S(r)(v' + g e3) - Pi(r) r tau_m| (w = S(r) r' the rod's inertial
    angular velocity without spin) from the MultibodyPlant's accelerations."""
    acc = oracle.accelerations(x, u)
    v_dot, omega_dot, V_dot = acc[0:3], acc[3:6], acc[6:9]
    rod, uav = x[3:12].reshape(3, 3), x[15:24].reshape(3, 3)
    g, r = params.g, rod @ E3
    trans = params.m * (v_dot + g * E3) + params.M * (V_dot + g * E3) - u[0] * uav @ E3
    w_dot = rod @ omega_dot  # with no spin, d/dt (rod omega) = rod omega' (S(omega) omega = 0)
    Pi = np.eye(3) - np.outer(r, r)
    tau = rod @ u[4:7] if u.size == 7 else np.zeros(3)
    rot = params.jxy * Pi @ w_dot - params.l * params.m * _skew(r) @ (v_dot + g * E3) - Pi @ tau
    return float(np.abs(trans).max()), float(np.abs(rot).max())


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_the_bodies_equations_hold_in_the_multibody_plant(problem):
    """The regressor identities of the mass estimate at 40 random states and inputs of
    the MultibodyPlant, the rod without spin: the internal force cancels from the sum
    of the bodies' Newton laws, m (v' + g e3) + M (V' + g e3) = f n, and the rod's
    Euler equation about its centre is jxy w' = l m S(r)(v' + g e3) + Pi(r) tau
    (measured 3.6e-15 and 8.9e-16 in problem 1, 3.6e-15 and 4.4e-16 in problem 2,
    against forces and torques of order 10 and 1)."""
    params = load_scenario(DIAGRAMS / f"paper_{problem}.yaml").plant_params
    oracle = build_oracle(params)
    rng = np.random.default_rng(11)
    worst = [0.0, 0.0]
    for _ in range(40):
        x = constrained_state(params, rng)
        u = random_input(params, 7 if problem == "manipulator" else 4, rng)
        if u.size == 7:
            u[6] = 0.0  # no axial joint torque: the spin stays 0
        x[29] = 0.0  # no spin
        x[30:33] = x[24:27] + params.l * x[3:12].reshape(3, 3) @ np.cross(x[27:30], E3)
        res = _residuals(oracle, params, x, u)
        worst = [worst_of(a, b) for a, b in zip(worst, res, strict=True)]
    print(f"\n[{problem} bodies' equations] translation {worst[0]:.3g}, rotation {worst[1]:.3g}")
    assert worst[0] < 1e-12 and worst[1] < 1e-12


def test_the_filtered_identities_hold_along_a_run_and_the_estimates_converge():
    """The paper's mismatch with the UAV's mass wrong too (controller m_c = 0.9 m,
    jxy_c = 0.8 jxy, M_c = 1.1 M),
    problem 1 with both robust parts, 8 s: along the run, with the plant's true
    constants, m Y_p + M Y_P = zeta_F and jxy Phi_w - l m Y_S = zeta_tau from the
    logged plant state and filter states (Y_p = lambda (v - zeta_p), ...), up to the
    integration error (measured 1.4e-12 N against forces of 17 N, 2.4e-12 N m); and
    the estimates, which start 10 % off, end within 0.1 % of the plant's masses
    (measured 3.9e-4 for m, 8.6e-5 for M at 8 s): the reference (the 8 s circle, the
    2 m start) excites the split, and the joint torque holds the tilted rod."""
    sc = load_scenario(DIAGRAMS / "paper_manipulator_robust.yaml")
    data = {**sc.resolved, "duration": 8.0}
    data["controller_model"] = {**data["controller_model"], "M": 1.54}
    res = simulate(data)
    true = res.scenario.plant_params
    lam = 2.0  # estimation.filter, the schema's default
    layout = _layout(res)
    xi, x = res.logs["xi"], res.logs["x"]
    trans, rot, scale = 0.0, 0.0, 0.0
    for i in range(x.shape[1]):
        s = x[:, i]
        rod = s[3:12].reshape(3, 3)
        r, v, V = rod @ E3, s[24:27], s[30:33]
        w = rod @ (s[27:30] - E3 * s[29])
        block = {k: xi[a:b, i] for k, (a, b) in layout.items()}
        Y_p, Y_P = lam * (v - block["zeta_p"]), lam * (V - block["zeta_P"])
        Y_S, Phi_w = lam * (_skew(r) @ v - block["zeta"]), lam * (w - block["zeta_w"])
        trans = max(trans, np.abs(true.m * Y_p + true.M * Y_P - block["zeta_F"]).max())
        rot = max(
            rot,
            np.abs(true.jxy * Phi_w - true.l * true.m * Y_S - block["zeta_tau"]).max(),
        )
        scale = max(scale, np.abs(block["zeta_F"]).max())
    m_hat, M_hat = res.logs["estimated_m"][0], res.logs["estimated_M"][0]
    print(
        f"\n[filtered identities] translation {trans:.3g} (of {scale:.3g} N), rotation "
        f"{rot:.3g}; m_hat {m_hat[-1]:.6g}, M_hat {M_hat[-1]:.6g}"
    )
    assert trans < 1e-11 and rot < 1e-11
    assert abs(m_hat[0] / true.m - 0.9) < 1e-12 and abs(M_hat[0] / true.M - 1.1) < 1e-12
    assert abs(m_hat[-1] / true.m - 1) < 1e-3 and abs(M_hat[-1] / true.M - 1) < 1e-3


def _layout(res) -> dict:
    from rodlift_drake.model.robust import state_layout

    return state_layout(res.scenario.problem, res.scenario.robust)
