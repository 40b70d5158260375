# Bump, configuration 1, the best LQR found on the thesis's DC motor with the realistic
# sensors and estimator (issue 10: the MPC "at least 5 points above the best LQR that
# keeps the same limits on the same hardware").
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c1-lqr-dc.yaml`; dc_thesis, realistic
# sensors, the Kalman estimator, frictionless rig at the MPC files' 0.125 ms): rig body
# acceleration +19.2 % (linear model +16.8 %), tyre deflection +30.6 %; every
# verdict check passes. scenarios/bump-c1-mpc-dc.yaml gives +59.4 % on the same hardware.
#
# How it was found: the filter-aware LQR (SAVGS block with its low pass) searched
# from bump-c1.yaml's design with unit weights r1 = r3 = 1 and five starting cut-offs
# and weight sets (0.7-100 Hz; `savgs-rig optimise --model linear --cutoff --decades 6
# --max-evals 80`, each a local Nelder-Mead search): the best, +17.7 % on the linear
# model in the search's own runs (0.5 ms step). "Best found", not the best: the search is local.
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
