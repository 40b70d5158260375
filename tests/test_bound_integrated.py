"""The offline bound with the integrated cost (control/qp_model.py, studies/bound.py):
an upper bound in the measure a fine-stepped run reports (issue 10, item 3 and "the
bound is at least every causal design's gain")."""

import json
import math

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.control.qp_model import ideal_link, integrated_mean_squares
from savgs_rig.results import metrics
from savgs_rig.scenario import ControllerSpec, load_scenario
from savgs_rig.studies.bound import BoundProblem, actuator_for

RANGE = (math.radians(20.0), math.radians(160.0))   # link case 1 (SPEC section 4)


@pytest.fixture(scope="module")
def c1():
    scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", ["model=linear"])
    return runner.configuration_for(scn), runner.road_for(scn)


def _problem(c1, cost, actuator=None, duration=4.0):
    cfg, road = c1
    return BoundProblem(cfg, road, duration=duration, step=0.004, k_eq_form="simple",
                        actuator=actuator or ideal_link(), link_range=RANGE, cost=cost)


def test_the_integrated_bound_is_the_limit_of_its_plan_measured_finer(c1):
    # The integrated measure is the held input's rms in the limit of a fine step: the
    # ideal link's plan replayed every 0.5 / 0.25 / 0.125 ms (BoundProblem.replay_at, the
    # held speed through the linear simulator's ZOH: an independent path) rises toward
    # it and stays under it (measured 4 s of the C1 bump: bound 95.146 %, replays
    # 94.948 / 95.068 / 95.115 %, at 62.5 us 95.135 %). Tolerances: under the bound by
    # at least -1e-6 points; the finest within 0.05 points of it.
    p = _problem(c1, "integrated")
    r = p.solve(0.0)
    assert r["ok"] and r["certified"]
    b = r["improvement_pct"]["body_acc"]
    fine = [p.replay_at(h)["body_acc"] for h in (0.0005, 0.00025, 0.000125)]
    assert fine[0] < fine[1] < fine[2] <= b + 1e-6
    assert b - fine[2] < 0.05
    assert 85.0 < b < 99.0     # not the sampled bound's +100 %: the samples are not cancelled


def test_the_integrated_bound_is_above_the_sampled_plans_own_integrated_measure(c1):
    # The sampled bound's plan is a plan of the same problem, so its integrated measure
    # (qp_model.integrated_mean_squares on its simulated trace) is at most the integrated
    # optimum (tolerance 1e-4 points: OSQP eps 1e-7). The sampled bound itself reports
    # +100.00 % on its samples (SPEC section 9), above either: a sampled figure, not the
    # runs' measure (measured: the sampled plan 90.08 %, the integrated optimum 95.15 %).
    s = _problem(c1, "sampled")
    rs = s.solve(0.0)
    sol, trace = s.last
    i = _problem(c1, "integrated")
    ri = i.solve(0.0)
    g0 = s.model.gamma0
    gam = np.asarray(s._gamma(s.link.angle(sol.xi[:, 4])), dtype=float)
    u = gam[:-1] * (g0 * sol.v / gam[:-1])
    x = np.column_stack([trace.strut_defl, trace.tyre_defl, trace.dz_s, trace.dz_u])
    ms = integrated_mean_squares(s.lm, s.step, x[:s.N], u, s.w)
    imp = metrics.improvement_pct(math.sqrt(ms[0]), i.passive_rms.body_acc)
    assert rs["improvement_pct"]["body_acc"] > 99.9
    assert imp <= ri["improvement_pct"]["body_acc"] + 1e-4
    assert imp < ri["improvement_pct"]["body_acc"] - 0.5      # the integrated plan differs


