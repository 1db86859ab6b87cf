# Vehicle limits, problem 1: the largest first-order motor lag (the time constant of
# every rotor) at which the robust controller under the paper's mismatch (m_c = 0.9 m,
# j_c = 0.8 j; integral and estimation on; thrust feedback 5 and the stiffer UAV
# attitude loop of vehicle_manipulator_robust.yaml, its base) still tracks the paper's reference (20 s)
# within 1 cm for the centre of mass and 1 deg for the rod axis over the last 2 s. The
# vehicle is the carrier_1_7kg preset (8.5 N rotors, lag compensation on) with
# time_constant_s on a grid that brackets the edge (from 5 ms: the thrust feedback
# needs a lag).
name: vehicle_manipulator_robust_lag
description: >-
  Robust controller, paper's mismatch (problem 1), carrier_1_7kg with the motors'
  time constant 5 ms-0.3 s; 20 s of the paper's reference.
base: ../vehicle_manipulator_robust.yaml
engine: fused
vary:
  vehicle.rotors.time_constant_s: {grid: [0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3]}
success:
  position_error_tail_max_m: {max: 0.01}
  rod_attitude_error_tail_max_deg: {max: 1}
