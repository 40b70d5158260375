# The thesis's own design (the plant LQR, controller.type lqr: the filter left out of
# the design) in the multibody bandwidth study: the C1 bump on the MuJoCo rig with the
# thesis's idealised hardware (scenarios/thesis-bump-c1.yaml: servo_ideal, the exact
# state, ideal sensors, no friction), 17 log-spaced cut-offs from 0.1 to 50 Hz. Weights
# r1 5.62e-8, r2 1, r3 100: the best C1 plant LQR whose link returns within 1 deg on the
# linear model (notes/active-results.md, "The thesis's plant LQR"); the gain does not
# depend on the cut-off. With the passive rig at each cut-off (it ignores the cut-off:
# its rows agree, which the plots check). 34 rig runs of 8 s.
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-bump-lqr-c1-rig.yaml --out runs/bandwidth-lqr-c1
#
# Measured: 34 runs in 8-17 s on 2 workers. Passive 0.05925 m/s^2. The plant
# LQR: +0.3 % at 0.1 Hz, +17.2 % at 0.70 Hz, best +37.6 % at 1.52 Hz (the command at the
# speed cap 0.08 s), +30.8 % at 2.24 Hz, +20.5 % at 3.3 Hz, then worse than passive from 4.9
# Hz (-129 % to -1555 %). The link does not return to nominal (no summary field says so:
# its last sample on the rig): 2.0 deg below at 8 s at 0.7 Hz, 4.0 deg at 1.52 Hz.
name: bandwidth-bump-lqr-c1-rig
base: ../thesis-bump-c1.yaml
set:
  controller.link_stroke_weight: null
  controller.command_weight: null
  controller.weights.r1: 5.62e-8
  controller.weights.r3: 100.0
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 17]}
  controller.type: [passive, lqr]   # the passive reference, at each cut-off
