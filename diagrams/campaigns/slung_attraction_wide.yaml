# Problem 2: region of attraction of the paper's controller (no mismatch) on the grid
# of slung_attraction_recovery.yaml (rod tilt and UAV tilt each 0-90 deg, both at
# rest, tilted in the same vertical plane), for comparison with the recovery law.
# Success: 5 cm and 5 deg over the last 2 s of 30 s.
name: slung_attraction_wide
description: >-
  Paper controller (problem 2), initial rod tilt and UAV tilt each 0-90 deg.
base: ../paper_slung_nominal.yaml
seed: 0
engine: fused
# a case the Diagram engine integrates too slowly (a stiff, diverging run) stops at 120 s
set: {guards.max_wall_s: 120}
vary:
  initial_state.rod_tilt_deg: {grid: [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]}
  initial_state.uav_tilt_deg: {grid: [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]}
success:
  position_error_tail_max_m: {max: 0.05}
  rod_attitude_error_tail_max_deg: {max: 5}
