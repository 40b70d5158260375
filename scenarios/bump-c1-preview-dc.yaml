# Bump, configuration 1, the MPC with 0.4 s of road preview on the thesis's DC motor
# (issue 10: "the same designs with the thesis's DC motor").
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c1-preview-dc.yaml`; dc_thesis in
# MuJoCo, the realistic sensors and the steady-state Kalman estimator with the preview's
# road as its input, on the frictionless rig at 0.125 ms): rig body acceleration
# +94.0 % (linear model +93.9 %), tyre deflection +72.4 %; every verdict check
# passes; no fallback and no overrun in 2000 calls. The offline bound on this hardware
# in the same integrated measure (`savgs-rig bound scenarios/bump-c1-preview-dc.yaml`, 4 ms,
# about 3 s; `compare` computes it too) is +95.15 %: this design reaches
# 98.8 % of it (99.7 % with the filter told u = 0 on the rig before the input's
# correction, controller.estimator.stroke_gain). With the exact state the rig gives +94.8 %.
#
# The same design as scenarios/bump-c1-preview.yaml (integrated cost, input weight 1e-5,
# the preview's road in the estimator) with the filter's V = 1e-10 m^2/s chosen for this
# actuator (the servo file's 1e-8: +76.3 %; the filter's white road of the bump tuning:
# +47.6 %; notes/bound-mpc.md).
#
name: bump-c1-preview-dc
configuration: C1
model: multibody
duration_s: 8.0
timestep_s: 0.000125   # the servo files' step, so that the two compare on one rig
seed: 0
road: {type: bump}
controller:
  type: mpc_preview
  preview_s: 0.4
  mpc: {horizon_s: 0.4, input_weight: 1.0e-5, cost: integrated}
  weights: {r1: 1.0, r2: 0.0, r3: 0.0}
  link_range_deg: [20, 160]
  actuator: dc_thesis
  control_dt_s: 0.004
  state: estimated          # the Kalman estimator on the realistic sensors (header)
  # the preview's road as the filter's input, V its error (header)
  estimator: {road_from_preview: true, road_intensity_m2_per_s: 1.0e-10}
sensors: realistic
# The frictionless rig: the MPC's prediction model has no dry friction (header).
friction: {strut: none, rail_coulomb_N: 0.0}
