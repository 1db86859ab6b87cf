"""Stability of the four equilibrium classes (Theorems 14, 16, 21): the entry point.

``stability(scenario, out_dir=None)`` returns (and, with ``out_dir``, writes)
the analysis of a scenario:

1. **Hover equilibria.** The constant reference is the scenario's own if it is
   a hover, otherwise the scenario reference frozen at ``hover_time`` (default
   0: the reference's initial point p*(0), r*(0)). The four equilibria come
   from the flatness maps through h; the closed-loop Diagram's residual |z'|
   is checked (under mismatch, Newton on the quotient moves the point first);
   Drake ``Linearize`` (``equilibrium_check_tolerance``) gives A (20 x 20); the
   reduction to the quotient removes the six neutral directions (A E = E A_n
   checked) and leaves A_q (14 x 14); a ported copy of the Diagram (input: an
   additive perturbation of the plant input u; output: y) gives B, C, D;
   python-control gives poles, damping and the verdict. Cross-check: the
   eigenvalues of the transformed closed loop y' = Y(y, v_cl(y)) (nominal; the
   plant pushed through f under mismatch) on the tangent space of Y.
2. **Periodic orbits** (periodic references only, period from the reference or
   ``period``): for each branch, the closed-loop orbit (the flatness
   trajectory y*_{s1,s2}(t); found by multiple shooting under mismatch), the
   reduced monodromy and its Floquet multipliers. Cross-checks for (+,+)
   (all branches with ``cross_checks="all"``): the monodromy of the Drake
   Diagram itself (AutoDiffXd along the orbit) and, for (+,+), the largest
   multiplier from +-eps perturbations of the nonlinear Diagram.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.linalg import block_diag

from rodlift_drake.analysis import report
from rodlift_drake.analysis.equilibria import BRANCHES, equilibria
from rodlift_drake.analysis.floquet import (
    drake_monodromy,
    is_constant,
    periodic_orbit,
    perturbation_multiplier,
    reference_period,
)
from rodlift_drake.analysis.linearization import (
    AutoDiffLoop,
    closed_loop_diagram,
    linearize_equilibrium,
    linearize_ported,
    ported_closed_loop,
)
from rodlift_drake.analysis.loops import ClosedLoopData
from rodlift_drake.analysis.options import CROSS_CHECKS, StabilityOptions
from rodlift_drake.analysis.quotient import (
    NEUTRAL_LABELS,
    quotient_frame,
    reduce,
    with_controller_state,
)
from rodlift_drake.analysis.vehicle import (
    YAW_RATE,
    casadi_loop,
    lag_entry,
    motor_frame,
    vehicle_equilibrium,
)
from rodlift_drake.errors import InvalidInput, ScenarioError
from rodlift_drake.model.functions import robust_constants_function
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import hover_guess, state_labels
from rodlift_drake.model.vehicle import Vehicle, vehicle_kind
from rodlift_drake.outputs import check_output_directory
from rodlift_drake.params import FIELDS
from rodlift_drake.reference import HoverReference, Reference
from rodlift_drake.scenario import Scenario, load_scenario


@dataclass
class StabilityReport:
    summary: dict[str, Any]  # the content of stability.json
    models: dict[str, dict[str, np.ndarray]]  # per branch: the .npz arrays
    floquet: dict[str, dict[str, np.ndarray]]
    systems: dict[str, Any]  # per branch: the reduced control.StateSpace
    files: list[str] = dataclasses.field(default_factory=list)  # written, relative to out_dir

    def table(self) -> str:
        return report.table(self.summary)

    def write(self, out_dir: str | Path) -> list[str]:
        """Write the output set into ``out_dir``; returns the file names."""
        return report.write_outputs(self.summary, self.models, self.floquet, Path(out_dir))


def hover_reference(scenario: Scenario, t: float = 0.0) -> tuple[Reference, dict[str, Any]]:
    """The scenario's constant reference, or its reference frozen at time t."""
    ref = scenario.reference
    p_jet, r_jet = ref.jets(t, 0)
    axis = np.array([0.0, 0.0, 1.0]) if r_jet is None else np.asarray(r_jet[0])
    position = np.asarray(p_jet[0])
    if is_constant(ref, scenario.problem):
        return ref, {
            "position": position.tolist(),
            "axis": axis.tolist(),
            "source": "the scenario's constant reference",
        }
    return HoverReference(position=position, axis=axis), {
        "position": position.tolist(),
        "axis": axis.tolist(),
        "source": f"the scenario's reference frozen at t = {t:g} s",
    }


