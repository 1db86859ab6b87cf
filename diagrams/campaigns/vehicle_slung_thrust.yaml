# Vehicle limits, problem 2: the smallest rotor thrust, hence thrust-to-weight ratio T/W
# = 4 thrust_max / ((m + M) g) with m + M = 1.7 kg, at which the paper's controller with
# the paper's constants (the nominal scenario: under the paper's mismatch it misses 1 cm
# already on the ideal vehicle, by 12.8 cm) still tracks the paper's reference (30 s)
# within 1 cm for the tracked point p - jxy/(l m) r e3 over the last 2 s. The vehicle is
# the carrier_1_7kg preset (30 ms motor lag, lag compensation on) with thrust_max_N on a
# grid that brackets the edge; below the reference's demand (the most loaded rotor at
# the worst yaw) the check refuses a case before it runs (status error).
name: vehicle_slung_thrust
description: >-
  Paper controller, paper's constants (problem 2), carrier_1_7kg with the rotors'
  thrust_max_N 4.3-8.5 N; 30 s of the paper's reference.
base: ../paper_slung_nominal.yaml
engine: fused
set:
  vehicle.preset: carrier_1_7kg
vary:
  vehicle.rotors.thrust_max_N: {grid: [4.3, 4.4, 4.41, 4.42, 4.43, 4.44, 4.45, 4.5, 4.6, 4.7, 4.8, 5, 6, 8.5]}
success:
  position_error_tail_max_m: {max: 0.01}
