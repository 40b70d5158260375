# The linear carpet (SPEC section 7, the thesis's Figures 4.3-4.4) as a sweep file:
# r2 (strut deflection) and r3 (tyre deflection) over decades at the shipped
# highway design's r1 and filter settings (scenarios/highway-c1.yaml, C1):
# 15 x 15 = 225 simulated 6 s runs on the linear model (about 50 ms each).
#
#   savgs-rig sweep scenarios/sweeps/weights-highway-c1.yaml --out runs/weights-c1
#
# The exact white-noise statistics of a carpet (33 x 33 from 1e-2 to 1e14 in well
# under 2 s) stay `savgs-rig sweep scenarios/highway-c1.yaml weights`: the engine
# simulates each point as `savgs-rig run` does and has no exact-statistics path yet.
name: weights-highway-c1
base: ../highway-c1.yaml
mode: grid
axes:
  controller.weights.r2: {log: [1.0e-2, 1.0e12, 15]}
  controller.weights.r3: {log: [1.0e-2, 1.0e12, 15]}
