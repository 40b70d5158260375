# A road profile from a file on the linear model: configuration 1, the mini rig's scale.
#
# Road: scenarios/roads/hump-3m7.csv, height over distance (header x_m,z_m) at full
# scale, linear between its samples: a cosine road hump 3.7 m long and 75 mm high
# from 10 m (an assumption shaped like a road hump, not a measurement), on a flat
# 150 m road. Scaled to the mini rig as scenarios/iso-c-c1.yaml scales its road:
# length_scale 0.0667 (1/15: the 20 mm tyre against a car's 0.3 m), speed 30 km/h
# (8.33 m/s) times sqrt(1/15) = 2.152 m/s (Froude); so a 5.0 mm hump 0.247 m long
# passed in 0.115 s from 0.31 s. The run drives 4 s x 2.152 m/s x 15 = 129 m of the
# file's 150 m (a profile shorter than the run is refused, not padded).
#
# Gives: see README ("Scenarios"), `python -m savgs_rig.cli compare scenarios/profile-c1.yaml`.
# The cam cannot make this road; on the rig use the post exciter (the road's default)
# with --set model=multibody --set timestep_s=0.00025.
name: profile-c1
configuration: C1
model: linear
duration_s: 4.0
timestep_s: 0.0005
road: {type: profile, file: roads/hump-3m7.csv, speed_m_s: 2.152, length_scale: 0.0667}
controller:
  type: lqr_filter_aware
  weights: {r1: 1.0e-4, r2: 1.0e+4, r3: 1.0e+6}
  link_stroke_weight: 0.048
  command_weight: 1.09e-4
  cutoff_hz: 2.5
  link_range_deg: [20, 160]
  actuator: servo_ideal
  control_dt_s: 0.001
  state: measured            # the exact state, wheel speed and road included
# The thesis's idealised hardware, stated (the defaults are the realistic MG996R,
# sensors, estimator and friction: README, "Hardware").
sensors: ideal
friction: {strut: none, rail_coulomb_N: 0.0}
