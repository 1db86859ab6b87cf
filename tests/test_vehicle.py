"""The real vehicle's model (``rodlift_drake.model.vehicle``) and the vehicle section.

Independent routes: the mixer against the rotor positions and drag torques written
out here (r_i x f_i e3 + s_i k f_i e3, summed); its inverse against numpy's; the
allocation against the rule it states, checked by a brute-force search over the
scale factors; the reference's demand against the wrench the controller actually
commands on the equilibrium trajectory; bad input through the CLI's exit code."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from rodlift_drake.cli import main as cli_main
from rodlift_drake.demand import demand
from rodlift_drake.errors import ScenarioError, TrajectoryError
from rodlift_drake.model import vehicle as mut
from rodlift_drake.scenario import load_scenario

RNG = np.random.default_rng(11)


def hand_wrench(f: np.ndarray, layout: str, arm: float, k: float) -> np.ndarray:
    """Sum over the rotors of the force f_i e3 at arm (cos, sin, 0) and the drag."""
    first = {"x": 45.0, "plus": 0.0}[layout]
    force, torque = np.zeros(3), np.zeros(3)
    for i, fi in enumerate(f):
        theta = math.radians(first + 90 * i)
        pos = arm * np.array([math.cos(theta), math.sin(theta), 0.0])
        push = np.array([0.0, 0.0, fi])
        force += push
        torque += np.cross(pos, push) + (1, -1, 1, -1)[i] * k * push
    return np.array([force[2], *torque])


def numeric(fn, *args) -> np.ndarray:
    return np.asarray(ca.DM(fn(*args)), dtype=float).reshape(-1)


@pytest.mark.parametrize("layout", ["x", "plus"])
def test_mixer_and_its_inverse_against_the_rotor_geometry(layout):
    """A f equals the hand-summed wrench; A^-1 (the orthogonal-rows form) equals
    numpy's inverse of A, at random thrusts and wrenches."""
    veh = mut.Vehicle(layout=layout, arm_m=0.31, torque_per_thrust_m=0.02)
    vp = veh.vector()
    A = np.asarray(ca.DM(mut.mixer(vp)))
    worst_w = worst_inv = 0.0
    for _ in range(50):
        f = RNG.uniform(0.0, 8.0, 4)
        w = numeric(mut.wrench_of_thrusts, ca.DM(f), vp)
        worst_w = max(worst_w, np.max(np.abs(w - hand_wrench(f, layout, 0.31, 0.02))))
        wr = RNG.normal(size=4) * (15, 1, 1, 0.1)
        inv = numeric(mut.thrusts_of_wrench, ca.DM(wr), vp)
        worst_inv = max(worst_inv, np.max(np.abs(inv - np.linalg.solve(A, wr))))
    # sums of four products of O(10) numbers: a few eps * 10
    assert worst_w < 1e-13 and worst_inv < 1e-12


def _allocation(vp):
    w = ca.SX.sym("w", 4)
    commands, gave_way = mut.allocate(w, vp)
    return ca.Function("alloc", [w], [commands, gave_way])


def _brute_force(w, A_inv, lo, hi):
    """The rule searched on a grid: the collective clipped to the band, then the
    largest roll/pitch scale alpha, then the largest yaw scale beta, in [0, 1]."""
    U = min(max(w[0], 4 * lo), 4 * hi)
    base = A_inv @ np.array([U, 0, 0, 0])
    rp = A_inv @ np.array([0, w[1], w[2], 0])
    yaw = A_inv @ np.array([0, 0, 0, w[3]])
    grid = np.linspace(0.0, 1.0, 200_001)
    ok = np.all(
        (base + np.outer(grid, rp) >= lo - 1e-12) & (base + np.outer(grid, rp) <= hi + 1e-12),
        axis=1,
    )
    alpha = grid[ok].max()
    kept = base + alpha * rp
    ok = np.all(
        (kept + np.outer(grid, yaw) >= lo - 1e-12) & (kept + np.outer(grid, yaw) <= hi + 1e-12),
        axis=1,
    )
    return kept + grid[ok].max() * yaw


