"""Kinematics against the thesis's values (SPEC section 2, thesis eq. 3.6-3.29)."""

import math

import numpy as np
import pytest

from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2

CFGS = {"C1": C1, "C2": C2}

# SPEC section 2, "Values these definitions reproduce" (thesis Figs. 3.10, 3.13, 3.14
# and section 3.1.1), lower arm at the thesis's "static" angle, link at nominal.
EXPECTED = {
    "C1": {"gamma_mm": 6.926, "r": 0.7195, "c_eq": 21.88, "k_eq": 405.3, "k_full": 409.2},
    "C2": {"gamma_mm": 7.562, "r": 0.6589, "c_eq": 18.35, "k_eq": 339.93, "k_full": 343.8},
}


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_gamma_r_keq_ceq_match_thesis(name):
    cfg, e = CFGS[name], EXPECTED[name]
    a, d = cfg.alpha_la_static, cfg.nominal_link
    # Gamma to 0.1 % (issue 2); |R| to the 4 digits SPEC prints.
    assert kin.gamma(cfg, a, d) * 1e3 == pytest.approx(e["gamma_mm"], rel=1e-3)
    assert abs(kin.installation_ratio(cfg, a, d)) == pytest.approx(e["r"], abs=1e-4)
    assert kin.installation_ratio(cfg, a, d) < 0  # wheel up shortens the strut
    # c_eq and k_eq = k R^2 to 0.5 % (issue 2); full eq. 3.29 to SPEC's 4 digits (0.1 %).
    assert kin.c_eq(cfg, a, d) == pytest.approx(e["c_eq"], rel=5e-3)
    assert kin.k_eq_simple(cfg, a, d) == pytest.approx(e["k_eq"], rel=5e-3)
    assert kin.k_eq_full(cfg, a, d) == pytest.approx(e["k_full"], rel=1e-3)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_equilibrium_angle_moves_values_by_under_005_percent(name):
    # SPEC section 2: at the nominal-state equilibrium angle the values move < 0.05 %.
    cfg, e = CFGS[name], EXPECTED[name]
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    assert kin.gamma(cfg, a, d) * 1e3 == pytest.approx(e["gamma_mm"], rel=5e-4)
    assert kin.k_eq_simple(cfg, a, d) == pytest.approx(e["k_eq"], rel=5e-4)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_loop_closes_over_wheel_travel(name):
    # SPEC section 2: |B - C| = BC; issue 2 asks 1e-9 m over the whole travel.
    cfg = CFGS[name]
    for a in np.linspace(cfg.alpha_la_static + 0.02, cfg.alpha_la_max_defl - 0.02, 41):
        assert kin.loop_residual(cfg, a) < 1e-9


@pytest.mark.parametrize("name,zeros", [("C1", (1.26, 181.26)), ("C2", (1.24, 181.24))])
def test_gamma_zeros_and_value_at_minimal_state(name, zeros):
    # SPEC section 2: zeros at 1.26/181.26 deg (C1), 1.24/181.24 (C2); Gamma(0)
    # -0.147 (C1) / -0.159 (C2) mm/rad, at the "static" lower-arm angle.
    from scipy.optimize import brentq

    cfg = CFGS[name]
    a = cfg.alpha_la_static

    def g(x):
        return kin.gamma(cfg, a, x)

    for z in zeros:
        root = math.degrees(brentq(g, math.radians(z - 1), math.radians(z + 1)))
        assert root == pytest.approx(z, abs=0.01)
    g0 = {"C1": -0.147, "C2": -0.159}[name]
    assert g(0.0) * 1e3 == pytest.approx(g0, abs=1e-3)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_gamma_fit_reproduces_thesis_polynomial(name):
    # Issue 2: the least-squares quartic stays within 0.1 mm/rad of eq. 3.27/3.28
    # on [pi/8, 7 pi/8] (SPEC measured 0.01 mm/rad).
    cfg = CFGS[name]
    ours = kin.fit_gamma_polynomial(cfg)
    d = np.linspace(math.pi / 8, 7 * math.pi / 8, 200)
    diff = np.polyval(ours, d) - np.polyval(kin.THESIS_GAMMA_POLYNOMIAL[name], d)
    assert np.max(np.abs(diff)) < 0.1


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_free_length_puts_equilibrium_at_table_angle(name):
    # Eq. 3.7 read backwards: with the free length chosen for the nominal state,
    # the static equilibrium lower-arm angle is the table's (SPEC section 2).
    cfg = CFGS[name]
    a = kin.equilibrium_arm_angle(cfg, cfg.nominal_link)
    assert math.degrees(a) == pytest.approx(math.degrees(cfg.alpha_la_eq), abs=1e-6)
    # Turning the link to its minimal state lengthens the spring's room by ~4.7 mm
    # (SPEC section 2), so the body sags: the arm swings up (more negative angle).
    a_min = kin.equilibrium_arm_angle(cfg, 0.0)
    assert a_min < a - math.radians(2)
    dl = kin.strut_length(cfg, a, cfg.nominal_link) - kin.strut_length(cfg, a, 0.0)
    assert dl == pytest.approx(-4.7e-3, abs=0.2e-3)


