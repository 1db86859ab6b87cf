"""The ``fused`` engine: the whole closed loop (reference jets, f, v_cl, ubar, plant)
as one compiled function, integrated by CVODES with no Python call per step.

``closed_loop_function`` of the model is compiled once per machine to native code
(``rodlift_drake.model.native``; no derivative: ``NO_DERIVATIVE``) and integrated by
CasADi's CVODES (Adams method, functional iteration: the loop is not stiff, and no
Jacobian is needed), with outputs on the log grid. The run goes in chunks of
``CHUNK_SECONDS`` of simulated time; after each chunk the guards check every logged
sample (``rodlift_drake.guards``). A chunk may take ``CHUNK_STEPS_PER_SECOND`` steps
per simulated second (four times what the shipped runs take), so a diverging loop,
whose steps shrink as it spins up, fails its chunk quickly instead of grinding on;
a chunk CVODES cannot finish is redone in pieces of ``RETRY_SECONDS``, guards
between them, with up to ``MAX_NUM_STEPS`` steps per sample, and a piece that still
fails sample by sample, to keep the logs up to the failure. Tolerances: relative
and absolute ``integrator.accuracy`` / 1000 (see ``TOLERANCE_RATIO``; 1e-13 by
default); CVODES chooses its own steps (``integrator.max_step`` and ``scheme`` are
the diagram engine's), the smallest allowed being ``guards.min_step_s``.

With a ``vehicle`` the loop is compiled with ``gcc -O1`` up to a larger size
(``VEHICLE_OPTIMIZE_MAX_INSTRUCTIONS``), and with motor states (a lagged vehicle)
whose error mode is fast (T / (1 + K) under 1 / ``FAST_MODE_RATE``) CVODES's steps
are capped at ``STABLE_STEP_FRACTION`` of it, where the Adams formulas stay stable. Runs without a
vehicle take the code path they always took, to the bit.

The reference: the paper's family (``reference.type`` paper or hover, (62)-(64) and
Sec. 7) enters as its parameter vector, its jets differentiated in the compiled
code. A curve reference (waypoints, bspline, samples: piecewise polynomials in t,
``rodlift_drake.reference.TrajectoryReference``) is cut at its breaks
(``rodlift_drake.engines.grid.curve_pieces``): the run's grid is the log times and
the breaks between them, and each CVODES call stays within one piece, on which every
curve is one polynomial; its Taylor coefficients about the piece's middle, c_j =
x^(j) / j! from the curves' own derivatives, and the call's start relative to that
middle are
parameters of a loop compiled once per problem, laws, robust parts, vehicle kind
and polynomial degree (``rodlift_drake.model.references.polynomial_jet_function``:
the exact jets, the axis r* = d/|d| through ``unit_jet``; with the lag compensation
one order more for the jet's rate). So no step crosses a break, where the curve is
only C^K (32a), (62a) and the jet's next derivative jumps. Only the log times are
logged. A scenario with flight conditions (``control``, ``sensors``, ``wind``) runs
the loop of ``rodlift_drake.engines.fused_conditions`` instead (RK4 between the
event times; a curve's breaks are among them).
"""

from __future__ import annotations

import functools
import time

import casadi as ca
import numpy as np

from rodlift_drake.engines.base import Progress, RawRun
from rodlift_drake.engines.grid import curve_pieces, loop_parameters
from rodlift_drake.engines.grid import log_times as _log_times
from rodlift_drake.guards import Guards
from rodlift_drake.model.embedding import INTERNAL_SIZE, state_to_internal
from rodlift_drake.model.functions import (
    check_laws,
    closed_loop_function,
    jet_rate_split,
    mapped_numeric,
    plant_functions,
)
from rodlift_drake.model.gains import GAIN_SIZE
from rodlift_drake.model.native import compiled
from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.references import REFERENCE_SIZE, polynomial_jet_function
from rodlift_drake.model.robust import OFF, ROBUST_SIZE, RobustSpec, robust_tag
from rodlift_drake.model.robust import state_size as robust_state_size
from rodlift_drake.model.vehicle import (
    VEHICLE_SIZE,
    hover_thrusts,
    motor_state_size,
    vehicle_kind,
)
from rodlift_drake.params import PARAM_SIZE
from rodlift_drake.scenario import Scenario

