# Flight conditions, problem 2: the largest delay (the controller at 250 Hz, zero-order
# hold), for the paper controller, paper's constants on the carrier_1_7kg vehicle, tracking
# the paper's reference (30 s) within 1 cm for the tracked point p - jxy/(l m) r e3 over the
# last 2 s (docs: guides/conditions).
name: conditions_slung_delay
description: >-
  Paper controller, paper's constants (problem 2), carrier_1_7kg; the controller at 250 Hz with 0-100 ms delay; 30 s of the paper's reference.
base: ../../paper_slung_nominal.yaml
engine: fused
set:
  vehicle.preset: carrier_1_7kg
  control.rate_hz: 250.0
vary:
  control.delay_s: {grid: [0, 0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1]}
success:
  position_error_tail_max_m: {max: 0.01}
