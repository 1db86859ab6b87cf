# The resolved campaign conditions_slung_robust_wind as rodlift sweep ran it (base inline, every key
# explicit); rodlift sweep runs this file as it stands. versions and total_cases
# are for the record.
name: conditions_slung_robust_wind
description: Robust controller, paper's mismatch (problem 2), carrier_1_7kg (as vehicle_slung_robust.yaml);
  a steady wind of 0-15 m/s along x with the drag of the issue, the continuous controller;
  30 s of the paper's reference.
base:
  name: vehicle_slung_robust
  problem: slung
  engine: fused
  duration: 30.0
  plant:
    preset: paper
  controller_model:
    m: 0.27
    jxy: 0.0056
    jzz: 0.0008
  laws:
    uav_attitude: pd
    rod_axis: pd
  reference:
    type: paper
    radius: 2.0
    height: 0.2
    z_amplitude: 0.2
    period: 8.0
    z_period: 4.0
  initial_state:
    type: paper
  integrator:
    scheme: runge_kutta5
    accuracy: 1.0e-10
    max_step: 0.01
  output:
    log_period: 0.01
  guards:
    min_alignment: 0.05
  robust:
    estimation: true
  vehicle:
    preset: carrier_1_7kg
set:
  wind.drag.uav_m2: 0.04
  wind.drag.rod_m2: 0.01
cases: 1
seed: 0
engine: fused
vary:
  wind.mean_m_s:
    grid:
    - - 0.0
      - 0.0
      - 0.0
    - - 1.0
      - 0.0
      - 0.0
    - - 2.0
      - 0.0
      - 0.0
    - - 3.0
      - 0.0
      - 0.0
    - - 4.0
      - 0.0
      - 0.0
    - - 5.0
      - 0.0
      - 0.0
    - - 6.0
      - 0.0
      - 0.0
    - - 8.0
      - 0.0
      - 0.0
    - - 10.0
      - 0.0
      - 0.0
    - - 12.0
      - 0.0
      - 0.0
    - - 15.0
      - 0.0
      - 0.0
success:
  position_error_tail_max_m:
    max: 0.01
total_cases: 11
versions:
  python: 3.11.7
  rodlift-drake: 0.1.0
  drake: 1.51.1
  casadi: 3.8.2
  numpy: 2.4.6
  scipy: 1.17.1
  dask: 2026.11.0
  distributed: 2026.11.0
  pyarrow: 26.0.1
  matplotlib: 3.11.2