#: Simulated time per CVODES call; the guards check its samples after it. A call
#: restarts CVODES at order 1 from a tiny step (about 35 steps to regain speed), so a
#: chunk is as long as the longest shipped run, which runs in one call. (Chunks of 2 s
#: hid the stall that ``NONLIN_CONV_COEFF`` explains: each restart undid it.) A
#: diverging run is stopped by the step budget below, not by the chunk's end.
CHUNK_SECONDS = 30.0
#: The step budget of a chunk per simulated second (an average step of 50 us; the
#: shipped runs take at most 50 steps in any 10 ms log interval, restarts included),
#: at least ``MIN_CHUNK_STEPS`` per log interval.
CHUNK_STEPS_PER_SECOND = 20_000
MIN_CHUNK_STEPS = 100
#: A chunk that fails is redone in pieces this long, each sample with this budget.
RETRY_SECONDS = 1.0
MAX_NUM_STEPS = 200_000
#: CVODES's functional (fixed-point) iteration stops once its last correction is
#: below this fraction of the local error test (CVODES's default 0.1). With 0.1 the
#: runs stalled: a step whose first correction is already under 0.1 of the bound is
#: accepted after that one correction (cvNlsFunctional tests the first correction
#: with a convergence rate of 1), the unconverged rest, up to h * beta_0 * |J| of it
#: (|J| is 70-100 /s in CVODES's error weights here, though the loop's eigenvalues
#: stay below 4.5 /s), enters the solution and the Nordsieck history, and so the next
#: step's local error estimate, which then no longer falls with h. At the 1e-13
#: tolerance that estimate, after the start transient, stays above what growing a
#: step needs at orders 8-9 ((2/3)^(q+1) / 6 of the tolerance: 0.3 % at q = 9), so
#: h stayed near the transient's 3 ms for the rest of the run: 9,133 steps for the
#: 30 s of paper_slung_nominal in one call (2,683 for paper_manipulator_nominal's
#: 20 s), where the solution allows 10-25 ms. Restarting every 2 s hid it (2,835
#: steps, each restart back at order 1). At 0.01 the corrector iterates until its
#: leftover is 1 % of the bound: 1,614 steps in one call (805 for problem 1), the
#: same solution to 1e-10 of a DOP853 run at rtol 1e-13 (Newton iteration also
#: removes the stall, 1,732 steps, but needs the Jacobian at about 6x the cost).
NONLIN_CONV_COEFF = 0.01
#: The highest Adams order (CVODES's default 12). Orders 9-12 win little at this
#: tolerance and fail CVODES's error test more often (45-54 failures over
#: paper_slung_nominal, against 22 with 8), and the rod's spin e3^T omega, which the
#: exact flow keeps at 0 (Assumption 18), picked up round-off with the failures:
#: 4.5e-16-9.6e-16 rad/s, against 2.3e-17 rad/s with at most order 8.
MAX_ORDER = 8
DEFAULT_ACCURACY = 1e-10
#: CVODES's local error test at tolerance a is looser than Drake's RK5 at accuracy a
#: (measured on the nominal paper runs: at a = 1e-10 their tail errors differ in the
#: third digit); the fused engine uses a * TOLERANCE_RATIO, where both engines agree
#: to four digits.
TOLERANCE_RATIO = 1e-3

#: The compiled loop has no derivative of its own. CVODES's functional iteration
#: never evaluates a Jacobian (``nlinsetups`` stays 0), but CasADi builds the
#: integrator's Jacobian function when it sets CVODES up, so the loop is wrapped in a
#: function whose derivative would be taken by finite differences (never called).
#: Compiling the loop's forward derivative too made its C source 4-5 times as large
#: (paper_manipulator with the lag-compensating vehicle: 723 kB instead of 156 kB),
#: over ``rodlift_drake.model.native``'s limit for ``gcc -O1``, so that loop ran at
#: -O0; and the C compiler's time on an empty cache fell with the source (problem 2
#: with the lag compensation: 10.7 MB instead of 2.4 MB). Same code for the loop
#: itself, so the same results to the bit (the ideal runs are unchanged).
NO_DERIVATIVE = {
    "never_inline": True,
    "enable_forward": False,
    "enable_reverse": False,
    "enable_jacobian": False,
    "enable_fd": True,
}

