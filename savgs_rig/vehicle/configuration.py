"""The two quarter-car configurations of the thesis, as documented data.

Every number is typed in once, in the thesis's units (mm, degrees, g), with the
table it comes from, and converted to SI once in :func:`_si`. Code below this
module only sees SI units (m, kg, s, rad).

Sources: thesis Tables 2.1, 2.2 (strut spring and damper), 3.1 (suspension
parameters), 3.2 (DC motor); geometry from eq. 3.9-3.22 and section 3.1.1 as
collected in SPEC section 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

G_ACC = 9.81  # gravitational acceleration [m/s^2], Table 3.1 / SPEC section 2

MM = 1e-3
DEG = math.pi / 180.0


@dataclass(frozen=True)
class Configuration:
    """One quarter-car configuration in SI units.

    Points are in the planar y-z frame with origin at the lower-arm pivot D,
    y outboard, z up.

    Attributes
    ----------
    name : str
        ``"C1"`` or ``"C2"``.
    ad, bc, ab : float
        Lower arm D->A, upper arm C->B and knuckle A->B lengths [m].
    theta_f : float
        Angle of AB to the knuckle axis y' [rad].
    dj, ej : float
        Strut mount E on the lower arm: along the arm and below it [m].
    ai_y, ai_z : float
        Wheel centre I in the knuckle frame [m].
    alpha_sl_min : float
        Single-link minimal-state angle to the horizontal [rad].
    alpha_la_eq : float
        Lower-arm angle at static equilibrium with the link at nominal [rad].
    alpha_la_static : float
        Lower-arm angle the thesis calls "static" (where it draws its curves) [rad].
    alpha_la_max_defl : float
        Lower-arm angle at maximum suspension deflection [rad].
    cd_y, cd_z : float
        Upper-arm pivot C relative to D [m].
    dg_y, dg_z : float
        Single-link pivot G relative to D [m].
    l_sl : float
        Single-link length |FG| [m].
    m_s, m_u : float
        Sprung and unsprung mass [kg].
    k_sus, c_sus : float
        Strut stiffness [N/m] and damping [N s/m].
    k_t, c_t : float
        Tyre stiffness [N/m] and damping [N s/m].
    l_sd0 : float
        Strut stroke ("suspension unloaded stroke") [m].
    nominal_link : float
        Nominal link rotation from the minimal state [rad] (90 deg).
    """

    name: str
    ad: float
    bc: float
    ab: float
    theta_f: float
    dj: float
    ej: float
    ai_y: float
    ai_z: float
    alpha_sl_min: float
    alpha_la_eq: float
    alpha_la_static: float
    alpha_la_max_defl: float
    cd_y: float
    cd_z: float
    dg_y: float
    dg_z: float
    l_sl: float
    m_s: float
    m_u: float
    k_sus: float
    c_sus: float
    k_t: float
    c_t: float
    l_sd0: float
    nominal_link: float
    link_range_case1: tuple[float, float]
    link_range_case2: tuple[float, float]
    y2_max: float
    y3_max: float

    def with_changes(self, **changes) -> Configuration:
        """Return a copy with some fields replaced (SI units)."""
        return replace(self, **changes)


# --- Strut measurements (thesis Tables 2.1 and 2.2), as printed --------------------
#: Table 2.1: (load mass [g], final spring length [mm], deflection [mm], stiffness
#: [N/m]); original length 59.3 mm. The average of the stiffness column is the
#: thesis's k = 782.94 N/m. Note: the column is not m g / deflection of the same
#: rows (that gives 753, 629, 576 N/m); the thesis does not say how it was formed,
#: so the published average is used.
STRUT_STIFFNESS_TEST = (
    (445.0, 53.5, 5.8, 823.15),
    (885.0, 45.5, 13.8, 766.06),
    (1015.0, 42.0, 17.3, 759.61),
)
#: Table 2.2: load mass [g] -> travel times [s] over 22.4 mm; c = m g / (d / mean t)
#: per level (eq. 2.13-2.14), averaged: 42.265 N s/m (Table 3.1 rounds to 42.26).
STRUT_DAMPING_TRAVEL_MM = 22.4
STRUT_DAMPING_TEST = {
    95.0: (0.98, 1.18, 1.37, 1.11, 1.2, 1.4, 1.25, 1.18),
    165.0: (0.53, 0.53, 0.53, 0.6, 0.65, 0.53, 0.59, 0.59),
    220.0: (0.39, 0.33, 0.39, 0.39, 0.39, 0.39, 0.33, 0.33),
}


def strut_stiffness_from_test() -> float:
    """Mean of Table 2.1's stiffness column [N/m]."""
    return sum(row[3] for row in STRUT_STIFFNESS_TEST) / len(STRUT_STIFFNESS_TEST)


