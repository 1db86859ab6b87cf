# Vehicle limits, problem 1: the smallest rotor thrust, hence thrust-to-weight ratio T/W
# = 4 thrust_max / ((m + M) g) with m + M = 1.7 kg, at which the robust controller under
# the paper's mismatch (m_c = 0.9 m, j_c = 0.8 j; integral and estimation on; thrust feedback 5 and
# the stiffer UAV attitude loop of vehicle_manipulator_robust.yaml, its base) still
# tracks the paper's reference (20 s) within 1 cm for the centre of mass and 1 deg for
# the rod axis over the last 2 s. The vehicle is the carrier_1_7kg preset (30 ms motor
# lag, lag compensation on) with thrust_max_N on a grid that brackets the edge; below
# the reference's demand (the most loaded rotor at the worst yaw) the check refuses a
# case before it runs (status error).
name: vehicle_manipulator_robust_thrust
description: >-
  Robust controller, paper's mismatch (problem 1), carrier_1_7kg with the rotors'
  thrust_max_N 6.3-8.5 N; 20 s of the paper's reference.
base: ../vehicle_manipulator_robust.yaml
engine: fused
vary:
  vehicle.rotors.thrust_max_N: {grid: [6.3, 6.4, 6.49, 6.5, 6.51, 6.55, 6.6, 6.7, 6.8, 7, 7.5, 8.5]}
success:
  position_error_tail_max_m: {max: 0.01}
  rod_attitude_error_tail_max_deg: {max: 1}
