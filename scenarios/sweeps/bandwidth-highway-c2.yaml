# The bandwidth study (SPEC section 7, the thesis's Figure 4.2) on configuration 2:
# the SAVGS filter's cut-off 0.1-5 Hz, 25 log-spaced points, at the shipped C2 highway
# design (scenarios/highway-c2.yaml: filter-aware LQR remade at each cut-off with the
# file's weights, linear model, the thesis's idealised hardware: ideal actuator, the
# exact state, no friction).
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-highway-c2.yaml --out runs/bandwidth-c2
#
# method: exact: each point's exact white-noise statistics (batched Lyapunov), 2.5 s
# with start-up. Measured: body acceleration improves with the cut-off over the whole
# range (+0.001 % at 0.1 Hz, +0.84 % at 0.83 Hz, +1.85 / +2.13 % at 2.2 / 2.6 Hz, the
# thesis's 2.3-2.9 Hz band, +5.9 % at 5 Hz); from 0.98 Hz the link's 3-sigma speed (6.8
# rad/s) is past the MG996R's 6.16 rad/s, so the best cut-off inside the servo's speed is
# 0.83 Hz (5.8 rad/s) (README, "The thesis's studies").
name: bandwidth-highway-c2
base: ../highway-c2.yaml
method: exact
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 5.0, 25]}
