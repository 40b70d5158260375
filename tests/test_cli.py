"""The CLI contract of issue 2: run, compare, kinematics (keys later checks rely on)."""

import json

import pytest

from savgs_rig.cli import main

SUMMARY_KEYS = {"schema", "scenario", "model", "configuration", "controller", "road",
                "duration_s", "timestep_s", "rms", "normalised_rms", "link", "constraints",
                "diagnostics"}
RMS_KEYS = {"body_acc", "susp_defl", "strut_defl", "tyre_defl", "control_u"}


def _summary(tmp_path, *args):
    out = tmp_path / "out"
    assert main(["run", "scenarios/thesis-bump-c1.yaml", "--out", str(out), "--no-record",
                 *args]) == 0
    return json.loads((out / "summary.json").read_text())


def test_run_summary_contract(tmp_path):
    s = _summary(tmp_path, "--set", "model=linear")
    assert SUMMARY_KEYS <= set(s)
    assert s["schema"] == "savgs-rig.summary/2"
    assert s["scenario"]["name"] == "thesis-bump-c1"
    assert RMS_KEYS <= set(s["rms"])
    assert s["controller"] in ("lqr", "lqr_filter_aware")
    # Measured on this scenario: link speed peak 1.39 rad/s and torque peak 0.032 N m,
    # inside the MG996R's 6.16 rad/s and 0.922 N m (SPEC section 4); the mean link
    # torque is the static preload m_s g Gamma, 0.031 N m (SPEC section 4).
    link = s["link"]
    assert link["actuator"] == "mg996r-4.8V"
    assert link["within_limits"] is True and link["limits_broken"] == []
    assert link["speed_peak_rad_per_s"] < 6.16 and link["torque_peak_N_m"] < 0.922
    assert link["torque_mean_N_m"] == pytest.approx(0.031, abs=5e-4)
    assert {"steps", "wall_s", "total_wall_s"} <= set(s["diagnostics"])
    assert s["diagnostics"]["steps"] == round(s["duration_s"] / s["timestep_s"])
    assert s["normalised_rms"] is None  # not a white-noise road
    assert {"susp_defl_ok", "tyre_defl_ok", "susp_defl_ok_thesis",
            "tyre_defl_ok_thesis"} <= set(s["constraints"])


def test_passive_override_has_no_link_and_equal_deflections(tmp_path):
    s = _summary(tmp_path, "--set", "controller.type=passive")
    assert s["controller"] == "passive" and s["link"] is None
    assert s["rms"]["control_u"] is None
    assert s["rms"]["susp_defl"] == pytest.approx(s["rms"]["strut_defl"], rel=1e-12)


def test_highway_normalised_rms_is_rms_over_sqrt_intensity(tmp_path):
    out = tmp_path / "hw"
    assert main(["run", "scenarios/highway-c1.yaml", "--out", str(out), "--no-record",
                 "--set", "duration_s=1.0"]) == 0
    s = json.loads((out / "summary.json").read_text())
    v = s["road"]["intensity_m2_per_s"]
    assert v == pytest.approx(2 * 3.141592653589793 * 4.9e-6 * 25.0)  # eq. 3.66
    assert s["normalised_rms"]["body_acc"] == pytest.approx(s["rms"]["body_acc"] / v**0.5)


def test_compare_writes_json_with_improvements(tmp_path):
    out = tmp_path / "cmp"
    code = main(["compare", "scenarios/thesis-bump-c1.yaml", "--out", str(out), "--no-record",
                 "--set", "model=linear"])
    r = json.loads((out / "compare.json").read_text())
    assert r["schema"] == "savgs-rig.compare/2"
    assert r["passive"]["controller"] == "passive"
    assert r["active"]["controller"] in ("lqr", "lqr_filter_aware")
    imp = r["improvement_pct"]
    pa, ac = r["passive"]["rms"]["body_acc"], r["active"]["rms"]["body_acc"]
    assert imp["body_acc"] == pytest.approx((1 - ac / pa) * 100)  # eq. 3.67
    assert imp["vs_other_configuration"]["configuration"] == "C2"
    assert code == (0 if r["passed"] else 1)


def test_compare_fails_when_improvement_unreachable(tmp_path):
    out = tmp_path / "cmp"
    code = main(["compare", "scenarios/thesis-bump-c1.yaml", "--out", str(out), "--no-record",
                 "--set", "model=linear", "--min-improvement", "99.9"])
    assert code == 1
    r = json.loads((out / "compare.json").read_text())
    assert r["passed"] is False and r["reasons"]


def test_kinematics_json_keys(capsys):
    assert main(["kinematics", "--config", "C1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # SPEC section 2 and 3 values, to the digits SPEC prints.
    assert d["gamma_m_per_rad"] == pytest.approx(6.926e-3, rel=1e-3)
    assert d["k_eq_N_per_m"] == pytest.approx(405.3, rel=5e-3)
    assert d["controllability_determinant"] == pytest.approx(-2.71e15, rel=1e-2)
    assert d["observability_rank"] == 4
    for key in ("k_eq_full_N_per_m", "c_eq_Ns_per_m", "strut_free_length_m", "A", "B_u",
                "B_w", "lyapunov_P_eigenvalues", "gamma_polynomial_mm_per_rad"):
        assert key in d


def test_kinematics_unknown_config(capsys):
    assert main(["kinematics", "--config", "C7"]) == 2
    assert "C1, C2" in capsys.readouterr().err


def test_kinematics_plots(tmp_path):
    assert main(["kinematics", "--config", "C2", "--plot", str(tmp_path)]) == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert {"gamma_c2.png", "k_eq_c2.png", "c_eq_c2.png", "maps_c2.csv"} <= names


def test_sweep_bandwidth_via_cli(tmp_path):
    out = tmp_path / "sw"
    assert main(["sweep", "scenarios/highway-c1.yaml", "bandwidth", "--out", str(out),
                 "--cutoffs", "0.5,1,2", "--no-plots"]) == 0
    d = json.loads((out / "sweep.json").read_text())
    assert d["schema"] == "savgs-rig.sweep/1"


def test_sweep_bad_range_is_exit_2(tmp_path, capsys):
    assert main(["sweep", "scenarios/highway-c1.yaml", "bandwidth", "--out",
                 str(tmp_path / "x"), "--cutoffs", "0:2:3"]) == 2
    assert "cutoffs" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv", [["bogus"], ["run"], ["run", "s.yaml", "--set", "-:"],
                                  ["compare", "s.yaml", "--min-improvement", "x"]])
def test_bad_arguments_are_one_line_and_exit_2(argv, capsys):
    # argparse's own errors (unknown command, missing or malformed argument) go the way
    # of every bad input: exit 2 and one line, no usage block.
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("savgs-rig: error: savgs-rig")
