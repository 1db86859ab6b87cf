"""``plan.png``: the planned path seen from above (x, y) and from the side (x, z), the
obstacles as their boxes' outlines, and the rod (from the joint along -r e3) and the
UAV's sphere drawn at evenly spaced times."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from rodlift_drake.planning.task import Task  # noqa: E402

#: Poses drawn along the path.
POSES = 24


def plot_plan(
    task: Task, times: np.ndarray, joint: np.ndarray, axis: np.ndarray, path: str | Path
) -> None:
    """Draw the plan (``joint``, ``axis``: (N, 3) along ``times``) into ``path``."""
    fig, axes = plt.subplots(2, 1, figsize=(9, 8), constrained_layout=True)
    tip = joint - task.rod_length * axis
    picks = np.linspace(0, len(times) - 1, POSES).round().astype(int)
    for ax, (i, j), title in zip(
        axes, ((0, 1), (0, 2)), ("from above", "from the side"), strict=True
    ):
        for lo, hi in task.boxes:
            ax.add_patch(
                Rectangle((lo[i], lo[j]), hi[i] - lo[i], hi[j] - lo[j], color="0.6", alpha=0.5)
            )
        ax.plot(joint[:, i], joint[:, j], color="C0", lw=1.5, label="UAV (the joint)")
        for k in picks:
            ax.plot([joint[k, i], tip[k, i]], [joint[k, j], tip[k, j]], color="C1", lw=2)
            ax.add_patch(Circle((joint[k, i], joint[k, j]), task.uav_radius, fill=False, lw=0.5))
        ax.plot([], [], color="C1", lw=2, label="rod")
        names = "xyz"
        ax.set_xlabel(f"{names[i]} [m]")
        ax.set_ylabel(f"{names[j]} [m]")
        ax.set_aspect("equal")
        pts = np.vstack([joint, tip])
        pad = task.uav_radius + 0.3
        ax.set_xlim(pts[:, i].min() - pad, pts[:, i].max() + pad)
        ax.set_ylim(pts[:, j].min() - pad, pts[:, j].max() + pad)
        ax.set_title(f"{task.name}: {title} ({times[-1]:.2f} s)")
        ax.legend(loc="upper right", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


__all__ = ["plot_plan"]
