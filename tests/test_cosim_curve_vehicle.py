"""A curve reference with a ``vehicle`` section in the FMUs: problem 1 through the
waypoints of ``diagrams/waypoints_manipulator.yaml`` (cut to 3 s: the hold before the
first point at 1 s, the break there, the piece [1, 4] s) flown by the
``carrier_1_7kg`` preset (8.5 N rotors, 30 ms motor lag with its compensation, whose
lead needs the curve's jet one order higher: p*, r* to the 5th derivative, a 2 N m
joint motor). The controller FMU ends in the allocation and the lag compensation
with the curve as its built-in reference, the plant FMU starts with the motors.

Independent routes, the Drake Diagram of the same scenario
(``ClosedLoopConfig`` -> ``build_closed_loop``: FlatnessReference, Controller,
InputTransform, LagCompensation, Allocation, Rotors, Plant):
- the controller FMU's outputs (u, rotor_command, joint_torque, rotor_saturated) at a
  state, the rotors' thrusts and a time, against the Diagram's blocks' outputs at the
  same point: on the Diagram run's own trajectory (the allocation inside its limits)
  and at random states (it gives way), in the hold, at the break and in the pieces;
- the Model Exchange loop of both FMUs (fmpy's CVode) against the Diagram run (RK5),
  and ``rodlift cosim``'s summary.json against ``simulate``'s, vehicle entries too;
- ``rodlift export-ssp`` + ``rodlift cosim`` in ecos and fmpy (co-simulation: the
  first-order bound, halving the step halves the deviation), and problem 2's waypoints
  (degree 13, the jet to order 7) with the vehicle, Model Exchange against the Diagram.

The FMUs are built once for the module at -O0 (the optimisation level does not change
what the code computes); the builds take 10-20 s, so the whole module is a slow test
(the fast suite checks the vehicle's FMUs on the family, tests/test_fmu_vehicle.py, and
the curve's, tests/test_cosim_curve.py).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from fmu_helpers import built_fmu, scenario
from helpers import random_state, require_tool
from rodlift_drake.cli import main
from rodlift_drake.model.embedding import state_to_internal
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.diagram import build_closed_loop
from rodlift_fmu import cosim
from rodlift_fmu.access import FmuInstance
from rodlift_fmu.build import curve_reference

pytestmark = pytest.mark.slow  # the FMU builds (module docstring)

DURATION = 3.0
VEHICLE = {"preset": "carrier_1_7kg"}
#: the controller FMU against the Diagram's blocks at one point, relative to
#: max(1, |outputs|): measured 4.1e-13 (the pieces' Taylor polynomials against the
#: curve's own evaluation)
POINT_TOL = 1.5e-12
#: the Model Exchange loop against the Diagram (both integrators at 1e-10) over 3 s:
#: measured 1.9e-8 (x), 2.3e-8 N (the rotors' thrusts), 2.9e-9 m (the summary's errors)
ME_TOL = 1e-7
#: the summary's attitude errors (tail max): measured 8.1e-8 deg (the UAV's)
ANGLE_ME_TOL = 4e-7
#: co-simulation (ecos: Jacobi, fmpy: Gauss-Seidel) against ``simulate``: the
#: first-order bound max |e_h - e_Drake| <= C h, measured C = 1.11 m/s (ecos) and
#: 0.124 m/s (fmpy) at 1 ms (halving h: ratios 2.06 and 2.00)
C_TOL = {"ecos": 3.5, "fmpy": 0.4}  # m/s
#: the same for the summary's vehicle entries (N/s, N m/s): measured at 1 ms 2.2e-3 N
#: (ecos; the thrusts' largest) and 9.1e-4 N (fmpy), the joint torque's 4.6e-4 and
#: 3.3e-4 N m, the share of saturated samples 0 in both runs and in Drake's
THRUST_TOL = {"ecos": 7.0, "fmpy": 3.0}
VEHICLE_ENTRIES = (
    "rotor_thrust_max_N",
    "rotor_thrust_min_N",
    "rotor_saturated_fraction",
    "joint_torque_max_Nm",
)
CONTROLLER_OUTPUTS = ("u", "rotor_command", "joint_torque", "rotor_saturated")


def _data(name: str = "waypoints_manipulator") -> dict:
    return scenario(name, duration=DURATION, vehicle=VEHICLE)


@pytest.fixture(scope="module")
def loop():
    data = _data()
    return {
        "data": data,
        "sc": load_scenario(data),
        "controller": built_fmu(data, "controller", opt="-O0"),
        "plant": built_fmu(data, "plant", opt="-O0"),
        "diagram": simulate(data),
    }


class DiagramPoint:
    """The Diagram's blocks at one point: time t, the plant's internal state z (from a
    state x) and the rotors' thrusts f; the controller's outputs as the FMU names them."""

    def __init__(self, sc):
        self.sc = sc
        self.diagram = build_closed_loop(sc.closed_loop_config(), with_loggers=False).diagram
        self.ctx = self.diagram.CreateDefaultContext()
        self.blocks = {
            n: self.diagram.GetSubsystemByName(n)
            for n in ("plant", "rotors", "allocation", "input_transform")
        }

    def _port(self, block: str, port: str) -> np.ndarray:
        system = self.blocks[block]
        return np.asarray(system.GetOutputPort(port).Eval(system.GetMyContextFromRoot(self.ctx)))

    def at(self, t: float, x: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the plant's x at that z, the outputs u, rotor commands, tau_m, saturated)."""
        self.ctx.SetTime(t)
        plant = self.blocks["plant"].GetMyMutableContextFromRoot(self.ctx)
        plant.SetContinuousState(state_to_internal(x, self.sc.plant_params.l))
        self.blocks["rotors"].GetMyMutableContextFromRoot(self.ctx).SetContinuousState(f)
        outs = [self._port("input_transform", "u")]
        outs += [self._port("allocation", p) for p in ("rotor_command", "tau_m", "saturated")]
        return self._port("plant", "x"), np.concatenate(outs)


