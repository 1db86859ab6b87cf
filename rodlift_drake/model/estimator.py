"""A state estimator between the sensors and the sampled controller (a scenario's
``estimator``).

Not part of the paper, whose controller reads the exact state. The flight computer
of ``rodlift_drake.model.sampling`` reads, at each sample t_k, a noisy measurement
x_meas (``rodlift_drake.model.sensors``); with an estimator it reads instead the
estimate x_hat_k of a constant-gain predictor-corrector run at the same samples:

- **Predict.** The estimate of the last sample is carried to t_k by the plant's own
  equations (9b)-(11) in the internal coordinates of ``model.embedding``
  (z = (p, q_r, q_R, v, omega, Omega), the joint constraint (3) exact, the rotations
  unit quaternions), with the constants the controller uses at t_k (its believed
  ones, or with the robust estimates those of the estimates: the controller's model)
  and the commands the actuators held over the period: with a delay d = n h + r the
  command in force at t_{k-1} until t_{k-1} + r, then the next one; with a vehicle
  the rotor commands through the motors' lag f' = (c - f)/T from the rotors'
  thrusts measured at t_{k-1} (``model.vehicle``), and the joint torque (problem 1)
  acting through (11) on both bodies. Classical Runge-Kutta 4, ``PREDICTION_STEPS``
  equal steps per piece.
- **Correct.** Each channel towards its measurement with a constant gain per axis,
  on the manifolds: the rod's (p, v) in the inertial frame, the rod's (r, omega) and
  the UAV's (R, Omega) in their body frames, the rotation's innovation the
  logarithm delta = log(R_pred^T R_meas) and its correction the exponential
  R <- R_pred exp(S(K_xx delta + K_xv e_w)) (as ``model.sensors`` applies its noise):

      [x; v] <- [x; v]_pred + K [e_x; e_v],   K = [[K_xx, K_xv], [K_vx, K_vv]],

  e_x, e_v the innovations of the attitude or position and of its rate. The UAV's
  P and V follow from the constraint; their measurements are not used (the joint
  makes them the rod's p + l r e3 and its rate, whose own measurements are used).
- **The gains** are each channel's steady-state Kalman gain for a double integrator
  per axis, x_{k+1} = x_k + h v_k, v_{k+1} = v_k + h a_k, with the configured
  measurement deviations and a white unmodelled acceleration of spectral density
  q^2 (the process noise Q = q^2 [[h^3/3, h^2/2], [h^2/2, h]]), from the discrete
  algebraic Riccati equation (``scipy.linalg.solve_discrete_are``):
  K = P (P + R)^-1, P the predicted covariance. A channel without process noise is
  not filtered (K = I: the estimate takes its measurement).

The first estimate is the first measurement (``initial_estimate``). With exact
measurements and the exact model the estimate is the true state up to the
prediction's integration error.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_are

from rodlift_drake.model.embedding import INTERNAL_SIZE, INTERNAL_SLICES, rotation_to_quat
from rodlift_drake.model.geometry import mat3, quat_rate, quat_to_rotation
from rodlift_drake.model.plant import STATE_SLICES

#: The channels, each a (quantity, rate) pair of one body: the rod's position and
#: velocity, the rod's attitude and body rate, the UAV's attitude and body rate.
CHANNELS = ("translation", "rod_rotation", "uav_rotation")
#: The gain vector: (K_xx, K_xv, K_vx, K_vv) of each channel in ``CHANNELS``' order.
GAIN_SIZE = 4 * len(CHANNELS)
#: Runge-Kutta 4 steps per piece of the prediction (a piece: one held command).
PREDICTION_STEPS = 2
#: Below this angle (rad) the logarithm and exponential use their series (the exact
#: forms divide 0 by 0 at the identity).
_SMALL_ANGLE = 1e-6


@dataclass(frozen=True)
class StateEstimator:
    """A scenario's estimator section: the process noise density q of each channel
    (None: the channel is not filtered) and the measurement deviations its gains are
    designed for (m, m/s, rad, rad/s per axis; by default the sensors section's)."""

    translation: float | None = None  # m/s^2/sqrt(Hz): the rod's (p, v)
    rod_rotation: float | None = None  # rad/s^2/sqrt(Hz): the rod's (r, omega)
    uav_rotation: float | None = None  # rad/s^2/sqrt(Hz): the UAV's (R, Omega)
    position_m: float = 0.0
    velocity_m_s: float = 0.0
    attitude_rad: float = 0.0
    body_rate_rad_s: float = 0.0

    def __post_init__(self) -> None:
        for name in CHANNELS:
            q = getattr(self, name)
            if q is not None and not (math.isfinite(q) and q > 0.0):
                raise ValueError(
                    f"estimator.{name} must be a positive process noise density "
                    f"(absent: the channel is not filtered), got {q!r}"
                )
        for name, value in self._deviations().items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"estimator.noise.{name} must be at least 0, got {value!r}")
        for name in CHANNELS:
            if getattr(self, name) is None:
                continue
            for key in self._channel_deviations(name):
                if getattr(self, key) <= 0.0:
                    raise ValueError(
                        f"estimator.{name} filters a channel whose measurement deviation "
                        f"estimator.noise.{key} is 0 (from the sensors section by default): "
                        "a Kalman gain needs a positive deviation; give it, or remove "
                        f"estimator.{name}"
                    )

    def _deviations(self) -> dict[str, float]:
        keys = ("position_m", "velocity_m_s", "attitude_rad", "body_rate_rad_s")
        return {k: getattr(self, k) for k in keys}

    @staticmethod
    def _channel_deviations(name: str) -> tuple[str, str]:
        if name == CHANNELS[0]:
            return "position_m", "velocity_m_s"
        return "attitude_rad", "body_rate_rad_s"

    @property
    def filtered(self) -> tuple[str, ...]:
        """The channels with a process noise (the others take their measurement)."""
        return tuple(c for c in CHANNELS if getattr(self, c) is not None)

    def channel_gain(self, name: str, period: float) -> np.ndarray:
        """The 2x2 gain K of the channel ``name`` at the sample period (module doc)."""
        q = getattr(self, name)
        if q is None:
            return np.eye(2)
        sx, sv = (getattr(self, k) for k in self._channel_deviations(name))
        return steady_state_gain(sx, sv, q, period)[0]

    def gains(self, period: float) -> np.ndarray:
        """The gain vector (``GAIN_SIZE``) at the sample period."""
        return np.concatenate([self.channel_gain(c, period).reshape(-1) for c in CHANNELS])


