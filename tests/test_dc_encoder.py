"""The DC motor's encoder on the outer position loop and its supply limit
(savgs_rig.hardware.dc_motor; the thesis's step response, SPEC section 4).

The encoder (512 lines x 4, an assumption) quantises only the angle the position
loop reads; the thesis's speed loop (eq. 3.59-3.63) is continuous and unchanged.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from savgs_rig.control.link_drive import make_actuator
from savgs_rig.hardware.dc_motor import (
    DATASHEET_DC_MOTOR,
    DC_ENCODER_COUNTS,
    THESIS_DC_MOTOR,
    DcMotorServo,
)

DT = 1e-3


def test_encoder_count_is_the_stated_assumption():
    assert DC_ENCODER_COUNTS == 2048
    m = DcMotorServo(THESIS_DC_MOTOR, encoder_counts=2048, gear_ratio=2.0)
    assert m.angle_quantum == pytest.approx(2 * math.pi / 4096, rel=1e-15)
    assert m.parameters()["encoder_counts_per_rev"] == 2048
    assert DcMotorServo(THESIS_DC_MOTOR).angle_quantum == 0.0


@pytest.mark.parametrize("angle, counts", [(0.0, 0), (1.4 * 2 * math.pi / 2048, 1),
                                           (1.6 * 2 * math.pi / 2048, 2),
                                           (-1.6 * 2 * math.pi / 2048, -2)])
def test_measured_angle_is_the_nearest_count(angle, counts):
    m = DcMotorServo(THESIS_DC_MOTOR, encoder_counts=2048, start=angle)
    assert m.measured_angle() == pytest.approx(counts * 2 * math.pi / 2048, abs=1e-15)
    assert DcMotorServo(THESIS_DC_MOTOR, start=angle).measured_angle() == angle


@pytest.mark.parametrize("params", [THESIS_DC_MOTOR, DATASHEET_DC_MOTOR])
def test_pure_speed_following_is_untouched_by_the_encoder(params):
    # omega_p = 0: w_ref = speed_cmd, the thesis's speed loop alone (eq. 3.59). The
    # encoder cannot change it: identical trajectories, bit for bit.
    a = DcMotorServo(params, position_bandwidth=0.0)
    b = DcMotorServo(params, position_bandwidth=0.0, encoder_counts=DC_ENCODER_COUNTS)
    for k in range(200):
        cmd = 1.0 if k > 10 else 0.0        # the thesis's 1 rad/s step
        assert a.step(math.pi / 2, cmd, 0.0, DT) == b.step(math.pi / 2, cmd, 0.0, DT)


def test_position_loop_settles_within_one_count_of_the_command():
    # Exact angle: the loop closes on the command (error < 1e-9 rad after 0.2 s at
    # omega_p = 100 rad/s). Encoder: it can only tell the command's count, so the
    # link ends within one count q of the command, and not on it (the command sits
    # 0.37 of a count from the nearest one).
    q = 2 * math.pi / DC_ENCODER_COUNTS
    cmd = math.pi / 2 + 10.37 * q
    exact = DcMotorServo(THESIS_DC_MOTOR)
    enc = DcMotorServo(THESIS_DC_MOTOR, encoder_counts=DC_ENCODER_COUNTS)
    for _ in range(300):
        ex, _ = exact.step(cmd, 0.0, 0.0, DT)
        en, _ = enc.step(cmd, 0.0, 0.0, DT)
    assert ex == pytest.approx(cmd, abs=1e-9)
    assert abs(en - cmd) <= q and abs(en - cmd) > 1e-6


def test_scenario_dc_motors_read_the_encoder():
    for kind in ("dc_thesis", "dc_datasheet"):
        a = make_actuator(kind, 1.2, (0.3, 2.8))
        assert a.encoder_counts == DC_ENCODER_COUNTS
        assert a.parameters()["supply_V"] == 12.0


@pytest.mark.parametrize("counts", [0, -5, 2.5, True])
def test_bad_encoder_counts_are_refused(counts):
    with pytest.raises(ValueError, match="encoder_counts"):
        DcMotorServo(THESIS_DC_MOTOR, encoder_counts=counts)


def test_supply_limit_holds_the_terminal_voltage_at_12_v():
    # A 20 rad/s jump on the datasheet set asks for n_bar * 20 = 126 V at t = 0:
    # clipped at the 12 V supply (the thesis's own 1 rad/s step starts at 1 V on its
    # set, 6.3 V on the datasheet's, never reaching it).
    m = DcMotorServo(DATASHEET_DC_MOTOR, position_bandwidth=0.0)
    v, sat = [], []
    for _ in range(20):
        m.step(math.pi / 2, 20.0, 0.0, 1e-4)
        v.append(m.voltage)
        sat.append(m.saturated)
    assert sat[0] and max(np.abs(v)) <= 12.0 + 1e-12
    # It leaves the limit once the speed has risen: 20 rad/s needs only 0.4 V steady.
    assert not sat[-1] and m.motor_speed == pytest.approx(20.0, rel=1e-3)
    m2 = DcMotorServo(DATASHEET_DC_MOTOR, position_bandwidth=0.0)
    m2.step(math.pi / 2, 20.0, 0.0, 1e-5)
    assert m2.saturated and m2.voltage == pytest.approx(12.0, abs=1e-12)


def _bump_body_acc(*overrides):
    from pathlib import Path

    from savgs_rig import runner
    from savgs_rig.scenario import load_scenario

    f = Path(__file__).resolve().parents[1] / "scenarios" / "thesis-bump-c1.yaml"
    scn, _, _ = load_scenario(f, ["model=linear", *overrides])
    _, tr, _ = runner.execute(scn)
    return float(np.sqrt(np.mean(tr.body_acc**2)))


def test_the_encoders_quantisation_costs_comfort_on_the_direct_drive():
    # N = 1: one count of 2048 is 0.18 deg of link, and the 100 rad/s position loop
    # chatters between counts. Measured on the shipped C1 bump (linear model): +4.5 %
    # improvement over passive with the exact angle, -3.1 % with 2048 counts, +4.3 %
    # with 16384. The test holds the cause, not the numbers: 2048 counts cost more than
    # 5 % of passive's rms, 8x finer counts come back within 1 %.
    passive = _bump_body_acc("controller.type=passive")
    exact = _bump_body_acc("controller.actuator=dc_thesis",
                           "controller.dc_encoder_counts_per_rev=null")
    coarse = _bump_body_acc("controller.actuator=dc_thesis")
    fine = _bump_body_acc("controller.actuator=dc_thesis",
                          "controller.dc_encoder_counts_per_rev=16384")
    assert coarse - exact > 0.05 * passive
    assert abs(fine - exact) < 0.01 * passive
