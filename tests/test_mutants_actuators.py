"""Actuators: checks the mutation run found missing (notes/mutation-testing.md).

The DC motor's stepping (exact matrix exponentials, sub-steps when the 12 V supply
saturates) is compared with an independent adaptive ODE integration
(scipy.integrate.solve_ivp, Radau) of the motor equations eq. 3.55-3.58 with the
speed loop V = n_bar w_ref - K x clipped to +-v_max and the reference law of the
module notes; the design formulas with the closed-loop poles; the limits with the
closed forms k_t V/(r b + k_e k_t) and k_t V/r (thesis set: 90.05 rad/s,
2.023 N m; datasheet set: SPEC section 4, about 620 rad/s).
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from savgs_rig.hardware.actuator_common import KGF_CM
from savgs_rig.hardware.dc_motor import (
    DATASHEET_DC_MOTOR,
    DATASHEET_SPEED_LOOP,
    THESIS_DC_MOTOR,
    THESIS_SPEED_LOOP,
    DcMotorServo,
    design_speed_loop,
    speed_loop,
    speed_loop_metrics,
)
from savgs_rig.hardware.servo import (
    MG996R_4V8,
    MG996R_6V,
    ServoMG996R,
)


def _ode_step(p, gain, n, j_load, state, angle_cmd, speed_cmd, load, dt, omega_p):
    """One control step of the motor by adaptive ODE integration (reference)."""
    e = math.exp(-omega_p * dt)
    i0, w0, th0 = state
    w_ref = n * ((1 - e) * (angle_cmd - th0) / dt + e * speed_cmd)
    j = p.J + j_load / n**2
    k1, k2 = gain.K

    def volt(x):
        v = gain.n_bar * w_ref - k1 * x[0] - k2 * x[1]
        return v if p.v_max is None else min(max(v, -p.v_max), p.v_max)

    def f(_, x):
        v = volt(x)
        return [(v - p.k_e * x[1] - p.r * x[0]) / p.L,
                (p.k_t * x[0] - p.b * x[1] - load / n) / j,
                x[1] / n]

    sol = solve_ivp(f, (0.0, dt), [i0, w0, th0], method="Radau", rtol=1e-10,
                    atol=[1e-10, 1e-9, 1e-12], max_step=dt / 20)
    return sol.y[:, -1]


CASES = {
    # thesis set, gear 3, load inertia 4x the rotor at the motor, with load torque,
    # position loop on: unsaturated (the single closed-loop jump)
    "thesis_geared": dict(p=THESIS_DC_MOTOR, gain=THESIS_SPEED_LOOP, n=3.0,
                          j_load=4 * 1.7e-6 * 9.0, omega_p=100.0, load=0.05,
                          cmds=[(math.pi / 2 + 0.02, 0.5), (math.pi / 2 + 0.03, 0.2),
                                (math.pi / 2, -0.3), (math.pi / 2 - 0.01, 0.0)]),
    # datasheet set, reference jumps that saturate the 12 V supply (sub-steps)
    "datasheet_saturating": dict(p=DATASHEET_DC_MOTOR, gain=None, n=1.0, j_load=0.0,
                                 omega_p=100.0, load=0.01,
                                 cmds=[(math.pi / 2 + 0.5, 0.0), (math.pi / 2 + 0.5, 0.0),
                                       (math.pi / 2 - 0.5, 0.0), (math.pi / 2, 3.0)]),
    # datasheet set, geared, commands close to the supply limit
    "datasheet_geared_near_limit": dict(p=DATASHEET_DC_MOTOR, gain=None, n=2.0,
                                        j_load=1e-6, omega_p=50.0, load=-0.02,
                                        cmds=[(math.pi / 2 + 0.1, 2.0),
                                              (math.pi / 2 + 0.35, 1.0),
                                              (math.pi / 2 + 0.3, -1.0)]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_dc_motor_steps_match_adaptive_ode(case):
    c = CASES[case]
    p = c["p"]
    gain = c["gain"] or design_speed_loop(p, 2.8172e4, 0.70618)
    motor = DcMotorServo(p, gear_ratio=c["n"], gain=gain, position_bandwidth=c["omega_p"],
                         load_inertia=c["j_load"])
    dt = 1e-3
    x = np.array([0.0, 0.0, math.pi / 2])
    saw_saturation = False
    prev_angle = math.pi / 2
    for angle_cmd, speed_cmd in c["cmds"]:
        x = _ode_step(p, gain, c["n"], c["j_load"], x, angle_cmd, speed_cmd, c["load"],
                      dt, c["omega_p"])
        angle, speed = motor.step(angle_cmd, speed_cmd, c["load"], dt)
        saw_saturation |= motor.saturated
        # Measured: 1e-13 on a linear step (one exact jump); on a saturating step the
        # sub-steps switch regime only at their starts: angle 3e-6 rad, speed 1e-4
        # relative, current 8e-5 A (sub-steps 6 times coarser give 7e-4, 6e-3, 3e-4).
        if motor.saturated:
            tol_a, tol_w, tol_i = 1e-5, 3e-4, 2e-4
        else:
            tol_a, tol_w, tol_i = 1e-10, 1e-9, 1e-9
        assert angle == pytest.approx(x[2], abs=tol_a)
        assert speed == pytest.approx(x[1] / c["n"], rel=tol_w, abs=1e-9)
        assert motor.motor_speed == pytest.approx(x[1], rel=tol_w, abs=1e-9)
        assert motor.current == pytest.approx(x[0], abs=tol_i)
        assert motor.motor_torque == pytest.approx(p.k_t * x[0], abs=p.k_t * tol_i)
        # V = n_bar w_ref - K x at the step's end, clipped to the supply
        e = math.exp(-c["omega_p"] * dt)
        w_ref = c["n"] * ((1 - e) * (angle_cmd - prev_angle) / dt + e * speed_cmd)
        v_end = gain.n_bar * w_ref - gain.K[0] * x[0] - gain.K[1] * x[1]
        v_end = min(max(v_end, -p.v_max), p.v_max)
        assert motor.voltage == pytest.approx(v_end, abs=max(1e-6, 1e2 * tol_i))
        assert abs(motor.voltage) <= p.v_max
        prev_angle = angle
    assert saw_saturation == (p is DATASHEET_DC_MOTOR)


def test_dc_motor_supply_limit_decided_right_at_the_threshold():
    # Datasheet set, pure speed following: speed steps whose initial voltage
    # V0 = n_bar w_ref - K x0 lands just above or well below the 12 V supply. The
    # step saturates exactly when |V0| > 12 V (V is largest at the step's start
    # here), and the result matches the ODE with the clipped supply (1e-9).
    p = DATASHEET_DC_MOTOR
    g = design_speed_loop(p, 2.8172e4, 0.70618)
    m = DcMotorServo(p, gain=g, position_bandwidth=0.0)
    x = np.array([0.0, 0.0, math.pi / 2])
    near = 0
    for s in (1.0, 2.93, 2.93, 0.97, 0.97, 2.88, 2.88, 0.9):
        v0 = g.n_bar * s - g.K[0] * x[0] - g.K[1] * x[1]
        near += 0.0 < abs(v0) - p.v_max < 0.5
        x = _ode_step(p, g, 1.0, 0.0, x, 0.0, s, 0.0, 1e-3, 0.0)
        _, w = m.step(0.0, s, 0.0, 1e-3)
        assert m.saturated == (abs(v0) > p.v_max)
        assert w == pytest.approx(x[1], abs=1e-9)
        assert m.current == pytest.approx(x[0], abs=1e-9)
    assert near == 4


@pytest.mark.parametrize("n,omega_p,i0,w0,speed_cmd,load", [
    (1.0, 100.0, 0.2897, -0.5104, 2.3661, 0.0606),
    (2.0, 0.0, -0.1224, -1.8525, 0.9199, 0.0113),
    (2.0, 0.0, -0.3651, 7.3207, 2.4700, -0.0815),
    (1.0, 100.0, 0.1208, -8.0023, -6.0578, 0.0421),
])
def test_dc_motor_steps_from_a_moving_state_that_starts_beyond_the_supply(
        n, omega_p, i0, w0, speed_cmd, load):
    # Datasheet set mid-run (current and speed not at equilibrium, geared, loaded):
    # V0 = n_bar w_ref - K x0 is beyond +-12 V at the step's start (13 V and more), so
    # the step must saturate; the result matches the clipped ODE (measured 4e-7 rad,
    # 4e-11 rad/s).
    p, g = DATASHEET_DC_MOTOR, DATASHEET_SPEED_LOOP
    m = DcMotorServo(p, gear_ratio=n, position_bandwidth=omega_p)
    m.current, m.motor_speed = i0, w0
    w_ref = n * math.exp(-omega_p * 1e-3) * speed_cmd      # angle_cmd = angle
    v0 = g.n_bar * w_ref - g.K[0] * i0 - g.K[1] * w0
    assert abs(v0) > p.v_max + 1.0
    x = _ode_step(p, g, n, 0.0, np.array([i0, w0, math.pi / 2]), math.pi / 2, speed_cmd,
                  load, 1e-3, omega_p)
    a, w = m.step(math.pi / 2, speed_cmd, load, 1e-3)
    assert m.saturated is True
    assert a == pytest.approx(x[2], abs=2e-6)
    assert w == pytest.approx(x[1] / n, abs=1e-9)


def test_dc_motor_without_a_supply_limit_matches_the_unclipped_ode():
    p = replace(THESIS_DC_MOTOR, v_max=None)
    m = DcMotorServo(p, position_bandwidth=100.0)
    x = np.array([0.0, 0.0, math.pi / 2])
    for ac, sc in ((math.pi / 2 + 0.5, 0.0), (math.pi / 2 + 0.5, 2.0)):
        x = _ode_step(p, THESIS_SPEED_LOOP, 1.0, 0.0, x, ac, sc, 0.02, 1e-3, 100.0)
        a, w = m.step(ac, sc, 0.02, 1e-3)
        assert a == pytest.approx(x[2], abs=1e-10)
        assert w == pytest.approx(x[1], rel=1e-9)
        assert m.saturated is False


def test_dc_motor_default_position_bandwidth_is_100_rad_per_s():
    # module notes: "the default omega_p = 100 rad/s"
    assert DcMotorServo(THESIS_DC_MOTOR).position_bandwidth == 100.0


def test_dc_motor_voltage_is_the_control_law_at_the_step_end():
    # V = n_bar w_ref - K x, clipped to the supply: at rest with no command it is 0,
    # and after a saturating jump it sits at +12 V (the reference is still far).
    m = DcMotorServo(DATASHEET_DC_MOTOR)
    m.step(math.pi / 2, 0.0, 0.0, 1e-3)
    assert m.voltage == pytest.approx(0.0, abs=1e-12)
    m.step(math.pi / 2 + 2.0, 0.0, 0.0, 1e-4)
    assert m.voltage == 12.0 and m.saturated is True


def test_design_speed_loop_places_the_poles_with_unit_dc_gain():
    # det(sI - A + B K) = s^2 + 2 zeta w_n s + w_n^2 for the designed K; T(0) = 1.
    for p, w_n, zeta in ((DATASHEET_DC_MOTOR, 2.8172e4, 0.70618),
                         (THESIS_DC_MOTOR, 1.5e4, 0.9),
                         (replace(THESIS_DC_MOTOR, b=1e-4), 3.0e4, 0.5)):
        g = design_speed_loop(p, w_n, zeta)
        a_cl, _, _ = speed_loop(p, g.K, g.n_bar)
        poles = np.linalg.eigvals(a_cl)
        assert np.allclose(np.abs(poles), w_n, rtol=1e-9)
        assert np.allclose(-poles.real / np.abs(poles), zeta, rtol=1e-9)
        met = speed_loop_metrics(p, g.K, g.n_bar)
        assert met["dc_gain"] == pytest.approx(1.0, abs=1e-12)
        assert met["omega_n"] == pytest.approx(w_n, rel=1e-12)
        assert met["num"] == pytest.approx(w_n**2, rel=1e-12)
        assert met["den"] == pytest.approx([1.0, 2 * zeta * w_n, w_n**2], rel=1e-12)
        assert f"{p.name} set" in g.source and "omega_n" in g.source


def test_speed_loop_metrics_overdamped_and_unstable():
    # A well-damped design has no overshoot and no finite peak time; a loop whose
    # poles are in the right half plane (zeta < 0) or at the origin is refused.
    g = design_speed_loop(THESIS_DC_MOTOR, 1.0e4, 1.0)
    met = speed_loop_metrics(THESIS_DC_MOTOR, g.K, g.n_bar)
    assert met["zeta"] == pytest.approx(1.0, rel=1e-9)
    g = design_speed_loop(THESIS_DC_MOTOR, 1.0e4, 1.5)
    met = speed_loop_metrics(THESIS_DC_MOTOR, g.K, g.n_bar)
    assert met["overshoot_pct"] == 0.0 and met["peak_time"] == math.inf
    for w_n, zeta in ((1.0e4, -0.1), (0.5, 0.2)):
        g = design_speed_loop(THESIS_DC_MOTOR, w_n, zeta)
        if zeta > 0:
            # w_n^2 = 0.25 < 1 and a1 = 0.2 < 1: stable, small coefficients
            met = speed_loop_metrics(THESIS_DC_MOTOR, g.K, g.n_bar)
            assert met["omega_n"] == pytest.approx(0.5, rel=1e-6)
        else:
            with pytest.raises(ValueError, match="not stable: s\\^2"):
                speed_loop_metrics(THESIS_DC_MOTOR, g.K, g.n_bar)
    # a0 > 0 but a1 < 0 (unstable focus): refused too
    g = design_speed_loop(THESIS_DC_MOTOR, 1.0e4, -0.5)
    with pytest.raises(ValueError, match="not stable"):
        speed_loop_metrics(THESIS_DC_MOTOR, g.K, g.n_bar)
    # a1 > 0 but a0 < 0 (a real pole in the right half plane)
    k = list(THESIS_SPEED_LOOP.K)
    k[1] = -10.0
    with pytest.raises(ValueError, match="not stable"):
        speed_loop_metrics(THESIS_DC_MOTOR, k)


def test_speed_loop_accepts_any_gain_sequence():
    # K given as a list of ints, a tuple or a (1, 2) array: the same loop.
    a1, _, _ = speed_loop(THESIS_DC_MOTOR, [3, 1])
    a2, _, _ = speed_loop(THESIS_DC_MOTOR, np.array([[3.0, 1.0]]))
    assert np.array_equal(a1, a2)
    assert a1[0, 0] == pytest.approx(-(0.72 + 3.0) / 9e-5, rel=1e-12)


def test_dc_motor_limits_are_the_closed_forms_at_the_link():
    # no-load speed k_t V/(r b + k_e k_t), stall torque k_t V/r, at the link: / N, * N
    p = THESIS_DC_MOTOR
    w0 = 0.1214 * 12 / (0.72 * 2e-3 + 0.1214**2)
    t0 = 0.1214 * 12 / 0.72
    assert w0 == pytest.approx(90.05, abs=0.01) and t0 == pytest.approx(2.0233, abs=1e-4)
    m = DcMotorServo(p, gear_ratio=3.0)
    assert m.limits.max_speed == pytest.approx(w0 / 3, rel=1e-12)
    assert m.limits.max_torque == pytest.approx(t0 * 3, rel=1e-12)
    assert m.limits.name == m.name == "dc-motor-thesis"
    # at another voltage the closed forms scale with V
    assert p.no_load_speed(6.0) == pytest.approx(w0 / 2, rel=1e-12)
    assert p.stall_torque(6.0) == pytest.approx(t0 / 2, rel=1e-12)
    # no supply limit: no speed or torque limit either
    free = DcMotorServo(replace(p, v_max=None))
    assert free.limits.max_speed == math.inf and free.limits.max_torque == math.inf
    d = DcMotorServo(DATASHEET_DC_MOTOR)
    assert d.limits.max_speed == pytest.approx(618.0, abs=0.5)


def test_dc_motor_parameter_errors_name_the_parameter():
    with pytest.raises(ValueError, match="gear_ratio"):
        DcMotorServo(THESIS_DC_MOTOR, gear_ratio=0.0)
    with pytest.raises(ValueError, match="position_bandwidth"):
        DcMotorServo(THESIS_DC_MOTOR, position_bandwidth=-1.0)
    # a gain whose loop has a pole at +0.25 +- 0.97j rad/s is refused
    bad = design_speed_loop(THESIS_DC_MOTOR, 1.0, -0.25)
    with pytest.raises(ValueError, match="not stable: poles"):
        DcMotorServo(THESIS_DC_MOTOR, gain=bad)


def test_given_gain_is_used():
    # a slower pole-placed loop (1e3 rad/s, zeta 1) lags a 1 rad/s speed step:
    # after 1 ms (one time constant ~ 1/w_n of a critically damped pair ~ 2 ms
    # to settle) the speed is 1 - (1 + w_n t) exp(-w_n t) = 0.99950 (closed form).
    g = design_speed_loop(THESIS_DC_MOTOR, 1.0e3, 1.0)
    m = DcMotorServo(THESIS_DC_MOTOR, gain=g, position_bandwidth=0.0)
    _, s = m.step(math.pi / 2, 1.0, 0.0, 1e-3)
    assert s == pytest.approx(1 - (1 + 1.0) * math.exp(-1.0), rel=1e-6)


def test_dc_motor_reset_clears_the_electrical_state():
    m = DcMotorServo(DATASHEET_DC_MOTOR, angle_range=(1.0, 2.0))
    for _ in range(20):
        m.step(3.0, 5.0, 0.1, 1e-3)
    assert m.saturated is True and m.at_stop is True and m.voltage != 0.0
    m.reset(1.25)
    assert (m.angle, m.current, m.motor_speed, m.voltage, m.motor_torque) == (
        1.25, 0.0, 0.0, 0.0, 0.0)
    assert m.saturated is False and m.at_stop is False
    m.reset()
    assert m.angle == math.pi / 2


def test_dc_motor_lower_end_stop():
    lo, hi = 1.0, 2.0
    m = DcMotorServo(DATASHEET_DC_MOTOR, angle_range=(lo, hi), start=1.2)
    for _ in range(100):
        a, s = m.step(0.0, -5.0, 0.0, 1e-3)
        assert a >= lo
    assert a == lo and s >= 0.0 and m.at_stop is True
    m.reset()
    a, s = m.step(1.2, 0.0, 0.0, 1e-3)
    assert m.at_stop is False


# ------------------------------------------------------------------ servo

def test_mg996r_datasheet_pairs():
    # TowerPro MG996R: 0.17 s/60 deg and 9.4 kgf cm at 4.8 V (6.16 rad/s, 0.922 N m);
    # 0.14 s/60 deg and 11 kgf cm at 6 V (7.48 rad/s, 1.079 N m); 1 kgf cm is
    # 0.0980665 N m.
    assert KGF_CM == pytest.approx(0.0980665, rel=1e-12)
    assert MG996R_4V8["no_load_speed"] == pytest.approx(6.16, abs=0.005)
    assert MG996R_4V8["stall_torque"] == pytest.approx(0.922, abs=5e-4)
    assert MG996R_6V["no_load_speed"] == pytest.approx(7.48, abs=0.005)
    assert MG996R_6V["stall_torque"] == pytest.approx(1.079, abs=5e-4)
    s = ServoMG996R()
    assert s.name == s.limits.name == "mg996r-4.8V"
    assert (s.limits.max_speed, s.limits.max_torque) == (
        MG996R_4V8["no_load_speed"], MG996R_4V8["stall_torque"])


@pytest.mark.parametrize("kwargs", [{"no_load_speed": 0.0}, {"stall_torque": 0.0},
                                    {"stall_torque": -1.0}, {"position_bandwidth": -1.0}])
def test_servo_parameter_errors(kwargs):
    with pytest.raises(ValueError, match="servo needs"):
        ServoMG996R(**kwargs)


def test_servo_slow_weak_and_open_loop_settings_are_accepted():
    # a slow servo (0.5 rad/s), a weak one (0.5 N m), pure speed following
    # (omega_p = 0) and a slow position loop (0.5 rad/s) are all legal
    s = ServoMG996R(no_load_speed=0.5, stall_torque=0.5, position_bandwidth=0.0)
    a, w = s.step(math.pi / 2 + 0.2, 0.3, 0.0, 0.1)
    assert (a, w) == pytest.approx((math.pi / 2 + 0.03, 0.3))   # speed followed only
    s = ServoMG996R(position_bandwidth=0.5)
    assert s.position_bandwidth == 0.5


def test_servo_step_matches_the_continuous_first_order_loop():
    # theta' = speed_cmd + omega_p (r(t) - theta) with the ramp r(t) ending at
    # angle_cmd with slope speed_cmd (module notes), integrated by solve_ivp: the
    # end angle and the end speed theta'(dt), within the speed line.
    s = ServoMG996R(position_bandwidth=40.0)
    th = s.angle
    for ac, sc, dt in ((th + 0.03, 1.0, 0.01), (th + 0.02, -0.5, 0.02), (th - 0.01, 0.2, 0.005)):
        start = s.angle

        def f(t, y, ac=ac, sc=sc, dt=dt):
            return [sc + 40.0 * (ac - sc * (dt - t) - y[0])]
        sol = solve_ivp(f, (0.0, dt), [start], rtol=1e-12, atol=1e-14)
        a, w = s.step(ac, sc, 0.0, dt)
        assert a == pytest.approx(sol.y[0, -1], abs=1e-11)
        assert w == pytest.approx(f(dt, [sol.y[0, -1]])[0], abs=1e-8)
        assert s.speed_limited is False


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_servo_end_speed_is_clipped_to_the_line(sign):
    # Lagging a fast ramp: the mean speed over the step fits under w0 = 6 rad/s but
    # the loop's end speed speed_cmd + omega_p e err would exceed it: the end speed
    # is the line's 6 rad/s and the angle advances by the (unclipped) mean.
    s = ServoMG996R(no_load_speed=6.0, stall_torque=1.0, position_bandwidth=40.0, start=1.5)
    dt, sc, err = 0.01, 6.6 * sign, -0.02 * sign
    ac = 1.5 + sc * dt + err
    e = math.exp(-40.0 * dt)
    mean = sc + (1 - e) * err / dt
    assert abs(mean) < 6.0 < abs(sc + 40.0 * e * err)
    a, w = s.step(ac, sc, 0.0, dt)
    assert w == 6.0 * sign
    assert a == pytest.approx(1.5 + mean * dt, abs=1e-14)
    assert s.speed_limited is False


def test_servo_reset_clears_speed_and_flags():
    s = ServoMG996R(angle_range=(1.0, 2.0))
    for _ in range(100):
        s.step(3.0, 0.0, 0.0, 1e-2)
    assert s.speed_limited is True and s.at_stop is True
    s.reset(1.5)
    assert (s.angle, s.speed, s.speed_limited, s.at_stop) == (1.5, 0.0, False, False)


def test_servo_torque_speed_line_in_both_directions():
    # w_max+ = w0 min(1, 1 - T/tau_s), w_max- = -w0 min(1, 1 + T/tau_s); beyond twice
    # stall the link is back-driven along the line (servo notes).
    s = ServoMG996R(no_load_speed=6.0, stall_torque=1.0)
    assert s.speed_bounds(0.0) == (-6.0, 6.0)
    assert s.speed_bounds(0.5) == pytest.approx((-6.0, 3.0))
    assert s.speed_bounds(-0.5) == pytest.approx((-3.0, 6.0))
    assert s.speed_bounds(1.0) == pytest.approx((-6.0, 0.0))
    assert s.speed_bounds(2.5) == pytest.approx((-9.0, -9.0))
    assert s.speed_bounds(-2.5) == pytest.approx((9.0, 9.0))


def test_servo_lower_end_stop_and_resting_on_a_stop():
    lo, hi = 1.0, 2.0
    s = ServoMG996R(angle_range=(lo, hi), start=1.05)
    for _ in range(50):
        a, w = s.step(0.0, -5.0, 0.0, 1e-2)
    assert a == lo and w == 0.0 and s.at_stop is True
    # resting exactly on the upper stop is at the stop
    s = ServoMG996R(angle_range=(lo, hi), start=hi)
    a, w = s.step(hi, 0.0, 0.0, 1e-2)
    assert a == hi and w == 0.0 and s.at_stop is True
    s = ServoMG996R(angle_range=(lo, hi), start=lo)
    a, w = s.step(lo, 0.0, 0.0, 1e-2)
    assert a == lo and s.at_stop is True
    s.reset(1.5)
    a, w = s.step(1.5, 0.0, 0.0, 1e-2)
    assert a == 1.5 and s.at_stop is False and s.speed_limited is False


def test_a_zero_volt_supply_reports_zero_limits_not_infinite_ones():
    # v_max = 0 clips every voltage to 0 V: the motor can neither turn nor hold, and
    # its reported limits must say so (no_load_speed = stall torque = 0), not inf.

    from savgs_rig.hardware.dc_motor import DATASHEET_DC_MOTOR, DcMotorServo

    motor = DcMotorServo(replace(DATASHEET_DC_MOTOR, v_max=0.0))
    assert motor.limits.max_speed == 0.0 and motor.limits.max_torque == 0.0
    assert math.isinf(DcMotorServo(replace(DATASHEET_DC_MOTOR, v_max=None)).limits.max_speed)


@pytest.mark.parametrize("which", ["thesis", "datasheet"])
def test_the_supply_fast_path_is_a_true_bound_on_the_voltage(which):
    """DcMotorServo._within_supply (the step's fast path: no sub-stepping when the
    terminal voltage cannot reach the supply) against the voltage of the closed loop
    computed independently: x(t) = x_e + expm(A_cl t) (x_0 - x_e), V = n_bar w_ref -
    K x on a fine grid over ten slowest time constants (scipy.linalg.expm). Where it
    says "within", the whole trajectory is within v_max; at the equilibrium it says
    "within" exactly when the steady voltage V(inf) is, on both sides of the limit."""
    import scipy.linalg as sla

    from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo

    m = DcMotorServo(DC_MOTORS[which], position_bandwidth=0.0)
    a_cl, bw, bt = np.asarray(m._a_cl), np.asarray(m._bw), np.asarray(m._bt)
    k, nb, vmax = np.asarray(m.gain.K), m.gain.n_bar, m.params.v_max
    slow = np.min(np.abs(np.linalg.eigvals(a_cl)))
    ts = np.linspace(0.0, 10.0 / slow, 400)
    steps = [sla.expm(a_cl * t) for t in ts]

    def volts(i, w, w_ref, t_m):
        xe = -np.linalg.solve(a_cl, bw * w_ref + bt * t_m)
        x0 = np.array([i, w])
        return np.array([nb * w_ref - k @ (xe + e @ (x0 - xe)) for e in steps]), xe

    rng = np.random.default_rng(3)
    said_within = 0
    for _ in range(60):
        w_ref = rng.uniform(-1.0, 1.0) * 3.0 * vmax / nb
        i, w, t_m = rng.normal(0.0, 1.0), rng.normal(0.0, 30.0), rng.normal(0.0, 0.01)
        v, _ = volts(i, w, w_ref, t_m)
        if m._within_supply(i, w, w_ref, t_m):
            said_within += 1
            assert np.max(np.abs(v)) <= vmax * (1 + 1e-9)
    assert said_within > 0                      # the fast path is taken at all
    # At equilibrium: within iff the steady voltage is (found by bisection-free scan).
    for scale in (0.9, 1.1):
        w_ref_lim = 1.0
        v_inf = volts(0.0, 0.0, w_ref_lim, 0.0)[0][-1]     # linear in w_ref
        w_ref = scale * vmax / abs(v_inf) * w_ref_lim
        _, xe = volts(0.0, 0.0, w_ref, 0.0)
        assert m._within_supply(xe[0], xe[1], w_ref, 0.0) == (scale < 1.0)
