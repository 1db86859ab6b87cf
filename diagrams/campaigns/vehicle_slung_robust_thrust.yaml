# Vehicle limits, problem 2: the smallest rotor thrust, hence thrust-to-weight ratio T/W
# = 4 thrust_max / ((m + M) g) with m + M = 1.7 kg, at which the robust controller under
# the paper's mismatch (m_c = 0.9 m, j_c = 0.8 j; the estimates only, as in vehicle_slung_robust.yaml,
# its base) still
# tracks the paper's reference (30 s) within 1 cm for the tracked point p - jxy/(l m) r
# e3 over the last 2 s. The vehicle is the carrier_1_7kg preset (30 ms motor lag, lag
# compensation on) with thrust_max_N on a grid that brackets the edge; below the
# reference's demand (the most loaded rotor at the worst yaw) the check refuses a case
# before it runs (status error).
name: vehicle_slung_robust_thrust
description: >-
  Robust controller, paper's mismatch (problem 2), carrier_1_7kg with the rotors'
  thrust_max_N 4.3-8.5 N; 30 s of the paper's reference.
base: ../vehicle_slung_robust.yaml
engine: fused
vary:
  vehicle.rotors.thrust_max_N: {grid: [4.3, 4.33, 4.34, 4.35, 4.37, 4.4, 4.45, 4.5, 4.6, 4.8, 5, 6, 8.5]}
success:
  position_error_tail_max_m: {max: 0.01}
