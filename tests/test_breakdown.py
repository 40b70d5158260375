"""The hardware breakdown: its rows are the compare runs they name.

Source of the expected values: ``studies.compare.run_comparison`` on the same scenario
with the row's overrides (an independent call), so the breakdown can only pass by
running what it says it ran.
"""

from __future__ import annotations

import pytest

from savgs_rig.scenario import load_scenario, with_overrides
from savgs_rig.studies import breakdown as bd
from savgs_rig.studies.compare import run_comparison

SETS = ["model=linear", "duration_s=3.0", "controller.actuator=mg996r",
        "sensors=realistic", "controller.state=estimated"]


@pytest.fixture(scope="module")
def scn_and_result():
    scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", SETS)
    return scn, bd.breakdown(scn, "s.yaml", tables=("cumulative", "without"))


def test_cumulative_starts_idealised_and_ends_at_the_scenario(scn_and_result):
    scn, result = scn_and_result
    rows = [r for r in result["rows"] if r["table"] == "cumulative"]
    first, last = rows[0], rows[-1]
    ideal, _ = run_comparison(with_overrides(scn, bd.IDEAL), scenario_path="s.yaml",
                              other_configuration=False)
    as_run, _ = run_comparison(scn, scenario_path="s.yaml", other_configuration=False)
    assert first["body_acc_pct"] == pytest.approx(ideal["improvement_pct"]["body_acc"],
                                                  rel=1e-12)
    assert last["body_acc_pct"] == pytest.approx(as_run["improvement_pct"]["body_acc"],
                                                 rel=1e-12)
    # One row per realism after the idealised one (no friction rows on the linear model).
    assert len(rows) == 1 + len(bd.realisms(scn))
    assert not any("friction (" in r["label"] or "rail" in r["label"] for r in rows)


def test_without_rows_switch_one_realism_off(scn_and_result):
    scn, result = scn_and_result
    rows = {r["label"]: r for r in result["rows"] if r["table"] == "without"}
    assert rows["- deadband"]["overrides"] == {"controller.servo.deadband_us": 0.0}
    no_db, _ = run_comparison(with_overrides(scn, {"controller.servo.deadband_us": 0.0}),
                              scenario_path="s.yaml", other_configuration=False)
    assert rows["- deadband"]["tyre_defl_pct"] == pytest.approx(
        no_db["improvement_pct"]["tyre_defl"], rel=1e-12)
    assert "realistic (as the scenario runs)" in rows


def test_a_row_that_cannot_run_is_recorded_not_raised():
    scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", SETS)
    row = bd._row(scn, "s.yaml", "x", "bad", {"controller.servo.loop_gain_per_s": -1.0})
    assert row.error is not None and not row.passed and row.body_acc_pct is None


def test_format_has_one_table_per_table(scn_and_result):
    _, result = scn_and_result
    text = bd.format_breakdown(result)
    assert text.count("| hardware |") == 2 and "cumulative:" in text and "without:" in text


def test_an_mpc_breakdown_drops_the_frames_to_one_per_qp_step():
    # The MPC holds each servo decision over whole QP steps (4 ms here: the control
    # period), so its rows without the frames run the servo at 250 Hz, not the LQR's
    # 1 kHz (a 1 ms frame is refused for an MPC at the boundary). The row is the
    # compare run it names (same call, independent of the breakdown; overruns of the
    # 4 ms calls only counted, so the two runs do not depend on the machine's load).
    scn, _, _ = load_scenario("scenarios/bump-c1-mpc.yaml", ["model=linear", "duration_s=4.0",
                                                             "controller.mpc.on_overrun=count"])
    assert bd.fast_frame_rate(scn) == 250.0
    steps = bd.realisms(scn)
    assert steps[0].on["controller.servo.frame_rate_hz"] == 250.0
    frames = next(r for r in steps if "command frames" in r.label)
    assert frames.off == {"controller.servo.frame_rate_hz": 250.0}
    acc = {**bd.IDEAL, **steps[0].on}
    row = bd._row(scn, "s.yaml", "cumulative", "x", acc)
    direct, _ = run_comparison(with_overrides(scn, acc), scenario_path="s.yaml",
                               other_configuration=False)
    assert row.error is None
    assert row.body_acc_pct == pytest.approx(direct["improvement_pct"]["body_acc"], rel=1e-12)
    lqr, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", ["model=linear"])
    assert bd.fast_frame_rate(lqr) == 1000.0
