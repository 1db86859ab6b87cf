"""The guards that stop a run which leaves the physical envelope or its time budget.

Every engine checks the guards along the run (the Diagram engine after every
integrator step with ``check``, the fused engine on every logged sample of a chunk
with ``first_violation``) and stops at the first reason, which names the quantity,
its value, the limit (the scenario key) and the time. The limits are the
scenario's ``guards``. With ``obstacles``, a body closer to a box than
``guards.min_clearance_m`` stops the run too (``rodlift_drake.obstacles``: the exact
signed distance, naming the body, the box and the time).
"""

from __future__ import annotations

import time

import numpy as np

from rodlift_drake.model.functions import (
    envelope_function,
    mapped_numeric,
    reference_jet_function,
)
from rodlift_drake.model.native import NumericFunction
from rodlift_drake.model.problems import problem_of
from rodlift_drake.scenario import Scenario


class Guards:
    """The checks of one run; ``start()`` begins its wall-clock budget."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.limits = scenario.guards
        self._pv = scenario.plant_params.vector()
        self._alignment_domain = problem_of(scenario.problem).alignment_domain
        self._envelope = envelope_function(scenario.problem)
        # the per-step check's evaluators: bound buffers, outputs as views (read at once)
        self._one = NumericFunction(self._envelope, constants={2: self._pv}, views=True).fast
        family = scenario.reference.family_vector()
        self._jet_of_time = (
            NumericFunction(
                reference_jet_function(scenario.problem), constants={1: family}, views=True
            ).fast
            if family is not None
            else None
        )
        lim = self.limits
        self._bounds = (
            lim["max_position_error_m"],
            lim["max_speed_m_s"],
            lim["max_body_rate_rad_s"],
            lim["min_alignment"] if self._alignment_domain else -np.inf,
        )
        self._min_clearance = lim["min_clearance_m"]
        self._started = time.perf_counter()

    def start(self) -> None:
        self._started = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self._started

    def check_wall(self, t: float) -> str | None:
        limit = self.limits["max_wall_s"]
        if self.elapsed() > limit:
            return (
                f"the run used up its wall-clock budget guards.max_wall_s = {limit:g} s "
                f"at t = {t:.6g} s of {self.scenario.duration:g} s"
            )
        return None

    def check(self, t: float, x: np.ndarray) -> str | None:
        """The reason to stop at (t, x), or None (after every step: kept cheap)."""
        sc, x = self.scenario, np.ravel(x)
        if np.isfinite(x).all():
            jet = (
                self._jet_of_time(t)[0]
                if self._jet_of_time is not None
                else sc.reference.jet_vector(sc.problem, t)
            )
            error, speed, rate, rtn = self._one(x, jet)[0]
            max_error, max_speed, max_rate, min_rtn = self._bounds
            if error <= max_error and speed <= max_speed and rate <= max_rate and rtn >= min_rtn:
                if sc.obstacles is not None:  # a bound first: the exact distance only near a box
                    hit = sc.obstacles.first_collision(np.array([t]), x, self._min_clearance)[1]
                    if hit is not None:
                        return hit
                return self.check_wall(t)
        return self.first_violation(np.array([t]), np.asarray(x).reshape(36, 1))[1]

    def first_violation(
        self, times: np.ndarray, x: np.ndarray, wall: bool = True
    ) -> tuple[int, str | None]:
        """The first sample of x (36, N) at ``times`` where a guard trips, and why;
        (N, None) if none does. ``wall``: also the wall-clock budget (at the last
        sample)."""
        sc, lim = self.scenario, self.limits
        n = len(times)
        finite = np.all(np.isfinite(x), axis=0)
        jets = sc.reference.jet_matrix(sc.problem, times)
        env = mapped_numeric(self._envelope, n)(np.where(finite, x, 0.0), jets, self._pv)[0]
        error, speed, rate, rtn = env.reshape(4, n)
        tests = [
            (~finite, lambda i: f"the state became non-finite at t = {times[i]:.6g} s"),
            (
                ~(error <= lim["max_position_error_m"]),
                lambda i: (
                    f"the tracked point is {error[i]:.4g} m from its reference at "
                    f"t = {times[i]:.6g} s, beyond guards.max_position_error_m = "
                    f"{lim['max_position_error_m']:g}"
                ),
            ),
            (
                ~(speed <= lim["max_speed_m_s"]),
                lambda i: (
                    f"a body moves at {speed[i]:.4g} m/s at t = {times[i]:.6g} s, beyond "
                    f"guards.max_speed_m_s = {lim['max_speed_m_s']:g}"
                ),
            ),
            (
                ~(rate <= lim["max_body_rate_rad_s"]),
                lambda i: (
                    f"a body turns at {rate[i]:.4g} rad/s at t = {times[i]:.6g} s, beyond "
                    f"guards.max_body_rate_rad_s = {lim['max_body_rate_rad_s']:g}"
                ),
            ),
        ]
        if self._alignment_domain:
            tests.append(
                (
                    ~(rtn >= lim["min_alignment"]),
                    lambda i: (
                        f"r^T n = {rtn[i]:.4g} fell below guards.min_alignment = "
                        f"{lim['min_alignment']:g} at t = {times[i]:.6g} s: the angle between the "
                        "rod axis and the UAV thrust axis leaves the controller's domain "
                        "r^T n > 0, where U^cl (56) is defined"
                    ),
                )
            )
        first, why = n, None
        for mask, message in tests:
            hits = np.flatnonzero(mask)
            if hits.size and hits[0] < first:
                first, why = int(hits[0]), message(int(hits[0]))
        if sc.obstacles is not None:
            k, hit = sc.obstacles.first_collision(
                times[:first], np.where(finite, x, 0.0)[:, :first], self._min_clearance
            )
            if hit is not None:
                first, why = k, hit
        if why is None and n and wall:
            used_up = self.check_wall(float(times[-1]))
            if used_up is not None:
                return n - 1, used_up
        return first, why

    def step_collapsed(self, t: float) -> str:
        return (
            f"the integrator's step collapsed below guards.min_step_s = "
            f"{self.limits['min_step_s']:g} s at t = {t:.6g} s: the closed loop diverges or "
            "is too stiff for this scheme"
        )
