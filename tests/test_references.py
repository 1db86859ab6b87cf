"""References (``rodlift_drake.reference``): jets of the paper's and of user
trajectories, and the checks (32a)/(32b), (62a)-(62c) that reject a reference before
a run, naming the first violating time."""

from __future__ import annotations

import re

import numpy as np
import pytest
from pydrake.math import BsplineBasis, KnotVectorType
from pydrake.trajectories import BsplineTrajectory, PiecewisePolynomial

from helpers import worst_of
from rodlift_drake.params import paper
from rodlift_drake.reference import (
    HoverReference,
    PaperReference,
    TrajectoryReference,
    check_reference,
)


def test_paper_jets_match_finite_differences():
    """Independent route: central finite differences of each derivative order."""
    ref = PaperReference()
    h = 1e-4
    worst = 0.0
    for t in (0.0, 1.3, 5.7):
        p, r = ref.jets(t, 6)
        pp, rp = ref.jets(t + h, 6)
        pm, rm = ref.jets(t - h, 6)
        for k in range(6):
            for plus, minus, exact in ((pp, pm, p), (rp, rm, r)):
                fd = (plus[k] - minus[k]) / (2 * h)
                worst = worst_of(
                    worst, np.abs(fd - exact[k + 1]).max() / max(1.0, np.abs(exact[k + 1]).max())
                )
    print(f"\n[paper jets] max rel |central FD - next derivative| = {worst:.3g}")
    assert worst < 1e-8  # measured 4.1e-9 (h = 1e-4)


def test_hover_reference_is_constant_with_the_given_axis():
    """Independent route: the given point and normalised axis, derivatives zero."""
    axis = np.array([0.3, -0.4, 0.8])
    ref = HoverReference(position=[1, 2, 3], axis=axis)
    p, r = ref.jets(4.2, 4)
    np.testing.assert_array_equal(p[0], [1, 2, 3])
    np.testing.assert_array_equal(p[1:], 0.0)
    # two normalisations a/|a| (here and in the reference), ~1.5 eps each of entries
    # <= 0.85: 3 eps 0.85 = 5.7e-16
    np.testing.assert_allclose(r[0], axis / np.linalg.norm(axis), rtol=0, atol=6e-16)
    np.testing.assert_array_equal(r[1:], 0.0)


def _smooth_position():
    """A degree-7 B-spline (C^6 across its simple knots) through a few points."""
    order = 8
    basis = BsplineBasis(order, 12, KnotVectorType.kClampedUniform, 0.0, 12.0)
    rng = np.random.default_rng(0)
    control = [
        np.array([[np.cos(i / 2)], [np.sin(i / 2)], [0.1 * rng.normal()]]) for i in range(12)
    ]
    return BsplineTrajectory(basis, control)


def test_trajectory_reference_normalises_the_axis_exactly():
    """Independent route: |r| = 1, and central finite differences of the normalised
    axis against its derivatives (which the reference differentiates exactly)."""
    times = [0.0, 10.0]
    axis_traj = PiecewisePolynomial.FirstOrderHold(
        times, np.array([[0.2, 1.0], [0.0, 0.3], [2.0, 2.0]])
    )
    ref = TrajectoryReference(_smooth_position(), axis_traj)
    h = 1e-5
    worst_norm = worst_fd = 0.0
    for t in (1.0, 4.5, 8.0):
        _, r = ref.jets(t, 4)
        worst_norm = worst_of(worst_norm, abs(np.linalg.norm(r[0]) - 1))
        _, rp = ref.jets(t + h, 4)
        _, rm = ref.jets(t - h, 4)
        for k in range(3):
            worst_fd = worst_of(worst_fd, np.abs((rp[k] - rm[k]) / (2 * h) - r[k + 1]).max())
    print(f"\n[trajectory axis] | |r| - 1 | {worst_norm:.3g}, |FD - derivative| {worst_fd:.3g}")
    # | |r| - 1 |: a normalisation (~1.5 eps) and the norm's 3-term sum and square root
    # (~1.5 eps): 3 eps = 6.7e-16; measured 1.1e-16, 1.3e-11
    assert worst_norm < 7e-16 and worst_fd < 5e-11


def test_a_cubic_spline_is_rejected_at_its_first_jump():
    """Independent route: the spline's construction (not-a-knot ends) tells by hand
    where the third derivative first jumps."""
    times = np.array([0.0, 2.0, 4.5, 7.0, 10.0])
    pts = np.array([[0, 1, 0, -1, 0], [0, 0, 1, 0, -1], [0, 0.2, 0, 0.2, 0]], dtype=float)
    cubic = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(times, pts)
    ref = TrajectoryReference(cubic, PiecewisePolynomial(np.array([[0.0], [0.0], [1.0]])))
    # not-a-knot end conditions keep the third derivative continuous at the first and
    # last interior breaks (2 s, 7 s): the first jump is at 4.5 s
    with pytest.raises(ValueError, match=r"not smooth enough.*jump at t = 4.5 s"):
        check_reference("manipulator", ref, paper("manipulator").vector(), 8.0)


def test_a_smooth_bspline_is_accepted_by_both_problems():
    """Independent route: a degree-7 B-spline is C^6 by construction, as (32a) and
    (62a) require; the check must not reject it."""
    ref = TrajectoryReference(
        _smooth_position(), PiecewisePolynomial(np.array([[0.0], [0.0], [1.0]]))
    )
    check_reference("manipulator", ref, paper("manipulator").vector(), 11.0)
    check_reference("slung", TrajectoryReference(_smooth_position()), paper("slung").vector(), 11.0)


