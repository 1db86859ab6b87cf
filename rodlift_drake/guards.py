"""The guards that stop a run which leaves the physical envelope or its time budget.

Every engine calls ``Guards.check(t, x)`` along the run (the Diagram engine after
every integrator step, the fused engine at every logged sample) and stops at the
first reason it returns; the reason names the quantity, its value, the limit
(the scenario key) and the time. The limits are the scenario's ``guards``.
"""

from __future__ import annotations

import time

import numpy as np

from rodlift_drake.model.functions import envelope_function
from rodlift_drake.model.native import NumericFunction
from rodlift_drake.scenario import Scenario


class Guards:
    """The checks of one run; ``start()`` begins its wall-clock budget."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.limits = scenario.guards
        self._pv = scenario.plant_params.vector()
        self._envelope = NumericFunction(envelope_function(scenario.problem))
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
        """The reason to stop at (t, x), or None."""
        if not np.all(np.isfinite(x)):
            return f"the state became non-finite at t = {t:.6g} s"
        sc, lim = self.scenario, self.limits
        jet = sc.reference.jet_vector(sc.problem, t)
        error, speed, rate, rtn = self._envelope(x, jet, self._pv)[0]
        if not error <= lim["max_position_error_m"]:
            return (
                f"the tracked point is {error:.4g} m from its reference at t = {t:.6g} s, "
                f"beyond guards.max_position_error_m = {lim['max_position_error_m']:g}"
            )
        if not speed <= lim["max_speed_m_s"]:
            return (
                f"a body moves at {speed:.4g} m/s at t = {t:.6g} s, beyond "
                f"guards.max_speed_m_s = {lim['max_speed_m_s']:g}"
            )
        if not rate <= lim["max_body_rate_rad_s"]:
            return (
                f"a body turns at {rate:.4g} rad/s at t = {t:.6g} s, beyond "
                f"guards.max_body_rate_rad_s = {lim['max_body_rate_rad_s']:g}"
            )
        if sc.problem == "slung" and not rtn >= lim["min_alignment"]:
            return (
                f"r^T n = {rtn:.4g} fell below guards.min_alignment = {lim['min_alignment']:g} "
                f"at t = {t:.6g} s: the rod axis is nearly orthogonal to the UAV thrust axis, "
                "where U^cl (56) is undefined"
            )
        return self.check_wall(t)

    def step_collapsed(self, t: float) -> str:
        return (
            f"the integrator's step collapsed below guards.min_step_s = "
            f"{self.limits['min_step_s']:g} s at t = {t:.6g} s: the closed loop diverges or "
            "is too stiff for this scheme"
        )
