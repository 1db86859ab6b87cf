# Paper Sec. 7, Fig. 8 scenario (problem 1) with the figure's parameter mismatch
# (the controller believes m_c = 0.9 m, j_c = 0.8 j) and both robust parts on:
# disturbance observers on the position loop and the rod's angular velocity (integral
# action that keeps the paper's poles), and the masses m, M estimated from the bodies'
# own equations (filtered regressors), used by every block. The paper's controller
# misses by 12.5 cm and 19.5 deg here (paper_manipulator.yaml); this one by 0.011 mm
# and 0.0028 deg (docs: theory/robust).
name: paper_manipulator_robust
problem: manipulator
engine: fused                     # the whole loop as one compiled function (same results as the Diagram)
duration: 20.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.5
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}   # 0.9 m, 0.8 j
laws: {uav_attitude: backstepping, rod_axis: backstepping, cascade: true}
# gains: the authors' values (docs: theory/control); override any of them here, e.g.
# gains: {position: {kp: 1.5}}
reference:
  type: paper                     # printed formula: 8 s circle, 4 s vertical oscillation
  radius: 2.0
  height: 0.2
  z_amplitude: 0.2
  period: 8.0
  z_period: 4.0
  tilt_deg: 49.1066053508691      # = arccos(sqrt(3/7)): the printed (2/sqrt 7)(..., cos(pi/6))
initial_state: {type: paper}      # x(0) = (0, I, l e3, I, 0, 0, 0, 0)
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
robust: {integral: true, estimation: true}   # gains: the defaults (docs: reference/scenario)
