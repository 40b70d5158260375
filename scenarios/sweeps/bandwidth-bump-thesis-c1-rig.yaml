# The thesis's multibody bandwidth study (its Figure 4.19: the bump, best cut-off near
# 0.7 Hz) on the MuJoCo rig with the thesis's idealised hardware
# (scenarios/thesis-bump-c1.yaml: servo_ideal, the exact state, ideal sensors, no
# friction; the filter-aware LQR of that file, remade at each cut-off with its weights):
# 17 log-spaced cut-offs from 0.1 to 50 Hz (the thesis's 0.1-5 Hz extended as the
# hardware issue asks), and the passive rig (it ignores the cut-off: its 17 rows agree,
# which the plots check before drawing the passive level). 34 rig runs of 8 s.
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-bump-thesis-c1-rig.yaml --out runs/bandwidth-thesis-c1
#
# Measured: 34 runs in 15-20 s on 2 workers. The passive rig 0.05925 m/s^2
# (rms body acceleration) at every cut-off. The design: +0.5 % at 0.1 Hz, +10.7 % at 0.47 Hz,
# +20.6 % at 0.70 Hz (the command at the SAVGS block's speed cap 1.0 s of the 8 s), +33.0 %
# at 1.03 Hz and +34.9 % at 1.52 Hz with the command at the cap 4.9 s and 7.9 s (a relay
# loop: the gain is the cap's), then -5 % to -631 % with the cap held the whole run except
# an isolated +41.7 % at 7.2 Hz. The best cut-off whose command is at the cap under a
# quarter of the run is 0.70 Hz, the thesis's (README, "The thesis's studies").
name: bandwidth-bump-thesis-c1-rig
base: ../thesis-bump-c1.yaml
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 17]}
  controller.type: [passive, lqr_filter_aware]   # the passive reference, at each cut-off
