# Paper Sec. 7, Fig. 9 scenario for the UAV-slung-manipulator (Problem 2), without
# parameter mismatch: plant and controller share the paper's constants.
name: paper_slung_nominal
problem: slung
duration: 30.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.9
laws: {uav_attitude: pd, rod_axis: pd}   # the authors' choice; backstepping is the alternative
# gains: the authors' values (docs: theory/control); override any of them here, e.g.
# gains: {position: {kp: 1.5}}
reference:
  type: paper                     # printed formula: 8 s circle, 4 s vertical oscillation
  radius: 2.0
  height: 0.2
  z_amplitude: 0.2
  period: 8.0
  z_period: 4.0
initial_state: {type: paper}      # x(0) = (0, I, l e3, I, 0, 0, 0, 0)
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
guards: {min_alignment: 0.05}    # stop if r^T n < 0.05 (U^cl of (56) undefined at 0)
