# Sensitivity (issue 11, item 5): the strut's measured spread (thesis Tables 2.1-2.2:
# stiffness 759.61-823.15 N/m about the average 782.94, damping 35.408-50.290 N s/m about
# 42.265) through the C1 highway bandwidth study (scenarios/highway-c1.yaml: filter-aware
# LQR, linear model, the thesis's idealised hardware: ideal actuator, the exact state,
# no friction), 13 log-spaced cut-offs 0.1-5 Hz x 3 stiffnesses x 3 dampings. null is
# the field unset: the configuration's own (average) value, the nominal curve. The band
# (band: below) is the minimum to maximum over the 9 struts; the passive level's band is
# each strut's own passive (eq. 3.67 from the points' PC). The design is remade for each
# strut (the controller knows the strut it runs on: vehicle.* sets the plant of both the
# design and the run).
#
#   savgs-rig sweep scenarios/sweeps/sensitivity-highway-c1.yaml --out runs/sensitivity-highway-c1
#
# method: exact (batched Lyapunov). Measured: 117 points in 1 s. The strut's spread moves the
# passive's rms body acceleration by -7.8 / +8.5 % (9.24..10.86 about 10.01 m/s^2), the
# active's by as much; the improvement over each strut's own passive at 2.6 Hz is +2.07 %
# nominal, +1.73..+2.71 % over the 9 struts (5 Hz: +3.44 %, +2.63..+4.74 %).
name: sensitivity-highway-c1
base: ../highway-c1.yaml
method: exact
mode: grid
band: [vehicle.k_sus_N_per_m, vehicle.c_sus_Ns_per_m]
axes:
  controller.cutoff_hz: {log: [0.1, 5.0, 13]}
  vehicle.k_sus_N_per_m: [759.61, null, 823.15]
  vehicle.c_sus_Ns_per_m: [35.408, null, 50.29]
