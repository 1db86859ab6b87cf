"""Closed-loop Diagrams of both problems in Drake's Simulator: Lyapunov derivative
along trajectories, the paper's scenarios (nominal converges, mismatch stays
bounded), the entry points, bad scenarios, the r^T n guard, rod spin."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rodlift_drake.cli import main as cli_main
from rodlift_drake.reference import TrajectoryReference
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import SimulationAborted, simulate

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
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


def short(problem: str, **extra) -> dict:
    return {"problem": problem, "duration": 3.0, "output": {"log_period": 0.01}, **extra}


@pytest.mark.parametrize(
    "problem,laws",
    [
        ("manipulator", {}),
        ("slung", {}),
        ("manipulator", {"uav_attitude": "pd"}),
        ("slung", {"uav_attitude": "backstepping", "rod_axis": "backstepping"}),
    ],
)
def test_W_is_dV_dt_along_the_simulated_closed_loop(problem, laws):
    """Central differences of the logged V match the logged W (exact derivative)."""
    res = simulate(short(problem, duration=2.0, laws=laws, output={"log_period": 0.002}))
    t, V, W = res.times, res.logs["lyapunov"][0], res.logs["lyapunov"][1]
    dV = (V[2:] - V[:-2]) / (t[2:] - t[:-2])
    err = np.abs(dV - W[1:-1]) / np.maximum(1.0, np.abs(W[1:-1]))
    assert err.max() < 2e-3, err.max()
    if all(law == "backstepping" for law in res.scenario.laws.values()):
        assert np.allclose(res.logs["lyapunov"][2], W, rtol=1e-8, atol=1e-9)  # W_stated


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_manipulator_nominal", "paper_slung_nominal"])
def test_nominal_paper_scenario_converges(name, capsys):
    res = simulate(DIAGRAMS / f"{name}.yaml")
    s = res.summary
    with capsys.disabled():
        print(
            f"\n{name}: "
            + json.dumps({k: s[k] for k in sorted(SUMMARY_KEYS | {"min_rTn"}) if k in s})
        )
    assert s["position_error_tail_max_m"] < 1e-3
    assert s["rod_attitude_error_tail_max_deg"] < 0.1
    assert s["uav_attitude_error_tail_max_deg"] < 0.1
    if "slung" in name:
        assert s["min_rTn"] > 0.5 and s["rod_spin_max"] < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_manipulator", "paper_slung"])
def test_mismatch_paper_scenario_stays_bounded(name, capsys):
    """The paper reports 'about 5 cm and 5 degrees' with m_c = 0.9 m, j_c = 0.8 j."""
    res = simulate(DIAGRAMS / f"{name}.yaml")
    s = res.summary
    with capsys.disabled():
        print(f"\n{name} (mismatch): " + json.dumps({k: s[k] for k in sorted(SUMMARY_KEYS)}))
    tail = res.times >= res.times[-1] - 4.0
    # bounded and settled: the last 4 s vary little
    err = res.logs["position_error_norm"][tail]
    assert s["position_error_tail_max_m"] < 0.5 and err.max() - err.min() < 0.02
    assert s["rod_attitude_error_tail_max_deg"] < 45 and s["uav_attitude_error_tail_max_deg"] < 45


def test_cli_writes_log_summary_and_figure(tmp_path):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(json.dumps(short("manipulator", duration=2.0)))
    out = tmp_path / "out"
    assert cli_main(["simulate", str(scenario), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary) and summary["problem"] == "manipulator"
    header = (out / "log.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "p_x", "p_y", "p_z"] and "tau_m_z" in header
    data = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == len(header) and abs(data[-1, 0] - 2.0) < 1e-9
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
    when r^T n < guards.min_alignment, says when and why, and writes the logs."""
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
    assert 0 < stop < 10.0 and res.logs["alignment"][-1] >= 0.5 - 0.1
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["aborted"].startswith("r^T n") and summary["duration_s"] == stop
    assert np.loadtxt(tmp_path / "log.csv", delimiter=",", skiprows=1).shape[0] == len(res.times)


def test_rod_spin_outside_assumption_18(capsys):
    """Problem 2 assumes e3^T omega = 0. Started on the equilibrium, the loop stays
    there without spin; with spin, which the plant keeps forever (Proposition 1)
    and the controller ignores, it leaves it: the error grows with the spin."""
    errors = {}
    for spin in (0.0, 1.0, 4.0):
        res = simulate(short("slung", initial_state={"type": "equilibrium", "rod_spin": spin}))
        assert np.allclose(res.logs["x"][29], spin, atol=1e-9)
        errors[spin] = res.summary["position_error_tail_max_m"]
    with capsys.disabled():
        print(f"\nslung, tracked-point error over 1-3 s vs rod spin [rad/s]: {errors}")
    assert errors[0.0] < 1e-6 < errors[1.0] < errors[4.0]


def test_rod_spin_damping_by_the_axial_joint_torque():
    """Problem 1: e3^T tau_m = -k_spin jzz e3^T omega damps the spin exponentially."""
    res = simulate(
        short(
            "manipulator",
            initial_state={"type": "rest", "rod_spin": 2.0},
            gains={"spin": {"k_spin": 1.5}},
        )
    )
    spin = res.logs["x"][29]
    assert np.allclose(spin, 2.0 * np.exp(-1.5 * res.times), rtol=1e-5, atol=1e-8)
    undamped = simulate(short("manipulator", initial_state={"type": "rest", "rod_spin": 2.0}))
    assert np.allclose(undamped.logs["x"][29], 2.0, atol=1e-9)


def test_user_trajectory_reference_runs(tmp_path):
    """A Drake PiecewisePolynomial reference: one Lagrange polynomial segment through
    samples of (0.3 t, 0.1 t, 0.01 t^3), so C-infinity, and a constant tilted axis."""
    from pydrake.trajectories import PiecewisePolynomial

    times = np.linspace(0, 4, 9)
    samples = np.array([[0.3 * t, 0.1 * t, 0.01 * t**3] for t in times]).T
    traj = PiecewisePolynomial.LagrangeInterpolatingPolynomial(times, samples)
    axis = PiecewisePolynomial(np.array([[0.0], [0.2], [1.0]]))
    scenario = load_scenario(short("manipulator", duration=3.0))
    scenario.reference = TrajectoryReference(traj, axis)
    res = simulate(scenario, out_dir=tmp_path)
    assert math.isfinite(res.summary["position_error_final_m"])
    assert (tmp_path / "figure.png").exists()


def test_animation_is_a_self_contained_html_file(tmp_path):
    simulate(short("slung", duration=1.0, output={"animation": True}), out_dir=tmp_path)
    html = (tmp_path / "animation.html").read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:500].lower()
    assert len(html) > 100_000 and "animation" in html


def test_package_entry_point_runs_a_scenario_file(tmp_path):
    import rodlift_drake

    path = tmp_path / "short.yaml"
    path.write_text(json.dumps(short("slung", duration=0.5)))
    res = rodlift_drake.simulate(path)
    assert isinstance(res, rodlift_drake.SimulationResult)
    assert res.logs["x"].shape == (36, len(res.times)) and res.summary["problem"] == "slung"


@pytest.mark.slow
def test_readme_main_job_runs_on_embedded_defaults(tmp_path):
    """README's first command: ``rodlift simulate --out DIR`` with no scenario runs the
    paper's nominal UAV-manipulator scenario."""
    out = tmp_path / "out"
    assert cli_main(["simulate", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "paper_manipulator_nominal" and summary["duration_s"] == 20.0
    assert summary["position_error_tail_max_m"] < 1e-3
