# The robust controller on a real carrier: the paper's Sec. 7 scenario (problem 1) with
# the figure's parameter mismatch (the controller believes m_c = 0.9 m, j_c = 0.8 j),
# both robust parts on, flown by the 1.7 kg carrier preset (four 8.5 N rotors, a 30 ms
# motor lag, a 2 N m joint motor). It holds without them (1.20 mm over the last 2 s);
# two changes to the controller bring it to 0.080 mm, 10 times the ideal vehicle's
# with the same gains (0.0079 mm; docs: guides/vehicle, "Motor lag and its
# compensation"):
# - thrust_feedback 5: the lag compensation also feeds back the rotors' measured thrust
#   error, so that what its model-based lead mispredicts (the estimate m_hat is wrong
#   early on, the rod inertia always) is divided by 6;
# - a stiffer UAV attitude loop (kp 6, kd sqrt(12) instead of 3, sqrt(6)): the paper's
#   rate loop, 2.4 1/s, turns a rotor wrench error of a few mN m into degrees of tilt.
name: vehicle_manipulator_robust
problem: manipulator
engine: fused                     # the whole loop as one compiled function (same results as the Diagram)
duration: 20.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.5
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}   # 0.9 m, 0.8 j
laws: {uav_attitude: backstepping, rod_axis: backstepping, cascade: true}
gains:                            # the authors' values except the UAV attitude's rate loop
  uav_attitude: {kp: 6.0, kd: 3.4641016151377544}   # kd = sqrt(2 kp), as the authors' pair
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
vehicle:
  preset: carrier_1_7kg           # 8.5 N rotors (T/W 2.04), 30 ms motor lag, 2 N m joint
  thrust_feedback: 5.0
