"""Bad input: one line on stderr naming the file and the field, exit 2, nothing written.

Issue 2's list of bad inputs, each a test through the CLI entry point.
"""

import os
import textwrap
from pathlib import Path

import pytest
import yaml

from savgs_rig.cli import main
from savgs_rig.scenario import (
    MEMORY_CAP_BYTES,
    ScenarioError,
    load_scenario,
    memory_breakdown,
    memory_estimate_bytes,
    read_scenario_text,
    validate_scenario,
    with_overrides,
)

GOOD = textwrap.dedent("""\
    name: t
    configuration: C1
    model: linear
    duration_s: 1.0
    timestep_s: 0.001
    seed: 0
    road: {type: bump}
    controller:
      type: lqr
      weights: {r1: 1.0, r2: 1.0, r3: 1.0}
      cutoff_hz: 0.7
      link_range_deg: [20, 160]
      actuator: servo_ideal
    """)


def _run(tmp_path: Path, text: str | bytes | None, *extra: str, capsys=None):
    f = tmp_path / "s.yaml"
    if text is not None:
        f.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    code = main(["run", str(f), "--out", str(out), "--no-record", *extra])
    return code, f, out


def _expect_error(tmp_path, capsys, text, *extra, match):
    code, f, out = _run(tmp_path, text, *extra)
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert len(err.strip()) <= 300 + len("savgs-rig: error: "), err
    assert str(f) in err
    assert "Traceback" not in err
    for m in ([match] if isinstance(match, str) else match):
        assert m in err, err
    assert not out.exists()


def load_scenario_text(tmp_path, text):
    f = tmp_path / "probe.yaml"
    f.write_text(text)
    return load_scenario(f)[0]


def _replace(old, new):
    assert old in GOOD
    return GOOD.replace(old, new)


