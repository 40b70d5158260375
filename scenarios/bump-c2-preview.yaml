# Bump, configuration 2, the MPC with 0.4 s of road preview on the realistic MG996R (issue 10).
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c2-preview.yaml`; this hardware: the
# MG996R as driven, the realistic sensors and the steady-state Kalman estimator, on the
# frictionless rig stated below, at a 0.125 ms step): rig body acceleration +24.0 %
# (linear model +24.9 %), tyre deflection +29.8 %; every verdict check passes;
# no fallback and no overrun in 400 calls. With the exact state the rig gives
# +24.4 % (linear +24.0 %): the estimator costs 0.4 points. The offline bound
# on this hardware, in the same integrated measure (`savgs-rig bound`, cost integrated
# as below; the servo's model exact within each step, its duty held over the rig's
# 0.125 ms step), is +26.6 %, its plan measured every 0.125 ms through the servo
# +26.5 %: this design reaches 90.0 % / 90.6 % of them (`compare`), 91.6 % with the
# exact state; what is left is the servo's deadband,
# backlash and gear friction, which the bound leaves out, and the estimator. With the
# rig's realistic friction (the strut's Table 2.2 0.425 N and 0.05 N on the rails, the
# defaults): -49.1 % with the estimator, -20.1 % with the
# exact state (tyre +10.9 %): the strut sticks and every link move then moves the
# body, which the MPC's frictionless model and the linear estimator do not know. With
# the thesis's DC motor (`--set controller.actuator=dc_thesis`) +78.8 %, and with the
# filter's road error V = 1e-10 m^2/s (`--set
# controller.estimator.road_intensity_m2_per_s=1e-10`: the best V for the DC motor is
# not the servo's; measured, not diagnosed) +94.7 %, against its integrated bound +96.0 %. The
# gate (.ci/gate) holds it a few points under what it measures.
#
# Estimator (controller.estimator): the road under the wheel as the preview's look-ahead
# sensor read it is the filter's input (road_from_preview; control/estimator.py
# road_input), V = 1e-8 m^2/s its error (on the rig, with the filter's input as now,
# 1e-9 +24.6 %, 3e-9 +24.2 % at stroke_gain 1, 1e-8 +24.6 % there; C1's scan is in its
# file); with the filter's white road of the bump tuning instead, +21.3 % (before the
# input's correction). The filter's input over each step is the commanded u corrected
# by 0.3 of the link encoder's difference (controller.estimator.stroke_gain, default;
# notes/hardware-sensors.md): with the commanded u alone +24.1 %, the encoder's
# differences alone +24.6 %.
#
# Step: 0.125 ms, not the rig's usual 0.5 ms: at 0.5 ms the servo gear's flank contact
# (its backlash, a MuJoCo limit) opens for a whole step now and then under the link's
# load and the light output side falls free, a link-speed jitter the strut's damper
# passes to the body (rig +12.7 % here at 0.5 ms with the earlier sampled cost; notes/hardware-servo.md "Fast frames").
#
# Preview (controller.type mpc_preview, preview_s 0.4): the cam's profile over the next
# 0.4 s (model/roads.py CamBump.height ahead) enters the prediction as the known road.
#
# Controller: linear MPC (control/mpc.py, control/mpc_link.py): each call solves a sparse
# OSQP problem over a 0.4 s horizon of 4 ms steps on the energy-equivalent model with the
# link angle and the MG996R's small-signal dynamics (20 ms frame hold, its torque-driven
# 200 1/s position loop with the rotor's inertia and the droop under the link's load:
# control/qp_model.py servo_torque, the default controller.mpc.servo_model). Cost
# r1 y1^2 (body acceleration; r2 = r3 = 0: the tyre is better than passive without
# them) integrated over each 4 ms step (controller.mpc.cost integrated: the mean square
# between samples, the plant under the held inputs; with the white-road filter the
# sampled cost at the steps' starts gave +17.7 % here), plus the input weight below
# (1e-5 of trace(Q); with the white-road filter 1e-4 +20.8 %, 1e-3 +20.4 %;
# rig), SPEC 4's regularisation
# and the discrete Riccati terminal cost. Hard: link speed on the torque-speed line, the
# stall torque (linear link torque), the link inside 20-160 deg; soft (slack, weight 1e4):
# |x1| <= y2_max, tyre x2 <= y3_max (contact). Called once per servo frame (400 calls in
# 8 s); its first decision, a link position, is the servo's next pulse (plus the
# static droop; the servo's trim takes up its backlash). No SAVGS block: no filter, no command cap (controller.cutoff_hz and
# command_speed_limit_rad_s are refused). The plan is made at nominal Gamma in the
# equivalent coordinate s(alpha)/Gamma0 and mapped to the link through the stroke table.
# Fallbacks (infeasible, solver failure, a solve whose CPU time exceeds the 20 ms frame):
# with a road ahead in the preview, the previous plan shifted when its move keeps the
# hard limits (it saw that road), else the LQR of the same cost when its move does; with
# the road ahead flat, those two the other way round; else the LQR clipped to the limits
# (control/mpc.py); the run fails past 5 %.
#
# Actuator: controller.actuator mg996r (hardware/hobby_servo.py: 20 ms frames, 0.45 deg
# deadband, 1 deg backlash, torque-speed line). State: estimated (the steady-state Kalman filter on
# the realistic sensors, control/estimator.py). The DC motors run too (`--set controller.actuator=dc_thesis`: README, "MPC in
# the run").
name: bump-c2-preview
configuration: C2
model: multibody
duration_s: 8.0
timestep_s: 0.000125   # resolves the servo gear's flank contact (header)
seed: 0
road: {type: bump}
controller:
  type: mpc_preview
  preview_s: 0.4
  mpc: {horizon_s: 0.4, input_weight: 1.0e-5, cost: integrated}
  weights: {r1: 1.0, r2: 0.0, r3: 0.0}
  link_range_deg: [20, 160]
  actuator: mg996r
  control_dt_s: 0.004
  state: estimated          # the Kalman estimator on the realistic sensors (header)
  # the preview's road as the filter's input, V its error (header)
  estimator: {road_from_preview: true, road_intensity_m2_per_s: 1.0e-8}
sensors: realistic
# The frictionless rig: the MPC's prediction model has no dry friction (header).
friction: {strut: none, rail_coulomb_N: 0.0}
