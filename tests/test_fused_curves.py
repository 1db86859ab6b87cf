"""The fused engine on curve references (waypoints, bspline, samples): piece by piece,
each piece's Taylor polynomial a parameter of the compiled loop
(``rodlift_drake.engines.grid.curve_pieces``, ``model.references.polynomial_jet_function``).

Independent routes: the pieces' jets against Drake's own derivatives of the same
curves (``EvalDerivative`` of the ``BsplineTrajectory``, and of the waypoint curves
as Drake's ``PiecewisePolynomial``); the runs against the Diagram engine, which
evaluates the curves through their own objects in LeafSystems and integrates with
Drake's RK5 (it steps across the breaks, where the jet's next derivative jumps; the
fused engine restarts CVODES at each, so at integrator accuracy 1e-10 the gap below
is the Diagram's error: measured 2.8e-8 of waypoints_manipulator's state when the
Diagram is rerun at 1e-12, against 3.5e-12 for the fused engine)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from helpers import GUIDE_NOISE, GUIDE_WIND
from rodlift_drake import engines
from rodlift_drake.campaign import Execution, sweep
from rodlift_drake.engines.grid import curve_pieces, log_times
from rodlift_drake.errors import ScenarioError, TrajectoryError
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.references import polynomial_jet_function
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"

# clamped uniform knots of order 8 over [0, 10], 10 control points: interior knots at
# 10/3 and 20/3, off the 10 ms log grid (the break gets a grid point of its own)
POINTS = [[0, 0, 1]] * 4 + [[1, 0, 1.2], [2, 1, 1]] + [[2, 1, 1]] * 4
AXES = [[0, 0, 1]] * 4 + [[0.3, 0, 1], [0, 0.3, 1]] + [[0, 0, 1]] * 4


def _bspline(problem: str, duration: float) -> dict:
    points = [
        {"p": p, **({"r": r} if problem_of(problem).has_axis_reference else {})}
        for p, r in zip(POINTS, AXES, strict=True)
    ]
    return {
        "problem": problem,
        "duration": duration,
        "reference": {"type": "bspline", "order": 8, "span": [0.0, 10.0], "control_points": points},
        "initial_state": {"type": "equilibrium"},
    }


def _samples(tmp_path: Path, duration: float) -> dict:
    t = np.arange(0.0, duration + 1.0 + 1e-9, 0.02)
    w = 2 * np.pi / 8
    p = np.column_stack([np.cos(w * t) - 1, np.sin(w * t), 1 + 0.1 * np.sin(2 * w * t)])
    rows = ["t,p_x,p_y,p_z"] + [",".join(f"{v:.12g}" for v in row) for row in np.c_[t, p]]
    (tmp_path / "path.csv").write_text("\n".join(rows) + "\n")
    return {
        "problem": "slung",
        "duration": duration,
        "reference": {"type": "samples", "file": str(tmp_path / "path.csv")},
        "initial_state": {"type": "equilibrium"},
    }


def _drake_curves(sc):
    """The reference's curves as Drake trajectories (p*, and the axis curve d)."""
    ref = sc.reference
    out = []
    for curve in (ref.position, ref.axis):
        if curve is None:
            continue
        traj = getattr(curve, "trajectory", None)
        out.append(traj if traj is not None else curve.to_piecewise_polynomial())
    return out


