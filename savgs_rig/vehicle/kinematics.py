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


def _out(x):
    """A 0-d result as a float, an array as it is."""
    return float(x) if np.ndim(x) == 0 else x


def _knuckle(cfg: Configuration, a):
    """Knuckle angle Theta(a) (eq. 3.22) and its exact derivative dTheta/da [rad, -].

    Theta = theta_f - beta - e with beta the angle of the diagonal C->A' (A' = A
    mirrored in y, as the thesis measures it) and e the knuckle's angle in triangle
    ABC (cosine rule); both differentiated in closed form. Vectorised over ``a``.

    Raises
    ------
    GeometryError
        If triangle ABC cannot be formed (the four-bar does not close).
    """
    a = np.asarray(a, dtype=float)
    ca, sa = np.cos(a), np.sin(a)
    ac_y = cfg.ad * ca - cfg.cd_y
    ac_z = cfg.ad * sa + cfg.cd_z
    ac = np.hypot(ac_y, ac_z)
    cos_e = (cfg.ab**2 + ac**2 - cfg.bc**2) / (2.0 * cfg.ab * ac)
    bad = ~(np.abs(cos_e) <= 1.0)
    if np.any(bad):
        k = np.flatnonzero(bad)[0]
        a0, ac0 = float(a.ravel()[k]), float(ac.ravel()[k])
        raise GeometryError(
            f"{cfg.name}: the wishbone loop cannot close at lower-arm angle "
            f"{math.degrees(a0):.3f} deg: |AC| = {ac0 * 1e3:.4f} mm, knuckle AB = "
            f"{cfg.ab * 1e3:.4f} mm and upper arm BC = {cfg.bc * 1e3:.4f} mm "
            f"(need |AB - BC| <= |AC| <= AB + BC)"
        )
    beta = np.arccos(ac_y / ac)
    e = np.arccos(cos_e)
    # d/da of the diagonal; beta = atan2(|ac_z|, ac_y), e = acos(cos_e(|AC|)).
    dac_y, dac_z = -cfg.ad * sa, cfg.ad * ca
    dac = (ac_y * dac_y + ac_z * dac_z) / ac
    dbeta = np.sign(ac_z) * (ac_y * dac_z - ac_z * dac_y) / ac**2
    dcos_e = (1.0 / cfg.ab - cos_e / ac) * dac
    de = -dcos_e / np.sqrt(1.0 - cos_e * cos_e)
    return cfg.theta_f - beta - e, -dbeta - de


def knuckle_angle(cfg: Configuration, a):
    """Knuckle angle Theta for lower-arm angle ``a`` (eq. 3.22) [rad]; vectorised.

    Raises
    ------
    GeometryError
        If triangle ABC cannot be formed (the four-bar does not close).
    """
    return _out(_knuckle(cfg, a)[0])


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


def _strut(cfg: Configuration, a, d):
    """F - E (eq. 3.9-3.10) and what its derivatives need; vectorised over a, d.

    Returns (r_y, r_z, |F - E|, ang, cos a, sin a) [m, m, m, rad, -, -] with
    ang = alpha_SL,min - d the direction of G->F.
    """
    a = np.asarray(a, dtype=float)
    d = np.asarray(d, dtype=float)
    ang = cfg.alpha_sl_min - d
    ca, sa = np.cos(a), np.sin(a)
    ry = cfg.dg_y + cfg.l_sl * np.cos(ang) - (cfg.dj * ca - cfg.ej * sa)
    rz = cfg.dg_z + cfg.l_sl * np.sin(ang) - (-cfg.dj * sa - cfg.ej * ca)
    return ry, rz, np.hypot(ry, rz), ang, ca, sa


def strut_length(cfg: Configuration, a, d):
    """Strut length l_Sus = |F - E| (eq. 3.11) [m]; vectorised over ``a``, ``d``."""
    return _out(_strut(cfg, a, d)[2])


def wheel_centre(cfg: Configuration, a: float) -> np.ndarray:
    """Wheel centre I [m] (its z is eq. 3.17)."""
    theta = knuckle_angle(cfg, a)
    yp, zp = knuckle_axes(theta)
    return point_a(cfg, a) + cfg.ai_y * yp - cfg.ai_z * zp


