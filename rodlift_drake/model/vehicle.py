"""The real vehicle between the controller and the plant: four rotors with bounded
thrusts and a first-order motor lag, and (problem 1) a joint motor with a torque
limit. The paper's plant takes the wrench u = (U, tau, tau_m) as it is commanded;
here that wrench is allocated to rotor thrusts, clipped, lagged, and the plant is
driven by the wrench of the thrusts the rotors actually make.

Conventions (UAV body frame, z along the thrust): rotor i = 1..4 sits at
arm (cos theta_i, sin theta_i, 0), theta_i = theta_1 + 90 deg (i - 1), with
theta_1 = 45 deg for the ``x`` layout and 0 deg for ``plus``; it pushes f_i along
body z and its drag turns the body about z by s_i k f_i, s = (+1, -1, +1, -1),
k = ``torque_per_thrust_m``. Hence the mixer w = A f:

    U = sum f_i,  tau_x = arm sum sin(theta_i) f_i,  tau_y = -arm sum cos(theta_i) f_i,
    tau_z = k sum s_i f_i.

Allocation (``allocate``): c = A^-1 w when every c_i lies in [f_min, f_max]; when
not, the priorities of a rod carrier (the total thrust and the tilt matter most, the
yaw can wait): the collective U is kept (clipped only when 4 f_min <= U <= 4 f_max
fails), the roll/pitch torques are kept if the rotors can make them on top of it
and scaled down uniformly otherwise, and the yaw torque is what gives way first. This
is the order of PX4's multirotor mixer in its default mode (yaw reduced first),
except that PX4 may also shift the collective to keep roll and pitch; we keep the
collective, because for a carried rod a thrust error is a position and swing error.

Motors: f_i' = (c_i - f_i) / time_constant (f_i = c_i when the time constant is 0).
The joint motor's torque is clipped per axis to +-joint_torque_max.

Every function works on CasADi SX (and DM): the Drake blocks, the fused engine and
the FMU evaluate the same expressions. The clipping is piecewise smooth: its
derivative is that of the active piece. At a corner the allocation's ``if_else``
takes the branch whose condition is true there, and the clip to the band (``fmin``,
``fmax``) the mean of its two sides (half the unclipped derivative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from rodlift_drake.errors import ParameterError

#: The angle of rotor 1 for each layout, degrees; rotor i is 90 deg (i - 1) further.
LAYOUTS = {"x": 45.0, "plus": 0.0}
#: The sense of each rotor's drag torque about body z.
SPIN = (1.0, -1.0, 1.0, -1.0)
ROTORS = 4
VEHICLE_FIELDS = (
    "arm_m",
    "torque_per_thrust_m",
    "thrust_min_N",
    "thrust_max_N",
    "time_constant_s",
    "joint_torque_max_Nm",
    "first_rotor_deg",
    "thrust_feedback",
)
VEHICLE_SIZE = len(VEHICLE_FIELDS)


@dataclass(frozen=True)
class Vehicle:
    """The rotors and the joint motor (``joint_torque_max_Nm`` inf: no joint limit)."""

    layout: str = "x"
    arm_m: float = 0.25
    torque_per_thrust_m: float = 0.016
    thrust_min_N: float = 0.0
    thrust_max_N: float = 8.5
    time_constant_s: float = 0.03
    joint_torque_max_Nm: float = math.inf
    lag_compensation: bool = True  # the controller leads its rotor wrench (``lead``)
    thrust_feedback: float = 0.0  # gain K on the measured thrusts' error (``lead``)

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ParameterError(
                f"vehicle.rotors.layout must be one of {sorted(LAYOUTS)}, got {self.layout!r}"
            )
        checks = (  # (key, value, holds, the rule) ; NaN fails every comparison
            ("rotors.arm_m", self.arm_m, self.arm_m > 0, "must be > 0"),
            (
                "rotors.torque_per_thrust_m",
                self.torque_per_thrust_m,
                self.torque_per_thrust_m > 0,
                "must be > 0",
            ),
            ("rotors.thrust_min_N", self.thrust_min_N, self.thrust_min_N >= 0, "must be >= 0"),
            (
                "rotors.thrust_max_N",
                self.thrust_max_N,
                self.thrust_max_N > self.thrust_min_N and math.isfinite(self.thrust_max_N),
                f"must be finite and exceed thrust_min_N = {self.thrust_min_N:g}",
            ),
            (
                "rotors.time_constant_s",
                self.time_constant_s,
                0 <= self.time_constant_s < math.inf,
                "must be finite and >= 0 (0: no lag)",
            ),
            (
                "thrust_feedback",
                self.thrust_feedback,
                0 <= self.thrust_feedback < math.inf,
                "must be finite and >= 0 (0: the lead alone)",
            ),
            (
                "joint.torque_max_Nm",
                self.joint_torque_max_Nm,
                self.joint_torque_max_Nm > 0,
                "must be > 0",
            ),
        )
        for key, value, holds, rule in checks:
            if not holds:
                raise ParameterError(f"vehicle.{key} {rule}, got {value!r}")
        if self.thrust_feedback > 0 and not (self.has_lag and self.lag_compensation):
            raise ParameterError(
                f"vehicle.thrust_feedback = {self.thrust_feedback:g} acts on the lagged "
                "rotors' measured thrusts inside the lag compensation: it needs "
                "rotors.time_constant_s > 0 and lag_compensation: true"
            )

    @property
    def has_lag(self) -> bool:
        return self.time_constant_s > 0

    def vector(self) -> np.ndarray:
        """The numbers in the order of ``VEHICLE_FIELDS``."""
        return np.array(
            [
                self.arm_m,
                self.torque_per_thrust_m,
                self.thrust_min_N,
                self.thrust_max_N,
                self.time_constant_s,
                self.joint_torque_max_Nm,
                LAYOUTS[self.layout],
                self.thrust_feedback,
            ]
        )

    def check_lift(self, weight_N: float) -> None:
        """Refuse rotors that cannot hold ``weight_N`` (the UAV and the rod) at hover."""
        if not ROTORS * self.thrust_max_N > weight_N:
            raise ParameterError(
                f"vehicle.rotors.thrust_max_N = {self.thrust_max_N:g} N: four rotors give at "
                f"most {ROTORS * self.thrust_max_N:g} N, not enough to lift the UAV and the "
                f"rod ({weight_N:.4g} N)"
            )
        if not ROTORS * self.thrust_min_N < weight_N:
            raise ParameterError(
                f"vehicle.rotors.thrust_min_N = {self.thrust_min_N:g} N: four rotors push at "
                f"least {ROTORS * self.thrust_min_N:g} N, more than the weight ({weight_N:.4g} N)"
            )


class VehicleSymbols:
    """Named entries of a vehicle vector (SX or DM)."""

    def __init__(self, vp):
        for i, name in enumerate(VEHICLE_FIELDS):
            setattr(self, name, vp[i])


def mixer(vp) -> ca.SX:
    """A with w = (U, tau_x, tau_y, tau_z) = A f (the module's conventions)."""
    c = VehicleSymbols(vp)
    rows = [[], [], [], []]
    for i in range(ROTORS):
        theta = (c.first_rotor_deg + 90.0 * i) * (math.pi / 180.0)
        rows[0].append(1.0)
        rows[1].append(c.arm_m * ca.sin(theta))
        rows[2].append(-c.arm_m * ca.cos(theta))
        rows[3].append(c.torque_per_thrust_m * SPIN[i])
    return ca.vertcat(*(ca.horzcat(*row) for row in rows))


def thrusts_of_wrench(w, vp) -> ca.SX:
    """f = A^-1 w. A's rows are orthogonal for both layouts (the rotors are 90 deg
    apart and spin in alternate senses), so A^-1 = A^T diag(1/|row_j|^2)."""
    A = mixer(vp)
    norms = ca.sum2(A * A)
    return A.T @ (w / norms)


def thrust_range_over_yaw(w, vp) -> tuple[ca.SX, ca.SX]:
    """The least and the largest rotor thrust that the wrench w = (U, tau) (tau in the
    UAV body frame) needs at any yaw of the UAV about its thrust axis: a yaw turns
    (tau_x, tau_y) in the body frame and leaves U, |tau_xy| and tau_z. From
    A^-1 = A^T diag(1/4, 1/(2 arm^2), 1/(2 arm^2), 1/(4 k^2)),
    f_i = U/4 + (sin(theta_i) tau_x - cos(theta_i) tau_y)/(2 arm) + s_i tau_z/(4 k),
    whose middle term ranges over +-|tau_xy|/(2 arm) as the yaw turns, on any rotor."""
    c = VehicleSymbols(vp)
    spread = ca.norm_2(w[1:3]) / (2 * c.arm_m) + ca.fabs(w[3]) / (ROTORS * c.torque_per_thrust_m)
    return w[0] / ROTORS - spread, w[0] / ROTORS + spread


def wrench_of_thrusts(f, vp) -> ca.SX:
    """w = A f: the collective thrust and the body torques of the rotors' thrusts."""
    return mixer(vp) @ f


def _largest_step(base, step, lo, hi) -> ca.SX:
    """The largest s in [0, 1] with lo <= base + s step <= hi for every rotor, for a
    ``base`` inside the band."""
    s = 1.0
    for i in range(ROTORS):
        d, b = step[i], base[i]
        bound = ca.if_else(d > 0, (hi - b) / d, ca.if_else(d < 0, (lo - b) / d, 1.0))
        s = ca.fmin(s, bound)
    return ca.fmax(s, 0.0)


def allocate(w, vp) -> tuple[ca.SX, ca.SX]:
    """Rotor commands c for the wrench w = (U, tau) (4), and 1 where anything had to
    give (the collective, roll/pitch or yaw), else 0: see the module's rule."""
    c = VehicleSymbols(vp)
    lo, hi = c.thrust_min_N, c.thrust_max_N
    zero = 0.0
    U = ca.fmin(ca.fmax(w[0], ROTORS * lo), ROTORS * hi)
    base = thrusts_of_wrench(ca.vertcat(U, zero, zero, zero), vp)
    roll_pitch = thrusts_of_wrench(ca.vertcat(zero, w[1], w[2], zero), vp)
    alpha = _largest_step(base, roll_pitch, lo, hi)
    kept = base + alpha * roll_pitch
    yaw = thrusts_of_wrench(ca.vertcat(zero, zero, zero, w[3]), vp)
    beta = _largest_step(kept, yaw, lo, hi)
    # inside the band up to round-off; the clip makes the last bits exact
    commands = ca.fmin(ca.fmax(kept + beta * yaw, lo), hi)
    gave_way = ca.logic_or(ca.logic_or(U != w[0], alpha < 1.0), beta < 1.0)
    return commands, ca.if_else(gave_way, 1.0, 0.0)


def hover_thrusts(m: float, M: float, g: float) -> np.ndarray:
    """Where the motors start: each rotor a quarter of the weight of the UAV and the rod."""
    return np.full(ROTORS, (m + M) * g / ROTORS)


def motor_rates(f, commands, vp) -> ca.SX:
    """f' = (c - f) / time_constant (only for a positive time constant)."""
    return (commands - f) / VehicleSymbols(vp).time_constant_s


def clip_joint_torque(tau_m, vp) -> ca.SX:
    """The joint motor's torque, each axis within +-joint_torque_max."""
    limit = VehicleSymbols(vp).joint_torque_max_Nm
    return ca.fmin(ca.fmax(tau_m, -limit), limit)


def plant_input(thrusts, tau_m, vp) -> ca.SX:
    """The plant's u from the rotors' actual thrusts (and the clipped joint torque)."""
    w = wrench_of_thrusts(thrusts, vp)
    return w if tau_m is None else ca.vertcat(w, tau_m)


#: Vehicle classes (every key overridable), their rotor numbers from public flight
#: simulators' parameter files (docs: guides/vehicle lists the sources):
#: ``carrier_1_7kg`` a 1.7 kg UAV + rod carrier with 8.5 N rotors (T/W about 2,
#: after PX4's x500 model), ``small_1kg`` a 1 kg class with 5 N rotors and a slow
#: 50 ms motor (after PX4's SIH), ``large_2_5kg`` a larger frame with 11.2 N rotors
#: (after Flightmare's quadrotor).
PRESETS: dict[str, dict[str, float | str]] = {
    "carrier_1_7kg": {
        "layout": "x",
        "arm_m": 0.25,
        "torque_per_thrust_m": 0.016,
        "thrust_min_N": 0.0,
        "thrust_max_N": 8.5,
        "time_constant_s": 0.03,
        "joint_torque_max_Nm": 2.0,
    },
    "small_1kg": {
        "layout": "x",
        "arm_m": 0.2,
        "torque_per_thrust_m": 0.02,
        "thrust_min_N": 0.0,
        "thrust_max_N": 5.0,
        "time_constant_s": 0.05,
        "joint_torque_max_Nm": 1.0,
    },
    "large_2_5kg": {
        "layout": "x",
        "arm_m": 0.3,
        "torque_per_thrust_m": 0.016,
        "thrust_min_N": 0.0,
        "thrust_max_N": 11.2,
        "time_constant_s": 0.05,
        "joint_torque_max_Nm": 4.0,
    },
}


#: How the vehicle enters a composed function: ``ideal`` (no vehicle: the wrench acts
#: as commanded, the paper), ``clipped`` (allocation and limits, no motor lag),
#: ``lagged`` (limits and the motors' four thrust states) or ``compensated`` (lagged,
#: and the controller leads its rotor wrench by the motors' time constant).
VEHICLE_KINDS = ("ideal", "clipped", "lagged", "compensated")


def vehicle_kind(vehicle: Vehicle | None) -> str:
    """The ``VEHICLE_KINDS`` entry of ``vehicle``."""
    if vehicle is None:
        return "ideal"
    if not vehicle.has_lag:
        return "clipped"
    return "compensated" if vehicle.lag_compensation else "lagged"


def motor_state_size(kind: str) -> int:
    """The number of motor states a vehicle of ``kind`` adds to the closed loop."""
    return ROTORS if kind in ("lagged", "compensated") else 0


def lead(wrench, wrench_rate, thrusts, vp):
    """The rotor wrench the allocation is given when the controller compensates the
    motors' lag: w + T w' + K (w - A f), f the rotors' measured thrusts. Thrusts
    following f' = (c - f)/T from the command c = A^-1 (that) have the error
    e = A f - w obeying e' = -(1 + K) e / T + (w'_predicted - w') while no rotor is at
    a limit: with an exact prediction of the wrench's rate the rotors make the wrench
    the controller wants once their start has decayed, and K (``thrust_feedback``)
    divides what a wrong prediction (a wrong rod mass or inertia) leaves by 1 + K."""
    c = VehicleSymbols(vp)
    return (
        wrench
        + c.time_constant_s * wrench_rate
        + c.thrust_feedback * (wrench - wrench_of_thrusts(thrusts, vp))
    )


def actuate(u_command, motors, vp, kind: str, joint: bool, allocated=None) -> tuple:
    """From the controller's wrench u (7 or 4) to what the plant receives: (the
    plant's u, the rotor commands, the rotors' thrusts, 1 where the allocation had to
    give way, the motors' rates (empty without motor states)). ``motors`` are the
    lagged thrusts (None otherwise); ``joint``: u carries the joint torque tau_m;
    ``allocated``: the rotor wrench given to the allocation (default u's first four,
    the compensated one for ``compensated``)."""
    lagged = motor_state_size(kind) > 0
    commands, gave_way = allocate(u_command[0:4] if allocated is None else allocated, vp)
    thrusts = motors if lagged else commands
    tau_m = clip_joint_torque(u_command[4:7], vp) if joint else None
    rates = motor_rates(motors, commands, vp) if lagged else ca.SX(0, 1)
    return plant_input(thrusts, tau_m, vp), commands, thrusts, gave_way, rates
