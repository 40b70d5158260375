# The geometry study as a sweep file: the single link's length l_SL from 3 to 10 mm
# (the thesis's 5 mm in the middle), 15 linear points, at the shipped highway design
# (scenarios/highway-c1.yaml: filter-aware LQR at its own weights, 2.5 Hz, ideal
# actuator, linear model, C1).
#
#   savgs-rig sweep scenarios/sweeps/geometry-highway-c1.yaml --out runs/geometry-c1
#
# vehicle.geometry.<field> takes any geometry field of a vehicle file in its units (mm,
# deg; savgs_rig/vehicle/schema.py GEOMETRY_FIELDS); each point's corner is checked as a
# vehicle file with that value would be (a geometry that does not close is exit 2 before
# the sweep starts). The static pose stays alpha_la_eq (the strut's free length follows
# the geometry), so k_eq, c_eq and Gamma of the linear model change with the point.
# method: exact gives each point's exact white-noise statistics (the numbers of
# `savgs-rig sweep scenarios/highway-c1.yaml geometry --field l_sl --values
# 0.003:0.010:15 --carpet-points 0`, to 1e-9; tests/test_geometry_overrides.py), 15
# points in 1.1 s. Remove it (method: run) to simulate each point as `savgs-rig run`
# does; add `model: [multibody]` under set: (and a rig road) for the rig.
# Measured, the weights held at the shipped ones (not re-tuned per geometry): body
# acceleration +0.99 % at 3 mm, +1.98 % at 5 mm (highway-c1.yaml's exact +2.0 %), +3.99 %
# at 10 mm; tyre deflection +0.53 / +1.13 / +2.59 %; Gamma grows with the link (4.2, 6.9,
# 13.5 mm/rad) and with it the link's 3-sigma torque (0.076 / 0.125 / 0.244 N m). No point
# is feasible: the link's 3-sigma speed, 8.9 / 10.7 / 11.3 rad/s, is over the MG996R's
# 6.16 rad/s at every length (exact.over_speed; this design already is at 5 mm). Against
# C2's passive (as shipped) every point is 7.7-8.0 % worse in body acceleration.
# Most of the PC's rise is the passive's fall: each point is judged against the passive
# of its own geometry, and a longer link stiffens it (k_eq 399 / 405 / 420 N/m, passive
# rms body acceleration 9.93 / 10.01 / 10.20 m/s^2), while the active corner gains only
# 0.35 % from 3 to 10 mm (9.827 to 9.793 m/s^2). curves.png draws each point's passive.
# The old kind's per-geometry weight carpet (best feasible design at each length) is
# not a column here: add controller.weights.r2 / r3 axes to the grid for it.
name: geometry-highway-c1
base: ../highway-c1.yaml
method: exact
mode: grid
axes:
  vehicle.geometry.l_sl_mm: {lin: [3.0, 10.0, 15]}
