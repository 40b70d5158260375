# The bandwidth study to 50 Hz (the hardware issue asks past the thesis's 5 Hz) on
# configuration 1: the SAVGS filter's cut-off 0.1-50 Hz, 28 log-spaced points, at the
# shipped C1 highway design (scenarios/highway-c1.yaml: filter-aware LQR remade at each
# cut-off with the file's weights, linear model, the thesis's idealised hardware: ideal
# actuator, the exact state, no friction).
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-highway-c1-50hz.yaml --out runs/bandwidth-c1-50hz
#
# method: exact: each point's exact white-noise statistics (batched Lyapunov).
# Measured: body acceleration +0.58 % at 1.26 Hz (the last cut-off whose 3-sigma link
# speed, 4.2 rad/s, is inside the MG996R's 6.16 rad/s), +1.99 % at 2.5 Hz, rising to a
# maximum of +20.3 % at 25 Hz (link speed 3-sigma 59 rad/s), then falling (+0.5 % at 50
# Hz): the design's weights were tuned at 2.5 Hz (README, "The thesis's studies").
name: bandwidth-highway-c1-50hz
base: ../highway-c1.yaml
method: exact
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 28]}
