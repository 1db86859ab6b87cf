# Problem 1 through a window: a wall at x = 2 m with an opening 0.8 m wide (y) and
# 0.8 m high (z from 0.6 to 1.4 m), lower than the 1 m rod is long (hanging, it
# spans 1.25 m with the UAV's sphere): the rod must tilt to pass. The bodies: the
# rod from the joint along -r, 1.0 m = 2 l (the base's plant puts the rod's centre
# of mass at l = 0.5 m from the joint), the UAV a 0.25 m sphere. Flown by the robust
# controller on the 1.7 kg carrier (the base). Plan and fly it:
#   rodlift plan diagrams/tasks/window.yaml --out out/window
#   rodlift simulate out/window/scenario.yaml --out out/window_flown
name: window
problem: manipulator
base: ../vehicle_manipulator_robust.yaml
start: {p: [0.0, 0.0, 1.0], r: [0.0, 0.0, 1.0]}   # the rod's centre of mass p* and axis r*, at rest
goal:  {p: [4.0, 0.0, 1.0], r: [0.0, 0.0, 1.0]}
via: []
duration: free                          # the least time within the limits
limits: {uav_tilt_max_deg: 40, rod_tilt_max_deg: 85, speed_max_m_s: 2.0}
bodies:
  rod: {length_m: 1.0, radius_m: 0.02}
  uav: {radius_m: 0.25}
obstacles:                              # the wall: four boxes around the opening
  - {min: [1.9, -3.0, 0.0], max: [2.1, -0.4, 3.0]}   # left of the opening
  - {min: [1.9, 0.4, 0.0], max: [2.1, 3.0, 3.0]}     # right
  - {min: [1.9, -0.4, 0.0], max: [2.1, 0.4, 0.6]}    # below
  - {min: [1.9, -0.4, 1.4], max: [2.1, 0.4, 3.0]}    # above
clearance_m: 0.05
