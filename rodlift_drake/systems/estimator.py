"""The state estimator as a Drake LeafSystem, between the Sensors and the sampled
controller (a scenario's ``estimator``; ``rodlift_drake.model.estimator``).

::

                      +-----------+
    x_meas ---------> |           |
    u / rotor_command |           |
    tau_m ----------> | Estimator | ----> x_hat (36: the estimate the controller reads)
    rotor_thrust ---> |           |
    params ---------> |           |
                      +-----------+

At the flight computer's samples t_k = k h (the controller's period, a periodic
discrete update) the block keeps the estimate z_k (internal coordinates), the rotors'
thrusts measured at t_k, the command in force at t_k and the time t_k. Its output at
a time t >= t_k is ``model.estimator.estimator_function`` of them: z_k predicted to
t under the command in force at t_k (until t_k + r, r the delay's remainder
``SampledControl.split_delay``) and then the one in force at t, corrected towards
x_meas(t), x_hat the state of the result; at t_{k+1}, before the updates due there,
that is x_hat_{k+1}, which the controller's sample reads and the block's update
stores. Before the first update the prior is the initial state ``z0`` (internal
coordinates; the output at t = 0 its correction by the first measurement). Float
only.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.estimator import StateEstimator, command_size, estimator_function
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.sampling import SampledControl
from rodlift_drake.model.vehicle import (
    ROTORS,
    VEHICLE_SIZE,
    Vehicle,
    hover_thrusts,
    motor_state_size,
    vehicle_kind,
)
from rodlift_drake.params import PARAM_SIZE, Params
from rodlift_drake.systems.casadi_bridge import CasadiEvaluator


class Estimator(LeafSystem):
    """The estimate x_hat of the state from the measured x_meas and the commands held
    (module doc), at the samples of ``control``.

    Ports::

        name: Estimator
        input_ports:
        - x_meas
        - u (ideal vehicle)
        - rotor_command (vehicle)
        - tau_m (vehicle, problem 1)
        - rotor_thrust (lagged vehicle)
        - params (robust parts: the constants the controller uses now)
        output_ports:
        - x_hat
    """

    def __init__(
        self,
        problem: str,
        estimator: StateEstimator,
        params: Params,
        control: SampledControl,
        z0: np.ndarray,
        vehicle: Vehicle | None = None,
        params_input: bool = False,
    ):
        super().__init__()
        if not isinstance(estimator, StateEstimator):
            raise InvalidInput("Estimator needs a rodlift_drake.model.estimator.StateEstimator")
        if not isinstance(control, SampledControl):
            raise InvalidInput(
                "Estimator runs at a sampled controller's samples: it needs a "
                "rodlift_drake.model.sampling.SampledControl"
            )
        prob = problem_of(problem)
        kind = vehicle_kind(vehicle)
        self.estimator, self.control = estimator, control
        self._h = control.period
        self._r = control.split_delay()[1]
        self._nm = motor_state_size(kind)
        self._nc = command_size(problem, kind)
        pv = params.vector()
        vp = vehicle.vector() if vehicle is not None else np.zeros(VEHICLE_SIZE)
        gain = estimator.gain(problem, kind, pv, vp, self._h).reshape(-1)
        self._step = CasadiEvaluator(
            estimator_function(problem, kind),
            (0, 1, 2, 3, 4, 6, 7),
            {5: self._r, 8: vp, 9: gain},
        ).call
        self._x_meas = self.DeclareVectorInputPort("x_meas", STATE_SIZE)
        if vehicle is None:
            self._commands = [self.DeclareVectorInputPort("u", prob.input_size)]
        else:
            self._commands = [self.DeclareVectorInputPort("rotor_command", ROTORS)]
            if prob.has_joint_torque:
                self._commands.append(self.DeclareVectorInputPort("tau_m", 3))
        self._thrust = self.DeclareVectorInputPort("rotor_thrust", ROTORS) if self._nm else None
        self._params = self.DeclareVectorInputPort("params", PARAM_SIZE) if params_input else None
        self._fixed_params = pv
        # the estimate of the last sample, the thrusts measured there, the command in
        # force there, and (the time of the last sample, 1 once a command is stored)
        self._z = self.DeclareDiscreteState(BasicVector(np.asarray(z0, dtype=float)))
        c = params
        f0 = hover_thrusts(c.m, c.M, c.g)[: self._nm]
        self._f = self.DeclareDiscreteState(BasicVector(f0 if self._nm else np.zeros(1)))
        self._cmd = self.DeclareDiscreteState(self._nc)
        self._meta = self.DeclareDiscreteState(BasicVector(np.zeros(2)))
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, self._h, self._update)
        self.DeclareVectorOutputPort("x_hat", STATE_SIZE, self._calc_x_hat)

    def _command(self, context) -> np.ndarray:
        return np.concatenate([port.Eval(context) for port in self._commands])

    def step(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(z, x_hat) of the estimator at the context's time from its state and
        inputs (module doc)."""
        meta = context.get_discrete_state(self._meta).value()
        now = self._command(context)
        first = context.get_discrete_state(self._cmd).value() if meta[1] > 0 else now
        f = context.get_discrete_state(self._f).value()[: self._nm]
        params = self._params.Eval(context) if self._params is not None else self._fixed_params
        out = self._step(
            context.get_discrete_state(self._z).value(),
            f,
            first,
            now,
            context.get_time() - meta[0],
            self._x_meas.Eval(context),
            params,
        )
        return np.array(out[0]), np.array(out[1])

    def sample_just_after(self, t: float) -> float | None:
        """The time of a sample that falls within 1e-12 (relative, at least 1e-12 s)
        after ``t``, as Drake computes it (h + m h), or None (as
        ``SampledController.switch_just_after``: a log time that is a sample time up
        to rounding records the estimate of that sample)."""
        h = self._h
        m = np.floor((t - h) / h)
        for k in (m, m + 1, m + 2):
            ev = h + k * h
            if 0.0 < ev - t <= 1e-12 * max(1.0, abs(t)):
                return float(ev)
        return None

    def estimate(self, context) -> np.ndarray:
        """z of the last sample's estimate (what the controller read there)."""
        return context.get_discrete_state(self._z).value().copy()

    def _update(self, context, discrete_state) -> EventStatus:
        z, _ = self.step(context)
        discrete_state.get_mutable_vector(self._z).SetFromVector(z)
        if self._nm:
            discrete_state.get_mutable_vector(self._f).SetFromVector(self._thrust.Eval(context))
        # the command in force now stays until the next sample + r (before the
        # initialization the controller's command is not yet there: flagged)
        started = context.get_time() > 0.0 or context.get_discrete_state(self._meta).value()[1]
        discrete_state.get_mutable_vector(self._cmd).SetFromVector(self._command(context))
        discrete_state.get_mutable_vector(self._meta).SetFromVector(
            [context.get_time(), 1.0 if started else 0.0]
        )
        return EventStatus.Succeeded()

    def _calc_x_hat(self, context, output) -> None:
        output.SetFromVector(self.step(context)[1])


__all__ = ["Estimator"]
