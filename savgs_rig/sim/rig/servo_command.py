"""The control call of a link on the physical servo: what the servo's board does.

Like :class:`~savgs_rig.sim.rig.feedback.LinkCommand` it measures, asks the
controller and checks its answer, but instead of imposing the link's speed it does
what the MG996R's electronics do (:class:`~savgs_rig.hardware.servo_mechanics.
ServoElectronics`): latch the commanded position at frame boundaries, switch the
motor off inside the deadband, and write the actuator's target (``ctrl``). The link
then moves under the servo's torque, the strut's load and its own inertia
(``link_servo.py``); nothing runs in Python between control instants.
"""

from __future__ import annotations

import mujoco

from savgs_rig.hardware.servo_mechanics import ServoElectronics
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig.feedback import Controller, LinkCommand, Measurement, hinge_target
from savgs_rig.sim.rig.layout import link_angle

# place_gear's start past the flank, as a share of the half play (see there).
FLANK_PRELOAD = 1e-4


def place_gear(rig: mb.Rig, d: mujoco.MjData, holding_torque: float) -> None:
    """Put the gear on the flank that carries the static load (``d.qpos`` in place).

    ``holding_torque`` [N m, along +d] is what the servo must apply to hold the link
    (``Equilibrium.link_torque``): positive, the gear is ahead of the link by half the
    play (the link on its lower flank), as :class:`hardware.hobby_servo.
    HobbyServoMG996R` starts; the target is latched there. The gear goes 1e-4 of the
    half play past the flank so that the play's limit is active at t = 0 (placed
    exactly on it, the first forward pass left the link free: body acceleration
    -0.58 m/s^2 at t = 0 on bump-c1, where the locked link gives 0).
    """
    half = 0.5 * rig.link_servo.backlash
    link = float(d.qpos[rig.qadr["link_hinge"]])
    gear = link + (half if holding_torque >= 0.0 else -half) * (1.0 + FLANK_PRELOAD)
    d.qpos[rig.qadr["servo_gear"]] = gear
    d.qvel[rig.dof["servo_gear"]] = 0.0
    d.ctrl[rig.id(mujoco.mjtObj.mjOBJ_ACTUATOR, "link_servo")] = gear


class ServoCommand(LinkCommand):
    """The control call on a physically driven link: ``LinkCommand`` (its link unlock,
    command record and clip count) with the servo's board in place of the imposed
    hinge speed.

    Parameters
    ----------
    rig : Rig
        Built with ``link_servo``.
    d : MjData
    controller : Controller
        Its angle is the servo's pulse (the block's filtered command: the rig's
        controller passes it through, ``RigController(physical_servo=True)``).
    measurement : Measurement
    n_samples : int
    """

    def __init__(self, rig: mb.Rig, d: mujoco.MjData, controller: Controller,
                 measurement: Measurement, n_samples: int):
        if rig.link_servo is None:
            raise ValueError("ServoCommand needs a rig built with link_servo")
        self.motor_on_calls = [0, 0]        # calls with the motor on, all calls
        # Per control call: the motor off in the deadband (1) or driving (0), and the
        # link's flank in the play after the call's latch (-1 lower, +1 upper, 0 in it):
        # the actuator's figures (hardware.actuator_figures) from the rig.
        self.motor_off: list[int] = []
        self.flank: list[int] = []
        super().__init__(rig, d, controller, measurement, n_samples)

    def _control_call(self, rig: mb.Rig, d: mujoco.MjData, controller: Controller,
                      measurement: Measurement):
        cfg, commands, clipped, on_calls = rig.cfg, self.commands, self._clipped, \
            self.motor_on_calls
        update, measure = controller.update, measurement.measure
        mech = rig.link_servo
        m = rig.model
        a = rig.id(mujoco.mjtObj.mjOBJ_ACTUATOR, "link_servo")
        gain, bias = m.actuator_gainprm[a], m.actuator_biasprm[a]
        kp, kv = mech.kp, mech.velocity_gain
        qpos, ctrl, sensors = d.qpos, d.ctrl, d.sensordata
        gear_q = rig.qadr["servo_gear"]
        link_q = rig.qadr["link_hinge"]
        # On a flank: the play (q_link - q_gear, link_servo.py's servo_play tendon)
        # within 10 % of its half-width of a limit (the flank contact gives a little).
        on_flank = 0.9 * 0.5 * mech.backlash
        motor_off, flank = self.motor_off, self.flank
        lo, hi = m.jnt_range[rig.id(mujoco.mjtObj.mjOBJ_JOINT, "link_hinge")]
        board = ServoElectronics(mech.frame_period, mech.deadband,
                                 start=float(qpos[gear_q]))
        # The servo's trim (an assumption: the horn is set on the loaded rig): the
        # pulse for link angle q is q + trim, trim = the gear's lead over the link as
        # :func:`place_gear` left it (+-half the play, the loaded flank), so that the
        # link rests at its commanded angle under the static load. Without it the first
        # latched frame re-centred the gear on the command and the link fell through
        # half the play at t = 0 (0.48 deg on bump-c1: a start-up transient, 2.8 of the
        # 3.4 points the held link lost to passive).
        trim = float(qpos[gear_q] - qpos[link_q])

        def apply(t: float, sample: int) -> None:
            """Control at time ``t`` [s], recording the command at sample ``sample``."""
            target = hinge_target(cfg, float(update(t, measure(sensors))), t, lo, hi, clipped)
            latched, on = board.step(t, target + trim, qpos[gear_q])
            ctrl[a] = latched
            # Motor off: no drive voltage (the back-EMF damping stays: the bridge
            # shorts the motor, an assumption).
            gain[0] = kp if on else 0.0
            bias[1] = -kp if on else 0.0
            bias[2] = -kv if on else 0.0
            on_calls[0] += on
            on_calls[1] += 1
            motor_off.append(0 if on else 1)
            rel = qpos[link_q] - qpos[gear_q]
            flank.append(-1 if rel <= -on_flank else (1 if rel >= on_flank else 0))
            commands[sample] = link_angle(cfg, target)

        return apply


class ServoPulse:
    """The link drive's actuator when the rig carries the physical servo: it passes
    the SAVGS block's filtered angle on as the servo's pulse (the servo's own dynamics
    are the rig's), keeping the Python model's ``limits`` and ``name``. The angle its
    :meth:`step` returns is that pulse, not the link's: the rig's controller gives the
    drive the measured link (``LinkDrive.observe_link``) before each step.

    Parameters
    ----------
    model : object
        The Python actuator model it stands in for (``hardware.hobby_servo``).
    mech : ServoMechanics
    """

    def __init__(self, model, mech):
        self.limits = model.limits
        self.name = mech.name
        self.mech = mech
        self.angle_range = getattr(model, "angle_range", None)

    def parameters(self) -> dict:
        """The physical servo's parameters as run (SI units; ``ServoMechanics``)."""
        import dataclasses

        return {k: v for k, v in dataclasses.asdict(self.mech).items() if v is not None}

    def step(self, angle_cmd: float, speed_cmd: float, load_torque: float, dt: float):
        """The pulse: the commanded angle [rad] (and its speed [rad/s], unused)."""
        return angle_cmd, speed_cmd

    def reset(self, angle: float | None = None) -> None:
        """Nothing to reset (the servo's state is the rig's)."""
