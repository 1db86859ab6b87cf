"""Closed-loop runs of both problems (``rodlift_drake.simulation.simulate``): the
Lyapunov derivative along trajectories, the paper's scenarios against the shipped
results in diagrams/results (which README's results table shows), the entry points,
bad scenarios, the r^T n guard, rod spin, user trajectories."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from helpers import worst_of
from rodlift_drake.cli import main as cli_main
from rodlift_drake.errors import SimulationAborted
from rodlift_drake.params import paper
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
DIAGRAMS = ROOT / "diagrams"
SUMMARY_KEYS = {
    "problem",
    "duration_s",
    "position_error_final_m",
    "position_error_tail_max_m",
    "rod_attitude_error_tail_max_deg",
    "uav_attitude_error_tail_max_deg",
    "distance_x_final",
    "distance_y_final",
    "wall_time_s",
}
#: Metrics compared with the shipped summaries, and their unit (for the nominal floors).
METRICS = {
    "position_error_final_m": "m",
    "position_error_tail_max_m": "m",
    "position_error_tail_mean_m": "m",
    "rod_attitude_error_tail_max_deg": "deg",
    "uav_attitude_error_tail_max_deg": "deg",
    "distance_x_final": "m",
    "distance_y_final": "m",
    "min_rTn": "1",
}
# The spread between two runs of a paper scenario, measured as the difference between
# the Diagram engine (RK5, which reproduces the shipped numbers to the last bit except
# distance_x_final, 2e-9 relative at 1e-19 absolute) and the fused engine (CVODES):
# mismatch runs <= 1.2e-9 relative (attitude errors; positions ~1e-11); nominal runs,
# at the round-off floor, <= 6.9e-12 m (positions, distances), 2.9e-11 deg, and
# min_rTn 3.8e-10 relative. The tolerances are about 4 times these.
MISMATCH_REL = 5e-9
NOMINAL_FLOOR = {"m": 3e-11, "deg": 1.2e-10, "1": 2e-9}


def short(problem: str, **extra) -> dict:
    return {"problem": problem, "duration": 3.0, "output": {"log_period": 0.01}, **extra}


def shipped(name: str) -> dict:
    return json.loads((DIAGRAMS / "results" / name / "summary.json").read_text())


def compare_with_shipped(name: str, summary: dict, nominal: bool) -> dict[str, float]:
    """Assert ``summary`` reproduces the shipped summary of ``name``; return the
    differences (relative for mismatch runs, absolute for nominal ones)."""
    ref = shipped(name)
    diffs = {}
    for key, unit in METRICS.items():
        if key not in ref:
            continue
        a, b = summary[key], ref[key]
        if nominal and unit != "1":
            diffs[key] = abs(a - b)
            assert diffs[key] <= NOMINAL_FLOOR[unit], (key, a, b)
        else:
            diffs[key] = abs(a - b) / abs(b)
            assert diffs[key] <= (NOMINAL_FLOOR["1"] if nominal else MISMATCH_REL), (key, a, b)
    assert summary["duration_s"] == ref["duration_s"]
    return diffs


@pytest.mark.parametrize(
    "problem,laws",
    [
        ("manipulator", {}),
        ("slung", {}),
        ("manipulator", {"uav_attitude": "pd"}),
        pytest.param(  # 8 s
            "slung",
            {"uav_attitude": "backstepping", "rod_axis": "backstepping"},
            marks=pytest.mark.slow,
        ),
    ],
)
def test_W_is_dV_dt_along_the_simulated_closed_loop(problem, laws):
    """The logged W is the time derivative of the logged V along the simulated loop.

    Independent route: central differences in time of V along the integrated
    trajectory (Drake's RK5), against W evaluated pointwise from the laws."""
    res = simulate(short(problem, duration=2.0, laws=laws, output={"log_period": 0.002}))
    t, V, W = res.times, res.logs["lyapunov"][0], res.logs["lyapunov"][1]
    dV = (V[2:] - V[:-2]) / (t[2:] - t[:-2])
    err = np.abs(dV - W[1:-1]) / np.maximum(1.0, np.abs(W[1:-1]))
    stated = np.nan
    if all(law == "backstepping" for law in res.scenario.laws.values()):
        W_stated = res.logs["lyapunov"][2]
        stated = np.max(np.abs(W_stated - W) / np.maximum(1.0, np.abs(W)))
    print(f"\n[W = dV/dt] {problem} {laws}: max rel |FD of V - W| {err.max():.3g}, "
          f"|W_stated - W| {stated:.3g}")  # fmt: skip
    assert err.max() < W_FD_TOL[(problem, tuple(sorted(laws.items())))]
    if not np.isnan(stated):
        # two evaluations of W through the controller, ~1e4 rounded operations on terms of
        # size max(1, |W|): as test_control_laws.W_TOL, 1350 eps = 3e-13; measured 5.2e-14
        assert stated < 3e-13


# measured (central differences at the 2 ms log step): 1.5e-5, 4.2e-5, 8.4e-6, 6.9e-5
W_FD_TOL = {
    ("manipulator", ()): 6e-5,
    ("slung", ()): 2e-4,
    ("manipulator", (("uav_attitude", "pd"),)): 4e-5,
    ("slung", (("rod_axis", "backstepping"), ("uav_attitude", "backstepping"))): 3e-4,
}


@pytest.mark.parametrize(
    "name",
    ["paper_manipulator_nominal", pytest.param("paper_slung_nominal", marks=pytest.mark.slow)],
)
def test_nominal_paper_scenario_matches_the_shipped_results(name, capsys):
    """The nominal paper scenario converges to the round-off floor and reproduces the
    shipped summary (diagrams/results/NAME/summary.json).

    Independent route: a second engine (the fused closed loop integrated by CVODES,
    a different integrator on the same equations) must reproduce the shipped
    summary too, to the same round-off floors."""
    res = simulate(DIAGRAMS / f"{name}.yaml")
    fused = simulate(DIAGRAMS / f"{name}.yaml", engine="fused")
    diffs = compare_with_shipped(name, res.summary, nominal=True)
    diffs_fused = compare_with_shipped(name, fused.summary, nominal=True)
    with capsys.disabled():
        print(f"\n{name}: |run - shipped| diagram {max(diffs.values()):.3g}, "
              f"fused {max(diffs_fused.values()):.3g}")  # fmt: skip
    s = res.summary
    assert s["position_error_tail_max_m"] < 1e-6 and s["rod_attitude_error_tail_max_deg"] < 1e-6
    if "slung" in name:
        # Assumption 18 holds to round-off along the run (shipped 3.1e-18 rad/s): e3^T
        # omega' is the rounding of w1 (jxy w2) - w2 (jxy w1) over jzz, <= eps (jxy/jzz)
        # |w1 w2| = 1.4e-16 rad/s^2 (|w_perp| <= 0.42 rad/s), summed over ~3600 steps of
        # ~8 ms as a random walk: sqrt(3600) * 8e-3 s * 1.4e-16 = 7e-17
        assert s["rod_spin_max"] < 3e-16 and fused.summary["rod_spin_max"] < 3e-16


def steady_mismatch_error(problem: str) -> float:
    """The steady error of the bounded double integrator under the mass mismatch,
    derived by hand: the controller's thrust (m_c + M)|u| with m_c = 0.9 m must equal
    the true (m + M)|a|, a = p*'' + g e3 ~ g e3 on average, so the position loop holds
    u_DI = ((m + M)/(m_c + M) - 1) g = kp sigma(e; sp), e = sigma sp / sqrt(sp^2 - sigma^2)."""
    p = paper(problem)
    kp, sp = 1.5, 0.6 if problem == "manipulator" else 0.4
    sigma = ((p.m + p.M) / (0.9 * p.m + p.M) - 1.0) * p.g / kp
    return sigma * sp / np.sqrt(sp**2 - sigma**2)


@pytest.mark.parametrize("name", ["paper_manipulator", "paper_slung"])
def test_mismatch_paper_scenario_matches_the_shipped_results(name, capsys):
    """The mismatch paper scenario (m_c = 0.9 m, j_c = 0.8 j) reproduces the shipped
    summary and settles at the error the mass mismatch predicts.

    Independent route: the fused engine (CVODES) reproduces the shipped summary too,
    and the tracked point's tail error is the steady error derived by hand from the
    gains and the mass mismatch (``steady_mismatch_error``)."""
    problem = "manipulator" if "manipulator" in name else "slung"
    res = simulate(DIAGRAMS / f"{name}.yaml")
    fused = simulate(DIAGRAMS / f"{name}.yaml", engine="fused")
    diffs = compare_with_shipped(name, res.summary, nominal=False)
    diffs_fused = compare_with_shipped(name, fused.summary, nominal=False)
    s = res.summary
    predicted = steady_mismatch_error(problem)
    off = abs(s["position_error_tail_mean_m"] / predicted - 1.0)
    tail = res.times >= res.times[-1] - 4.0
    err = res.logs["position_error_norm"][tail]
    with capsys.disabled():
        print(f"\n{name} (mismatch): rel |run - shipped| diagram {max(diffs.values()):.3g}, "
              f"fused {max(diffs_fused.values()):.3g}; tail mean "
              f"{s['position_error_tail_mean_m']:.4f} m vs predicted {predicted:.4f} m "
              f"({off:.3g}); last 4 s spread {np.ptp(err):.3g} m")  # fmt: skip
    assert off < MISMATCH_PREDICTION_TOL[problem]
    # settled: the last 4 s vary little
    assert np.ptp(err) < MISMATCH_SPREAD_TOL[problem]


# measured: tail mean 3.3 % (manipulator) and 1.8 % (slung) above the prediction (the
# reference's vertical oscillation moves a around g e3); spread 6.1 mm and 5.9 mm
MISMATCH_PREDICTION_TOL = {"manipulator": 0.1, "slung": 0.06}
MISMATCH_SPREAD_TOL = {"manipulator": 0.02, "slung": 0.02}


def readme_results() -> dict[str, tuple[str, str, str]]:
    """The results table of README.md: scenario -> (position, rod, UAV) as printed."""
    rows = {}
    pattern = re.compile(r"^\| `(\w+)`[^|]*\| ([0-9.e+-]+) m \| ([0-9.e+-]+) / ([0-9.e+-]+) deg \|")
    for line in (ROOT / "README.md").read_text().splitlines():
        match = pattern.match(line)
        if match:
            rows[match.group(1)] = match.groups()[1:]
    return rows


def half_unit(printed: str) -> float:
    """Half a unit in the last printed digit of a number like 0.125 or 2.4e-7."""
    mantissa, _, exponent = printed.partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals + (int(exponent) if exponent else 0))


