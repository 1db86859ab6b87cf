# Hover variant of paper_slung_nominal.yaml (Problem 2): the constant reference is the paper
# reference's initial point, p* = p*(0) = (2, 0, 0.4). Its four equilibria (rod along
# +-a/|a|, UAV along +-q/|q|) are what `rodlift stability` analyses (Theorem 21).
# Without parameter mismatch.
name: hover_slung_nominal
problem: slung
duration: 30.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.9
laws: {uav_attitude: pd, rod_axis: pd}   # the authors' choice; backstepping is the alternative
# gains: the authors' values (docs: theory/control); override any of them here
reference:
  type: hover
  position: [2.0, 0.0, 0.4]
initial_state: {type: paper}      # x(0) = (0, I, l e3, I, 0, 0, 0, 0): a 2 m step to the hover point
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
guards: {min_alignment: 0.05}    # stop if r^T n < 0.05 (U^cl of (56) undefined at 0)
