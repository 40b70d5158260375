# The geometry study on the rig: the single link's length l_SL at 3, 5, 7 and 10 mm,
# passive and active, on the thesis's bump with its idealised hardware
# (scenarios/thesis-bump-c1.yaml: filter-aware LQR at its own weights, 0.7 Hz, the
# ideal servo, the exact state, no friction; multibody rig, C1, 8 s).
#
#   savgs-rig sweep scenarios/sweeps/geometry-bump-c1-rig.yaml --out runs/geometry-rig
#
# Each point's rig is built from its corner (vehicle.geometry.l_sl_mm: the MJCF's link,
# the strut's free length so it settles at alpha_la_eq, the controller's Gamma tables
# and design model; tests/test_geometry_overrides.py checks the lever, k_eq and the
# link's static torque on the rig). 8 points in 4.2 s on 2 workers.
# Measured (PC against the passive of the same length; the weights held at the shipped
# ones): body acceleration +13.3 / +20.8 / +26.4 / +31.6 % (thesis-bump-c1.yaml's rig
# +20.8 % at 5 mm), tyre deflection +10.1 / +15.7 / +19.9 / +24.5 %; the passive barely
# moves (rms body acceleration 0.0593 to 0.0591 m/s^2), so here the gain is the active
# corner's: a longer lever gives more stroke per radian, the link's peak speed falls
# (1.72 / 1.39 / 1.19 / 0.99 rad/s) and its peak torque rises with the static preload
# m_s g Gamma (0.020 / 0.032 / 0.045 / 0.063 N m), all inside the MG996R's 6.16 rad/s
# and 0.922 N m; the body-to-wheel travel the link adds grows (rms 0.36 / 0.43 / 0.69 /
# 1.98 mm, inside y2_max / 3 = 6.0 mm). Every point is within limits and constraints.
# But the design is the 5 mm one: from 7 mm the SAVGS block's command chatters at the
# control rate once the bump starts (the commanded angle flips by about 0.1 rad every
# 4 ms step, so the block sits at its command speed cap 4.8 s of the 8 s, against 0.97 s
# at 5 mm; the same on the linear model, 4.82 s), and the ideal servo's lag smooths it
# out of the link's motion. The longer links' gains are that design's; none was re-tuned
# here (`python -m savgs_rig.studies.tuning bump scenarios/thesis-bump-c1.yaml --set
# vehicle.geometry.l_sl_mm=7` would search one).
name: geometry-bump-c1-rig
base: ../thesis-bump-c1.yaml
mode: grid
axes:
  vehicle.geometry.l_sl_mm: [3.0, 5.0, 7.0, 10.0]
  controller.type: [passive, lqr_filter_aware]
