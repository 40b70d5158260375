# The thesis's own design (the plant LQR, controller.type lqr: the filter left out of
# the design) in the multibody bandwidth study: the C2 bump on the MuJoCo rig with the
# thesis's idealised hardware (scenarios/thesis-bump-c2.yaml: servo_ideal, the exact
# state, ideal sensors, no friction), 17 log-spaced cut-offs from 0.1 to 50 Hz. Weights
# r1 5.62e-4, r2 1, r3 1.78e5: the best C2 plant LQR whose link returns within 1 deg on the
# linear model (notes/active-results.md, "The thesis's plant LQR"); the gain does not
# depend on the cut-off. With the passive rig at each cut-off (it ignores the cut-off:
# its rows agree, which the plots check). 34 rig runs of 8 s.
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-bump-lqr-c2-rig.yaml --out runs/bandwidth-lqr-c2
#
# Measured: 34 runs in 10-18 s on 2 workers. Passive 0.06005 m/s^2. The plant
# LQR: +0.4 % at 0.1 Hz, +16.9 % at 0.70 Hz, best +29.7 % at 1.52 Hz (the command never at
# the speed cap), +19.9 % at 2.24 Hz, +4.6 % at 3.3 Hz, then worse than passive from 4.9 Hz
# (-11 % to -279 %). The link does not return to nominal (no summary field says so: its
# last sample on the rig): 5.7 deg below at 8 s at 0.7 Hz, 4.6 deg at 1.52 Hz.
name: bandwidth-bump-lqr-c2-rig
base: ../thesis-bump-c2.yaml
set:
  controller.link_stroke_weight: null
  controller.command_weight: null
  controller.weights.r1: 5.62e-4
  controller.weights.r3: 1.78e+5
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 17]}
  controller.type: [passive, lqr]   # the passive reference, at each cut-off
