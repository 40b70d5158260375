"""Fast checks of the equivalent link coordinate and the QP's link-limit slack (the bound's
Gamma(alpha) iteration; control/equivalent_link.py, HorizonQP.link_limit_slack) and of the
upper bound's relaxed limits (HorizonQP.set_link_relaxed, EquivalentLink.gamma_range).
Fast: in mutmut's test selection."""

import math

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.control.equivalent_link import EquivalentLink
from savgs_rig.control.qp_model import ideal_link
from savgs_rig.scenario import load_scenario

RANGE = (math.radians(20.0), math.radians(160.0))   # link case 1 (SPEC section 4)


@pytest.fixture(scope="module")
def c1():
    scn, _, _ = load_scenario("scenarios/bump-c1.yaml", [])
    return runner.configuration_for(scn), runner.road_for(scn)


def test_r_is_concave_in_the_equivalent_coordinate(c1):
    # The ideal link's limit |v| <= w0 r(delta), r = Gamma(alpha(delta)) / Gamma0, is a
    # convex set where r is concave: then the bound's problem is convex and a local
    # optimum is global (what the SLSQP check below relies on). Second differences on
    # 2001 points over case 1's range: all negative (measured -0.97 .. -30 1/rad^2).
    cfg, _ = c1
    g0 = float(np.asarray(EquivalentLink(cfg, RANGE, 1.0).gamma(0.0)[0]))
    link = EquivalentLink(cfg, RANGE, g0)
    d = np.linspace(*link.delta_range, 2001)
    r = link.gamma(d)[0] / g0
    assert np.all(np.diff(r, 2) < 0.0)
    # the range is exact in the equivalent coordinate: its ends map back to 20, 160 deg
    assert link.angle(np.array(link.delta_range)) == pytest.approx(RANGE, abs=1e-12)


def test_equivalent_link_is_the_stroke_over_gamma0(c1):
    # Closed form: delta = s(alpha) / Gamma0 with s the quadrature of Gamma from the
    # nominal angle (kinematics.gamma, trapezoid on 20 001 points: error ~1e-10 rad);
    # angle() inverts it (the 4001-point table's linear interpolation: bar 1e-6 rad,
    # measured 3e-8); gamma() gives Gamma and its slope at that angle (the Gamma
    # table at the inverted angle: bar 1e-6 relative against kinematics.gamma, the
    # inverse's error times Gamma'/Gamma <= 1 1/rad, measured 7e-8; the slope against
    # a central difference, bar 1e-4 relative).
    from savgs_rig.vehicle import kinematics as kin

    cfg, _ = c1
    a_eq, nom = cfg.alpha_la_eq, cfg.nominal_link
    g0 = float(kin.gamma(cfg, a_eq, nom))
    link = EquivalentLink(cfg, RANGE, g0)
    for a in (math.radians(40.0), nom - 0.3, nom + 0.1, math.radians(150.0)):
        x = np.linspace(nom, a, 20001)
        g = np.array([kin.gamma(cfg, a_eq, v) for v in x])
        s = float(np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(x)))
        d = link.equivalent(a)
        assert d == pytest.approx(s / g0, abs=1e-9)
        assert link.angle(d) == pytest.approx(a, abs=1e-6)
        gg, sl = link.gamma(np.array([d]))
        assert gg[0] == pytest.approx(float(kin.gamma(cfg, a_eq, a)), rel=1e-6)
        h = 1e-5
        fd = (kin.gamma(cfg, a_eq, a + h) - kin.gamma(cfg, a_eq, a - h)) / (2 * h)
        assert sl[0] == pytest.approx(float(fd), rel=1e-4)
    assert link.equivalent(nom) == 0.0
    assert link.delta_range == pytest.approx((link.equivalent(RANGE[0]),
                                              link.equivalent(RANGE[1])), abs=1e-12)
    assert isinstance(link.angle(0.1), float)          # a scalar in, a float out
    # another nominal angle: its own equivalent coordinate is 0 there (s from it)
    other = EquivalentLink(cfg, RANGE, g0, nominal=nom + 0.1)
    assert other.nominal == nom + 0.1
    assert other.equivalent(nom + 0.1) == pytest.approx(0.0, abs=1e-15)
    assert other.angle(0.0) == pytest.approx(nom + 0.1, abs=1e-6)
    with pytest.raises(ValueError, match="^the actuator stroke is not monotonic"):
        EquivalentLink(cfg, (math.radians(20.0), math.radians(200.0)), g0)


