"""Planar kinematics of the double wishbone and the SAVGS single link.

Conventions (SPEC section 2, thesis eq. 3.9-3.26): planar y-z frame, origin at
the lower-arm pivot D, y outboard, z up. ``a`` is the lower-arm angle alpha_LA
(clockwise positive, so A is above D for a < 0) and ``d`` the link rotation
Delta alpha_SL, clockwise from the minimal state. All lengths in m, angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from savgs_rig.errors import GeometryError
from savgs_rig.vehicle.configuration import G_ACC, Configuration

# Central-difference step [rad] for the derivatives: truncation error ~h^2 (1e-10
# relative) and rounding ~eps/h (1e-11): far below every tolerance used.
_H = 1e-5


@dataclass(frozen=True)
class Points:
    """Hard points of the corner for one pose [m], and the knuckle angle [rad]."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    F: np.ndarray
    G: np.ndarray
    I: np.ndarray  # noqa: E741 - the thesis's name for the wheel centre
    theta: float


def point_c(cfg: Configuration) -> np.ndarray:
    """Upper-arm pivot C [m]."""
    return np.array([cfg.cd_y, cfg.cd_z])


def point_g(cfg: Configuration) -> np.ndarray:
    """Single-link pivot G [m]."""
    return np.array([cfg.dg_y, cfg.dg_z])


def point_a(cfg: Configuration, a: float) -> np.ndarray:
    """Lower ball joint A for lower-arm angle ``a`` [rad]."""
    return np.array([cfg.ad * math.cos(a), -cfg.ad * math.sin(a)])


def point_e(cfg: Configuration, a: float) -> np.ndarray:
    """Strut lower mount E on the lower arm (eq. 3.10) [m]."""
    c, s = math.cos(a), math.sin(a)
    return np.array([cfg.dj * c - cfg.ej * s, -cfg.dj * s - cfg.ej * c])


def point_f(cfg: Configuration, d: float) -> np.ndarray:
    """Strut top F at the link's end for link rotation ``d`` (eq. 3.9) [m]."""
    ang = cfg.alpha_sl_min - d
    return point_g(cfg) + cfg.l_sl * np.array([math.cos(ang), math.sin(ang)])


def knuckle_angle(cfg: Configuration, a: float) -> float:
    """Knuckle angle Theta for lower-arm angle ``a`` (eq. 3.22) [rad].

    Raises
    ------
    GeometryError
        If triangle ABC cannot be formed (the four-bar does not close).
    """
    ac_y = cfg.ad * math.cos(a) - cfg.cd_y
    ac_z = cfg.ad * math.sin(a) + cfg.cd_z
    ac = math.hypot(ac_y, ac_z)
    cos_e = (cfg.ab**2 + ac**2 - cfg.bc**2) / (2.0 * cfg.ab * ac)
    if not -1.0 <= cos_e <= 1.0:
        raise GeometryError(
            f"{cfg.name}: the wishbone loop cannot close at lower-arm angle "
            f"{math.degrees(a):.3f} deg: |AC| = {ac * 1e3:.4f} mm, knuckle AB = "
            f"{cfg.ab * 1e3:.4f} mm and upper arm BC = {cfg.bc * 1e3:.4f} mm "
            f"(need |AB - BC| <= |AC| <= AB + BC)"
        )
    beta = math.acos(ac_y / ac)
    e = math.acos(cos_e)
    return cfg.theta_f - beta - e


def knuckle_axes(theta: float) -> tuple[np.ndarray, np.ndarray]:
    """Knuckle axes y' and z' for knuckle angle ``theta`` [rad]."""
    return (np.array([math.cos(theta), math.sin(theta)]),
            np.array([-math.sin(theta), math.cos(theta)]))


def points(cfg: Configuration, a: float, d: float) -> Points:
    """All hard points for lower-arm angle ``a`` and link rotation ``d`` [rad]."""
    theta = knuckle_angle(cfg, a)
    yp, zp = knuckle_axes(theta)
    A = point_a(cfg, a)
    B = A + cfg.ab * (-math.cos(cfg.theta_f) * yp + math.sin(cfg.theta_f) * zp)
    I = A + cfg.ai_y * yp - cfg.ai_z * zp  # noqa: E741
    return Points(A=A, B=B, C=point_c(cfg), D=np.zeros(2), E=point_e(cfg, a),
                  F=point_f(cfg, d), G=point_g(cfg), I=I, theta=theta)


def loop_residual(cfg: Configuration, a: float) -> float:
    """| |B - C| - BC | for lower-arm angle ``a`` [m]: zero when the loop closes."""
    p = points(cfg, a, cfg.nominal_link)
    return abs(float(np.linalg.norm(p.B - p.C)) - cfg.bc)


def strut_length(cfg: Configuration, a: float, d: float) -> float:
    """Strut length l_Sus = |F - E| (eq. 3.11) [m]."""
    return float(np.linalg.norm(point_f(cfg, d) - point_e(cfg, a)))


def wheel_centre(cfg: Configuration, a: float) -> np.ndarray:
    """Wheel centre I [m] (its z is eq. 3.17)."""
    theta = knuckle_angle(cfg, a)
    yp, zp = knuckle_axes(theta)
    return point_a(cfg, a) + cfg.ai_y * yp - cfg.ai_z * zp


