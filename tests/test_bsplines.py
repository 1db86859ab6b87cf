"""B-spline references (``rodlift_drake.bsplines``): ``type: bspline`` in Drake's
terms and ``type: samples`` fitted to a CSV, through the schema, ``check``,
``simulate`` and campaigns."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from pydrake.math import BsplineBasis
from pydrake.trajectories import BsplineTrajectory

from rodlift_drake.campaign.spec import load_campaign
from rodlift_drake.errors import ScenarioError
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate, write_outputs

# clamped uniform knots of order 8 over [0, 10] with 10 control points, by hand:
# 8 at each end and 10 - 8 = 2 interior ones at the thirds of the span
KNOTS_8_10 = [0.0] * 8 + [10 / 3, 20 / 3] + [10.0] * 8
SLUNG_POINTS = [[0, 0, 1]] * 4 + [[1, 0, 1.2], [2, 1, 1]] + [[2, 1, 1]] * 4
AXES = [[0, 0, 1]] * 4 + [[0.3, 0, 1], [0, 0.3, 1]] + [[0, 0, 1]] * 4


def _bspline(problem: str, **ref) -> dict:
    points = [
        {"p": p, **({"r": r} if problem == "manipulator" else {})}
        for p, r in zip(SLUNG_POINTS, AXES, strict=True)
    ]
    reference = {"type": "bspline", "order": 8, "span": [0.0, 10.0], "control_points": points}
    reference.update(ref)
    return {
        "problem": problem,
        "duration": 8.0,
        "reference": reference,
        "initial_state": {"type": "equilibrium"},
    }


def test_span_gives_drakes_clamped_uniform_knots_and_its_curve():
    """Independent route: the knot vector by hand (clamped uniform: order-fold ends,
    equal interior spacing) and Drake's BsplineTrajectory on it evaluated with its
    own EvalDerivative, against the reference's jets (made by MakeDerivative)."""
    sc = load_scenario(_bspline("slung"))
    np.testing.assert_allclose(sc.reference.position.knots, KNOTS_8_10, rtol=0, atol=1e-15)
    drake = BsplineTrajectory(
        BsplineBasis(8, KNOTS_8_10), [np.array(p, dtype=float).reshape(3, 1) for p in SLUNG_POINTS]
    )
    worst = 0.0
    for t in np.linspace(0.0, 10.0, 37):
        jet = sc.reference.position.jet(t, 6)
        for k in range(7):
            exact = np.asarray(drake.EvalDerivative(t, k)).reshape(-1)
            worst = max(worst, np.abs(jet[k] - exact).max() / max(1.0, np.abs(exact).max()))
    print(f"\n[bspline] max rel |jet - Drake EvalDerivative| = {worst:.3g}")
    # measured 0: Drake's EvalDerivative differentiates the curve the same way
    assert worst < 1e-14


def test_bspline_jets_are_derivatives_by_finite_differences():
    """Independent route: central differences of each jet entry (h = 1e-4 s) against
    the next entry, at times off the knots, orders 0 to 5; and a clamped curve starts
    and ends at its end control points. Measured 6.9e-10 relative (the stencil's
    O(h^2) error)."""
    position = load_scenario(_bspline("slung")).reference.position
    h, worst = 1e-4, 0.0
    for t in np.linspace(0.5, 9.5, 19):
        if min(abs(t - 10 / 3), abs(t - 20 / 3)) < 10 * h:
            continue
        below, above, jet = position.jet(t - h, 6), position.jet(t + h, 6), position.jet(t, 6)
        for k in range(6):
            central = (above[k] - below[k]) / (2 * h)
            scale = max(1.0, np.abs(jet[k + 1]).max())
            worst = max(worst, np.abs(central - jet[k + 1]).max() / scale)
    print(f"\n[bspline] max rel |central difference - next jet| = {worst:.3g}")
    assert worst < 3e-9
    np.testing.assert_allclose(position.jet(0.0, 0)[0], SLUNG_POINTS[0], atol=1e-15)
    np.testing.assert_allclose(position.jet(10.0, 0)[0], SLUNG_POINTS[-1], atol=1e-15)


