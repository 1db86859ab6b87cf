"""The estimates' second filter stage (``robust.estimation.smoothing``,
``rodlift_drake.model.laws.Smoothing``): it keeps the regressor identities (a nominal
run is still the paper controller's), the logged W stays the exact dV/dt while its
states move, and under sensor noise it removes most of the split's errors-in-the-
variables bias."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_robust import dV_dt_errors, nominal

from helpers import GUIDE_NOISE
from rodlift_drake.model.robust import RobustSpec, state_layout
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
SMOOTHED = {"integral": True, "estimation": {"smoothing": 20.0}}
NOISE = GUIDE_NOISE


def test_layout_and_switch():
    """The stage adds three states per smoothed signal, only with the estimate on and
    a positive bandwidth; 0 (the default) leaves the layout as it was."""
    assert "eta_Y_p" not in state_layout("slung", RobustSpec(True, True))
    smooth = state_layout("slung", RobustSpec(True, True, True))
    assert [n for n in smooth if n.startswith("eta_")] == [
        "eta_Y_p", "eta_Y_P", "eta_F", "eta_Y", "eta_Phi",
    ]  # fmt: skip
    assert sum(b - a for n, (a, b) in smooth.items() if n.startswith("eta_")) == 15
    assert load_scenario(nominal("manipulator", robust=SMOOTHED)).robust.smoothing
    off = {"integral": True, "estimation": {"smoothing": 0.0}}
    assert not load_scenario(nominal("manipulator", robust=off)).robust.smoothing


@pytest.mark.parametrize("problem", ["manipulator", pytest.param("slung", marks=pytest.mark.slow)])
def test_the_nominal_run_with_the_stage_is_the_paper_controllers(problem):
    """From the paper's start at rest with the constants right, the smoothed
    regressors obey the same identities (one linear filter on both sides): the run is
    the paper controller's (route: the scenario without robust parts). Measured 3 s:
    2.4e-12 (problem 1), 1.1e-10 (problem 2) in x (2.6e-12 and 4.4e-11 without it)."""
    base = nominal(problem, duration=3.0)
    plain = simulate(base)
    smoothed = simulate({**base, "robust": SMOOTHED})
    diff = np.abs(plain.logs["x"] - smoothed.logs["x"]).max()
    print(f"\n[smoothing, nominal] {problem}: |dx| {diff:.3g}")
    assert diff < 3e-10


def test_W_is_dV_dt_with_the_stage_moving():
    """Problem 1 with the stage's states moved off their start with the others:
    central differences of V along a SciPy integration against W, their O(h^2)
    error falling four-fold when h halves (measured 1.5e-3 at 2 ms, 3.8e-4 at 1 ms)."""
    errors = dV_dt_errors("manipulator", SMOOTHED)
    print(f"\n[smoothing, W] |dV/dt - W| {errors[0]:.3g} (2 ms), {errors[1]:.3g} (1 ms)")
    assert errors[1] < 1e-3 and errors[0] / errors[1] > 3.0


@pytest.mark.slow
def test_the_stage_removes_most_of_the_noise_bias():
    """Problem 2 on the 1.7 kg carrier (``vehicle_slung_robust.yaml``, the paper's
    mismatch, estimates only) at 250 Hz with 2 ms delay and the sensor noise of the
    conditions guide: without the stage the correlated noise of the rod's angular
    velocity in the split's regressor and residual drives m_hat to 0.476 kg (true
    0.3); with smoothing 20 1/s it ends at 0.321 kg and the position error falls from
    31.0 to 14.6 mm, whose mean, 9.5 mm, is the paper controller's own under the same
    noise with every constant right (9.3 mm mean, 11.1 mm max; route: that run).
    Measured values; asserted with margins of about a third."""
    data = load_scenario(DIAGRAMS / "vehicle_slung_robust.yaml").resolved
    data.update(control={"rate_hz": 250.0, "delay_s": 0.002}, sensors=NOISE)
    raw = simulate(data).summary
    smoothed = simulate({**data, "robust": {"estimation": {"smoothing": 20.0}}}).summary
    ideal = {k: v for k, v in data.items() if k not in ("robust", "controller_model")}
    floor = simulate(ideal).summary
    pos = "position_error_tail_max_m"
    print(f"\n[smoothing, noise] m_hat {raw['estimated_m']:.4f} -> {smoothed['estimated_m']:.4f}, "
          f"{raw[pos]:.4g} -> {smoothed[pos]:.4g} m, "
          f"mean {smoothed['position_error_tail_mean_m']:.4g}; paper, exact constants: "
          f"{floor['position_error_tail_mean_m']:.4g} mean")  # fmt: skip
    assert raw["estimated_m"] > 0.4  # the bias the stage is for
    assert abs(smoothed["estimated_m"] - 0.3) < 0.03
    assert smoothed["position_error_tail_max_m"] < 0.02 < raw["position_error_tail_max_m"]
    assert smoothed["position_error_tail_mean_m"] < 1.3 * floor["position_error_tail_mean_m"]
