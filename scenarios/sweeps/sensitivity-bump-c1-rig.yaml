# Sensitivity (issue 11, item 5): the strut's measured spread (thesis Tables 2.1-2.2:
# stiffness 759.61-823.15 N/m about the average 782.94, damping 35.408-50.290 N s/m about
# 42.265) through the C1 bump on the MuJoCo rig, passive and active
# (scenarios/thesis-bump-c1.yaml: the filter-aware LQR at 0.7 Hz on the thesis's
# idealised hardware: servo_ideal, the exact state, ideal sensors, no friction), 2 x 3 x
# 3 = 18 rig runs of 8 s. null is the field unset: the configuration's own (average)
# value, the nominal point. The band (band: below) is the minimum to maximum over the 9
# struts. The design is remade for each strut (vehicle.* sets the plant of both the
# design and the rig; the strut's free length keeps the equilibrium at the table's
# lower-arm angle).
#
#   savgs-rig sweep scenarios/sweeps/sensitivity-bump-c1-rig.yaml --out runs/sensitivity-bump-c1
#
# Measured: 18 runs in 6-13 s on 2 workers. rms body acceleration: passive
# 0.05925 m/s^2 nominal, 0.05795..0.06081 over the 9 struts; active 0.04695, 0.04565..0.04856
# (-2.8 / +3.5 %); improvement over each strut's own passive +20.76 % nominal,
# +20.14..+21.22 %.
name: sensitivity-bump-c1-rig
base: ../thesis-bump-c1.yaml
mode: grid
band: [vehicle.k_sus_N_per_m, vehicle.c_sus_Ns_per_m]
axes:
  controller.type: [passive, lqr_filter_aware]
  vehicle.k_sus_N_per_m: [759.61, null, 823.15]
  vehicle.c_sus_Ns_per_m: [35.408, null, 50.29]
