# The linear carpet (SPEC section 7, the thesis's Figures 4.3-4.4, 4.13-4.14) with link
# case 2 (0-180 deg, set below as the case-2 scenarios set it): r2 (strut deflection)
# and r3 (tyre deflection), 33 log-spaced values each from 1e-2 to 1e14, at the shipped
# C1 highway design's r1 and filter settings (scenarios/highway-c1.yaml: filter-aware
# LQR, 2.5 Hz, linear model, the thesis's idealised hardware: ideal actuator, the exact
# state, no friction).
#
#   savgs-rig sweep scenarios/sweeps/weights-highway-c1-case2.yaml --out runs/weights-c1-case2
#
# method: exact: all 1089 designs solved as one batch. Measured: the same rms as case 1 in every cell
# (weights-highway-c1.yaml; the exact loop is linear: the range enters only the
# feasibility judge, the link's 3-sigma angle inside it): best cell +90.9 % (r2 1e14, r3 1,
# link speed 3-sigma 209 rad/s), 811 of 1089 cells better than passive, 181 feasible, the
# best feasible +0.95 % (r2 3.2e3, r3 3.2e4).
name: weights-highway-c1-case2
base: ../highway-c1.yaml
method: exact
set:
  controller.link_range_deg: [0, 180]
mode: grid
axes:
  controller.weights.r2: {log: [1.0e-2, 1.0e14, 33]}
  controller.weights.r3: {log: [1.0e-2, 1.0e14, 33]}
