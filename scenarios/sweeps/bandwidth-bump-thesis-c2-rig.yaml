# The thesis's multibody bandwidth study (its Figure 4.19: the bump, best cut-off near
# 0.7 Hz) on the MuJoCo rig with the thesis's idealised hardware
# (scenarios/thesis-bump-c2.yaml: servo_ideal, the exact state, ideal sensors, no
# friction; the filter-aware LQR of that file, remade at each cut-off with its weights):
# 17 log-spaced cut-offs from 0.1 to 50 Hz (the thesis's 0.1-5 Hz extended as the
# hardware issue asks), and the passive rig (it ignores the cut-off: its 17 rows agree,
# which the plots check before drawing the passive level). 34 rig runs of 8 s.
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-bump-thesis-c2-rig.yaml --out runs/bandwidth-thesis-c2
#
# Measured: 34 runs in 9-17 s on 2 workers. The passive rig 0.06005 m/s^2
# (rms body acceleration) at every cut-off. The design: +0.6 % at 0.1 Hz, +11.7 % at 0.47 Hz,
# +22.9 % at 0.70 Hz (the command at the SAVGS block's speed cap 0.95 s of the 8 s), +34.4 %
# / +34.3 % at 1.03 / 1.52 Hz with the command at the cap 4.9 s / 7.5 s (a relay loop),
# then -56 % to -350 % with the cap held the whole run except isolated +54.3 % at 4.9 Hz
# and +36.6 % at 7.2 Hz. The best cut-off whose command is at the cap under a quarter of
# the run is 0.70 Hz, the thesis's (README, "The thesis's studies").
name: bandwidth-bump-thesis-c2-rig
base: ../thesis-bump-c2.yaml
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 17]}
  controller.type: [passive, lqr_filter_aware]   # the passive reference, at each cut-off