def double_integrator(period: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """(F, Q) of one axis over a period h: x' = v, v' = a with a white of density
    q^2, sampled exactly: F = [[1, h], [0, 1]], Q = q^2 [[h^3/3, h^2/2], [h^2/2, h]]."""
    h = period
    F = np.array([[1.0, h], [0.0, 1.0]])
    Q = q**2 * np.array([[h**3 / 3.0, h**2 / 2.0], [h**2 / 2.0, h]])
    return F, Q


def steady_state_gain(
    sigma_x: float, sigma_v: float, q: float, period: float
) -> tuple[np.ndarray, np.ndarray]:
    """(K, P) of the steady-state Kalman filter of ``double_integrator`` with both
    x and v measured (deviations sigma_x, sigma_v): P the predicted covariance, the
    solution of the discrete algebraic Riccati equation
    P = F P F^T - F P (P + R)^-1 P F^T + Q, and K = P (P + R)^-1."""
    F, Q = double_integrator(period, q)
    R = np.diag([sigma_x**2, sigma_v**2])
    P = solve_discrete_are(F.T, np.eye(2), Q, R)
    return P @ np.linalg.inv(P + R), P


def rotation_log(A: ca.SX) -> ca.SX:
    """delta with exp(S(delta)) = A, for a rotation A by less than pi:
    theta / sin(theta) vee((A - A^T) / 2), theta = atan2(sin, cos) from the skew part
    and the trace (the series 1 + s^2/6 near the identity)."""
    s = 0.5 * ca.vertcat(A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1])
    sin = ca.norm_2(s)
    cos = 0.5 * (A[0, 0] + A[1, 1] + A[2, 2] - 1.0)
    theta = ca.atan2(sin, cos)
    factor = ca.if_else(sin > _SMALL_ANGLE, theta / ca.fmax(sin, _SMALL_ANGLE), 1.0 + sin**2 / 6.0)
    return factor * s


