"""A state estimator between the sensors and the sampled controller (a scenario's
``estimator``).

Not part of the paper, whose controller reads the exact state. The flight computer
of ``rodlift_drake.model.sampling`` reads, at each sample t_k = k h, a noisy
measurement x_meas (``rodlift_drake.model.sensors``); with an estimator it reads
instead the estimate x_hat_k of a constant-gain predictor-corrector run at the same
samples (``estimator_function``, the one function of both engines):

- **Predict.** The estimate of the last sample is carried to t_k by the plant's own
  equations (9b)-(11) in the internal coordinates of ``model.embedding``
  (z = (p, q_r, q_R, v, omega, Omega): the joint constraint (3) exact, the rotations
  unit quaternions), with the constants the controller uses at t_k (its believed
  ones; with the robust estimates those of the estimates: the controller's model),
  driven by the commands the actuators held: with a delay d = n h + r, the command
  in force at t_{k-1} until t_{k-1} + r, then the next one; with a vehicle the rotor
  commands through the motors' lag f' = (c - f)/T from the thrusts measured at
  t_{k-1} (``model.vehicle``), and problem 1's joint torque through (11) on both
  bodies. Classical Runge-Kutta 4, ``PREDICTION_STEPS`` steps per held command.
- **Correct.** z <- z_pred moved by K nu (``correct``): nu (24) the innovation of every
  measured block of x in the inertial frame, a rotation's R log(R_pred^T R_meas), a
  body rate's R (Omega_meas - Omega_pred), the UAV's P and V against the
  prediction's p + l r e3 and its rate (3), (7); K nu (18) the correction of
  (p, the rod's rotation, the UAV's rotation, v, omega, Omega), applied on the
  manifolds: R <- exp(S(dtheta)) R_pred (as ``model.sensors`` applies its noise),
  Omega <- Omega_pred + R^T dOmega.
- **The gain** K is the steady-state Kalman gain of the hover (``coupled_gain``):
  the prediction and the innovation linearized there (``hover_linearization``, exact
  derivatives), the measurement covariance from the deviations (per axis, per body),
  and the process noise a white unmodelled acceleration of density q on each body's
  velocity (translation) and body rates (rod, UAV), through the linearization over a
  period; the discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``)
  gives P and K = P H^T (H P H^T + R)^-1. The joint couples the channels: the UAV's
  position and the rod's correct the rod's axis, the bodies' velocities its rate.
  With ``coupled`` false each channel has its own gain instead, a double integrator
  per axis (``steady_state_gain``), and P, V are not used.

The prior at t = 0 is the initial state, corrected by the first measurement: the
flight computer flew the vehicle there before t = 0, as the sampled controller
assumes. With exact measurements and the exact model the estimate is the true state
up to the prediction's integration error.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_are

from rodlift_drake.model.embedding import INTERNAL_SIZE, INTERNAL_SLICES
from rodlift_drake.model.geometry import mat3, quat_rate, quat_to_rotation
from rodlift_drake.model.plant import STATE_SLICES
from rodlift_drake.model.sampling import rk4_step

#: The channels, each a (quantity, rate) pair of one body: the rod's position and
#: velocity, the rod's attitude and body rate, the UAV's attitude and body rate.
CHANNELS = ("translation", "rod_rotation", "uav_rotation")
#: The estimate's error coordinates (18, inertial frame): in the order of z.
ERROR_BLOCKS = ("p", "r", "R", "v", "omega", "Omega")
ERROR_SIZE = 3 * len(ERROR_BLOCKS)
#: The innovation (24, inertial frame): every block of the measured x.
MEASURED_SIZE = 3 * len(STATE_SLICES)
#: The gain K (ERROR_SIZE x MEASURED_SIZE), row-major.
GAIN_SIZE = ERROR_SIZE * MEASURED_SIZE
#: Runge-Kutta 4 steps per piece of the prediction (a piece: one held command).
PREDICTION_STEPS = 2
#: Below this angle (rad) the logarithm and exponential use their series (the exact
#: forms divide 0 by 0 at the identity).
_SMALL_ANGLE = 1e-6


#: The default process noise densities (``StateEstimator``), m/s^2/sqrt(Hz) and
#: rad/s^2/sqrt(Hz): stable in both problems on the carrier (docs: guides/conditions,
#: "A state estimator", which also shows what a smaller ``uav_rotation`` buys in
#: problem 2 and what it costs).
DEFAULT_PROCESS = {"translation": 0.01, "rod_rotation": 0.003, "uav_rotation": 0.01}
_DEVIATIONS = ("position_m", "velocity_m_s", "attitude_rad", "body_rate_rad_s")


@dataclass(frozen=True)
class StateEstimator:
    """A scenario's estimator section: the process noise density q of each channel
    (m/s^2/sqrt(Hz) for the translation, rad/s^2/sqrt(Hz) for the rotations), the
    measurement deviations its gain is designed for (m, m/s, rad, rad/s per axis; the
    scenario takes the sensors section's by default) and whether the gain couples
    the channels (module doc)."""

    translation: float = DEFAULT_PROCESS["translation"]  # the rod's (p, v)
    rod_rotation: float = DEFAULT_PROCESS["rod_rotation"]  # the rod's (r, omega)
    uav_rotation: float = DEFAULT_PROCESS["uav_rotation"]  # the UAV's (R, Omega)
    position_m: float = 0.0
    velocity_m_s: float = 0.0
    attitude_rad: float = 0.0
    body_rate_rad_s: float = 0.0
    coupled: bool = True
    # for the studies (not scenario keys): the prediction's constants, "controller"
    # (those the controller uses now: with the robust estimates, the estimates'),
    # "prior" (controller_model, the estimates ignored) or "plant" (the true ones)
    model: str = "controller"

    def __post_init__(self) -> None:
        for name in CHANNELS:
            q = getattr(self, name)
            if not (isinstance(q, (int, float)) and math.isfinite(q) and q > 0.0):
                raise ValueError(
                    f"estimator.{name} must be a positive process noise density, got {q!r}"
                )
        for name in _DEVIATIONS:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(
                    f"estimator.noise.{name} must be a positive deviation (the gain "
                    f"weighs every measurement by it; by default the sensors section's), "
                    f"got {value!r}"
                )
        if self.model not in ("controller", "prior", "plant"):
            raise ValueError(f"estimator: unknown prediction model {self.model!r}")

    @staticmethod
    def _channel_deviations(name: str) -> tuple[str, str]:
        if name == CHANNELS[0]:
            return "position_m", "velocity_m_s"
        return "attitude_rad", "body_rate_rad_s"

    def channel_gain(self, name: str, period: float) -> np.ndarray:
        """The 2x2 gain of the channel ``name`` alone at the sample period
        (``steady_state_gain``)."""
        sx, sv = (getattr(self, k) for k in self._channel_deviations(name))
        return steady_state_gain(sx, sv, getattr(self, name), period)[0]

    def decoupled_gain(self, period: float) -> np.ndarray:
        """K (18 x 24) of ``coupled`` false: each channel's 2x2 gain on its own two
        innovations, the same on every axis; the UAV's P and V not used."""
        K = np.zeros((ERROR_SIZE, MEASURED_SIZE))
        rows = {name: 3 * i for i, name in enumerate(ERROR_BLOCKS)}
        cols = {name: 3 * i for i, name in enumerate(STATE_SLICES)}
        pairs = {"translation": ("p", "v"), "rod_rotation": ("r", "omega")}
        pairs["uav_rotation"] = ("R", "Omega")
        for channel, (x, v) in pairs.items():
            k = self.channel_gain(channel, period)
            for (i, a), (j, b) in itertools.product(enumerate((x, v)), repeat=2):
                K[rows[a] : rows[a] + 3, cols[b] : cols[b] + 3] = k[i, j] * np.eye(3)
        return K

    def gain(
        self, problem: str, kind: str, params: np.ndarray, vehicle: np.ndarray, period: float
    ) -> np.ndarray:
        """K (18 x 24) for ``problem`` with a vehicle of ``kind`` (its numbers
        ``vehicle``), the controller's constants ``params`` and the sample period:
        ``coupled_gain``'s, or ``decoupled_gain``'s."""
        if not self.coupled:
            return self.decoupled_gain(period)
        key = (problem, kind, tuple(np.asarray(params, float)), tuple(np.asarray(vehicle, float)))
        return _coupled_gain_cached(self, *key, float(period))[0]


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
    and the trace (near the identity the series 1 + sin^2/6, in sin^2 so that the
    derivatives exist there too)."""
    s = 0.5 * ca.vertcat(A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1])
    sin2 = ca.sumsqr(s)
    small = sin2 < _SMALL_ANGLE**2
    sin = ca.sqrt(ca.fmax(sin2, _SMALL_ANGLE**2))
    cos = 0.5 * (A[0, 0] + A[1, 1] + A[2, 2] - 1.0)
    factor = ca.if_else(small, 1.0 + sin2 / 6.0, ca.atan2(sin, cos) / sin)
    return factor * s


def quat_times_exp(q: ca.SX, phi: ca.SX) -> ca.SX:
    """The unit quaternion of R(q) exp(S(phi)): q (x) (cos(|phi|/2), sin(|phi|/2)
    phi/|phi|), with q (x) (0, s) = 2 ``quat_rate``(q, s); normalised (near phi = 0
    the series in |phi|^2)."""
    angle2 = ca.sumsqr(phi)
    small = angle2 < _SMALL_ANGLE**2
    angle = ca.sqrt(ca.fmax(angle2, _SMALL_ANGLE**2))
    half = ca.if_else(small, 0.5 - angle2 / 48.0, ca.sin(0.5 * angle) / angle)
    cos = ca.if_else(small, 1.0 - angle2 / 8.0, ca.cos(0.5 * angle))
    out = cos * q + 2.0 * quat_rate(q, half * phi)
    return out / ca.norm_2(out)


def _z(z: ca.SX, name: str) -> ca.SX:
    a, b = INTERNAL_SLICES[name]
    return z[a:b]


def _x(x: ca.SX, name: str) -> ca.SX:
    a, b = STATE_SLICES[name]
    return x[a:b]


def innovation(z: ca.SX, x_meas: ca.SX, pv: ca.SX) -> ca.SX:
    """nu (24): the measurement x_meas minus the prediction z, block by block in the
    order of x (p, r, P, R, v, omega, V, Omega), in the inertial frame: a rotation's
    block is R log(R^T R_meas) (R the prediction's), a body rate's R (Omega_meas -
    Omega); P and V those of the prediction through the joint (3), (7)."""
    from rodlift_drake.model.embedding import internal_to_state

    x = internal_to_state(z, pv)
    r, R = quat_to_rotation(_z(z, "q_r")), quat_to_rotation(_z(z, "q_R"))
    nu = {name: _x(x_meas, name) - _x(x, name) for name in ("p", "P", "v", "V")}
    nu["r"] = r @ rotation_log(r.T @ mat3(_x(x_meas, "r")))
    nu["R"] = R @ rotation_log(R.T @ mat3(_x(x_meas, "R")))
    nu["omega"] = r @ (_x(x_meas, "omega") - _z(z, "omega"))
    nu["Omega"] = R @ (_x(x_meas, "Omega") - _z(z, "Omega"))
    return ca.vertcat(*(nu[name] for name in STATE_SLICES))


def apply_correction(z: ca.SX, delta: ca.SX) -> ca.SX:
    """z moved by delta (18: p, the rod's rotation, the UAV's rotation, v, omega,
    Omega, inertial frame, ``ERROR_BLOCKS``): p + dp, R exp(S(R^T dtheta)) (=
    exp(S(dtheta)) R), Omega + R^T dOmega, ..."""
    d = {name: delta[3 * i : 3 * i + 3] for i, name in enumerate(ERROR_BLOCKS)}
    r, R = quat_to_rotation(_z(z, "q_r")), quat_to_rotation(_z(z, "q_R"))
    out = {
        "p": _z(z, "p") + d["p"],
        "q_r": quat_times_exp(_z(z, "q_r"), r.T @ d["r"]),
        "q_R": quat_times_exp(_z(z, "q_R"), R.T @ d["R"]),
        "v": _z(z, "v") + d["v"],
        "omega": _z(z, "omega") + r.T @ d["omega"],
        "Omega": _z(z, "Omega") + R.T @ d["Omega"],
    }
    return ca.vertcat(*(out[name] for name in INTERNAL_SLICES))


def correct(z: ca.SX, x_meas: ca.SX, gain: ca.SX, pv: ca.SX) -> ca.SX:
    """The corrected z of the prediction z towards the measurement x_meas (36):
    z moved by K nu (``innovation``, ``apply_correction``), K (18 x 24) the gain
    (``gain``: its entries row-major)."""
    K = ca.reshape(gain, MEASURED_SIZE, ERROR_SIZE).T
    return apply_correction(z, K @ innovation(z, x_meas, pv))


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

    y = ca.vertcat(z0, f0)
    a = ca.fmin(elapsed, remainder)
    for length, cmd in ((a, first), (elapsed - a, second)):
        dt = length / PREDICTION_STEPS

        def rate(y, _t, cmd=cmd):
            return ca.vertcat(*rates(y[:INTERNAL_SIZE], y[INTERNAL_SIZE:], cmd))

        for _ in range(PREDICTION_STEPS):
            y = rk4_step(rate, y, 0.0, dt)
    z_next = correct(y[:INTERNAL_SIZE], x_meas, gains, pv)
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


def hover_linearization(
    problem: str, kind: str, pv: np.ndarray, vehicle: np.ndarray, period: float
) -> tuple[np.ndarray, np.ndarray]:
    """(A, H) of the estimator at the hover of the constants ``pv`` (the rod hanging
    below the UAV, the thrust holding the weight, ``model.embedding.hover_state``):
    A (18 x 18) the prediction over one period in the error coordinates
    (``apply_correction``'s chart, ``ERROR_BLOCKS``), H (24 x 18) the innovation's
    sensitivity, nu = H (the measurement's error - the estimate's) to first order.
    Exact derivatives (CasADi) of ``estimator_function``'s prediction and of
    ``innovation``."""
    from rodlift_drake.model.embedding import internal_to_state
    from rodlift_drake.model.vehicle import ROTORS, motor_state_size

    pv = np.asarray(pv, dtype=float)
    m, M, g = pv[0], pv[1], pv[8]
    z_h = np.zeros(INTERNAL_SIZE)
    z_h[3], z_h[7] = 1.0, 1.0  # both frames the identity, at rest at the origin
    x_h = internal_to_state(ca.DM(z_h), ca.DM(pv))
    weight = (m + M) * g
    nc = command_size(problem, kind)
    cmd = np.zeros(nc)
    if kind == "ideal":
        cmd[0] = weight
    else:
        cmd[:ROTORS] = weight / ROTORS
    thrust = np.full(motor_state_size(kind), weight / ROTORS)
    step = estimator_function(problem, kind)
    delta = ca.SX.sym("delta", ERROR_SIZE)
    z = apply_correction(ca.DM(z_h), delta)
    zero_gain = ca.DM.zeros(GAIN_SIZE)
    moved = step(z, thrust, cmd, cmd, period, 0.0, x_h, pv, vehicle, zero_gain)[0]
    back = _error_part(innovation(ca.DM(z_h), internal_to_state(moved, ca.DM(pv)), ca.DM(pv)))
    A = ca.Function("A", [delta], [ca.jacobian(back, delta)])(np.zeros(ERROR_SIZE))
    H = ca.Function("H", [delta], [-ca.jacobian(innovation(z, x_h, ca.DM(pv)), delta)])(
        np.zeros(ERROR_SIZE)
    )
    return np.array(A), np.array(H)


def _error_part(nu: ca.SX) -> ca.SX:
    """The blocks of an innovation (x's order) that are error coordinates."""
    names = list(STATE_SLICES)
    return ca.vertcat(*(nu[3 * names.index(b) : 3 * names.index(b) + 3] for b in ERROR_BLOCKS))


def coupled_gain(
    estimator: StateEstimator,
    problem: str,
    kind: str,
    pv: np.ndarray,
    vehicle: np.ndarray,
    period: float,
    unused: tuple[str, ...] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """(K, P): the steady-state Kalman gain (18 x 24) of the hover linearization
    (``hover_linearization``) with every measurement (the UAV's P and V too), and
    the predicted covariance P (18 x 18) of the discrete algebraic Riccati equation
    P = A P A^T - A P H^T (H P H^T + R)^-1 H P A^T + Q, K = P H^T (H P H^T + R)^-1.
    R: the deviations squared per axis; Q: white accelerations of the densities of
    the three channels on v, omega, Omega, through the continuous dynamics over a
    period (Van Loan's exponential, A_c = log(A) / h). ``unused``: blocks of x left
    out of the innovation (their columns of K are 0; for the studies)."""
    from scipy.linalg import expm, logm

    A, H = hover_linearization(problem, kind, pv, vehicle, period)
    e = estimator
    dev = {"p": e.position_m, "P": e.position_m, "v": e.velocity_m_s, "V": e.velocity_m_s}
    dev.update(r=e.attitude_rad, R=e.attitude_rad, omega=e.body_rate_rad_s)
    dev["Omega"] = e.body_rate_rad_s
    R = np.diag(np.repeat([dev[name] ** 2 for name in STATE_SLICES], 3))
    density = np.zeros(ERROR_SIZE)
    for channel, block in zip(CHANNELS, ("v", "omega", "Omega"), strict=True):
        i = 3 * ERROR_BLOCKS.index(block)
        density[i : i + 3] = getattr(e, channel) ** 2
    Ac = np.real(logm(A)) / period
    n = ERROR_SIZE
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n], big[:n, n:], big[n:, n:] = -Ac, np.diag(density), Ac.T
    V = expm(big * period)
    Q = V[n:, n:].T @ V[:n, n:]
    Q = 0.5 * (Q + Q.T)
    used = np.repeat([name not in unused for name in STATE_SLICES], 3)
    Hu, Ru = H[used], R[np.ix_(used, used)]
    P = solve_discrete_are(A.T, Hu.T, Q, Ru)
    K = np.zeros((ERROR_SIZE, MEASURED_SIZE))
    K[:, used] = P @ Hu.T @ np.linalg.inv(Hu @ P @ Hu.T + Ru)
    return K, P


@functools.lru_cache(maxsize=32)
def _coupled_gain_cached(
    estimator: StateEstimator,
    problem: str,
    kind: str,
    params: tuple[float, ...],
    vehicle: tuple[float, ...],
    period: float,
) -> tuple[np.ndarray, np.ndarray]:
    K, P = coupled_gain(estimator, problem, kind, np.array(params), np.array(vehicle), period)
    K.flags.writeable = False
    P.flags.writeable = False
    return K, P


__all__ = [
    "CHANNELS",
    "DEFAULT_PROCESS",
    "GAIN_SIZE",
    "PREDICTION_STEPS",
    "StateEstimator",
    "command_size",
    "correct",
    "double_integrator",
    "estimator_function",
    "coupled_gain",
    "hover_linearization",
    "innovation",
    "apply_correction",
    "quat_times_exp",
    "rotation_log",
    "steady_state_gain",
]
