"""The ``diagram`` engine: the closed-loop Drake Diagram of Fig. 4 in Drake's Simulator.

The Diagram (``rodlift_drake.systems.diagram.build_closed_loop``) runs without
loggers. A logger is a periodic publish event, and Drake's Simulator ends an
integrator step at every event: with the paper's ``integrator.max_step`` equal to
``output.log_period`` (10 ms), every error-controlled step shorter than the period
left a sliver step to the next log time, 13 % more steps for problem 1 (2,302
instead of 2,004) and 10 % for problem 2. Instead a monitor, called after every
accepted step, runs the guards (``rodlift_drake.guards``) and records the
continuous state and its derivative there (the last stage of Drake's
first-same-as-last RK5, so no new evaluation); the log samples are then the
quintic Hermite interpolant through three consecutive step ends (``dense_samples``,
error O(h^6): on the paper runs it stays below the integration error, measured
against DOP853 at rtol 1e-13). The guards check the samples too, so a run stops at
the first sample, logged or step end, outside the envelope. An error-controlled
integrator is refused steps shorter than ``guards.min_step_s``.

With discrete updates (a sampled controller, sensor noise, held turbulence) the
loop's derivative jumps at the update times, where Drake ends a step; an
interpolant through step ends would span the jumps. The engine then ends a step at
every log time as well (``AdvanceTo`` each of them) and records the state there,
exact; with a sampled controller also the commands in force
(``SampledController.held_commands``), after the updates due at that time
(``AdvancePendingEvents``: the command switched at t_k + d is in force at t_k + d),
and with a state estimator its estimate of the last sample (``x_hat``).
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import EventStatus

from rodlift_drake.engines.base import Progress, RawRun
from rodlift_drake.guards import Guards
from rodlift_drake.model.functions import mapped_numeric, plant_functions
from rodlift_drake.scenario import Scenario
from rodlift_drake.scenario_schema import FIXED_STEP_SCHEMES
from rodlift_drake.systems.diagram import build_closed_loop

#: Step ends held before the samples they cover are interpolated (bounded memory).
FLUSH_STEPS = 4096


def dense_samples(t: np.ndarray, y: np.ndarray, dy: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Values at the times ``q`` (within [t[0], t[-1]]) of the solution known at the
    step ends ``t`` (increasing) by its values ``y`` and derivatives ``dy`` (rows).

    On the step (t_n, t_n+1] that holds a time, the quintic Hermite interpolant
    through t_n-1, t_n, t_n+1 (or t_n, t_n+1, t_n+2), in Newton's form over the
    doubled nodes; the neighbouring step must be at least half as long (nearly
    coincident nodes would cancel digits), else the cubic Hermite of the step
    itself. A time equal to a step end takes its value exactly."""
    k = len(t)
    if k == 1:
        return np.repeat(y[:1], len(q), axis=0)
    n = np.clip(np.searchsorted(t, q, side="left") - 1, 0, k - 2)
    h = t[n + 1] - t[n]
    prev = (n >= 1) & (t[n] - t[np.maximum(n - 1, 0)] >= 0.5 * h)
    after = (n + 2 <= k - 1) & (t[np.minimum(n + 2, k - 1)] - t[n + 1] >= 0.5 * h)
    first = np.where(prev, n - 1, n)  # the first of three nodes, where quintic
    quintic = prev | after
    i0 = np.where(quintic, first, n)
    i1 = np.minimum(i0 + 1, k - 1)
    i2 = np.minimum(i0 + 2, k - 1)
    s0, s1, s2 = t[i0, None], t[i1, None], t[i2, None]
    y0, y1, y2, d0, d1, d2 = y[i0], y[i1], y[i2], dy[i0], dy[i1], dy[i2]
    w0, w1, w2 = q[:, None] - s0, q[:, None] - s1, q[:, None] - s2
    h1 = s1 - s0
    f01 = (y1 - y0) / h1
    f001, f011 = (f01 - d0) / h1, (d1 - f01) / h1
    f0011 = (f011 - f001) / h1
    out = y0 + w0 * (d0 + w0 * (f001 + w1 * f0011))  # the cubic through s0, s1
    if quintic.any():
        h2, h02 = np.where(quintic[:, None], s2 - s1, 1.0), np.where(quintic[:, None], s2 - s0, 1.0)
        f12 = (y2 - y1) / h2
        f112, f122 = (f12 - d1) / h2, (d2 - f12) / h2
        f0112, f1122 = (f112 - f011) / h02, (f122 - f112) / h2
        f00112, f01122 = (f0112 - f0011) / h02, (f1122 - f0112) / h02
        f001122 = (f01122 - f00112) / h02
        five = y0 + w0 * (d0 + w0 * (f001 + w1 * (f0011 + w1 * (f00112 + w2 * f001122))))
        out = np.where(quintic[:, None], five, out)
    at = np.minimum(np.searchsorted(t, q), k - 1)
    hit = t[at] == q
    out[hit] = y[at[hit]]
    return out


