"""Bad input: one line on stderr naming the file and the field, exit 2, nothing written.

Issue 2's list of bad inputs, each a test through the CLI entry point.
"""

import textwrap
from pathlib import Path

import pytest

from savgs_rig.cli import main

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
      actuator: servo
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
    assert str(f) in err
    assert "Traceback" not in err
    for m in ([match] if isinstance(match, str) else match):
        assert m in err, err
    assert not out.exists()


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
    "unknown_model": (_replace("model: linear", "model: fem"),
                      ["model", "linear, multibody"]),
    "unknown_road": (_replace("{type: bump}", "{type: cobbles}"),
                     ["road.type", "bump, highway, sine"]),
    "unknown_controller": (_replace("type: lqr", "type: mpc"),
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
