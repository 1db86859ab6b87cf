"""Reference trajectories and their jets (paper Sec. 7 and (31)-(34), (62)-(64)).

The paper's family, every number a parameter:
  p*(t) = (c_x + R cos th, c_y + R sin th, z0 + A cos(w_z t)),  th = w t + phi,
  r*(t) = (-sin(a) sin th, sin(a) cos th, cos(a)),
with w = 2 pi / period, w_z = 2 pi / z_period (0 for an infinite period). The
printed r* = (2/sqrt 7)(-sin, cos, cos(pi/6)) is a = arccos(sqrt(3/7)) =
49.1066 deg (docs: theory/deviations, dev-tilt). A hover reference is the same
family with R = A = w = 0.
Jets (p*, p*', ..., p*^(K)) come from exact symbolic differentiation in t.

Curve references (waypoints, B-splines: piecewise polynomials in t, smooth to the
order (32a), (62a) ask) are, on one piece between breaks, one polynomial each:
``polynomial_jet_function`` gives the jet from the piece's Taylor coefficients at a
local time, the axis normalised by ``unit_jet`` (the fused engine's curve loop).
``piecewise_jet_function`` chooses the piece by the time (the controller FMU's built-in
curve reference), holding still before the first piece and after the last.
"""

from __future__ import annotations

import functools
import math

import casadi as ca

#: Layout of the reference parameter vector.
REFERENCE_FIELDS = (
    "center_x",
    "center_y",
    "height",
    "radius",
    "z_amplitude",
    "omega",
    "omega_z",
    "tilt",
    "phase",
)
REFERENCE_UNITS = ("m", "m", "m", "m", "m", "rad/s", "rad/s", "rad", "rad")
REFERENCE_SIZE = len(REFERENCE_FIELDS)