@pytest.mark.parametrize(
    ("case", "tolerance"),
    [
        # measured worst relative gap of derivatives 0..K (per-time scale max(1, |x^(k)|)):
        ("waypoints_manipulator", 5e-11),  # 1.5e-11 (degree 9)
        ("waypoints_slung", 1.5e-8),  # 4.1e-9 (degree 13; Drake's monomials lose 3e-9)
        ("bspline_manipulator", 3e-15),  # 6.2e-16 (degree 7)
    ],
)
def test_piece_jets_are_drakes_derivatives(case, tolerance):
    """Independent route: Drake's ``EvalDerivative`` of the curves (the B-spline's own
    ``BsplineTrajectory``; the waypoint curves as Drake's ``PiecewisePolynomial``) at
    200 random times of the run (within the curves' times), against the jet of the
    piece's Taylor polynomial (``polynomial_jet_function``, fed the position's and the
    axis curve's coefficients in turn), up to the problem's order K and one more (the
    lag compensation's rate). The normalised axis r* = d/|d| is then compared with the Diagram's jet
    (``Reference.jet_vector``, the same ``unit_jet`` on Drake's derivatives)."""
    if case.startswith("waypoints"):
        sc = load_scenario(DIAGRAMS / f"{case}.yaml")
    else:
        sc = load_scenario(_bspline("manipulator", 8.0))
    prob = problem_of(sc.problem)
    times = log_times(sc.duration, sc.log_period)
    degree, pieces = curve_pieces(sc, times)
    order = prob.jet_order + 1
    bounds = pieces.grid[np.r_[0, pieces.ends]]
    rng = np.random.default_rng(3)
    n = 3 * (degree + 1)
    one = polynomial_jet_function(order, degree, False)
    full = polynomial_jet_function(prob.jet_order, degree, prob.has_axis_reference)
    worst = worst_r = 0.0
    drake = _drake_curves(sc)
    # where Drake's curves are defined (the waypoints' holds outside are constant)
    lo = max([0.0] + [c.start_time() for c in drake])
    hi = min([sc.duration] + [c.end_time() for c in drake])
    for t in rng.uniform(lo, hi, 200):
        i = int(np.clip(np.searchsorted(bounds, t) - 1, 0, len(pieces.origins) - 1))
        tau, c = t - pieces.origins[i], pieces.coefficients[i]
        for k, traj in enumerate(drake):
            got = np.asarray(one(tau, c[k * n : (k + 1) * n])).reshape(order + 1, 3)
            want = np.array(
                [np.asarray(traj.EvalDerivative(t, j)).ravel() for j in range(order + 1)]
            )
            gap = np.abs(got - want).max(axis=1) / np.maximum(1.0, np.abs(want).max(axis=1))
            worst = max(worst, gap.max())
        if prob.has_axis_reference:
            jet = np.asarray(full(tau, c)).ravel()
            diagram = sc.reference.jet_vector(sc.problem, t)
            worst_r = max(worst_r, np.abs(jet - diagram).max() / max(1.0, np.abs(diagram).max()))
    print(
        f"\n[{case}] degree {degree}, {len(pieces.origins)} pieces: "
        f"jets {worst:.3g}, r* {worst_r:.3g}"
    )
    assert worst < tolerance
    assert worst_r < tolerance


def _engines(sc):
    fused = engines.run(sc.replace(engine="fused"), False)
    diagram = engines.run(sc.replace(engine="diagram"), False)
    assert fused.aborted is None and diagram.aborted is None
    assert np.array_equal(fused.times, diagram.times)
    return fused, diagram


def _gap(fused, diagram) -> float:
    gap = np.abs(fused.x - diagram.x).max()
    if fused.motors is not None:
        gap = max(gap, np.abs(fused.motors - diagram.motors).max() / 10.0)  # N, ~10 N scale
    return float(gap)


def test_waypoints_manipulator_fused_against_the_diagram():
    """Independent route: the Diagram engine (module doc), on the first 5 s of
    diagrams/waypoints_manipulator.yaml (its holds and its breaks at 1 s and 4 s); one
    CVODES call per piece, none across a break."""
    sc = load_scenario(DIAGRAMS / "waypoints_manipulator.yaml").replace(duration=5.0)
    fused, diagram = _engines(sc)
    gap = _gap(fused, diagram)
    print(f"\n[waypoints_manipulator 5 s] |x_fused - x_diagram| {gap:.3g}, {fused.stats}")
    assert fused.stats["cvodes_calls"] == 3  # [0, 1], [1, 4], [4, 5]
    assert gap < 1e-7  # measured 2.9e-8 (the Diagram's error at accuracy 1e-10)


@pytest.mark.slow
def test_waypoints_slung_fused_against_the_diagram():
    """Independent route: the Diagram engine (module doc), the whole 12 s of
    diagrams/waypoints_slung.yaml (degree 13, four breaks)."""
    sc = load_scenario(DIAGRAMS / "waypoints_slung.yaml")
    fused, diagram = _engines(sc)
    gap = _gap(fused, diagram)
    print(f"\n[waypoints_slung] |x_fused - x_diagram| {gap:.3g}, {fused.stats}")
    assert fused.stats["cvodes_calls"] == 5
    assert gap < 1.5e-7  # measured 4.3e-8 (the Diagram: 4.3e-8 from its run at 1e-12)


