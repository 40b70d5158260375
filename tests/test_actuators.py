"""Link actuators (DC motor speed loop, thesis section 3.2.3, SPEC section 4; reduced
servo) and the link load they carry (torque eq. 3.3, power, statistics)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from savgs_rig.hardware.actuator_common import ActuatorLimits
from savgs_rig.hardware.dc_motor import (
    DATASHEET_DC_MOTOR,
    DATASHEET_SPEED_LOOP,
    THESIS_DC_MOTOR,
    THESIS_SPEED_LOOP,
    DcMotorServo,
    speed_loop,
    speed_loop_metrics,
)
from savgs_rig.hardware.link_load import (
    equivalent_strut_force,
    link_stats,
    link_torque,
    link_torque_linear,
    static_link_torque,
    strut_force_linear,
)
from savgs_rig.hardware.servo import ServoMG996R
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, G_ACC


def test_thesis_speed_loop_reproduces_eq_3_62_3_63():
    # SPEC section 4 / thesis eq. 3.62-3.63: omega_n 2.817e4 rad/s, zeta 0.706
    # (0.5 %); overshoot 4.35 % (thesis PO, printed to 0.01); unit DC gain to 1e-5
    # with the exact model's error about -1.4e-6 (SPEC); T(s) coefficients
    # 3.979e4 and 7.937e8 (0.05 %: the thesis prints four digits, K is rounded).
    m = speed_loop_metrics(THESIS_DC_MOTOR, THESIS_SPEED_LOOP.K, THESIS_SPEED_LOOP.n_bar)
    assert m["omega_n"] == pytest.approx(2.817e4, rel=5e-3)
    assert m["zeta"] == pytest.approx(0.706, rel=5e-3)
    assert m["overshoot_pct"] == pytest.approx(4.35, abs=0.01)
    assert m["dc_gain"] == pytest.approx(1.0, abs=1e-5)
    assert m["steady_state_error"] == pytest.approx(-1.4e-6, abs=0.1e-6)
    assert m["den"][1] == pytest.approx(3.979e4, rel=5e-4)
    assert m["den"][2] == pytest.approx(7.937e8, rel=5e-4)
    assert m["peak_time"] == pytest.approx(1.575e-4, rel=5e-3)   # thesis t_p


def test_speed_loop_matrices_are_eq_3_58_minus_bk():
    # A_cl = A_dc - B_dc K_dc with eq. 3.58's A_dc (k_e in both places, thesis set).
    p = THESIS_DC_MOTOR
    a_cl, b_cl, c = speed_loop(p, THESIS_SPEED_LOOP.K)
    k1, k2 = THESIS_SPEED_LOOP.K
    expected = np.array([[-(p.r + k1) / p.L, -(p.k_e + k2) / p.L], [p.k_e / p.J, -p.b / p.J]])
    np.testing.assert_allclose(a_cl, expected, rtol=1e-14)
    np.testing.assert_allclose(b_cl, [1.0 / p.L, 0.0])
    np.testing.assert_allclose(c, [0.0, 1.0])


def test_datasheet_set_is_consistent_with_spec_section_4():
    p = DATASHEET_DC_MOTOR
    # 12 V gives about 620 rad/s no-load, the datasheet's 5900 rpm (SPEC; 0.5 %)
    assert p.no_load_speed() == pytest.approx(5900 * 2 * math.pi / 60, rel=5e-3)
    # b from the no-load current is of order 1e-6 (SPEC): 2.35e-6 N m s
    assert 1e-6 < p.b < 1e-5
    # the thesis's b = 2e-3 at that speed would be ~1.2 N m of friction, about four
    # times the stall torque k_t 12 V / r = 0.322 N m (SPEC section 4)
    assert 2e-3 * p.no_load_speed() == pytest.approx(1.2, rel=0.05)
    assert 3.5 < 2e-3 * p.no_load_speed() / p.stall_torque() < 4.5
    # the thesis's K_dc on k_e = k_t = 0.01933 with its b = 2e-3 gives DC gain 0.83
    # (SPEC section 4; 0.5 %); with the no-load-current b it is 1.19 instead
    m = speed_loop_metrics(replace(p, b=2e-3), THESIS_SPEED_LOOP.K)
    assert m["dc_gain"] == pytest.approx(0.83, rel=5e-3)
    assert speed_loop_metrics(p, THESIS_SPEED_LOOP.K)["dc_gain"] == pytest.approx(
        1.189, abs=1e-3)


def test_datasheet_speed_loop_has_thesis_response_and_unit_gain():
    m = speed_loop_metrics(DATASHEET_DC_MOTOR, DATASHEET_SPEED_LOOP.K,
                           DATASHEET_SPEED_LOOP.n_bar)
    t = speed_loop_metrics(THESIS_DC_MOTOR, THESIS_SPEED_LOOP.K)
    assert m["omega_n"] == pytest.approx(t["omega_n"], rel=1e-9)
    assert m["zeta"] == pytest.approx(t["zeta"], rel=1e-9)
    assert m["dc_gain"] == pytest.approx(1.0, abs=1e-12)
    # the unit step starts at n_bar volts: inside the 12 V supply
    assert DATASHEET_SPEED_LOOP.n_bar < DATASHEET_DC_MOTOR.v_max


def _step_response(params, dt, t_end, cmd=1.0, load=0.0):
    motor = DcMotorServo(params, position_bandwidth=0.0)
    n = round(t_end / dt)
    speeds, volts = np.empty(n), np.empty(n)
    for k in range(n):
        _, speeds[k] = motor.step(0.0, cmd, load, dt)
        volts[k] = motor.voltage
    return motor, speeds, volts


@pytest.mark.parametrize("params", [THESIS_DC_MOTOR, DATASHEET_DC_MOTOR])
def test_simulated_unit_step_peaks_at_1_0435(params):
    # Thesis Figure 3.18 / PO 4.35 %: the simulated 1 rad/s step of the stepping
    # servo peaks at 1.0435 (0.1 %), sampled every 1 us (the peak is flat to
    # ~1e-4 over +-1 us), at t_p = 1.575e-4 s (thesis, 1 %).
    motor, w, v = _step_response(params, 1e-6, 1e-3)
    k = int(np.argmax(w))
    assert w[k] == pytest.approx(1.0435, rel=1e-3)
    assert (k + 1) * 1e-6 == pytest.approx(1.575e-4, rel=1e-2)
    assert w[-1] == pytest.approx(1.0, abs=1e-5)
    assert not motor.saturated and np.max(np.abs(v)) <= params.v_max


def test_exact_discretisation_is_step_size_independent():
    # One 0.5 ms step and 500 steps of 1 us follow the same exact solution
    # (products of matrix exponentials): agreement to 1e-9 rad/s.
    m1 = DcMotorServo(THESIS_DC_MOTOR, position_bandwidth=0.0)
    _, w1 = m1.step(0.0, 1.0, 0.0, 5e-4)
    _, w2, _ = _step_response(THESIS_DC_MOTOR, 1e-6, 5e-4)
    assert w1 == pytest.approx(w2[-1], abs=1e-9)
    assert m1.angle - math.pi / 2 > 0.0


def test_voltage_saturation_reaches_no_load_speed():
    # A reference beyond what 12 V can reach: V stays in +-12 V and the speed settles
    # at the closed-form no-load speed k_t V / (r b + k_e k_t) = 618.0 rad/s (0.1 %:
    # 60 ms is 20 mechanical time constants). Coarse control steps (sub-stepped
    # piecewise-exact) and fine ones agree within 1e-3.
    p = DATASHEET_DC_MOTOR
    coarse, wc, vc = _step_response(p, 1e-3, 0.06, cmd=1000.0)
    fine, wf, vf = _step_response(p, 1e-5, 0.06, cmd=1000.0)
    assert coarse.saturated
    assert np.max(np.abs(vc)) <= p.v_max and np.max(np.abs(vf)) <= p.v_max
    assert wc[-1] == pytest.approx(p.no_load_speed(), rel=1e-3)
    assert wc[-1] == pytest.approx(wf[-1], rel=1e-3)
    assert np.interp(0.003, np.arange(1, 61) * 1e-3, wc) == pytest.approx(
        np.interp(0.003, np.arange(1, 6001) * 1e-5, wf), rel=1e-3)


def test_proportional_speed_loop_droops_under_load():
    # Steady state of eq. 3.55-3.56 with V = n_bar w_ref - K x and a load T:
    # w = T(0) (w_ref - (r + K_1) T / (k_t n_bar)) (closed form; 28.6 rad/s per N m;
    # 2 ms is 56 time constants 1/(zeta omega_n)).
    p, g = THESIS_DC_MOTOR, THESIS_SPEED_LOOP
    load = 0.01
    _, w, _ = _step_response(p, 1e-5, 2e-3, cmd=1.0, load=load)
    dc = speed_loop_metrics(p, g.K)["dc_gain"]
    expected = dc * (1.0 - (p.r + g.K[0]) * load / (p.k_t * g.n_bar))
    assert w[-1] == pytest.approx(expected, abs=1e-7)


def test_dc_servo_end_stops_and_bad_input():
    lo, hi = 20 * math.pi / 180, 160 * math.pi / 180
    motor = DcMotorServo(DATASHEET_DC_MOTOR, angle_range=(lo, hi))
    for _ in range(300):
        a, s = motor.step(4.0, 5.0, 0.0, 1e-3)
        assert lo <= a <= hi and math.isfinite(s)
    assert a == hi and s <= 0.0 and motor.at_stop
    with pytest.raises(ValueError, match="finite"):
        motor.step(math.nan, 0.0, 0.0, 1e-3)


def test_servo_limits_are_mg996r_datasheet():
    # MG996R at 4.8 V: 0.17 s/60 deg -> 6.16 rad/s; 9.4 kgf cm -> 0.922 N m
    s = ServoMG996R()
    assert s.limits.max_speed == pytest.approx(math.pi / 3 / 0.17, rel=1e-12)
    assert s.limits.max_speed == pytest.approx(6.16, abs=0.005)
    assert s.limits.max_torque == pytest.approx(0.922, abs=0.001)


def test_servo_respects_speed_limit():
    # A 70 deg step command: the servo slews at exactly the no-load speed w0
    # (angle advances w0 dt per step) and never exceeds it; after the 0.2 s slew
    # the last 0.16 rad close as exp(-40 t): 0.8 s leaves ~1e-12 rad.
    s = ServoMG996R()
    w0, dt = s.limits.max_speed, 1e-3
    target = math.radians(160)
    angles = [s.angle]
    for _ in range(1000):
        a, v = s.step(target, 0.0, 0.0, dt)
        assert abs(v) <= w0
        angles.append(a)
    np.testing.assert_allclose(np.diff(angles[:100]), w0 * dt, rtol=1e-12)
    assert angles[-1] == pytest.approx(target, abs=1e-9)


@pytest.mark.parametrize("load_frac, cmd_sign, expected_frac", [
    (0.5, +1, 0.5),     # opposing load half stall: half the no-load speed
    (0.25, +1, 0.75),   # linear torque-speed line
    (-0.5, +1, 1.0),    # assisting load: capped at no-load speed
    (0.5, -1, -1.0),    # moving with the load (servo braking): capped
    (1.5, +1, -0.5),    # beyond stall: back-driven along the line
])
def test_servo_slows_under_load(load_frac, cmd_sign, expected_frac):
    s = ServoMG996R()
    w0, ts = s.limits.max_speed, s.limits.max_torque
    _, v = s.step(math.pi / 2 + cmd_sign * 0.5, 0.0, load_frac * ts, 1e-3)
    assert v == pytest.approx(expected_frac * w0, rel=1e-12)
    assert s.speed_limited


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_servo_position_loop_is_exact_first_order(dt):
    # Unsaturated, the angle error decays as exp(-omega_p t) at any step size.
    s = ServoMG996R(position_bandwidth=40.0)
    target = math.pi / 2 + 0.01
    for k in range(1, 21):
        a, _ = s.step(target, 0.0, 0.0, dt)
        assert target - a == pytest.approx(0.01 * math.exp(-40.0 * k * dt), rel=1e-9)


def test_servo_tracks_feedforward_ramp_exactly():
    # The SAVGS block's angle and speed as a ramp within the limits: followed exactly.
    s = ServoMG996R()
    dt, v = 1e-3, 2.0
    for k in range(1, 200):
        a, w = s.step(math.pi / 2 + v * k * dt, v, 0.031, dt)
        assert a == pytest.approx(math.pi / 2 + v * k * dt, abs=1e-12)
        assert w == pytest.approx(v, abs=1e-9)


def test_servo_end_stops_and_bad_input():
    s = ServoMG996R(angle_range=(0.0, math.pi))
    for _ in range(1000):
        a, v = s.step(4.0, 3.0, 0.0, 1e-3)
        assert 0.0 <= a <= math.pi
    assert a == math.pi and v == 0.0 and s.at_stop
    with pytest.raises(ValueError, match="finite"):
        s.step(1.0, math.inf, 0.0, 1e-3)


# --------------------------------------------------------------- link torque and power



@pytest.mark.parametrize("cfg, gamma_mm", [(C1, 6.926), (C2, 7.562)])
def test_static_preload_is_ms_g_gamma(cfg, gamma_mm):
    # SPEC section 4: the link's static preload is m_s g Gamma, about 0.031 N m at
    # nominal (C1). Closed form with the SPEC's Gamma (6.926 / 7.562 mm/rad, four
    # digits, at the "static" arm angle: within 0.05 % of the equilibrium value)
    # against -F dl/dd with F = m_s g/|R| from the kinematics: 0.2 %.
    expected = cfg.m_s * G_ACC * gamma_mm * 1e-3
    t = static_link_torque(cfg)
    assert t == pytest.approx(expected, rel=2e-3)
    assert t > 0.0          # the actuator pushes towards larger d, shortening the strut
    if cfg is C1:
        assert t == pytest.approx(0.031, abs=5e-4)


@pytest.mark.parametrize("cfg", [C1, C2])
def test_strut_length_rate_matches_finite_difference(cfg):
    # eq. 3.13 in closed form against a central difference of the strut length
    # (step 1e-5 rad: truncation and rounding ~1e-11 m/rad): 1e-9 m/rad.
    h = 1e-5
    for a in (cfg.alpha_la_eq, math.radians(-5.0), math.radians(-10.0)):
        for d in np.linspace(0.0, math.pi, 13):
            fd = (kin.strut_length(cfg, a, d + h) - kin.strut_length(cfg, a, d - h)) / (2 * h)
            assert kin.dl_dd(cfg, a, d) == pytest.approx(fd, abs=1e-9)


@pytest.mark.parametrize("cfg", [C1, C2])
def test_linear_model_link_torque_and_power(cfg):
    gamma = kin.gamma_table(cfg)
    # at equilibrium (x = 0, u = 0) F* Gamma is the static preload from -F dl/dd
    t0 = link_torque_linear(cfg, np.zeros(4), 0.0, cfg.nominal_link, gamma)
    assert float(t0) == pytest.approx(static_link_torque(cfg), rel=1e-6)
    # the strut force from the equivalent state: m_s g/|R| at rest (eq. 3.7), and a
    # strut extension x1 unloads the strut by k |R| x1 (k_eq = k R^2 through F = F*/|R|)
    r = abs(kin.installation_ratio(cfg, cfg.alpha_la_eq, cfg.nominal_link))
    assert float(strut_force_linear(cfg, np.zeros(4), 0.0)) == pytest.approx(
        kin.static_strut_force(cfg, cfg.alpha_la_eq, cfg.nominal_link), rel=1e-12)
    x = np.array([1e-3, 0.0, 0.0, 0.0])
    df = strut_force_linear(cfg, x, 0.0) - strut_force_linear(cfg, np.zeros(4), 0.0)
    assert float(df) == pytest.approx(-cfg.k_sus * r * 1e-3, rel=1e-9)
    # eq. 3.2: actuator power T_SL dalpha/dt equals F* u when u = Gamma dalpha/dt
    rng = np.random.default_rng(1)
    xs = rng.normal(0.0, [2e-3, 1e-3, 0.05, 0.1], size=(50, 4))
    angles = rng.uniform(0.5, 2.5, 50)
    rates = rng.normal(0.0, 1.0, 50)
    u = gamma(angles) * rates
    power = link_torque_linear(cfg, xs, u, angles, gamma) * rates
    np.testing.assert_allclose(power, equivalent_strut_force(cfg, xs, u) * u, rtol=1e-12)
    # and through the physical route -F dl/dd with F = F*/|R| (R at the link's angle;
    # both routes differentiate numerically or tabulate: 1e-6)
    np.testing.assert_allclose(
        link_torque(cfg, cfg.alpha_la_eq, angles,
                    strut_force_linear(cfg, xs, u, link_angle=angles)),
        link_torque_linear(cfg, xs, u, angles,
                           lambda d: np.array([kin.gamma(cfg, cfg.alpha_la_eq, v)
                                               for v in d])), rtol=1e-6)


def test_link_stats_values_and_verdicts():
    # A sine of amplitude A has rms A/sqrt(2) (sampled over whole periods: exact).
    t = np.arange(1000) / 1000.0
    angle = math.pi / 2 + 0.2 * np.sin(2 * math.pi * 5 * t)
    speed = 0.2 * 2 * math.pi * 5 * np.cos(2 * math.pi * 5 * t)
    torque = 0.031 + 0.1 * np.sin(2 * math.pi * 5 * t)
    lim = ActuatorLimits("test", max_speed=6.3, max_torque=0.92)
    s = link_stats(angle, speed, torque, lim, link_range=(math.radians(20), math.radians(160)))
    assert s["speed_rms_rad_per_s"] == pytest.approx(2 * math.pi / math.sqrt(2), rel=1e-9)
    assert s["speed_peak_rad_per_s"] == pytest.approx(2 * math.pi, rel=1e-9)
    assert s["torque_rms_N_m"] == pytest.approx(math.sqrt(0.031**2 + 0.1**2 / 2), rel=1e-9)
    assert s["torque_mean_N_m"] == pytest.approx(0.031, rel=1e-9)
    assert s["power_rms_W"] == pytest.approx(
        float(np.sqrt(np.mean((torque * speed) ** 2))), rel=1e-12)
    assert s["within_limits"] and s["limits_broken"] == []
    assert link_stats(angle, speed, torque, ActuatorLimits("slow", 6.0, 0.92))[
        "limits_broken"] == ["speed"]
    assert link_stats(angle, speed, torque, ActuatorLimits("weak", 7.0, 0.1))[
        "limits_broken"] == ["torque"]
    assert link_stats(angle, speed, torque, lim, link_range=(0.0, 1.7))[
        "limits_broken"] == ["range"]
    bad = speed.copy()
    bad[3] = math.nan
    assert not link_stats(angle, bad, torque, lim)["within_limits"]
    # a servo running exactly at its limit is inside it
    servo = ServoMG996R()
    flat = np.full(10, servo.limits.max_speed)
    assert link_stats(np.full(10, 1.0), flat, np.zeros(10), servo.limits)["within_limits"]
