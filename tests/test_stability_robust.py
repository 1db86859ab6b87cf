"""Stability of the closed loop with the robust controller's state (``rodlift stability``
on the augmented loop s = (z, xi)), checked by independent routes: the equilibrium's
observer state and estimates against the statics of a hover written out here (the
thrust carries the true weight (m + M) g, the joint torque holds the rod's weight),
the Diagram's reduced linearization against the CasADi composition of the plant
pushed through f_p with the controller's state (``y_tangent_check``), the augmented
spectrum against the paper controller's (the same hover without robust parts), and
the claim of Theorems 14, 16, 21 (only (+,+) stable) on the augmented loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rodlift_drake.analysis.stability import StabilityOptions, stability
from rodlift_drake.model.robust import RobustSpec, state_size

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
NO_FLOQUET = StabilityOptions(floquet=False)
BOTH = {"integral": True, "estimation": True}
SLOW = pytest.mark.slow
# the schema's defaults
BANDWIDTH, GAMMA_SPLIT, RATE_CAP, SIGMA = 3.0, 200.0, 20.0, 0.001


def hover_scenario(problem: str, robust: dict | None, nominal: bool = False) -> dict:
    name = f"hover_{problem}_nominal" if nominal else f"hover_{problem}"
    data = yaml.safe_load((DIAGRAMS / f"{name}.yaml").read_text())
    if robust:
        data["robust"] = robust
    return data


def hover_observer(summary: dict) -> float:
    """z_p,3 of the force balance at hover with the observer alone: the controller's
    thrust acceleration U (its mass m_c + M) carries (m + M) g, so U = g (m + M)/(m_c + M);
    the observer holds d_hat = g - U (the modelled rate U n - g e3 against the true 0)
    and z_p = v - d_hat / L with v = 0."""
    m, big_m, g = (summary["plant_params"][k] for k in ("m", "M", "g"))
    m_c = summary["controller_params"]["m"]
    return -(g - g * (m + big_m) / (m_c + big_m)) / BANDWIDTH


def hover_rod_mass(summary: dict, axis: list[float]) -> float:
    """Problem 1's estimated rod mass at hover: the joint torque holds the rod's weight,
    Pi(r) tau = -l m S(r) g e3, so the rod equation's residual is e_r = l (m_hat - m) Y_S,
    Y_S = g S(r) e3; the gradient -g_m n (m_hat - m) / (1 + g_m n / c), n = l^2 |Y_S|^2,
    balances the pull sigma (m_hat / m_c - 1) m_c to the prior: solved for m_hat."""
    m, l, g = (summary["plant_params"][k] for k in ("m", "l", "g"))
    m_c = summary["controller_params"]["m"]
    r = np.asarray(axis) / np.linalg.norm(axis)
    n = l**2 * g**2 * (1.0 - r[2] ** 2)
    gain = GAMMA_SPLIT * n / (1.0 + GAMMA_SPLIT * n / RATE_CAP)
    # gain (m - m_hat) = sigma (m_hat - m_c): linear in m_hat
    return (gain * m + SIGMA * m_c) / (gain + SIGMA)


@pytest.mark.parametrize(
    "problem,robust",
    [
        ("manipulator", BOTH),
        pytest.param("manipulator", {"integral": True}, marks=SLOW),
        pytest.param("slung", BOTH, marks=SLOW),
        pytest.param("slung", {"integral": True}, marks=SLOW),
    ],
    ids=["manipulator-ie", "manipulator-i", "slung-ie", "slung-i"],
)
def test_augmented_equilibria_under_mismatch(problem, robust):
    """The equilibria of the augmented loop carry the observer state or the estimates
    that cancel the model error (routes: the hover statics above; with estimation the
    total mass m_hat + M_hat is the plant's, which the controller never sees, and in
    problem 1 m_hat is the rod mass the joint torque holds, up to the pull's bias;
    problem 2's split rests at its prior: nothing excites it at hover), (+,+) alone is
    stable (route: the paper's Theorems), and the Diagram's reduced A is the CasADi
    loop's (y, xi)' on T_y Y x R^k (route: symbolic composition, not the Diagram;
    measured at most 2.8e-13). The two are compared as matrices: the filters' pole
    -lambda is many-fold and defective (Jordan chains through the estimator), so its
    eigenvalues move by the square root of a rounding (measured up to 1.4e-7)."""
    report = stability(hover_scenario(problem, robust), options=NO_FLOQUET)
    summary = report.summary
    spec = RobustSpec(robust.get("integral", False), robust.get("estimation", False))
    n_xi = state_size(problem, spec)
    joint = problem == "manipulator"
    # z_p and z_r (both problems), the estimates and their filters
    assert n_xi == 6 * spec.integral + (20 if joint else 18) * spec.estimation
    assert summary["reduction"]["quotient_dimension"] == 14 + n_xi
    assert summary["paper_claim"]["hover_confirmed"]
    axis = hover_scenario(problem, None)["reference"].get("axis", [0.0, 0.0, 1.0])
    eps = np.finfo(float).eps
    for entry in summary["equilibria"]:
        state = entry["controller_state"]
        assert len(state) == n_xi and entry["quotient_map_rank"] == 14 + n_xi
        assert len(entry["poles"]) == 14 + n_xi
        # Newton stops at |P s'| < 1e-11 (newton_equilibrium's tol); measured <= 1e-13
        assert entry["residual"] < 1e-11
        # Newton's last residual moves the state by ~|J^-1| residual, |J^-1| ~ 1 / the
        # slowest pole (sigma = 1e-3 for the unexcited estimates), plus 8 eps of the value
        bound = entry["residual"] / SIGMA + 8 * eps

        assert abs(state["z_p_x"]) + abs(state["z_p_y"]) < 2 * bound
        if spec.estimation:
            total = sum(summary["plant_params"][k] for k in ("m", "M"))
            assert abs(entry["estimated_m"] + entry["estimated_M"] - total) < bound * total
            if joint:
                expected = hover_rod_mass(summary, axis)
                assert abs(entry["estimated_m"] - expected) < bound
            else:
                assert abs(entry["estimated_m"] - summary["controller_params"]["m"]) < bound
            assert abs(state["z_p_z"]) < bound
        else:
            assert abs(state["z_p_z"] - hover_observer(summary)) < bound
        check = entry["y_tangent_check"]
        # two routes to the same matrix, ~1e2 eps of |A| at a point Newton left at a
        # residual up to 1.2e-12 (measured at most 2.8e-13); the tangency and the
        # invariance of that point (measured 1.7e-14 and 1.8e-14 at (+,+) with
        # estimation, below 7e-15 elsewhere); P E = 0 to sqrt(n) 2 eps (measured 2e-16)
        assert check["matrix_difference"] < 1e-12 and check["tangency_error"] < 5e-14
        assert entry["invariance_error"] < 5e-14 and entry["kernel_error"] < 1e-14
    plus = summary["equilibria"][0]
    assert plus["branch"] == "++" and plus["stable"]


@pytest.mark.parametrize("problem", ["manipulator", pytest.param("slung", marks=SLOW)])
def test_the_augmented_loop_keeps_the_paper_controllers_poles(problem):
    """At the nominal hover the augmented (+,+) spectrum is the paper controller's (the
    same hover without robust parts, an independent linearization) plus the robust
    states' own poles: the observers' -L, -L_r, the filters' -lambda, the estimates'
    and, in problem 2, -sigma twice for what a hover does not excite (the mass split
    and the offset k; problem 1's tilted rod excites its mass through the joint
    torque). Apart from those, the slowest pole is the paper's, -0.866 (the old
    integrals' was -0.434). Measured: the paper's poles found to 2e-8 (the defective
    pairs)."""
    paper = stability(hover_scenario(problem, None, nominal=True), options=NO_FLOQUET)
    robust = stability(hover_scenario(problem, BOTH, nominal=True), options=NO_FLOQUET)
    ours = [complex(*p) for p in robust.summary["equilibria"][0]["poles"]]
    theirs = [complex(*p) for p in paper.summary["equilibria"][0]["poles"]]
    left = list(ours)
    for pole in theirs:
        k = int(np.argmin([abs(pole - q) for q in left]))
        assert abs(pole - left[k]) < 1e-6, pole
        left.pop(k)
    extra = sorted(left, key=lambda q: -q.real)
    unexcited = 0 if problem == "manipulator" else 2
    assert all(abs(q + SIGMA) < 1e-9 for q in extra[:unexcited])
    slowest_paper = max(q.real for q in theirs)
    assert abs(slowest_paper + np.sqrt(3) / 2) < 1e-6  # -kv/2 of the paper's gains
    assert max(q.real for q in extra[unexcited:]) < slowest_paper


@pytest.mark.slow
def test_problem_2s_unexcited_poles_are_the_pulls_of_its_estimates():
    """The two slow poles of problem 2's hover are the estimates' own memory, not the
    tracking loop's: at a hover the regressors of the mass split and of the offset k
    vanish, so their linearised rows are -sigma and -sigma_k alone (route: the
    estimator's law read at a zero regressor), whatever the loop. With distinct pulls
    the spectrum has exactly -sigma and -sigma_k; with none, two zeros (a continuum of
    equilibria: every k_hat holds a hover the controller cannot tell from the right
    one); the rest is the paper's. Measured: the pulls' poles exact (0.0 difference),
    the paper's slowest real part to 1.3e-14 (a defective pair: allowed 1e-7)."""
    for sigma, sigma_k in ((0.05, 0.2), (0.0, 0.0)):
        estimation = {"sigma": sigma, "offset_sigma": sigma_k}
        data = hover_scenario("slung", {"integral": True, "estimation": estimation}, True)
        report = stability(data, options=NO_FLOQUET)
        poles = sorted(
            (complex(*p) for p in report.summary["equilibria"][0]["poles"]),
            key=lambda q: -q.real,
        )
        assert sorted(q.real for q in poles[:2]) == pytest.approx(
            sorted([-sigma, -sigma_k]), abs=1e-12
        )
        assert all(abs(q.imag) < 1e-12 for q in poles[:2])
        assert max(q.real for q in poles[2:]) == pytest.approx(-np.sqrt(3) / 2, abs=1e-7)


@pytest.mark.slow
def test_floquet_is_skipped_with_a_reason_for_the_robust_loop(tmp_path):
    """A periodic reference with the robust controller: the hover equilibria are
    analysed, the orbits are not, and the output says so (route: the files written)."""
    data = yaml.safe_load((DIAGRAMS / "paper_manipulator_robust.yaml").read_text())
    report = stability(data, out_dir=tmp_path / "stab")
    assert report.summary["periodic"] is None
    assert "not analysed" in report.summary["floquet_skipped"]
    assert "Floquet skipped" in report.table()
    written = np.load(tmp_path / "stab" / "models" / "equilibrium_pp.npz")
    labels = list(written["controller_state_labels"])
    assert labels[:8] == ["z_p_x", "z_p_y", "z_p_z", "z_r_x", "z_r_y", "z_r_z", "mu_m", "mu_M"]
    assert len(labels) == 26 and written["A"].shape == (14 + 26, 14 + 26)
