"""Compiled (CasADi ``Function``) forms of the symbolic model, built once and cached.

Every consumer (numeric facade, Drake systems, analysis, FMU code generation)
takes its functions from here, so each formula is written once, in the
symbolic modules, and evaluated everywhere from the same graph.
"""

from __future__ import annotations

import functools

import casadi as ca

from rodlift_drake.model import embedding, plant
from rodlift_drake.params import PARAM_SIZE


def check_system(system: str) -> None:
    if system not in plant.INPUT_SIZES:
        raise ValueError(
            f"system must be one of {sorted(plant.INPUT_SIZES)}, got {system!r}"
        )


@functools.cache
def plant_functions(system: str) -> dict[str, ca.Function]:
    """X(x,u,p) (9b), T(x,u,p) (6a), and the internal z'(z,u,p), x(z,p)."""
    check_system(system)
    x = ca.SX.sym("x", plant.STATE_SIZE)
    u = ca.SX.sym("u", plant.INPUT_SIZES[system])
    z = ca.SX.sym("z", embedding.INTERNAL_SIZE)
    pv = ca.SX.sym("params", PARAM_SIZE)
    return {
        "X": ca.Function("X", [x, u, pv], [plant.vector_field(x, u, pv)], ["x", "u", "params"], ["xdot"]),
        "T": ca.Function("T", [x, u, pv], [plant.tension(x, u, pv)], ["x", "u", "params"], ["T"]),
        "zdot": ca.Function(
            "zdot", [z, u, pv], [embedding.internal_derivative(z, u, pv)], ["z", "u", "params"], ["zdot"]
        ),
        "x_of_z": ca.Function(
            "x_of_z", [z, pv], [embedding.internal_to_state(z, pv)], ["z", "params"], ["x"]
        ),
    }