#: With motor states the loop has four fast real poles, the rotors' error modes: at
#: -(1 + K)/T while no rotor is at a limit (T ``time_constant_s``, K
#: ``thrust_feedback``; the lead makes A f - w decay so) and near -1/T without the
#: compensation. The Adams formulas of orders 6-8 with functional iteration are
#: stable there only for |h lambda| below about 0.6-1.2; left to itself, CVODES grows
#: h past that, the corrector stops converging or the error test fails, h is cut and
#: grows again (vehicle_manipulator_robust, K = 5: 11,507 steps and 32,567
#: right-hand sides, 26 convergence failures). So the step is capped at this fraction
#: of T / (1 + K): 3 ms there, 7,089 steps and 14,031 right-hand sides, and the run
#: nearer its reference (the states' largest deviation from a run at tolerance 1e-15
#: 9.2e-12 instead of 4.0e-11; 0.5 and 0.7 took 18,612 and 14,359 right-hand sides).
#: The cap applies only to a mode faster than ``FAST_MODE_RATE``: with K = 0 and the
#: preset's 30 ms (33 /s) a cap of 18 ms cut steps the accuracy allowed
#: (paper_slung with the lag compensation: 6,659 right-hand sides against 6,118;
#: paper_manipulator 4,498 against 4,473) and saved none.
STABLE_STEP_FRACTION = 0.6
FAST_MODE_RATE = 100.0
#: A vehicle's loop is compiled with gcc -O1 up to this many instructions (the
#: model's native code takes -O1 up to ``OPTIMIZE_MAX_SOURCE_BYTES`` of C, about
#: 12,000 instructions): the lag compensation's lead makes problem 1's robust loop
#: 24,262 instructions (584 kB of C), at -O0 2.4 times slower than at -O1 (same
#: results to the bit), and -O1 compiles it once per machine in about 13 s of CPU.
#: Problem 2's loops (34,767 instructions without the lead, 100,210 with it) stay at
#: the model's choice, -O0.
VEHICLE_OPTIMIZE_MAX_INSTRUCTIONS = 30_000

Laws = tuple[tuple[str, str], ...]


class FusedLoop:
    """The compiled closed loop of one problem and law choice, and CVODES over it.

    The right-hand side is z' = F(t0 + t, z, p) with p = (t0, reference, gains,
    controller_params, plant_params), so one integrator serves every chunk."""

    def __init__(
        self,
        problem: str,
        laws: Laws,
        cascade: bool,
        robust: RobustSpec = OFF,
        vehicle: str = "ideal",
        degree: int | None = None,
    ):
        self.problem = problem
        self.controller_states = robust_state_size(problem, robust)
        self.size = INTERNAL_SIZE + self.controller_states + motor_state_size(vehicle)
        prob = problem_of(problem)
        curve = degree is not None
        loop = closed_loop_function(
            problem, laws, cascade, jet_input=curve, robust=robust, vehicle=vehicle
        )
        #: a curve's piece: its Taylor coefficients (``polynomial_jet_function``)
        self.coefficient_size = (
            3 * (degree + 1) * (2 if prob.has_axis_reference else 1) if curve else 0
        )
        reference_size = self.coefficient_size if curve else REFERENCE_SIZE
        sizes = [1, reference_size, GAIN_SIZE, PARAM_SIZE, PARAM_SIZE]
        sizes += [ROBUST_SIZE] if robust.any else []
        sizes += [VEHICLE_SIZE] if vehicle != "ideal" else []
        self.parameter_size = int(sum(sizes))
        t, z, p = ca.SX.sym("t"), ca.SX.sym("z", self.size), ca.SX.sym("p", self.parameter_size)
        cuts = np.cumsum([0, *sizes])
        _, *rest = (p[a:b] for a, b in zip(cuts[:-1], cuts[1:], strict=True))
        tag = "_".join(law for _, law in laws) + ("_cascade" if cascade else "")
        tag += "" if vehicle == "ideal" else f"_{vehicle}"
        if curve:
            # p[0] = the call's start minus the piece's origin: tau = t + p[0]
            rate_too = vehicle == "compensated"  # the lead takes the jet's rate
            order = prob.jet_order + (1 if rate_too else 0)
            jet = polynomial_jet_function(order, degree, prob.has_axis_reference)(t + p[0], rest[0])
            jets = list(jet_rate_split(problem, jet)) if rate_too else [jet]
            rhs = ca.Function(
                f"fused_{problem}_{tag}{robust_tag(robust)}_curve{degree}",
                [t, z, p],
                [loop(z, *jets, *rest[1:])],
            )
        else:
            rhs = ca.Function(
                f"fused_{problem}_{tag}{robust_tag(robust)}", [t, z, p], [loop(t + p[0], z, *rest)]
            )
        # without its derivative: see NO_DERIVATIVE
        limit = None if vehicle == "ideal" else VEHICLE_OPTIMIZE_MAX_INSTRUCTIONS
        native = compiled(rhs, force=True, optimize_max_instructions=limit)
        tm, zm = ca.MX.sym("t"), ca.MX.sym("z", self.size)
        pm = ca.MX.sym("p", self.parameter_size)
        field = ca.Function("fused_field", [tm, zm, pm], [native(tm, zm, pm)], NO_DERIVATIVE)
        empty = ca.MX(0, 1)
        self.dae = ca.Function(
            "fused_dae",
            [tm, zm, ca.MX.sym("z_alg", 0), pm, ca.MX.sym("u", 0)],
            [field(tm, zm, pm), empty, empty, empty],
            ca.dyn_in(),
            ca.dyn_out(),
        )
        self.x_of_z = plant_functions(problem)["x_of_z"]

    @functools.cache  # noqa: B019 (one FusedLoop per kind lives for the process)
    def integrator(
        self,
        samples: int,
        step: float,
        tol: float,
        min_step: float,
        max_steps: int,
        max_step: float | None = None,
    ) -> ca.Function:
        """CVODES over ``samples`` log steps of length ``step`` from t = 0, with at
        most ``max_steps`` steps per log step, each at most ``max_step`` long (None:
        no cap; see ``STABLE_STEP_FRACTION``)."""
        opts = {
            "abstol": tol,
            "reltol": tol,
            "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional",
            "max_num_steps": max_steps,
            "min_step_size": min_step,
            "nonlin_conv_coeff": NONLIN_CONV_COEFF,
            "max_order": MAX_ORDER,
            "disable_internal_warnings": True,  # a failure is reported as the stop's reason
        }
        if max_step is not None:
            opts["max_step_size"] = max_step
        grid = step * np.arange(1, samples + 1)
        return ca.integrator("fused", "cvodes", self.dae, 0.0, grid, opts)


