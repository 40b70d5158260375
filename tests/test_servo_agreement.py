"""The two implementations of the MG996R agree: the rig's physical servo
(``sim/rig/link_servo.py`` + the board ``hardware.servo_mechanics.ServoElectronics``) and
the linear model's Python servo (``hardware.hobby_servo.HobbyServoMG996R``), driven
open loop by the same pulses on the same load; and the MPC reads the same link state
from both.

What the comparison sees: the link angle and the link's mean speed over each 1 ms
(the speed is what the body feels, through the strut's damper). The pulses are a
smooth link-angle demand (3 deg at 1.5 Hz plus 1 deg at 7 Hz: the MPC's link on the
C1 bump moves 3 deg rms at 0.5 rad/s rms) which the board latches at its frames; the
load is the C1 rig's static holding torque 0.031 N m (``hardware.link_load``) with a
+-0.004 N m swing at 3 Hz, the link on its lower flank throughout.

Measured (notes/hardware-servo.md, "Fast frames"): the angles agree at the rig's
0.5 ms step (0.012 deg rms at 250 Hz frames, 0.015 deg at 50 Hz); the 1 ms speeds do
not (0.17 / 0.18 rad/s rms of 0.66 / 0.73): the flank contact (a MuJoCo limit at
2 steps) opens for a whole step now and then although the load presses on it, and the
light output side (1e-5 kg m^2) falls free under 0.031 N m for 0.5 ms, 1.55 rad/s.
That is the step's, not a second physics: at 0.125 ms the speeds agree to 2 % / 4 %
of their rms.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.control import mpc_link
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R
from savgs_rig.hardware.servo_mechanics import ServoElectronics, mg996r_mechanics
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig.link_servo import servo_bench_spec

DT = 5e-4            # the rig's physics step [s] (the shipped scenarios' timestep_s)
CONTROL = 1e-3       # the board's comparison and the Python servo's step [s]
DURATION = 2.0       # [s]


def demand(t):
    """The link-angle demand [rad] at ``t`` [s] (about the start)."""
    return math.radians(3.0) * np.sin(2 * np.pi * 1.5 * t) \
        + math.radians(1.0) * np.sin(2 * np.pi * 7.0 * t)


def load(t):
    """The load torque the servo must supply [N m] (positive: the strut pushes the link
    down, the link on the lower flank)."""
    return 0.031 + 0.004 * np.sin(2 * np.pi * 3.0 * t)


def python_servo(params: dict, frame: float):
    """Link angle [rad] at each control instant and mean speed over each step [rad/s]."""
    s = HobbyServoMG996R(frame_period=frame, start=0.0, **params)
    n = int(round(DURATION / CONTROL))
    t = np.arange(n) * CONTROL
    ang = np.empty(n + 1)
    ang[0] = 0.0
    for k in range(n):
        ang[k + 1], _ = s.step(float(demand(t[k])), 0.0, float(load(t[k])), CONTROL)
    return ang, np.diff(ang) / CONTROL


def rig_servo(params: dict, frame: float, timestep: float = DT, **mech_overrides):
    """The same on the physical servo alone (``servo_bench_spec``), trimmed as on the
    rig (``servo_command``: the pulse for link angle q takes the gear to q + half the
    play, the loaded flank)."""
    mech = mg996r_mechanics(frame_period=frame, **params, **mech_overrides)
    m = servo_bench_spec(mech, timestep).compile()
    d = mujoco.MjData(m)
    gear_q = m.jnt_qposadr[m.joint("servo_gear").id]
    link_q = m.jnt_qposadr[m.joint("link").id]
    servo, load_act = m.actuator("link_servo").id, m.actuator("link_load").id
    trim = max(0.5 * mech.backlash, 1e-6) * (1.0 + 1e-4)
    d.qpos[gear_q] = trim
    d.ctrl[servo] = trim
    board = ServoElectronics(mech.frame_period, mech.deadband, start=trim)
    per = int(round(CONTROL / timestep))
    n = int(round(DURATION / CONTROL))
    ang = np.empty(n + 1)
    ang[0] = 0.0
    for k in range(n):
        t = k * CONTROL
        target, on = board.step(t, float(demand(t)) + trim, d.qpos[gear_q])
        d.ctrl[servo] = target
        m.actuator_gainprm[servo, 0] = mech.kp if on else 0.0
        m.actuator_biasprm[servo, 1] = -mech.kp if on else 0.0
        d.ctrl[load_act] = -float(load(t))      # the strut's torque on the link, +q
        mujoco.mj_step(m, d, per)
        ang[k + 1] = d.qpos[link_q]
    return ang, np.diff(ang) / CONTROL


def rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


# The breakdown's fast-frame row (one frame per 4 ms QP step, no deadband, backlash or
# friction) and the shipped servo (50 Hz, every realism).
FAST = (0.004, dict(deadband=0.0, backlash=0.0, gear_friction=0.0))
SHIPPED = (0.020, {})


@pytest.mark.parametrize("frame, params", [FAST, SHIPPED], ids=["250Hz", "50Hz"])
def test_the_two_servos_turn_the_link_through_the_same_angles(frame, params):
    # At the rig's 0.5 ms step: measured 0.0119 deg rms (250 Hz) and 0.0147 deg
    # (50 Hz, with the flanks' contact compliance and the board's comparison at the
    # control instants against the Python servo's sub-steps). Bar: a tenth of the
    # deadband, 0.045 deg (SPEC section 10: 5 us, 0.45 deg).
    py_a, _ = python_servo(params, frame)
    rig_a, _ = rig_servo(params, frame)
    assert rms(np.degrees(rig_a - py_a)) < 0.045


@pytest.mark.parametrize("frame, params", [FAST, SHIPPED], ids=["250Hz", "50Hz"])
def test_at_a_fine_step_the_two_servos_move_the_link_at_the_same_speed(frame, params):
    # At 0.125 ms: 1 ms mean speed differs by 0.0130 rad/s rms (250 Hz) and 0.0286
    # (50 Hz) of the Python servo's 0.66 / 0.73 rad/s rms. Bar: 5 % of that rms. At
    # the rig's 0.5 ms the same is 0.171 / 0.180 rad/s (26 % / 25 %: the flank
    # contact's spurious openings, module notes).
    py_a, py_v = python_servo(params, frame)
    _, rig_v = rig_servo(params, frame, timestep=1.25e-4)
    assert rms(rig_v - py_v) < 0.05 * rms(py_v)


def test_the_rigs_servo_converges_on_the_python_servo_as_its_step_shrinks():
    # The speed difference at 0.5 ms is the step's: measured 0.171, 0.051, 0.013
    # rad/s rms at 0.5, 0.25, 0.125 ms (fast frames), falling by more than half per
    # halving of the step.
    frame, params = FAST
    _, py_v = python_servo(params, frame)
    errors = [rms(rig_servo(params, frame, timestep=h)[1] - py_v)
              for h in (5e-4, 2.5e-4, 1.25e-4)]
    assert errors[1] < 0.5 * errors[0] and errors[2] < 0.5 * errors[1]


def test_the_mpc_on_the_rig_reads_the_servos_link_angle_not_its_own_last_pulse(monkeypatch):
    # On the linear model the MPC's link state is the Python servo's link angle; on
    # the rig it was the drive's last pulse (the physical servo's ServoPulse passes
    # the pulse through as the "angle reached"), which a servo reaches within a 20 ms
    # frame but not within a 4 ms one: C1 preview at 250 Hz frames (the breakdown's
    # fast row) gave -307 % on the rig against +72 % linear. Now the rig's measured
    # link angle (LinkDrive.observe_link). Bar: 1e-12 rad (the same sensor row).
    seen = []
    command = mpc_link.MpcLink.command

    def spy(self, x, angle, step_index, torque=None):
        seen.append((step_index, angle))
        return command(self, x, angle, step_index, torque)

    monkeypatch.setattr(mpc_link.MpcLink, "command", spy)
    scn, _, _ = load_scenario("scenarios/bump-c1-preview.yaml", [
        "duration_s=0.4", "controller.servo.frame_rate_hz=250",
        "controller.servo.deadband_us=0", "controller.servo.backlash_deg=0",
        "controller.servo.gear_friction_N_m=0", "controller.mpc.on_overrun=count"])
    _, trace, _ = runner.execute(scn)
    per = int(round(scn.control_dt / (trace.t[1] - trace.t[0])))
    steps = np.array([k for k, _ in seen])
    read = np.array([a for _, a in seen])
    link = trace.link_angle[steps * per]
    assert len(seen) == 100
    assert np.max(np.abs(read - link)) < 1e-12
    # the pulses are not the link: the servo lags them (the old read-back's error)
    assert np.max(np.abs(trace.link_angle_cmd[steps * per] - link)) > 1e-4
