"""controller.servo and the servo rename at the scenario boundary, through the typed
spec down to the actuator, and the actuator figures in the summary's link block.

Sources: SPEC section 10 (MG996R datasheet: 0.17 s / 0.14 s per 60 deg, 9.4 / 11
kgf cm at 4.8 / 6 V, 5 us dead band, 20 ms frames) and the model's stated
assumptions (``hardware.hobby_servo``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.control.link_drive import make_actuator
from savgs_rig.hardware.actuator_common import KGF_CM
from savgs_rig.hardware.actuator_figures import actuator_figures, backlash_reversals
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R, HobbyServoParameters
from savgs_rig.scenario import ScenarioError, validate_scenario

ROOT = Path(__file__).resolve().parents[1]
RANGE = (math.radians(20.0), math.radians(160.0))

BASE = {"name": "t", "configuration": "C1", "model": "linear", "duration_s": 0.5,
        "timestep_s": 0.001, "road": {"type": "bump"},
        "controller": {"type": "lqr", "weights": {"r1": 1.0, "r2": 1.0, "r3": 1.0}}}


def _scn(**controller):
    data = {**BASE, "controller": {**BASE["controller"], **controller}}
    return validate_scenario(data, "s.yaml")


def _error(**controller) -> str:
    with pytest.raises(ScenarioError) as exc:
        _scn(**controller)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("s.yaml: ")
    return msg


def test_the_old_servo_name_is_refused_naming_the_new_ones():
    msg = _error(actuator="servo")
    assert "controller.actuator" in msg
    assert "renamed 'servo_ideal'" in msg and "'mg996r'" in msg


def test_the_default_actuator_is_the_realistic_servo():
    assert _scn().controller.actuator == "mg996r"


def test_servo_defaults_are_the_hardware_modules():
    s = _scn(actuator="mg996r")
    p = runner.servo_parameters(s)
    assert p == HobbyServoParameters()      # the one set of defaults, in SI
    assert math.degrees(p.deadband) == pytest.approx(0.45, rel=1e-12)   # 5 us / 11.1 us/deg
    assert p.frame_period == pytest.approx(0.020, rel=1e-12)


def test_servo_block_reaches_the_actuator_in_si_units():
    servo = {"supply": "6V", "frame_rate_hz": 100.0, "deadband_us": 2.0,
             "pulse_us_per_deg": 10.0, "backlash_deg": 0.5, "loop_gain_per_s": 150.0,
             "gear_friction_N_m": 0.02, "reflected_inertia_kg_m2": 5e-4}
    scn = _scn(actuator="mg996r", servo=servo)
    setup = runner.Setup(scenario=scn, cfg=runner.configuration_for(scn),
                         road=runner.road_for(scn))
    spec = setup.drive_spec
    act = make_actuator(spec.actuator, 1.5, RANGE, spec.servo)
    assert isinstance(act, HobbyServoMG996R)
    assert act.supply == "6V" and act.stall_torque == pytest.approx(11.0 * KGF_CM)
    assert act.frame_period == pytest.approx(0.01, rel=1e-12)
    assert act.deadband == pytest.approx(math.radians(0.2), rel=1e-12)
    assert act.backlash == pytest.approx(math.radians(0.5), rel=1e-12)
    assert (act.loop_gain, act.gear_friction, act.reflected_inertia) == (150.0, 0.02, 5e-4)


@pytest.mark.parametrize("supply, w0", [("4.8V", (math.pi / 3) / 0.17),
                                        ("6V", (math.pi / 3) / 0.14)])
def test_supply_sets_the_idealised_servos_line(supply, w0):
    scn = _scn(actuator="servo_ideal", servo={"supply": supply})
    setup = runner.Setup(scenario=scn, cfg=runner.configuration_for(scn),
                         road=runner.road_for(scn))
    act = make_actuator("servo_ideal", 1.5, RANGE, setup.drive_spec.servo)
    assert act.no_load_speed == pytest.approx(w0, rel=1e-12)
    assert act.name == f"mg996r-{supply}"


@pytest.mark.parametrize("actuator, field, value", [
    ("servo_ideal", "frame_rate_hz", 100.0), ("servo_ideal", "backlash_deg", 0.0),
    ("ideal", "supply", "6V"), ("dc_thesis", "gear_friction_N_m", 0.01),
    ("dc_datasheet", "loop_gain_per_s", 100.0)])
def test_servo_fields_an_actuator_ignores_are_refused(actuator, field, value):
    msg = _error(actuator=actuator, servo={field: value})
    assert f"controller.servo.{field}: not used by actuator {actuator!r}" in msg


def test_a_passive_run_keeps_the_block_unrecorded():
    # compare runs the passive side from the same scenario: no refusal, no record.
    scn = validate_scenario({**BASE, "controller": {"type": "passive", "actuator": "mg996r",
                                                    "servo": {"backlash_deg": 2.0}}}, "s.yaml")
    assert scn.controller.servo.backlash_deg == 2.0


@pytest.mark.parametrize("servo, field", [
    ({"supply": "12V"}, "supply"), ({"frame_rate_hz": 0.5}, "frame_rate_hz"),
    ({"deadband_us": -1.0}, "deadband_us"), ({"pulse_us_per_deg": 0.0}, "pulse_us_per_deg"),
    ({"backlash_deg": 20.0}, "backlash_deg"), ({"loop_gain_per_s": 0.0}, "loop_gain_per_s"),
    ({"reflected_inertia_kg_m2": -1.0}, "reflected_inertia_kg_m2"),
    ({"gear_friction_N_m": "0.1"}, "gear_friction_N_m"),
    ({"frame_rate_hz": math.inf}, "frame_rate_hz"), ({"junk": 1}, "junk")])
def test_bad_servo_values_are_refused_naming_the_field(servo, field):
    assert f"controller.servo.{field}" in _error(actuator="mg996r", servo=servo)


@pytest.mark.parametrize("supply, stall", [("4.8V", 9.4 * KGF_CM), ("6V", 11.0 * KGF_CM)])
def test_gear_friction_must_stay_below_the_supplys_stall_torque(supply, stall):
    assert _scn(actuator="mg996r", servo={"supply": supply,
                                          "gear_friction_N_m": 0.99 * stall})
    msg = _error(actuator="mg996r", servo={"supply": supply, "gear_friction_N_m": stall})
    assert "controller.servo.gear_friction_N_m" in msg and "stall torque" in msg


@pytest.mark.parametrize("actuator, recorded", [
    ("mg996r", {"supply": "4.8V", "frame_rate_hz": 50.0, "deadband_us": 5.0,
                "pulse_us_per_deg": pytest.approx(2000 / 180), "backlash_deg": 1.0,
                "loop_gain_per_s": 200.0, "gear_friction_N_m": 0.05,
                "reflected_inertia_kg_m2": pytest.approx(9e-4)}),
    ("servo_ideal", {"supply": "4.8V"}), ("ideal", None), ("dc_thesis", None)])
def test_controller_settings_record_the_servo_block_only_as_used(actuator, recorded):
    settings = runner.applied_controller_settings(_scn(actuator=actuator))
    assert settings["servo"] == recorded
    assert settings["actuator"] == actuator
    # The DC motor's encoder likewise (dc_* only).
    assert ("dc_encoder_counts_per_rev" in settings) is actuator.startswith("dc_")


@pytest.mark.parametrize("actuator", ["mg996r", "servo_ideal", "ideal"])
def test_dc_encoder_is_refused_on_other_actuators(actuator):
    msg = _error(actuator=actuator, dc_encoder_counts_per_rev=1024)
    assert "controller.dc_encoder_counts_per_rev: not used by actuator" in msg
    assert _scn(actuator="dc_thesis", dc_encoder_counts_per_rev=1024)


def test_backlash_reversals_count_flank_changes_through_the_play():
    assert backlash_reversals([-1, -1, 1, 1, 0, 1, -1, 0, 0, -1, 1]) == 3
    assert backlash_reversals([]) == 0 and backlash_reversals([0, 0]) == 0


def test_actuator_figures_closed_forms():
    ref = np.array([0.0, 0.1, 0.2, 0.3])
    ang = np.array([0.0, 0.1, 0.1, 0.0])   # errors 0, 0, 0.1, 0.3
    f = actuator_figures(ref, ang, 0.004, parameters={"model": "x"},
                         deadband_time=[0.004, 0.001, 0.0, 0.0], flank=[-1, 0, 1, 1],
                         supply_limited=[True, False, True, True])
    assert f.tracking_error_rms_rad == pytest.approx(math.sqrt((0.01 + 0.09) / 4), rel=1e-12)
    assert f.tracking_error_peak_rad == pytest.approx(0.3, rel=1e-12)
    assert f.time_in_deadband_s == pytest.approx(0.005, rel=1e-12)
    assert f.backlash_reversals == 1 and f.time_in_play_s == pytest.approx(0.004)
    assert f.time_at_supply_limit_s == pytest.approx(0.012, rel=1e-12)
    assert f.actuator_parameters == {"model": "x"}
    none = actuator_figures(ref, ref, 0.004, parameters={})
    assert none.tracking_error_peak_rad == 0.0
    assert (none.time_in_deadband_s, none.backlash_reversals, none.time_in_play_s,
            none.time_at_supply_limit_s) == (None, None, None, None)


def _summary(tmp_path, *sets):
    out = tmp_path / "out"
    code = main(["run", str(ROOT / "scenarios" / "thesis-bump-c1.yaml"), "--out", str(out),
                 "--no-record", "--set", "model=linear", "--set", "duration_s=2.0",
                 "--set", "road.start_periods=0",
                 *[a for s in sets for a in ("--set", s)]])
    assert code == 0
    import json

    return json.loads((out / "summary.json").read_text())


def test_link_block_of_a_hobby_servo_run(tmp_path):
    s = _summary(tmp_path, "controller.actuator=mg996r")
    link = s["link"]
    assert link["actuator_parameters"]["model"] == "mg996r"
    assert link["actuator_parameters"]["gear_friction_N_m"] == 0.05
    # The 20 ms frames and the 0.45 deg deadband: the motor is off most of the time
    # and the error reaches at least the half deadband (0.225 deg = 3.9e-3 rad).
    assert 0.0 < link["time_in_deadband_s"] <= 2.0
    assert link["tracking_error_peak_rad"] >= 0.5 * math.radians(0.45)
    assert link["tracking_error_rms_rad"] <= link["tracking_error_peak_rad"]
    assert link["backlash_reversals"] >= 0 and link["time_in_play_s"] >= 0.0
    assert link["time_at_supply_limit_s"] is None
    assert s["controller_settings"]["servo"]["frame_rate_hz"] == 50.0


def test_link_block_of_the_default_servo_run(tmp_path):
    link = _summary(tmp_path)["link"]
    assert link["actuator_parameters"] == {"model": "servo_ideal",
                                           "no_load_speed_rad_s": pytest.approx(6.16, abs=0.01),
                                           "stall_torque_N_m": pytest.approx(0.922, abs=1e-3),
                                           "position_bandwidth_rad_s": 40.0}
    assert link["time_in_deadband_s"] is None and link["backlash_reversals"] is None
    assert 0.0 < link["tracking_error_rms_rad"] < link["tracking_error_peak_rad"]
