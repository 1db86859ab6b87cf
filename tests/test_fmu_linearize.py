"""The importing tool's linearization (``rodlift_fmu.linearize``) of the closed loop at
the (+,+) hover equilibrium, from nothing but the two FMUs' API (FMI 2.0 and 3.0),
against ``rodlift stability`` (``rodlift_drake.analysis.stability.stability``: Drake's
Linearize of the closed-loop Diagram, AutoDiffXd through CasADi's Jacobians, reduced
to the 14-dimensional quotient by P = B^T L, Q = pinv(P)).

Independent routes: the FMU side assembles A = A_p + B_p D_c C_p from directional
derivatives of generated C, and reduces it with an orthonormal complement of the
neutral directions; the Drake side differentiates the Diagram with AutoDiffXd and
reduces in other coordinates. Same spectrum (measured: eigenvalues 3e-14 apart for
problem 1), same 20 x 20 Jacobian (6e-14), same removed eigenvalues; the tolerance is
the task's 1e-8.

The equilibrium comes from the scenario: ``initial_state: {type: equilibrium}`` makes
it the plant FMU's start state.
"""

from __future__ import annotations

import numpy as np
import pytest

from fmu_helpers import built_fmu, scenario
from rodlift_drake.analysis.report import match
from rodlift_drake.analysis.stability import stability
from rodlift_fmu.linearize import closed_loop_jacobian, linearize, quotient_spectrum

#: slow tests (an FMU per case, linearized by directional derivatives), run by .ci/run
#: after the fast suite
pytestmark = pytest.mark.slow

EIG_TOL = 1e-8  # the task's bound (measured 3e-14 for problem 1)


def _hover(problem: str) -> dict:
    return scenario(f"hover_{problem}_nominal", initial_state={"type": "equilibrium"})


@pytest.fixture(scope="module")
def reports():
    return {p: stability(_hover(p)) for p in ("manipulator", "slung")}


@pytest.mark.parametrize(
    "problem,version",
    [
        ("manipulator", 2),
        ("manipulator", 3),
        pytest.param("slung", 3, marks=pytest.mark.slow),  # a minute to compile
    ],
)
def test_fmu_linearization_matches_rodlift_stability(reports, problem, version):
    sc = _hover(problem)
    lin = linearize(built_fmu(sc, "plant", version), built_fmu(sc, "controller", version))
    model = reports[problem].models["++"]
    entry = next(e for e in reports[problem].summary["equilibria"] if e["branch"] == "++")
    jac = lin.jacobian
    # the same operating point, and an equilibrium of the FMU loop
    assert np.max(np.abs(jac.z - model["z"])) <= 1e-12
    assert jac.equilibrium_residual <= 1e-9
    assert lin.spectrum.invariance_error <= 1e-12
    ev_drake = np.linalg.eigvals(model["A"])
    gap = match(lin.quotient_eigenvalues, ev_drake)
    rel = match(lin.quotient_eigenvalues, ev_drake, relative=True)
    full = float(np.max(np.abs(jac.A - model["A_full"])))
    removed = match(lin.spectrum.neutral_eigenvalues, np.linalg.eigvals(model["A_neutral"]))
    print(
        f"\n{problem} FMI {version}: quotient eigenvalues vs rodlift stability {gap:.2g} "
        f"(relative {rel:.2g}), |A_fmu - A_drake| = {full:.2g}, removed {removed:.2g}; "
        f"max Re = {np.max(lin.quotient_eigenvalues.real):.4f}"
    )
    assert lin.quotient_eigenvalues.size == 14
    assert gap <= EIG_TOL
    assert removed <= EIG_TOL
    assert full <= EIG_TOL * max(1.0, float(np.abs(model["A_full"]).max()))
    assert entry["stable"] is True
    assert lin.stable
    assert np.isclose(np.max(lin.quotient_eigenvalues.real), entry["max_real_part"], atol=EIG_TOL)


def test_off_equilibrium_and_the_pieces():
    """At a state off the equilibrium the Jacobian is still assembled (no equilibrium
    check: this is the importer's first-order Taylor model); D_p = 0 (no feedthrough in
    the plant), and A = A_p + B_p D_c C_p by hand."""
    sc = _hover("manipulator")
    plant, ctrl = built_fmu(sc, "plant", 2), built_fmu(sc, "controller", 2)
    base = closed_loop_jacobian(plant, ctrl)
    z = base.z.copy()
    z[0] += 0.3
    off = closed_loop_jacobian(plant, ctrl, z=z)
    assert off.equilibrium_residual > 1e-3
    assert np.array_equal(off.z, z)
    assert np.all(off.D_p == 0.0)
    assert np.array_equal(off.A, off.A_p + off.B_p @ np.linalg.solve(np.eye(7), off.D_c @ off.C_p))
    assert not np.allclose(off.A, base.A)


def test_quotient_spectrum_on_a_known_matrix():
    """A block-triangular matrix in a random basis: the quotient eigenvalues are those of
    the quotient block, the neutral ones those of the invariant block."""
    rng = np.random.default_rng(0)
    A_q, A_n = np.diag([-1.0, -2.0, -3.0]), np.array([[0.0, 1.0], [0.0, -4.0]])
    block = np.block([[A_n, rng.normal(size=(2, 3))], [np.zeros((3, 2)), A_q]])
    T = rng.normal(size=(5, 5))
    A = T @ block @ np.linalg.inv(T)
    s = quotient_spectrum(A, T[:, :2])
    assert match(s.quotient_eigenvalues, np.diag(A_q)) <= 1e-12
    assert match(s.neutral_eigenvalues, np.array([0.0, -4.0])) <= 1e-12
    assert s.invariance_error <= 1e-12
    with pytest.raises(ValueError, match="linearly dependent"):
        quotient_spectrum(A, np.hstack([T[:, :1], T[:, :1]]))
