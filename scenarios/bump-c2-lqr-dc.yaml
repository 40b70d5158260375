# Bump, configuration 2, the best LQR found on the thesis's DC motor with the realistic
# sensors and estimator (issue 10: the MPC "at least 5 points above the best LQR that
# keeps the same limits on the same hardware").
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c2-lqr-dc.yaml`; dc_thesis, realistic
# sensors, the Kalman estimator, frictionless rig at the MPC files' 0.125 ms): rig body
# acceleration +26.8 % (linear model +24.4 %), tyre deflection +33.7 %; every
# verdict check passes. scenarios/bump-c2-mpc-dc.yaml gives +65.6 % on the same hardware.
#
# How it was found: the same search on C2, started from C1's result:
#   savgs-rig optimise scenarios/bump-c2.yaml --model linear --cutoff --decades 6 \
#     --max-evals 80 --set controller.actuator=dc_thesis --set friction.strut=none \
#     --set friction.rail_coulomb_N=0 --set 'controller.weights={r1: 1.596, r2: 1.0, r3: 2.592}' \
#     --set controller.link_stroke_weight=9.688e-07 --set controller.command_weight=0.003414 \
#     --set controller.cutoff_hz=24.41
# (this file's weights: +26.36 % in the search's runs at 0.5 ms). "Best found", not the
# best: one local search (Nelder-Mead).
#
name: bump-c2-lqr-dc
configuration: C2
model: multibody
duration_s: 8.0
timestep_s: 0.000125
seed: 0
road: {type: bump}
controller:
  type: lqr_filter_aware
  weights: {r1: 1.597, r2: 1.0, r3: 8.495}
  link_stroke_weight: 9.845e-07
  command_weight: 0.003391
  cutoff_hz: 24.26
  link_range_deg: [20, 160]
  actuator: dc_thesis
  control_dt_s: 0.004
  state: estimated
sensors: realistic
friction: {strut: none, rail_coulomb_N: 0.0}
