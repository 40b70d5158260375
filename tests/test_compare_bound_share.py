"""compare --bound: the body acceleration's share is of the bound on it (review5)."""

from __future__ import annotations

import pytest

from savgs_rig.studies import compare


def _bound(tyre_rule):
    b = {"actuator": "ideal", "step_s": 0.004, "certified": False, "leaves_out": ["x"],
         "improvement_pct": {"body_acc": 60.0, "strut_defl": 10.0, "tyre_defl": 0.5,
                             "susp_defl": -5.0},
         "feasible_plan": {"improvement_pct": {"body_acc": 55.0}}}
    if tyre_rule is not None:
        b["body_acc_tyre_rule_pct"] = tyre_rule
    return b


def _bound_at_run_step(dt):
    """A certified integrated exact-servo bound.json with its plan measured at ``dt``."""
    at = {"timestep_s": dt, "improvement_pct": {"body_acc": 50.0, "strut_defl": 20.0,
                                                 "tyre_defl": 1.0, "susp_defl": -2.0}}
    return at, {**_bound(None), "cost": "integrated", "actuator_kind": "servo_exact",
                "at_run_timestep": at, "certified": True}


def test_the_body_acc_share_is_of_the_tyre_rule_bound(monkeypatch):
    # With r3 > 0 the relaxed plan's own body acceleration (improvement_pct) bounds
    # only the weighted cost: a design with the tyre not worse than passive can beat
    # it (notes/bound-mpc.md: by 0.24 points on C2's highway). The bound on the body
    # acceleration of such designs is body_acc_tyre_rule_pct (weak duality), which
    # the pareto's bound rows use; compare's share is of the same number. Hand-made
    # bound.json (schema 3 fields), the problem check bypassed.
    monkeypatch.setattr(compare, "check_bound", lambda *a, **k: None)
    result = {"configuration": "C1", "improvement_pct": {
        "body_acc": 61.0, "strut_defl": 5.0, "tyre_defl": 0.1, "susp_defl": 1.0}}
    s = compare.bound_share(result, _bound(62.5), "b.json", "ideal")
    assert s["share_pct"]["body_acc"] == pytest.approx(100.0 * 61.0 / 62.5, rel=1e-12)
    assert s["bound_improvement_pct"]["body_acc"] == 62.5
    # the other keys' shares stay of the upper bound's plan (no bound on them)
    assert s["share_pct"]["strut_defl"] == pytest.approx(50.0, rel=1e-12)
    assert "body_acc_tyre_rule_pct" in s["note"]
    # a bound.json before schema 3 (no such field): the plan's own, as before
    s = compare.bound_share(result, _bound(None), "b.json", "ideal")
    assert s["share_pct"]["body_acc"] == pytest.approx(100.0 * 61.0 / 60.0, rel=1e-12)


def test_bound_share_record(monkeypatch):
    # The rest of bound_share's record on the hand-made bound.json: check_bound gets the
    # bound, its path, the configuration, the actuator and the speed limit; the path,
    # actuator, certified flag, the feasible plan's improvement and the note's clauses;
    # a share is None where the design has no value or the bound's is 0 or missing.
    calls = []
    monkeypatch.setattr(compare, "check_bound", lambda *a, **k: calls.append((a, k)))
    result = {"configuration": "C2", "improvement_pct": {
        "body_acc": 30.0, "strut_defl": None, "tyre_defl": 0.1, "susp_defl": 1.0}}
    b = _bound(None)
    b["improvement_pct"]["susp_defl"] = 0.0
    s = compare.bound_share(result, b, "b.json", "ideal", 2.0)
    assert calls == [((b, "b.json", "C2", "ideal", 2.0), {})]
    assert s["path"] == "b.json" and s["actuator"] == "ideal"
    assert s["certified"] is False
    assert s["feasible_plan_improvement_pct"] == {"body_acc": 55.0}
    assert s["share_pct"]["strut_defl"] is None and s["share_pct"]["susp_defl"] is None
    assert s["share_pct"]["tyre_defl"] == pytest.approx(20.0, rel=1e-12)
    assert s["bound_improvement_pct"] == b["improvement_pct"]
    assert "not certified: its plan breaks the link's limits" in s["note"]
    assert s["note"].endswith("; it leaves out: x")
    b2 = {**_bound(None), "certified": True, "leaves_out": ["a", "b"]}
    del b2["feasible_plan"]
    s = compare.bound_share(result, b2, "c.json", "mg996r")
    assert calls[-1] == ((b2, "c.json", "C2", "mg996r", None), {})
    assert s["certified"] is True and s["feasible_plan_improvement_pct"] is None
    assert "certified: its plan keeps the limits, so it is the optimum" in s["note"]
    assert "not certified" not in s["note"]
    assert s["note"].endswith("; it leaves out: a; b")
    # the bound's step in the note; a bound.json without leaves_out (an empty list)
    assert "at its own step (0.004 s)" in s["note"]
    b3 = _bound(None)
    del b3["leaves_out"]
    assert compare.bound_share(result, b3, "d.json", "ideal")["note"].endswith(
        "; it leaves out: ")


