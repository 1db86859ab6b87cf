# Hover variant of paper_slung.yaml (Problem 2): the constant reference is the paper
# reference's initial point, p* = p*(0) = (2, 0, 0.4). Its four equilibria (rod along
# +-a/|a|, UAV along +-q/|q|) are what `rodlift stability` analyses (Theorem 21).
# With the figure's parameter mismatch: the controller believes m_c = 0.9 m,
# j_c = 0.8 j.
name: hover_slung
problem: slung
duration: 30.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.9
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}   # 0.9 m, 0.8 j
laws: {uav_attitude: pd, rod_axis: pd}   # the authors' choice; backstepping is the alternative
# gains: the authors' values (docs: theory/control); override any of them here
reference:
  type: hover
  position: [2.0, 0.0, 0.4]
initial_state: {type: paper}      # x(0) = (0, I, l e3, I, 0, 0, 0, 0): a 2 m step to the hover point
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
guards: {min_alignment: 0.05}    # stop if r^T n < 0.05 (U^cl of (56) undefined at 0)