def test_explicit_knots_and_the_smoothness_the_problem_needs():
    """Independent route: C^(order-1-mu) at a knot of multiplicity mu, counted by
    hand: order 8 is C^6 (problem 2 needs C^6); order 7 is C^5, refused for problem 2
    and accepted for problem 1 (C^4); a doubled interior knot of order 8 leaves C^5."""
    sc = load_scenario(_bspline("slung", span=None, knots=KNOTS_8_10))
    assert sc.reference.break_times() == pytest.approx([10 / 3, 20 / 3])
    sc.check_feasibility()
    seven = [0.0] * 7 + [2.5, 5.0, 7.5] + [10.0] * 7  # 10 points + order 7 = 17 knots
    with pytest.raises(ScenarioError, match=r"reference.order: 7 gives at most C\^5.*C\^6"):
        load_scenario(_bspline("slung", order=7, span=None, knots=seven))
    load_scenario(_bspline("manipulator", order=7, span=None, knots=seven)).check_feasibility()
    doubled = [0.0] * 8 + [5.0, 5.0] + [10.0] * 8
    with pytest.raises(ScenarioError, match=r"reference.knots: the knot 5 appears 2 times.*C\^5"):
        load_scenario(_bspline("slung", span=None, knots=doubled))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"span": None}, r"reference: give exactly one of knots and span"),
        ({"knots": KNOTS_8_10}, r"reference: give exactly one of knots and span"),
        ({"span": None, "knots": KNOTS_8_10[:-1]}, r"17 knots for 10 control points.*= 18"),
        ({"span": None, "knots": KNOTS_8_10[:9] + [1.0] + KNOTS_8_10[10:]}, r"knots.9: .*non-d"),
        ({"span": [3.0, 3.0]}, r"reference.span: must be \[t0, t1\] with t1 > t0"),
        ({"order": 12}, r"order 12 needs at least 12 control points"),
    ],
)
def test_bad_bsplines_are_refused_naming_the_key(change, message):
    """Independent route: the rules of Drake's knot vectors, stated in each message."""
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_bspline("slung", **change))


def test_the_axis_control_points_are_required_in_problem_1_only():
    """Independent route: the problems' flat outputs (problem 2 has no axis)."""
    data = _bspline("slung")
    data["reference"]["control_points"][2]["r"] = [0, 0, 1]
    with pytest.raises(ScenarioError, match=r"control_points.2.r: problem 'slung' has no axis"):
        load_scenario(data)
    data = _bspline("manipulator")
    del data["reference"]["control_points"][3]["r"]
    with pytest.raises(ScenarioError, match=r"control_points.3.r: problem 'manipulator' needs"):
        load_scenario(data)


def test_simulate_flies_the_bspline_as_the_same_drake_trajectory():
    """Independent route: the same curve built by hand as a Drake BsplineTrajectory,
    given from Python as a TrajectoryReference (evaluated by EvalDerivative), flown
    by the same loop; the two runs agree to the integrator's round-off."""
    data = {**_bspline("manipulator"), "duration": 1.5}
    from_file = simulate(load_scenario(data))
    basis = BsplineBasis(8, KNOTS_8_10)
    pos = BsplineTrajectory(basis, [np.array(p, dtype=float).reshape(3, 1) for p in SLUNG_POINTS])
    axis = BsplineTrajectory(basis, [np.array(r, dtype=float).reshape(3, 1) for r in AXES])
    by_hand = simulate(load_scenario({**data, "reference": TrajectoryReference(pos, axis)}))
    gap = np.abs(from_file.logs["x"] - by_hand.logs["x"]).max()
    print(f"\n[bspline run] max |x_file - x_drake| = {gap:.3g}")
    assert gap < 1e-12  # measured 0 (the same curve, evaluated the same way)