def _y_tangent_check(
    data: ClosedLoopData, eq_y: np.ndarray, frame, A_q: np.ndarray, t: float, xi: np.ndarray
) -> dict[str, Any]:
    """Eigenvalues of the transformed loop's linearization on T_y Y against A_q."""
    B = frame.B
    if xi.size:
        _, J = data.robust_quotient(t, eq_y, xi)
        loop = (
            "plant closed loop with the robust controller's state, (y, xi)' pushed "
            "through f_p at h_p(y) (CasADi)"
        )
        B = block_diag(B, np.eye(xi.size))
    elif data.nominal:
        _, J = data.transformed(t, eq_y)
        loop = "transformed closed loop Y(y, v_cl(t, y)) (29)-(30) / (60)"
    else:
        _, J = data.quotient(t, eq_y)
        loop = (
            "plant closed loop pushed through f_p at h_p(y) (under mismatch Y(y, v_cl) "
            "is not the plant's)"
        )
    A_y = B.T @ J @ B
    tangency = float(np.abs(J @ B - B @ A_y).max() / max(1.0, np.abs(J).max()))
    ev_y = np.linalg.eigvals(A_y)
    return {
        "loop": loop,
        "eigenvalue_difference": report.match(np.linalg.eigvals(A_q), ev_y),
        "matrix_difference": float(np.abs(A_q - A_y).max()),
        "tangency_error": tangency,
        "max_real_part": float(ev_y.real.max()),
    }


def _vehicle_check(
    data: ClosedLoopData, vehicle: Vehicle, frame, A: np.ndarray, A_q: np.ndarray, t: float, s
) -> dict[str, Any]:
    """The Drake Diagram's A against the CasADi loop with the vehicle at the point."""
    out = casadi_loop(data, vehicle, t, s)
    if out is None:
        return {
            "loop": "none: the compensated lag's CasADi loop needs the paper's reference family",
            "eigenvalue_difference": float("nan"),
        }
    A_c = out[1]
    ev = np.linalg.eigvals(frame.P @ A_c @ frame.Q)
    return {
        "loop": f"closed_loop_function (vehicle kind {vehicle_kind(vehicle)!r}), CasADi "
        "Jacobian, reduced in the same frame",
        "eigenvalue_difference": report.match(np.linalg.eigvals(A_q), ev),
        "matrix_difference": float(np.abs(A - A_c).max()),
        "residual": float(np.abs(out[0]).max()),
    }