def test_gamma_is_body_to_wheel_change_per_link_radian():
    # SPEC section 2: at constant strut force (constant length, to first order
    # with a stiff-enough spring) Gamma = -dI_z/dd at fixed l_Sus, i.e. the change
    # of body-to-wheel distance per radian. Check by holding l_Sus fixed.
    from scipy.optimize import brentq

    cfg = C1
    a0, d0 = cfg.alpha_la_eq, cfg.nominal_link
    l0 = kin.strut_length(cfg, a0, d0)
    h = 1e-4

    def a_at(d):
        return brentq(lambda a: kin.strut_length(cfg, a, d) - l0, a0 - 0.05, a0 + 0.05,
                      xtol=1e-14)

    diz = (kin.wheel_z(cfg, a_at(d0 + h)) - kin.wheel_z(cfg, a_at(d0 - h))) / (2 * h)
    assert -diz == pytest.approx(kin.gamma(cfg, a0, d0), rel=1e-5)


def test_geometry_error_when_upper_arm_too_short():
    bad = C1.with_changes(bc=0.02)
    with pytest.raises(kin.GeometryError, match="upper arm BC = 20.0000 mm"):
        kin.points(bad, bad.alpha_la_eq, bad.nominal_link)


def test_gamma_table_matches_exact():
    tab = kin.gamma_table(C2)
    for d in (0.0, 0.02, 1.0, math.pi / 2, 3.0):
        assert tab(d) == pytest.approx(kin.gamma(C2, C2.alpha_la_eq, d), abs=1e-9)


def test_strut_coefficients_from_thesis_tables():
    # Thesis Table 2.1 average 782.94 N/m; Table 2.2 per-level 50.290, 41.099,
    # 35.408 and average 42.265 N s/m (eq. 2.13-2.14, g = 9.81): to the printed digits.
    from savgs_rig.vehicle.configuration import (
        C1,
        strut_damping_from_test,
        strut_stiffness_from_test,
    )

    assert strut_stiffness_from_test() == pytest.approx(782.94, abs=0.005)
    mean, levels = strut_damping_from_test()
    assert [round(v, 2) for v in levels.values()] == pytest.approx([50.29, 41.10, 35.41],
                                                                   abs=0.01)
    assert mean == pytest.approx(42.265, abs=0.002)
    assert C1.k_sus == pytest.approx(strut_stiffness_from_test(), abs=0.005)
    assert C1.c_sus == pytest.approx(mean, abs=0.01)  # Table 3.1 rounds to 42.26


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_exact_derivatives_against_central_differences(name):
    # The closed forms (eq. 3.13, 3.15, 3.18 through dTheta/da, and Gamma = dl/dd / R)
    # against central differences of the positions (strut_length, wheel_z,
    # knuckle_angle) with step 1e-5 rad: truncation ~h^2 f'''/6 ~ 1e-12 and rounding
    # ~eps |f| / h ~ 1e-12 m/rad; tolerance 1e-9 of each derivative's scale.
    cfg = CFGS[name]
    h = 1e-5
    rng = np.random.default_rng(7)
    a = rng.uniform(cfg.alpha_la_max_defl, cfg.alpha_la_static + 0.05, 30)
    d = rng.uniform(0.0, math.pi, 30)

    def cd(f, x):
        return (f(x + h) - f(x - h)) / (2 * h)

    fd_dl_dd = cd(lambda x: kin.strut_length(cfg, a, x), d)
    fd_dl_da = cd(lambda x: kin.strut_length(cfg, x, d), a)
    fd_diz = cd(lambda x: kin.wheel_z(cfg, x), a)
    fd_theta = cd(lambda x: kin.knuckle_angle(cfg, x), a)
    np.testing.assert_allclose(kin.dl_dd(cfg, a, d), fd_dl_dd, rtol=0, atol=1e-11)
    np.testing.assert_allclose(kin.dl_da(cfg, a, d), fd_dl_da, rtol=0, atol=1e-11)
    np.testing.assert_allclose(kin.diz_da(cfg, a), fd_diz, rtol=0, atol=1e-11)
    np.testing.assert_allclose(kin._knuckle(cfg, a)[1], fd_theta, rtol=0, atol=1e-8)
    np.testing.assert_allclose(kin.gamma(cfg, a, d), fd_dl_dd * fd_diz / fd_dl_da,
                               rtol=0, atol=1e-11)
    # vectorised and scalar calls are the same numbers
    for ai, di, g in zip(a, d, kin.gamma(cfg, a, d), strict=True):
        got = kin.gamma(cfg, float(ai), float(di))
        assert type(got) is float and got == pytest.approx(g, rel=1e-14, abs=1e-18)


