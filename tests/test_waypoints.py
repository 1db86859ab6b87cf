"""Waypoint references (``rodlift_drake.waypoints``, ``reference: {type: waypoints}``):
the minimum-snap curves through the points, their smoothness, their optimality,
runs of both problems on the diagram engine, campaigns into the points, bad input."""

from __future__ import annotations

import json
import math
from math import comb

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from numpy.polynomial import polynomial as npoly

from rodlift_drake.campaign.spec import load_campaign
from rodlift_drake.errors import ScenarioError, TrajectoryError
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.waypoints import MinimumSnapSpline, WaypointReference, waypoint_reference

MANIPULATOR_POINTS = [
    {"t": 0.0, "p": [0.0, 0.0, 0.5], "r": [0.0, 0.0, 1.0]},
    {"t": 3.0, "p": [1.5, 1.0, 1.0], "r": [0.5, 0.0, 0.866]},
    {"t": 5.0, "p": [2.0, 0.0, 0.8]},  # r left out: only p is constrained here
    {"t": 8.0, "p": [3.0, -0.5, 0.5], "r": [0.0, 0.3, 1.0]},
]
SLUNG_POINTS = [{k: v for k, v in pt.items() if k != "r"} for pt in MANIPULATOR_POINTS]


def _scenario(problem: str, points, duration: float = 10.0, **keys):
    ref = {"type": "waypoints", "points": points, **keys.pop("reference", {})}
    return load_scenario({"problem": problem, "duration": duration, "reference": ref, **keys})


def _smoothstep(n: int, x: np.ndarray) -> np.ndarray:
    """The rest-to-rest polynomial 0 -> 1 on [0, 1] with derivatives 1..n zero at both
    ends (degree 2n + 1), in closed form."""
    return x ** (n + 1) * sum(
        comb(n + k, k) * comb(2 * n + 1, n - k) * (-x) ** k for k in range(n + 1)
    )


# --- interpolation and smoothness -------------------------------------------------


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_the_curves_pass_through_the_points(problem):
    """Independent route: the given numbers themselves (p, and r normalised by hand)."""
    points = MANIPULATOR_POINTS if problem == "manipulator" else SLUNG_POINTS
    ref = _scenario(problem, points).reference
    assert isinstance(ref, WaypointReference)
    worst_p = worst_r = 0.0
    for pt in points:
        # the curve of the interval that ends at t and the one that starts there
        for t in (pt["t"], math.nextafter(pt["t"], -math.inf)):
            p, r = ref.jets(t, 0)
            worst_p = max(worst_p, np.abs(p[0] - pt["p"]).max())
            if "r" in pt:
                given = np.asarray(pt["r"]) / np.linalg.norm(pt["r"])
                worst_r = max(worst_r, np.abs(r[0] - given).max())
    print(f"\n[{problem}] max |p*(t_i) - p_i| = {worst_p:.3g}, |r*(t_i) - r_i| = {worst_r:.3g}")
    assert worst_p < 2e-15  # measured 6.0e-16 (manipulator), 6.3e-16 (slung)
    assert worst_r < 5e-16  # measured 1.1e-16


def _segment_limits(pp, j: int, k: int, side: str) -> np.ndarray:
    """The k-th derivative of Drake's polynomial of segment j at its end (``left``
    limit at the next knot) or its start (``right`` limit at its own knot)."""
    h = pp.get_segment_times()[j + 1] - pp.get_segment_times()[j]
    at = h if side == "left" else 0.0
    return np.array(
        [pp.getPolynomial(j, d, 0).Derivative(k).EvaluateUnivariate(at) if k else
         pp.getPolynomial(j, d, 0).EvaluateUnivariate(at) for d in range(3)]
    )  # fmt: skip


