"""Closed loops in transformed coordinates, composed from the model's CasADi functions.

Two independent routes to the quotient dynamics y' = G(y) (y in Y, 18 numbers,
a 14-dimensional manifold, the image of X/~ under f):

- ``transformed_loop``: the paper's transformed closed loop y' = Y(y, v_cl(t, y))
  ((29)-(30) with Assumption 12; (60) with Assumption 20). Valid when the
  controller knows the plant's constants; it never touches the plant model.
- ``quotient_loop``: the plant's closed loop pushed down to Y,
  G(y) = Df_p(x) X_p(x, ubar_c(x, v_cl(f_c(x), jet))) at x = h_p(y) (subscript p:
  the plant's constants, c: the controller's). Defined under parameter mismatch
  too (the closed loop is equivariant under the rod's spin and the UAV's yaw, so
  G does not depend on the representative h chooses; tested).

``internal_loop`` is the closed loop on the plant's internal state z (20), the
same composition the Drake Diagram evaluates; ``quotient_map`` is
z -> y = f_p(x(z)) with its Jacobian L (the differential of the quotient map).
Each returns the value and the exact Jacobian in the state (CasADi).
"""

from __future__ import annotations

import functools

import casadi as ca

from rodlift_drake.model.embedding import INTERNAL_SIZE
from rodlift_drake.model.functions import (
    check_system,
    controller_function,
    plant_functions,
    transform_functions,
)
from rodlift_drake.model.gains import GAIN_SIZE
from rodlift_drake.model.plant import STATE_SIZE
from rodlift_drake.params import PARAM_SIZE

Laws = tuple[tuple[str, str], ...]


def _symbols(problem: str):
    prob = check_system(problem)
    return (
        prob,
        ca.SX.sym("jet", prob.jet_size),
        ca.SX.sym("gains", GAIN_SIZE),
        ca.SX.sym("plant_params", PARAM_SIZE),
        ca.SX.sym("controller_params", PARAM_SIZE),
    )


@functools.cache
def transformed_loop(problem: str, laws: Laws, cascade: bool = True) -> ca.Function:
    """(y, jet, gains, params) -> (ydot, dydot/dy): y' = Y(y, v_cl(jet, y))."""
    _, jet, gv, _, pv = _symbols(problem)
    y = ca.SX.sym("y", 18)
    v = controller_function(problem, laws, cascade, outputs=("v",))(y, jet, gv, pv)
    ydot = transform_functions(problem)["Y"](y, v, pv)
    return ca.Function(f"transformed_loop_{problem}", [y, jet, gv, pv],
                       [ydot, ca.jacobian(ydot, y)], ["y", "jet", "gains", "params"],
                       ["ydot", "jacobian"])


def _feedback_input(problem: str, laws: Laws, cascade: bool, x, jet, gv, pc):
    fns = transform_functions(problem)
    v = controller_function(problem, laws, cascade, outputs=("v",))(fns["f"](x, pc), jet, gv, pc)
    return fns["ubar"](x, v, pc, gv)


@functools.cache
def quotient_loop(problem: str, laws: Laws, cascade: bool = True) -> ca.Function:
    """(y, jet, gains, plant_params, controller_params) -> (ydot, dydot/dy):
    the plant's closed loop seen through f_p at the representative x = h_p(y)."""
    _, jet, gv, pp, pc = _symbols(problem)
    xs = ca.SX.sym("x", STATE_SIZE)
    u = _feedback_input(problem, laws, cascade, xs, jet, gv, pc)
    xdot = plant_functions(problem)["X"](xs, u, pp)
    fx = transform_functions(problem)["f"](xs, pp)
    pushed = ca.Function("pushed", [xs, jet, gv, pp, pc], [ca.jtimes(fx, xs, xdot)])
    y = ca.SX.sym("y", 18)
    ydot = pushed(transform_functions(problem)["h"](y, pp), jet, gv, pp, pc)
    return ca.Function(f"quotient_loop_{problem}", [y, jet, gv, pp, pc],
                       [ydot, ca.jacobian(ydot, y)],
                       ["y", "jet", "gains", "plant_params", "controller_params"],
                       ["ydot", "jacobian"])


@functools.cache
def internal_loop(problem: str, laws: Laws, cascade: bool = True) -> ca.Function:
    """(z, jet, gains, plant_params, controller_params) -> (zdot, dzdot/dz): the
    composition Plant <- InputTransform <- Controller <- StateTransform of Fig. 4."""
    _, jet, gv, pp, pc = _symbols(problem)
    z = ca.SX.sym("z", INTERNAL_SIZE)
    x = plant_functions(problem)["x_of_z"](z, pp)
    u = _feedback_input(problem, laws, cascade, x, jet, gv, pc)
    zdot = plant_functions(problem)["zdot"](z, u, pp)
    return ca.Function(f"internal_loop_{problem}", [z, jet, gv, pp, pc],
                       [zdot, ca.jacobian(zdot, z)],
                       ["z", "jet", "gains", "plant_params", "controller_params"],
                       ["zdot", "jacobian"])


@functools.cache
def quotient_map(problem: str) -> ca.Function:
    """(z, plant_params) -> (y, L): y = f_p(x(z)) and L = dy/dz (18 x 20), whose
    kernel is the neutral subspace (quaternion norms, spin, yaw)."""
    check_system(problem)
    z = ca.SX.sym("z", INTERNAL_SIZE)
    pp = ca.SX.sym("plant_params", PARAM_SIZE)
    y = transform_functions(problem)["f"](plant_functions(problem)["x_of_z"](z, pp), pp)
    return ca.Function(f"quotient_map_{problem}", [z, pp], [y, ca.jacobian(y, z)],
                       ["z", "plant_params"], ["y", "L"])
