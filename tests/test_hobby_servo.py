"""The MG996R hobby-servo model (savgs_rig.hardware.hobby_servo) against its datasheet.

Sources: SPEC section 10 (TowerPro MG996R datasheet: 0.17 s / 60 deg at 4.8 V and
0.14 s at 6 V, stall 9.4 and 11 kgf cm, dead band 5 us, a pulse every 20 ms) and the
model's stated assumptions (2000 us / 180 deg calibration, 1 deg backlash).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from savgs_rig.control.link_drive import make_actuator
from savgs_rig.hardware.actuator_common import KGF_CM
from savgs_rig.hardware.hobby_servo import (
    MG996R_DEADBAND,
    MG996R_GEAR_FRICTION,
    MG996R_REFLECTED_INERTIA,
    HobbyServoMG996R,
    HobbyServoParameters,
)
from savgs_rig.scenario import ACTUATORS

DT = 1e-3


def _step_time(servo, target, dt=DT, t_max=1.0):
    """Time for the link to come within the deadband of ``target`` [s], no load."""
    for k in range(int(t_max / dt)):
        angle, _ = servo.step(target, 0.0, 0.0, dt)
        if abs(target - angle) <= 0.5 * servo.deadband + 1e-12:
            return (k + 1) * dt
    raise AssertionError("servo never reached the target")


@pytest.mark.parametrize("supply, datasheet_s", [("4.8V", 0.17), ("6V", 0.14)])
def test_60deg_no_load_step_takes_the_datasheet_time(supply, datasheet_s):
    # SPEC section 10: 0.17 s / 60 deg at 4.8 V, 0.14 s at 6 V; tolerance 10 %.
    servo = HobbyServoMG996R(supply=supply, backlash=0.0, start=0.0)
    t = _step_time(servo, math.radians(60.0))
    assert t == pytest.approx(datasheet_s, rel=0.10)
    assert t >= datasheet_s - DT          # no faster than the no-load speed allows


@pytest.mark.parametrize("supply, stall_kgf_cm", [("4.8V", 9.4), ("6V", 11.0)])
def test_speed_falls_along_the_line_to_zero_at_the_datasheet_stall(supply, stall_kgf_cm):
    # SPEC section 10: stall 9.4 kgf cm = 0.922 N m (4.8 V), 11 kgf cm (6 V). Far from
    # the target the loop saturates: the speed is the line's, w0 (1 - T / tau_s).
    stall = stall_kgf_cm * KGF_CM
    w0 = (math.pi / 3.0) / (0.17 if supply == "4.8V" else 0.14)
    for fraction in (0.0, 0.5, 1.0):
        # With the gears' friction (0.05 N m) and no inertia: the line's ends are set
        # so that the output, friction included, has the datasheet's two points.
        servo = HobbyServoMG996R(supply=supply, backlash=0.0, start=0.0,
                                 reflected_inertia=0.0)
        _, speed = servo.step(1.0, 0.0, fraction * stall, DT)
        assert speed == pytest.approx(w0 * (1.0 - fraction), rel=1e-9, abs=1e-12)
    assert servo.speed_limited


def test_command_changes_only_on_frame_boundaries():
    # SPEC section 10: a pulse every 20 ms. A command changed at every 1 ms step is
    # taken only at t = 0, 20, 40 ms: the target holds within each frame.
    servo = HobbyServoMG996R(backlash=0.0, start=0.0)
    latched = []
    for k in range(60):
        servo.step(math.radians(0.1 * k), 0.0, 0.0, DT)
        latched.append(servo.target)
    changes = [k for k in range(1, 60) if latched[k] != latched[k - 1]]
    assert changes == [20, 40]
    assert latched[20] == pytest.approx(math.radians(2.0), abs=1e-15)


def test_command_change_inside_the_deadband_does_not_move_it():
    # SPEC section 10: dead band 5 us = 0.45 deg at 2000 us / 180 deg (assumption).
    assert math.degrees(MG996R_DEADBAND) == pytest.approx(0.45, rel=1e-9)
    servo = HobbyServoMG996R(backlash=0.0, start=0.0, gear_friction=0.0,
                             reflected_inertia=0.0)
    for _ in range(100):                       # a move up, resting at the band's edge
        rest, _ = servo.step(math.radians(10.0), 0.0, 0.0, DT)
    # It stops in the step that enters the band: within one step's decay of the loop,
    # exp(-K dt) = 0.82, of the band's edge (tolerance 20 %).
    assert math.radians(10.0) - rest == pytest.approx(0.5 * MG996R_DEADBAND, rel=0.2)
    for _ in range(100):                       # back by 0.9 of the band: no motion
        angle, speed = servo.step(math.radians(10.0) - 0.9 * MG996R_DEADBAND, 0.0, 0.0, DT)
        assert angle == rest and speed == 0.0
    for _ in range(100):                       # just over the band: it moves
        angle, _ = servo.step(math.radians(10.0) - 1.2 * MG996R_DEADBAND, 0.0, 0.0, DT)
    assert angle < rest


@pytest.mark.parametrize("backlash_deg", [0.5, 1.0, 2.0])
def test_output_lags_a_reversal_by_the_backlash(backlash_deg):
    # Assumption (SPEC section 10: backlash of the order of a degree, to vary). No
    # load: after a reversal the gear crosses the play before the link moves, so at
    # rest the link sits a backlash above where the same command leaves it when
    # approached from below (deadband 0, so only the play separates the two).
    b = math.radians(backlash_deg)
    servo = HobbyServoMG996R(backlash=b, deadband=0.0, start=0.0, gear_friction=0.0,
                             reflected_inertia=0.0)
    target = math.radians(20.0)

    def settle(cmd):
        for _ in range(300):
            angle, _ = servo.step(cmd, 0.0, 0.0, DT)
        return angle

    from_below = settle(target)
    settle(0.0)
    assert settle(target) == pytest.approx(from_below, abs=1e-12)   # repeatable
    settle(math.radians(40.0))
    from_above = settle(target)
    assert from_above - from_below == pytest.approx(b, rel=1e-6)
    # The loop closed on the gear, at the command plus the trim (the gear's lead on the
    # loaded flank, backlash/2: the horn set on the loaded rig).
    assert servo.trim == pytest.approx(b / 2, rel=1e-12)
    assert servo.motor_angle == pytest.approx(target + servo.trim, abs=1e-9)
    # Reversing again (up), the gear moves up to a backlash before the link follows.
    assert settle(target + 0.9 * b) == pytest.approx(from_above, abs=1e-12)
    assert settle(target + 1.5 * b) > from_above


def test_load_presses_the_link_on_one_flank():
    # Inertia neglected: a positive load (strut pushing the link down) holds it a half
    # backlash below the gear, a negative one a half backlash above.
    b = math.radians(1.0)
    servo = HobbyServoMG996R(backlash=b, deadband=0.0, start=0.0)
    angle, _ = servo.step(0.0, 0.0, 0.03, DT)
    assert servo.motor_angle - angle == pytest.approx(0.5 * b, rel=1e-9)
    angle, _ = servo.step(0.0, 0.0, -0.03, DT)
    assert angle - servo.motor_angle == pytest.approx(0.5 * b, rel=1e-9)


def test_registered_as_a_scenario_actuator_and_ignores_the_speed_command():
    assert "mg996r" in ACTUATORS
    a = make_actuator("mg996r", math.pi / 2, (math.radians(20), math.radians(160)))
    b = make_actuator("mg996r", math.pi / 2, (math.radians(20), math.radians(160)))
    assert a.limits.max_torque == pytest.approx(9.4 * KGF_CM, rel=1e-12)
    for k in range(50):
        cmd = math.pi / 2 + 0.01 * k
        assert a.step(cmd, 5.0, 0.031, DT) == b.step(cmd, -5.0, 0.031, DT)
    a.reset(math.pi / 2)
    assert a.angle == math.pi / 2 and a.target == math.pi / 2


# --- boundaries and state (each kills a mutant mutmut left; notes/mutation-testing.md)

@pytest.mark.parametrize("kwargs", [{"supply": "12V"}, {"frame_period": 0.0},
                                    {"deadband": -1e-3}, {"loop_gain": 0.0},
                                    {"backlash": -1e-3}])
def test_bad_parameters_are_refused(kwargs):
    with pytest.raises(ValueError, match="hobby servo"):
        HobbyServoMG996R(**kwargs)


def test_zero_deadband_and_backlash_are_allowed_and_named():
    s = HobbyServoMG996R(deadband=0.0, backlash=0.0, frame_period=0.004)
    assert s.name == ("mg996r-hobby-4.8V (4 ms frames, deadband 0.00 deg, backlash 0.00 deg, "
                      "friction 0.05 N m, inertia 0.0009 kg m^2)")
    assert (s.limits.name, s.limits.max_speed, s.limits.max_torque) == \
        (s.name, pytest.approx(6.16, abs=0.01), pytest.approx(0.922, abs=1e-3))


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (1.0, math.inf)])
def test_non_finite_commands_are_refused(bad):
    s = HobbyServoMG996R()
    with pytest.raises(ValueError, match="finite"):
        s.step(bad[0], 0.0, bad[1], 1e-3)


def test_reset_puts_the_link_at_rest_on_the_lower_flank():
    s = HobbyServoMG996R(angle_range=(0.5, 2.5))
    assert s.angle_range == (0.5, 2.5)
    s.step(2.0, 0.0, 0.03, 1e-3)
    s.reset(1.0)
    b = s.backlash
    assert (s.angle, s.motor_angle, s.target, s.speed) == (1.0, 1.0 + 0.5 * b, 1.0, 0.0)
    assert s.speed_limited is False and s.at_stop is False
    s.reset()
    assert s.angle == s.start == math.pi / 2


def test_end_stops_hold_the_link_inside_its_range():
    s = HobbyServoMG996R(angle_range=(1.4, 1.7), backlash=0.0, deadband=0.0)
    for _ in range(400):
        angle, _ = s.step(2.5, 0.0, 0.03, 1e-3)
    assert angle == pytest.approx(1.7, abs=1e-12) and s.at_stop is True


def test_a_pulse_lands_exactly_on_each_frame_boundary():
    # The command is latched at t = 0, 20, 40 ms (a step at the boundary takes it):
    # with 1 ms steps, a command set at step 20 is latched there, not at step 21.
    s = HobbyServoMG996R(backlash=0.0, deadband=0.0)
    for _ in range(20):
        s.step(math.pi / 2, 0.0, 0.0, 1e-3)
    assert s.target == pytest.approx(math.pi / 2)
    s.step(math.pi / 2 + 0.1, 0.0, 0.0, 1e-3)  # step 20: t = 20 ms
    assert s.target == pytest.approx(math.pi / 2 + 0.1)


# --- gear friction and the rotor's inertia (issue 9; assumptions stated in the module)

W0_48 = (math.pi / 3.0) / 0.17        # SPEC section 10: 0.17 s / 60 deg at 4.8 V
TAU_48 = 9.4 * KGF_CM                 # SPEC section 10: 9.4 kgf cm at 4.8 V


def test_default_inertia_and_friction_are_the_stated_assumptions():
    # 0.1 g cm^2 rotor x the quoted 1:300 squared; 0.05 N m of gear friction.
    assert MG996R_REFLECTED_INERTIA == pytest.approx(1e-8 * 300.0**2, rel=1e-12)
    s = HobbyServoMG996R()
    assert s.reflected_inertia == MG996R_REFLECTED_INERTIA
    assert s.gear_friction == MG996R_GEAR_FRICTION == 0.05
    # Mechanical time constant J w0 / tau_s: 6.0 ms at 4.8 V.
    assert s.time_constant == pytest.approx(9e-4 * W0_48 / TAU_48, rel=1e-12)
    assert s.time_constant == pytest.approx(6.0e-3, abs=0.05e-3)


@pytest.mark.parametrize("load", [0.0, 0.3])
def test_acceleration_phase_of_a_step_is_the_first_order_closed_form(load):
    # Closed form: at full duty the output obeys J dw/dt = tau_s (1 - w / w_ss) ...
    # i.e. w(t) = w_ss (1 - exp(-t / tc)), theta(t) = w_ss (t - tc (1 - exp(-t / tc))),
    # tc = J w0 / tau_s, w_ss = w0 (1 - T / tau_s) the datasheet line's speed (friction
    # included by construction). Exact within the integration: tolerance 1e-9.
    s = HobbyServoMG996R(backlash=0.0, start=0.0)
    tc = s.time_constant
    w_ss = W0_48 * (1.0 - load / TAU_48)
    for k in range(1, 31):
        angle, _ = s.step(1.0, 0.0, load, DT)       # 57 deg away: saturated throughout
        t = k * DT
        assert s.motor_speed == pytest.approx(w_ss * (1.0 - math.exp(-t / tc)), rel=1e-9)
        assert angle == pytest.approx(w_ss * (t - tc * (1.0 - math.exp(-t / tc))), rel=1e-9)
    assert s.speed_limited


def test_inertia_lets_the_speed_rise_no_faster_than_the_torque_allows():
    # (torque available - load) / J: from rest the first sub-step's acceleration is
    # tau_s / J (the motor's full torque at w = 0 minus the friction, = the datasheet
    # stall torque). Against it, the inertia-free servo reaches the line at once.
    fast = HobbyServoMG996R(backlash=0.0, start=0.0, reflected_inertia=0.0)
    fast.step(1.0, 0.0, 0.0, DT)
    assert fast.motor_speed == pytest.approx(W0_48, rel=1e-12)
    slow = HobbyServoMG996R(backlash=0.0, start=0.0)
    slow.step(1.0, 0.0, 0.0, 1e-5)
    assert slow.motor_speed / 1e-5 == pytest.approx(TAU_48 / MG996R_REFLECTED_INERTIA,
                                                    rel=1e-3)


def _at_rest_in_the_deadband(**kw):
    s = HobbyServoMG996R(backlash=0.0, start=0.0, **kw)
    for _ in range(400):
        s.step(math.radians(10.0), 0.0, 0.0, DT)
    assert s.motor_speed == 0.0 and abs(s.target - s.motor_angle) <= 0.5 * s.deadband
    return s


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("inertia", [0.0, MG996R_REFLECTED_INERTIA])
def test_stalled_gear_train_holds_a_load_below_its_friction(sign, inertia):
    # Motor off in the deadband: a load of 0.9 T_f either way cannot turn the
    # stalled train (stiction); the output does not move at all.
    s = _at_rest_in_the_deadband(reflected_inertia=inertia)
    rest = s.motor_angle
    for _ in range(1000):
        s.step(math.radians(10.0), 0.0, sign * 0.9 * MG996R_GEAR_FRICTION, DT)
        assert s.motor_angle == rest and s.motor_speed == 0.0
    assert s.deadband_time == pytest.approx(DT, rel=1e-9)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_load_above_the_friction_back_drives_the_braked_motor(sign):
    # Motor off (terminals shorted, V = 0): the quasi-static back-driven speed is
    # -(T - T_f) w0 / tau_s (the line through the origin), until the output leaves
    # the deadband and the motor pushes back.
    s = _at_rest_in_the_deadband(reflected_inertia=0.0)
    load = sign * 2.0 * MG996R_GEAR_FRICTION
    before = s.motor_angle
    s.step(math.radians(10.0), 0.0, load, 1e-4)
    expected = -sign * MG996R_GEAR_FRICTION * W0_48 / TAU_48
    assert (s.motor_angle - before) / 1e-4 == pytest.approx(expected, rel=1e-9)
    for _ in range(300):
        s.step(math.radians(10.0), 0.0, load, DT)
    # It comes to rest just outside the band, where the loop's torque balances it.
    err = s.target - s.motor_angle
    assert sign * err > 0.5 * s.deadband
    assert s.deadband_time == 0.0


def test_friction_needs_a_minimum_error_to_move_the_unloaded_servo():
    # No deadband, no inertia: the duty K e / w_m must exceed T_f / tau_m, i.e. the
    # error must exceed T_f w0 / (tau_s K) = 0.096 deg (closed form of module note 3).
    e_min = MG996R_GEAR_FRICTION * W0_48 / (TAU_48 * 200.0)
    assert math.degrees(e_min) == pytest.approx(0.0955, abs=5e-4)
    for factor, moves in ((0.99, False), (1.01, True)):
        s = HobbyServoMG996R(backlash=0.0, deadband=0.0, reflected_inertia=0.0, start=0.0)
        s.step(factor * e_min, 0.0, 0.0, 1e-4)
        assert (s.motor_angle != 0.0) is moves
    # Just above it: speed K e - T_f w0 / tau_s (the droop friction leaves).
    s = HobbyServoMG996R(backlash=0.0, deadband=0.0, reflected_inertia=0.0, start=0.0)
    s.step(2.0 * e_min, 0.0, 0.0, 1e-5)
    assert s.motor_angle / 1e-5 == pytest.approx(200.0 * e_min, rel=1e-3)


def test_friction_stops_a_coasting_output_at_the_closed_form_time():
    # Motor off and braked, no load: J dw/dt = -(tau_s / w0) w - T_f. From w_start the
    # speed reaches zero at t0 = tc ln(1 + w_start tau_s / (w0 T_f)) and stays there.
    s = HobbyServoMG996R(backlash=0.0, deadband=math.radians(40.0), start=0.0)
    s.motor_speed = 2.0
    tc = s.time_constant
    w_inf = -MG996R_GEAR_FRICTION * W0_48 / TAU_48
    t0 = tc * math.log((w_inf - 2.0) / w_inf)
    travel = w_inf * t0 + (2.0 - w_inf) * tc * (1.0 - math.exp(-t0 / tc))
    for _ in range(100):
        s.step(0.0, 0.0, 0.0, DT)
    assert s.motor_speed == 0.0
    assert s.motor_angle == pytest.approx(travel, rel=1e-9)


def test_flank_and_deadband_time_are_reported():
    s = HobbyServoMG996R(backlash=math.radians(1.0))
    assert s.flank == -1
    # Commanded at the gear's angle (where the loop closes; the command is a link angle,
    # the gear goes to it plus the trim): the motor stays off.
    s.step(s.motor_angle - s.trim, 0.0, -0.03, DT)
    assert s.flank == 1
    s.step(s.motor_angle - s.trim, 0.0, 0.03, DT)
    assert s.flank == -1
    assert s.deadband_time == pytest.approx(DT, rel=1e-9)   # the motor never ran
    assert HobbyServoMG996R(backlash=0.0).flank == 0


@pytest.mark.parametrize("kwargs", [{"gear_friction": -0.01}, {"gear_friction": 0.922},
                                    {"reflected_inertia": -1e-4}])
def test_bad_friction_or_inertia_is_refused(kwargs):
    with pytest.raises(ValueError, match="gear_friction"):
        HobbyServoMG996R(**kwargs)


def test_parameters_record_what_was_run():
    p = HobbyServoParameters(supply="6V", frame_period=0.01, deadband=0.001, loop_gain=150.0,
                             backlash=0.002, gear_friction=0.02, reflected_inertia=1e-4)
    s = HobbyServoMG996R.from_parameters(p, angle_range=(0.5, 2.5), start=1.0)
    rec = s.parameters()
    assert rec == {"model": "mg996r", "supply": "6V",
                   "no_load_speed_rad_s": pytest.approx((math.pi / 3.0) / 0.14),
                   "stall_torque_N_m": pytest.approx(11.0 * KGF_CM),
                   "frame_period_s": 0.01, "deadband_rad": 0.001, "loop_gain_per_s": 150.0,
                   "backlash_rad": 0.002, "gear_friction_N_m": 0.02,
                   "reflected_inertia_kg_m2": 1e-4}
    assert s.angle == 1.0 and s.angle_range == (0.5, 2.5)


# --- boundaries of the friction/inertia integration and the frames (mutants left)

def test_small_loop_gains_and_friction_just_below_stall_are_accepted():
    assert HobbyServoMG996R(loop_gain=0.5).loop_gain == 0.5
    assert HobbyServoMG996R(gear_friction=0.999 * TAU_48).gear_friction < TAU_48
    with pytest.raises(ValueError, match="gear_friction"):
        HobbyServoMG996R(gear_friction=TAU_48)          # exactly the stall torque


@pytest.mark.parametrize("dt, gain, n", [(1e-3, 200.0, 4), (1e-4, 200.0, 1), (4e-3, 200.0, 16),
                                         (1e-3, 1000.0, 20), (1e-3, 100.0, 4)])
def test_sub_steps_are_at_most_a_quarter_millisecond_and_a_twentieth_of_the_loop(dt, gain, n):
    s = HobbyServoMG996R(loop_gain=gain)
    count, h, decay = s._substeps(dt)
    assert (count, h) == (n, pytest.approx(dt / n, rel=1e-15))
    assert decay == pytest.approx(math.exp(-h / s.time_constant), rel=1e-15)
    assert s._substeps(dt) is s._substeps(dt)           # computed once per dt


def test_reset_clears_the_clock_and_the_step_figures():
    s = HobbyServoMG996R()
    for _ in range(3):
        s.step(2.0, 0.0, 0.03, DT)
    assert s.clock == pytest.approx(3 * DT) and s.deadband_time == 0.0
    s.reset()
    assert s.clock == 0.0 and s.deadband_time == 0.0 and s.motor_speed == 0.0


def test_a_step_just_short_of_a_frame_boundary_takes_no_pulse():
    # Tolerance of the boundary test: 1e-6 of a frame (20 ns), not more: a step ending
    # 30 us before the boundary takes no pulse there.
    s = HobbyServoMG996R()
    s.step(1.0, 0.0, 0.0, 0.01997)                       # pulse at t = 0
    s.step(1.2, 0.0, 0.0, 1e-5)                          # t = 19.97 ms
    assert s.target == 1.0
    s.step(1.3, 0.0, 0.0, 2e-5)                          # t = 19.98 ms
    assert s.target == 1.0


def test_a_long_step_moves_the_next_frame_past_the_clock():
    # A step of 39.99 ms skips the pulse at 20 ms; the next is at 40 ms, not 60 ms.
    s = HobbyServoMG996R()
    s.step(1.0, 0.0, 0.0, 1e-3)                          # t = 0: pulse
    s.step(1.1, 0.0, 0.0, 0.03899)                       # t = 1 ms
    s.step(1.2, 0.0, 0.0, 2e-5)                          # t = 39.99 ms: pulse (20 ms due)
    assert s.target == 1.2
    s.step(1.3, 0.0, 0.0, 2e-5)                          # t = 40.01 ms: the 40 ms pulse
    assert s.target == 1.3


def test_flags_stay_false_for_a_small_move():
    s = HobbyServoMG996R(angle_range=(0.5, 2.5))
    s.step(s.motor_angle + 0.001, 0.0, 0.03, DT)
    assert s.speed_limited is False and s.at_stop is False


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_deadband_edges_belong_to_the_band(sign):
    # |error| == deadband / 2 exactly: the motor stays off (0.25 is exact in binary).
    s = HobbyServoMG996R(deadband=0.5, backlash=0.0, start=0.0)
    s.step(sign * 0.25, 0.0, 0.0, DT)
    assert s.motor_angle == 0.0 and s.deadband_time == pytest.approx(DT, rel=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_duty_is_clipped_at_full_supply_in_both_directions(sign):
    # An error of 1.5 w_m / K asks for 150 % duty: clipped, so the (inertia-free) speed
    # is the line's w0, flagged as limited, in either direction.
    s = HobbyServoMG996R(backlash=0.0, start=0.0, reflected_inertia=0.0)
    w_m = W0_48 * (TAU_48 + MG996R_GEAR_FRICTION) / TAU_48
    s.step(sign * 1.5 * w_m / 200.0, 0.0, 0.0, 1e-5)
    assert s.motor_angle / 1e-5 == pytest.approx(sign * W0_48, rel=1e-9)
    assert s.speed_limited is True


def test_acceleration_closed_form_downwards():
    # The first-order closed form as above, moving down (friction on the other side).
    s = HobbyServoMG996R(backlash=0.0, start=0.0)
    tc = s.time_constant
    for k in range(1, 21):
        angle, _ = s.step(-1.0, 0.0, 0.0, DT)
        t = k * DT
        assert angle == pytest.approx(-W0_48 * (t - tc * (1.0 - math.exp(-t / tc))), rel=1e-9)


def test_the_gear_stops_at_the_end_stop_with_the_link_off_it():
    # A positive load holds the link on the lower flank: the gear reaches the upper
    # stop, the link stays half a backlash below it, and the step reports the stop.
    b = math.radians(1.0)
    s = HobbyServoMG996R(angle_range=(1.4, 1.7), backlash=b)
    for _ in range(400):
        angle, _ = s.step(2.5, 0.0, 0.03, DT)
    assert s.motor_angle == pytest.approx(1.7, abs=1e-12) and s.motor_speed == 0.0
    assert angle == pytest.approx(1.7 - 0.5 * b, abs=1e-12)
    assert s.at_stop is True
    # A negative load puts the link on the upper flank: held at the stop itself.
    angle, _ = s.step(2.5, 0.0, -0.03, DT)
    assert angle == 1.7 and s.at_stop is True


def test_flank_in_the_play_with_no_load():
    # No load: the link stays where it is until a flank takes it along (the play
    # operator); the flank reported follows it. No deadband, friction or inertia, so
    # the gear goes where it is told (a command q puts the gear at q + trim).
    b = math.radians(1.0)
    s = HobbyServoMG996R(backlash=b, deadband=0.0, gear_friction=0.0, reflected_inertia=0.0,
                         frame_period=1e-3, start=0.0)
    for _ in range(50):
        s.step(s.motor_angle - s.trim, 0.0, 0.0, DT)
    assert s.flank == -1 and s.angle == pytest.approx(s.motor_angle - 0.5 * b)
    for _ in range(100):                                 # gear down by 0.3 b: in the play
        s.step(0.2 * b - s.trim, 0.0, 0.0, DT)
    assert s.flank == 0 and s.angle == pytest.approx(0.0, abs=1e-12)
    for _ in range(100):                                 # gear down by 2 b: upper flank
        s.step(-2.0 * b - s.trim, 0.0, 0.0, DT)
    assert s.flank == 1 and s.angle == pytest.approx(s.motor_angle + 0.5 * b)


def test_no_backlash_has_no_flank():
    s = HobbyServoMG996R(backlash=0.0)
    s.step(s.angle, 0.0, 0.03, DT)
    assert s.flank == 0 and s.angle == s.motor_angle


def test_without_friction_the_servo_is_linear_through_its_reversals():
    """With no gear friction, deadband or backlash and errors inside the loop's linear
    range (|K e / w_m| < 1: e < w_0/K = 31 mrad here), the servo with its rotor
    inertia is a linear system: its response to the sum of two command sequences is
    the sum of the responses (superposition, to rounding). The gear's speed reverses
    many times on these sines; a friction stop at a speed zero crossing (friction 0:
    there is none to stop it) would break it."""
    def response(cmds):
        s = HobbyServoMG996R(deadband=0.0, backlash=0.0, gear_friction=0.0,
                             frame_period=DT, start=0.0)
        out = []
        for c in cmds:
            angle, _ = s.step(c, 0.0, 0.0, DT)
            out.append(angle)
        return np.array(out)

    k = np.arange(400)
    a = 0.008 * np.sin(2 * np.pi * k * DT * 7.0)
    b = 0.006 * np.sin(2 * np.pi * k * DT * 19.0 + 0.3)
    ra, rb, rab = response(a), response(b), response(a + b)
    assert np.max(np.abs(np.diff(np.sign(np.diff(ra))))) > 0      # it does reverse
    assert np.max(np.abs(rab - ra - rb)) < 1e-12 * max(1.0, np.max(np.abs(rab)))