@pytest.mark.parametrize(("problem", "order"), [("manipulator", 4), ("slung", 6)])
def test_derivatives_are_continuous_at_the_points_to_the_needed_order(problem, order):
    """Independent route: Drake's own polynomials of the two segments that meet at a
    point (``PiecewisePolynomial.getPolynomial``, differentiated by Drake), their
    one-sided limits compared; at the rest ends the hold's derivatives are zero. The
    next derivative does jump (the curve is C^K, not more), and the jets match central
    finite differences inside the segments."""
    points = MANIPULATOR_POINTS if problem == "manipulator" else SLUNG_POINTS
    ref = _scenario(problem, points).reference
    curves = [ref.position] + ([ref.axis] if ref.axis is not None else [])
    worst, next_jump, worst_end = 0.0, np.inf, 0.0
    for curve in curves:
        pp = curve.to_piecewise_polynomial()
        for j in range(pp.get_number_of_segments() - 1):
            for k in range(order + 2):
                left, right = (
                    _segment_limits(pp, j, k, "left"),
                    _segment_limits(pp, j + 1, k, "right"),
                )
                jump = np.abs(left - right).max() / max(1.0, np.abs(left).max())
                if k <= order:
                    worst = max(worst, jump)
                else:
                    next_jump = min(next_jump, jump)
        last = pp.get_number_of_segments() - 1
        for k in range(1, order + 1):  # the holds: every derivative up to K is zero
            worst_end = max(worst_end, np.abs(_segment_limits(pp, 0, k, "right")).max())
            worst_end = max(worst_end, np.abs(_segment_limits(pp, last, k, "left")).max())
    print(
        f"\n[{problem}] C^{order}: max relative jump {worst:.3g}, at the ends "
        f"{worst_end:.3g}; the next derivative jumps by {next_jump:.3g} at least"
    )
    # Drake evaluates monomials in t - t_j: degree 13 loses more to round-off than 9
    # (measured 5.2e-12 and 2.8e-9 relative inside; 1.3e-12 and 9.3e-9 absolute at the
    # ends, where the sixth derivatives reach ~1e3)
    assert worst < {4: 2e-11, 6: 1e-8}[order]
    assert worst_end < {4: 5e-12, 6: 3e-8}[order]
    assert next_jump > 0.1  # measured 1.25 (manipulator), 1.61 (slung)
    # the jets are each other's derivatives (central differences, inside segments)
    h, fd_worst = 1e-4, 0.0
    for t in (1.1, 4.2, 6.7):
        lo, mid, hi = (ref.jet_vector(problem, t + s) for s in (-h, 0.0, h))
        n = order + 1
        for b in range(0, mid.size, 3 * n):  # each flat output's block
            for k in range(order):
                i = slice(b + 3 * k, b + 3 * k + 3)
                nxt = slice(b + 3 * (k + 1), b + 3 * (k + 2))
                fd = (hi[i] - lo[i]) / (2 * h)
                fd_worst = max(
                    fd_worst, np.abs(fd - mid[nxt]).max() / max(1.0, np.abs(mid[nxt]).max())
                )
    print(f"[{problem}] jets vs central differences: max relative error {fd_worst:.3g}")
    assert fd_worst < 5e-7  # measured 1.2e-8 (manipulator), 1.3e-7 (slung), h = 1e-4


# --- the minimum-snap property ----------------------------------------------------


@pytest.mark.parametrize("order", [3, 6])
def test_two_points_at_rest_give_the_classical_rest_to_rest_polynomial(order):
    """Independent route: the closed form x^(n+1) sum_k C(n+k, k) C(2n+1, n-k) (-x)^k,
    the degree-(2n+1) polynomial with n derivatives zero at both ends (degree 7 for
    C^3 ends, degree 13 for C^6 ends, problem 2's)."""
    a, b = np.array([0.3, -1.0, 2.0]), np.array([1.3, 2.0, 1.5])
    curve = MinimumSnapSpline([1.0, 3.5], [a, b], order)
    t = np.linspace(1.0, 3.5, 101)
    exact = a + (b - a) * _smoothstep(order, (t - 1.0) / 2.5)[:, None]
    err = np.abs(curve.jets(t, 0)[:, 0] - exact).max()
    print(f"\n[rest to rest, C^{order}] max |curve - closed form| = {err:.3g}")
    assert err < {3: 1e-13, 6: 3e-11}[order]  # measured 2.6e-14 (C^3), 9.9e-12 (C^6)


