"""The frequency-scaled ISO 2631-1 weighting of the mini rig (issue 11, item 4):
``rms.body_acc_wk_scaled`` (savgs_rig/results/comfort.py ``FrequencyScaling``), its
scenario source (``road.length_scale`` of a scaled road, else ``comfort.length_scale``)
and its statement in the summary.

The law is Froude similarity (same g): a rig frequency f is the full-size frequency
f sqrt(lambda), so the scaled a_w of a steady sine at f is |Wk(f sqrt(lambda))| times
the plain rms (closed form: ``comfort.wk_response``, which matches the standard's
Table 3, tests/test_comfort.py).
"""

import math
from pathlib import Path

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.errors import ScenarioError
from savgs_rig.results import comfort, metrics
from savgs_rig.scenario import load_scenario, validate_scenario

#: The mini rig's length scale of the shipped scaled scenarios (scenarios/iso-c-c1.yaml:
#: the rig's 20 mm tyre radius against a car's 0.3 m).
LAMBDA = 0.0667


def _scenario(road, **kw):
    data = {"name": "t", "configuration": "C1", "model": "linear", "duration_s": 12.0,
            "timestep_s": 2.5e-4, "road": road, **kw}
    return validate_scenario(data, "t.yaml")


def _run(scn):
    setup, trace, wall = runner.execute(scn)
    return trace, runner.summarise(setup, trace, scenario_path="x", total_wall_s=wall)


# Rig frequencies whose full-size equivalents f sqrt(lambda) span the standard's
# 0.5-40 Hz: 0.52, 1.6, 6.3 (the peak), 16 and 40 Hz.
@pytest.mark.parametrize("f", [2.0, 6.2, 24.4, 62.0, 154.9])
def test_sine_road_gives_the_scaled_wk_ratio(f):
    # Closed form: body_acc_wk_scaled / body_acc = |Wk(f sqrt(lambda))|, within 2 %
    # (issue 11's tolerance for the unscaled Wk). Over the settled part of the run
    # (after 6 s: the body mode and the scaled 0.4 / sqrt(lambda) = 1.55 Hz high pass
    # decay) it holds to 0.6 %: the first-order hold's sinc^2(f dt) at 154.9 Hz and
    # 0.25 ms is -0.5 %.
    scn = _scenario({"type": "sine", "amplitude_m": 1e-4, "frequency_hz": f},
                    comfort={"length_scale": LAMBDA})
    trace, s = _run(scn)
    expected = abs(comfort.wk_response(f * math.sqrt(LAMBDA)))
    tail = trace.t >= 6.0
    a_ws = metrics.weighted_body_acc_scaled(trace, runner.Setup(
        scenario=scn, cfg=runner.configuration_for(scn), road=None).comfort_scaling)
    ratio = comfort.weighted_rms(a_ws[tail]) / metrics.rms(trace.body_acc[tail])
    assert ratio == pytest.approx(expected, rel=6e-3)
    # The summary's whole-run value (the start-up transient in it): within 2 %.
    assert s["rms"]["body_acc_wk_scaled"] / s["rms"]["body_acc"] == \
        pytest.approx(expected, rel=0.02)
    assert s["rms"]["body_acc_wk_scaled"] == pytest.approx(comfort.weighted_rms(a_ws),
                                                            rel=1e-12)
    # Beside it, the unscaled key is unchanged: |Wk(f)| of the same run.
    a_w = metrics.weighted_body_acc(trace)
    assert s["rms"]["body_acc_wk"] == pytest.approx(comfort.weighted_rms(a_w), rel=1e-12)


def test_scaled_weighting_is_wk_at_the_stretched_sample_time():
    # One implementation: the scaled filter is wk_filter on dt / sqrt(lambda), and
    # lambda = 1 gives the unscaled one sample for sample.
    rng = np.random.default_rng(0)
    a = rng.standard_normal(4000)
    one = comfort.FrequencyScaling(1.0, "comfort.length_scale")
    np.testing.assert_array_equal(comfort.wk_filter_scaled(a, 1e-3, one),
                                  comfort.wk_filter(a, 1e-3))
    sc = comfort.FrequencyScaling(0.25, "comfort.length_scale")
    assert sc.frequency_factor == 0.5
    np.testing.assert_array_equal(comfort.wk_filter_scaled(a, 1e-3, sc),
                                  comfort.wk_filter(a, 2e-3))
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="length_scale"):
            comfort.FrequencyScaling(bad, "x")