def _write_samples(path, t, p, r=None, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    p = p + rng.normal(0.0, noise, p.shape)
    cols = ["t", "p_x", "p_y", "p_z"] + (["r_x", "r_y", "r_z"] if r is not None else [])
    rows = np.column_stack([t, p] + ([r] if r is not None else []))
    lines = [",".join(cols)] + [",".join(f"{v:.9g}" for v in row) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def _circle(t):
    w = 2 * np.pi / 8
    p = np.column_stack([np.cos(w * t) - 1, np.sin(w * t), 1 + 0.1 * np.sin(2 * w * t)])
    r = np.column_stack([0.3 * np.sin(w * t), np.zeros_like(t), np.ones_like(t)])
    return p, r


def test_samples_fit_recovers_the_curve_under_noise(tmp_path):
    """Independent route: the closed-form circle the samples were drawn from (noise
    1 mm per axis, seeded): the fitted curve's distance to the truth stays well
    below the noise (a least-squares spline averages ~50 samples per knot interval),
    its speed matches the closed form's derivative, and the worst residual it reports
    is the samples' own distance to it, recomputed here."""
    t = np.arange(0.0, 12.0 + 1e-9, 0.01)
    p, r = _circle(t)
    _write_samples(tmp_path / "circle.csv", t, p, r, noise=1e-3)
    scenario = {
        "problem": "manipulator",
        "duration": 10.0,
        "reference": {"type": "samples", "file": "circle.csv", "tolerance_m": 0.006},
        "initial_state": {"type": "equilibrium"},
    }
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(scenario))
    sc = load_scenario(tmp_path / "s.yaml")
    assert sc.resolved["reference"]["file"] == str((tmp_path / "circle.csv").resolve())
    fitted = sc.reference.position.jets(t, 1)
    truth_gap = np.linalg.norm(fitted[:, 0] - p, axis=1).max()
    w = 2 * np.pi / 8
    speed_truth = np.column_stack(
        [-w * np.sin(w * t), w * np.cos(w * t), 0.2 * w * np.cos(2 * w * t)]
    )
    speed_gap = np.linalg.norm(fitted[:, 1] - speed_truth, axis=1)[100:-100].max()
    noisy = np.loadtxt(tmp_path / "circle.csv", delimiter=",", skiprows=1)[:, 1:4]
    residual = np.linalg.norm(fitted[:, 0] - noisy, axis=1).max()
    info = sc.reference.describe()
    print(
        f"\n[samples] |fit - truth| {truth_gap:.3g} m, |speed| {speed_gap:.3g} m/s, "
        f"residual {info['fit_residual_m']:.3g} m, axis {info['fit_residual_deg']:.3g} deg"
    )
    assert info["fit_residual_m"] == pytest.approx(residual, rel=1e-12)
    assert truth_gap < 1e-3  # measured 6.5e-4 m (noise 1e-3 m per axis)
    assert speed_gap < 4e-3  # measured 1.4e-3 m/s away from the ends
    assert info["fit_residual_deg"] < 1e-4  # the axes are noise-free: measured 2.4e-5 deg
    sc.check_feasibility()
    with pytest.raises(
        ScenarioError,
        match=r"reference.tolerance_m: the fitted curve passes .* m "
        r"from the sample at t = .* s, more than 0.001 m",
    ):
        load_scenario({**scenario, "reference": {**sc.resolved["reference"], "tolerance_m": 1e-3}})


def test_a_run_on_samples_reports_the_fit_and_tracks_it(tmp_path):
    """Independent route: the reference's own curve as the truth the loop tracks
    (metrics against it) and the residual recomputed from the file in the test above;
    summary.json records the file's digest, recomputed here by hashlib."""
    import hashlib

    t = np.arange(0.0, 3.0 + 1e-9, 0.02)
    p, _ = _circle(t)
    _write_samples(tmp_path / "path.csv", t, p)
    scenario = {
        "problem": "slung",
        "duration": 2.0,
        "reference": {"type": "samples", "file": str(tmp_path / "path.csv")},
        "initial_state": {"type": "equilibrium"},
    }
    res = simulate(load_scenario(scenario))
    write_outputs(res, tmp_path / "out")
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    fit = summary["reference_fit"]
    print(
        f"\n[samples run] residual {fit['fit_residual_m']:.3g} m, "
        f"tail error {summary['position_error_tail_max_m']:.3g} m"
    )
    assert fit["sha256"] == hashlib.sha256((tmp_path / "path.csv").read_bytes()).hexdigest()
    assert fit["samples"] == t.size and fit["degree"] == 8
    assert fit["fit_residual_m"] < 3e-8  # a noise-free circle: measured 7.5e-9 m
    assert summary["position_error_tail_max_m"] < 5e-12  # measured 1.0e-12 m


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,p_x,p_y\n0,0,0\n", r"lacks the column\(s\) \['p_z'\]"),
        ("t,p_x,p_y,p_z\n0,0,0,1\n1,0,x,1\n", r"line 3, column p_y: not a number \('x'\)"),
        ("t,p_x,p_y,p_z\n0,0,0,1\n0,0,0,1\n", r"line 3: the times must be strictly increasing"),
        ("t,p_x,p_y,p_z\n0,0,0,1\n1,nan,0,1\n", r"line 3, column p_x: not finite"),
        ("", r"is empty"),
    ],
)
def test_bad_sample_files_are_refused_naming_line_and_column(tmp_path, text, message):
    """Independent route: the file's lines counted by hand (the header is line 1)."""
    (tmp_path / "bad.csv").write_text(text)
    ref = {"type": "samples", "file": str(tmp_path / "bad.csv")}
    with pytest.raises(ScenarioError, match=r"reference.file: .*" + message):
        load_scenario({"problem": "slung", "duration": 1.0, "reference": ref})


def test_too_few_samples_for_the_knots_are_refused(tmp_path):
    """Independent route: a degree-8 spline on n knot intervals has n + 8 coefficients
    (counted by hand: 4 s at 0.5 s is 8 intervals, 16 coefficients), more than the
    10 samples given."""
    t = np.linspace(0.0, 4.0, 10)
    _write_samples(tmp_path / "few.csv", t, _circle(t)[0])
    ref = {"type": "samples", "file": str(tmp_path / "few.csv")}
    with pytest.raises(ScenarioError, match=r"10 samples cannot fix a degree-8 spline on 8 knot"):
        load_scenario({"problem": "slung", "duration": 1.0, "reference": ref})


def test_a_campaign_reaches_into_the_control_points(tmp_path):
    """Independent route: each case's scenario read back by hand: the varied
    component takes the grid's values, the neighbouring point is untouched."""
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(_bspline("slung")))
    camp = load_campaign(
        {
            "name": "c",
            "base": str(tmp_path / "base.yaml"),
            "vary": {"reference.control_points.5.p.0": {"grid": [1.5, 2.5]}},
        }
    )
    cases = camp.cases()
    xs = [c.scenario["reference"]["control_points"][5]["p"][0] for c in cases]
    assert xs == [1.5, 2.5]
    others = [c.scenario["reference"]["control_points"][4]["p"] for c in cases]
    assert others == [[1.0, 0.0, 1.2]] * 2
