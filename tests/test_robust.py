"""Robust tracking: disturbance observers and the masses' estimate
(``rodlift_drake.model.robust``), through the fused engine, the Diagram and Drake's
Linearize.

Independent routes: V differenced in time along a SciPy integration of the loop
against the exact W (both computed by the controller, V only as a value); the paper
controller's run (robust parts off) against the nominal run with every part on; the
Diagram (five Drake blocks, RK5) against the fused engine (one CasADi function,
CVODES); the estimates against the plant's true constants, which the controller
never sees; the shipped results; Drake's Linearize against central differences of
the Diagram's derivatives."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from pydrake.systems.primitives import Linearize

from helpers import worst_of
from rodlift_drake.model import laws
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import RobustSpec, state_labels, state_layout, state_size
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.diagram import build_closed_loop

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
RESULTS = DIAGRAMS / "results"
BOTH = {"integral": True, "estimation": True}


def nominal(problem: str, **extra) -> dict:
    return {"problem": problem, "duration": 2.0, "engine": "fused", **extra}


#: problem 2's robust runs take 10-30 s each: slow tests, run by .ci/run after the fast suite
SLUNG_NAME = "slung"
SLUNG = pytest.param(SLUNG_NAME, marks=pytest.mark.slow)


@pytest.mark.parametrize("problem", ["manipulator", SLUNG])
def test_the_nominal_run_with_every_robust_part_is_the_paper_controllers(problem):
    """From the paper's start at rest with the controller's constants right, the
    observers see no disturbance and the regressor identities hold with the priors:
    every robust state stays where it starts and the run is the paper controller's
    (route: the same scenario without robust parts). Measured 3 s: 2.6e-12 (problem
    1) and 4.4e-11 (problem 2) in x, the estimates at their priors to 1e-15."""
    base = nominal(problem, duration=3.0)
    plain = simulate(base)
    both = simulate({**base, "robust": BOTH})
    assert np.abs(plain.logs["x"] - both.logs["x"]).max() < 1e-10
    prior = load_scenario(base).controller_params
    assert abs(both.logs["estimated_m"][0] - prior.m).max() < 1e-12
    assert abs(both.logs["estimated_M"][0] - prior.M).max() < 1e-12


def _perturbed_run(problem: str, robust: dict, h: float, seed: int = 3, **extra):
    """The loop s = (z, xi) with the a priori plant, integrated by SciPy (DOP853, rtol
    1e-12) from the paper's start with the robust states moved off their start (the
    estimates 5 % off their priors, the observers and the masses' filters by 0.1-0.3;
    problem 2 a tenth of that, and its offset filters stay empty: off their start they
    fling k_hat, whose law is not normalised): V, W and W_stated on the samples every
    h, and how far xi moved."""
    import casadi as ca
    from scipy.integrate import solve_ivp

    from rodlift_drake.model.embedding import state_to_internal
    from rodlift_drake.model.functions import (
        check_laws,
        closed_loop_function,
        controller_function,
        plant_functions,
        transform_functions,
    )
    from rodlift_drake.model.robust import current_constants

    sc = load_scenario(nominal(problem, robust=robust, **extra))
    spec, prior = sc.robust, sc.controller_params
    laws = check_laws(problem, sc.laws)
    loop = closed_loop_function(problem, laws, sc.cascade, jet_input=True, robust=spec)
    law = controller_function(problem, laws, sc.cascade, ("V", "W", "W_stated"), spec)
    f = transform_functions(problem)["f"]
    x_of_z = plant_functions(problem)["x_of_z"]
    xi0 = sc.xi0()
    xi_sym = ca.SX.sym("xi", xi0.size)
    used = ca.Function(
        "used", [xi_sym], [current_constants(problem, spec, xi_sym, ca.DM(prior.vector()))]
    )
    rng = np.random.default_rng(seed)
    labels = state_labels(problem, spec)
    offset = problem_of(problem).offset_estimate
    scale = 0.1 if offset else 1.0  # problem 2's start is delicate (theory/recovery)
    for i, label in enumerate(labels):
        if label.startswith(("mu", "kappa")):
            xi0[i] += 0.05 * scale
        elif offset and label.startswith(("zeta_x", "zeta_y", "zeta_z", "zeta_w")):
            continue  # the offset's filters off their start would fling k_hat (rate ~1e3/s)
        else:
            xi0[i] += scale * rng.uniform(0.1, 0.3)
    s0 = np.concatenate([state_to_internal(sc.x0, prior.l), xi0])
    nz = s0.size - xi0.size
    args = (sc.gains, prior.vector(), prior.vector(), sc.robust_gains)

    def rate(t, s):
        return np.ravel(loop(s, sc.reference.jet_vector(problem, t), *args))

    times = np.arange(0.0, 1.0 + 1e-9, h)
    sol = solve_ivp(rate, (0.0, 1.0), s0, t_eval=times, method="DOP853", rtol=1e-12, atol=1e-13)
    assert sol.success, sol.message
    rows = []
    for t, s in zip(sol.t, sol.y.T, strict=True):
        xi = s[nz:]
        y = f(x_of_z(s[:nz], prior.vector()), used(xi))
        out = law(y, sc.reference.jet_vector(problem, t), sc.gains, prior.vector(), xi,
                  sc.robust_gains)  # fmt: skip
        rows.append([float(v) for v in out])
    V, W, stated = np.array(rows).T
    return V, W, stated, float(np.ptp(sol.y[nz:], axis=1).min())


def dV_dt_errors(problem: str, robust: dict, steps=(2e-3, 1e-3)) -> list[float]:
    """The largest relative difference between central differences of V (step h) and W
    along ``_perturbed_run``, for each h of ``steps``; asserts every robust state moved."""
    errors = []
    for h in steps:
        V, W, _, moved = _perturbed_run(problem, robust, h)
        dV = (V[2:] - V[:-2]) / (2 * h)
        errors.append(float((np.abs(dV - W[1:-1]) / np.maximum(1.0, np.abs(W[1:-1]))).max()))
        assert moved > 1e-4  # every robust state moved (the smallest range)
    return errors


@pytest.mark.parametrize("problem", ["manipulator", SLUNG])
def test_W_is_dV_dt_with_every_robust_state_moving(problem):
    """The logged W is the exact dV/dt of the closed loop whose plant has the
    controller's a priori constants, also while every robust state moves (the laws
    take the estimates as frozen; W keeps their rates): central differences of V
    along a SciPy integration against W. The difference is the stencil's O(h^2)
    error: it falls about four-fold when h halves (measured problem 1: 3.9e-4 at
    h = 2 ms, 9.8e-5 at 1 ms; problem 2: 4.4e-5 and 1.1e-5)."""
    errors = dV_dt_errors(problem, BOTH)
    print(f"\n[W, robust states moving] |dV/dt - W| {errors[0]:.3g} (2 ms), {errors[1]:.3g} (1 ms)")
    assert errors[1] < 4e-4
    assert errors[0] / errors[1] > 3.0  # the differences' O(h^2) error, not a wrong W


def test_the_observers_certificate_is_exact():
    """Problem 1 with backstepping on both loops and the observers: the stated W (the
    loops' certificates with the observers' terms, written by hand in the laws)
    equals the exact W (the Lie derivative of V along the loop) while the observers'
    states move (the paper's start, observers 0.1-0.3 off their start; measured
    1.1e-13 for |W| up to 326, 3.5e-16 relative)."""
    _, W, stated, _ = _perturbed_run("manipulator", {"integral": True}, 1e-2)
    assert np.abs(stated - W).max() < 3e-15 * max(1.0, np.abs(W).max())


def test_the_observers_certificate_is_exact_in_problem_2():
    """Problem 2 with backstepping on both loops and both observers (the position's
    and the rod axis's): the stated W (the layers' certificates, the interconnection
    of the rod layer with the rest of (61), and the UAV layer moved from the laws'
    flow, where the observers' estimates enter v_c' and w', to the model's) equals
    the exact W while the observers' states move (as above; measured 2.3e-10 for |W|
    up to 1.1e6, 2e-16 relative)."""
    laws = {"uav_attitude": "backstepping", "rod_axis": "backstepping"}
    _, W, stated, _ = _perturbed_run(SLUNG_NAME, {"integral": True}, 1e-2, laws=laws)
    err, top = np.abs(stated - W).max(), np.abs(W).max()
    print(f"\n[problem 2 certificate] {err:.3g}, |W| up to {top:.3g}")
    assert np.abs(stated - W).max() < 3e-15 * max(1.0, np.abs(W).max())


def test_the_rod_observer_works_with_the_pd_law():
    """Problem 1 with the PD law on the rod axis under the figures' mismatch, the
    observers alone (no estimate): the rod observer takes most of the rod axis's
    error away, 31.8 deg without it, 7.96 deg with it (measured; route: the plant's
    true constants, which the controller never sees). What is left is the observer's
    lag behind a disturbance that turns with the bodies (about omega / L_r of it: 2.6
    deg at L_r = 12, 1.0 deg at 30); with the estimate the disturbance itself goes.
    The position, 14.6 mm, pays for that rod error (7.1 mm when the laws took the
    position observer's estimate as decaying along the model; they now take it as
    held, exact for a steady disturbance: docs theory/robust)."""
    data = load_scenario(DIAGRAMS / "paper_manipulator.yaml").resolved
    data.update(engine="fused", laws={**data["laws"], "rod_axis": "pd"})
    plain = simulate(data).summary["rod_attitude_error_tail_max_deg"]
    held = simulate({**data, "robust": {"integral": True}}).summary
    print(f"\n[rod observer, PD] {plain:.3g} deg -> {held['rod_attitude_error_tail_max_deg']:.3g}")
    assert plain > 20.0 and held["rod_attitude_error_tail_max_deg"] < plain / 3
    assert held["position_error_tail_max_m"] < 0.03


def test_saturation_dead_zone_and_potential_against_closed_forms():
    """The robust parts' scalar functions against numpy closed forms written out here:
    sigma(x; s) = s x / sqrt(s^2 + x^2), its slope, the potential whose gradient is
    k sigma (by central differences), and the cubic dead zone psi on [low, high]
    (0 inside, the cube of the distance outside, twice continuously differentiable at
    the band's edges). Measured: 2.2e-16 against the closed forms, 9.5e-11 against
    the differences."""
    x, s, low, high = ca.SX.sym("x"), ca.SX.sym("s"), ca.SX.sym("lo"), ca.SX.sym("hi")
    fn = ca.Function(
        "scalars",
        [x, s, low, high],
        [
            laws.sat(x, s),
            laws.sat_slope(x, s),
            laws.integral_potential(x, 3.0, s),
            laws.dead_zone(x, low, high),
            ca.jacobian(ca.jacobian(laws.dead_zone(x, low, high), x), x),
        ],
    )
    worst = {"closed": 0.0, "fd": 0.0}
    for xv in np.linspace(-3.0, 3.0, 61):
        sv, lo, hi = 0.6, -1.0, 1.5
        sig, slope, pot, psi, psi2 = (float(v) for v in fn(xv, sv, lo, hi))
        zone = (xv - hi) ** 3 if xv > hi else ((xv - lo) ** 3 if xv < lo else 0.0)
        worst["closed"] = worst_of(
            worst["closed"],
            abs(sig - sv * xv / np.sqrt(sv**2 + xv**2)),
            abs(slope - sv**3 / (sv**2 + xv**2) ** 1.5),
            abs(psi - zone),
        )
        h = 1e-5
        grad = (float(fn(xv + h, sv, lo, hi)[2]) - float(fn(xv - h, sv, lo, hi)[2])) / (2 * h)
        worst["fd"] = worst_of(worst["fd"], abs(grad - 3.0 * sig))
        assert pot >= 0.0  # the potential is a Lyapunov term
        if lo <= xv <= hi:
            assert psi == 0.0 and psi2 == 0.0
    for edge in (-1.0, 1.5):  # C^2 at the edges: value, slope and curvature vanish
        for side in (edge - 1e-7, edge + 1e-7):
            _, _, _, psi, psi2 = (float(v) for v in fn(side, 0.6, -1.0, 1.5))
            assert abs(psi) < 1e-20 and abs(psi2) < 1e-6  # (1e-7)^3 = 1e-21, 6 * 1e-7
    print(f"\n[robust scalars] closed forms {worst['closed']:.3g}, differences {worst['fd']:.3g}")
    # |psi| <= 8 (an ulp of 1.8e-15): CasADi's cube against numpy's ** 3, <= 2 ulps =
    # 3.6e-15; sigma and its slope, ~4 roundings of values <= 1 (9e-16)
    assert worst["closed"] < 4e-15 and worst["fd"] < 4e-10


@pytest.mark.parametrize("problem", ["manipulator", SLUNG])
def test_shipped_robust_scenarios_reproduce_their_results(problem):
    """The paper's mismatch with both parts on, against the shipped summary (the
    README's table); the estimates end within 2 % of the plant's true masses, and
    problem 2's offset within 3e-4 of the plant's (the bias of its pull to the prior)."""
    res = simulate(DIAGRAMS / f"paper_{problem}_robust.yaml").summary
    shipped = json.loads((RESULTS / f"paper_{problem}_robust" / "summary.json").read_text())
    keys = ("position_error_tail_max_m", "rod_attitude_error_tail_max_deg", "estimated_m")
    for key in (*keys, "estimated_M"):
        assert res[key] == pytest.approx(shipped[key], rel=1e-6), key
    assert abs(res["estimated_m"] - 0.3) < 0.02 * 0.3
    assert abs(res["estimated_M"] - 1.4) < 0.02 * 1.4
    if problem == "slung":  # the offset k = jxy/(l m): 0.007 / (0.9 * 0.3) for the plant
        assert res["estimated_k"] == pytest.approx(shipped["estimated_k"], rel=1e-6)
        assert abs(res["estimated_k"] / (0.007 / 0.27) - 1.0) < 3e-4  # measured 1.1e-4
    target = {"manipulator": (2e-3, 0.2), "slung": (3.5e-3, None)}[problem]
    assert res["position_error_tail_max_m"] <= target[0]
    if target[1] is not None:
        assert res["rod_attitude_error_tail_max_deg"] <= target[1]


def test_the_diagram_carries_the_controller_state_like_the_fused_engine():
    """Problem 1, both parts, 6 s of the paper's mismatch: the Controller block's
    continuous state and its params port (the estimate) feeding StateTransform and
    InputTransform give the fused engine's run."""
    sc = load_scenario(DIAGRAMS / "paper_manipulator_robust.yaml").resolved
    runs = [simulate({**sc, "duration": 6.0}, engine=e) for e in ("diagram", "fused")]
    d, f = (r.logs for r in runs)
    assert np.abs(d["xi"] - f["xi"]).max() < 1e-6
    assert np.abs(d["estimated_m"] - f["estimated_m"]).max() < 1e-8
    assert np.abs(d["x"] - f["x"]).max() < 1e-6


@pytest.mark.slow
def test_slung_robust_engines():
    """Problem 2, both parts, 2 s of the paper's mismatch: Diagram and fused engine."""
    sc = load_scenario(DIAGRAMS / "paper_slung_robust.yaml").resolved
    runs = [simulate({**sc, "duration": 2.0}, engine=e) for e in ("diagram", "fused")]
    d, f = (r.logs for r in runs)
    assert np.abs(d["xi"] - f["xi"]).max() < 1e-6
    assert np.abs(d["x"] - f["x"]).max() < 1e-6


def test_linearize_of_the_augmented_loop_matches_finite_differences():
    """Drake's Linearize of the robust Diagram (plant and controller states) at the
    nominal hover equilibrium, through every block's AutoDiffXd conversion, against
    central differences of the Diagram's own derivatives; the augmented (+,+) hover
    is stable up to the neutral directions. The controller's state at the hover is
    written out by hand (Linearize refuses a point that is not an equilibrium, to
    1e-8): the observers at 0 (no disturbance, v = 0), the estimates at the truth,
    the filters where the statics hold them, zeta_p = zeta_P = -(g/lambda) e3,
    zeta_F = (m + M) g e3 (the thrust carries the weight), zeta = -(g/lambda) S(r) e3,
    zeta_w = 0 and zeta_tau = -l m g S(r) e3 (the joint torque holds the rod's
    weight)."""
    sc = load_scenario(
        {
            "problem": "manipulator",
            "duration": 1.0,
            "reference": {"type": "hover", "position": [1, 0, 1], "axis": [0.3, 0, 1]},
            "initial_state": {"type": "equilibrium"},
            "robust": BOTH,
        }
    )
    assert sc.robust == RobustSpec(True, True)
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    ctx = loop.diagram.CreateDefaultContext()
    s0 = ctx.get_continuous_state_vector().CopyToVector()
    n_xi = state_size("manipulator", sc.robust)
    assert list(s0[20:]) == sc.xi0().tolist()  # the controller's state follows the plant's
    c, lam = sc.plant_params, 2.0  # estimation.filter, the schema's default
    r = np.array([0.3, 0.0, 1.0]) / np.hypot(0.3, 1.0)
    tilt = np.cross(r, [0.0, 0.0, 1.0])  # S(r) e3
    statics = {
        "zeta_p": [0, 0, -c.g / lam], "zeta_P": [0, 0, -c.g / lam],
        "zeta_F": [0, 0, (c.m + c.M) * c.g], "zeta": -c.g / lam * tilt,
        "zeta_tau": -c.l * c.m * c.g * tilt,
    }  # fmt: skip
    for name, (a, b) in state_layout("manipulator", sc.robust).items():
        if name in statics:
            s0[20 + a : 20 + b] = statics[name]
    ctx.SetContinuousState(s0)
    lin = Linearize(loop.diagram, ctx, equilibrium_check_tolerance=1e-8)
    A = lin.A()
    assert A.shape == (20 + n_xi, 20 + n_xi)
    fd = np.zeros_like(A)
    h = 1e-6
    for j in range(len(s0)):
        for sign in (1, -1):
            ds = np.zeros(len(s0))
            ds[j] = sign * h
            ctx.SetContinuousState(s0 + ds)
            fd[:, j] += sign * loop.diagram.EvalTimeDerivatives(ctx).CopyToVector() / (2 * h)
    assert np.abs(A - fd).max() < 1e-6 * max(1.0, np.abs(A).max())
    ev = np.linalg.eigvals(A)
    assert ev.real.max() < 1e-6  # the neutral directions (norms, spin, yaw) sit at 0
