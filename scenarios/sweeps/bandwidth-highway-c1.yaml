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
name: bandwidth-highway-c1
base: ../highway-c1.yaml
method: exact
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 5.0, 25]}
