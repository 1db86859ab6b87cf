"""The plant with external forces: compiled forms of (6a), (9b)-(11) with the forces
(F_u, F_r) on the UAV's and the rod's centres of mass (``rodlift_drake.model.plant``).

Signatures (``f`` = (F_u, F_r), 6 numbers, inertial frame):
  X(x, u, f, pv), T(x, u, f, pv), zdot(z, u, f, pv)
The plant without forces keeps ``model.functions.plant_functions``; these are only
built when a scenario applies forces (wind drag), so every other run is unchanged.

``drag_function``: the wind's drag on the two bodies as a CasADi function, for the
compiled loops (the same forces as ``rodlift_drake.model.wind.drag_forces``).
"""

from __future__ import annotations

import functools

import casadi as ca

from rodlift_drake.model import embedding, plant
from rodlift_drake.model.functions import OPTIONS
from rodlift_drake.model.problems import problem_of
from rodlift_drake.params import PARAM_SIZE

#: (F_u, F_r): the force on the UAV's centre of mass, then on the rod's.
FORCE_SIZE = 6


@functools.lru_cache(maxsize=8)
def forced_plant_functions(system: str) -> dict[str, ca.Function]:
    """X(x,u,f,p) (9b), T(x,u,f,p) (6a) and the internal z'(z,u,f,p), with the
    external forces f = (F_u, F_r)."""
    prob = problem_of(system)
    x = ca.SX.sym("x", plant.STATE_SIZE)
    u = ca.SX.sym("u", prob.input_size)
    f = ca.SX.sym("f", FORCE_SIZE)
    z = ca.SX.sym("z", embedding.INTERNAL_SIZE)
    pv = ca.SX.sym("params", PARAM_SIZE)
    names = ["x", "u", "f", "params"]
    return {
        "X": ca.Function(
            "X_forced", [x, u, f, pv], [plant.vector_field(x, u, pv, f)], names, ["xdot"], OPTIONS
        ),
        "T": ca.Function(
            "T_forced", [x, u, f, pv], [plant.tension(x, u, pv, f)], names, ["T"], OPTIONS
        ),
        "zdot": ca.Function(
            "zdot_forced",
            [z, u, f, pv],
            [embedding.internal_derivative(z, u, pv, f)],
            ["z", "u", "f", "params"],
            ["zdot"],
            OPTIONS,
        ),
    }


@functools.lru_cache(maxsize=1)
def drag_function() -> ca.Function:
    """(x, wind, rho, cda_uav, cda_rod) -> (F_u, F_r): the quadratic drag
    -1/2 rho C_d A |v_rel| v_rel on the UAV (v_rel = V - wind) and the rod
    (v_rel = v - wind) at their centres of mass, inertial frame (the forces of
    ``rodlift_drake.model.wind.drag_forces``, symbolically)."""
    x = ca.SX.sym("x", plant.STATE_SIZE)
    wind = ca.SX.sym("wind", 3)
    rho, cda_uav, cda_rod = ca.SX.sym("rho"), ca.SX.sym("cda_uav"), ca.SX.sym("cda_rod")
    rel_uav, rel_rod = x[30:33] - wind, x[24:27] - wind
    force = ca.vertcat(
        -0.5 * rho * cda_uav * ca.norm_2(rel_uav) * rel_uav,
        -0.5 * rho * cda_rod * ca.norm_2(rel_rod) * rel_rod,
    )
    return ca.Function(
        "drag",
        [x, wind, rho, cda_uav, cda_rod],
        [force],
        ["x", "wind", "rho", "cda_uav", "cda_rod"],
        ["f"],
        OPTIONS,
    )
