# The bandwidth study (SPEC section 7, the thesis's Figure 4.2) as a sweep file: the
# SAVGS filter's cut-off 0.1-5 Hz, 25 log-spaced points, at the shipped highway
# design (scenarios/highway-c1.yaml: filter-aware LQR, linear model, 6 s, seed 1).
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-highway-c1.yaml --out runs/bandwidth-c1
#
# Each point is a simulated run (the summary's rms over the 6 s, one road sample):
# the exact white-noise statistics of the same study, batched over all cut-offs, are
# `savgs-rig sweep scenarios/highway-c1.yaml bandwidth` (kept: the sweep engine runs
# points as `savgs-rig run` does and has no exact-statistics path yet).
name: bandwidth-highway-c1
base: ../highway-c1.yaml
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 5.0, 25]}