def test_the_integrated_tyre_rule_is_its_closed_form(c1):
    # BoundProblem.tyre_rule_at with the integrated sums (weak duality): with J1, T the
    # plan's integrated sums of y1^2 and x2^2 over the N steps and J1p, Tp the passive's,
    # the rule is 100 (1 - sqrt(max(J1 - r3 (Tp - T), 0) / J1p)); here from the rms the
    # bound reports in the same measure (rms^2 = sum / N). At r3 = 0 it is the plan's own
    # improvement; at r3 = 1e4 (the r3 term a fraction of J1 here) it lies above it.
    # Tolerance 1e-9 points (the same sums, rounding).
    p = _problem(c1, "integrated")
    for r3 in (0.0, 1e4):
        r = p.solve(r3)
        j1, t = r["rms"]["body_acc"] ** 2, r["rms"]["tyre_defl"] ** 2
        j1p, tp = p.passive_rms.body_acc ** 2, p.passive_rms.tyre_defl ** 2
        want = 100.0 * (1.0 - math.sqrt(max(j1 - r3 * (tp - t), 0.0) / j1p))
        assert r["body_acc_tyre_rule_pct"] == pytest.approx(want, abs=1e-9)
        if r3 == 0.0:
            assert want == pytest.approx(r["improvement_pct"]["body_acc"], abs=1e-9)
        else:
            assert 0.0 < r3 * (tp - t) < j1
            assert want > r["improvement_pct"]["body_acc"] + 0.1


def test_the_dc_preview_mpc_is_under_its_integrated_bound_and_within_90_percent(c1):
    # Issue 10: "the bound is at least every causal design's gain on the same road" and
    # the preview MPC "at least 90 % of the bound's gain": the thesis's DC motor, the
    # shipped C1 preview file's design (integrated cost) on the linear model with the
    # exact state, 4 s of the bump at a 0.5 ms step (a run's measure), against the
    # integrated bound on the same 4 s (dc_thesis). Measured: bound 95.15 %, MPC 94.73 %
    # (99.6 %). Tolerance: 0.05 points above the bound (the run's 0.5 ms samples against
    # the integrated measure, and OSQP's eps 1e-5 per call; measured margin 0.41).
    scn, _, _ = load_scenario("scenarios/bump-c1-preview.yaml", [
        "model=linear", "controller.actuator=dc_thesis", "controller.state=measured",
        "controller.estimator={}",
        "sensors=ideal", "timestep_s=0.0005", "duration_s=4.0",
        "controller.mpc.on_overrun=count"])
    assert scn.controller.mpc.cost == "integrated"
    _, act, _ = runner.execute(scn)
    _, pas, _ = runner.execute(scn.model_copy(update={"controller": ControllerSpec()}))
    gain = metrics.improvement_pct(metrics.rms_block(act).body_acc,
                                   metrics.rms_block(pas).body_acc)
    p = _problem(c1, "integrated", actuator_for("dc_thesis"))
    b = p.solve(0.0)["improvement_pct"]["body_acc"]
    assert gain <= b + 0.05
    assert gain >= 0.9 * b


def test_cli_bound_cost_follows_the_scenario_and_its_flag(tmp_path, capsys):
    # bound.json's "cost": the scenario's controller.mpc.cost unless --cost says (the
    # shipped preview file says integrated; the plain MPC file leaves it sampled).
    for scen, flag, want in (("bump-c1-preview", [], "integrated"),
                             ("bump-c1-mpc", [], "sampled"),
                             ("bump-c1-mpc", ["--cost", "integrated"], "integrated")):
        out = tmp_path / f"{scen}-{want}-{len(flag)}"
        rc = main(["bound", f"scenarios/{scen}.yaml", "--out", str(out),
                   "--set", "duration_s=4.0", *flag])
        assert rc == 0
        r = json.loads((out / "bound.json").read_text())
        assert r["cost"] == want
        assert ("integrated" in r["cost_terms"]) == (want == "integrated")
        # why the plan measured at the run's step differs, by cost (bound.replay_differs)
        text = capsys.readouterr().out
        why = {"integrated": "(the servo stepped on the link angle at the run's step; the "
                             "model holds Gamma at nominal in its droop, and its duty over "
                             "duty_hold_s (the rig's step, or the servo's sub-step where "
                             "null))",
               "sampled": "(the bound's cost sees its own steps only)"}
        assert why[want] in text and why[want][1:-1] in r["at_run_timestep"]["note"]
        assert f"cost {want}" in text
        # the exact servo (integrated cost) holds its duty over the rig's 0.125 ms step
        assert r["duty_hold_s"] == (0.000125 if want == "integrated" else None)
        assert r["actuator_kind"] == ("servo_exact" if want == "integrated" else
                                      "servo_torque")


