# Vehicle limits, problem 2: the largest first-order motor lag (the time constant of
# every rotor) at which the paper's controller with the paper's constants (the nominal
# scenario: under the paper's mismatch it misses 1 cm already on the ideal vehicle, by
# 12.8 cm) still tracks the paper's reference (30 s) within 1 cm for the tracked point p
# - jxy/(l m) r e3 over the last 2 s. The vehicle is the carrier_1_7kg preset (8.5 N
# rotors, lag compensation on) with time_constant_s on a grid that brackets the edge (0:
# no lag).
name: vehicle_slung_lag
description: >-
  Paper controller, paper's constants (problem 2), carrier_1_7kg with the motors'
  time constant 0-0.1 s; 30 s of the paper's reference.
base: ../paper_slung_nominal.yaml
engine: fused
set:
  vehicle.preset: carrier_1_7kg
vary:
  vehicle.rotors.time_constant_s: {grid: [0, 0.01, 0.02, 0.03, 0.05, 0.07, 0.08, 0.085, 0.09, 0.091, 0.092, 0.093, 0.094, 0.095, 0.1]}
success:
  position_error_tail_max_m: {max: 0.01}
