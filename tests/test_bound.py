"""The QP prediction model and the offline bound (issue 10, item 3; SPEC section 9)."""

import json
import math

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.control.horizon_qp import HorizonQP
from savgs_rig.control.qp_model import (
    dc_motor_link,
    hobby_servo_link,
    ideal_link,
    prediction_model,
)
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R
from savgs_rig.model import plant
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.linear import discretise_extended
from savgs_rig.studies.bound import BoundProblem, choose_r3

RANGE = (math.radians(20.0), math.radians(160.0))   # link case 1 (SPEC section 4)


@pytest.fixture(scope="module")
def c1():
    scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", ["model=linear"])
    return runner.configuration_for(scn), runner.road_for(scn)


@pytest.fixture(scope="module")
def ideal_bound(c1):
    cfg, road = c1
    p = BoundProblem(cfg, road, duration=8.0, step=0.004, k_eq_form="simple",
                     actuator=ideal_link(), link_range=RANGE)
    return p, p.solve(0.0)


def test_ideal_step_is_the_linear_simulators_zoh(c1):
    # Closed form: with u = Gamma0 v held over the step, the QP model's plant rows are
    # sim.linear's exact ZOH (the same matrix exponential), and delta integrates v.
    cfg, _ = c1
    dt = 0.004
    m = prediction_model(cfg, dt, ideal_link())
    lm = plant.build_linear_model(cfg)
    Ad, Bu, Bw = discretise_extended(lm, dt)
    rng = np.random.default_rng(0)
    xi, v, w = rng.normal(size=5) * m.scale_x, 0.7, 0.01
    s = Ad[:4, :4] @ xi[:4] + Bu[:4] * lm.gamma * v + Bw[:4] * w
    nxt = m.step(xi, v, w)
    assert np.allclose(nxt[:4], s, rtol=1e-12, atol=1e-15)
    assert nxt[4] == pytest.approx(xi[4] + dt * v, rel=1e-14)


