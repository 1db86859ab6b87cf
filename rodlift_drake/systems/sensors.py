"""Sensor noise as a Drake LeafSystem, between the plant and the controller.

::

                 +---------+
    x (36) ----> | Sensors | ----> x_meas (36: the state the controller measures)
                 +---------+

Discrete state: the noise sample in force (24 numbers,
``rodlift_drake.model.sensors``), replaced by a periodic discrete update every
1 / rate_hz (sample k on the interval (k, k + 1] / rate_hz), so the integrator stops at each
sample time and sees a smooth loop between them. The output is
``model.sensors.measure`` of the input and that sample (float only).
"""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.model.sensors import SAMPLE_SIZE, SensorNoise, measure


class Sensors(LeafSystem):
    """The measured state x_meas of the true state x, with the seeded noise of
    ``noise`` (a ``rodlift_drake.model.sensors.SensorNoise``).

    Ports::

        name: Sensors
        input_ports:
        - x
        output_ports:
        - x_meas
    """

    def __init__(self, noise: SensorNoise):
        super().__init__()
        if not isinstance(noise, SensorNoise):
            raise InvalidInput("Sensors needs a rodlift_drake.model.sensors.SensorNoise")
        self.noise = noise
        self._x = self.DeclareVectorInputPort("x", STATE_SIZE)
        self._sample = self.DeclareDiscreteState(BasicVector(noise.samples(0)))
        period = 1.0 / noise.rate_hz
        self.DeclarePeriodicDiscreteUpdateEvent(period, period, self._update)
        self.DeclareVectorOutputPort(
            "x_meas",
            STATE_SIZE,
            self._calc,
            prerequisites_of_calc={self._x.ticket(), self.discrete_state_ticket(self._sample)},
        )

    def _update(self, context, discrete_state) -> EventStatus:
        k = int(round(context.get_time() * self.noise.rate_hz))
        discrete_state.get_mutable_vector(self._sample).SetFromVector(self.noise.samples(k))
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        noise = context.get_discrete_state(self._sample).value()
        output.SetFromVector(measure(self._x.Eval(context), noise))


__all__ = ["SAMPLE_SIZE", "Sensors"]