def test_allocation_keeps_thrust_then_tilt_and_gives_up_yaw_first():
    """Inside the band: the exact inverse, nothing gives way. Outside: the commands of
    the rule found by a brute-force grid search (within its grid step), all rotors
    within their limits, the collective kept whenever 4 f_min <= U <= 4 f_max."""
    veh = mut.Vehicle()
    vp = veh.vector()
    alloc = _allocation(vp)
    A = np.asarray(ca.DM(mut.mixer(vp)))
    A_inv = np.linalg.inv(A)
    inside = np.array([16.7, 0.3, -0.2, 0.02])
    c, gave = alloc(inside)
    assert np.allclose(np.asarray(c).ravel(), A_inv @ inside, atol=1e-12) and float(gave) == 0.0
    worst = 0.0
    cases = 0
    for _ in range(300):
        w = np.array([RNG.uniform(5, 40), *RNG.normal(0, 2.0, 2), RNG.normal(0, 0.3)])
        c, gave = alloc(w)
        c = np.asarray(c).ravel()
        assert np.all(c >= -1e-12) and np.all(c <= 8.5 + 1e-12)
        if float(gave) == 0.0:
            assert np.allclose(A @ c, w, atol=1e-10)
            continue
        cases += 1
        worst = max(worst, np.max(np.abs(c - _brute_force(w, A_inv, 0.0, 8.5))))
        if 0.0 <= w[0] <= 34.0:
            assert abs(c.sum() - w[0]) < 1e-10  # the collective is kept
    assert cases > 100
    # grid step 5e-6 times a step of at most |A^-1 w| ~ 10 N: a few 1e-5 N
    assert worst < 1e-4


def test_joint_torque_clip_and_plant_input():
    """tau_m is clipped per axis; the plant's input is (A f, tau_m) (hand-summed)."""
    veh = mut.Vehicle(joint_torque_max_Nm=2.0)
    vp = veh.vector()
    tau = numeric(mut.clip_joint_torque, ca.DM([3.0, -2.5, 0.4]), vp)
    assert np.array_equal(tau, [2.0, -2.0, 0.4])
    f = np.array([4.0, 5.0, 3.0, 6.0])
    u = numeric(mut.plant_input, ca.DM(f), ca.DM(tau), vp)
    assert np.allclose(u[:4], hand_wrench(f, "x", 0.25, 0.016), atol=1e-14)
    assert np.array_equal(u[4:], tau)


@pytest.mark.parametrize(
    ("vehicle", "message"),
    [
        ({"rotors": {"arm_m": 0.0}}, "vehicle.rotors.arm_m must be > 0"),
        ({"rotors": {"thrust_max_N": 1.0, "thrust_min_N": 2.0}}, "vehicle.rotors.thrust_max_N"),
        ({"rotors": {"thrust_max_N": 4.0}}, "not enough to lift"),
        ({"rotors": {"time_constant_s": -0.01}}, "vehicle.rotors.time_constant_s"),
        ({"rotors": {"layout": "hexa"}}, "vehicle.rotors.layout"),
        ({"preset": "heavy"}, "vehicle.preset"),
        ({"rotors": {"spin": 1}}, "vehicle.rotors: unknown key"),
    ],
)
def test_bad_vehicles_are_refused_naming_the_key(tmp_path, vehicle, message, capsys):
    """Each bad section gets exit code 2 from ``rodlift check`` and names its key."""
    import yaml

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"problem": "manipulator", "duration": 1.0, "vehicle": vehicle}))
    assert cli_main(["check", str(path)]) == 2
    assert message in capsys.readouterr().err


def test_a_joint_section_in_problem_2_is_refused():
    """Problem 2 has no joint motor: its vehicle may not have a joint section."""
    with pytest.raises(ScenarioError, match="vehicle.joint: problem 'slung' has no joint motor"):
        load_scenario({"problem": "slung", "duration": 1.0, "vehicle": {"joint": {}}})


def test_presets_fill_every_omitted_key_and_keys_override_them():
    """The preset's numbers (typed here from its table) unless a key is given."""
    sc = load_scenario(
        {
            "problem": "manipulator",
            "duration": 1.0,
            "vehicle": {"preset": "large_2_5kg", "rotors": {"time_constant_s": 0.0}},
        }
    )
    v = sc.vehicle
    assert (v.thrust_max_N, v.arm_m, v.time_constant_s, v.joint_torque_max_Nm) == (
        11.2,
        0.3,
        0.0,
        4.0,
    )
    assert not v.has_lag
    assert (
        load_scenario({"problem": "slung", "duration": 1.0, "vehicle": {}}).vehicle.thrust_max_N
        == 8.5
    )


def test_without_a_vehicle_section_the_resolved_scenario_has_none():
    """Absent, the section stays out of the resolved mapping (nothing changes)."""
    sc = load_scenario({"problem": "manipulator", "duration": 1.0})
    assert "vehicle" not in sc.resolved and sc.vehicle is None


