# Bump, configuration 2, the best LQR found on the thesis's DC motor with the realistic
# sensors and estimator (issue 10: the MPC "at least 5 points above the best LQR that
# keeps the same limits on the same hardware").
#
# Measured (8 s, `savgs-rig compare scenarios/bump-c2-lqr-dc.yaml`; dc_thesis, realistic
# sensors, the Kalman estimator, frictionless rig at the MPC files' 0.125 ms): rig body
# acceleration +26.9 % (linear model +23.3 %), tyre deflection +35.0 %; every
# verdict check passes. scenarios/bump-c2-mpc-dc.yaml gives +65.9 % on the same hardware.
#
# How it was found: the filter-aware LQR (SAVGS block with its low pass) searched
# from bump-c1-lqr-dc.yaml's weights on C2 (`savgs-rig optimise scenarios/bump-c2.yaml
# --model linear --cutoff --decades 6 --max-evals 80`): +26.4 % on the linear model in
# the search's own runs (0.5 ms step). "Best found", not the best: the search is local.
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
