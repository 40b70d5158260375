"""Kinematics: checks the mutation run found missing (notes/mutation-testing.md).

Independent numbers: SPEC section 2's hard points (C = D + (10, 30) mm,
G = D + (54.69, 72.45) mm, l_SL = 5 mm, AB, BC, AI, DJ/EJ), rigid-body distances
that must not change with the pose, the residual of the static equilibrium
(k (l0 - l) |R| = m_s g + extra), finite differences and quadrature of Gamma
against the tabulated derivative and stroke, and the thesis's quartic fit.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, G_ACC

CFGS = [C1, C2]


@pytest.mark.parametrize("cfg", CFGS)
def test_hard_points_are_rigid_over_the_wheel_travel(cfg):
    # SPEC section 2 table: D at the origin, C = (10, 30) mm, G = (54.69, 72.45) mm,
    # |FG| = 5 mm, |E - D| = hypot(DJ, EJ), |I - A| = hypot(AI_y', AI_z') (25 mm for
    # C1), |B - A| = AB, and |I - B| fixed by the knuckle (I - B in the knuckle frame
    # is (AI_y' + AB cos Theta_f, -AI_z' - AB sin Theta_f)).
    ab = {"C1": 31.6227e-3, "C2": 31.2795e-3}[cfg.name]
    ai = {"C1": (20e-3, 15e-3), "C2": (19.8e-3, 14.75e-3)}[cfg.name]
    tf = math.radians({"C1": 71.565, "C2": 70.58}[cfg.name])
    ib = math.hypot(ai[0] + ab * math.cos(tf), ai[1] + ab * math.sin(tf))
    dj_ej = {"C1": (76.3637e-3, 9.8779e-3), "C2": (76.4725e-3, 8.9967e-3)}[cfg.name]
    for a in np.linspace(cfg.alpha_la_static, cfg.alpha_la_max_defl, 7):
        for d in (0.0, 1.0, math.pi / 2, 3.0):
            p = kin.points(cfg, float(a), d)
            assert p.D.shape == (2,) and np.all(p.D == 0.0)
            assert np.allclose(p.C, [10e-3, 30e-3], atol=1e-12)
            assert np.allclose(p.G, [54.69e-3, 72.45e-3], atol=1e-12)
            assert np.linalg.norm(p.F - p.G) == pytest.approx(5e-3, rel=1e-12)
            assert np.linalg.norm(p.E) == pytest.approx(math.hypot(*dj_ej), rel=1e-5)
            assert np.linalg.norm(p.A) == pytest.approx(
                {"C1": 101.3373e-3, "C2": 111.2620e-3}[cfg.name], rel=1e-5)
            assert np.linalg.norm(p.B - p.A) == pytest.approx(ab, rel=1e-5)
            assert np.linalg.norm(p.I - p.A) == pytest.approx(math.hypot(*ai), rel=1e-9)
            assert np.linalg.norm(p.I - p.B) == pytest.approx(ib, rel=1e-5)
            assert p.theta == pytest.approx(kin.knuckle_angle(cfg, float(a)), abs=1e-15)
            assert np.allclose(kin.wheel_centre(cfg, float(a)), p.I, atol=1e-15)
            assert kin.strut_length(cfg, float(a), d) == pytest.approx(
                np.linalg.norm(p.F - p.E), rel=1e-15)


@pytest.mark.parametrize("cfg", CFGS)
def test_wheel_centre_is_rigid_on_the_knuckle(cfg):
    # the same two rigid distances straight from wheel_centre
    ab = np.linalg.norm(kin.points(cfg, cfg.alpha_la_eq, 1.0).B
                        - kin.point_a(cfg, cfg.alpha_la_eq))
    tf = cfg.theta_f
    ib = math.hypot(cfg.ai_y + ab * math.cos(tf), cfg.ai_z + ab * math.sin(tf))
    for a in np.linspace(cfg.alpha_la_static, cfg.alpha_la_max_defl, 5):
        i = kin.wheel_centre(cfg, float(a))
        p = kin.points(cfg, float(a), 1.0)
        assert np.linalg.norm(i - p.A) == pytest.approx(math.hypot(cfg.ai_y, cfg.ai_z),
                                                        rel=1e-12)
        assert np.linalg.norm(i - p.B) == pytest.approx(ib, rel=1e-9)


@pytest.mark.parametrize("cos_e", [-1.5, -1.0 - 1e-9, 1.0 + 1e-9, 1.5])
def test_geometry_error_just_past_either_fold(cos_e):
    # Law of cosines in triangle ABC: BC^2 = AB^2 + AC^2 - 2 AB AC cos e. An upper
    # arm a little too long (cos e < -1) or too short (cos e > 1) for |AC| cannot
    # close the loop: GeometryError naming |AC|, AB and BC in mm (AB 31.6227 mm,
    # SPEC section 2), not a bare math domain error.
    a = C1.alpha_la_eq
    ac = float(np.linalg.norm(kin.point_a(C1, a) - kin.point_c(C1)))
    bc = math.sqrt(C1.ab**2 + ac**2 - 2 * C1.ab * ac * cos_e)
    bad = C1.with_changes(bc=bc)
    with pytest.raises(kin.GeometryError) as info:
        kin.knuckle_angle(bad, a)
    msg = str(info.value)
    assert f"|AC| = {ac * 1e3:.4f} mm" in msg
    assert "knuckle AB = 31.6227 mm" in msg and f"upper arm BC = {bc * 1e3:.4f} mm" in msg


@pytest.mark.parametrize("cfg", CFGS)
@pytest.mark.parametrize("a_deg,d", [(-3.0, 0.8), (-8.0, 2.2), (-1.0, math.pi / 2)])
def test_free_length_and_equilibrium_residual(cfg, a_deg, d):
    # eq. 3.7: with l0 = strut_free_length(a, d, extra) the spring carries
    # m_s g / |R| + extra at (a, d), and the equilibrium solver, given that l0 and
    # link angle d, returns a (for extra = 0).
    a = math.radians(a_deg)
    r = abs(kin.installation_ratio(cfg, a, d))
    for extra in (0.0, 0.7):
        l0 = kin.strut_free_length(cfg, a, d, extra_force=extra)
        held = cfg.k_sus * (l0 - kin.strut_length(cfg, a, d))
        assert held == pytest.approx(cfg.m_s * G_ACC / r + extra, rel=1e-12)
    l0 = kin.strut_free_length(cfg, a, d)
    assert kin.equilibrium_arm_angle(cfg, d, free_length=l0) == pytest.approx(a, abs=1e-10)


@pytest.mark.parametrize("cfg", CFGS)
def test_k_eq_full_is_the_second_derivative_of_the_strut_energy(cfg):
    # k_eq = d^2 V / dI_z^2 at the equilibrium with V = k (l - l0)^2 / 2 and
    # l0 = strut_free_length (eq. 3.29); V'' by finite differences in I_z through
    # the arm angle (step 1e-3 rad, error ~1e-6 relative).
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    l0 = kin.strut_free_length(cfg, a, d)

    def v(x):
        return 0.5 * cfg.k_sus * (kin.strut_length(cfg, x, d) - l0) ** 2

    h = 1e-3
    iz = [kin.wheel_z(cfg, a + k * h) for k in (-1, 0, 1)]
    vv = [v(a + k * h) for k in (-1, 0, 1)]
    # non-uniform second derivative in I_z through three points
    x0, x1, x2 = iz
    d2v = 2 * (vv[0] / ((x0 - x1) * (x0 - x2)) + vv[1] / ((x1 - x0) * (x1 - x2))
               + vv[2] / ((x2 - x0) * (x2 - x1)))
    assert kin.k_eq_full(cfg, a, d) == pytest.approx(d2v, rel=1e-5)
    # SPEC section 2: 409.2 (C1) / 343.8 (C2) N/m at the "static" angle
    k_full = kin.k_eq_full(cfg, cfg.alpha_la_static, d)
    assert k_full == pytest.approx({"C1": 409.2, "C2": 343.8}[cfg.name], rel=1e-3)


@pytest.mark.parametrize("cfg", CFGS)
def test_gamma_fit_is_a_quartic_at_the_given_arm_angle(cfg):
    # the fit at an arm angle follows Gamma there: within 1e-3 mm/rad at nominal
    # (the quartic's residual there is 3e-4 mm/rad, SPEC's check 0.01 mm/rad)
    for a in (cfg.alpha_la_static, cfg.alpha_la_max_defl):
        fit = kin.fit_gamma_polynomial(cfg, a)
        assert fit.shape == (5,)
        assert np.polyval(fit, math.pi / 2) == pytest.approx(
            kin.gamma(cfg, a, math.pi / 2) * 1e3, abs=1e-3)


@pytest.mark.parametrize("cfg", CFGS)
def test_gamma_table_at_another_arm_angle_and_its_derivative(cfg):
    # Gamma at the arm's maximum deflection (2 % below nominal's), between the grid
    # nodes, and dGamma/dd against a central difference of the exact Gamma (1e-6).
    a = cfg.alpha_la_max_defl
    tab = kin.gamma_table(cfg, a)
    rng = np.random.default_rng(3)
    for d in rng.uniform(0.0, math.pi, 40):
        assert float(tab(d)) == pytest.approx(kin.gamma(cfg, a, float(d)), abs=1e-9)
        assert tab.at(float(d)) == pytest.approx(kin.gamma(cfg, a, float(d)), abs=1e-9)
        h = 1e-4
        fd = (kin.gamma(cfg, a, d + h) - kin.gamma(cfg, a, d - h)) / (2 * h)
        assert float(tab.derivative(d)) == pytest.approx(fd, abs=1e-7)
    # the default arm angle is the equilibrium's, which differs by 2 % here
    assert kin.gamma_table(cfg).at(1.0) == pytest.approx(
        kin.gamma(cfg, cfg.alpha_la_eq, 1.0), abs=1e-12)
    assert abs(tab.at(1.0) - kin.gamma_table(cfg).at(1.0)) > 1e-5


@pytest.mark.parametrize("cfg", CFGS)
def test_actuator_stroke_is_the_integral_of_gamma(cfg):
    # z_s - z_a = integral of Gamma from nominal (eq. 3.25): zero at nominal, the
    # quadrature of the exact Gamma at the equilibrium arm angle elsewhere (the
    # table integrates its cubic exactly: ~1e-15 m; 1e-12 m), and about
    # Gamma_nominal * 0.1 rad = 0.69 mm (C1) for a 0.1 rad turn.
    a = cfg.alpha_la_eq
    n = cfg.nominal_link
    ds = np.array([0.1, 0.8, n, n + 0.1, 3.0])
    s = kin.actuator_stroke(cfg, ds)
    assert s[2] == pytest.approx(0.0, abs=1e-15)
    table = kin.stroke_table(cfg)
    for d, v in zip(ds, s, strict=True):
        ref = quad(lambda x: kin.gamma(cfg, a, x), n, d, epsabs=1e-14)[0]
        assert v == pytest.approx(ref, abs=1e-12)
        assert table.at(float(d)) == pytest.approx(ref, abs=1e-12)
    if cfg is C1:
        assert s[3] == pytest.approx(6.926e-4, rel=0.01)
    # not at another arm angle: the maximum deflection's Gamma differs by 2 %
    b = cfg.alpha_la_max_defl
    other = quad(lambda x: kin.gamma(cfg, b, x), n, 2.5, epsabs=1e-13)[0]
    assert abs(float(kin.actuator_stroke(cfg, 2.5)) - other) > 1e-6
