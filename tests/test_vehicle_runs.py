"""Runs with the real vehicle, in both engines.

Independent routes: the ideal vehicle's run (no allocation, no motors) for a vehicle
whose limits are out of reach; the closed-form step response of a first-order lag
for the Rotors block; the Diagram (Drake's RK5 over the Allocation and Rotors blocks)
against the fused engine (CVODES over one compiled loop); the limits themselves for a
run that saturates."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from rodlift_drake.model.vehicle import Vehicle
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.vehicle import Rotors

FAR = {"rotors": {"thrust_max_N": 1e6, "time_constant_s": 0.0}, "joint": {"torque_max_Nm": 1e6}}


@pytest.mark.parametrize("engine", ["diagram", "fused"])
def test_limits_out_of_reach_and_no_lag_fly_the_ideal_run(engine):
    """The same state trajectory as without a vehicle: measured 3.7e-14 (Diagram;
    the allocation's A^-1 then A round-trip adds a few ulps per step)."""
    base = {"problem": "manipulator", "duration": 4.0, "engine": engine}
    ideal = simulate(base)
    flown = simulate({**base, "vehicle": FAR})
    assert flown.times.shape == ideal.times.shape
    assert np.max(np.abs(flown.logs["x"] - ideal.logs["x"])) < 1e-11
    assert flown.summary["rotor_saturated_fraction"] == 0.0
    assert "rotor_thrust_max_N" not in ideal.summary  # the ideal summary is unchanged


def test_the_rotors_lag_is_the_first_order_step_response():
    """f(t) = c + (f0 - c) exp(-t/T) per rotor, under RK5 at accuracy 1e-12
    (measured 1.4e-13 N)."""
    veh = Vehicle(time_constant_s=0.03)
    c, f0 = np.array([6.0, 2.0, 5.0, 3.0]), np.full(4, 4.0)
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(c))
    rotors = builder.AddSystem(Rotors("slung", veh, f0))
    builder.Connect(source.get_output_port(), rotors.GetInputPort("rotor_command"))
    sim = Simulator(builder.Build())
    ResetIntegratorFromFlags(sim, "runge_kutta5", 0.01).set_target_accuracy(1e-12)
    worst = 0.0
    for t in np.linspace(0.01, 0.2, 20):
        sim.AdvanceTo(t)
        context = rotors.GetMyContextFromRoot(sim.get_context())
        f = rotors.GetOutputPort("rotor_thrust").Eval(context)
        worst = max(worst, float(np.max(np.abs(f - (c + (f0 - c) * np.exp(-t / 0.03))))))
    assert worst < 1e-11


def test_both_engines_fly_the_lagged_vehicle_alike():
    """Diagram and fused engine with a 10 ms lag: the same final error and rotor
    extremes (measured agreement 8e-11 relative)."""
    data = {
        "problem": "manipulator",
        "duration": 4.0,
        "vehicle": {"rotors": {"time_constant_s": 0.01}},
    }
    runs = {e: simulate(data, engine=e).summary for e in ("diagram", "fused")}
    for key in ("position_error_final_m", "rotor_thrust_max_N", "rotor_thrust_min_N"):
        a, b = runs["diagram"][key], runs["fused"][key]
        assert abs(a - b) <= 1e-7 * abs(a), (key, a, b)
    assert np.max(np.abs(simulate(data).logs["rotor_thrust"][:, 0] - 16.677 / 4)) < 1e-3  # hover


def test_a_saturating_run_keeps_every_rotor_and_the_joint_within_limits(tmp_path):
    """A UAV tilted 60 deg at rest, 7 N rotors, a 1.5 N m joint: the allocation gives
    way for a share of the run, yet no command, thrust or joint torque leaves its
    band; log.csv carries the rotor columns."""
    data = {
        "problem": "manipulator",
        "duration": 4.0,
        "initial_state": {"type": "paper", "uav_tilt_deg": 60.0},
        "vehicle": {
            "rotors": {"thrust_max_N": 7.0, "time_constant_s": 0.0},
            "joint": {"torque_max_Nm": 1.5},
        },
    }
    res = simulate(data, out_dir=tmp_path)
    s = res.summary
    assert 0.0 < s["rotor_saturated_fraction"] < 0.5
    assert 0.0 <= s["rotor_thrust_min_N"] and s["rotor_thrust_max_N"] <= 7.0
    assert np.all(res.logs["rotor_command"] >= 0.0) and np.all(res.logs["rotor_command"] <= 7.0)
    assert s["joint_torque_max_Nm"] <= 1.5
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert [h for h in header if h.startswith("rotor_")] == [
        *(f"rotor_command_{i}" for i in range(1, 5)),
        *(f"rotor_thrust_{i}" for i in range(1, 5)),
    ]


def test_the_lag_compensation_restores_the_ideal_tracking():
    """Independent route: the ideal vehicle's run of the paper's nominal scenario
    (2.4e-7 m over the last 2 s). With the 1.7 kg preset's 30 ms motors and no
    compensation the tracked point ends metres off (measured 4.9 m); with the lead
    w + T w' it tracks to 5.0e-7 m (the motors' start at hover thrust decays at 1/T)."""
    base = {"name": "p1", "problem": "manipulator", "duration": 20.0, "engine": "fused"}
    ideal = simulate(base).summary["position_error_tail_max_m"]
    lead = simulate({**base, "vehicle": {}}).summary["position_error_tail_max_m"]
    lag = simulate({**base, "vehicle": {"lag_compensation": False}}).summary
    assert ideal < 3e-7 and lead < 1e-6 and lag["position_error_tail_max_m"] > 1.0


