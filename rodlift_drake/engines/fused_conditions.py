"""The ``fused`` engine under flight conditions: a sampled controller (``control``),
sensor noise (``sensors``) and wind (``wind``), with or without a ``vehicle``.

Not part of the paper (continuous control in still air). The loop is what the
Diagram engine integrates (``rodlift_drake.systems.sampling``,
``rodlift_drake.systems.sensors``, ``rodlift_drake.systems.wind``), compiled into one
native function and run with no Python call per step:

- **Segments.** Every time the loop's right-hand side jumps is a breakpoint: the
  controller's sample times t_k = k h and, with a delay d = n h + r (r > 0), the
  switch times t_k + r (``rodlift_drake.model.sampling``); the turbulence's sample
  times; without ``control`` the noise's sample times; the log times. They are
  computed as Drake computes periodic events (offset + k period in floating point),
  so the fused run takes the same noise sample at the same controller sample as
  the Diagram, also where a noise update and a controller sample fall one rounding
  apart. Between breakpoints the plant (and a lagged vehicle's motors) is
  integrated by classical Runge-Kutta 4 in ``substeps`` equal steps per segment,
  each at most ``SAMPLED_SUBSTEP_S`` (``CONTINUOUS_SUBSTEP_S`` for the continuous
  controller on held noise, whose loop is faster than the plant alone).
- **At a sample** (``control``): the measured state x_meas = the noise of
  ``model.sensors`` applied to x(t_k) (its offsets and rotations, taken from
  ``model.sensors.measure``), the reference at t_k, the whole feedback u =
  ubar_x(v_cl(t, f([x]))) (``model.functions.feedback_function``) and with a vehicle
  the allocation (with the lag compensation's lead from the rotors' thrusts at t_k);
  the command enters the ring buffer of n + 1 commands; at the switch times the
  one n periods old comes into force, held (``zero``) or extrapolated along the last
  two (``first``). The controller state xi changes at the rate of the flight
  computer's step over the period, held (``_xi_rate``, the one call site of
  ``model.sampling.xi_update_function``): linear between samples, as in the Diagram.
  Before t = d the actuators hold u_0. The sample is evaluated only at sample
  segments (a CasADi ``Switch``: the C code branches).
- **A state estimator** (``estimator``, with ``control``): at a sample the controller
  reads, instead of x_meas, the estimate of ``model.estimator.estimator_function``
  (the same step as the Diagram's Estimator block): the last sample's estimate
  (kept in the loop state with the rotors' thrusts measured there) predicted under
  the commands of the ``applied`` state (the one the switch replaced until t + r,
  then the one in force) and corrected towards x_meas; the gain K is a parameter.
- **Wind**: the drag -1/2 rho C_d A |v_rel| v_rel on each body
  (``model.forced.drag_function``) with the wind sample in force over the segment
  (``model.wind.Wind.sample``: the same seeded sequence as the Diagram's) into the
  plant with external forces (``model.forced``).
- **Without ``control``**: the continuous controller on the held noisy measurement
  (and the wind's drag), the same right-hand side as the Diagram's blocks.

- **A curve reference** (waypoints, bspline, samples): its breaks
  (``rodlift_drake.engines.grid.curve_pieces``) end segments too, and a compiled
  call runs the segments of one piece, whose polynomial (origin and Taylor
  coefficients) is the first part of its parameters
  (``model.references.polynomial_jet_function``). A segment's piece is the one its
  interior lies in; with a sampled controller, which reads the reference only at
  the segment's end, the one its end lies in (a sample at a break takes the piece
  after it, as the curves evaluate there).

The plant is (9b)-(11) with the external forces of ``model.forced``; the controller
(20), (37), (66). The segments go through one compiled ``mapaccum`` of
``CHUNK_SEGMENTS`` segments per call (a non-finite state stops the calls); the guards
then check every logged sample and the run ends at the first that trips. Logs: the plant state at
the log times (a segment ends at each), xi, the motors, and the commands in force
(after the updates due at that time, as the Diagram's ``held_commands``).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from rodlift_drake.engines.base import Progress, RawRun
from rodlift_drake.engines.grid import curve_pieces, log_times, loop_parameters
from rodlift_drake.errors import ScenarioError
from rodlift_drake.guards import Guards
from rodlift_drake.model.embedding import INTERNAL_SIZE, state_to_internal
from rodlift_drake.model.estimator import GAIN_SIZE as ESTIMATOR_GAIN_SIZE
from rodlift_drake.model.estimator import estimator_function
from rodlift_drake.model.forced import drag_function, forced_plant_functions
from rodlift_drake.model.functions import (
    OPTIONS,
    check_laws,
    compensation_function,
    feedback_function,
    jet_rate_split,
    mapped_numeric,
    plant_functions,
    reference_jet_function,
    robust_constants_function,
    vehicle_functions,
)
from rodlift_drake.model.gains import GAIN_SIZE
from rodlift_drake.model.native import NumericFunction, compiled
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.references import REFERENCE_SIZE, polynomial_jet_function
from rodlift_drake.model.robust import ROBUST_SIZE, RobustSpec
from rodlift_drake.model.robust import state_size as robust_state_size
from rodlift_drake.model.sampling import rk4_step, xi_update_function
from rodlift_drake.model.sensors import measure
from rodlift_drake.model.vehicle import (
    ROTORS,
    VEHICLE_SIZE,
    actuate,
    hover_thrusts,
    motor_state_size,
    vehicle_kind,
)
from rodlift_drake.params import PARAM_SIZE
from rodlift_drake.scenario import Scenario

#: The longest Runge-Kutta 4 step of the plant between breakpoints with a sampled
#: controller (the plant under a held command is slow: see the engines guide for the
#: measured error), and of the continuous controller's loop on held noise or wind.
SAMPLED_SUBSTEP_S = 2e-3
CONTINUOUS_SUBSTEP_S = 2.5e-4
#: With robust parts the continuous controller's state xi has fast modes (the
#: estimator's): its steps are this fraction of ``CONTINUOUS_SUBSTEP_S``
#: (vehicle_slung_robust under noise, 0.5 s, against the Diagram at accuracy 1e-12: xi
#: 3.6e-8 away at 0.25 ms, 2.4e-9 at 0.125 ms).
ROBUST_CONTINUOUS_FRACTION = 0.5
#: A lagged vehicle's motors under a held command relax at 1 / time_constant_s: the
#: steps are at most this fraction of it (0.6 ms for the presets' 30 ms; at 2 ms the
#: motors' RK4 error was 6e-8 N over the first 10 ms of vehicle_manipulator_robust).
MOTOR_SUBSTEP_FRACTION = 0.02
#: At most this many Runge-Kutta steps are unrolled in a sampled segment's code (a
#: longer segment is cut into parts); one in the continuous controller's.
MAX_UNROLLED = 4
#: Segments per compiled call (the guards check the logs between calls).
CHUNK_SEGMENTS = 512
#: Breakpoints closer than this (relative, at least absolute) are one time: a log
#: time a switch follows within it sees the new command (as the Diagram's
#: ``SampledController.switch_just_after``).
SAME_TIME = 1e-12
#: Where x_meas differs from x: the additive parts (p, P, v, V, omega, Omega) and the
#: rotations (r, R), row-major, in ``model.sensors.measure``'s layout.
_ADDITIVE = np.r_[0:3, 12:15, 24:27, 30:33, 27:30, 33:36]
_ROTATIONS = (slice(3, 12), slice(15, 24))
NOISE_PARTS = 18 + 9 + 9


def drake_periodic_times(period: float, offset: float, t_end: float) -> np.ndarray:
    """The times of a periodic event up to t_end as Drake's simulator computes them:
    offset + k period in floating point (k = 0, 1, ...)."""
    count = int(math.floor((t_end - offset) / period)) + 2 if t_end >= offset else 0
    times = offset + np.arange(count, dtype=float) * period
    return times[times <= t_end * (1 + 1e-15) + 1e-300]


def noise_parts(samples: np.ndarray) -> np.ndarray:
    """(36, K): the additive offsets (18) and the rotations exp(S(delta_r)),
    exp(S(delta_R)) (9 each, row-major) of noise samples (K, 24), as
    ``model.sensors.measure`` applies them (read from it at the identity state:
    x_meas = x + offset on the vector parts, r E_r, R E_R on the rotations)."""
    samples = np.atleast_2d(samples)
    identity = np.zeros((36, len(samples)))
    identity[[3, 7, 11, 15, 19, 23]] = 1.0
    m = measure(identity, samples.T)
    return np.vstack([m[_ADDITIVE], m[_ROTATIONS[0]], m[_ROTATIONS[1]]])


IDENTITY_PARTS = noise_parts(np.zeros((1, 24)))[:, 0]


def measured_sx(x: ca.SX, parts: ca.SX) -> ca.SX:
    """x_meas of x (36) with ``noise_parts`` (36), symbolically."""
    out = [x[i] for i in range(36)]
    for j, i in enumerate(_ADDITIVE):
        out[i] = x[i] + parts[j]
    for sl, start in zip(_ROTATIONS, (18, 27), strict=True):
        rot = ca.reshape(x[sl], 3, 3).T  # row-major storage
        e = ca.reshape(parts[start : start + 9], 3, 3).T
        prod = ca.reshape((rot @ e).T, 9, 1)
        for k, i in enumerate(range(sl.start, sl.stop)):
            out[i] = prod[k]
    return ca.vertcat(*out)


@dataclass(frozen=True)
class Kind:
    """What a conditioned loop is compiled for (one compile per kind and machine)."""

    problem: str
    laws: tuple[tuple[str, str], ...]
    cascade: bool
    robust: RobustSpec
    vehicle: str
    noisy: bool
    windy: bool
    # sampled only (None: the continuous controller)
    slots: int | None  # n + 1 commands in the ring buffer
    period: float | None
    remainder: float | None
    hold: str | None
    euler_xi: bool
    substeps: int
    # a curve reference: its pieces' polynomial degree (None: the paper's family)
    degree: int | None = None
    # a state estimator in front of the sampled controller (``model.estimator``)
    estimated: bool = False
    estimator_model: str = "controller"  # the studies' prediction constants


def substep_length(sc: Scenario) -> float:
    """The longest Runge-Kutta 4 step of ``sc``'s segments (``SAMPLED_SUBSTEP_S``,
    ``CONTINUOUS_SUBSTEP_S``; with motor states at most ``MOTOR_SUBSTEP_FRACTION`` of
    the motors' time constant)."""
    step = SAMPLED_SUBSTEP_S if sc.control is not None else CONTINUOUS_SUBSTEP_S
    if sc.control is None and sc.robust.any:  # the estimator's fast modes
        step *= ROBUST_CONTINUOUS_FRACTION
    if motor_state_size(vehicle_kind(sc.vehicle)):
        step = min(step, MOTOR_SUBSTEP_FRACTION * sc.vehicle.time_constant_s)
    return step