def quat_times_exp(q: ca.SX, phi: ca.SX) -> ca.SX:
    """The unit quaternion of R(q) exp(S(phi)): q (x) (cos(|phi|/2), sin(|phi|/2)
    phi/|phi|), with q (x) (0, s) = 2 ``quat_rate``(q, s); normalised."""
    angle = ca.norm_2(phi)
    half = ca.if_else(
        angle > _SMALL_ANGLE,
        ca.sin(0.5 * angle) / ca.fmax(angle, _SMALL_ANGLE),
        0.5 - angle**2 / 48.0,
    )
    out = ca.cos(0.5 * angle) * q + 2.0 * quat_rate(q, half * phi)
    return out / ca.norm_2(out)


def _z(z: ca.SX, name: str) -> ca.SX:
    a, b = INTERNAL_SLICES[name]
    return z[a:b]


def _x(x: ca.SX, name: str) -> ca.SX:
    a, b = STATE_SLICES[name]
    return x[a:b]


def correct(z: ca.SX, x_meas: ca.SX, gains: ca.SX) -> ca.SX:
    """The corrected z of the prediction z towards the measurement x_meas (36) with
    the gain vector (module doc)."""
    out = {}
    k = [gains[4 * i : 4 * i + 4] for i in range(len(CHANNELS))]
    e_p = _x(x_meas, "p") - _z(z, "p")
    e_v = _x(x_meas, "v") - _z(z, "v")
    out["p"] = _z(z, "p") + k[0][0] * e_p + k[0][1] * e_v
    out["v"] = _z(z, "v") + k[0][2] * e_p + k[0][3] * e_v
    for gain, quat, rate, att in ((k[1], "q_r", "omega", "r"), (k[2], "q_R", "Omega", "R")):
        q = _z(z, quat)
        delta = rotation_log(quat_to_rotation(q).T @ mat3(_x(x_meas, att)))
        e_w = _x(x_meas, rate) - _z(z, rate)
        out[quat] = quat_times_exp(q, gain[0] * delta + gain[1] * e_w)
        out[rate] = _z(z, rate) + gain[2] * delta + gain[3] * e_w
    return ca.vertcat(*(out[name] for name in INTERNAL_SLICES))


def command_size(problem: str, kind: str) -> int:
    """The actuator command the prediction is driven by: the wrench u (ideal
    vehicle), else the rotor commands and (problem 1) the joint torque."""
    from rodlift_drake.model.problems import problem_of

    prob = problem_of(problem)
    if kind == "ideal":
        return prob.input_size
    return 4 + (3 if prob.has_joint_torque else 0)


