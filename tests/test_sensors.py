"""Sensor noise (``rodlift_drake.model.sensors``, ``rodlift_drake.systems.sensors``):
the noise statistics against the configured deviations, the measured rotations
against the matrix exponential, SO(3) and S^2 kept, seeding, the Diagram's block
and the logs, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from helpers import GUIDE_NOISE, constrained_state
from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.sensors import SensorNoise, measure
from rodlift_drake.params import paper
from rodlift_drake.scenario import load_scenario
from rodlift_drake.simulation import simulate

NOISE = GUIDE_NOISE


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def test_noise_statistics():
    """60,000 samples: each of the 24 columns' standard deviation against the
    configured one (the sample standard deviation of N Gaussians has relative
    standard deviation 1/sqrt(2N) = 0.29 %; tolerance 4 x = 1.2 %; measured worst
    0.48 %), the means (|mean| / sigma < 4/sqrt(N) = 1.6 %; measured worst 1.1 %)
    and the correlations between columns (|rho| < 4/sqrt(N); measured worst 1.3 %).
    Recovered from x_meas of a random state by the rotations' logarithm
    (scipy's as_rotvec), the attitude noise has the same per-axis deviation
    (5000 samples: tolerance 4 %, measured 1.4 %)."""
    noise = SensorNoise(**NOISE)
    n = 60_000
    e = noise.samples(np.arange(n))
    sigma = noise.deviations()
    assert np.max(np.abs(e.std(axis=0) / sigma - 1)) < 4 / np.sqrt(2 * n)
    assert np.max(np.abs(e.mean(axis=0) / sigma)) < 4 / np.sqrt(n)
    rho = np.corrcoef(e.T) - np.eye(24)
    assert np.max(np.abs(rho)) < 4 / np.sqrt(n)
    p = paper("manipulator")
    x = constrained_state(p, np.random.default_rng(1))
    xs = np.repeat(x[:, None], 5000, axis=1)
    meas = measure(xs, e[:5000].T)
    R = x[15:24].reshape(3, 3)
    delta = Rotation.from_matrix(R.T @ meas[15:24].T.reshape(-1, 3, 3)).as_rotvec()
    assert np.max(np.abs(delta.std(axis=0) / NOISE["attitude_rad"] - 1)) < 4 / np.sqrt(2 * 5000)


def test_measured_rotations_stay_rotations():
    """r_meas = r exp(S(delta_r)), R_meas = R exp(S(delta_R)) against
    scipy.linalg.expm of the skew matrices (measured 2.2e-16; tolerance 2e-15);
    orthonormal (max |R^T R - I| measured 1.8e-15, the sampled true rotations' own
    rounding included; tolerance 4e-15), det 1, the rod axis r e3 a unit vector
    (|1 - |r e3|| measured 7.8e-16; tolerance 2e-15); the translational and rate
    parts are the state plus the noise."""
    rng = np.random.default_rng(3)
    p = paper("slung")
    noise = SensorNoise(**{**NOISE, "attitude_rad": 0.05})  # larger, to see the rotation
    worst = {"expm": 0.0, "ortho": 0.0, "unit": 0.0}
    for k in range(200):
        x = constrained_state(p, rng)
        e = noise.samples(k)
        m = measure(x, e)
        for sl, de in ((slice(3, 12), e[12:15]), (slice(15, 24), e[15:18])):
            got = m[sl].reshape(3, 3)
            ref = x[sl].reshape(3, 3) @ scipy.linalg.expm(skew(de))
            worst["expm"] = max(worst["expm"], np.abs(got - ref).max())
            worst["ortho"] = max(worst["ortho"], np.abs(got.T @ got - np.eye(3)).max())
            assert np.linalg.det(got) == pytest.approx(1.0, abs=1e-14)
        worst["unit"] = max(worst["unit"], abs(1 - np.linalg.norm(m[3:12].reshape(3, 3)[:, 2])))
        for a, b, de in ((0, 3, e[0:3]), (12, 15, e[3:6]), (24, 27, e[6:9]), (30, 33, e[9:12])):
            assert np.array_equal(m[a:b], x[a:b] + de)
        assert np.array_equal(m[27:30], x[27:30] + e[18:21])
        assert np.array_equal(m[33:36], x[33:36] + e[21:24])
    assert worst["expm"] < 2e-15 and worst["ortho"] < 4e-15 and worst["unit"] < 2e-15, worst


def test_noise_seeding():
    """The same seed, the same samples whatever the order they are asked in (two
    objects, one asked backwards across blocks); another seed, other samples."""
    a, b = SensorNoise(**NOISE), SensorNoise(**NOISE)
    k = np.arange(0, 20_000, 7)
    assert np.array_equal(a.samples(k), b.samples(k[::-1])[::-1])
    assert not np.allclose(a.samples(k), SensorNoise(**{**NOISE, "seed": 8}).samples(k))


def test_sensors_in_the_diagram():
    """The Diagram with a sensors section: a named ``sensors`` block; the run's
    ``meas`` log is ``SensorNoise.measured`` of its true state (what the Sensors block
    outputs at those times); the metrics stay on the true state (they equal the
    metrics recomputed from x alone); the same scenario gives the same run bit for
    bit, another seed another run; summary.json records the seed."""
    from rodlift_drake.metrics import summary_metrics
    from rodlift_drake.systems.diagram import build_closed_loop

    sc = load_scenario({"problem": "manipulator", "duration": 0.3, "sensors": NOISE})
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    assert "sensors" in {s.get_name() for s in loop.diagram.GetSystems()}
    run = simulate(sc)
    assert np.array_equal(run.logs["meas"], sc.sensors.measured(run.times, run.logs["x"]))
    assert run.column("meas.p_x")[3] != run.column("p_x")[3]
    jets = sc.reference.jet_matrix(sc.problem, run.times)
    _, metrics = summary_metrics(sc.problem, sc.plant_params, run.times, run.logs["x"], jets)
    assert all(run.summary[k] == v for k, v in metrics.items())
    assert run.summary["seeds"] == {"sensors": 7}
    again = simulate(sc)
    assert np.array_equal(again.columns()[1], run.columns()[1], equal_nan=True)
    other = simulate(sc.replace(sensors={**NOISE, "seed": 8}))
    assert not np.array_equal(other.logs["x"], run.logs["x"])


@pytest.mark.parametrize(
    ("sensors", "key"),
    [
        ({"position_m": -0.001}, "sensors.position_m"),
        ({"attitude_rad": -1.0}, "sensors.attitude_rad"),
        ({"seed": 1.5}, "sensors.seed"),
        ({"rate_hz": -5.0}, "sensors.rate_hz"),
        ({"noise": 1.0}, "sensors"),
    ],
)
def test_bad_sensor_input(sensors, key):
    """Bad input: ScenarioError (exit 2) naming the key."""
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        load_scenario({"problem": "slung", "duration": 1.0, "sensors": sensors})
