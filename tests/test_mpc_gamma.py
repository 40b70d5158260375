"""The MPC's link limits follow Gamma(alpha) along the plan (issue 10, item 1).

The QP plans in the equivalent coordinate delta = s(alpha)/Gamma0 (``control.mpc_link``);
the link turns at v Gamma0 / Gamma(alpha), and its torque is F* Gamma(alpha). The checks
take Gamma from ``vehicle.kinematics.gamma`` itself (exact derivatives) and the stroke
s(alpha) from a quadrature of it, not from the run's tables.
"""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from savgs_rig import runner
from savgs_rig.control.horizon_qp import HorizonQP, SoftBound
from savgs_rig.control.mpc import MpcController
from savgs_rig.control.qp_model import (
    LinkActuatorModel,
    hobby_servo_link,
    ideal_link,
    prediction_model,
)
from savgs_rig.model import plant
from savgs_rig.scenario import load_scenario, with_overrides
from savgs_rig.studies.pareto import mpc_overrides
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import CONFIGURATIONS, G_ACC

DT = 0.004
N = 40
TIGHT = dict(eps_abs=1e-9, eps_rel=1e-9, max_iter=400_000, polishing=True, verbose=False)
WIDE = (-math.radians(70), math.radians(70))
# A road velocity pulse, 40 mm/s for 40 ms (tests/test_mpc_constraints.py's), which the
# link must answer fast.
PULSE = np.where(np.arange(N) < 10, 0.04, 0.0)


@pytest.fixture(scope="module")
def cfg():
    return CONFIGURATIONS["C1"]


def _gamma(cfg, alpha):
    return float(kin.gamma(cfg, cfg.alpha_la_eq, alpha))


def _slope(cfg, alpha, h=1e-6):
    return (_gamma(cfg, alpha + h) - _gamma(cfg, alpha - h)) / (2 * h)


def _alpha(cfg, delta):
    """The link angle whose equivalent angle s(alpha)/Gamma0 is ``delta`` (quadrature
    of kinematics.gamma, root by brentq)."""
    g0 = _gamma(cfg, cfg.nominal_link)

    def eq(a):
        return quad(lambda d: _gamma(cfg, d), cfg.nominal_link, a, epsabs=1e-14)[0] / g0 - delta

    return brentq(eq, cfg.nominal_link - 1.5, cfg.nominal_link + 1.5, xtol=1e-13)


def _hook(cfg):
    def link_gamma(deltas):
        al = [_alpha(cfg, d) for d in deltas]
        return np.array([_gamma(cfg, a) for a in al]), np.array([_slope(cfg, a) for a in al])
    return link_gamma


def _delta_at(cfg, alpha):
    g0 = _gamma(cfg, cfg.nominal_link)
    return quad(lambda d: _gamma(cfg, d), cfg.nominal_link, alpha, epsabs=1e-14)[0] / g0


def _angles(cfg, deg_from_nominal):
    d = _delta_at(cfg, cfg.nominal_link + math.radians(deg_from_nominal))
    deltas = d + np.linspace(0.0, 0.05, N)
    gam, slope = _hook(cfg)(deltas)
    return gam, slope, deltas


@pytest.mark.parametrize("act", [
    LinkActuatorModel(kind="ideal", max_speed=6.16, stall_torque=0.05, name="line binds"),
    hobby_servo_link(),
], ids=["speed-commanded", "servo_torque"])
def test_matrix_after_update_is_a_fresh_setup_at_those_angles(cfg, act):
    # The QP set up at nominal Gamma, then set_link_gamma at the angles of a link 20 deg
    # below nominal, against a QP built from scratch at those angles (an independent
    # build: sparse blocks, not the update's index map): the same A and bounds, exactly;
    # and OSQP, given only the update, solves to the fresh solver's answer (1e-6 of the
    # plan's scale; eps 1e-9) where the torque-speed line binds (stall 0.05 N m against a
    # 0.031 N m preload) and differs from the nominal answer.
    m = prediction_model(cfg, DT, act)
    soft = (SoftBound("rattle", 1, -cfg.y2_max, cfg.y2_max, 10.0),)
    kw = dict(input_weight=1e-4, soft=soft)
    gam, slope, deltas = _angles(cfg, -20)
    upd = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE, **kw)
    upd.setup(TIGHT)
    nominal = upd.solve(np.zeros(m.n), PULSE)
    upd.set_link_gamma(gam, slope, deltas)
    fresh = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE, link_gamma=(gam, slope, deltas), **kw)
    assert (upd.A != fresh.A).nnz == 0
    assert np.array_equal(upd.l_ineq, fresh.l_ineq)
    assert np.array_equal(upd.u_ineq, fresh.u_ineq)
    fresh.setup(TIGHT)
    a = upd.solve(np.zeros(m.n), PULSE)
    b = fresh.solve(np.zeros(m.n), PULSE)
    assert a.ok and b.ok and nominal.ok
    scale = np.max(np.abs(b.mu))
    assert np.max(np.abs(a.mu - b.mu)) <= 1e-6 * scale
    assert np.max(np.abs(nominal.mu - b.mu)) > 1e-3 * scale


