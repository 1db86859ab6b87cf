"""The scenario schema: every key the loader accepts is documented, and the
documented keys are exactly those the loader accepts.

Independent route: the loader's behaviour on files built from the reference rows
(``rodlift_drake.schema.reference_rows``, what the documentation shows): each
documented key, set to its resolved value, loads; an undocumented key next to it
is refused with the section named."""

from __future__ import annotations

import numpy as np
import pytest

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.problems import problem_of
from rodlift_drake.scenario import load_scenario
from rodlift_drake.scenario_schema import SCHEMA
from rodlift_drake.schema import Dotted, reference_rows

ROWS = reference_rows(SCHEMA)
ESTIMATOR_NOISE = ("position_m", "velocity_m_s", "attitude_rad", "body_rate_rad_s")


def test_every_key_has_a_type_a_default_and_a_meaning():
    assert len(ROWS) > 60
    for row in ROWS:
        assert row["meaning"] and row["type"] and row["default"], row


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_each_documented_key_loads_and_neighbours_are_refused(problem, tmp_path):
    base = load_scenario({"problem": problem, "duration": 2.0}).resolved
    axis = {"r": [0.0, 0.0, 1.0]} if problem_of(problem).has_axis_reference else {}
    samples = tmp_path / "samples.csv"  # a slow line, 3 s of samples
    samples.write_text(
        "t,p_x,p_y,p_z,r_x,r_y,r_z\n"
        + "".join(f"{0.01 * i},{0.001 * i},0,1,0,0,1\n" for i in range(301))
    )
    for row in ROWS:
        key, variant = row["key"], row["variant"]
        if key.endswith(".type") or key in ("problem", "duration"):
            continue
        data = {"problem": problem, "duration": 2.0}
        section = key.rsplit(".", 1)[0] if "." in key else ""
        if variant == "optional":  # a key of a section that is absent unless given
            if key.startswith("vehicle.joint") and problem == "slung":
                continue  # problem 2 has no joint motor (refused: test_vehicle)
            top = key.split(".")[0]  # vehicle, sensors, wind
            data[top] = {"joint": {}} if key.startswith("vehicle.joint") else {}
            if top == "estimator":  # it needs a sampled controller and its deviations
                data["control"] = {}
                data["estimator"] = {"noise": dict.fromkeys(ESTIMATOR_NOISE, 0.01)}
        elif variant:  # a key of one `type` of a variant section
            data[section.split(".")[0]] = {"type": variant.removeprefix("type ")}
            if variant == "type full":  # its one key is required
                data["initial_state"]["x"] = load_scenario(base).x0.tolist()
            if variant == "type bspline":  # its order, span and points are required
                data["reference"].update(order=8, span=[0.0, 3.0])
                data["reference"]["control_points"] = [{"p": [0.0, 0.0, 1.0], **axis}] * 8
            if variant == "type samples":  # its file is required
                data["reference"]["file"] = str(samples)
            if variant == "type waypoints":  # its points are required
                data["reference"]["points"] = [
                    {"t": 0.0, "p": [0.0, 0.0, 0.0], **axis},
                    {"t": 1.0, "p": [0.1, 0.0, 0.0]},
                ]
        value = Dotted(load_scenario(data).resolved if variant else base).get(key)
        Dotted(data).set(key, value)
        load_scenario(data)
        if section:
            Dotted(data).set(f"{section}.not_a_key", 1)
            with pytest.raises(ScenarioError, match=r"unknown key\(s\) \['not_a_key'\]"):
                load_scenario(data)


def test_a_scenario_is_immutable_and_its_resolved_view_cannot_go_stale():
    """Independent route: the mapping a changed copy reports is compared with the keys
    the change named, and each mutation path is tried by hand."""
    import dataclasses

    sc = load_scenario({"problem": "slung", "duration": 2.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.duration = 3.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        sc.x0[0] = 1.0
    with pytest.raises(ScenarioError, match=r"scenario.replace\(key=value\)"):
        dataclasses.replace(sc, engine="fused")
    view = sc.resolved
    view["engine"] = "fused"
    assert sc.resolved["engine"] == "diagram"  # a copy: the scenario did not change
    fused = sc.replace(engine="fused", duration=3.0)
    assert (fused.engine, fused.duration) == ("fused", 3.0)
    assert fused.resolved["engine"] == "fused" and fused.resolved["duration"] == 3.0
    assert (sc.engine, sc.duration) == ("diagram", 2.0)
    with pytest.raises(ScenarioError, match="engine"):
        sc.replace(engine="warp")


def test_rest_initial_states_place_the_bodies_as_asked():
    """Independent route: the joint constraint P = p + l r e3 and the rest conditions,
    checked on the state a tilted ``paper`` initial state builds (rod at the origin,
    r e3 and R e3 at the stated tilt, every velocity zero)."""
    import math

    data = {
        "problem": "manipulator",
        "duration": 1.0,
        "initial_state": {"type": "paper", "rod_tilt_deg": 30.0, "uav_tilt_deg": 10.0},
    }
    sc = load_scenario(data)
    x, prm = sc.x0, sc.plant_params
    r, n = x[3:12].reshape(3, 3)[:, 2], x[15:24].reshape(3, 3)[:, 2]
    assert np.allclose(x[0:3], 0.0, atol=1e-15)
    # P = p + l r e3 with p = 0: the same product l r, up to an ulp of l |r| <= 0.5 (rtol=0:
    # allclose's default 1e-5 would rule)
    assert np.allclose(x[12:15], prm.l * r, rtol=0, atol=1e-15)
    assert math.degrees(math.acos(r[2])) == pytest.approx(30.0, abs=1e-12)
    assert math.degrees(math.acos(n[2])) == pytest.approx(10.0, abs=1e-12)
    assert np.all(x[24:36] == 0.0)
