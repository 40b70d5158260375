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
# Measured: best cell +90.9 % (r2 1e14, r3 1; link speed 3-sigma 209 rad/s), 811 of 1089
# cells better than passive, 181 feasible (the exact judge: stable, tyre not worse, the
# link's 3-sigma angle in range and speed and torque inside the MG996R's), the best
# feasible +0.95 % (r2 3.2e3, r3 3.2e4, link 5.1 rad/s).
name: weights-highway-c1
base: ../highway-c1.yaml
method: exact
mode: grid
axes:
  controller.weights.r2: {log: [1.0e-2, 1.0e14, 33]}
  controller.weights.r3: {log: [1.0e-2, 1.0e14, 33]}
