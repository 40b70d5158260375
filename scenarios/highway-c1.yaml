# Highway, configuration 1: the thesis's linear-model random-road study (chapter 4).
#
# Road: white-noise road velocity of intensity V = 2 pi eps_f v (eq. 3.66), eps_f =
# 4.9e-6 m, v = 25 m/s (a medium-quality road), 6 s as in the thesis, noise sampled and
# held at the 1 ms timestep, seed 1. Linear model (the mini rig does not survive this
# road: tyre deflection rms 2.5 mm against the 2.19 mm static deflection; see
# highway-post-c1.yaml for the rig).
#
# Controller: the thesis's plant LQR gives no stable comfort gain through a 2.3-2.9 Hz
# filter on this road, so this is the filter-aware design (synthesis.filter_aware_lqr;
# the filter inside the design, the link angle weighted so it does not drift), cut-off
# 2.5 Hz (the thesis: 2.3-2.9 Hz), link case 1 (20-160 deg), ideal actuator as in the
# thesis's linear runs (the summary's within_limits checks it against the MG996R).
#
# Weights: savgs_rig.studies.tuning.tune_highway("scenarios/highway-c1.yaml"): exact statistics
# (Lyapunov) of 864 filter-aware designs (r1 1e-4, r2 1e4..1e9, r3 1e5..1e10,
# link-stroke and command weights 0.1..100 and 1..1e5 times their defaults); feasible
# when stable, tyre deflection not worse than passive and the commanded and actual link
# angles' 2-sigma swings inside the range; the 12 most comfortable re-run in the time
# domain, the choice the best whose time-domain gain is within 3 points of its exact one
# with the command on the range ends under 5 % of the run. Rerun (seconds):
#   python -m savgs_rig.studies.tuning highway scenarios/highway-c1.yaml
#
# Result (passive vs active):
#   exact:       body acceleration +2.0 %, strut deflection +1.5 %, tyre +1.1 %
#   time domain: body acceleration +1.5 %, strut deflection +0.6 %, tyre +0.8 %
#   body-to-wheel travel (susp_defl) -36 % (exact); commanded angle rms 26 deg (on the
#     range ends 0.8 % of the run), link angle rms 16 deg; link speed rms 3.6 rad/s,
#     peak 10.8 rad/s: beyond the MG996R's 6.16 rad/s (within_limits false), torque peak
#     0.14 N m.
#
# The trade-off is the result (SPEC section 4; notes/active-results.md): with the
# commanded angle free to wind (rms 1065 deg, the thesis's unclamped integrator) the
# exact statistics give +37.0 % at a link speed rms of 27 rad/s; keeping it inside the
# link's range leaves a few percent. The thesis's own weights (1e24 and up) stay
# reachable with --set.
name: highway-c1
configuration: C1
model: linear
duration_s: 6.0
timestep_s: 0.001
seed: 1
road: {type: highway, eps_f_m: 4.9e-6, speed_m_s: 25.0}
controller:
  type: lqr_filter_aware
  weights: {r1: 0.0001, r2: 1.0e+4, r3: 1.0e+5}
  link_stroke_weight: 0.048
  command_weight: 1.09e-5
  cutoff_hz: 2.5
  link_range_deg: [20, 160]
  actuator: ideal
  state: measured            # the exact state, wheel speed and road included
# The thesis's idealised hardware, stated (the defaults are the realistic MG996R,
# sensors, estimator and friction: README, "Hardware").
sensors: ideal
friction: {strut: none, rail_coulomb_N: 0.0}
