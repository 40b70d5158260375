"""The receding-horizon controller (issue 10, items 1 and 4): LQR limit, bounds, faults."""

import math

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.control.mpc import MpcController
from savgs_rig.control.qp_model import ideal_link, prediction_model
from savgs_rig.model import plant
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.linear import discretise_extended

DT = 0.004
TIGHT = dict(eps_abs=1e-10, eps_rel=1e-10, max_iter=100_000, polishing=True, verbose=False)
RANGE = (-math.radians(70), math.radians(70))


@pytest.fixture(scope="module")
def c1():
    scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", ["model=linear"])
    return runner.configuration_for(scn), runner.road_for(scn)


def _closed_loop(cfg, road, mpc, n):
    """The linear model (sim.linear's exact ZOH) with the MPC's link speed, u = Gamma0 v."""
    lm = plant.build_linear_model(cfg)
    Ad, Bu, Bw = discretise_extended(lm, DT)
    t = np.arange(n + 1) * DT
    w = np.diff(road.height(t)) / DT
    s, d = np.zeros(6), 0.0
    acc, V = np.empty(n), np.empty(n)
    for k in range(n):
        v = 0.0 if mpc is None else mpc.step(np.concatenate([s[:4], [d]]))
        V[k], acc[k] = v, lm.A[2] @ s[:4] + lm.B_u[2] * lm.gamma * v
        s = Ad @ s + Bu * lm.gamma * v + Bw * w[k]
        d += DT * v
    return acc, V


def test_unconstrained_mpc_is_the_infinite_horizon_lqr(c1):
    # Closed form: a finite horizon with the discrete Riccati terminal cost gives the
    # infinite-horizon LQR's first move when no constraint is active (small states).
    # Tolerance 1e-8 relative (OSQP at eps 1e-10 with polishing).
    cfg, _ = c1
    m = prediction_model(cfg, DT, ideal_link())
    mpc = MpcController(m, 50, (1.0, 1.0, 1.0), RANGE, settings=TIGHT)
    rng = np.random.default_rng(1)
    for _ in range(3):
        xi = rng.normal(size=5) * m.scale_x * 1e-2
        assert mpc.step(xi) == pytest.approx(mpc.lqr(xi), rel=1e-8)
    assert not mpc.fallbacks
    # the LQR of that cost is stable (discrete closed-loop spectral radius < 1)
    s = mpc.scaled_model
    assert np.max(np.abs(np.linalg.eigvals(s.Phi - np.outer(s.G, mpc.K)))) < 1.0


def test_closed_loop_respects_an_active_speed_bound(c1):
    # With |v| <= 0.3 rad/s (the unconstrained loop peaks near 3.1 rad/s on this bump)
    # the applied speed never exceeds the bound (tolerance 1e-4 rad/s: OSQP eps 1e-5)
    # and reaches it; comfort still improves on passive.
    cfg, road = c1
    m = prediction_model(cfg, DT, ideal_link(0.3))
    mpc = MpcController(m, 100, (1.0, 0.0, 0.0), RANGE)
    n = 1000                                     # 4 s: the bump is at 3.0-3.5 s
    acc, V = _closed_loop(cfg, road, mpc, n)
    passive, _ = _closed_loop(cfg, road, None, n)
    assert np.max(np.abs(V)) <= 0.3 + 1e-4
    assert np.max(np.abs(V)) > 0.3 - 1e-3
    assert np.sqrt(np.mean(acc ** 2)) < 0.95 * np.sqrt(np.mean(passive ** 2))
    d = mpc.diagnostics()
    assert d["calls"] == n and d["fallback_share"] == 0.0
    assert d["solve_s_mean"] > 0.0


def test_solver_faults_fall_back_and_are_counted(c1):
    # A solve that stops at the iteration limit is not used. The LQR's move here is
    # beyond the 0.5 rad/s bound (the state is large), so the previous plan shifted
    # is applied while there is one (its moves keep the bound); without a plan, the LQR
    # clipped to the bound. Each counted with its reason. (The LQR comes first when it
    # keeps the limits: control/mpc.py's notes; the order changed for the measured
    # overrun cascade, notes/bound-mpc.md.)
    cfg, _ = c1
    m = prediction_model(cfg, DT, ideal_link(0.5))
    mpc = MpcController(m, 50, (1.0, 0.0, 0.0), RANGE, settings=TIGHT)
    xi = np.array([1e-3, 0.0, 0.05, 0.0, 0.0])    # large enough to hit the bound
    first = mpc.step(xi)
    plan = mpc._plan.copy()
    assert abs(mpc.lqr(xi)) > 0.5
    mpc.qp._solver.update_settings(max_iter=1)
    assert mpc.step(xi) == pytest.approx(plan[0])
    assert mpc.step(xi) == pytest.approx(plan[1])
    reasons = dict(mpc.fallbacks)
    assert sum(reasons.values()) == 2
    assert all("previous plan shifted" in r and "maximum iterations" in r for r in reasons)
    fresh = MpcController(m, 50, (1.0, 0.0, 0.0), RANGE,
                          settings=dict(TIGHT, max_iter=1))
    v = fresh.step(xi)
    # the bound less the QP's speed margin (2 x eps 1e-10, abs and rel): 1e-9 relative
    assert v == pytest.approx(np.clip(fresh.lqr(xi), -0.5, 0.5), rel=1e-9)
    assert list(fresh.fallbacks) == ["maximum iterations reached: LQR clipped"]
    assert abs(first) <= 0.5 + 1e-6
