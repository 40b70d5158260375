# Bump, configuration 2, link case 1 (20-160 deg): the thesis's multibody study (chapter 4).
#
# Default model: the MuJoCo rig (`savgs-rig run` runs the rig the product is named for);
# the energy-equivalent linear model with --set model=linear. `savgs-rig compare` on
# the case-1 files is the CI gate (.ci/gate).
#
# Road: the eccentric-cam bump of eq. 3.69-3.71 (3.48 mm high, 6T-7T of an 8 s run, f_r
# 1.984 Hz); on the rig the cam (eccentricity road.h_cam_m, 5 mm) drives the tyre, and the linear
# model follows that cam's exact profile (road.exciter: post drives a plate
# along the same height instead; both run). rms over the whole 8 s.
#
# Controller: the filter-aware LQR (synthesis.filter_aware_lqr: the plant with the SAVGS
# block's 0.7 Hz, zeta 0.707 filter inside the design, input the link speed command).
# Weights r1 (body acceleration), r2 = 1 (the thesis's suspension deflection y2 = x1 =
# z_a - z_u, eq. 3.1), r3 (tyre deflection), link_stroke_weight on the link angle (it
# returns the link to nominal: no neutral mode, no drift; the augmented loop's slowest
# poles -0.83 +- 0.83j 1/s) and command_weight on the link speed command. Actuator: the
# reduced MG996R servo (4.8 V: 6.16 rad/s, 0.922 N m). The SAVGS block limits the link
# speed command to the actuator's no-load speed, and this design uses that limit (the
# command sits at it 11 % of the run, during the bump): with the ideal or the DC-motor
# actuators (no such limit at these speeds) the same gains give only about 3 %.
#
# Weights: savgs_rig.studies.tuning.tune_bump("scenarios/bump-c1.yaml",
# overrides=["controller.actuator=servo_ideal", "configuration=C2"]), a time-domain grid (r1
# 1e-10..1e-6, r3 1e-2..1e4, link_stroke_weight 1e-11..1e-6, command_weight
# 1e-16..1e-12, then quarter decades around the best) on the linear model through the
# real block and servo; the six best re-run on the rig and the best that passes there
# chosen. Feasible: strut_defl (y2) and tyre_defl rms not worse than passive, link
# inside its range and the servo's speed and torque limits, link back within 1 deg of
# nominal at 8 s, no limit cycle at the end. Rerun (about 3 minutes on 2 cores):
#   python -m savgs_rig.studies.tuning bump scenarios/bump-c1.yaml --set configuration=C2
#
# Result (passive vs active, rms over 8 s; notes/active-results.md):
#   body acceleration    linear +22.9 %, rig +23.0 % (the thesis's rig: +7.01 %)
#   strut deflection y2  linear +27.3 %, rig +26.3 %
#   tyre deflection      linear +17.6 %, rig +17.7 %
#   body-to-wheel travel z_s - z_u (susp_defl): rig -727 % (rms 0.51 mm against 0.061
#     mm), peak 1.95 mm against the strut's 18.095 mm stroke and the arm's end stops
#     (-0.42 to -9.87 deg, about 18 mm of wheel travel): no end stop reached.
#   link 82..106 deg, speed peak 1.49 rad/s, torque peak 0.035 N m
#     (static preload 0.034), inside the servo's limits.
#
# Steps: physics 0.5 ms (the rig's default, notes/validation-multibody.md: at 1 ms
# the wishbone loop residual is 1.6 um, above the 1 um bar), control 4 ms (250 Hz,
# 360 times the 0.7 Hz filter cut-off: on the rig C1 gives 21.2 % at 500 Hz and 20.8 %
# at 250 Hz, and 250 Hz keeps the Python control call's share of a physics step
# within the benchmark's 1.5x budget). The results above were measured at these
# settings; the weights were searched at 1 ms / 1 kHz.
name: bump-c2
configuration: C2
model: multibody
duration_s: 8.0
timestep_s: 0.0005
seed: 0
road: {type: bump}
controller:
  type: lqr_filter_aware
  weights: {r1: 1.0e-6, r2: 1.0, r3: 3.16}
  link_stroke_weight: 3.16e-10
  command_weight: 1.78e-14
  cutoff_hz: 0.7
  link_range_deg: [20, 160]
  actuator: servo_ideal
  control_dt_s: 0.004