def test_a_bound_is_checked_against_the_scenarios_hardware():
    # compare.check_bound: a bound.json of the scenario's configuration and of the QP
    # model of its actuator is accepted (for the MG996R either servo model: the held
    # step mean, servo_torque, or exact within the step, servo_exact, which the
    # integrated bound uses); another configuration or actuator is refused, naming it.
    from savgs_rig.errors import UsageError
    from savgs_rig.studies.bound import actuator_for

    held, exact = (actuator_for("mg996r", exact_servo=x).name for x in (False, True))
    assert held != exact
    for name in (held, exact):
        compare.check_bound({"configuration": "C1", "actuator": name}, "b.json", "C1",
                            "mg996r")
    with pytest.raises(UsageError, match="a bound of configuration 'C2', not 'C1'"):
        compare.check_bound({"configuration": "C2", "actuator": held}, "b.json", "C1",
                            "mg996r")
    # (the message is cut to one line: its start names both actuators)
    with pytest.raises(UsageError) as e:
        compare.check_bound({"configuration": "C1", "actuator": held}, "b.json", "C1",
                            "dc_thesis")
    assert str(e.value).startswith(f"--bound b.json: the bound's actuator is {held!r}, "
                                   f"not the scenario's 'dc_thesis' (")
    # an actuator the bound has no model of: no bound can be its judge
    with pytest.raises(UsageError, match="not the scenario's 'other' \\(None\\)"):
        compare.check_bound({"configuration": "C1", "actuator": "x"}, "b.json", "C1",
                            "other")
    ideal = actuator_for("ideal", 2.0).name
    compare.check_bound({"configuration": "C1", "actuator": ideal}, "b.json", "C1", "ideal",
                        2.0)
    with pytest.raises(UsageError, match="not the scenario's 'ideal'"):
        compare.check_bound({"configuration": "C1", "actuator": ideal}, "b.json", "C1",
                            "ideal", 3.0)


