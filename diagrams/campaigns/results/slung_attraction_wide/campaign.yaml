# The resolved campaign slung_attraction_wide as rodlift sweep ran it (base inline, every key
# explicit); rodlift sweep runs this file as it stands. versions and total_cases
# are for the record.
name: slung_attraction_wide
description: Paper controller (problem 2), initial rod tilt and UAV tilt each 0-90
  deg.
base:
  name: paper_slung_nominal
  problem: slung
  duration: 30.0
  plant:
    preset: paper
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
set:
  guards.max_wall_s: 120
cases: 1
seed: 0
engine: fused
vary:
  initial_state.rod_tilt_deg:
    grid:
    - 0
    - 10
    - 20
    - 30
    - 40
    - 50
    - 60
    - 70
    - 80
    - 90
  initial_state.uav_tilt_deg:
    grid:
    - 0
    - 10
    - 20
    - 30
    - 40
    - 50
    - 60
    - 70
    - 80
    - 90
success:
  position_error_tail_max_m:
    max: 0.05
  rod_attitude_error_tail_max_deg:
    max: 5.0
total_cases: 100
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
