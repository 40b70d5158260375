# Bump, configuration 1, the MPC without preview on the thesis's DC motor (issue 10: "the
# same designs with the thesis's DC motor").
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c1-mpc-dc.yaml`; the DC motor's
# speed loop in MuJoCo (dc_thesis, Table 3.2's set, 12 V), the realistic sensors and the
# steady-state Kalman estimator, on the frictionless rig, at the servo files' 0.125 ms
# step): rig body acceleration +59.3 % (linear model +60.8 %), tyre deflection
# +39.1 %; every verdict check passes; 3 of 2000 calls overran their 4 ms period
# on the shared machine and fell back to the LQR (the share allowed is 5 %). With the
# exact state the rig gives +89.2 %.
# The best LQR found on the same hardware, scenarios/bump-c1-lqr-dc.yaml, gives +18.9 %
# on the rig (linear +17.3 %): this MPC is 40 points above it.
#
# The same design as scenarios/bump-c1-mpc.yaml (r1 y1^2, sampled cost, 0.4 s
# horizon, the same limits by construction: the DC motor's torque-speed line and stall
# torque, the link's range) with two settings chosen for this actuator on the rig: the
# input weight 1e-4 of trace(Q) (the servo file's 0.3: +7.6 % with the exact state) and
# the filter's road intensity V = 1e-7 m^2/s.
# Scanned on the rig, one run each: V 1e-6 (the bump tuning) +52.4 %, 1e-7 +59.2 % (the
# run above +59.4 %), 1e-5 failed its fallback share (16 %); input weight 1e-2 +52.3 %;
# the integrated cost +37.8 % (notes/bound-mpc.md).
#
# Controller: control/mpc.py, control/mpc_link.py with the DC motor's speed follower
# (control/qp_model.py dc_speed, its droop under the link torque fed forward); called
# every 4 ms (the motor is speed-commanded). State: estimated (control/estimator.py).
name: bump-c1-mpc-dc
configuration: C1
model: multibody
duration_s: 8.0
timestep_s: 0.000125   # the servo files' step, so that the two compare on one rig
seed: 0
road: {type: bump}
controller:
  type: mpc
  mpc: {horizon_s: 0.4, input_weight: 1.0e-4}
  weights: {r1: 1.0, r2: 0.0, r3: 0.0}
  link_range_deg: [20, 160]
  actuator: dc_thesis
  control_dt_s: 0.004
  state: estimated          # the Kalman estimator on the realistic sensors (header)
  estimator: {road_intensity_m2_per_s: 1.0e-7}
sensors: realistic
# The frictionless rig: the MPC's prediction model has no dry friction (header).
friction: {strut: none, rail_coulomb_N: 0.0}
