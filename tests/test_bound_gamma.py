"""The offline bound with the link's limits at Gamma(alpha) (issue 10, item 3; studies/bound.py
``BoundProblem.solve``: the upper bound with the limits relaxed over the link's range,
``BoundProblem.plan``: the feasible plan; control/equivalent_link.py)."""

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from savgs_rig import runner
from savgs_rig.control.qp_model import hobby_servo_link, ideal_link
from savgs_rig.scenario import load_scenario
from savgs_rig.studies.bound import GAMMA_LIMIT_TOL, BoundProblem

RANGE = (math.radians(20.0), math.radians(160.0))   # link case 1 (SPEC section 4)
#: The C1 cam's bump starts at 3.03 s; the window below starts at 2.9 s.
WINDOW_START_S = 2.9


@pytest.fixture(scope="module")
def c1():
    scn, _, _ = load_scenario("scenarios/bump-c1.yaml", [])
    return runner.configuration_for(scn), runner.road_for(scn)


class _Shifted:
    """The C1 road from ``start`` on (a short problem holding the whole bump)."""

    def __init__(self, road, start):
        self.road, self.start = road, start

    def height(self, t):
        return self.road.height(np.asarray(t, dtype=float) + self.start)


@pytest.fixture(scope="module")
def window(c1):
    # 0.8 s of the C1 bump with the ideal link held to 2 rad/s (below the 2.9 rad/s
    # the bump asks at nominal Gamma): the speed limit binds while the link is 14 deg
    # from nominal, where Gamma is 3 % under nominal.
    cfg, road = c1
    p = BoundProblem(cfg, _Shifted(road, WINDOW_START_S), duration=0.8, step=0.004,
                     k_eq_form="simple", actuator=ideal_link(2.0), link_range=RANGE)
    return p, p.solve(0.0, feasible=True)


def test_converged_plan_keeps_the_links_limits_and_its_prediction(window):
    # The feasible plan's prediction against its simulation through Gamma(alpha)
    # (sim.linear with u = Gamma(alpha_k) times the link speed Gamma0 v / Gamma(alpha_k)):
    # the QP's own equality tolerance, bar 1e-3 relative (measured 2e-5). The upper
    # bound's plan breaks the link's limit at its own angles (not certified), so the
    # iteration from it took more than one pass, converged, and the plan keeps the
    # link's speed limit at each step's start angle within GAMMA_LIMIT_TOL; at the
    # step's end the link (the equivalent speed held over the step) may exceed it by
    # what Gamma changes over one step: bar 0.5 % of 2 rad/s (measured 0.19 %).
    p, r = window
    fp = r["feasible_plan"]
    it = fp["gamma_iteration"]
    assert r["ok"] and fp["ok"] and not r["certified"]
    assert it["converged"] and it["passes"] > 1
    assert it["limit_excess"][0] == r["relaxation"]["real_limit_excess_at_own_angles"]
    assert it["limit_excess"][0] > GAMMA_LIMIT_TOL and it["limit_excess"][-1] <= GAMMA_LIMIT_TOL
    v = fp["verification"]
    assert max(v["prediction_vs_simulation_max_rel_error"].values()) < 1e-3
    sol, trace = p.last
    start = np.abs(trace.link_speed[:-1])
    assert start.max() <= 2.0 + GAMMA_LIMIT_TOL
    assert v["link_speed_excess_rad_s"] <= GAMMA_LIMIT_TOL
    assert v["link_speed_step_end_peak_rad_s"] < 2.0 * 1.005
    # the upper bound's plan runs the link faster than it can turn there (the speed
    # relaxed to 2 max Gamma/Gamma0 = 2.006 rad/s equivalent, 14 deg from nominal where
    # Gamma is 3 % under nominal) and is better than the feasible plan
    assert r["link"]["speed_peak_rad_s"] > 2.0 * 1.01
    assert r["improvement_pct"]["body_acc"] > fp["improvement_pct"]["body_acc"]


