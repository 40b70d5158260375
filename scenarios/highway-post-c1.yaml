# Random road on the MuJoCo rig: configuration 1, the post exciter, the link servo.
#
# The thesis's highway (white road velocity, eps_f = 4.9e-6 m, V = 2 pi eps_f v) at the
# speed the thesis scaled its bump to for the mini rig, v = 0.2777 m/s (the 14 cm bump at
# 2 Hz), instead of 25 m/s: at 25 m/s the passive rig's tyre deflection rms is 2.5 mm
# against the 2.19 mm static deflection and the wheel is off the road most of the time.
# The post plate follows the road height; noise sampled and held at the physics step.
# Physics 0.25 ms (at 0.5 ms the active run's wishbone loop opens by more than 10 um
# under the post's velocity steps and the run is refused; 1 ms fails at once), control
# 1 kHz, 6 s, seed 1.
#
# Lift-off: even this road lifts the tyre (summary diagnostics tyre_liftoff_s): the
# post's held white velocity (std sqrt(V/dt), 0.18 m/s at this step) kicks the few-gram
# contact body off the plate for 0.54 s of the 6 s, passive and active alike. The
# number depends on the step because the road's bandwidth does (1/(2 dt)). The passive
# rms of body acceleration, strut and tyre deflection agree with the linear model's
# (same road samples) to 0.5 %: the bouncing contact body barely loads the tyre spring.
#
# Controller: the filter-aware LQR at 2.5 Hz (the thesis's highway cut-off range), link
# case 1, the MG996R servo. Weights: savgs_rig.studies.tuning.tune_highway(
# "scenarios/highway-post-c1.yaml") (exact statistics on the linear model: stable, tyre
# not worse, 2-sigma commanded and actual link angle inside the range and 2-sigma link
# speed command inside the servo's 6.16 rad/s; then the time domain within 3 points).
#   python -m savgs_rig.studies.tuning highway scenarios/highway-post-c1.yaml
# Result: linear model exact +3.0 % body acceleration, time domain +2.8 %; on the rig
# +2.9 %, tyre deflection +1.7 %, strut deflection +1.5 %, body-to-wheel travel -108 %;
# link 81..98 deg, speed peak 1.6 rad/s, torque peak 0.042 N m, inside the servo's
# limits (notes/active-results.md). The servo's speed limit on the link speed command
# is what bounds the gain here: designs that need more (exact +19 %) lose it all.
name: highway-post-c1
configuration: C1
model: multibody
duration_s: 6.0
timestep_s: 0.00025
seed: 1
road: {type: highway, eps_f_m: 4.9e-6, speed_m_s: 0.2777, exciter: post}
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
