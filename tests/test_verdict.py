"""The verdict sees every constraint; the metrics compute each quantity once.

Synthetic traces with known closed-form statistics (a sine of amplitude A has rms
A / sqrt(2); a mask true on k of n intervals of dt covers k dt) drive the metrics,
and summaries built from them drive the verdict, so each check is tested against a
number computed here, not by the code under test.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from savgs_rig.results import metrics, verdict
from savgs_rig.results.summary import to_dict
from savgs_rig.scenario import load_scenario, validate_scenario
from savgs_rig.sim.trace import Trace
from savgs_rig.studies.compare import comparison_result, format_comparison
from savgs_rig.vehicle.configuration import get_configuration

CFG = get_configuration("C1")
DT = 1e-3
T = np.arange(2001) * DT  # 2 s, 2000 intervals


def _trace(susp_amp=1e-3, tyre_amp=0.2e-3, acc_amp=0.1, force=None, strut_stop=None,
           arm_stop=None) -> Trace:
    s = np.sin(2 * math.pi * 5.0 * T)  # whole periods: rms = amp / sqrt(2) exactly
    f = np.full(T.size, 6.4) if force is None else force
    zeros = np.zeros(T.size)
    return Trace(t=T, z_r=zeros, dz_r=zeros, z_s=zeros, z_u=zeros, dz_s=zeros, dz_u=zeros,
                 body_acc=acc_amp * s, susp_defl=susp_amp * s, strut_defl=susp_amp * s,
                 tyre_defl=tyre_amp * s, tyre_force=f,
                 strut_stop=np.zeros(T.size, bool) if strut_stop is None else strut_stop,
                 arm_stop=np.zeros(T.size, bool) if arm_stop is None else arm_stop)


def _link(broken=(), speed=1.0, torque=0.05, at_stop=0.0):
    return {"angle_min_rad": 1.2, "angle_max_rad": 1.9, "speed_peak_rad_per_s": speed,
            "torque_peak_N_m": torque, "within_limits": not broken,
            "time_at_link_stop_s": at_stop, "time_at_range_clamp_s": 0.0,
            "limits_broken": list(broken), "time_at_command_speed_limit_s": 0.0,
            "limits": {"max_speed_rad_per_s": 6.16, "max_torque_N_m": 0.922,
                       "range_rad": [math.radians(20), math.radians(160)]}}


def _summary(tr: Trace, link=None) -> dict:
    return {"rms": to_dict(metrics.rms_block(tr)),
            "constraints": to_dict(metrics.constraints(tr, CFG)),
            "configuration": "C1", "link": link}


def _checks(passive: dict, active: dict, min_improvement=0.0):
    imp = metrics.compare_block(passive, active)
    return {c.name: c for c in verdict.checks(passive, active, imp, min_improvement)}


# --- metrics: one definition of each quantity -------------------------------------

def test_rms_of_a_whole_period_sine_is_amplitude_over_root_two():
    tr = _trace(susp_amp=2e-3)
    # Closed form: rms of A sin over whole periods sampled at both ends is A/sqrt(2)
    # up to the one duplicated end sample (relative 1/(2 n) = 2.5e-4 here).
    assert metrics.rms(tr.susp_defl) == pytest.approx(2e-3 / math.sqrt(2), rel=3e-4)


def test_liftoff_counts_the_intervals_with_no_contact_force():
    force = np.full(T.size, 6.4)
    force[100:350] = 0.0           # 250 samples with no contact force: 0.25 s
    force[500] = metrics.LIFTOFF_FORCE_N * 0.5  # below the threshold: 1 ms more
    force[600] = metrics.LIFTOFF_FORCE_N * 2.0  # above it: still in contact
    force[-1] = 0.0                # the last sample stands for no interval
    tr = _trace(force=force)
    assert metrics.liftoff_s(tr) == pytest.approx(0.251, abs=1e-12)
    c = metrics.constraints(tr, CFG)
    assert c.tyre_liftoff_s == pytest.approx(0.251, abs=1e-12)
    assert c.tyre_contact_ok is False
    assert metrics.constraints(_trace(), CFG).tyre_contact_ok is True


def test_end_stop_times_come_from_the_trace_masks():
    strut = np.zeros(T.size, bool)
    strut[10:40] = True            # 30 ms
    arm = np.zeros(T.size, bool)
    arm[1000:1005] = True          # 5 ms
    c = metrics.constraints(_trace(strut_stop=strut, arm_stop=arm), CFG)
    assert c.strut_stop_s == pytest.approx(0.030, abs=1e-12)
    assert c.arm_stop_s == pytest.approx(0.005, abs=1e-12)
    assert c.end_stop_ok is False
    tr = _trace()
    tr.strut_stop = None
    c = metrics.constraints(tr, CFG)
    assert c.strut_stop_s is None and c.end_stop_ok is None


@pytest.mark.parametrize("factor, ok_997, ok_thesis", [(0.9, True, True), (1.1, False, True),
                                                        (3.1, False, False)])
def test_rattle_space_rules_around_their_limits(factor, ok_997, ok_thesis):
    # rms = amp/sqrt(2): choose amp so the rms sits at factor * y2_max / 3.
    amp = factor * CFG.y2_max / 3.0 * math.sqrt(2)
    c = metrics.constraints(_trace(susp_amp=amp), CFG)
    assert c.susp_defl_ok is ok_997          # the 99.7 % rule, rms <= y2_max / 3
    assert c.susp_defl_ok_thesis is ok_thesis  # rms <= y2_max
    assert c.susp_defl_peak_ok is (amp <= CFG.y2_max)
    assert c.rattle_space_ok is (ok_997 and amp <= CFG.y2_max)


def test_tyre_rules_use_y3_max():
    amp = 1.1 * CFG.y3_max / 3.0 * math.sqrt(2)   # rms 10 % above y3_max / 3
    c = metrics.constraints(_trace(tyre_amp=amp), CFG)
    assert c.tyre_defl_ok is False and c.tyre_defl_ok_thesis is True
    amp = 0.9 * CFG.y3_max / 3.0 * math.sqrt(2)
    assert metrics.constraints(_trace(tyre_amp=amp), CFG).tyre_defl_ok is True


# --- the verdict -------------------------------------------------------------------

def _pair(**active_kwargs):
    passive = _summary(_trace(), link=None)
    kw = {"acc_amp": 0.05, **active_kwargs}
    link = kw.pop("link", _link())
    return passive, _summary(_trace(**kw), link=link)


def test_a_better_design_inside_every_limit_passes_every_check():
    passive, active = _pair()
    checks = _checks(passive, active, min_improvement=40.0)
    assert set(checks) == {"body_acc", "tyre_defl", "tyre_liftoff", "strut_stop", "arm_stop",
                           "rattle_space", "link_range", "link_speed", "link_torque"}
    assert all(c.passed for c in checks.values())


def test_comfort_below_the_required_improvement_fails():
    passive, active = _pair()  # 50 % better body acceleration (0.05 against 0.1)
    assert _checks(passive, active, 49.0)["body_acc"].passed
    c = _checks(passive, active, 51.0)["body_acc"]
    assert not c.passed
    assert c.limit == pytest.approx(passive["rms"]["body_acc"] * 0.49)


def test_worse_tyre_deflection_fails():
    passive, active = _pair(tyre_amp=0.2e-3 * 1.001)
    assert not _checks(passive, active)["tyre_defl"].passed
    passive, active = _pair(tyre_amp=0.2e-3 * 0.999)
    assert _checks(passive, active)["tyre_defl"].passed


def test_longer_liftoff_than_passive_fails():
    force = np.full(T.size, 6.4)
    force[10:20] = 0.0
    passive, active = _pair(force=force)
    assert not _checks(passive, active)["tyre_liftoff"].passed
    # Both lifted off equally long: not worse.
    passive = _summary(_trace(force=force))
    assert _checks(passive, active)["tyre_liftoff"].passed


def test_an_end_stop_passive_did_not_touch_fails():
    stop = np.zeros(T.size, bool)
    stop[5] = True
    passive, active = _pair(strut_stop=stop)
    checks = _checks(passive, active)
    assert not checks["strut_stop"].passed and checks["arm_stop"].passed
    passive, active = _pair(arm_stop=stop)
    assert not _checks(passive, active)["arm_stop"].passed
    # Passive touched it longer: active is not worse.
    long_stop = stop.copy()
    long_stop[6:9] = True
    passive = _summary(_trace(arm_stop=long_stop))
    assert _checks(passive, active)["arm_stop"].passed


def test_a_model_without_end_stop_data_gets_no_pass_on_them():
    passive, active = _pair()
    for s in (passive, active):
        s["constraints"]["strut_stop_s"] = None
    assert not _checks(passive, active)["strut_stop"].passed


def test_rattle_space_broken_by_active_only_fails():
    amp = 1.2 * CFG.y2_max / 3.0 * math.sqrt(2)   # rms 20 % above the 99.7 % limit
    passive, active = _pair(susp_amp=amp)
    assert not _checks(passive, active)["rattle_space"].passed
    # Peak beyond the travel with the rms inside the rule also fails.
    spike = _trace()
    spike.susp_defl = spike.susp_defl.copy()
    spike.susp_defl[7] = 1.01 * CFG.y2_max
    active = _summary(spike, link=_link())
    active["rms"]["body_acc"] = 0.0
    assert not _checks(passive=_summary(_trace()), active=active)["rattle_space"].passed


def test_rattle_space_judged_against_passive_when_passive_breaks_it():
    amp = 1.2 * CFG.y2_max / 3.0 * math.sqrt(2)
    passive = _summary(_trace(susp_amp=amp))
    _, active = _pair(susp_amp=amp * 0.99)
    assert _checks(passive, active)["rattle_space"].passed
    _, active = _pair(susp_amp=amp * 1.01)
    assert not _checks(passive, active)["rattle_space"].passed


@pytest.mark.parametrize("broken, name", [(["range"], "link_range"), (["speed"], "link_speed"),
                                          (["torque"], "link_torque")])
def test_link_outside_a_limit_fails_that_check(broken, name):
    passive, active = _pair(link=_link(broken=broken))
    checks = _checks(passive, active)
    assert not checks[name].passed
    assert [n for n, c in checks.items() if not c.passed] == [name]


def test_no_link_data_fails_the_link_checks():
    passive, active = _pair(link=None)
    checks = _checks(passive, active)
    assert not any(checks[n].passed for n in ("link_range", "link_speed", "link_torque"))


def test_compare_json_lists_every_check_and_the_speed_cap_time():
    scn = validate_scenario({"name": "x", "configuration": "C1", "duration_s": 2.0,
                             "timestep_s": 1e-3, "road": {"type": "bump"},
                             "controller": {"type": "lqr"}}, "x.yaml")
    passive, active = _pair(tyre_amp=0.3e-3)
    active = copy.deepcopy(active)
    active["link"]["time_at_command_speed_limit_s"] = 0.97
    r = comparison_result(scn, "x.yaml", passive, active, None, 10.0)
    assert r["passed"] is False
    assert [c["name"] for c in r["checks"] if not c["passed"]] == ["tyre_defl"]
    assert all(set(c) == {"name", "passive", "active", "limit", "unit", "rule", "passed"}
               for c in r["checks"])
    assert r["command_speed_cap_s"] == 0.97
    assert len(r["reasons"]) == 1 and r["reasons"][0].startswith("tyre_defl")
    text = format_comparison({**r, "improvement_pct": {**r["improvement_pct"]},
                              "scenario": {"name": "x"}, "model": "linear",
                              "configuration": "C1"})
    assert "0.97 s at the SAVGS block's cap" in text
    assert "tyre_defl" in text and "FAIL" in text


def test_no_motion_yet_gives_no_improvement_and_no_crash():
    # A run that ends before the bump: passive rms is zero, PC undefined (None).
    scn = validate_scenario({"name": "x", "configuration": "C1", "duration_s": 2.0,
                             "timestep_s": 1e-3, "road": {"type": "bump"},
                             "controller": {"type": "lqr"}}, "x.yaml")
    still = _trace(susp_amp=0.0, tyre_amp=0.0, acc_amp=0.0)
    passive, active = _summary(still), _summary(still, link=_link())
    r = comparison_result(scn, "x.yaml", passive, active, None, 0.0)
    assert r["improvement_pct"]["body_acc"] is None
    assert r["passed"] is False  # no comfort gain to judge: the comfort check fails
    assert "n/a" in format_comparison(r)


def test_summary_records_only_the_controller_settings_the_design_applied(tmp_path):
    # The filter-aware design has no body-velocity regularisation (it weights the
    # link stroke instead): the summary must not record one as if it were applied.
    import json

    from savgs_rig.cli import main
    out = tmp_path / "o"
    assert main(["run", "scenarios/thesis-bump-c1.yaml", "--no-record", "--out", str(out),
                 "--set", "model=linear", "--set", "duration_s=1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["controller"] == "lqr_filter_aware"
    assert "regularisation" not in s["controller_settings"]
    assert s["controller_settings"]["link_stroke_weight"] == pytest.approx(1.78e-10)
    out2 = tmp_path / "o2"
    assert main(["run", "scenarios/thesis-bump-c1.yaml", "--no-record", "--out", str(out2),
                 "--set", "model=linear", "--set", "duration_s=1",
                 "--set", "controller.type=lqr", "--set", "controller.link_stroke_weight=null",
                 "--set", "controller.command_weight=null"]) == 0
    s = json.loads((out2 / "summary.json").read_text())
    assert s["controller_settings"]["regularisation"] == pytest.approx(1e-6)
    assert "link_stroke_weight" not in s["controller_settings"]


# --- boundaries and exact content (each kills a mutant that survived; see
# notes/mutation-testing.md) --------------------------------------------------------

def _flat(value: float, n: int = 2) -> Trace:
    """A trace whose every signal is the constant ``value``: its rms is exactly
    |value| (sqrt((v^2 + v^2) / 2) is exact in IEEE arithmetic), so a rule can be
    tested exactly at its limit."""
    t = np.arange(n) * DT
    c = np.full(n, value)
    z = np.zeros(n)
    return Trace(t=t, z_r=z, dz_r=z, z_s=z, z_u=z, dz_s=z, dz_u=z, body_acc=c,
                 susp_defl=c, strut_defl=c, tyre_defl=c, tyre_force=np.full(n, 6.4),
                 strut_stop=np.zeros(n, bool), arm_stop=np.zeros(n, bool))


def test_rules_hold_exactly_at_their_limits():
    # "rms <= y_max/3": a run exactly at the limit is inside it (SPEC section 5).
    c = metrics.constraints(_flat(CFG.y2_max / 3.0), CFG)
    assert c.susp_defl_ok is True and c.rattle_space_ok is True
    c = metrics.constraints(_flat(CFG.y3_max / 3.0), CFG)
    assert c.tyre_defl_ok is True
    c = metrics.constraints(_flat(CFG.y2_max), CFG)
    assert c.susp_defl_ok_thesis is True and c.susp_defl_peak_ok is True
    c = metrics.constraints(_flat(CFG.y3_max), CFG)
    assert c.tyre_defl_ok_thesis is True and c.tyre_defl_peak_ok is True
    assert c.tyre_defl_peak_m == CFG.y3_max and c.tyre_defl_max_m == CFG.y3_max
    assert c.liftoff_force_n == metrics.LIFTOFF_FORCE_N
    # Peak exactly at y2_max with the rms inside the 99.7 % rule: still inside.
    tr = _trace(susp_amp=0.0)
    tr.susp_defl = np.zeros(T.size)
    tr.susp_defl[3] = CFG.y2_max
    assert metrics.constraints(tr, CFG).rattle_space_ok is True


def test_a_force_exactly_at_the_threshold_counts_as_lifted_off():
    force = np.full(T.size, 6.4)
    force[10] = metrics.LIFTOFF_FORCE_N
    assert metrics.liftoff_s(_trace(force=force)) == pytest.approx(DT, abs=1e-15)


def test_time_where_on_short_and_integer_inputs():
    assert metrics.time_where([True], [0.0]) == 0.0
    assert metrics.time_where([], []) == 0.0
    assert metrics.time_where([True, False], [0.0, 0.5]) == 0.5
    # A 0/1 integer mask is a truth mask, not an index array.
    assert metrics.time_where([0, 1, 1, 0], [0.0, 1.0, 2.0, 3.0]) == 2.0
    # A non-uniform grid: each true sample stands for its own interval.
    assert metrics.time_where([True, False, True, False], [0.0, 0.1, 0.4, 1.0]) == \
        pytest.approx(0.1 + 0.6)


def test_one_stop_alone_breaks_end_stop_ok():
    for which in ("strut_stop", "arm_stop"):
        mask = np.zeros(T.size, bool)
        mask[50] = True
        c = metrics.constraints(_trace(**{which: mask}), CFG)
        assert c.end_stop_ok is False


def test_improvement_pc_is_eq_3_67_and_normalised_rms_divides_by_root_v():
    assert metrics.improvement_pct(0.75, 1.0) == pytest.approx(25.0, abs=1e-12)
    assert metrics.improvement_pct(1.5, 1.0) == pytest.approx(-50.0, abs=1e-12)
    assert metrics.improvement_pct(None, 1.0) is None
    assert metrics.improvement_pct(1.0, None) is None
    assert metrics.improvement_pct(1.0, 0.0) is None
    n = metrics.normalised({"a": 2.0, "b": None}, 4.0)
    assert n == {"a": 1.0, "b": None}
    assert metrics.normalised({"a": 2.0}, None) is None
    r = metrics.rms_block(_trace())
    assert r.control_u is None  # a signal the trace does not have


def test_improvement_against_the_other_configuration():
    p = {"rms": {"body_acc": 0.1, "susp_defl": 1e-3, "strut_defl": 1e-3, "tyre_defl": 2e-4}}
    a = {"rms": {"body_acc": 0.05, "susp_defl": 2e-3, "strut_defl": 0.5e-3,
                 "tyre_defl": 1e-4}}
    o = {"configuration": "C2",
         "rms": {"body_acc": 0.2, "susp_defl": 4e-3, "strut_defl": 1e-3, "tyre_defl": 4e-4}}
    imp = metrics.compare_block(p, a, o)
    assert imp["body_acc"] == pytest.approx(50.0) and imp["susp_defl"] == pytest.approx(-100.0)
    assert imp["vs_other_configuration"] == {
        "configuration": "C2", "body_acc": pytest.approx(75.0), "susp_defl": pytest.approx(50.0),
        "strut_defl": pytest.approx(50.0), "tyre_defl": pytest.approx(75.0),
        # the standard measures: None where the summaries do not carry them
        "body_acc_wk": None, "body_acc_wk_scaled": None, "dynamic_tyre_load": None,
        "vdv": None, "mtvv": None}


def test_equal_runs_are_not_worse_and_exactly_the_required_gain_passes():
    passive = _summary(_trace())
    same = _summary(_trace(), link=_link())
    checks = _checks(passive, same)
    assert checks["tyre_defl"].passed and checks["tyre_liftoff"].passed
    assert checks["body_acc"].passed  # 0 % improvement against a 0 % requirement
    # Exactly the required improvement: compute the requirement from the runs.
    passive, active = _pair()
    imp = metrics.compare_block(passive, active)["body_acc"]
    assert _checks(passive, active, imp)["body_acc"].passed


def test_passive_at_a_stop_active_there_longer_fails():
    short = np.zeros(T.size, bool)
    short[5] = True
    longer = short.copy()
    longer[6:9] = True
    passive = _summary(_trace(strut_stop=short))
    _, active = _pair(strut_stop=longer)
    assert not _checks(passive, active)["strut_stop"].passed


def test_one_model_reporting_stops_and_the_other_not_gets_no_pass():
    passive, active = _pair()
    passive["constraints"]["arm_stop_s"] = None  # active reports 0, passive cannot tell
    c = _checks(passive, active)["arm_stop"]
    assert not c.passed and c.rule.endswith("(the model does not report it)")


def test_rattle_space_against_a_breaking_passive_needs_rms_and_peak_both():
    amp = 1.2 * CFG.y2_max / 3.0 * math.sqrt(2)
    passive = _summary(_trace(susp_amp=amp))
    tr = _trace(susp_amp=amp * 0.99, acc_amp=0.05)     # smaller rms ...
    tr.susp_defl = tr.susp_defl.copy()
    tr.susp_defl[7] = amp * 1.5                        # ... but a larger peak
    active = _summary(tr, link=_link())
    assert not _checks(passive, active)["rattle_space"].passed


def test_check_records_are_exact():
    # The compare table and compare.json show these fields: pin each one for a known
    # pair (values from the closed-form rms A/sqrt(2) of the synthetic traces).
    passive, active = _pair()
    checks = _checks(passive, active, 10.0)
    root2 = math.sqrt(2)
    y2 = CFG.y2_max
    expected = {
        "body_acc": (0.1 / root2, 0.05 / root2, 0.9 * 0.1 / root2, "m/s^2",
                     "rms improvement over passive >= 10 %"),
        "tyre_defl": (0.2e-3 / root2, 0.2e-3 / root2, 0.2e-3 / root2, "m",
                      "rms not larger than passive's"),
        "tyre_liftoff": (0.0, 0.0, 0.0, "s", "lifted off no longer than passive"),
        "strut_stop": (0.0, 0.0, 0.0, "s",
                       "no end stop of the strut stroke that passive did not touch"),
        "arm_stop": (0.0, 0.0, 0.0, "s",
                     "no end stop of the lower-arm travel that passive did not touch"),
        "rattle_space": (1e-3 / root2, 1e-3 / root2, y2 / 3.0, "m",
                         "susp_defl rms <= y2_max/3 and peak <= y2_max"),
        "link_range": (None, 0.0, 0.0, "s",
                       "link never at an end of its range (20-160 deg; time at the block's "
                       "range clamp or stop)"),
        "link_speed": (None, 1.0, 6.16, "rad/s",
                       "link speed peak within the actuator's no-load speed"),
        "link_torque": (None, 0.05, 0.922, "N m",
                        "link torque peak within the actuator's stall torque"),
    }
    for name, (p, a, limit, unit, rule) in expected.items():
        c = checks[name]
        got = (c.passive, c.active, c.limit)
        for g, e in zip(got, (p, a, limit), strict=True):
            assert (g is None and e is None) or g == pytest.approx(e, rel=3e-4), (name, got)
        assert (c.unit, c.rule, c.passed) == (unit, rule, True), name
    # Passive breaking the rattle rule: the rule text says what active is held to.
    amp = 1.2 * y2 / 3.0 * root2
    c = _checks(_summary(_trace(susp_amp=amp)), _pair(susp_amp=amp)[1])["rattle_space"]
    assert c.rule == ("susp_defl rms <= y2_max/3 and peak <= y2_max, or (passive breaks it) "
                      "rms and peak not larger than passive's")
    # Missing link data is named as such in the reasons.
    passive, active = _pair(link={})
    results = verdict.checks(passive, active, metrics.compare_block(passive, active), 0.0)
    assert not any(c.passed for c in results if c.name.startswith("link_"))


def test_failure_reasons_name_the_check_rule_and_values():
    passive, active = _pair(tyre_amp=0.4e-3)
    results = verdict.checks(passive, active, metrics.compare_block(passive, active), 0.0)
    reasons = verdict.failure_reasons(results)
    r2 = math.sqrt(2)
    assert reasons == [f"tyre_defl: rms not larger than passive's (passive "
                       f"{0.2e-3 / r2:.4g}, active {0.4e-3 / r2:.4g} m)"]
    link = _pair(link=_link(broken=["speed"]))
    res = verdict.checks(*link, metrics.compare_block(*link), 0.0)
    assert verdict.failure_reasons(res) == [
        "link_speed: link speed peak within the actuator's no-load speed "
        "(passive n/a, active 1 rad/s)"]


def _round_result(other=True):
    scn = validate_scenario({"name": "demo", "configuration": "C1", "duration_s": 2.0,
                             "timestep_s": 1e-3, "road": {"type": "bump"},
                             "controller": {"type": "lqr"}}, "demo.yaml")
    passive, active = _pair()
    # Round numbers so the expected text below is written by hand.
    passive["rms"].update(body_acc=0.1, susp_defl=1e-3, strut_defl=1e-3, tyre_defl=2e-4)
    active["rms"].update(body_acc=0.05, susp_defl=2e-3, strut_defl=0.5e-3, tyre_defl=1e-4)
    for s in (passive, active):  # the standard measures' rows: tests/test_measures.py
        s["rms"].update(body_acc_wk=None, dynamic_tyre_load=None)
    o = {"configuration": "C2", "rms": {"body_acc": 0.2, "susp_defl": 4e-3,
                                        "strut_defl": 1e-3, "tyre_defl": 4e-4}}
    return comparison_result(scn, "demo.yaml", passive, active, o if other else None, 10.0)


def test_compare_json_fields_and_the_printed_table():
    r = _round_result()
    assert r["schema"] == "savgs-rig.compare/2"
    assert r["scenario"] == {"name": "demo", "path": "demo.yaml"}
    assert r["other_passive"]["configuration"] == "C2"
    assert r["improvement_pct"]["vs_other_configuration"]["body_acc"] == pytest.approx(75.0)
    assert r["model"] == "linear" and r["configuration"] == "C1"
    assert r["min_improvement_pct"] == 10.0 and r["passed"] is True and r["reasons"] == []
    lines = format_comparison(r).splitlines()
    assert lines[0] == "demo: linear C1, passive vs active"
    assert lines[1] == "  rms            passive     active     PC %   PC vs C2 %"
    assert lines[2] == "  body_acc           0.1       0.05    50.00        75.00  [m/s^2]"
    assert lines[3] == "  susp_defl            1          2  -100.00        50.00  [mm]"
    assert lines[4] == "  strut_defl           1        0.5    50.00        50.00  [mm]"
    assert lines[5] == "  tyre_defl          0.2        0.1    50.00        75.00  [mm]"
    assert lines[6] == "  check             passive     active      limit  unit   verdict"
    assert lines[7] == ("  body_acc              0.1       0.05       0.09  m/s^2  ok  (rms "
                        "improvement over passive >= 10 %)")
    assert lines[8] == ("  tyre_defl          0.0002     0.0001     0.0002  m      ok  (rms not "
                        "larger than passive's)")
    assert lines[13] == ("  link_range            n/a          0          0  s      ok  (link "
                         "never at an end of its range (20-160 deg; time at the block's "
                         "range clamp or stop))")
    assert lines[-1] == "  verdict (min improvement 10 %): PASSED"
    assert not any("cap on the link speed" in ln for ln in lines)  # no time at the cap
    capped = _round_result()
    capped["command_speed_cap_s"] = 0.5
    assert format_comparison(capped).splitlines()[-2] == (
        "  note: the design spent 0.5 s at the SAVGS block's cap on the link speed command "
        "(part of its gain comes from that saturation)")
    plain = format_comparison(_round_result(other=False)).splitlines()
    assert plain[1] == "  rms            passive     active     PC %"
    assert plain[2] == "  body_acc           0.1       0.05    50.00  [m/s^2]"
    failed = _round_result()
    failed["passed"], failed["reasons"] = False, ["a", "b"]
    assert format_comparison(failed).splitlines()[-1] == \
        "  verdict (min improvement 10 %): FAILED: a; b"


def test_time_where_grid_rules():
    # A grid that does not start at 0 (count x step uses the span, not the end time).
    assert metrics.time_where([True, True, False], [5.0, 5.5, 6.0]) == 1.0
    # Non-uniform steps whose spread is below the first step: still summed per interval.
    assert metrics.time_where([True, False, True, False], [0.0, 1.0, 1.5, 3.0]) == 2.5
    # A stop of exactly 1 s on one side only breaks end_stop_ok.
    mask = np.zeros(T.size, bool)
    mask[:1000] = True
    for which in ("strut_stop", "arm_stop"):
        c = metrics.constraints(_trace(**{which: mask}), CFG)
        assert getattr(c, which + "_s") == 1.0 and c.end_stop_ok is False


def test_non_finite_link_data_fails_every_link_check_and_prints_fail():
    passive, active = _pair(link=_link(broken=["non-finite"]))
    checks = _checks(passive, active)
    assert [n for n, c in checks.items() if not c.passed] == ["link_range", "link_speed",
                                                               "link_torque"]
    r = _round_result()
    r["checks"][0]["passed"] = False
    assert format_comparison(r).splitlines()[7].split()[5] == "FAIL"


def test_undefined_improvement_prints_n_a_in_its_row():
    r = _round_result()
    r["improvement_pct"]["body_acc"] = None
    r["improvement_pct"]["vs_other_configuration"]["tyre_defl"] = None
    lines = format_comparison(r).splitlines()
    assert lines[2] == "  body_acc           0.1       0.05      n/a        75.00  [m/s^2]"
    assert lines[5] == "  tyre_defl          0.2        0.1    50.00          n/a  [mm]"


def test_run_comparison_records_the_scenario_path_in_every_run():
    from savgs_rig.studies.compare import run_comparison

    scn = validate_scenario({"name": "quick", "configuration": "C1", "duration_s": 1.0,
                             "timestep_s": 1e-3, "road": {"type": "bump", "start_periods": 0},
                             "controller": {"type": "lqr"}}, "quick.yaml")
    r, traces = run_comparison(scn, scenario_path="quick.yaml", min_improvement=0.0)
    assert set(traces) == {"passive", "active"}
    assert traces["passive"].link_angle is None and traces["active"].link_angle is not None
    for key in ("passive", "active", "other_passive"):
        assert r[key]["scenario"]["path"] == "quick.yaml"
        assert 0 < r[key]["diagnostics"]["total_wall_s"] < 120  # seconds of this run
    assert r["scenario"]["path"] == "quick.yaml"
    assert r["other_passive"]["configuration"] == "C2"
    r, _ = run_comparison(scn, scenario_path="quick.yaml", other_configuration=False)
    assert r["other_passive"] is None and r["min_improvement_pct"] == 0.0  # the default


def test_summary_records_vehicle_overrides_and_the_stiffness_form(tmp_path):
    import json

    from savgs_rig.cli import main
    out = tmp_path / "o"
    assert main(["run", "scenarios/thesis-bump-c1.yaml", "--no-record", "--out", str(out),
                 "--set", "model=linear", "--set", "duration_s=1", "--set",
                 "vehicle.m_s_kg=0.6", "--set", "k_eq_form=full"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["vehicle_overrides"] == {"m_s_kg": 0.6} and s["k_eq_form"] == "full"
    out2 = tmp_path / "o2"
    assert main(["run", "scenarios/thesis-bump-c1.yaml", "--no-record", "--out", str(out2),
                 "--set", "duration_s=1", "--set", "controller.type=passive"]) == 0
    s = json.loads((out2 / "summary.json").read_text())
    # A passive rig run does not use the linear stiffness form; no overrides given.
    assert s["vehicle_overrides"] is None and s["k_eq_form"] is None


def test_a_link_resting_on_its_range_stop_fails_link_range():
    # The drive clamps the link to its range, so the angle alone cannot leave it: the
    # time at the block's range stop is what the check judges.
    passive, active = _pair(link=_link(at_stop=0.004))
    checks = _checks(passive, active)
    assert not checks["link_range"].passed and checks["link_range"].active == 0.004
    assert [n for n, c in checks.items() if not c.passed] == ["link_range"]


def test_link_range_fails_on_a_real_run_that_drives_the_link_into_its_stop():
    # End to end on the linear model: the shipped C1 design with its range narrowed
    # to 85-95 deg (the design swings 82-104 deg): the block holds the link on its
    # stops, the verdict's link_range check fails, and the others are still judged.
    from savgs_rig.studies.compare import run_comparison

    scn = load_scenario("scenarios/thesis-bump-c1.yaml", ["model=linear",
                                                   "controller.link_range_deg=[85,95]"])[0]
    r, _ = run_comparison(scn, scenario_path="x.yaml", other_configuration=False)
    checks = {c["name"]: c for c in r["checks"]}
    assert checks["link_range"]["passed"] is False and checks["link_range"]["active"] > 0
    assert r["passed"] is False


def test_link_range_rule_says_when_the_range_is_unknown():
    link = _link()
    link["limits"] = {**link["limits"], "range_rad": None}
    passive, active = _pair(link=link)
    rule = _checks(passive, active)["link_range"].rule
    assert rule == ("link never at an end of its range (range unknown; time at the block's "
                    "range clamp or stop)")
