"""Link load: checks the mutation run found missing (notes/mutation-testing.md).

Physics against independent numbers: the static preload m_s g Gamma (SPEC
section 4, 0.031 N m at nominal for C1) at other link angles with Gamma from the
kinematics' finite differences; the equivalent strut force of eq. 3.30 term by
term (stiffness k_eq per metre of x1 = z_a - z_u, damping c_eq per m/s of the
strut's rate dx1/dt = dz_a - dz_u = x3 - u - x4); the verdict tolerances of
link_stats (relative 1e-9 on speed and torque, 1e-9 max(1, range width) on the
range) at and either side of each limit.
"""

import math

import numpy as np
import pytest

from savgs_rig.hardware.actuators import ActuatorLimits
from savgs_rig.hardware.link_load import (
    LinearModelTorque,
    MeasuredForceTorque,
    equivalent_strut_force,
    link_power,
    link_stats,
    link_torque,
    link_torque_linear,
    static_link_torque,
    strut_force_linear,
)
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, G_ACC

KEYS = {"angle_min_rad", "angle_max_rad", "angle_start_rad", "angle_end_rad",
        "speed_peak_rad_per_s", "speed_rms_rad_per_s",
        "torque_peak_N_m", "torque_rms_N_m", "torque_mean_N_m", "power_peak_W",
        "power_rms_W", "power_mean_W", "within_limits", "limits_broken", "limits"}


@pytest.mark.parametrize("cfg", [C1, C2])
def test_scalar_inputs_give_python_floats(cfg):
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    r = kin.dl_dd(cfg, a, d)
    t = link_torque(cfg, a, d, 10.0)
    assert type(r) is float and type(t) is float
    # dl/dd = Gamma R (eq. 3.26): SPEC Gamma 6.926 mm/rad and R = -0.7195 (C1)
    if cfg is C1:
        assert r == pytest.approx(-6.926e-3 * 0.7195, rel=2e-3)
    # -F dl/dd against a central difference of the strut length (1e-9 relative)
    h = 1e-5
    fd = (kin.strut_length(cfg, a, d + h) - kin.strut_length(cfg, a, d - h)) / (2 * h)
    assert t == pytest.approx(-10.0 * fd, rel=1e-8)


@pytest.mark.parametrize("cfg", [C1, C2])
@pytest.mark.parametrize("d", [0.6, 1.0, 2.4])
def test_static_preload_away_from_nominal_is_ms_g_gamma_there(cfg, d):
    # With the link at d the arm settles at the equilibrium angle for d (free
    # length set for nominal); the preload is m_s g Gamma(a_eq(d), d) (module notes),
    # Gamma from the kinematics' closed form: 1e-7 relative.
    a = kin.equilibrium_arm_angle(cfg, d)
    expected = cfg.m_s * G_ACC * kin.gamma(cfg, a, d)
    assert static_link_torque(cfg, d) == pytest.approx(expected, rel=1e-7)
    # an explicit arm angle is used as given
    a2 = cfg.alpha_la_eq + 0.05
    assert static_link_torque(cfg, d, a2) == pytest.approx(
        cfg.m_s * G_ACC * kin.gamma(cfg, a2, d), rel=1e-7)
    # at nominal: SPEC section 4, 0.031 N m (C1), 0.034 N m (C2)
    assert static_link_torque(cfg) == pytest.approx(
        {"C1": 0.031, "C2": 0.034}[cfg.name], abs=5e-4)


