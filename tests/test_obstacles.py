"""A scenario's ``obstacles`` and ``bodies``: the flown clearance in summary.json and
the collision guard, each against an independent route (named in each docstring)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rodlift_drake import simulate
from rodlift_drake.cli import main
from rodlift_drake.errors import ScenarioError, SimulationAborted
from rodlift_drake.scenario import load_scenario

HOVER = {
    "problem": "manipulator",
    "duration": 0.3,
    "reference": {"type": "hover", "position": [0.0, 0.0, 1.0]},
    "initial_state": {"type": "equilibrium"},
}
CIRCLE = {
    "problem": "manipulator",
    "duration": 1.5,
    "reference": {"type": "paper"},
    "initial_state": {"type": "equilibrium"},
}
#: a post the paper's circle passes at about t = 1 s: the hanging rod's lower half
#: sweeps through it, the UAV (0.5 m higher) passes above it
POST = {"min": [1.3, 1.3, -1.0], "max": [1.6, 1.6, 0.0]}


def test_hover_clearance_is_the_hand_computed_distance():
    """At rest on the equilibrium of a hover at p* = (0, 0, 1) the rod hangs along z from
    the joint P = (0, 0, 1.5) (l = 0.5 m above its centre) to (0, 0, 0.5); a wall whose
    face is x = 0.5 is 0.5 m from the rod's axis and from the UAV's centre, by hand:
    the rod 0.5 - 0.02 (its radius), the UAV 0.5 - 0.25 (its sphere). A floor box under
    the tip: 0.5 - 0.3 (its top) - 0.02, the rod's end the nearest point. The summary
    from the flown state, to 1e-9 m (at rest: measured 0)."""
    wall = {"min": [0.5, -1.0, 0.0], "max": [1.0, 1.0, 3.0]}
    res = simulate({**HOVER, "obstacles": [wall]})
    s = res.summary
    assert s["min_clearance_rod_m"] == pytest.approx(0.48, abs=1e-9)
    assert s["min_clearance_uav_m"] == pytest.approx(0.25, abs=1e-9)
    assert (s["min_clearance_body"], s["min_clearance_obstacle"]) == ("uav", 0)
    assert s["min_clearance_m"] == pytest.approx(0.25, abs=1e-9)
    assert s["min_clearance_point_m"] == pytest.approx([0.0, 0.0, 1.5], abs=1e-9)
    floor = {"min": [-1.0, -1.0, -0.5], "max": [1.0, 1.0, 0.3]}
    s = simulate({**HOVER, "obstacles": [wall, floor], "bodies": {"uav": {"radius_m": 0.1}}})
    s = s.summary
    assert (s["min_clearance_body"], s["min_clearance_obstacle"]) == ("rod", 1)
    assert s["min_clearance_m"] == pytest.approx(0.5 - 0.3 - 0.02, abs=1e-9)
    assert s["min_clearance_point_m"] == pytest.approx([0.0, 0.0, 0.5], abs=1e-6)
    assert s["min_clearance_uav_m"] == pytest.approx(0.5 - 0.1, abs=1e-9)


def _brute_force_clearance(x: np.ndarray, lo, hi, length=1.0, radius=0.02) -> np.ndarray:
    """The rod's clearance by sampling: 2001 points along the segment from P along -r e3,
    each point's distance to the box by clipping it into the box (outside) or the
    least distance to a face (inside): a different formula from the golden-section
    search of the exact distance."""
    joint, axis = x[12:15].T, x[[5, 8, 11]].T
    s = np.linspace(0.0, 1.0, 2001)
    q = joint[:, None, :] - length * s[None, :, None] * axis[:, None, :]
    outside = np.linalg.norm(q - np.clip(q, lo, hi), axis=-1)
    depth = np.minimum(q - lo, hi - q).min(axis=-1)
    d = np.where(outside > 0, outside, -np.maximum(depth, 0.0))
    return d.min(axis=1) - radius


@pytest.mark.parametrize("engine", ["diagram", "fused"])
def test_collision_stops_the_run_when_the_brute_force_distance_turns_negative(engine):
    """The same run without the post (obstacles do not act on the bodies) logged at 10 ms,
    the rod's clearance to the post by brute-force point sampling: the run with the post
    stops (SimulationAborted, exit 3) at most one log period after and not before the
    last log sample that was clear, naming the rod, obstacles.0 and the time. The
    diagram engine checks every integrator step (measured: stops at 1.016 s, the
    sampled clearance first negative at 1.02 s), the fused engine its log samples
    (stops at 1.02 s)."""
    free = simulate({**CIRCLE, "engine": engine})
    lo, hi = np.array(POST["min"]), np.array(POST["max"])
    brute = _brute_force_clearance(free.logs["x"], lo, hi)
    first_hit = int(np.flatnonzero(brute < 0)[0])
    with pytest.raises(SimulationAborted) as caught:
        simulate({**CIRCLE, "engine": engine, "obstacles": [POST]})
    res = caught.value.result
    t_stop = res.times[-1]
    assert free.times[first_hit - 1] < t_stop <= free.times[first_hit] + 1e-9
    why = res.summary["aborted"]
    assert why.startswith("the rod hit obstacles.0 at t = ")
    assert f"{t_stop:.6g} s" in why
    assert caught.value.exit_code == 3
    # the summary's least clearance is the stop's (negative, the rod on the post)
    assert res.summary["min_clearance_m"] < 0
    assert res.summary["min_clearance_t_s"] == pytest.approx(t_stop)


def test_min_clearance_guard_and_the_cli_exit_code(tmp_path):
    """guards.min_clearance_m = 0.3 m and a wall whose face is 0.5 m from the hovering
    UAV's centre: by hand the UAV's sphere is 0.25 m from it, within the 0.3 m, so the
    run stops at t = 0 naming the UAV; through ``rodlift simulate``: exit 3, the
    output set written with the reason."""
    import yaml

    wall = {"min": [0.5, -1.0, 0.0], "max": [1.0, 1.0, 3.0]}
    path = tmp_path / "near.yaml"
    path.write_text(
        yaml.safe_dump({**HOVER, "obstacles": [wall], "guards": {"min_clearance_m": 0.3}})
    )
    code = main(["simulate", str(path), "--out", str(tmp_path / "out"), "--quiet"])
    assert code == 3
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["aborted"].startswith("the UAV came within obstacles.0 at t = 0 s")
    assert summary["min_clearance_m"] == pytest.approx(0.25, abs=1e-9)


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        (
            {"obstacles": [{"min": [1.0, 0.0, 0.0], "max": [0.5, 1.0, 1.0]}]},
            r"obstacles\.0: min\[0\]",
        ),
        ({"obstacles": [{"min": [1.0, 0.0]}]}, r"obstacles\.0\.min"),
        ({"bodies": {"rod": {"radius_m": -0.01}}}, r"bodies\.rod\.radius_m"),
        ({"bodies": {"uav": {"radius_m": -1}}}, r"bodies\.uav\.radius_m"),
        ({"bodies": {"rod": {"length_m": 0.0}}}, r"bodies\.rod\.length_m"),
    ],
)
def test_bad_obstacles_name_the_key(changes, key):
    """Each malformed entry is refused with its key in the message (read directly)."""
    with pytest.raises(ScenarioError, match=key):
        load_scenario({**HOVER, **changes})


def test_no_obstacles_no_clearance_keys():
    """Without obstacles the summary has no clearance keys and the scenario none
    (``bodies`` alone changes nothing)."""
    sc = load_scenario({**HOVER, "bodies": {"rod": {"length_m": 2.0}}})
    assert sc.obstacles is None
    res = simulate({**HOVER, "duration": 0.05})
    assert not any(k.startswith("min_clearance") for k in res.summary)