def test_reference_must_cover_the_run():
    """Independent route: the spline ends at 12 s, the run asks for 20 s."""
    ref = TrajectoryReference(_smooth_position())
    with pytest.raises(ValueError, match=r"does not cover the run"):
        check_reference("slung", ref, paper("slung").vector(), 20.0)


def _reported_time(message: str) -> float:
    return float(re.search(r"at t = ([0-9.e+-]+) s", message).group(1))


def test_free_fall_reference_violates_32b_at_the_first_time():
    """A vertical oscillation a_z = g - A w^2 cos(w t) with A w^2 = 1.2 g: |a| first falls
    below 0.1 g at w t = arccos(1.1 g / (A w^2)), which the message must name.

    Independent route: that first time solved by hand; the checker samples the run on a
    1 ms grid, so the reported time may lag it by up to one grid step."""
    w = np.sqrt(9.81 * 1.2)
    ref = PaperReference(radius=0.0, z_amplitude=1.0, z_period=2 * np.pi / w, tilt_deg=0.0)
    first = np.arccos(1.1 / 1.2) / w
    for problem, eq in (("manipulator", "32b"), ("slung", "62b")):
        with pytest.raises(ValueError, match=rf"infeasible reference: \({eq}\)") as err:
            check_reference(problem, ref, paper(problem).vector(), 5.0)
        lag = _reported_time(str(err.value)) - first
        print(f"\n[first violation] {problem}: reported - exact = {lag:.3g} s")
        assert 0.0 <= lag <= 1e-3  # the checker's grid step; measured 1.7e-4


class VerticalCircle:
    """p*(t) = (0, R sin wt, R cos wt), any jet: an object with ``jet(t, order)``."""

    def __init__(self, radius: float, rate: float):
        self.radius, self.rate = radius, rate

    def jet(self, t: float, order: int) -> np.ndarray:
        R, w = self.radius, self.rate
        return np.array(
            [
                [
                    0.0,
                    R * w**k * np.sin(w * t + k * np.pi / 2),
                    R * w**k * np.cos(w * t + k * np.pi / 2),
                ]
                for k in range(order + 1)
            ]
        )


def test_62c_violation_is_reported():
    """|U_3d^cl(y*_+, v*_+)| = gamma l M |K a + rho''| nearly vanishes on a fast vertical
    circle of radius ~0.82/K, K = (m+M)/(gamma l M), while (62b) holds (|a| ~ 130).

    Independent route: the circle's radius chosen by hand from the closed form of
    |U_3d^cl| (a circle of radius 0.5/K keeps it well away from zero)."""
    p = paper("slung")
    K = (p.m + p.M) / (p.gamma * p.l * p.M)
    bad = TrajectoryReference(VerticalCircle(0.82 / K, 15.0))
    with pytest.raises(ValueError, match=r"infeasible reference: \(62c\)"):
        check_reference("slung", bad, p.vector(), 1.0)
    check_reference("slung", TrajectoryReference(VerticalCircle(0.5 / K, 15.0)), p.vector(), 1.0)


class _SixthPowerAt:
    """x(t) = c (t - tb)_+^6 + sin(w t) on every axis, with its derivatives by hand:
    C^5 at tb, its sixth derivative jumps by 720 c there."""

    def __init__(self, tb: float, c: float, w: float):
        self.tb, self.c, self.w = tb, c, w

    def jet(self, t: float, order: int) -> np.ndarray:
        s = max(t - self.tb, 0.0)
        out = []
        for k in range(order + 1):
            power = self.c * np.prod(range(7 - k, 7)) * s ** (6 - k) if k <= 6 else 0.0
            if k == 6 and t < self.tb:
                power = 0.0
            out.append(power + self.w**k * np.sin(self.w * t + k * np.pi / 2))
        return np.tile(np.array(out)[:, None], (1, 3))

    def get_segment_times(self) -> list[float]:
        return [0.0, self.tb, 20.0]

    def start_time(self) -> float:
        return 0.0

    def end_time(self) -> float:
        return 20.0


def test_a_sixth_derivative_jump_is_rejected_by_problem_2_only():
    """Independent route: derivatives by hand. (t - tb)_+^6 is C^5 and not C^6 at tb,
    so problem 2 (C^6 needed) rejects it at tb; problem 1 (C^4) accepts it, and so
    does problem 2 without the power (c = 0)."""
    axis = PiecewisePolynomial(np.array([[0.0], [0.0], [1.0]]))
    with pytest.raises(ValueError, match=r"not smooth enough.*jump at t = 4.5 s"):
        check_reference(
            "slung",
            TrajectoryReference(_SixthPowerAt(4.5, 1e-3, 1.5)),
            paper("slung").vector(),
            8.0,
        )
    check_reference(
        "manipulator",
        TrajectoryReference(_SixthPowerAt(4.5, 1e-3, 1.5), axis),
        paper("manipulator").vector(),
        8.0,
    )
    check_reference(
        "slung", TrajectoryReference(_SixthPowerAt(4.5, 0.0, 1.5)), paper("slung").vector(), 8.0
    )
