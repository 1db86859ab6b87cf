"""A run that goes wrong stops by itself and says why: the guards of the scenario
schema, exit code 3, the partial logs kept, summary.json saying ``aborted``.

Independent route: each case is built so that one known physical quantity must
cross its limit (a destabilising gain, a tiny budget or limit); the test checks
the reason names that quantity, the stop time, and the files against the logs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rodlift_drake.cli import main as cli_main
from rodlift_drake.errors import EXIT_ABORTED, SimulationAborted
from rodlift_drake.simulation import simulate

DIVERGING = {
    "name": "diverging",
    "problem": "manipulator",
    "duration": 10.0,
    "gains": {"uav_attitude": {"kp": -3.0, "kd": -2.4}},  # an unstable attitude loop
}


def test_a_diverging_loop_stops_on_the_body_rate_guard(tmp_path, capsys):
    """Negative attitude gains spin the UAV up; the default body-rate guard stops the
    run long before its end, through the CLI with exit code 3, also with --quiet."""
    path = tmp_path / "diverging.yaml"
    path.write_text(json.dumps(DIVERGING))
    out = tmp_path / "out"
    assert cli_main(["simulate", str(path), "--out", str(out), "--quiet"]) == EXIT_ABORTED
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "a body turns at" in err[0] and "guards.max_body_rate_rad_s = 100" in err[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["aborted"].startswith("a body turns at")
    stop = summary["duration_s"]
    assert 0.5 < stop < 10.0 and summary["requested_duration_s"] == 10.0
    data = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
    assert abs(data[-1, 0] - stop) < 1e-9  # log.csv has 12 digits
    omega_uav = np.linalg.norm(data[:, 34:37], axis=1)  # columns Omega_x..z (t first)
    assert omega_uav[-1] >= 100.0 > omega_uav[-2]


@pytest.mark.parametrize(
    "guards,match",
    [
        ({"max_wall_s": 0.2}, r"wall-clock budget guards.max_wall_s = 0.2 s at t = "),
        ({"max_position_error_m": 1.0}, r"tracked point is .* m from its reference at t = 0 s"),
        ({"max_speed_m_s": 0.5}, r"a body moves at 0.5\d* m/s at t = "),
        ({"min_step_s": 0.0099}, r"step collapsed below guards.min_step_s = 0.0099 s"),
    ],
)
def test_each_guard_stops_the_run_with_its_reason(guards, match):
    """Limits set below what the paper scenario reaches: the paper's initial error is
    2.04 m, its speeds reach 1.6 m/s, its RK5 steps are about 8.7 ms."""
    scenario = {"problem": "manipulator", "duration": 20.0, "guards": guards}
    with pytest.raises(SimulationAborted, match=match) as err:
        simulate(scenario)
    res = err.value.result
    assert res.summary["aborted"] is not None and res.summary["duration_s"] < 20.0
    assert res.logs["x"].shape[1] == len(res.times) >= 1


def test_the_guards_do_not_trip_on_the_paper_runs():
    """The defaults are generous: the nominal slung run (tightest alignment, fastest
    UAV rates of the four paper runs) finishes."""
    res = simulate({"problem": "slung", "duration": 5.0})
    assert res.summary["aborted"] is None and res.summary["duration_s"] == 5.0