@functools.cache
def estimator_function(problem: str, kind: str) -> ca.Function:
    """The estimator's step ``(z_hat, rotor_thrust, command_first, command_second,
    elapsed, remainder, x_meas, params, vehicle, gains) -> (z_next, x_hat)``:
    the estimate z_hat of the last sample predicted over ``elapsed`` seconds (the
    first min(elapsed, remainder) under ``command_first``, the rest under
    ``command_second``; a lagged vehicle's motors from the thrusts
    ``rotor_thrust`` measured at the last sample), then corrected towards x_meas
    (module doc); x_hat = x(z_next) with the constants ``params``. ``kind`` is the
    vehicle's (``model.vehicle.VEHICLE_KINDS``); ``rotor_thrust`` is empty and
    ``vehicle`` unused unless it lags. The same function for both engines."""
    from rodlift_drake.model.functions import OPTIONS, plant_functions, vehicle_functions
    from rodlift_drake.model.problems import problem_of
    from rodlift_drake.model.vehicle import ROTORS, VEHICLE_SIZE, motor_state_size
    from rodlift_drake.params import PARAM_SIZE

    prob = problem_of(problem)
    nm = motor_state_size(kind)
    nc = command_size(problem, kind)
    z0 = ca.SX.sym("z_hat", INTERNAL_SIZE)
    f0 = ca.SX.sym("rotor_thrust", nm)
    first = ca.SX.sym("command_first", nc)
    second = ca.SX.sym("command_second", nc)
    elapsed = ca.SX.sym("elapsed")
    remainder = ca.SX.sym("remainder")
    x_meas = ca.SX.sym("x_meas", 36)
    pv = ca.SX.sym("params", PARAM_SIZE)
    vp = ca.SX.sym("vehicle", VEHICLE_SIZE)
    gains = ca.SX.sym("gains", GAIN_SIZE)
    zdot = plant_functions(problem)["zdot"]
    vfs = vehicle_functions(problem) if kind != "ideal" else None
    joint = prob.has_joint_torque

    def rates(z, f, cmd):
        if kind == "ideal":
            return zdot(z, cmd, pv), ca.SX(0, 1)
        rotor, tau_m = cmd[0:ROTORS], cmd[ROTORS:] if joint else ca.SX(0, 1)
        if nm == 0:  # the rotors make their commands at once
            return zdot(z, vfs["plant_input"](rotor, tau_m, vp), pv), ca.SX(0, 1)
        return zdot(z, vfs["plant_input"](f, tau_m, vp), pv), vfs["motors"](f, rotor, vp)

    z, f = z0, f0
    a = ca.fmin(elapsed, remainder)
    for length, cmd in ((a, first), (elapsed - a, second)):
        dt = length / PREDICTION_STEPS
        for _ in range(PREDICTION_STEPS):
            k1z, k1f = rates(z, f, cmd)
            k2z, k2f = rates(z + 0.5 * dt * k1z, f + 0.5 * dt * k1f, cmd)
            k3z, k3f = rates(z + 0.5 * dt * k2z, f + 0.5 * dt * k2f, cmd)
            k4z, k4f = rates(z + dt * k3z, f + dt * k3f, cmd)
            z = z + dt / 6.0 * (k1z + 2 * k2z + 2 * k3z + k4z)
            f = f + dt / 6.0 * (k1f + 2 * k2f + 2 * k3f + k4f)
    z_next = correct(z, x_meas, gains)
    x_hat = plant_functions(problem)["x_of_z"](z_next, pv)
    return ca.Function(
        f"estimator_{problem}_{kind}",
        [z0, f0, first, second, elapsed, remainder, x_meas, pv, vp, gains],
        [z_next, x_hat],
        [
            "z_hat",
            "rotor_thrust",
            "command_first",
            "command_second",
            "elapsed",
            "remainder",
            "x_meas",
            "params",
            "vehicle",
            "gains",
        ],
        ["z_next", "x_hat"],
        OPTIONS,
    )


def initial_estimate(x_meas: np.ndarray) -> np.ndarray:
    """The first estimate: z of the first measurement (its rotations as unit
    quaternions; the UAV's P and V, which z does not hold, are not used)."""
    x = np.asarray(x_meas, dtype=float).reshape(36)
    blk = {k: x[a:b] for k, (a, b) in STATE_SLICES.items()}
    return np.concatenate(
        [
            blk["p"],
            rotation_to_quat(blk["r"].reshape(3, 3)),
            rotation_to_quat(blk["R"].reshape(3, 3)),
            blk["v"],
            blk["omega"],
            blk["Omega"],
        ]
    )


__all__ = [
    "CHANNELS",
    "GAIN_SIZE",
    "PREDICTION_STEPS",
    "StateEstimator",
    "command_size",
    "correct",
    "double_integrator",
    "estimator_function",
    "initial_estimate",
    "quat_times_exp",
    "rotation_log",
    "steady_state_gain",
]
