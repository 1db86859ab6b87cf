"""The UAV + rod plant as a Drake LeafSystem (paper (9b)-(11), (6a)).

::

                  +---------+
    u ----------> |  Plant  | ----> x        (36: p, r, P, R, v, omega, V, Omega)
    (U,tau,tau_m) |         | ----> tension  (3: T of (6a), inertial frame)
    or (U,tau)    |         |
    f_ext ------> |         |   (only with external_force: 6, F_u on the UAV's and
                  +---------+    F_r on the rod's centre of mass, inertial frame)

Continuous state: z = (p, q_r, q_R, v, omega, Omega), 20 numbers (rod position
and velocity, unit quaternions of rod and UAV, body angular velocities). The
output x builds r, R from the normalised quaternions, so they are orthonormal
to machine precision at every step, and reconstructs P = p + l r e3 and
V = v + l r S(omega) e3, so the joint constraint (3) and its rate (7) hold
exactly. The vector field is ``rodlift_drake.model.embedding.internal_derivative``,
derived from X (9b); with ``external_force`` the same with the forces of the
``f_ext`` port (``rodlift_drake.model.forced``), else the port does not exist.
Quaternion norms are invariant under the exact flow; the embedding normalises
them, so integration error in |q| never reaches x.
"""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import BasicVector_, Context, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from rodlift_drake.errors import InvalidInput
from rodlift_drake.model.embedding import hover_state, state_to_internal
from rodlift_drake.model.forced import FORCE_SIZE, forced_plant_functions
from rodlift_drake.model.functions import plant_functions
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.model.problems import problem_of
from rodlift_drake.params import Params
from rodlift_drake.systems.casadi_bridge import CasadiEvaluator


@TemplateSystem.define("Plant_", T_list=[float, AutoDiffXd])
def Plant_(T):
    class Impl(LeafSystem_[T]):
        """UAV + rod on a ball joint; ``problem`` is "manipulator" (u of size 7)
        or "slung" (u of size 4, tau_m = 0); ``x0`` the default initial state
        (36 numbers, validated; the paper's hover state if omitted);
        ``external_force``: an input port ``f_ext`` of forces (F_u, F_r)."""

        def _construct(
            self,
            problem: str = "manipulator",
            params: Params | None = None,
            x0: np.ndarray | None = None,
            external_force: bool = False,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            prob = problem_of(problem)
            if params is None:
                raise InvalidInput("Plant needs params (rodlift_drake.params.Params)")
            self.problem = problem
            self.params = params
            self.x0 = hover_state(params) if x0 is None else np.asarray(x0, dtype=float)
            self.external_force = external_force
            pv = {2: params.vector()}
            fns = plant_functions(problem)
            self._x_of_z = CasadiEvaluator(fns["x_of_z"], (0,), {1: params.vector()}, T).call
            if external_force:  # z'(z, u, f), T(x, u, f)
                forced = forced_plant_functions(problem)
                pv = {3: params.vector()}
                self._zdot = CasadiEvaluator(forced["zdot"], (0, 1, 2), pv, T).call
                self._tension = CasadiEvaluator(forced["T"], (0, 1, 2), pv, T).call
            else:
                self._zdot = CasadiEvaluator(fns["zdot"], (0, 1), pv, T).call
                self._tension = CasadiEvaluator(fns["T"], (0, 1), pv, T).call
            self._autonomous = False  # see input_from_state
            self._last: tuple | None = None  # (t, z bytes, zdot) of the last derivative
            z0 = state_to_internal(self.x0, params.l)
            # All 20 as "misc" continuous state: quaternion rates are not velocities.
            self.DeclareContinuousState(BasicVector_[T](z0))
            self._u_port = self.DeclareVectorInputPort("u", prob.input_size)
            # the inputs u (and f_ext): their values, in the evaluators' order
            self._inputs = [self._u_port]
            if external_force:
                self._inputs.append(self.DeclareVectorInputPort("f_ext", FORCE_SIZE))
            self._x_port = self.DeclareVectorOutputPort(
                "x", STATE_SIZE, self._calc_x, prerequisites_of_calc={self.xc_ticket()}
            )
            self.DeclareVectorOutputPort(
                "tension",
                3,
                self._calc_tension,
                prerequisites_of_calc={
                    self.xc_ticket(),
                    *(self.input_port_ticket(p.get_index()) for p in self._inputs),
                },
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                other.problem,
                other.params,
                other.x0,
                other.external_force,
                converter=converter,
            )

        def _input_values(self, context) -> list:
            return [p.Eval(context) for p in self._inputs]

        def _z(self, context):
            state = context.get_continuous_state_vector()
            # float: a read-only view (no copy), copied into the evaluators' buffer at once
            return state.value() if T is float else state.CopyToVector()

        def input_from_state(self) -> None:
            """Declare that the input u is a function of time and this plant's state
            alone (the closed loop without other state or inputs; float only). A
            derivative asked for again at the same (t, z) is then reused: Drake's
            error-controlled stepping invalidates the cache at the start of each step,
            so its first-same-as-last RK5 asks for the derivative at the end of the
            last step once more (one evaluation of the whole loop in seven)."""
            self._autonomous = T is float

        def DoCalcTimeDerivatives(self, context, derivatives):
            z = self._z(context)
            if self._autonomous:
                t, last = context.get_time(), self._last
                if last is not None and t == last[0] and z.tobytes() == last[1]:
                    derivatives.SetFromVector(last[2])
                    return
                zdot = self._zdot(z, *self._input_values(context))[0].copy()
                self._last = (t, z.tobytes(), zdot)
                derivatives.SetFromVector(zdot)
                return
            derivatives.SetFromVector(self._zdot(z, *self._input_values(context))[0])

        def _calc_x(self, context, output):
            output.SetFromVector(self._x_of_z(self._z(context))[0])

        def _calc_tension(self, context, output):
            x = self._x_port.Eval(context)
            output.SetFromVector(self._tension(x, *self._input_values(context))[0])

        def SetStateFromX(self, context: Context, x: np.ndarray) -> None:
            """Set the continuous state from a 36-number x (validated: rotations
            projected if within 1e-6 of orthonormal, joint constraint checked)."""
            z = state_to_internal(x, self.params.l)
            context.SetContinuousState(z)

    return Impl


Plant = Plant_[None]