def test_vectorised_knuckle_refuses_a_loop_that_cannot_close():
    bad = C1.with_changes(bc=0.02)
    with pytest.raises(kin.GeometryError, match="upper arm BC = 20.0000 mm"):
        kin.gamma(bad, np.array([bad.alpha_la_eq, 0.0]), bad.nominal_link)


# kinematics.UniformSpline, the package's one interpolant: its scalar path (``at``,
# per control step) equals its vectorised path (``__call__``) on random inputs, and
# both interpolate, differentiate and integrate a known function to the cubic's
# error bound (5/384 h^4 max|f^(4)| for the values).

def _sin_table(n=401, lo=-0.3, hi=3.5):
    return kin.UniformSpline.of(np.sin, lo, hi, n), lo, hi


def test_scalar_and_vectorised_paths_agree_on_random_inputs():
    # inside the grid, on the nodes, below and above it (extrapolated end pieces)
    for tab in (kin.gamma_table(C1), kin.stroke_table(C2), _sin_table()[0]):
        rng = np.random.default_rng(11)
        x = np.concatenate([rng.uniform(tab.lo - 0.5, tab.hi + 0.5, 2000),
                            tab.grid[::97], [tab.lo, tab.hi]])
        vec = tab(x)
        scal = np.array([tab.at(float(v)) for v in x])
        np.testing.assert_array_equal(vec, scal)
        assert type(tab.at(1.0)) is float and type(tab(1.0)) is float


def test_values_derivative_and_integral_of_a_known_function():
    tab, lo, hi = _sin_table()
    h = (hi - lo) / 400
    x = np.random.default_rng(2).uniform(lo, hi, 3000)
    # values: 5/384 h^4 = 3.3e-9 (|sin''''| <= 1); derivative O(h^3) = 8e-7
    assert np.max(np.abs(tab(x) - np.sin(x))) < 5 * h**4 / 384
    assert np.max(np.abs(tab.derivative(x) - np.cos(x))) < h**3
    integ = tab.integral_from(0.5)
    assert np.max(np.abs(integ(x) - (math.cos(0.5) - np.cos(x)))) < 1e-8
    # the node values are exact integrals; between the nodes (0.5 is not one) the
    # cubic through them errs by up to 5/384 h^4 again
    assert integ.at(0.5) == pytest.approx(0.0, abs=5 * h**4 / 384)
    # beyond the grid the end cubic extrapolates (close to sin near the ends)
    assert tab.at(lo - 1e-3) == pytest.approx(math.sin(lo - 1e-3), abs=1e-8)
    assert tab.at(hi + 1e-3) == pytest.approx(math.sin(hi + 1e-3), abs=1e-8)


def test_non_finite_input_gives_nan_not_an_exception():
    # the rig's state check turns a NaN measurement into a ControllerFault
    tab = _sin_table()[0]
    assert math.isnan(tab.at(math.nan))
    assert np.isnan(tab(np.array([math.nan]))).all()
    assert math.isfinite(tab.at(math.inf)) is False


