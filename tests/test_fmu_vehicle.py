"""The vehicle section in the FMUs (problem 1, the ``carrier_1_7kg`` preset: 8.5 N
rotors, 30 ms motor lag, the lag compensation), against independent routes:

- the FMU loop against the Diagram engine (``rodlift_drake.simulation.simulate``,
  Drake's Allocation, LagCompensation and Rotors blocks): the Model Exchange loop
  (fmpy's CVode, no sampling) to integrator accuracy, the Gauss-Seidel
  co-simulation converging to it at first order in the communication step;
- ``rodlift cosim``'s summary.json against ``simulate``'s (its vehicle entries too);
- the FMUs' directional derivatives against central finite differences of the FMUs'
  own outputs, at states where the allocation saturates too, and the derivative of
  the clipping at a corner against the rule the docs state (CasADi's fmin/fmax: the
  mean of the two pieces' derivatives).

The FMUs are built once for the module at -O0 (the optimisation level does not
change what the code computes; tests/test_fmu_slung_brief.py); problem 2, the SSP in
the Jacobi masters and FMI 3.0 are in tests/test_fmu_vehicle_slow.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmu_helpers import built_fmu, scenario
from helpers import random_state
from rodlift_drake.model.vehicle import hover_thrusts
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_fmu import cosim
from rodlift_fmu.access import FmuInstance

DURATION = 0.5
#: the Model Exchange loop against the Diagram (both rtol 1e-10 integrators): measured
#: 2.2e-9 (x) and 2.0e-9 N (thrusts) over 1 s
ME_TOL = 1e-8
#: central differences with h = 1e-6 against the directional derivatives: measured
#: 1.0e-9 relative (entries floored at 1), truncation h^2 and round-off eps/h
FD_TOL = 5e-9
FD_STEP = 1e-6
VEHICLE_ENTRIES = (
    "rotor_thrust_max_N",
    "rotor_thrust_min_N",
    "rotor_saturated_fraction",
    "joint_torque_max_Nm",
)


def _data() -> dict:
    data = scenario(
        "paper_manipulator_nominal", duration=DURATION, vehicle={"preset": "carrier_1_7kg"}
    )
    data["name"] = "vehicle_manipulator_brief"
    return data


@pytest.fixture(scope="module")
def loop():
    data = _data()
    sc = load_scenario(data)
    return {
        "data": data,
        "sc": sc,
        "controller": built_fmu(data, "controller", opt="-O0"),
        "plant": built_fmu(data, "plant", opt="-O0"),
        "diagram": simulate(data),
    }


def test_the_fmus_declare_the_vehicle(loop):
    """The controller takes the rotors' thrusts (the lag compensation) and outputs
    the rotor commands and the joint torque; the plant takes those, has four motor
    states starting at hover ((m + M) g / 4 each, as the Diagram's Rotors block) and
    outputs the rotors' thrusts; its input start values are the Diagram's commands at
    t = 0."""
    sc = loop["sc"]
    with FmuInstance(loop["controller"], "cs", "c") as c:
        assert c.port("rotor_thrust").causality == "input"
        for name, size in (("rotor_command", 4), ("joint_torque", 3), ("rotor_saturated", 1)):
            assert c.port(name).causality == "output" and c.port(name).size == size
        assert c.port("jet").size == 36  # p*, r* to the 5th derivative: the lead's rate
    with FmuInstance(loop["plant"], "me", "p") as p:
        c = sc.plant_params
        np.testing.assert_array_equal(p.port("motor").start, hover_thrusts(c.m, c.M, c.g))
        assert p.n_states == 24 and "u" not in p.ports
        start = np.array(p.port("rotor_command").start + p.port("joint_torque").start)
    logs = loop["diagram"].logs
    want = np.concatenate([logs["rotor_command"][:, 0], logs["u_applied"][4:7, 0]])
    # measured 0 (the same graph; the start values are printed with repr)
    np.testing.assert_allclose(start, want, rtol=0, atol=1e-12)


def test_model_exchange_loop_equals_the_diagram(loop):
    """Both FMUs in Model Exchange under fmpy's CVode (rtol 1e-10) against the Diagram
    engine (Drake's RK5, accuracy 1e-10) over 0.5 s: the state x and the rotors'
    thrusts at every 10 ms sample."""
    res = cosim.cosimulate(loop["plant"], loop["controller"], "fmpy-me", duration=DURATION)
    diagram = loop["diagram"]
    np.testing.assert_allclose(res.times, diagram.times, rtol=0, atol=1e-12)
    dx = float(np.max(np.abs(res.x - diagram.logs["x"])))
    df = float(np.max(np.abs(res.signals["rotor_thrust"] - diagram.logs["rotor_thrust"])))
    dc = float(np.max(np.abs(res.signals["rotor_command"] - diagram.logs["rotor_command"])))
    print(f"ME loop - Diagram: x {dx:.2e}, thrusts {df:.2e} N, commands {dc:.2e} N")
    assert dx <= ME_TOL and df <= ME_TOL and dc <= 10 * ME_TOL


def test_co_simulation_converges_to_the_diagram_at_first_order(loop):
    """fmpy's Gauss-Seidel co-simulation holds the commands over each communication
    step: its deviation from the Diagram is O(step); halving the step halves it
    (ratio measured 2.0)."""
    devs = []
    for step in (2e-3, 1e-3):
        res = cosim.cosimulate(
            loop["plant"], loop["controller"], "fmpy", duration=DURATION, step=step,
            log_every=int(round(0.01 / step)),
        )  # fmt: skip
        devs.append(float(np.max(np.abs(res.x - loop["diagram"].logs["x"]))))
    print(f"Gauss-Seidel - Diagram: {devs[0]:.3e} (2 ms), {devs[1]:.3e} (1 ms)")
    assert 1.8 <= devs[0] / devs[1] <= 2.2
    assert devs[1] <= 5e-3  # measured 1.1e-3 over 0.5 s


def test_cosim_summary_equals_simulate(loop, tmp_path):
    """The summary.json ``rodlift cosim`` writes (``cosim.write_outputs``) of the
    Model Exchange loop against ``simulate``'s summary: the error measures and the
    vehicle's entries; and the log's rotor columns. (The SSP route and the Jacobi
    masters: tests/test_fmu_vehicle_slow.py.)"""
    res = cosim.cosimulate(loop["plant"], loop["controller"], "fmpy-me", duration=DURATION)
    cosim.write_outputs(res, tmp_path / "out")
    got = json.loads((tmp_path / "out" / "summary.json").read_text())
    want = loop["diagram"].summary
    worst = 0.0
    for key in (*VEHICLE_ENTRIES, "position_error_final_m", "rod_attitude_error_tail_max_deg"):
        worst = max(worst, abs(got[key] - want[key]))
        assert got[key] == pytest.approx(want[key], rel=0, abs=ME_TOL), key
    print(f"summary entries: worst difference {worst:.2e}")
    header = (tmp_path / "out" / "log.csv").read_text().splitlines()[0].split(",")
    assert {f"rotor_command_{i}" for i in range(1, 5)} <= set(header)
    assert {f"rotor_thrust_{i}" for i in range(1, 5)} <= set(header)


def _finite_differences(inst: FmuInstance, unknowns, knowns, base) -> np.ndarray:
    def value(v):
        k = 0
        for name in knowns:
            n = inst.port(name).size
            inst.set(name, v[k : k + n])
            k += n
        return np.concatenate([inst.get(n) for n in unknowns])

    cols = [
        (value(base + FD_STEP * e) - value(base - FD_STEP * e)) / (2 * FD_STEP)
        for e in np.eye(len(base))
    ]
    value(base)
    return np.array(cols).T


def test_controller_directional_derivatives_equal_finite_differences(loop):
    """d (rotor_command, joint_torque, u) / d (x, rotor_thrust) of the controller FMU
    (GetDirectionalDerivative) against central differences of its outputs, at random
    states (the allocation gives way at some of them: the derivative is that of the
    active piece there)."""
    sc = loop["sc"]
    rng = np.random.default_rng(1)
    unknowns, knowns = ["rotor_command", "joint_torque", "u"], ["x", "rotor_thrust"]
    worst, saturated = 0.0, 0
    with FmuInstance(loop["controller"], "cs", "c") as c:
        c.start()
        for _ in range(6):
            x = random_state(sc.problem, sc.controller_params, rng)
            f = rng.uniform(1.0, 7.0, 4)
            c.set("x", x)
            c.set("rotor_thrust", f)
            saturated += int(c.get("rotor_saturated")[0] > 0.5)
            J = c.jacobian(unknowns, knowns)
            fd = _finite_differences(c, unknowns, knowns, np.concatenate([x, f]))
            worst = max(worst, float(np.max(np.abs(J - fd) / np.maximum(1.0, np.abs(J)))))
    print(f"controller: directional - finite differences {worst:.2e} ({saturated} saturated)")
    assert saturated >= 2  # the saturated pieces are exercised (measured 4 of 6)
    assert worst <= FD_TOL


def test_plant_directional_derivatives_equal_finite_differences(loop):
    """d (der(z), der(motor), rotor_thrust, T) / d (z, motor, rotor_command,
    joint_torque) of the plant FMU in Model Exchange against central differences, at a
    perturbed start with commands inside the limits."""
    rng = np.random.default_rng(2)
    unknowns = ["der(z)", "der(motor)", "rotor_thrust", "T"]
    knowns = ["motor", "rotor_command", "joint_torque"]
    with FmuInstance(loop["plant"], "me", "p") as p:
        p.start()
        p.set_states(p.states() + np.concatenate([0.01 * rng.normal(size=20), rng.normal(size=4)]))
        p.set("rotor_command", rng.uniform(1.0, 7.0, 4))
        base = np.concatenate([p.get(n) for n in knowns])
        J = p.jacobian(unknowns, ["z", *knowns])
        z = p.states()

        def value(v):
            p.set_states(np.concatenate([v[:20], v[20:24]]))
            p.set("rotor_command", v[24:28])
            p.set("joint_torque", v[28:31])
            return np.concatenate([p.get(n) for n in unknowns])

        full = np.concatenate([z[:20], base])
        fd = np.array(
            [
                (value(full + FD_STEP * e) - value(full - FD_STEP * e)) / (2 * FD_STEP)
                for e in np.eye(len(full))
            ]
        ).T
        value(full)
    worst = float(np.max(np.abs(J - fd) / np.maximum(1.0, np.abs(J))))
    print(f"plant: directional - finite differences {worst:.2e}")
    assert worst <= FD_TOL


def test_the_clipping_derivative_at_a_corner(loop):
    """The plant clips each command to [thrust_min, thrust_max]; der(motor.thrust_1)
    = (clip(c_1) - f_1)/T has the derivative 1/T in c_1 inside, 0 outside, and at the
    corner c_1 = thrust_max (or thrust_min) exactly the mean 1/(2T) of the two pieces
    (CasADi's fmin/fmax at equality; docs/guides/cosimulation.md states the rule)."""
    sc = loop["sc"]
    T, lo, hi = (
        sc.vehicle.time_constant_s,
        sc.vehicle.thrust_min_N,
        sc.vehicle.thrust_max_N,
    )
    with FmuInstance(loop["plant"], "me", "p") as p:
        p.start()
        command = p.get("rotor_command")
        got = {}
        for label, value in (
            ("inside", hi - 1e-3),
            ("corner", hi),
            ("outside", hi + 1e-3),
            ("corner_low", lo),
            ("below", lo - 1e-3),
        ):
            c = command.copy()
            c[0] = value
            p.set("rotor_command", c)
            got[label] = p.directional(["der(motor)"], ["rotor_command"], [1, 0, 0, 0])
    for label, want in (
        ("inside", 1 / T),
        ("corner", 0.5 / T),
        ("outside", 0.0),
        ("corner_low", 0.5 / T),
        ("below", 0.0),
    ):
        np.testing.assert_allclose(got[label], [want, 0, 0, 0], rtol=1e-12, atol=0, err_msg=label)