def test_controller_fmu_equals_the_diagram_blocks_at_a_point(loop):
    """The controller FMU (Model Exchange, its built-in curve, FMI 2.0) against the
    Diagram's InputTransform and Allocation (led by the LagCompensation) at the same
    time, state and rotor thrusts: on the Diagram run's trajectory (inside the rotor
    limits) and at random states and thrusts (the allocation gives way), at times in
    the hold before the curve, at its first break, in its pieces and after it; and the
    plant FMU's input start values are the Diagram's commands at t = 0."""
    sc, run = loop["sc"], loop["diagram"]
    point = DiagramPoint(sc)
    rng = np.random.default_rng(4)
    cases = [
        (float(run.times[k]), run.logs["x"][:, k], run.logs["rotor_thrust"][:, k])
        for k in (0, 50, 100, 101, 180, 300)  # 0, 0.5 s, the break 1 s, 1.01, 1.8, 3 s
    ]
    for t in (0.4, 1.0, 2.5, 4.0, 5.3, 7.7, 9.0, 11.0):  # the holds and every piece
        x = random_state(sc.problem, sc.controller_params, rng)
        cases.append((t, x, rng.uniform(1.0, 7.5, 4)))
    worst, saturated = 0.0, 0
    with FmuInstance(loop["controller"], "me", "c") as c:
        c.start()
        for t, x, f in cases:
            x_drake, want = point.at(t, x, f)
            c.set_time(t)
            c.set("x", x_drake)
            c.set("rotor_thrust", f)
            got = np.concatenate([c.get(n) for n in CONTROLLER_OUTPUTS])
            worst = max(worst, float(np.max(np.abs(got - want)) / max(1.0, np.abs(want).max())))
            saturated += int(want[-1] > 0.5)
    print(f"\ncontroller FMU vs the Diagram's blocks: {worst:.3g} ({saturated} of {len(cases)} "
          "saturated)")  # fmt: skip
    assert worst <= POINT_TOL
    assert 4 <= saturated <= len(cases) - 6  # both pieces of the allocation (measured 7 of 14)
    with FmuInstance(loop["plant"], "me", "p") as p:
        start = np.array(p.port("rotor_command").start + p.port("joint_torque").start)
    want = np.concatenate([run.logs["rotor_command"][:, 0], run.logs["u_applied"][4:7, 0]])
    np.testing.assert_allclose(start, want, rtol=0, atol=1e-12)  # measured 0


