name: slung_gap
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
