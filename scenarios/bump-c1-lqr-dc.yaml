# Bump, configuration 1, the best LQR found on the thesis's DC motor with the realistic
# sensors and estimator (issue 10: the MPC "at least 5 points above the best LQR that
# keeps the same limits on the same hardware").
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c1-lqr-dc.yaml`; dc_thesis, realistic
# sensors, the Kalman estimator, frictionless rig at the MPC files' 0.125 ms): rig body
# acceleration +18.9 % (linear model +17.3 %), tyre deflection +28.8 %; every
# verdict check passes. scenarios/bump-c1-mpc-dc.yaml gives +59.3 % on the same hardware.
#
# How it was found: the filter-aware LQR (SAVGS block with its low pass) searched on the
# linear model, frictionless, with the DC motor, the realistic sensors and estimator:
#   savgs-rig optimise scenarios/bump-c1.yaml --model linear --cutoff --decades 6 \
#     --max-evals 80 --set controller.actuator=dc_thesis --set friction.strut=none \
#     --set friction.rail_coulomb_N=0 --set 'controller.weights={r1: 1.0, r2: 1.0, r3: 1.0}' \
#     --set controller.link_stroke_weight=1e-6 --set controller.command_weight=1e-3 \
#     --set controller.cutoff_hz=50
# (this file's weights: +17.70 % in the search's runs at 0.5 ms). Other starts (r1 = r3 = 1
# with link_stroke / command weight / cut-off 1.78e-9 / 1.78e-5 / 5 Hz, 1e-6 / 1e-3 /
# 20 Hz, 1e-6 / 1e-2 / 100 Hz, 1e-5 / 1e-3 / 40 Hz, 1e-9 / 1e-5 / 2 Hz; and bump-c1.yaml's
# own design) ended at +11.65, +16.74, +16.55, +17.63, +10.59 and -23.0 %; the plant LQR
# (controller.type lqr) from bump-c1.yaml's weights at -1.90 %. "Best found", not the
# best: each search is local (Nelder-Mead).
#
name: bump-c1-lqr-dc
configuration: C1
model: multibody
duration_s: 8.0
timestep_s: 0.000125
seed: 0
road: {type: bump}
controller:
  type: lqr_filter_aware
  weights: {r1: 1.596, r2: 1.0, r3: 2.592}
  link_stroke_weight: 9.688e-07
  command_weight: 0.003414
  cutoff_hz: 24.41
  link_range_deg: [20, 160]
  actuator: dc_thesis
  control_dt_s: 0.004
  state: estimated
sensors: realistic
friction: {strut: none, rail_coulomb_N: 0.0}
