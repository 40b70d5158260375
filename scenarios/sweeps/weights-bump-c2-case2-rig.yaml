# The multibody carpet (SPEC section 7, the thesis's Figures 4.20-4.21) on the MuJoCo
# rig: C2 bump, link case 2 (0-180 deg), r2 = 1 with r1 (body acceleration) over the thesis's
# 1e-10..1e-3 (8 decades) and r3 (tyre deflection) over 1e-2..1e6 (9 decades: the
# thesis's 10..1e6 extended down to the shipped design's r3), the filter-aware LQR of
# scenarios/bump-c2-case2.yaml (0.7 Hz, its link-stroke and command weights) on the thesis's
# idealised hardware (servo_ideal, the exact state, ideal sensors, no friction).
# 8 x 9 = 72 rig runs of 8 s.
#
#   savgs-rig sweep scenarios/sweeps/weights-bump-c2-case2-rig.yaml --out runs/weights-bump-c2-case2-rig
#
# Measured: 72 runs in 25-32 s on 2 workers. The case-1 carpet's numbers
# (weights-bump-c2-rig.yaml) except in the 30 cells where case 1's range clamp acts (none
# here): those move by up to 3.4 % of their rms; the best cell is the same (+23.2 %, r1
# 1e-5, r3 100; passive 0.06005 m/s^2).
name: weights-bump-c2-case2-rig
base: ../bump-c2-case2.yaml
mode: grid
axes:
  controller.weights.r1: {log: [1.0e-10, 1.0e-3, 8]}
  controller.weights.r3: {log: [1.0e-2, 1.0e6, 9]}