def test_torque_row_is_the_link_torque_at_the_plans_angle(cfg):
    # T = F* Gamma(alpha) (hardware.link_load), F* = m_s g - k_eq x1 - c_eq (dz_s - u -
    # dz_u), u = Gamma0 v exactly in the equivalent coordinate. At the linearisation
    # angle the row is exact for any state and speed (1e-9 relative); away from it
    # (static F*) its error is second order in the angle: halving the step 0.01 rad
    # divides it by 4 (3..5).
    act = LinkActuatorModel(kind="ideal", max_speed=6.16, stall_torque=1.0)
    m = prediction_model(cfg, DT, act)
    lm = plant.build_linear_model(cfg)
    qp = HorizonQP(m, N, (1.0, 0.0, 0.0), WIDE)
    gam, slope, deltas = _angles(cfg, -20)
    qp.set_link_gamma(gam, slope, deltas)
    row0 = qp.n_eq + 2 * N            # the torque rows: after the speed and line rows
    S = m.scale_x
    rng = np.random.default_rng(3)

    def torques(k, x, v, h):
        xi = np.concatenate([x, [deltas[k] + h]])
        z = np.zeros(qp.nz)
        z[k * m.n:(k + 1) * m.n] = xi / S
        z[qp.nx + k] = v / m.scale_mu
        T0k = act.stall_torque - qp.u_ineq[2 * N + k]
        u = m.gamma0 * v
        fstar = cfg.m_s * G_ACC - lm.k_eq * x[0] - lm.c_eq * (x[2] - u - x[3])
        return T0k + (qp.A @ z)[row0 + k], fstar * _gamma(cfg, _alpha(cfg, deltas[k] + h))

    for k in (0, 17, N - 1):
        row, true = torques(k, rng.normal(0.0, 1.0, 4) * S[:4], rng.normal(0.0, 1.0), 0.0)
        assert row == pytest.approx(true, rel=1e-9)
        errs = [abs(np.subtract(*torques(k, np.zeros(4), 0.0, h))) for h in (0.01, 0.005)]
        assert 3.0 < errs[0] / errs[1] < 5.0


@pytest.mark.parametrize("deg, nominal_ratio", [(-25, 1.1), (25, 1.05), (5, 0.998)])
def test_the_plan_keeps_the_links_real_speed_limit(cfg, deg, nominal_ratio):
    # Gamma at nominal (90 deg) is near its largest: -12.2 % at -25 deg, -6.0 % at
    # +25 deg, +0.3 % at +5 deg (kinematics.gamma, C1). A bound on the equivalent speed
    # at Gamma0 lets the link turn 1/0.878 and 1/0.940 as fast as its limit at -25 and
    # +25 deg, and holds it 0.3 % under its limit at +5 deg. With the limits at
    # Gamma(alpha) along the plan (set at the plan's own angles, three passes) the
    # link's speed v Gamma0 / Gamma(alpha_k) reaches the limit and stays within it
    # (1e-5 relative; eps 1e-9), Gamma from kinematics.gamma at the plan's angles.
    w0 = 0.5
    m = prediction_model(cfg, DT, ideal_link(w0))
    mpc = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=TIGHT)
    qp = mpc.qp
    d0 = _delta_at(cfg, cfg.nominal_link + math.radians(deg))
    xi0 = np.array([0.0, 0.0, 0.0, 0.0, d0])
    g0 = m.gamma0

    def link_speeds(sol):
        return np.array([abs(v) * g0 / _gamma(cfg, _alpha(cfg, d))
                         for v, d in zip(sol.v, sol.xi[:-1, 4], strict=True)])

    nominal = qp.solve(xi0, PULSE)
    assert nominal.ok
    deltas = np.full(N, d0)
    for _ in range(3):
        qp.set_link_gamma(*_hook(cfg)(deltas), deltas)
        sol = qp.solve(xi0, PULSE)
        assert sol.ok and sol.residuals_ok
        deltas = sol.xi[:-1, 4]
    before, after = link_speeds(nominal).max(), link_speeds(sol).max()
    if nominal_ratio > 1:
        assert before > nominal_ratio * w0
    else:
        assert before < nominal_ratio * w0
    assert w0 * (1 - 1e-3) <= after <= w0 * (1 + 1e-5)


