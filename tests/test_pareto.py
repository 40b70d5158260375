"""``savgs-rig pareto``: comfort against the link's speed limit (issue 10, item 6)."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.errors import ScenarioError
from savgs_rig.scenario import load_scenario, with_overrides
from savgs_rig.studies import pareto
from savgs_rig.studies.bound import BoundProblem, actuator_for

HIGHWAY = "scenarios/highway-c1.yaml"


@pytest.fixture(scope="module")
def scn():
    return load_scenario(HIGHWAY)[0]


@pytest.fixture(scope="module")
def fa(scn):
    return pareto.exact_designs(scn, "lqr_filter_aware")


def test_small_call_writes_the_table_the_figure_and_the_manifest(tmp_path):
    out = tmp_path / "p"
    rc = main(["pareto", HIGHWAY, "--out", str(out), "--sim-limits", "90", "--seeds", "2",
               "--duration-s", "0.2", "--exact-limits", "3"])
    assert rc == 0
    with open(out / "pareto.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for col in ("design", "speed_limit_rad_s", "body_acc_pct", "tyre_defl_pct", "feasible"):
        assert col in rows[0]
    designs = {r["design"] for r in rows}
    assert designs == {"lqr", "lqr_filter_aware", "mpc", "mpc_preview_0.1s",
                       "mpc_preview_0.25s", "mpc_preview_0.5s", "bound",
                       "bound_feasible_plan"}
    # 3 log-spaced exact limits plus the three actuators' limits, per LQR design
    assert sum(r["design"] == "lqr" for r in rows) == 6
    sim = [r for r in rows if r["method"] != "exact"]
    assert {float(r["speed_limit_rad_s"]) for r in sim} == {90.0}
    assert all(r["seeds"] == "2" for r in sim if r["feasible"] == "true")
    assert (out / "pareto.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import json

    manifest = json.loads((out / "pareto.json").read_text())
    assert manifest["schema"] == pareto.SCHEMA
    assert manifest["thesis_claim_body_acc_pct"] == 45.57
    assert set(manifest["best_within"]) == {"mg996r", "dc_thesis", "dc_datasheet"}
    assert not list(out.glob("*.part"))


@pytest.mark.parametrize("args, text", [
    (["scenarios/bump-c1.yaml"], "road.type: pareto needs 'highway'"),
    (["scenarios/highway-post-c1.yaml"], "model: pareto runs the linear model only"),
    ([HIGHWAY, "--seeds", "0"], "--seeds: must be 1..10"),
    ([HIGHWAY, "--sim-limits", "0.5"], "--sim-limits: values must be within 1..1000"),
    ([HIGHWAY, "--sim-limits", "fast"], "--sim-limits: expected comma-separated numbers"),
    ([HIGHWAY, "--duration-s", "0.0041"], "--duration-s: must be a whole number"),
    ([HIGHWAY, "--exact-limits", "1"], "--exact-limits: must be 2..200"),
    ([HIGHWAY, "--set", "controller.ideal_speed_limit_rad_s=-1"],
     "controller.ideal_speed_limit_rad_s"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, args, text):
    out = tmp_path / "p"
    rc = main(["pareto", *args, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert text in err and err.count("\n") == 1
    assert not out.exists()


def test_more_speed_never_lowers_the_best_feasible_lqr_gain(fa):
    limits = np.logspace(0, 3, 40)
    best = [pareto.best_exact(fa, v, "lqr_filter_aware") for v in limits]
    gains = [b["body_acc_pct"] if b["feasible"] else -math.inf for b in best]
    assert all(b >= a for a, b in zip(gains, gains[1:], strict=False))
    assert best[-1]["feasible"] and gains[-1] > gains[0]
    for b in best:
        if b["feasible"]:   # the chosen design meets every rule at its limit
            assert b["link_speed_rad_s"] <= b["speed_limit_rad_s"]
            assert b["tyre_defl_pct"] >= 0.0


def test_the_issue_plant_lqr_point_and_why_it_is_infeasible(scn):
    # Issue 10, item 6, measured on main with `savgs-rig sweep scenarios/highway-c1.yaml
    # weights --design lqr --set controller.cutoff_hz=50`: r = (0.0316, 1, 1e6) gives
    # +45.5 % with the tyre 1.7 % worse and a 3-sigma link speed of 112 rad/s.
    d = pareto.exact_designs(scn, "lqr")
    sel = np.flatnonzero(np.all(np.isclose(d["W"], (10 ** -1.5, 1.0, 1e6)), axis=1)
                         & (d["cutoff_hz"] == 50.0))
    assert sel.size == 1
    g = sel[0]
    assert d["body_acc_pct"][g] == pytest.approx(45.5, abs=0.05)
    assert d["tyre_defl_pct"][g] == pytest.approx(-1.7, abs=0.05)
    assert d["link_speed_3sigma"][g] == pytest.approx(112.0, abs=0.5)
    # and the plant LQR's link follows the road height (a random walk): out of range
    assert not d["tyre_ok"][g] and not d["in_range"][g]
    assert math.degrees(d["link_angle_3sigma"][g]) > 70.0


def test_exact_link_speed_matches_a_simulated_realisation(scn, fa):
    # The exact 3-sigma speed is 3 x the stationary rms of the continuous loop; a 10 s
    # run of the same design on the linear model (1 ms steps, the SAVGS block,
    # Gamma(alpha)) at two seeds must give that rms within 5 % (sampling error of a
    # 10 s rms of this 50 Hz loop: about 1 %; measured 14.10 and 14.02 rad/s
    # against 14.06).
    W, fc = (1e-5, 100.0, 1000.0), 50.0
    g = np.flatnonzero(np.all(np.isclose(fa["W"], W), axis=1) & (fa["cutoff_hz"] == fc)
                       & np.all(np.isnan(fa["fa_weights"]), axis=1))[0]  # default weights
    exact_rms = fa["link_speed_3sigma"][g] / 3.0
    sims = []
    for seed in (1, 2):
        s = with_overrides(scn, {"duration_s": 10.0, "seed": seed,
                                 "controller.weights": dict(zip(("r1", "r2", "r3"), W,
                                                                strict=True)),
                                 "controller.cutoff_hz": fc,
                                 "controller.link_stroke_weight": None,
                                 "controller.command_weight": None})
        _, tr, _ = runner.execute(s)
        sims.append(float(np.sqrt(np.mean(tr.link_speed ** 2))))
    assert np.mean(sims) == pytest.approx(exact_rms, rel=0.05)


def test_the_bound_is_at_least_every_causal_design_on_the_same_road(scn):
    real = pareto.Realisations(scn, 2, 0.4)
    limit = 6.16
    bound, feasible = pareto.bound_rows(real, limit)
    causal = [pareto.mpc_row(real, limit, p)[0] for p in (None, 0.25)]
    # the bound's passive is the MPC's passive: the same realisation, the same 4 ms
    # discretisation (runner's linear model against sim.linear.simulate_input)
    s0 = real.scenario(real.seeds[0], {"controller.type": "passive"})
    prob = BoundProblem(runner.configuration_for(s0), runner.road_for(s0), duration=0.4,
                        step=pareto.SIM_STEP_S, k_eq_form=s0.k_eq_form,
                        actuator=actuator_for("ideal", limit),
                        link_range=tuple(math.radians(v) for v in
                                         s0.controller.link_range_deg))
    assert prob.passive_rms.body_acc == pytest.approx(real.passive[real.seeds[0]].body_acc,
                                                      rel=1e-9)
    assert any(c["feasible"] for c in causal)   # not vacuous
    # seed by seed (the same road; the bound is computed per seed); 0.05 points: OSQP's
    # tolerance on the bound's QP. The upper bound is at least every causal design and
    # the feasible plan; here the speed limit binds and the upper bound's plan (speed
    # relaxed to 6.16 max Gamma/Gamma0) runs the link at 6.69 rad/s 18.8 deg from
    # nominal (measured): not certified, not marked feasible; the feasible plan keeps the
    # limit (within 0.3 points of it, measured).
    for c in causal:
        if c["feasible"]:
            for b, a in zip(bound["body_acc_pct_seeds"], c["body_acc_pct_seeds"],
                            strict=True):
                assert b >= a - 0.05
    for b, a in zip(bound["body_acc_pct_seeds"], feasible["body_acc_pct_seeds"],
                    strict=True):
        assert b >= a - 0.05
    assert not bound["certified"] and not bound["feasible"]
    assert feasible["feasible"]
    assert feasible["link_speed_rad_s"] <= limit * (1 + pareto.BOUND_SPEED_TOL)


def test_ideal_speed_limit_is_refused_off_the_ideal_link_and_honoured_on_it(scn):
    with pytest.raises(ScenarioError, match="ideal_speed_limit_rad_s: not used by actuator"):
        with_overrides(scn, {"controller.actuator": "servo_ideal",
                             "controller.ideal_speed_limit_rad_s": 20.0})
    assert actuator_for("ideal", 20.0).max_speed == 20.0
    assert actuator_for("ideal").max_speed == pytest.approx(6.16, abs=0.01)
    s = pareto._sim_scenario(scn, 1, 0.3, pareto.mpc_overrides(2.0, 0.0, None))
    setup, tr, _ = runner.execute(s)
    assert np.max(np.abs(tr.link_speed)) <= 2.0 * (1 + 1e-9)
    summ = runner.summarise(setup, tr, scenario_path=HIGHWAY, total_wall_s=0.0)
    assert summ["controller_settings"]["ideal_speed_limit_rad_s"] == 2.0
    assert summ["link"]["limits"]["max_speed_rad_per_s"] == 2.0


def test_simulated_link_excursion_is_from_the_overridden_nominal():
    # vehicle.geometry.nominal_link_deg moves the link's nominal: the simulated rows'
    # link_angle_dev_deg is the excursion from the run's own nominal (runner's
    # configuration), not the shipped corner's 90 deg (it read base_configuration).
    scn = load_scenario(HIGHWAY, ["vehicle.geometry.nominal_link_deg=100"])[0]
    real = pareto.Realisations(scn, 1, 0.04)
    ov = pareto.mpc_overrides(90.0, 1.0, None)
    got = pareto._mpc_seed(real, real.seeds[0], ov, 90.0)["angle_dev"]
    _, trace = pareto._run(real.scenario(real.seeds[0], ov))
    nominal = runner.configuration_for(scn).nominal_link
    assert nominal == pytest.approx(np.radians(100.0), abs=1e-12)
    want = float(np.max(np.abs(np.asarray(trace.link_angle) - nominal)))
    assert got == pytest.approx(want, rel=1e-12)


def test_pareto_json_records_the_vehicle_overrides_it_applied(tmp_path):
    # pareto honours vehicle.* (the exact rows' and the simulations' configuration):
    # pareto.json says which, as a run's summary does.
    out = tmp_path / "p"
    assert main(["pareto", HIGHWAY, "--out", str(out), "--sim-limits", "none",
                 "--exact-limits", "2", "--set", "vehicle.m_s_kg=2.0",
                 "--set", "vehicle.geometry.l_sl_mm=6.0"]) == 0
    import json

    r = json.loads((out / "pareto.json").read_text())
    assert r["vehicle_overrides"] == {"m_s_kg": 2.0, "geometry": {"l_sl_mm": 6.0}}


def test_the_upper_bound_is_above_a_causal_design_where_it_is_not_certified(scn):
    # 1 s realisations at the thesis DC motor's 90.05 rad/s: the link reaches the end of
    # its range (70 deg from nominal, Gamma 0.31-0.39 of nominal), where the upper
    # bound's plan (speed relaxed to 90.05 max Gamma/Gamma0) turns it faster than it can
    # (118 rad/s measured): not certified, so the bound row is not marked feasible.
    # Seed by seed the upper bound is at least the feasible plan and the 0.25 s preview
    # MPC (the old fixed point was below the preview MPC here: issue 10, item 3); the
    # feasible plan keeps the limit (BOUND_SPEED_TOL). Tolerance 0.05 points (OSQP).
    real = pareto.Realisations(scn, 2, 1.0)
    limit = 90.05
    bound, feasible = pareto.bound_rows(real, limit)
    causal = pareto.mpc_row(real, limit, 0.25)[0]
    assert not bound["certified"] and not bound["feasible"]
    assert bound["link_speed_rad_s"] > 1.1 * limit
    assert feasible["feasible"]
    assert feasible["link_speed_rad_s"] <= limit * (1 + pareto.BOUND_SPEED_TOL)
    assert causal["feasible"]
    for b, f, c in zip(bound["body_acc_pct_seeds"], feasible["body_acc_pct_seeds"],
                       causal["body_acc_pct_seeds"], strict=True):
        assert b >= f - 0.05 and b >= c - 0.05