def _kind(sc: Scenario, segment: float, degree: int | None = None) -> Kind:
    ctl = sc.control
    substep = substep_length(sc)
    n, r = ctl.split_delay() if ctl is not None else (None, None)
    unrolled = MAX_UNROLLED if ctl is not None else 1
    return Kind(
        sc.problem,
        check_laws(sc.problem, sc.laws),
        sc.cascade,
        sc.robust,
        vehicle_kind(sc.vehicle),
        sc.sensors is not None,
        sc.wind is not None,
        None if ctl is None else n + 1,
        None if ctl is None else ctl.period,
        r,
        None if ctl is None else ctl.hold,
        bool(ctl is not None and ctl.euler_xi),
        min(unrolled, max(1, int(math.ceil(segment / substep - 1e-9)))),
        degree,
        sc.estimator is not None,
        sc.estimator.model if sc.estimator is not None else "controller",
    )


class ConditionedLoop:
    """The compiled segment map of one ``Kind``: s_next = S(s, segment, p)."""

    def __init__(self, kind: Kind):
        self.kind = k = kind
        prob = problem_of(k.problem)
        self.prob = prob
        self.nxi = robust_state_size(k.problem, k.robust)
        self.nm = motor_state_size(k.vehicle)
        self.nu = prob.input_size
        self.joint = prob.has_joint_torque
        has_vehicle = k.vehicle != "ideal"
        self.nc = self.nu + (ROTORS + (3 if self.joint else 0) + 1 if has_vehicle else 0)
        # a curve's piece: its origin and Taylor coefficients (``polynomial_jet_function``)
        self.piece_size = 0
        if k.degree is not None:
            self.piece_size = 1 + 3 * (k.degree + 1) * (2 if prob.has_axis_reference else 1)
        sizes = [self.piece_size or REFERENCE_SIZE, GAIN_SIZE, PARAM_SIZE, PARAM_SIZE]
        sizes += [ROBUST_SIZE] if k.robust.any else []
        sizes += [VEHICLE_SIZE] if has_vehicle else []
        sizes += [3] if k.windy else []  # rho, C_d A of the UAV and the rod
        sizes += [ESTIMATOR_GAIN_SIZE] if k.estimated else []
        self.parameter_size = int(sum(sizes))
        self._cuts = np.cumsum([0, *sizes])
        self.sampled = k.slots is not None
        # the segment's column: t_end, dt, sample flag, switch flag, noise, wind
        self.segment_size = 4 + NOISE_PARTS + 3
        if self.sampled:
            nb = k.slots * self.nc
            self.layout = {
                "z": slice(0, INTERNAL_SIZE),
                "motors": slice(INTERNAL_SIZE, INTERNAL_SIZE + self.nm),
            }
            at = INTERNAL_SIZE + self.nm
            self.layout["xi"] = slice(at, at + self.nxi)
            self.layout["rate"] = slice(at + self.nxi, at + 2 * self.nxi)
            at += 2 * self.nxi
            self.layout["buffer"] = slice(at, at + nb)
            self.layout["applied"] = slice(at + nb, at + nb + 2 * self.nc + 1)
            self.size = at + nb + 2 * self.nc + 1
            if k.estimated:  # the estimate of the last sample, the thrusts measured there
                self.layout["z_hat"] = slice(self.size, self.size + INTERNAL_SIZE)
                self.layout["f_hat"] = slice(
                    self.size + INTERNAL_SIZE, self.size + INTERNAL_SIZE + self.nm
                )
                self.size += INTERNAL_SIZE + self.nm
        else:
            self.layout = {"z": slice(0, INTERNAL_SIZE)}
            self.layout["xi"] = slice(INTERNAL_SIZE, INTERNAL_SIZE + self.nxi)
            at = INTERNAL_SIZE + self.nxi
            self.layout["motors"] = slice(at, at + self.nm)
            self.size = at + self.nm
        self.sample = self._sample_function() if self.sampled else None
        step = self._segment_function()
        self.chunk = compiled(step.mapaccum("chunk", CHUNK_SEGMENTS), force=True)
        self.chunk_call = NumericFunction(self.chunk, native=False)  # bound buffers
        self.x_of_z = plant_functions(k.problem)["x_of_z"]

    # --- the parts ---------------------------------------------------------------

    def _parameters(self, p: ca.SX) -> dict[str, ca.SX]:
        k = self.kind
        names = ["reference", "gains", "controller_params", "plant_params"]
        names += ["robust_gains"] if k.robust.any else []
        names += ["vehicle"] if k.vehicle != "ideal" else []
        names += ["drag"] if k.windy else []
        names += ["estimator"] if k.estimated else []
        cuts = self._cuts
        return {n: p[cuts[i] : cuts[i + 1]] for i, n in enumerate(names)}

    def _jet(self, t, q, order: int | None = None):
        """The reference's jet at t (to the problem's order, or ``order``): the
        family's of its parameters, or a curve piece's polynomial at t - its origin."""
        k = self.kind
        if k.degree is None:  # (the calls as they always were: the same code)
            if order is None:
                return reference_jet_function(k.problem)(t, q["reference"])
            return reference_jet_function(k.problem, order)(t, q["reference"])
        piece = q["reference"]
        fn = polynomial_jet_function(
            self.prob.jet_order if order is None else order,
            k.degree,
            self.prob.has_axis_reference,
        )
        return fn(t - piece[0], piece[1:])

    def _law(self, x_meas, t, xi, motors, q, rate_too: bool):
        """The controller at (x_meas, t, xi) with the rotors' thrusts ``motors``:
        (the command (nc: u[, rotor_command, tau_m, saturated]), xi's rate or None,
        xi_dot of the continuous law or None)."""
        k = self.kind
        jet = self._jet(t, q)
        robust = [xi, q["robust_gains"]] if k.robust.any else []
        fb = feedback_function(k.problem, k.laws, k.cascade, True, k.robust)
        out = fb(x_meas, jet, q["gains"], q["controller_params"], *robust)
        u = out[0]
        xi_dot = out[5] if k.robust.any else None
        rate = None
        if rate_too and k.robust.any:
            rate = _xi_rate(k, x_meas, jet, q, xi, xi_dot)
        if k.vehicle == "ideal":
            return u, rate, xi_dot, None
        vp = q["vehicle"]
        allocated = None
        if k.vehicle == "compensated":
            order = self.prob.jet_order + 1
            jet_next = self._jet(t, q, order)
            jet_rate = jet_rate_split(k.problem, jet_next)[1]
            comp = compensation_function(k.problem, k.laws, k.cascade, k.robust)
            allocated = comp(
                x_meas, jet, jet_rate, q["gains"], q["controller_params"], *robust, motors, vp
            )
        return u, rate, xi_dot, allocated

    def _command(self, x_meas, t, xi, motors, q):
        """The sampled command vector and xi's rate at a sample."""
        u, rate, _, allocated = self._law(x_meas, t, xi, motors, q, True)
        if self.kind.vehicle == "ideal":
            return u, rate
        fns = vehicle_functions(self.kind.problem)
        vp = q["vehicle"]
        if allocated is None:
            alloc = fns["allocate"](u, vp)
        else:
            alloc = fns["allocate_led"](u, allocated, vp)
        parts = [u, alloc[0]] + ([alloc[1]] if self.joint else []) + [alloc[2]]
        return ca.vertcat(*parts), rate

    def _sample_function(self) -> ca.Function:
        """(z, motors, xi, buffer, t, noise, p) -> (buffer, rate): the flight
        computer at a sample."""
        k = self.kind
        z = ca.SX.sym("z", INTERNAL_SIZE)
        motors = ca.SX.sym("motors", self.nm)
        xi = ca.SX.sym("xi", self.nxi)
        buffer = ca.SX.sym("buffer", k.slots * self.nc)
        t = ca.SX.sym("t")
        noise = ca.SX.sym("noise", NOISE_PARTS)
        p = ca.SX.sym("p", self.parameter_size)
        q = self._parameters(p)
        x = plant_functions(k.problem)["x_of_z"](z, q["plant_params"])
        x_meas = measured_sx(x, noise) if k.noisy else x
        if k.estimated:  # the controller reads the estimate (``model.estimator``)
            est = self._estimate_inputs()
            z_next, x_meas = self._estimate(est, x_meas, xi, motors, q)
        cmd, rate = self._command(x_meas, t, xi, motors, q)
        new = ca.vertcat(cmd, buffer[: (k.slots - 1) * self.nc])
        rate = ca.SX(0, 1) if rate is None else rate
        ins, outs = [z, motors, xi, buffer, t, noise, p], [new, rate]
        if k.estimated:
            ins, outs = ins + list(est.values()), outs + [z_next, motors]
        return ca.Function("sample", ins, outs, OPTIONS)

    def _estimate_inputs(self) -> dict[str, ca.SX]:
        """The estimator's inputs of a sample: the last estimate, the thrusts measured
        at the last sample, the commands in force (``applied``), the time since the
        last sample (one period; 0 at the start)."""
        return {
            "z_hat": ca.SX.sym("z_hat", INTERNAL_SIZE),
            "f_hat": ca.SX.sym("f_hat", self.nm),
            "applied": ca.SX.sym("applied", 2 * self.nc + 1),
            "elapsed": ca.SX.sym("elapsed"),
        }

    def _estimate(self, est, x_meas, xi, motors, q):
        """(z_next, x_hat) of the estimator at a sample: ``model.estimator``'s step
        from the last estimate, the command in force at the last sample until its
        time + the delay's remainder (``before``: the one the switch since replaced)
        and the one in force now, with the constants the controller uses now."""
        k = self.kind
        nc, nu = self.nc, self.nu
        a = est["applied"]
        now, before = a[:nc], a[nc : 2 * nc]
        if k.vehicle == "ideal":
            first, second = before[:nu], now[:nu]
            vp = ca.DM.zeros(VEHICLE_SIZE)
        else:
            c1 = nu + ROTORS + (3 if self.joint else 0)
            first, second = before[nu:c1], now[nu:c1]
            vp = q["vehicle"]
        pc = q["controller_params"]
        params = robust_constants_function(k.problem, k.robust)(xi, pc) if k.robust.any else pc
        if k.estimator_model != "controller":  # the studies' other constants
            params = q["plant_params"] if k.estimator_model == "plant" else pc
        step = estimator_function(k.problem, k.vehicle)
        z_next, x_hat = step(
            est["z_hat"],
            est["f_hat"],
            first,
            second,
            est["elapsed"],
            k.remainder,
            x_meas,
            params,
            vp,
            q["estimator"],
        )
        del motors  # the thrusts measured now are stored for the next prediction
        return z_next, x_hat

    def _plant_rate(self, z, motors, command, wind, q):
        """(z', motors') of the plant (and rotors) driven by the command vector."""
        k = self.kind
        if k.vehicle == "ideal":
            u, mdot = command[: self.nu], ca.SX(0, 1)
        else:
            fns = vehicle_functions(k.problem)
            vp = q["vehicle"]
            c0 = self.nu
            rotor_cmd = command[c0 : c0 + ROTORS]
            tau_m = command[c0 + ROTORS : c0 + ROTORS + 3] if self.joint else ca.SX(0, 1)
            if self.nm:
                u = fns["plant_input"](motors, tau_m, vp)
                mdot = fns["motors"](motors, rotor_cmd, vp)
            else:
                u = fns["plant_input"](rotor_cmd, tau_m, vp)
                mdot = ca.SX(0, 1)
        return self._zdot(z, u, wind, q), mdot

    def _zdot(self, z, u, wind, q):
        k = self.kind
        pp = q["plant_params"]
        if not k.windy:
            return plant_functions(k.problem)["zdot"](z, u, pp)
        x = plant_functions(k.problem)["x_of_z"](z, pp)
        d = q["drag"]
        force = drag_function()(x, wind, d[0], d[1], d[2])
        return forced_plant_functions(k.problem)["zdot"](z, u, force, pp)

    def _loop_rate(self, y, t, noise, wind, q):
        """The continuous controller's closed loop (z, xi, motors)' on held noise."""
        k = self.kind
        lay = self.layout
        z, xi, motors = y[lay["z"]], y[lay["xi"]], y[lay["motors"]]
        x = plant_functions(k.problem)["x_of_z"](z, q["plant_params"])
        x_meas = measured_sx(x, noise) if k.noisy else x
        u, _, xi_dot, allocated = self._law(x_meas, t, xi, motors, q, False)
        if k.vehicle != "ideal":
            lagged = motors if self.nm else None
            u, *_, mdot = actuate(u, lagged, q["vehicle"], k.vehicle, self.joint, allocated)
        else:
            mdot = ca.SX(0, 1)
        xi_dot = ca.SX(0, 1) if xi_dot is None else xi_dot
        return ca.vertcat(self._zdot(z, u, wind, q), xi_dot, mdot)

    def _segment_function(self) -> ca.Function:
        k = self.kind
        s = ca.SX.sym("s", self.size)
        seg = ca.SX.sym("segment", self.segment_size)
        p = ca.SX.sym("p", self.parameter_size)
        q = self._parameters(p)
        t_end, dt = seg[0], seg[1]
        noise = seg[4 : 4 + NOISE_PARTS]
        wind = seg[4 + NOISE_PARTS : 4 + NOISE_PARTS + 3]
        t0 = t_end - dt
        m = k.substeps
        h = dt / m
        lay = self.layout
        if not self.sampled:  # the loop's rate as one function, called by 4 stages
            y = ca.SX.sym("y", self.size)
            ts = ca.SX.sym("t")
            rhs = ca.Function(
                "loop_rate", [y, ts, seg, p], [self._loop_rate(y, ts, noise, wind, q)], OPTIONS
            )
            sm = ca.MX.sym("s", self.size)
            segm = ca.MX.sym("segment", self.segment_size)
            pm = ca.MX.sym("p", self.parameter_size)
            hm = segm[1] / m
            t0m = segm[0] - segm[1]
            ym = sm
            for i in range(m):
                ym = rk4_step(lambda y, t: rhs(y, t, segm, pm), ym, t0m + i * hm, hm)
            return ca.Function("segment", [sm, segm, pm], [ym])
        # --- sampled: the plant under the command in force, then the events at t_end
        nc = self.nc
        a = s[lay["applied"]]
        now, before, since = a[:nc], a[nc : 2 * nc], a[2 * nc]

        def command_at(t):
            if k.hold == "first":  # extrapolated along the last two commands
                return now + (t - since) / k.period * (now - before)
            return now

        zm = ca.vertcat(s[lay["z"]], s[lay["motors"]])

        def rate(y, t):
            zd, md = self._plant_rate(y[:INTERNAL_SIZE], y[INTERNAL_SIZE:], command_at(t), wind, q)
            return ca.vertcat(zd, md)

        for i in range(m):
            zm = rk4_step(rate, zm, t0 + i * h, h)
        xi = s[lay["xi"]] + dt * s[lay["rate"]]
        flow = ca.Function("flow", [s, seg, p], [ca.vertcat(zm, xi)], OPTIONS)
        # MX: the sample is evaluated only where the flag says (a Switch branches)
        sm = ca.MX.sym("s", self.size)
        segm = ca.MX.sym("segment", self.segment_size)
        pm = ca.MX.sym("p", self.parameter_size)
        moved = flow(sm, segm, pm)
        z = moved[:INTERNAL_SIZE]
        motors = moved[INTERNAL_SIZE : INTERNAL_SIZE + self.nm]
        xi = moved[INTERNAL_SIZE + self.nm :]
        buffer, held_rate = sm[lay["buffer"]], sm[lay["rate"]]
        bsym = ca.MX.sym("buffer", buffer.shape[0])
        rsym = ca.MX.sym("rate", self.nxi)
        keep_in = [
            ca.MX.sym("z", INTERNAL_SIZE),
            ca.MX.sym("m", self.nm),
            ca.MX.sym("xi", self.nxi),
            bsym,
            ca.MX.sym("t"),
            ca.MX.sym("noise", NOISE_PARTS),
            ca.MX.sym("p", self.parameter_size),
        ]
        keep_out = [bsym, rsym]
        n_in = 7
        if k.estimated:  # the estimate and the thrusts of the last sample kept too
            zsym, fsym = ca.MX.sym("z_hat", INTERNAL_SIZE), ca.MX.sym("f_hat", self.nm)
            keep_in += [zsym, fsym, ca.MX.sym("applied", 2 * nc + 1), ca.MX.sym("elapsed")]
            keep_out += [zsym, fsym]
            n_in = 11
        keep = ca.Function("keep", [*keep_in, rsym], keep_out)
        sx_in = [ca.SX.sym(self.sample.name_in(i), self.sample.sparsity_in(i)) for i in range(n_in)]
        r_in = ca.SX.sym("rate", self.nxi)
        sample = ca.Function("sample_or_keep", [*sx_in, r_in], self.sample(*sx_in), OPTIONS)
        switch = ca.Function.conditional("maybe_sample", [keep], sample)
        a_old = sm[lay["applied"]]
        args = [segm[2], z, motors, xi, buffer, segm[0], segm[4 : 4 + NOISE_PARTS], pm]
        if k.estimated:
            args += [sm[lay["z_hat"]], sm[lay["f_hat"]], a_old, k.period]
        new_buffer, new_rate, *estimate = switch(*args, held_rate)
        slots = k.slots
        arriving = new_buffer[(slots - 1) * nc : slots * nc]
        switched = ca.vertcat(arriving, a_old[:nc], segm[0])
        applied = ca.if_else(segm[3], switched, a_old)
        out = ca.vertcat(z, motors, xi, new_rate, new_buffer, applied, *estimate)
        return ca.Function("segment", [sm, segm, pm], [out])


