"""``rodlift stability`` with a ``vehicle`` section: the motors' states in the closed
loop, the allocation's active piece, and the lag's effect on the hover poles, each
checked by a route independent of the report's own."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from rodlift_drake.analysis.report import match
from rodlift_drake.analysis.stability import StabilityOptions, hover_reference, stability
from rodlift_drake.cli import main as cli_main
from rodlift_drake.errors import TrajectoryError
from rodlift_drake.scenario import load_scenario

DIAGRAMS = Path(__file__).resolve().parents[1] / "diagrams"
FAST = StabilityOptions(floquet=False, cross_checks="none")


def scenario(name: str, **vehicle) -> dict:
    data = yaml.safe_load((DIAGRAMS / f"{name}.yaml").read_text())
    data["vehicle"] = {"preset": "carrier_1_7kg", **vehicle}
    return data


def poles(entry: dict) -> np.ndarray:
    p = np.array(entry["poles"])
    return p[:, 0] + 1j * p[:, 1]


@pytest.fixture(scope="module")
def ideal_manipulator() -> dict:
    """The ideal vehicle's report (no vehicle section): the route for the predictions."""
    data = yaml.safe_load((DIAGRAMS / "hover_manipulator_nominal.yaml").read_text())
    return stability(data, options=FAST).summary


def test_compensated_lag_adds_four_poles_at_minus_one_over_T(ideal_manipulator):
    """Exact lag compensation: e = f - A^-1 w obeys e' = -e/T, so the loop's poles are
    the ideal loop's, its yaw-rate pole -k_psi (neutral in the ideal loop, a pole here)
    and -1/T four times (route: the ideal vehicle's own report, a different Diagram
    without the vehicle blocks; measured 8e-14). The motors sit at the ideal wrench's
    rotor thrusts A^-1 w* (route: the mixer inverted here by hand from the layout)."""
    T = 0.03
    summary = stability(scenario("hover_manipulator_nominal"), options=FAST).summary
    plus = summary["equilibria"][0]
    ideal = ideal_manipulator["equilibria"][0]
    yaw = next(r["eigenvalue"] for r in ideal["removed"] if r["direction"] == "UAV yaw rate")
    assert yaw == pytest.approx(-1.0, abs=1e-12)  # -k_psi, the authors' gain
    predicted = np.concatenate([poles(ideal), [yaw], np.full(4, -1 / T)])
    assert match(poles(plus), predicted) < 1e-11
    assert summary["reduction"]["quotient_dimension"] == 19
    assert plus["vehicle"]["allocation"]["piece"] == "interior" and not plus["warnings"]
    # the mixer of the x layout by hand: rotor i at 45 + 90 (i - 1) degrees, spins + - + -
    arm, k = 0.25, 0.016
    th = np.radians([45, 135, 225, 315])
    mix = np.array([np.ones(4), arm * np.sin(th), -arm * np.cos(th), k * np.array([1, -1, 1, -1])])
    u = np.array(plus["vehicle"]["allocation"]["wrench"])
    assert np.allclose(plus["vehicle"]["rotor_thrusts_N"], np.linalg.solve(mix, u), atol=1e-10)
    # the UAV holds the joint motor's reaction: tau_x = -1.112 N m, rotors 2.596 / 5.742 N
    assert u[1] == pytest.approx(-1.1123, abs=1e-4)


def test_uncompensated_lag_poles_against_finite_differences():
    """Without compensation the slow poles move (measured: the ideal -2.433 +- 0.876j
    pair to -1.338 +- 3.880j at T = 30 ms, max Re -0.866 -> -0.743). Route: central
    finite differences (step 1e-6) of the float Diagram's time derivatives, not
    AutoDiffXd nor CasADi: the full A's eigenvalues contain every reported pole
    (measured 4e-8) and the Drake and CasADi Jacobians agree (measured 8e-14)."""
    from rodlift_drake.analysis.linearization import closed_loop_diagram, time_derivatives

    data = scenario("hover_manipulator_nominal", lag_compensation=False)
    report = stability(data, options=FAST)
    plus = report.summary["equilibria"][0]
    assert plus["vehicle"]["kind"] == "lagged"
    assert plus["vehicle_check"]["matrix_difference"] < 1e-12
    assert plus["max_real_part"] == pytest.approx(-0.74293, abs=1e-5)
    sc = load_scenario(data)
    ref, _ = hover_reference(sc)
    diagram = closed_loop_diagram(dataclasses.replace(sc.closed_loop_config(), reference=ref))
    s = np.asarray(report.models["++"]["z"])
    s = np.concatenate([s, report.models["++"]["motors"]])
    h = 1e-6
    fd = np.column_stack(
        [
            (time_derivatives(diagram, s + h * e) - time_derivatives(diagram, s - h * e)) / (2 * h)
            for e in np.eye(s.size)
        ]
    )
    assert np.abs(fd - report.models["++"]["A_full"]).max() < 1e-6  # measured 2e-8
    full = np.linalg.eigvals(fd)
    for p in poles(plus):
        assert np.abs(full - p).min() < 1e-5  # measured <= 4e-8


