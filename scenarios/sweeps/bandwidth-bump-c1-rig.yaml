# The bandwidth study on the MuJoCo rig (the thesis's Figure 4.19: the multibody
# bump, where it found its best cut-off near 0.7 Hz) at the shipped C1 bump design
# (scenarios/bump-c1.yaml: filter-aware LQR, MG996R-limited servo, cam exciter,
# 8 s), cut-off 0.1-5 Hz, 13 log-spaced points: 13 rig runs (0.3-0.9 s each).
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-bump-c1-rig.yaml --out runs/bandwidth-rig
name: bandwidth-bump-c1-rig
base: ../bump-c1.yaml
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 5.0, 13]}
