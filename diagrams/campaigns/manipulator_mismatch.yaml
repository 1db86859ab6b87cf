# Problem 1 (UAV-manipulator, paper Sec. 5 / Fig. 8): how much error in the rod's
# mass and transverse inertia does the paper's controller tolerate? The plant keeps
# the paper's constants; the controller believes m and jxy scaled by factors drawn
# uniformly from [0.5, 1.5] (independently). Success: the paper's tracking accuracy,
# 5 cm for the centre of mass and 5 deg for the rod axis over the last 2 s.
name: manipulator_mismatch
description: >-
  Paper controller (problem 1) with the believed rod mass and transverse inertia
  each 0.5x to 1.5x the truth; 20 s of the paper's reference.
base: ../paper_manipulator_nominal.yaml
cases: 1000
seed: 7
engine: fused
vary:
  controller_model.m: {factor: {uniform: [0.5, 1.5]}}
  controller_model.jxy: {factor: {uniform: [0.5, 1.5]}}
success:
  position_error_tail_max_m: {max: 0.05}
  rod_attitude_error_tail_max_deg: {max: 5}