def test_with_c3_imposed_the_minimum_is_c6_at_interior_points():
    """Independent route: the calculus of variations. The curve through the points
    that minimises int |x''''|^2 (derivatives 1..3 zero at the ends) has x^(8) = 0 on
    each interval and continuous x'''', x^(5), x^(6) at every interior point (the
    natural conditions). That curve lies in the degree-7, C^3 class the spline of
    order 3 searches, so the spline must be it: C^6, although only C^3 is imposed."""
    times = [0.0, 1.0, 2.5, 3.0, 5.0]
    values = [[0.0], [1.0], [-0.5], [0.2], [1.0]]
    pp = MinimumSnapSpline(times, values, 3).to_piecewise_polynomial()
    worst = 0.0
    for j in range(len(times) - 2):
        for k in (4, 5, 6):
            h = times[j + 1] - times[j]
            left = pp.getPolynomial(j, 0, 0).Derivative(k).EvaluateUnivariate(h)
            right = pp.getPolynomial(j + 1, 0, 0).Derivative(k).EvaluateUnivariate(0.0)
            worst = max(worst, abs(left - right) / max(1.0, abs(left)))
    print(f"\n[natural conditions] max relative jump of x'''', x^(5), x^(6) = {worst:.3g}")
    assert worst < 2e-11  # measured 3.2e-12


def _independent_problem(times, values, order, ends="rest"):
    """The spline class written independently of ``MinimumSnapSpline``: per interval j
    the coefficients of tau^0..tau^D (tau = (t - t_j)/h_j), the constraints
    (interpolation, C^K at interior points, rest ends) evaluated with numpy's
    polynomial derivatives, and the snap by Gauss-Legendre quadrature (exact for these
    degrees): the snap is |phi c|^2, phi the weighted fourth derivatives at the nodes
    (evaluated, then squared: the quadratic form c^T phi^T phi c itself would lose
    ~1e-4 to cancellation at degree 13, whose coefficients reach 1e4)."""
    degree, n_seg = 2 * order + 1, len(times) - 1
    h = np.diff(times)
    n = degree + 1

    def row(j: int, k: int, tau: float) -> np.ndarray:
        out = np.zeros(n_seg * n)
        for m in range(n):
            unit = np.zeros(n)
            unit[m] = 1.0
            out[j * n + m] = npoly.polyval(tau, npoly.polyder(unit, k)) / h[j] ** k
        return out

    rows, rhs = [], []
    for j in range(n_seg):
        rows += [row(j, 0, 0.0), row(j, 0, 1.0)]
        rhs += [values[j], values[j + 1]]
    for j in range(1, n_seg):
        for k in range(1, order + 1):
            rows.append(row(j - 1, k, 1.0) - row(j, k, 0.0))
            rhs.append(0.0)
    if ends == "rest":
        for k in range(1, order + 1):
            rows += [row(0, k, 0.0), row(n_seg - 1, k, 1.0)]
            rhs += [0.0, 0.0]
    nodes, weights = np.polynomial.legendre.leggauss(degree)
    nodes, weights = 0.5 * (nodes + 1.0), 0.5 * weights  # on [0, 1]
    phi = np.vstack(
        [np.sqrt(h[j] * weights)[:, None] * np.array([row(j, 4, tau) for tau in nodes])
         for j in range(n_seg)]
    )  # fmt: skip
    return np.array(rows), np.array(rhs), phi