CASES = {
    "malformed_yaml": ("name: [unclosed\n", ["malformed YAML", "line"]),
    "empty_file": ("", "expected a mapping"),
    "not_a_mapping": ("- 1\n- 2\n", "found list"),
    "binary_file": (b"\x89PNG\r\n\x1a\n\x00\x00\x00", "not a text file"),
    "unknown_key": (GOOD + "colour: red\n", "colour: unknown field"),
    "wrong_type": (_replace("duration_s: 1.0", "duration_s: long"), "duration_s"),
    "unknown_configuration": (_replace("C1", "C9"), ["configuration", "C1, C2"]),
    # A vehicle file is looked for beside the scenario file (savgs_rig.vehicle.files).
    "missing_vehicle_file": (_replace("C1", "nothere.yaml"),
                             ["configuration: ", "nothere.yaml: vehicle file not found"]),
    "unknown_model": (_replace("model: linear", "model: fem"),
                      ["model", "linear, multibody"]),
    "unknown_road": (_replace("{type: bump}", "{type: cobbles}"),
                     ["road.type", "bump, highway, sine"]),
    "unknown_controller": (_replace("type: lqr", "type: hinf"),
                           ["controller.type", "passive, lqr"]),
    "non_positive_mass": (GOOD + "vehicle: {m_s_kg: 0}\n", "vehicle.m_s_kg"),
    "non_positive_duration": (_replace("duration_s: 1.0", "duration_s: 0"), "duration_s"),
    "non_positive_timestep": (_replace("timestep_s: 0.001", "timestep_s: -1e-3"),
                              "timestep_s"),
    "timestep_longer_than_run": (_replace("timestep_s: 0.001", "timestep_s: 2.0"),
                                 "timestep_s: must not exceed duration_s"),
    "negative_weight": (_replace("r2: 1.0", "r2: -1.0"), "controller.weights.r2"),
    "link_range_outside": (_replace("[20, 160]", "[-10, 160]"), "controller.link_range_deg"),
    "cutoff_not_positive": (_replace("cutoff_hz: 0.7", "cutoff_hz: 0"), "controller.cutoff_hz"),
    # 1. non-finite numbers, everywhere
    "inf_cutoff": (_replace("cutoff_hz: 0.7", "cutoff_hz: .inf"),
                   ["controller.cutoff_hz", "finite"]),
    "nan_control_dt": (GOOD + "  control_dt_s: .nan\n", ["controller.control_dt_s", "finite"]),
    "inf_weight": (_replace("r1: 1.0", "r1: .inf"), ["controller.weights.r1", "finite"]),
    "nan_vehicle": (GOOD + "vehicle: {k_t_N_per_m: .nan}\n", ["vehicle.k_t_N_per_m", "finite"]),
    "inf_bump_road": (_replace("{type: bump}", "{type: bump, h_cam_m: .inf}"),
                      ["road.h_cam_m", "finite"]),
    "nan_highway_road": (_replace("{type: bump}", "{type: highway, eps_f_m: .nan}"),
                         ["road.eps_f_m", "finite"]),
    "inf_duration": (_replace("duration_s: 1.0", "duration_s: .inf"), ["duration_s", "finite"]),
    "nan_link_range": (_replace("[20, 160]", "[.nan, 160]"), ["controller.link_range_deg"]),
    # 2. the link range must contain the nominal 90 deg
    "link_range_without_nominal": (_replace("[20, 160]", "[100, 160]"),
                                   ["controller.link_range_deg", "nominal link angle 90"]),
    # 3. the control period must fit in the run
    "control_period_longer_than_run": (GOOD + "  control_dt_s: 2.0\n",
                                       ["controller.control_dt_s", "longer than duration_s"]),
    # 4. strict types
    "bool_duration": (_replace("duration_s: 1.0", "duration_s: yes"),
                      ["duration_s", "valid number", "True"]),
    "string_duration": (_replace("duration_s: 1.0", "duration_s: '1.0'"),
                        ["duration_s", "valid number"]),
    "float_seed": (_replace("seed: 0", "seed: 1.5"), ["seed", "valid integer"]),
    "bool_seed": (_replace("seed: 0", "seed: true"), ["seed", "valid integer"]),
    "int_name": (_replace("name: t", "name: 12"), ["name", "valid string"]),
    # 5. duplicate keys
    "duplicate_key": (GOOD + "name: again\n", ["duplicate key 'name'", "line 14",
                                               "first at line 1"]),
    "duplicate_nested_key": (_replace("cutoff_hz: 0.7", "cutoff_hz: 0.7\n  cutoff_hz: 2"),
                             ["duplicate key 'cutoff_hz'", "line"]),
    # 6. the seed's range
    "seed_too_large": (_replace("seed: 0", f"seed: {2**63}"), ["seed", "less than or equal"]),
    "seed_5000_digits": (_replace("seed: 0", "seed: " + "9" * 5000),
                         ["seed", "integer of 5000 characters"]),
    "negative_seed": (_replace("seed: 0", "seed: -1"), "seed"),
    # 7. a file too large, checked before reading
    "file_too_large": (GOOD + "description: " + "x" * (256 * 1024) + "\n",
                       ["bytes, more than the 262144"]),
    # 8. alias bomb, long values quoted, one line
    "alias_bomb": (_replace("name: t", "a: &a [x, x, x, x, x, x, x, x, x]\n"
                            "b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                            "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\n"
                            "d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
                            "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\n"
                            "f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n"
                            "name: *f"), ["expands to more than 10000 YAML nodes"]),
    "small_alias_in_string_field": (_replace("name: t", "a: &a [x, x, x]\nname: *a"),
                                    ["name: Input should be a valid string"]),
    "self_referencing_alias": (_replace("name: t", "name: &a [*a]"), ["alias that contains"]),
    "long_value_quoted": (_replace("C1", "C" * 5000), ["configuration", "unknown value 'CCC",
                                                       "...", "valid: C1, C2"]),
    "deep_nesting": (_replace("name: t", "name: " + "[" * 5000 + "]" * 5000),
                     ["nested too deeply"]),
    # 10. physics steps outside a model's validated range, road sample time
    "linear_step_too_coarse": (_replace("timestep_s: 0.001", "timestep_s: 0.01"),
                               ["timestep_s", "coarser than the 0.005 s"]),
    "multibody_step_too_coarse": (_replace("model: linear", "model: multibody").replace(
        "timestep_s: 0.001", "timestep_s: 0.002"), ["timestep_s", "coarser than the 0.001 s",
                                                  "wishbone loop residual"]),
    "multibody_step_too_fine": (_replace("model: linear", "model: multibody").replace(
        "timestep_s: 0.001", "timestep_s: 0.00005"), ["timestep_s", "finer than the 0.0001 s"]),
    "multibody_step_not_dividing_sample": (_replace("model: linear", "model: multibody").replace(
        "timestep_s: 0.001", "timestep_s: 0.0003"), ["timestep_s", "must divide it"]),
    "road_sample_finer_than_step": (_replace("{type: bump}", "{type: highway, sample_dt_s: 1e-12}"),
                                    ["road.sample_dt_s", "whole multiple of timestep_s"]),
    "road_sample_not_a_multiple": (_replace("{type: bump}",
                                            "{type: highway, sample_dt_s: 0.0015}"),
                                   ["road.sample_dt_s", "whole multiple of timestep_s"]),
    # 11. settings the design or the model ignores
    "regularisation_with_filter_aware": (
        _replace("type: lqr", "type: lqr_filter_aware\n  regularisation: 1.0e-3"),
        ["controller.regularisation", "not used by controller type 'lqr_filter_aware'"]),
    "link_stroke_weight_with_lqr": (GOOD + "  link_stroke_weight: 0.1\n",
                                    ["controller.link_stroke_weight", "not used", "'lqr'"]),
    "command_weight_with_lqr": (GOOD + "  command_weight: 0.1\n",
                                ["controller.command_weight", "not used"]),
    "k_eq_form_with_passive_multibody": (
        _replace("model: linear", "model: multibody").replace("type: lqr", "type: passive")
        + "k_eq_form: full\n", ["k_eq_form", "passive multibody"]),
    # 12. the name
    "name_too_long": (_replace("name: t", "name: " + "n" * 121), ["name", "more than 120"]),
    "name_with_control_character": (_replace("name: t", 'name: "a\\ab"'),
                                    ["name", "control character"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scenario(tmp_path, capsys, case):
    text, match = CASES[case]
    _expect_error(tmp_path, capsys, text, match=match)


def test_missing_file(tmp_path, capsys):
    _expect_error(tmp_path, capsys, None, match="not found")


def test_set_unknown_path(tmp_path, capsys):
    _expect_error(tmp_path, capsys, GOOD, "--set", "controller.cutof_hz=2",
                  match=["--set", "controller.cutof_hz", "unknown field"])


def test_set_wrong_type(tmp_path, capsys):
    _expect_error(tmp_path, capsys, GOOD, "--set", "controller.cutoff_hz=fast",
                  match=["--set", "controller.cutoff_hz"])


def test_set_value_is_data_not_code(tmp_path, capsys):
    # A YAML tag that would construct a Python object is refused by safe loading.
    _expect_error(tmp_path, capsys, GOOD, "--set",
                  "name=!!python/object/apply:os.system ['echo pwned']",
                  match="--set")


def test_yaml_python_tag_refused(tmp_path, capsys):
    text = GOOD.replace("name: t", "name: !!python/object/apply:os.system ['echo x']")
    _expect_error(tmp_path, capsys, text, match="malformed YAML")


def test_out_that_is_a_file_is_exit_2_before_running(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(GOOD)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", str(f), "--out", str(blocker / "sub"), "--no-record"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "not a directory" in err and len(err.strip().splitlines()) == 1


def test_min_improvement_nan_is_exit_2(tmp_path, capsys):
    f = tmp_path / "s.yaml"
    f.write_text(GOOD)
    out = tmp_path / "cmp"
    assert main(["compare", str(f), "--out", str(out), "--no-record",
                 "--min-improvement", "nan"]) == 2
    assert "--min-improvement" in capsys.readouterr().err
    assert not out.exists()


def test_too_many_steps_is_exit_2(tmp_path, capsys):
    _expect_error(tmp_path, capsys, GOOD, "--set", "duration_s=1e9", match="steps")


def test_control_period_not_a_multiple_of_the_step_is_exit_2(tmp_path, capsys):
    _expect_error(tmp_path, capsys, GOOD, "--set", "controller.control_dt_s=0.0015",
                  match=["controller.control_dt_s", "whole multiple"])


# 1. non-finite values from --set
@pytest.mark.parametrize("item", ["controller.cutoff_hz=.inf", "duration_s=.nan",
                                  "vehicle.m_s_kg=-.inf", "road.h_cam_m=.nan"])
def test_set_non_finite_is_exit_2(tmp_path, capsys, item):
    _expect_error(tmp_path, capsys, GOOD, "--set", item,
                  match=["--set", item.partition("=")[0], "finite"])


def test_set_bool_for_number_is_exit_2(tmp_path, capsys):
    _expect_error(tmp_path, capsys, GOOD, "--set", "timestep_s=true",
                  match=["--set", "timestep_s", "valid number"])


def test_set_duplicate_key_is_exit_2(tmp_path, capsys):
    _expect_error(tmp_path, capsys, GOOD, "--set", "vehicle={m_s_kg: 1, m_s_kg: 2}",
                  match=["--set", "duplicate key 'm_s_kg'"])


# 7. not a regular file: named as such, never opened
def _expect_kind(tmp_path, capsys, path, match):
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--no-record"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and len(err.strip()) <= 318, err
    assert str(path) in err and match in err, err
    assert not out.exists()


def test_directory_is_named(tmp_path, capsys):
    d = tmp_path / "dir.yaml"
    d.mkdir()
    _expect_kind(tmp_path, capsys, d, "is a directory")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_fifo_is_named_and_not_opened(tmp_path, capsys):
    # Opening a FIFO without a writer would block: the test would hang.
    fifo = tmp_path / "s.yaml"
    os.mkfifo(fifo)
    _expect_kind(tmp_path, capsys, fifo, "is a FIFO, not a regular file")


@pytest.mark.skipif(not Path("/dev/null").exists(), reason="no /dev/null")
def test_device_is_named(tmp_path, capsys):
    _expect_kind(tmp_path, capsys, Path("/dev/null"), "is a character device")


def test_size_checked_before_reading(tmp_path, monkeypatch):
    # A sparse file of 1 GiB: refused by its size, without reading it.
    f = tmp_path / "big.yaml"
    with open(f, "wb") as fh:
        fh.truncate(2**30)
    monkeypatch.setattr(os, "open", lambda *a, **k: pytest.fail("opened the file"))
    with pytest.raises(ScenarioError, match="1073741824 bytes, more than the 262144"):
        read_scenario_text(f)


# 8. every message one line of at most 300 characters, in one place
def test_scenario_error_is_one_short_line():
    e = ScenarioError("f.yaml: field: " + "long\nvalue\r" * 200)
    assert "\n" not in str(e) and "\r" not in str(e)
    assert len(str(e)) == 300 and str(e).startswith("f.yaml: field: long\\nvalue")
    assert str(e).endswith("...")


def test_long_file_name_keeps_the_field(tmp_path, capsys):
    d = tmp_path
    for _ in range(4):
        d = d / ("d" * 60)
    d.mkdir(parents=True)
    f = d / "s.yaml"
    f.write_text(_replace("cutoff_hz: 0.7", "cutoff_hz: .inf"))
    out = tmp_path / "out"
    assert main(["run", str(f), "--out", str(out), "--no-record"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and len(err) <= 318, err
    assert str(f)[-100:] in err and "controller.cutoff_hz" in err
    assert not out.exists()


# 9. one memory limit, stating the bytes
def test_memory_cap_states_the_bytes(tmp_path, capsys):
    _expect_error(tmp_path, capsys, GOOD, "--set", "duration_s=100000",
                  match=["timestep_s", "steps", "bytes", "2 GiB cap"])


def test_memory_cap_counts_the_highway_samples(tmp_path, capsys):
    # 1e6 steps are fine alone; 1e9 road samples of 32 B are not.
    text = _replace("duration_s: 1.0", "duration_s: 1000.0").replace(
        "{type: bump}", "{type: highway, sample_dt_s: 0.001}")
    assert memory_estimate_bytes(load_scenario_text(tmp_path, text)) < MEMORY_CAP_BYTES
    text = text.replace("timestep_s: 0.001", "timestep_s: 0.000001").replace(
        "sample_dt_s: 0.001", "sample_dt_s: 0.000001")
    _expect_error(tmp_path, capsys, text, match=["bytes", "GiB cap"])


def test_memory_estimate_counts_control_rows():
    scn = validate_scenario(yaml.safe_load(GOOD), "s.yaml")
    items = memory_breakdown(scn)
    assert set(items) == {"linear per-step arrays", "controller per-step arrays",
                          "controller per-control-step rows"}
    passive = with_overrides(scn, {"controller.type": "passive"})
    assert memory_estimate_bytes(passive) < memory_estimate_bytes(scn)
    mb = with_overrides(scn, {"model": "multibody"})
    assert "multibody per-sample arrays" in memory_breakdown(mb)


# 11. derived scenarios keep unset fields unset
def test_with_overrides_keeps_unset_fields_unset():
    scn = validate_scenario(yaml.safe_load(GOOD), "s.yaml")
    d = with_overrides(scn, {"controller.type": "lqr_filter_aware"})
    assert "regularisation" not in d.controller.model_fields_set
    assert d.controller.cutoff_hz == 0.7 and d.controller.link_range_deg == (20, 160)
    d = with_overrides(scn, {"controller.weights.r2": 5.0})
    assert (d.controller.weights.r1, d.controller.weights.r2) == (1.0, 5.0)
    # A regularisation the user set is refused when the override would ignore it ...
    with pytest.raises(ScenarioError, match="controller.regularisation: not used"):
        with_overrides(scn, {"controller.type": "lqr_filter_aware",
                             "controller.regularisation": 1e-3})


def test_derived_passive_runs_drop_ignored_settings():
    text = (_replace("model: linear", "model: multibody").replace("timestep_s: 0.001",
                                                                  "timestep_s: 0.0005")
            + "k_eq_form: full\n")
    scn = validate_scenario(yaml.safe_load(text), "s.yaml")  # active: the design uses it
    passive = with_overrides(scn, {"controller.type": "passive"})
    assert "k_eq_form" not in passive.model_fields_set
    fa = validate_scenario(yaml.safe_load(_replace(
        "type: lqr", "type: lqr_filter_aware\n  link_stroke_weight: 0.5")), "s.yaml")
    plant = with_overrides(fa, {"controller.type": "lqr"})
    assert plant.controller.link_stroke_weight is None


SHIPPED = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_scenarios_load_in_every_combination(path):
    for model in (None, "linear", "multibody"):
        for ctype in (None, "passive"):
            ov = [f"model={model}"] * bool(model) + [f"controller.type={ctype}"] * bool(ctype)
            scn, _, _ = load_scenario(path, ov)
            with_overrides(scn, {"controller.type": "passive"})
            with_overrides(scn, {"controller.type": "passive",
                                 "configuration": "C2" if scn.configuration == "C1" else "C1"})


def test_exponent_without_dot_is_a_number(tmp_path):
    # PyYAML alone reads 1e-3 as a string; the scenario loader as YAML 1.2 does.
    scn = load_scenario_text(tmp_path, _replace("timestep_s: 0.001", "timestep_s: 1e-3")
                             .replace("duration_s: 1.0", "duration_s: 2E+0"))
    assert (scn.timestep_s, scn.duration_s) == (1e-3, 2.0)
    assert yaml.safe_load("a: 1e-3") == {"a": "1e-3"}


@pytest.mark.parametrize("extra", [
    {},  # the default control period of a 5e-324 s step
    {"duration_s": 1e300, "controller": {"type": "lqr", "control_dt_s": 1e300}},
    {"duration_s": 1e300, "road": {"type": "highway", "sample_dt_s": 1e300}},
    {"duration_s": 1e300, "road": {"type": "highway"}},  # inf road and run estimates
])
def test_extreme_steps_are_refused_not_crashed(extra):
    data = {"name": "t", "configuration": "C1", "duration_s": 1.0, "timestep_s": 5e-324,
            "road": {"type": "bump"}, "controller": {"type": "lqr"}, **extra}
    with pytest.raises(ScenarioError, match="timestep_s"):
        validate_scenario(data, "s.yaml")