def _equilibrium_entry(
    problem: str,
    data: ClosedLoopData,
    diagram,
    ported,
    eq,
    opts: StabilityOptions,
    t: float,
    vehicle: Vehicle | None = None,
    veq=None,
):
    pv = data.plant_params.vector()
    lin = linearize_equilibrium(diagram, eq.state, t, opts.equilibrium_check_tolerance)
    labels = tuple(state_labels(problem, data.robust)) if data.robust.any else ()
    base_frame = with_controller_state(quotient_frame(problem, eq.z, pv), labels)
    lagged = vehicle is not None and vehicle.has_lag
    frame = motor_frame(base_frame, lin.A, vehicle) if lagged else base_frame
    red = reduce(lin.A, frame)
    full = linearize_ported(ported, eq.state, t, opts.equilibrium_check_tolerance)
    B_q, C_q = frame.P @ full.B, full.C @ frame.Q
    v = report.verdict(red.A_q, B_q, C_q, full.D)
    s1, s2 = BRANCHES[eq.branch]
    meaning = problem_of(problem).branches
    neutral_max = float(np.max(red.removed_eigenvalues.real))
    warnings = []
    if neutral_max > report.STABILITY_MARGIN:
        bad = [r["direction"] for r in red.removed() if r["eigenvalue"] > report.STABILITY_MARGIN]
        warnings.append(
            f"removed direction(s) {', '.join(bad)} grow (eigenvalue "
            f"{neutral_max:.3g}): invisible in the quotient, unstable in X"
        )
    notes = []
    split = report.match(
        red.full_eigenvalues,
        np.concatenate([np.linalg.eigvals(red.A_q), red.removed_eigenvalues]),
    )
    spectrum_scale = max(1.0, float(np.abs(red.full_eigenvalues).max()))
    if red.invariance_error > 1e-8 and split < 1e-10 * spectrum_scale:
        notes.append(
            f"A maps the removed direction(s) {', '.join(red.leaking())} out of the neutral "
            f"subspace (A E - E A_n = {red.invariance_error:.3g}; with lagged motors the yaw "
            "rate turns the commanded body torque, which the motors trail), yet the spectrum "
            f"of A is that of A_q and A_n together to {split:.2g}: the poles are exact"
        )
    elif red.invariance_error > 1e-8:
        warnings.append(
            f"neutral subspace not invariant (A E - E A_n = "
            f"{red.invariance_error:.3g}): the reduction is not exact here"
        )
    entry = {
        "branch": eq.branch,
        "exists": True,
        "signs": {"s1": s1, "s2": s2},
        "meaning": f"{meaning['+' if s1 > 0 else '-'][0]}; {meaning['+' if s2 > 0 else '-'][1]}",
        "residual": eq.residual,
        "flatness_point_residual": eq.flatness_residual,
        "equilibrium_shift": eq.shift,
        "newton_iterations": eq.newton_iterations,
        **{
            k: v[k]
            for k in (
                "max_real_part",
                "stable",
                "poles",
                "damping",
                "natural_frequency",
                "unstable_poles",
            )
        },
        "removed": red.removed(),
        "removed_eigenvalues": report.complex_pairs(red.removed_eigenvalues),
        "neutral_max_real_part": neutral_max,
        "warnings": warnings,
        "notes": notes,
        "invariance_error": red.invariance_error,
        "complement_invariance_error": red.complement_error,
        "kernel_error": red.kernel_error,
        "quotient_map_rank": red.rank,
        "spectrum_split_error": split,
        "ported_A_difference": float(np.abs(full.A - lin.A).max()),
        "y": eq.y.tolist(),
    }
    if vehicle is None:
        entry["y_tangent_check"] = _y_tangent_check(data, eq.y, frame, red.A_q, t, eq.xi)
    else:
        entry["vehicle_check"] = _vehicle_check(data, vehicle, frame, lin.A, red.A_q, t, eq.state)
        poles = np.linalg.eigvals(red.A_q)
        entry["vehicle"] = lag_entry(
            data, vehicle, base_frame, veq, poles, t, critical=eq.branch == "++"
        )
        piece = veq.allocation.piece
        if piece == "corner":
            kinks = ", ".join(veq.allocation.kinks)
            warnings.append(
                f"the equilibrium sits on a corner of the allocation ({kinks}): "
                "the linearization is one-sided (the piece whose condition holds there)"
            )
        elif piece == "limited":
            warnings.append(
                "a limit is active at the equilibrium: the linearization is that of the "
                "active piece of the allocation"
            )
    if labels:
        entry["controller_state"] = dict(zip(labels, map(float, eq.xi), strict=True))
        if data.robust.estimation:
            used = robust_constants_function(problem, data.robust)(
                eq.xi, data.controller_params.vector()
            )
            used = np.asarray(used).reshape(-1)
            entry["estimated_m"] = float(used[FIELDS.index("m")])
            entry["estimated_M"] = float(used[FIELDS.index("M")])
    model = {
        "A": red.A_q,
        "B": B_q,
        "C": C_q,
        "D": full.D,
        "P": frame.P,
        "Q": frame.Q,
        "E": frame.E,
        "tangent_basis": frame.B,
        "z": eq.z,
        "xi": eq.xi,
        "controller_state_labels": np.array(frame.controller_state, dtype=str),
        "motors": eq.motors,
        "y": eq.y,
        "A_full": lin.A,
        "B_full": full.B,
        "C_full": full.C,
        "D_full": full.D,
        "A_neutral": red.A_n,
        "neutral_labels": np.array(frame.neutral_labels),
        "description": np.array(
            "reduced model d(xi)/dt = A xi + B du, dy = C xi + D du; xi = P dz (quotient "
            "coordinates, P = tangent_basis^T dy/dz), dz = Q xi (+ E c, neutral); du: additive "
            "perturbation of the plant input u; dy: the controller's transformed state y = f(x); "
            "z: the Plant's internal state (p, q_r, q_R, v, omega, Omega); with the robust "
            "controller dz stands for (dz, dxi), xi its state (labels: "
            "controller_state_labels), appended unchanged to xi; with lagged motors dz also "
            "carries the four rotor thrusts (motors) and xi ends with the UAV's yaw rate and "
            "the motors' wrench less the commanded one, A (f - c)"
        ),
    }
    return entry, model, v["system"]


