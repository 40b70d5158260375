"""Sweeps of weights, bandwidth and geometry (savgs_rig.studies.sweep).

Every sweep value is checked against a computation by another route: the
synthesis module's own designs, the loops of linear_model and their exact
statistics (Bartels-Stewart rather than the sweep's batched Kronecker solve),
carpet.bump_grid's simulation, the ideal loop as f_c -> inf, and the kinematics
functions and SPEC section 2 values for the geometry.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from savgs_rig.control import synthesis as S
from savgs_rig.control import weight_grids as carpet
from savgs_rig.hardware.actuators import ServoMG996R
from savgs_rig.model import linear_model as L
from savgs_rig.scenario import validate_scenario
from savgs_rig.studies import sweep
from savgs_rig.studies.sweep import outputs as sweep_outputs
from savgs_rig.vehicle import kinematics as km
from savgs_rig.vehicle.configuration import C1

HIGHWAY = {"type": "highway", "eps_f_m": 4.9e-6, "speed_m_s": 25.0}
V_HIGHWAY = 2 * math.pi * 4.9e-6 * 25.0  # eq. 3.66


def scenario(road=None, ctype="lqr", weights=(1.0, 1e3, 1e4), cutoff=2.5, **extra):
    road = road or HIGHWAY
    data = {"name": "t", "configuration": "C1", "duration_s": 8.0 if road["type"] == "bump"
            else 6.0, "timestep_s": 1e-3, "road": road,
            "controller": {"type": ctype, "weights": dict(zip(("r1", "r2", "r3"), weights,
                                                              strict=True)),
                           "cutoff_hz": cutoff, "actuator": "ideal", **extra}}
    return validate_scenario(data, "test")


def point(res, **w):
    """The sweep point with these weights."""
    for p in res["points"]:
        if all(p[k] == pytest.approx(v, rel=1e-12) for k, v in w.items()):
            return p
    raise KeyError(w)


def test_weight_carpet_equals_direct_design():
    # Each carpet point against design_lqr + augmented_loop + exact_rms built one at
    # a time: 1e-9 relative (both solve the same equations; they differ by rounding,
    # ~1e-12 here). Stability, PC (eq. 3.67), the link drift and the MG996R mark too.
    scn = scenario()
    r2v, r3v = [1e-2, 1e3, 1e8], [1.0, 1e4, 1e10]
    res = sweep.sweep_weights(scn, x_values=r2v, y_values=r3v)
    assert res["grid"]["fixed"] == "r1" and res["grid"]["fixed_value"] == 1.0  # SPEC 7
    lm = L.build_linear_model(C1)
    pas = L.normalised_rms(L.passive_loop(lm))
    vmax = ServoMG996R().limits.max_speed
    assert res["limits"]["max_link_speed_rad_per_s"] == vmax
    n_stable = 0
    for r2, r3 in itertools.product(r2v, r3v):
        p = point(res, r2=r2, r3=r3)
        loop = L.augmented_loop(lm, S.design_lqr(lm, (1.0, r2, r3)).K, 2.5)
        assert p["stable"] == L.is_stable(loop)
        if not p["stable"]:
            assert p["nrms_body_acc"] is None
            continue
        n_stable += 1
        ex = L.normalised_rms(loop)
        for k in ("body_acc", "strut_defl", "tyre_defl", "control_u", "link_speed"):
            assert p[f"nrms_{k}"] == pytest.approx(ex[k], rel=1e-9), (r2, r3, k)
            assert p[f"rms_{k}"] == pytest.approx(ex[k] * math.sqrt(V_HIGHWAY), rel=1e-9)
        assert p["nrms_susp_defl"] is None  # the plant LQR's link random-walks
        assert p["link_drift_rad_per_m"] == pytest.approx(L.link_drift_gain(loop), rel=1e-9)
        assert p["pc_body_acc"] == pytest.approx(
            (1 - ex["body_acc"] / pas["body_acc"]) * 100, rel=1e-9, abs=1e-9)
        peak = 3 * ex["link_speed"] * math.sqrt(V_HIGHWAY)
        assert p["over_speed"] == (peak > vmax)
        assert p["slowest_pole"] == pytest.approx(float(np.max(L.loop_poles(loop).real)),
                                                  rel=1e-6)
    assert n_stable >= 4


def test_filter_aware_carpet_equals_direct_design_and_link_load():
    # The batched filter-aware solver against filter_aware_lqr + filter_aware_loop:
    # 1e-8 relative (the gains agree to ~1e-10 at these weights). The link torque
    # T = m_s g Gamma + t (link_load, eq. 3.3) and power from the loop's own
    # stationary covariance: rms^2 = T0^2 + var t; E[P] = cov(t, w),
    # E[P^2] = (T0^2 + var t) var w + 2 cov(t, w)^2 (Gaussian, Isserlis).
    scn = scenario(ctype="lqr_filter_aware")
    res = sweep.sweep_weights(scn, x_values=[1e3, 1e9], y_values=[1e4, 1e10])
    assert res["design"] == "lqr_filter_aware"
    lm = L.build_linear_model(C1)
    for r2, r3 in itertools.product([1e3, 1e9], [1e4, 1e10]):
        p = point(res, r2=r2, r3=r3)
        loop = L.filter_aware_loop(lm, S.filter_aware_lqr(lm, (1.0, r2, r3), 2.5).K, 2.5)
        assert p["stable"] and L.is_stable(loop)
        ex = L.exact_rms(loop, V_HIGHWAY)
        for k in ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "link_speed"):
            assert p[f"rms_{k}"] == pytest.approx(ex[k], rel=1e-8), (r2, r3, k)
        Sz = L.stationary_covariance(loop, V_HIGHWAY)
        e = np.eye(7)
        t = -lm.gamma * (lm.k_eq * e[0] + lm.c_eq * (e[2] - e[3] - lm.gamma * e[6]))
        w = e[6]
        T0 = C1.m_s * 9.81 * lm.gamma
        var_t, var_w, c_tw = t @ Sz @ t, w @ Sz @ w, t @ Sz @ w
        assert p["link_torque_rms"] == pytest.approx(math.sqrt(T0**2 + var_t), rel=1e-8)
        assert p["link_power_mean"] == pytest.approx(c_tw, rel=1e-7)
        assert p["link_power_rms"] == pytest.approx(
            math.sqrt((T0**2 + var_t) * var_w + 2 * c_tw**2), rel=1e-8)


def test_bump_carpet_equals_bump_grid():
    # The sweep's own batched FOH simulation against carpet.bump_grid (itself tested
    # against simulate_lti): 1e-9 relative on rms, link speed peak and link angles.
    scn = scenario(road={"type": "bump"}, weights=(1e-4, 1.0, 100.0), cutoff=0.7)
    r1v, r3v = [1e-8, 1e-5], [1e2, 1e5]
    res = sweep.sweep_weights(scn, x_values=r1v, y_values=r3v)
    assert (res["grid"]["x_axis"], res["grid"]["y_axis"], res["grid"]["fixed"]) == \
        ("r1", "r3", "r2")  # SPEC section 7's multibody carpet
    g = carpet.bump_grid(L.build_linear_model(C1), r1v, r3v, r2=1.0, cutoff_hz=0.7)
    # Passive: the filtered loop with no command (link locked) against simulate_lti
    # of passive_loop inside bump_grid.
    for k in ("body_acc", "susp_defl", "tyre_defl"):
        assert res["passive"][f"rms_{k}"] == pytest.approx(g.passive[k], rel=1e-9), k
    for (i, r1), (j, r3) in itertools.product(enumerate(r1v), enumerate(r3v)):
        p = point(res, r1=r1, r3=r3)
        assert p["stable"] == bool(g.stable[i, j])
        if not p["stable"]:
            continue
        for k in ("body_acc", "susp_defl", "strut_defl", "tyre_defl", "link_speed"):
            assert p[f"rms_{k}"] == pytest.approx(g.rms[k][i, j], rel=1e-9), k
        assert p["link_speed_peak"] == pytest.approx(g.peak_link_speed[i, j], rel=1e-9)
        assert p["link_cmd_max"] == pytest.approx(g.link_cmd_max[i, j], rel=1e-9)
        assert p["pc_body_acc"] == pytest.approx(g.improvement_pct("body_acc")[i, j],
                                                 rel=1e-9)


def test_bandwidth_sweep_approaches_the_ideal_loop():
    # f_c -> inf removes the filter: the augmented loop tends to ideal_loop (u = u*).
    # The filter's lag is ~2 zeta/omega_c, so the error falls like 1/f_c: within 1 %
    # at 5 kHz, and the control's error shrinks by more than 3x from 1 to 5 kHz
    # (first order: 5x).
    w = (1e-4, 1.0, 100.0)
    scn = scenario(weights=w)
    res = sweep.sweep_bandwidth(scn, cutoffs_hz=[2.5, 1000.0, 5000.0])
    lm = L.build_linear_model(C1)
    ideal = L.normalised_rms(L.ideal_loop(lm, S.design_lqr(lm, w).K))
    # (the sweep's gain comes from the batched solver: equal to rounding, 1e-9)
    assert res["ideal"]["nrms_body_acc"] == pytest.approx(ideal["body_acc"], rel=1e-9)
    p = {q["cutoff_hz"]: q for q in res["points"]}
    for k in ("body_acc", "strut_defl", "tyre_defl", "control_u"):
        assert p[5000.0][f"nrms_{k}"] == pytest.approx(ideal[k], rel=0.01), k
    err = {f: abs(p[f]["nrms_control_u"] / ideal["control_u"] - 1) for f in (1000.0, 5000.0)}
    assert err[1000.0] > 3 * err[5000.0]
    # Poles are the loop's (structural neutral mode left out), sorted by real part.
    loop = L.augmented_loop(lm, S.design_lqr(lm, w).K, 2.5)
    poles = np.array([complex(*z) for z in p[2.5]["poles"]])
    assert np.allclose(np.sort_complex(poles), np.sort_complex(L.loop_poles(loop)), rtol=1e-9)
    assert p[2.5]["stable"] == L.is_stable(loop)


def test_bandwidth_needs_an_active_design():
    with pytest.raises(sweep.SweepError, match="controller.type"):
        sweep.sweep_bandwidth(scenario(ctype="passive"))


def test_geometry_sweep_at_the_table_value_reproduces_kinematics():
    # At the table's own l_SL the sweep's numbers are the kinematics module's, exactly,
    # and SPEC section 2's (Gamma 6.926 mm/rad, |R| 0.7195, k_eq 405.3, c_eq 21.88 N s/m,
    # drawn at the thesis's "static" arm angle: at the equilibrium angle used here they
    # move by under 0.05 %, SPEC's own bound); the passive statistics are
    # normalised_rms's.
    scn = scenario(ctype="lqr_filter_aware", weights=(1e-4, 1e7, 1e8))
    res = sweep.sweep_geometry(scn, "l_sl", [C1.l_sl, 6e-3], carpet_points=3)
    p = res["points"][0]
    a, d = C1.alpha_la_eq, C1.nominal_link
    assert p["gamma"] == km.gamma(C1, a, d)
    assert p["installation_ratio"] == km.installation_ratio(C1, a, d)
    assert p["k_eq"] == km.k_eq_simple(C1, a, d)
    assert p["k_eq_full"] == km.k_eq_full(C1, a, d)
    assert p["c_eq"] == km.c_eq(C1, a, d)
    assert p["strut_free_length"] == km.strut_free_length(C1)
    assert p["gamma"] * 1e3 == pytest.approx(6.926, rel=5e-4)
    assert abs(p["installation_ratio"]) == pytest.approx(0.7195, rel=5e-4)
    assert p["k_eq"] == pytest.approx(405.3, rel=5e-4)
    assert p["c_eq"] == pytest.approx(21.88, rel=5e-4)
    pas = L.normalised_rms(L.passive_loop(L.build_linear_model(C1)))
    assert p["passive_nrms_tyre_defl"] == pas["tyre_defl"]
    # The scenario's design at the table value is the weights sweep's scenario design.
    ws = sweep.sweep_weights(scn, x_values=[1.0], y_values=[1.0])
    assert p["pc_body_acc"] == pytest.approx(ws["scenario_design"]["pc_body_acc"], rel=1e-12)
    # A longer link has a larger Gamma (F moves l_SL per radian).
    assert res["points"][1]["gamma"] > p["gamma"]


def test_geometry_that_cannot_close_is_flagged():
    # BC = 50 mm < AC - AB (about 96 - 32 mm): the wishbone loop cannot close (eq. 3.22).
    scn = scenario()
    res = sweep.sweep_geometry(scn, "bc", [0.05, C1.bc], carpet_points=0)
    bad, good = res["points"]
    assert bad["closes"] is False and "cannot close" in bad["error"]
    assert "gamma" not in bad
    assert good["closes"] and good["error"] is None and good["gamma"] > 0
    assert res["counts"] == {"points": 2, "closes": 1, "errors": 1}


@pytest.mark.parametrize("call, match", [
    (lambda s: sweep.sweep_weights(s, x_values=[1.0, -1.0]), "x_values: values must be > 0"),
    (lambda s: sweep.sweep_weights(s, y_values="1:10"), "y_values: expected 'lo:hi:n"),
    (lambda s: sweep.sweep_weights(s, x_values="0:10:5"), "x_values: a log range needs"),
    (lambda s: sweep.sweep_weights(s, x_values="1:10:0"), "x_values: need n >= 1"),
    (lambda s: sweep.sweep_weights(s, x_values="1,a"), "x_values: expected comma"),
    (lambda s: sweep.sweep_weights(s, x_values=[]), "x_values: expected a non-empty"),
    (lambda s: sweep.sweep_weights(s, x_values=[math.nan]), "x_values: values must be finite"),
    (lambda s: sweep.sweep_weights(s, x_values="1:10:500"), "x_values: at most 200"),
    (lambda s: sweep.sweep_weights(s, x_axis="r4"), "x_axis: unknown weight 'r4'"),
    (lambda s: sweep.sweep_weights(s, x_axis="r3", y_axis="r3"), "y_axis: must differ"),
    (lambda s: sweep.sweep_weights(s, fixed_value=-1.0), "fixed_value"),
    (lambda s: sweep.sweep_weights(s, design="pid"), "design: unknown value 'pid'"),
    (lambda s: sweep.sweep_bandwidth(s, cutoffs_hz=[0.0, 1.0]), "cutoffs_hz: values must be"),
    (lambda s: sweep.sweep_geometry(s, "k_sus", [1.0]), "field: unknown geometry field"),
    (lambda s: sweep.sweep_geometry(s, "l_sl", [0.0]), "values: values must be > 0"),
    (lambda s: sweep.sweep_geometry(s, "l_sl", [5e-3], carpet_points=-1), "carpet_points"),
    (lambda s: sweep.run_sweep("mesh", s), "kind: unknown sweep 'mesh'"),
    (lambda s: sweep.run_sweep("weights", s, field="l_sl"), "field: not an option"),
    (lambda s: sweep.run_sweep("geometry", s), "field: required"),
])
def test_bad_arguments_raise_one_line_errors(call, match):
    with pytest.raises(sweep.SweepError, match=match) as info:
        call(scenario())
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def test_sine_road_is_refused():
    scn = scenario(road={"type": "sine"})
    with pytest.raises(sweep.SweepError, match="road.type"):
        sweep.sweep_weights(scn)


def test_outputs_written_whole_or_not_at_all(tmp_path, monkeypatch):
    scn = scenario()
    out = tmp_path / "carpet"
    res = sweep.sweep_weights(scn, x_values=[1e3, 1e6], y_values=[1e4, 1e8], out_dir=out)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["sweep.json", "sweep.csv", "carpet.png", "tradeoff.png"])
    assert res["files"] == ["sweep.json", "sweep.csv", "carpet.png", "tradeoff.png"]
    data = json.loads((out / "sweep.json").read_text())  # strict JSON: no NaN
    assert data["schema"] == sweep.SCHEMA and len(data["points"]) == 4
    rows = (out / "sweep.csv").read_text().splitlines()
    assert rows[0].split(",") == data["columns"] and len(rows) == 5
    assert list(tmp_path.iterdir()) == [out]  # no temporary directory left behind

    # A failure while writing (here: plotting) leaves the directory as it was.
    def boom(result, where):
        (where / "carpet.png").write_bytes(b"half")
        raise RuntimeError("plot failed")

    monkeypatch.setattr(sweep_outputs, "write_plots", boom)
    out2 = tmp_path / "second"
    with pytest.raises(RuntimeError, match="plot failed"):
        sweep.sweep_weights(scn, x_values=[1e3], y_values=[1e4], out_dir=out2)
    assert not out2.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["carpet"]


def test_command_line_helpers(tmp_path, capsys):
    # add_arguments/command as `savgs-rig sweep` will call them: files written, a
    # table printed, misuse turned into the CLI's UsageError (exit status 2).
    import argparse

    from savgs_rig.errors import UsageError

    scn_file = tmp_path / "bump.yaml"
    scn_file.write_text("name: b\nconfiguration: C1\nduration_s: 8.0\ntimestep_s: 0.001\n"
                        "road: {type: bump}\ncontroller: {type: lqr, weights: {r1: 1.0e-4, "
                        "r2: 1.0, r3: 100.0}, cutoff_hz: 0.7}\n")
    ap = argparse.ArgumentParser()
    sweep.add_arguments(ap)
    out = tmp_path / "bw"
    args = ap.parse_args([str(scn_file), "bandwidth", "--cutoffs", "0.5,0.7", "--out",
                          str(out), "--no-plots"])
    assert sweep.command(args) == 0
    text = capsys.readouterr().out
    assert "bandwidth sweep of b (C1)" in text and "0.7" in text
    data = json.loads((out / "sweep.json").read_text())
    assert data["cutoffs_hz"] == [0.5, 0.7] and sorted(data["files"]) == ["sweep.csv",
                                                                           "sweep.json"]
    for argv, match in (([str(scn_file), "bandwidth", "--field", "l_sl"], "--field"),
                        ([str(scn_file), "geometry", "--field", "l_sl"], "--values"),
                        ([str(scn_file), "weights", "--x-values", "1:2"], "x_values")):
        with pytest.raises(UsageError, match=match):
            sweep.command(ap.parse_args([*argv, "--out", str(tmp_path / "x")]))
    assert not (tmp_path / "x").exists()


def test_format_result_mentions_the_limits():
    scn = scenario(ctype="lqr_filter_aware", weights=(1e-4, 1e7, 1e8))
    res = sweep.sweep_geometry(scn, "l_sl", [0.05, C1.l_sl], carpet_points=0)
    text = sweep.format_result(res)
    assert "6.16 rad/s (MG996R)" in text and "cannot close" not in text  # l_sl always closes
    res = sweep.sweep_geometry(scn, "bc", [0.05, C1.bc], carpet_points=0)
    assert "cannot close" in sweep.format_result(res)


def test_geometry_columns_do_not_depend_on_string_hashing():
    # The columns were once a set's order (PYTHONHASHSEED decided the CSV's layout).
    # Now: value, closes, error, the kinematics in a fixed order, then every other key
    # as it first appears in the points.
    scn = scenario(ctype="lqr_filter_aware", weights=(1e-4, 1e7, 1e8))
    res = sweep.sweep_geometry(scn, "l_sl", [4e-3, 6e-3], carpet_points=2)
    kinematic = ["gamma", "installation_ratio", "k_eq", "k_eq_full", "c_eq", "strut_length",
                 "strut_free_length", "static_link_torque"]
    rest = [k for k in res["points"][0] if k not in ("value", "closes", "error", *kinematic)]
    assert len(rest) > 20
    assert res["columns"] == ["value", "closes", "error", *kinematic, *rest]


def test_sweep_judges_the_scenarios_actuator_and_has_no_other_configuration_for_a_file(
        tmp_path):
    # The link limits the sweep marks come from the scenario's actuator, as a run's
    # verdict takes them (the ideal actuator is checked against the MG996R's; the
    # thesis's DC motor has its own 90 rad/s), and a vehicle file has no "other
    # configuration" to compare with.
    import shutil

    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies.sweep.settings import sweep_context

    scn = load_scenario("scenarios/thesis-bump-c1.yaml", ["model=linear"])[0]
    ctx = sweep_context(scn, None)
    assert (ctx.max_speed, ctx.other_config) == (pytest.approx(6.16, abs=0.01), "C2")
    dc = load_scenario("scenarios/thesis-bump-c1.yaml",
                       ["model=linear", "controller.actuator=dc_thesis"])[0]
    assert sweep_context(dc, None).max_speed == pytest.approx(90.05, abs=0.01)
    shutil.copy("savgs_rig/vehicle/data/c1.yaml", tmp_path / "corner.yaml")
    mine = load_scenario("scenarios/thesis-bump-c1.yaml",
                         ["model=linear", f"configuration={tmp_path / 'corner.yaml'}"])[0]
    assert sweep_context(mine, None).other_config is None


def test_sweep_kinds_record_the_vehicle_overrides_they_applied(tmp_path):
    # `sweep SCENARIO KIND` honours vehicle.* (runner.configuration_for): sweep.json
    # says which, as a run's summary does.
    import json

    from savgs_rig.cli import main

    out = tmp_path / "s"
    assert main(["sweep", "scenarios/highway-c1.yaml", "bandwidth", "--cutoffs", "0.5,0.7",
                 "--set", "vehicle.geometry.l_sl_mm=6.0", "--no-plots",
                 "--out", str(out)]) == 0
    r = json.loads((out / "sweep.json").read_text())
    assert r["scenario"]["vehicle_overrides"] == {"geometry": {"l_sl_mm": 6.0}}


def test_geometry_kind_refuses_an_override_of_the_swept_field(tmp_path, capsys):
    # The kind replaces the swept field at every value: the scenario's override of it
    # would be recorded (sweep.json's vehicle_overrides) but not applied.
    from savgs_rig.cli import main

    out = tmp_path / "s"
    assert main(["sweep", "scenarios/highway-c1.yaml", "geometry", "--field", "l_sl",
                 "--values", "0.004,0.006", "--set", "vehicle.geometry.l_sl_mm=6.0",
                 "--no-plots", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "vehicle.geometry.l_sl_mm" in err, err
    assert not out.exists()
    # another field's override is applied and recorded
    assert main(["sweep", "scenarios/highway-c1.yaml", "geometry", "--field", "l_sl",
                 "--values", "0.004,0.006", "--set", "vehicle.geometry.dj_mm=74.0",
                 "--carpet-points", "0", "--no-plots", "--out", str(out)]) == 0


def test_weight_carpet_cells_are_centred_on_their_weights_in_log_space(tmp_path):
    # The weights kind's carpet.png (log axes, Figs. 4.3-4.4): each weight's cell spans
    # the geometric means with its neighbours (edges in log10 at the midpoints), so
    # every row and column is on the plot. With pcolormesh's shading="nearest" (edges
    # at arithmetic midpoints) the first edge of weights 100x apart was negative and
    # the first row and column fell off the log axes (review3 finding).
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from savgs_rig.studies.sweep import plots as sweep_plots

    scn = scenario(ctype="lqr_filter_aware")
    res = sweep.sweep_weights(scn, x_values=[1e3, 1e5, 1e7], y_values=[1e4, 1e6, 1e8],
                              plots=False)
    try:
        sweep_plots._plot_carpet(res, tmp_path, plt)
        fig = plt.gcf()
        meshes = [c for ax in fig.axes if ax.get_label() != "<colorbar>"
                  for c in ax.collections if hasattr(c, "get_coordinates")]
        assert len(meshes) == 4          # PC body acc, PC tyre, link speed, feasibility
        for mesh in meshes:
            xy = mesh.get_coordinates()
            np.testing.assert_allclose(np.log10(xy[0, :, 0]), [2, 4, 6, 8], atol=1e-12)
            np.testing.assert_allclose(np.log10(xy[:, 0, 1]), [3, 5, 7, 9], atol=1e-12)
        for ax in fig.axes[:1]:
            np.testing.assert_allclose(np.log10(ax.get_xlim()), [2, 8], atol=1e-9)
    finally:
        plt.close("all")