def test_equivalent_strut_force_term_by_term():
    # eq. 3.30: F* = m_s g - k_eq x1 - c_eq dx1/dt, dx1/dt = x3 - u - x4.
    cfg = C1
    k, c = 409.2, 25.0            # given values are used (the full eq. 3.29 k_eq)
    f0 = cfg.m_s * G_ACC
    assert float(equivalent_strut_force(cfg, np.zeros(4), 0.0, k, c)) == pytest.approx(
        f0, rel=1e-15)
    cases = [([1e-3, 0, 0, 0], 0.0, -k * 1e-3),    # strut extended 1 mm: unloads
             ([0, 5e-3, 0, 0], 0.0, 0.0),           # tyre deflection: not the strut
             ([0, 0, 0.1, 0], 0.0, -c * 0.1),       # body rising: strut extends
             ([0, 0, 0, 0.1], 0.0, +c * 0.1),       # wheel rising: strut compresses
             ([0, 0, 0, 0], 0.1, +c * 0.1)]         # actuator lifts body from strut top
    for x, u, df in cases:
        f = float(equivalent_strut_force(cfg, np.array(x, float), u, k, c))
        assert f - f0 == pytest.approx(df, rel=1e-12, abs=1e-15)
    # defaults: k R^2 = 405.3 N/m and c R^2 = 21.88 N s/m (SPEC section 2), 0.5 %
    f = float(equivalent_strut_force(cfg, np.array([1e-3, 0, 0, 0.0]), 0.0))
    assert f0 - f == pytest.approx(405.3e-3, rel=5e-3)
    f = float(equivalent_strut_force(cfg, np.array([0, 0, 0, 0.1]), 0.0))
    assert f - f0 == pytest.approx(2.188, rel=5e-3)


def test_physical_strut_force_and_link_torque_pass_k_and_c_through():
    cfg = C2
    k, c = 343.8, 30.0
    r = abs(kin.installation_ratio(cfg, cfg.alpha_la_eq, cfg.nominal_link))
    x = np.array([2e-3, 0.0, 0.05, -0.02])
    u = 0.01
    fstar = cfg.m_s * G_ACC - k * 2e-3 - c * (0.05 - 0.01 + 0.02)
    assert float(strut_force_linear(cfg, x, u, k, c)) == pytest.approx(fstar / r, rel=1e-12)
    gam = kin.gamma_table(cfg)
    t = float(link_torque_linear(cfg, x, u, cfg.nominal_link, gam, k, c))
    assert t == pytest.approx(fstar * float(gam(cfg.nominal_link)), rel=1e-12)


def test_strut_force_keeps_the_shape_of_the_link_angles():
    # link angles as a 2 x 3 array: F = F*/|R(d)| element by element
    cfg = C1
    angles = np.array([[0.5, 1.0, 1.5], [2.0, 2.5, 1.2]])
    f = strut_force_linear(cfg, np.zeros(4), np.zeros((2, 3)), link_angle=angles)
    assert f.shape == (2, 3)
    for idx in np.ndindex(2, 3):
        r = abs(kin.installation_ratio(cfg, cfg.alpha_la_eq, float(angles[idx])))
        assert f[idx] == pytest.approx(cfg.m_s * G_ACC / r, rel=1e-12)


def test_power_is_torque_times_speed():
    assert np.array_equal(link_power([1, 2], [3, -4]), np.array([3.0, -8.0]))
    assert link_power(0.031, 6.16) == pytest.approx(0.031 * 6.16, rel=1e-15)


def test_link_stats_of_an_empty_run():
    s = link_stats([], [], [], ActuatorLimits("x", 1.0, 1.0), link_range=(0.0, 1.0))
    assert set(s) == KEYS
    assert math.isnan(s["angle_min_rad"]) and math.isnan(s["angle_max_rad"])
    assert math.isnan(s["angle_start_rad"]) and math.isnan(s["angle_end_rad"])
    for key in ("speed_peak_rad_per_s", "speed_rms_rad_per_s", "torque_peak_N_m",
                "torque_rms_N_m", "torque_mean_N_m", "power_peak_W", "power_rms_W",
                "power_mean_W"):
        assert s[key] == 0.0, key
    assert s["within_limits"] is True and s["limits_broken"] == []


