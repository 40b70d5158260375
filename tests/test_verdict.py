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

from savgs_rig import metrics, verdict
from savgs_rig.compare import comparison_result, format_comparison
from savgs_rig.configuration import get_configuration
from savgs_rig.scenario import validate_scenario
from savgs_rig.summary import to_dict
from savgs_rig.trace import Trace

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


def _link(broken=(), speed=1.0, torque=0.05):
    return {"angle_min_rad": 1.2, "angle_max_rad": 1.9, "speed_peak_rad_per_s": speed,
            "torque_peak_N_m": torque, "within_limits": not broken,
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
    assert main(["run", "scenarios/bump-c1.yaml", "--no-record", "--out", str(out),
                 "--set", "model=linear", "--set", "duration_s=1"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["controller"] == "lqr_filter_aware"
    assert "regularisation" not in s["controller_settings"]
    assert s["controller_settings"]["link_stroke_weight"] == pytest.approx(1.78e-10)
    out2 = tmp_path / "o2"
    assert main(["run", "scenarios/bump-c1.yaml", "--no-record", "--out", str(out2),
                 "--set", "model=linear", "--set", "duration_s=1",
                 "--set", "controller.type=lqr", "--set", "controller.link_stroke_weight=null",
                 "--set", "controller.command_weight=null"]) == 0
    s = json.loads((out2 / "summary.json").read_text())
    assert s["controller_settings"]["regularisation"] == pytest.approx(1e-6)
    assert "link_stroke_weight" not in s["controller_settings"]
