"""The vehicle section in the FMUs, the long cases (slow): problem 2 with a saturating
allocation and with the lag compensation against the Diagram engine, and the SSP of
problem 1 in ecos, libcosim and fmpy (``rodlift cosim``'s summary.json against
``simulate``'s and against each other), and the FMI 3.0 pair (against FMI 2.0; adjoints).

Independent routes: the Diagram (Drake's Allocation, LagCompensation and Rotors
blocks, ``rodlift_drake.simulation.simulate``); two Jacobi masters of different
vendors (ecos, libcosim) against each other."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fmu_helpers import built_fmu, scenario
from helpers import require_tool
from rodlift_drake.simulation import simulate
from rodlift_fmu import cosim
from rodlift_fmu.access import FmuInstance
from rodlift_fmu.ssp import export_ssp

pytestmark = pytest.mark.slow

#: the Model Exchange loop against the Diagram (both error-controlled at 1e-10):
#: measured 9.1e-9 (problem 2, lag compensation, 0.5 s)
ME_TOL = 5e-8
#: the same with the allocation switching pieces (kinks in the field, where both
#: integrators lose order): measured 2.1e-7
ME_TOL_SATURATING = 1e-6


def _me_against_diagram(data: dict, duration: float) -> tuple[dict, dict, float]:
    plant = built_fmu(data, "plant", opt="-O0")
    ctrl = built_fmu(data, "controller", opt="-O0")
    res = cosim.cosimulate(plant, ctrl, "fmpy-me", duration=duration)
    diagram = simulate(data)
    dx = float(np.max(np.abs(res.x - diagram.logs["x"])))
    df = float(np.max(np.abs(res.signals["rotor_thrust"] - diagram.logs["rotor_thrust"])))
    return cosim.vehicle_summary(res), diagram.summary, max(dx, df)


def test_problem_2_saturating_allocation_against_the_diagram():
    """Problem 2, the carrier preset without the lag compensation, both bodies tilted
    at the start (UAV 40 deg, rod 20 deg): the allocation gives way at a quarter of
    the samples. The Model Exchange loop against the Diagram over 0.5 s: x and the
    thrusts, and the summary's vehicle entries (the give-way share equal)."""
    data = scenario(
        "paper_slung_nominal",
        duration=0.5,
        vehicle={"preset": "carrier_1_7kg", "lag_compensation": False},
        initial_state={"type": "paper", "uav_tilt_deg": 40.0, "rod_tilt_deg": 20.0},
    )
    got, want, dev = _me_against_diagram(data, 0.5)
    print(f"problem 2, saturating: ME loop - Diagram {dev:.2e}; {got}")
    assert want["rotor_saturated_fraction"] > 0.1  # measured 0.235: the clipping acts
    assert got["rotor_saturated_fraction"] == want["rotor_saturated_fraction"]
    for key in ("rotor_thrust_max_N", "rotor_thrust_min_N"):
        assert got[key] == pytest.approx(want[key], rel=0, abs=ME_TOL_SATURATING), key
    assert dev <= ME_TOL_SATURATING


def test_problem_2_lag_compensation_against_the_diagram():
    """Problem 2, the carrier preset with the lag compensation (the controller FMU's jet
    to the 7th derivative of p*, the rotors' thrusts as inputs): the Model Exchange
    loop against the Diagram over 0.5 s."""
    data = scenario("paper_slung_nominal", duration=0.5, vehicle={"preset": "carrier_1_7kg"})
    got, want, dev = _me_against_diagram(data, 0.5)
    print(f"problem 2, compensated: ME loop - Diagram {dev:.2e}")
    assert dev <= ME_TOL
    for key in ("rotor_thrust_max_N", "rotor_thrust_min_N"):
        assert got[key] == pytest.approx(want[key], rel=0, abs=ME_TOL), key


def _manipulator() -> dict:
    """tests/test_fmu_vehicle.py's scenario (its FMUs are shared within a run)."""
    data = scenario("paper_manipulator_nominal", duration=0.5, vehicle={"preset": "carrier_1_7kg"})
    data["name"] = "vehicle_manipulator_brief"
    return data


def test_robust_controller_with_the_vehicle_against_the_diagram():
    """Problem 1, the robust controller (integrals and the mass estimate: controller
    states xi in the FMU) with the carrier preset and its lag compensation: the Model
    Exchange loop against the Diagram over 0.5 s (measured 3.2e-9 in x, 1.7e-9 N in the
    thrusts), and the Gauss-Seidel co-simulation within O(step) (measured 1.1e-3)."""
    data = scenario("paper_manipulator_robust", duration=0.5, vehicle={"preset": "carrier_1_7kg"})
    got, want, dev = _me_against_diagram(data, 0.5)
    print(f"robust, compensated: ME loop - Diagram {dev:.2e}")
    assert dev <= ME_TOL
    plant = built_fmu(data, "plant", opt="-O0")
    ctrl = built_fmu(data, "controller", opt="-O0")
    res = cosim.cosimulate(plant, ctrl, "fmpy", duration=0.5)
    diagram = simulate(data)
    assert float(np.max(np.abs(res.x - diagram.logs["x"]))) <= 5e-3


