# The thesis's bandwidth study (its Figure 4.19: the multibody bump, best cut-off near
# 0.7 Hz) on the MuJoCo rig: the thesis file's design (scenarios/thesis-bump-c1.yaml,
# filter-aware LQR) on the realistic hardware of scenarios/bump-c1.yaml (MG996R hobby
# servo with 50 Hz frames, deadband, backlash, gear friction and rotor inertia;
# realistic sensors and the Kalman estimator; the strut's and the rails' friction), the
# thesis's 0.1-5 Hz extended to 50 Hz: 17 log-spaced cut-offs of the SAVGS block's
# filter, the design remade at each (the filter-aware LQR has the filter in its plant).
# The passive reference: `savgs-rig run scenarios/bump-c1.yaml --set
# controller.type=passive`. README ("Hardware") reports where the best cut-off lies.
#
#   savgs-rig sweep scenarios/sweeps/bandwidth-bump-c1-rig.yaml --out runs/bandwidth-rig
name: bandwidth-bump-c1-rig
base: ../thesis-bump-c1.yaml
set:
  controller.actuator: mg996r
  controller.state: estimated
  sensors: realistic
  friction.strut: table_2_2
  friction.rail_coulomb_N: 0.05
mode: grid
axes:
  controller.cutoff_hz: {log: [0.1, 50.0, 17]}