def test_a_design_above_the_bound_is_flagged(monkeypatch):
    # Above 100 % of the bound the run holds something the bound's model leaves out
    # (notes/hardware-sensors.md: the frictionless gear's back-driven link drifting 64
    # deg, 117.7 % of the bound): bound_share says so (above_bound), at 100 % it does
    # not, and compare's text prints the note and the link's start and end angles.
    import math

    monkeypatch.setattr(compare, "check_bound", lambda *a, **k: None)

    def result(body):
        return {"configuration": "C1", "improvement_pct": {
            "body_acc": body, "strut_defl": 1.0, "tyre_defl": 0.1, "susp_defl": 1.0}}

    assert compare.bound_share(result(60.0), _bound(None), "b.json", "ideal")[
        "above_bound"] is False
    assert compare.bound_share(result(60.0001), _bound(None), "b.json", "ideal")[
        "above_bound"] is True
    # above a bound of 0 % (no share to take) it is flagged too
    zero = _bound(None)
    zero["improvement_pct"]["body_acc"] = 0.0
    s0 = compare.bound_share(result(1.0), zero, "b.json", "ideal")
    assert s0["share_pct"]["body_acc"] is None and s0["above_bound"] is True
    assert compare.bound_share(result(-1.0), zero, "b.json", "ideal")["above_bound"] is False
    rms = {"body_acc": 1.0, "susp_defl": 1.0, "strut_defl": 1.0, "tyre_defl": 1.0}
    r = {**result(70.0), "scenario": {"name": "s"}, "model": "linear",
         "passive": {"rms": rms}, "active": {"rms": rms, "link": {
             "angle_start_rad": math.radians(90.0), "angle_min_rad": math.radians(26.3),
             "angle_max_rad": math.radians(90.0), "angle_end_rad": math.radians(26.3)}},
         "checks": [], "passed": True, "reasons": [], "min_improvement_pct": 0.0,
         "bound_share": compare.bound_share(result(70.0), _bound(None), "b.json", "ideal")}
    r["improvement_pct"].update(body_acc=70.0)
    text = compare.format_comparison(r)
    assert ("link angle: 90.0 deg at the start, 26.3..90.0 deg, 26.3 deg at the end"
            in text)
    assert "  friction: none\n" in text            # the summary's friction block: None
    fr = {"strut": "table_2_2", "strut_coulomb_N": 0.4251, "rail_coulomb_N": 0.05}
    r["active"]["friction"] = {**fr, "sticks": True}
    assert ("friction: strut table_2_2 (0.425 N Coulomb), rails 0.05 N; sticks"
            in compare.format_comparison(r))
    r["active"]["friction"] = {**fr, "sticks": False}
    assert "rails 0.05 N; soft, does not stick" in compare.format_comparison(r)
    r["active"]["friction"] = None
    assert "note: this design is above the bound" in text
    r["bound_share"] = compare.bound_share(result(50.0), _bound(None), "b.json", "ideal")
    assert "above the bound" not in compare.format_comparison(r)


def test_bound_share_reads_the_plan_at_the_runs_step_cost_and_kind(monkeypatch):
    # bound_share's at_run_timestep clause: the bound's plan measured at the run's step
    # is used when that step is the run's to 1e-12 relative (a step 1e-9 off is another
    # step: None), and its share is the design's of it; the cost (default "sampled" for
    # a bound.json without one) and the actuator's model kind are passed on; the note
    # is the whole stated text (mutation survivors: the fast tests did not read these).
    monkeypatch.setattr(compare, "check_bound", lambda *a, **k: None)
    dt = 1.25e-4
    at, b = _bound_at_run_step(dt)
    result = {"configuration": "C1", "active": {"timestep_s": dt}, "improvement_pct": {
        "body_acc": 45.0, "strut_defl": 10.0, "tyre_defl": 0.5, "susp_defl": 1.0}}
    s = compare.bound_share(result, b, "b.json", "mg996r")
    assert s["cost"] == "integrated" and s["actuator_kind"] == "servo_exact"
    assert s["plan_at_run_timestep_improvement_pct"] == at["improvement_pct"]
    assert s["share_of_plan_at_run_timestep_pct"] == pytest.approx(
        {"body_acc": 90.0, "strut_defl": 50.0, "tyre_defl": 50.0, "susp_defl": -50.0},
        rel=1e-12)
    assert s["note"] == (
        "the share is of the upper bound: the linear model's offline optimum at its own "
        "step (0.004 s), the whole road known, the link's limits relaxed over its range; "
        "body_acc's share is of body_acc_tyre_rule_pct where bound.json has it (the bound "
        "on the body acceleration with the tyre not worse than passive), the other keys' "
        "of the upper bound's plan; certified: its plan keeps the limits, so it is the "
        "optimum; it leaves out: x")
    for other in (dt * (1 + 1e-9), dt * (1 - 1e-9)):
        r2 = {**result, "active": {"timestep_s": other}}
        s2 = compare.bound_share(r2, b, "b.json", "mg996r")
        assert s2["plan_at_run_timestep_improvement_pct"] is None
        assert s2["share_of_plan_at_run_timestep_pct"] is None
    # no run step (an old compare.json), no at_run_timestep: None
    assert compare.bound_share({**result, "active": {}}, b, "b.json", "mg996r")[
        "plan_at_run_timestep_improvement_pct"] is None
    b2 = {k: v for k, v in b.items() if k not in ("cost", "at_run_timestep",
                                                  "actuator_kind")}
    s3 = compare.bound_share(result, b2, "b.json", "mg996r")
    assert s3["cost"] == "sampled" and s3["actuator_kind"] is None
    assert s3["plan_at_run_timestep_improvement_pct"] is None
    assert s3["note"].endswith("certified: its plan keeps the limits, so it is the optimum; "
                               "it leaves out: x")
    b3 = {**b2, "certified": False}
    assert ("not certified: its plan breaks the link's limits, the optimum lies between "
            "feasible_plan_improvement_pct and it; it leaves out: x") in compare.bound_share(
                result, b3, "b.json", "mg996r")["note"]


