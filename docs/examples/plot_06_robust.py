"""
The robust controller under the paper's mismatch
=================================================

The paper's Fig. 8 mismatch (the controller believes 0.9 times the rod's mass and
0.8 times its inertias) leaves the paper's controller (with the authors' laws and
gains, :doc:`/reference/bibliography`) 12.5 cm and 19.5 deg off. The
``robust`` section adds disturbance observers (``integral``) and online estimates
of the masses m and M from filtered regressors (``estimation``), which every block
then uses
(:doc:`/theory/robust`). Both runs use the fused engine (:doc:`/guides/engines`).
"""

# %%
# Three runs of the shipped mismatch scenario
# -------------------------------------------
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import rodlift_drake
from rodlift_drake.scenario import load_scenario

base = load_scenario(
    Path(rodlift_drake.__file__).parents[1] / "diagrams" / "paper_manipulator.yaml"
).resolved
runs = {}
for label, robust in (
    ("paper's controller", {}),
    ("integral", {"integral": True}),
    ("integral + estimate", {"integral": True, "estimation": True}),
):
    runs[label] = rodlift_drake.simulate({**base, "robust": robust}, engine="fused")
    s = runs[label].summary
    print(
        f"{label:20s} centre of mass {1e3 * s['position_error_tail_max_m']:7.2f} mm, "
        f"rod axis {s['rod_attitude_error_tail_max_deg']:6.3f} deg, "
        f"estimated m {s.get('estimated_m', float('nan')):.5f} kg"
    )

# %%
# The errors and the estimate
# ---------------------------
fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(13, 3.6))
for label, res in runs.items():
    ax1.semilogy(res.times, np.ravel(res.logs["position_error_norm"]), label=label)
    ax2.semilogy(res.times, np.ravel(res.logs["rod_attitude_error_deg"]), label=label)
est = runs["integral + estimate"]
ax3.plot(est.times, est.logs["estimated_m"][0], color="tab:purple", label=r"$\hat m$")
ax3.axhline(0.3, ls="--", color="k", label="true m")
ax3.axhline(0.27, ls=":", color="0.4", label="prior")
ax1.set_title("centre-of-mass error [m]")
ax2.set_title("rod axis error [deg]")
ax3.set_title("the rod mass the controller uses [kg]")
for ax in (ax1, ax2, ax3):
    ax.set_xlabel("t [s]")
    ax.grid(True, which="both", alpha=0.3)
ax1.legend(fontsize=8)
ax3.legend(fontsize=8)
fig.tight_layout()