def test_bspline_with_breaks_off_the_log_grid_against_the_diagram():
    """Independent route: the Diagram engine (module doc). The knot 10/3 s lies between
    two log times: the run steps to it and on, and logs only the log times."""
    sc = load_scenario(_bspline("manipulator", 4.0))
    fused, diagram = _engines(sc)
    gap = _gap(fused, diagram)
    print(f"\n[bspline 4 s] |x_fused - x_diagram| {gap:.3g}, {fused.stats}")
    # the log times to 3.33 s, the short step to the knot, the short step from it to
    # 3.34 s, then the log times to 4 s: one call each
    assert fused.stats["cvodes_calls"] == 4
    # order 8 is C^6 at the knots, more than the loop's C^4: the Diagram steps across
    # them unharmed here
    assert gap < 5e-12  # measured 1.0e-12


def test_samples_reference_against_the_diagram(tmp_path):
    """Independent route: the Diagram engine (module doc), problem 2 on a fitted
    degree-8 B-spline with knots every ~0.5 s (many breaks off the log grid)."""
    sc = load_scenario(_samples(tmp_path, 2.0))
    fused, diagram = _engines(sc)
    gap = _gap(fused, diagram)
    print(f"\n[samples 2 s] |x_fused - x_diagram| {gap:.3g}, {fused.stats}")
    pieces = curve_pieces(sc, log_times(sc.duration, sc.log_period))[1]
    assert len(pieces.origins) > 1 and fused.stats["cvodes_calls"] >= len(pieces.origins)
    assert gap < 2e-11  # measured 4.9e-12


@pytest.mark.slow
def test_the_lag_compensating_vehicle_on_waypoints_against_the_diagram():
    """Independent route: the Diagram engine (module doc) with its ``LagCompensation``
    block, whose ``jet_rate`` comes from the curves' derivative K + 1 (which jumps at
    the breaks: the fused engine's pieces take it from their polynomial)."""
    data = yaml.safe_load((DIAGRAMS / "waypoints_manipulator.yaml").read_text())
    data.update(duration=5.0, vehicle={"preset": "carrier_1_7kg", "thrust_feedback": 5.0})
    sc = load_scenario(data)
    fused, diagram = _engines(sc)
    gap = _gap(fused, diagram)
    print(f"\n[waypoints vehicle 5 s] |x_fused - x_diagram| {gap:.3g}, {fused.stats}")
    assert gap < 1e-7  # measured 2.6e-8


SENSORS, WIND = GUIDE_NOISE, GUIDE_WIND


def _conditioned(duration: float, **keys):
    data = yaml.safe_load((DIAGRAMS / "waypoints_manipulator.yaml").read_text())
    data.update(duration=duration, **keys)
    fused, diagram = _engines(load_scenario(data))
    gaps = {"x": float(np.abs(fused.x - diagram.x).max())}
    for key in fused.held or {}:
        gaps[key] = float(np.abs(fused.held[key] - diagram.held[key]).max())
    if fused.motors is not None:
        gaps["motors"] = float(np.abs(fused.motors - diagram.motors).max())
    print(f"\n[conditions {sorted(keys)}] {gaps}, {fused.stats['segments']} segments")
    return gaps


def test_sampled_control_noise_and_wind_on_waypoints_against_the_diagram():
    """Independent route: the Diagram engine with its ``SampledController``,
    ``Sensors`` and wind blocks, evaluating the curves itself at each sample; 250 Hz
    with 2 ms of delay, noise and light turbulence, 2 s across the break at 1 s
    (``rodlift_drake.engines.fused_conditions``: segments end at the breaks, each
    chunk of segments within one piece)."""
    control = {"rate_hz": 250, "delay_s": 0.002}
    gaps = _conditioned(2.0, control=control, sensors=SENSORS, wind=WIND)
    assert gaps["x"] < 3e-11  # measured 6.1e-12
    assert gaps["u"] < 3e-11  # measured 6.4e-12