def test_link_stats_keys_checked_limits_and_given_power():
    lim = ActuatorLimits("mg996r-4.8V", 6.16, 0.922)
    angle = np.array([1.0, 1.2, 1.4])
    speed = np.array([0.5, -1.0, 2.0])
    torque = np.array([0.03, 0.05, -0.02])
    elec = np.array([1.0, -3.0, 2.0])           # e.g. electrical power, given
    s = link_stats(angle, speed, torque, lim, link_range=(0.5, 2.5), power=elec)
    assert set(s) == KEYS
    assert s["power_peak_W"] == 3.0 and s["power_mean_W"] == 0.0
    assert s["power_rms_W"] == pytest.approx(math.sqrt(14 / 3), rel=1e-15)
    assert s["angle_min_rad"] == 1.0 and s["angle_max_rad"] == 1.4
    assert (s["angle_start_rad"], s["angle_end_rad"]) == (float(angle[0]), float(angle[-1]))
    assert s["limits"] == {"actuator": "mg996r-4.8V", "max_speed_rad_per_s": 6.16,
                           "max_torque_N_m": 0.922, "range_rad": [0.5, 2.5]}
    assert s["within_limits"] is True
    s = link_stats(angle, speed, torque, None)
    assert s["power_peak_W"] == pytest.approx(0.05, rel=1e-12)   # torque * speed
    assert s["power_mean_W"] == pytest.approx((0.015 - 0.05 - 0.04) / 3, rel=1e-12)
    assert s["limits"] == {"actuator": None, "max_speed_rad_per_s": None,
                           "max_torque_N_m": None, "range_rad": None}
    bad = link_stats(angle, speed, np.array([0.0, math.inf, 0.0]), lim)
    assert bad["limits_broken"][0] == "non-finite" and bad["within_limits"] is False


def test_speed_and_torque_verdict_tolerance_is_1e_9_relative():
    lim = ActuatorLimits("t", 6.0, 0.9)
    one = np.ones(3)

    def verdict(speed, torque):
        return link_stats(one, speed * one, torque * one, lim)["limits_broken"]
    assert verdict(6.0, 0.9) == []                              # exactly at the limits
    assert verdict(6.0 * (1 + 1e-9), 0.9 * (1 + 1e-9)) == []    # at the tolerance
    assert verdict(6.0 * (1 + 3e-9), 0.9) == ["speed"]
    assert verdict(6.0, 0.9 * (1 + 3e-9)) == ["torque"]
    assert verdict(-6.0 * (1 + 3e-9), -0.9 * (1 + 3e-9)) == ["speed", "torque"]


def test_range_verdict_tolerance_scales_with_the_range_width():
    # span = 1e-9 max(1, hi - lo): 2.443e-9 rad for 20-160 deg, 1e-9 for 0.5 rad
    lo, hi = math.radians(20.0), math.radians(160.0)
    w = hi - lo

    def broken(angles, rng=(lo, hi)):
        return "range" in link_stats(np.array(angles), np.zeros(2), np.zeros(2), None,
                                     link_range=rng)["limits_broken"]
    assert not broken([lo, hi])                          # exactly at the ends
    assert not broken([lo - 1e-9 * w, hi + 1e-9 * w])    # at the span
    assert not broken([lo - 2e-9, hi + 2e-9])            # inside 2.44e-9
    assert broken([1.0, hi + 2.8e-9])                    # beyond the span (< lo + hi)
    assert broken([lo - 2.8e-9, 1.0])
    assert broken([1.0, 1.2 + 1.5e-9], rng=(0.7, 1.2))   # width 0.5: span 1e-9
    assert broken([0.7 - 1.5e-9, 1.0], rng=(0.7, 1.2))


def test_limits_without_a_name_and_gaps_in_a_trace():
    # limits need only max_speed and max_torque; a sample recorded as None (a gap)
    # is a non-finite sample, not a crash.
    from types import SimpleNamespace

    lim = SimpleNamespace(max_speed=6.0, max_torque=1.0)
    ok = [0.5, 0.6, 0.7]              # rad, rad/s, N m: inside the limits
    s = link_stats(ok, ok, ok, lim)
    assert s["limits"]["actuator"] is None and s["within_limits"] is True
    gap = [1.0, None, 1.2]
    for args in ((gap, ok, ok), (ok, gap, ok), (ok, ok, gap)):
        r = link_stats(*args, lim)
        assert r["limits_broken"][:1] == ["non-finite"] and r["within_limits"] is False
    r = link_stats(ok, ok, ok, lim, power=gap)
    assert r["limits_broken"] == ["non-finite"]


