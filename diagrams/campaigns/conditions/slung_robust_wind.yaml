# Flight conditions, problem 2: the strongest steady wind (along x, drag C_d A 0.04 m2 UAV,
# 0.01 m2 rod), for the robust controller, paper's mismatch on the carrier_1_7kg vehicle,
# tracking the paper's reference (30 s) within 1 cm for the tracked point p - jxy/(l m) r e3
# over the last 2 s (docs: guides/conditions).
name: conditions_slung_robust_wind
description: >-
  Robust controller, paper's mismatch (problem 2), carrier_1_7kg (as vehicle_slung_robust.yaml); a steady wind of 0-15 m/s along x with the drag of the issue, the continuous controller; 30 s of the paper's reference.
base: ../../vehicle_slung_robust.yaml
engine: fused
set:
  wind.drag.uav_m2: 0.04
  wind.drag.rod_m2: 0.01
vary:
  wind.mean_m_s: {grid: [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [4, 0, 0], [5, 0, 0], [6, 0, 0], [8, 0, 0], [10, 0, 0], [12, 0, 0], [15, 0, 0]]}
success:
  position_error_tail_max_m: {max: 0.01}
