"""The MPC in the run (issue 10, items 1, 2, 4): scenario fields, both models, preview,
the fallback share, the summary's block."""

import json
import math
import textwrap

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.results import metrics
from savgs_rig.scenario import ScenarioError, load_scenario, validate_scenario
from savgs_rig.scenario.models import ControllerSpec

MPC = textwrap.dedent("""\
    name: t
    configuration: C1
    model: linear
    duration_s: 8.0
    timestep_s: 0.0005
    road: {type: bump}
    controller:
      type: mpc
      weights: {r1: 1.0, r2: 0.0, r3: 0.0}
      link_range_deg: [20, 160]
      actuator: ideal
      control_dt_s: 0.004
      state: measured
    sensors: ideal
    """)


def _scn(tmp_path, text=MPC, overrides=()):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    scn, _, _ = load_scenario(str(f), list(overrides))
    return scn


def _gain(scn, key="body_acc"):
    """Improvement over passive [%] of ``scn`` (same road, same model) and its trace."""
    _, act, _ = runner.execute(scn)
    _, pas, _ = runner.execute(scn.model_copy(update={"controller": ControllerSpec()}))
    a, p = metrics.rms_block(act), metrics.rms_block(pas)
    return metrics.improvement_pct(getattr(a, key), getattr(p, key)), act


@pytest.mark.parametrize("overrides,match", [
    (["controller.cutoff_hz=0.7"], "controller.cutoff_hz: not used by controller type 'mpc'"),
    (["controller.command_speed_limit_rad_s=3"], "command_speed_limit_rad_s: not used"),
    (["controller.preview_s=0.2"], "controller.preview_s: not used by controller type 'mpc'"),
    (["controller.type=mpc_preview"], "controller.preview_s: required"),
    (["controller.type=mpc_preview", "controller.preview_s=0.5"], "longer than the horizon"),
    (["controller.mpc.step_s=0.006"], "controller.mpc.step_s: must be a whole multiple"),
    (["controller.actuator=mg996r", "controller.mpc.step_s=0.012"], "frame must be a whole"),
    # the servo's own frame (controller.servo.frame_rate_hz), not the MG996R's 20 ms
    (["controller.actuator=mg996r", "controller.servo.frame_rate_hz=1000"],
     "0.001 s frame must be a whole number of MPC steps"),
    (["controller.mpc.horizon_s=0.004"], "controller.mpc.horizon_s"),
    (["controller.mpc.bogus=1"], "bogus"),
    (["controller.state=estimated", "sensors=realistic",
      "controller.estimator.road_from_preview=true"],
     "controller.estimator.road_from_preview: needs the preview's road"),
    (["controller.type=mpc_preview", "controller.preview_s=0.2", "controller.state=estimated",
      "sensors=realistic", "controller.estimator.road_from_preview=true",
      "controller.estimator.road_leak_time_s=0.3"],
     "controller.estimator.road_leak_time_s: not used with road_from_preview"),
    (["controller.type=mpc_preview", "controller.preview_s=0.2", "controller.state=estimated",
      "sensors=realistic", "controller.estimator.road_from_preview=true", "road.type=highway",
      "road.eps_f_m=4.9e-6", "road.speed_m_s=0.2777", "road.exciter=post"],
     "road_from_preview: the highway's road velocity changes every"),
])
def test_mpc_fields_are_checked(tmp_path, overrides, match):
    with pytest.raises(ScenarioError, match=match):
        _scn(tmp_path, overrides=overrides)


def test_mpc_block_is_refused_by_other_designs(tmp_path):
    text = MPC.replace("type: mpc", "type: lqr")
    with pytest.raises(ScenarioError, match="controller.mpc: not used by controller type 'lqr'"):
        _scn(tmp_path, text, ["controller.mpc.horizon_s=0.2"])
    with pytest.raises(ScenarioError, match="controller.preview_s: not used"):
        _scn(tmp_path, text, ["controller.preview_s=0.2"])


def test_mpc_on_the_bump_linear_ideal_link(tmp_path):
    # The ideal link (MG996R no-load speed, SPEC 9's setting): the offline bound on
    # this bump is +100.0 % (notes/bound-mpc.md, the whole road known); the causal MPC
    # measured +91.5 % (Gamma's change over the link's 30 deg of travel and the
    # unknown road are what it misses). Bounds: above 85 % and not above the bound.
    # Every call solved, no SAVGS block cap, the link inside the MG996R's limits.
    # (Overruns only counted: under the suite's load a 4 ms CPU budget is sometimes
    # missed, which would make the fallback count depend on the machine.)
    scn = _scn(tmp_path, overrides=["controller.mpc.on_overrun=count"])
    gain, trace = _gain(scn)
    assert 85.0 < gain <= 100.0
    d = trace.diagnostics["mpc"]
    assert d["calls"] == 2001 and d["fallbacks"] == {}
    link = trace.diagnostics["link"]
    assert link["time_at_command_speed_limit_s"] == 0.0
    assert np.max(np.abs(trace.link_speed)) <= 6.16 + 1e-6


