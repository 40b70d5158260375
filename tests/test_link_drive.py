"""The link drive's control law, actuator dispatch and limit times, against values
computed here from the design's gain and the block's state (thesis eq. 3.50-3.52 as
implemented: u* = -K x; filter-aware v = -K z, u* = v Gamma(alpha*))."""

from __future__ import annotations

import math

import numpy as np
import pytest

from savgs_rig.control.design import DesignSpec, DriveSpec, design_for
from savgs_rig.control.link_drive import IdealLink, LinkDrive, make_actuator
from savgs_rig.hardware.dc_motor import DcMotorServo
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R
from savgs_rig.hardware.servo import ServoMG996R
from savgs_rig.model.linear_model import build_linear_model
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import C1, G_ACC

LM = build_linear_model(C1)
RANGE = (math.radians(20), math.radians(160))
X = np.array([1e-4, -2e-5, 3e-3, -1e-3])  # x1 [m], x2 [m], dz_s, dz_u [m/s]


def _drive(kind: str, actuator="ideal", limit=None):
    spec = DesignSpec(kind=kind, weights=(1e-6, 1.0, 0.0316), regularisation=1e-6,
                      cutoff_hz=0.7, link_stroke_weight=1.78e-10 if kind != "lqr" else None,
                      command_weight=1.78e-14 if kind != "lqr" else None)
    design = design_for(spec, LM)
    drive = DriveSpec(link_range=RANGE, cutoff_hz=0.7, actuator=actuator,
                      command_speed_limit=limit, nominal_link=C1.nominal_link)
    return LinkDrive(drive, C1, design, LM, 4e-3), design


def test_plant_lqr_command_is_minus_k_x():
    d, design = _drive("lqr")
    assert d.command(X) == pytest.approx(-float(np.asarray(design.K).ravel() @ X), rel=1e-12)


def test_filter_aware_command_is_minus_k_z_times_gamma_at_the_command():
    d, design = _drive("lqr_filter_aware")
    for _ in range(30):  # move the block off nominal so every term of z counts
        d.step(X * 50, 0)
    a_star, a, da = d.block.state
    s = C1.nominal_link
    z = np.concatenate([X, [a_star - s, a - s, da]])
    K = np.asarray(design.K, float).ravel()
    assert abs(a_star - s) > 1e-4 and abs(da) > 1e-4  # the state is not trivial
    expected = -(K @ z) * kin.gamma(C1, C1.alpha_la_eq, a_star)
    assert d.command(X) == pytest.approx(expected, rel=1e-9)


def test_the_gamma_floor_replaces_gamma_near_its_zero():
    d, design = _drive("lqr_filter_aware")
    blk = d.block
    gamma_small = float(d.gamma_table(blk.state[0]))
    assert gamma_small > blk.gamma_floor  # at nominal Gamma (6.9 mm/rad) is used
    # Put the commanded angle where Gamma is below the floor (case 2, near 1.26 deg).
    d2 = LinkDrive(DriveSpec(link_range=(0.0, math.pi), cutoff_hz=0.7, actuator="ideal",
                             command_speed_limit=None, nominal_link=C1.nominal_link),
                   C1, design, LM, 4e-3)
    d2.block.reset(0.01)
    assert abs(float(d2.gamma_table(0.01))) < d2.block.gamma_floor
    K = np.asarray(design.K, float).ravel()
    a_star, a, da = d2.block.state
    v = -(K @ np.concatenate([X, [a_star - C1.nominal_link, a - C1.nominal_link, da]]))
    assert d2.command(X) == pytest.approx(v * d2.block.gamma_floor, rel=1e-12)


@pytest.mark.parametrize("kind, cls", [("ideal", IdealLink), ("servo_ideal", ServoMG996R),
                                       ("dc_thesis", DcMotorServo),
                                       ("dc_datasheet", DcMotorServo),
                                       ("mg996r", HobbyServoMG996R)])
def test_make_actuator_builds_each_kind_at_its_start_inside_the_range(kind, cls):
    a = make_actuator(kind, 1.2, RANGE)
    assert isinstance(a, cls)
    if kind != "ideal":
        assert tuple(a.angle_range) == pytest.approx(RANGE)
        assert a.angle == pytest.approx(1.2)
    if kind.startswith("dc_"):
        assert a.params.name == kind.removeprefix("dc_")
    with pytest.raises(ValueError, match="unknown actuator"):
        make_actuator("stepper", 1.2, RANGE)