def test_the_demand_is_the_wrench_the_controller_commands_on_the_trajectory():
    """Independent route: started on the (+,+) equilibrium trajectory, the nominal
    closed loop stays on it (y - y* ~ 1e-12), so the wrench it logs is the demand up to
    the UAV's yaw and the rod's spin, which the reference leaves free. Turning the
    logged body torques through 720 yaw angles and mapping them by numpy's A^-1 gives
    the thrust range over yaw; turning tau_m through spins gives its largest
    component; the body rate comes from the logged state."""
    from rodlift_drake.simulation import simulate

    data = {"problem": "manipulator", "duration": 2.0, "initial_state": {"type": "equilibrium"}}
    res = simulate(data)
    sc = res.scenario
    veh = mut.Vehicle()
    need = demand(sc.problem, sc.reference, sc.gains, sc.controller_params.vector(), res.times, veh)
    A_inv = np.linalg.inv(np.asarray(ca.DM(mut.mixer(veh.vector()))))
    u = res.logs["u"]
    psi = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    c, s_ = np.cos(psi)[:, None], np.sin(psi)[:, None]
    turned = np.stack(
        [
            np.broadcast_to(u[0], (len(psi), u.shape[1])),
            c * u[1] - s_ * u[2],
            s_ * u[1] + c * u[2],
            np.broadcast_to(u[3], (len(psi), u.shape[1])),
        ]
    )
    f = np.einsum("ij,jkn->ikn", A_inv, turned)  # rotor, yaw, sample
    least, most = f.min(axis=(0, 1)), f.max(axis=(0, 1))
    # a 0.5 deg yaw grid misses the extreme by at most |tau_xy|/(2 arm) (1 - cos 0.25 deg)
    slack = np.linalg.norm(u[1:3], axis=0) / (2 * veh.arm_m) * (1 - np.cos(np.radians(0.25)))
    lo, hi = need["rotor_thrust_range"]
    assert np.all(most <= hi + 1e-9) and np.all(most >= hi - slack - 1e-6)
    assert np.all(least >= lo - 1e-9) and np.all(least <= lo + slack + 1e-6)
    tau_m = u[4:7]
    assert np.max(np.abs(np.hypot(tau_m[0], tau_m[1]) - need["joint_torque"][0])) < 1e-6
    assert np.max(np.abs(np.abs(tau_m[2]) - need["joint_torque"][1])) < 1e-6
    x = res.logs["x"]
    rate = np.maximum(np.linalg.norm(x[27:29], axis=0), np.linalg.norm(x[33:36], axis=0))
    assert np.max(np.abs(rate - need["body_rate"])) < 1e-6


def test_a_reference_beyond_the_rotors_is_refused_naming_limit_time_and_value():
    """The paper's reference needs up to about 6.4 N on the most loaded rotor at the
    worst yaw: with 6 N rotors (enough to lift, 24 N > 16.7 N) it is refused at
    check time; with 7 N it passes."""
    data = {
        "problem": "manipulator",
        "duration": 20.0,
        "vehicle": {"rotors": {"thrust_max_N": 6.0}},
    }
    sc = load_scenario(data)
    with pytest.raises(TrajectoryError, match=r"most loaded rotor must push 6\.\d+ N at t = "):
        sc.check_feasibility()
    sc = load_scenario({**data, "vehicle": {"rotors": {"thrust_max_N": 7.0}}})
    sc.check_feasibility()  # 7 N suffice
    margin = {
        **data,
        "vehicle": {"rotors": {"thrust_max_N": 7.0}},
        "feasibility": {"rotor_margin_N": 0.9},
    }
    with pytest.raises(TrajectoryError, match="less the margin feasibility.rotor_margin_N = 0.9 N"):
        load_scenario(margin).check_feasibility()


def test_a_flipping_reference_is_refused_for_its_body_rate():
    """Without a vehicle: a fast large vertical oscillation that turns the thrust
    vector quickly needs body rates beyond the guard's 100 rad/s (the run would stop
    there); the check refuses it first, naming guards.max_body_rate_rad_s."""
    data = {
        "problem": "slung",
        "duration": 4.0,
        "reference": {"type": "paper", "z_amplitude": 1.0, "z_period": 0.6},
    }
    with pytest.raises(TrajectoryError, match="guards.max_body_rate_rad_s = 100"):
        load_scenario(data).check_feasibility()


def test_a_campaign_varies_vehicle_keys():
    """The dotted paths reach into the vehicle section (created from the preset when
    the base has none): each case's scenario carries the varied value."""
    from rodlift_drake.campaign import load_campaign

    camp = load_campaign(
        {
            "base": {"problem": "slung", "duration": 1.0},
            "vary": {
                "vehicle.rotors.thrust_max_N": {"grid": [6.0, 8.5]},
                "vehicle.rotors.time_constant_s": {"grid": [0.0, 0.05]},
            },
        }
    )
    seen = sorted(
        (
            c.scenario["vehicle"]["rotors"]["thrust_max_N"],
            c.scenario["vehicle"]["rotors"]["time_constant_s"],
        )
        for c in camp.cases()
    )
    assert seen == [(6.0, 0.0), (6.0, 0.05), (8.5, 0.0), (8.5, 0.05)]
    assert {load_scenario(c.scenario).vehicle.thrust_max_N for c in camp.cases()} == {6.0, 8.5}