def test_servo_model_is_the_hobby_servo_without_deadband_and_backlash(c1):
    # Independent model: hardware/hobby_servo.py with no deadband, backlash or gear
    # friction (nonlinear: bound.LEAVES_OUT) but with its rotor inertia (9e-4 kg m^2)
    # and the link's load, fed the QP model's own load torque T0 + Ct xi + Dt mu and
    # position commands mu + mu_offset (the static droop) well inside the torque-speed
    # line, from a state off equilibrium and with road input: the QP's servo_torque
    # model (the same sub-steps, integrated as the servo integrates them) follows it to
    # rounding. Tolerance 1e-12 rad on the angle (measured 8e-16) and 1e-9 rad/s on the
    # gear and mean link speeds (measured 2e-13; the speed is a difference over 4 ms).
    cfg, _ = c1
    dt = 0.004
    m = prediction_model(cfg, dt, hobby_servo_link())
    assert m.actuator.kind == "servo_torque" and m.n == 6
    servo = HobbyServoMG996R(deadband=0.0, backlash=0.0, gear_friction=0.0,
                             start=cfg.nominal_link)
    rng = np.random.default_rng(1)
    xi = np.zeros(6)
    xi[:4] = 0.3 * rng.normal(size=4) * m.scale_x[:4]
    cmds = 0.004 * np.sin(np.arange(100) * 0.3)
    for k in range(100):
        mu = cmds[(k // m.hold) * m.hold]   # held over 20 ms frames as the servo latches
        torque = m.T0 + m.Ct @ xi + m.Dt * mu
        angle, speed = servo.step(cfg.nominal_link + mu + m.mu_offset, 0.0, torque, dt)
        v = m.Cv @ xi + m.Dv * mu
        xi = m.step(xi, mu, 0.01 * math.sin(0.2 * k))
        assert angle - cfg.nominal_link == pytest.approx(xi[4], abs=1e-12)
        assert speed == pytest.approx(v, abs=1e-9)
        assert servo.motor_speed == pytest.approx(xi[5], abs=1e-9)
    # The static droop: T0 / (T_s K / w0) = 0.03125 / 29.9 N m/rad = 1.04 mrad (the
    # datasheet's 0.922 N m, 6.16 rad/s as SPEC 10 rounds them; K 200 1/s). Tolerance
    # 1e-3 relative: the rounding of those two figures.
    assert m.mu_offset == pytest.approx(m.T0 / (0.922 * 200.0 / 6.16), rel=1e-3)


def test_servo_sub_steps_converge_to_the_continuous_loop(c1):
    # Closed form: the servo's loop J w' = (T_s K / w0)(mu - delta) - (T_s / w0) w - dT is
    # linear; its exact discretisation over 4 ms is expm of the augmented matrix. The
    # sub-step map (duty held over each sub-step) converges to it at first order in h:
    # the error falls by about 2 per halving of h (ratios 1.9-2.1 asserted), and the
    # servo's own 16 sub-steps (0.25 ms) are within 5 % of the exact step's entries
    # (measured: the error decay exp(-K dt) 0.449 against the sub-steps' 0.440 of the
    # first-order limit is 2 %).
    import scipy.linalg as sla

    from savgs_rig.control.qp_model import servo_step_map

    act = hobby_servo_link()
    dt = 0.004
    K, w0, ts, J = act.loop_gain, act.max_speed, act.stall_torque, act.reflected_inertia
    c = ts / w0
    Ac = np.array([[0.0, 1.0], [-K * c / J, -c / J]])
    Bc = np.array([[0.0, 0.0], [K * c / J, -1.0 / J]])
    M = sla.expm(np.block([[Ac, Bc], [np.zeros((2, 4))]]) * dt)
    exact_A, exact_B = M[:2, :2], M[:2, 2:]
    errs = []
    for n in (16, 32, 64, 128, 256):
        A, B = servo_step_map(act, dt, n_sub=n)
        errs.append(max(np.abs(A - exact_A).max() / np.abs(exact_A).max(),
                        np.abs(B - exact_B).max() / np.abs(exact_B).max()))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 1.9) & (ratios < 2.1))
    assert errs[0] < 0.05


def test_bound_reproduces_spec_section_9(ideal_bound):
    # SPEC section 9 (C1 bump, linear model, 4 ms over 8 s, |v| <= 6.16 rad/s, +-70 deg,
    # OSQP): comfort +98.5..+100 %, strut deflection +91 %, tyre +52..+68 %, link peaks
    # near 3.1 rad/s and 25 deg. Tolerances: the SPEC's ranges; +-2 % on the strut,
    # +-0.3 rad/s and +-3 deg on the peaks (the SPEC says "near").
    _, r = ideal_bound
    assert r["ok"] and r["status"] == "solved"
    imp = r["improvement_pct"]
    assert 98.5 <= imp["body_acc"] <= 100.0
    assert imp["strut_defl"] == pytest.approx(91.0, abs=2.0)
    assert 52.0 <= imp["tyre_defl"] <= 68.0
    assert r["link"]["speed_peak_rad_s"] == pytest.approx(3.1, abs=0.3)
    assert r["link"]["angle_peak_from_nominal_deg"] == pytest.approx(25.0, abs=3.0)
    # The QP's prediction agrees with the independent simulation of its input.
    errs = r["verification"]["prediction_vs_simulation_max_rel_error"]
    assert max(errs.values()) < 1e-3


