# ISO 8608 class C road on the linear model: configuration 1, the mini rig's length scale.
#
# Road: class C (G_d(n0) = 256e-6 m^3 at n0 = 0.1 cycles/m, the class's geometric mean,
# waviness 2; model/roads.py Iso8608Road, sum of 1637 seeded sinusoids), scaled to the
# mini rig with length_scale 1/15 (0.0667): the rig's 20 mm tyre radius against a car's
# 0.3 m, and the body mode's sqrt(k_eq/m_s)/2pi = 4.7 Hz against a car's 1.2 Hz (ratio
# 3.9 = sqrt(15): Froude similarity, same g). Heights and lengths times 1/15 (band
# 0.165-42.4 cycles/m, PSD level 1/15 of the class's), speed 25 m/s times sqrt(1/15) =
# 6.455 m/s (Froude). The thesis's highway is a class C road too (eps_f = 4.9e-6 m is
# G_d(n0) = eps_f / (pi n0^2) = 156e-6 m^3) but was not scaled.
#
# Gives (measured, `savgs-rig compare scenarios/iso-c-c1.yaml`): passive body
# acceleration 1.62 m/s^2 rms, ISO 2631-1 Wk-weighted 1.36 m/s^2 (unscaled weighting),
# VDV 2.80 m/s^1.75, MTVV 1.67 m/s^2 (ratios 1.23 and 1.32: the basic a_w method
# applies); tyre deflection 0.41 mm rms against the 2.19 mm static deflection, dynamic
# tyre load 20 % rms, 72 % peak, no lift-off on the linear model. Active (the
# controller of scenarios/highway-post-c1.yaml, not tuned for this road): a_w +4.7 %,
# body acceleration +3.0 %, tyre deflection +1.8 %, link 83-101 deg, 2.7 rad/s peak
# (inside the servo's 6.16 rad/s; 1.04 s at the SAVGS block's command speed cap).
# The cam cannot make this road; on the rig use the post exciter (the road's default)
# with --set model=multibody --set timestep_s=0.00025.
name: iso-c-c1
configuration: C1
model: linear
duration_s: 6.0
timestep_s: 0.0005
seed: 1
road: {type: iso8608, class: C, speed_m_s: 6.455, length_scale: 0.0667}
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
