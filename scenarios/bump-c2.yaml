# Bump, configuration 2, link case 1 (20-160 deg), on the realistic hardware (the
# defaults): the MG996R hobby servo as it is driven (position commands in 20 ms frames,
# 0.45 deg deadband, 1 deg backlash, gear friction, rotor inertia; on the rig a physical
# servo in MuJoCo), realistic sensors (body and wheel accelerometers, travel
# potentiometer, link encoder; noise, bias, one sample of delay) and the steady-state
# Kalman estimator, and on the rig the strut's dry friction fitted to Table 2.2 (0.425 N
# + 28.9 N s/m) with 0.05 N on the rails (an assumption). The thesis's idealised rig and
# its design are scenarios/thesis-bump-c2.yaml.
#
# Design: the best found for this hardware, and it does not beat passive (README,
# "Hardware"): the filter-aware LQR of the thesis file with the command weight raised
# 1e9 times and the link-stroke weight 10 times, so the controller's demand stays inside
# the servo's deadband and the servo holds the link at nominal. Every design that moves
# the link does worse: each 20 ms frame is a burst of strut-top speed that reaches the
# body, and the strut's 0.425 N of friction, above the bump's 0.03-0.1 N of dynamic
# strut force, holds the strut still, so a moving link moves the body directly
# (`savgs-rig breakdown scenarios/thesis-bump-c2.yaml --set ...`, README: the cost of
# each realism). Result (rig): body acceleration -0.6 %, tyre deflection -5.7 %
# against the passive rig's locked link (the servo's compliance and play holding the
# link; the motor stays off the whole run); linear model 0.0 % / 0.0 % (its Python
# servo holds the link exactly). The gate (.ci/gate) holds it above -3 %.
#
# Searched: the filter-aware weights on the rig (command weight 1.78e-14..1.78e-4,
# link-stroke weight 1.78e-10..1.78e-7) and, on the linear model,
# `python -m savgs_rig.studies.servo_design` (notes/hardware-design.md).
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
  link_stroke_weight: 1.78e-9
  command_weight: 1.78e-5
  cutoff_hz: 0.7
  link_range_deg: [20, 160]
  actuator: mg996r
  control_dt_s: 0.004
