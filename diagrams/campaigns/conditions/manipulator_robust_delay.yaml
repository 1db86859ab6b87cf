# Flight conditions, problem 1: the largest delay (the controller at 5 kHz, zero-order
# hold), for the robust controller, paper's mismatch on the carrier_1_7kg vehicle, tracking
# the paper's reference (20 s) within 1 cm for the centre of mass and 1 deg for the rod axis
# over the last 2 s (docs: guides/conditions).
name: conditions_manipulator_robust_delay
description: >-
  Robust controller, paper's mismatch (problem 1), carrier_1_7kg (as vehicle_manipulator_robust.yaml); the controller at 5000 Hz with 0-30 ms delay; 20 s of the paper's reference.
base: ../../vehicle_manipulator_robust.yaml
engine: fused
set:
  control.rate_hz: 5000.0
vary:
  control.delay_s: {grid: [0, 0.0001, 0.0002, 0.0003, 0.0004, 0.0005, 0.0007, 0.001, 0.0015, 0.002, 0.003, 0.004, 0.005, 0.007, 0.01, 0.015, 0.02, 0.03]}
success:
  position_error_tail_max_m: {max: 0.01}
  rod_attitude_error_tail_max_deg: {max: 1}