def test_critical_time_constant_of_problem_1():
    """The (+,+) hover of problem 1 (nominal) loses stability at T = 51.23 ms without
    compensation (measured 0.0512310 s, a pair crossing at +-4.373j rad/s). Route: the
    Drake Diagram's reduced poles (``stability`` itself, not the CasADi loop the
    bisection used) at 2 % below and above: stable, then unstable."""
    base = scenario("hover_manipulator_nominal", lag_compensation=False)
    summary = stability(base, options=FAST).summary
    critical = summary["equilibria"][0]["vehicle"]["critical"]
    T_c = critical["critical_time_constant_s"]
    assert T_c == pytest.approx(0.0512310, rel=1e-5)
    assert critical["crossing_pole"][1] == pytest.approx(4.3728, abs=1e-3)
    for factor, stable in ((0.98, True), (1.02, False)):
        data = scenario(
            "hover_manipulator_nominal",
            lag_compensation=False,
            rotors={"time_constant_s": factor * T_c},
        )
        plus = stability(data, options=FAST).summary["equilibria"][0]
        assert plus["stable"] is stable


def test_inverted_branches_have_no_equilibrium_with_rotors():
    """The branches with the UAV inverted need a negative collective thrust (measured
    U = -16.68 N): rotors pushing in [0, 8.5] N cannot hold them, so the vehicle's
    loop has no equilibrium there (route: the sign of U, the exact thrusts all
    negative); the paper's claim is checked on the two that remain."""
    summary = stability(
        scenario("hover_manipulator_nominal", lag_compensation=False), options=FAST
    ).summary
    absent = [e for e in summary["equilibria"] if not e["exists"]]
    assert [e["branch"] for e in absent] == ["-+", "--"]
    for e in absent:
        alloc = e["vehicle"]["allocation"]
        assert alloc["wrench"][0] < 0 and max(alloc["exact_thrusts_N"]) < 0
        assert "no equilibrium" in e["reason"]
    assert summary["paper_claim"]["absent_with_the_vehicle"] == ["-+", "--"]
    assert summary["paper_claim"]["hover_confirmed"]


def test_clipped_vehicle_inside_its_limits_is_the_ideal_loop(ideal_manipulator):
    """No lag, limits out of reach at hover: the plant receives A A^-1 w = w, the poles
    are the ideal vehicle's (route: the ideal report; measured 0)."""
    data = scenario("hover_manipulator_nominal", rotors={"time_constant_s": 0.0})
    summary = stability(data, options=FAST).summary
    assert summary["vehicle"]["kind"] == "clipped"
    assert summary["reduction"]["quotient_dimension"] == 14
    assert match(poles(summary["equilibria"][0]), poles(ideal_manipulator["equilibria"][0])) < 1e-12


def test_an_equilibrium_at_a_joint_limit_is_linearized_on_its_piece_and_warned():
    """A joint motor whose limit is the torque the hover needs (1.1123 N m about x,
    measured): Newton keeps the point, the clip is active there, the allocation check
    finds the kink (route: the one-sided slopes differ by the clip's unit slope) and
    the report warns that the verdict is one-sided."""
    data = scenario("hover_manipulator_nominal", rotors={"time_constant_s": 0.0})
    summary = stability(data, options=FAST).summary
    tau = summary["equilibria"][0]["vehicle"]["allocation"]["joint_torque_Nm"]
    limit = float(np.max(np.abs(tau)))
    data["vehicle"]["joint"] = {"torque_max_Nm": limit}
    summary = stability(data, options=FAST).summary
    plus = summary["equilibria"][0]
    assert plus["vehicle"]["allocation"]["piece"] == "corner"
    assert any("corner" in w for w in plus["warnings"])


def test_stability_refuses_a_reference_beyond_the_rotors(tmp_path, capsys):
    """The reference is checked against the vehicle before any work, as by check and
    simulate: a hover whose rotors would need more than their limit is refused with
    exit 2, naming the key, nothing written (route: the same check's own error)."""
    data = scenario("hover_manipulator_nominal", rotors={"thrust_max_N": 5.5})
    with pytest.raises(TrajectoryError, match="thrust_max_N"):
        load_scenario(data).check_feasibility()
    path = tmp_path / "v.yaml"
    path.write_text(yaml.safe_dump(data))
    assert cli_main(["stability", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "vehicle.rotors.thrust_max_N" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.yaml"]


@pytest.mark.parametrize(
    "section",
    [
        {"sensors": {"position_m": 0.001}},
        {"wind": {"mean_m_s": [3.0, 0.0, 0.0]}},
        {"control": {"rate_hz": 250.0}},
    ],
    ids=["sensors", "wind", "control"],
)
def test_stability_refuses_noise_wind_and_sampling_naming_the_section(tmp_path, capsys, section):
    """Not silently dropped, and no internal error: exit 2 naming the section,
    nothing written."""
    import yaml

    from rodlift_drake.cli import main as cli_main

    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({"problem": "slung", "duration": 1.0, **section}))
    out = tmp_path / "out"
    assert cli_main(["stability", str(path), "--out", str(out)]) == 2
    (key,) = section
    assert f"{key}: the stability analysis" in capsys.readouterr().err
    assert not out.exists()
