"""The MPC's constraints, each in a case built to make it bind (issue 10, item 1),
and its fallbacks with an injected timer (item 4)."""

import math

import numpy as np
import pytest
from fake_clock import Clock, SlowCalls

from savgs_rig.control.horizon_qp import SoftBound
from savgs_rig.control.mpc import MpcController
from savgs_rig.control.qp_model import LinkActuatorModel, ideal_link, prediction_model
from savgs_rig.vehicle.configuration import CONFIGURATIONS

DT = 0.004
N = 50
TIGHT = dict(eps_abs=1e-8, eps_rel=1e-8, max_iter=200_000, polishing=True, verbose=False)
WIDE = (-math.radians(70), math.radians(70))
# A road velocity pulse over the horizon: 40 mm/s for 40 ms (the C1 bump's cam peaks
# near 30 mm/s), which the link must answer.
PULSE = np.where(np.arange(N) < 10, 0.04, 0.0)


@pytest.fixture(scope="module")
def cfg():
    return CONFIGURATIONS["C1"]


def _plan(cfg, act, weights=(1.0, 0.0, 0.0), rng=WIDE, soft=(), w=PULSE):
    m = prediction_model(cfg, DT, act)
    mpc = MpcController(m, N, weights, rng, settings=TIGHT, soft=soft)
    mpc.step(np.zeros(5), preview=w)
    sol = mpc.last
    assert sol.ok and sol.residuals_ok, sol.status
    return m, mpc, sol


def test_link_speed_bound_binds(cfg):
    # Unbounded (1000 rad/s) the plan's speed peaks above 0.5 rad/s; bounded at 0.5 it
    # reaches 0.5 and never exceeds it (tolerance 1e-5 rad/s, OSQP eps 1e-8).
    _, _, free = _plan(cfg, ideal_link(1000.0))
    assert np.max(np.abs(free.v)) > 1.0
    _, _, sol = _plan(cfg, ideal_link(0.5))
    assert np.max(np.abs(sol.v)) <= 0.5 + 1e-5
    assert np.max(np.abs(sol.v)) >= 0.5 - 1e-5


def test_link_angle_bound_binds(cfg):
    # The link within +-0.5 mrad of nominal: the plan's angle reaches the bound and
    # stays inside it (1e-7 rad); unbounded it goes further.
    _, _, free = _plan(cfg, ideal_link())
    assert np.max(np.abs(free.xi[:, 4])) > 2e-3
    _, _, sol = _plan(cfg, ideal_link(), rng=(-5e-4, 5e-4))
    d = sol.xi[1:, 4]
    assert np.all(np.abs(d) <= 5e-4 + 1e-7)
    assert np.max(np.abs(d)) >= 5e-4 - 1e-7


def test_torque_speed_line_binds(cfg):
    # A link with a stall torque of 0.034 N m: at the static load T0 = m_s g Gamma0
    # (0.031 N m) the line allows w0 (1 - T/Ts) ~ 0.5 rad/s; the plan (which unbounded
    # moves above 1 rad/s) sits on the line somewhere and never crosses it. The torque is the
    # QP's linear link torque T0 + Ct xi + Dt mu (hardware.link_load.LinearModelTorque
    # linearised; qp_model).
    act = LinkActuatorModel(kind="ideal", max_speed=6.16, stall_torque=0.034)
    m, _, sol = _plan(cfg, act)
    T = m.T0 + sol.xi[:-1] @ m.Ct + m.Dt * sol.mu
    assert 0.02 < m.T0 < 0.04
    line_up = 6.16 * (1 - T / 0.034)          # v <= w0 (1 - T/Ts)
    line_dn = -6.16 * (1 + T / 0.034)         # v >= -w0 (1 + T/Ts)
    assert np.all(sol.v <= line_up + 1e-5) and np.all(sol.v >= line_dn - 1e-5)
    gap = np.minimum(line_up - sol.v, sol.v - line_dn)
    assert np.min(gap) < 1e-4                 # binds
    _, _, free = _plan(cfg, ideal_link(6.16))
    Tf = m.T0 + free.xi[:-1] @ m.Ct + m.Dt * free.mu
    assert np.any(np.abs(free.v) > 6.16 * (1 - np.abs(Tf) / 0.034) + 1e-3)  # would cross


