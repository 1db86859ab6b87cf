# The resolved campaign conditions_manipulator_robust_delay as rodlift sweep ran it (base inline, every key
# explicit); rodlift sweep runs this file as it stands. versions and total_cases
# are for the record.
name: conditions_manipulator_robust_delay
description: Robust controller, paper's mismatch (problem 1), carrier_1_7kg (as vehicle_manipulator_robust.yaml);
  the controller at 5000 Hz with 0-30 ms delay; 20 s of the paper's reference.
base:
  name: vehicle_manipulator_robust
  problem: manipulator
  engine: fused
  duration: 20.0
  plant:
    preset: paper
  controller_model:
    m: 0.27
    jxy: 0.0056
    jzz: 0.0008
  laws:
    uav_attitude: backstepping
    rod_axis: backstepping
    cascade: true
  gains:
    uav_attitude:
      kp: 6.0
      kd: 3.4641016151377544
  reference:
    type: paper
    radius: 2.0
    height: 0.2
    z_amplitude: 0.2
    period: 8.0
    z_period: 4.0
    tilt_deg: 49.1066053508691
  initial_state:
    type: paper
  integrator:
    scheme: runge_kutta5
    accuracy: 1.0e-10
    max_step: 0.01
  output:
    log_period: 0.01
  robust:
    integral: true
    estimation: true
  vehicle:
    preset: carrier_1_7kg
    thrust_feedback: 5.0
set:
  control.rate_hz: 5000.0
cases: 1
seed: 0
engine: fused
vary:
  control.delay_s:
    grid:
    - 0
    - 0.0001
    - 0.0002
    - 0.0003
    - 0.0004
    - 0.0005
    - 0.0007
    - 0.001
    - 0.0015
    - 0.002
    - 0.003
    - 0.004
    - 0.005
    - 0.007
    - 0.01
    - 0.015
    - 0.02
    - 0.03
success:
  position_error_tail_max_m:
    max: 0.01
  rod_attitude_error_tail_max_deg:
    max: 1.0
total_cases: 18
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
