# Problem 2: region of attraction of the paper's controller (no mismatch) over the
# initial tilt of the rod and of the UAV from vertical (both at rest, tilted in the
# same vertical plane), tracking the paper's reference for 30 s. An initial state
# with r^T n below guards.min_alignment is outside the controller's domain (aborted
# at once). Success: 5 cm and 5 deg over the last 2 s. A grid over 0-179 deg (like
# the manipulator's) found only the upright start succeeding, hence this finer one.
name: slung_attraction
description: >-
  Paper controller (problem 2), initial rod tilt and UAV tilt each 0-30 deg.
base: ../paper_slung_nominal.yaml
seed: 0
engine: fused
# a case the Diagram engine integrates too slowly (a stiff, diverging run) stops at 120 s
set: {guards.max_wall_s: 120}
vary:
  initial_state.rod_tilt_deg: {grid: [0, 1, 2, 5, 10, 15, 20, 30]}
  initial_state.uav_tilt_deg: {grid: [0, 1, 2, 5, 10, 15, 20, 30]}
success:
  position_error_tail_max_m: {max: 0.05}
  rod_attitude_error_tail_max_deg: {max: 5}
