# The resolved campaign slung_robust_untuned as rodlift sweep ran it (base inline, every key
# explicit); rodlift sweep runs this file as it stands. versions and total_cases
# are for the record.
name: slung_robust_untuned
description: Robust controller (problem 2, integral and estimation) with believed
  rod mass 0.5x-1.5x, rod inertia jxy 0.5x-1.5x and UAV mass 0.9x-1.1x the truth;
  30 s of the paper's reference.
base:
  name: paper_slung_robust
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
    integral: true
    estimation: true
set: {}
cases: 1
seed: 0
engine: fused
vary:
  controller_model.m:
    grid:
    - 0.15
    - 0.21
    - 0.27
    - 0.3
    - 0.36
    - 0.45
  controller_model.jxy:
    grid:
    - 0.0035
    - 0.0056
    - 0.007
    - 0.0091
    - 0.0105
  controller_model.M:
    grid:
    - 1.26
    - 1.4
    - 1.54
success:
  position_error_tail_max_m:
    max: 0.0035
  estimated_m:
    min: 0.294
    max: 0.306
  estimated_M:
    min: 1.372
    max: 1.428
  estimated_k:
    min: 0.025407
    max: 0.026444
total_cases: 90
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
