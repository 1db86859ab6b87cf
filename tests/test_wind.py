"""Wind and drag (``rodlift_drake.model.wind``, ``rodlift_drake.systems.wind``, the
plant's external forces): the generated Dryden turbulence against its spectrum and
variance, the low-altitude model's fixed points, seeding, the drag's defining
properties, the forced Plant block against the multibody oracle, the Diagram's
wind and drag wiring, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from helpers import constrained_state, random_input
from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.wind import (
    FT,
    KNOT,
    Wind,
    drag_forces,
    dryden_psd,
    intensities_and_scales,
)
from rodlift_drake.params import paper
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate
from rodlift_drake.systems.plant import Plant
from rodlift_drake.verify.multibody import build_oracle

RATE = 10.0  # Hz: the spectrum test's sample rate (the corner frequencies are 0.07-0.5 Hz)
N = 2**17
NPERSEG = 2048


@pytest.fixture(scope="module")
def long_sample():
    wind = Wind(mean=(10.0, 0.0, 0.0), turbulence="severe", seed=11, rate_hz=RATE)
    return wind, wind.turbulence_samples(N)


def aliased_dryden(f_hz, sigma, length, speed, axis):
    """The one-sided PSD per Hz of the Dryden component sampled at RATE: the
    continuous form folded about the sampling frequency (sum over k of the two-sided
    density at f + k RATE), from ``dryden_psd`` (the closed form) alone."""
    total = np.zeros_like(f_hz)
    for k in range(-4000, 4001):
        total += math.pi * dryden_psd(
            2 * math.pi * np.abs(f_hz + k * RATE), sigma, length, speed, axis
        )
    return 2 * total


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_turbulence_spectrum_is_drydens(long_sample, axis):
    """Welch's PSD of 2^17 samples against the Dryden form (aliased at the sample
    rate, the exact spectrum of the exactly sampled process). Each Welch bin is an
    average of K = 127 Hann segments with 50 % overlap: relative standard deviation
    sqrt((1 + 2 * 0.167^2) / K) = 9.1 %. Averaged over bands of 32 bins (neighbours of
    a Hann estimate are correlated, about 16 independent) the band means have 2.3 %;
    tolerance 4 x that = 9 %. Measured: per-bin spread 9.2 %, band spread 1.8-2.7 %,
    worst band u 6.1 %, v 6.0 %, w 3.7 %."""
    wind, samples = long_sample
    sigma, length = wind.intensities_and_scales()
    f, psd = scipy.signal.welch(samples[:, axis], fs=RATE, nperseg=NPERSEG, detrend=False)
    ref = aliased_dryden(f, sigma[axis], length[axis], wind.speed, axis)
    ratio = (psd / ref)[1:-1]  # the end bins have half the degrees of freedom
    bands = ratio[: len(ratio) // 32 * 32].reshape(-1, 32).mean(axis=1)
    assert np.max(np.abs(bands - 1)) < 0.09, np.round(bands, 3)


def test_turbulence_variance_is_sigma_squared(long_sample):
    """The sample variance of each component against sigma^2. Its relative standard
    deviation is sqrt(2 int R(tau)^2 dtau / T) / sigma^2 (a Gaussian process over
    T = 13107 s), with int R^2 = int S(f)^2 df (Parseval, from the Dryden PSD):
    u 1.9 %, v 1.5 %, w 0.54 %; tolerance 4 of those; measured -2.9 %, -1.9 %,
    +0.31 %."""
    wind, samples = long_sample
    sigma, length = wind.intensities_and_scales()
    T = N / RATE
    f = np.linspace(0.0, 200.0, 400001)
    for axis in range(3):
        two_sided = math.pi * dryden_psd(
            2 * math.pi * f, sigma[axis], length[axis], wind.speed, axis
        )
        integral_r2 = 2 * np.trapezoid(two_sided**2, f)
        rel_std = math.sqrt(2 * integral_r2 / T) / sigma[axis] ** 2
        measured = samples[:, axis].var() / sigma[axis] ** 2 - 1
        assert abs(measured) < 4 * rel_std, (axis, measured, rel_std)


def test_low_altitude_model_fixed_points():
    """MIL-F-8785C's low-altitude forms: at 1000 ft they join the isotropic model
    (sigma_u = sigma_w, L_u = L_w = 1000 ft, since 0.177 + 0.000823 * 1000 = 1);
    sigma_w = 0.1 W20 (light: 15 kt); below 10 ft the 10 ft values."""
    sigma, length = intensities_and_scales("moderate", 1000 * FT)
    assert sigma[0] == pytest.approx(sigma[2], rel=1e-12)
    assert length == pytest.approx([1000 * FT] * 3, rel=1e-12)
    assert sigma[2] == pytest.approx(30 * KNOT * 0.1, rel=1e-12)
    light = intensities_and_scales("light", 50 * FT)[0]
    assert light[2] == pytest.approx(0.1 * 15 * 1852 / 3600, rel=1e-12)
    low, at_10ft = intensities_and_scales("light", 0.5), intensities_and_scales("light", 10 * FT)
    assert np.array_equal(low[0], at_10ft[0]) and np.array_equal(low[1], at_10ft[1])


def test_turbulence_seeding():
    """The same seed gives the same wind bit for bit, whatever order the samples are
    asked for (two objects); another seed another wind."""
    a = Wind(mean=(3.0, 1.0, 0.0), turbulence="light", seed=3)
    b = Wind(mean=(3.0, 1.0, 0.0), turbulence="light", seed=3)
    t = np.linspace(0.0, 90.0, 777)
    late = b.velocity(t[::-1])[:, ::-1]  # the late samples first
    assert np.array_equal(a.velocity(t), late)
    c = Wind(mean=(3.0, 1.0, 0.0), turbulence="light", seed=4)
    assert not np.allclose(a.velocity(t), c.velocity(t))
    # the mean: held samples of mean + turbulence; none: the mean exactly
    still = Wind(mean=(3.0, 1.0, 0.0))
    assert np.array_equal(still.velocity(t), np.repeat([[3.0], [1.0], [0.0]], len(t), axis=1))


def test_drag_formula():
    """Quadratic drag is determined by: antiparallel to v_rel, power -1/2 rho CdA
    |v_rel|^3, and only the relative velocity counts (the same after adding any c to
    the body's velocity and the wind)."""
    rng = np.random.default_rng(2)
    p = paper("manipulator")
    for _ in range(20):
        x = constrained_state(p, rng)
        wind = rng.normal(0.0, 3.0, 3)
        f = drag_forces(x, wind, 1.2, 0.04, 0.01)
        for body, (force, vel, cda) in enumerate(
            ((f[0:3], x[30:33], 0.04), (f[3:6], x[24:27], 0.01))
        ):
            rel = vel - wind
            speed = np.linalg.norm(rel)
            assert np.linalg.norm(np.cross(force, rel)) <= 1e-13 * np.linalg.norm(force) * speed
            assert force @ rel == pytest.approx(-0.6 * cda * speed**3, rel=1e-13), body
        shifted = x.copy()
        c = rng.normal(size=3)
        shifted[24:27] += c
        shifted[30:33] += c
        assert np.allclose(drag_forces(shifted, wind + c, 1.2, 0.04, 0.01), f, rtol=1e-13, atol=0)


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
def test_forced_plant_block_against_multibody_oracle(problem):
    """The Plant block with its f_ext port: the accelerations in its derivative
    against the MultibodyPlant with the same forces applied at the two centres of
    mass (ExternallyAppliedSpatialForce), at 30 random states, inputs and forces.
    Measured: 6.8e-14 (problem 1), 5.4e-14 (problem 2) relative to the largest
    acceleration; tolerance 1e-12 (the oracle's own solve is good to cond(M) eps,
    cond(M) ~ 5e3, tests/test_plant_oracle.py)."""
    p = paper(problem)
    oracle = build_oracle(p)
    plant = Plant(problem, p, None, True)
    ctx = plant.CreateDefaultContext()
    rng = np.random.default_rng(5)
    nu = plant.GetInputPort("u").size()
    worst = 0.0
    for _ in range(30):
        x = constrained_state(p, rng)
        u, force = random_input(p, nu, rng), rng.normal(0.0, 3.0, 6)
        plant.SetStateFromX(ctx, x)
        plant.GetInputPort("u").FixValue(ctx, u)
        plant.GetInputPort("f_ext").FixValue(ctx, force)
        zdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
        acc = oracle.accelerations(x, u, force)
        # z = (p, q_r, q_R, v, omega, Omega): v', omega', Omega'
        mine = np.concatenate([zdot[11:14], zdot[14:17], zdot[17:20]])
        theirs = np.concatenate([acc[0:3], acc[3:6], acc[9:12]])
        worst = max(worst, np.abs(mine - theirs).max() / np.abs(theirs).max())
    assert worst < 1e-12, worst


def test_plant_without_forces_has_no_port():
    """Without wind the Plant has only its u port, as before (the Diagram unchanged)."""
    plant = Plant("slung", paper("slung"))
    assert plant.num_input_ports() == 1
    assert not plant.HasInputPort("f_ext")


def test_still_wind_without_drag_is_the_plain_run():
    """A wind section with no mean, no turbulence and no drag area adds forces of zero:
    the forced plant (another CasADi function, another input port, no derivative
    cache) gives the run without a wind section bit for bit."""
    base = {"problem": "slung", "duration": 0.5}
    plain = simulate(base)
    still = simulate({**base, "wind": {}})
    names, data = plain.columns()
    still_names, still_data = still.columns()
    assert still_names == names + ["wind_x", "wind_y", "wind_z"]
    # W_stated is NaN at t = 0 in both (equal_nan)
    assert np.array_equal(data, still_data[:, : len(names)], equal_nan=True)
    assert still.summary["seeds"] == {"wind": 0}
    assert "seeds" not in plain.summary


def test_wind_in_the_diagram():
    """The Diagram's wind and drag blocks: named; a Diagram logger on the
    WindVelocity block's output sees ``Wind.velocity`` at the log times (samples at
    30 Hz, so most log times fall between samples; at a sample time, 1 ulp between
    the logger's and the update's times decides which side it sees, so either
    neighbour); the run's wind log is ``Wind.velocity``, and a seed repeats the run."""
    from pydrake.systems.analysis import Simulator

    from rodlift_drake.systems.diagram import build_closed_loop

    sc = load_scenario(
        {
            "problem": "manipulator",
            "duration": 0.3,
            "wind": {"mean_m_s": [3.0, 0.0, 0.0], "turbulence": "moderate", "seed": 5,
                     "drag": {"uav_m2": 0.04, "rod_m2": 0.01}, "rate_hz": 30.0},
        }
    )  # fmt: skip
    loop = build_closed_loop(sc.closed_loop_config(), logged=("x", "wind"))
    names = {s.get_name() for s in loop.diagram.GetSystems()}
    assert {"wind", "drag"} <= names
    sim = Simulator(loop.diagram)
    sim.AdvanceTo(sc.duration)
    log = loop.loggers["wind"].FindLog(sim.get_context())
    t = log.sample_times()
    k = sc.wind.index(t)
    on_sample = np.abs(t * 30.0 - np.round(t * 30.0)) < 1e-9
    left = np.all(log.data() == sc.wind.sample(k), axis=0)
    right = np.all(log.data() == sc.wind.sample(k + 1), axis=0)
    assert np.all(left | (on_sample & right)) and np.sum(~on_sample) >= 25
    run = simulate(sc)
    assert np.array_equal(run.logs["wind"], sc.wind.velocity(run.times))
    assert np.array_equal(simulate(sc).columns()[1], run.columns()[1], equal_nan=True)


@pytest.mark.parametrize(
    ("wind", "key"),
    [
        ({"mean_m_s": [1.0, 2.0]}, "wind.mean_m_s"),
        ({"turbulence": "gusty"}, "wind.turbulence"),
        ({"drag": {"uav_m2": -0.1}}, "wind.drag.uav_m2"),
        ({"seed": -1}, "wind.seed"),
        ({"rate_hz": 0.0}, "wind.rate_hz"),
    ],
)
def test_bad_wind_input(wind, key):
    """Bad input: ScenarioError (exit 2) naming the key."""
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario({"problem": "slung", "duration": 1.0, "wind": wind})


STEADY_WIND = {"mean_m_s": [3.0, 0.0, 0.0], "drag": {"uav_m2": 0.04, "rod_m2": 0.01}}
CARRIER_LEAD = {"preset": "carrier_1_7kg", "thrust_feedback": 5.0}


@pytest.mark.parametrize(
    ("problem", "duration", "measured", "vehicle"),
    [
        ("manipulator", 20.0, 4.5e-6, None),
        ("manipulator", 20.0, 1.44e-5, CARRIER_LEAD),
        # the fused conditions engine's fixed steps make this run about a minute
        pytest.param("slung", 30.0, 7.9e-8, None, marks=pytest.mark.slow),
    ],
    ids=["manipulator", "manipulator-carrier", "slung"],
)
def test_the_observers_absorb_a_steady_wind(problem, duration, measured, vehicle):
    """The robust controller's disturbance observers alone (no estimate) at the hover
    of ``hover_<problem>_nominal.yaml`` in a 3 m/s mean wind with drag on both bodies:
    the tracked point comes to rest on its reference (measured 4.5e-6 m in problem 1
    after 20 s, 7.9e-8 m in problem 2 after 30 s, the last 2 s), and the UAV holds the
    tilt that turns the thrust against the drag, arctan(F / ((m + M) g)) with
    F = rho (C_d A_uav + C_d A_rod) |w|^2 / 2 written out here (0.9469 deg; the
    summary's UAV attitude error is the angle from the hover's vertical axis). On the
    1.7 kg carrier with its 30 ms motors, lag compensation and thrust feedback 5 the
    same (1.44e-5 m): the lead predicts the wrench's rate along the observers' held
    estimates (along the model alone, the same hover of vehicle_manipulator_robust.yaml
    rested 2.08 mm off)."""
    from pathlib import Path

    path = Path(__file__).parents[1] / "diagrams" / f"hover_{problem}_nominal.yaml"
    data = {**load_scenario(path).resolved, "engine": "fused", "duration": duration}
    data.update(wind=STEADY_WIND, robust={"integral": True})
    if vehicle is not None:
        data["vehicle"] = vehicle
    summary = simulate(data).summary
    c = paper(problem)
    force = 0.5 * 1.225 * (0.04 + 0.01) * 3.0**2
    tilt = math.degrees(math.atan(force / ((c.m + c.M) * c.g)))
    error, uav = summary["position_error_tail_max_m"], summary["uav_attitude_error_tail_max_deg"]
    print(f"\n[steady wind, {problem}] {error:.3g} m, UAV {uav:.6f} deg, balance {tilt:.6f}")
    assert summary["position_error_tail_max_m"] < 3 * measured
    assert summary["uav_attitude_error_tail_max_deg"] == pytest.approx(tilt, abs=1e-4)
