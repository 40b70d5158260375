"""``vehicle.geometry.<field>``: the corner's geometry as scenario fields (issue 11 item 1).

The overrides are the vehicle file's geometry fields in its units; a scenario with
them is judged as a vehicle file with those values would be (the schema's rules and
``files.geometry_problem``), the kinematics, the linear model and the rig follow
from the changed configuration, and ``method: exact`` sweeps over them give the rows
of ``savgs-rig sweep SCENARIO geometry``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from savgs_rig.cli import main
from savgs_rig.errors import VehicleFileError
from savgs_rig.model.linear_model import build_linear_model
from savgs_rig.runner import configuration_for
from savgs_rig.scenario import load_scenario
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, C2, shipped_file
from savgs_rig.vehicle.files import load_vehicle_file
from savgs_rig.vehicle.schema import GEOMETRY_FIELDS

REPO = Path(__file__).resolve().parents[1]
HIGHWAY = REPO / "scenarios" / "highway-c1.yaml"
GEOMETRY_SWEEP = REPO / "scenarios" / "sweeps" / "geometry-highway-c1.yaml"


def test_the_scenario_fields_are_the_vehicle_files_geometry_fields():
    from savgs_rig.scenario import VehicleGeometry
    from savgs_rig.studies.sweep.settings import GEOMETRY_FIELDS as SWEEP_FIELDS

    assert tuple(VehicleGeometry.model_fields) == tuple(GEOMETRY_FIELDS)
    # ... and the old kind's --field names are the Configuration fields they become.
    assert tuple(SWEEP_FIELDS) == tuple(GEOMETRY_FIELDS.values())


# --- refusals: exit 2, naming vehicle.geometry.<field> -------------------------------

BAD = [
    # (override, what the message says): the vehicle schema's rule (a length > 0) ...
    ("l_sl_mm=-1", "vehicle.geometry.l_sl_mm: Input should be greater than 0"),
    # ... the nominal link inside the vehicle's link ranges (schema, model level) ...
    ("nominal_link_deg=170", "vehicle.geometry.nominal_link_deg: the vehicle's "
                             "link_range_case1_deg"),
    # ... a wishbone that cannot close (a 5 mm knuckle against |AC| = 95.8 mm) ...
    ("ab_mm=5", "vehicle.geometry.ab_mm: the wishbone loop cannot close"),
    # ... no static equilibrium with the link at its minimal state ...
    ("l_sl_mm=60", "vehicle.geometry.l_sl_mm: no static equilibrium"),
    # ... and a link whose lever passes dead centre inside 20-160 deg (Gamma < 0).
    ("alpha_sl_min_deg=150", "vehicle.geometry.alpha_sl_min_deg: the actuator stroke is "
                             "not monotonic"),
    ("l_sl_mm=true", "vehicle.geometry.l_sl_mm: Input should be a valid number"),
]


@pytest.mark.parametrize("override, message", BAD)
def test_a_bad_geometry_is_refused_naming_the_field(tmp_path, capsys, override, message):
    code = main(["run", str(HIGHWAY), "--out", str(tmp_path / "o"), "--no-record",
                 "--set", f"vehicle.geometry.{override}"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("override, message", BAD[:5])
def test_a_vehicle_file_with_that_value_is_refused_for_the_same_reason(tmp_path, override,
                                                                       message):
    # One set of rules: the same value typed into a copy of c1.yaml is refused with the
    # same explanation (the scenario path only renames the field).
    field, value = override.split("=")
    text = shipped_file("C1").read_text()
    lines = [f"{field}: {value}" if ln.split(":")[0] == field else ln
             for ln in text.splitlines()]
    assert lines != text.splitlines()
    path = tmp_path / "bad.yaml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(VehicleFileError) as exc:
        load_vehicle_file(path)
    reason = message.split(": ", 1)[1].removeprefix("the vehicle's ")
    assert reason in str(exc.value)


def test_a_sweep_point_with_a_bad_geometry_is_refused_before_the_sweep(tmp_path, capsys):
    p = tmp_path / "g.yaml"
    p.write_text(f"base: {HIGHWAY}\nmethod: exact\n"
                 "axes: {vehicle.geometry.ab_mm: [31.6227, 5.0]}\n")
    code = main(["sweep", str(p), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "axes.vehicle.geometry.ab_mm = 5.0 (point 1)" in err
    assert "vehicle.geometry.ab_mm: the wishbone loop cannot close" in err
    assert not (tmp_path / "o" / "results.csv").exists()


# --- the override reaches the kinematics, the linear model and the rig -----------------

def _gamma_by_differences(cfg, a: float, d: float, h: float = 1e-6) -> float:
    """Gamma = (dl/dd) / (dl/dI_z) (eq. 3.26) from central differences of the
    positions (strut length, wheel height), not the closed-form derivatives."""
    dl_dd = (kin.strut_length(cfg, a, d + h) - kin.strut_length(cfg, a, d - h)) / (2 * h)
    dl_da = (kin.strut_length(cfg, a + h, d) - kin.strut_length(cfg, a - h, d)) / (2 * h)
    diz_da = (kin.wheel_z(cfg, a + h) - kin.wheel_z(cfg, a - h)) / (2 * h)
    return float(dl_dd / (dl_da / diz_da))


@pytest.mark.parametrize("override, field, si", [
    ("l_sl_mm=8", "l_sl", 8e-3), ("dg_y_mm=60.0", "dg_y", 60e-3),
    ("alpha_sl_min_deg=85", "alpha_sl_min", math.radians(85.0)),
])
def test_an_override_reaches_the_kinematics_and_the_linear_model(override, field, si):
    scn = load_scenario(HIGHWAY, [f"vehicle.geometry.{override}"])[0]
    cfg = configuration_for(scn)
    assert getattr(cfg, field) == pytest.approx(si, rel=1e-12)
    # Every other field is C1's.
    assert cfg.with_changes(**{field: getattr(C1, field)}) == C1
    a, d = cfg.alpha_la_eq, cfg.nominal_link
    lm = build_linear_model(cfg, k_eq_form=scn.k_eq_form)
    # The linear model's Gamma is the changed corner's, by differences of its positions
    # (central differences at h = 1e-6: truncation ~1e-10, rounding ~1e-9 relative).
    ref = _gamma_by_differences(cfg, a, d)
    assert lm.gamma == pytest.approx(ref, rel=1e-6)
    assert abs(lm.gamma / _gamma_by_differences(C1, a, d) - 1.0) > 0.01
    assert kin.gamma_table(cfg).at(d) == pytest.approx(ref, rel=1e-6)


def test_the_other_configuration_keeps_its_own_geometry():
    # The geometry names one corner's hard points: the C2 reference of a C1 sweep is
    # C2 as shipped (as in `sweep SCENARIO geometry`), with the scenario's mass.
    from savgs_rig.studies.sweep.settings import other_configuration, sweep_context

    scn = load_scenario(HIGHWAY, ["vehicle.geometry.l_sl_mm=8", "vehicle.m_s_kg=0.5"])[0]
    assert other_configuration(sweep_context(scn, None)) == C2.with_changes(m_s=0.5)


def test_the_rig_is_built_from_the_overridden_geometry():
    # The runner's rig (loop.rig_at_equilibrium, the per-process cache keyed by the
    # configuration) for l_sl = 8 mm: its link lever G->F is 8 mm in the compiled
    # model, it settles at the table's alpha_la_eq (the free length follows the
    # geometry), and its own linearisation gives the changed corner's k_eq (eq. 3.29
    # with the geometric term) and c R^2 within 0.1 %, the bar of
    # tests/test_multibody.py for the shipped corners.
    from savgs_rig.sim.rig import equilibrium
    from savgs_rig.sim.rig.loop import rig_at_equilibrium

    scn = load_scenario(REPO / "scenarios" / "thesis-bump-c1.yaml",
                        ["vehicle.geometry.l_sl_mm=8"])[0]
    cfg = configuration_for(scn)
    rig, eq = rig_at_equilibrium(cfg, "post", 1e-3, 5e-3, None, None)
    assert rig.cfg == cfg
    m = rig.model
    d = mujoco.MjData(m)
    d.qpos[:] = eq.qpos
    mujoco.mj_forward(m, d)
    link = m.body("link").id
    lever = np.linalg.norm(d.site("strut_top").xpos - d.xpos[link])
    assert lever == pytest.approx(8e-3, rel=1e-9)
    assert eq.lower_arm_angle == pytest.approx(cfg.alpha_la_eq, abs=1e-5)
    a, dl = cfg.alpha_la_eq, cfg.nominal_link
    lin = equilibrium.linearise(rig, eq)
    assert lin.k_eq == pytest.approx(kin.k_eq_full(cfg, a, dl), rel=1e-3)
    assert lin.c_eq == pytest.approx(kin.c_eq(cfg, a, dl), rel=1e-3)
    # ... and that is not C1's (so the check can fail): k_eq moves by more than 1 %.
    assert abs(lin.k_eq / kin.k_eq_full(C1, a, dl) - 1.0) > 0.01


# --- the shipped sweep file: method exact, the old kind's rows ------------------------

def test_the_geometry_sweep_file_gives_the_geometry_study_rows(tmp_path):
    # The same l_sl values through `sweep SCENARIO geometry` (studies/sweep/geometry.py,
    # SI) and through the sweep file (vehicle.geometry.l_sl_mm, mm): the same numbers
    # to 1e-9 relative (one maths; the values differ by the mm -> m rounding, 1 ulp).
    from savgs_rig.studies.sweep.engine import run_sweep_file
    from savgs_rig.studies.sweep.geometry import sweep_geometry
    from savgs_rig.studies.sweep.sweep_file import read_sweep_file

    sf, _ = read_sweep_file(GEOMETRY_SWEEP)
    (axis, _), = sf.axes.items()
    assert axis == "vehicle.geometry.l_sl_mm" and sf.method == "exact"
    m = run_sweep_file(GEOMETRY_SWEEP, out=tmp_path / "o", progress=False, plots=False)
    with open(tmp_path / "o" / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert (m["points"], m["failed"]) == (len(rows), 0)
    mm = [float(r[f"param.{axis}"]) for r in rows]
    assert len(mm) >= 10 and mm == sorted(mm)
    ref = sweep_geometry(load_scenario(HIGHWAY)[0], "l_sl", [v * 1e-3 for v in mm],
                         carpet_points=0)["points"]
    keys = ("nrms_body_acc", "nrms_tyre_defl", "nrms_strut_defl", "pc_body_acc",
            "pc_tyre_defl", "pc_body_acc_vs_C2", "link_speed_peak", "link_torque_peak",
            "slowest_pole")
    for row, q in zip(rows, ref, strict=True):
        assert row["status"] == "ok"
        for k in keys:
            assert float(row[f"exact.{k}"]) == pytest.approx(q[k], rel=1e-9), k
        for k in ("stable", "feasible", "over_speed"):
            assert row[f"exact.{k}"] == ("true" if q[k] else "false"), k
    # The geometry moved the result (so the comparison can fail).
    body = [float(r["exact.pc_body_acc"]) for r in rows]
    assert max(body) - min(body) > 1.0
    # The plots: the passive moves with the geometry, so there is no single passive
    # level; each point's (N / (1 - PC/100)) is its own corner's passive loop (the
    # linear model's Lyapunov statistics at the scenario's road intensity, 1e-9).
    from savgs_rig.model import linear_model as lmod
    from savgs_rig.studies.plot.sweep import curves_figure
    from savgs_rig.studies.plot.table import read_sweep_table

    table = read_sweep_table(tmp_path / "o")
    level, note = table.passive_level("body_acc")
    assert level is None and "passive differs across the sweep" in note
    scn = load_scenario(HIGHWAY)[0]
    V = 2 * math.pi * scn.road.eps_f_m * scn.road.speed_m_s  # eq. 3.66
    for x, ref in zip(mm, table.passive_values("body_acc"), strict=True):
        s = load_scenario(HIGHWAY, [f"vehicle.geometry.l_sl_mm={x!r}"])[0]
        lm = build_linear_model(configuration_for(s), k_eq_form=s.k_eq_form)
        n = lmod.normalised_rms(lmod.passive_loop(lm))["body_acc"]
        assert ref == pytest.approx(float(n) * math.sqrt(V), rel=1e-9)
    ax = curves_figure(table).axes[0]
    assert "passive (each point's)" in [ln.get_label() for ln in ax.get_lines()]


def test_a_rig_run_holds_the_changed_links_static_torque(tmp_path):
    # The rig run through the CLI (runner -> rig_at_equilibrium of configuration_for):
    # 2 s of the thesis bump, before the cam starts (6 periods at 1.984 Hz, 3.0 s), so
    # the link holds the static preload, m_s g Gamma (SPEC section 4; 0.031 N m at the
    # shipped 5 mm, tests/test_cli.py). At l_sl = 8 mm Gamma is the changed corner's
    # (10.9 mm/rad against 6.9): the torque follows it, within 1 % (the rig's arms and
    # the servo's reflected load, as the shipped test allows 1.6 %).
    import json

    out = tmp_path / "o"
    assert main(["run", str(REPO / "scenarios" / "thesis-bump-c1.yaml"), "--out", str(out),
                 "--no-record", "--set", "vehicle.geometry.l_sl_mm=8",
                 "--set", "duration_s=2.0"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["model"] == "multibody"
    assert s["vehicle_overrides"] == {"geometry": {"l_sl_mm": 8.0}}
    cfg = C1.with_changes(l_sl=8e-3)
    preload = cfg.m_s * 9.81 * kin.gamma(cfg, cfg.alpha_la_eq, cfg.nominal_link)
    assert s["link"]["torque_mean_N_m"] == pytest.approx(preload, rel=0.01)
    shipped = C1.m_s * 9.81 * kin.gamma(C1, C1.alpha_la_eq, C1.nominal_link)
    assert abs(s["link"]["torque_mean_N_m"] / shipped - 1.0) > 0.3


def test_the_rig_geometry_sweep_file_resolves_each_corner():
    # scenarios/sweeps/geometry-bump-c1-rig.yaml (run by hand: 8 rig points, 4 s on 2
    # workers; its header has the numbers): every point a multibody scenario whose
    # configuration has that link length, and the rig's lockstep key (the compiled
    # rig a passive point shares) differs between lengths.
    from savgs_rig.runner import lockstep_key
    from savgs_rig.studies.sweep.points import resolve
    from savgs_rig.studies.sweep.sweep_file import read_sweep_file

    path = REPO / "scenarios" / "sweeps" / "geometry-bump-c1-rig.yaml"
    sf, base = read_sweep_file(path)
    pts = resolve(sf, base, path)
    assert len(pts) == 8
    keys = set()
    for p in pts:
        s = p.scenario
        assert s.model == "multibody"
        assert configuration_for(s).l_sl == pytest.approx(
            p.params["vehicle.geometry.l_sl_mm"] * 1e-3, rel=1e-12)
        if s.controller.type == "passive":
            keys.add(lockstep_key(s))
    assert len(keys) == 4


def test_simulated_rows_whose_passive_moves_draw_it_per_point():
    # A numeric axis x controller.type grid whose passive rows differ (as over a
    # geometry on the rig): no single level, the passive rows' values drawn dashed at
    # their x, in order.
    from savgs_rig.studies.plot.sweep import curves_figure
    from savgs_rig.studies.plot.table import table_from_text

    text = ("point,status,param.vehicle.geometry.l_sl_mm,param.controller.type,controller,"
            "rms.body_acc\n"
            "0,ok,3.0,passive,passive,0.0593\n1,ok,3.0,lqr,lqr,0.0514\n"
            "2,ok,10.0,passive,passive,0.0591\n3,ok,10.0,lqr,lqr,0.0404\n")
    table = table_from_text(text, {"name": "g", "mode": "grid", "axes": {
        "vehicle.geometry.l_sl_mm": [3.0, 10.0], "controller.type": ["passive", "lqr"]}})
    level, note = table.passive_level("body_acc")
    assert level is None and "differs" in note
    line, = [ln for ln in curves_figure(table).axes[0].get_lines()
             if ln.get_label() == "passive (each point's)"]
    np.testing.assert_array_equal(line.get_xdata(), [3.0, 10.0])
    np.testing.assert_array_equal(line.get_ydata(), [0.0593, 0.0591])


def test_a_vehicle_files_geometry_is_overridden_as_a_shipped_one(tmp_path):
    # configuration: a copy of c1.yaml with the same override gives the same corner
    # (the override revalidates the file's own fields, not C1's).
    (tmp_path / "c1-copy.yaml").write_text(shipped_file("C1").read_text())
    text = HIGHWAY.read_text().replace("configuration: C1", "configuration: c1-copy.yaml")
    (tmp_path / "s.yaml").write_text(text)
    over = ["vehicle.geometry.l_sl_mm=8", "vehicle.geometry.dj_mm=75"]
    from_file = configuration_for(load_scenario(tmp_path / "s.yaml", over)[0])
    shipped = configuration_for(load_scenario(HIGHWAY, over)[0])
    assert from_file == shipped and from_file != C1
