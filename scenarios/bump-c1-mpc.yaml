# Bump, configuration 1, the MPC without preview on the realistic MG996R hobby servo (issue 10).
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c1-mpc.yaml`; this hardware: the
# MG996R as driven, the realistic sensors and the steady-state Kalman estimator, on the
# frictionless rig stated below, at a 0.125 ms step): rig body acceleration +5.0 %
# (linear model +5.1 %), tyre deflection +7.4 %; every verdict check passes;
# no fallback and no overrun in 400 calls. With the exact state the rig gives
# +5.9 %: the estimator costs 0.9 points (the filter's input over each step, the
# commanded u corrected by the link encoder, controller.estimator.stroke_gain 0.3:
# with the commanded u alone +5.2 %, the encoder's 12-bit differences alone +3.4 %;
# before that correction the rig's filter was told u = 0 and gave +5.5 %). The best LQR found on this hardware
# holds the link (0.0 %: the plant and filter-aware LQRs searched with `savgs-rig
# optimise`, cut-off included, all lose when they move the link), so this design is
# 5.0 points above it. The offline bound on this hardware is +19.3 %
# (`savgs-rig bound`, sampled as this file's cost): this design reaches 26 % of it. With the rig's realistic
# friction (the strut's Table 2.2 0.425 N and 0.05 N on the rails, the defaults) it
# loses: -1.6 % with the estimator (tyre -5.4 %), -1.7 % with the exact state (tyre
# +14.5 %): the strut sticks and every link move then moves the body,
# which the MPC's frictionless model and the linear estimator do not know. The gate
# (.ci/gate) holds it a few points under what it measures.
#
# Step: 0.125 ms, not the rig's usual 0.5 ms: at 0.5 ms the servo gear's flank contact
# (its backlash, a MuJoCo limit) opens for a whole step now and then under the link's
# load and the light output side falls free, a link-speed jitter the strut's damper
# passes to the body (rig +2.1 % here at 0.5 ms; notes/hardware-servo.md "Fast frames").
#
# Controller: linear MPC (control/mpc.py, control/mpc_link.py): each call solves a sparse
# OSQP problem over a 0.4 s horizon of 4 ms steps on the energy-equivalent model with the
# link angle and the MG996R's small-signal dynamics (20 ms frame hold, its torque-driven
# 200 1/s position loop with the rotor's inertia and the droop under the link's load:
# control/qp_model.py servo_torque, the default controller.mpc.servo_model). Cost r1 y1^2 (body acceleration; r2 = r3 = 0: the tyre is
# better than passive without them) plus the input weight below (0.3 of trace(Q): the best of 1, 0.3, 0.1, 0.03
# on the rig, notes/bound-mpc.md), SPEC 4's regularisation
# and the discrete Riccati terminal cost. Hard: link speed on the torque-speed line, the
# stall torque (linear link torque), the link inside 20-160 deg; soft (slack, weight 1e4):
# |x1| <= y2_max, tyre x2 <= y3_max (contact). Called once per servo frame (400 calls in
# 8 s); its first decision, a link position, is the servo's next pulse (plus the
# static droop; the servo's trim takes up its backlash). No SAVGS block: no filter, no command cap (controller.cutoff_hz and
# command_speed_limit_rad_s are refused). The plan is made at nominal Gamma in the
# equivalent coordinate s(alpha)/Gamma0 and mapped to the link through the stroke table.
# Fallbacks (infeasible, solver failure, a solve whose CPU time exceeds the 20 ms frame):
# the LQR of the same cost when its move keeps the hard limits, else the previous plan
# shifted, else the LQR clipped to the limits (control/mpc.py); the run fails past 5 %.
#
# Actuator: controller.actuator mg996r (hardware/hobby_servo.py: 20 ms frames, 0.45 deg
# deadband, 1 deg backlash, torque-speed line). State: estimated (the steady-state Kalman filter on
# the realistic sensors, control/estimator.py). The DC motors run too (`--set controller.actuator=dc_thesis`: README, "MPC in
# the run").
name: bump-c1-mpc
configuration: C1
model: multibody
duration_s: 8.0
timestep_s: 0.000125   # resolves the servo gear's flank contact (header)
seed: 0
road: {type: bump}
controller:
  type: mpc
  mpc: {horizon_s: 0.4, input_weight: 0.3}
  weights: {r1: 1.0, r2: 0.0, r3: 0.0}
  link_range_deg: [20, 160]
  actuator: mg996r
  control_dt_s: 0.004
  state: estimated          # the Kalman estimator on the realistic sensors (header)
sensors: realistic
# The frictionless rig: the MPC's prediction model has no dry friction (header).
friction: {strut: none, rail_coulomb_N: 0.0}