def stable_step(scenario: Scenario) -> float | None:
    """The step cap of a vehicle whose motor states have a mode faster than
    ``FAST_MODE_RATE`` (``STABLE_STEP_FRACTION``), else None."""
    v = scenario.vehicle
    if motor_state_size(vehicle_kind(v)) == 0:
        return None
    k = v.thrust_feedback if v.lag_compensation else 0.0
    mode = v.time_constant_s / (1.0 + k)  # the rotors' error mode's time constant
    return STABLE_STEP_FRACTION * mode if mode * FAST_MODE_RATE < 1.0 else None


@functools.cache
def fused_loop(
    problem: str,
    laws: Laws,
    cascade: bool,
    robust: RobustSpec = OFF,
    vehicle: str = "ideal",
    degree: int | None = None,
) -> FusedLoop:
    """The process's ``FusedLoop`` of a kind (built and compiled once); ``degree``: the
    loop of a curve reference's polynomial pieces of that degree (None: the paper's
    family)."""
    return FusedLoop(problem, laws, cascade, robust, vehicle, degree)


def _parameters(sc: Scenario) -> np.ndarray:
    return np.concatenate([[0.0], *loop_parameters(sc)])


def run_fused(scenario: Scenario, progress: bool = False) -> RawRun:
    """Integrate ``scenario``'s closed loop with the fused engine; stop at the first
    guard that trips. Under flight conditions (``control``, ``sensors``, ``wind``) the
    loop of ``rodlift_drake.engines.fused_conditions``."""
    sc = scenario
    if sc.control is not None or sc.sensors is not None or sc.wind is not None:
        from rodlift_drake.engines.fused_conditions import run_conditioned

        return run_conditioned(sc, progress)
    kind = vehicle_kind(sc.vehicle)
    times = _log_times(sc.duration, sc.log_period)
    pieces, degree = None, None
    if sc.reference.family_vector() is None:  # a curve: piece by piece
        degree, pieces = curve_pieces(sc, times)
        times = pieces.grid
        p = np.concatenate([[0.0], pieces.coefficients[0], *loop_parameters(sc, reference=False)])
    else:
        p = _parameters(sc)
    laws = check_laws(sc.problem, sc.laws)
    loop = fused_loop(sc.problem, laws, sc.cascade, sc.robust, kind, degree)
    tol = max((sc.integrator["accuracy"] or DEFAULT_ACCURACY) * TOLERANCE_RATIO, 1e-15)
    settings = (tol, sc.guards["min_step_s"])
    max_step = stable_step(sc)
    # the grid index where the run's piece ends (the family: one piece)
    piece_ends = [len(times) - 1] if pieces is None else pieces.ends
    # (samples per CVODES call, steps per sample): a chunk, a retry piece, one sample
    period = sc.log_period
    levels = (
        (
            max(1, int(round(CHUNK_SECONDS / period))),
            max(MIN_CHUNK_STEPS, int(CHUNK_STEPS_PER_SECOND * period)),
        ),
        (max(1, int(round(RETRY_SECONDS / period))), MAX_NUM_STEPS),
        (1, MAX_NUM_STEPS),
    )
    guards = Guards(sc)
    report = Progress(sc, progress, guards.elapsed)
    z = np.concatenate(
        [state_to_internal(sc.x0, sc.plant_params.l), sc.xi0(), initial_motors(sc, kind)]
    )
    pp = sc.plant_params.vector()
    xs, done = [np.asarray(loop.x_of_z(z[:INTERNAL_SIZE], pp)).reshape(36, 1)], 1
    xis = [z[INTERNAL_SIZE:, None]]
    reason = guards.check(0.0, xs[0])
    stats = {"steps": 0, "derivative_evaluations": 0, "cvodes_calls": 0}
    guards.start()
    start = time.perf_counter()

    def advance(t0: float, z0: np.ndarray, steps: np.ndarray, max_steps: int) -> np.ndarray:
        """States at t0 + steps (equal steps) from z0 at t0."""
        integ = loop.integrator(len(steps), float(steps[0]), *settings, max_steps, max_step)
        if pieces is None:
            p[0] = t0
        else:  # the piece's local time and polynomial
            piece = int(np.searchsorted(piece_ends, done))
            p[0] = t0 - pieces.origins[piece]
            p[1 : 1 + loop.coefficient_size] = pieces.coefficients[piece]
        try:
            out = np.asarray(integ(x0=z0, p=p)["xf"]).reshape(loop.size, -1)
        finally:
            st = integ.stats()
            stats["steps"] += int(st.get("nsteps", 0))
            stats["derivative_evaluations"] += int(st.get("nfevals", 0))
            stats["cvodes_calls"] += 1
        return out

    redo: list[int] = []  # ends of the spans being redone, one level finer each
    while reason is None and done < len(times):
        samples, max_steps = levels[len(redo)]
        end = min(done + samples, redo[-1] if redo else len(times))
        end = min(end, piece_ends[int(np.searchsorted(piece_ends, done))] + 1)
        steps = np.diff(times[done - 1 : end])
        same = np.isclose(steps, steps[0], rtol=1e-9, atol=0.0)
        if not same.all():  # a short step (to the duration, a break) goes alone
            steps = steps[: max(1, int(np.argmin(same)))]
        try:
            zs = advance(times[done - 1], z, steps, max_steps)
        except RuntimeError:
            if len(redo) + 1 < len(levels):
                redo.append(done + len(steps))
                continue
            reason = (
                f"the integrator's step collapsed: CVODES could not advance from "
                f"t = {times[done - 1]:.6g} to {times[done]:.6g} s with steps of at least "
                f"guards.min_step_s = {sc.guards['min_step_s']:g} s within {MAX_NUM_STEPS} "
                "steps: the closed loop diverges or is too stiff"
            )
            break
        block = times[done : done + zs.shape[1]]
        x_block = mapped_numeric(loop.x_of_z, zs.shape[1])(zs[:INTERNAL_SIZE], pp)[0]
        x_block = x_block.reshape(36, -1)
        first, reason = guards.first_violation(block, x_block)
        keep = min(first + 1, zs.shape[1])
        xs.append(x_block[:, :keep])
        xis.append(zs[INTERNAL_SIZE:, :keep])
        done += keep
        z = zs[:, keep - 1]
        while redo and done >= redo[-1]:
            redo.pop()
        report(float(times[done - 1]))
    wall = time.perf_counter() - start
    report.done()
    stats = {
        "integrator": "cvodes (adams, functional iteration)"
        + ("" if max_step is None else f", steps of at most {max_step:.3g} s"),
        "integrator_accuracy": sc.integrator["accuracy"],
        "cvodes_tolerance": tol,
        **stats,
    }
    rest = np.hstack(xis)  # the controller's states, then a lagged vehicle's thrusts
    states = np.hstack(xs)
    if pieces is not None:  # the log times only, not the breaks between them
        logged = pieces.logged[:done]
        times, states, rest = times[:done][logged], states[:, logged], rest[:, logged]
        done = len(times)
    xi, motors = rest[: loop.controller_states], rest[loop.controller_states :]
    return RawRun(
        times[:done].copy(),
        states,
        wall,
        stats,
        reason,
        xi,
        motors if motors.shape[0] else None,
    )


def initial_motors(sc: Scenario, kind: str) -> np.ndarray:
    """A lagged vehicle's rotors start at hover (as the Diagram's ``Rotors`` block)."""
    c = sc.plant_params
    return hover_thrusts(c.m, c.M, c.g)[: motor_state_size(kind)]
