# Problem 1 through waypoints: the centre of mass p* of rod and UAV and the rod axis r* pass
# through the points at their times, on minimum-snap curves (degree 9 per interval,
# C^4, every derivative up to 4 zero at the first and last point: the reference holds
# still before and after them). The rod tilts 30 deg towards +x on the way out and
# comes back upright; at t = 6 s only the position is given. See the guide
# docs/guides/trajectories.md. Both engines run it (--engine fused: piece by piece
# between the points' times).
name: waypoints_manipulator
problem: manipulator
engine: diagram
duration: 12.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.5
reference:
  type: waypoints
  ends: rest                      # zero derivatives up to 4 at the ends; hold still outside
  points:
    - {t: 1.0, p: [0.0, 0.0, 0.5], r: [0.0, 0.0, 1.0]}
    - {t: 4.0, p: [2.0, 1.0, 1.0], r: [0.5, 0.0, 0.866]}   # r is normalised
    - {t: 6.0, p: [3.0, 0.5, 0.8]}                          # r left out: only p here
    - {t: 9.0, p: [4.0, 0.0, 0.5], r: [0.0, 0.0, 1.0]}
initial_state: {type: paper}      # x(0) = (0, I, l e3, I, 0, 0, 0, 0): the centre of mass starts 0.5 m below p*(0)
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
