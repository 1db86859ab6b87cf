# Problem 2 where the swing matters: the 1.8 m slung rod (2 l of the base's plant)
# hangs 0.13 m in front of a wall behind it (the wall's top at 1.6 m, above the rod's
# lower end at 1.27 m, below the UAV); it is to be carried 3 m forward. Accelerating
# forward swings the rod's lower end back, towards the wall: a plan that places the
# bodies at rest at p* (planner.swing: false) accelerates at once and its rod hits
# the wall; ours places them where flatness puts them and keeps clear. Flown by the
# robust controller with the recovery law on the 1.7 kg carrier (the base: the
# paper's law loses this plan's tracked point 1.2 s in).
#   rodlift plan diagrams/tasks/slung_gap.yaml --out out/slung_gap
#   rodlift simulate out/slung_gap/scenario.yaml --out out/slung_gap_flown
name: slung_gap
problem: slung
base: vehicle_slung_robust_recovery.yaml      # the robust controller with the recovery law
start: {p: [0.0, 0.0, 2.2]}             # the tracked point p* = p - jxy/(l m) r e3, at rest
goal:  {p: [3.0, 0.0, 2.2]}
duration: free
limits: {uav_tilt_max_deg: 40, rod_tilt_max_deg: 60, speed_max_m_s: 2.0}
bodies:
  rod: {length_m: 1.8, radius_m: 0.02}
  uav: {radius_m: 0.25}
obstacles:
  - {min: [-1.0, -1.0, 0.0], max: [-0.15, 1.0, 1.6]}   # the wall behind the rod
clearance_m: 0.05
planner: {points: 5, samples: 60, max_iterations: 150, hold_s: 6.0}
