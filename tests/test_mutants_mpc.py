"""The QP prediction model, the horizon QP, the MPC and its link against numbers from
outside them (the tests that kill the mutants ``notes/mutation-testing.md`` lists for
``control/qp_model``, ``horizon_qp``, ``mpc``, ``mpc_link`` and ``link_drive``'s MPC path).

Independent sources used here: the linear simulator's exact ZOH
(``sim.linear.discretise_extended``), the link load T = F* Gamma(alpha) of
``hardware.link_load.LinearModelTorque`` with the tabulated Gamma (differentiated by a
central difference, so its second-order terms cancel), the first-order servo loop's
closed form e^(-K dt), the hobby servo's own simulation (``hardware.hobby_servo``), the
DC motor's steady speed law g cmd - d T, the SPEC section 10 datasheet figures.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fake_clock import Clock

from savgs_rig.control.qp_model import (
    STATE_SCALE,
    dc_motor_link,
    gamma_slope,
    hobby_servo_link,
    ideal_link,
    prediction_model,
    servo_step_map,
)
from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R
from savgs_rig.hardware.link_load import LinearModelTorque
from savgs_rig.hardware.servo import MG996R_4V8, MG996R_6V
from savgs_rig.model import plant
from savgs_rig.sim.linear import discretise_extended
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2

DT = 0.004
RNG = np.random.default_rng(7)
XI = RNG.normal(size=6) * np.concatenate([STATE_SCALE, [1.0]])   # a state off equilibrium
MU = 0.37


def _models(cfg=C1, form="simple"):
    motor = DcMotorServo(DC_MOTORS["thesis"], position_bandwidth=0.0, start=cfg.nominal_link)
    acts = {"ideal": ideal_link(), "servo": hobby_servo_link(reflected_inertia=None),
            "servo_torque": hobby_servo_link(), "dc_speed": dc_motor_link(motor)}
    return {k: prediction_model(cfg, DT, a, k_eq_form=form) for k, a in acts.items()}


def _speed(m, xi, mu):
    return float(m.Cv @ xi[:m.n] + m.Dv * mu)


# ---- the prediction model ---------------------------------------------------------

@pytest.mark.parametrize("cfg", [C1, C2], ids=["C1", "C2"])
@pytest.mark.parametrize("form", ["simple", "full"])
def test_every_kinds_plant_rows_and_outputs_are_the_zoh_with_u_gamma0_v(cfg, form):
    # Independent: sim.linear's exact ZOH of the plant with u = Gamma0 v held over the
    # step (v the model's own mean link speed, checked against each actuator below),
    # and the plant's outputs y = C x + D u (plant.build_linear_model of the same
    # k_eq form). Tolerance 1e-11 relative (one matrix exponential, rounding).
    lm = plant.build_linear_model(cfg, k_eq_form=form)
    Ad, Bu, Bw = discretise_extended(lm, DT)
    for kind, m in _models(cfg, form).items():
        xi, w = XI[:m.n], 0.013
        v = _speed(m, xi, MU)
        x_next = Ad[:4, :4] @ xi[:4] + Bu[:4] * lm.gamma * v + Bw[:4] * w
        assert np.allclose(m.step(xi, MU, w)[:4], x_next, rtol=1e-11, atol=0.0), kind
        y = lm.C @ xi[:4] + lm.D * lm.gamma * v
        assert np.allclose(m.Cy @ xi + m.Dy * MU, y, rtol=1e-11, atol=1e-14), kind
        assert m.dt == DT and m.gamma0 == pytest.approx(
            float(kin.gamma(cfg, cfg.alpha_la_eq, cfg.nominal_link)), rel=1e-12), kind
        assert m.T0 == pytest.approx(cfg.m_s * 9.81 * m.gamma0, rel=1e-12), kind
        assert m.E[4:].tolist() == [0.0] * (m.n - 4), kind   # the road moves no link


def _true_torque(cfg, lm, xi, v):
    """LinearModelTorque at x = xi[:4], the link at nominal + xi[4], u = Gamma(alpha) v."""
    load = LinearModelTorque(cfg, lm.k_eq, lm.c_eq, kin.gamma_table(cfg))
    angle = cfg.nominal_link + xi[4]
    return load.torque(xi[:4], angle, v, kin.gamma_table(cfg).at(angle) * v)


@pytest.mark.parametrize("cfg", [C1, C2], ids=["C1", "C2"])
def test_every_kinds_torque_rows_are_the_link_loads_first_order_term(cfg):
    # Independent: T = F* Gamma(alpha) (hardware.link_load.LinearModelTorque, tabulated
    # Gamma) at the state s xi, s mu, with the model's link speed; its central
    # difference in s is the first-order term Ct xi + Dt mu (the even terms, Gamma'' and
    # the dF* dGamma product, cancel). s = 1e-2 on xi of typical size: measured at most
    # 2e-7 relative (third-order terms and the Gamma table's spline against the exact
    # Gamma's slope); tolerance 1e-6 relative. The even part is T0 to 1e-3 (measured
    # 1.5e-6).
    lm = plant.build_linear_model(cfg)
    s = 1e-2
    for kind, m in _models(cfg).items():
        xi = XI[:m.n]
        hi = _true_torque(cfg, lm, s * xi, s * _speed(m, xi, MU))
        lo = _true_torque(cfg, lm, -s * xi, -s * _speed(m, xi, MU))
        first = (hi - lo) / (2 * s)
        assert m.Ct @ xi + m.Dt * MU == pytest.approx(first, rel=1e-6), kind
        assert (hi + lo) / 2 == pytest.approx(m.T0, rel=1e-3), kind


def test_ideal_link_speed_is_the_decision_and_the_angle_integrates_it():
    # Closed form of the ideal link: v = mu whatever the state; delta' = delta + dt mu.
    m = _models()["ideal"]
    assert m.Cv.tolist() == [0.0] * 5 and m.Dv == 1.0
    assert m.step(XI[:5], MU, 0.0)[4] == pytest.approx(XI[4] + DT * MU, rel=1e-14)
    assert m.hold == 1 and m.mu_offset == 0.0


def test_first_order_servo_is_the_closed_form_loop():
    # Closed form of delta' = K (mu - delta), mu held over the step: delta_k+1 =
    # e^(-K dt) delta + (1 - e^(-K dt)) mu, and the mean speed over the step
    # (delta_k+1 - delta_k) / dt. K = 200 1/s, dt 4 ms: e^-0.8 = 0.449329. 1e-13.
    m = _models()["servo"]
    assert m.n == 5 and m.actuator.kind == "servo"
    e = math.exp(-200.0 * DT)
    d1 = e * XI[4] + (1.0 - e) * MU
    assert m.step(XI[:5], MU, 0.0)[4] == pytest.approx(d1, rel=1e-13)
    assert _speed(m, XI, MU) == pytest.approx((d1 - XI[4]) / DT, rel=1e-13)
    assert m.Cv[:4].tolist() == [0.0] * 4
    # frames: 20 ms = 5 steps of 4 ms; no droop offset in the first-order model
    assert m.hold == 5 and m.mu_offset == 0.0


def test_dc_speed_model_speed_is_the_motor_law_under_the_true_link_torque():
    # Independent: the loop's steady state v = g cmd - d T (hardware.dc_motor's static
    # response, tests/test_bound.py), cmd = mu + mu_offset, T the link load
    # (LinearModelTorque) at that speed: solved exactly, since T is affine in v,
    # T = a + c_eq Gamma^2 v. The model's v is its first-order term (central difference,
    # s = 1e-2; tolerance 1e-6 relative).
    cfg = C1
    lm = plant.build_linear_model(cfg)
    m = _models(cfg)["dc_speed"]
    g, d = m.actuator.speed_gain, m.actuator.load_droop

    def v_true(s):
        xi = s * XI[:5]
        a = _true_torque(cfg, lm, xi, 0.0)
        c = lm.c_eq * kin.gamma_table(cfg).at(cfg.nominal_link + xi[4]) ** 2
        return (g * (s * MU + m.mu_offset) - d * a) / (1.0 + d * c)

    s = 1e-2
    assert _speed(m, XI, MU) == pytest.approx((v_true(s) - v_true(-s)) / (2 * s), rel=1e-6)
    assert v_true(0.0) == pytest.approx(0.0, abs=1e-12)   # the offset holds the link
    assert m.step(XI[:5], MU, 0.0)[4] == pytest.approx(XI[4] + DT * _speed(m, XI, MU),
                                                        rel=1e-13)
    assert m.hold == 1 and m.n == 5


@pytest.mark.parametrize("inertia", [None, 0.0, 9e-4])
def test_hobby_servo_models_follow_the_servo_simulation(inertia):
    # Independent: hardware/hobby_servo.py without deadband, backlash and friction, as
    # tests/test_bound.py, here also without inertia (the servo's inertia-free loop,
    # tc = 0 in the sub-step map): loaded with the QP's torque T0 + Ct xi + Dt mu (its
    # rows are checked against the link load above) and commanded mu + the static droop,
    # the torque-driven model follows the servo's angle to 1e-12 rad (measured 1e-16)
    # and its gear speed to 1e-9 rad/s.
    # The first-order model (None) is the inertia- and load-free limit: against the
    # servo with neither, within 1 % of the commanded move (the servo's 16 sub-steps
    # against the exact e^(-K dt); measured 6e-6 rad of 2e-3, 0.3 %).
    cfg = C1
    act = hobby_servo_link(reflected_inertia=inertia)
    m = prediction_model(cfg, DT, act)
    servo = HobbyServoMG996R(deadband=0.0, backlash=0.0, gear_friction=0.0,
                             reflected_inertia=0.0 if inertia is None else inertia,
                             start=cfg.nominal_link)
    xi = np.zeros(m.n)
    worst = 0.0
    for k in range(40):
        mu = 2e-3 * math.sin(0.35 * (k // m.hold))
        torque = 0.0 if inertia is None else m.T0 + m.Ct @ xi + m.Dt * mu
        angle, _ = servo.step(cfg.nominal_link + mu + m.mu_offset, 0.0, torque, DT)
        xi = m.step(xi, mu, 0.0)
        worst = max(worst, abs(angle - cfg.nominal_link - xi[4]))
        if inertia is not None:   # the gear speed, the torque model's sixth state
            worst = max(worst, 1e-3 * abs(servo.motor_speed - xi[5]))
    if inertia is None:
        assert worst < 0.01 * 2e-3
    else:
        assert worst < 1e-12


def test_inertia_free_servo_step_map_is_the_sub_stepped_loop():
    # Closed form without inertia (tc = 0): the gear speed is the loop's
    # w = K (mu - delta) - dT / slope at once, delta advances by h w per sub-step:
    # A = [[(1 - K h)^n, 0], ...]; over n sub-steps delta_n = (1-Kh)^n delta_0 +
    # (1 - (1-Kh)^n)(mu - dT / (K slope)). 1e-13.
    act = hobby_servo_link(reflected_inertia=0.0)
    n = 16
    A, B = servo_step_map(act, DT, n_sub=n)
    h = DT / n
    r = (1.0 - act.loop_gain * h) ** n
    slope = act.stall_torque / act.max_speed
    assert A[0, 0] == pytest.approx(r, rel=1e-13) and A[0, 1] == 0.0
    assert B[0, 0] == pytest.approx(1.0 - r, rel=1e-13)
    assert B[0, 1] == pytest.approx(-(1.0 - r) / (act.loop_gain * slope), rel=1e-13)


def test_scaled_model_is_the_same_model_in_scaled_variables():
    # Identity: with xi = S xs and mu = s ms, the scaled model's step, outputs, speed
    # and torque are the unscaled ones (states divided by S). On the servo models
    # (scale_mu 0.1 rad) so that the decision's scale shows. 1e-12 relative.
    for kind in ("servo", "servo_torque", "dc_speed"):
        m = _models()[kind]
        sm = m.scaled()
        S, s = m.scale_x, m.scale_mu
        xi, w = XI[:m.n], 0.01
        xs, ms = xi / S, MU / s
        assert np.allclose(sm.step(xs, ms, w), m.step(xi, MU, w) / S, rtol=1e-12, atol=0)
        assert np.allclose(sm.Cy @ xs + sm.Dy * ms, m.Cy @ xi + m.Dy * MU, rtol=1e-12)
        assert sm.Cv @ xs + sm.Dv * ms == pytest.approx(_speed(m, xi, MU), rel=1e-12)
        assert sm.Ct @ xs + sm.Dt * ms == pytest.approx(m.Ct @ xi + m.Dt * MU, rel=1e-12)
        assert sm.scale_x.tolist() == [1.0] * m.n and sm.scale_mu == 1.0
        assert sm.T0 == m.T0 and sm.hold == m.hold and sm.mu_offset == m.mu_offset
    assert _models()["servo"].scale_mu != 1.0


def test_model_scales_are_the_stated_magnitudes():
    # The module's stated typical magnitudes (assumption, qp_model.STATE_SCALE notes):
    # 1 mm, 0.1 mm, 10 mm/s, 10 mm/s, 0.1 rad; decisions 1 rad/s (speed) or 0.1 rad
    # (servo position); the gear speed 1 rad/s.
    ms = _models()
    for kind, m in ms.items():
        assert m.scale_x[:5].tolist() == [1e-3, 1e-4, 1e-2, 1e-2, 0.1], kind
    assert ms["servo_torque"].scale_x[5] == 1.0
    assert {k: m.scale_mu for k, m in ms.items()} == {
        "ideal": 1.0, "servo": 0.1, "servo_torque": 0.1, "dc_speed": 1.0}


def test_gamma_slope_is_the_derivative_of_gamma_at_any_link_angle():
    # Independent: Richardson extrapolation of central differences of kinematics.gamma
    # at steps 1e-3 and 5e-4 rad (error O(h^4), below 1e-9 relative); at nominal and
    # at 40 and 120 deg. Tolerance 1e-6 relative (the default step 1e-4: O(h^2) 1e-8).
    cfg = C1
    a = cfg.alpha_la_eq
    for d in (None, math.radians(40), math.radians(120)):
        x = cfg.nominal_link if d is None else d

        def cd(h, x=x):
            return (float(kin.gamma(cfg, a, x + h)) - float(kin.gamma(cfg, a, x - h))) / (2 * h)

        ref = (4 * cd(5e-4) - cd(1e-3)) / 3
        got = gamma_slope(cfg) if d is None else gamma_slope(cfg, d)
        assert got == pytest.approx(ref, rel=1e-6)


@pytest.mark.parametrize("dt", [0.0, -0.004, math.nan, math.inf])
def test_a_step_that_is_not_a_finite_positive_time_is_refused(dt):
    with pytest.raises(ValueError, match=r"QP step must be a finite time > 0 \[s\]"):
        prediction_model(C1, dt, ideal_link())


@pytest.mark.parametrize("inertia", [None, 9e-4])
def test_servo_frames_must_be_whole_steps(inertia):
    # 20 ms frames: 4 ms and 20 ms steps are whole (hold 5 and 1); 3 ms (6.67 steps),
    # 30 ms (0.67 steps, rounds to 1), 4 ms off by 1e-8 relative (2e-10 s a frame,
    # above the 1e-9 relative tolerance) are not.
    act = hobby_servo_link(reflected_inertia=inertia)
    assert prediction_model(C1, 0.004, act).hold == 5
    assert prediction_model(C1, 0.020, act).hold == 1
    for dt in (0.003, 0.030, 0.004 * (1 + 1e-8)):
        with pytest.raises(ValueError, match="servo frame 0.02 s is not a whole number"):
            prediction_model(C1, dt, act)


def test_an_unknown_actuator_kind_is_refused():
    from savgs_rig.control.qp_model import LinkActuatorModel

    with pytest.raises(ValueError, match="actuator kind must be 'ideal', 'servo'.*found 'x'"):
        prediction_model(C1, DT, LinkActuatorModel(kind="x", max_speed=1.0))


@pytest.mark.parametrize("supply", [MG996R_4V8, MG996R_6V], ids=["4.8V", "6V"])
def test_actuator_models_carry_the_datasheet_figures_and_name_them(supply):
    # SPEC section 10: MG996R 6.16 rad/s, 0.922 N m at 4.8 V; 7.48 rad/s, 1.079 N m at
    # 6 V; the servo model's 200 1/s loop and 20 ms frames. The names are what a run's
    # summary records as the MPC's model: they must state what was applied.
    w0, ts = supply["no_load_speed"], supply["stall_torque"]
    v = supply["voltage"]
    first = hobby_servo_link(supply, reflected_inertia=None)
    torque = hobby_servo_link(supply)
    for a in (first, torque):
        assert (a.max_speed, a.stall_torque, a.loop_gain, a.frame_period) == (
            pytest.approx(w0, rel=1e-12), pytest.approx(ts, rel=1e-12), 200.0, 0.02)
    assert first.kind == "servo" and first.reflected_inertia is None
    assert torque.kind == "servo_torque" and torque.reflected_inertia == 9e-4
    assert first.name == (f"MG996R {v:g} V small-signal: 20 ms frames, P loop 200 1/s, "
                          "torque-speed line; no deadband, backlash or friction")
    assert torque.name == (f"MG996R {v:g} V small-signal: 20 ms frames, torque-driven P "
                           "loop 200 1/s, inertia 0.0009 kg m^2, load droop, torque-speed "
                           "line; no deadband, backlash, friction or duty clip")
    ideal = ideal_link(w0)
    assert ideal.kind == "ideal" and ideal.max_speed == w0 and ideal.stall_torque is None
    assert ideal.name == f"ideal link, |speed| <= {w0:.4g} rad/s"


def test_dc_motor_model_names_its_supply_gain_and_droop():
    motor = DcMotorServo(DC_MOTORS["thesis"], position_bandwidth=0.0, start=1.0)
    a = dc_motor_link(motor)
    g, d = motor.static_response()
    lim = motor.limits
    assert (a.speed_gain, a.load_droop) == (g, d)
    assert a.name == (f"{motor.name} ({motor.params.v_max:g} V): speed loop as its steady "
                      f"state (gain {g:.7g}, droop {d:.4g} rad/s per N m), |v| <= "
                      f"{lim.max_speed:.4g} rad/s, torque-speed line to "
                      f"{lim.max_torque:.4g} N m")
    assert "12 V" in a.name and "droop 28.63" in a.name


# ---- the horizon QP ----------------------------------------------------------------

def _plan_vector(qp, m, rng, soft_slack=True):
    """A plan that satisfies the model: random start, decisions (held per frame), road;
    states from the unscaled model's own step; slacks random >= 0. Returns z (scaled),
    the unscaled states, decisions per step, road, and the slacks."""
    N, h = qp.N, m.hold
    xi = np.empty((N + 1, m.n))
    xi[0] = rng.normal(size=m.n) * m.scale_x
    mu_f = rng.normal(size=qp.F) * m.scale_mu
    mu = mu_f[np.arange(N) // h]
    w = rng.normal(size=N) * 0.02
    for k in range(N):
        xi[k + 1] = m.step(xi[k], mu[k], w[k])
    sl = rng.uniform(0.0, 0.3, size=qp.ns) if soft_slack else np.zeros(qp.ns)
    z = np.concatenate([(xi / m.scale_x).ravel(), mu_f / m.scale_mu, sl])
    return z, xi, mu, w, sl


def _servo_qp(N=12, soft=True):
    from savgs_rig.control.horizon_qp import HorizonQP, SoftBound

    m = prediction_model(C1, DT, hobby_servo_link())
    bounds = (SoftBound("rattle", 1, -2e-3, 1e-3, 3.0),
              SoftBound("tyre", 2, -math.inf, 5e-4, 7.0)) if soft else ()
    term = np.diag(np.arange(1.0, m.n + 1))
    Qx = np.diag(np.linspace(0.5, 1.5, m.n))
    qp = HorizonQP(m, N, (2.0, 3.0, 5.0), (-0.3, 0.2), input_weight=0.25, terminal=term,
                   cost_scale=0.125, state_weight=Qx, soft=bounds)
    return m, qp, bounds, term, Qx


def test_horizon_qp_rows_are_the_models_equalities_and_the_stated_bounds():
    # Independent: a plan built by stepping the model itself (qp_model's step, checked
    # above) satisfies the equality rows exactly (1e-12 of the scale); each inequality
    # row's margins to its bounds are the module notes' constraints written out from
    # the model's v and T = T0 + Ct xi + Dt mu: w0 -+ v; the motor's torque-speed line
    # at full forward and reverse drive, -Ts (1 + v/w0) <= T <= Ts (1 - v/w0) (the
    # margins w0 (1 - T/Ts) - v and v + w0 (1 + T/Ts), as tests/test_mpc_constraints.py
    # asserts them); Ts -+ T, the link range on delta_1..N, the soft bounds
    # y/ref - lo/ref + s and hi/ref - y/ref + s, s >= 0. The torque-driven servo model
    # (6 states, 5-step frames, N = 12: 3 decisions, the last held 2 steps).
    m, qp, bounds, _, _ = _servo_qp()
    rng = np.random.default_rng(3)
    z, xi, mu, w, sl = _plan_vector(qp, m, rng)
    lo, hi = qp.vectors(xi[0], w)
    Az = qp.A @ z
    ne = qp.n_eq
    assert ne == m.n * (qp.N + 1) and qp.F == 3 and qp.nz == z.size
    assert np.allclose(Az[:ne], lo[:ne], rtol=0, atol=1e-10)
    assert np.array_equal(lo[:ne], hi[:ne])
    act = m.actuator
    w0, ts = act.max_speed, act.stall_torque
    v = xi[:-1] @ m.Cv + m.Dv * mu
    T = m.T0 + xi[:-1] @ m.Ct + m.Dt * mu
    N = qp.N
    r = Az[ne:]
    L, U = lo[ne:], hi[ne:]
    blocks = [r[i * N:(i + 1) * N] for i in range(len(r) // N)]
    Ls = [L[i * N:(i + 1) * N] for i in range(len(r) // N)]
    Us = [U[i * N:(i + 1) * N] for i in range(len(r) // N)]
    tol = dict(rel=1e-9, abs=1e-12)
    # speed, the torque-speed line (both drive directions), stall, angle, then per
    # soft bound two rows, then the slacks' s >= 0
    assert Us[0] - blocks[0] == pytest.approx(w0 - v, **tol)
    assert blocks[0] - Ls[0] == pytest.approx(v + w0, **tol)
    assert Us[1] - blocks[1] == pytest.approx(w0 * (1 - T / ts) - v, **tol)
    assert blocks[1] - Ls[1] == pytest.approx(v + w0 * (1 + T / ts), **tol)
    assert Us[2] - blocks[2] == pytest.approx(ts - T, **tol)
    assert blocks[2] - Ls[2] == pytest.approx(ts + T, **tol)
    sd = m.scale_x[4]
    assert (Us[3] - blocks[3]) * sd == pytest.approx(0.2 - xi[1:, 4], **tol)
    assert (blocks[3] - Ls[3]) * sd == pytest.approx(xi[1:, 4] + 0.3, **tol)
    for j, b in enumerate(bounds):
        y = xi[:-1] @ m.Cy[b.output] + m.Dy[b.output] * mu
        s = sl[j * N:(j + 1) * N]
        ref = {"rattle": 2e-3, "tyre": 5e-4}[b.name]
        assert b.ref == ref
        lower, upper = blocks[4 + 2 * j], blocks[5 + 2 * j]
        if math.isfinite(b.lo):
            assert lower - Ls[4 + 2 * j] == pytest.approx((y - b.lo) / ref + s, **tol)
        else:
            assert np.all(np.isneginf(Ls[4 + 2 * j]))
        assert Us[5 + 2 * j] - upper == pytest.approx((b.hi - y) / ref + s, **tol)
        assert np.all(np.isposinf(Us[4 + 2 * j])) and np.all(np.isneginf(Ls[5 + 2 * j]))
    assert r[8 * N:] == pytest.approx(sl, rel=1e-15) and np.all(L[8 * N:] == 0.0)
    assert np.all(np.isposinf(U[8 * N:])) and r.size == 8 * N + qp.ns
    # the plan unpacked: states, decision per step, link speed, slacks (unscaled)
    xs, mus, vs = qp.unpack(z)
    assert xs == pytest.approx(xi, rel=1e-12) and mus == pytest.approx(mu, rel=1e-12)
    assert vs == pytest.approx(v, rel=1e-9, abs=1e-12)
    assert qp.slack(z) == pytest.approx(sl.reshape(2, N), rel=0, abs=0)


def test_horizon_qp_cost_is_the_stated_sum():
    # The module notes' cost written out from the plan: cost_scale (sum_k y_k' W y_k +
    # r_mu sum_f mu_f^2 + sum_k xs_k' Q_x xs_k + xs_N' P_N xs_N) + sum weight s^2 (xs,
    # mu_f the scaled variables, y in its own units), against 0.5 z' P z + q' z of the
    # QP's matrices (P is stored as its upper triangle, CSC, for OSQP). 1e-10 relative.
    import scipy.sparse as sp

    m, qp, bounds, term, Qx = _servo_qp()
    rng = np.random.default_rng(4)
    z, xi, mu, w, sl = _plan_vector(qp, m, rng)
    assert qp.P.format == "csc" and sp.tril(qp.P, -1).nnz == 0
    P = qp.P + sp.triu(qp.P, 1).T
    y = xi[:-1] @ m.Cy.T + np.outer(mu, m.Dy)
    xs = xi / m.scale_x
    mu_f = z[qp.nx:qp.nx + qp.F]
    J = (np.sum(y ** 2 @ np.array([2.0, 3.0, 5.0])) + 0.25 * np.sum(mu_f ** 2)
         + np.einsum("ki,ij,kj->", xs[:-1], Qx, xs[:-1]) + xs[-1] @ term @ xs[-1])
    slack_cost = 3.0 * np.sum(sl[:qp.N] ** 2) + 7.0 * np.sum(sl[qp.N:] ** 2)
    assert 0.5 * z @ P @ z + qp.q @ z == pytest.approx(0.125 * J + slack_cost, rel=1e-10)


def test_horizon_qp_defaults_are_no_input_weight_and_no_scale():
    # Defaults: input weight 0, cost scale 1, no terminal or state cost, no slacks:
    # the cost is sum_k y_k' W y_k alone (ideal link, N = 7).
    import scipy.sparse as sp

    from savgs_rig.control.horizon_qp import HorizonQP

    m = prediction_model(C1, DT, ideal_link())
    qp = HorizonQP(m, 7, (2.0, 3.0, 5.0), (-0.3, 0.2))
    assert qp.ns == 0 and qp.nz == 8 * 5 + 7
    z, xi, mu, w, _ = _plan_vector(qp, m, np.random.default_rng(5))
    P = qp.P + sp.triu(qp.P, 1).T
    y = xi[:-1] @ m.Cy.T + np.outer(mu, m.Dy)
    assert 0.5 * z @ P @ z == pytest.approx(np.sum(y ** 2 @ np.array([2.0, 3.0, 5.0])),
                                            rel=1e-10)
    assert qp.cost_scale == 1.0
    # no stall torque: only the speed and the angle rows follow the equalities
    assert qp.A.shape[0] == qp.n_eq + 2 * 7


def test_horizon_qp_solves_from_the_state_it_is_given_and_rests_by_default():
    # solve() without setup() sets the solver up at the given state: the plan starts
    # there (the equality xi_0 = xi_init, to OSQP's 1e-8); setup() without a state is
    # the problem at rest (zero state, no road), whose optimum is z = 0.
    from savgs_rig.control.horizon_qp import BOUND_SETTINGS, HorizonQP

    m = prediction_model(C1, DT, ideal_link())
    qp = HorizonQP(m, 10, (1.0, 1.0, 1.0), (-0.3, 0.3), input_weight=1e-3)
    xi0 = np.array([1e-3, -2e-4, 1e-2, 5e-3, 0.05])
    import time

    t0 = time.perf_counter()
    sol = qp.solve(xi0, np.zeros(10))
    spent = time.perf_counter() - t0
    assert sol.ok and sol.xi[0] == pytest.approx(xi0, rel=1e-6, abs=1e-10)
    # OSQP's iterations and the solve's wall time (inside the call's own)
    assert isinstance(sol.iterations, int) and sol.iterations > 0
    assert 0.0 <= sol.solve_s <= spent
    rest = HorizonQP(m, 10, (1.0, 1.0, 1.0), (-0.3, 0.3), input_weight=1e-3)
    rest.setup(BOUND_SETTINGS)
    res = rest._solver.solve(raise_error=False)
    assert str(res.info.status) == "solved" and np.max(np.abs(res.x)) < 1e-9


def test_residual_tolerances_default_to_osqps_own_eps():
    # Settings without eps: OSQP's defaults eps_abs = eps_rel = 1e-3 (osqp 1.1.3, read
    # from a solver set up without them). The recomputed tolerances are
    # eps_abs + eps_rel max(|A z|, |u finite|) and eps_abs + eps_rel max(|P z|, |A' y|,
    # |q|) (inf-norms), written out here from the answer.
    import osqp
    import scipy.sparse as sp

    from savgs_rig.control.horizon_qp import HorizonQP

    probe = osqp.OSQP()
    probe.setup(sp.csc_matrix(np.eye(1)), np.zeros(1), sp.csc_matrix(np.eye(1)),
                np.array([1.0]), np.array([2.0]), verbose=False)
    ea, er = probe.settings.eps_abs, probe.settings.eps_rel
    assert (ea, er) == (1e-3, 1e-3)
    m = prediction_model(C1, DT, ideal_link(0.5))
    qp = HorizonQP(m, 10, (1.0, 1.0, 1.0), (-0.3, 0.3), input_weight=1e-3)
    qp.setup({"verbose": False, "polishing": True})
    xi0 = np.array([1e-3, 0.0, 5e-2, 0.0, 0.0])
    sol = qp.solve(xi0, np.zeros(10))
    assert sol.ok
    z = qp.last_z
    lo, hi = qp.vectors(xi0, np.zeros(10))
    Az = qp.A @ z
    assert sol.prim_tol == pytest.approx(
        ea + er * max(np.max(np.abs(Az)), np.max(np.abs(hi[np.isfinite(hi)]))), rel=1e-12)
    assert sol.prim_res == pytest.approx(np.max(np.abs(Az - np.clip(Az, lo, hi))), abs=1e-15)
    assert sol.dual_tol > ea
    # given eps (1e-9 abs, 1e-8 rel) are the ones the tolerances use
    qp.setup({"verbose": False, "polishing": True, "eps_abs": 1e-9, "eps_rel": 1e-8,
              "max_iter": 100_000})
    sol = qp.solve(xi0, np.zeros(10))
    Az = qp.A @ qp.last_z
    assert sol.ok and sol.prim_tol == pytest.approx(
        1e-9 + 1e-8 * max(np.max(np.abs(Az)), np.max(np.abs(hi[np.isfinite(hi)]))),
        rel=1e-12)


# ---- the MPC -----------------------------------------------------------------------

def test_stage_cost_is_the_output_cost_written_as_q_r_n():
    # Identity: y' W y = xi' Q xi + 2 xi' N mu + R mu^2 for y = Cy xi + Dy mu (scaled
    # servo model, which has Dy != 0); the regularisation adds reg trace(Q0) on dz_s
    # (index 2), the angle weight on delta (index 4), the input weight on R. 1e-12.
    from savgs_rig.control.mpc import stage_cost

    m = _models()["servo_torque"].scaled()
    W = (2.0, 3.0, 5.0)
    Q0, R0, N0 = stage_cost(m, W, 0.0, 0.0, 0.0)
    xi, mu = XI[:6] / m.scale_x, 0.8
    y = m.Cy @ xi + m.Dy * mu
    assert xi @ Q0 @ xi + 2 * mu * xi @ N0 + R0 * mu ** 2 == pytest.approx(
        float(y ** 2 @ np.array(W)), rel=1e-12)
    Q, R, N = stage_cost(m, W, 0.5, 0.25, 0.125)
    tr = np.trace(Q0)
    extra = np.zeros_like(Q0)
    extra[2, 2], extra[4, 4] = 0.25 * tr, 0.125 * tr
    assert np.allclose(Q - Q0, extra, rtol=1e-12, atol=0) and R == pytest.approx(R0 + 0.5)
    assert np.array_equal(N, N0)


def test_terminal_cost_solves_the_riccati_equation_with_the_cross_term():
    # Independent: the discrete Riccati equation with cross term N written out,
    # P = A'PA - (A'PB + N)(R + B'PB)^-1 (B'PA + N') + Q, residual below 1e-9 of |P|,
    # and K = (R + B'PB)^-1 (B'PA + N'); P symmetric positive definite.
    from savgs_rig.control.mpc import stage_cost, terminal_cost

    m = _models()["servo_torque"].scaled()
    Q, R, N = stage_cost(m, (1.0, 1.0, 1.0), 1e-3, 1e-6, 1e-6)
    P, K = terminal_cost(m, Q, R, N)
    A, B = m.Phi, m.G[:, None]
    S = R + (B.T @ P @ B).item()
    K_ref = (B.T @ P @ A + N[None, :]) / S
    assert K == pytest.approx(K_ref[0], rel=1e-9)
    res = A.T @ P @ A - (A.T @ P @ B + N[:, None]) @ K_ref + Q - P
    assert np.linalg.norm(res) < 1e-9 * np.linalg.norm(P)
    assert np.allclose(P, P.T, rtol=1e-9) and np.all(np.linalg.eigvalsh((P + P.T) / 2) > 0)


def test_terminal_cost_refuses_an_unsolvable_riccati_equation():
    # A model whose decision moves nothing (G = 0) and an unstable integrator state:
    # not stabilisable; the Riccati solver fails and the error names it.
    from dataclasses import replace

    from savgs_rig.control.mpc import stage_cost, terminal_cost
    from savgs_rig.errors import SynthesisError

    m = _models()["ideal"].scaled()
    Phi = m.Phi.copy()
    Phi[4, 4] = 1.5
    bad = replace(m, Phi=Phi, G=np.zeros(5))
    Q, R, N = stage_cost(bad, (1.0, 1.0, 1.0), 1e-3, 1e-6, 1e-6)
    with pytest.raises(SynthesisError, match="MPC terminal cost"):
        terminal_cost(bad, Q, R, N)


def test_mpc_weights_are_the_stated_fractions_of_the_stage_trace():
    # Defaults: input weight 1e-6 trace(Q0) (Q0 the output cost on the scaled model),
    # soft weights a multiple of trace(Q) in the cost's scale 1/trace(Q); the QP's cost
    # scale is 1/trace(Q) (MpcController notes). The stride is the frame, a stride that
    # is not whole frames is refused.
    from savgs_rig.control.horizon_qp import SoftBound
    from savgs_rig.control.mpc import MpcController, stage_cost

    m = _models()["servo_torque"]
    W = (1.0, 2.0, 3.0)
    Q0, _, _ = stage_cost(m.scaled(), W, 0.0, 0.0, 0.0)
    mpc = MpcController(m, 10, W, (-0.3, 0.3), soft=(SoftBound("b", 1, -1e-3, 1e-3, 2.0),))
    rw = 1e-6 * np.trace(Q0)
    Q, _, _ = stage_cost(m.scaled(), W, rw, 1e-6, 1e-6)
    scale = 1.0 / np.trace(Q)
    assert mpc.qp.cost_scale == pytest.approx(scale, rel=1e-12)
    assert mpc.qp.soft[0].weight == pytest.approx(2.0, rel=1e-12)   # 2 trace(Q) * scale
    # the input weight shows on the decisions' diagonal of P: 2 scale (R_y + r_mu) per
    # frame decision held over 5 steps is not separable, so check it through a plan
    # with only a decision: cost = scale (sum_k y_k'Wy_k + r_mu mu^2) + terminal, at
    # zero state
    assert mpc.stride == 5 and mpc.horizon == 10
    with pytest.raises(ValueError, match="MPC stride 3 must be a whole number of servo "
                                         r"frames \(5 steps\)"):
        MpcController(m, 10, W, (-0.3, 0.3), stride=3)
    assert MpcController(m, 10, W, (-0.3, 0.3), stride=10).stride == 10
    with pytest.raises(ValueError, match="MPC stride 0"):
        MpcController(m, 10, W, (-0.3, 0.3), stride=0)


def _violation(m, xi, mu, steps, drange, w=None):
    """The largest normalised excess over the hard limits of a decision ``mu`` held
    over ``steps`` steps from ``xi`` (unscaled), computed from the model's own step, not
    from the QP's rows: |v_k| <= w0 (per w0), with a stall torque the torque-speed line
    -w0 <= v_k + (w0/Ts) T_k <= w0 (per w0) and |T_k| <= Ts (per Ts), T = T0 + Ct xi +
    Dt mu, k = 0..steps-1; delta_k in ``drange``, k = 1..steps (per the range's width);
    nominal Gamma. <= 0: every limit kept."""
    act = m.actuator
    w0, ts = act.max_speed, act.stall_torque
    x = np.asarray(xi, dtype=float)
    worst = -math.inf
    for k in range(steps):
        v = float(m.Cv @ x + m.Dv * mu)
        worst = max(worst, (abs(v) - w0) / w0)
        if ts is not None:
            T = m.T0 + float(m.Ct @ x + m.Dt * mu)
            worst = max(worst, (abs(v + w0 / ts * T) - w0) / w0, (abs(T) - ts) / ts)
        x = m.step(x, mu, 0.0 if w is None else w[k])
        d = x[4]
        worst = max(worst, (drange[0] - d) / (drange[1] - drange[0]),
                    (d - drange[1]) / (drange[1] - drange[0]))
    return worst


def test_lqr_fallback_is_the_scaled_gain_unscaled_and_clipped_to_the_limits():
    # mu = -K (xi / S) s (unscaled in and out). From a state whose body speed (5 cm/s)
    # the LQR's move breaks the limits, no plan exists yet, so the LQR is clipped to
    # the decisions that keep them over the call (control/mpc.py: link speed, the
    # torque-speed line and stall torque, the link angle over the steps it is held).
    # Checked independently of the QP's rows (_violation: the model's own step): the
    # clipped move keeps every limit (1e-6 of each: the QP's speed margin is 2e-5
    # inside), and 0.1 % of it further towards the LQR breaks one (the nearest such
    # move). The first-order servo's is the closed form: its link angle after one frame
    # (1 - e^(-5 K dt)) mu from delta 0 at the range's top, 1e-4 / (1 - e^-4).
    # (The old rule clipped the speed-commanded links to +-max_speed and the servo to
    # the range regardless of the link's angle and torque.)
    from savgs_rig.control.mpc import MpcController

    bad = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=1, polishing=False, verbose=False)
    xi = np.array([1e-3, 0.0, 5e-2, 0.0, 0.0, 0.0])
    drange = (-2e-4, 1e-4)
    for kind in ("ideal", "dc_speed", "servo", "servo_torque"):
        m = _models()[kind]
        mpc = MpcController(m, 10, (1.0, 0.0, 0.0), drange, settings=bad)
        x = xi[:m.n]
        raw = float(-mpc.K @ (x / m.scale_x)) * m.scale_mu
        assert mpc.lqr(x) == pytest.approx(raw, rel=1e-12)
        got = mpc.step(x)
        steps = mpc.stride
        assert _violation(m, x, raw, steps, drange) > 1e-2, kind
        assert _violation(m, x, got, steps, drange) <= 1e-6, kind
        further = got + math.copysign(1e-3 * abs(got), raw - got)
        assert _violation(m, x, further, steps, drange) > 1e-6, kind
        if kind == "servo":
            assert got == pytest.approx(1e-4 / (1 - math.exp(-4.0)), rel=1e-9)
        assert mpc._plan is None
        assert dict(mpc.fallbacks) == {"maximum iterations reached: LQR clipped": 1}, kind


def test_mpc_diagnostics_are_its_calls_and_the_timers_readings():
    # A timer ticking 1 ms per reading: each solve "takes" 1 ms of it; 3 calls, the
    # second of which overruns a 0.5 ms budget without falling back (counted only).
    # The statistics are those of [1, 1, 1] ms; fallbacks none.
    from savgs_rig.control.mpc import MpcController

    m = _models()["ideal"]
    mpc = MpcController(m, 10, (1.0, 0.0, 0.0), (-0.3, 0.3), period=5e-4,
                        timer=Clock(1e-3), overrun_falls_back=False)
    for _ in range(3):
        mpc.step(np.array([1e-4, 0.0, 1e-3, 0.0, 0.0]))
    d = mpc.diagnostics()
    assert d["calls"] == 3 and d["fallbacks"] == {} and d["fallback_share"] == 0.0
    assert d["overruns"] == 3 and d["call_period_s"] == 5e-4
    assert d["soft_bound_active_calls"] == 0
    for k in ("solve_s_mean", "solve_s_median", "solve_s_max", "solve_s_p95", "solve_s_p99"):
        assert d[k] == pytest.approx(1e-3, rel=1e-9), k
    wall = np.asarray(mpc.wall_s)
    assert d["wall_s_median"] == pytest.approx(float(np.median(wall)))
    assert d["wall_s_p99"] == pytest.approx(float(np.percentile(wall, 99)))
    assert d["wall_s_max"] == pytest.approx(float(wall.max()))
    empty = MpcController(m, 10, (1.0, 0.0, 0.0), (-0.3, 0.3)).diagnostics()
    assert empty["calls"] == 0 and empty["fallback_share"] == 0.0
    assert all(empty[k] is None for k in ("solve_s_mean", "solve_s_max", "wall_s_max",
                                          "solve_s_median", "solve_s_p95", "solve_s_p99",
                                          "wall_s_median", "wall_s_p99"))


def test_shifted_plan_moves_states_decisions_and_slacks_by_the_stride():
    # The warm start: z moved by the stride (5 steps, one frame), the last state,
    # decision and slack repeated (MpcController._shifted's notes), written out here.
    from savgs_rig.control.horizon_qp import SoftBound
    from savgs_rig.control.mpc import MpcController

    m = _models()["servo_torque"]
    mpc = MpcController(m, 12, (1.0, 0.0, 0.0), (-0.3, 0.3),
                        soft=(SoftBound("a", 1, -1e-3, 1e-3, 1.0),
                              SoftBound("b", 2, -math.inf, 1e-3, 1.0)))
    qp = mpc.qp
    z = np.arange(qp.nz, dtype=float)
    s = mpc._shifted(z)
    n, N = qp.n, qp.N
    x = z[:qp.nx].reshape(N + 1, n)
    assert s[:qp.nx].reshape(N + 1, n) == pytest.approx(np.vstack([x[5:], [x[-1]] * 5]))
    mu = z[qp.nx:qp.nx + qp.F]
    assert s[qp.nx:qp.nx + qp.F].tolist() == [mu[1], mu[2], mu[2]]
    sl = z[qp.nx + qp.F:].reshape(2, N)
    want = np.hstack([sl[:, 5:], np.repeat(sl[:, -1:], 5, axis=1)])
    assert s[qp.nx + qp.F:].reshape(2, N) == pytest.approx(want)
    assert s.size == qp.nz


def test_an_infeasible_or_non_finite_horizon_qp_is_not_ok_and_the_mpc_falls_back():
    # The link must reach +0.1 rad from nominal at the first step with |v| <= 0.5 rad/s
    # (0.002 rad in 4 ms): primal infeasible; not ok (OSQP's objective is its 1e30
    # marker), and the MPC falls back to the LQR clipped to the speed bound, naming the
    # status. A non-finite start state: OSQP's answer is not finite, so no plan (no
    # states, decisions, speeds; nan objective), stopped at the iteration limit (50).
    from savgs_rig.control.horizon_qp import HorizonQP
    from savgs_rig.control.mpc import MpcController

    m = prediction_model(C1, DT, ideal_link(0.5))
    qp = HorizonQP(m, 8, (1.0, 1.0, 1.0), (0.1, 0.2), input_weight=1e-3)
    sol = qp.solve(np.zeros(5), np.zeros(8))
    assert sol.status == "primal infeasible" and not sol.ok and sol.objective == 1e30
    mpc = MpcController(m, 8, (1.0, 1.0, 1.0), (0.1, 0.2))
    xi = np.array([1e-3, 0.0, 5e-2, 0.0, 0.0])
    # the range cannot be reached in one step (0.002 of 0.1 rad): the clip keeps the
    # speed bound and goes as far towards the range as it lets, +0.5 rad/s less the
    # QP's speed margin (2e-5 abs and rel); the LQR's own move is past it
    assert mpc.lqr(xi) > 0.5
    assert mpc.step(xi) == pytest.approx(0.5 * (1 - 2e-5) - 2e-5, rel=1e-12)
    assert dict(mpc.fallbacks) == {"primal infeasible: LQR clipped": 1}
    assert mpc.last.status == "primal infeasible" and mpc._z is None
    qp = HorizonQP(m, 8, (1.0, 1.0, 1.0), (-0.1, 0.2), input_weight=1e-3)
    qp.setup(dict(max_iter=50, verbose=False))
    sol = qp.solve(np.array([math.nan, 0.0, 0.0, 0.0, 0.0]), np.zeros(8))
    assert sol.status == "maximum iterations reached" and sol.ok is False
    assert sol.xi is None and sol.mu is None and sol.v is None
    assert math.isnan(sol.objective) and sol.iterations == 50 and sol.solve_s >= 0.0
    assert not sol.residuals_ok     # nan residuals are never within tolerance


# ---- link_drive's MPC path -----------------------------------------------------------

def _mpc_drive(actuator, horizon=0.04, mpc_fields=None, **drive_fields):
    from savgs_rig.control.design import DesignSpec, DriveSpec, MpcSpec, design_for
    from savgs_rig.control.link_drive import LinkDrive

    lm = plant.build_linear_model(C1)
    spec = DesignSpec(kind="mpc", weights=(1.0, 1e4, 1e4), regularisation=1e-6,
                      cutoff_hz=0.7)
    design = design_for(spec, lm)
    drive = DriveSpec(link_range=(math.radians(20), math.radians(160)), cutoff_hz=0.7,
                      actuator=actuator, command_speed_limit=None,
                      nominal_link=C1.nominal_link,
                      mpc=MpcSpec(horizon_s=horizon, step_s=DT, **(mpc_fields or {})),
                      **drive_fields)
    return LinkDrive(drive, C1, design, lm, DT), lm


@pytest.mark.parametrize("actuator", ["mg996r", "servo_ideal"])
def test_mpc_drive_steps_are_the_actuators_own_and_recorded_as_run(actuator):
    # Independent: a second actuator of the same kind (link_drive.make_actuator), fed
    # the recorded command (angle; the speed command of a speed-commanded actuator is
    # the plan's, recovered as (angle_cmd - angle) / dt) and the recorded load, reaches
    # the recorded angle and speed; the load is the linear model's T = F* Gamma
    # (LinearModelTorque) at the previous step's angle, speed and u; u = Gamma(angle)
    # speed; the rows name the plan's u, the command and the actuator's stop; the MPC's
    # report adds the time the actuator clipped its speed (count x dt).
    from savgs_rig.control.link_drive import make_actuator

    # overruns only counted: a solve past the period (CPU time, which depends on what
    # ran before in the process) would fall back to the LQR, whose clip is at nominal
    # Gamma, and the count of the servo's own speed limit would depend on the timing
    d, lm = _mpc_drive(actuator, mpc_fields={"on_overrun": "count"})
    twin = make_actuator(actuator, C1.nominal_link, d.link_range)
    load = LinearModelTorque(C1, lm.k_eq, lm.c_eq, kin.gamma_table(C1))
    gamma = kin.gamma_table(C1).at
    rng = np.random.default_rng(11)
    angle, speed, u_prev = C1.nominal_link, 0.0, 0.0
    limited = 0
    for k in range(30):
        x = np.array([2e-3, 1e-4, 0.05, -0.02]) * math.cos(0.2 * k) + rng.normal(size=4) * 1e-5
        u = d.step(x, k)
        row = d._rows[-1]
        torque = load.torque(x, angle, speed, u_prev)
        assert row[4] == pytest.approx(torque, rel=1e-12, abs=1e-15)
        angle_cmd = row[1]
        speed_cmd = 0.0 if actuator == "mg996r" else (angle_cmd - angle) / DT
        a2, s2 = twin.step(angle_cmd, speed_cmd, torque, DT)
        assert (row[2], row[3]) == (pytest.approx(a2, abs=1e-12), pytest.approx(s2, abs=1e-9))
        assert u == pytest.approx(gamma(row[2]) * row[3], rel=1e-12, abs=1e-15)
        assert row[5] == bool(getattr(twin, "at_stop", False)) and row[6] is False
        assert row[7] is False and row[8] == angle_cmd
        limited += bool(getattr(twin, "speed_limited", False))
        angle, speed, u_prev = row[2], row[3], u
    # mg996r: its own loop clips (10 steps); servo_ideal clipped 4 steps with the QP's
    # limits at nominal Gamma, none with them at Gamma(alpha) (tests/test_mpc_gamma.py)
    assert limited > 0 if actuator == "mg996r" else limited == 0
    rep = d.diagnostics()["mpc"]
    assert rep["time_actuator_speed_limited_s"] == pytest.approx(limited * DT, abs=1e-15)
    assert rep["calls"] == (6 if actuator == "mg996r" else 30)
    assert d.arrays()["u_star"].size == 30


@pytest.mark.parametrize("actuator, step, match", [
    # A state with a nan: the MPC's solve is not finite and its LQR fallback is nan; the
    # drive refuses to apply it and names the step and time.
    ("servo_ideal", 3, r"the MPC returned angle nan, speed nan at "
                       r"step 3 \(t = 0\.012000 s\); refusing"),
    # The hobby servo's command is an angle with speed 0: a nan angle alone is refused.
    ("mg996r", 0, r"the MPC returned angle nan, speed 0.0 at step 0 "),
])
def test_mpc_drive_refuses_a_non_finite_command(actuator, step, match):
    from savgs_rig.errors import ControllerFault

    d, _ = _mpc_drive(actuator)
    with pytest.raises(ControllerFault, match=match):
        d.step(np.array([math.nan, 0.0, 0.0, 0.0]), step)


def test_recomputed_residuals_are_their_definitions():
    # The primal residual ||A z - proj_[l,u](A z)||_inf and the dual ||P z + q + A' y||_inf
    # (P symmetric from its stored upper triangle), and OSQP's tolerances
    # eps_abs + eps_rel max(...) (horizon_qp._residuals' notes), written out here for a
    # plan that satisfies the model (tests above) against bounds moved so that it breaks
    # one upper bound only (by 0.9), then one lower bound only (by 1.3); duals y = 0 and
    # large (so that each term of the dual tolerance is the largest once).
    import scipy.sparse as sp

    from savgs_rig.control.horizon_qp import HorizonQP

    m = prediction_model(C1, DT, ideal_link(0.5))
    qp = HorizonQP(m, 6, (1.0, 1.0, 1.0), (-0.3, 0.9), input_weight=1e-3)
    z, xi, _, w, _ = _plan_vector(qp, m, np.random.default_rng(9))
    qp.setup(dict(verbose=False, eps_abs=1e-4, eps_rel=1e-3), xi0=xi[0], w=w)
    lo, hi = qp.vectors(xi[0], w)
    P = qp.P + sp.triu(qp.P, 1).T
    Az = qp.A @ z
    k = qp.n_eq                                  # the first speed row, v_0 [rad/s]
    assert np.max(np.abs(Az)) < 9.0 == np.max(np.abs(hi[np.isfinite(hi)]))  # 0.9 / 0.1
    rng = np.random.default_rng(10)
    for side, y in ((+0.9, np.zeros(qp.A.shape[0])), (-1.3, rng.normal(size=qp.A.shape[0]) * 50)):
        lo2, hi2 = lo.copy(), hi.copy()
        lo2[:k], hi2[:k] = Az[:k], Az[:k]        # the equalities exactly as the plan has them
        if side > 0:
            lo2[k], hi2[k] = Az[k] - 2.0, Az[k] - side
        else:
            lo2[k], hi2[k] = Az[k] - side, Az[k] + 2.0
        lo2[k + 1:] = np.minimum(lo2[k + 1:], Az[k + 1:])
        hi2[k + 1:] = np.maximum(hi2[k + 1:], Az[k + 1:])
        qp._bounds = (lo2, hi2)
        prim, dual, ptol, dtol = qp._residuals(z, y)
        assert prim == pytest.approx(abs(side), rel=1e-12)
        Pz, Aty = P @ z, qp.A.T @ y
        assert dual == pytest.approx(np.max(np.abs(Pz + Aty)), rel=1e-12)
        assert ptol == pytest.approx(1e-4 + 1e-3 * max(np.max(np.abs(Az)),
                                                       np.max(np.abs(hi2[np.isfinite(hi2)]))),
                                     rel=1e-12)
        assert dtol == pytest.approx(1e-4 + 1e-3 * max(np.max(np.abs(Pz)), np.max(np.abs(Aty))),
                                     rel=1e-12)
    assert np.max(np.abs(Aty)) > np.max(np.abs(Pz)) > 0.0


def test_terminal_cost_refuses_a_riccati_solution_that_does_not_solve_it(monkeypatch):
    # The residual check: the solver's P scaled by 1.01 leaves a residual far above
    # 1e-8 |P|; the exact one passes. The message names the residual.
    import scipy.linalg as sla

    from savgs_rig.control import mpc as mpc_mod
    from savgs_rig.errors import SynthesisError

    m = _models()["ideal"].scaled()
    Q, R, N = mpc_mod.stage_cost(m, (1.0, 1.0, 1.0), 1e-3, 1e-6, 1e-6)
    P, _ = mpc_mod.terminal_cost(m, Q, R, N)
    exact = sla.solve_discrete_are
    monkeypatch.setattr(mpc_mod.sla, "solve_discrete_are",
                        lambda *a, **k: 1.01 * exact(*a, **k))
    with pytest.raises(SynthesisError, match=r"MPC terminal cost: Riccati residual \d"):
        mpc_mod.terminal_cost(m, Q, R, N)


def test_mpc_cost_is_the_stage_cost_with_its_weights_and_terminal_riccati():
    # The controller's QP cost written out (as test_horizon_qp_cost_is_the_stated_sum):
    # scale (sum y'Wy + r_mu sum mu_f^2 + sum xs'(Q - Q0) xs + xs_N' P xs_N) + soft
    # weight trace(Q) scale s^2, with r_mu the given input weight or by default
    # 1e-6 trace(Q0), scale 1/trace(Q); the soft bounds keep their names.
    import scipy.sparse as sp

    from savgs_rig.control.horizon_qp import SoftBound
    from savgs_rig.control.mpc import MpcController, stage_cost

    m = _models()["servo_torque"]
    W = (1.0, 2.0, 3.0)
    sm = m.scaled()
    Q0, _, _ = stage_cost(sm, W, 0.0, 0.0, 0.0)
    for rw_given in (None, 0.5):
        mpc = MpcController(m, 12, W, (-0.3, 0.3), input_weight=rw_given,
                            regularisation=1e-3, angle_weight=1e-4,
                            soft=(SoftBound("kept", 1, -2e-3, 2e-3, 3.0),))
        rw = 1e-6 * np.trace(Q0) if rw_given is None else rw_given
        Q, _, _ = stage_cost(sm, W, rw, 1e-3, 1e-4)
        scale = 1.0 / np.trace(Q)
        qp = mpc.qp
        assert qp.soft[0].name == "kept"
        z, xi, mu, _, sl = _plan_vector(qp, m, np.random.default_rng(12))
        P = qp.P + sp.triu(qp.P, 1).T
        y = xi[:-1] @ m.Cy.T + np.outer(mu, m.Dy)
        xs = xi / m.scale_x
        mu_f = z[qp.nx:qp.nx + qp.F]
        J = (np.sum(y ** 2 @ np.array(W)) + rw * np.sum(mu_f ** 2)
             + np.einsum("ki,ij,kj->", xs[:-1], Q - Q0, xs[:-1]) + xs[-1] @ mpc.P @ xs[-1])
        want = scale * J + 3.0 * np.trace(Q) * scale * np.sum(sl ** 2)
        assert 0.5 * z @ P @ z == pytest.approx(want, rel=1e-9), rw_given


def test_lqr_fallbacks_clip_both_ways_and_count_each():
    # Both signs of the LQR's move beyond the limits, clipped to that side; two
    # fallbacks are counted as two. Closed forms from delta 0 with the range
    # (-2e-4, 1e-4): the ideal link's angle after one step dt v (v = -0.05, +0.025
    # rad/s, inside its 0.5 rad/s); the first-order servo's after its 5-step frame
    # (1 - e^-4) mu (the old rule clipped the ideal link to +-0.5 rad/s, past its range).
    from savgs_rig.control.mpc import MpcController

    bad = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=1, polishing=False, verbose=False)
    f = 1 - math.exp(-4.0)
    for kind, lo, hi in (("ideal", -2e-4 / DT, 1e-4 / DT), ("servo", -2e-4 / f, 1e-4 / f)):
        m = prediction_model(C1, DT, ideal_link(0.5)) if kind == "ideal" else _models()["servo"]
        mpc = MpcController(m, 10, (1.0, 0.0, 0.0), (-2e-4, 1e-4), settings=bad)
        x = np.array([1e-3, 0.0, 1.0, 0.0, 0.0])
        got = sorted([mpc.step(x), mpc.step(-x)])
        assert got == [pytest.approx(lo, rel=1e-9), pytest.approx(hi, rel=1e-9)], kind
        assert dict(mpc.fallbacks) == {"maximum iterations reached: LQR clipped": 2}


def test_soft_bound_reached_means_within_a_thousandth_of_its_reference():
    # _soft_reached on plans written by hand: y = Cy xi + Dy mu on output 0 (d2z_s, which
    # the decision moves: Dy != 0), bound [-2, 1] m/s^2 (ref 2): y 5e-3 inside either
    # bound is not reached; 1e-3 inside the upper or the lower one is (margin 2e-3).
    from types import SimpleNamespace

    from savgs_rig.control.horizon_qp import SoftBound
    from savgs_rig.control.mpc import MpcController

    m = _models()["servo_torque"]
    assert m.Dy[0] != 0.0
    mpc = MpcController(m, 5, (1.0, 0.0, 0.0), (-0.3, 0.3),
                        soft=(SoftBound("acc", 0, -2.0, 1.0, 1.0),))
    xi = np.zeros((6, m.n))
    xi[:, 2] = 1e-2                      # a body speed: Cy xi != 0
    mu = np.full(5, 0.01)
    base = xi[:-1] @ m.Cy[0] + m.Dy[0] * mu

    def reached(target):
        # move mu so that y = target at the middle step (the others at 0)
        mu2 = mu.copy()
        mu2[:] = -(xi[:-1] @ m.Cy[0]) / m.Dy[0]
        mu2[2] = (target - xi[2] @ m.Cy[0]) / m.Dy[0]
        return mpc._soft_reached(SimpleNamespace(xi=xi, mu=mu2))

    assert np.all(np.abs(base) > 0)
    assert not reached(1.0 - 5e-3) and not reached(-2.0 + 5e-3)
    assert reached(1.0 - 1e-3) and reached(-2.0 + 1e-3)
    assert not reached(0.0)


def test_residuals_above_tolerance_fall_back_and_the_next_solve_starts_cold(monkeypatch):
    # A "solved" answer whose recomputed residuals are 1e3 above tolerance is not used:
    # the LQR (no plan yet), counted as "residual above tolerance"; the warm start is
    # dropped, so the next (good) solve works from scratch.
    from savgs_rig.control.mpc import MpcController

    m = prediction_model(C1, DT, ideal_link(0.5))
    mpc = MpcController(m, 10, (1.0, 0.0, 0.0), (-0.3, 0.3))
    x = np.array([1e-4, 0.0, 1e-3, 0.0, 0.0])
    good = mpc.qp._residuals
    monkeypatch.setattr(mpc.qp, "_residuals", lambda z, y: (1.0, 1.0, 1e-3, 1e-3))
    assert mpc.step(x) == pytest.approx(float(np.clip(mpc.lqr(x), -0.5, 0.5)))
    assert dict(mpc.fallbacks) == {"residual above tolerance: LQR": 1}
    assert mpc._z is None
    monkeypatch.setattr(mpc.qp, "_residuals", good)
    mpc.step(x)
    assert mpc.last.ok and mpc.last.residuals_ok and mpc._z is not None


def test_fallback_share_and_percentiles_of_varying_solve_times():
    # One call that falls back: share 1 (1 of 1). Then a timer whose k-th solve takes
    # k ms (k = 1..10): mean 5.5 ms, p95 and p99 of 1..10 ms by numpy's linear rule
    # (9.55 and 9.91 ms), max 10 ms.
    from savgs_rig.control.mpc import MpcController

    m = prediction_model(C1, DT, ideal_link(0.5))
    bad = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=1, polishing=False, verbose=False)
    one = MpcController(m, 10, (1.0, 0.0, 0.0), (-0.3, 0.3), settings=bad)
    one.step(np.array([1e-3, 0.0, 1.0, 0.0, 0.0]))
    assert one.diagnostics()["fallback_share"] == 1.0

    class Growing:
        def __init__(self):
            self.t, self.n = 0.0, 0

        def __call__(self):       # read before and after each solve
            self.n += 1
            if self.n % 2 == 0:
                self.t += 1e-3 * (self.n // 2)
            return self.t

    mpc = MpcController(m, 10, (1.0, 0.0, 0.0), (-0.3, 0.3), timer=Growing())
    for _ in range(10):
        mpc.step(np.array([1e-4, 0.0, 1e-3, 0.0, 0.0]))
    d = mpc.diagnostics()
    assert d["solve_s_mean"] == pytest.approx(5.5e-3, rel=1e-9)
    assert d["solve_s_p95"] == pytest.approx(9.55e-3, rel=1e-9)
    assert d["solve_s_p99"] == pytest.approx(9.91e-3, rel=1e-9)
    assert d["solve_s_max"] == pytest.approx(10e-3, rel=1e-9)
    assert d["solve_s_median"] == pytest.approx(5.5e-3, rel=1e-9)


# ---- mpc_link ----------------------------------------------------------------------

def test_actuator_model_of_each_run_actuator():
    # The QP's model of each actuator object, with the object's own figures: the DC motor
    # (its static response), the hobby servo (first-order or torque loop: its frame,
    # gain, inertia, line), the reduced servo (speed-commanded with its line), the ideal
    # link (its speed bound only); an unknown servo model is refused.
    from savgs_rig.control.link_drive import make_actuator
    from savgs_rig.control.mpc_link import actuator_model

    rng_ = (math.radians(20), math.radians(160))
    dc = make_actuator("dc_thesis", 1.5, rng_)
    a = actuator_model(dc)
    assert a.kind == "dc_speed" and (a.speed_gain, a.load_droop) == dc.static_response()
    hs = make_actuator("mg996r", 1.5, rng_)
    t = actuator_model(hs)   # the default: the torque-driven loop
    assert actuator_model(hs, servo_model="torque") == t
    f = actuator_model(hs, servo_model="first_order")
    for x in (t, f):
        assert (x.max_speed, x.stall_torque, x.loop_gain, x.frame_period) == (
            hs.no_load_speed, hs.stall_torque, hs.loop_gain, hs.frame_period)
        assert x.name.startswith(hs.name + ": small-signal (frames, ")
    assert t.kind == "servo_torque" and t.reflected_inertia == hs.reflected_inertia
    assert t.name == (f"{hs.name}: small-signal (frames, torque-driven P loop with inertia "
                      "and load droop, torque-speed line)")
    assert f.kind == "servo" and f.reflected_inertia is None
    sv = make_actuator("servo_ideal", 1.5, rng_)
    s = actuator_model(sv)
    assert (s.kind, s.max_speed, s.stall_torque) == ("ideal", sv.limits.max_speed,
                                                     sv.limits.max_torque)
    assert s.name == f"{sv.limits.name}: speed-commanded, torque-speed line"
    i = actuator_model(sv, ideal=True)
    assert (i.kind, i.max_speed, i.stall_torque) == ("ideal", sv.limits.max_speed, None)
    assert i.name == f"ideal link, |speed| <= {sv.limits.max_speed:.4g} rad/s"
    with pytest.raises(ValueError, match="servo_model must be 'torque' or 'first_order', "
                                         "found 'x'"):
        actuator_model(hs, servo_model="x")


class _Ramp:
    """A road rising 10 mm/s: height(t) = 0.01 t [m]."""

    def height(self, t):
        return 0.01 * np.asarray(t, dtype=float)


def _mpc_link(actuator="mg996r", **mpc):
    from savgs_rig.control.design import MpcSpec
    from savgs_rig.control.link_drive import make_actuator
    from savgs_rig.control.mpc_link import MpcLink

    rng_ = (math.radians(20), math.radians(160))
    act = make_actuator(actuator, C1.nominal_link, rng_)
    spec = MpcSpec(horizon_s=0.04, step_s=DT, **mpc)
    return MpcLink(spec, (1.0, 1e4, 1e4), 1e-6, C1, "simple", DT, act, rng_,
                   C1.nominal_link, road=_Ramp()), spec


def test_mpc_link_preview_is_the_roads_mean_speed_ahead_with_its_seeded_error():
    # Preview 20 ms at 4 ms steps over a 40 ms horizon: 5 steps of the ramp's 10 mm/s
    # then zeros; with an error of 1e-4 m per height read, the draws of
    # default_rng([seed, 0x4D5043]) (6 heights) enter as their differences / step.
    link, _ = _mpc_link(preview_s=0.02)
    assert link.preview_steps == 5 and link.N == 10
    w = link.preview(0.3)
    assert w == pytest.approx([0.01] * 5 + [0.0] * 5, rel=1e-9, abs=1e-15)
    noisy, spec = _mpc_link(preview_s=0.02, preview_noise_m=1e-4, seed=3)
    e = np.random.default_rng([3, 0x4D5043]).normal(0.0, 1e-4, 6)
    assert noisy.preview(0.3) == pytest.approx(
        np.concatenate([0.01 + np.diff(e) / DT, np.zeros(5)]), rel=1e-9)
    assert _mpc_link()[0].preview(0.3) is None
    long, _ = _mpc_link(preview_s=1.0)
    assert long.preview_steps == 10      # no more than the horizon


def test_mpc_link_reports_its_settings_as_applied():
    link, spec = _mpc_link(preview_s=0.02)
    d = link.diagnostics()
    assert d["model"] == link.act.name and d["horizon_steps"] == 10
    assert d["step_s"] == DT and d["call_period_s"] == pytest.approx(0.02)
    assert d["preview_steps"] == 5 and d["max_fallback_share"] == spec.max_fallback_share
    assert d["on_overrun"] == "fallback" and d["speed_clipped_steps"] == 0
    assert d["gamma"].startswith("planned in the equivalent coordinate")
    assert "at Gamma(alpha) along the previous plan" in d["gamma"]
    assert d["calls"] == 0
    assert link.calls_every == 5 and link.per_step == 1
    assert link.mpc.period == pytest.approx(0.02) and link.mpc.stride == 5
    assert link.mpc.settings["eps_abs"] == spec.eps == link.mpc.settings["eps_rel"]
    names = [b.name for b in link.mpc.qp.soft]
    assert names == ["rattle space |y2| <= y2_max", "tyre contact y3 <= y3_max"]
    r, t = link.mpc.qp.soft
    assert (r.output, r.lo, r.hi) == (1, -C1.y2_max, C1.y2_max)
    assert (t.output, t.lo, t.hi) == (2, -math.inf, C1.y3_max)
    with pytest.raises(ValueError, match="MPC preview needs the road"):
        from savgs_rig.control.design import MpcSpec
        from savgs_rig.control.mpc_link import MpcLink

        MpcLink(MpcSpec(horizon_s=0.04, step_s=DT, preview_s=0.02), (1.0, 1.0, 1.0), 1e-6,
                C1, "simple", DT, link.actuator, (0.4, 2.7), C1.nominal_link)


def test_equivalent_link_coordinate_is_the_stroke_over_gamma0_and_inverts():
    # delta = s(alpha) / Gamma0 with s the stroke from nominal (kinematics.stroke_table);
    # link_angle inverts it (the 4001-point table inverse: measured 2e-8 rad; 1e-6).
    link, _ = _mpc_link()
    st = kin.stroke_table(C1).at
    g0 = link.model.gamma0
    for a in (1.2, C1.nominal_link, 2.0):
        d = link.equivalent(a)
        assert d == pytest.approx((st(a) - st(C1.nominal_link)) / g0, rel=1e-12, abs=1e-15)
        assert link.link_angle(d) == pytest.approx(a, abs=1e-6)


def test_mpc_drive_passes_the_link_load_and_flags_the_stops():
    # The drive hands the MPC link the load torque it computed (the DC motor's droop is
    # fed forward from it); an actuator without stop or speed-clip flags (the ideal
    # link) is never at a stop or clipped; a link range of +-1 mrad makes the reduced
    # servo sit at its stop, which the rows flag.
    d, lm = _mpc_drive("dc_thesis")
    seen = []
    real = d.mpc.command
    d.mpc.command = lambda x, a, k, t: (seen.append(t), real(x, a, k, t))[1]
    load = LinearModelTorque(C1, lm.k_eq, lm.c_eq, kin.gamma_table(C1))
    x = np.array([2e-3, 1e-4, 0.05, -0.02])
    for k in range(3):
        want = load.torque(x, d.link_angle, d.link_speed, d._u)
        d.step(x, k)
        assert seen[-1] == pytest.approx(want, rel=1e-12)
    ideal, _ = _mpc_drive("ideal")
    for k in range(5):
        ideal.step(x, k)
    assert not ideal.arrays()["at_stop"].any()
    assert ideal.mpc_diagnostics()["time_actuator_speed_limited_s"] == 0.0
    from savgs_rig.control.design import DesignSpec, DriveSpec, MpcSpec, design_for
    from savgs_rig.control.link_drive import LinkDrive

    spec = DesignSpec(kind="mpc", weights=(1.0, 1e4, 1e4), regularisation=1e-6, cutoff_hz=0.7)
    nom = C1.nominal_link
    narrow = LinkDrive(DriveSpec(link_range=(nom - 1e-3, nom + 1e-3), cutoff_hz=0.7,
                                 actuator="servo_ideal", command_speed_limit=None,
                                 nominal_link=nom, mpc=MpcSpec(horizon_s=0.04, step_s=DT)),
                       C1, design_for(spec, lm), lm, DT)
    for k in range(20):
        narrow.step(x * 5, k)
    a = narrow.arrays()
    assert a["at_stop"].any()
    assert np.all(a["at_stop"][np.abs(a["link_angle"] - nom) < 1e-3 - 1e-9] == 0.0)




def test_mpc_link_passes_its_settings_to_the_controller():
    # OSQP settings: MPC_SETTINGS with the spec's eps for both; the overrun rule
    # ("count": only counted) and the injected timer reach the controller; the
    # controller's stride is the servo's frame in QP steps.
    from savgs_rig.control.mpc import MPC_SETTINGS

    link, spec = _mpc_link(eps=3e-6, on_overrun="count")
    assert link.mpc.settings == dict(MPC_SETTINGS, eps_abs=3e-6, eps_rel=3e-6)
    assert link.mpc._overrun_falls_back is False
    assert _mpc_link()[0].mpc._overrun_falls_back is True
    clock = Clock(1e-3)
    from savgs_rig.control.design import MpcSpec
    from savgs_rig.control.mpc_link import MpcLink

    timed = MpcLink(MpcSpec(horizon_s=0.04, step_s=DT), (1.0, 1e4, 1e4), 1e-6, C1, "simple",
                    DT, link.actuator, (0.4, 2.7), C1.nominal_link, timer=clock)
    assert timed.mpc._timer is clock and timed.mpc.stride == 5 and timed.servo
    assert timed._torque and not timed._dc     # the default servo model: torque
    first = MpcLink(MpcSpec(horizon_s=0.04, step_s=DT, servo_model="first_order"),
                    (1.0, 1e4, 1e4), 1e-6, C1, "simple", DT, link.actuator, (0.4, 2.7),
                    C1.nominal_link)
    assert first.servo and not first._torque and not first._dc


def test_mpc_drive_dc_motor_moves_the_link_at_the_planned_stroke_speed():
    # The DC motor's command is the plan's equivalent speed mapped to the link,
    # v Gamma0 / Gamma(alpha), plus the droop under the load the drive passes, divided
    # by the loop's gain: the motor (hardware/dc_motor.py, its own simulation, loop poles
    # ~1e4 1/s) then moves the link at Gamma(alpha) speed = Gamma0 v, the plan's u, with
    # alpha the angle at the step's start. Measured 4e-14 relative; tolerance 1e-10.
    # (Gamma at the step's end differs by its change over the step, up to 1.2 % here.)
    gamma = kin.gamma_table(C1).at
    d, _ = _mpc_drive("dc_thesis")
    prev = d.link_angle
    for k in range(30):
        x = np.array([2e-3, 1e-4, 0.05, -0.02]) * math.cos(0.2 * k)
        d.step(x, k)
        row = d._rows[-1]
        assert gamma(prev) * row[3] == pytest.approx(row[0], rel=1e-10)
        prev = row[2]
    assert d.mpc.clipped_steps == 0 and d.mpc.diagnostics()["calls"] == 30


# ---- the fallback's limits (control/mpc.py _fallback, HorizonQP.first_move_limits) ----

def test_first_move_rows_are_the_models_own_step_and_limits():
    # HorizonQP.first_move_limits against the model stepped by hand (unscaled; a road
    # velocity per step): with mu held over the call's steps, row values a + b mu/s
    # are the link speed v_k (k = 0..steps-1), with a stall torque the line
    # v_k + (w0/Ts)(T_k - T0) and the torque T_k - T0 (T = T0 + Ct xi + Dt mu), and the
    # link angle delta_k+1 / scale (k = 0..steps-1), in that order; bounds: speed
    # +-(w0 (1 - 2e-5) - 2e-5) (the QP's margin before a first solve, eps 1e-5), the
    # line +-(w0 - m) - (w0/Ts) T0 with m = 2e-5 w0 + 2e-5, the torque
    # +-(Ts - m Ts/w0) - T0, the angle the range / scale. Tolerance 1e-12 relative.
    from savgs_rig.control.mpc import MpcController

    drange = (-0.2, 0.3)
    w = np.linspace(-0.02, 0.03, 10)
    for kind, m in _models().items():
        mpc = MpcController(m, 10, (1.0, 0.0, 0.0), drange)
        steps = mpc.stride
        xi = XI[:m.n]
        a, b, lo, hi = mpc.qp.first_move_limits(xi, w, steps)
        act, sd = m.actuator, m.scale_x[4]
        w0, ts = act.max_speed, act.stall_torque
        mg = 2e-5 * w0 + 2e-5
        for mu in (MU * m.scale_mu, -0.4 * m.scale_mu):
            x = xi.copy()
            v, T, d = [], [], []
            for k in range(steps):
                v.append(float(m.Cv @ x + m.Dv * mu))
                T.append(float(m.Ct @ x + m.Dt * mu))
                x = m.step(x, mu, w[k])
                d.append(x[4] / sd)
            v, T = np.array(v), np.array(T)
            want = [v]
            if ts is not None:
                want += [v + w0 / ts * T, T]
            want.append(np.array(d))
            want = np.concatenate(want)
            assert np.allclose(a + b * mu / m.scale_mu, want, rtol=1e-12, atol=1e-15), kind
        vb = w0 * (1 - 2e-5) - 2e-5
        want_lo, want_hi = [np.full(steps, -vb)], [np.full(steps, vb)]
        if ts is not None:
            want_lo += [np.full(steps, -w0 + mg - w0 / ts * m.T0),
                        np.full(steps, -ts + mg * ts / w0 - m.T0)]
            want_hi += [np.full(steps, w0 - mg - w0 / ts * m.T0),
                        np.full(steps, ts - mg * ts / w0 - m.T0)]
        want_lo.append(np.full(steps, drange[0] / sd))
        want_hi.append(np.full(steps, drange[1] / sd))
        assert np.allclose(lo, np.concatenate(want_lo), rtol=1e-12, atol=0), kind
        assert np.allclose(hi, np.concatenate(want_hi), rtol=1e-12, atol=0), kind
        assert a.size == steps * (4 if ts is not None else 2), kind


def test_rollout_steps_the_model_with_the_policys_frame_decisions():
    # HorizonQP.rollout, the servo's 5-step frames over 7 steps: states by the scaled
    # model's own step with mu_f(k) held, the policy asked once per frame (f = 0, 1)
    # with the state at the frame's first step; later states, decisions and slacks 0;
    # steps outside 1..N refused.
    from savgs_rig.control.horizon_qp import HorizonQP, SoftBound

    m = _models()["servo_torque"]
    qp = HorizonQP(m, 12, (1.0, 0.0, 0.0), (-0.3, 0.3),
                   soft=(SoftBound("a", 1, -1e-3, 1e-3, 1.0),))
    sm, n = qp.model, qp.n
    w = np.linspace(0.01, -0.02, 12)
    asked = []

    def policy(f, x):
        asked.append((f, x.copy()))
        return 0.3 + f

    z = qp.rollout(XI, w, policy, steps=7)
    x = XI / m.scale_x
    states = [x]
    for k in range(7):
        x = sm.Phi @ x + sm.G * (0.3 + k // 5) + sm.E * w[k]
        states.append(x)
    got = z[:qp.nx].reshape(13, n)
    assert np.allclose(got[:8], np.array(states), rtol=1e-13, atol=1e-15)
    assert not np.any(got[8:])
    assert z[qp.nx:qp.nx + qp.F].tolist() == [0.3, 1.3, 0.0]
    assert not np.any(z[qp.nx + qp.F:]) and z.size == qp.nz
    assert [f for f, _ in asked] == [0, 1]
    assert np.allclose(asked[1][1], states[5], rtol=1e-13, atol=1e-15)
    assert np.allclose(asked[0][1], states[0], rtol=0, atol=0)
    full = qp.rollout(XI, w, lambda f, x: 0.0)
    assert np.any(full[12 * n:13 * n])               # default: all N steps
    for bad in (0, 13):
        with pytest.raises(ValueError, match=r"rollout steps must be 1\.\.12, found"):
            qp.rollout(XI, w, policy, steps=bad)


def test_clip_to_rows_and_inside_rows_by_hand():
    # Rows a + b mu in [lo, hi] written out: the interval of each row (b of either sign),
    # their intersection in order, a row that cannot be met within the interval so far
    # leaving it at its end nearest that row, b = 0 rows (met or not) no part of the
    # clip, non-finite input giving nan and never "inside".
    from savgs_rig.control.mpc import clip_to_rows, inside_rows

    one = ([0.0, 0.0], [1.0, 2.0], [-1.0, -1.0], [1.0, 1.0])      # mu in [-0.5, 0.5]
    assert [clip_to_rows(v, *one) for v in (3.0, -3.0, 0.2)] == [0.5, -0.5, 0.2]
    assert inside_rows(0.5, *one) and inside_rows(-0.5, *one) and inside_rows(0.0, *one)
    assert not inside_rows(0.5000001, *one) and not inside_rows(-0.5000001, *one)
    neg = ([1.0], [-2.0], [-1.0], [0.0])                            # mu in [0.5, 1]
    assert clip_to_rows(0.0, *neg) == 0.5 and clip_to_rows(2.0, *neg) == 1.0
    assert not inside_rows(0.4, *neg) and inside_rows(0.7, *neg)
    up = ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [-1.0, 2.0, 5.0], [1.0, 3.0, 6.0])
    assert clip_to_rows(2.5, *up) == 1.0 and clip_to_rows(-5.0, *up) == 1.0
    down = ([0.0, 0.0], [1.0, 1.0], [-1.0, -3.0], [1.0, -2.0])
    assert clip_to_rows(-2.5, *down) == -1.0 and clip_to_rows(4.0, *down) == -1.0
    assert not inside_rows(1.0, *up) and not inside_rows(-1.0, *down)
    flat_out = ([0.0, 5.0], [1.0, 0.0], [-1.0, 0.0], [1.0, 1.0])
    assert clip_to_rows(3.0, *flat_out) == 1.0 and clip_to_rows(0.3, *flat_out) == 0.3
    assert not inside_rows(0.3, *flat_out)
    flat_in = ([0.0, 0.5], [1.0, 0.0], [-1.0, 0.0], [1.0, 1.0])
    assert inside_rows(0.3, *flat_in) and not inside_rows(1.5, *flat_in)
    free = ([0.0], [1.0], [-math.inf], [math.inf])
    assert clip_to_rows(7.0, *free) == 7.0 and inside_rows(7.0, *free)
    assert math.isnan(clip_to_rows(math.nan, *one)) and not inside_rows(math.nan, *one)
    for bad in (([math.nan, 0.0], one[1]), (one[0], [1.0, math.inf])):
        rows = (*bad, one[2], one[3])
        assert math.isnan(clip_to_rows(0.1, *rows)) and not inside_rows(0.1, *rows)
    assert not inside_rows(math.inf, *free)


def test_the_fallbacks_limits_see_the_preview():
    # The torque-driven servo's link speed depends on the body's motion (its load
    # droop), which the road ahead moves within the 5-step frame: the LQR clipped to
    # the limits differs with and without a preview, and with it keeps the limits of
    # the model stepped with that road (_violation), 0.1 % further towards the LQR not.
    from savgs_rig.control.mpc import MpcController

    bad = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=1, polishing=False, verbose=False)
    m = _models()["servo_torque"]
    drange = (-2e-4, 1e-4)
    x = np.array([1e-3, 0.0, 5e-2, 0.0, 0.0, 0.0])
    w = np.full(10, 0.05)             # road rising at 5 cm/s
    got = {}
    for key, pv in (("blind", None), ("preview", w)):
        mpc = MpcController(m, 10, (1.0, 0.0, 0.0), drange, settings=bad)
        got[key] = mpc.step(x, pv)
        assert list(mpc.fallbacks) == ["maximum iterations reached: LQR clipped"]
    raw = mpc.lqr(x)
    assert got["preview"] != pytest.approx(got["blind"], rel=1e-3)
    assert _violation(m, x, got["preview"], 5, drange, w) <= 1e-6
    further = got["preview"] + math.copysign(1e-3 * abs(got["preview"]), raw - got["preview"])
    assert _violation(m, x, further, 5, drange, w) > 1e-6


def test_a_flat_row_first_does_not_end_the_clip():
    # A row with b = 0 (met or not) before the others: the rows after it still clip
    # (mu in [-0.5, 0.5] from the second and third rows).
    from savgs_rig.control.mpc import clip_to_rows

    rows = ([5.0, 0.0, 0.0], [0.0, 1.0, 2.0], [0.0, -1.0, -1.0], [1.0, 1.0, 1.0])
    assert clip_to_rows(3.0, *rows) == 0.5 and clip_to_rows(-3.0, *rows) == -0.5


def test_the_servos_fallback_judges_and_clips_its_decision_in_the_qps_scale():
    # The first-order servo's decision is a position (scale_mu 0.1 rad, not 1): with
    # the link's range top at 0.7 of where the LQR's move takes the link in one frame,
    # (1 - e^-4) mu from delta 0, the LQR's move is past it (by 1/0.7, not by 100x
    # in either direction), so it is clipped to 0.7 of the LQR's move exactly.
    from savgs_rig.control.mpc import MpcController

    bad = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=1, polishing=False, verbose=False)
    m = _models()["servo"]
    assert m.scale_mu == 0.1
    x = np.array([1e-5, 0.0, 1e-4, 0.0, 0.0])
    f = 1 - math.exp(-4.0)
    probe = MpcController(m, 10, (1.0, 0.0, 0.0), (-0.3, 0.3), settings=bad)
    lqr = probe.lqr(x)
    assert lqr > 0
    drange = (-0.3, 0.7 * lqr * f)
    mpc = MpcController(m, 10, (1.0, 0.0, 0.0), drange, settings=bad)
    assert mpc.lqr(x) == lqr
    assert mpc.step(x) == pytest.approx(0.7 * lqr, rel=1e-9)
    assert dict(mpc.fallbacks) == {"maximum iterations reached: LQR clipped": 1}