def wheel_z(cfg: Configuration, a):
    """Wheel-centre height I_z (eq. 3.17) [m]; vectorised over ``a``."""
    theta = _knuckle(cfg, a)[0]
    return _out(-cfg.ad * np.sin(a) + cfg.ai_y * np.sin(theta) - cfg.ai_z * np.cos(theta))


# The derivatives below are exact (closed form, vectorised); tests/test_kinematics.py
# checks each against a central difference of the positions.

def dl_da(cfg: Configuration, a, d):
    """dl_Sus/d alpha_LA (eq. 3.15) [m/rad]: -(F - E) . dE/da / |F - E|."""
    ry, rz, length, _, ca, sa = _strut(cfg, a, d)
    de_y, de_z = -cfg.dj * sa - cfg.ej * ca, -cfg.dj * ca + cfg.ej * sa
    return _out(-(ry * de_y + rz * de_z) / length)


def dl_dd(cfg: Configuration, a, d):
    """dl_Sus/d alpha_SL (eq. 3.13) [m/rad]: (F - E) . dF/dd / |F - E|.

    dF/dd = l_SL (sin ang, -cos ang) with ang = alpha_SL,min - d (eq. 3.9).
    """
    ry, rz, length, ang, _, _ = _strut(cfg, a, d)
    return _out(cfg.l_sl * (ry * np.sin(ang) - rz * np.cos(ang)) / length)


def diz_da(cfg: Configuration, a):
    """dI_z/d alpha_LA (eq. 3.18) [m/rad], through the knuckle's dTheta/da."""
    theta, dtheta = _knuckle(cfg, a)
    return _out(-cfg.ad * np.cos(a)
                + (cfg.ai_y * np.cos(theta) + cfg.ai_z * np.sin(theta)) * dtheta)


def installation_ratio(cfg: Configuration, a, d):
    """Signed installation ratio R = dl_Sus/dI_z (eq. 3.6) [-]; negative here."""
    return _out(np.asarray(dl_da(cfg, a, d)) / diz_da(cfg, a))