def test_a_bound_of_another_duty_hold_is_refused():
    # check_bound_problem: the exact servo's duty hold follows the scenario's model and
    # step (bound.duty_hold_for), so a rig bound (0.125 ms hold) does not judge a linear
    # run of the same file (the servo model's sub-steps: null) and the other way round
    # (review11: accepted before, 89.87 % of the rig's 22.89 % against the linear's own
    # 22.78 %). One line naming both holds.
    from savgs_rig.errors import UsageError
    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies.bound import problem_record

    rig, _, _ = load_scenario("scenarios/bump-c1-preview.yaml")
    lin, _, _ = load_scenario("scenarios/bump-c1-preview.yaml", ["model=linear"])

    def bound(scn, hold):
        return {**problem_record(scn), "actuator_kind": "servo_exact", "step_s": 0.004,
                "duty_hold_s": hold}

    compare.check_bound_problem(bound(rig, 0.000125), "b.json", rig)
    compare.check_bound_problem(bound(lin, None), "b.json", lin)
    with pytest.raises(UsageError, match=r"^--bound b.json: the bound's exact servo holds "
                                         r"its duty over 0.000125 s, not this scenario's "
                                         r"the servo model's sub-steps \(model linear, "
                                         r"timestep_s 0.000125; run savgs-rig bound on this "
                                         r"scenario\)$"):
        compare.check_bound_problem(bound(lin, 0.000125), "b.json", lin)
    with pytest.raises(UsageError, match=r"over the servo model's sub-steps, not this "
                                         r"scenario's 0.000125 s \(model multibody"):
        compare.check_bound_problem(bound(rig, None), "b.json", rig)
    # the held-mean model has no duty hold to check
    compare.check_bound_problem({**bound(lin, 0.000125), "actuator_kind": "servo_torque"},
                                "b.json", lin)