def _xi_rate(kind: Kind, x_meas, jet, q, xi, xi_dot):
    """The rate of xi held over a period from a sample: the flight computer's step
    (``model.sampling.xi_update_function``, the same as the Diagram's), or forward
    Euler (xi_dot itself) with the study option ``euler_xi``."""
    if kind.euler_xi:
        return xi_dot
    update = xi_update_function(kind.problem, kind.laws, kind.cascade, kind.robust)
    args = (x_meas, jet, q["gains"], q["controller_params"], xi, q["robust_gains"])
    return update(*args, kind.period)[1]


@functools.cache
def conditioned_loop(kind: Kind) -> ConditionedLoop:
    """The process's ``ConditionedLoop`` of a kind (built and compiled once)."""
    return ConditionedLoop(kind)


# --- the run -----------------------------------------------------------------------


def check_supported(sc: Scenario) -> None:
    """Refuse what the fused engine does not model under conditions (exit 2)."""
    ctl = sc.control
    if ctl is not None:
        if ctl.predict:
            raise ScenarioError(
                "control.predict: engine fused does not model the delay predictor; use "
                "engine: diagram"
            )
        if ctl.continuous_inputs or ctl.continuous_xi:
            raise ScenarioError(
                "control: the studies' continuous_inputs and continuous_xi run on the "
                "diagram engine only"
            )


