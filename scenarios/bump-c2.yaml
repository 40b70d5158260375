# Bump, configuration 2, link case 1: the thesis's multibody study (chapter 4), provisional.
name: bump-c2
configuration: C2
model: linear
duration_s: 8.0
timestep_s: 0.001
seed: 0
road: {type: bump}
controller:
  type: lqr_filter_aware
  weights: {r1: 1.0e-6, r2: 1.0, r3: 3.16}
  link_stroke_weight: 3.16e-10
  command_weight: 1.78e-14
  cutoff_hz: 0.7
  link_range_deg: [20, 160]
  actuator: servo