def test_compare_prints_the_share_lines_whole(monkeypatch):
    # format_comparison's bound lines, whole (mutation survivors: the fast tests did not
    # read them): the share with the bound's cost and certificate, the bound's plan at
    # the run's step and the design's share of it with why the two differ
    # (bound.replay_differs by cost and model kind), the note above the bound, the
    # friction's softness, and "bound: not computed here (...)".
    import math

    from savgs_rig.studies.bound import replay_differs

    monkeypatch.setattr(compare, "check_bound", lambda *a, **k: None)
    dt = 1.25e-4
    at, b = _bound_at_run_step(dt)
    imp = {"body_acc": 45.0, "strut_defl": 10.0, "tyre_defl": 0.5, "susp_defl": 1.0}
    rms = {"body_acc": 1.0, "susp_defl": 1.0, "strut_defl": 1.0, "tyre_defl": 1.0}
    r = {"configuration": "C1", "improvement_pct": imp, "scenario": {"name": "s"},
         "model": "multibody", "passive": {"rms": rms},
         "active": {"rms": rms, "timestep_s": dt, "friction": {
             "strut": "table_2_2", "strut_coulomb_N": 0.4251, "rail_coulomb_N": 0.05,
             "sticks": False}},
         "checks": [], "passed": True, "reasons": [], "min_improvement_pct": 0.0}
    r["bound_share"] = compare.bound_share(r, b, "b.json", "mg996r")
    lines = compare.format_comparison(r).splitlines()
    assert ("  share of the bound (b.json): body_acc 75.00 % of the bound's 60.00 % (ideal; "
            "cost integrated; certified: the optimum)") in lines
    why = replay_differs("integrated", "servo_exact")
    assert (f"  the bound's plan measured at this run's step: body_acc 50.00 %; this design "
            f"90.00 % of it ({why})") in lines
    assert ("  friction: strut table_2_2 (0.425 N Coulomb), rails 0.05 N; soft, does not "
            "stick (MuJoCo's default softness: the kinematic link drive, "
            "notes/hardware-friction.md)") in lines
    assert not any("above the bound" in line for line in lines)
    assert not any(line.startswith("  bound: not computed") for line in lines)
    # not certified, no cost recorded (sampled), no plan at the run's step, above the
    # bound, and a bound not computed
    b2 = {**_bound(None), "certified": False}
    r["improvement_pct"] = {**imp, "body_acc": 66.0}
    r["bound_share"] = compare.bound_share(r, b2, "b.json", "mg996r")
    r["bound_not_computed"] = "a reason"
    lines = compare.format_comparison(r).splitlines()
    assert ("  share of the bound (b.json): body_acc 110.00 % of the bound's 60.00 % (ideal; "
            "cost sampled; an upper bound, not certified)") in lines
    assert not any("the bound's plan measured" in line for line in lines)
    assert ("  note: this design is above the bound: the run holds something the bound's "
            "model leaves out (bound.json's leaves_out; e.g. a link that drifts, see the link "
            "angle above), or its tyre is worse than the bound's tyre rule allows, so the "
            "gain is not one the bound can judge") in lines
    assert "  bound: not computed here (a reason)" in lines
    assert math.isfinite(r["bound_share"]["share_pct"]["body_acc"])


def test_a_bound_of_another_problem_is_refused_in_one_line():
    # check_bound_problem's refusals, whole: the first problem field that differs, its
    # value in the bound ("(not recorded)" when absent) and the scenario's; a servo
    # field the bound does not plan with is refused with the --bound prefix; the duty
    # hold is judged at the bound's own step (a 4.1 ms bound: no hold divides it).
    from savgs_rig.errors import UsageError
    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies.bound import problem_record

    rig, _, _ = load_scenario("scenarios/bump-c1-preview.yaml")
    rec = problem_record(rig)
    with pytest.raises(UsageError, match=r"^--bound b.json: the bound's duration_s is 4.0, "
                                         r"not the scenario's 8.0 \(run savgs-rig bound on "
                                         r"this scenario\)$"):
        compare.check_bound_problem({**rec, "duration_s": 4.0}, "b.json", rig)
    no_seed = {k: v for k, v in rec.items() if k != "seed"}
    with pytest.raises(UsageError, match=r"^--bound b.json: the bound's seed is '\(not "
                                         r"recorded\)', not the scenario's None "):
        compare.check_bound_problem(no_seed, "b.json", rig)
    servo, _, _ = load_scenario("scenarios/bump-c1-preview.yaml",
                                ["controller.servo.frame_rate_hz=250"])
    with pytest.raises(UsageError, match=r"^--bound b.json: "):
        compare.check_bound_problem(rec, "b.json", servo)
    odd = {**rec, "actuator_kind": "servo_exact", "step_s": 0.0041, "duty_hold_s": None}
    compare.check_bound_problem(odd, "b.json", rig)
    with pytest.raises(UsageError, match=r"holds its duty over 0.000125 s, not this "
                                         r"scenario's the servo model's sub-steps"):
        compare.check_bound_problem({**odd, "duty_hold_s": 0.000125}, "b.json", rig)
    # a hand-edited step: one line, no traceback
    for bad in (None, "4 ms", 0.0):
        with pytest.raises(UsageError, match=r"^--bound b.json: the bound's step_s is "):
            compare.check_bound_problem({**odd, "step_s": bad}, "b.json", rig)
