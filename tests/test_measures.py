"""Standard road and comfort measures in the summaries (issue 11, item 4): ISO 8608
roads (savgs_rig/model/roads.py), rms.body_acc_wk, the comfort block (VDV, MTVV),
the dynamic tyre load, and compare's table rows."""

import math

import numpy as np
import pytest
import scipy.signal as ss

from savgs_rig import runner
from savgs_rig.errors import ScenarioError
from savgs_rig.model import roads
from savgs_rig.results import comfort, metrics
from savgs_rig.scenario import validate_scenario
from savgs_rig.studies.compare import comparison_result, format_comparison


def _scenario(road, **kw):
    data = {"name": "t", "configuration": "C1", "model": "linear", "duration_s": 6.0,
            "timestep_s": 1e-3, "road": road, **kw}
    return validate_scenario(data, "t.yaml")


# --- ISO 8608 roads -----------------------------------------------------------------

@pytest.mark.parametrize("cls", ["A", "C", "H"])
def test_iso8608_full_scale_psd_level_at_n0_and_slope(cls):
    # SPEC section 8: G_d(n) = G_d(n0) (n/n0)^-2, the class's geometric mean at n0.
    # Welch estimate of the height sampled every 0.1 m over a 1000 m road
    # (segments of 2048 samples, 50 % overlap: 8 segments, so each estimate scatters
    # by about 1/sqrt(8 * 1.9) ~ 26 %). Level: the 14 bins within an octave around n0,
    # each compensated by (n/n0)^2, averaged: sampling error ~ 26 % / sqrt(14) ~ 7 %;
    # the test allows 3 sigma (20 %). Slope: log-log fit over 0.02-2 cycles/m
    # (~400 bins): -2 within 0.05.
    road = roads.Iso8608Road(cls, speed=20.0, duration=50.0, seed=1)
    dx = 0.1
    z = road.height(np.arange(0.0, 50.0, dx / 20.0))
    n, G = ss.welch(z, fs=1.0 / dx, nperseg=2048)
    oct_ = (n > 0.1 / math.sqrt(2)) & (n < 0.1 * math.sqrt(2))
    level = np.mean(G[oct_] * (n[oct_] / 0.1) ** 2)
    assert level == pytest.approx(roads.ISO8608_GD_N0[cls], rel=0.20)
    sel = (n > 0.02) & (n < 2.0)
    slope = np.polyfit(np.log(n[sel]), np.log(G[sel]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)


def test_iso8608_class_means_not_limits():
    # SPEC section 8: A 16 ... H 262144 e-6 m^3, each class 4x the one before.
    assert roads.ISO8608_GD_N0["A"] == 16e-6 and roads.ISO8608_GD_N0["H"] == 262144e-6
    vals = list(roads.ISO8608_GD_N0.values())
    assert all(b / a == pytest.approx(4.0) for a, b in zip(vals, vals[1:], strict=False))


def test_iso8608_length_scale_is_the_full_road_times_lambda():
    # z_lambda(x) = lambda z_1(x / lambda): at speed lambda v the scaled road is the
    # full-scale road at v with every height times lambda (same sinusoids, same draws).
    lam, v, T = 1.0 / 15.0, 25.0, 2.0
    full = roads.Iso8608Road("D", speed=v, duration=T, seed=4)
    mini = roads.Iso8608Road("D", speed=lam * v, duration=T, length_scale=lam, seed=4)
    t = np.linspace(0.0, T, 501)
    np.testing.assert_allclose(mini.height(t), lam * full.height(t), rtol=0,
                               atol=1e-12 * np.max(np.abs(full.height(t))))
    assert mini.gd_n0 == pytest.approx(lam * 1024e-6)
    assert mini.band == pytest.approx((0.011 / lam, 2.83 / lam))


def test_iso8608_velocity_is_white_as_the_thesis_highway():
    # Waviness 2: the road velocity's one-sided PSD is 4 pi^2 G(n0) n0^2 v over the
    # temporal band v*(0.011..2.83) Hz, so its variance is that times the band width
    # (exact in expectation; the 2820 independent sinusoids put the sampling error
    # of the variance near sqrt(2/2820) ~ 3 %, the test allows 8 %).
    road = roads.Iso8608Road("C", speed=20.0, duration=50.0, seed=2)
    t = np.arange(0.0, 50.0, 2e-3)
    var = 4 * math.pi**2 * 256e-6 * 0.01 * 20.0 * (2.83 - 0.011) * 20.0
    assert np.var(road.velocity(t)) == pytest.approx(var, rel=0.08)
    # the velocity is the height's derivative
    h = 1e-6
    dz = (road.height(t[:50] + h) - road.height(t[:50] - h)) / (2 * h)
    np.testing.assert_allclose(road.velocity(t[:50]), dz, rtol=1e-5, atol=1e-9)
    # the thesis's highway eps_f = pi G(n0) n0^2: 4.9e-6 m lies in class C's limits
    gd = 4.9e-6 / (math.pi * 0.01)
    assert 256e-6 / 2 < gd < 256e-6 * 2


def test_iso8608_starts_at_rest_height_and_is_seeded():
    a = roads.Iso8608Road("B", speed=10.0, duration=3.0, seed=7)
    b = roads.Iso8608Road("B", speed=10.0, duration=3.0, seed=7)
    c = roads.Iso8608Road("B", speed=10.0, duration=3.0, seed=8)
    t = np.linspace(0, 3, 301)
    assert a.height(0.0) == 0.0
    np.testing.assert_array_equal(a.height(t), b.height(t))
    assert not np.allclose(a.height(t), c.height(t))
    with pytest.raises(ValueError, match="valid: A, B"):
        roads.Iso8608Road("Z")


def test_iso8608_scenario_boundary():
    scn = _scenario({"type": "iso8608", "class": "E", "speed_m_s": 5.0,
                     "length_scale": 0.1})
    road = runner.road_for(scn)
    assert isinstance(road, roads.Iso8608Road)
    assert (road.road_class, road.speed, road.length_scale, road.seed) == ("E", 5.0, 0.1, 0)
    for bad, field in ((dict(road_class_typo="C"), "road"), (dict(**{"class": "K"}), "class"),
                       (dict(length_scale=2.0), "length_scale"),
                       (dict(exciter="cam"), "exciter")):
        road = {"type": "iso8608", "class": "C", "speed_m_s": 5.0, **bad}
        with pytest.raises(ScenarioError, match=field):
            _scenario(road)
    with pytest.raises(ScenarioError, match="sinusoids"):
        _scenario({"type": "iso8608", "class": "C", "speed_m_s": 1e4},
                  duration_s=100.0, timestep_s=5e-3)


def test_iso8608_override_and_summary_road_block():
    from savgs_rig.scenario import load_scenario

    scn, _, _ = load_scenario("scenarios/iso-c-c1.yaml", ["road.class=D",
                                                          "controller.type=passive",
                                                          "duration_s=1.0"])
    assert scn.road.road_class == "D"
    setup, trace, wall = runner.execute(scn)
    s = runner.summarise(setup, trace, scenario_path="x", total_wall_s=wall)
    assert s["road"]["class"] == "D" and s["road"]["length_scale"] == 0.0667
    assert s["road"]["gd_n0_m3"] == pytest.approx(0.0667 * 1024e-6)
    assert s["rms"]["body_acc_wk"] > 0 and s["rms"]["dynamic_tyre_load"] > 0


# --- the summary's measures ------------------------------------------------------

def _sine_run(f, duration=12.0):
    scn = _scenario({"type": "sine", "amplitude_m": 1e-4, "frequency_hz": f},
                    duration_s=duration, timestep_s=5e-4)
    setup, trace, wall = runner.execute(scn)
    return trace, runner.summarise(setup, trace, scenario_path="x", total_wall_s=wall)


@pytest.mark.parametrize("f", [0.5, 2.0, 6.3, 16.0, 40.0])
def test_sine_road_on_the_linear_model_gives_wk_ratio(f):
    # Issue 11: a steady sine road on the linear model gives
    # rms.body_acc_wk / rms.body_acc = |Wk(f)|, within 2 % from 0.5 to 40 Hz. Over the
    # settled part of the run (after 6 s: the body mode and the 0.4 Hz high pass decay)
    # it holds to 0.5 % (the FOH's sinc^2 at 40 Hz and 0.5 ms: 0.13 %).
    trace, s = _sine_run(f)
    tail = trace.t >= 6.0
    a_w = metrics.weighted_body_acc(trace)
    ratio = comfort.weighted_rms(a_w[tail]) / metrics.rms(trace.body_acc[tail])
    assert ratio == pytest.approx(abs(comfort.wk_response(f)), rel=5e-3)
    # the summary's whole-run value is the same filter over the whole run (the start-up
    # transient included, so it is not |Wk(f)| at low f)
    assert s["rms"]["body_acc_wk"] == pytest.approx(comfort.weighted_rms(a_w), rel=1e-12)


def test_dynamic_tyre_load_on_the_linear_model_is_the_tyre_spring_force():
    # Linear model: F_t - F_static = -(k_t x2 + c_t (dz_u - dz_r)) and F_static =
    # (m_s + m_u) g (Table 3.1): an independent formula from the trace's states.
    trace, s = _sine_run(4.0, duration=4.0)
    cfg = runner.configuration_for(_scenario({"type": "sine"}))
    f0 = (cfg.m_s + cfg.m_u) * 9.81
    dyn = cfg.k_t * trace.tyre_defl + cfg.c_t * (trace.dz_u - trace.dz_r)
    assert s["tyre_load"]["static_force_n"] == pytest.approx(f0, rel=1e-12)
    assert s["rms"]["dynamic_tyre_load"] == pytest.approx(metrics.rms(dyn) / f0, rel=1e-9)
    assert s["tyre_load"]["dynamic_load_peak"] == pytest.approx(np.max(np.abs(dyn)) / f0,
                                                                rel=1e-9)
    assert s["tyre_load"]["liftoff_share"] == 0.0


def test_comfort_block_of_a_bump_flags_the_transient():
    # The cam bump is a transient: ISO 2631-1 6.3.3's ratios (MTVV/a_w > 1.5 or
    # VDV/(a_w T^1/4) > 1.75) say a_w alone underestimates it.
    scn = _scenario({"type": "bump"}, duration_s=8.0, timestep_s=5e-4)
    setup, trace, wall = runner.execute(scn)
    s = runner.summarise(setup, trace, scenario_path="x", total_wall_s=wall)
    c = s["comfort"]
    a_w = metrics.weighted_body_acc(trace)
    assert c["vdv"] == pytest.approx(comfort.vdv(a_w, 5e-4), rel=1e-12)
    assert c["mtvv"] == pytest.approx(comfort.mtvv(a_w, 5e-4), rel=1e-12)
    assert c["mtvv_ratio"] > 1.5 and c["basic_method_ok"] is False
    assert c["vdv_ratio"] == pytest.approx(c["vdv"] / (s["rms"]["body_acc_wk"] * 8.0**0.25))
    assert c["weighting"] == "ISO 2631-1 Wk" and c["frequency_scaling"] is None


def test_compare_table_rows_and_improvements():
    scn = _scenario({"type": "bump"}, duration_s=8.0, timestep_s=5e-4)
    p = {"configuration": "C1", "rms": {"body_acc": 0.1, "susp_defl": 1e-3,
                                        "strut_defl": 1e-3, "tyre_defl": 2e-4,
                                        "body_acc_wk": 0.08, "dynamic_tyre_load": 0.02},
         "comfort": {"vdv": 0.4, "mtvv": 0.2}, "constraints": {}, "link": None}
    a = {"configuration": "C1", "rms": {"body_acc": 0.05, "susp_defl": 2e-3,
                                        "strut_defl": 0.5e-3, "tyre_defl": 1e-4,
                                        "body_acc_wk": 0.06, "dynamic_tyre_load": 0.01},
         "comfort": {"vdv": 0.3, "mtvv": 0.1}, "constraints": {}, "link": None}
    imp = metrics.compare_block(p, a)
    assert imp["body_acc_wk"] == pytest.approx(25.0) and imp["dynamic_tyre_load"] == \
        pytest.approx(50.0)
    assert imp["vdv"] == pytest.approx(25.0) and imp["mtvv"] == pytest.approx(50.0)
    r = {"scenario": {"name": "demo"}, "model": "linear", "configuration": "C1",
         "passive": p, "active": a, "improvement_pct": imp, "checks": [],
         "min_improvement_pct": 0.0, "passed": True, "reasons": []}
    lines = format_comparison(r).splitlines()
    assert "  acc_wk            0.08       0.06    25.00  [m/s^2]" in lines
    assert "  vdv                0.4        0.3    25.00  [m/s^1.75]" in lines
    assert "  mtvv               0.2        0.1    50.00  [m/s^2]" in lines
    assert "  tyre_load            2          1    50.00  [%]" in lines
    assert comparison_result is not None and scn.road.type == "bump"
