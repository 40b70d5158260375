"""The quarter-car configuration: its typed record and the two shipped ones.

C1 and C2 are data files installed with the package (``vehicle/data/c1.yaml``,
``c2.yaml``): every number typed in once, in the thesis's units (mm, degrees, kg),
with the table it comes from in a comment, validated by ``vehicle.schema`` and
converted to SI once in :func:`from_vehicle_data`. A user's corner is a file of the
same form (``vehicle.files.load_vehicle_file``). Code below this module only sees SI
units (m, kg, s, rad).

Sources: thesis Tables 2.1, 2.2 (strut spring and damper), 3.1 (suspension
parameters); geometry from eq. 3.9-3.22 and section 3.1.1 as collected in SPEC
section 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from savgs_rig.errors import VehicleFileError
from savgs_rig.vehicle.schema import VehicleData, read_vehicle_data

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
        ``"C1"``, ``"C2"`` or a vehicle file's ``name``.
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
        """Return a copy with some fields replaced (SI units). y3_max stays as typed
        (the thesis's 2.19 mm) even when a mass or k_t changes: a vehicle file and the
        same change as an override then judge the tyre against the same limit."""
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


@dataclass(frozen=True)
class StrutFriction:
    """Coulomb plus viscous strut friction fitted to Table 2.2's drop tests.

    Attributes
    ----------
    coulomb_n : float
        Coulomb (dry) friction force [N].
    viscous_ns_per_m : float
        Viscous damping [N s/m].
    levels : dict
        Per load level [g]: (speed v = d / mean t [m/s], load F = m g [N]).
    """

    coulomb_n: float
    viscous_ns_per_m: float
    levels: dict


def strut_friction_from_test(g: float = G_ACC) -> StrutFriction:
    """Least-squares fit of F = F_c + c v to Table 2.2's three load levels.

    Each drop test is a load m g falling d = 22.4 mm through the strut at the mean
    speed v = d / t_mean (eq. 2.13-2.14). The thesis reads one damping c = F / v per
    level and averages them (42.27 N s/m); the levels disagree (50.3, 41.1, 35.4
    N s/m at 95, 165, 220 g) because a force F_c that does not scale with speed
    (dry friction in the seals) is in every test. A straight line through the three
    (v, F) points separates the two: F_c = 0.425 N, c = 28.9 N s/m (the residuals are
    about 0.03-0.06 N). The fit is in F, the quantity the test sets.
    """
    levels = {}
    for mass_g, times in STRUT_DAMPING_TEST.items():
        levels[mass_g] = (STRUT_DAMPING_TRAVEL_MM * MM / (sum(times) / len(times)),
                          mass_g * 1e-3 * g)
    v = [lv[0] for lv in levels.values()]
    f = [lv[1] for lv in levels.values()]
    n = len(v)
    v_mean, f_mean = sum(v) / n, sum(f) / n
    slope = (sum((vi - v_mean) * (fi - f_mean) for vi, fi in zip(v, f, strict=True))
             / sum((vi - v_mean) ** 2 for vi in v))
    return StrutFriction(coulomb_n=f_mean - slope * v_mean, viscous_ns_per_m=slope,
                         levels=levels)


# --- The shipped configurations: data files installed with the package -----------
#: Where the shipped vehicle files live (declared as package data in pyproject.toml).
DATA_DIR = Path(__file__).resolve().parent / "data"
SHIPPED = ("C1", "C2")


def from_vehicle_data(t: VehicleData) -> Configuration:
    """The :class:`Configuration` of a validated vehicle file: its values in SI units.

    The one conversion from the file's units (mm, deg) to SI.
    """
    return Configuration(
        name=t.name,
        ad=t.ad_mm * MM, bc=t.bc_mm * MM, ab=t.ab_mm * MM,
        theta_f=t.theta_f_deg * DEG,
        dj=t.dj_mm * MM, ej=t.ej_mm * MM,
        ai_y=t.ai_y_mm * MM, ai_z=t.ai_z_mm * MM,
        alpha_sl_min=t.alpha_sl_min_deg * DEG,
        alpha_la_eq=t.alpha_la_eq_deg * DEG,
        alpha_la_static=t.alpha_la_static_deg * DEG,
        alpha_la_max_defl=t.alpha_la_max_defl_deg * DEG,
        cd_y=t.cd_y_mm * MM, cd_z=t.cd_z_mm * MM,
        dg_y=t.dg_y_mm * MM, dg_z=t.dg_z_mm * MM,
        l_sl=t.l_sl_mm * MM,
        m_s=float(t.m_s_kg), m_u=float(t.m_u_kg),
        k_sus=float(t.k_sus_N_per_m), c_sus=float(t.c_sus_Ns_per_m),
        k_t=float(t.k_t_N_per_m), c_t=float(t.c_t_Ns_per_m),
        l_sd0=t.l_sd0_mm * MM,
        nominal_link=t.nominal_link_deg * DEG,
        link_range_case1=tuple(v * DEG for v in t.link_range_case1_deg),
        link_range_case2=tuple(v * DEG for v in t.link_range_case2_deg),
        y2_max=t.y2_max_mm * MM, y3_max=t.y3_max_mm * MM,
    )


def shipped_file(name: str) -> Path:
    """The data file of shipped configuration ``name`` (``"C1"`` or ``"C2"``)."""
    return DATA_DIR / f"{name.lower()}.yaml"


def _shipped(name: str) -> VehicleData:
    data, _ = read_vehicle_data(shipped_file(name))
    if data.name != name:
        raise VehicleFileError(f"{shipped_file(name).name}: name: {data.name!r}, expected "
                               f"{name!r}")
    return data


#: The shipped files' validated fields (their units): what a scenario's
#: ``vehicle.geometry`` overrides are revalidated with (``files.vehicle_with_geometry``).
SHIPPED_DATA: dict[str, VehicleData] = {k: _shipped(k) for k in SHIPPED}
CONFIGURATIONS: dict[str, Configuration] = {k: from_vehicle_data(v)
                                            for k, v in SHIPPED_DATA.items()}
C1 = CONFIGURATIONS["C1"]
C2 = CONFIGURATIONS["C2"]


def get_configuration(name: str) -> Configuration:
    """Return shipped configuration ``name`` (``"C1"`` or ``"C2"``; a vehicle file is
    :func:`savgs_rig.vehicle.files.resolve_configuration`)."""
    try:
        return CONFIGURATIONS[name.upper()]
    except KeyError:
        raise ValueError(
            f"unknown configuration {name!r}; valid: {', '.join(CONFIGURATIONS)}"
        ) from None
