# Problem 2: region of attraction of the recovery law (laws.recovery: true; docs:
# theory/recovery), no mismatch, over the initial tilt of the rod and of the UAV from
# vertical (both at rest, tilted in the same vertical plane), tracking the paper's
# reference for 30 s. Success: 5 cm and 5 deg over the last 2 s. The same grid
# without the switch: slung_attraction_wide.yaml.
name: slung_attraction_recovery
description: >-
  Recovery law (problem 2), initial rod tilt and UAV tilt each 0-90 deg.
base: ../paper_slung_nominal.yaml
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