def test_fixed_point_against_an_independent_nonlinear_solver(window):
    # Independent formulation: the same problem with the link's exact nonlinear limit
    # |v_k| <= w0 Gamma(alpha(delta_k)) / Gamma0 (no linearisation, no iteration), the
    # plan condensed to the speeds alone, solved by scipy's SLSQP from zero and from the
    # fixed point (convex: the same optimum from both). The fixed point is feasible, so
    # its cost is at least SLSQP's optimum; it is not a KKT point (the frozen limits miss
    # their slope in delta), and is within 0.5 % of the optimum's cost (measured 0.25 %,
    # 0.03 points of body acceleration). Tolerance 1e-6 relative between SLSQP's runs.
    p, r = window
    m, N, n = p.model, p.N, p.model.n

    def traj(v, w):
        xi = np.zeros((N + 1, n))
        for k in range(N):
            xi[k + 1] = m.step(xi[k], v[k], w[k])
        return xi

    zero = np.zeros(N)
    X0 = traj(zero, p.w)
    B = np.stack([traj(np.eye(N)[j], zero) for j in range(N)], axis=-1)
    Y = np.einsum("i,kij->kj", m.Cy[0], B[:-1]) + m.Dy[0] * np.eye(N)
    y0 = X0[:-1] @ m.Cy[0]
    Bd, d0 = B[:-1, 4, :], X0[:-1, 4]
    scale = 1.0 / (N * p.passive_rms.body_acc ** 2)
    lo, hi = p.delta_range
    w0, g0 = 2.0, m.gamma0

    def cost(v):
        return scale * float(np.sum((Y @ v + y0) ** 2))

    def cons(v):
        d = Bd @ v + d0
        rr = p.link.gamma(d)[0] / g0
        return np.concatenate([w0 * rr - v, w0 * rr + v, d - lo, hi - d])

    def jac(v):
        g, sl = p.link.gamma(Bd @ v + d0)
        dr = (w0 * sl / g)[:, None] * Bd          # d(w0 r)/dv, dr/d delta = Gamma'/Gamma
        eye = np.eye(N)
        return np.vstack([dr - eye, dr + eye, Bd, -Bd])

    def solve(v0):
        res = minimize(cost, v0, jac=lambda v: 2 * scale * Y.T @ (Y @ v + y0),
                       constraints=[{"type": "ineq", "fun": cons, "jac": jac}],
                       method="SLSQP", options={"maxiter": 500, "ftol": 1e-14})
        assert cons(res.x).min() > -1e-9
        return res.fun

    sol, _ = p.last
    fixed = cost(sol.v)
    assert cons(sol.v).min() > -GAMMA_LIMIT_TOL
    best = solve(sol.v)
    assert solve(zero) == pytest.approx(best, rel=1e-6)
    assert best <= fixed
    assert fixed <= best * 1.005
    # The upper bound (the relaxed QP's optimum) is at most the optimum's cost: the
    # relaxed set holds the real one. Tolerance: OSQP's eps 1e-7 on a cost of order 1
    # (measured: the relaxed cost 5.7 % under SLSQP's, the body acceleration 0.65
    # points better than the fixed point's).
    upper, _ = p.last_upper
    assert cost(upper.v) <= best * (1.0 + 1e-6)
    assert r["improvement_pct"]["body_acc"] >= r["feasible_plan"]["improvement_pct"]["body_acc"]


def test_a_link_near_nominal_is_certified(c1):
    # The MG996R on the C1 bump: the link moves 2.6 deg and no Gamma-dependent limit
    # binds (slack 0.89 rad/s or more), so the upper bound's plan (the limits relaxed
    # over the range) keeps the real limits at its own angles: certified, and the
    # feasible plan is that plan, one pass, the same numbers (the relaxed problem's
    # optimum is feasible for the real problem, hence its optimum).
    cfg, road = c1
    p = BoundProblem(cfg, road, duration=8.0, step=0.004, k_eq_form="simple",
                     actuator=hobby_servo_link(), link_range=RANGE)
    r = p.solve(0.0, feasible=True)
    fp = r["feasible_plan"]
    assert r["ok"] and r["certified"] and fp["ok"]
    assert fp["gamma_iteration"]["passes"] == 1
    assert r["relaxation"]["real_limit_excess_at_own_angles"] <= GAMMA_LIMIT_TOL
    assert fp["improvement_pct"] == r["improvement_pct"]