def test_model_exchange_loop_equals_the_diagram(loop, tmp_path):
    """Both FMUs in Model Exchange under fmpy's CVode (rtol 1e-10) against the Diagram
    run (Drake's RK5, accuracy 1e-10) over 3 s: the state and the rotors' thrusts at
    every 10 ms; ``cosim.write_outputs``' summary.json against ``simulate``'s summary
    (the error measures on the curve, the vehicle's entries)."""
    res = cosim.cosimulate(loop["plant"], loop["controller"], "fmpy-me")
    run = loop["diagram"]
    assert res.loop.vehicle and res.loop.compensated
    assert res.loop.curve == curve_reference(loop["sc"])
    np.testing.assert_allclose(res.times, run.times, rtol=0, atol=1e-12)
    dx = float(np.max(np.abs(res.x - run.logs["x"])))
    df = float(np.max(np.abs(res.signals["rotor_thrust"] - run.logs["rotor_thrust"])))
    cosim.write_outputs(res, tmp_path / "out")
    got = json.loads((tmp_path / "out" / "summary.json").read_text())
    keys = (*VEHICLE_ENTRIES, "position_error_final_m", "position_error_tail_max_m")
    keys += ("rod_attitude_error_tail_max_deg", "uav_attitude_error_tail_max_deg")
    ds = {k: abs(got[k] - run.summary[k]) for k in keys}
    print(f"\nME loop - Diagram: x {dx:.2e}, thrusts {df:.2e} N, summary "
          + ", ".join(f"{k} {v:.2e}" for k, v in ds.items()))  # fmt: skip
    assert dx <= ME_TOL and df <= ME_TOL
    for key, value in ds.items():
        assert value <= (ANGLE_ME_TOL if key.endswith("_deg") else ME_TOL), key
    assert run.summary["rotor_saturated_fraction"] == 0.0 == got["rotor_saturated_fraction"]


@pytest.mark.parametrize("master", ["ecos", "fmpy"])
def test_ssp_cosim_follows_rodlift_simulate(loop, tmp_path_factory, master):
    """``rodlift export-ssp`` of the scenario file, ``rodlift cosim --master`` ecos
    (Jacobi, reading the SSP itself) and fmpy (Gauss-Seidel) against ``rodlift simulate``'s
    summary.json and error series: within the first-order bound at 1 ms, and halving the
    step halves the deviation; the vehicle's entries within the same bound (N)."""
    if master == "ecos":
        require_tool("ecospy", "the ecos master", module=True)
    root = tmp_path_factory.mktemp(f"vehicle_curve_{master}")
    path = root / "scenario.yaml"
    path.write_text(yaml.safe_dump(loop["data"]))
    ssp = root / "loop.ssp"
    assert main(["export-ssp", str(path), "--out", str(ssp), "--opt-level", "0"]) == 0
    want = loop["diagram"].summary
    e0 = loop["diagram"].logs["position_error_norm"].reshape(-1)
    devs = []
    for step in (1e-3, 5e-4):
        out = root / f"out_{step:g}"
        argv = ["cosim", str(ssp), "--master", master, "--out", str(out), "--quiet"]
        every = str(int(round(0.01 / step)))
        assert main([*argv, "--step", str(step), "--log-every", every]) == 0
        got = json.loads((out / "summary.json").read_text())
        header = (out / "log.csv").read_text().splitlines()[0].split(",")
        data = np.loadtxt(out / "log.csv", delimiter=",", skiprows=1)
        e = data[:, header.index("position_error_norm")]
        devs.append(float(np.max(np.abs(e - e0))))
        bound = C_TOL[master] * step
        print(f"\n[{master}, h = {step:g}] max |e - e_Drake| = {devs[-1]:.3g} (bound {bound:.3g})")
        assert devs[-1] <= bound
        for key in ("position_error_final_m", "position_error_tail_max_m"):
            assert abs(got[key] - want[key]) <= bound, key
        entries = {k: abs(got[k] - want[k]) for k in VEHICLE_ENTRIES}
        print("vehicle entries: " + ", ".join(f"{k} {v:.3g}" for k, v in entries.items()))
        for key, value in entries.items():
            assert value <= THRUST_TOL[master] * step, key
    ratio = devs[0] / devs[1]
    print(f"{master}: deviation ratio h / (h/2) = {ratio:.3f}")
    assert 1.8 <= ratio <= 2.2


def test_problem_2_curve_with_the_vehicle_model_exchange_equals_the_diagram():
    """Problem 2 through the waypoints of ``diagrams/waypoints_slung.yaml`` (degree 13;
    the lag compensation's lead: p* to the 7th derivative) with the carrier: both FMUs
    in Model Exchange against the Diagram run over 3 s (measured 8.9e-9 in x, 5.2e-9 N in
    the thrusts)."""
    data = _data("waypoints_slung")
    plant, controller = (built_fmu(data, c, opt="-O0") for c in ("plant", "controller"))
    res = cosim.cosimulate(plant, controller, "fmpy-me")
    run = simulate(data)
    dx = float(np.max(np.abs(res.x - run.logs["x"])))
    df = float(np.max(np.abs(res.signals["rotor_thrust"] - run.logs["rotor_thrust"])))
    print(f"\n[slung] ME loop - Diagram: x {dx:.2e}, thrusts {df:.2e} N")
    assert dx <= ME_TOL and df <= ME_TOL