def wheel_z(cfg: Configuration, a: float) -> float:
    """Wheel-centre height I_z (eq. 3.17) [m]."""
    return float(wheel_centre(cfg, a)[1])


def _diff(f, x: float, h: float = _H) -> float:
    return (f(x + h) - f(x - h)) / (2.0 * h)


def dl_da(cfg: Configuration, a: float, d: float) -> float:
    """dl_Sus/d alpha_LA (eq. 3.15) [m/rad]."""
    return _diff(lambda x: strut_length(cfg, x, d), a)


def dl_dd(cfg: Configuration, a: float, d: float) -> float:
    """dl_Sus/d alpha_SL (eq. 3.13) [m/rad]."""
    return _diff(lambda x: strut_length(cfg, a, x), d)


def diz_da(cfg: Configuration, a: float) -> float:
    """dI_z/d alpha_LA (eq. 3.18) [m/rad]."""
    return _diff(lambda x: wheel_z(cfg, x), a)


def installation_ratio(cfg: Configuration, a: float, d: float) -> float:
    """Signed installation ratio R = dl_Sus/dI_z (eq. 3.6) [-]; negative here."""
    return dl_da(cfg, a, d) / diz_da(cfg, a)


def gamma(cfg: Configuration, a: float, d: float) -> float:
    """Link transmission Gamma = (dl_Sus/d alpha_SL)/R (eq. 3.26) [m/rad]."""
    return dl_dd(cfg, a, d) / installation_ratio(cfg, a, d)


def c_eq(cfg: Configuration, a: float, d: float) -> float:
    """Equivalent damping c R^2 (eq. 3.29) [N s/m]."""
    return cfg.c_sus * installation_ratio(cfg, a, d) ** 2


def k_eq_simple(cfg: Configuration, a: float, d: float) -> float:
    """Equivalent stiffness k R^2, the thesis's linear-model value [N/m]."""
    return cfg.k_sus * installation_ratio(cfg, a, d) ** 2


def static_strut_force(cfg: Configuration, a: float, d: float) -> float:
    """Compressive strut force holding the sprung mass, m_s g/|R| (eq. 3.7) [N]."""
    return cfg.m_s * G_ACC / abs(installation_ratio(cfg, a, d))


def k_eq_full(cfg: Configuration, a: float, d: float) -> float:
    """Equivalent stiffness with the geometric term of eq. 3.29 [N/m].

    k_eq = k R^2 - F dR/dI_z with F the compressive strut force and R signed:
    the strut's potential V = k (l - l0)^2 / 2 has d2V/dI_z^2 = k R^2 +
    k (l - l0) dR/dI_z, and k (l - l0) = -F.
    """
    f_comp = static_strut_force(cfg, a, d)

    def r_of_iz(x: float) -> float:
        return installation_ratio(cfg, x, d)

    dr_dIz = _diff(r_of_iz, a, 1e-4) / diz_da(cfg, a)
    return k_eq_simple(cfg, a, d) - f_comp * dr_dIz


def strut_free_length(cfg: Configuration, a: float | None = None,
                      d: float | None = None, extra_force: float = 0.0) -> float:
    """Spring free length putting static equilibrium at ``a`` with the link at ``d`` [m].

    Eq. 3.7: l0 = l_se + F_se / k with F_se = m_s g/|R| (+ ``extra_force`` [N],
    for example the arms' weight carried by the strut in a multibody model).
    Defaults: the table's equilibrium lower-arm angle, link at nominal.
    """
    a = cfg.alpha_la_eq if a is None else a
    d = cfg.nominal_link if d is None else d
    f = static_strut_force(cfg, a, d) + extra_force
    return strut_length(cfg, a, d) + f / cfg.k_sus


def equilibrium_arm_angle(cfg: Configuration, d: float, free_length: float | None = None,
                          bracket: tuple[float, float] = (-0.35, 0.2)) -> float:
    """Lower-arm angle at which the strut holds m_s g, link at ``d`` [rad].

    Solves k (l0 - l(a, d)) |R(a, d)| = m_s g for ``a`` (eq. 3.7 read backwards).
    """
    from scipy.optimize import brentq

    l0 = strut_free_length(cfg) if free_length is None else free_length

    def residual(a: float) -> float:
        return cfg.k_sus * (l0 - strut_length(cfg, a, d)) * abs(
            installation_ratio(cfg, a, d)) - cfg.m_s * G_ACC

    return brentq(residual, *bracket, xtol=1e-12)


def fit_gamma_polynomial(cfg: Configuration, a: float | None = None, degree: int = 4,
                         n: int = 721) -> np.ndarray:
    """Least-squares polynomial fit of Gamma(d) on d in [0, pi] (eq. 3.27-3.28).

    Returns coefficients, highest power first, in mm/rad with d in rad, as the
    thesis prints them. ``a`` defaults to the thesis's "static" lower-arm angle.
    """
    a = cfg.alpha_la_static if a is None else a
    d = np.linspace(0.0, math.pi, n)
    g = np.array([gamma(cfg, a, x) for x in d]) * 1e3
    return np.polyfit(d, g, degree)