def gamma(cfg: Configuration, a, d):
    """Link transmission Gamma = (dl_Sus/d alpha_SL)/R (eq. 3.26) [m/rad].

    The package's one Gamma: exact derivatives, vectorised over ``a`` and ``d``;
    every table of it is :func:`gamma_table` of this function.
    """
    return _out(np.asarray(dl_dd(cfg, a, d)) / installation_ratio(cfg, a, d))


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
    k (l - l0) dR/dI_z, and k (l - l0) = -F. dR/d alpha_LA is a central difference
    of the exact R (step 1e-4 rad: truncation ~1e-8 relative, rounding ~1e-12).
    """
    f_comp = static_strut_force(cfg, a, d)
    h = 1e-4
    r_minus, r_plus = installation_ratio(cfg, np.array([a - h, a + h]), d)
    dr_dIz = (r_plus - r_minus) / (2.0 * h) / diz_da(cfg, a)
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

    lo, hi = bracket
    r_lo, r_hi = residual(lo), residual(hi)
    if not (np.isfinite(r_lo) and np.isfinite(r_hi)) or r_lo * r_hi > 0:
        raise GeometryError(
            f"{cfg.name}: no static equilibrium of the lower arm in [{math.degrees(lo):.1f}, "
            f"{math.degrees(hi):.1f}] deg with the link at {math.degrees(d):.1f} deg (strut "
            f"force minus m_s g / |R|: {r_lo:.3g} and {r_hi:.3g} N at the ends; check the "
            f"strut mount, link and stiffness)")
    return brentq(residual, lo, hi, xtol=1e-12)


def fit_gamma_polynomial(cfg: Configuration, a: float | None = None, degree: int = 4,
                         n: int = 721) -> np.ndarray:
    """Least-squares polynomial fit of Gamma(d) on d in [0, pi] (eq. 3.27-3.28).

    Returns coefficients, highest power first, in mm/rad with d in rad, as the
    thesis prints them. ``a`` defaults to the thesis's "static" lower-arm angle.
    """
    a = cfg.alpha_la_static if a is None else a
    d = np.linspace(0.0, math.pi, n)
    return np.polyfit(d, gamma(cfg, a, d) * 1e3, degree)


# Thesis eq. 3.27-3.28 [mm/rad], d in rad, highest power first.
THESIS_GAMMA_POLYNOMIAL = {
    "C1": np.array([0.2203, -1.5543, 0.7171, 6.3324, -0.1069]),
    "C2": np.array([0.2407, -1.6997, 0.7925, 6.9051, -0.1143]),
}


class UniformSpline:
    """A cubic spline through samples on a uniform grid: the package's one interpolant.

    Every table of a function of the link angle (Gamma, the actuator stroke,
    dl_Sus/d alpha_SL) is one of these. Two paths from the same coefficients:
    ``at(x)`` evaluates one point with plain floats (the control step's path: no
    numpy call), ``__call__`` evaluates an array with numpy (equal to ``at`` to
    rounding, ``tests/test_kinematics.py``). Not-a-knot cubic (scipy's
    CubicSpline); outside [lo, hi] the end pieces extrapolate.

    Parameters
    ----------
    lo, hi : float
        Grid ends [rad].
    values : array_like
        Samples at ``numpy.linspace(lo, hi, len(values))`` (at least 4, finite).
    """

    def __init__(self, lo: float, hi: float, values):
        from scipy.interpolate import CubicSpline

        v = np.asarray(values, dtype=float)
        if v.ndim != 1 or v.size < 4 or not np.all(np.isfinite(v)):
            raise ValueError(f"a table needs >= 4 finite samples in a row; found shape "
                             f"{v.shape} with {int(np.sum(~np.isfinite(v)))} non-finite")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"a table's grid needs lo < hi; found [{lo}, {hi}]")
        self.lo, self.hi = float(lo), float(hi)
        self.grid = np.linspace(self.lo, self.hi, v.size)
        self.values = v
        self.spline = CubicSpline(self.grid, v)
        self.h = (self.hi - self.lo) / (v.size - 1)
        self.inv_h = 1.0 / self.h
        self.last = v.size - 2          # the last piece's index
        self._top = float(self.last)    # (a float: float-to-float compares are faster)
        self._coef = self.spline.c      # shape (4, n - 1), highest power first
        self._rows = tuple(np.ascontiguousarray(self._coef[k]) for k in range(4))
        self._c3, self._c2, self._c1, self._c0 = (self._coef[k].tolist() for k in range(4))
        self._x = self.grid[:-1].tolist()   # each piece's left node

    @classmethod
    def of(cls, f, lo: float, hi: float, n: int) -> UniformSpline:
        """Tabulate ``f`` on ``n`` points over [lo, hi]; ``f`` vectorised or scalar."""
        x = np.linspace(lo, hi, n)
        try:
            y = np.asarray(f(x), dtype=float).reshape(x.shape)
        except (TypeError, ValueError):
            y = np.array([float(f(float(v))) for v in x])
        if not np.all(np.isfinite(y)):
            raise ValueError(f"the function must be finite on [{lo}, {hi}] to be "
                             f"tabulated; found {int(np.sum(~np.isfinite(y)))} non-finite values")
        return cls(lo, hi, y)

    def at(self, x: float) -> float:
        """Value at one point ``x`` (plain floats; the per-step path)."""
        s = (x - self.lo) * self.inv_h
        if s > 0.0:
            i = int(s) if s < self._top else self.last
        else:
            i = 0                  # below the grid, and NaN (which stays NaN)
        t = x - self._x[i]
        return ((self._c3[i] * t + self._c2[i]) * t + self._c1[i]) * t + self._c0[i]

    def _piece(self, x):
        x = np.asarray(x, dtype=float)
        s = (x - self.lo) * self.inv_h
        i = np.where(s > 0.0, np.minimum(s, self._top), 0.0).astype(np.intp)
        return x, i, x - self.grid.take(i)

    def __call__(self, x):
        """Values at ``x`` (array or float; numpy, the same pieces as :meth:`at`)."""
        x, i, t = self._piece(x)
        c3, c2, c1, c0 = self._rows
        # (take on contiguous rows: a lockstep batch calls this at every control step)
        return _out(((c3.take(i) * t + c2.take(i)) * t + c1.take(i)) * t + c0.take(i))

    def derivative(self, x):
        """First derivative at ``x`` (array or float)."""
        x, i, t = self._piece(x)
        c = self._coef
        return _out((3.0 * c[0, i] * t + 2.0 * c[1, i]) * t + c[2, i])

    def integral_from(self, x0: float) -> UniformSpline:
        """The table of int_{x0}^{x} of this spline, on the same grid.

        The node values are the spline's exact integral (a quartic per piece).
        """
        anti = self.spline.antiderivative()
        return UniformSpline(self.lo, self.hi, anti(self.grid) - anti(x0))


# Tables of functions of the link rotation d: the widest link range (case 2,
# 0-180 deg) with a margin for the end stops [rad], and the number of points:
# spacing h = 3.3 mrad, so the cubic's error 5/384 h^4 max|f^(4)| is ~1e-14 of
# each table's scale (tests/test_kinematics.py), and a table holds ~0.2 MB
# (the rig's controller holds three).
TABLE_RANGE = (-0.2, math.pi + 0.2)
TABLE_POINTS = 1025


def gamma_table(cfg: Configuration, a: float | None = None) -> UniformSpline:
    """Gamma(d) [m/rad] at lower-arm angle ``a`` (default: the equilibrium), tabulated.

    The controller, the SAVGS block and the link drive read Gamma every control
    step; :func:`gamma` costs numpy calls, so they read this table of it
    (:data:`TABLE_RANGE`, :data:`TABLE_POINTS`).
    """
    a = cfg.alpha_la_eq if a is None else a
    return UniformSpline.of(lambda d: gamma(cfg, a, d), *TABLE_RANGE, TABLE_POINTS)


def stroke_table(cfg: Configuration) -> UniformSpline:
    """The equivalent actuator stroke z_s - z_a as a function of the link rotation [m].

    u = dz_s - dz_a = Gamma(d) dd/dt (eq. 3.25), so z_s - z_a is the integral of
    Gamma from the nominal link angle to d (quasi-static, SPEC section 2).

    One arm angle: Gamma is taken at the equilibrium lower-arm angle alpha_la_eq,
    the point the linear model (and so the controller's design and its state x1 =
    z_a - z_u) is linearised at. The rig's controller forms its state with this
    table and the rig's trace reports x1 with it, so the state the controller acts
    on and the strut deflection reported are one quantity. (Gamma changes by about
    0.3 % per degree of arm; the rig settles within 1e-6 rad of alpha_la_eq.)
    """
    return gamma_table(cfg).integral_from(cfg.nominal_link)


#: Points of :func:`static_travel_table` (one root solve each; spacing 13 mrad, the
#: cubic's error below 1e-10 m against the solved values, tests/test_kinematics.py).
STATIC_TRAVEL_POINTS = 257


def static_travel(cfg: Configuration, d: float) -> float:
    """Body-to-wheel travel z_s - z_u at the static equilibrium with the link at ``d`` [m].

    From the one at the nominal link: the lower arm settles at
    :func:`equilibrium_arm_angle` (the full geometry: the strut's preload times the
    change of the installation ratio with the link included), and the wheel centre
    moves relative to the chassis by I_z(a) - I_z(a_nom), so the travel moves by
    minus that. Near nominal its slope differs from Gamma by about 0.7 % (C1) and,
    at 160 deg, its value from :func:`stroke_table`'s by 0.11 mm (C1): the linear
    model's static response to the link is the integral of Gamma, the geometry's is
    this.
    """
    a_nom = equilibrium_arm_angle(cfg, cfg.nominal_link)
    a = equilibrium_arm_angle(cfg, d)
    return float(-(wheel_z(cfg, a) - wheel_z(cfg, a_nom)))


def static_travel_table(cfg: Configuration) -> UniformSpline:
    """:func:`static_travel` tabulated over :data:`TABLE_RANGE` [m].

    What the rig's estimator subtracts from the measured travel to form its x1
    (``sim.rig.control``): with it the rig at rest at any link angle has x1 = 0, as
    the linear model's state has, so the acceleration the model predicts from x1
    matches the rig's (with :func:`stroke_table` the rig at rest at 160 deg reads
    x1 = -0.11 mm, which the model turns into 0.097 m/s^2 of acceleration).
    """
    a_nom = equilibrium_arm_angle(cfg, cfg.nominal_link)
    iz_nom = float(wheel_z(cfg, a_nom))
    return UniformSpline.of(
        lambda d: iz_nom - float(wheel_z(cfg, equilibrium_arm_angle(cfg, d))),
        *TABLE_RANGE, STATIC_TRAVEL_POINTS)


def actuator_stroke(cfg: Configuration, d):
    """Equivalent actuator stroke z_s - z_a for link rotation ``d`` [m]; vectorised.

    :func:`stroke_table` (the one definition) evaluated at ``d``.
    """
    return stroke_table(cfg)(d)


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