def test_the_integrated_servo_replay_is_in_the_bounds_measure(c1):
    # verification.servo_replay_improvement_pct: the plan's commands through
    # hardware.hobby_servo at the bound's step, measured as the bound measures (review8:
    # it was the sampled rms against the integrated passive, 16.69 % against the bound's
    # 24.79 %). The replay's held stroke rate is the model's held mean speed, so in the
    # integrated measure it is the bound to the servo model's rounding (0.05 points, as
    # tests/test_bound.py allows the sampled one).
    from savgs_rig.studies.bound import HELD_SPEED_KINDS, actuator_for, replay_differs

    p = _problem(c1, "integrated", actuator_for("mg996r"))
    r = p.solve(0.0)
    rep = r["verification"]["servo_replay_improvement_pct"]
    assert rep["body_acc"] == pytest.approx(r["improvement_pct"]["body_acc"], abs=0.05)
    # why a replay at the run's step differs, by cost and kind
    assert "servo" in replay_differs("integrated", "servo_torque")
    for kind in HELD_SPEED_KINDS:
        assert "same held speed" in replay_differs("integrated", kind)
    assert replay_differs("sampled", "ideal") == replay_differs("sampled", "servo_torque")


@pytest.mark.parametrize("hold", [None, 0.000125])
def test_the_exact_servo_step_is_the_joint_system_integrated(hold):
    # qp_model servo_exact: one QP step of the joint linear plant and servo gear, the
    # duty's error mu - delta_j held over each of the servo's sub-steps (or over the
    # duty_hold given: the rig's 0.125 ms physics step), the link torque
    # continuous, against scipy's solve_ivp of the same ODE sub-step by sub-step (an
    # independent integrator, rtol 1e-11), and its integrated cost against Simpson on
    # solve_ivp's dense output. Tolerances 1e-7 relative (the integrator's).
    from scipy.integrate import simpson, solve_ivp

    from savgs_rig.control.qp_model import _prediction_model, gamma_slope, servo_exact_link
    from savgs_rig.hardware.hobby_servo import substeps
    from savgs_rig.model import plant
    from savgs_rig.vehicle.configuration import C1, G_ACC

    dt, act = 0.004, servo_exact_link(hold)
    m = _prediction_model(C1, dt, act, "simple")
    lm = plant.build_linear_model(C1)
    g0, K = lm.gamma, act.loop_gain
    slope = act.stall_torque / act.max_speed
    tc = act.reflected_inertia / slope
    c_u = g0 * lm.c_eq * g0
    t_x = np.array([-g0 * lm.k_eq, 0.0, -g0 * lm.c_eq, g0 * lm.c_eq,
                    C1.m_s * G_ACC * gamma_slope(C1)])
    rng = np.random.default_rng(4)
    z0 = rng.normal(size=6) * np.array([1e-3, 1e-4, 1e-2, 1e-2, 0.05, 0.5])
    mu, w = 0.03, 0.02
    n_sub, h = substeps(dt, K) if hold is None else (32, hold)
    z, ys, ts = z0.copy(), [], []
    for _ in range(n_sub):
        e = mu - z[4]

        def f(t, s, e=e):
            x, wg = s[:4], s[5]
            dT = t_x @ s[:5] + c_u * wg
            return np.concatenate([lm.A @ x + lm.B_u * g0 * wg + lm.B_w * w, [wg],
                                   [(K * e - wg - dT / slope) / tc]])
        sol = solve_ivp(f, (0.0, h), z, rtol=1e-11, atol=1e-14, dense_output=True)
        tt = np.linspace(0.0, h, 201)
        S = sol.sol(tt)
        ys.append(lm.C @ S[:4] + np.outer(lm.D * g0, S[5]))
        ts.append(tt)
        z = sol.y[:, -1]
    want = m.Phi @ z0 + m.G * mu + m.E * w
    assert z == pytest.approx(want, rel=1e-7, abs=1e-12)
    ms = sum(simpson(y ** 2, x=t, axis=1) for y, t in zip(ys, ts, strict=True)) / dt
    zz = np.concatenate([z0, [mu, w]])
    assert np.einsum("j,ijk,k->i", zz, m.Yg, zz) == pytest.approx(ms, rel=1e-7)