def test_bound_respects_a_binding_speed_limit(c1):
    # With a 2 rad/s limit (below the unconstrained 3.0 rad/s peak) the feasible plan never
    # exceeds it (tolerance: OSQP's eps 1e-7 in rad/s units; the equivalent speed v held
    # to 2 Gamma(alpha_k)/Gamma0 <= 2) and comfort falls; the upper bound (the speed
    # relaxed to 2 max Gamma/Gamma0) is at least the feasible plan's comfort. 4 s hold
    # the bump (3.0-3.5 s); OSQP needs about 25 000 iterations here.
    cfg, road = c1
    p = BoundProblem(cfg, road, duration=4.0, step=0.004, k_eq_form="simple",
                     actuator=ideal_link(2.0), link_range=RANGE)
    r = p.solve(0.0, feasible=True)
    fp = r["feasible_plan"]
    sol, trace = p.last
    assert r["ok"] and fp["ok"] and not r["certified"]
    assert np.max(np.abs(sol.v)) <= 2.0 + 1e-5
    assert np.max(np.abs(trace.link_speed)) == pytest.approx(2.0, abs=1e-3)  # active
    assert fp["improvement_pct"]["body_acc"] < 98.5
    assert r["improvement_pct"]["body_acc"] >= fp["improvement_pct"]["body_acc"]


def test_osqp_optimum_equals_the_kkt_solution_when_no_bound_is_active(c1):
    # Independent solver: with the hobby servo's frames the optimum keeps far from every
    # inequality (over 8 s: link 1.15 rad/s, 2.6 deg), so it is the equality-constrained least
    # squares solved by one sparse KKT system (scipy spsolve). Tolerance 1e-6 relative
    # on the cost.
    cfg, road = c1
    p = BoundProblem(cfg, road, duration=4.0, step=0.004, k_eq_form="simple",
                     actuator=hobby_servo_link(), link_range=RANGE)
    qp = HorizonQP(p.model, p.N, (1.0, 0.0, 0.0), p.delta_range,
                   cost_scale=1.0 / (p.N * p.passive_rms.body_acc ** 2))
    sol = qp.solve(np.zeros(p.model.n), p.w)
    assert sol.ok
    P = qp.P + sp.triu(qp.P, 1).T
    Aeq = qp.A[:qp.n_eq]
    b = qp.vectors(np.zeros(p.model.n), p.w)[0][:qp.n_eq]
    K = sp.bmat([[P, Aeq.T], [Aeq, None]], format="csc")
    z = spl.spsolve(K, np.concatenate([np.zeros(qp.nz), b]))[:qp.nz]
    assert sol.objective == pytest.approx(0.5 * z @ P @ z, rel=1e-6)
    _, _, v = qp.unpack(z)
    assert np.max(np.abs(v)) < 0.5 * hobby_servo_link().max_speed