# Thesis eq. 3.27-3.28 [mm/rad], d in rad, highest power first.
THESIS_GAMMA_POLYNOMIAL = {
    "C1": np.array([0.2203, -1.5543, 0.7171, 6.3324, -0.1069]),
    "C2": np.array([0.2407, -1.6997, 0.7925, 6.9051, -0.1143]),
}


def gamma_on_grid(cfg: Configuration, a: float, d) -> np.ndarray:
    """Gamma(a, d) for an array of link rotations ``d`` at one arm angle [m/rad].

    Closed-form derivatives (eq. 3.13, 3.15) with dI_z/d alpha_LA numerically:
    the same quantity as :func:`gamma`, vectorised over ``d`` for the tables.
    """
    d = np.asarray(d, dtype=float)
    ang = cfg.alpha_sl_min - d
    fy = cfg.dg_y + cfg.l_sl * np.cos(ang)
    fz = cfg.dg_z + cfg.l_sl * np.sin(ang)
    e = point_e(cfg, a)
    ry, rz = fy - e[0], fz - e[1]
    length = np.hypot(ry, rz)
    # dF/dd = l_SL (sin ang, -cos ang); dE/da = (-DJ sin a - EJ cos a, -DJ cos a + EJ sin a)
    dl_dd_v = cfg.l_sl * (ry * np.sin(ang) - rz * np.cos(ang)) / length
    ca, sa = math.cos(a), math.sin(a)
    de_y, de_z = -cfg.dj * sa - cfg.ej * ca, -cfg.dj * ca + cfg.ej * sa
    dl_da_v = -(ry * de_y + rz * de_z) / length
    return dl_dd_v * diz_da(cfg, a) / dl_da_v


class GammaTable:
    """Gamma(d) at a fixed lower-arm angle, tabulated and interpolated for speed.

    The controller and the SAVGS block call Gamma every control step; the exact
    function costs a few kinematic solves, so it is tabulated once on a fine grid
    (cubic spline; interpolation error below 1e-9 m/rad on 2001 points).
    """

    def __init__(self, cfg: Configuration, a: float | None = None, n: int = 2001,
                 d_range: tuple[float, float] = (-0.2, math.pi + 0.2)):
        from scipy.interpolate import CubicSpline

        self.a = cfg.alpha_la_eq if a is None else a
        self.d = np.linspace(d_range[0], d_range[1], n)
        self.values = gamma_on_grid(cfg, self.a, self.d)
        self._spline = CubicSpline(self.d, self.values)
        self._dspline = self._spline.derivative()

    def __call__(self, d):
        return self._spline(d)

    def derivative(self, d):
        return self._dspline(d)


def actuator_stroke(cfg: Configuration, d, a: float | None = None, n: int = 2001):
    """Equivalent actuator stroke z_s - z_a for link rotation ``d`` [m].

    u = dz_s - dz_a = Gamma(d) dd/dt (eq. 3.25), so z_s - z_a is the integral of
    Gamma from the nominal link angle to ``d`` (quasi-static, SPEC section 2),
    with Gamma tabulated at lower-arm angle ``a`` (default: the equilibrium).
    Trapezoidal on ``n`` points over [-0.2, pi + 0.2] rad; vectorised over ``d``.
    """
    g = GammaTable(cfg, a, n=n)
    cum = np.concatenate(([0.0], np.cumsum(0.5 * (g.values[1:] + g.values[:-1])
                                           * np.diff(g.d))))
    return np.interp(d, g.d, cum - np.interp(cfg.nominal_link, g.d, cum))


@dataclass(frozen=True)
class EndStops:
    """The corner's end stops (SPEC section 2).

    Attributes
    ----------
    strut_min, strut_max : float
        Strut length at its compression and extension stops [m].
    arm_range : (float, float)
        Lower-arm travel about the static-equilibrium angle alpha_la_eq [rad].
    """

    strut_min: float
    strut_max: float
    arm_range: tuple[float, float]


def end_stops(cfg: Configuration) -> EndStops:
    """The end stops the rig is built with and the linear model checks against.

    The thesis: the lower arm travels from static to -10.52 deg (C1) / -9.87 deg (C2)
    at maximum suspension deflection; the strut length there (71.75 mm for both) is
    its compression stop, and Table 3.1's stroke l_SD0 = 18.095 mm puts the extension
    stop above it. The arm's rebound stop is not in the thesis: it mirrors the
    compression travel about equilibrium.

    Raises
    ------
    GeometryError
        If the wishbone loop cannot close at the ends of the lower arm's travel.
    """
    knuckle_angle(cfg, cfg.alpha_la_max_defl)
    travel = cfg.alpha_la_eq - cfg.alpha_la_max_defl
    knuckle_angle(cfg, cfg.alpha_la_eq + travel)
    strut_min = strut_length(cfg, cfg.alpha_la_max_defl, cfg.nominal_link)
    return EndStops(strut_min=strut_min, strut_max=strut_min + cfg.l_sd0,
                    arm_range=(-travel, travel))
