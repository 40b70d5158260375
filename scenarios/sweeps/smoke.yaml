# A handful of points on both models that runs in seconds: the sweep engine's smoke
# test (tests/test_sweep_engine.py and .ci/gate run it).
#
#   savgs-rig sweep scenarios/sweeps/smoke.yaml --out runs/smoke
#
# The thesis's idealised C1 bump (thesis-bump-c1.yaml: cam exciter, filter-aware LQR,
# 0.7 Hz) cut to 4 s (the bump's peak is at 3.3 s), passive and active, on the linear model and the MuJoCo rig,
# 2 x 2 = 4 points.
name: smoke
base: ../thesis-bump-c1.yaml
set:
  duration_s: 4.0
mode: grid
axes:
  model: [linear, multibody]
  controller.type: [passive, lqr_filter_aware]