def test_both_engines_compensate_alike():
    """The Diagram's LagCompensation block against the fused engine's compiled lead,
    robust integral on (measured agreement 1e-9 relative on 4 s)."""
    data = {
        "problem": "manipulator",
        "duration": 4.0,
        "robust": {"integral": True},
        "vehicle": {},
    }
    runs = {e: simulate(data, engine=e).summary for e in ("diagram", "fused")}
    for key in ("position_error_final_m", "rod_attitude_error_tail_max_deg", "rotor_thrust_max_N"):
        a, b = runs["diagram"][key], runs["fused"][key]
        assert abs(a - b) <= 1e-7 * abs(a), (key, a, b)


@pytest.mark.parametrize("feedback", [0.0, 5.0])
def test_the_wrench_error_decays_at_one_plus_K_over_T(feedback):
    """Independent route: the closed form e(t) = e(0) exp(-(1 + K) t / T) of the
    compensated rotors' wrench error e = A f - w, which holds while no rotor is at a
    limit and the controller's constants are the plant's (the nominal scenario: the
    lead's prediction of w' is then exact). The motors start at hover, so e(0) is
    XX
    Measured: 1.3e-14 N (K = 0) and 8.7e-14 N (K = 5) against |e(0)| = 0.23 N."""
    T = 0.03
    data = {
        "problem": "manipulator",
        "duration": 0.15,
        "engine": "fused",
        "integrator": {"accuracy": 1e-12},
        "output": {"log_period": 0.001},
        "vehicle": {"thrust_feedback": feedback},
    }
    res = simulate(data)
    v = Vehicle()
    theta = np.deg2rad(45.0 + 90.0 * np.arange(4))
    A = np.vstack(
        [
            np.ones(4),
            v.arm_m * np.sin(theta),
            -v.arm_m * np.cos(theta),
            v.torque_per_thrust_m * np.array([1, -1, 1, -1]),
        ]
    )  # the mixer written out (the module's conventions)
    f = np.array([res.column(f"rotor_thrust_{i}") for i in range(1, 5)])
    w = np.array([res.column(k) for k in ("U", "tau_x", "tau_y", "tau_z")])
    e = A @ f - w
    t = res.times
    assert res.summary["rotor_saturated_fraction"] == 0.0
    assert np.abs(e[:, 0]).max() > 0.2  # the start is a real step
    predicted = e[:, :1] * np.exp(-(1.0 + feedback) * t / T)
    # integration round-off only: CVODES follows the exponential to ~1e-14 N
    assert np.abs(e - predicted).max() < 5e-13


def test_thrust_feedback_needs_the_lag_compensation():
    """The key's rule, named in the error (exit 2 at the command line)."""
    from rodlift_drake.errors import ScenarioError

    for vehicle in (
        {"thrust_feedback": 2.0, "lag_compensation": False},
        {"thrust_feedback": 2.0, "rotors": {"time_constant_s": 0.0}},
    ):
        with pytest.raises(ScenarioError, match="vehicle.thrust_feedback"):
            simulate({"problem": "manipulator", "duration": 0.1, "vehicle": vehicle})
    with pytest.raises(ScenarioError, match="thrust_feedback"):
        simulate({"problem": "manipulator", "duration": 0.1, "vehicle": {"thrust_feedback": -1}})


@pytest.mark.slow
@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_shipped_vehicle_scenarios_reproduce_their_results_and_meet_the_targets(problem):
    """The robust controller under the paper's mismatch on the 1.7 kg carrier (30 ms
    motors), against the shipped summary, and the ideal vehicle's targets over the
    last 2 s: problem 1 at most 2 mm and 0.2 deg, problem 2 at most 3.5 mm (measured
    0.080 mm and 0.0028 deg; 6.3e-6 m); the estimate within 2 % of the true rod mass."""
    import json
    from pathlib import Path

    diagrams = Path(__file__).resolve().parents[1] / "diagrams"
    res = simulate(diagrams / f"vehicle_{problem}_robust.yaml").summary
    shipped = json.loads(
        (diagrams / "results" / f"vehicle_{problem}_robust" / "summary.json").read_text()
    )
    for key in ("position_error_tail_max_m", "rod_attitude_error_tail_max_deg", "estimated_m"):
        assert res[key] == pytest.approx(shipped[key], rel=1e-6), key
    assert res["rotor_saturated_fraction"] == shipped["rotor_saturated_fraction"] == 0.0
    assert abs(res["estimated_m"] - 0.3) < 0.02 * 0.3
    limit_m, limit_deg = {"manipulator": (2e-3, 0.2), "slung": (3.5e-3, None)}[problem]
    assert res["position_error_tail_max_m"] <= limit_m
    if limit_deg is not None:
        assert res["rod_attitude_error_tail_max_deg"] <= limit_deg