def test_stall_torque_bound_binds(cfg):
    # |T| <= Ts with Ts 0.1 mN m above the static load and the road falling (the strut
    # extends, the load rises): the torque reaches Ts and never exceeds it; without the
    # bound it would (the free plan's torque peak is above it).
    m = prediction_model(cfg, DT, ideal_link())
    ts = m.T0 + 1e-4
    _, _, free = _plan(cfg, ideal_link(1000.0), w=-PULSE)
    Tf = m.T0 + free.xi[:-1] @ m.Ct + m.Dt * free.mu
    assert np.max(np.abs(Tf)) > ts + 1e-5
    act = LinkActuatorModel(kind="ideal", max_speed=1000.0, stall_torque=ts)
    m, _, sol = _plan(cfg, act, w=-PULSE)
    T = m.T0 + sol.xi[:-1] @ m.Ct + m.Dt * sol.mu
    assert np.max(np.abs(T)) <= ts + 1e-6
    assert np.max(np.abs(T)) >= ts - 1e-5


@pytest.mark.parametrize("output,name", [(1, "rattle"), (2, "tyre")])
def test_soft_output_bounds_bind(cfg, output, name):
    # With a bound at 30 % of the free plan's peak of x1 (output 1) or of x2 (output 2,
    # tyre: one-sided, x2 <= y3_max as for lift-off) and a heavy weight, the plan's peak
    # comes down to within 5 % of the bound and its slack is used; with r2 = r3 = 0 the
    # cost alone would not do it.
    _, _, free = _plan(cfg, ideal_link(1000.0))
    col = {1: 0, 2: 1}[output]
    y = free.xi[:-1, col]
    if output == 1:
        peak = np.max(np.abs(y))
        bound = SoftBound(name, 1, -0.3 * peak, 0.3 * peak, 1e6)
        vals = lambda s: np.max(np.abs(s.xi[:-1, 0]))  # noqa: E731
    else:
        peak = np.max(y)
        assert peak > 0
        bound = SoftBound(name, 2, -math.inf, 0.3 * peak, 1e6)
        vals = lambda s: np.max(s.xi[:-1, 1])  # noqa: E731
    _, mpc, sol = _plan(cfg, ideal_link(1000.0), soft=(bound,))
    assert vals(sol) <= 0.3 * peak * 1.05
    assert vals(sol) < 0.5 * peak
    assert np.max(mpc.qp.slack(mpc.qp.last_z)) > 0.0
    assert mpc.soft_active == 1


def test_overrun_falls_back_deterministically(cfg):
    # Each solve "takes" one tick (the timer is read before and after it): 10 ms
    # against a 4 ms period is an overrun; 1 ms is not.
    m = prediction_model(cfg, DT, ideal_link())
    xi = np.array([1e-3, 0.0, 0.02, 0.0, 0.0])
    slow = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, period=DT, timer=Clock(0.010))
    v = slow.step(xi)
    assert v == pytest.approx(float(np.clip(slow.lqr(xi), -6.16, 6.16)))
    assert dict(slow.fallbacks) == {"overrun: LQR": 1}
    assert slow.overruns == 1
    fast = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, period=DT, timer=Clock(0.001))
    fast.step(xi)
    plan = fast._plan.copy()
    fast._timer = Clock(0.010)
    # the LQR's move keeps the limits here (the link far from 6.16 rad/s and its
    # range), so it is applied before the previous plan shifted (control/mpc.py)
    assert fast.step(xi) == pytest.approx(fast.lqr(xi), rel=1e-12)
    assert fast.lqr(xi) != pytest.approx(plan[0], rel=1e-3)
    assert dict(fast.fallbacks) == {"overrun: LQR": 1}
    assert fast._plan.tolist() == plan[1:].tolist()   # the plan moved on by the call
    d = fast.diagnostics()
    assert d["calls"] == 2 and d["fallback_share"] == 0.5 and d["overruns"] == 1
    counted = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, period=DT, timer=Clock(0.010),
                            overrun_falls_back=False)
    assert counted.step(xi) == pytest.approx(fast.last.mu[0], rel=1e-3)
    assert counted.overruns == 1 and not counted.fallbacks


