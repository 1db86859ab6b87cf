# Problem 1 with the robust controller (integral and estimation on) under mismatches
# it was not tuned on: the believed rod mass 0.5x-1.5x the truth, the believed rod
# transverse inertia jxy 0.5x-1.5x (jzz kept at the figures' 0.8x) and the believed
# UAV mass 0.9x-1.1x, crossed on a grid (6 x 5 x 3 = 90 cases). The robust gains were tuned on the
# figures' mismatch alone (m x 0.9, j x 0.8, UAV mass right). Success: the robust
# targets over the last 2 s, 2 mm for the centre of mass and 0.2 deg for the rod
# axis, and the estimated masses within 2 % of the truth (rod 0.3 kg, UAV 1.4 kg).
name: manipulator_robust_untuned
description: >-
  Robust controller (problem 1, integral and estimation) with believed rod mass
  0.5x-1.5x, rod inertia jxy 0.5x-1.5x and UAV mass 0.9x-1.1x the truth; 20 s of
  the paper's reference.
base: ../paper_manipulator_robust.yaml
engine: fused
vary:
  controller_model.m: {grid: [0.15, 0.21, 0.27, 0.3, 0.36, 0.45]}
  controller_model.jxy: {grid: [0.0035, 0.0056, 0.007, 0.0091, 0.0105]}
  controller_model.M: {grid: [1.26, 1.4, 1.54]}
success:
  position_error_tail_max_m: {max: 0.002}
  rod_attitude_error_tail_max_deg: {max: 0.2}
  estimated_m: {min: 0.294, max: 0.306}
  estimated_M: {min: 1.372, max: 1.428}