def test_the_exact_servo_bound_is_its_plan_replayed(c1):
    # bound with the integrated cost on the MG996R: the servo's model exact within each
    # step (run_bound's choice), read in the model's own measure. Its plan through
    # hardware.hobby_servo on the link angle every 0.125 ms (replay_at) is within 0.15
    # points of it (measured 4 s of the C1 bump: +22.78 % against +22.71 %), and it is
    # below the held-mean
    # model's integrated bound (+24.79 %), whose model holds the step's mean speed.
    from savgs_rig.studies.bound import actuator_for

    ex = _problem(c1, "integrated", actuator_for("mg996r", exact_servo=True))
    r = ex.solve(0.0)
    assert r["ok"] and r["certified"]
    b = r["improvement_pct"]["body_acc"]
    rep = ex.replay_at(0.000125, ex.last_upper[0])["body_acc"]
    held = _problem(c1, "integrated", actuator_for("mg996r")).solve(0.0)
    assert abs(b - rep) < 0.15, (b, rep)
    assert b < held["improvement_pct"]["body_acc"] - 1.0
    # review10: the tyre rule in the same measure (at r3 = 0 the improvement itself,
    # 1e-9), and the servo replay at the model's 0.25 ms duty hold, labelled (measured
    # +22.39 %, sampled every 0.25 ms)
    assert r["body_acc_tyre_rule_pct"] == pytest.approx(b, abs=1e-9)
    v = r["verification"]
    assert v["servo_replay_measure"] == "every 0.25 ms (the servo's sub-step)"
    assert abs(v["servo_replay_improvement_pct"]["body_acc"] - b) < 0.5


def test_the_exact_servo_models_rows_are_its_step():
    # servo_exact's other rows, by their definitions on its own step: the mean link
    # speed (delta_k+1 - delta_k) / dt = Cv xi + Dv mu (road left out: w = 0 here), the
    # torque Ct xi + Dt mu = t_x xi + c_u v, the sampled outputs C x + D Gamma0 w at the
    # step's start (no direct input: the gear's inertia), and the static droop, scales
    # and frame hold of the held-mean servo model (the same servo). Tolerance 1e-12.
    from savgs_rig.control.qp_model import (
        _prediction_model,
        hobby_servo_link,
        servo_exact_link,
    )
    from savgs_rig.model import plant
    from savgs_rig.studies.bound import actuator_for, replay_differs
    from savgs_rig.vehicle.configuration import C1

    dt = 0.004
    m = _prediction_model(C1, dt, servo_exact_link(), "simple")
    held = _prediction_model(C1, dt, hobby_servo_link(), "simple")
    lm = plant.build_linear_model(C1)
    rng = np.random.default_rng(8)
    xi = rng.normal(size=6) * m.scale_x
    mu = 0.02
    nxt = m.Phi @ xi + m.G * mu
    v = m.Cv @ xi + m.Dv * mu
    assert v == pytest.approx((nxt[4] - xi[4]) / dt, rel=1e-12)
    t_x = held.Ct - held.Tv * held.Cv            # the held model's torque without v
    assert m.Ct @ xi + m.Dt * mu == pytest.approx(t_x @ xi + m.Tv * v, rel=1e-12)
    assert m.Cy @ xi + m.Dy * mu == pytest.approx(lm.C @ xi[:4] + lm.D * lm.gamma * xi[5],
                                                  rel=1e-12)
    assert m.Dy.shape == (3,) and not m.Dy.any()
    assert (m.mu_offset, m.scale_mu, m.hold, m.dt, m.T0, m.Tv) == pytest.approx(
        (held.mu_offset, held.scale_mu, held.hold, held.dt, held.T0, held.Tv), rel=1e-15)
    assert np.array_equal(m.scale_x, held.scale_x)
    with pytest.raises(ValueError, match="torque-driven servo"):
        servo_exact_link(reflected_inertia=None)
    # the bound's other actuators, and its replay clauses word for word
    assert actuator_for("servo_ideal").kind == "ideal"
    assert actuator_for("ideal", 2.0).max_speed == 2.0
    assert actuator_for("ideal").max_speed == actuator_for("servo_ideal").max_speed
    assert actuator_for("dc_datasheet").kind == "dc_speed"
    assert replay_differs("integrated", "ideal") == (
        "the same held speed sampled at the run's step; the integrated measure is its limit")
    assert replay_differs("integrated", "servo_torque") == (
        "the bound's model holds each step's mean link speed; the servo's own motion "
        "within a step differs")


