# Problem 1: the tolerated mismatch resolved on a grid. The random campaign shows
# that the rod mass matters far more than the inertia, so the believed mass takes
# factors near 1 (0.95-1.05) and the inertia the whole 0.5-1.5 (crossed: 121 cases);
# the region map shows where the paper's accuracy (5 cm, 5 deg over the last 2 s)
# still holds. The random campaign manipulator_mismatch.yaml gives the success rate
# over the whole [0.5, 1.5] square.
name: manipulator_mismatch_grid
description: >-
  Paper controller (problem 1), believed rod mass 0.95x-1.05x and transverse
  inertia 0.5x-1.5x the truth on a grid; 20 s of the paper's reference.
base: ../paper_manipulator_nominal.yaml
engine: fused
vary:
  controller_model.m: {factor: {grid: [0.95, 0.96, 0.97, 0.98, 0.99, 1.0, 1.01, 1.02, 1.03, 1.04, 1.05]}}
  controller_model.jxy: {factor: {grid: [0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5]}}
success:
  position_error_tail_max_m: {max: 0.05}
  rod_attitude_error_tail_max_deg: {max: 5}