def family(t: ca.SX, rp: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(p*(t), r*(t)) of the paper's family for parameters ``rp``."""
    cx, cy, z0, radius, amp, om, om_z, tilt, phase = (rp[i] for i in range(REFERENCE_SIZE))
    th = om * t + phase
    p = ca.vertcat(cx + radius * ca.cos(th), cy + radius * ca.sin(th), z0 + amp * ca.cos(om_z * t))
    r = ca.vertcat(-ca.sin(tilt) * ca.sin(th), ca.sin(tilt) * ca.cos(th), ca.cos(tilt))
    return p, r


def time_jet(expr: ca.SX, t: ca.SX, order: int) -> ca.SX:
    """(e, e', ..., e^(order)) stacked, by exact differentiation in t."""
    parts = [expr]
    for _ in range(order):
        parts.append(ca.jacobian(parts[-1], t))
    return ca.vertcat(*parts)


@functools.cache
def family_jet_function(order: int) -> ca.Function:
    """(t, rp) -> (p* jet, r* jet), each 3 (order + 1) numbers."""
    t = ca.SX.sym("t")
    rp = ca.SX.sym("reference", REFERENCE_SIZE)
    p, r = family(t, rp)
    return ca.Function(
        f"reference_jet_{order}",
        [t, rp],
        [time_jet(p, t, order), time_jet(r, t, order)],
        ["t", "reference"],
        ["p_jet", "r_jet"],
    )


def unit_jet(d_jet: ca.SX, order: int) -> ca.SX:
    """Jet of d/|d| from the jet of d (exact: d/|d| of the Taylor polynomial of d,
    differentiated at 0), for user-given axis trajectories that are not unit."""
    s = ca.SX.sym("s")
    poly = sum(
        (d_jet[3 * k : 3 * k + 3] * s**k / math.factorial(k) for k in range(order + 1)),
        ca.SX.zeros(3),
    )
    jet = time_jet(poly / ca.norm_2(poly), s, order)
    return ca.substitute(jet, s, ca.SX(0))


def polynomial_curve(tau: ca.SX, coefficients: ca.SX, degree: int) -> ca.SX:
    """The 3-vector sum_m c_m tau^m of ``coefficients`` laid out per component
    (c_0 .. c_degree of x, then of y, then of z), by Horner's scheme."""
    n = degree + 1
    rows = []
    for i in range(3):
        value = coefficients[i * n + degree]
        for m in range(degree - 1, -1, -1):
            value = value * tau + coefficients[i * n + m]
        rows.append(value)
    return ca.vertcat(*rows)


@functools.cache
def polynomial_jet_function(order: int, degree: int, axis: bool) -> ca.Function:
    """(tau, coefficients) -> the jet of one polynomial piece of a curve reference at
    the local time tau, in the layout of ``reference_jet_function`` (p*, p*', ...,
    p*^(order), then, with ``axis``, the same of r*).

    ``coefficients`` holds the monomial (Taylor) coefficients of the piece about its
    origin (tau = 0): 3 (degree + 1) of p*(t) per component, then, with ``axis``, 3
    (degree + 1) of the axis curve d(t) before normalisation. The jets are exact: the
    polynomial's derivatives in tau, and r* = d/|d| through ``unit_jet`` (as
    ``rodlift_drake.reference.TrajectoryReference`` normalises d)."""
    n = 3 * (degree + 1)
    tau = ca.SX.sym("tau")
    c = ca.SX.sym("coefficients", n * (2 if axis else 1))
    parts = [time_jet(polynomial_curve(tau, c[:n], degree), tau, order)]
    if axis:
        d_jet = time_jet(polynomial_curve(tau, c[n:], degree), tau, order)
        parts.append(unit_jet(d_jet, order))
    return ca.Function(
        f"polynomial_jet_{order}_{degree}{'_axis' if axis else ''}",
        [tau, c],
        [ca.vertcat(*parts)],
        ["tau", "coefficients"],
        ["jet"],
    )


#: Per piece of ``piecewise_jet_function``'s parameters: its start and its middle
#: (the origin of its Taylor coefficients), then the coefficients.
PIECE_HEAD = ("start", "middle")


@functools.cache
def piecewise_jet_function(order: int, degree: int, axis: bool, pieces: int) -> ca.Function:
    """(t, rp) -> the jet of a curve reference made of ``pieces`` polynomial pieces, in
    the layout of ``polynomial_jet_function``.

    ``rp`` holds, for each piece i in time order, (start_i, middle_i, coefficients_i)
    (the coefficients those of ``polynomial_jet_function`` about middle_i), then the
    end of the last piece. Piece i is the curve on [start_i, start_(i+1)), the last on
    [start_(N-1), end]; before start_0 and after the end the curve holds still: its
    value at that end (the first piece's at start_0, the last piece's at the end), every
    derivative 0 (a waypoint curve at rest is exactly that). The piece is chosen by
    ``if_else`` on t, so the function and its derivatives in ``rp`` are exact on each
    piece."""
    poly = polynomial_jet_function(order, degree, axis)
    stride = len(PIECE_HEAD) + poly.size1_in(1)
    t = ca.SX.sym("t")
    rp = ca.SX.sym("reference", pieces * stride + 1)
    first, end = rp[0], rp[pieces * stride]
    clamped = ca.fmin(ca.fmax(t, first), end)
    jet = None
    for i in range(pieces):
        start, middle = rp[i * stride], rp[i * stride + 1]
        piece = poly(clamped - middle, rp[i * stride + 2 : (i + 1) * stride])
        jet = piece if jet is None else ca.if_else(clamped >= start, piece, jet)
    # the holds: the values at the clamped time, the derivatives (k >= 1) zero
    block = 3 * (order + 1)
    moving = ca.DM([1.0 if k % block >= 3 else 0.0 for k in range(jet.numel())])
    outside = ca.logic_or(t < first, t > end)
    jet = ca.if_else(outside, jet * (1.0 - moving), jet)
    return ca.Function(
        f"piecewise_jet_{order}_{degree}{'_axis' if axis else ''}_{pieces}",
        [t, rp],
        [jet],
        ["t", "reference"],
        ["jet"],
    )