@pytest.mark.parametrize("order", [4, 6])
def test_no_feasible_change_lowers_the_snap(order):
    """Independent route: the class of curves written anew (``_independent_problem``),
    the spline's coefficients read from Drake's ``PiecewisePolynomial``. They satisfy
    those constraints; the snap's gradient has no component along the feasible
    directions (first-order optimality); random feasible changes raise the snap; and
    scipy.optimize (Levenberg-Marquardt least squares over the feasible directions),
    started from a perturbed curve, returns to it."""
    times = [0.0, 1.5, 2.5, 4.5]
    values = [0.0, 1.0, 0.4, 2.0]
    curve = MinimumSnapSpline(times, [[v] for v in values], order)
    pp = curve.to_piecewise_polynomial()
    h = np.diff(times)
    coeffs = np.concatenate(
        [pp.getPolynomial(j, 0, 0).GetCoefficients() * h[j] ** np.arange(2 * order + 2)
         for j in range(len(h))]
    )  # fmt: skip
    a, b, phi = _independent_problem(times, values, order)
    residual = np.abs(a @ coeffs - b).max() / np.abs(a).max()
    cost = float(np.sum((phi @ coeffs) ** 2))
    agree = abs(cost / curve.snap_cost() - 1.0)
    null = scipy.linalg.null_space(a)
    grad = 2.0 * phi.T @ (phi @ coeffs)
    projected = np.linalg.norm(null.T @ grad) / np.linalg.norm(grad)
    rng = np.random.default_rng(3)
    rises = []
    for _ in range(20):
        step = null @ rng.standard_normal(null.shape[1])
        change = step * 1e-3 * np.linalg.norm(coeffs) / np.linalg.norm(step)
        rises.append(float(np.sum((phi @ (coeffs + change)) ** 2)) / cost - 1.0)
    z0 = rng.standard_normal(null.shape[1]) * 0.05 * np.linalg.norm(coeffs)

    found = scipy.optimize.least_squares(
        lambda z: phi @ (coeffs + null @ z) / math.sqrt(cost),
        z0,
        jac=lambda _z: phi @ null / math.sqrt(cost),
        method="lm",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
    )
    found_cost = 2.0 * found.cost  # least_squares' cost is half the sum of squares
    moved = np.linalg.norm(null @ found.x) / np.linalg.norm(coeffs)
    print(
        f"\n[C^{order}] constraint residual {residual:.3g}; snap vs ours {agree:.3g}; "
        f"|projected gradient|/|gradient| {projected:.3g}; smallest relative rise "
        f"{min(rises):.3g}; least squares from a perturbed curve: cost/ours - 1 = "
        f"{found_cost - 1.0:.3g}, its distance to ours {moved:.3g} (relative; from "
        f"{np.linalg.norm(null @ z0) / np.linalg.norm(coeffs):.3g})"
    )
    assert residual < 3e-13  # measured 3.5e-15 (C^4), 7.2e-14 (C^6)
    assert agree < 5e-11  # measured 4.9e-15 (C^4), 9.7e-12 (C^6)
    assert projected < 2e-12  # measured 3.2e-15 (C^4), 3.5e-13 (C^6)
    assert min(rises) > 0.0  # measured 4.1e-05 (C^4), 0.059 (C^6)
    assert found_cost >= 1.0 - 1e-10  # measured 3.3e-15 (C^4), -2.1e-12 (C^6): round-off
    assert moved < 3e-7  # measured 7.1e-12 (C^4), 5.7e-08 (C^6: monomials of degree 13)


# --- the reference in a scenario --------------------------------------------------


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_simulate_tracks_the_curve_as_the_same_drake_trajectory(problem):
    """Independent route: the same curves as Drake ``PiecewisePolynomial`` objects in a
    plain ``TrajectoryReference`` (Drake evaluates them), run by the same diagram:
    the same numbers, to the round-off of Drake's evaluation. And from the reference's
    equilibrium the plant follows it to the integrator's accuracy (the jets are exact
    derivatives of one another, or the feedforward would drift)."""
    points = MANIPULATOR_POINTS if problem == "manipulator" else SLUNG_POINTS
    points = [{**pt, "t": pt["t"] - 2.5} for pt in points]  # in full motion at t = 0
    tilted = {"type": "paper", "rod_tilt_deg": 10}
    sc = _scenario(problem, points, duration=1.0, initial_state=tilted)
    ours = simulate(sc)
    axis = None if sc.reference.axis is None else sc.reference.axis.to_piecewise_polynomial()
    drake = TrajectoryReference(sc.reference.position.to_piecewise_polynomial(), axis)
    theirs = simulate(sc.replace(reference=drake))
    diff = np.abs(ours.logs["x"] - theirs.logs["x"]).max()
    on = simulate(sc.replace(initial_state={"type": "equilibrium"}))
    err = np.abs(on.column("position_error_norm")).max()
    moved = np.linalg.norm(sc.reference.jets(1.0, 0)[0] - sc.reference.jets(0.0, 0)[0])
    print(
        f"\n[{problem}] max |x(waypoints) - x(Drake PiecewisePolynomial)| = {diff:.3g}; "
        f"from the equilibrium, max position error {err:.3g} m over {moved:.3g} m of travel"
    )
    assert ours.logs["x"].shape == theirs.logs["x"].shape
    # Drake's monomials in t - t_j lose more of the high derivatives (problem 2's six,
    # of degree 13: 2.8e-9 relative, test above) than the expansions about each
    # interval's nearer end the waypoints evaluate: measured 8.7e-14 (manipulator),
    # 1.5e-8 (slung)
    assert diff < (3e-13 if sc.reference.axis is not None else 5e-8)
    assert err < 1.5e-9  # measured 4.2e-10 (manipulator), 3.0e-10 (slung): accuracy 1e-10


