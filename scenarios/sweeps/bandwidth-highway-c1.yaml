# The bandwidth study (SPEC section 7, the thesis's Figure 4.2) as a sweep file: the
# SAVGS filter's cut-off 0.1-5 Hz, 25 log-spaced points, at the shipped highway
# design (scenarios/highway-c1.yaml: filter-aware LQR, linear model, C1).
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-highway-c1.yaml --out runs/bandwidth-c1
#
# method: exact gives each point's exact white-noise statistics (the stationary
# covariance of the continuous loop, batched; the numbers of
# `savgs-rig sweep scenarios/highway-c1.yaml bandwidth`), in well under a second.
# Remove it (method: run) to simulate each point as `savgs-rig run` does (6 s, seed 1).
# Measured (ideal actuator, the exact state: the thesis's idealised hardware): body
# acceleration improves with the cut-off over the whole range, +0.70 % at 1.36 Hz (the last
# cut-off whose 3-sigma link speed, 4.8 rad/s, is inside the MG996R's 6.16 rad/s), +1.71 /
# +2.07 % at 2.2 / 2.6 Hz (the thesis's 2.3-2.9 Hz band; link 9.5-11 rad/s), +3.44 % at 5 Hz
# (15 rad/s) (README, "The thesis's studies").
name: bandwidth-highway-c1
base: ../highway-c1.yaml
method: exact
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 5.0, 25]}