def strut_damping_from_test(g: float = G_ACC) -> tuple[float, dict[float, float]]:
    """Table 2.2's damping: per-level c = m g t_mean / d and their mean [N s/m]."""
    levels = {}
    for mass_g, times in STRUT_DAMPING_TEST.items():
        v = STRUT_DAMPING_TRAVEL_MM * MM / (sum(times) / len(times))
        levels[mass_g] = mass_g * 1e-3 * g / v
    return sum(levels.values()) / len(levels), levels


# --- Thesis tables, in thesis units ------------------------------------------------
# SPEC section 2 (geometry), eq. 3.11/3.17/3.22 lists; Table 3.1 (masses, stiffness).
_COMMON_THESIS = {
    "cd_y_mm": 10.0, "cd_z_mm": 30.0,          # eq. 3.20 list
    "dg_y_mm": 54.69, "dg_z_mm": 72.45,        # eq. 3.11 list
    "l_sl_mm": 5.0,                            # Table 3.1
    "m_s_kg": 0.46, "m_u_kg": 0.19,            # Table 3.1
    "k_sus": 782.94,                           # Table 2.1 average / Table 3.1
    "c_sus": 42.26,                            # Table 2.2 (42.265) / Table 3.1
    "k_t": 2912.5, "c_t": 5.1,                 # Table 3.1
    "l_sd0_mm": 18.095,                        # Table 3.1
    "nominal_link_deg": 90.0,                  # section 3.1.1, nominal state
    "link_range_case1_deg": (20.0, 160.0),     # SPEC section 4
    "link_range_case2_deg": (0.0, 180.0),      # SPEC section 4
    "y3_max_mm": 2.19,                         # SPEC section 5, static tyre deflection
}

_THESIS = {
    "C1": {
        "ad_mm": 101.3373, "bc_mm": 81.5429, "ab_mm": 31.6227, "theta_f_deg": 71.565,
        "dj_mm": 76.3637, "ej_mm": 9.8779, "ai_y_mm": 20.0, "ai_z_mm": 15.0,
        "alpha_sl_min_deg": 106.15, "alpha_la_eq_deg": -0.5442,
        "alpha_la_static_deg": -0.4205, "alpha_la_max_defl_deg": -10.5186,
        "y2_max_mm": 18.1,
    },
    "C2": {
        "ad_mm": 111.2620, "bc_mm": 91.4289, "ab_mm": 31.2795, "theta_f_deg": 70.58,
        "dj_mm": 76.4725, "ej_mm": 8.9967, "ai_y_mm": 19.8, "ai_z_mm": 14.75,
        "alpha_sl_min_deg": 106.33, "alpha_la_eq_deg": -0.4732,
        "alpha_la_static_deg": -0.3398, "alpha_la_max_defl_deg": -9.8699,
        "y2_max_mm": 18.67,
    },
}


def _si(name: str, t: dict) -> Configuration:
    t = {**_COMMON_THESIS, **t}
    return Configuration(
        name=name,
        ad=t["ad_mm"] * MM, bc=t["bc_mm"] * MM, ab=t["ab_mm"] * MM,
        theta_f=t["theta_f_deg"] * DEG,
        dj=t["dj_mm"] * MM, ej=t["ej_mm"] * MM,
        ai_y=t["ai_y_mm"] * MM, ai_z=t["ai_z_mm"] * MM,
        alpha_sl_min=t["alpha_sl_min_deg"] * DEG,
        alpha_la_eq=t["alpha_la_eq_deg"] * DEG,
        alpha_la_static=t["alpha_la_static_deg"] * DEG,
        alpha_la_max_defl=t["alpha_la_max_defl_deg"] * DEG,
        cd_y=t["cd_y_mm"] * MM, cd_z=t["cd_z_mm"] * MM,
        dg_y=t["dg_y_mm"] * MM, dg_z=t["dg_z_mm"] * MM,
        l_sl=t["l_sl_mm"] * MM,
        m_s=t["m_s_kg"], m_u=t["m_u_kg"],
        k_sus=t["k_sus"], c_sus=t["c_sus"], k_t=t["k_t"], c_t=t["c_t"],
        l_sd0=t["l_sd0_mm"] * MM,
        nominal_link=t["nominal_link_deg"] * DEG,
        link_range_case1=tuple(v * DEG for v in t["link_range_case1_deg"]),
        link_range_case2=tuple(v * DEG for v in t["link_range_case2_deg"]),
        y2_max=t["y2_max_mm"] * MM, y3_max=t["y3_max_mm"] * MM,
    )


CONFIGURATIONS: dict[str, Configuration] = {k: _si(k, v) for k, v in _THESIS.items()}
C1 = CONFIGURATIONS["C1"]
C2 = CONFIGURATIONS["C2"]


def get_configuration(name: str) -> Configuration:
    """Return configuration ``name`` (``"C1"`` or ``"C2"``)."""
    try:
        return CONFIGURATIONS[name.upper()]
    except KeyError:
        raise ValueError(
            f"unknown configuration {name!r}; valid: {', '.join(CONFIGURATIONS)}"
        ) from None