def test_the_feasibility_checks_run_on_waypoint_curves():
    """Independent route: hand-made curves on either side of the conditions. A 1 m drop
    in 0.9 s between rests is the degree-9 rest-to-rest profile, whose acceleration
    peaks at 9.37 x 1 m / (0.9 s)^2 = 11.6 m/s^2 downwards (its closed form
    differentiated by hand), beyond g: |p_cm'' + g e3| (32b) passes through zero; the
    same drop in 3 s (1.0 m/s^2 at most) passes. A 4 m dash in 2 s of problem 2 is
    within the ideal vehicle's means, not within the 1.7 kg carrier's rotors."""
    drop = [{"t": 0.0, "p": [0, 0, 1.0], "r": [0, 0, 1]}, {"t": 0.9, "p": [0, 0, 0.0]}]
    with pytest.raises(TrajectoryError, match=r"infeasible reference: \(32b\) .* at t = 0\.\d+ s"):
        _scenario("manipulator", drop, duration=2.0).check_feasibility()
    slow = [drop[0], {"t": 3.0, "p": [0, 0, 0.0]}]
    _scenario("manipulator", slow, duration=4.0).check_feasibility()
    dash = [{"t": 0.0, "p": [0, 0, 0.0]}, {"t": 2.0, "p": [4.0, 0, 0.0]}]
    _scenario("slung", dash, duration=2.5).check_feasibility()
    carrier = _scenario("slung", dash, duration=2.5, vehicle={"preset": "carrier_1_7kg"})
    with pytest.raises(TrajectoryError, match=r"for the vehicle: the least loaded rotor must"):
        carrier.check_feasibility()


def test_free_ends_exist_between_the_first_and_last_time_only():
    """Independent route: the curve's own end derivative (free ends leave velocity
    there) and the reference check's cover test for a longer run."""
    pts = [{"t": float(t), "p": [t, 0.5 * t * t, 0.0]} for t in (0.0, 1.0, 2.0, 3.0)]
    sc = _scenario("slung", pts, duration=3.0, reference={"ends": "free"})
    v_end = sc.reference.jets(3.0, 1)[0][1]
    assert np.abs(v_end).max() > 0.5  # measured 1.0, 3.0: the data's own slopes
    sc.check_feasibility()
    with pytest.raises(TrajectoryError, match=r"does not cover the run \[0, 4\] s"):
        sc.replace(duration=4.0).check_feasibility()
    with pytest.raises(ScenarioError, match=r"reference.points: .*free.*4 points"):
        _scenario("slung", pts[:3], reference={"ends": "free"})