def test_continuous_control_on_noise_and_wind_on_waypoints_against_the_diagram():
    """Independent route: the Diagram engine (as above), the continuous controller on
    held noise in light turbulence, 1.2 s across the break at 1 s (the controller
    reads the curve along every segment)."""
    gaps = _conditioned(1.2, sensors=SENSORS, wind=WIND)
    assert gaps["x"] < 5e-15  # measured 1.0e-15


@pytest.mark.slow
def test_sampled_control_with_the_vehicle_on_waypoints_against_the_diagram():
    """Independent route: the Diagram engine (as above) with the lag-compensating
    vehicle (the samples read the jet's rate too), 2 s."""
    control = {"rate_hz": 250, "delay_s": 0.002}
    vehicle = {"preset": "carrier_1_7kg", "thrust_feedback": 5.0}
    gaps = _conditioned(2.0, control=control, vehicle=vehicle)
    assert gaps["x"] < 5e-11  # measured 1.1e-11
    assert gaps["rotor_command"] < 2e-9  # measured 5.6e-10 N
    assert gaps["motors"] < 4e-10  # measured 8.9e-11 N


def test_a_campaign_on_waypoints_with_the_fused_engine(tmp_path):
    """Independent route: each case rerun alone on the Diagram engine (its final
    position error); two cases of a controller mass mismatch on the shipped
    waypoints_manipulator, 5 s."""
    base = yaml.safe_load((DIAGRAMS / "waypoints_manipulator.yaml").read_text())
    base.update(duration=5.0)
    base.pop("name")
    spec = {
        "name": "curves",
        "base": base,
        "cases": 1,  # one case per grid value
        "engine": "fused",
        "vary": {"controller_model.m": {"grid": [0.3, 0.33]}},
    }
    result = sweep(spec, tmp_path / "out", Execution("serial"))
    rows = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert result.ran == 2 and [r["status"] for r in rows] == ["ok", "ok"]
    worst = 0.0
    for row in rows:
        case = load_scenario(tmp_path / "out" / "cases" / f"{row['name']}.yaml")
        assert case.engine == "fused"
        alone = simulate(case.replace(engine="diagram")).summary
        for key in ("position_error_final_m", "position_error_tail_max_m"):
            worst = max(worst, abs(row[key] - alone[key]))
    print(f"\n[campaign] worst |row - diagram| {worst:.3g} m")
    assert worst < 1e-8  # measured 2.6e-9 m (the Diagram's error, as above)


class _Circle:
    """A curve given by its jet only (not a polynomial): p = (cos t, sin t, 1)."""

    def jet(self, t: float, order: int) -> np.ndarray:
        c, s = np.cos(t), np.sin(t)
        cycle = [(c, s), (-s, c), (-c, -s), (s, -c)]
        return np.array([[*cycle[k % 4], 1.0 if k == 0 else 0.0] for k in range(order + 1)])


def test_a_curve_that_is_not_piecewise_polynomial_is_refused():
    """Independent route: the message itself, naming the curve's type."""
    from rodlift_drake.reference import TrajectoryReference

    data = {"problem": "slung", "duration": 1.0, "initial_state": {"type": "equilibrium"}}
    sc = load_scenario({**data, "reference": TrajectoryReference(_Circle())}).replace(
        engine="fused"
    )
    with pytest.raises(ScenarioError, match=r"piecewise polynomial curves .* not a .* of _Circle"):
        engines.run(sc, False)


def test_a_piece_that_is_not_its_polynomial_is_refused():
    """Independent route: the waypoint curve's true degree, 13; told 12, the Taylor
    polynomial misses its last term, and the check against the curve says where."""
    sc = load_scenario(DIAGRAMS / "waypoints_slung.yaml")
    with pytest.raises(TrajectoryError, match=r"is not one polynomial of degree 12 on \[1, 4\] s"):
        sc.reference.span_coefficients([1.0, 4.0], 12, False)
    _, c = sc.reference.span_coefficients([1.0, 4.0], 13, False)  # the true degree passes
    assert c.shape == (1, 3 * 14)
