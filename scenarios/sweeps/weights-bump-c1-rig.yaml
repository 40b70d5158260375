# The multibody carpet (SPEC section 7, the thesis's Figures 4.20-4.21) on the MuJoCo
# rig: C1 bump, link case 1 (20-160 deg), r2 = 1 with r1 (body acceleration) over the thesis's
# 1e-10..1e-3 (8 decades) and r3 (tyre deflection) over 1e-2..1e6 (9 decades: the
# thesis's 10..1e6 extended down to the shipped design's r3), the filter-aware LQR of
# scenarios/thesis-bump-c1.yaml (0.7 Hz, its link-stroke and command weights) on the thesis's
# idealised hardware (servo_ideal, the exact state, ideal sensors, no friction).
# 8 x 9 = 72 rig runs of 8 s.
#
#   savgs-rig sweep scenarios/sweeps/weights-bump-c1-rig.yaml --out runs/weights-bump-c1-rig
#
# Measured: 72 runs in 28-35 s on 2 workers. Every cell beats the passive rig's
# 0.05925 m/s^2 (its passive: bandwidth-bump-thesis-c1-rig.yaml): +9.5 % (r1 1e-3, r3 1e-1)
# to +20.8 % (r1 1e-6, r3 1e-1, the command at the speed cap 0.98 s); 47 cells hold the
# command at the cap more than 2 s, 21 touch the 20/160 deg range clamp.
name: weights-bump-c1-rig
base: ../thesis-bump-c1.yaml
mode: grid
axes:
  controller.weights.r1: {log: [1.0e-10, 1.0e-3, 8]}
  controller.weights.r3: {log: [1.0e-2, 1.0e6, 9]}