class _StepLog:
    """The continuous state and its derivative at the step ends, turned into samples
    at the ``grid`` times as the run goes (the step ends are dropped once used)."""

    def __init__(self, grid: np.ndarray):
        self.grid = grid
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.dy: list[np.ndarray] = []
        self.done = 0  # grid samples made
        self.blocks: list[np.ndarray] = []

    def add(self, t: float, y: np.ndarray, dy: np.ndarray) -> None:
        self.t.append(t)
        self.y.append(y)
        self.dy.append(dy)
        if len(self.t) >= FLUSH_STEPS:
            self.flush(final=False)

    def flush(self, final: bool) -> None:
        """Make the samples the step ends so far determine (all of them if ``final``)."""
        if not self.t:
            return
        t = np.array(self.t)
        # a sample's step may take its nodes from the next step: wait for it
        last = t[-1] if final else t[-2]
        stop = int(np.searchsorted(self.grid, last, side="right"))
        if stop > self.done:
            q = self.grid[self.done : stop]
            self.blocks.append(dense_samples(t, np.array(self.y), np.array(self.dy), q))
            self.done = stop
        if not final:  # the nodes the next samples may need
            del self.t[:-3], self.y[:-3], self.dy[:-3]

    def samples(self) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
        """(times, states (N, n)) of the grid samples, and the last step end (t, y)."""
        self.flush(final=True)
        n = len(self.y[-1])
        y = np.vstack(self.blocks) if self.blocks else np.empty((0, n))
        return self.grid[: self.done], y, self.t[-1], self.y[-1]


class _ExactLog:
    """The Diagram's continuous state (and a sampled controller's commands in force)
    recorded at the log times, where the engine ends a step, and at the last step
    end (a run that stops)."""

    def __init__(self, loop, root, sampled: bool):
        self.root, self.sampled = root, sampled
        self.controller = loop.controller
        self.controller_context = loop.controller.GetMyContextFromRoot(root) if sampled else None
        # a state estimator's estimate of the last sample (what the controller read)
        names = {system.get_name() for system in loop.diagram.GetSystems()}
        est = "estimator" in names
        self.estimator = loop.diagram.GetSubsystemByName("estimator") if est else None
        self.estimator_context = (
            self.estimator.GetMyContextFromRoot(root) if self.estimator is not None else None
        )
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.held: list[dict[str, np.ndarray]] = []
        self.last: tuple | None = None

    def _now(self) -> tuple:
        held = self.controller.held_commands(self.controller_context) if self.sampled else None
        if self.estimator is not None:
            held["z_hat"] = self.estimator.estimate(self.estimator_context)
        return self.root.get_time(), self.root.get_continuous_state_vector().CopyToVector(), held

    def step_end(self) -> None:
        self.last = self._now()

    def record(self, t_log: float | None = None) -> None:
        t, y, held = self._now()
        self.t.append(t if t_log is None else t_log)
        self.y.append(y)
        self.held.append(held)

    def samples(self) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray] | None]:
        """(times, states (N, n), the commands in force (name -> (rows, N)) or None),
        the last step end appended if the run stopped after the last log time."""
        if self.last is not None and (not self.t or self.last[0] > self.t[-1] + 1e-12):
            self.t.append(self.last[0])
            self.y.append(self.last[1])
            self.held.append(self.last[2])
        times, states = np.array(self.t), np.vstack(self.y)
        if not self.sampled:
            return times, states, None
        held = {k: np.array([h[k] for h in self.held]).T for k in self.held[0]}
        return times, states, held


def _state_slices(loop) -> dict[str, slice]:
    """Where the plant's and the controller's states sit in the Diagram's state."""
    slices, start = {}, 0
    for system in loop.diagram.GetSystems():
        size = system.num_continuous_states()
        slices[system.get_name()] = slice(start, start + size)
        start += size
    return slices


