"""What a run returns: ``SimulationResult`` (the scenario, the log grid, every logged
quantity, the summary) and the names of the logged columns (``log_labels``), the
layout of ``log.csv``. Plotting, animation and the output files read runs through
this module alone."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from rodlift_drake.model.problems import problem_of
from rodlift_drake.model.robust import OFF, RobustSpec
from rodlift_drake.model.robust import state_labels as robust_state_labels

if TYPE_CHECKING:
    from rodlift_drake.scenario import Scenario

__all__ = ["SimulationResult", "estimate_names", "log_labels"]


@dataclass
class SimulationResult:
    scenario: Scenario
    times: np.ndarray
    logs: dict[str, np.ndarray]  # each (rows, len(times))
    summary: dict[str, Any]
    files: list[str] = dataclasses.field(default_factory=list)  # written, relative to out_dir

    def labels(self) -> dict[str, list[str]]:
        """The names of this run's logged columns (``log_labels`` of its scenario)."""
        sc = self.scenario
        return log_labels(
            sc.problem,
            sc.robust,
            sc.vehicle is not None,
            sensors=sc.sensors is not None,
            wind=sc.wind is not None,
            estimator=sc.estimator is not None,
        )

    def columns(self) -> tuple[list[str], np.ndarray]:
        """CSV header and data (rows = samples), the layout of ``log.csv``."""
        names, blocks = ["t"], [self.times[None, :]]
        for key, labels in self.labels().items():
            if key not in self.logs:  # a summary-only run keeps x and the errors
                continue
            names += labels
            blocks.append(self.logs[key].reshape(len(labels), -1))
        return names, np.vstack(blocks).T

    def column(self, name: str) -> np.ndarray:
        """One column of ``log.csv`` by its name (``"t"``, ``"p_x"``, ``"U"``,
        ``"y.r_z"``, ``"estimated_m"``, ...), as a 1-D array over ``times``."""
        if name == "t":
            return self.times
        for key, labels in self.labels().items():
            if name in labels:
                if key not in self.logs:
                    raise KeyError(f"{name!r} ({key}) was not kept by this run")
                return self.logs[key].reshape(len(labels), -1)[labels.index(name)]
        raise KeyError(f"no log column {name!r}; see SimulationResult.labels()")


def _xyz(prefix: str) -> list[str]:
    return [f"{prefix}_{c}" for c in "xyz"]


def _mat(prefix: str) -> list[str]:
    return [f"{prefix}_{i}{j}" for i in range(1, 4) for j in range(1, 4)]


def estimate_names(problem: str, robust: RobustSpec) -> list[str]:
    """The estimates a run logs and summarizes: with estimation, the rod mass
    (``estimated_m``), the UAV mass (``estimated_M``) and in problem 2 the tracked
    point's offset jxy/(l m) (``estimated_k``)."""
    if not robust.estimation:
        return []
    offset = ["estimated_k"] if problem_of(problem).offset_estimate else []
    return ["estimated_m", "estimated_M", *offset]


def log_labels(
    problem: str,
    robust: RobustSpec = OFF,
    vehicle: bool = False,
    sensors: bool = False,
    wind: bool = False,
    estimator: bool = False,
) -> dict[str, list[str]]:
    """Column names of every logged quantity, in the public layouts (with ``robust``,
    the controller's state xi and the rod mass it estimates; with a ``vehicle``, the
    allocation's rotor commands and the rotors' actual thrusts, in N; with
    ``sensors`` the state the controller measured, ``meas.p_x``, ...; with ``wind``
    the wind velocity ``wind_x``, ``wind_y``, ``wind_z``; with ``estimator`` the
    estimate the controller read at the last sample, ``est.p_x``, ...)."""
    x = (
        _xyz("p")
        + _mat("r")
        + _xyz("P")
        + _mat("R")
        + _xyz("v")
        + _xyz("omega")
        + _xyz("V")
        + _xyz("Omega")
    )
    prob = problem_of(problem)
    u = prob.input_names
    y = [f"y.{c}" for b in prob.blocks for c in _xyz(b)]
    return {
        "x": x,
        "u": u,
        "y": y,
        "y_star": [f"y_star.{c[2:]}" for c in y],
        "error": [f"error.{c[2:]}" for c in y],
        "lyapunov": ["V", "W", "W_stated"],
        "tension": _xyz("T"),
        "position_error": _xyz("position_error"),
        "position_error_norm": ["position_error_norm"],
        "rod_attitude_error_deg": ["rod_attitude_error_deg"],
        "uav_attitude_error_deg": ["uav_attitude_error_deg"],
        "distance_x": ["distance_x"],
        "distance_y": ["distance_y"],
        **({"alignment": ["rTn"]} if prob.alignment_domain else {}),
        **({"xi": [f"xi.{n}" for n in robust_state_labels(problem, robust)]} if robust.any else {}),
        **{name: [name] for name in estimate_names(problem, robust)},
        **(
            {
                "rotor_command": [f"rotor_command_{i}" for i in range(1, 5)],
                "rotor_thrust": [f"rotor_thrust_{i}" for i in range(1, 5)],
            }
            if vehicle
            else {}
        ),
        **({"meas": [f"meas.{c}" for c in x]} if sensors else {}),
        **({"wind": _xyz("wind")} if wind else {}),
        **({"est": [f"est.{c}" for c in x]} if estimator else {}),
    }
