"""The Meshcat animation (``output.animation: true``, ``rodlift plan``'s
animation.html) opened in headless Chromium (Playwright): the page's own three.js
scene read back and compared with the run (``browser_scene.open_scene``)."""

from __future__ import annotations

import numpy as np
import pytest
from browser_scene import in_view, open_scene

from rodlift_drake import simulate
from rodlift_drake.animation import FRAMES_PER_SECOND

#: the paper's circle for 2.5 s from its equilibrium, a post beside its path
RUN = {
    "problem": "manipulator",
    "duration": 2.5,
    "reference": {"type": "paper"},
    "initial_state": {"type": "equilibrium"},
    "obstacles": [{"min": [2.3, -0.2, -1.0], "max": [2.6, 0.2, 1.0]}],
    "output": {"animation": True},
}


def test_the_run_s_animation_in_a_browser(tmp_path):
    """In headless Chromium: no page errors; a drawn canvas (the screenshot's pixels
    spread, measured std 0.135 of 1); the scene holds the rod, the UAV with its rotors
    and clearance sphere, the obstacle, the path and the reference; the animation clip
    lasts the run (to one frame) and plays in real time (simulated over wall-clock
    time, measured 0.99 to 1.00); Meshcat's time slider spans the clip; at t = 0 the
    UAV, every vertex of the path and every corner of the obstacle are inside the
    camera's view, and the UAV is where the log puts it (its world position read from
    three.js, to 1e-6 m)."""
    res = simulate(RUN, out_dir=tmp_path / "run")
    html = tmp_path / "run" / "animation.html"
    assert "animation.html" in res.files
    scene = open_scene(html, tmp_path / "start.png")
    assert scene["errors"] == []
    assert scene["pixel_std"] > 0.05  # measured 0.135; a blank page is 0
    names = scene["names"]
    assert set(names) == {"rod", "uav", "obstacles", "path", "reference"}
    assert names["obstacles"] == ["0"]
    assert {"body", "rotor0", "sphere"} <= set(names["uav"])
    assert abs(scene["duration"] - RUN["duration"]) <= 1.0 / FRAMES_PER_SECOND + 1e-6
    assert scene["slider"] == pytest.approx([0.0, scene["duration"]])
    assert 0.8 < scene["rate"] < 1.25  # measured 1.00
    assert in_view(scene["uav_ndc"])
    assert len(scene["path_ndc"]) == len(res.times)
    assert all(in_view(v) for v in scene["path_ndc"])
    # the obstacle's box whole: its eight corners in view
    assert len(scene["obstacles_ndc"]) == 1 and len(scene["obstacles_ndc"][0]) == 8
    assert all(in_view(c) for c in scene["obstacles_ndc"][0])
    # three.js is y-up: the Drake world (z-up) is rotated into it by Meshcat's root
    x0 = res.logs["x"][12:15, 0]
    assert np.allclose(scene["uav_world"], [x0[0], x0[2], -x0[1]], atol=1e-6)
