"""Waypoint references: minimum-snap splines through given points.

A scenario's ``reference: {type: waypoints, points: [{t, p, r?}, ...], ends}`` (and
``waypoint_reference`` from Python) becomes a ``WaypointReference``, a
``TrajectoryReference`` whose flat outputs are ``MinimumSnapSpline`` curves:

- p*(t) (problem 1: the rod's centre of mass p*, as in the paper's family; the
  controller tracks p_cm* = p* + l M/(m + M) r* (31); problem 2: the tracked point
  p - jxy/(l m) r e3) through every given p at its time;
- problem 1: an axis curve d(t) through every given r (normalised first), used as
  r* = d/|d| with its exact jet (``TrajectoryReference``).

The curves are smooth to the order the control laws need, K = ``jet_order`` of the
problem: (32a) asks p_cm* and r* in C^4 (problem 1; p_cm* is as smooth as p* and r*),
(62a) asks p* in C^6 (problem 2).

What is minimised, exactly. A ``MinimumSnapSpline`` of order K has one polynomial of
degree 2K+1 per interval between consecutive points (degree 9 for K = 4, 13 for
K = 6), is C^K at every interior point, passes through the given values, and among
all such piecewise polynomials it minimises the integrated squared snap
sum_j int |x''''(t)|^2 dt over [t_0, t_N] (each coordinate on its own). For the axis,
this is the snap of d(t), the curve before normalisation; the snap of r* = d/|d|
is not what is minimised. ``ends: rest`` adds x^(k)(t_0) = x^(k)(t_N) = 0 for
k = 1..K, so the curve joins the holds before t_0 and after t_N (constant at the
first and last value) with every derivative up to K continuous; ``ends: free``
leaves the end derivatives to the minimisation (natural end conditions) and the
curve exists on [t_0, t_N] only: a run must then lie within the points' times.

How: the unknowns are each point's derivatives 0..K (the Hermite data of its two
intervals, which makes C^K continuity exact and leaves only equality constraints
that fix some unknowns); the snap is a quadratic form in them, built exactly in
rational arithmetic on the unit interval and scaled by the interval lengths, and
the constrained minimum solves one symmetric positive definite linear system (the
KKT system with the fixed unknowns eliminated; the unconstrained formulation of
minimum-snap polynomial trajectories of Richter, Bry and Roy). Nothing here
imports Drake; ``MinimumSnapSpline.to_piecewise_polynomial`` gives the same curve
as a Drake ``PiecewisePolynomial``.

Evaluation: each interval's polynomial in powers of the distance to its nearer end,
so that the jets at the points are their Hermite data to round-off (interpolation
to 1 ulp). The two expansions meet at each interval's middle, where they agree to
round-off: measured 1.4e-12 relative on problem 1's jets, 1.5e-10 on problem 2's
(degree 13); Drake's monomials in t - t_j lose up to 3e-9 at the points there.
"""

from __future__ import annotations

import bisect
import functools
import math
import warnings
from collections.abc import Mapping, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import scipy.linalg

from rodlift_drake.errors import ScenarioError
from rodlift_drake.model.problems import problem_of
from rodlift_drake.reference import TrajectoryReference

ENDS = ("rest", "free")
#: The axis curve d(t) must stay this far from zero (r* = d/|d| is undefined at 0;
#: two points whose axes are nearly opposite make d pass close to it).
MIN_AXIS_NORM = 0.01
#: Samples per interval of the check of |d(t)|.
AXIS_CHECK_SAMPLES = 64
#: The derivative whose integrated square is minimised (snap).
SNAP = 4


def _falling(m: int, k: int) -> int:
    """m (m-1) ... (m-k+1): the k-th derivative's factor of tau^m."""
    out = 1
    for j in range(k):
        out *= m - j
    return out


def _inverse(matrix: list[list[Fraction]]) -> list[list[Fraction]]:
    """The exact inverse of a small non-singular rational matrix (Gauss-Jordan)."""
    n = len(matrix)
    a = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(matrix)]
    for col in range(n):
        pivot = next(r for r in range(col, n) if a[r][col] != 0)
        a[col], a[pivot] = a[pivot], a[col]
        inv = 1 / a[col][col]
        a[col] = [v * inv for v in a[col]]
        for r in range(n):
            if r != col and a[r][col] != 0:
                f = a[r][col]
                a[r] = [v - f * w for v, w in zip(a[r], a[col], strict=True)]
    return [row[n:] for row in a]


