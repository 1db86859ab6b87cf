"""The speed baseline (``bench/baseline.py``: a plain script, scipy DOP853 on one
CasADi closed-loop function, no Drake) reproduces ``rodlift simulate``'s metrics.

Independent route: a different integrator (DOP853 with dense output against
Drake's RK5 and CVODES) on a closed loop composed by hand in the script from the
model's public functions, not by the engines' composition."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from rodlift_drake.simulation import simulate

ROOT = Path(__file__).resolve().parents[1]
METRICS = (
    "position_error_tail_max_m",
    "position_error_final_m",
    "rod_attitude_error_tail_max_deg",
    "uav_attitude_error_tail_max_deg",
    "distance_x_final",
)
#: DOP853 at rtol 1e-9 is the least accurate of the three integrators: measured
#: 1.1e-3 relative on the nominal manipulator's UAV attitude tail (4e-7 degree).
RELATIVE = 3e-3


def _baseline():
    spec = importlib.util.spec_from_file_location("baseline", ROOT / "bench" / "baseline.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["baseline"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    "name",
    [
        "paper_manipulator_nominal",
        "paper_manipulator",
        pytest.param("paper_slung_nominal", marks=pytest.mark.slow),  # 12 s
        "paper_slung",
    ],
)
def test_baseline_gives_the_simulate_metrics(name):
    path = ROOT / "diagrams" / f"{name}.yaml"
    base = _baseline().baseline_metrics(path)
    ours = simulate(path).summary
    for key in METRICS:
        floor = 1e-7 if key.endswith("_deg") else 1e-9
        a, b = base[key], ours[key]
        assert (abs(a) < floor and abs(b) < floor) or abs(a - b) <= RELATIVE * abs(b), (key, a, b)