# The link torque's per-step paths (LinearModelTorque, MeasuredForceTorque) against
# its vectorised ones (link_torque_linear, link_torque) on random inputs, and the
# sign against independent numbers: at rest the actuator holds the static preload
# m_s g Gamma = +0.031 N m (C1, SPEC section 4), and T_SL dalpha/dt = F* u (eq. 3.2).

@pytest.mark.parametrize("cfg", [C1, C2])
def test_linear_model_torque_scalar_equals_vectorised(cfg):
    k, c = 409.2 if cfg is C1 else 343.8, 25.0
    gam = kin.gamma_table(cfg)
    per_step = LinearModelTorque(cfg, k, c, gam).torque
    rng = np.random.default_rng(4)
    xs = rng.normal(0.0, [2e-3, 1e-3, 0.05, 0.1], size=(300, 4))
    u = rng.normal(0.0, 0.02, 300)
    angles = rng.uniform(0.0, math.pi, 300)
    vec = link_torque_linear(cfg, xs, u, angles, gam, k, c)
    scal = np.array([per_step(tuple(x), float(a), 0.0, float(ui))
                     for x, a, ui in zip(xs, angles, u, strict=True)])
    np.testing.assert_allclose(scal, vec, rtol=1e-13, atol=1e-16)
    # eq. 3.2 (independent of both): T_SL dalpha/dt = F* u with u = Gamma dalpha/dt
    rates = u / gam(angles)
    fstar = cfg.m_s * G_ACC - k * xs[:, 0] - c * (xs[:, 2] - u - xs[:, 3])
    np.testing.assert_allclose(scal * rates, fstar * u, rtol=1e-10)


def test_linear_model_torque_at_rest_is_the_positive_static_preload():
    # SPEC section 4: 0.031 N m (C1) at nominal, turning the link towards larger d
    lm_k, lm_c = kin.k_eq_simple(C1, C1.alpha_la_eq, C1.nominal_link), 21.88
    per_step = LinearModelTorque(C1, lm_k, lm_c, kin.gamma_table(C1)).torque
    t0 = per_step((0.0, 0.0, 0.0, 0.0), C1.nominal_link, 0.0, 0.0)
    assert t0 == pytest.approx(0.031, abs=5e-4)
    assert t0 == pytest.approx(static_link_torque(C1), rel=1e-9)
    # a stroke x1 > 0 (strut extended) unloads it: k_eq Gamma per metre
    t1 = per_step((1e-3, 0.0, 0.0, 0.0), C1.nominal_link, 0.0, 0.0)
    assert t0 - t1 == pytest.approx(lm_k * 1e-3 * kin.gamma(C1, C1.alpha_la_eq,
                                                             C1.nominal_link), rel=1e-9)


@pytest.mark.parametrize("cfg", [C1, C2])
def test_measured_force_torque_scalar_equals_vectorised(cfg):
    load = MeasuredForceTorque(cfg)
    rng = np.random.default_rng(9)
    forces = rng.uniform(0.0, 30.0, 300)
    angles = rng.uniform(0.0, math.pi, 300)
    vec = link_torque(cfg, cfg.alpha_la_eq, angles, forces)
    scal = []
    for f, a in zip(forces, angles, strict=True):
        load.strut_force = float(f)
        scal.append(load.torque(None, float(a), 0.0, 0.0))
    np.testing.assert_allclose(scal, vec, rtol=1e-11, atol=1e-15)
    # the sign (independent): the static strut force at nominal needs +m_s g Gamma
    load.strut_force = kin.static_strut_force(cfg, cfg.alpha_la_eq, cfg.nominal_link)
    t = load.torque(None, cfg.nominal_link, 0.0, 0.0)
    assert t == pytest.approx(cfg.m_s * G_ACC * kin.gamma(cfg, cfg.alpha_la_eq,
                                                          cfg.nominal_link), rel=1e-9)
    assert t > 0.0