def test_linear_and_rig_agree_for_the_mpc(tmp_path):
    # The same MPC on both models (frictionless rig): the hobby servo (mg996r, its
    # default torque QP model), 0.4 s of preview, input weight 1e-6, exact state. The
    # rig drives the link through its physical servo in MuJoCo (sim/rig/link_servo.py),
    # the linear model through the Python servo (hardware/hobby_servo.py). At the rig's
    # 0.5 ms step the play's flank contact opens for a whole step now and then and adds
    # a link-speed jitter (notes/hardware-servo.md, "Fast frames"): linear +14.39 %, rig
    # +11.66 %; at the 0.125 ms step the shipped MPC files run, +14.56 % / +15.62 %
    # (measured). Bar: the issue's 2 points, at the files' step.
    base = ["controller.actuator=mg996r", "controller.type=mpc_preview",
            "controller.preview_s=0.4", "controller.mpc.on_overrun=count",
            "timestep_s=0.000125"]
    lin, _ = _gain(_scn(tmp_path, overrides=base))
    rig, trace = _gain(_scn(tmp_path, overrides=[*base, "model=multibody", "friction.strut=none",
                                                 "friction.rail_coulomb_N=0.0"]))
    assert abs(lin - rig) <= 2.0
    d = trace.diagnostics["mpc"]
    assert d["calls"] == 400 and d["call_period_s"] == pytest.approx(0.02)


@pytest.mark.parametrize("name", ["bump-c1-mpc", "bump-c2-mpc", "bump-c1-preview",
                                  "bump-c2-preview"])
def test_linear_and_rig_agree_within_2_points_for_the_shipped_mpc(name):
    # Issue 10: "Linear model and rig agree within 2 points for each design (with the
    # rig's friction off)": the shipped files' designs on the MG996R and the frictionless
    # rig they state, at their 0.125 ms step, each model fed the exact state: the check
    # is of the two models, not of the estimator (the shipped files run the Kalman
    # estimator on the realistic sensors, whose rig estimate is not the linear model's:
    # C2 preview +21.26 % rig, +24.43 % linear; the headers say so). Measured (rig /
    # linear, exact state): C1 mpc +5.89 / +5.32, C2 mpc +7.02 / +6.75, C1 preview
    # +20.52 / +19.48 (1.04 points: the widest), C2 preview +24.40 / +23.98 (the preview
    # files plan with the integrated cost; with the sampled one +15.27 / +14.40 and
    # +20.44 / +19.16). Overruns only
    # counted, so the runs do not depend on the machine's load. Bar: the issue's 2 points.
    path = f"scenarios/{name}.yaml"
    gains = {}
    for model in ("linear", "multibody"):
        scn, _, _ = load_scenario(path, [f"model={model}", "controller.mpc.on_overrun=count",
                                         "controller.state=measured", "sensors=ideal",
                                         "controller.estimator={}"])
        assert scn.friction.applied(scn.model, scn.controller.actuator) == ("none", 0.0)
        gains[model], trace = _gain(scn)
        assert trace.diagnostics["mpc"]["fallbacks"] == {}
    assert abs(gains["linear"] - gains["multibody"]) <= 2.0


