# Problem 2 lowered into a slot: the 1.8 m slung rod (2 l of the base's plant) from
# hovering at 2.2 m to its lower 0.7 m between two boxes 0.36 m apart, by a via point
# above the slot; flown by the robust controller on the 1.7 kg carrier (the base).
#   rodlift plan diagrams/tasks/slung_slot.yaml --out out/slung_slot
#   rodlift simulate out/slung_slot/scenario.yaml --out out/slung_slot_flown
name: slung_slot
problem: slung
base: ../vehicle_slung_robust.yaml
start: {p: [0.0, 0.0, 2.2]}
goal:  {p: [3.0, 0.0, 1.2]}
via:
  - {p: [3.0, 0.0, 2.2]}
duration: free
limits: {uav_tilt_max_deg: 40, rod_tilt_max_deg: 60, speed_max_m_s: 2.0}
bodies:
  rod: {length_m: 1.8, radius_m: 0.02}
  uav: {radius_m: 0.25}
obstacles:
  - {min: [2.6, -1.0, 0.0], max: [2.82, 1.0, 1.0]}
  - {min: [3.18, -1.0, 0.0], max: [3.4, 1.0, 1.0]}
clearance_m: 0.05
planner: {points: 5, samples: 60, max_iterations: 100}
