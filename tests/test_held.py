"""The laws holding the position observer's estimate through a filter
(``robust.integral.held_bandwidth``, the block ``z_h``; ``laws.thrust_propelled``):
off by default; on, a nominal run is still the paper controller's, W stays the exact
dV/dt and the stated certificate exact, a steady wind is still absorbed, and the
sampled controller with the delay predictor meets problem 1's target again."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_robust import _perturbed_run, dV_dt_errors, nominal

from helpers import GUIDE_NOISE
from rodlift_drake.model.robust import RobustSpec, state_layout
from rodlift_drake.params import paper
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
HELD = {"integral": {"held_bandwidth": 0.5}}
NOISE = GUIDE_NOISE


def test_layout_and_switch():
    """z_h (3 states) only with the integral on and a positive bandwidth."""
    assert "z_h" not in state_layout("manipulator", RobustSpec(True, False))
    assert state_layout("slung", RobustSpec(True, False, False, True))["z_h"] == (6, 9)
    assert load_scenario(nominal("manipulator", robust=HELD)).robust.held
    assert not load_scenario(nominal("manipulator", robust={"integral": True})).robust.held


def test_the_nominal_run_is_still_the_paper_controllers():
    """With the constants right the observer sees nothing and z_h stays 0 (route: the
    scenario without robust parts; measured 3 s: 1.9e-12 in x)."""
    base = nominal("manipulator", duration=3.0)
    plain = simulate(base)
    held = simulate({**base, "robust": {**HELD, "estimation": True}})
    diff = np.abs(plain.logs["x"] - held.logs["x"]).max()
    print(f"\n[held, nominal] |dx| {diff:.3g}")
    assert diff < 1e-10


def test_W_and_the_certificate_with_z_h_moving():
    """Problem 1, the observers with z_h, their states moved off their start: the
    stated W (the laws' certificate moved from their flow, where v' carries z_h, to
    the model's) equals the exact W (measured 4.8e-16 relative), and the exact W is
    dV/dt by central differences, O(h^2) (measured 1.6e-5 at 2 ms, 4.0e-6 at 1 ms)."""
    _, W, stated, _ = _perturbed_run("manipulator", HELD, 1e-2)
    worst = np.abs(stated - W).max() / max(1.0, np.abs(W).max())
    errors = dV_dt_errors("manipulator", HELD)
    print(f"\n[held, W] stated {worst:.3g} rel; |dV/dt - W| {errors[0]:.3g}, {errors[1]:.3g}")
    assert worst < 3e-15
    assert errors[1] < 1.5e-5 and errors[0] / errors[1] > 3.0


def test_a_steady_wind_is_still_absorbed():
    """Problem 1's hover in a 3 m/s wind with drag (as ``test_wind``), the observers
    with z_h at 0.5 1/s: at rest on the reference after 30 s (measured 8.2e-7 m), the
    UAV at the tilt the drag formula asks for."""
    path = DIAGRAMS / "hover_manipulator_nominal.yaml"
    data = {**load_scenario(path).resolved, "engine": "fused", "duration": 30.0}
    wind = {"mean_m_s": [3.0, 0.0, 0.0], "drag": {"uav_m2": 0.04, "rod_m2": 0.01}}
    summary = simulate({**data, "wind": wind, "robust": HELD}).summary
    c = paper("manipulator")
    tilt = math.degrees(math.atan(0.5 * 1.225 * 0.05 * 9.0 / ((c.m + c.M) * c.g)))
    print(f"\n[held, wind] {summary['position_error_tail_max_m']:.3g} m")
    assert summary["position_error_tail_max_m"] < 3e-6
    assert summary["uav_attitude_error_tail_max_deg"] == pytest.approx(tilt, abs=1e-4)


@pytest.mark.slow
def test_the_sampled_target_with_the_predictor():
    """Problem 1 on the 1.7 kg carrier under the paper's mismatch at 250 Hz with 2 ms
    delay, the delay predictor and the conditions guide's sensor noise, diagram
    engine: within the 5 mm and 0.5 deg target over the last 2 s with z_h at 0.5 1/s
    (measured 4.78 mm, 4.23 mm mean, 0.087 deg), where the laws that hold the
    estimate at once miss it (18.45 mm; route: that run)."""
    data = load_scenario(DIAGRAMS / "vehicle_manipulator_robust.yaml").resolved
    data.update(
        engine="diagram",
        control={"rate_hz": 250.0, "delay_s": 0.002, "predict": True},
        sensors=NOISE,
    )
    at_once = simulate(data).summary
    held = simulate({**data, "robust": {**HELD, "estimation": True}}).summary
    pos, rod = "position_error_tail_max_m", "rod_attitude_error_tail_max_deg"
    print(f"\n[held, sampled] {at_once[pos]:.4g} -> {held[pos]:.4g} m, {held[rod]:.3g} deg")
    assert held[pos] < 0.005 and held[rod] < 0.5
    assert at_once[pos] > 0.01
