"""The plant with external forces: compiled forms of (6a), (9b)-(11) with the forces
(F_u, F_r) on the UAV's and the rod's centres of mass (``rodlift_drake.model.plant``).

Signatures (``f`` = (F_u, F_r), 6 numbers, inertial frame):
  X(x, u, f, pv), T(x, u, f, pv), zdot(z, u, f, pv)
The plant without forces keeps ``model.functions.plant_functions``; these are only
built when a scenario applies forces (wind drag), so every other run is unchanged.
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