def test_link_limit_slack_is_the_rows_distance_to_their_bounds(c1):
    # Closed form on the ideal link (speed rows only: v_k = mu_k): slack_k =
    # w0 r_k - |v_k| with r_k = Gamma_k / Gamma0 as set_link_gamma set it; negative
    # where the speed exceeds its limit. Tolerance 1e-12 (arithmetic).
    from savgs_rig.control.horizon_qp import HorizonQP
    from savgs_rig.control.qp_model import prediction_model

    cfg, _ = c1
    m = prediction_model(cfg, 0.004, ideal_link(2.0))
    qp = HorizonQP(m, 5, (1.0, 0.0, 0.0), (-1.0, 1.0))
    g = m.gamma0 * np.array([1.0, 0.9, 0.8, 1.0, 0.5])
    qp.set_link_gamma(g, np.zeros(5), np.zeros(5))
    v = np.array([0.5, -1.9, 1.7, -2.0, 1.2])
    z = np.zeros(qp.nz)
    z[qp.nx:qp.nx + qp.F] = v / m.scale_mu
    slack = qp.link_limit_slack(z)
    assert slack == pytest.approx(2.0 * g / m.gamma0 - np.abs(v), abs=1e-12)
    assert slack[-1] < 0 < slack[0]


def test_link_limit_slack_covers_the_torque_rows(c1):
    # With a torque-speed line (the DC motor's QP) the slack covers the speed rows,
    # the line and the stall torque: 3 N rows, each min(u - A z, A z - l) of its row
    # (recomputed here from A and the bounds; tolerance 1e-12).
    from savgs_rig.control.horizon_qp import HorizonQP
    from savgs_rig.control.qp_model import dc_motor_link, prediction_model
    from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo

    cfg, _ = c1
    m = prediction_model(cfg, 0.004, dc_motor_link(DcMotorServo(DC_MOTORS["thesis"])))
    N = 4
    qp = HorizonQP(m, N, (1.0, 0.0, 0.0), (-1.0, 1.0))
    assert qp.has_torque_rows
    z = np.random.default_rng(2).normal(size=qp.nz)
    slack = qp.link_limit_slack(z)
    assert slack.shape == (3 * N,)
    rows = qp.A[qp.n_eq:qp.n_eq + 3 * N] @ z
    want = np.minimum(qp.u_ineq[:3 * N] - rows, rows - qp.l_ineq[:3 * N])
    assert slack == pytest.approx(want, abs=1e-12)


def _servo_and_dc():
    from savgs_rig.control.qp_model import dc_motor_link, hobby_servo_link
    from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo

    return {"mg996r": hobby_servo_link(),
            "dc_thesis": dc_motor_link(DcMotorServo(DC_MOTORS["thesis"]))}


def test_gamma_range_is_gammas_extremes_over_the_range(c1):
    # Independent: kinematics.gamma (not the table) on 2801 points of case 1's range:
    # the least Gamma at the range's 20 deg end, 0.310 of nominal, the largest 1.0032 at
    # 94.6 deg (measured); gamma_range agrees to 1e-6 relative (the table's error) and
    # its angles to 0.1 deg (Gamma is flat at its maximum).
    from savgs_rig.vehicle import kinematics as kin

    cfg, _ = c1
    g0 = float(kin.gamma(cfg, cfg.alpha_la_eq, cfg.nominal_link))
    link = EquivalentLink(cfg, RANGE, g0)
    r_min, r_max, a_min, a_max = link.gamma_range()
    grid = np.linspace(*RANGE, 2801)
    r = np.array([kin.gamma(cfg, cfg.alpha_la_eq, a) for a in grid]) / g0
    assert r_min == pytest.approx(r.min(), rel=1e-6)
    assert r_max == pytest.approx(r.max(), rel=1e-6)
    assert a_min == pytest.approx(RANGE[0], abs=1e-12)
    assert a_max == pytest.approx(grid[np.argmax(r)], abs=math.radians(0.1))
    assert 0.30 < r_min < 0.32 and 1.003 < r_max < 1.004
    # a narrower range: its ends and interior
    lo, hi, _, a_hi = EquivalentLink(cfg, (cfg.nominal_link - 0.1, cfg.nominal_link + 0.3),
                                     g0).gamma_range()
    inner = np.array([kin.gamma(cfg, cfg.alpha_la_eq, a) for a in
                      np.linspace(cfg.nominal_link - 0.1, cfg.nominal_link + 0.3, 801)]) / g0
    assert lo == pytest.approx(inner.min(), rel=1e-6)
    assert hi == pytest.approx(inner.max(), rel=1e-6)
    assert a_hi == pytest.approx(a_max, abs=math.radians(0.1))


