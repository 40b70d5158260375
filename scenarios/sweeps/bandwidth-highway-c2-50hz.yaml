# The bandwidth study to 50 Hz (the hardware issue asks past the thesis's 5 Hz) on
# configuration 2: the SAVGS filter's cut-off 0.1-50 Hz, 28 log-spaced points, at the
# shipped C2 highway design (scenarios/highway-c2.yaml: filter-aware LQR remade at each
# cut-off with the file's weights, linear model, the thesis's idealised hardware: ideal
# actuator, the exact state, no friction).
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-highway-c2-50hz.yaml --out runs/bandwidth-c2-50hz
#
# method: exact: each point's exact white-noise statistics (batched Lyapunov).
# Measured: body acceleration +0.78 % at 0.79 Hz (the last cut-off whose 3-sigma link
# speed, 5.5 rad/s, is inside the MG996R's 6.16 rad/s), +2.05 % at 2.5 Hz, a maximum of
# +15.6 % at 12.6 Hz (link speed 3-sigma 50 rad/s), then worse than passive from 25 Hz
# (-88 % at 50 Hz) (README, "The thesis's studies").
name: bandwidth-highway-c2-50hz
base: ../highway-c2.yaml
method: exact
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 28]}
