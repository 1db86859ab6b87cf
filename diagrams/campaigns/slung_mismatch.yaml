# Problem 2 (UAV-slung-manipulator, paper Sec. 6 / Fig. 9): the same question without
# joint torque. The plant keeps the paper's constants; the controller believes m and
# jxy scaled by factors drawn uniformly from [0.5, 1.5]. Success: 5 cm for the
# tracked point p - jxy/(l m) r e3 and 5 deg for the rod axis over the last 2 s.
name: slung_mismatch
description: >-
  Paper controller (problem 2) with the believed rod mass and transverse inertia
  each 0.5x to 1.5x the truth; 30 s of the paper's reference.
base: ../paper_slung_nominal.yaml
cases: 1000
seed: 7
engine: fused
vary:
  controller_model.m: {factor: {uniform: [0.5, 1.5]}}
  controller_model.jxy: {factor: {uniform: [0.5, 1.5]}}
success:
  position_error_tail_max_m: {max: 0.05}
  rod_attitude_error_tail_max_deg: {max: 5}