@pytest.fixture(scope="module")
def ssp(tmp_path_factory):
    data = _manipulator()
    out = export_ssp(data, tmp_path_factory.mktemp("ssp") / "loop.ssp", opt="-O0")
    return {"ssp": out, "diagram": simulate(data)}


def _summary(path, master: str, out) -> dict:
    res = cosim.cosimulate_ssp(path, master)
    cosim.write_outputs(res, out)
    return json.loads((out / "summary.json").read_text())


VEHICLE_ENTRIES = (
    "rotor_thrust_max_N",
    "rotor_thrust_min_N",
    "rotor_saturated_fraction",
    "joint_torque_max_Nm",
)


def test_ssp_in_ecos_libcosim_and_fmpy(ssp, tmp_path):
    """The SSP of ``export-ssp`` (rotor commands and joint torque -> plant, rotor
    thrusts -> controller) in ecos and libcosim (Jacobi: one step of delay) and fmpy
    (Gauss-Seidel): the vehicle entries of summary.json within O(step) of
    ``simulate``'s (1 ms steps; measured below), and the two Jacobi masters equal."""
    require_tool("ecospy", "the ecos master", module=True)
    require_tool("libcosimpy", "the libcosim master", module=True)
    want = ssp["diagram"].summary
    runs = {m: _summary(ssp["ssp"], m, tmp_path / m) for m in ("ecos", "libcosim", "fmpy")}
    for master, got in runs.items():
        devs = {k: abs(got[k] - want[k]) for k in VEHICLE_ENTRIES}
        print(master, {k: f"{v:.2e}" for k, v in devs.items()})
        # measured at most 4.0e-3 N (Jacobi), 1.3e-3 N (Gauss-Seidel): O(step) of the
        # held commands
        assert max(devs.values()) <= 1.5e-2, master
        assert got["rotor_saturated_fraction"] == want["rotor_saturated_fraction"]
    # two vendors' Jacobi algorithms: the same sampled loop (measured equal to 1e-15)
    for key in ("position_error_final_m", "rotor_thrust_max_N", "rotor_thrust_min_N"):
        assert runs["ecos"][key] == pytest.approx(runs["libcosim"][key], rel=1e-12), key


def test_fmi3_pair_equals_fmi2_and_its_adjoints_are_the_transposes():
    """The FMI 3.0 pair (arrays rotor_command, rotor_thrust, joint_torque, motor) in
    fmpy's Gauss-Seidel loop equals the FMI 2.0 pair (the same generated model code;
    measured bit-identical), and the adjoint derivatives (reverse-mode code) equal the
    transposed Jacobians built from the directional ones (forward-mode code), for
    the controller and the plant (measured 2e-15 and 2e-14)."""
    data = _manipulator()
    p3 = built_fmu(data, "plant", 3, opt="-O0")
    c3 = built_fmu(data, "controller", 3, opt="-O0")
    r3 = cosim.cosimulate(p3, c3, "fmpy", duration=0.2)
    p2, c2 = built_fmu(data, "plant", opt="-O0"), built_fmu(data, "controller", opt="-O0")
    r2 = cosim.cosimulate(p2, c2, "fmpy", duration=0.2)
    np.testing.assert_array_equal(r3.x, r2.x)
    np.testing.assert_array_equal(r3.signals["rotor_command"], r2.signals["rotor_command"])
    rng = np.random.default_rng(4)
    cases = (
        (c3, "cs", ["rotor_command", "joint_torque"], ["x", "rotor_thrust", "vehicle.arm_m"]),
        (
            p3,
            "me",
            ["der(z)", "der(motor)", "rotor_thrust", "T"],
            ["z", "motor", "rotor_command", "joint_torque", "vehicle.thrust_max_N"],
        ),
    )
    for path, kind, unknowns, knowns in cases:
        with FmuInstance(path, kind, "f") as f:
            f.start()
            J = f.jacobian(unknowns, knowns)
            w = rng.normal(size=J.shape[0])
            err = float(np.max(np.abs(f.adjoint(unknowns, knowns, w) - J.T @ w)))
            assert err <= 1e-12 * max(1.0, float(np.max(np.abs(J)))), (path.name, err)