def run_diagram(scenario: Scenario, progress: bool = False) -> RawRun:
    """Integrate ``scenario``'s Diagram; stop at the first guard that trips."""
    sc = scenario
    loop = build_closed_loop(sc.closed_loop_config(), with_loggers=False)
    simulator = Simulator(loop.diagram)
    scheme = sc.integrator["scheme"]
    integrator = ResetIntegratorFromFlags(simulator, scheme, sc.integrator["max_step"])
    if scheme not in FIXED_STEP_SCHEMES:
        integrator.set_target_accuracy(sc.integrator["accuracy"])
        if sc.guards["min_step_s"] > 0:
            integrator.set_requested_minimum_step_size(sc.guards["min_step_s"])
            integrator.set_throw_on_minimum_step_size_violation(True)
    guards = Guards(sc)
    report = Progress(sc, progress, guards.elapsed)
    root = simulator.get_context()
    plant_context = loop.plant.GetMyContextFromRoot(root)
    plant_x = loop.plant.GetOutputPort("x")
    derivatives = loop.diagram.EvalTimeDerivatives
    samples = int(np.floor(sc.duration / sc.log_period * (1 + 1e-12))) + 1
    grid = sc.log_period * np.arange(samples)
    # discrete updates (a sampled controller, sensor noise, held turbulence) make the
    # loop's derivative jump: the log samples are then states at the exact log times
    exact = root.num_discrete_state_groups() > 0
    log = _StepLog(grid)  # those up to the stop are made
    at_times = _ExactLog(loop, root, sc.control is not None)
    reason: list[str] = []

    def monitor(root_context) -> EventStatus:
        t = root_context.get_time()
        report(t)
        if exact:
            at_times.step_end()
        else:
            log.add(
                t,
                root_context.get_continuous_state_vector().CopyToVector(),
                derivatives(root_context).CopyToVector(),  # from the cache: RK5's last stage
            )
        why = guards.check(t, plant_x.Eval(plant_context))
        if why is None:
            return EventStatus.Succeeded()
        reason.append(why)
        return EventStatus.ReachedTermination(loop.diagram, why)

    simulator.set_monitor(monitor)  # also called once by Initialize, at t = 0
    guards.start()
    start = time.perf_counter()
    try:
        simulator.Initialize()
        if not reason and exact:  # steps end at every log time and at every update
            at_times.record()
            ends = grid[1:] if grid[-1] >= sc.duration - 1e-12 else [*grid[1:], sc.duration]
            switch = loop.controller.switch_just_after if sc.control is not None else None
            sample = at_times.estimator.sample_just_after if at_times.estimator else None
            for t_log in ends:
                # a command switching at the log time up to rounding is in force there
                # (and a sample's estimate recorded)
                late = switch(t_log) if switch is not None else None
                if sample is not None and (later := sample(t_log)) is not None:
                    late = later if late is None else max(late, later)
                simulator.AdvanceTo(t_log if late is None else late)
                if reason:
                    break
                # the updates due now (the command switched at t_k + d is in force at
                # t_k + d); the next step would make them at the same time anyway
                simulator.AdvancePendingEvents()
                at_times.record(t_log)
        elif not reason:  # a start outside the envelope is not integrated at all
            simulator.AdvanceTo(sc.duration)
    except RuntimeError as exc:
        if "minimum" not in str(exc).lower():
            raise
        reason.append(guards.step_collapsed(root.get_time()))
    held = None
    if exact:
        times, states, held = at_times.samples()
    else:
        times, states, t_end, state_end = log.samples()
        if t_end > (times[-1] if times.size else -np.inf) + 1e-12:  # the end, always
            times, states = np.append(times, t_end), np.vstack([states, state_end])
    parts = _state_slices(loop)
    z = states[:, parts[loop.plant.get_name()]].T
    x = mapped_numeric(plant_functions(sc.problem)["x_of_z"], z.shape[1])(
        z, sc.plant_params.vector()
    )[0].reshape(36, -1)
    xi = states[:, parts[loop.controller.get_name()]].T if sc.robust.any else None
    lag = parts.get("rotors", slice(0, 0))  # a lagged vehicle's rotor thrusts
    motors = states[:, lag].T if lag.stop > lag.start else None
    if held is not None and "z_hat" in held:  # the estimate as a state (x_hat)
        zh = held.pop("z_hat")
        held["x_hat"] = mapped_numeric(plant_functions(sc.problem)["x_of_z"], zh.shape[1])(
            zh, sc.controller_params.vector()
        )[0].reshape(36, -1)
    first, why = guards.first_violation(times, x, wall=False)  # between the step ends
    if why is not None and first < len(times) - 1:
        keep = first + 1
        times, x = times[:keep], x[:, :keep]
        xi = None if xi is None else xi[:, :keep]
        motors = None if motors is None else motors[:, :keep]
        held = None if held is None else {k: v[:, :keep] for k, v in held.items()}
        reason.insert(0, why)
    wall = time.perf_counter() - start
    report.done()
    stats = {
        "integrator": scheme,
        "integrator_accuracy": sc.integrator["accuracy"],
        "steps": int(integrator.get_num_steps_taken()),
        "derivative_evaluations": int(integrator.get_num_derivative_evaluations()),
    }
    return RawRun(times, x, wall, stats, reason[0] if reason else None, xi, motors, held)
