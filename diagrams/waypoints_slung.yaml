# Problem 2 through waypoints: the tracked point p* = p - jxy/(l m) r e3 on the rod
# passes through the points at their times, on minimum-snap curves (degree 13 per
# interval, C^6, every derivative up to 6 zero at the first and last point: the
# reference holds still before and after them). The rod's swing is not given: it
# follows from p* by flatness. See the guide docs/guides/trajectories.md. Both
# engines run it (--engine fused: piece by piece between the points' times).
name: waypoints_slung
problem: slung
engine: diagram
duration: 12.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.9
reference:
  type: waypoints
  ends: rest                      # zero derivatives up to 6 at the ends; hold still outside
  points:
    - {t: 1.0, p: [0.0, 0.0, 0.0]}
    - {t: 4.0, p: [2.0, 1.0, 0.5]}
    - {t: 6.0, p: [3.0, 0.5, 0.3]}
    - {t: 9.0, p: [4.0, 0.0, 0.0]}
initial_state: {type: equilibrium}   # on the reference's stable equilibrium at t = 0 (hovering at the first point)
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
