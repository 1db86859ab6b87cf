"""The FMUs under a scenario's flight conditions: the controller FMU of a sampled
controller (``control``) steps at the controller period by default and says so; the
plant FMU takes a mean wind's drag; what the FMUs do not model is refused naming the
key (a sampled robust controller is exported: tests/test_fmu_sampled_robust.py).

Independent route: the Diagram engine's sampled-data loop (SampledController at
250 Hz without delay, Drake's RK5), against the plant and controller FMUs
co-simulated in fmpy at the controller FMU's default step (the controller computes
u from x at each communication point, the master holds it over the step: the
sampled-data loop; the plant FMU integrates by RK4 in 1 ms substeps).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from helpers import GUIDE_NOISE, require_tool
from rodlift_drake.errors import ScenarioError
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_fmu.build import controller_spec, controller_step, export_fmu
from rodlift_fmu.ssp import export_ssp

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
SENSORS = {"seed": 1, "position_m": 0.001}
WIND = {"mean_m_s": [3.0, 0.0, 0.0], "drag": {"uav_m2": 0.04, "rod_m2": 0.01}}


def _scenario(name: str = "paper_manipulator_nominal", **keys):
    return load_scenario(DIAGRAMS / f"{name}.yaml").replace(**keys)


@pytest.mark.parametrize(
    ("component", "name", "keys", "named"),
    [
        ("controller", "paper_manipulator_nominal", {"sensors": SENSORS}, "sensors"),
        (
            "controller",
            "paper_manipulator_nominal",
            {"control": {"rate_hz": 250}, "sensors": GUIDE_NOISE, "estimator": {}},
            "estimator",
        ),
        (
            "controller",
            "paper_manipulator_nominal",
            {"control": {"rate_hz": 250, "delay_s": 0.002}},
            "control.delay_s",
        ),
        (
            "controller",
            "paper_manipulator_nominal",
            {"control": {"rate_hz": 250, "hold": "first"}},
            "control.hold",
        ),
        (
            "controller",
            "paper_manipulator_nominal",
            {"control": {"rate_hz": 250, "predict": True}},
            "control.predict",
        ),
        (
            "plant",
            "paper_manipulator_nominal",
            {"wind": {**WIND, "turbulence": "light"}},
            "wind.turbulence",
        ),
        ("plant", "vehicle_manipulator_robust", {"wind": WIND}, "wind:"),
    ],
)
def test_refused(component, name, keys, named, tmp_path):
    """What an FMU does not model: ScenarioError naming the key, nothing written."""
    out = tmp_path / "x.fmu"
    with pytest.raises(ScenarioError, match=named.replace(".", r"\.")):
        export_fmu(_scenario(name, **keys), out, component)
    assert not out.exists()


def test_what_a_component_does_not_see_is_not_refused():
    """The controller does not see the wind, the plant neither the sensors nor the
    sampling: their specs build (the controller's default step is the period)."""
    sc = _scenario(wind=WIND, control={"rate_hz": 250})
    assert "250 Hz" in controller_spec(sc).description
    assert controller_step(_scenario()) == 1e-3  # the default without control
    assert controller_step(sc) == 1.0 / 250


@pytest.mark.slow
def test_sampled_controller_fmu_in_fmpy_against_diagram(tmp_path):
    """The controller FMU of a 250 Hz controller: its DefaultExperiment stepSize is
    the period and its description says so (the SSP's default step too); plant +
    controller in fmpy at that step against the Diagram's sampled loop over 1 s."""
    require_tool("fmpy", "the fmpy master", module=True)
    from rodlift_fmu import cosim

    sc = _scenario(duration=1.0, control={"rate_hz": 250})
    ctrl = export_fmu(sc, tmp_path / "controller.fmu", "controller")
    plant = export_fmu(sc, tmp_path / "plant.fmu", "plant")
    with zipfile.ZipFile(ctrl) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    step = float(root.find("DefaultExperiment").get("stepSize"))
    assert step == 0.004
    assert "Co-Simulation step defaults to the controller period 0.004 s" in root.get("description")
    ssp = export_ssp(sc, tmp_path / "loop.ssp")  # its default experiment: the same step
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(tmp_path / "ssp")
    assert cosim.ssp_experiment(tmp_path / "ssp")[1] == 0.004
    result = cosim.cosimulate(plant, ctrl, "fmpy", 1.0, step, 5)  # x every 20 ms
    drake = simulate(sc, engine="diagram")
    common = np.isin(np.round(drake.times, 9), np.round(result.times, 9))
    assert common.sum() == len(result.times)
    gap = float(np.max(np.abs(result.x - drake.logs["x"][:, common])))
    print(f"max |x_fmpy - x_diagram| = {gap:.3g}")
    assert gap <= 1e-11  # measured 1.3e-12


@pytest.mark.slow
def test_plant_fmu_with_mean_wind_in_fmpy_against_diagram(tmp_path):
    """The plant FMU with a 3 m/s mean wind's drag (parameters wind.*) and the 250 Hz
    controller FMU in fmpy against the Diagram's sampled loop in the same wind, 1 s."""
    require_tool("fmpy", "the fmpy master", module=True)
    from rodlift_fmu import cosim

    sc = _scenario(duration=1.0, control={"rate_hz": 250}, wind=WIND)
    ctrl = export_fmu(sc, tmp_path / "controller.fmu", "controller")
    plant = export_fmu(sc, tmp_path / "plant.fmu", "plant")
    with zipfile.ZipFile(plant) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    names = {v.get("name"): v for v in root.iter("ScalarVariable")}
    assert float(names["wind.mean_x"].find("Real").get("start")) == 3.0
    assert "mean wind" in root.get("description")
    result = cosim.cosimulate(plant, ctrl, "fmpy", 1.0, 0.004, 5)
    drake = simulate(sc, engine="diagram")
    common = np.isin(np.round(drake.times, 9), np.round(result.times, 9))
    gap = float(np.max(np.abs(result.x - drake.logs["x"][:, common])))
    still = simulate(sc.replace(wind=None), engine="diagram")
    effect = float(np.max(np.abs(still.logs["x"] - drake.logs["x"])))
    print(f"max |x_fmpy - x_diagram| = {gap:.3g}; the wind's effect {effect:.3g}")
    assert effect > 1e-3  # the drag matters over the second
    assert gap <= 1e-11  # measured 1.3e-12
