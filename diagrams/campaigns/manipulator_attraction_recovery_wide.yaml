# Problem 1: region of attraction of the recovery law (laws.recovery: true) on the
# 10 x 10 grid of the problem-2 campaigns (rod tilt and UAV tilt each 0-90 deg, both
# at rest, tilted in the same vertical plane), tracking the paper's reference for
# 20 s. Success: 5 cm and 5 deg over the last 2 s.
name: manipulator_attraction_recovery_wide
description: >-
  Recovery law (problem 1), initial rod tilt and UAV tilt each 0-90 deg.
base: ../paper_manipulator_nominal.yaml
seed: 0
engine: fused
# a case the Diagram engine integrates too slowly (a stiff, diverging run) stops at 120 s
set: {guards.max_wall_s: 120, laws.recovery: true}
vary:
  initial_state.rod_tilt_deg: {grid: [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]}
  initial_state.uav_tilt_deg: {grid: [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]}
success:
  position_error_tail_max_m: {max: 0.05}
  rod_attitude_error_tail_max_deg: {max: 5}
