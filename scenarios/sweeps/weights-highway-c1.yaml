# The linear carpet (SPEC section 7, the thesis's Figures 4.3-4.4) as a sweep file:
# r2 (strut deflection) and r3 (tyre deflection), 33 log-spaced values each from
# 1e-2 to 1e14, at the shipped highway design's r1 and filter settings
# (scenarios/highway-c1.yaml: filter-aware LQR, 2.5 Hz, linear model), on C1.
#
#   savgs-rig sweep scenarios/sweeps/weights-highway-c1.yaml --out runs/weights-c1
#
# method: exact gives each point's exact white-noise statistics, all 1089 designs
# solved as one batch (the numbers of `savgs-rig sweep scenarios/highway-c1.yaml
# weights`). method: run would simulate 1089 6 s runs instead.
name: weights-highway-c1
base: ../highway-c1.yaml
method: exact
mode: grid
axes:
  controller.weights.r2: {log: [1.0e-2, 1.0e14, 33]}
  controller.weights.r3: {log: [1.0e-2, 1.0e14, 33]}
