"""Linearization and stability of the closed loop (Theorems 14, 16, 21).

- ``loops``: the closed loop in transformed coordinates (the paper's Y(y, v_cl),
  the plant pushed through f) and on the plant's internal state, CasADi;
- ``linearization``: Drake ``Linearize`` / ``FirstOrderTaylorApproximation`` of the
  closed-loop Diagram, the Diagram converted once to AutoDiffXd, a ported copy
  (input perturbation, output y) for B, C, D;
- ``quotient``: the neutral directions (quaternion norms, rod spin, UAV yaw), the
  tangent space of Y, the reduction of A to the 14-dimensional quotient;
- ``equilibria``: the four hover equilibria from the flatness maps, Newton on the
  quotient under parameter mismatch;
- ``floquet``: periodic orbits by multiple shooting, Floquet multipliers, the
  Drake-Diagram monodromy and a nonlinear perturbation cross-check;
- ``report``: python-control verdicts, stability.json, poles.png, .npz models;
- ``stability``: ``from rodlift_drake.analysis.stability import stability``,
  the Python entry point; ``cli``: ``rodlift stability``.
"""