@pytest.mark.parametrize("values,lo,hi,match", [
    ([1.0, 2.0, 3.0], 0.0, 1.0, ">= 4 finite"),
    ([1.0, 2.0, math.nan, 3.0, 4.0], 0.0, 1.0, "1 non-finite"),
    ([[1.0, 2.0, 3.0, 4.0]], 0.0, 1.0, "shape"),
    ([1.0, 2.0, 3.0, 4.0], 1.0, 1.0, "lo < hi"),
    ([1.0, 2.0, 3.0, 4.0], 0.0, math.inf, "lo < hi"),
])
def test_bad_tables_are_refused(values, lo, hi, match):
    with pytest.raises(ValueError, match=match):
        kin.UniformSpline(lo, hi, values)


def test_gamma_table_is_the_exact_gamma_on_the_shared_grid():
    tab = kin.gamma_table(C1)
    assert (tab.lo, tab.hi) == kin.TABLE_RANGE and tab.grid.size == kin.TABLE_POINTS
    np.testing.assert_array_equal(tab.values, kin.gamma(C1, C1.alpha_la_eq, tab.grid))
    d = np.random.default_rng(5).uniform(0.0, math.pi, 500)
    assert np.max(np.abs(tab(d) - kin.gamma(C1, C1.alpha_la_eq, d))) < 1e-12


def test_both_paths_are_scipys_not_a_knot_spline_on_every_piece():
    # random (rough) samples: every piece, the first and the last included, is
    # scipy's CubicSpline through them (an independent evaluation), to rounding
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(8)
    v = rng.normal(0.0, 1.0, 33)
    tab = kin.UniformSpline(0.5, 2.5, v)
    ref = CubicSpline(np.linspace(0.5, 2.5, 33), v)
    x = np.concatenate([rng.uniform(0.5, 2.5, 500), [0.5, 2.5, 2.5 - 1e-9, 0.5 + 1e-9]])
    np.testing.assert_allclose(tab(x), ref(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose([tab.at(float(u)) for u in x], ref(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(tab.derivative(x), ref(x, 1), rtol=0, atol=1e-10)


@pytest.mark.parametrize("cfg", [C1, C2], ids=["C1", "C2"])
def test_static_travel_table_holds_the_sprung_mass_at_every_link_angle(cfg):
    """kin.static_travel_table: at each link angle the table's travel puts the arm
    where the strut holds m_s g (eq. 3.7's residual, < 1e-9 of m_s g); the table
    equals the solved values to 1e-10 m between its nodes; its slope at nominal is
    the implicit-function closed form -dI_z/da * da/dd, da/dd = -(dG/dd)/(dG/da) of
    the force balance G(a, d) = k (l0 - l) |R| - m_s g (central differences of G,
    step 1e-6 rad: agreement to 1e-6 relative), and it differs from Gamma there by
    0.5-1 % (the preload times dR/dd: what the linear model leaves out)."""
    from scipy.optimize import brentq

    table = kin.static_travel_table(cfg)
    l0 = kin.strut_free_length(cfg)
    a_nom = kin.equilibrium_arm_angle(cfg, cfg.nominal_link)

    def G(a, d):
        return cfg.k_sus * (l0 - kin.strut_length(cfg, a, d)) * abs(
            kin.installation_ratio(cfg, a, d)) - cfg.m_s * 9.81

    iz_nom = kin.wheel_z(cfg, a_nom)
    for d in np.radians([20.3, 47.1, 90.0, 123.4, 159.7]):
        travel = table.at(d)
        assert travel == pytest.approx(kin.static_travel(cfg, d), abs=1e-10)
        # The arm angle with this travel (I_z falls with a), then the force balance.
        a = brentq(lambda x, tr=travel: iz_nom - kin.wheel_z(cfg, x) - tr, -0.3, 0.2,
                   xtol=1e-14)
        assert abs(G(a, d)) < 1e-9 * cfg.m_s * 9.81
    h, d0 = 1e-6, cfg.nominal_link
    dG_dd = (G(a_nom, d0 + h) - G(a_nom, d0 - h)) / (2 * h)
    dG_da = (G(a_nom + h, d0) - G(a_nom - h, d0)) / (2 * h)
    slope = -kin.diz_da(cfg, a_nom) * (-dG_dd / dG_da)
    assert table.derivative(d0) == pytest.approx(slope, rel=1e-6)
    g = kin.gamma(cfg, cfg.alpha_la_eq, d0)
    assert 0.005 < 1 - slope / g < 0.01