@pytest.mark.parametrize("c", ["1", "2"])
def test_the_mpc_without_preview_is_5_points_above_the_holding_lqr_on_its_hardware(c):
    # Issue 10: "MPC without preview: ... at least 5 points above the best LQR that keeps
    # the same limits on the same hardware". The hardware: the shipped MPC file's (the
    # realistic MG996R, sensors and Kalman estimator, the frictionless rig at 0.125 ms).
    # The best LQR found there holds the link: the plant and the filter-aware LQR
    # searched with `savgs-rig optimise` (weights and cut-off, from the thesis's and
    # from unit weights) all lose once they move the link (-0.3 to -5.6 %), and the
    # holding design of scenarios/bump-cN.yaml gives 0.0 % (notes/bound-mpc.md; the
    # search is on the linear model, so "best" rests on it). Measured on the rig: MPC
    # +5.54 / +6.48 %, the holding LQR 0.00 / 0.00 %. Overruns counted (the run does not
    # depend on the machine's load). Bar: the issue's 5 points (C1's margin: 0.54).
    mpc_scn, _, _ = load_scenario(f"scenarios/bump-c{c}-mpc.yaml",
                                  ["controller.mpc.on_overrun=count"])
    mpc, trace = _gain(mpc_scn)
    assert trace.diagnostics["mpc"]["fallbacks"] == {}
    lqr_scn, _, _ = load_scenario(f"scenarios/bump-c{c}.yaml", [
        "friction.strut=none", "friction.rail_coulomb_N=0.0",
        f"timestep_s={mpc_scn.timestep_s}"])
    # the same hardware: the two scenarios differ in their name and design fields only
    design = {"type", "weights", "link_stroke_weight", "command_weight", "mpc"}
    a, b = mpc_scn.model_dump(mode="json"), lqr_scn.model_dump(mode="json")
    assert {k for k in a if a[k] != b[k]} == {"name", "controller"}
    assert {k for k in a["controller"]
            if a["controller"][k] != b["controller"][k]} <= design
    lqr, _ = _gain(lqr_scn)
    assert mpc - lqr >= 5.0, (mpc, lqr)


def test_the_shipped_mpc_files_run_the_estimator_on_the_realistic_sensors():
    # Issue 10 item 5: the shipped MPC scenarios run "with the realistic MG996R, sensors
    # and estimator" (friction off, stated in their headers).
    for name in ("bump-c1-mpc", "bump-c2-mpc", "bump-c1-preview", "bump-c2-preview"):
        scn, _, _ = load_scenario(f"scenarios/{name}.yaml", [])
        assert (scn.controller.actuator, scn.controller.state, scn.sensors) == (
            "mg996r", "estimated", "realistic"), name


def test_preview_reads_the_road_ahead(tmp_path):
    # The preview is the road's mean velocity over each QP step ahead (the cam's
    # profile, roads.CamBump.height), zero past preview_s; with preview_noise_m the
    # heights carry a seeded error: the same seed gives the same preview.
    from savgs_rig.control.design import design_for
    from savgs_rig.control.link_drive import LinkDrive
    from savgs_rig.model import plant

    def drive(overrides):
        scn = _scn(tmp_path, overrides=["controller.type=mpc_preview",
                                        "controller.preview_s=0.2", *overrides])
        setup = runner.Setup(scenario=scn, cfg=runner.configuration_for(scn),
                             road=runner.road_for(scn))
        lm = plant.build_linear_model(setup.cfg)
        return LinkDrive(setup.drive_spec, setup.cfg, design_for(setup.design_spec, lm), lm,
                         0.004, road=setup.road), setup.road

    d, road = drive([])
    t = 3.1
    w = d.mpc.preview(t)
    assert w.shape == (100,)
    h = road.height(t + 0.004 * np.arange(51))
    np.testing.assert_allclose(w[:50], np.diff(h) / 0.004, rtol=1e-12)
    assert np.all(w[50:] == 0.0) and np.max(np.abs(w[:50])) > 1e-3
    n1, _ = drive(["controller.preview_noise_m=1e-5"])
    n2, _ = drive(["controller.preview_noise_m=1e-5"])
    n3, _ = drive(["controller.preview_noise_m=1e-5", "seed=1"])
    a, b, c = n1.mpc.preview(t), n2.mpc.preview(t), n3.mpc.preview(t)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # the error's size: heights with std 1e-5 m differenced over 4 ms
    assert 1e-3 < np.std(a[:50] - w[:50]) < 1e-2


def test_past_the_fallback_share_the_run_fails_in_one_line(tmp_path, capsys, monkeypatch):
    # OSQP capped at 5 iterations on the bump (start_periods 0: the bump at once):
    # solves stop at the cap and fall back (deterministic: overruns only counted);
    # past max_fallback_share the run exits 1 with one line naming the share and the
    # reasons (no traceback); under it the run passes with the fallbacks counted.
    from savgs_rig.control import mpc

    monkeypatch.setitem(mpc.MPC_SETTINGS, "max_iter", 5)
    f = tmp_path / "s.yaml"
    f.write_text(MPC.replace("duration_s: 8.0", "duration_s: 0.2").replace(
        "road: {type: bump}", "road: {type: bump, start_periods: 0}"))
    code = main(["run", str(f), "--out", str(tmp_path / "o"), "--no-record",
                 "--set", "controller.mpc.on_overrun=count", "--set",
                 "controller.mpc.max_fallback_share=0.01"])
    err = capsys.readouterr().err
    assert code == 1
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert "controller.mpc.max_fallback_share" in err and "maximum iterations" in err
    out = tmp_path / "o2"
    assert main(["run", str(f), "--out", str(out), "--no-record", "--set",
                 "controller.mpc.on_overrun=count", "--set",
                 "controller.mpc.max_fallback_share=1"]) == 0
    m = json.loads((out / "summary.json").read_text())["mpc"]
    assert m["fallback_share"] > 0.01
    assert all("maximum iterations reached" in k for k in m["fallbacks"])


