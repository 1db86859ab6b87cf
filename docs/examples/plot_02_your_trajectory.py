"""
Your own reference trajectory
=============================

Any Drake trajectory can be the reference, through
:class:`rodlift_drake.reference.TrajectoryReference`. Problem 1 needs the
position and the axis four times continuously differentiable, (32a); problem 2
needs the position six times, (62a). A reference that is not smooth enough, or
infeasible ((32b), (62b), (62c)), is refused before the run, with the first time
at which it fails.

Here the rod moves from one hover point to another in 4 s, and tilts its axis by
20 degrees meanwhile, with the degree-9 "smoothstep"

.. math::

   \\sigma(s) = 126 s^5 - 420 s^6 + 540 s^7 - 315 s^8 + 70 s^9, \\qquad s \\in [0, 1],

whose derivatives of orders 1 to 4 vanish at both ends, so the three pieces
(rest, move, rest) join with four continuous derivatives.
"""

# %%
# Build the trajectories
# ----------------------
# A :class:`~pydrake.trajectories.PiecewisePolynomial` from one 3 x 1 matrix of
# polynomials per segment; each segment's polynomials are in the time since the
# segment's start.
import matplotlib.pyplot as plt
import numpy as np
from pydrake.polynomial import Polynomial
from pydrake.trajectories import PiecewisePolynomial

import rodlift_drake
from rodlift_drake.errors import TrajectoryError
from rodlift_drake.reference import TrajectoryReference

T_MOVE = 4.0
BREAKS = [0.0, 2.0, 2.0 + T_MOVE, 14.0]
SMOOTHSTEP = np.array([0, 0, 0, 0, 0, 126, -420, 540, -315, 70], dtype=float)


def rest_move_rest(a, b, coefficients=SMOOTHSTEP):
    """a until t = 2 s, then a + (b - a) sigma((t - 2)/T_MOVE), then b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = coefficients / T_MOVE ** np.arange(len(coefficients))  # sigma in seconds
    rest_a = np.array([[Polynomial(np.array([ai]))] for ai in a])
    move = np.array(
        [
            [Polynomial(np.r_[ai, np.zeros(len(c) - 1)] + (bi - ai) * c)]
            for ai, bi in zip(a, b, strict=True)
        ]
    )
    rest_b = np.array([[Polynomial(np.array([bi]))] for bi in b])
    return PiecewisePolynomial([rest_a, move, rest_b], BREAKS)


position = rest_move_rest([0.0, 0.0, 1.0], [1.5, 0.5, 1.5])
# the axis need not be unit: TrajectoryReference uses d/|d| with its exact derivatives
tilt = np.radians(20.0)
axis = rest_move_rest([0.0, 0.0, 1.0], [np.tan(tilt), 0.0, 1.0])
print("degree of the moving segment:", position.getSegmentPolynomialDegree(1))

# %%
# Run it
# ------
# ``initial_state: equilibrium`` starts the plant on the stable equilibrium of the
# reference at t = 0 (here: at rest under the first hover point).
result = rodlift_drake.simulate(
    {
        "problem": "manipulator",
        "duration": 12.0,
        "reference": TrajectoryReference(position, axis),
        "initial_state": {"type": "equilibrium"},
    }
)
print(f"largest centre-of-mass error: {result.logs['position_error_norm'].max():.2e} m")
print(f"largest rod axis error:       {result.logs['rod_attitude_error_deg'].max():.2e} deg")

t = result.times
fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), layout="constrained")
axes[0].plot(t, result.logs["x"][0:3].T)
axes[0].set(xlabel="t [s]", ylabel="rod centre of mass p [m]")
axes[0].legend(["x", "y", "z"])
axes[1].plot(t, np.degrees(np.arccos(np.clip(result.logs["x"][11], -1, 1))))
axes[1].set(xlabel="t [s]", ylabel="rod tilt from vertical [deg]")
for ax in axes:
    ax.grid(alpha=0.3)

# %%
# A reference that is not smooth enough
# -------------------------------------
# The degree-7 smoothstep only has three vanishing derivatives at its ends: its
# fourth derivative jumps at t = 2 s, which problem 1 refuses.
SMOOTHSTEP7 = np.array([0, 0, 0, 0, 35, -84, 70, -20], dtype=float)
rough = rest_move_rest([0.0, 0.0, 1.0], [1.5, 0.5, 1.5], SMOOTHSTEP7)
try:
    rodlift_drake.simulate(
        {"problem": "manipulator", "duration": 12.0, "reference": TrajectoryReference(rough, axis)}
    )
except TrajectoryError as exc:
    print("refused:", exc)
plt.show()

# %%
# Where each kind of reference is accepted
# ----------------------------------------
# Today:
#
# - **Scenario files (YAML)**: ``reference.type`` is ``paper`` (the paper's family:
#   circle, vertical oscillation and tilted axis, every number a parameter) or
#   ``hover`` (a fixed point and axis); nothing else. A
#   :class:`~rodlift_drake.reference.TrajectoryReference` (Drake trajectories, or
#   any object with ``jet(t, order)``) is given from Python, as the ``reference`` of a
#   scenario mapping, as above.
# - **Engines**: the ``diagram`` engine (the default) takes every reference. The
#   ``fused`` engine takes the family (``paper``, ``hover``), whose jet it compiles
#   into the closed loop, and piecewise polynomial curves (waypoints, B-splines, a
#   Drake ``PiecewisePolynomial`` or ``BsplineTrajectory``), run piece by piece; it
#   refuses any other reference with a message that names ``engine: diagram``.
# - **Campaigns** (``rodlift sweep``): the base is a scenario file or a mapping of
#   YAML data, so ``paper`` and ``hover`` only; every case is stored under a digest
#   of its YAML data, which a Python object has not.
# - **FMUs**: the controller FMU's built-in reference is the family (its
#   ``reference.*`` parameters), and ``rodlift export-fmu`` refuses a scenario with
#   any other reference. Any trajectory can still drive an exported controller:
#   set ``use_external_reference = true`` and feed its ``jet.*`` inputs with
#   :math:`p^\star` and its derivatives up to order 4 (problem 1, with
#   :math:`r^\star` and its derivatives) or 6 (problem 2) from the importing tool
#   (:doc:`/reference/fmu`).