def test_mpc_calls_update_the_limits_along_the_previous_plan(cfg):
    # MpcController with the hook: each call's limits are taken at the last plan's
    # angles moved on by one step, the measured angle at step 0; the torque rows are
    # re-set only where Gamma moved by more than the tolerance.
    act = LinkActuatorModel(kind="ideal", max_speed=0.5, stall_torque=1.0)
    m = prediction_model(cfg, DT, act)
    seen = []

    def hook(deltas):
        seen.append(np.array(deltas))
        return _hook(cfg)(deltas)

    mpc = MpcController(m, N, (1.0, 0.0, 0.0), WIDE, settings=TIGHT, link_gamma=hook)
    d0 = _delta_at(cfg, cfg.nominal_link - math.radians(20))
    mpc.step(np.array([0.0, 0.0, 0.0, 0.0, d0]), preview=PULSE)
    plan = mpc.last.xi[:, 4]
    mpc.step(np.array([0.0, 0.0, 0.0, 0.0, d0 + 1e-4]), preview=PULSE)
    assert np.all(seen[0] == d0)
    assert seen[1][0] == d0 + 1e-4
    assert np.array_equal(seen[1][1:], plan[2:N + 1])
    assert mpc.gamma_row_updates >= 1        # 20 deg off nominal: the first call re-sets
    last = seen[-1] if mpc.gamma_row_updates == 2 else seen[0]
    assert mpc.qp.link_gamma[0][0] == pytest.approx(_gamma(cfg, _alpha(cfg, last[0])),
                                                    rel=1e-12)


def _run(path, sets, overrides=None):
    scn, _, _ = load_scenario(path, sets)
    if overrides:
        scn = with_overrides(scn, overrides)
    _, trace, _ = runner.execute(scn)
    return trace


def test_bump_with_a_binding_speed_limit_never_clips(tmp_path):
    # C1 bump, linear model, the ideal link limited to 2 rad/s (binding: the unlimited
    # MPC moves the link at 3.3 rad/s): the planned link speed never exceeds the limit,
    # so the run's clip never acts (before this change: 50 of 2001 steps clipped, by up
    # to 0.082 rad/s), and the link's peak is within 2 rad/s.
    tr = _run("scenarios/bump-c1-mpc.yaml", [
        "model=linear", "duration_s=4", "controller.actuator=ideal",
        "controller.ideal_speed_limit_rad_s=2", "controller.mpc.input_weight=1e-6",
        "controller.mpc.on_overrun=count"])
    d = tr.diagnostics["mpc"]
    assert d["speed_clipped_steps"] == 0
    assert np.max(np.abs(tr.link_speed)) <= 2.0 * (1 + 1e-12)
    assert np.max(np.abs(tr.link_speed)) >= 2.0 * (1 - 1e-3)     # the limit binds
    assert "along the previous plan" in d["gamma"]


def test_servo_line_is_kept_on_the_highway():
    # The reduced MG996R (servo_ideal: its torque-speed line is the actuator's own
    # limit) under the MPC on 1 s of the thesis's C1 highway, linear, where the line
    # binds (before this change the run clipped 147 of 251 steps and the servo limited
    # its own speed for 0.22 s): neither acts now.
    # The pareto's MPC at 6.16 rad/s (studies.pareto.mpc_overrides, r3 = 0) with the
    # reduced servo in place of the ideal link.
    ov = mpc_overrides(6.16, 0.0, None)
    del ov["controller.ideal_speed_limit_rad_s"]
    tr = _run("scenarios/highway-c1.yaml", [], {
        "duration_s": 1.0, "timestep_s": 0.004, "controller.control_dt_s": 0.004,
        "seed": 0, "controller.state": "measured", "sensors": "ideal",
        "controller.actuator": "servo_ideal", **ov})
    d = tr.diagnostics["mpc"]
    assert d["speed_clipped_steps"] == 0
    assert d["time_actuator_speed_limited_s"] == 0.0
    assert np.max(np.abs(tr.link_speed)) > 6.0      # near its 6.16 rad/s: it binds
