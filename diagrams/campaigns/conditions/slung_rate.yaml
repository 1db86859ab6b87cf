# Flight conditions, problem 2: the lowest control rate (zero-order hold, no delay), for the
# paper controller, paper's constants on the carrier_1_7kg vehicle, tracking the paper's
# reference (30 s) within 1 cm for the tracked point p - jxy/(l m) r e3 over the last 2 s
# (docs: guides/conditions).
name: conditions_slung_rate
description: >-
  Paper controller, paper's constants (problem 2), carrier_1_7kg; the controller sampled at 50-5000 Hz without delay; 30 s of the paper's reference.
base: ../../paper_slung_nominal.yaml
engine: fused
set:
  vehicle.preset: carrier_1_7kg
  control.delay_s: 0.0
vary:
  control.rate_hz: {grid: [50, 100, 150, 200, 250, 300, 400, 500, 700, 1000, 1200, 1400, 1500, 1600, 1800, 2000, 3000, 5000]}
success:
  position_error_tail_max_m: {max: 0.01}
