# Flight conditions, problem 2: the lowest control rate (zero-order hold, no delay), for the
# robust controller, paper's mismatch on the carrier_1_7kg vehicle, tracking the paper's
# reference (30 s) within 1 cm for the tracked point p - jxy/(l m) r e3 over the last 2 s
# (docs: guides/conditions).
name: conditions_slung_robust_rate
description: >-
  Robust controller, paper's mismatch (problem 2), carrier_1_7kg (as vehicle_slung_robust.yaml); the controller sampled at 50-1000 Hz without delay; 30 s of the paper's reference.
base: ../../vehicle_slung_robust.yaml
engine: fused
set:
  control.delay_s: 0.0
vary:
  control.rate_hz: {grid: [50, 100, 150, 200, 250, 300, 500, 1000]}
success:
  position_error_tail_max_m: {max: 0.01}