def test_servo_bound_and_its_replay(c1):
    # The hobby servo's 20 ms frames: with the servo's torque-driven loop (inertia, load
    # droop) the bound is +19.3 % comfort (measured), with the first-order loop +7.8 %;
    # with 4 ms frames it is +100 %: each frame's position step is a pulse of link
    # speed, which enters the body acceleration through c_eq/m_s u; the rotor's inertia
    # rounds the pulse's leading edge (the first-order loop's speed jumps to K e at
    # once). Tolerance +-0.5 points (OSQP eps 1e-7, r3 rule). The replay through
    # hardware/hobby_servo.py (no deadband, backlash or friction; inertia; the load
    # F* Gamma(alpha) along the plan; targets through the stroke map as the MPC sends
    # them) follows the plan to 5.6e-6 rad (bar 1e-5 rad, 0.06 % of the plan's 16 mrad
    # motion): the servo's loop turns the link angle, the QP's the equivalent
    # coordinate s(alpha)/Gamma0, and the load differs from the QP's linearised one by
    # Gamma's change (with the QP's own load and no stroke map it was 9e-15 rad; the
    # model itself is checked to 8e-16 above); its stroke simulated gives the plan's
    # body acceleration within 0.05 points (measured 0.0003). The first-order
    # model's replay differs by its droop, 0.031 N m / (T_s K / w0 = 29.9 N m/rad) =
    # 1.04 mrad plus its sub-step error: 1.12 mrad measured, bar 1.04 mrad + 2 % of the
    # plan's 16 mrad motion.
    cfg, road = c1
    p = BoundProblem(cfg, road, duration=8.0, step=0.004, k_eq_form="simple",
                     actuator=hobby_servo_link(), link_range=RANGE)
    best, tried = choose_r3(p)
    assert best["r3"] == 0.0 and len(tried) == 1 and best["certified"]
    assert best["improvement_pct"]["tyre_defl"] >= 0.0
    assert best["improvement_pct"]["body_acc"] == pytest.approx(19.3, abs=0.5)
    assert best["verification"]["servo_replay_max_angle_diff_rad"] < 1e-5
    assert best["verification"]["servo_replay_improvement_pct"]["body_acc"] == pytest.approx(
        best["improvement_pct"]["body_acc"], abs=0.05)
    first = BoundProblem(cfg, road, duration=8.0, step=0.004, k_eq_form="simple",
                         actuator=hobby_servo_link(reflected_inertia=None),
                         link_range=RANGE).solve(0.0)
    assert first["improvement_pct"]["body_acc"] == pytest.approx(7.8, abs=0.5)
    # The loop's droop under the static load: preload / (T_s K / w0) (link_load's
    # eq. 3.3 preload; the servo's 4.8 V line and loop gain, hardware.hobby_servo).
    from savgs_rig.hardware.hobby_servo import MG996R_LOOP_GAIN
    from savgs_rig.hardware.link_load import static_link_torque
    from savgs_rig.hardware.servo import MG996R_4V8

    stiffness = MG996R_4V8["stall_torque"] * MG996R_LOOP_GAIN / MG996R_4V8["no_load_speed"]
    droop = static_link_torque(cfg) / stiffness
    assert droop == pytest.approx(0.031 / (0.922 * 200.0 / 6.16), rel=0.01)
    assert first["verification"]["servo_replay_max_angle_diff_rad"] < droop + 0.02 * 0.016
    fast = BoundProblem(cfg, road, duration=8.0, step=0.004, k_eq_form="simple",
                        actuator=hobby_servo_link(frame_period=0.004), link_range=RANGE)
    assert fast.solve(0.0)["improvement_pct"]["body_acc"] > 99.0


def test_cli_bound_writes_bound_json(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["bound", "scenarios/thesis-bump-c1.yaml", "--out", str(out), "--set",
                 "controller.actuator=ideal"]) == 0
    r = json.loads((out / "bound.json").read_text())
    assert r["schema"] == "savgs-rig.bound/4"
    assert set(r["improvement_pct"]) == {"body_acc", "strut_defl", "tyre_defl", "susp_defl"}
    assert {"speed_peak_rad_s", "angle_min_deg", "angle_max_deg",
            "torque_peak_N_m"} <= set(r["link"])
    assert r["leaves_out"] and r["r3_scan"][0]["r3"] == 0.0
    assert r["improvement_pct"]["tyre_defl"] >= 0.0
    # schema 3: the upper bound, whether it is certified, and the feasible plan (on the
    # thesis bump the ideal link's plan keeps its limits: certified, the same numbers)
    fp = r["feasible_plan"]
    assert isinstance(r["certified"], bool) and fp["ok"]
    assert fp["gamma_iteration"]["converged"] and fp["gamma_iteration"]["passes"] >= 1
    assert set(fp["improvement_pct"]) == set(r["improvement_pct"])
    assert r["certified"] == (fp["improvement_pct"] == r["improvement_pct"])
    assert r["relaxation"]["gamma_rel_min"] <= 1.0 <= r["relaxation"]["gamma_rel_max"]
    # r3 = 0 here: the tyre rule's bound is the plan's body acceleration over the QP's
    # N steps (the rms's last sample left out: 0.1 points)
    assert r["r3"] == 0.0
    assert r["body_acc_tyre_rule_pct"] == pytest.approx(r["improvement_pct"]["body_acc"],
                                                        abs=0.1)
    assert "feasible plan" in capsys.readouterr().out