def test_the_exact_servo_holds_the_duty_over_the_rigs_step():
    # bound.duty_hold_for: the rig's servo updates its duty every physics step, so on
    # the multibody model the bound's exact servo holds it over timestep_s (when that
    # divides the QP step and is no longer than the servo model's 0.25 ms sub-step);
    # the linear model's Python servo holds it over its own sub-steps (None). A hold
    # that does not divide the step, or is not a positive time, is refused.
    from types import SimpleNamespace

    from savgs_rig.control.qp_model import _prediction_model, servo_exact_link
    from savgs_rig.studies.bound import duty_hold_for
    from savgs_rig.vehicle.configuration import C1

    def scn(model, dt):
        return SimpleNamespace(model=model, timestep_s=dt)

    assert duty_hold_for(scn("multibody", 0.000125), 0.004) == 0.000125
    assert duty_hold_for(scn("multibody", 0.00025), 0.004) == 0.00025
    assert duty_hold_for(scn("multibody", 0.0005), 0.004) is None      # longer than 0.25 ms
    assert duty_hold_for(scn("multibody", 0.00015), 0.004) is None     # does not divide
    assert duty_hold_for(scn("linear", 0.000125), 0.004) is None
    # a step off a divisor by 1e-6 relative (32 of them 4 ns off the 4 ms) does not divide
    assert duty_hold_for(scn("multibody", 0.000125 * (1 + 1e-6)), 0.004) is None
    # the bound's actuator takes the hold given
    from savgs_rig.studies.bound import actuator_for
    assert actuator_for("mg996r", exact_servo=True, duty_hold=0.000125).duty_hold == 0.000125
    assert actuator_for("mg996r", exact_servo=True).duty_hold is None
    # a hold of the whole step (one sub-step) is a hold; 1e-6 off a divisor is refused
    one = _prediction_model(C1, 0.004, servo_exact_link(0.004), "simple")
    assert one.Phi.shape == (6, 6) and np.all(np.isfinite(one.Phi))
    with pytest.raises(ValueError, match=r"does not divide the step 0.004 s"):
        _prediction_model(C1, 0.004, servo_exact_link(0.000125 * (1 + 1e-6)), "simple")
    # with the sampled cost the exact servo's model carries no Gram (its cost is the
    # samples'), with the integrated one its own
    from savgs_rig.control.qp_model import prediction_model
    assert prediction_model(C1, 0.004, servo_exact_link(), "simple", "sampled").Yg is None
    assert prediction_model(C1, 0.004, servo_exact_link(), "simple",
                            "integrated").Yg.shape == (3, 8, 8)
    # its name says it is exact; the first-order servo (reflected_inertia None) has no
    # torque-driven loop to make exact
    assert servo_exact_link().name.endswith(
        "; exact within each step (the joint sampled-data map)")
    with pytest.raises(ValueError, match=r"^servo_exact needs the torque-driven servo "
                                         r"\(a reflected inertia\)$"):
        servo_exact_link(reflected_inertia=None)
    with pytest.raises(ValueError, match=r"does not divide the step 0.004 s"):
        _prediction_model(C1, 0.004, servo_exact_link(0.0003), "simple")
    for bad in (0.0, -1e-4, float("nan")):
        with pytest.raises(ValueError, match=r"must be a positive time"):
            servo_exact_link(bad)
