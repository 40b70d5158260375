# PROPOSED, NOT A WINNING DESIGN: bump, configuration 1, link case 1, realistic MG996R
# hobby servo (controller.actuator: mg996r). notes/hardware-design.md has the why.
#
# The least-bad design found for this servo: the shipped filter-aware LQR with the
# command weight raised 1e6 times (1.78e-14 -> 1.78e-8) and the link-stroke weight 10
# times, so the link barely moves (about 89.5..90.4 deg). It FAILS the verdict on
# body acceleration: linear -2.7 %, rig -2.1 % (body acc); tyre +0.4 / +0.5 %, strut +0.7 / +0.7 %.
# No searched design beats passive with the servo as modelled (20 ms frames, 0.45 deg
# deadband, internal loop 200 1/s, 1 deg backlash): every 20 ms frame is a 5 ms burst
# of strut-top speed that reaches the body through the damper.
#
# Found by: python -m savgs_rig.studies.servo_design scenarios/bump-c1.yaml
#   (79 linear runs, mg996r, control at 1 ms; the best 3 re-run on the rig).
# control_dt_s 0.001: the servo model is stepped at the control period, so its 5 ms
# loop is resolved only at 1 ms or less (4 ms reads -79 % for the shipped design where
# 1 ms reads -109 %; 20 ms an artefactual +14.5 %).
name: bump-c1-mg996r
configuration: C1
model: multibody
duration_s: 8.0
timestep_s: 0.0005
seed: 0
road: {type: bump}
controller:
  type: lqr_filter_aware
  weights: {r1: 1.0e-6, r2: 1.0, r3: 0.0316}
  link_stroke_weight: 1.78e-9
  command_weight: 1.78e-8
  cutoff_hz: 0.7
  link_range_deg: [20, 160]
  actuator: mg996r
  control_dt_s: 0.001