@pytest.mark.parametrize("args, word", [
    (["--set", "controller.actuator=servo"], "controller.actuator"),
    (["--step-s", "0.003"], "--step-s"),
    (["--step-s", "nan"], "--step-s"),
    # the cam's bump comes after 2 s: a passive run of zero body acceleration (the
    # cost is scaled by its rms; it was a ZeroDivisionError)
    (["--set", "duration_s=2.0"], "duration_s: the passive run's body acceleration is 0"),
])
def test_cli_bound_bad_input_is_exit_2(tmp_path, capsys, args, word):
    out = tmp_path / "b"
    assert main(["bound", "scenarios/thesis-bump-c1.yaml", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and word in err
    assert not (out / "bound.json").exists()


@pytest.mark.parametrize("name", ["thesis", "datasheet"])
def test_dc_speed_model_is_the_motors_step(c1, name):
    # The QP's DC motor (static gain, droop under the load) against the motor model's
    # exact integration (hardware/dc_motor.py, matrix exponential, no encoder): after a
    # 4 ms step with the command and the load torque held, the link speed is
    # g v_ref - d T (the loop's poles are ~1e4 1/s: its transient is e^-70 gone).
    # Closed form of the droop (dc_motor module notes): (r + K_1) / (N^2 k_t n_bar)
    # with T(0), 28.6 rad/s per N m for the thesis set. Tolerance 1e-9 relative.
    from savgs_rig.hardware.dc_motor import DC_MOTORS, SPEED_LOOPS, DcMotorServo

    cfg, _ = c1
    motor = DcMotorServo(DC_MOTORS[name], position_bandwidth=0.0, start=cfg.nominal_link)
    act = dc_motor_link(motor)
    p, k = DC_MOTORS[name], SPEED_LOOPS[name]
    if name == "thesis":
        assert act.load_droop == pytest.approx((p.r + k.K[0]) / (p.k_t * k.n_bar)
                                               * act.speed_gain, rel=1e-9)
        assert act.load_droop == pytest.approx(28.63, abs=0.01)
    assert act.max_speed == pytest.approx(p.no_load_speed(12.0), rel=1e-12)
    assert act.stall_torque == pytest.approx(p.stall_torque(12.0), rel=1e-12)
    for cmd, torque in ((1.5, 0.031), (-2.0, 0.05), (0.3, -0.02)):
        motor.reset(cfg.nominal_link)
        _, v = motor.step(cfg.nominal_link, cmd, torque, 0.004)
        assert v == pytest.approx(act.speed_gain * cmd - act.load_droop * torque, rel=1e-9)
    # In the QP's model: the static state with mu = 0 holds the link (the offset is
    # the static droop), and delta follows v = Cv xi + Dv mu.
    m = prediction_model(cfg, 0.004, act)
    assert m.mu_offset == pytest.approx(act.load_droop * m.T0 / act.speed_gain, rel=1e-12)
    xi = np.zeros(5)
    assert np.allclose(m.step(xi, 0.0, 0.0), 0.0, atol=1e-15)
    xi = np.array([1e-3, 1e-4, 1e-2, -1e-2, 0.05])
    v = m.Cv @ xi + m.Dv * 0.7
    assert m.step(xi, 0.7, 0.0)[4] == pytest.approx(xi[4] + 0.004 * v, rel=1e-12)


def test_the_tyre_rule_bound_holds_at_every_r3():
    # Weak duality (BoundProblem.tyre_rule_at): the relaxed optimum at any r3 bounds the
    # body acceleration of every plan with the tyre not worse than passive. Independent
    # plans: the relaxed optima at the other r3 of a scan whose tyre is not worse (a
    # 1 s highway at 90 rad/s, the link at its range's end). Tolerance 1e-3 points:
    # OSQP's eps 1e-7 (the trace's last sample, which the QP's cost leaves out, is
    # counted on the passive's side since review5; least margin measured 0.49). Not
    # vacuous: some such plan has a better body acceleration than another r3's own plan
    # (measured 67.7 % against 63.0 %), so the plan's improvement alone would not be a
    # bound; the least over the scan is within 0.5 points of the best such plan (68.14
    # against 67.65 %, measured).
    from savgs_rig.studies.bound import tyre_rule_bound

    scn = load_scenario("scenarios/highway-c1.yaml")[0]
    p = BoundProblem(runner.configuration_for(scn), runner.road_for(scn), duration=1.0,
                     step=0.004, k_eq_form=scn.k_eq_form, actuator=ideal_link(90.05),
                     link_range=RANGE)
    res = [p.solve(r3) for r3 in [0.0, *np.geomspace(1e6, 3e7, 8)]]
    assert all(r["ok"] for r in res)
    at0 = res[0]
    assert at0["body_acc_tyre_rule_pct"] == pytest.approx(
        at0["improvement_pct"]["body_acc"], abs=0.1)
    ok = [r for r in res if r["improvement_pct"]["tyre_defl"] >= 0.0]
    assert len(ok) >= 3
    for a in res:
        for b in ok:
            assert b["improvement_pct"]["body_acc"] <= a["body_acc_tyre_rule_pct"] + 1e-3
    assert any(b["improvement_pct"]["body_acc"] > a["improvement_pct"]["body_acc"] + 1.0
               for a in ok for b in ok)
    least = tyre_rule_bound(res)
    best = max(b["improvement_pct"]["body_acc"] for b in ok)
    assert best - 0.1 <= least <= best + 0.5



def test_the_bounds_plan_measured_at_a_finer_step(c1):
    # BoundProblem.replay_at: at the bound's own step the replay is the plan's own
    # measure (the ideal link: the held input through the same ZOH; the servo: the
    # existing servo replay), to 1e-9 points. Finer, the held link speed lets the body
    # acceleration drift between the samples the cost sees: the ideal link's +100.00 %
    # (4 s of the C1 bump) falls to +91.71 / +90.87 / +90.46 % every 1 / 0.5 / 0.25 ms
    # (measured; the DC motor's bound alike, +90.26 % at 0.125 ms) and converges at first
    # order in the step (the differences halve: measured ratio 2.05, 1.8-2.2 allowed).
    # The servo's plan gains at finer steps (+19.29 % at 4 ms, +20.87 % every 1 ms; on
    # the 8 s shipped file +21.68 % every 0.125 ms): its sampled cost
    # misses the frames' pulses between samples, so the sampled bound is not an upper
    # bound on what a run at a finer step measures (README, notes/bound-mpc.md).
    cfg, road = c1
    p = BoundProblem(cfg, road, duration=4.0, step=0.004, k_eq_form="simple",
                     actuator=ideal_link(), link_range=RANGE)
    r = p.solve(0.0)
    own = p.replay_at(0.004)
    assert own["body_acc"] == pytest.approx(r["improvement_pct"]["body_acc"], abs=1e-9)
    fine = [p.replay_at(h)["body_acc"] for h in (0.001, 0.0005, 0.00025)]
    assert r["improvement_pct"]["body_acc"] > 99.9 and fine[0] < 95.0
    assert fine[0] > fine[1] > fine[2] > 85.0
    assert 1.8 < (fine[0] - fine[1]) / (fine[1] - fine[2]) < 2.2
    with pytest.raises(ValueError, match="does not divide"):
        p.replay_at(0.003)
    s = BoundProblem(cfg, road, duration=4.0, step=0.004, k_eq_form="simple",
                     actuator=hobby_servo_link(), link_range=RANGE)
    rs = s.solve(0.0)
    assert s.replay_at(0.004)["body_acc"] == pytest.approx(
        rs["verification"]["servo_replay_improvement_pct"]["body_acc"], abs=1e-9)
    assert s.replay_at(0.001)["body_acc"] > rs["improvement_pct"]["body_acc"]
