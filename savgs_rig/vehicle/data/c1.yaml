# savgs-rig vehicle file: configuration C1 of the thesis's mini quarter car.
#
# A vehicle file holds one corner: every field below is required, units in the key
# (mm, deg, kg, N/m, N s/m), numbers finite, no other key. Copy this file to
# describe another corner and name it in a scenario (configuration: my-corner.yaml,
# relative to the scenario file) or on the command line
# (savgs-rig kinematics --config my-corner.yaml). Loaded by savgs_rig.vehicle.files;
# a geometry whose wishbone loop cannot close over the lower arm's travel is refused
# when the file is loaded.
#
# Planar y-z frame, origin at the lower-arm pivot D, y outboard, z up (SPEC section 2).

name: C1

# --- Geometry: SPEC section 2 table (thesis eq. 3.9-3.22) --------------------------
ad_mm: 101.3373               # lower arm D->A
bc_mm: 81.5429                # upper arm C->B
ab_mm: 31.6227                # knuckle A->B
theta_f_deg: 71.565           # angle of AB to the knuckle axis y'
dj_mm: 76.3637                # strut mount E on the lower arm: along the arm
ej_mm: 9.8779                 # ... and below it
ai_y_mm: 20.0                 # wheel centre I in the knuckle frame: along y'
ai_z_mm: 15.0                 # ... and along z'
alpha_sl_min_deg: 106.15      # single-link minimal-state angle to the horizontal
alpha_la_eq_deg: -0.5442      # lower-arm angle at static equilibrium, link at nominal
alpha_la_static_deg: -0.4205  # lower-arm angle the thesis calls "static"

# Lower-arm angle at maximum suspension deflection: SPEC section 2, strut stroke
# (the thesis's -10.52 deg for C1, -9.87 deg for C2, to four decimals).
alpha_la_max_defl_deg: -10.5186

# Common to C1 and C2 (SPEC section 2): C = D + (10, 30) (eq. 3.20 list),
# G = D + (54.69, 72.45) (eq. 3.11 list), l_SL = |FG| = 5 (Table 3.1).
cd_y_mm: 10.0
cd_z_mm: 30.0
dg_y_mm: 54.69
dg_z_mm: 72.45
l_sl_mm: 5.0

# --- Masses, strut and tyre: Table 3.1 (SPEC section 2) ---------------------------
m_s_kg: 0.46                  # sprung mass: everything on the rail
m_u_kg: 0.19                  # unsprung mass: knuckle, hub, wheel
k_sus_N_per_m: 782.94         # strut stiffness: Table 2.1's average
c_sus_Ns_per_m: 42.26         # strut damping: Table 2.2 (42.265), as Table 3.1 rounds it
k_t_N_per_m: 2912.5           # tyre stiffness
c_t_Ns_per_m: 5.1             # tyre damping
l_sd0_mm: 18.095              # strut stroke ("suspension unloaded stroke")

# --- Single link: section 3.1.1 (nominal state), SPEC section 4 (ranges) ----------
nominal_link_deg: 90.0        # nominal link rotation from the minimal state
link_range_case1_deg: [20.0, 160.0]
link_range_case2_deg: [0.0, 180.0]

# --- Constraints: SPEC section 5 ---------------------------------------------------
y2_max_mm: 18.1               # suspension deflection limit
y3_max_mm: 2.19               # static tyre deflection (more means lift-off)
