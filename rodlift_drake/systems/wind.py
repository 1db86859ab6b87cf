"""Wind and drag as Drake LeafSystems: the wind velocity, and the drag it makes on
the UAV and the rod, into the plant's ``f_ext`` port.

::

              +------+  wind (3)   +------+
              | Wind | ----------> |      |
              +------+             | Drag | ----> f_ext (6: F_u, F_r)
    x (36) ----------------------> |      |
                                   +------+

``Wind``: the mean wind plus Dryden turbulence (``rodlift_drake.model.wind``);
with turbulence, a discrete state (the wind in force) replaced by a periodic
discrete update every 1 / rate_hz (sample k on the interval (k, k + 1] / rate_hz), else a
constant. ``Drag``: -1/2 rho C_d A |v_rel| v_rel at each body's centre of mass,
v_rel = its velocity - the wind (``model.wind.drag_forces``). Float only.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.forced import FORCE_SIZE
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.model.wind import Wind, drag_forces


def _check(wind: Wind) -> Wind:
    if not isinstance(wind, Wind):
        raise InvalidInput("the wind blocks need a rodlift_drake.model.wind.Wind")
    return wind


class WindVelocity(LeafSystem):
    """The wind velocity at the vehicle (inertial frame, m/s).

    Ports::

        name: WindVelocity
        output_ports:
        - wind
    """

    def __init__(self, wind: Wind):
        super().__init__()
        self.wind = _check(wind)
        if wind.turbulent:
            self._held = self.DeclareDiscreteState(BasicVector(wind.sample(0)))
            period = 1.0 / wind.rate_hz
            self.DeclarePeriodicDiscreteUpdateEvent(period, period, self._update)
            ticket = self.discrete_state_ticket(self._held)
        else:
            self._mean = np.asarray(wind.mean, dtype=float)
            ticket = self.nothing_ticket()
        self.DeclareVectorOutputPort("wind", 3, self._calc, prerequisites_of_calc={ticket})

    def _update(self, context, discrete_state) -> EventStatus:
        k = int(round(context.get_time() * self.wind.rate_hz))
        discrete_state.get_mutable_vector(self._held).SetFromVector(self.wind.sample(k))
        return EventStatus.Succeeded()

    def _calc(self, context, output) -> None:
        if self.wind.turbulent:
            output.SetFromVector(context.get_discrete_state(self._held).value())
        else:
            output.SetFromVector(self._mean)


class Drag(LeafSystem):
    """The drag forces (F_u, F_r) on the UAV and the rod from the state and the wind.

    Ports::

        name: Drag
        input_ports:
        - x
        - wind
        output_ports:
        - f_ext
    """

    def __init__(self, wind: Wind):
        super().__init__()
        self.wind = _check(wind)
        self._x = self.DeclareVectorInputPort("x", STATE_SIZE)
        self._wind = self.DeclareVectorInputPort("wind", 3)
        self.DeclareVectorOutputPort(
            "f_ext",
            FORCE_SIZE,
            self._calc,
            prerequisites_of_calc={self._x.ticket(), self._wind.ticket()},
        )

    def _calc(self, context, output) -> None:
        w = self.wind
        output.SetFromVector(
            drag_forces(
                self._x.Eval(context),
                self._wind.Eval(context),
                w.air_density,
                w.drag_uav_m2,
                w.drag_rod_m2,
            )
        )


__all__ = ["Drag", "WindVelocity"]
