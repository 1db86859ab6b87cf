# The robust controller on a real carrier: the paper's Sec. 7 scenario (problem 2) with
# the figure's parameter mismatch (the controller believes m_c = 0.9 m, j_c = 0.8 j),
# flown by the 1.7 kg carrier preset (four 8.5 N rotors, a 30 ms motor lag, lag
# compensation on). The robust controller runs with its estimates only (the masses
# m, M and the offset k): the first version's position integral force reached the UAV
# torque through four derivatives of problem 2's flatness chain, and in the start
# transient asked for 3.2 N m, beyond what these rotors make (3.0 N m at hover; the
# current observers with the estimates hold here too, 3.9e-6 m, docs: guides/vehicle);
# the estimates alone remove the mismatch's floor (docs: guides/vehicle).
name: vehicle_slung_robust
problem: slung
engine: fused                     # the whole loop as one compiled function (same results as the Diagram)
duration: 30.0
plant: {preset: paper}            # m 0.3, M 1.4, j diag(0.007, 0.007, 0.001), J diag(0.01, 0.01, 0.2), l 0.9
controller_model: {m: 0.27, jxy: 0.0056, jzz: 0.0008}   # 0.9 m, 0.8 j
laws: {uav_attitude: pd, rod_axis: pd}   # the authors' choice; backstepping is the alternative
# gains: the authors' values (docs: theory/control); override any of them here, e.g.
# gains: {position: {kp: 1.5}}
reference:
  type: paper                     # printed formula: 8 s circle, 4 s vertical oscillation
  radius: 2.0
  height: 0.2
  z_amplitude: 0.2
  period: 8.0
  z_period: 4.0
initial_state: {type: paper}      # x(0) = (0, I, l e3, I, 0, 0, 0, 0)
integrator: {scheme: runge_kutta5, accuracy: 1.0e-10, max_step: 0.01}
output: {log_period: 0.01}
guards: {min_alignment: 0.05}    # stop if r^T n < 0.05 (U^cl of (56) undefined at 0)
robust: {estimation: true}        # gains: the defaults (docs: reference/scenario)
vehicle:
  preset: carrier_1_7kg           # 8.5 N rotors (T/W 2.04), 30 ms motor lag