def test_summary_states_the_scaling_and_its_source():
    scn = _scenario({"type": "sine", "amplitude_m": 1e-4, "frequency_hz": 4.0},
                    duration_s=1.0, comfort={"length_scale": LAMBDA})
    _, s = _run(scn)
    w = s["comfort"]["scaled_weighting"]
    assert w["key"] == "rms.body_acc_wk_scaled" and w["source"] == "comfort.length_scale"
    assert w["length_scale"] == LAMBDA
    assert w["frequency_factor"] == pytest.approx(math.sqrt(LAMBDA), rel=1e-15)
    assert "Froude" in w["law"] and "sqrt(lambda)" in w["law"]
    # VDV, MTVV and a_w stay unscaled, and say so.
    assert s["comfort"]["frequency_scaling"] is None


def test_no_stated_scale_gives_no_scaled_key():
    # Neither a road scale nor comfort.length_scale: no scaled value, none guessed;
    # an ISO road left at its default scale (1, not stated) neither.
    for road in ({"type": "sine", "amplitude_m": 1e-4, "frequency_hz": 4.0},
                 {"type": "iso8608", "class": "C", "speed_m_s": 5.0}):
        _, s = _run(_scenario(road, duration_s=1.0))
        assert s["rms"]["body_acc_wk_scaled"] is None
        assert s["comfort"]["scaled_weighting"] is None
        assert s["rms"]["body_acc_wk"] > 0


def test_a_scaled_road_is_the_one_source():
    # scenarios/iso-c-c1.yaml states road.length_scale 0.0667: the scaled key uses it.
    scn, _, _ = load_scenario("scenarios/iso-c-c1.yaml",
                              ["controller.type=passive", "duration_s=1.0"])
    trace, s = _run(scn)
    w = s["comfort"]["scaled_weighting"]
    assert (w["source"], w["length_scale"]) == ("road.length_scale", 0.0667)
    sc = comfort.FrequencyScaling(0.0667, "road.length_scale")
    assert s["rms"]["body_acc_wk_scaled"] == pytest.approx(
        comfort.weighted_rms(comfort.wk_filter_scaled(trace.body_acc, 5e-4, sc)), rel=1e-12)
    # Giving comfort.length_scale as well is refused (two sources), naming the field.
    with pytest.raises(ScenarioError, match="comfort.length_scale"):
        load_scenario("scenarios/iso-c-c1.yaml", ["comfort.length_scale=0.0667"])


@pytest.mark.parametrize("value, why", [("0", "greater than 0"), ("1.5", "less than or equal"),
                                        ("'x'", "valid number"), ("{a: 1}", "valid number")])