def test_the_resolved_scenario_gives_the_same_reference():
    """Independent route: ``load_scenario(s.resolved)`` (r omitted at a point stays
    omitted) evaluated at a few times against the original."""
    sc = _scenario("manipulator", MANIPULATOR_POINTS)
    again = load_scenario(sc.resolved)
    times = np.array([-1.0, 0.7, 3.0, 5.5, 9.0])
    np.testing.assert_array_equal(
        sc.reference.jet_matrix("manipulator", times),
        again.reference.jet_matrix("manipulator", times),
    )
    assert sc.resolved["reference"]["points"][2]["r"] is None
    # the vectorised jets agree with the one-time route and hold still outside
    one = np.column_stack([sc.reference.jet_vector("manipulator", float(t)) for t in times])
    assert np.abs(one - sc.reference.jet_matrix("manipulator", times)).max() < 1e-15  # 0 measured
    p_before, _ = sc.reference.jets(-1.0, 4)
    np.testing.assert_array_equal(p_before[0], MANIPULATOR_POINTS[0]["p"])
    np.testing.assert_array_equal(p_before[1:], 0.0)


def test_campaign_paths_reach_into_the_points():
    """Independent route: the case's resolved scenario read back by hand."""
    base = {
        "problem": "manipulator",
        "duration": 10.0,
        "reference": {"type": "waypoints", "points": MANIPULATOR_POINTS},
    }
    camp = load_campaign(
        {
            "base": base,
            "engine": "diagram",
            "set": {"reference.points.0.p.2": 0.6},
            "vary": {
                "reference.points.1.p.0": {"grid": [1.0, 2.0]},
                "reference.points.3.t": {"choice": [7.0, 9.0]},
            },
            "cases": 2,
        }
    )
    cases = camp.cases()
    assert len(cases) == 4
    for case in cases:
        pts = case.scenario["reference"]["points"]
        assert pts[1]["p"] == [case.values["reference.points.1.p.0"], 1.0, 1.0]
        assert pts[3]["t"] == case.values["reference.points.3.t"]
        assert pts[0]["p"] == [0.0, 0.0, 0.6]
    assert {c.values["reference.points.1.p.0"] for c in cases} == {1.0, 2.0}
    assert base["reference"]["points"][1]["p"] == [1.5, 1.0, 1.0]  # the base is not changed
    bad = {
        "reference.points.7.p.0": r"vary.reference.points.7.p.0: the base scenario has no such",
        "reference.points.1.q": r"vary.reference.points.1.q: a path into reference.points has",
        "reference.points.1.p.3": r"vary.reference.points.1.p.3: .* has no component 3",
        "reference.points.2.r.0": r"vary.reference.points.2.r.0: the base scenario has no such",
    }
    for path, message in bad.items():
        with pytest.raises(ScenarioError, match=message):
            load_campaign({"base": base, "engine": "diagram", "vary": {path: {"grid": [1.0]}}})
    paper = {"problem": "manipulator", "duration": 1.0}
    with pytest.raises(
        ScenarioError, match=r"vary.reference.points.1.p.0: a key of reference type"
    ):
        load_campaign(
            {
                "base": paper,
                "engine": "diagram",
                "vary": {"reference.points.1.p.0": {"grid": [1.0]}},
            }
        )


# --- bad input ----------------------------------------------------------------------


def _drop_r(points):
    return [{k: v for k, v in pt.items() if k != "r"} for pt in points]


def _with(i: int, **keys):
    """The points with point i changed (``None`` for a key removes it)."""

    def change(points):
        out = [dict(pt) for pt in points]
        out[i] = {k: v for k, v in {**out[i], **keys}.items() if v is not None}
        return out

    return change