def estimator_gain(sc: Scenario) -> np.ndarray:
    """The gain K (18 x 24) of ``sc``'s estimator (``model.estimator``), designed with
    the controller's constants and the sample period."""
    vehicle = sc.vehicle.vector() if sc.vehicle is not None else np.zeros(VEHICLE_SIZE)
    return sc.estimator.gain(
        sc.problem,
        vehicle_kind(sc.vehicle),
        sc.controller_params.vector(),
        vehicle,
        sc.control.period,
    )


def _parameters(sc: Scenario, piece_size: int = 0) -> np.ndarray:
    """The loop's parameters; with a curve (``piece_size``) its piece's place first,
    filled per chunk (``run_conditioned``)."""
    parts = [np.zeros(piece_size)] if piece_size else []
    parts += loop_parameters(sc, reference=not piece_size)
    if sc.wind is not None:
        w = sc.wind
        parts += [np.array([w.air_density, w.drag_uav_m2, w.drag_rod_m2])]
    if sc.estimator is not None:
        parts += [estimator_gain(sc).reshape(-1)]
    return np.concatenate(parts)


@dataclass
class Schedule:
    """The breakpoints of a run and what happens at each (module doc)."""

    ends: np.ndarray  # segment end times (increasing), the first segment from 0
    sample: np.ndarray  # bool: a controller sample at the end
    switch: np.ndarray  # bool: a switch of the held command at the end
    log: np.ndarray  # index into the log times recorded at the end, or -1
    noise: np.ndarray  # (36, N): the noise at the end's sample, or over the segment
    wind: np.ndarray  # (3, N): the wind over the segment
    noise0: np.ndarray  # (36,): the noise at t = 0


