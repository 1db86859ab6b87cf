"""The transformed tracking error as a Diagram block (logged by the closed loop).

::

    y -------> +---------------+
               | TrackingError | ----> error   (y - y*_{+,+}, 18; |error| = d_Y)
    y_star --> +---------------+
"""

from __future__ import annotations

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem


@TemplateSystem.define("TrackingError_", T_list=[float, AutoDiffXd])
def TrackingError_(T):
    class Impl(LeafSystem_[T]):
        """error = y - y_star."""

        def _construct(self, converter=None):
            LeafSystem_[T].__init__(self, converter)
            y = self.DeclareVectorInputPort("y", 18)
            y_star = self.DeclareVectorInputPort("y_star", 18)
            self.DeclareVectorOutputPort(
                "error", 18, self._calc, prerequisites_of_calc={y.ticket(), y_star.ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, converter=converter)

        def _calc(self, context, output):
            output.SetFromVector(
                self.get_input_port(0).Eval(context) - self.get_input_port(1).Eval(context)
            )

    return Impl


TrackingError = TrackingError_[None]
