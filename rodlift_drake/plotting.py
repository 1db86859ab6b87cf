"""Figures like the paper's Figs. 8 and 9, panels (a)-(f):
(a) 3-D trajectory of rod and UAV with the desired one overlaid; (b) distances
d_X (14) and d_Y; (c) tracked-point error components; (d) rod and UAV attitude
errors in degrees; (e) thrust and internal force in the rod frame r^T T;
(f) UAV torque and (problem 1) joint torque.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rodlift_drake.model.problems import problem_of  # noqa: E402

if TYPE_CHECKING:
    from rodlift_drake.result import SimulationResult


def plot_result(result: SimulationResult, path: str | Path) -> None:
    """Write the six-panel figure of ``result`` to ``path`` (PNG); with robust parts,
    two more panels: (g) the estimates over their true values, (h) the integrals;
    with a vehicle, a row more: the rotors' commands and thrusts within their limits,
    and the joint torque (problem 1) or the share of the run at a limit."""
    sc, t, logs = result.scenario, result.times, result.logs
    x = logs["x"]
    problem = sc.problem
    rows = 3 + int(sc.robust.any) + int(sc.vehicle is not None)
    fig = plt.figure(figsize=(13, 14 * rows / 3))
    prob = problem_of(problem)
    fig.suptitle(f"{sc.name}: {prob.title} (Problem {prob.number})")
    ax = fig.add_subplot(rows, 2, 1, projection="3d")
    ax.plot(*x[0:3], label="rod p", color="tab:blue")
    ax.plot(*x[12:15], label="UAV P", color="tab:red")
    ref = np.array([sc.reference.jets(tt, 0)[0][0] for tt in t]).T
    ax.plot(*ref, "--", color="k", alpha=0.5, label="desired p*")
    tracked_star = logs["y_star"][0:3]
    ax.plot(
        *tracked_star,
        ":",
        color="tab:green",
        alpha=0.7,
        label="desired tracked point (controller's)",
    )
    for i in np.linspace(0, len(t) - 1, 12).astype(int):
        ax.plot(*np.c_[x[0:3, i], x[12:15, i]], color="0.3", lw=1.5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("(a) trajectory (rod segments every 1/12 of the run)")
    ax.legend(fontsize=7)

    ax = fig.add_subplot(rows, 2, 2)
    ax.semilogy(t, np.maximum(logs["distance_x"], 1e-16), label=r"$d_{X/\sim}([x],[x]^*_{++})$")
    ax.semilogy(t, np.maximum(logs["distance_y"], 1e-16), label=r"$d_Y(y, y^*_{++})$")
    ax.set_title("(b) distance to the equilibrium trajectory")
    ax.set_xlabel("t [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()

    ax = fig.add_subplot(rows, 2, 3)
    for i, c in enumerate("xyz"):
        ax.plot(t, logs["position_error"][i], label=c)
    what = problem_of(problem).tracked_point_tex
    ax.set_title(f"(c) position error of {what} [m]")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend()

    ax = fig.add_subplot(rows, 2, 4)
    ax.semilogy(t, np.maximum(logs["rod_attitude_error_deg"], 1e-12), label="rod axis")
    ax.semilogy(t, np.maximum(logs["uav_attitude_error_deg"], 1e-12), label="UAV axis")
    ax.set_title("(d) attitude errors [deg]")
    ax.set_xlabel("t [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()

    ax = fig.add_subplot(rows, 2, 5)
    ax.plot(t, logs["u"][0], label="thrust U [N]", color="k")
    rods = x[3:12].reshape(3, 3, -1)
    tension_rod = np.einsum("jin,jn->in", rods, logs["tension"])
    for i, c in enumerate("xyz"):
        ax.plot(t, tension_rod[i], label=f"$(r^T T)_{c}$ [N]")
    ax.set_title("(e) thrust and internal force (rod frame)")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)

    ax = fig.add_subplot(rows, 2, 6)
    for i, entry in enumerate(problem_of(problem).inputs[1:], start=1):  # every torque
        style = "-" if i < 4 else "--"  # the UAV's, then the joint's
        ax.plot(t, logs["u"][i], style, label=f"${entry.tex}$")
    ax.set_title("(f) torques [N m]")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    if sc.robust.any:
        _robust_panels(fig, result, rows)
    if sc.vehicle is not None:
        _vehicle_panels(fig, result, rows)
    fig.tight_layout(rect=(0, 0, 1, 0.985))  # room for the title
    fig.savefig(path, dpi=90, format="png")
    plt.close(fig)


def _vehicle_panels(fig, result: SimulationResult, rows: int) -> None:
    sc, t, logs = result.scenario, result.times, result.logs
    veh = sc.vehicle
    ax = fig.add_subplot(rows, 2, 2 * rows - 1)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red")
    for i in range(4):
        ax.plot(t, logs["rotor_thrust"][i], color=colors[i], label=f"rotor {i + 1}")
        ax.plot(t, logs["rotor_command"][i], ":", color=colors[i], alpha=0.7)
    for limit in (veh.thrust_min_N, veh.thrust_max_N):
        ax.axhline(limit, ls="--", color="k", alpha=0.6)
    ax.set_title("rotor thrusts (solid) and commands (dotted), limits dashed [N]")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    ax = fig.add_subplot(rows, 2, 2 * rows)
    if problem_of(sc.problem).has_joint_torque:
        for i, c in enumerate("xyz"):
            ax.plot(t, logs["u_applied"][4 + i], label=rf"$\tau_{{m,{c}}}$")
        for sign in (-1, 1):
            ax.axhline(sign * veh.joint_torque_max_Nm, ls="--", color="k", alpha=0.6)
        ax.set_title("joint torque applied (limits dashed) [N m]")
        ax.legend(fontsize=8)
    else:
        ax.plot(t, logs["saturated"][0], drawstyle="steps-post", color="tab:red")
        ax.set_ylim(-0.1, 1.1)
        ax.set_title("allocation at a limit (1) or not (0)")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)


def _robust_panels(fig, result: SimulationResult, rows: int) -> None:
    from rodlift_drake.model.plant import flat_output_offset
    from rodlift_drake.model.problems import problem_of
    from rodlift_drake.model.robust import ROBUST_FIELDS, state_layout

    sc, t, logs = result.scenario, result.times, result.logs
    ax = fig.add_subplot(rows, 2, 7)
    if "estimated_m" in logs:
        true, prior = sc.plant_params, sc.controller_params
        ax.plot(t, logs["estimated_m"][0] / true.m, label=r"$\hat m / m$", color="tab:purple")
        ax.axhline(prior.m / true.m, ls=":", color="tab:purple", alpha=0.6, label="prior $m_c/m$")
        ax.plot(t, logs["estimated_M"][0] / true.M, label=r"$\hat M / M$", color="tab:olive")
        if prior.M != true.M:
            ax.axhline(
                prior.M / true.M, ls=":", color="tab:olive", alpha=0.6, label="prior $M_c/M$"
            )
        if "estimated_k" in logs:  # problem 2's offset k = jxy/(l m)
            k, k_c = (flat_output_offset(c.m, c.jxy, c.l) for c in (true, prior))
            ax.plot(t, logs["estimated_k"][0] / k, label=r"$\hat k / k$", color="tab:cyan")
            ax.axhline(k_c / k, ls=":", color="tab:cyan", alpha=0.6, label="prior $k_c/k$")
        ax.axhline(1.0, ls="--", color="k", alpha=0.6, label="truth")
        ax.legend(fontsize=8, ncol=2)
    else:
        ax.text(0.5, 0.5, "no estimation", ha="center", va="center", transform=ax.transAxes)
    ax.set_title("(g) the estimates the controller uses, over the true values")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    ax = fig.add_subplot(rows, 2, 8)
    # the observers' estimates d_hat = L (s - chi), s the velocity block of y (z_p) and
    # the rod's w (z_r)
    blocks = problem_of(sc.problem).blocks
    gains = dict(zip(ROBUST_FIELDS, sc.robust_gains, strict=True))
    for name, (a, b) in state_layout(sc.problem, sc.robust).items():
        if name in ("z_p", "z_r"):
            at = 3 * blocks.index(blocks[1] if name == "z_p" else "w")
            bandwidth = gains["integral.bandwidth" if name == "z_p" else "integral.rod_bandwidth"]
            d_hat = bandwidth * (logs["y"][at : at + 3] - logs["xi"][a:b])
            for j, c in enumerate("xyz"):
                ax.plot(t, d_hat[j], label=f"{name}: $\\hat d_{c}$")
    ax.set_title("(h) observers' disturbance estimates (z_p [m/s2], z_r [rad/s2])")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    if sc.robust.integral:
        ax.legend(fontsize=8)