def test_bad_comfort_scale_exits_2_naming_file_and_field(tmp_path, capsys, value, why):
    f = tmp_path / "s.yaml"
    f.write_text("name: t\nconfiguration: C1\nduration_s: 1.0\ntimestep_s: 0.001\n"
                 "road: {type: bump}\ncontroller: {type: passive}\n"
                 f"comfort: {{length_scale: {value}}}\n")
    assert main(["run", str(f), "--out", str(tmp_path / "o"), "--no-record"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "s.yaml" in err and "comfort.length_scale" in err
    assert why in err
    f.write_text("name: t\nconfiguration: C1\nduration_s: 1.0\ntimestep_s: 0.001\n"
                 "road: {type: bump}\ncomfort: {scale: 0.1}\n")
    assert main(["run", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "comfort.scale" in err


def test_compare_reports_the_scaled_row(tmp_path, capsys):
    import json

    out = tmp_path / "cmp"
    assert main(["compare", "scenarios/thesis-bump-c1.yaml", "--out", str(out),
                 "--set", "model=linear", "--set", "duration_s=4.0",
                 "--set", f"comfort.length_scale={LAMBDA}"]) == 0
    printed = capsys.readouterr().out
    r = json.loads((out / "compare.json").read_text())
    p, a = r["passive"]["rms"]["body_acc_wk_scaled"], r["active"]["rms"]["body_acc_wk_scaled"]
    assert r["improvement_pct"]["body_acc_wk_scaled"] == pytest.approx((1 - a / p) * 100,
                                                                       rel=1e-12)
    assert any(line.strip().startswith("acc_wk_scl") for line in printed.splitlines())


def test_non_uniform_samples_give_no_weighted_values():
    # Wk needs a sample period: a trace whose samples are not uniform gives None for
    # both weighted keys (and no comfort block), not a filter over a wrong dt.
    import dataclasses

    scn = _scenario({"type": "sine", "amplitude_m": 1e-4, "frequency_hz": 4.0},
                    duration_s=1.0, comfort={"length_scale": LAMBDA})
    setup, trace, _ = runner.execute(scn)
    t = trace.t.copy()
    t[1:] += 1e-4                     # one uneven step
    bad = dataclasses.replace(trace, t=t, tyre_static_force=None)
    sc = setup.comfort_scaling
    r = metrics.rms_block(bad, sc)
    assert r.body_acc_wk is None and r.body_acc_wk_scaled is None
    assert r.dynamic_tyre_load is None  # no static load stated: no dynamic load either
    assert r.body_acc == metrics.rms(trace.body_acc)
    assert metrics.weighted_body_acc_scaled(bad, sc) is None
    assert metrics.comfort_block(bad, sc) is None


def test_comfort_block_of_a_steady_sine():
    # A sine of amplitude A: a_w = |Wk| A / sqrt 2, VDV^4 = (3/8) (|Wk| A)^4 T, so
    # VDV / (a_w T^(1/4)) = (3/8)^(1/4) sqrt 2 = 1.107 and MTVV / a_w ~ 1: inside
    # ISO 2631-1 6.3.3's 1.75 and 1.5, the basic method applies. The 1 s window.
    scn = _scenario({"type": "sine", "amplitude_m": 1e-4, "frequency_hz": 6.3},
                    duration_s=8.0, comfort={"length_scale": LAMBDA})
    _, s = _run(scn)
    c = s["comfort"]
    assert c["mtvv_window_s"] == 1.0 and c["basic_method_ok"] is True
    assert c["vdv_ratio"] == pytest.approx((3 / 8) ** 0.25 * math.sqrt(2), rel=0.03)


def test_compare_block_against_the_other_configuration_has_the_comfort_measures():
    p = {"rms": {"body_acc_wk_scaled": 0.2}, "comfort": {"vdv": 0.4, "mtvv": 0.2}}
    a = {"rms": {"body_acc_wk_scaled": 0.1}, "comfort": {"vdv": 0.3, "mtvv": 0.1}}
    o = {"configuration": "C2", "rms": {"body_acc_wk_scaled": 0.4},
         "comfort": {"vdv": 0.6, "mtvv": 0.4}}
    imp = metrics.compare_block(p, a, o)
    assert imp["body_acc_wk_scaled"] == pytest.approx(50.0)
    other = imp["vs_other_configuration"]
    assert other["body_acc_wk_scaled"] == pytest.approx(75.0)
    assert other["vdv"] == pytest.approx(50.0) and other["mtvv"] == pytest.approx(75.0)


def test_a_burst_exceeds_the_mtvv_ratio_alone():
    # A 2 s sine burst of amplitude A in a T = 10 s run (closed form, before the
    # weighting's gain, which both ratios cancel): a_w = A / sqrt(T),
    # MTVV = A / sqrt 2 (a full 1 s window of the burst), so MTVV / a_w = sqrt(T / 2)
    # = 2.24 > 1.5; VDV = (3/8 A^4 2)^(1/4), VDV / (a_w T^(1/4)) = 0.75^(1/4) T^(1/4)
    # = 1.65 < 1.75. One ratio out is enough: the basic method does not apply.
    import dataclasses

    scn = _scenario({"type": "sine", "amplitude_m": 1e-4, "frequency_hz": 6.3},
                    duration_s=10.0, timestep_s=5e-4)
    _, trace, _ = runner.execute(scn)
    burst = np.where((trace.t >= 4.0) & (trace.t < 6.0),
                     np.sin(2 * np.pi * 6.3 * trace.t), 0.0)
    c = metrics.comfort_block(dataclasses.replace(trace, body_acc=burst))
    assert c.mtvv_ratio == pytest.approx(math.sqrt(5.0), rel=0.03)
    assert c.vdv_ratio == pytest.approx(0.75 ** 0.25 * 10 ** 0.25, rel=0.03)
    assert c.basic_method_ok is False


def test_an_exact_sweep_refuses_the_comfort_scale(tmp_path, capsys):
    # method: exact rows carry no weighted acceleration: an axis over the scale would
    # be recorded as applied, so it is refused (exit 2, file and field named).
    from pathlib import Path

    highway = Path(__file__).resolve().parents[1] / "scenarios" / "highway-c1.yaml"
    f = tmp_path / "ex.yaml"
    f.write_text(f"base: {highway}\nmethod: exact\n"
                 "axes: {comfort.length_scale: [0.0667, 1.0]}\n")
    assert main(["sweep", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ex.yaml" in err and "axes.comfort.length_scale" in err


def test_a_stated_road_scale_of_one_is_its_own_cache_entry(tmp_path):
    # The scaled key depends on whether road.length_scale is *stated* (a field set),
    # which the scenario's model_dump does not show: an ISO road with length_scale: 1
    # stated and one left at its default 1 dump alike but give different rows (the
    # first has rms.body_acc_wk_scaled at lambda = 1, the second none). Each must be
    # computed, not served from the other's cache entry (review3 finding).
    import csv

    from savgs_rig.studies.sweep.engine import run_sweep_file

    base = tmp_path / "iso.yaml"
    base.write_text("name: iso\nconfiguration: C1\nmodel: linear\nduration_s: 0.5\n"
                    "timestep_s: 0.0005\nroad: {type: iso8608, class: C, speed_m_s: 5.0}\n"
                    "controller: {type: passive}\n")
    cache = tmp_path / "cache"
    got = {}
    for name, extra in (("stated", "set: {road.length_scale: 1.0}\n"), ("default", "")):
        f = tmp_path / f"{name}.yaml"
        f.write_text(f"base: {base}\n{extra}axes: {{seed: [1]}}\n")
        out = tmp_path / name
        m = run_sweep_file(f, out=out, workers=1, cache=cache, progress=False, plots=False)
        (row,) = csv.DictReader((out / "results.csv").open())
        got[name] = (m["computed"], row.get("rms.body_acc_wk_scaled") or None,
                     row.get("comfort.scaled_weighting.source") or None)
    assert got["stated"][0] == 1 and float(got["stated"][1]) > 0
    assert got["stated"][2] == "road.length_scale"
    assert got["default"] == (1, None, None)


def test_a_road_with_a_scale_of_its_own_refuses_the_comfort_scale(tmp_path):
    # comfort.length_scale is for a road with no length scale of its own (ComfortSpec):
    # an ISO 8608 road, or a profile over distance, left at its default scale is a
    # full-scale road (lambda 1), so reading the rig as a 1/15 car on it is refused,
    # naming the field, as giving both is (review3: it was accepted and the a_w scaled
    # by a lambda the road did not have). A profile over time has no scale: accepted.
    with pytest.raises(ScenarioError, match=r"t\.yaml: comfort\.length_scale: .*road\."
                                            r"length_scale"):
        _scenario({"type": "iso8608", "class": "C", "speed_m_s": 5.0},
                  comfort={"length_scale": LAMBDA})
    hump = str(Path(__file__).resolve().parents[1] / "scenarios" / "roads" / "hump-3m7.csv")
    with pytest.raises(ScenarioError, match=r"comfort\.length_scale"):
        _scenario({"type": "profile", "file": hump, "speed_m_s": 2.0},
                  comfort={"length_scale": LAMBDA})
    over_time = tmp_path / "t.csv"
    over_time.write_text("t_s,z_m\n0,0\n20,0.001\n")
    scn = _scenario({"type": "profile", "file": str(over_time)},
                    comfort={"length_scale": LAMBDA})
    assert scn.comfort_length_scale == (LAMBDA, "comfort.length_scale")
