# The linear carpet as the thesis drew it (SPEC section 7: its plant LQR, r1 = 1, r2 and
# r3 swept over decades; Figures 4.3-4.4, 4.13-4.14): controller.type lqr (the filter
# left out of the design), r2 x r3, 33 log-spaced values each from 1e-2 to 1e14, at the
# C1 highway file's 2.5 Hz filter (scenarios/highway-c1.yaml: linear model, link case 1,
# the thesis's idealised hardware: ideal actuator, the exact state, no friction).
#
#   savgs-rig sweep scenarios/sweeps/weights-highway-lqr-c1.yaml --out runs/weights-lqr-c1
#
# method: exact: all 1089 designs as one batch. Measured (2-5 s): 507 of the 1089
# designs are stable through the 2.5 Hz filter, none beats passive (best -0.23 % at r2
# 1e-2, r3 1e8, the link winding: 3-sigma angle 133 rad, speed 51 rad/s), none is
# feasible. The shipped filter-aware carpet: weights-highway-c1.yaml.
name: weights-highway-lqr-c1
base: ../highway-c1.yaml
method: exact
set:
  controller.type: lqr
  controller.link_stroke_weight: null
  controller.command_weight: null
  controller.weights.r1: 1.0
mode: grid
axes:
  controller.weights.r2: {log: [1.0e-2, 1.0e14, 33]}
  controller.weights.r3: {log: [1.0e-2, 1.0e14, 33]}
