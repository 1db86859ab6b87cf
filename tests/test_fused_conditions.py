"""The fused engine under flight conditions (control, sensors, wind) against the
Diagram engine.

Independent routes: the Diagram wires the Sensors, WindVelocity, Drag and
SampledController blocks in Drake and integrates them with Drake's RK5 at
integrator.accuracy 1e-10, its events timed by Drake's simulator; the fused engine
composes the model functions into one compiled segment map (RK4 between the
breakpoints it computes itself). The noise a sample reads and the wind a segment
sees are checked bit for bit against Drake's event handling (a probe Diagram) and
against the model's held-sample convention. The measured state and the drag are
checked against ``model.sensors.measure`` and ``model.wind.drag_forces``.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from helpers import GUIDE_NOISE, GUIDE_WIND, constrained_state
from rodlift_drake import engines
from rodlift_drake.engines.fused_conditions import (
    drake_periodic_times,
    log_times,
    measured_sx,
    noise_parts,
    schedule,
)
from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.forced import drag_function
from rodlift_drake.model.sensors import measure
from rodlift_drake.model.wind import drag_forces
from rodlift_drake.params import paper
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.sensors import Sensors

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
SENSORS, WIND = GUIDE_NOISE, GUIDE_WIND


def _scenario(name: str, **keys):
    return load_scenario(DIAGRAMS / f"{name}.yaml").replace(**keys)


def _engines(sc) -> tuple:
    return engines.run(sc.replace(engine="fused")), engines.run(sc.replace(engine="diagram"))


def _gaps(fused, diagram) -> dict[str, float]:
    assert fused.aborted is None and diagram.aborted is None
    assert np.array_equal(fused.times, diagram.times)
    gaps = {"x": float(np.max(np.abs(fused.x - diagram.x)))}
    if fused.xi is not None:
        gaps["xi"] = float(np.max(np.abs(fused.xi - diagram.xi)))
    if fused.motors is not None:
        gaps["motors"] = float(np.max(np.abs(fused.motors - diagram.motors)))
    assert (fused.held is None) == (diagram.held is None)
    for key in fused.held or {}:
        gaps[key] = float(np.max(np.abs(fused.held[key] - diagram.held[key])))
    print(gaps)
    return gaps


def test_measurement_is_model_sensors_measure():
    """x_meas of the compiled loop (offsets and rotations read from
    ``model.sensors.measure`` at the identity state, applied symbolically) against
    ``measure`` itself at random constrained states and noise samples."""
    rng = np.random.default_rng(4)
    x, parts = ca.SX.sym("x", 36), ca.SX.sym("parts", 36)
    fn = ca.Function("m", [x, parts], [measured_sx(x, parts)])
    worst = 0.0
    for _ in range(20):
        state = constrained_state(paper("manipulator"), rng)
        noise = rng.standard_normal(24) * 0.05
        got = np.asarray(fn(state, noise_parts(noise[None, :])[:, 0])).ravel()
        worst = max(worst, float(np.max(np.abs(got - measure(state, noise)))))
    assert worst <= 1e-15  # measured 1.1e-16 (a 3x3 product's rounding)


def test_drag_function_is_model_wind_drag():
    """The symbolic drag against ``model.wind.drag_forces`` at random states and winds."""
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(20):
        x, w = rng.standard_normal(36) * 3, rng.standard_normal(3) * 5
        got = np.asarray(drag_function()(x, w, 1.2, 0.04, 0.01)).ravel()
        worst = max(worst, float(np.max(np.abs(got - drag_forces(x, w, 1.2, 0.04, 0.01)))))
    assert worst <= 1e-15  # measured 0 (the same operations)


class _Probe(LeafSystem):
    """Records its input at the times of its own periodic event (period, offset)."""

    def __init__(self, period: float, offset: float):
        super().__init__()
        self.seen: list[tuple[float, np.ndarray]] = []
        self._in = self.DeclareVectorInputPort("in", 36)
        self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period, offset, self._record)

    def _record(self, context, state) -> EventStatus:
        self.seen.append((context.get_time(), self._in.Eval(context).copy()))
        return EventStatus.Succeeded()


def test_noise_at_samples_is_drakes():
    """The noise each controller sample reads, bit for bit, as Drake's simulator
    delivers it: a probe with the controller's periodic event reads a Sensors block
    whose input is the identity state (so x_meas is the noise's parts) over 1 s at
    250 Hz against 1 kHz noise, where Drake's event times put some noise updates one
    rounding before a sample (the sample then reads the new noise)."""
    sc = _scenario("paper_manipulator", duration=1.0, control={"rate_hz": 250}, sensors=SENSORS)
    identity = np.zeros(36)
    identity[[3, 7, 11, 15, 19, 23]] = 1.0
    b = DiagramBuilder()
    src = b.AddSystem(ConstantVectorSource(identity))
    sensors = b.AddSystem(Sensors(sc.sensors))
    probe = b.AddSystem(_Probe(sc.control.period, sc.control.period))
    b.Connect(src.get_output_port(), sensors.GetInputPort("x"))
    b.Connect(sensors.GetOutputPort("x_meas"), probe.GetInputPort("in"))
    sim = Simulator(b.Build())
    sim.AdvanceTo(1.0)
    sim.AdvancePendingEvents()
    times = np.array([t for t, _ in probe.seen])
    plan = schedule(sc, log_times(sc.duration, sc.log_period))
    at = plan.ends[plan.sample]
    # (a breakpoint is the latest of the event times within 1e-12 of each other)
    assert times.shape == at.shape and np.max(np.abs(times - at)) <= 1e-12
    seen = np.array([m for _, m in probe.seen]).T
    # the probe sees x_meas of the identity: the parts it implies, exactly
    implied = np.vstack(
        [seen[np.r_[0:3, 12:15, 24:27, 30:33, 27:30, 33:36]], seen[3:12], seen[15:24]]
    )
    assert np.array_equal(implied, plan.noise[:, plan.sample])
    # and the one-rounding-early updates are there: some samples read the noise the
    # held-sample convention gives the instant after the sample
    late = np.searchsorted(drake_periodic_times(1e-3, 1e-3, 1.1), at, side="left")
    assert np.any(late != np.round(at * 1000).astype(int) - 1)


def test_wind_and_noise_over_segments_are_the_models():
    """The wind each segment sees and (without control) the noise, bit for bit, are
    ``Wind.velocity`` and the samples of ``SensorNoise.index`` at the segment's
    midpoint (the model's held-sample convention)."""
    sc = _scenario("paper_manipulator", duration=1.0, sensors=SENSORS, wind=WIND)
    plan = schedule(sc, log_times(sc.duration, sc.log_period))
    mid = 0.5 * (plan.ends + np.concatenate([[0.0], plan.ends[:-1]]))
    assert np.array_equal(plan.wind, sc.wind.velocity(mid))
    assert np.array_equal(plan.noise, noise_parts(sc.sensors.samples(sc.sensors.index(mid))))


def test_sampled_noise_wind_against_diagram():
    """Problem 1, 250 Hz with 2 ms of delay, sensor noise and light turbulence, 0.5 s:
    the plant state and the commands in force against the Diagram; the logs' meas.*
    and wind columns and the summary's seeds."""
    sc = _scenario(
        "paper_manipulator",
        duration=0.5,
        control={"rate_hz": 250, "delay_s": 0.002},
        sensors=SENSORS,
        wind=WIND,
    )
    fused, diagram = simulate(sc, engine="fused"), simulate(sc, engine="diagram")
    assert np.array_equal(fused.times, diagram.times)
    gap = float(np.max(np.abs(fused.logs["x"] - diagram.logs["x"])))
    u_gap = float(np.max(np.abs(fused.logs["u"] - diagram.logs["u"])))
    print(f"x {gap:.3g}, u {u_gap:.3g}")
    assert gap <= 1e-10  # measured 1.0e-11 (2.3e-11 over 1 s)
    assert u_gap <= 1e-10  # measured 1.1e-11
    assert np.array_equal(fused.logs["wind"], diagram.logs["wind"])
    assert float(np.max(np.abs(fused.logs["meas"] - diagram.logs["meas"]))) <= 1e-10
    assert fused.summary["seeds"] == diagram.summary["seeds"] == {"sensors": 7, "wind": 3}


def test_continuous_noise_wind_against_diagram():
    """The continuous controller on held noise, in light turbulence, 0.3 s."""
    sc = _scenario("paper_manipulator", duration=0.3, sensors=SENSORS, wind=WIND)
    gaps = _gaps(*_engines(sc))
    assert gaps["x"] <= 2e-14  # measured 2.3e-15 (wind alone over 1 s: 5.2e-12)


def test_predictor_refused():
    """The delay predictor is the Diagram's only: refused naming the key."""
    with pytest.raises(ScenarioError, match="control.predict"):
        _scenario("paper_manipulator", engine="fused", control={"rate_hz": 250, "predict": True})


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "keys", "tolerance"),
    [
        # measured 1.2e-11, 1.0e-11 (1 s)
        ("paper_manipulator", {"control": {"rate_hz": 100, "delay_s": 0.013}}, 1e-10),
        ("paper_manipulator", {"control": {"rate_hz": 250, "hold": "first"}}, 1e-10),
        # measured 4.7e-11 (x), 1.9e-11 (xi)
        (
            "paper_manipulator_robust",
            {"control": {"rate_hz": 250, "delay_s": 0.002}, "sensors": SENSORS},
            2e-10,
        ),
        # measured 4.6e-9 (x), 8.3e-9 (rotor commands): the Diagram's own error at
        # accuracy 1e-10 (with the Diagram at 1e-12: 3.5e-10; the fused run's own
        # step error, against steps four times shorter: 4.1e-10)
        (
            "vehicle_manipulator_robust",
            {"control": {"rate_hz": 250, "delay_s": 0.002}, "sensors": SENSORS, "wind": WIND},
            2e-8,
        ),
        # measured 1.1e-11 (x), 1.7e-11 (u)
        (
            "paper_slung",
            {"control": {"rate_hz": 250, "delay_s": 0.002}, "sensors": SENSORS, "wind": WIND},
            1e-10,
        ),
        # measured (0.5 s) 4.2e-11 (x), 1.4e-11 (xi), 5.4e-11 (motors); with the
        # continuous controller on the 1 kHz noise, the Diagram's error-controlled
        # step collapses at 0.44 s on this vehicle with the observer-based controller
        (
            "vehicle_slung_robust",
            {"control": {"rate_hz": 250, "delay_s": 0.002}, "sensors": SENSORS, "wind": WIND},
            2e-10,
        ),
    ],
)
def test_engines_agree(name, keys, tolerance):
    """Each part on 1 s runs (0.5 s for problem 2 with the vehicle): the fused engine
    against the Diagram, state, controller state, motors and commands in force."""
    duration = 0.5 if name == "vehicle_slung_robust" else 1.0
    gaps = _gaps(*_engines(_scenario(name, duration=duration, **keys)))
    assert max(gaps.values()) <= tolerance
