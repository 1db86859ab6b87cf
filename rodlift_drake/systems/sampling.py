"""The flight computer: the controller sampled at a rate, its command delayed and held.

::

                      +-----------------+ ----> u             (held, delayed command: the wrench)
    x ------------->  |                 | ----> rotor_command (4, with a vehicle)
    jet ----------->  | SampledController| ----> tau_m         (3, problem 1 with a vehicle)
    jet_rate ------>  |                 | ----> xi            (robust parts: the controller state)
    rotor_thrust -->  |                 | ----> params        (robust parts: the constants in use)
    y ------------->  +-----------------+ ----> lyapunov      (V, W, W_stated at y, diagnostics)

At each sample time t_k = k h the block evaluates, at the measured state x(t_k) and
the reference at t_k, what the continuous Diagram's blocks compute: the whole
feedback u = ubar_x(v_cl(t, f([x]))) (20), (37), (66)
(``rodlift_drake.model.functions.feedback_function``), and with a vehicle the
allocation to the rotors, with the lag compensation's lead w + T w' from the
rotors' measured thrusts at t_k (``compensation_function``, ``vehicle_functions``):
the flight computer computes the law AND the allocation; the rotors (and the joint
motor) then see held commands. The commands pass through a ring buffer and are
applied d later (``rodlift_drake.model.sampling``): one periodic discrete update
at the sample times and, when d is not a whole number of periods, a second one at
the sample times shifted by the remainder, where the held output switches; the
integrator stops at both and sees a smooth plant between them.

The robust controller's state xi (integrals, estimates) stays a continuous state
of this block, but its rate is the one of the flight computer's step over the
period, computed at the last sample and held: xi is then linear between samples
and xi(t_{k+1}) = xi_next(x(t_k), t_k, xi(t_k)), the linearly implicit Euler step
of ``rodlift_drake.model.sampling.xi_update_function`` (stable at the sample rate
for the estimator's stiff modes, where forward Euler is not); keeping it a
continuous state lets the engines read it where they read the continuous
controller's.

The logs read the commands in force from the block (``held_commands``: u, the
rotor commands, the joint torque and the allocation's give-way flag, held with
the command), not the continuous law at the logged state.

Float only (no AutoDiffXd: the linearizations need the continuous controller).
``lyapunov`` is a diagnostic for the loggers: (V, W, W_stated) of the continuous law
at the current y, jet and xi (what the Controller block outputs).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.functions import (
    check_laws,
    compensation_function,
    controller_function,
    feedback_function,
    plant_functions,
    robust_constants_function,
    vehicle_functions,
)
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import OFF, ROBUST_SIZE, RobustSpec
from rodlift_drake.model.robust import initial_state as robust_initial_state
from rodlift_drake.model.sampling import SampledControl, xi_update_function
from rodlift_drake.model.vehicle import ROTORS, Vehicle, vehicle_kind
from rodlift_drake.params import Params
from rodlift_drake.systems.casadi_bridge import CasadiEvaluator


class SampledController(LeafSystem):
    """The controller of ``rodlift_drake.systems.controller.Controller`` (and, with a
    vehicle, the allocation and the lag compensation) run at ``control.rate_hz``
    with ``control.delay_s`` of delay and a hold (``SampledControl``).

    Ports::

        name: SampledController
        input_ports:
        - x
        - jet
        - jet_rate (lag-compensated vehicle)
        - rotor_thrust (lag-compensated vehicle)
        - y
        output_ports:
        - u
        - rotor_command (vehicle)
        - tau_m (vehicle, problem 1)
        - xi (robust parts)
        - params (robust parts)
        - lyapunov
    """

    def __init__(
        self,
        problem: str,
        params: Params,
        gains: np.ndarray,
        laws: dict | None,
        cascade: bool,
        robust: RobustSpec = OFF,
        robust_gains: np.ndarray | None = None,
        control: SampledControl | None = None,
        vehicle: Vehicle | None = None,
    ):
        super().__init__()
        if not isinstance(control, SampledControl):
            raise InvalidInput(
                "SampledController needs a rodlift_drake.model.sampling.SampledControl"
            )
        prob = problem_of(problem)
        self.problem, self.control, self.vehicle, self.robust = problem, control, vehicle, robust
        key = check_laws(problem, laws)
        gv = np.asarray(gains, dtype=float)
        rv = np.zeros(ROBUST_SIZE) if robust_gains is None else np.asarray(robust_gains, float)
        pv = params.vector()
        self._robust = robust.any
        fixed = {2: gv, 3: pv}
        if robust.any:
            fixed[5] = rv
        varying = (0, 1, 4) if robust.any else (0, 1)
        self._feedback = CasadiEvaluator(
            feedback_function(problem, key, cascade, True, robust), varying, fixed
        ).call
        self._xi_dot_row = 5  # feedback outputs: u, V, W, position_error, rTn, xi_dot, params
        if robust.any:  # the flight computer's step of xi over a period (model.sampling)
            self._xi_update = CasadiEvaluator(
                xi_update_function(problem, key, cascade, robust),
                (0, 1, 4),
                {2: gv, 3: pv, 5: rv, 6: control.period},
            ).call
        self._diag = CasadiEvaluator(
            controller_function(problem, key, cascade, ("V", "W", "W_stated"), robust),
            varying,
            fixed,
        ).call
        kind = vehicle_kind(vehicle)
        self._led = kind == "compensated"
        self._joint = prob.has_joint_torque
        if vehicle is not None:
            fns = vehicle_functions(problem)
            if self._led:
                comp = compensation_function(problem, key, cascade, robust)
                cfixed = {3: gv, 4: pv, comp.n_in() - 1: vehicle.vector()}
                if robust.any:
                    cfixed[6] = rv
                cvary = (0, 1, 2, 5, 7) if robust.any else (0, 1, 2, 5)
                self._lead = CasadiEvaluator(comp, cvary, cfixed).call
                self._allocate = CasadiEvaluator(
                    fns["allocate_led"], (0, 1), {2: vehicle.vector()}
                ).call
            else:
                self._allocate = CasadiEvaluator(fns["allocate"], (0,), {1: vehicle.vector()}).call
        self._nu = prob.input_size
        if vehicle is not None and (control.continuous_inputs or control.hold == "first"):
            if control.continuous_inputs:
                raise InvalidInput("control: continuous_inputs needs the ideal vehicle")
        if control.predict:  # the controller's model of the plant (and rotors)
            self._X = CasadiEvaluator(plant_functions(problem)["X"], (0, 1, 2)).call
            self._constants = (
                CasadiEvaluator(robust_constants_function(problem, robust), (0,), {1: pv}).call
                if robust.any
                else (lambda _xi: [pv])
            )
            if vehicle is not None:
                vfs = vehicle_functions(problem)
                vpv = {2: vehicle.vector()}
                self._plant_input = CasadiEvaluator(vfs["plant_input"], (0, 1), vpv).call
                self._motors = (
                    CasadiEvaluator(vfs["motors"], (0, 1), vpv).call if vehicle.has_lag else None
                )
        # the held command: u, then with a vehicle (rotor_command, tau_m, the
        # allocation's give-way flag, for the logs)
        self._ntau = 3 if self._joint else 0
        self._nc = self._nu + (ROTORS + self._ntau + 1 if vehicle is not None else 0)
        n, r = control.split_delay()
        self._n, self._r, self._h = n, r, control.period
        self._x = self.DeclareVectorInputPort("x", STATE_SIZE)
        self._jet = self.DeclareVectorInputPort("jet", prob.jet_size)
        if self._led:
            self._jet_rate = self.DeclareVectorInputPort("jet_rate", prob.jet_size)
            self._thrust = self.DeclareVectorInputPort("rotor_thrust", ROTORS)
        self._y = self.DeclareVectorInputPort("y", 18)
        nxi = len(robust_initial_state(problem, robust)) if robust.any else 0
        if robust.any:
            self._xi0 = np.array(robust_initial_state(problem, robust), dtype=float)
            self.DeclareContinuousState(BasicVector(self._xi0))
        # discrete state: the held rate of xi, the ring buffer (newest first), the
        # command in force and the one before it (the first-order hold's slope),
        # and the time it came into force
        self._rate = self.DeclareDiscreteState(max(nxi, 1))
        self._buffer = self.DeclareDiscreteState((n + 1) * self._nc)
        self._applied = self.DeclareDiscreteState(2 * self._nc + 1)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        h = self._h
        if r == 0.0:  # sampling and switching at the same times
            self.DeclarePeriodicDiscreteUpdateEvent(h, h, self._sample_and_apply)
        else:
            self.DeclarePeriodicDiscreteUpdateEvent(h, h, self._sample)
            self.DeclarePeriodicDiscreteUpdateEvent(h, r, self._apply)
        held = {self.discrete_state_ticket(self._applied)}
        if control.hold == "first":
            held.add(self.time_ticket())
        u_deps = set(held)
        if control.continuous_inputs:
            u_deps |= {self._x.ticket(), self._jet.ticket()}
            if robust.any:
                u_deps.add(self.xc_ticket())
        self.DeclareVectorOutputPort(
            "u", self._nu, self._held(0, self._nu), prerequisites_of_calc=u_deps
        )
        if vehicle is not None:
            c0 = self._nu
            self.DeclareVectorOutputPort(
                "rotor_command", ROTORS, self._held(c0, ROTORS), prerequisites_of_calc=held
            )
            if self._joint:
                self.DeclareVectorOutputPort(
                    "tau_m", 3, self._held(c0 + ROTORS, 3), prerequisites_of_calc=held
                )
        if robust.any:
            self.DeclareVectorOutputPort(
                "xi", nxi, self._calc_xi, prerequisites_of_calc={self.xc_ticket()}
            )
            self.DeclareVectorOutputPort(
                "params",
                9,
                self._calc_params,
                prerequisites_of_calc={self.xc_ticket()},
            )
            self._params = CasadiEvaluator(
                robust_constants_function(problem, robust), (0,), {1: pv}
            ).call
        diag_deps = {self._y.ticket(), self._jet.ticket()}
        if robust.any:
            diag_deps.add(self.xc_ticket())
        self.DeclareVectorOutputPort(
            "lyapunov", 3, self._calc_lyapunov, prerequisites_of_calc=diag_deps
        )

    # --- the computation at a sample -------------------------------------------------

    def _xi(self, context) -> np.ndarray:
        return context.get_continuous_state_vector().CopyToVector()

    def command(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(the command, the rate of xi) the flight computer computes at the
        context's time from its inputs and xi (empty rate without robust parts)."""
        x, jet = self._x.Eval(context), self._jet.Eval(context)
        xi = self._xi(context) if self._robust else None
        rate = np.zeros(1)
        thrust = self._thrust.Eval(context) if self._led else None
        t_law = context.get_time()
        if self._robust:  # xi's step over the period, at the sample itself
            rate = self.xi_rate(x, jet, xi)
        if self.control.predict:
            x, xi, thrust, t_law = self._predict(context, x, xi, rate, thrust)
            jet = self._jet_at(t_law)
        args = (x, jet, xi) if self._robust else (x, jet)
        out = self._feedback(*args)
        u = np.array(out[0])
        if self.vehicle is None:
            return u, rate
        if self._led:
            jet_rate = self._jet_rate.Eval(context)
            if self.control.predict:
                jet_rate = self._jet_rate_at(t_law)
            lead_args = [x, jet, jet_rate]
            if self._robust:
                lead_args.append(xi)
            lead_args.append(thrust)
            allocated = np.array(self._lead(*lead_args)[0])
            alloc = self._allocate(u, allocated)
        else:
            alloc = self._allocate(u)
        parts = [u, np.asarray(alloc[0])]
        if self._joint:
            parts.append(np.asarray(alloc[1]))
        parts.append(np.asarray(alloc[2]).reshape(1))
        return np.concatenate(parts), rate

    def xi_rate(self, x: np.ndarray, jet: np.ndarray, xi: np.ndarray) -> np.ndarray:
        """The rate of xi held over the period from a sample at (x, jet, xi): the
        linearly implicit Euler step's (``xi_update_function``), or with the study
        option ``euler_xi`` forward Euler's, xi_dot itself."""
        if self.control.euler_xi:
            return np.array(self._feedback(x, jet, xi)[self._xi_dot_row])
        return np.array(self._xi_update(x, jet, xi)[1])

    def switch_just_after(self, t: float) -> float | None:
        """The time of a switch of the held command that falls within 1e-12 (relative,
        at least 1e-12 s) after ``t``, as Drake computes it (offset + m period), or
        None: a log time that is a switch time up to rounding sees the new command
        once the engine steps to it (the states differ by rounding)."""
        offset = self._h if self._r == 0.0 else self._r
        m = np.floor((t - offset) / self._h)
        for k in (m, m + 1, m + 2):
            ev = offset + k * self._h
            if 0.0 < ev - t <= 1e-12 * max(1.0, abs(t)):
                return float(ev)
        return None

    def held_commands(self, context) -> dict[str, np.ndarray]:
        """The commands in force at the context's time, what the actuators receive
        (after the delay, with the hold): ``u`` and, with a vehicle, ``rotor_command``,
        ``tau_m`` (problem 1) and ``saturated`` (1 where the allocation of the
        command in force gave way). After the discrete updates due at that time
        (``Simulator.AdvancePendingEvents``), the command of [t_k + d, t_{k+1} + d)
        at t_k + d itself."""
        out = {"u": self.GetOutputPort("u").Eval(context).copy()}
        if self.vehicle is None:
            return out
        out["rotor_command"] = self.GetOutputPort("rotor_command").Eval(context).copy()
        if self._joint:
            out["tau_m"] = self.GetOutputPort("tau_m").Eval(context).copy()
        a = context.get_discrete_state(self._applied).value()
        out["saturated"] = a[self._nc - 1 : self._nc].copy()
        return out

    def set_reference(self, reference, problem: str) -> None:
        """The reference as a function of time, for the predictor's law at t_k + d + h/2
        (the block's jet input is the reference at t_k)."""
        self._jet_at = lambda t: reference.jet_vector(problem, t)
        self._jet_rate_at = lambda t: reference.jet_rate_matrix(problem, np.array([t])).reshape(-1)

    def _predict(self, context, x, xi, rate, thrust):
        """The state the controller's model (its constants now; the rotors' lag) reaches
        at t_k + d + h/2 from the sample, driven by the commands already sent (each in
        force from its sample time + d; the newest one for the last half period):
        classical RK4, steps of at most h/4."""
        h, d, nc = self._h, self.control.delay_s, self._nc
        t0 = context.get_time()
        horizon = d + 0.5 * h
        sent = context.get_discrete_state(self._buffer).value()  # newest first: u_{k-1}, ...
        slots = len(sent) // nc
        # (copies: the evaluators' outputs are views, valid until their next call)
        pv = np.array(self._constants(xi if xi is not None else np.zeros(0))[0])

        def command_at(tau):  # the command in force at t0 + tau
            j = int(np.floor((tau - d) / h + 1e-9))  # -1: u_{k-1}
            i = min(max(-j - 1, 0), slots - 1)
            return sent[i * nc : (i + 1) * nc]

        def field(tau, x, f):
            cmd = command_at(tau)
            if self.vehicle is None:
                return np.array(self._X(x, cmd, pv)[0]), None
            c0 = self._nu + ROTORS
            rotor_cmd, tau_m = cmd[self._nu : c0], cmd[c0 : c0 + self._ntau]
            if self._motors is None:
                u = self._plant_input(rotor_cmd, tau_m)[0]
                return np.array(self._X(x, u, pv)[0]), None
            xd = np.array(self._X(x, self._plant_input(f, tau_m)[0], pv)[0])
            return xd, np.array(self._motors(f, rotor_cmd)[0])

        lagged = self.vehicle is not None and self._motors is not None
        f = None
        if lagged:
            f = thrust if thrust is not None else np.zeros(ROTORS)
        # steps end at the switch times d - k h inside the horizon, at most h/4 long
        cuts = sorted(
            {0.0, horizon, *[d - k * h for k in range(slots + 1) if 0 < d - k * h < horizon]}
        )
        tau = 0.0
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            m = max(1, int(np.ceil((b - a) / (0.25 * h) - 1e-9)))
            dt = (b - a) / m
            for _ in range(m):
                mid = tau + 0.5 * dt  # the command is constant on the step (inside a cut)
                k1x, k1f = field(mid, x, f)
                k2x, k2f = field(mid, x + 0.5 * dt * k1x, None if f is None else f + 0.5 * dt * k1f)
                k3x, k3f = field(mid, x + 0.5 * dt * k2x, None if f is None else f + 0.5 * dt * k2f)
                k4x, k4f = field(mid, x + dt * k3x, None if f is None else f + dt * k3f)
                x = x + dt / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
                if f is not None:
                    f = f + dt / 6.0 * (k1f + 2 * k2f + 2 * k3f + k4f)
                tau += dt
        xi_pred = None if xi is None else xi + horizon * rate
        return x, xi_pred, f if lagged else thrust, t0 + horizon

    def _push(self, context, discrete_state) -> None:
        cmd, rate = self.command(context)
        discrete_state.get_mutable_vector(self._rate).SetFromVector(rate)
        old = context.get_discrete_state(self._buffer).value()
        new = np.concatenate([cmd, old[: self._n * self._nc]])
        discrete_state.get_mutable_vector(self._buffer).SetFromVector(new)
        return new

    def _switch(self, context, buffer: np.ndarray, discrete_state) -> None:
        nc = self._nc
        now = buffer[self._n * nc : (self._n + 1) * nc]
        before = context.get_discrete_state(self._applied).value()[0:nc]
        discrete_state.get_mutable_vector(self._applied).SetFromVector(
            np.concatenate([now, before, [context.get_time()]])
        )

    def _initialize(self, context, discrete_state) -> EventStatus:
        cmd, rate = self.command(context)
        discrete_state.get_mutable_vector(self._rate).SetFromVector(rate)
        discrete_state.get_mutable_vector(self._buffer).SetFromVector(np.tile(cmd, self._n + 1))
        # before the first command arrives the actuators hold u_0 (and its slope is 0)
        discrete_state.get_mutable_vector(self._applied).SetFromVector(
            np.concatenate([cmd, cmd, [context.get_time() - self._r]])
        )
        return EventStatus.Succeeded()

    def _sample_and_apply(self, context, discrete_state) -> EventStatus:
        self._switch(context, self._push(context, discrete_state), discrete_state)
        return EventStatus.Succeeded()

    def _sample(self, context, discrete_state) -> EventStatus:
        self._push(context, discrete_state)
        return EventStatus.Succeeded()

    def _apply(self, context, discrete_state) -> EventStatus:
        buffer = context.get_discrete_state(self._buffer).value()
        self._switch(context, buffer, discrete_state)
        return EventStatus.Succeeded()

    # --- outputs ---------------------------------------------------------------------

    def _held(self, start: int, size: int):
        nc, first = self._nc, self.control.hold == "first"
        live = list(self.control.continuous_inputs)

        def calc(context, output) -> None:
            a = context.get_discrete_state(self._applied).value()
            value = a[start : start + size]
            if first:  # extrapolate along the last two commands' slope
                s = (context.get_time() - a[2 * nc]) / self._h
                value = value + s * (value - a[nc + start : nc + start + size])
            if live and start == 0:  # the studies: some components not sampled
                value = value.copy()
                value[live] = self._continuous(context)[0][live]
            output.SetFromVector(value)

        return calc

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        if not self._robust:
            return
        if self.control.continuous_xi:  # the studies: xi on the continuous measurement
            derivatives.SetFromVector(self._continuous(context)[self._xi_dot_row])
            return
        # the rate computed at the last sample, held: forward Euler at the rate
        derivatives.SetFromVector(context.get_discrete_state(self._rate).value())

    def _continuous(self, context):
        x, jet = self._x.Eval(context), self._jet.Eval(context)
        return self._feedback(*((x, jet, self._xi(context)) if self._robust else (x, jet)))

    def _calc_xi(self, context, output) -> None:
        output.SetFromVector(self._xi(context))

    def _calc_params(self, context, output) -> None:
        output.SetFromVector(self._params(self._xi(context))[0])

    def _calc_lyapunov(self, context, output) -> None:
        y, jet = self._y.Eval(context), self._jet.Eval(context)
        args = (y, jet, self._xi(context)) if self._robust else (y, jet)
        output.SetFromVector(np.concatenate(self._diag(*args)))


__all__ = ["SampledController"]
