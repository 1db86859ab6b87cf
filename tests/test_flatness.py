"""Flatness maps (31)-(34) and EQUATIONS.md Sec. 3: the four equilibria solve the
transformed field, and through h and the input transform they solve the plant."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from helpers import AXES
from rodlift_drake.model import plant
from rodlift_drake.model.functions import (
    flatness_function,
    reference_jet_function,
    transform_functions,
)
from rodlift_drake.model.gains import gains_vector, paper_gains
from rodlift_drake.params import PARAM_SIZE, paper
from rodlift_drake.reference import PAPER_TILT_DEG, PaperReference

PAIRS = [(1, 1), (-1, 1), (1, -1), (-1, -1)]
TIMES = np.linspace(0.0, 16.0, 41)


def _equilibrium_along_time(problem, s1, s2):
    """y*(t), v*(t) as exact functions of t (reference family -> flatness)."""
    t = ca.SX.sym("t")
    rp = ca.SX.sym("rp", 9)
    pv = ca.SX.sym("pv", PARAM_SIZE)
    jet = reference_jet_function(problem)(t, rp)
    ys, vs = flatness_function(problem, s1, s2)(jet, pv)
    return t, rp, pv, ys, vs


@pytest.mark.parametrize("problem", ["manipulator", "slung"])
@pytest.mark.parametrize("s1,s2", PAIRS)
def test_equilibria_solve_Y_and_the_plant(problem, s1, s2):
    """y*' = Y(y*, v*) with y*' by exact time differentiation and by central finite
    differences; Df X(h(y*), ubar(v*)) = y*' through the plant's field."""
    params = paper(problem)
    rp_num = PaperReference().family_vector()
    t, rp, pv, ys, vs = _equilibrium_along_time(problem, s1, s2)
    fns = transform_functions(problem)
    gv = gains_vector(paper_gains(problem))
    x = ca.SX.sym("x", 36)
    v = ca.SX.sym("v", vs.shape[0])
    Df_X_of = ca.Function(
        "DfX",
        [x, v, pv],
        [ca.jtimes(fns["f"](x, pv), x, plant.vector_field(x, fns["ubar"](x, v, pv, gv), pv))],
    )
    Df_X = Df_X_of(fns["h"](ys, pv), vs, pv)
    fn = ca.Function("eq", [t, rp, pv], [ys, ca.jacobian(ys, t), fns["Y"](ys, vs, pv), Df_X])
    worst_exact = worst_fd = worst_plant = 0.0
    h = 1e-5
    for tt in TIMES:
        y0, dy, Y, dfx = (np.asarray(a).reshape(-1) for a in fn(tt, rp_num, params.vector()))
        yp = np.asarray(fn(tt + h, rp_num, params.vector())[0]).reshape(-1)
        ym = np.asarray(fn(tt - h, rp_num, params.vector())[0]).reshape(-1)
        worst_exact = max(worst_exact, np.abs(dy - Y).max())
        worst_fd = max(worst_fd, np.abs((yp - ym) / (2 * h) - Y).max())
        worst_plant = max(worst_plant, np.abs(dfx - dy).max())
        ax = AXES[problem]
        for unit, tangent in (("n", "varpi"), ("r", "w")):
            a, b = y0[ax[unit] : ax[unit] + 3], y0[ax[tangent] : ax[tangent] + 3]
            assert abs(a @ a - 1) < 1e-14 and abs(a @ b) < 1e-13  # y* in Y
    assert worst_exact < 1e-12, worst_exact
    assert worst_fd < 1e-7, worst_fd
    assert worst_plant < 1e-11, worst_plant


def test_manipulator_equilibrium_puts_the_rod_on_the_reference():
    """h(y*) has rod position p*(t) and axis r*(t): (31) with the corrected (24b)."""
    params = paper("manipulator")
    ref = PaperReference()
    fns = transform_functions("manipulator")
    for tt in TIMES:
        jet = ref.jet_vector("manipulator", tt)
        x = np.asarray(
            fns["h"](flatness_function("manipulator")(jet, params.vector())[0], params.vector())
        ).reshape(-1)
        p_star, r_star = ref.jets(tt, 0)
        assert np.allclose(x[0:3], p_star[0], atol=1e-14)
        assert np.allclose(x[3:12].reshape(3, 3)[:, 2], r_star[0], atol=1e-14)


def test_slung_equilibria_track_the_flat_output_and_signs():
    """p - k r e3 = p*; r^T n > 0 on (+,+), (-,-) and < 0 on the mixed pairs;
    omega* is sign independent, varpi* independent of s2 but not of s1
    (the claim after (64) is partly false, EQUATIONS.md)."""
    params = paper("slung")
    k = params.jxy / (params.l * params.m)
    ref = PaperReference()
    fns = transform_functions("slung")
    varpi_diff = 0.0
    for tt in TIMES:
        jet = ref.jet_vector("slung", tt)
        ys = {
            pair: np.asarray(flatness_function("slung", *pair)(jet, params.vector())[0]).reshape(-1)
            for pair in PAIRS
        }
        for pair, y in ys.items():
            x = np.asarray(fns["h"](y, params.vector())).reshape(-1)
            assert np.allclose(x[0:3] - k * x[3:12].reshape(3, 3)[:, 2], jet[0:3], atol=1e-14)
            rtn = y[6:9] @ y[12:15]
            assert (rtn > 0.99) if pair[0] == pair[1] else (rtn < -0.99)
            assert np.allclose(y[9:12], ys[(1, 1)][9:12], atol=1e-15)
        assert np.allclose(ys[(1, 1)][15:18], ys[(1, -1)][15:18], atol=1e-15)
        varpi_diff = max(varpi_diff, np.abs(ys[(1, 1)][15:18] - ys[(-1, 1)][15:18]).max())
    assert varpi_diff > 1e-3


def test_paper_reference_is_the_printed_formula():
    """Default PaperReference = p*, r* of Sec. 7 as printed (8 s, 4 s periods,
    r* = (2/sqrt 7)(-sin, cos, cos(pi/6)), a 49.1066 deg tilt)."""
    ref = PaperReference()
    assert abs(PAPER_TILT_DEG - 49.1066) < 1e-4
    for tt in np.linspace(0, 10, 23):
        p, r = ref.jets(tt, 0)
        w = 2 * np.pi / 8
        assert np.allclose(
            p[0],
            [2 * np.cos(w * tt), 2 * np.sin(w * tt), 0.2 + 0.2 * np.cos(2 * np.pi * tt / 4)],
            atol=1e-15,
        )
        printed = 2 / np.sqrt(7) * np.array([-np.sin(w * tt), np.cos(w * tt), np.cos(np.pi / 6)])
        assert np.allclose(r[0], printed, atol=1e-15)