def _hermite_rows(order: int, start: int) -> list[list[Fraction]]:
    """Derivatives 0..order of s^0..s^D at s = start and at s = start + 1."""
    n = 2 * order + 2
    return [
        [Fraction(_falling(m, k)) * Fraction(at) ** (m - k) if m >= k else Fraction(0)
         for m in range(n)]
        for at in (start, start + 1)
        for k in range(order + 1)
    ]  # fmt: skip


@functools.cache
def hermite_basis(order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For degree D = 2 order + 1 on the unit interval: ``B`` maps the Hermite data
    (derivatives 0..order at 0, then at 1) to the monomial coefficients of tau^0..tau^D,
    ``B1`` to those of s^0..s^D, s = tau - 1 (the expansion about the interval's end, which
    evaluates its second half with less cancellation), and ``G = B^T Q B`` is the snap's
    Gram matrix in that data (Q_mn = int_0^1 of the fourth derivatives of tau^m and
    tau^n). All computed exactly, then rounded."""
    n = 2 * order + 2
    basis = _inverse(_hermite_rows(order, 0))
    basis_end = _inverse(_hermite_rows(order, -1))
    gram = [
        [
            Fraction(_falling(m, SNAP) * _falling(q, SNAP), m + q - 2 * SNAP + 1)
            if m >= SNAP and q >= SNAP
            else Fraction(0)
            for q in range(n)
        ]
        for m in range(n)
    ]
    bq = [[sum(basis[i][m] * gram[i][q] for i in range(n)) for q in range(n)] for m in range(n)]
    g = [[sum(bq[m][i] * basis[i][q] for i in range(n)) for q in range(n)] for m in range(n)]
    return tuple(np.array([[float(v) for v in row] for row in m]) for m in (basis, basis_end, g))


class MinimumSnapSpline:
    """The minimum-snap spline of order K through ``values`` at ``times`` (see the
    module doc for what it minimises); ``values[i]`` None leaves point i free (the
    curve only stays C^K there).

    ``jet(t, order)`` gives its derivatives 0..order at t, (order+1, dim); with
    ``ends="rest"`` it is defined for every t (constant outside the points' times),
    with ``"free"`` on [t_0, t_N] (``start_time``, ``end_time``; outside, the end's jet,
    as Drake's ``PiecewisePolynomial`` evaluates)."""

    def __init__(
        self,
        times: Sequence[float],
        values: Sequence[Sequence[float] | None],
        order: int,
        ends: str = "rest",
    ):
        self.times = np.asarray(times, dtype=float).reshape(-1)
        if self.times.size < 2 or not np.all(np.diff(self.times) > 0):
            raise ValueError("times must be at least two, strictly increasing")
        if len(values) != self.times.size:
            raise ValueError("one value (or None) per time")
        if ends not in ENDS:
            raise ValueError(f"ends must be one of {ENDS}, got {ends!r}")
        given = [i for i, v in enumerate(values) if v is not None]
        if not given:
            raise ValueError("no value is given")
        self.dim = len(values[given[0]])
        if ends == "free" and len(given) < 4:
            raise ValueError(
                "with free ends the values must be given at 4 points at least (every cubic "
                "through fewer has zero snap, so the snap does not determine the curve)"
            )
        self.order, self.degree, self.ends = int(order), 2 * int(order) + 1, ends
        with np.errstate(all="ignore"):  # judged by the results' finiteness
            self._solve(values)
        parts = (self._derivatives, self._table, self._cost)
        if not all(np.all(np.isfinite(part)) for part in parts):
            h = np.diff(self.times)
            big = max(float(np.abs(v).max()) for v in values if v is not None)
            raise ValueError(
                "the curve through these points is not finite in double precision "
                f"(intervals from {h.min():.3g} to {h.max():.3g} s, values up to {big:.3g})"
            )

    def _solve(self, values: Sequence[Sequence[float] | None]) -> None:
        k1, n_pts = self.order + 1, self.times.size
        basis, basis_end, gram = hermite_basis(self.order)
        h = np.diff(self.times)
        scale = np.float64(np.mean(h))  # unknowns z_ik = scale^k x^(k)(t_i): O(1) entries
        rho = h / scale
        powers = np.arange(k1)
        big = np.zeros((n_pts * k1, n_pts * k1))
        for j, r in enumerate(rho):
            s = np.tile(r**powers, 2)
            idx = slice(j * k1, (j + 2) * k1)
            big[idx, idx] += r ** (-2 * SNAP + 1) * (s[:, None] * gram * s[None, :])
        z = np.zeros((n_pts * k1, self.dim))
        fixed = np.zeros(n_pts * k1, dtype=bool)
        for i, v in enumerate(values):
            if v is not None:
                z[i * k1] = np.asarray(v, dtype=float)
                fixed[i * k1] = True
        if self.ends == "rest":
            for i in (0, n_pts - 1):
                fixed[i * k1 + 1 : (i + 1) * k1] = True  # derivatives 1..K zero
        free = ~fixed
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)  # judged below
            if free.any():
                lhs, rhs = big[np.ix_(free, free)], -big[np.ix_(free, fixed)] @ z[fixed]
                try:
                    z[free] = scipy.linalg.solve(lhs, rhs, assume_a="pos")
                except (ValueError, np.linalg.LinAlgError):
                    z[free] = np.nan
                scale_rhs = max(float(np.abs(rhs).max()), float(np.abs(lhs).max()), 1e-300)
                residual = float(np.abs(lhs @ z[free] - rhs).max()) / scale_rhs
            else:
                residual = 0.0
        if not (np.all(np.isfinite(z)) and residual < 1e-8):
            raise ValueError(
                "no accurate curve through these points: its linear system is singular or "
                f"too ill-conditioned (intervals from {h.min():.3g} to {h.max():.3g} s, "
                f"values up to {np.abs(z[fixed]).max():.3g})"
            )
        self._derivatives = np.stack(
            [z[i * k1 : (i + 1) * k1] / scale ** powers[:, None] for i in range(n_pts)]
        )  # (points, K+1, dim): x^(k)(t_i)
        self._cost = float(np.einsum("id,ij,jd->", z, big, z)) / scale ** (2 * SNAP - 1)
        # per interval: c = B [h^k x^(k)(t_j); h^k x^(k)(t_j+1)] (and B1 for s = tau - 1)
        data = np.stack(
            [
                np.concatenate([self._derivatives[j], self._derivatives[j + 1]])
                * np.tile(hj**powers, 2)[:, None]
                for j, hj in enumerate(h)
            ]
        )
        self.tau_coefficients = np.einsum("mi,jid->jmd", basis, data)  # (intervals, D+1, dim)
        end_coefficients = np.einsum("mi,jid->jmd", basis_end, data)
        n = self.degree + 1
        # derivative k of interval j: sum_m c[j, m] (m)_k / h^k tau^(m-k); [0] about the
        # interval's start (tau < 1/2), [1] about its end (s = tau - 1)
        fall = np.array([[_falling(m, k) for m in range(n)] for k in range(n)], dtype=float)
        self._table = np.stack(
            [
                c[:, None, :, :]
                * fall[None, :, :, None]
                / h[:, None, None, None] ** np.arange(n)[None, :, None, None]
                for c in (self.tau_coefficients, end_coefficients)
            ]
        )  # (2, intervals, k, m, dim)
        self._shift = np.array([[m - k if m >= k else 0 for m in range(n)] for k in range(n)])
        self._mask = fall > 0

    # --- evaluation -----------------------------------------------------------------

    def start_time(self) -> float:
        return -math.inf if self.ends == "rest" else float(self.times[0])

    def end_time(self) -> float:
        return math.inf if self.ends == "rest" else float(self.times[-1])

    def get_segment_times(self) -> list[float]:
        """The points' times: where the curve is only C^K (and, at rest, joins its holds)."""
        return [float(t) for t in self.times]

    @property
    def knot_derivatives(self) -> np.ndarray:
        """x^(k)(t_i) for k = 0..K at every point, (points, K+1, dim)."""
        return self._derivatives.copy()

    def snap_cost(self) -> float:
        """The minimised sum_j int |x''''|^2 dt (the quadratic form at the solution)."""
        return self._cost

    def jet(self, t: float, order: int) -> np.ndarray:
        """Derivatives 0..order of the curve at t, (order+1, dim)."""
        return self.jets(np.array([t], dtype=float), order)[0]

    def jets(self, times: np.ndarray, order: int) -> np.ndarray:
        """``jet`` at many times, (len(times), order+1, dim)."""
        times = np.asarray(times, dtype=float).reshape(-1)
        n = self.degree + 1
        out = np.zeros((times.size, order + 1, self.dim))
        t0, tn = self.times[0], self.times[-1]
        if self.ends == "rest":
            before, after = times < t0, times > tn
            out[before, 0] = self._derivatives[0, 0]
            out[after, 0] = self._derivatives[-1, 0]
            inside = ~(before | after)
        else:
            inside = np.ones(times.size, dtype=bool)
        t_in = np.clip(times[inside], t0, tn)
        seg = np.clip(np.searchsorted(self.times, t_in, side="right") - 1, 0, len(self.times) - 2)
        tau = (t_in - self.times[seg]) / (self.times[seg + 1] - self.times[seg])
        late = (tau >= 0.5).astype(int)
        tau = tau - late
        kk = min(order, n - 1) + 1
        pw = np.where(self._mask[None, :kk], tau[:, None, None] ** self._shift[None, :kk], 0.0)
        out[inside, :kk] = np.einsum("skm,skmd->skd", pw, self._table[late, seg, :kk])
        return out

    def to_piecewise_polynomial(self):
        """The curve on [t_0, t_N] as a Drake ``PiecewisePolynomial`` (dim x 1), each
        interval's polynomial in t - t_j with the coefficients c_m / h_j^m."""
        from pydrake.polynomial import Polynomial
        from pydrake.trajectories import PiecewisePolynomial

        h = np.diff(self.times)
        scaled = self.tau_coefficients / h[:, None, None] ** np.arange(self.degree + 1)[:, None]
        polys = [
            np.array([[Polynomial(np.ascontiguousarray(c[:, d]))] for d in range(self.dim)])
            for c in scaled
        ]
        return PiecewisePolynomial(polys, [float(t) for t in self.times])


# --- the reference ----------------------------------------------------------------


class WaypointReference(TrajectoryReference):
    """p*(t) and (problem 1) r*(t) = d/|d| from ``MinimumSnapSpline`` curves through
    waypoints (the module doc); built by ``waypoint_reference``."""

    def __init__(self, position: MinimumSnapSpline, axis: MinimumSnapSpline | None, info: dict):
        super().__init__(position, axis)
        self._info = info

    def time_scale(self) -> float:
        """The shortest interval between two points."""
        return float(np.min(np.diff(self.position.times)))

    def describe(self) -> dict[str, Any]:
        return dict(self._info)


def _vector(where: str, value: Any, size: int = 3) -> np.ndarray:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ScenarioError(f"{where}: expected a list of {size} numbers, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ScenarioError(f"{where}: expected {size} numbers, got {value!r}") from None
    if arr.size != size:
        raise ScenarioError(f"{where}: expected {size} numbers, got {arr.size} ({value!r})")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(f"{where}: must be finite numbers, got {value!r}")
    return arr


def waypoint_reference(
    problem: str,
    points: Sequence[Mapping[str, Any]],
    ends: str = "rest",
    where: str = "reference",
) -> WaypointReference:
    """The reference through ``points`` (each ``{"t": s, "p": [x, y, z], "r": [..]}``,
    ``r`` problem 1 only and optional at a point) for ``problem``, with ``ends``
    ``"rest"`` or ``"free"`` (module doc). ``ScenarioError`` names the key at fault,
    under ``where`` (``reference.points.2.t``)."""
    prob = problem_of(problem)
    at = f"{where}.points"
    if isinstance(points, (str, bytes, Mapping)) or not isinstance(points, Sequence):
        raise ScenarioError(f"{at}: expected a list of points {{t, p, r}}, got {points!r}")
    if len(points) < 2:
        raise ScenarioError(f"{at}: at least 2 points are needed, got {len(points)}")
    if ends not in ENDS:
        raise ScenarioError(f"{where}.ends: must be one of {list(ENDS)}, got {ends!r}")
    times, ps, rs = [], [], []
    for i, point in enumerate(points):
        here = f"{at}.{i}"
        if not isinstance(point, Mapping):
            raise ScenarioError(f"{here}: expected a mapping {{t, p, r}}, got {point!r}")
        unknown = sorted(set(point) - {"t", "p", "r"})
        if unknown:
            raise ScenarioError(f"{here}: unknown key(s) {unknown}; allowed: ['p', 'r', 't']")
        for key in ("t", "p"):
            if point.get(key) is None:
                raise ScenarioError(f"{here}.{key}: missing (required)")
        t = point["t"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise ScenarioError(f"{here}.t: must be a finite number, got {t!r}")
        if times and not t > times[-1]:
            raise ScenarioError(
                f"{here}.t: the times must be strictly increasing, got {t!r} after "
                f"{times[-1]!r} ({at}.{i - 1}.t)"
            )
        times.append(float(t))
        ps.append(_vector(f"{here}.p", point["p"]))
        r = point.get("r")
        if r is not None:
            if not prob.has_axis_reference:
                raise ScenarioError(
                    f"{here}.r: problem {prob.name!r} has no axis reference (the rod's axis "
                    "follows from the tracked point by flatness); remove r"
                )
            r = _vector(f"{here}.r", r)
            norm = float(np.linalg.norm(r))
            if not norm > 1e-9:
                raise ScenarioError(f"{here}.r: must be a non-zero vector, got {point['r']!r}")
            r = r / norm
        rs.append(r)
    order = prob.jet_order
    try:
        position = MinimumSnapSpline(times, ps, order, ends)
    except ValueError as exc:
        raise ScenarioError(f"{at}: {exc}") from exc
    axis = None
    if prob.has_axis_reference:
        count = sum(r is not None for r in rs)
        need = 1 if ends == "rest" else 4
        if count < need:
            raise ScenarioError(
                f"{at}: problem {prob.name!r} needs the rod axis r at {need} point(s) at "
                f"least{' with ends: free' if ends == 'free' else ''}, got {count}"
            )
        try:
            axis = MinimumSnapSpline(times, rs, order, ends)
        except ValueError as exc:
            raise ScenarioError(f"{at} (the axes r): {exc}") from exc
        check_axis_norm(axis, axis.times, at)
    info = {"type": "waypoints", "points": len(times), "ends": ends, "order": order}
    return WaypointReference(position, axis, info)


def check_axis_norm(axis: Any, times: np.ndarray, at: str, what: str = "points") -> None:
    """Refuse an axis curve d(t) (a curve with ``jets``) that comes within
    ``MIN_AXIS_NORM`` of zero between or at ``times`` (its ``what``: points, knots)."""
    times = np.asarray(times, dtype=float)
    pairs = zip(times[:-1], times[1:], strict=True)
    grid = np.concatenate(
        [np.linspace(a, b, AXIS_CHECK_SAMPLES, endpoint=False) for a, b in pairs] + [times[-1:]]
    )
    norms = np.linalg.norm(axis.jets(grid, 0)[:, 0], axis=1)
    i = int(np.argmin(norms))
    if norms[i] < MIN_AXIS_NORM:
        j = min(bisect.bisect_right(list(times), grid[i]) - 1, len(times) - 2)
        raise ScenarioError(
            f"{at}: the axis curve through r passes within {norms[i]:.3g} of zero at "
            f"t = {grid[i]:.6g} s (between {what} {j} and {j + 1}: their axes are nearly "
            f"opposite); add an r in between"
        )


__all__ = [
    "ENDS",
    "MIN_AXIS_NORM",
    "MinimumSnapSpline",
    "check_axis_norm",
    "WaypointReference",
    "hermite_basis",
    "waypoint_reference",
]
