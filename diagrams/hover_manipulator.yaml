# Hover variant of paper_manipulator.yaml (Problem 1): the constant reference is the
# paper reference's initial point, p* = p*(0) = (2, 0, 0.4), r* = r*(0) = (0, 2/sqrt 7,
# sqrt(3/7)) (the printed r* at t = 0, 49.1 deg from vertical). Its four equilibria
# (UAV upright/inverted, rod along +r*/-r*) are what `rodlift stability` analyses
# (Theorems 14, 16). With the figure's parameter mismatch: the
# controller believes m_c = 0.9 m, j_c = 0.8 j.
name: hover_manipulator
problem: manipulator
duration: 20.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.5
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}   # 0.9 m, 0.8 j
laws: {uav_attitude: backstepping, rod_axis: backstepping, cascade: true}
# gains: the authors' values (docs: theory/control); override any of them here
reference:
  type: hover
  position: [2.0, 0.0, 0.4]
  axis: [0.0, 0.7559289460184544, 0.6546536707079771]
initial_state: {type: paper}      # x(0) = (0, I, l e3, I, 0, 0, 0, 0): a 2 m step to the hover point
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
