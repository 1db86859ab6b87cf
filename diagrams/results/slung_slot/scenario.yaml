# planned by rodlift plan from slung_slot.yaml (base vehicle_slung_robust.yaml): 4.814 s, clearance 0.0546 m along the plan
name: slung_slot_planned
problem: slung
engine: diagram
duration: 7.813830645
plant: {preset: paper}
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}
laws: {uav_attitude: pd, rod_axis: pd}
reference:
  type: waypoints
  ends: rest
  points:
  - t: 0.0
    p: [0.0, 0.0, 2.2]
  - t: 0.6876900921688153
    p: [0.10040082647831586, 4.611579824068479e-17, 2.207462272031008]
  - t: 1.3753801843376305
    p: [0.9158502121012475, 3.333527981486248e-16, 2.2699818332897475]
  - t: 2.063070276506446
    p: [2.2389703031789234, 4.865912695478593e-16, 2.3409879362900603]
  - t: 2.750760368675261
    p: [3.0, 0.0, 2.2]
  - t: 3.4384504608440762
    p: [3.044363165056598, -5.393477659915003e-16, 1.7158381449524038]
  - t: 4.126140553012892
    p: [3.001461539202754, -2.54406926080042e-16, 1.2699158522630636]
  - t: 4.8138306451817074
    p: [3.0, 0.0, 1.2]
initial_state: {type: equilibrium}
integrator: {scheme: runge_kutta5, accuracy: 1.0e-08, max_step: 0.01}
output: {log_period: 0.01}
guards: {min_alignment: 0.05}
robust: {estimation: true}
vehicle: {preset: carrier_1_7kg}
obstacles:
- min: [2.6, -1.0, 0.0]
  max: [2.82, 1.0, 1.0]
- min: [3.18, -1.0, 0.0]
  max: [3.4, 1.0, 1.0]
bodies:
  rod: {length_m: 1.8, radius_m: 0.02}
  uav: {radius_m: 0.25}
