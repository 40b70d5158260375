"""Fast checks of the equivalent link coordinate and the QP's link-limit slack (the bound's
Gamma(alpha) iteration; control/equivalent_link.py, HorizonQP.link_limit_slack). Fast: in
mutmut's test selection."""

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