def test_summary_has_the_typed_mpc_block(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(MPC.replace("duration_s: 8.0", "duration_s: 0.5"))
    out = tmp_path / "o"
    assert main(["run", str(f), "--out", str(out), "--no-record",
                 "--set", "controller.mpc.on_overrun=count"]) == 0
    s = json.loads((out / "summary.json").read_text())
    m = s["mpc"]
    assert m["calls"] == 126 and m["horizon_steps"] == 100 and m["step_s"] == 0.004
    assert m["fallbacks"] == {} and m["fallback_share"] == 0.0
    assert m["solve_s_p99"] > 0 and m["max_fallback_share"] == 0.05
    assert s["controller_settings"]["mpc"]["horizon_s"] == 0.4
    assert "cutoff_hz" not in s["controller_settings"]


def test_passive_run_has_no_mpc_block(tmp_path):
    scn = validate_scenario({"name": "p", "configuration": "C1", "duration_s": 0.1,
                             "timestep_s": 0.001, "road": {"type": "bump"}}, "p")
    setup, trace, wall = runner.execute(scn)
    s = runner.summarise(setup, trace, scenario_path="p", total_wall_s=wall)
    assert s["mpc"] is None and s["controller_settings"] is None


def test_the_bound_is_above_every_causal_mpc_and_preview_gains_more(tmp_path):
    # Issue 10: the bound is at least every causal design's gain on the same road. On
    # the bound's own terms (linear model at its 4 ms step, the MG996R without deadband,
    # backlash or gear friction, with its rotor inertia and load: the QP's servo_torque
    # model is that servo to rounding, tests/test_bound.py), C1 bump: bound +19.29 %;
    # the MPC with 0.4 s of preview and the same model (controller.mpc.servo_model
    # torque) measured +19.18 % (99.4 % of the bound: the whole bump fits in its
    # horizon; the rest is OSQP's eps 1e-5 per call and the receding horizon), without
    # preview +1.43 %. (With the first-order model and the first-order servo of the
    # earlier bound: +7.84 % bound, preview +7.84 %, plain +0.54 %; notes/bound-mpc.md.)
    # Tolerances: 0.05 points above the bound (OSQP eps 1e-5 per call against the
    # bound's 1e-7); the preview within 1 point of it (measured 0.11); preview above
    # the MPC without it.
    import math

    from savgs_rig.studies.bound import BoundProblem, hobby_servo_link

    base = ["controller.actuator=mg996r", "timestep_s=0.004",
            "controller.mpc.on_overrun=count", "controller.servo.deadband_us=0",
            "controller.servo.backlash_deg=0", "controller.servo.gear_friction_N_m=0",
            "controller.mpc.servo_model=torque"]
    scn = _scn(tmp_path, overrides=base)
    cfg, road = runner.configuration_for(scn), runner.road_for(scn)
    problem = BoundProblem(cfg, road, duration=8.0, step=0.004, k_eq_form="simple",
                           actuator=hobby_servo_link(),
                           link_range=(math.radians(20), math.radians(160)))
    bound = problem.solve(0.0)["improvement_pct"]["body_acc"]
    assert 18.5 < bound < 20.0
    plain, _ = _gain(scn)
    preview, _ = _gain(_scn(tmp_path, overrides=[*base, "controller.type=mpc_preview",
                                                 "controller.preview_s=0.4"]))
    assert plain <= bound + 0.05 and preview <= bound + 0.05
    assert preview > bound - 1.0
    assert plain < preview


def test_servo_model_is_refused_without_the_hobby_servo(tmp_path):
    # controller.mpc.servo_model is the mg996r's QP model: with another actuator it
    # would be ignored, so it is refused (one line naming the field).
    with pytest.raises(ScenarioError, match="controller.mpc.servo_model: not used by "
                                            "actuator 'ideal'"):
        _scn(tmp_path, overrides=["controller.mpc.servo_model=torque"])


def test_compare_reports_the_share_of_the_bound(tmp_path, capsys):
    # compare --bound bound.json: the active design's improvement over the bound's (both
    # against passive on the same road), key by key; a bound of other hardware is refused
    # (exit 2, one line).
    shipped = "scenarios/bump-c1-preview.yaml"
    assert main(["bound", shipped, "--set", "model=linear", "--out",
                 str(tmp_path / "b")]) == 0
    bound_file = tmp_path / "b" / "bound.json"
    b = json.loads(bound_file.read_text())
    out = tmp_path / "c"
    assert main(["compare", shipped, "--set", "model=linear", "--set",
                 "controller.mpc.on_overrun=count", "--no-record",
                 "--out", str(out), "--bound", str(bound_file)]) == 0
    r = json.loads((out / "compare.json").read_text())
    share = r["bound_share"]["share_pct"]["body_acc"]
    # of the body acceleration's bound under the tyre rule (review5)
    assert share == pytest.approx(100.0 * r["improvement_pct"]["body_acc"]
                                  / b["body_acc_tyre_rule_pct"], rel=1e-12)
    assert 0.0 < share < 100.0
    # the share is of the upper bound, and says whether it is certified (the MG996R on
    # the C1 bump: its plan keeps the limits, notes/bound-mpc.md)
    assert r["bound_share"]["certified"] is b["certified"] is True
    assert r["bound_share"]["feasible_plan_improvement_pct"] == b["feasible_plan"][
        "improvement_pct"]
    # the bound's plan measured at the file's step (0.125 ms), and the design's share of it
    at = b["at_run_timestep"]
    assert at["timestep_s"] == 0.000125 == r["active"]["timestep_s"]
    assert r["bound_share"]["plan_at_run_timestep_improvement_pct"] == at["improvement_pct"]
    assert r["bound_share"]["share_of_plan_at_run_timestep_pct"]["body_acc"] == pytest.approx(
        100.0 * r["improvement_pct"]["body_acc"] / at["improvement_pct"]["body_acc"],
        rel=1e-12)
    # the file's cost is integrated, and so is its bound by default (the servo's model
    # exact within each step): the plan through the servo at the finer step measures a
    # little less than the bound (measured +22.71 % against +22.78 %; with the sampled
    # cost it measured more, +21.68 against +19.29 %: tests/test_bound.py)
    assert b["cost"] == "integrated"
    assert at["improvement_pct"]["body_acc"] < b["improvement_pct"]["body_acc"]
    out_text = capsys.readouterr().out
    assert "share of the bound" in out_text and "certified: the optimum" in out_text
    code = main(["compare", shipped, "--set", "model=linear", "--set",
                 "controller.actuator=ideal", "--no-record", "--out", str(tmp_path / "d"),
                 "--bound", str(bound_file)])
    err = capsys.readouterr().err
    assert code == 2 and "the bound's actuator is" in err and len(err.strip().splitlines()) == 1


def test_the_mpc_reads_the_same_state_feed_as_the_lqr(tmp_path):
    # controller.state=estimated: the sensors and the Kalman filter feed the MPC as they
    # feed the LQR (control.state_feed). With ideal sensors the estimate follows the
    # state, and the gain stays within 0.5 points of the measured state's (measured on
    # the rig: +2.69 % measured, +2.68 % estimated, C1 preview on the MG996R).
    base = ["controller.actuator=mg996r", "controller.type=mpc_preview",
            "controller.preview_s=0.4", "controller.mpc.on_overrun=count"]
    measured, _ = _gain(_scn(tmp_path, overrides=base))
    estimated, trace = _gain(_scn(tmp_path, overrides=[*base, "controller.state=estimated"]))
    assert "estimator" in trace.diagnostics
    assert trace.diagnostics["mpc"]["calls"] == 400
    assert abs(measured - estimated) < 0.5


def test_the_servo_model_is_recorded_as_applied(tmp_path):
    # controller.mpc.servo_model: the summary records the model the MPC planned with
    # (torque when unset) and the MPC's report names it.
    for over, want, name in (([], "torque", "torque-driven P loop"),
                             (["controller.mpc.servo_model=first_order"], "first_order",
                              "(frames, P loop")):
        scn = _scn(tmp_path, overrides=["controller.actuator=mg996r", "duration_s=0.2",
                                        "controller.mpc.on_overrun=count", *over])
        setup, trace, wall = runner.execute(scn)
        s = runner.summarise(setup, trace, scenario_path="p", total_wall_s=wall)
        assert s["controller_settings"]["mpc"]["servo_model"] == want
        assert name in trace.diagnostics["mpc"]["model"]
    # overruns counted: the run must not depend on the machine's load
    ideal = _scn(tmp_path, overrides=["duration_s=0.2", "controller.mpc.on_overrun=count"])
    setup, trace, wall = runner.execute(ideal)
    s = runner.summarise(setup, trace, scenario_path="p", total_wall_s=wall)
    assert "servo_model" not in s["controller_settings"]["mpc"]


def test_mpc_and_bound_with_the_thesis_dc_motor(tmp_path):
    # The DC motor of Table 3.2 (thesis set, 12 V: 90.05 rad/s no-load, 2.02 N m stall)
    # under the MPC, C1 bump, linear model, r = (1, 0, 0). The earlier QP model (a
    # speed follower, no droop) let the link run into its end stop (6.6 s at the stop,
    # 12.5 % of the calls falling back); with the loop's droop modelled and fed forward
    # measured +91.5 %, no fallback, no overrun (notes/bound-mpc.md). Bars: more than
    # 85 % (the ideal link's bar above), fallbacks within the stated 5 % share, no time
    # at the stop, the motor's limits held; the bound (whole road known, same actuator
    # model) at least the MPC's gain.
    from savgs_rig.studies.bound import run_bound

    scn = _scn(tmp_path, overrides=["controller.actuator=dc_thesis",
                                    "controller.mpc.on_overrun=count"])
    gain, trace = _gain(scn)
    d = trace.diagnostics["mpc"]
    assert d["fallback_share"] <= scn.controller.mpc.max_fallback_share
    assert 85.0 < gain
    link = trace.diagnostics["link"]
    assert link["time_at_link_stop_s"] == 0.0 and link["within_limits"]
    assert np.max(np.abs(trace.link_speed)) <= link["limits"]["max_speed_rad_per_s"]
    bound = run_bound(scn, scenario_path="t")
    assert bound["improvement_pct"]["body_acc"] >= gain


@pytest.mark.parametrize("other", ["vehicle.geometry.l_sl_mm=6.0", "vehicle.m_s_kg=2.0",
                                   "road.h_cam_m=0.004", "duration_s=6.0",
                                   "controller.link_range_deg=[60, 120]"])
def test_compare_refuses_a_bound_of_another_problem(tmp_path, capsys, other):
    # The bound is the judge only of the problem it solved: another corner (geometry,
    # masses), road, run length or link range would give a share of a stale bound.
    # Refused before anything runs (exit 2, one line naming the field).
    shipped = "scenarios/bump-c1-preview.yaml"
    assert main(["bound", shipped, "--set", "model=linear", "--set", "duration_s=4.0",
                 "--out", str(tmp_path / "b")]) == 0
    capsys.readouterr()
    bound_file = tmp_path / "b" / "bound.json"
    sets = ["--set", "model=linear", "--set", "duration_s=4.0", "--set", other]
    code = main(["compare", shipped, *sets, "--no-record", "--out", str(tmp_path / "c"),
                 "--bound", str(bound_file)])
    err = capsys.readouterr().err
    field = other.split("=")[0].split(".")[0]
    assert code == 2 and "--bound" in err and field in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c" / "compare.json").exists()


@pytest.mark.parametrize("eps", [1e-5, 1e-3])
def test_a_plan_on_the_range_edge_stays_off_the_stop(eps):
    # review3: with a narrow range the MPC plans onto its edge, and OSQP's solution passes
    # it by its primal tolerance (2.9e-6 rad at eps 1e-5, 2.8e-4 rad at 1e-3): the run
    # clamped it and counted 0.08 s at the link stop. The plan's range is now inset by
    # two tolerances (mpc_link.RANGE_MARGIN_TOLS): no time at the stop, the link inside.
    scn, _, _ = load_scenario("scenarios/bump-c1-mpc.yaml", [
        "model=linear", "controller.actuator=ideal", "controller.ideal_speed_limit_rad_s=1",
        "controller.link_range_deg=[85,95]", "controller.mpc.on_overrun=count",
        "controller.state=measured", "sensors=ideal", "controller.mpc.input_weight=1e-6",
        f"controller.mpc.eps={eps}"])
    _, trace = _gain(scn)
    assert trace.diagnostics["link"]["time_at_link_stop_s"] == 0.0
    cmd = trace.link_angle_cmd[np.isfinite(trace.link_angle_cmd)]
    assert math.radians(85) < cmd.min() and cmd.max() < math.radians(95)


def test_compare_computes_the_bound_when_it_is_cheap(tmp_path, capsys):
    # Issue 10 item 3: "compare reports each active design's share of the bound when it
    # is cheap to compute". Without --bound, compare computes it for the MG996R on the
    # bump (studies.compare.AUTO_BOUND: about 1 s there) and reports the same share as
    # with the bound.json of `savgs-rig bound`; --no-bound skips it; the ideal link's
    # (6-25 s where its limit binds) is not computed; a bound that cannot be computed (a
    # run too short for the bump to reach the car) is said in one line and the
    # comparison stands.
    from savgs_rig.studies import compare

    shipped = "scenarios/bump-c1-mpc.yaml"
    sets = ["--set", "model=linear", "--set", "timestep_s=0.0005", "--set",
            "controller.mpc.on_overrun=count", "--no-record"]
    assert main(["compare", shipped, *sets, "--out", str(tmp_path / "a")]) == 0
    auto = json.loads((tmp_path / "a" / "compare.json").read_text())["bound_share"]
    assert auto["path"] == compare.COMPUTED_BOUND_PATH
    assert main(["bound", shipped, "--set", "model=linear", "--set", "timestep_s=0.0005",
                 "--out", str(tmp_path / "b")]) == 0
    assert main(["compare", shipped, *sets, "--out", str(tmp_path / "c"),
                 "--bound", str(tmp_path / "b" / "bound.json")]) == 0
    given = json.loads((tmp_path / "c" / "compare.json").read_text())["bound_share"]
    assert auto["share_pct"] == given["share_pct"]
    assert auto["plan_at_run_timestep_improvement_pct"] == given[
        "plan_at_run_timestep_improvement_pct"]
    assert main(["compare", shipped, *sets, "--no-bound", "--out", str(tmp_path / "d")]) == 0
    assert "bound_share" not in json.loads((tmp_path / "d" / "compare.json").read_text())
    capsys.readouterr()
    # not computed for the ideal link, nor for a servo other than the bound's (review7:
    # the bound plans with the datasheet MG996R; `bound` refuses the field, exit 2)
    for over in (["controller.actuator=ideal"], ["controller.servo.supply=6V"],
                 ["duration_s=10.5"], ["controller.actuator=dc_thesis"]):
        scn, _, _ = load_scenario(shipped, over)
        assert not compare.bound_is_cheap(scn)
    # the DC motor's with the integrated cost only (about 1 s against 8 s sampled)
    assert compare.bound_is_cheap(load_scenario("scenarios/bump-c1-preview-dc.yaml")[0])
    six = ["--set", "controller.servo.supply=6V"]
    assert main(["compare", shipped, *sets, *six, "--out", str(tmp_path / "e")]) == 0
    r = json.loads((tmp_path / "e" / "compare.json").read_text())
    assert "bound_share" not in r and "bound_not_computed" not in r
    capsys.readouterr()
    assert main(["bound", shipped, *six, "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err
    assert "controller.servo.supply" in err and len(err.strip().splitlines()) == 1
    assert main(["compare", shipped, *sets, *six, "--out", str(tmp_path / "h"),
                 "--bound", str(tmp_path / "b" / "bound.json")]) == 2
    assert "controller.servo.supply" in capsys.readouterr().err
    capsys.readouterr()
    main(["compare", shipped, *sets, "--set", "duration_s=0.5", "--out", str(tmp_path / "f")])
    r = json.loads((tmp_path / "f" / "compare.json").read_text())
    assert "bound_share" not in r and "passive run's body acceleration" in r[
        "bound_not_computed"]
    assert "bound: not computed here" in capsys.readouterr().out


def test_the_preview_road_feeds_the_estimator():
    # controller.estimator.road_from_preview: the road under the wheel, read by the
    # preview's look-ahead sensor, is the Kalman filter's road input (state_feed,
    # estimator.road_input) with a small V (the known road's error). The shipped C1
    # preview file with the thesis's DC motor on the linear model (4 s, 0.5 ms step,
    # realistic sensors; overruns counted): measured +61.36 % with the filter's white
    # road (the file's V), +94.67 % with the preview's road at V = 1e-10, +94.73 % on
    # the exact state. Bars: the road input within 0.5 points of the exact state and
    # 20 points above the white road; the summary records the setting as applied.
    base = ["model=linear", "controller.actuator=dc_thesis", "timestep_s=0.0005",
            "duration_s=4.0", "controller.mpc.on_overrun=count"]
    path = "scenarios/bump-c1-preview.yaml"
    road = ["controller.estimator.road_from_preview=true",
            "controller.estimator.road_intensity_m2_per_s=1e-10"]
    gains = {}
    white = ["controller.estimator.road_from_preview=false",
             "controller.estimator.road_intensity_m2_per_s=1e-6"]     # the bump tuning's
    for key, extra in (("white", white), ("road", road),
                       ("exact", ["controller.state=measured", "sensors=ideal",
                                   "controller.estimator={}"])):
        scn, _, _ = load_scenario(path, [*base, *extra])
        gains[key], _ = _gain(scn)
    assert abs(gains["road"] - gains["exact"]) <= 0.5, gains
    assert gains["road"] >= gains["white"] + 20.0, gains
    scn, _, _ = load_scenario(path, [*base, *road])
    setup, trace, wall = runner.execute(scn)
    s = runner.summarise(setup, trace, scenario_path=path, total_wall_s=wall)
    assert s["controller_settings"]["estimator"]["road_from_preview"] is True
    assert s["controller_settings"]["estimator"]["road_leak_time_s"] == 0.0


def test_a_set_estimator_field_is_refused_with_the_exact_state():
    # controller.estimator's set fields are read only by the estimator: with
    # controller.state=measured they would be recorded as if applied, so they are
    # refused (exit 2 at the CLI), naming the field; an empty block sets nothing
    # (how a derived scenario takes the exact state).
    path = "scenarios/bump-c1-preview.yaml"
    with pytest.raises(ScenarioError, match=r"controller\.estimator\.road_from_preview: not "
                                            r"used with controller\.state=measured"):
        load_scenario(path, ["controller.state=measured", "sensors=ideal"])
    scn, _, _ = load_scenario(path, ["controller.state=measured", "sensors=ideal",
                                     "controller.estimator={}"])
    assert scn.controller.state == "measured" and not scn.controller.estimator.model_fields_set


@pytest.mark.parametrize("c", ["1", "2"])
def test_the_dc_files_meet_the_issues_numbers_on_the_linear_model(c):
    # Issue 10: "the same designs with the thesis's DC motor meet the same numbers":
    # the MPC without preview at least +55 % and 5 points above the best LQR on the same
    # hardware; the preview MPC at least +80 % and 90 % of the bound. Here the shipped
    # DC files on the linear model (8 s, their own 0.125 ms step, realistic sensors and
    # estimator; overruns counted, so the runs do not depend on the machine's load)
    # against the integrated bound (4 ms). Measured: C1 MPC +61.47 %, best LQR found
    # +16.81 %, preview +94.71 % against +95.15 %; C2 +66.67 / +23.28 / +95.59 % against
    # +95.97 % (rig: README, the headers, the gate). Bars: the issue's.
    from savgs_rig.studies.bound import run_bound

    over = ["model=linear", "controller.mpc.on_overrun=count"]
    gains = {}
    for kind in ("mpc-dc", "preview-dc", "lqr-dc"):
        path = f"scenarios/bump-c{c}-{kind}.yaml"
        extra = over if kind != "lqr-dc" else ["model=linear"]
        scn, _, _ = load_scenario(path, extra)
        assert (scn.controller.actuator, scn.controller.state, scn.sensors) == (
            "dc_thesis", "estimated", "realistic")
        gains[kind], _ = _gain(scn)
        if kind != "lqr-dc":
            # the estimator's settings of these files, as the runner applies them
            # (review9: the plain files' V lost would still pass the issue's bars,
            # +59.75 / +65.24 %)
            est = runner.state_spec(scn, runner.road_for(scn)).estimator
            assert (est.road_intensity, est.road_input) == (
                (1e-7, False) if kind == "mpc-dc" else (1e-10, True))
    # a point under what these deterministic runs measure (overruns counted)
    assert gains["mpc-dc"] >= {"1": 60.5, "2": 66.0}[c], gains
    bound = run_bound(load_scenario(f"scenarios/bump-c{c}-preview-dc.yaml")[0],
                      scenario_path="p")
    assert bound["cost"] == "integrated"
    b = bound["improvement_pct"]["body_acc"]
    assert gains["mpc-dc"] >= 55.0 and gains["mpc-dc"] - gains["lqr-dc"] >= 5.0, gains
    assert gains["preview-dc"] >= 80.0 and gains["preview-dc"] >= 0.9 * b, (gains, b)
    assert gains["preview-dc"] <= b + 0.05

