# planned by rodlift plan from slung_gap.yaml (base vehicle_slung_robust_recovery.yaml): 3.326 s, clearance 0.0618 m along the plan
name: slung_gap_planned
problem: slung
engine: diagram
duration: 9.32602295
plant: {preset: paper}
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}
laws: {uav_attitude: pd, rod_axis: pd, recovery: true}
reference:
  type: waypoints
  ends: rest
  points:
  - t: 0.0
    p: [0.0, 0.0, 2.2]
  - t: 0.5543371583241228
    p: [0.042863111952531244, -1.6247116342765924e-28, 2.2025109896084043]
  - t: 1.1086743166482456
    p: [0.4490146443818335, -7.691212556839645e-28, 2.2160941452945644]
  - t: 1.6630114749723686
    p: [1.3988620637471458, -1.4467259217345326e-27, 2.2216481506092074]
  - t: 2.217348633296491
    p: [2.425373817269364, -1.211094843976805e-27, 2.211199030086601]
  - t: 2.771685791620614
    p: [2.942258311562523, -3.2403713927199333e-28, 2.201364332913341]
  - t: 3.326022949944737
    p: [3.0, 0.0, 2.2]
initial_state: {type: equilibrium}
integrator: {scheme: runge_kutta5, accuracy: 1.0e-08, max_step: 0.01}
output: {log_period: 0.01}
guards: {min_alignment: 0.05}
robust: {estimation: true}
vehicle: {preset: carrier_1_7kg}
obstacles:
- min: [-1.0, -1.0, 0.0]
  max: [-0.15, 1.0, 1.6]
bodies:
  rod: {length_m: 1.8, radius_m: 0.02}
  uav: {radius_m: 0.25}
