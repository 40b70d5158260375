"""Vehicles as data: the shipped C1/C2 files, a user's vehicle file in a scenario,
on the command line and in the generator, and the refusals of a bad one."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import textwrap
import tomllib
from pathlib import Path

import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.errors import VehicleFileError
from savgs_rig.scenario import ScenarioError, load_scenario
from savgs_rig.sim.rig import generate
from savgs_rig.vehicle import configuration as vc
from savgs_rig.vehicle.files import load_vehicle_file, resolve_configuration

ROOT = Path(__file__).resolve().parent.parent

# The values configuration.py typed in before the data files (commit 27a6409, thesis
# Tables 2.1, 2.2, 3.1 and SPEC sections 2, 4, 5) and its conversion, kept here as the
# independent reference the files must reproduce bit for bit.
_OLD_COMMON = {
    "cd_y_mm": 10.0, "cd_z_mm": 30.0, "dg_y_mm": 54.69, "dg_z_mm": 72.45, "l_sl_mm": 5.0,
    "m_s_kg": 0.46, "m_u_kg": 0.19, "k_sus": 782.94, "c_sus": 42.26, "k_t": 2912.5,
    "c_t": 5.1, "l_sd0_mm": 18.095, "nominal_link_deg": 90.0,
    "link_range_case1_deg": (20.0, 160.0), "link_range_case2_deg": (0.0, 180.0),
    "y3_max_mm": 2.19,
}
_OLD = {
    "C1": {"ad_mm": 101.3373, "bc_mm": 81.5429, "ab_mm": 31.6227, "theta_f_deg": 71.565,
           "dj_mm": 76.3637, "ej_mm": 9.8779, "ai_y_mm": 20.0, "ai_z_mm": 15.0,
           "alpha_sl_min_deg": 106.15, "alpha_la_eq_deg": -0.5442,
           "alpha_la_static_deg": -0.4205, "alpha_la_max_defl_deg": -10.5186,
           "y2_max_mm": 18.1},
    "C2": {"ad_mm": 111.2620, "bc_mm": 91.4289, "ab_mm": 31.2795, "theta_f_deg": 70.58,
           "dj_mm": 76.4725, "ej_mm": 8.9967, "ai_y_mm": 19.8, "ai_z_mm": 14.75,
           "alpha_sl_min_deg": 106.33, "alpha_la_eq_deg": -0.4732,
           "alpha_la_static_deg": -0.3398, "alpha_la_max_defl_deg": -9.8699,
           "y2_max_mm": 18.67},
}
MM, DEG = 1e-3, math.pi / 180.0


def _old_si(name: str) -> dict:
    t = {**_OLD_COMMON, **_OLD[name]}
    out = {"name": name}
    for key, v in t.items():
        for suffix, scale in (("_mm", MM), ("_deg", DEG), ("_kg", None)):
            if key.endswith(suffix):
                field = key[: -len(suffix)]
                out[field] = tuple(x * scale for x in v) if isinstance(v, tuple) else \
                    (v if scale is None else v * scale)
                break
        else:
            out[key] = v
    return out


def _bits(v):
    return tuple(map(_bits, v)) if isinstance(v, tuple) else \
        (v.hex() if isinstance(v, float) else v)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_shipped_files_give_the_old_configurations_bit_for_bit(name):
    cfg = vc.get_configuration(name)
    old = _old_si(name)
    fields = {f.name for f in dataclasses.fields(cfg)}
    assert set(old) == fields
    for f in fields:
        new = getattr(cfg, f)
        assert type(new) is type(old[f]), f
        assert _bits(new) == _bits(old[f]), (f, new, old[f])
    # The loader a user's file goes through gives the same object.
    assert load_vehicle_file(vc.shipped_file(name)).configuration == cfg


def test_shipped_files_are_package_data():
    # A non-editable install carries what pyproject's package-data declares.
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())
    globs = conf["tool"]["setuptools"]["package-data"]["savgs_rig.vehicle"]
    pkg = ROOT / "savgs_rig" / "vehicle"
    declared = {p for g in globs for p in pkg.glob(g)}
    assert {vc.shipped_file("C1"), vc.shipped_file("C2")} <= declared


SCENARIO = textwrap.dedent("""\
    name: t
    configuration: {config}
    model: {model}
    duration_s: 0.4
    timestep_s: 0.001
    road: {{type: sine, amplitude_m: 0.002, frequency_hz: 3.0}}
    controller:
      type: lqr_filter_aware
      weights: {{r1: 1.0e-6, r2: 1.0, r3: 0.0316}}
      actuator: servo_ideal
      control_dt_s: 0.004
    """)


def _summary(path: Path, overrides=()) -> dict:
    scn, _, _ = load_scenario(path, list(overrides))
    setup, trace, _ = runner.execute(scn)
    s = runner.summarise(setup, trace, scenario_path="x", total_wall_s=0.0)
    return json.loads(json.dumps(s, default=str))


def _without_timing(d):
    if isinstance(d, dict):
        return {k: _without_timing(v) for k, v in d.items()
                if not any(t in k for t in ("wall", "realtime", "_s_per", "compile_s",
                                            "build_s", "statics_s", "equilibrium_s",
                                            "settle_s"))}
    return d


@pytest.fixture
def user_dir(tmp_path, monkeypatch):
    """A folder with a copy of c1.yaml and scenarios beside it; the working
    directory elsewhere (so relative paths must follow the scenario file)."""
    d = tmp_path / "user"
    d.mkdir()
    shutil.copy(vc.shipped_file("C1"), d / "c1-copy.yaml")
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    return d


@pytest.mark.parametrize("model", ["linear", "multibody"])
def test_a_copy_of_c1_runs_as_c1(user_dir, model):
    (user_dir / "shipped.yaml").write_text(SCENARIO.format(config="C1", model=model))
    (user_dir / "file.yaml").write_text(SCENARIO.format(config="c1-copy.yaml", model=model))
    a = _without_timing(_summary(user_dir / "shipped.yaml"))
    b = _without_timing(_summary(user_dir / "file.yaml"))
    record = b.pop("vehicle_file")
    assert record["name"] == "C1"
    assert Path(record["path"]).resolve() == (user_dir / "c1-copy.yaml").resolve()
    import hashlib
    assert record["sha256"] == hashlib.sha256(
        (user_dir / "c1-copy.yaml").read_bytes()).hexdigest()
    assert "vehicle_file" not in a
    assert a == b


@pytest.mark.parametrize("model", ["linear", "multibody"])
def test_a_file_with_another_mass_runs_as_the_override(user_dir, model):
    text = (user_dir / "c1-copy.yaml").read_text()
    assert "m_s_kg: 0.46 " in text
    (user_dir / "heavy.yaml").write_text(text.replace("m_s_kg: 0.46 ", "m_s_kg: 0.52 "))
    (user_dir / "shipped.yaml").write_text(SCENARIO.format(config="C1", model=model))
    (user_dir / "file.yaml").write_text(SCENARIO.format(config="heavy.yaml", model=model))
    a = _without_timing(_summary(user_dir / "shipped.yaml", ["vehicle.m_s_kg=0.52"]))
    b = _without_timing(_summary(user_dir / "file.yaml"))
    b.pop("vehicle_file")
    # The override run records the override it applied; the file run has none.
    assert a.pop("vehicle_overrides") == {"m_s_kg": 0.52}
    assert b.pop("vehicle_overrides") is None
    # The mass moved the result (so the comparison can fail) ...
    base = _without_timing(_summary(user_dir / "shipped.yaml"))
    assert base["rms"] != a["rms"]
    # ... and the file and the override give the same run.
    assert a == b


def test_set_configuration_path_is_relative_to_the_working_directory(user_dir, tmp_path):
    (user_dir / "s.yaml").write_text(SCENARIO.format(config="C2", model="linear"))
    shutil.copy(vc.shipped_file("C1"), Path.cwd() / "here.yaml")
    scn, _, _ = load_scenario(user_dir / "s.yaml", ["configuration=here.yaml"])
    assert scn.configuration == "here.yaml"
    assert scn.base_configuration == vc.C1
    # A path in the file is relative to the file: here.yaml is not beside it.
    (user_dir / "t.yaml").write_text(SCENARIO.format(config="here.yaml", model="linear"))
    with pytest.raises(ScenarioError, match="here.yaml: vehicle file not found"):
        load_scenario(user_dir / "t.yaml")


def _bad_copy(user_dir: Path, old: str, new: str) -> Path:
    text = (user_dir / "c1-copy.yaml").read_text()
    assert old in text
    (user_dir / "bad.yaml").write_text(text.replace(old, new, 1))
    return user_dir / "bad.yaml"


BAD = {
    "unknown key": ("m_s_kg: 0.46", "m_s_kg: 0.46\nmass_kg: 1.0", ["mass_kg", "unknown field"]),
    "inf": ("m_s_kg: 0.46", "m_s_kg: .inf", ["m_s_kg", "finite"]),
    "missing field": ("k_t_N_per_m: 2912.5", "", ["k_t_N_per_m", "required field missing"]),
    "string for a number": ("ad_mm: 101.3373", "ad_mm: '101.3'", ["ad_mm", "number"]),
    "duplicate key": ("m_u_kg: 0.19", "m_u_kg: 0.19\nm_u_kg: 0.2", ["duplicate key 'm_u_kg'"]),
    # An upper arm of 20 mm cannot reach: |AC| ~ 94 mm > AB + BC.
    "loop cannot close": ("bc_mm: 81.5429", "bc_mm: 20.0",
                          ["bc_mm", "cannot close", "upper arm BC = 20.0000 mm"]),
    # A 50 mm link: the strut cannot hold the body with the link at its minimal
    # state anywhere in the arm's range (the kinematics report solves that pose).
    "no static equilibrium": ("l_sl_mm: 5.0", "l_sl_mm: 50.0",
                              ["l_sl_mm", "no static equilibrium"]),
}


@pytest.mark.parametrize("case", BAD)
def test_a_bad_vehicle_file_exits_2_naming_file_and_field(user_dir, capsys, monkeypatch,
                                                          case):
    old, new, words = BAD[case]
    monkeypatch.chdir(user_dir)  # short names: the whole line stays within 300 characters
    bad = _bad_copy(Path("."), old, new)
    scen = Path("s.yaml")
    scen.write_text(SCENARIO.format(config="bad.yaml", model="linear"))
    out = Path("out")
    code = main(["run", str(scen), "--out", str(out), "--no-record"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert str(bad) in err and "configuration" in err, err
    for w in words:
        assert w in err, err
    assert not out.exists()
    # The same file on the kinematics command: exit 2, one line naming it.
    assert main(["kinematics", "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and str(bad) in err and words[0] in err, err


def test_a_vehicle_file_too_large_is_refused_before_reading(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * (300 * 1024) + "\n")
    with pytest.raises(VehicleFileError, match="bytes, more than"):
        load_vehicle_file(big)


def test_an_unknown_configuration_name_lists_the_choices(capsys):
    with pytest.raises(VehicleFileError, match="C1, C2 or a path to a vehicle file"):
        resolve_configuration("C3")


def test_kinematics_from_a_vehicle_file_equals_c1(user_dir, capsys):
    assert main(["kinematics", "--config", "C1", "--json"]) == 0
    shipped = json.loads(capsys.readouterr().out)
    assert main(["kinematics", "--config", str(user_dir / "c1-copy.yaml"), "--json"]) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert shipped == from_file


def test_kinematics_of_a_renamed_vehicle_has_no_thesis_polynomial(user_dir, capsys):
    # The thesis printed its Gamma polynomial for its own C1 and C2 only: a user's
    # corner (another name) gets the fit and no thesis comparison, not a KeyError.
    path = _bad_copy(user_dir, "name: C1", "name: my-corner")
    assert main(["kinematics", "--config", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["configuration"] == "my-corner"
    assert d["gamma_polynomial_thesis_mm_per_rad"] is None
    assert d["gamma_polynomial_mm_per_rad"] == pytest.approx(
        [0.2203, -1.5543, 0.7171, 6.3324, -0.1069], abs=0.02)  # SPEC section 2 (C1)
    assert main(["kinematics", "--config", "C1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["gamma_polynomial_thesis_mm_per_rad"] == \
        pytest.approx([0.2203, -1.5543, 0.7171, 6.3324, -0.1069])


def test_generator_builds_a_vehicle_file_as_the_committed_model(user_dir, tmp_path, capsys):
    # A copy of C1 through `python -m savgs_rig.sim.rig.generate ROOT --vehicle PATH`
    # gives the committed models/savgs_rig_c1.xml (golden), its scenes too.
    out = tmp_path / "gen"
    assert generate.main([str(out), "--vehicle", str(user_dir / "c1-copy.yaml")]) == 0
    written = sorted(p.name for p in (out / "models").glob("*.xml"))
    assert written and all("c1" in n for n in written)
    for name in written:
        assert (out / "models" / name).read_text() == (ROOT / "models" / name).read_text()
    bad = _bad_copy(user_dir, "bc_mm: 81.5429", "bc_mm: 20.0")
    assert generate.main([str(out), "--vehicle", str(bad)]) == 2
    assert "cannot close" in capsys.readouterr().err