def test_servo_plan_is_called_per_frame_and_shifts_by_a_frame(cfg):
    # The hobby servo's model holds a decision over 5 steps (20 ms frames at 4 ms):
    # the MPC's stride is the frame, and the previous plan shifted is the next frame's.
    from savgs_rig.control.qp_model import hobby_servo_link

    m = prediction_model(cfg, DT, hobby_servo_link())
    mpc = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=TIGHT)
    assert mpc.stride == 5
    xi = np.zeros(m.n)   # the torque-driven servo model: 6 states (gear speed last)
    xi[0], xi[2] = 1e-3, 0.02
    mpc.step(xi)
    mu, x5 = mpc.last.mu.copy(), mpc.last.xi[5].copy()
    assert mpc._plan.tolist() == mu[5:].tolist()
    mpc.qp._solver.update_settings(max_iter=1)
    # at the state the plan predicts one frame on, the LQR keeps the limits, so it is
    # applied (control/mpc.py's order); the previous plan moves on by one frame (5 steps)
    assert mpc.step(x5) == pytest.approx(mpc.lqr(x5), rel=1e-12)
    assert list(mpc.fallbacks) == ["maximum iterations reached: LQR"]
    assert mpc._plan.tolist() == mu[10:].tolist()


def test_hard_constraints_hold_from_random_initial_states(cfg):
    # Issue 10: constraints hold from random initial states. The MG996R's small-signal
    # model (torque-speed line, stall torque) with the link inside +-0.2 rad: from 20
    # random states of typical magnitude (the model's scale_x, the link inside its
    # range; the torque-driven servo model, whose sixth state is the gear speed), every
    # solved plan keeps |delta| <= 0.2, the speed within the line and
    # |T| <= Ts (tolerances 1e-4 of each bound: OSQP eps 1e-5 on the scaled problem).
    from savgs_rig.control.qp_model import hobby_servo_link

    m = prediction_model(cfg, DT, hobby_servo_link())
    act = m.actuator
    mpc = MpcController(m, N, (1.0, 1.0, 1.0), (-0.2, 0.2))
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(20):
        xi = rng.normal(size=m.n) * m.scale_x
        xi[4] = rng.uniform(-0.2, 0.2)
        mpc._plan = mpc._z = None
        mpc.step(xi)
        sol = mpc.last
        if not sol.ok:
            continue
        solved += 1
        T = m.T0 + sol.xi[:-1] @ m.Ct + m.Dt * sol.mu
        w0, ts = act.max_speed, act.stall_torque
        assert np.all(np.abs(sol.xi[1:, 4]) <= 0.2 * (1 + 1e-4))
        assert np.all(sol.v <= w0 * (1 - T / ts) + 1e-4 * w0)
        assert np.all(sol.v >= -w0 * (1 + T / ts) - 1e-4 * w0)
        assert np.all(np.abs(T) <= ts * (1 + 1e-4))
    assert solved >= 18


def test_fallback_order_lqr_then_previous_plan_then_clipped_lqr(cfg):
    # control/mpc.py's order on a fault (each a solve stopped at one iteration), for the
    # ideal link |v| <= 0.5 rad/s, link inside +-0.3 rad; limits by hand: the speed
    # bound 0.5 (less the QP's margin, 2 x eps 1e-8), the angle after one step
    # delta + dt v inside the range.
    m = prediction_model(cfg, DT, ideal_link(0.5))
    rng = (-0.3, 0.3)
    mpc = MpcController(m, N, (1.0, 0.0, 0.0), rng, settings=TIGHT)
    # 1. a small state: the LQR's move keeps both limits and is applied (no plan yet)
    small = np.array([1e-5, 0.0, 1e-4, 0.0, 0.0])
    mpc.qp._solver.update_settings(max_iter=1)
    lqr = mpc.lqr(small)
    assert 0 < abs(lqr) < 0.5
    assert mpc.step(small) == pytest.approx(lqr, rel=1e-12)
    assert dict(mpc.fallbacks) == {"maximum iterations reached: LQR": 1}
    # 2. a large state: the LQR's move is past 0.5 rad/s; the previous plan (solved,
    # held at the bound) keeps it and is applied
    big = np.array([1e-3, 0.0, 0.05, 0.0, 0.0])
    mpc.qp._solver.update_settings(max_iter=200_000)
    mpc.step(big)
    plan = mpc._plan.copy()
    assert mpc.lqr(big) > 0.5 and 0 < plan[0] <= 0.5
    mpc.qp._solver.update_settings(max_iter=1)
    assert mpc.step(big) == plan[0]
    assert mpc.fallbacks["maximum iterations reached: previous plan shifted"] == 1
    # 3. the same state with the link 1e-5 rad under the range's top: the next planned
    # move (positive) and the LQR's would both take it past; the LQR clipped to the
    # largest speed that keeps it inside, 1e-5 / dt = 2.5e-3 rad/s
    top = big.copy()
    top[4] = 0.3 - 1e-5
    assert mpc.lqr(top) > 0.5 and top[4] + DT * plan[1] > 0.3
    assert mpc.step(top) == pytest.approx(1e-5 / DT, rel=1e-6)
    assert mpc.fallbacks["maximum iterations reached: LQR clipped"] == 1
    assert sum(mpc.fallbacks.values()) == 3


