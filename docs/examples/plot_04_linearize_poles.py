"""
Linearize and read the poles
============================

For a constant (hover) reference the closed loop has four equilibrium classes,
(+,+), (-,+), (+,-) and (-,-); the paper's Theorems 14 and 16 say that only
(+,+) is stable. :func:`rodlift_drake.analysis.stability.stability` linearizes
the closed-loop Drake Diagram at each of them, removes the directions that the
quotient of the state space ignores, and hands the reduced model to
python-control. Below: that call, then the same linearization by hand with
Drake's :func:`~pydrake.systems.primitives.Linearize`.
"""

# %%
# The four equilibria
# -------------------
# The hover point is the paper reference's initial point, with the axis tilted
# 49.1 degrees (the printed r*(0)).
import control
import matplotlib.pyplot as plt
import numpy as np
from pydrake.systems.primitives import Linearize

from rodlift_drake.analysis.stability import stability

scenario = {
    "problem": "manipulator",
    "duration": 20.0,
    "reference": {
        "type": "hover",
        "position": [2.0, 0.0, 0.4],
        "axis": [0.0, 2 / np.sqrt(7), np.sqrt(3 / 7)],
    },
}
report = stability(scenario)
print(report.table())

# %%
# python-control's view
# ---------------------
# ``report.systems`` holds the reduced linear models (14 states) as
# :class:`control.StateSpace` objects, with the input an additive perturbation of
# the plant input u and the output the transformed state y.
sys_pp = report.systems["++"]
print(sys_pp.nstates, "states,", sys_pp.ninputs, "inputs,", sys_pp.noutputs, "outputs")
wn, zeta, poles = control.damp(sys_pp, doprint=False)
for p, z in sorted(zip(poles, zeta, strict=True), key=lambda pz: -pz[0].real)[:4]:
    print(f"pole {p.real:+.4f} {p.imag:+.4f}j   damping {z:.3f}")

fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
for branch, marker in (("++", "o"), ("-+", "s"), ("+-", "^"), ("--", "x")):
    p = report.systems[branch].poles()
    ax.scatter(p.real, p.imag, marker=marker, label=f"({branch[0]},{branch[1]})")
ax.axvline(0.0, color="k", lw=0.8)
ax.set(xlabel="Re", ylabel="Im", title="quotient poles at the four equilibria")
ax.legend()
ax.grid(alpha=0.3)

# %%
# By hand, with Drake's Linearize
# -------------------------------
# :func:`~rodlift_drake.systems.diagram.build_closed_loop` returns the closed-loop
# Diagram; the plant's continuous state is z = (p, q_r, q_R, v, omega, Omega),
# 20 numbers. The (+,+) equilibrium is in the report (``models``), as z.
from rodlift_drake.scenario import load_scenario
from rodlift_drake.systems.diagram import build_closed_loop

loop = build_closed_loop(load_scenario(scenario).closed_loop_config(), with_loggers=False)
context = loop.diagram.CreateDefaultContext()
context.SetContinuousState(report.models["++"]["z"])
linear = Linearize(loop.diagram, context, equilibrium_check_tolerance=1e-8)
eig = np.linalg.eigvals(linear.A())
print("A is", linear.A().shape, "; largest real part of its eigenvalues:", eig.real.max())

# %%
# The 20 x 20 matrix has six more eigenvalues than the quotient model: the two
# quaternion norms, the rod's spin angle and rate, the UAV's yaw angle and rate
# (see :doc:`/theory/stability`). They are 0, except the yaw rate's, which is
# -k_psi = -1:
quotient = report.systems["++"].poles()
extra = [e for e in eig if np.min(np.abs(quotient - e)) > 1e-6]
print("not in the quotient:", np.round(np.sort_complex(np.array(extra)), 6))
plt.show()
