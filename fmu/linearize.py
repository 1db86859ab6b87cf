"""The importing tool's linearization of a rodlift closed loop, from nothing but the two
FMUs' API (FMI 2.0 or 3.0).

The loop is the plant FMU (Model Exchange: continuous states z, state derivatives
z' = F(z, u), outputs x = H(z, u)) fed by the controller FMU (u = K(t, x)). At an
operating point (t, z) with x = H(z, u), u = K(t, x), the exact Jacobians come from
the FMUs' directional derivatives (``GetDirectionalDerivative``, one seed per column):

    A_p = dF/dz, B_p = dF/du, C_p = dH/dz, D_p = dH/du (plant), D_c = dK/dx (controller)

and the closed loop's Jacobian is

    A = A_p + B_p (I - D_c D_p)^-1 D_c C_p          (D_p = 0 for the rodlift plant).

A controller with states (the robust controller's xi, xi' = G(t, x, xi), u = K(t, x, xi))
adds A_c = dG/dxi, B_c = dG/dx, C_c = dK/dxi, and the loop's state is (z, xi):

    du = M (D_c C_p dz + C_c dxi),  M = (I - D_c D_p)^-1,  dx = C_p dz + D_p du,
    dz' = A_p dz + B_p du,  dxi' = B_c dx + A_c dxi.

``closed_loop_jacobian(plant, controller)`` returns it at the plant's start state (the
scenario's x0; use ``initial_state: {type: equilibrium}`` for the (+,+) hover
equilibrium) or at a given z. Its eigenvalues include the directions the loop does not
see: for rodlift the six of ``rodlift_drake.analysis.quotient.neutral_basis`` (the two
quaternion norms, rod spin angle and rate, UAV yaw angle and rate), which span an
invariant subspace span(E) of A. ``quotient_spectrum(A, E)`` splits the spectrum into
the eigenvalues of the map A induces on R^n / span(E) (Q^T A Q, Q an orthonormal basis
of the complement of E: the same spectrum as any other quotient coordinates, e.g.
``rodlift stability``'s 14-dimensional A_q) and those of the neutral block A_n
(A E = E A_n). ``linearize(plant, controller)`` does both for a rodlift pair.

Example::

    lin = linearize("plant.fmu", "controller.fmu")
    lin.quotient_eigenvalues        # 14 closed-loop poles
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rodlift_drake.errors import InvalidInput
from rodlift_fmu.access import FmuInstance


@dataclass
class ClosedLoopJacobian:
    """The closed-loop Jacobian at (time, z) and the FMU Jacobians it is made of."""

    A: np.ndarray  # n x n, dz'/dz of the closed loop
    A_p: np.ndarray
    B_p: np.ndarray
    C_p: np.ndarray
    D_p: np.ndarray
    D_c: np.ndarray
    time: float
    z: np.ndarray  # the operating point (plant states)
    x: np.ndarray  # the plant's outputs x = H(z, u)
    u: np.ndarray  # the controller's output u = K(t, x)
    zdot: np.ndarray  # F(z, u): zero at an equilibrium
    fmi_version: int
    xi: np.ndarray = field(default_factory=lambda: np.zeros(0))  # controller states
    xidot: np.ndarray = field(default_factory=lambda: np.zeros(0))
    A_c: np.ndarray | None = None  # dG/dxi, B_c = dG/dx, C_c = dK/dxi (stateful controller)
    B_c: np.ndarray | None = None
    C_c: np.ndarray | None = None

    @property
    def equilibrium_residual(self) -> float:
        return float(np.max(np.abs(np.concatenate([self.zdot, self.xidot]))))


def closed_loop_jacobian(
    plant_fmu: str | Path,
    controller_fmu: str | Path,
    *,
    time: float = 0.0,
    z: np.ndarray | None = None,
    xi: np.ndarray | None = None,
    state: str = "z",
    plant_output: str = "x",
    plant_input: str = "u",
    controller_state: str = "xi",
) -> ClosedLoopJacobian:
    """The closed loop's Jacobian from the two FMUs' directional derivatives (see the
    module docstring). ``z``: the plant's states, ``xi`` the controller's, if it has
    any (default: their start values). The variable names are those of
    ``rodlift_fmu.access`` (the FMI 3.0 names)."""
    with (
        FmuInstance(plant_fmu, "me", "plant") as plant,
        FmuInstance(controller_fmu, "me", "controller") as ctrl,
    ):
        if plant.version != ctrl.version:
            raise InvalidInput("the plant and controller FMUs must be of the same FMI version")
        if plant_input not in plant.ports and "rotor_command" in plant.ports:
            raise InvalidInput(
                "these FMUs are of a scenario with a vehicle section (the plant takes "
                "rotor_command_*); the FMU linearization takes the ideal vehicle's pair "
                "(remove the vehicle section)"
            )
        plant.start(time)
        ctrl.start(time)
        if z is not None:
            plant.set_states(np.asarray(z, dtype=float))
        if xi is not None:
            if not ctrl.n_states:
                raise InvalidInput("xi given, but the controller FMU has no states")
            ctrl.set_states(np.asarray(xi, dtype=float))
        z0 = plant.states()
        der = f"der({state})"
        # the operating point: x = H(z, u) does not depend on u for the rodlift plant, but
        # in general it may; iterate the loop's algebraic equations to a fixed point
        u = plant.get(plant_input)
        for _ in range(50):
            x = plant.get(plant_output)
            ctrl.set("x", x)
            u_new = ctrl.get("u")
            plant.set(plant_input, u_new)
            if np.array_equal(u_new, u):
                break
            u = u_new
        x = plant.get(plant_output)
        zdot = plant.derivatives()
        A_p = plant.jacobian([der], [state])
        B_p = plant.jacobian([der], [plant_input])
        C_p = plant.jacobian([plant_output], [state])
        D_p = plant.jacobian([plant_output], [plant_input])
        D_c = ctrl.jacobian(["u"], ["x"])
        version = plant.version
        stateful = {}
        if ctrl.n_states:
            der_c = f"der({controller_state})"
            stateful = {
                "xi": ctrl.states(),
                "xidot": ctrl.derivatives(),
                "A_c": ctrl.jacobian([der_c], [controller_state]),
                "B_c": ctrl.jacobian([der_c], ["x"]),
                "C_c": ctrl.jacobian(["u"], [controller_state]),
            }
    loop = np.eye(D_c.shape[0]) - D_c @ D_p
    A = A_p + B_p @ np.linalg.solve(loop, D_c @ C_p)
    if stateful:
        M = np.linalg.inv(loop)
        A_c, B_c, C_c = stateful["A_c"], stateful["B_c"], stateful["C_c"]
        dx_dz = C_p + D_p @ M @ D_c @ C_p
        A = np.block([[A, B_p @ M @ C_c], [B_c @ dx_dz, A_c + B_c @ D_p @ M @ C_c]])
    return ClosedLoopJacobian(A, A_p, B_p, C_p, D_p, D_c, time, z0, x, u, zdot, version, **stateful)


@dataclass
class QuotientSpectrum:
    """The spectrum of A split along an invariant subspace span(E)."""

    A_quotient: np.ndarray  # Q^T A Q, the induced map on R^n / span(E)
    A_neutral: np.ndarray  # A_n with A E = E A_n
    quotient_eigenvalues: np.ndarray
    neutral_eigenvalues: np.ndarray
    invariance_error: float  # |A E - E A_n| / max(1, |A|)


def quotient_spectrum(A: np.ndarray, E: np.ndarray) -> QuotientSpectrum:
    """Split the spectrum of ``A`` along span(E) (E: n x k, full column rank); the
    split is exact when span(E) is invariant (``invariance_error`` ~ 0)."""
    A, E = np.asarray(A, dtype=float), np.asarray(E, dtype=float)
    n, k = E.shape
    if A.shape != (n, n):
        raise InvalidInput(f"A is {A.shape}, E is {E.shape}")
    u, s, _ = np.linalg.svd(E)
    if s[-1] < 1e-12 * max(1.0, s[0]):
        raise InvalidInput("the neutral directions E are linearly dependent")
    Q = u[:, k:]  # orthonormal basis of the complement of span(E)
    A_n = np.linalg.lstsq(E, A @ E, rcond=None)[0]
    A_q = Q.T @ A @ Q
    scale = max(1.0, float(np.abs(A).max()))
    return QuotientSpectrum(
        A_quotient=A_q,
        A_neutral=A_n,
        quotient_eigenvalues=np.linalg.eigvals(A_q),
        neutral_eigenvalues=np.linalg.eigvals(A_n),
        invariance_error=float(np.abs(A @ E - E @ A_n).max() / scale),
    )


@dataclass
class FmuLinearization:
    """``linearize``'s result: the closed-loop Jacobian and its quotient spectrum."""

    jacobian: ClosedLoopJacobian
    neutral_directions: np.ndarray  # E, 20 x 6 (``NEUTRAL_LABELS``; zero rows for xi)
    spectrum: QuotientSpectrum

    @property
    def A(self) -> np.ndarray:
        return self.jacobian.A

    @property
    def quotient_eigenvalues(self) -> np.ndarray:
        return self.spectrum.quotient_eigenvalues

    @property
    def stable(self) -> bool:
        """All quotient eigenvalues in the open left half-plane."""
        return bool(np.max(self.spectrum.quotient_eigenvalues.real) < 0)


def linearize(
    plant_fmu: str | Path,
    controller_fmu: str | Path,
    *,
    time: float = 0.0,
    z: np.ndarray | None = None,
    xi: np.ndarray | None = None,
) -> FmuLinearization:
    """The closed-loop Jacobian of a rodlift plant + controller FMU pair at the plant's
    start state (or ``z``; the robust controller's state: its start values or ``xi``),
    reduced by the six neutral directions of the rodlift state (quaternion norms, rod
    spin, UAV yaw: ``neutral_basis`` of the operating point; the controller state is
    not neutral)."""
    from rodlift_drake.analysis.quotient import neutral_basis

    jac = closed_loop_jacobian(plant_fmu, controller_fmu, time=time, z=z, xi=xi)
    if jac.z.size != 20:
        raise InvalidInput(f"not a rodlift plant FMU: {jac.z.size} states instead of 20")
    E = neutral_basis(jac.z)
    E = np.vstack([E, np.zeros((jac.xi.size, E.shape[1]))])
    return FmuLinearization(jac, E, quotient_spectrum(jac.A, E))
