# diagrams/tasks/slung_gap.yaml planned with planner.swing: false (the bodies placed at
# rest at p*, the rod's swing ignored) by tests/test_planning.py's slow test's route
# (planner.plan, cli.planned_scenario); its own dense check finds 0.13 m, so it
# passes as a plan. Flown, the collision guard stops it (flown/summary.json).
name: slung_gap_noswing_planned
problem: slung
engine: diagram
duration: 8.733513865
plant: {preset: paper}
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}
laws: {uav_attitude: pd, rod_axis: pd, recovery: true}
reference:
  type: waypoints
  ends: rest
  points:
  - t: 0.0
    p: [0.0, 0.0, 2.2]
  - t: 0.45558564414220704
    p: [0.05285186571569746, -2.220151089359297e-12, 2.2005317689968513]
  - t: 0.9111712882844141
    p: [0.6068486660450302, -3.573649568811741e-11, 2.2025911819172306]
  - t: 1.366756932426621
    p: [1.5000000025509248, -7.080500072363926e-11, 2.2037653235674934]
  - t: 1.8223425765688281
    p: [2.3931513370319197, -3.7068781099542755e-11, 2.202591167527144]
  - t: 2.277928220711035
    p: [2.9471481345345207, -2.3796045705405896e-12, 2.2005317591894293]
  - t: 2.733513864853242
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
