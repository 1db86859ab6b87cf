"""Invariants of the plant along Drake ``Simulator`` runs of ``Plant``, with
error-controlled integrators at target accuracy 1e-10 (RK5 unless stated; the
Simulator's default RK3 and others are exercised too).

(a) Proposition 1: e3^T omega is constant when e3^T tau_m = 0 (time-varying
    inputs from Drake ``Sine`` sources), and grows as t tau_m3 / jzz otherwise.
(b) Zero inputs: total energy (kinetic + m g p_z + M g P_z) is conserved; the
    total linear momentum obeys m v + M V = (m v + M V)(0) - (m+M) g e3 t; the
    angular momentum about the system's centre of mass is conserved. (Uniform
    gravity acts at each body's centre of mass, so its torque about the system's
    centre of mass is sum_i (p_i - c) x (-m_i g e3) = -(sum_i m_i (p_i - c)) x g e3
    = 0; the ball-joint force pair acts at one point and the tau_m pair cancels,
    so internal wrenches drop out too. Hence the momentum laws also hold with a
    nonzero joint torque tau_m, when energy is not conserved.)
(c) 60 s run (slow): the output x stays on the constraint set (3) to 1e-9.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput, Sine

from helpers import E3, skew
from rodlift_drake.params import paper
from rodlift_drake.systems.plant import Plant

ACCURACY = 1e-10


def rotation(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = skew(axis)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def initial_state(params, omega, Omega, v=(0.1, -0.2, 0.05), tilt=0.4, uav_tilt=0.2):
    r = rotation([1.0, 0.3, 0.0], tilt)
    R = rotation([-0.2, 1.0, 0.1], uav_tilt)
    p = np.array([0.3, -0.1, 1.0])
    v, omega, Omega = (np.asarray(a, dtype=float) for a in (v, omega, Omega))
    P = p + params.l * r @ E3
    V = v + params.l * r @ skew(omega) @ E3
    return np.concatenate([p, r.ravel(), P, R.ravel(), v, omega, V, Omega])


def simulate(system, params, x0, u_const, amplitudes, frequencies, phases, t_final,
             log_period=0.01, integrator="runge_kutta5"):  # fmt: skip
    """Run Plant with u(t) = u_const + amplitudes * sin(frequencies t + phases)
    under an error-controlled integrator (``integrator``: a name for
    ``ResetIntegratorFromFlags``, or "default": the Simulator's own, RK3) with
    target accuracy 1e-10; return (t, x log, plant, final plant context)."""
    nu = len(u_const)
    builder = DiagramBuilder()
    plant = builder.AddSystem(Plant(system=system, params=params, x0=x0))
    sine = builder.AddSystem(
        Sine(
            np.asarray(amplitudes, float), np.asarray(frequencies, float), np.asarray(phases, float)
        )
    )
    const = builder.AddSystem(ConstantVectorSource(np.asarray(u_const, dtype=float)))
    adder = builder.AddSystem(Adder(2, nu))
    builder.Connect(sine.get_output_port(0), adder.get_input_port(0))
    builder.Connect(const.get_output_port(), adder.get_input_port(1))
    builder.Connect(adder.get_output_port(), plant.get_input_port(0))
    logger = LogVectorOutput(plant.GetOutputPort("x"), builder, log_period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    if integrator == "default":
        integ = simulator.get_mutable_integrator()
        integ.set_maximum_step_size(0.05)
    else:
        integ = ResetIntegratorFromFlags(simulator, integrator, 0.05)
    assert not integ.get_fixed_step_mode()
    integ.set_target_accuracy(ACCURACY)
    try:
        simulator.Initialize()
        simulator.AdvanceTo(t_final)
    except SystemExit as exc:  # a DRAKE_DEMAND failure inside the integrator
        pytest.fail(f"Drake aborted integrating Plant with {integrator!r}: {exc}")
    log = logger.FindLog(simulator.get_context())
    plant_ctx = plant.GetMyContextFromRoot(simulator.get_context())
    return log.sample_times(), log.data().T, plant, plant_ctx


def hover_thrust(params):
    return (params.m + params.M) * params.g


# --- (a) Proposition 1 ----------------------------------------------------------------


@pytest.mark.parametrize(
    "integrator",
    ["default", "runge_kutta3", "runge_kutta5", "bogacki_shampine3", "radau3"],
)
def test_plant_runs_under_error_controlled_integrators(integrator):
    """Drake's error-controlled integrators (the Simulator's default is RK3)
    measure the state error through the system's q/v structure."""
    params = paper("manipulator")
    x0 = initial_state(params, omega=(0.6, -0.4, 1.3), Omega=(0.2, 0.1, -0.5))
    u_const = np.array([hover_thrust(params), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    t, x, _, _ = simulate("manipulator", params, x0, u_const, np.full(7, 0.01), np.ones(7),
                          np.zeros(7), 0.05, integrator=integrator)  # fmt: skip
    assert t[-1] == pytest.approx(0.05) and np.all(np.isfinite(x))


@pytest.mark.parametrize(
    "system,integrator",
    [("manipulator", "default"), ("slung", "runge_kutta3"),
     ("manipulator", "runge_kutta5"), ("slung", "runge_kutta5")],
)  # fmt: skip
def test_proposition_1_axial_spin_constant(system, integrator):
    params = paper(system)
    nu = 7 if system == "manipulator" else 4
    x0 = initial_state(params, omega=(0.6, -0.4, 1.3), Omega=(0.2, 0.1, -0.5))
    u_const = np.zeros(nu)
    u_const[0] = hover_thrust(params)
    amplitudes = [1.5, 0.02, -0.015, 0.01, 0.03, -0.02, 0.0][:nu]  # e3^T tau_m = 0
    frequencies = [2.0, 3.0, 1.7, 2.3, 2.9, 1.1, 5.0][:nu]
    phases = [0.3, 0.0, 1.0, 0.5, 0.2, 0.7, 0.0][:nu]
    t, x, _, _ = simulate(system, params, x0, u_const, amplitudes, frequencies, phases, 1.0,
                          integrator=integrator)  # fmt: skip
    assert t[-1] == pytest.approx(1.0)
    omega = x[:, 27:30]
    # The inputs really excite the other components.
    assert np.ptp(omega[:, 0]) > 1e-2 and np.ptp(omega[:, 1]) > 1e-2
    drift = np.max(np.abs(omega[:, 2] - 1.3))
    print(
        f"\n[Prop. 1] {system} ({integrator}): max |e3^T omega(t) - e3^T omega(0)| over 1 s"
        f" = {drift:.3g}"
    )
    assert drift < 1e-10


def test_proposition_1_axial_spin_under_constant_axial_torque():
    params = paper("manipulator")
    x0 = initial_state(params, omega=(0.6, -0.4, 1.3), Omega=(0.2, 0.1, -0.5))
    tau_m3 = 5e-4
    u_const = np.array([hover_thrust(params), 0.0, 0.0, 0.0, 0.0, 0.0, tau_m3])
    amplitudes = [1.5, 0.02, -0.015, 0.01, 0.03, -0.02, 0.0]
    frequencies = [2.0, 3.0, 1.7, 2.3, 2.9, 1.1, 5.0]
    t, x, _, _ = simulate("manipulator", params, x0, u_const, amplitudes, frequencies,
                          np.zeros(7), 2.0)  # fmt: skip
    expected = 1.3 + t * tau_m3 / params.jzz
    err = np.max(np.abs(x[:, 29] - expected)) / max(1.0, np.max(np.abs(expected)))
    print(
        f"\n[Prop. 1] constant tau_m3: max rel |omega3(t) - omega3(0) - t tau_m3/jzz| = {err:.3g}"
    )
    assert err < 1e-10


# --- (b) energy and momenta ----------------------------------------------------------


def energy(params, x):
    m, M, g = params.m, params.M, params.g
    j = np.array([params.jxy, params.jxy, params.jzz])
    J = np.array(params.J)
    v, omega, V, Omega = x[:, 24:27], x[:, 27:30], x[:, 30:33], x[:, 33:36]
    kinetic = 0.5 * (
        m * np.sum(v**2, 1)
        + np.sum(j * omega**2, 1)
        + M * np.sum(V**2, 1)
        + np.sum(J * Omega**2, 1)
    )
    return kinetic + m * g * x[:, 2] + M * g * x[:, 14]


def linear_momentum(params, x):
    return params.m * x[:, 24:27] + params.M * x[:, 30:33]


def angular_momentum_about_cm(params, x):
    m, M = params.m, params.M
    j = np.diag([params.jxy, params.jxy, params.jzz])
    J = np.diag(params.J)
    out = []
    for row in x:
        p, r, P, R = row[0:3], row[3:12].reshape(3, 3), row[12:15], row[15:24].reshape(3, 3)
        v, omega, V, Omega = row[24:27], row[27:30], row[30:33], row[33:36]
        c = (m * p + M * P) / (m + M)
        vc = (m * v + M * V) / (m + M)
        L = m * np.cross(p - c, v - vc) + M * np.cross(P - c, V - vc)
        out.append(L + r @ j @ omega + R @ J @ Omega)
    return np.array(out)


@pytest.mark.parametrize("system", ["manipulator", "slung"])
def test_zero_input_conservation_laws(system):
    params = paper(system)
    nu = 7 if system == "manipulator" else 4
    x0 = initial_state(params, omega=(1.0, -0.5, 0.8), Omega=(0.4, 0.3, -0.6), v=(0.2, -0.1, 0.5))
    t, x, _, _ = simulate(system, params, x0, np.zeros(nu), np.zeros(nu), np.ones(nu),
                          np.zeros(nu), 3.0)  # fmt: skip
    E = energy(params, x)
    e_err = np.max(np.abs(E - E[0])) / max(1.0, np.max(np.abs(E)))
    lin = linear_momentum(params, x)
    lin_ref = lin[0] - (params.m + params.M) * params.g * np.outer(t, E3)
    p_err = np.max(np.abs(lin - lin_ref)) / max(1.0, np.max(np.abs(lin_ref)))
    L = angular_momentum_about_cm(params, x)
    L_err = np.max(np.abs(L - L[0])) / max(1.0, np.max(np.abs(L)))
    print(
        f"\n[zero input] {system}, 3 s: rel drift energy {e_err:.3g}, "
        f"linear momentum {p_err:.3g}, angular momentum about cm {L_err:.3g}"
    )
    # Sanity: the motion is not trivial (energy moves between its terms).
    assert np.ptp(x[:, 2]) > 1.0 and np.ptp(x[:, 27]) > 1e-2
    assert e_err < 1e-8
    assert p_err < 1e-8
    assert L_err < 1e-8


def test_momenta_conserved_with_internal_joint_torque():
    """tau_m is an internal torque pair: momenta laws hold, energy does not."""
    params = paper("manipulator")
    x0 = initial_state(params, omega=(1.0, -0.5, 0.8), Omega=(0.4, 0.3, -0.6))
    amplitudes = [0.0, 0.0, 0.0, 0.0, 0.03, -0.02, 0.004]
    t, x, _, _ = simulate("manipulator", params, x0, np.zeros(7), amplitudes,
                          [1.0, 1.0, 1.0, 1.0, 2.1, 1.3, 3.0], np.full(7, 0.4), 2.0)  # fmt: skip
    lin = linear_momentum(params, x)
    lin_ref = lin[0] - (params.m + params.M) * params.g * np.outer(t, E3)
    L = angular_momentum_about_cm(params, x)
    E = energy(params, x)
    p_err = np.max(np.abs(lin - lin_ref)) / max(1.0, np.max(np.abs(lin_ref)))
    L_err = np.max(np.abs(L - L[0])) / max(1.0, np.max(np.abs(L)))
    print(f"\n[tau_m only] linear momentum {p_err:.3g}, angular momentum {L_err:.3g}, "
          f"energy change {np.ptp(E):.3g} J")  # fmt: skip
    assert p_err < 1e-8 and L_err < 1e-8
    assert np.ptp(E) > 1e-4


# --- (c) constraint drift over a long run ----------------------------------------------


def constraint_drift(params, x):
    l = params.l
    worst = {"|r^T r - I|": 0.0, "|R^T R - I|": 0.0, "|P - p - l r e3|": 0.0,
             "|V - v - l r S(omega) e3|": 0.0}  # fmt: skip
    for row in x:
        p, r, P, R = row[0:3], row[3:12].reshape(3, 3), row[12:15], row[15:24].reshape(3, 3)
        v, omega, V = row[24:27], row[27:30], row[30:33]
        vals = (
            np.max(np.abs(r.T @ r - np.eye(3))),
            np.max(np.abs(R.T @ R - np.eye(3))),
            np.max(np.abs(P - p - l * r @ E3)),
            np.max(np.abs(V - v - l * r @ skew(omega) @ E3)),
        )
        for key, val in zip(worst, vals, strict=True):
            worst[key] = max(worst[key], float(val))
    return worst


@pytest.mark.slow
@pytest.mark.parametrize("system", ["manipulator", "slung"])
def test_long_run_stays_on_the_constraint_set(system):
    params = paper(system)
    nu = 7 if system == "manipulator" else 4
    x0 = initial_state(params, omega=(0.3, -0.2, 0.4 if nu == 7 else 0.0),
                       Omega=(0.0, 0.0, 0.2), v=(0.0, 0.0, 0.0), uav_tilt=0.0)  # fmt: skip
    u_const = np.zeros(nu)
    u_const[0] = hover_thrust(params)
    # Small zero-mean torques (cosines, so the UAV's rates stay zero-mean).
    amplitudes = [0.2, 1e-4, -1e-4, 5e-5, 2e-4, -2e-4, 1e-4][:nu]
    frequencies = [1.3, 2.0, 2.5, 1.5, 1.7, 2.2, 3.1][:nu]
    phases = [0.0] + [np.pi / 2] * (nu - 1)
    t, x, plant, ctx = simulate(system, params, x0, u_const, amplitudes, frequencies, phases,
                                60.0, log_period=0.005)  # fmt: skip
    assert t[-1] == pytest.approx(60.0)
    drift = constraint_drift(params, x)
    z = ctx.get_continuous_state_vector().CopyToVector()
    quat_norm_err = max(abs(np.linalg.norm(z[3:7]) - 1.0), abs(np.linalg.norm(z[7:11]) - 1.0))
    excursion = np.max(np.abs(x[:, 0:3] - x0[0:3]))
    print(f"\n[60 s drift] {system} ({len(t)} samples, max position excursion {excursion:.3g} m):")
    for key, val in drift.items():
        print(f"  max {key:28s} = {val:.3g}")
    print(f"  internal | |q| - 1 | at t = 60 s (not in x) = {quat_norm_err:.3g}")
    assert np.all(np.isfinite(x)) and excursion < 50.0
    for key, val in drift.items():
        assert val < 1e-9, key