def schedule(sc: Scenario, log_times: np.ndarray, breaks: np.ndarray | None = None) -> Schedule:
    """The breakpoints of ``sc`` up to its duration (module doc), and a curve
    reference's ``breaks`` (no event: a segment ends there). Event times within
    ``SAME_TIME`` of each other are one breakpoint, at the latest of them (a log
    time is then recorded after a switch that follows it by a rounding, as in the
    Diagram); the noise a sample reads is decided by the sample's own time."""
    T = sc.duration
    ctl, noise, wind = sc.control, sc.sensors, sc.wind
    SAMPLE, SWITCH, UPDATE = 1, 2, 4
    times, flags = [np.asarray(log_times[1:], dtype=float)], [np.zeros(len(log_times) - 1, int)]
    logs = [np.arange(1, len(log_times))]

    def add(t, flag):
        t = t[t > 0.0]
        times.append(t)
        flags.append(np.full(len(t), flag))
        logs.append(np.full(len(t), -1))

    sample_times = np.empty(0)
    if ctl is not None:
        h = ctl.period
        n, r = ctl.split_delay()
        sample_times = drake_periodic_times(h, h, T)
        if r == 0.0:
            add(sample_times, SAMPLE | SWITCH)
        else:
            add(sample_times, SAMPLE)
            add(drake_periodic_times(h, r, T), SWITCH)
    if breaks is not None and len(breaks):
        add(np.asarray(breaks, dtype=float), 0)
    noise_updates = wind_updates = np.empty(0)
    if noise is not None:
        period = 1.0 / noise.rate_hz
        noise_updates = drake_periodic_times(period, period, T + 2 * period)
        if ctl is None:  # the continuous controller reads the noise at every time
            add(noise_updates[noise_updates <= T], UPDATE)
    if wind is not None and wind.turbulent:
        period = 1.0 / wind.rate_hz
        wind_updates = drake_periodic_times(period, period, T + 2 * period)
        add(wind_updates[wind_updates <= T], UPDATE)
    t_all, f_all, l_all = np.concatenate(times), np.concatenate(flags), np.concatenate(logs)
    order = np.argsort(t_all, kind="stable")
    t_all, f_all, l_all = t_all[order], f_all[order], l_all[order]
    gap = np.diff(t_all) > SAME_TIME * np.maximum(1.0, t_all[1:])
    cluster = np.concatenate([[0], np.cumsum(gap)])
    N = int(cluster[-1]) + 1
    ends = np.full(N, -np.inf)
    np.maximum.at(ends, cluster, t_all)
    bits = np.zeros(N, int)
    np.bitwise_or.at(bits, cluster, f_all)
    log = np.full(N, -1)
    np.maximum.at(log, cluster, l_all)
    sample = (bits & SAMPLE) > 0
    switch = (bits & SWITCH) > 0
    starts = np.concatenate([[0.0], ends[:-1]])
    parts = np.repeat(IDENTITY_PARTS[:, None], N, axis=1)
    noise0 = IDENTITY_PARTS.copy()
    if noise is not None:
        noise0 = noise_parts(noise.samples(0))[:, 0]
        if ctl is not None:  # a sample reads the noise of the updates strictly before it
            at = cluster[np.isin(t_all, sample_times) & ((f_all & SAMPLE) > 0)]
            idx = np.searchsorted(noise_updates, sample_times, side="left")
            parts[:, at] = noise_parts(noise.samples(idx))
        else:  # a segment runs after the updates at its start
            parts = noise_parts(noise.samples(np.searchsorted(noise_updates, starts, "right")))
    mean = np.asarray(wind.mean if wind is not None else (0.0,) * 3, dtype=float)
    winds = np.repeat(mean[:, None], N, axis=1)
    if wind is not None and wind.turbulent:
        winds = wind.sample(np.searchsorted(wind_updates, starts, side="right"))
    return Schedule(ends, sample, switch, log, parts, np.asarray(winds, float), noise0)


