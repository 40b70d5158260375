"""Active SAVGS on the MuJoCo rig (issue 4): the LQR state from the rig, Gamma, the
shipped weights' stability, controller faults, determinism, actuator variants."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.control.design import design_for
from savgs_rig.control.link_drive import ControllerFault, LinkDrive
from savgs_rig.model import linear_model as lmod
from savgs_rig.model.linear_model import build_linear_model
from savgs_rig.model.roads import CamBump, SineRoad
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig import loop as mbody
from savgs_rig.sim.rig.control import RigController
from savgs_rig.vehicle import kinematics as kin

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {"C1": ROOT / "scenarios" / "thesis-bump-c1.yaml",
           "C2": ROOT / "scenarios" / "thesis-bump-c2.yaml"}


def _setup(path, *overrides):
    scn, _, _ = load_scenario(path, list(overrides))
    return runner.Setup(scenario=scn, cfg=runner.configuration_for(scn), road=runner.road_for(scn))


def _controller(setup) -> RigController:
    # as runner._simulate_multibody builds it
    scn = setup.scenario
    return RigController(setup.cfg, setup.drive_spec, setup.design_spec,
                         control_dt=scn.control_dt, timestep=scn.timestep_s,
                         k_eq_form=scn.k_eq_form)


class _Probe:
    """Holds the link at nominal (the locked rig, test_multibody) and records x."""

    dt = 1e-3

    def __init__(self, rc: RigController):
        self.rc = rc
        self.x, self.meas = [], []

    def update(self, t, meas):
        self.x.append(self.rc.state(meas))
        self.meas.append(dict(meas))
        return self.rc.cfg.nominal_link


@pytest.fixture(scope="module")
def passive_probe():
    # 1 ms physics = the 1 ms sampling, so a sample's speed is its backward difference.
    setup = _setup(SHIPPED["C1"], "model=multibody", "road.exciter=post", "timestep_s=0.001",
                   "controller.control_dt_s=0.001")
    probe = _Probe(_controller(setup))
    tr = mbody.simulate_multibody(setup.cfg, CamBump(), duration=8.0,
                                  timestep=setup.scenario.timestep_s, exciter="post",
                                  controller=probe, record_poses=False)
    return setup, tr, np.array(probe.x), probe.meas


def test_state_estimate_is_the_linear_models_x_on_a_passive_run(passive_probe):
    setup, tr, x, meas = passive_probe
    cfg = setup.cfg
    z_s = np.array([m["z_s"] for m in meas])
    z_u = np.array([m["z_u"] for m in meas])
    z_r = np.array([m["z_r"] for m in meas])
    # Definitions (SPEC section 3): with the link at nominal z_a = z_s, so
    # x1 = z_s - z_u, x2 = z_u - z_r. The held link sits at nominal to ~1e-9 rad, so
    # the stroke int Gamma is below Gamma * 1e-9 rad ~ 1e-11 m.
    np.testing.assert_allclose(x[:, 0], z_s - z_u, atol=1e-10)
    np.testing.assert_allclose(x[:, 1], z_u - z_r, atol=1e-15)
    # x1 is the equivalent spring's deflection: the strut length change over the
    # installation ratio, (l - l_eq)/|R| (eq. 3.6, 3.24), to first order. Tolerance:
    # the second-order term |R'/R| x1^2 / 2 (R' = dR/dI_z from the kinematics) plus
    # the run's largest wishbone-loop residual (the soft loop closure lets the hard
    # points move by that much; 1.7 um at this 1 ms step, measured error 0.16 um).
    length = np.array([m["strut_length"] for m in meas])
    a = cfg.alpha_la_eq
    r = kin.installation_ratio(cfg, a, cfg.nominal_link)
    ha = 1e-4
    dz = kin.wheel_z(cfg, a + ha) - kin.wheel_z(cfg, a - ha)
    dr = (kin.installation_ratio(cfg, a + ha, cfg.nominal_link)
          - kin.installation_ratio(cfg, a - ha, cfg.nominal_link)) / dz
    l_eq = tr.series["strut_length"][0]
    x1_strut = (length - l_eq) / abs(r)
    tol = abs(dr / r) * np.max(x[:, 0] ** 2) / 2 + tr.rig_diagnostics.max_loop_residual_m
    assert np.max(np.abs(x[:, 0] - x1_strut)) <= tol
    assert np.ptp(x[:, 0]) > 100 * tol  # the check resolves the bump's travel
    # x3, x4 are the velocities of z_s and z_u. The rig integrates semi-implicitly,
    # q_k = q_{k-1} + h v_k, so the chassis slide's speed at a sample is its backward
    # difference exactly (rounding: 1e-12 m/s). The wheel centre is a point on the
    # arms: its backward difference differs from its velocity by the chord error
    # h |v|^2 / (2 AD) at most (the arm's rotation over one 1 ms step).
    dt = setup.scenario.timestep_s
    assert np.max(np.abs(x[1:, 2] - np.diff(z_s) / dt)) < 1e-12
    chord = dt * np.max(x[:, 3] ** 2) / (2 * cfg.ad)
    assert np.max(np.abs(x[1:, 3] - np.diff(z_u) / dt)) <= chord
    # The same x on the linear model (SPEC section 3, full k_eq, post road): the rig
    # matches it to 1 % in rms body acceleration and 3 % in the deflections
    # (test_multibody); each state's rms agrees to 3 %.
    lin = runner.execute(load_scenario(SHIPPED["C1"], ["controller.type=passive",
                                                      "k_eq_form=full", "model=linear"])[0])[1]
    for k, ref in enumerate((lin.strut_defl, lin.tyre_defl, lin.dz_s, lin.dz_u)):
        rms_rig, rms_lin = np.sqrt(np.mean(x[:, k] ** 2)), np.sqrt(np.mean(ref ** 2))
        assert rms_rig == pytest.approx(rms_lin, rel=0.03), k


def test_quasi_static_link_rotation_moves_body_by_gamma():
    # SPEC section 2: Gamma is the change of z_s - z_u per radian of link rotation
    # at constant strut force. A slow +0.1 rad turn on a flat road (3 s smoothstep,
    # quasi-static): the rig's z_s - z_u changes by the controller's stroke table
    # int Gamma to 1 % (the strut force is not held exactly: R changes with the link,
    # so F = m_s g/|R| changes); adding back the strut's own length change over R
    # (what holding the force would have removed) leaves 0.1 %.
    setup = _setup(SHIPPED["C1"], "model=multibody", "road.exciter=post")
    rc = _controller(setup)
    cfg = setup.cfg
    dd = 0.1

    class Ramp:
        dt = 1e-3

        def update(self, t, meas):
            s = min(max((t + self.dt - 0.5) / 3.0, 0.0), 1.0)
            return cfg.nominal_link + dd * s * s * (3 - 2 * s)

    tr = mbody.simulate_multibody(cfg, SineRoad(amplitude=0.0), duration=5.0,
                                  timestep=1e-3, exciter="post", controller=Ramp(),
                                  record_poses=False)
    end = float(tr.link_angle[-1])
    assert end == pytest.approx(cfg.nominal_link + dd, abs=1e-6)
    expected = rc.stroke(end)
    g = kin.gamma_table(cfg)
    assert expected == pytest.approx(float(np.trapezoid(
        g(np.linspace(cfg.nominal_link, end, 201)), dx=(end - cfg.nominal_link) / 200)),
        rel=1e-6)
    moved = float(tr.susp_defl[-1])
    assert moved == pytest.approx(expected, rel=0.01)
    length = tr.series["strut_length"]
    r_end = abs(kin.installation_ratio(cfg, cfg.alpha_la_eq, end))
    assert moved - (length[-1] - length[0]) / r_end == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_shipped_weights_give_a_stable_loop(name):
    # Issue 4: the shipped weights' loop through the SAVGS block is stable, the
    # augmented loop's poles (not only the LQR's), and the rig's closed loop over a
    # 30 s run: the link back at nominal, nothing left moving after the bump.
    setup = _setup(SHIPPED[name], "model=multibody", "duration_s=30")
    c = setup.scenario.controller
    lm = build_linear_model(setup.cfg, k_eq_form=setup.scenario.k_eq_form)
    design = design_for(setup.design_spec, lm)
    loop = (lmod.filter_aware_loop(lm, design.K, c.cutoff_hz) if design.kind == "filter_aware"
            else lmod.augmented_loop(lm, design.K, c.cutoff_hz))
    poles = lmod.loop_poles(loop, include_neutral=True)
    assert np.max(poles.real) < -0.1, poles  # no neutral mode, no drift
    _, tr, _ = runner.execute(setup.scenario)
    link = tr.diagnostics["link"]
    assert link["within_limits"], link["limits_broken"]
    assert abs(tr.link_angle[-1] - setup.cfg.nominal_link) < math.radians(0.1)
    late = tr.t >= 20.0
    bump = (tr.t >= 3.0) & (tr.t < 4.0)
    # The rig's own floor (passive, after the bump) is ~2e-4 m/s^2 of contact chatter.
    assert np.sqrt(np.mean(tr.body_acc[late] ** 2)) < 1e-2 * np.sqrt(np.mean(
        tr.body_acc[bump] ** 2))
    assert np.max(np.abs(tr.link_speed[late])) < 1e-3


def test_controller_nan_stops_the_run_with_a_clear_error(monkeypatch, tmp_path, capsys):
    # The controller's output is checked before it is applied: a NaN command ends
    # the run with the time in the message, and the CLI exits 1 without a summary.
    real = LinkDrive.command

    def bad(self, x):
        return math.nan if len(self._rows) >= 100 else real(self, x)

    monkeypatch.setattr(LinkDrive, "command", bad)
    pin = ["timestep_s=0.001", "controller.control_dt_s=0.001"]  # step 100 = 0.1 s
    scn, _, _ = load_scenario(SHIPPED["C1"], ["model=multibody", "duration_s=0.5", *pin])
    with pytest.raises(ControllerFault, match=r"u\* = nan at step 100 \(t = 0\.100000 s\)"):
        runner.execute(scn)
    out = tmp_path / "nan"
    assert main(["run", str(SHIPPED["C1"]), "--set", "model=multibody", "--set",
                 "duration_s=0.5", "--set", pin[0], "--set", pin[1], "--no-record",
                 "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "run failed" in err and "u* = nan" in err and "Traceback" not in err
    assert not (out / "summary.json").exists()


_WALL = ("wall", "_s_per", "realtime", "build_s", "compile_s", "statics_s", "equilibrium_s",
         "settle_s")


def _strip(d):
    """summary.json without wall-clock timings and paths."""
    if isinstance(d, dict):
        return {k: _strip(v) for k, v in d.items()
                if k != "path" and not any(w in k for w in _WALL)}
    if isinstance(d, list):
        return [_strip(v) for v in d]
    return d


def test_same_scenario_and_seed_give_identical_summaries(tmp_path):
    out = []
    for k in range(2):
        d = tmp_path / f"run{k}"
        assert main(["run", str(SHIPPED["C2"]), "--set", "model=multibody", "--no-record",
                     "--out", str(d)]) == 0
        out.append(json.loads((d / "summary.json").read_text()))
    assert _strip(out[0]) == _strip(out[1])


@pytest.fixture(scope="module")
def ideal_link_run():
    scn, _, _ = load_scenario(SHIPPED["C1"], ["model=multibody", "controller.actuator=ideal"])
    setup, tr, _ = runner.execute(scn)
    return runner.summarise(setup, tr, scenario_path="x", total_wall_s=0.0), tr


@pytest.mark.parametrize("actuator", ["dc_thesis", "dc_datasheet"])
def test_dc_motor_variants_drive_the_rig(actuator, ideal_link_run):
    # The DC motor with its speed loop (Table 3.2 set and the datasheet set) in place
    # of the servo: the run completes within the motor's limits and says which model
    # it used. Its speed loop (omega_n 2.8e4 rad/s) and position loop (100 rad/s) are
    # far faster than the 0.7 Hz block and its no-load speed (90 / 620 rad/s) never
    # limits the command here, so the comfort result is the ideal actuator's to
    # 1 point (the proportional speed loop droops under the 0.03 N m preload, leaving
    # the link ~0.5 deg off its command, which the LQR then corrects). With the exact
    # angle: the encoder's quantisation costs more (tests/test_dc_encoder.py).
    ideal, _ = ideal_link_run
    scn, _, _ = load_scenario(SHIPPED["C1"], ["model=multibody", f"controller.actuator={actuator}",
                                              "controller.dc_encoder_counts_per_rev=null"])
    setup, tr, _ = runner.execute(scn)
    s = runner.summarise(setup, tr, scenario_path="x", total_wall_s=0.0)
    link = s["link"]
    assert link["actuator"] == f"dc-motor-{actuator.removeprefix('dc_')}"
    assert link["within_limits"], link["limits_broken"]
    passive = runner.execute(load_scenario(SHIPPED["C1"], ["model=multibody",
                                                          "controller.type=passive"])[0])[1]
    p = np.sqrt(np.mean(passive.body_acc ** 2))
    assert abs(s["rms"]["body_acc"] - ideal["rms"]["body_acc"]) < 0.01 * p


def test_case_2_runs_cleanly_into_gammas_zeros_on_the_rig(monkeypatch):
    # Link case 2 (0-180 deg) through the block, the servo and the rig: a command
    # that drives the link into 180 deg, then into 0 deg (Gamma's zeros sit at
    # 1.26 and 181.26 deg, SPEC section 2) ends at the range's ends, finite, without
    # a MuJoCo warning or an opened loop, and the body-to-wheel travel there is the
    # stroke table's int Gamma to 5 % (Gamma is tabulated at the equilibrium arm
    # angle; over these 90 deg turns the arm moves ~4 deg and R by 2 %).
    def command(self, x):
        t = len(self._rows) * self.dt
        return 0.03 if t < 3.0 else (-0.03 if t < 8.0 else 0.0)

    monkeypatch.setattr(LinkDrive, "command", command)
    scn, _, _ = load_scenario(SHIPPED["C1"], ["model=multibody", "road.exciter=post",
                                             "controller.link_range_deg=[0,180]",
                                             "duration_s=10"])
    setup, tr, _ = runner.execute(scn)
    rc = _controller(setup)
    assert tr.link_angle[3000] == pytest.approx(math.pi, abs=1e-9)
    assert tr.link_angle[-1] == pytest.approx(0.0, abs=1e-9)
    assert np.min(tr.link_angle) >= 0.0 and np.max(tr.link_angle) <= math.pi
    dg = tr.rig_diagnostics
    assert all(v == 0 for v in dg.mujoco_warnings.values())
    assert dg.max_loop_residual_m < 1e-5 and tr.diagnostics["link"]["within_limits"]
    assert tr.susp_defl[3000] == pytest.approx(rc.stroke(math.pi), rel=0.05)
    assert tr.susp_defl[-1] == pytest.approx(rc.stroke(0.0), rel=0.05)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_shipped_bump_weights_meet_the_search_requirements(name):
    # The weights in bump-c1/c2.yaml are tune_bump's choice: on the linear model in
    # the time domain they pass the search's own requirements (travel y2 and tyre
    # deflection not worse than passive, link within limits, back at nominal, no limit
    # cycle) and give the >= 20 % comfort of issue 4's goal.
    from savgs_rig.studies import tuning

    scn, _, _ = load_scenario(SHIPPED[name])
    req = tuning.Requirements()
    m = tuning.run_metrics(scn, req.tail_s)
    ok, why, imp = tuning.judge(m, tuning.passive_reference(scn, req.tail_s), req)
    assert ok, why
    assert imp["body_acc"] >= 20.0


def test_search_grid_and_refinement():
    from savgs_rig.studies import tuning

    pts = tuning.grid_points({"a": (1.0, 2.0), "b": (3.0,)})
    assert pts == [{"a": 1.0, "b": 3.0}, {"a": 2.0, "b": 3.0}]
    ref = tuning.refine_points({"a": 1e-10, "b": 5.0}, axes=("a",))
    # +-0.5 decade in quarter decades, three significant digits, other axes fixed.
    assert [p["a"] for p in ref] == [3.16e-11, 5.62e-11, 1e-10, 1.78e-10, 3.16e-10]
    assert all(p["b"] == 5.0 for p in ref)
    with pytest.raises(tuning.TuningError):
        tuning.grid_points({"a": ()})


def test_control_rate_is_independent_of_the_physics_step():
    # 1 kHz control on a 0.5 ms physics step (the rig's default step): the controller
    # runs every second step and the comfort result stays within 1 point of the 1 ms
    # run (measured 0.55 points: the finer step resolves the cam contact better).
    res = {}
    for ts in ("0.001", "0.0005"):
        scn, _, _ = load_scenario(SHIPPED["C1"], ["model=multibody", f"timestep_s={ts}",
                                                 "controller.control_dt_s=0.001"])
        setup, tr, _ = runner.execute(scn)
        res[ts] = (tr, runner.summarise(setup, tr, scenario_path="x", total_wall_s=0.0))
    tr, s = res["0.0005"]
    assert s["diagnostics"]["control_dt_s"] == 1e-3 and s["diagnostics"]["timestep_s"] == 5e-4
    assert s["diagnostics"]["steps"] >= 16000
    passive = runner.execute(load_scenario(SHIPPED["C1"], ["model=multibody",
                                                          "controller.type=passive"])[0])[1]
    p = np.sqrt(np.mean(passive.body_acc ** 2))
    assert abs(s["rms"]["body_acc"] - res["0.001"][1]["rms"]["body_acc"]) < 0.01 * p
    # A control period that is not a whole number of steps is bad input, refused at
    # the scenario boundary for both models (exit 2 on the CLI).
    from savgs_rig.scenario import ScenarioError

    with pytest.raises(ScenarioError, match="whole multiple"):
        load_scenario(SHIPPED["C1"], ["model=multibody", "controller.control_dt_s=0.00125"])


def test_random_road_on_the_post_reports_lift_off():
    # highway-post-c1: the rig survives the thesis's road at the mini rig's speed and
    # its tyre lifts off (SPEC section 5: "check wheel lift-off (tyre force reaching
    # zero) in the multibody model"). The Trace's tyre_force is the contact's normal
    # force, exactly 0 off the road: measured 0.542 s of the 6 s below metrics' 1 mN
    # (the tyre spring's own force never reaches zero: it is the wrong signal).
    # Pinned loosely, 0.3-0.8 s: the count moves with the step and the seed's details.
    scn, _, _ = load_scenario(ROOT / "scenarios" / "highway-post-c1.yaml")
    setup, tr, _ = runner.execute(scn)
    dt = float(tr.t[1] - tr.t[0])
    off = float(np.sum(tr.tyre_force[:-1] <= 1e-3) * dt)
    assert 0.3 <= off <= 0.8, off
    assert np.all(tr.tyre_force >= 0.0)
    spring = tr.series["tyre_spring_force"]
    assert np.min(spring) > 0.0   # the difference the contact force makes
    s = runner.summarise(setup, tr, scenario_path="x", total_wall_s=0.0)
    assert s["diagnostics"]["max_loop_residual_m"] < 1e-5 and s["link"]["within_limits"]
