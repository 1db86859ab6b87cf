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
of this block, but its rate is the one computed at the last sample, held: xi is
then linear between samples and xi(t_{k+1}) = xi(t_k) + h xi_dot(x(t_k), t_k,
xi(t_k)), forward Euler at the sample rate, which is what a flight computer's
integrators do; keeping it a continuous state lets the engines read it where they
read the continuous controller's.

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
    robust_constants_function,
    vehicle_functions,
)
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import OFF, ROBUST_SIZE, RobustSpec
from rodlift_drake.model.robust import initial_state as robust_initial_state
from rodlift_drake.model.sampling import SampledControl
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
        # the held command: u, then with a vehicle (rotor_command, tau_m)
        self._nc = self._nu + (ROTORS + (3 if self._joint else 0) if vehicle is not None else 0)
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
        self.DeclareVectorOutputPort(
            "u", self._nu, self._held(0, self._nu), prerequisites_of_calc=held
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
        args = (x, jet, self._xi(context)) if self._robust else (x, jet)
        out = self._feedback(*args)
        u = np.array(out[0])
        rate = np.array(out[self._xi_dot_row]) if self._robust else np.zeros(1)
        if self.vehicle is None:
            return u, rate
        if self._led:
            lead_args = [x, jet, self._jet_rate.Eval(context)]
            if self._robust:
                lead_args.append(args[2])
            lead_args.append(self._thrust.Eval(context))
            allocated = np.array(self._lead(*lead_args)[0])
            alloc = self._allocate(u, allocated)
        else:
            alloc = self._allocate(u)
        parts = [u, np.asarray(alloc[0])]
        if self._joint:
            parts.append(np.asarray(alloc[1]))
        return np.concatenate(parts), rate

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

        def calc(context, output) -> None:
            a = context.get_discrete_state(self._applied).value()
            value = a[start : start + size]
            if first:  # extrapolate along the last two commands' slope
                s = (context.get_time() - a[2 * nc]) / self._h
                value = value + s * (value - a[nc + start : nc + start + size])
            output.SetFromVector(value)

        return calc

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        if self._robust:  # the rate computed at the last sample, held: forward Euler
            derivatives.SetFromVector(context.get_discrete_state(self._rate).value())

    def _calc_xi(self, context, output) -> None:
        output.SetFromVector(self._xi(context))

    def _calc_params(self, context, output) -> None:
        output.SetFromVector(self._params(self._xi(context))[0])

    def _calc_lyapunov(self, context, output) -> None:
        y, jet = self._y.Eval(context), self._jet.Eval(context)
        args = (y, jet, self._xi(context)) if self._robust else (y, jet)
        output.SetFromVector(np.concatenate(self._diag(*args)))


__all__ = ["SampledController"]
