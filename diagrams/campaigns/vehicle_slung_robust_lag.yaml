# Vehicle limits, problem 2: the largest first-order motor lag (the time constant of
# every rotor) at which the robust controller under the paper's mismatch (m_c = 0.9 m,
# j_c = 0.8 j; the estimates only, as in vehicle_slung_robust.yaml, its base) still tracks the paper's reference (30 s)
# within 1 cm for the tracked point p - jxy/(l m) r e3 over the last 2 s. The vehicle is
# the carrier_1_7kg preset (8.5 N rotors, lag compensation on) with time_constant_s on a
# grid that brackets the edge (0: no lag).
name: vehicle_slung_robust_lag
description: >-
  Robust controller, paper's mismatch (problem 2), carrier_1_7kg with the motors'
  time constant 0-0.3 s; 30 s of the paper's reference.
base: ../vehicle_slung_robust.yaml
engine: fused
vary:
  vehicle.rotors.time_constant_s: {grid: [0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3]}
success:
  position_error_tail_max_m: {max: 0.01}