def subdivide(plan: Schedule, piece: float) -> Schedule:
    """``plan`` with every segment longer than ``piece`` cut into equal parts; the
    events, the log and a sample's noise stay at the segment's end."""
    starts = np.concatenate([[0.0], plan.ends[:-1]])
    dt = plan.ends - starts
    counts = np.maximum(1, np.ceil(dt / piece - 1e-9).astype(int))
    if np.all(counts == 1):
        return plan
    rep = np.repeat(np.arange(len(dt)), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pos = np.arange(len(rep)) - first[rep] + 1
    last = pos == counts[rep]
    ends = np.where(last, plan.ends[rep], starts[rep] + pos * (dt[rep] / counts[rep]))
    return Schedule(
        ends,
        plan.sample[rep] & last,
        plan.switch[rep] & last,
        np.where(last, plan.log[rep], -1),
        plan.noise[:, rep],
        plan.wind[:, rep],
        plan.noise0,
    )


def run_conditioned(sc: Scenario, progress: bool = False) -> RawRun:
    """Integrate ``sc`` under its conditions with the fused engine (module doc)."""
    check_supported(sc)
    times = log_times(sc.duration, sc.log_period)
    degree = pieces = None
    if sc.reference.family_vector() is None:  # a curve: segments end at its breaks
        degree, pieces = curve_pieces(sc, times)
        bounds = pieces.grid[np.r_[0, pieces.ends]]
        plan = schedule(sc, times, bounds[1:-1])
    else:
        plan = schedule(sc, times)
    starts = np.concatenate([[0.0], plan.ends[:-1]])
    longest = float(np.max(plan.ends - starts))
    kind = _kind(sc, longest, degree)
    plan = subdivide(plan, kind.substeps * substep_length(sc))
    starts = np.concatenate([[0.0], plan.ends[:-1]])
    loop = conditioned_loop(kind)
    p = _parameters(sc, loop.piece_size)
    piece_of = piece_end = None
    if pieces is not None:
        # a segment's piece: where its interior lies (the continuous controller reads
        # the reference along the segment); with a sampled controller, which reads it
        # only at the segment's end, where its end lies (a sample at a break takes the
        # piece after it, as the curves evaluate there)
        at = 0.5 * (starts + plan.ends) if not loop.sampled else plan.ends
        side = "left" if not loop.sampled else "right"
        piece_of = np.clip(np.searchsorted(bounds, at, side) - 1, 0, len(pieces.origins) - 1)
        # the first segment of the next piece, for each segment
        piece_end = np.searchsorted(piece_of, piece_of, side="right")

        def set_piece(i: int) -> None:
            p[0] = pieces.origins[i]
            p[1 : loop.piece_size] = pieces.coefficients[i]

        set_piece(0)
    pp = sc.plant_params.vector()
    z0 = state_to_internal(sc.x0, sc.plant_params.l)
    xi0 = sc.xi0()
    motors0 = hover_thrusts(sc.plant_params.m, sc.plant_params.M, sc.plant_params.g)[: loop.nm]
    lay = loop.layout
    s = np.zeros(loop.size)
    s[lay["z"]], s[lay["xi"]], s[lay["motors"]] = z0, xi0, motors0
    if loop.sampled:  # the initialization: u_0 everywhere, u_0 in force before t = d
        args = [z0, motors0, xi0, np.zeros(kind.slots * loop.nc), 0.0, plan.noise0, p]
        if kind.estimated:  # the prior: the initial state, corrected by the first measurement
            args += [z0, motors0, np.zeros(2 * loop.nc + 1), 0.0]
        out = loop.sample(*args)
        if kind.estimated:
            s[lay["z_hat"]] = np.asarray(out[2]).ravel()
            s[lay["f_hat"]] = np.asarray(out[3]).ravel()
        cmd = np.asarray(out[0]).ravel()[: loop.nc]
        s[lay["rate"]] = np.asarray(out[1]).ravel()
        s[lay["buffer"]] = np.tile(cmd, kind.slots)
        s[lay["applied"]] = np.concatenate([cmd, cmd, [-kind.remainder]])
    guards = Guards(sc)
    report = Progress(sc, progress, guards.elapsed)
    segments = np.vstack(
        [
            plan.ends,
            plan.ends - starts,
            plan.sample.astype(float),
            plan.switch.astype(float),
            plan.noise,
            plan.wind,
        ]
    )
    N = segments.shape[1]
    states0 = s[:, None]
    logged = [states0]
    log_index = [0]
    reason = guards.check(0.0, sc.x0)
    guards.start()
    start = time.perf_counter()
    done = 0
    while reason is None and done < N:
        stop = done + CHUNK_SEGMENTS
        if piece_of is not None:  # one piece per call: its polynomial in p
            stop = min(stop, int(piece_end[done]))
            set_piece(int(piece_of[done]))
        block = segments[:, done:stop]
        width = block.shape[1]
        if width < CHUNK_SEGMENTS:  # padding: empty segments at the end time, no events
            pad = np.zeros((block.shape[0], CHUNK_SEGMENTS - width))
            pad[0] = block[0, -1]
            pad[4 : 4 + NOISE_PARTS] = IDENTITY_PARTS[:, None]
            block = np.hstack([block, pad])
        out = loop.chunk_call(s, block, p)[0][:, :width]
        rows = np.nonzero(plan.log[done : done + width] >= 0)[0]
        logged.append(out[:, rows])
        log_index.extend(plan.log[done + rows].tolist())
        s = out[:, -1]
        done += width
        if not np.isfinite(s).all():  # the guards below find where
            break
        report(float(plan.ends[done - 1]))
    states = np.hstack(logged)
    t_out = times[np.array(log_index)]
    zs = states[lay["z"]]
    x = mapped_numeric(loop.x_of_z, zs.shape[1])(zs, pp)[0].reshape(36, -1)
    if reason is None:  # the guards on every logged sample, the run cut after the first trip
        first, reason = guards.first_violation(t_out, x)
        keep = min(first + 1, len(t_out))
        states, t_out, x = states[:, :keep], t_out[:keep], x[:, :keep]
    wall = time.perf_counter() - start
    report.done()
    xi = states[lay["xi"]] if sc.robust.any else None
    motors = states[lay["motors"]] if loop.nm else None
    held = _held(loop, states, t_out) if loop.sampled else None
    if kind.estimated:  # the estimate of the last sample, what the controller read there
        zh = states[lay["z_hat"]]
        pc = sc.controller_params.vector()
        held["x_hat"] = mapped_numeric(loop.x_of_z, zh.shape[1])(zh, pc)[0].reshape(36, -1)
    substeps = kind.substeps * min(done, N)
    stats = {
        "integrator": f"rk4 between breakpoints, {kind.substeps} equal steps per segment",
        "integrator_accuracy": sc.integrator["accuracy"],
        "segments": int(min(done, N)),
        "samples": int(np.sum(plan.sample[:done])),
        "steps": int(substeps),
        "derivative_evaluations": int(4 * substeps),
    }
    return RawRun(t_out, x, wall, stats, reason, xi, motors, held)


def _held(loop: ConditionedLoop, states: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
    """The commands in force at the logged times (``SampledController.held_commands``)."""
    k, nc = loop.kind, loop.nc
    a = states[loop.layout["applied"]]
    value = a[:nc].copy()
    if k.hold == "first":
        s = (t - a[2 * nc]) / k.period
        value = value + s * (value - a[nc : 2 * nc])
    out = {"u": value[: loop.nu]}
    if k.vehicle == "ideal":
        return out
    c0 = loop.nu
    out["rotor_command"] = value[c0 : c0 + ROTORS]
    if loop.joint:
        out["tau_m"] = value[c0 + ROTORS : c0 + ROTORS + 3]
    out["saturated"] = a[nc - 1 : nc]
    return out
