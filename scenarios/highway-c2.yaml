# Highway, configuration 2: the thesis's linear-model random-road study (chapter 4).
#
# Road: white-noise road velocity, intensity V = 2 pi eps_f v (eq. 3.66) with
# eps_f = 4.9e-6 m and v = 25 m/s (medium-quality road), 6 s as in the thesis,
# noise sampled and held at the timestep, seeded.
# Controller: the thesis's cost (r1 body acceleration, r2 strut deflection, r3 tyre
# deflection), cut-off 2.5 Hz (the thesis used 2.3-2.9 Hz here), link case 1
# (20-160 deg). The thesis's plant-only LQR gives no stable comfort gain through a
# 2.3-2.9 Hz filter on this road (its phase lag at the 4.7 Hz body mode; exact
# statistics over r1 1e-12..1e3, r2, r3 1e-4..1e12), so this scenario uses the
# filter-aware design (the LQR on the plant plus the SAVGS filter, weighting the
# link angle so it does not drift): exact statistics give -10.0 % body
# acceleration with tyre deflection +1.9 % worse. The link speed it needs (rms
# ~8 rad/s, peaks ~30 rad/s) is beyond the MG996R: the actuator is ideal, as in
# the thesis's linear runs, and the summary says the servo could not follow.
# The thesis's own weights (1e24 and up) stay reachable with --set.
name: highway-c2
configuration: C2
model: linear
duration_s: 6.0
timestep_s: 0.001
seed: 1
road: {type: highway, eps_f_m: 4.9e-6, speed_m_s: 25.0}
controller:
  type: lqr_filter_aware
  weights: {r1: 1.0e-4, r2: 1.0e+7, r3: 1.0e+8}
  cutoff_hz: 2.5
  link_range_deg: [20, 160]
  actuator: ideal
