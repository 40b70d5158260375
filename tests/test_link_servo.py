"""The MG996R as a physical servo in MuJoCo (``sim/rig/link_servo.py``).

Sources: SPEC section 10 (TowerPro MG996R datasheet: 0.17 s / 60 deg at 4.8 V,
0.14 s at 6 V, stall 9.4 / 11 kgf cm, a pulse every 20 ms, dead band 5 us) and the
assumptions named in ``hardware/hobby_servo.py`` and ``hardware/servo_mechanics.py``
(1 deg backlash, 0.05 N m gear friction, 9e-4 kg m^2 reflected inertia, the output
side's 1e-5 kg m^2).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from savgs_rig.hardware.actuator_common import KGF_CM
from savgs_rig.hardware.servo_mechanics import ServoElectronics, mg996r_mechanics
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import equilibrium as eqm
from savgs_rig.sim.rig.link_servo import flank_torque, servo_bench_spec
from savgs_rig.sim.rig.servo_command import place_gear
from savgs_rig.vehicle.configuration import CONFIGURATIONS

DT = 5e-4            # the rig's physics step [s]
CONTROL_STEPS = 2    # the board's comparison every 1 ms


class Bench:
    """The servo alone (``servo_bench_spec``) with its board run every 1 ms."""

    def __init__(self, mech, start: float = 0.0):
        self.mech = mech
        self.m = servo_bench_spec(mech, DT).compile()
        self.d = mujoco.MjData(self.m)
        self.gear_q = self.m.jnt_qposadr[self.m.joint("servo_gear").id]
        self.link_q = self.m.jnt_qposadr[self.m.joint("link").id]
        self.servo = self.m.actuator("link_servo").id
        self.load = self.m.actuator("link_load").id
        self.d.qpos[self.gear_q] = self.d.qpos[self.link_q] = start
        self.board = ServoElectronics(mech.frame_period, mech.deadband, start)
        self.k = 0

    def run(self, command: float, seconds: float, load: float = 0.0, until=None):
        """Step ``seconds`` with ``command`` [rad] and a load torque along +q [N m];
        returns the time [s] at which ``until(bench)`` first held (or None)."""
        m, d, mech = self.m, self.d, self.mech
        d.ctrl[self.load] = load
        for _ in range(int(round(seconds / DT))):
            if self.k % CONTROL_STEPS == 0:
                target, on = self.board.step(self.k * DT, command, d.qpos[self.gear_q])
                d.ctrl[self.servo] = target
                m.actuator_gainprm[self.servo, 0] = mech.kp if on else 0.0
                m.actuator_biasprm[self.servo, 1] = -mech.kp if on else 0.0
            mujoco.mj_step(m, d)
            self.k += 1
            if until is not None and until(self):
                return self.k * DT
        return None

    @property
    def gear(self) -> float:
        return float(self.d.qpos[self.gear_q])

    @property
    def link(self) -> float:
        return float(self.d.qpos[self.link_q])

    @property
    def gear_speed(self) -> float:
        return float(self.d.qvel[self.m.jnt_dofadr[self.m.joint("servo_gear").id]])


@pytest.mark.parametrize("supply, datasheet_s", [("4.8V", 0.17), ("6V", 0.14)])
def test_60deg_no_load_step_takes_the_datasheet_time(supply, datasheet_s):
    # SPEC section 10: 0.17 s / 60 deg at 4.8 V, 0.14 s at 6 V; tolerance 10 % (the
    # Python model's test). Measured: see notes/hardware-servo.md (the inertia's 6 ms
    # run-up and the loop's approach).
    mech = mg996r_mechanics(supply)
    bench = Bench(mech)
    target = math.radians(60.0)
    t = bench.run(target, 1.0, until=lambda b: abs(target - b.gear) <= 0.5 * mech.deadband)
    assert t == pytest.approx(datasheet_s, rel=0.10)
    assert t >= datasheet_s        # never faster than the no-load speed w0 allows


@pytest.mark.parametrize("supply, stall_kgf_cm", [("4.8V", 9.4), ("6V", 11.0)])
def test_the_speed_falls_along_the_line_to_zero_at_the_stall_torque(supply, stall_kgf_cm):
    # SPEC section 10: stall 9.4 / 11 kgf cm. Far from its target the servo runs on
    # the motor's line T_m (1 - w / w_m) less the gear friction T_f, with T_m = T_s +
    # T_f (hobby_servo's construction): at the output, under a load L, the steady
    # speed is the datasheet's w0 (1 - L / T_s). Two loads give the line; its zero is
    # the stall torque at the link: T_s within 0.5 %.
    mech = mg996r_mechanics(supply)
    stall = stall_kgf_cm * KGF_CM
    speeds = []
    loads = (0.25 * stall, 0.75 * stall)
    for load in loads:
        bench = Bench(mech)
        bench.run(10.0, 0.15, load=-load)          # command far ahead: saturated
        speeds.append(bench.gear_speed)
        assert bench.gear_speed == pytest.approx(mech.no_load_speed * (1.0 - load / stall),
                                                 rel=0.01)
    slope = (speeds[1] - speeds[0]) / (loads[1] - loads[0])
    zero = loads[0] - speeds[0] / slope
    assert zero == pytest.approx(stall, rel=0.005)


def test_the_link_crosses_the_backlash_when_the_load_reverses():
    # servo_mechanics: 1 deg of play (MG996R_BACKLASH, an assumption after SPEC
    # section 10). The gear holds its target; a load of +-0.05 N m presses the link on
    # one flank then the other: link - gear goes from +0.5 to -0.5 deg, plus the
    # flank contact's compliance (MuJoCo's limit softness at 2 dt on the link side's
    # inertia: measured 0.031 deg under 0.05 N m, a mesh stiffness of ~90 N m/rad;
    # tolerance 0.04 deg per flank).
    mech = mg996r_mechanics()
    bench = Bench(mech)
    bench.run(0.0, 0.2, load=0.05)
    up = bench.link - bench.gear
    bench.run(0.0, 0.2, load=-0.05)
    down = bench.link - bench.gear
    assert math.degrees(up) == pytest.approx(0.5, abs=0.04)
    assert math.degrees(down) == pytest.approx(-0.5, abs=0.04)
    assert math.degrees(up - down) == pytest.approx(math.degrees(mech.backlash), abs=0.08)
    assert up > 0.5 * mech.backlash and down < -0.5 * mech.backlash   # pressed into it


def test_inside_the_deadband_the_motor_is_off_and_commands_wait_for_a_frame():
    # SPEC section 10: a pulse every 20 ms; dead band 5 us = 0.45 deg (hobby_servo).
    board = ServoElectronics(0.020, math.radians(0.45), start=0.0)
    assert board.step(0.0, math.radians(0.2), 0.0) == (math.radians(0.2), False)
    assert board.step(0.010, 1.0, 0.0) == (math.radians(0.2), False)   # held in the frame
    target, on = board.step(0.020, 1.0, 0.0)
    assert target == 1.0 and on


@pytest.fixture(scope="module")
def rig_at_rest():
    cfg = CONFIGURATIONS["C1"]
    mech = mg996r_mechanics()
    rig = mb.build_rig(cfg, exciter="cam", link_servo=mech)
    return rig, eqm.settle(rig)


def test_the_rig_servo_holds_the_static_load_on_its_flank(rig_at_rest):
    # Sign and size of the reported torque: held at rest (target set so the voltage
    # loop carries the static load), the servo's flank torque on the link is the
    # torque that holds the link at the equilibrium (Equilibrium.link_torque, from
    # the strut force through the link's Jacobian), within 1 %; the link does not
    # move more than 0.05 deg from where the lock held it.
    rig, eq = rig_at_rest
    m = rig.model
    d = eqm.new_data(rig)
    d.qpos[:] = eq.qpos
    place_gear(rig, d, eq.link_torque)
    d.eq_active[rig.id(mujoco.mjtObj.mjOBJ_EQUALITY, "link_lock")] = 0
    a = rig.id(mujoco.mjtObj.mjOBJ_ACTUATOR, "link_servo")
    d.ctrl[a] += eq.link_torque / rig.link_servo.kp
    for _ in range(400):
        for j in ("cam_hinge",):
            d.qpos[rig.qadr[j]] = 0.0
            d.qvel[rig.dof[j]] = 0.0
        mujoco.mj_step(m, d)
    s = rig.sensors
    torque = flank_torque(d.sensordata[s["servo_flank_force"]],
                          d.sensordata[s["servo_play"]])[0]
    assert eq.link_torque > 0.0
    assert torque == pytest.approx(eq.link_torque, rel=0.01)
    assert abs(math.degrees(d.qpos[rig.qadr["link_hinge"]] - eq.qpos[rig.qadr["link_hinge"]])) \
        < 0.05


def test_an_mg996r_run_on_the_rig_drives_the_link_through_the_servo():
    # The runner picks the physical servo for controller.actuator=mg996r on the rig:
    # the wishbone loop stays under its 1 um bar (checks.LOOP_BROKEN is the run's
    # failure level), the reported torque is the flank's (about the static holding
    # torque, 0.031 N m on C1, within the stall torque) and the link moves on the
    # bump (it starts after 3 s: until the start transient was removed, a 1.5 s run
    # passed on the link's fall through the play at t = 0 alone).
    from savgs_rig import runner
    from savgs_rig.paths import REPO_ROOT
    from savgs_rig.scenario import load_scenario

    scn, _, _ = load_scenario(REPO_ROOT / "scenarios" / "thesis-bump-c1.yaml",
                              ["controller.actuator=mg996r", "duration_s=4.0"])
    _, trace, _ = runner.execute(scn)
    dg = trace.rig_diagnostics
    assert dg.link_control == "physical servo"
    assert float(np.max(trace.series["loop_residual"])) < 1e-6
    assert 0.02 < float(np.median(trace.link_torque)) < 0.05
    assert float(np.max(np.abs(trace.link_torque))) < mg996r_mechanics().stall_torque
    assert float(np.ptp(trace.link_angle)) > math.radians(0.5)


def test_the_small_error_loop_is_the_second_order_system_of_its_parameters():
    # Closed form: for errors below the saturation the gear obeys J s^2 + (T_s/w0) s +
    # kp = 0 (kv = 0), kp = 200 T_s/w0: damping ratio zeta = 0.456 with the 9e-4 kg m^2
    # reflected inertia, so a step overshoots by exp(-pi zeta / sqrt(1 - zeta^2)) =
    # 20.0 %. Measured at the rig's 0.5 ms step (no deadband, no gear friction, so
    # the loop is linear): 20.6 %; tolerance 1.5 points. It settles on the target.
    mech = mg996r_mechanics(deadband=0.0, gear_friction=0.0)
    zeta = mech.damping_ratio
    assert zeta == pytest.approx(0.456, abs=0.001)
    bench = Bench(mech)
    step = math.radians(0.5)
    peak = [0.0]

    def track(b):
        peak[0] = max(peak[0], b.gear)
        return False

    bench.run(step, 0.3, until=track)
    overshoot = peak[0] / step - 1.0
    assert overshoot == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2)),
                                      abs=0.015)
    assert bench.gear == pytest.approx(step, abs=1e-6)


def test_the_rigs_servo_reports_its_deadband_time_and_flanks(tmp_path):
    """The physical servo's figures come from its board's control calls: the shipped
    realistic bump (scenarios/bump-c1.yaml) keeps the demand inside the deadband, so
    the motor is off nearly the whole run (the board counts it per call: a whole
    number of 4 ms control periods), and the load keeps the link on one flank (no
    reversal, no time in the play)."""
    from savgs_rig import runner
    from savgs_rig.paths import REPO_ROOT
    from savgs_rig.scenario import load_scenario

    scn, _, _ = load_scenario(REPO_ROOT / "scenarios" / "bump-c1.yaml", ["duration_s=2.0"])
    setup, trace, _ = runner.execute(scn)
    link = trace.diagnostics["link"]
    dt = scn.control_dt                     # the scenario's 4 ms
    calls = round(scn.duration_s / dt) + 1
    off = link["time_in_deadband_s"]
    assert 0.9 * scn.duration_s <= off <= calls * dt
    assert abs(off / dt - round(off / dt)) < 1e-6
    assert link["backlash_reversals"] == 0 and link["time_in_play_s"] == 0.0
    assert "servo_calls" not in trace.diagnostics


def test_the_held_link_starts_at_rest_as_the_locked_link_does():
    """At t = 0 the rig's servo holds the link where the passive rig's lock held it:
    the shipped realistic bump (scenarios/bump-c1.yaml) keeps its demand inside the
    deadband, so before the bump (it starts after 3 s) nothing may move. Reference:
    the passive rig at its equilibrium, whose body acceleration is 0 over the same
    0.5 s. Before the trim and the flank preload (servo_command.py) the first frame
    re-centred the gear on the command and the link fell through half the 1 deg play
    (0.48 deg, rms body acceleration 0.058 m/s^2 over 0.5 s: 2.8 of the 3.4 points
    this design lost to passive). Tolerances: the gear's creep, 0.001 deg in 0.1 s
    measured, is far under 0.02 deg; 1e-3 m/s^2 is 2 % of the bump's rms."""
    from savgs_rig import runner
    from savgs_rig.paths import REPO_ROOT
    from savgs_rig.scenario import load_scenario

    scn, _, _ = load_scenario(REPO_ROOT / "scenarios" / "bump-c1.yaml", ["duration_s=0.5"])
    _, trace, _ = runner.execute(scn)
    nominal = CONFIGURATIONS["C1"].nominal_link
    assert float(np.max(np.abs(trace.link_angle - nominal))) < math.radians(0.02)
    assert float(np.sqrt(np.mean(trace.body_acc ** 2))) < 1e-3