@pytest.mark.parametrize("name", ["mg996r", "dc_thesis"])
def test_relaxed_rows_in_closed_form(c1, name):
    # set_link_relaxed's bounds from its notes: speed +-w0 r_max; the torque rows at
    # r_min with Gamma' = 0 (the rows of set_link_gamma at Gamma0 r_min, slope 0,
    # delta 0); the stall torque +-Ts - T0 (T0 = m_s g Gamma0 r_min); the line
    # +-W - (w0/Ts) T0, W = w0 r_max / r_min (review5: the speed row |v| <= w0 r bounds
    # v + k r_min^2 tau by w0 r_max where tau < 0; the earlier W = w0 (2 r_max -
    # r_min^2/r_max) / r_min held too but 1.9x looser on case 1). At r_min = r_max = 1
    # every row and bound is the nominal one (Gamma' = 0). Tolerance 1e-12 relative.
    from savgs_rig.control.horizon_qp import HorizonQP
    from savgs_rig.control.qp_model import prediction_model

    cfg, _ = c1
    act = _servo_and_dc()[name]
    m = prediction_model(cfg, 0.004, act)
    N = 4
    r_min, r_max = 0.4, 1.02
    qp = HorizonQP(m, N, (1.0, 0.0, 0.0), (-1.0, 1.0))
    ref = HorizonQP(m, N, (1.0, 0.0, 0.0), (-1.0, 1.0))
    zero = np.zeros(N)
    ref.set_link_gamma(np.full(N, r_min * m.gamma0), zero, zero)
    qp.set_link_relaxed(r_min, r_max)
    w0, ts = act.max_speed, act.stall_torque
    t0 = m.T0 * r_min
    wide = w0 * r_max / r_min
    assert qp.u_ineq[:N] == pytest.approx(np.full(N, w0 * r_max), rel=1e-12)
    assert qp.l_ineq[:N] == pytest.approx(np.full(N, -w0 * r_max), rel=1e-12)
    assert qp.u_ineq[N:2 * N] == pytest.approx(np.full(N, wide - w0 / ts * t0), rel=1e-12)
    assert qp.l_ineq[N:2 * N] == pytest.approx(np.full(N, -wide - w0 / ts * t0), rel=1e-12)
    assert qp.u_ineq[2 * N:3 * N] == pytest.approx(np.full(N, ts - t0), rel=1e-12)
    assert qp.l_ineq[2 * N:3 * N] == pytest.approx(np.full(N, -ts - t0), rel=1e-12)
    assert (qp.A != ref.A).nnz == 0
    one = HorizonQP(m, N, (1.0, 0.0, 0.0), (-1.0, 1.0))
    one.set_link_relaxed(1.0, 1.0)
    nom = HorizonQP(m, N, (1.0, 0.0, 0.0), (-1.0, 1.0))
    nom.set_link_gamma(np.full(N, m.gamma0), zero, zero)
    assert one.u_ineq == pytest.approx(nom.u_ineq, rel=1e-12)
    assert one.l_ineq == pytest.approx(nom.l_ineq, rel=1e-12)
    with pytest.raises(ValueError, match="r_min <= 1 <= r_max"):
        qp.set_link_relaxed(1.1, 1.2)
    with pytest.raises(ValueError, match="r_min <= 1 <= r_max"):
        qp.set_link_relaxed(0.0, 1.2)
    with pytest.raises(ValueError, match="r_min <= 1 <= r_max"):
        qp.set_link_relaxed(0.5, 0.9)
    margin = HorizonQP(m, N, (1.0, 0.0, 0.0), (-1.0, 1.0), speed_margin=(0.0, 0.01))
    with pytest.raises(ValueError, match="^the relaxed link limits need zero speed margins$"):
        margin.set_link_relaxed(0.5, 1.1)


@pytest.mark.parametrize("name", ["mg996r", "dc_thesis"])
def test_the_relaxed_limits_hold_every_angles_limits(c1, name):
    # The relaxation against the limits at each angle of the range (set_link_gamma,
    # evaluated at the angle itself): random plans' steps that keep the speed, the
    # torque-speed line and the stall torque at a random angle of case 1's range keep
    # the relaxed rows (to 1e-9: rounding). The plans' scale runs from far inside the
    # limits to mostly outside, so that some steps sit on a real limit.
    from savgs_rig.control.horizon_qp import HorizonQP
    from savgs_rig.control.qp_model import prediction_model

    cfg, _ = c1
    act = _servo_and_dc()[name]
    m = prediction_model(cfg, 0.004, act)
    link = EquivalentLink(cfg, RANGE, m.gamma0)
    r_min, r_max, _, _ = link.gamma_range()
    rng = np.random.default_rng(3)
    N = 50
    qp = HorizonQP(m, N, (1.0, 0.0, 0.0), link.delta_range)
    assert qp.has_torque_rows
    n = qp.n
    kept, closest = 0, np.inf
    cols = np.arange(N) * n + 4
    for c in np.geomspace(0.01, 100.0, 200):
        alpha = rng.uniform(*RANGE, N)
        delta = np.array([link.equivalent(a) for a in alpha])
        z = rng.normal(0.0, c, qp.nz)
        z[cols] = delta / qp.model.scale_x[4]
        g, slope = link.gamma(delta)
        qp.set_link_gamma(g, slope, delta)
        real = qp.link_limit_slack(z).reshape(3, N)
        ok = (real >= 0.0).all(axis=0)
        qp.set_link_relaxed(r_min, r_max)
        relaxed = qp.link_limit_slack(z).reshape(3, N)
        assert (relaxed[:, ok] >= -1e-9).all()
        kept += int(ok.sum())
        closest = min(closest, float(real[:, ok].min()) if ok.any() else np.inf)
    # the check saw feasible steps, some within a thousandth of w0 of a real limit
    # (measured: 4154 steps and 8.7e-4 for the MG996R, 9643 and 0.04 for the DC motor)
    assert kept > 500 and closest < 1e-3 * act.max_speed
