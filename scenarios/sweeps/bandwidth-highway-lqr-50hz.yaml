# The thesis's own design in the bandwidth study: the plant LQR (controller.type lqr:
# the filter left out of the design, as the thesis designed it; the gain does not
# depend on the cut-off, only the loop through the filter does), cut-off 0.1-50 Hz, 28
# log-spaced points, C1 and C2 (one curve each), linear highway, the thesis's
# idealised hardware (scenarios/highway-c1.yaml: ideal actuator, the exact state, no
# friction). Weights r1 = 1, r2 = 1, r3 = 1e8 for both configurations: the plant LQR's
# best body acceleration on a 17 x 17 exact carpet of r2, r3 (1e-2..1e14) at 2.5 Hz on C1.
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-highway-lqr-50hz.yaml --out runs/bandwidth-lqr
#
# method: exact (batched Lyapunov). Measured: body acceleration worse than passive (by under 0.3 %) from 0.1 Hz
# up to 3.2 Hz on C1 (-0.23 % at 2.5 Hz; C2 +0.58 % at 2.5 Hz), better above (C1 +45.5 % at
# 25 Hz, C2 +41.6 % at 20 Hz) with link speeds of 118-131 rad/s (3-sigma) and the link's
# angle winding (3-sigma 122-133 rad: the plant LQR's near-neutral mode, SPEC section 4):
# no cut-off is feasible for the MG996R (README, "The thesis's studies").
name: bandwidth-highway-lqr-50hz
base: ../highway-c1.yaml
method: exact
set:
  controller.type: lqr
  controller.link_stroke_weight: null
  controller.command_weight: null
  controller.weights.r1: 1.0
  controller.weights.r2: 1.0
  controller.weights.r3: 1.0e+8
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 28]}
  configuration: [C1, C2]