def test_readme_results_table_is_the_shipped_summaries():
    """Each figure of README's results table is its shipped summary rounded to the
    printed digits (so the scenario tests above enforce README's table).

    Independent route: the README's text, parsed, against the shipped JSON files."""
    rows = readme_results()
    assert set(rows) == {
        "paper_manipulator_nominal", "paper_manipulator", "paper_manipulator_robust",
        "paper_slung_nominal", "paper_slung", "paper_slung_robust",
        "vehicle_manipulator_robust", "vehicle_slung_robust",
    }  # fmt: skip
    for name, printed in rows.items():
        ref = shipped(name)
        keys = ("position_error_tail_max_m", "rod_attitude_error_tail_max_deg",
                "uav_attitude_error_tail_max_deg")  # fmt: skip
        for key, text in zip(keys, printed, strict=True):
            assert abs(ref[key] - float(text)) <= half_unit(text) * (1 + 1e-9), (name, key, text)


def test_cli_writes_log_summary_and_figure(tmp_path):
    """``rodlift simulate`` writes log.csv, summary.json and figure.png.

    Independent route: the summary's final tracked-point error recomputed by hand
    from the CSV's p and P columns, (m p + M P)/(m + M) - p_cm*(t), with p_cm* =
    p* + l M/(m + M) r* (31) from the paper's printed p*, r* (Sec. 7) typed here."""
    scenario = tmp_path / "s.yaml"
    scenario.write_text(json.dumps(short("manipulator", duration=2.0)))
    out = tmp_path / "out"
    assert cli_main(["simulate", str(scenario), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary) and summary["problem"] == "manipulator"
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "p_x", "p_y", "p_z"] and "tau_m_z" in header
    data = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == len(header) and data[-1, 0] == 2.0
    col = {name: i for i, name in enumerate(header)}
    last = data[-1]
    p = last[[col["p_x"], col["p_y"], col["p_z"]]]
    P = last[[col["P_x"], col["P_y"], col["P_z"]]]
    prm = paper("manipulator")
    t, w = last[0], 2 * np.pi / 8
    p_star = np.array([2 * np.cos(w * t), 2 * np.sin(w * t), 0.2 + 0.2 * np.cos(2 * np.pi * t / 4)])
    r_star = 2 / np.sqrt(7) * np.array([-np.sin(w * t), np.cos(w * t), np.cos(np.pi / 6)])
    p_cm_star = p_star + prm.l * prm.M / (prm.m + prm.M) * r_star
    by_hand = np.linalg.norm((prm.m * p + prm.M * P) / (prm.m + prm.M) - p_cm_star)
    err = abs(by_hand / summary["position_error_final_m"] - 1.0)
    print(f"\n[CLI] final error by hand from log.csv {by_hand:.9g} m, rel. difference {err:.3g}")
    # the CSV keeps 12 significant digits: half a unit, 5e-12 of |P| <= 0.94, per
    # coordinate, sqrt(3) of it against the final error 1.66 m: 4.9e-12; measured 1.7e-13
    assert err < 5e-12
    assert (out / "figure.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))


@pytest.mark.parametrize(
    "bad,match",
    [
        ({"problem": "manipulator", "duration": 1.0, "colour": "red"}, r"unknown key.*colour"),
        ({"problem": "manipulator"}, r"duration: missing \(required\)"),
        (
            {"problem": "slung", "duration": 1.0, "gains": {"position": {"kq": 1}}},
            r"gains.position: unknown key.*kq",
        ),
        (
            {"problem": "slung", "duration": 1.0, "plant": {"m": -0.3}},
            r"plant.m: must be > 0, got -0.3",
        ),
        (
            {"problem": "slung", "duration": 1.0, "initial_state": {"type": "full", "x": [0] * 36}},
            r"initial_state: state rotation r is not orthonormal",
        ),
        (
            {
                "problem": "slung",
                "duration": 5.0,
                "reference": {"type": "paper", "radius": 0.0, "z_amplitude": 1.0, "z_period": 1.0},
            },
            r"infeasible reference: \(62b\).* at t = ",
        ),
    ],
)
def test_bad_scenarios_fail_clearly_and_write_nothing(tmp_path, bad, match):
    """Independent route: scenarios made invalid by hand; the message names the key and
    the condition, the command exits with 2, and no output folder appears."""
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=match):
        simulate(bad, out_dir=out)
    assert not out.exists()
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(json.dumps(bad))
    assert cli_main(["simulate", str(scenario), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()


def test_alignment_guard_stops_the_run_and_keeps_the_logs(tmp_path):
    """A destabilising UAV attitude gain tips the UAV over the rod: the run stops
    when r^T n < guards.min_alignment, says when and why, and writes the logs.

    Independent route: r^T n recomputed here from the logged rotations (r e3 and
    R e3 of x) at the last sample, and the files on disk re-read."""
    bad = short(
        "slung", duration=10.0, gains={"uav_attitude": {"kp": -15.0}}, guards={"min_alignment": 0.5}
    )
    with pytest.raises(
        SimulationAborted,
        match=r"r\^T n = .* below guards.min_alignment = 0.5 "
        r"at t = ",
    ) as err:
        simulate(bad, out_dir=tmp_path)
    res = err.value.result
    stop = res.summary["duration_s"]
    x = res.logs["x"]
    rTn = x[3:12].reshape(3, 3, -1)[:, 2] * x[15:24].reshape(3, 3, -1)[:, 2]
    rTn = rTn.sum(axis=0)
    print(f"\n[guard] stopped at t = {stop:.4g} s, r^T n over the last samples {rTn[-3:]}")
    assert 0 < stop < 10.0 and res.times[-1] == stop
    # the run stops at the first step below the threshold (measured r^T n = 0.4988)
    assert np.all(rTn[:-1] >= 0.5) and 0.495 < rTn[-1] < 0.5
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["aborted"].startswith("r^T n") and summary["duration_s"] == stop
    assert np.loadtxt(tmp_path / "log.csv", delimiter=",", skiprows=1).shape[0] == len(res.times)


def test_rod_spin_outside_assumption_18(capsys):
    """Problem 2 assumes e3^T omega = 0. Started on the equilibrium, the loop stays
    there without spin; with spin, which the plant keeps forever (Proposition 1)
    and the controller ignores, it leaves it: the error grows with the spin.

    Independent route: Proposition 1 (the plant keeps e3^T omega constant), and the
    equilibrium's own definition (no spin: the tracking error stays at round-off)."""
    errors, drift = {}, 0.0
    for spin in (0.0, 1.0, 4.0):
        res = simulate(short("slung", initial_state={"type": "equilibrium", "rod_spin": spin}))
        drift = worst_of(drift, np.max(np.abs(res.logs["x"][29] - spin)))
        errors[spin] = res.summary["position_error_tail_max_m"]
    with capsys.disabled():
        print(f"\nslung, tracked-point error over 1-3 s vs rod spin [rad/s]: {errors}; "
              f"max |e3^T omega - spin| {drift:.3g}")  # fmt: skip
    # measured: drift 4.5e-19; errors 7.5e-14, 5.4e-4, 2.2e-3 (ratio 3.99: first order
    # in the spin). Drift: e3^T omega' is the rounding eps (jxy/jzz) |w1 w2| <= 8e-18
    # rad/s^2 (|w_perp| <= 0.10), over 352 steps in 3 s a random walk of 1.3e-18; with
    # spin 1 or 4 those increments are below half an ulp of the spin: exactly 0.
    # errors[0]: the rate's round-off at the equilibrium (~50 eps g = 1e-13, see
    # test_analysis_equilibria) held against the loop's slowest rate ~0.5/s
    assert drift < 5e-18
    assert errors[0.0] < 3e-13 and 2e-4 < errors[1.0] < errors[4.0]
    assert 3.5 < errors[4.0] / errors[1.0] < 4.5


def test_rod_spin_damping_by_the_axial_joint_torque():
    """Problem 1: e3^T tau_m = -k_spin jzz e3^T omega damps the spin exponentially.

    Independent route: Proposition 1 with that torque, omega3' = -k_spin omega3, solved
    by hand: omega3(t) = omega3(0) exp(-k_spin t); without damping omega3 is constant."""
    res = simulate(
        short(
            "manipulator",
            initial_state={"type": "rest", "rod_spin": 2.0},
            gains={"spin": {"k_spin": 1.5}},
        )
    )
    damped = np.max(np.abs(res.logs["x"][29] - 2.0 * np.exp(-1.5 * res.times)))
    undamped = simulate(short("manipulator", initial_state={"type": "rest", "rod_spin": 2.0}))
    const = np.max(np.abs(undamped.logs["x"][29] - 2.0))
    print(f"\n[spin] max |omega3 - 2 exp(-1.5 t)| {damped:.3g}, undamped |omega3 - 2| {const:.3g}")
    # measured 1.4e-13, 0. Damped: >= 300 steps (10 ms samples) of round-off on |omega3|
    # <= 2 (N 2 eps = 2.6e-13 worst) and RK5's truncation on the decay. Undamped: the
    # increments (round-off of the gyroscopic terms) stay below half an ulp of 2: exact
    assert damped < 5e-13 and const < 1e-15


def test_user_trajectory_reference_runs(tmp_path):
    """A Drake PiecewisePolynomial reference: one Lagrange polynomial segment through
    samples of (0.3 t, 0.1 t, 0.01 t^3), so C-infinity, and a constant tilted axis.

    Independent route: the degree-8 interpolant of a cubic is that cubic, so the logged
    y* has p_cm* = (0.3 t, 0.1 t, 0.01 t^3) + l M/(m + M) r* and r* = (0, 0.2, 1)/|.|
    exactly (31); both are typed here."""
    from pydrake.trajectories import PiecewisePolynomial

    times = np.linspace(0, 4, 9)
    samples = np.array([[0.3 * t, 0.1 * t, 0.01 * t**3] for t in times]).T
    traj = PiecewisePolynomial.LagrangeInterpolatingPolynomial(times, samples)
    axis = PiecewisePolynomial(np.array([[0.0], [0.2], [1.0]]))
    scenario = load_scenario(short("manipulator", duration=3.0))
    scenario = scenario.replace(reference=TrajectoryReference(traj, axis))
    res = simulate(scenario, out_dir=tmp_path)
    prm = paper("manipulator")
    t = res.times
    r_star = np.array([0.0, 0.2, 1.0]) / np.hypot(0.2, 1.0)
    p_cm = np.array([0.3 * t, 0.1 * t, 0.01 * t**3])
    p_cm += prm.l * prm.M / (prm.m + prm.M) * r_star[:, None]
    y_star = res.logs["y_star"]
    err_p = np.max(np.abs(y_star[0:3] - p_cm))
    err_r = np.max(np.abs(y_star[12:15] - r_star[:, None]))
    print(f"\n[user trajectory] max |p_cm* - by hand| {err_p:.3g}, |r* - by hand| {err_r:.3g}")
    # measured 4.4e-16, 0. p_cm*: Horner on the degree-8 interpolant, 9 rounded steps
    # on terms <= |p_cm| = 1.2: ~9 eps 1.2 = 2.4e-15; r*: two normalisations a/|a| of
    # ~1.5 eps each: 3 eps = 7e-16
    assert err_p < 4e-15 and err_r < 7e-16
    assert (tmp_path / "figure.png").exists()


def test_animation_is_a_self_contained_html_file(tmp_path):
    """Independent route: the HTML file on disk, read back (a Meshcat recording is a few
    hundred kB of inlined script)."""
    simulate(short("slung", duration=1.0, output={"animation": True}), out_dir=tmp_path)
    html = (tmp_path / "animation.html").read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500].lower()
    assert len(html) > 100_000 and "animation" in html


def test_package_entry_point_runs_a_scenario_file(tmp_path):
    """Independent route: the log's shape follows from the scenario (0.5 s at 0.01 s:
    51 samples of 36 numbers)."""
    import rodlift_drake

    path = tmp_path / "short.yaml"
    path.write_text(json.dumps(short("slung", duration=0.5)))
    res = rodlift_drake.simulate(path)
    assert isinstance(res, rodlift_drake.SimulationResult)
    assert res.logs["x"].shape == (36, 51) and res.summary["problem"] == "slung"
    # k * 0.01 against linspace's 0 + k * 0.01: an ulp of 0.5 each (1.1e-16); 9 ulps
    np.testing.assert_allclose(res.times, np.linspace(0.0, 0.5, 51), rtol=0, atol=1e-15)


def test_readme_main_job_runs_on_embedded_defaults(tmp_path):
    """README's first command: ``rodlift simulate --out DIR`` with no scenario runs the
    paper's nominal UAV-manipulator scenario.

    Independent route: its summary.json must be the shipped one of
    paper_manipulator_nominal (diagrams/results), to the nominal round-off floors."""
    out = tmp_path / "out"
    assert cli_main(["simulate", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "paper_manipulator_nominal" and summary["duration_s"] == 20.0
    compare_with_shipped("paper_manipulator_nominal", summary, nominal=True)
