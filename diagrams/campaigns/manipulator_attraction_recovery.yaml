# Problem 1: region of attraction of the recovery law (laws.recovery: true; docs:
# theory/recovery), no mismatch, on the grid of manipulator_attraction.yaml (initial
# rod tilt and UAV tilt each 0-179 deg, both at rest, tilted in the same vertical
# plane, x(0) of Sec. 7 otherwise), tracking the paper's reference for 20 s.
# Success: 5 cm and 5 deg over the last 2 s.
name: manipulator_attraction_recovery
description: >-
  Recovery law (problem 1), initial rod tilt and UAV tilt each 0-179 deg.
base: ../paper_manipulator_nominal.yaml
seed: 0
engine: fused
# a case the Diagram engine integrates too slowly (a stiff, diverging run) stops at 120 s
set: {guards.max_wall_s: 120, laws.recovery: true}
vary:
  initial_state.rod_tilt_deg: {grid: [0, 30, 60, 90, 120, 150, 170, 179]}
  initial_state.uav_tilt_deg: {grid: [0, 30, 60, 90, 120, 150, 170, 179]}
success:
  position_error_tail_max_m: {max: 0.05}
  rod_attitude_error_tail_max_deg: {max: 5}