NAN, INF = math.nan, math.inf
BAD_POINTS = [
    ("manipulator", lambda p: p[:1], r"reference.points: at least 2 points are needed, got 1"),
    ("slung", lambda p: [], r"reference.points: at least 2 points are needed, got 0"),
    ("manipulator", _with(1, t=0.0), r"points.1.t: the times must be strictly increasing"),
    ("manipulator", _with(2, t=2.0), r"points.2.t: .* increasing, got 2.0 after 3.0"),
    ("manipulator", _with(1, p=[1.0, 2.0]), r"reference.points.1.p: expected 3 numbers, got 2"),
    ("manipulator", _with(0, r=[0, 0, 1, 0]), r"reference.points.0.r: expected 3 numbers, got 4"),
    ("manipulator", _with(0, r=[0, 0, 0]), r"reference.points.0.r: must be a non-zero vector"),
    ("slung", _with(1, r=[0, 0, 1]), r"reference.points.1.r: problem 'slung' has no axis"),
    (
        "manipulator",
        _with(1, p=[1, NAN, 0]),
        r"reference.points.1.p\[1\]: must be a number, got NaN",
    ),
    ("manipulator", _with(1, t=INF), r"reference.points.1.t: must be finite, got inf"),
    ("manipulator", _with(0, r=[0, INF, 1]), r"reference.points.0.r\[1\]: must be finite"),
    ("manipulator", _drop_r, r"reference.points: problem 'manipulator' needs the rod axis r at 1"),
    (
        "manipulator",
        lambda p: [p[0], {"t": 4.0, "p": [0, 0, 0], "r": [0, 0, -1]}],
        r"reference.points: the axis curve through r passes within .* of zero at t = 2 s "
        r"\(between points 0 and 1",
    ),
    ("manipulator", _with(1, q=1), r"reference.points.1: unknown key\(s\) \['q'\]"),
    ("manipulator", _with(1, t=None), r"reference.points.1.t: missing \(required\)"),
    ("manipulator", lambda p: [p[0], 3.0], r"reference.points.1: expected a mapping"),
    ("manipulator", lambda p: "points", r"reference.points: expected a list of mappings"),
]


@pytest.mark.parametrize(("problem", "change", "message"), BAD_POINTS)
def test_bad_points_are_refused_naming_the_key(problem, change, message):
    """Independent route: each message names the key at fault, as written by hand."""
    points = MANIPULATOR_POINTS if problem == "manipulator" else SLUNG_POINTS
    with pytest.raises(ScenarioError, match=message):
        _scenario(problem, change([dict(pt) for pt in points]))


def test_the_python_api_checks_its_points_too():
    """Independent route: the messages of the schema's own checks, met again without it
    (``waypoint_reference`` called directly)."""
    good = waypoint_reference("slung", SLUNG_POINTS)
    assert good.describe() == {"type": "waypoints", "points": 4, "ends": "rest", "order": 6}
    with pytest.raises(ScenarioError, match=r"reference.points.1.p: must be finite numbers"):
        waypoint_reference("slung", [SLUNG_POINTS[0], {"t": 1.0, "p": [0, np.inf, 0]}])
    with pytest.raises(ScenarioError, match=r"reference.points.1.t: must be a finite number"):
        waypoint_reference("slung", [SLUNG_POINTS[0], {"t": "1", "p": [0, 0, 0]}])
    with pytest.raises(ScenarioError, match=r"reference.ends: must be one of"):
        waypoint_reference("slung", SLUNG_POINTS, ends="loose")


@pytest.mark.parametrize("name", ["waypoints_manipulator", "waypoints_slung"])
def test_the_shipped_examples_check(name):
    """Independent route: ``Scenario.check_feasibility`` (the paper's conditions and the
    vehicle's demand) on the shipped file, and its points read back."""
    sc = load_scenario(f"diagrams/{name}.yaml")
    assert isinstance(sc.reference, WaypointReference)
    # the points are the breaks the smoothness check examines (the rest ends' joins too)
    times = [pt["t"] for pt in sc.resolved["reference"]["points"]]
    assert sc.reference.break_times() == times
    sc.check_feasibility()
    for pt in sc.resolved["reference"]["points"]:
        np.testing.assert_allclose(sc.reference.jets(pt["t"], 0)[0][0], pt["p"], rtol=0, atol=1e-15)


def test_rodlift_check_takes_the_example_and_names_a_bad_point(tmp_path, capsys):
    """Independent route: the command's exit codes (0 valid, 2 invalid) and its one
    line naming the key, for the shipped file and for it with a point's time moved
    before the previous one's."""
    from rodlift_drake.cli import main as cli_main
    from rodlift_drake.schema import load_yaml

    example = "diagrams/waypoints_manipulator.yaml"
    assert cli_main(["check", example]) == 0
    assert "its reference is smooth and feasible" in capsys.readouterr().out
    data = load_yaml(example)
    data["reference"]["points"][2]["t"] = 3.5
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(data))
    assert cli_main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "reference.points.2.t: the times must be strictly increasing" in err[0]
