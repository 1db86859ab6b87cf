"""Periodic references: period detection, the closed-loop orbits and their Floquet
multipliers, cross-checked three ways (the paper's transformed loop Y(y, v_cl), the
Drake Diagram's variational equation in z with AutoDiffXd, and +-eps perturbations
of the nonlinear Diagram), the multiple-shooting orbit under mismatch."""

from __future__ import annotations

import numpy as np
import pytest

from rodlift_drake.analysis.floquet import (
    drake_monodromy,
    is_constant,
    periodic_orbit,
    perturbation_multiplier,
    reference_period,
)
from rodlift_drake.analysis.linearization import AutoDiffLoop, closed_loop_diagram
from rodlift_drake.analysis.loops import ClosedLoopData
from rodlift_drake.analysis.quotient import NEUTRAL_LABELS
from rodlift_drake.analysis.report import match
from rodlift_drake.reference import HoverReference, PaperReference
from rodlift_drake.scenario import load_scenario

MISMATCH = {"m": 0.27, "jxy": 0.0056, "jzz": 0.0008}


def setup(problem: str, **extra):
    sc = load_scenario({"problem": problem, "duration": 8.0, **extra})
    cfg = sc.closed_loop_config()
    return ClosedLoopData.of(cfg), AutoDiffLoop(closed_loop_diagram(cfg))


def test_reference_period():
    assert reference_period(PaperReference(), "manipulator") == pytest.approx(8.0)
    assert reference_period(PaperReference(), "slung") == pytest.approx(8.0)
    assert reference_period(PaperReference(period=6.0, z_period=4.0), "slung") == pytest.approx(
        12.0
    )
    assert reference_period(PaperReference(period=float("inf")), "slung") == pytest.approx(4.0)
    hover = HoverReference(position=[1, 2, 3], axis=[0, 0.6, 0.8])
    assert is_constant(hover, "manipulator") and reference_period(hover, "manipulator") is None
    assert not is_constant(PaperReference(), "manipulator")
    # an irrational ratio has no common period
    assert reference_period(PaperReference(period=8.0, z_period=8.0 / np.sqrt(2)), "slung") is None


@pytest.fixture(scope="module")
def manipulator_nominal():
    data, loop = setup("manipulator")
    return data, loop, periodic_orbit(data, "++", 8.0)


def test_plus_plus_orbit_is_exponentially_stable(manipulator_nominal):
    data, _, orbit = manipulator_nominal
    assert orbit.newton_iterations == 0 and orbit.shift == 0.0  # the flatness orbit y*(t)
    assert orbit.closure_residual < 1e-9
    assert orbit.multipliers.size == 14
    assert np.abs(orbit.multipliers).max() < 1e-2  # strictly inside the unit circle


def test_transformed_loop_gives_the_same_multipliers(manipulator_nominal):
    """The paper's y' = Y(y, v_cl(t, y)) (no plant model) against the plant pushed
    through f: the same reduced monodromy (same tangent bases)."""
    data, _, orbit = manipulator_nominal
    paper = periodic_orbit(data, "++", 8.0, rhs=data.transformed)
    assert np.abs(paper.monodromy - orbit.monodromy).max() < 1e-9
    assert match(paper.multipliers, orbit.multipliers) < 1e-10


def test_drake_diagram_monodromy_agrees(manipulator_nominal):
    """FirstOrderTaylorApproximation of the Diagram along the orbit (converted once),
    variational equation in z, reduced with the same tangent bases."""
    data, loop, orbit = manipulator_nominal
    dm = drake_monodromy(loop, data, orbit)
    assert match(orbit.multipliers, dm.multipliers, relative=True) < 1e-5
    assert dm.closure_residual < 1e-9
    assert dm.neutral_leak < 1e-10  # neutral directions stay neutral along the orbit
    removed = np.sort(np.abs(dm.removed_multipliers))
    assert np.allclose(removed[1:], 1.0, atol=1e-9)  # norms, spin angle and rate, yaw angle
    assert removed[0] == pytest.approx(np.exp(-1.0 * 8.0), rel=1e-6)  # yaw rate, k_psi = 1


def test_largest_multiplier_from_perturbing_the_nonlinear_loop(manipulator_nominal):
    data, loop, orbit = manipulator_nominal
    check = perturbation_multiplier(loop, data, orbit)
    assert abs(check.multiplier) == pytest.approx(np.abs(orbit.multipliers).max())
    assert check.relative_error < 1e-3
    assert check.off_subspace < 1e-3


def test_unstable_orbit_has_a_multiplier_outside_the_unit_circle():
    data, loop = setup("manipulator")
    orbit = periodic_orbit(data, "+-", 8.0)
    assert orbit.closure_residual < 1e-8
    assert np.abs(orbit.multipliers).max() > 1e3
    dm = drake_monodromy(loop, data, orbit)
    assert (
        match(
            orbit.multipliers[np.abs(orbit.multipliers) > 1],
            dm.multipliers[np.abs(dm.multipliers) > 1],
            relative=True,
        )
        < 1e-5
    )


def test_mismatch_orbit_found_by_multiple_shooting():
    """Under the paper's mismatch the orbit is no longer y*(t): Newton moves it,
    and it stays exponentially stable (checked again on the Drake Diagram)."""
    data, loop = setup("manipulator", controller_model=MISMATCH)
    orbit = periodic_orbit(data, "++", 8.0)
    assert orbit.newton_iterations >= 1 and orbit.shift > 0.05
    assert orbit.closure_residual < 1e-9
    assert np.abs(orbit.multipliers).max() < 1e-2
    dm = drake_monodromy(loop, data, orbit)
    assert match(orbit.multipliers, dm.multipliers, relative=True) < 1e-5
    assert dm.closure_residual < 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("extra", [{}, {"controller_model": MISMATCH}], ids=["nominal", "mismatch"])
def test_slung_plus_plus_orbit_and_its_cross_checks(extra):
    data, loop = setup("slung", **extra)
    orbit = periodic_orbit(data, "++", 8.0)
    assert orbit.closure_residual < 1e-9
    assert np.abs(orbit.multipliers).max() < 1e-2
    dm = drake_monodromy(loop, data, orbit)
    assert match(orbit.multipliers, dm.multipliers, relative=True) < 1e-5
    leak = dict(zip(NEUTRAL_LABELS, dm.leak_by_direction, strict=True))
    # the rod's spin rate is conserved (Prop. 1) but, without a joint torque, its
    # gyroscopic coupling reaches the quotient along a moving orbit (not at hover):
    # the quotient is the invariant set e3^T omega = 0 (Assumption 18)
    assert leak["rod spin rate"] > 1e-7
    assert max(v for k, v in leak.items() if k != "rod spin rate") < 1e-10
    check = perturbation_multiplier(loop, data, orbit)
    assert check.relative_error < 2e-3
