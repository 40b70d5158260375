name: bump-c1
configuration: C1
model: linear
duration_s: 8.0
timestep_s: 0.001
seed: 0
road: {type: bump}
controller:
  type: lqr
  weights: {r1: 1.0e-4, r2: 1.0, r3: 100.0}
  cutoff_hz: 0.7
  link_range_deg: [20, 160]
  actuator: ideal