def _absent_entry(problem: str, eq, veq, vehicle: Vehicle) -> dict[str, Any]:
    """A branch whose wrench the vehicle cannot make: no equilibrium, no poles."""
    s1, s2 = BRANCHES[eq.branch]
    meaning = problem_of(problem).branches
    return {
        "branch": eq.branch,
        "exists": False,
        "signs": {"s1": s1, "s2": s2},
        "meaning": f"{meaning['+' if s1 > 0 else '-'][0]}; {meaning['+' if s2 > 0 else '-'][1]}",
        "reason": veq.reason,
        "stable": False,
        "vehicle": {
            "kind": vehicle_kind(vehicle),
            "allocation": veq.allocation.describe(vehicle),
            "ideal_equilibrium_y": eq.y.tolist(),
        },
        "warnings": [],
    }


def _orbit_entry(
    data: ClosedLoopData,
    loop: AutoDiffLoop | None,
    branch: str,
    period: float,
    opts: StabilityOptions,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    start = time.perf_counter()
    orbit = periodic_orbit(data, branch, period, segments=opts.segments)
    mu = orbit.multipliers
    max_abs = float(np.abs(mu).max())
    entry: dict[str, Any] = {
        "floquet_multipliers": report.complex_pairs(mu),
        "max_abs_multiplier": max_abs,
        "orbit_stable": bool(max_abs < 1 - report.STABILITY_MARGIN),
        "floquet_exponent_max_real": float(np.log(max_abs) / period),
        "orbit": {
            "period": period,
            "segments": len(orbit.segment_maps),
            "closure_residual": orbit.closure_residual,
            "newton_iterations": orbit.newton_iterations,
            "shift_from_flatness_orbit": orbit.shift,
            "loop": "quotient loop on Y (plant pushed through f_p)",
        },
    }
    check_all = opts.cross_checks == "all"
    if loop is not None and (check_all or (opts.cross_checks == "stable" and branch == "++")):
        dm = drake_monodromy(loop, data, orbit)
        entry["drake_floquet"] = {
            "multipliers": report.complex_pairs(dm.multipliers),
            "max_relative_difference": report.match(mu, dm.multipliers, relative=True),
            "max_difference": report.match(mu, dm.multipliers),
            "removed_multipliers": report.complex_pairs(dm.removed_multipliers),
            "neutral_leak": dm.neutral_leak,
            "neutral_leak_by_direction": dict(
                zip(NEUTRAL_LABELS, map(float, dm.leak_by_direction), strict=True)
            ),
            "closure_residual": dm.closure_residual,
            "method": "variational equation of the AutoDiffXd Diagram in z along the orbit "
            "(multiple shooting, the same nodes and tangent bases), reduced P_end Phi Q_start",
        }
        leaky = [k for k, v in zip(NEUTRAL_LABELS, dm.leak_by_direction, strict=True) if v > 1e-8]
        if leaky:
            entry["drake_floquet"]["note"] = (
                f"{', '.join(leaky)}: not invariant along this orbit (the conserved rod spin "
                "rate couples into the quotient through gyroscopic terms no joint torque "
                "cancels: problem 2 has none, and under mismatch the controller's jzz is "
                "wrong); the reduction is exact on the invariant set e3^T omega = 0 "
                "(Assumption 18), which is what these multipliers describe"
            )
        if branch == "++":
            pc = perturbation_multiplier(loop, data, orbit)
            entry["perturbation_check"] = {
                "multiplier": [pc.multiplier.real, pc.multiplier.imag],
                "estimate": report.complex_pairs(pc.estimate),
                "relative_error": pc.relative_error,
                "off_subspace": pc.off_subspace,
                "epsilon": pc.epsilon,
                "method": "Drake Simulator (RK5, accuracy 1e-12) of the nonlinear Diagram for "
                "one period from +-epsilon along the multiplier's real invariant subspace",
            }
    entry["orbit"]["wall_time_s"] = time.perf_counter() - start
    arrays = {
        "monodromy": orbit.monodromy,
        "segment_maps": np.array(orbit.segment_maps),
        "times": orbit.times,
        "nodes": orbit.nodes,
        "bases": np.array(orbit.bases),
        "multipliers": mu,
    }
    return entry, arrays


def stability(
    scenario: str | Path | dict[str, Any] | Scenario,
    out_dir: str | Path | None = None,
    options: StabilityOptions | None = None,
    progress: bool = False,
) -> StabilityReport:
    """Analyse a scenario (see the module docstring); write the files to ``out_dir``."""
    opts = options or StabilityOptions()
    if opts.cross_checks not in CROSS_CHECKS:
        raise InvalidInput(f"cross_checks must be one of {CROSS_CHECKS}, got {opts.cross_checks!r}")
    if not (opts.equilibrium_check_tolerance > 0):
        raise InvalidInput("equilibrium_check_tolerance must be > 0")
    sc = load_scenario(scenario)
    for key in ("sensors", "wind", "control"):  # refused, not dropped: float-only blocks
        if getattr(sc, key) is not None:
            raise ScenarioError(
                f"{key}: the stability analysis linearizes the continuous, noise-free loop "
                f"in still air; remove the {key} section to analyse it"
            )
    sc.check_feasibility()  # the reference against the controller's model and the vehicle
    if out_dir is not None:
        check_output_directory(out_dir)
    started = time.perf_counter()

    def say(msg: str) -> None:
        if progress:
            import sys

            print(f"  [{time.perf_counter() - started:6.1f} s] {msg}", file=sys.stderr, flush=True)

    problem = sc.problem
    base = sc.closed_loop_config()
    ref_h, hover_info = hover_reference(sc, opts.hover_time)
    cfg_h = dataclasses.replace(base, reference=ref_h)
    diagram_h = closed_loop_diagram(cfg_h)
    ported_h = ported_closed_loop(cfg_h)
    data_h = ClosedLoopData.of(cfg_h)
    loop_h = AutoDiffLoop(diagram_h)
    # the equilibria of the ideal loop first; with a vehicle, its own near each
    vehicle = sc.vehicle
    loop_i = (
        loop_h
        if vehicle is None
        else AutoDiffLoop(closed_loop_diagram(dataclasses.replace(cfg_h, vehicle=None)))
    )
    jet = ref_h.jet_vector(problem, 0.0)
    say("hover equilibria")
    xi0 = hover_guess(problem, sc.robust, sc.controller_params.vector(), sc.robust_gains)
    eqs = equilibria(problem, loop_i, jet, sc.plant_params, sc.controller_params, xi0=xi0)
    entries, models, systems = [], {}, {}
    for eq in eqs:
        veq = None
        if vehicle is not None:
            veq = vehicle_equilibrium(data_h, vehicle, loop_h, eq)
            if veq.equilibrium is None:
                entries.append(_absent_entry(problem, eq, veq, vehicle))
                say(f"  ({eq.branch}) no equilibrium with the vehicle")
                continue
            eq = veq.equilibrium
        entry, model, system = _equilibrium_entry(
            problem, data_h, diagram_h, ported_h, eq, opts, 0.0, vehicle, veq
        )
        entries.append(entry)
        models[eq.branch] = model
        systems[eq.branch] = system
        say(f"  ({eq.branch}) max Re = {entry['max_real_part']:.4f}")
    period = opts.period if opts.period is not None else reference_period(sc.reference, problem)
    floquet_arrays: dict[str, dict[str, np.ndarray]] = {}
    periodic = None
    floquet_skipped = None
    wants_floquet = opts.floquet and period is not None and not is_constant(sc.reference, problem)
    if wants_floquet and vehicle is not None:
        floquet_skipped = (
            "periodic orbits of the loop with the vehicle (its motors' states, the "
            "allocation's limits) are not analysed (hover equilibria only); the same "
            "scenario without its vehicle section gives the ideal vehicle's Floquet multipliers"
        )
        say(f"Floquet skipped: {floquet_skipped}")
    elif wants_floquet and sc.robust.any:
        floquet_skipped = (
            "periodic orbits of the loop with the robust controller's state are not analysed "
            "(hover equilibria only); the same scenario without its robust section gives the "
            "paper controller's Floquet multipliers"
        )
        say(f"Floquet skipped: {floquet_skipped}")
    elif wants_floquet:
        if not (period > 0 and math.isfinite(period)):
            raise InvalidInput(f"period must be finite and > 0, got {period!r}")
        data = ClosedLoopData.of(base)
        loop = AutoDiffLoop(closed_loop_diagram(base)) if opts.cross_checks != "none" else None
        for entry in entries:
            say(f"periodic orbit ({entry['branch']})")
            extra, arrays = _orbit_entry(data, loop, entry["branch"], period, opts)
            entry.update(extra)
            floquet_arrays[entry["branch"]] = arrays
            say(f"  ({entry['branch']}) max|mu| = {entry['max_abs_multiplier']:.3e}")
        periodic = {
            "period": period,
            "segments": entries[0]["orbit"]["segments"],
            "reference": sc.reference.describe(),
        }
    others = [e for e in entries if e["branch"] != "++" and e["exists"]]
    plus = next(e for e in entries if e["branch"] == "++")
    claim = {
        "statement": "only the (+,+) equilibrium class is (exponentially) stable; each of the "
        "other three has a pole in the open right half-plane (Theorems 14, 16, 21)",
        "hover_confirmed": bool(
            plus["exists"] and plus["stable"] and all(e["unstable_poles"] > 0 for e in others)
        ),
    }
    absent = [e["branch"] for e in entries if not e["exists"]]
    if absent:
        claim["absent_with_the_vehicle"] = absent
        claim["statement"] += (
            "; with the vehicle, the branches in absent_with_the_vehicle are no equilibria "
            "(their wrench is beyond the rotors), the claim is checked on the others"
        )
    if periodic is not None:
        claim["orbit_confirmed"] = bool(
            plus["orbit_stable"] and all(e["max_abs_multiplier"] > 1 for e in others)
        )
    lag = vehicle is not None and vehicle.has_lag
    summary = {
        "scenario": sc.name,
        "problem": problem,
        "mismatch": not np.array_equal(sc.plant_params.vector(), sc.controller_params.vector()),
        "plant_params": sc.plant_params.as_dict(),
        "controller_params": sc.controller_params.as_dict(),
        "laws": sc.laws,
        "cascade": sc.cascade,
        "robust": {
            "integral": sc.robust.integral,
            "estimation": sc.robust.estimation,
            "controller_state": state_labels(problem, sc.robust),
        },
        "hover": hover_info,
        "equilibrium_check_tolerance": opts.equilibrium_check_tolerance,
        "reduction": {
            "state": "Plant internal z = (p, q_r, q_R, v, omega, Omega), 20",
            "removed_directions": [d for d in NEUTRAL_LABELS if not lag or d != YAW_RATE],
            "quotient_dimension": 14 + int(sc.xi0().size) + (5 if lag else 0),
            "quotient_coordinates": "xi = B(y)^T dy, dy = d f_p(x(z)) dz, B an orthonormal "
            "basis of T_y Y (n^T n = 1, n^T varpi = 0, r^T r = 1, "
            "r^T w = 0), followed by the robust controller's state xi, if any, and with "
            "lagged motors the UAV's yaw rate (no longer neutral: the motors trail the body "
            "torque as it turns) and the motors' wrench less the commanded one, A (f - c)",
            "linear_model_input": "additive perturbation of the plant input u",
            "linear_model_output": "y = f(x) as the controller computes it",
        },
        "vehicle": None
        if vehicle is None
        else {
            **dataclasses.asdict(vehicle),
            "kind": vehicle_kind(vehicle),
            "state": "s = (z, xi, f): the four rotor thrusts f after the controller's state"
            if lag
            else "no motor states (no lag)",
        },
        "periodic": periodic,
        **({"floquet_skipped": floquet_skipped} if floquet_skipped else {}),
        "paper_claim": claim,
        "equilibria": entries,
        "wall_time_s": time.perf_counter() - started,
    }
    out = StabilityReport(summary=summary, models=models, floquet=floquet_arrays, systems=systems)
    if out_dir is not None:
        out.files = out.write(out_dir)
    return out