def test_ideal_link_limits_and_the_servos_supply_line():
    # SPEC section 10 (TowerPro MG996R datasheet): 4.8 V 0.17 s per 60 deg no-load
    # (6.16 rad/s), stall 9.4 kg cm (0.922 N m); 6 V 0.14 s per 60 deg (7.48 rad/s),
    # 11 kg cm (1.079 N m); kg cm -> N m by 9.80665e-2. Tolerance 0.2 % (rounding).
    kgcm = 9.80665e-2
    w48, w6 = (math.pi / 3) / 0.17, (math.pi / 3) / 0.14
    plain = make_actuator("ideal", 1.2, RANGE)
    assert plain.limits.max_speed == pytest.approx(w48, rel=2e-3)
    assert plain.limits.max_torque == pytest.approx(9.4 * kgcm, rel=2e-3)
    assert plain.parameters() == {"model": "ideal"}
    # the ideal link with a speed limit (controller.ideal_speed_limit_rad_s): that
    # speed, the MG996R's stall torque, and names that say so
    lim = make_actuator("ideal", 1.2, RANGE, ideal_speed_limit=2.5)
    assert lim.limits.max_speed == 2.5
    assert lim.limits.max_torque == plain.limits.max_torque
    assert lim.limits.name == "ideal link, speed limit 2.5 rad/s"
    assert lim.name == "ideal (checked against 2.5 rad/s and the MG996R's torque)"
    assert lim.parameters() == {"model": "ideal"}
    assert lim.step(0.3, -1.0, 0.1, 0.004) == (0.3, -1.0)
    # servo_ideal on the line of the scenario's supply
    from savgs_rig.hardware.hobby_servo import HobbyServoParameters

    for supply, w, t in (("4.8V", w48, 9.4 * kgcm), ("6V", w6, 11.0 * kgcm)):
        a = make_actuator("servo_ideal", 1.2, RANGE, servo=HobbyServoParameters(supply=supply))
        assert a.name == f"mg996r-{supply}" and a.limits.name == a.name
        assert a.limits.max_speed == pytest.approx(w, rel=2e-3)
        assert a.limits.max_torque == pytest.approx(t, rel=2e-3)


def test_design_for_passes_the_specs_regularisation_and_stroke_weight():
    # The spec's values reach the synthesis: the gain of design_for equals the
    # synthesis called with them, and differs from the one with the defaults (so a
    # dropped argument shows). Tolerance: rounding (1e-12 relative).
    from savgs_rig.control import synthesis

    lm = build_linear_model(C1)
    w = (1.0, 1e4, 1e4)
    got = design_for(DesignSpec(kind="lqr", weights=w, regularisation=1e-2, cutoff_hz=0.7),
                     lm).K
    want = synthesis.design_lqr(lm, w, regularisation=1e-2).K
    assert np.allclose(got, want, rtol=1e-12, atol=0.0)
    assert not np.allclose(got, synthesis.design_lqr(lm, w).K, rtol=1e-6)
    fa = DesignSpec(kind="lqr_filter_aware", weights=w, regularisation=0.0, cutoff_hz=0.7,
                    link_stroke_weight=1e3, command_weight=1e-3)
    got = design_for(fa, lm).K
    want = synthesis.filter_aware_lqr(lm, w, 0.7, link_stroke_weight=1e3,
                                      command_weight=1e-3).K
    assert np.allclose(got, want, rtol=1e-12, atol=0.0)
    default = synthesis.filter_aware_lqr(lm, w, 0.7, command_weight=1e-3).K
    assert not np.allclose(got, default, rtol=1e-6)


def test_speed_cap_is_the_actuators_unless_ideal_or_set():
    assert _drive("lqr", "servo_ideal")[0].block.speed_limit == pytest.approx(6.16, abs=0.01)
    assert _drive("lqr", "ideal")[0].block.speed_limit is None
    assert _drive("lqr", "servo_ideal", limit=3.0)[0].block.speed_limit == 3.0


def test_saturation_times_and_diagnostics_name_what_the_block_did():
    d, _ = _drive("lqr_filter_aware", "servo_ideal")
    for k in range(250):  # 1 s of a large state: the speed cap is hit
        d.step(X * 200, k)
    a = d.arrays()
    t = d.saturation_times()
    assert set(t) == {"time_at_link_stop_s", "time_at_command_speed_limit_s",
                      "time_at_range_clamp_s"}
    assert t["time_at_command_speed_limit_s"] == pytest.approx(
        np.sum(a["speed_limited"]) * 4e-3) and t["time_at_command_speed_limit_s"] > 0
    assert t["time_at_range_clamp_s"] == pytest.approx(np.sum(a["range_clamped"]) * 4e-3)
    assert t["time_at_link_stop_s"] == pytest.approx(np.sum(a["at_stop"]) * 4e-3)
    # The arrays' columns are what they say: the link speed follows the angle's
    # derivative (the servo reports its end-of-step speed, so not equal sample by
    # sample), the torque carries the static preload m_s g Gamma ~ 0.031 N m (SPEC
    # section 4), the commanded angle stays in the range.
    rate = np.diff(a["link_angle"]) / 4e-3
    assert np.corrcoef(rate, a["link_speed"][1:])[0, 1] > 0.99
    rest, _ = _drive("lqr_filter_aware", "servo_ideal")
    rest.step(np.zeros(4), 0)
    preload = C1.m_s * G_ACC * kin.gamma(C1, C1.alpha_la_eq, C1.nominal_link)
    assert rest.arrays()["link_torque"][0] == pytest.approx(preload, rel=1e-3)
    assert RANGE[0] <= a["link_angle_cmd"].min() and a["link_angle_cmd"].max() <= RANGE[1]
    diag = d.diagnostics()
    assert diag["controller_kind"] == "filter_aware" and len(diag["controller_gain"]) == 7
    link = diag["link"]
    assert link["time_at_command_speed_limit_s"] == t["time_at_command_speed_limit_s"]
    assert link["actuator"] == d.actuator.name
    assert link["limits"]["range_rad"] == pytest.approx(list(RANGE))
    assert link["limits"]["max_speed_rad_per_s"] == pytest.approx(6.16, abs=0.01)