def test_an_injected_overrun_applies_the_lqr_and_the_next_call_is_the_mpcs(cfg):
    # Deterministic timer: each solve "takes" 1 ms, the third 10 ms (over the 4 ms
    # period). The third call applies the LQR's move (no constraint active: it keeps
    # the limits), the fourth the MPC's own solve again, which from the same state is
    # the LQR's move to OSQP's tolerance (tests/test_mpc.py's closed form; 1e-4 here
    # at eps 1e-8 with the speed bound far): the fallback stays closed-loop.
    m = prediction_model(cfg, DT, ideal_link())
    mpc = MpcController(m, N, (1.0, 1.0, 1.0), WIDE, settings=TIGHT, period=DT,
                        timer=SlowCalls(1e-3, 1e-2, [3]))
    x = np.array([1e-5, 0.0, 1e-4, 0.0, 0.0])
    for _ in range(2):
        mpc.step(x)
    assert not mpc.fallbacks
    third = mpc.step(x)
    assert third == pytest.approx(mpc.lqr(x), rel=1e-12)
    assert dict(mpc.fallbacks) == {"overrun: LQR": 1} and mpc.overruns == 1
    fourth = mpc.step(x)
    assert fourth == float(mpc.last.mu[0]) and mpc.last.ok
    assert dict(mpc.fallbacks) == {"overrun: LQR": 1} and mpc.calls == 4
    assert fourth == pytest.approx(third, rel=1e-4)


def test_with_a_road_ahead_the_previous_plan_comes_before_the_lqr(cfg):
    # A preview with a non-zero road: the plan saw it, the LQR (no road in it) does
    # not, so the previous plan shifted is tried first; with the road ahead zero the
    # LQR again (it is then the unconstrained MPC's move). Both keep the limits here
    # (small state, the ideal link far from 6.16 rad/s). Calls 2 and 3 overrun.
    m = prediction_model(cfg, DT, ideal_link())
    mpc = MpcController(m, N, (1.0, 1.0, 1.0), WIDE, settings=TIGHT, period=DT,
                        timer=SlowCalls(1e-3, 1e-2, [2, 3]))
    x = np.array([1e-5, 0.0, 1e-4, 0.0, 0.0])
    road = np.full(N, 0.01)                      # 10 mm/s rise ahead
    mpc.step(x, road)
    plan = mpc._plan.copy()
    assert mpc.lqr(x) != pytest.approx(plan[0], rel=1e-2)
    assert mpc.step(x, road) == plan[0]
    assert dict(mpc.fallbacks) == {"overrun: previous plan shifted": 1}
    assert mpc.step(x, np.zeros(N)) == pytest.approx(mpc.lqr(x), rel=1e-12)
    assert dict(mpc.fallbacks) == {"overrun: previous plan shifted": 1, "overrun: LQR": 1}


def test_a_solve_that_takes_exactly_the_period_is_in_time():
    # The overrun rule is "longer than the period": a timer whose solve takes exactly
    # 4 ms (0.008 - 0.004 in binary is exactly 0.004) is no overrun; 4 ms plus one tick
    # of the next representable time is.
    from savgs_rig.vehicle.configuration import C1

    m = prediction_model(C1, DT, ideal_link())
    x = np.array([1e-5, 0.0, 1e-4, 0.0, 0.0])
    assert 0.008 - 0.004 == DT
    exact = MpcController(m, 10, (1.0, 0.0, 0.0), WIDE, period=DT, timer=Clock(DT))
    exact.step(x)
    assert exact.overruns == 0 and not exact.fallbacks
    late = MpcController(m, 10, (1.0, 0.0, 0.0), WIDE, period=DT,
                         timer=SlowCalls(DT, math.nextafter(DT, 1.0), [1]))
    late.step(x)
    assert late.overruns == 1 and dict(late.fallbacks) == {"overrun: LQR": 1}
