"""A realistic MG996R hobby servo: framed position commands, deadband, backlash,
gear friction and the rotor's inertia.

Unlike the reduced servo (:mod:`savgs_rig.hardware.servo`, ``servo_ideal``: a
continuous position loop with speed feedforward), a hobby servo takes only a
position: one pulse per frame, which its own controller then chases on its
potentiometer. This model keeps that:

1. Frames. The commanded angle is latched at the start of each frame (a new pulse
   every ``frame_period``, 20 ms at the standard 50 Hz) and held until the next: the
   target changes only on frame boundaries. The speed command is ignored.
2. Deadband. Inside ``|target - motor angle| <= deadband / 2`` the motor is off
   (its terminals shorted: it brakes, V = 0); outside it the drive is proportional,
   duty ``u = loop_gain * error / w_m`` clipped to +-1 (full supply).
3. Motor and gear train. At the output the motor delivers
   ``tau_m (u - w / w_m)`` (a DC motor at duty u on its torque-speed line, reflected
   through the gears); the gears lose a Coulomb friction torque ``T_f`` against the
   motion, and hold the output still (stiction) while ``|tau_m u - T| <= T_f``, T the
   load torque. The line's two ends are set so that the output, friction included,
   reproduces the datasheet: ``tau_m = tau_s + T_f`` and
   ``w_m = w0 (tau_s + T_f) / tau_s`` give stall torque tau_s at zero speed and the
   no-load speed w0 (SPEC section 10); in the driving quadrant the output's line is
   then exactly the datasheet's, friction shows where the load helps the motion and
   when the motor is off: a load below ``T_f`` cannot back-drive the stalled train.
4. Inertia. The rotor's inertia as seen at the output, ``J = J_rotor N^2`` (the link's
   own, a 5 mm link of a few grams, is some 1e-8 kg m^2 and neglected), limits the
   acceleration: ``J dw/dt = tau_m (u - w/w_m) - T - T_f sign(w)``. With J = 0 the
   speed is the quasi-static one, ``w = (tau_m u - T -+ T_f) / (tau_s / w0)`` (the
   same integration with a zero time constant).
5. Backlash. The loop closes on the gear side (the motor angle); the link sits in a
   play of width ``backlash`` around it. The load torque presses the link on one
   flank (a positive load, which the servo must push against, on the lower flank:
   link = motor - backlash/2); with no load the link stays where it is until a flank
   takes it along (the play operator). The link is massless, so it crosses the play
   within the step in which the load reverses (``flank`` records the flank).

Integration over a control step dt: sub-steps of at most :data:`MAX_SUBSTEP` (and
0.05 / loop_gain), the duty held over each; within a sub-step the speed equation
is linear and is integrated exactly (time constant ``J w0 / tau_s``), stopping at
zero speed when friction would reverse it; from rest, friction opposes the motion
the drive would start, so a drive within +-T_f leaves it at rest (stiction).

Every number below names its source: SPEC section 10 (the TowerPro datasheet values
it lists), a quoted figure, or "assumption".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from savgs_rig.hardware.actuator_common import ActuatorLimits, end_stop
from savgs_rig.hardware.servo import SUPPLIES

# SPEC section 10: a standard hobby-servo pulse every 20 ms (50 Hz).
MG996R_FRAME_PERIOD = 0.020                      # [s]
# Assumption (SPEC section 10 gives about 500-2500 us across the travel, "calibrate:
# servos differ"): 2000 us of pulse across 180 deg.
MG996R_PULSE_PER_RAD = 2000e-6 / math.pi         # [s/rad]
# SPEC section 10, TowerPro datasheet: dead band width 5 us of pulse (some versions
# print 1 us); at the calibration above 5 us is 0.45 deg of link rotation.
MG996R_DEADBAND_PULSE = 5e-6                     # [s]
MG996R_DEADBAND = MG996R_DEADBAND_PULSE / MG996R_PULSE_PER_RAD   # [rad] 0.45 deg
# Assumption: proportional gain of the servo's internal position loop [1/s] (speed
# per unit error at small errors, no load). Chosen so that a 60 deg no-load step,
# which runs at w0 and so cannot be shorter than the datasheet time (w0 is defined
# from it), comes within the deadband only a few per cent later (the test measures
# it, with the inertia and friction below). The speed saturates for errors above
# w0/K = 1.8 deg (4.8 V).
MG996R_LOOP_GAIN = 200.0                         # [1/s]
# Assumption (SPEC section 10: "backlash of the order of a degree at the output, an
# assumption to state and vary, not a datasheet figure").
MG996R_BACKLASH = math.radians(1.0)              # [rad]
# Quoted, not a datasheet figure: the MG996R's gear train is often quoted as about
# 1:300 (motor turns per output turn) in teardowns and shop listings.
MG996R_GEAR_RATIO = 300.0                        # [-]
# Assumption: rotor inertia of the servo's small (~20 mm) DC motor, 0.1 g cm^2, the
# low end of the 0.1-1 g cm^2 such motors' catalogues give. Reflected through the
# quoted 1:300 it is 9e-4 kg m^2 at the output, a mechanical time constant
# J w0 / tau_s of 6 ms at 4.8 V. The 60 deg no-load step then takes 0.176 s at 4.8 V
# and 0.147 s at 6 V (+3.5 % / +5 % on the datasheet's 0.17 / 0.14 s, which include
# the acceleration); a rotor of 0.3 g cm^2 (18 ms) takes 0.188 / 0.159 s (+10.6 % /
# +13.6 %), outside the 10 % window, so the low end is taken.
MG996R_ROTOR_INERTIA = 1.0e-8                    # [kg m^2]
MG996R_REFLECTED_INERTIA = MG996R_ROTOR_INERTIA * MG996R_GEAR_RATIO**2   # [kg m^2]
# Assumption: Coulomb friction of the gear train at the output, 0.05 N m (about
# 0.5 kgf cm, 5 % of the 4.8 V stall torque; no datasheet figure). Of the order a
# metal-gear servo needs to be turned by hand when unpowered; above the SAVGS link's
# load (static 0.031 N m, peaks 0.032-0.042 N m on the shipped bumps), so the
# stalled train holds the link when the motor is off in the deadband.
MG996R_GEAR_FRICTION = 0.05                      # [N m]
# Longest internal sub-step [s] (the servo's own loop runs far faster than any
# control period; 0.25 ms resolves the 6 ms mechanical time constant and K = 200).
MAX_SUBSTEP = 2.5e-4


def substeps(dt: float, loop_gain: float) -> tuple[int, float]:
    """(count, length [s]) of the servo's internal sub-steps of a step ``dt`` [s]: at
    most :data:`MAX_SUBSTEP` and 0.05 / ``loop_gain`` [1/s] long (the QP's
    ``servo_torque`` model uses the same)."""
    n = max(1, math.ceil(dt / min(MAX_SUBSTEP, 0.05 / loop_gain) - 1e-9))
    return n, dt / n


@dataclass(frozen=True)
class HobbyServoParameters:
    """The hobby servo's parameters, as a scenario sets them (SI units).

    Attributes
    ----------
    supply : str
        ``"4.8V"`` or ``"6V"``: the datasheet's no-load speed and stall torque.
    frame_period : float
        Time between command pulses [s].
    deadband : float
        Full width of the deadband at the link [rad].
    loop_gain : float
        Proportional gain of the internal position loop [1/s].
    backlash : float
        Play between the gear train and the link [rad].
    gear_friction : float
        Coulomb friction of the gear train at the output [N m].
    reflected_inertia : float
        Rotor inertia as seen at the output, J_rotor N^2 [kg m^2].
    """

    supply: str = "4.8V"
    frame_period: float = MG996R_FRAME_PERIOD
    deadband: float = MG996R_DEADBAND
    loop_gain: float = MG996R_LOOP_GAIN
    backlash: float = MG996R_BACKLASH
    gear_friction: float = MG996R_GEAR_FRICTION
    reflected_inertia: float = MG996R_REFLECTED_INERTIA


class HobbyServoMG996R:
    """MG996R hobby servo taking framed position commands; see the module notes.

    Parameters
    ----------
    supply : str
        ``"4.8V"`` or ``"6V"``: the datasheet's no-load speed and stall torque
        (SPEC section 10).
    frame_period : float
        Time between command pulses [s] (20 ms: 50 Hz).
    deadband : float
        Full width of the deadband at the link [rad] (0.45 deg: 5 us).
    loop_gain : float
        Proportional gain of the internal position loop [1/s].
    backlash : float
        Play between the gear train and the link [rad] (1 deg); 0 for none.
    gear_friction : float
        Coulomb friction of the gear train at the output [N m] (0.05); 0 for none.
    reflected_inertia : float
        Rotor inertia at the output [kg m^2] (9e-4); 0: quasi-static speed.
    angle_range : (float, float) or None
        Link end stops [rad].
    start : float
        Initial link rotation [rad].
    """

    def __init__(self, supply: str = "4.8V", frame_period: float = MG996R_FRAME_PERIOD,
                 deadband: float = MG996R_DEADBAND, loop_gain: float = MG996R_LOOP_GAIN,
                 backlash: float = MG996R_BACKLASH,
                 gear_friction: float = MG996R_GEAR_FRICTION,
                 reflected_inertia: float = MG996R_REFLECTED_INERTIA,
                 angle_range: tuple[float, float] | None = None,
                 start: float = math.pi / 2):
        if supply not in SUPPLIES:
            raise ValueError(f"hobby servo supply must be one of {sorted(SUPPLIES)}; "
                             f"found {supply!r}")
        if not (frame_period > 0.0 and deadband >= 0.0 and loop_gain > 0.0
                and backlash >= 0.0):
            raise ValueError(f"hobby servo needs frame_period > 0 [s], deadband >= 0 "
                             f"[rad], loop_gain > 0 [1/s], backlash >= 0 [rad]; found "
                             f"{frame_period}, {deadband}, {loop_gain}, {backlash}")
        line = SUPPLIES[supply]
        self.supply = supply
        self.no_load_speed = float(line["no_load_speed"])
        self.stall_torque = float(line["stall_torque"])
        if not (0.0 <= gear_friction < self.stall_torque and reflected_inertia >= 0.0):
            raise ValueError(f"hobby servo needs 0 <= gear_friction < stall torque "
                             f"{self.stall_torque:.3f} [N m] and reflected_inertia >= 0 "
                             f"[kg m^2]; found {gear_friction}, {reflected_inertia}")
        self.frame_period = float(frame_period)
        self.deadband = float(deadband)
        self.loop_gain = float(loop_gain)
        self.backlash = float(backlash)
        self.gear_friction = float(gear_friction)
        self.reflected_inertia = float(reflected_inertia)
        tau_s, w0 = self.stall_torque, self.no_load_speed
        # The motor's line at the output, before the gears' friction (module notes 3).
        self._tau_m = tau_s + self.gear_friction                 # [N m]
        self._w_m = w0 * self._tau_m / tau_s                     # [rad/s]
        self._slope = tau_s / w0                                 # [N m s/rad]
        self.time_constant = self.reflected_inertia / self._slope   # [s]
        self.angle_range = None if angle_range is None else tuple(float(v) for v in angle_range)
        self.start = float(start)
        self.name = (f"mg996r-hobby-{supply} ({1e3 * frame_period:g} ms frames, "
                     f"deadband {math.degrees(deadband):.2f} deg, "
                     f"backlash {math.degrees(backlash):.2f} deg, "
                     f"friction {gear_friction:g} N m, inertia {reflected_inertia:g} kg m^2)")
        self.limits = ActuatorLimits(name=self.name, max_speed=self.no_load_speed,
                                     max_torque=self.stall_torque)
        self._subs: dict[float, tuple[int, float, float]] = {}
        self.reset()

    @classmethod
    def from_parameters(cls, p: HobbyServoParameters,
                        angle_range: tuple[float, float] | None = None,
                        start: float = math.pi / 2) -> HobbyServoMG996R:
        """The servo of parameter set ``p`` (a scenario's ``controller.servo``)."""
        return cls(supply=p.supply, frame_period=p.frame_period, deadband=p.deadband,
                   loop_gain=p.loop_gain, backlash=p.backlash,
                   gear_friction=p.gear_friction, reflected_inertia=p.reflected_inertia,
                   angle_range=angle_range, start=start)

    def parameters(self) -> dict:
        """The parameters as run, SI units in the keys (for the summary's link block)."""
        return {"model": "mg996r", "supply": self.supply,
                "no_load_speed_rad_s": self.no_load_speed,
                "stall_torque_N_m": self.stall_torque,
                "frame_period_s": self.frame_period, "deadband_rad": self.deadband,
                "loop_gain_per_s": self.loop_gain, "backlash_rad": self.backlash,
                "gear_friction_N_m": self.gear_friction,
                "reflected_inertia_kg_m2": self.reflected_inertia}

    def reset(self, angle: float | None = None) -> None:
        """Link at rest at ``angle`` [rad] (default ``start``), target held there.

        The link starts on the lower flank of the play (gear angle = link +
        backlash/2): at the nominal static equilibrium the load torque is positive
        (+m_s g Gamma, :mod:`savgs_rig.hardware.actuator_common`).
        """
        self.angle = self.start if angle is None else float(angle)
        self.motor_angle = self.angle + 0.5 * self.backlash   # gear side, measured [rad]
        self.motor_speed = 0.0          # gear speed at the output [rad/s]
        # The servo's trim, an assumption: the horn is set on the loaded rig, so that the
        # pulse for link angle q drives the gear to q + trim, trim = the gear's lead over
        # the link on the flank the static load holds (+backlash/2; the rig's physical
        # servo takes the same trim: sim/rig/servo_command.py). Without it the first
        # pulse re-centres the gear by half the play and the link falls through it.
        self.trim = 0.5 * self.backlash
        self.target = self.angle        # latched command: a link angle [rad]
        self.speed = 0.0
        self.speed_limited = False
        self.at_stop = False
        self.deadband_time = 0.0        # time of the last step with the motor off [s]
        self.flank = -1 if self.backlash > 0.0 else 0   # -1 lower, +1 upper, 0 in play
        self.clock = 0.0                # time since reset [s]
        self._next_frame = 0.0          # the first step takes a pulse

    def _substeps(self, dt: float) -> tuple[int, float, float]:
        """(count, length [s], exp(-h / time constant)) of the sub-steps of ``dt``."""
        sub = self._subs.get(dt)
        if sub is None:
            n, h = substeps(dt, self.loop_gain)
            tc = self.time_constant
            sub = self._subs[dt] = (n, h, math.exp(-h / tc) if tc > 0.0 else 0.0)
        return sub

    def step(self, angle_cmd: float, speed_cmd: float, load_torque: float,
             dt: float) -> tuple[float, float]:
        """Advance one control step; ``speed_cmd`` is ignored (positions only).

        Returns
        -------
        angle, speed : float
            Link rotation [rad] and mean link speed over the step [rad/s];
            ``speed_limited`` (full duty in some sub-step), ``at_stop``,
            ``deadband_time`` [s] and ``flank`` are left as attributes.
        """
        if not (math.isfinite(angle_cmd) and math.isfinite(load_torque)):
            raise ValueError(f"{self.name}: commands must be finite; found angle "
                             f"{angle_cmd}, load torque {load_torque}")
        period = self.frame_period
        if self.clock >= self._next_frame - 1e-6 * period:   # a new pulse
            self.target = float(angle_cmd)
            while self._next_frame <= self.clock + 1e-6 * period:
                self._next_frame += period
        self.clock += dt
        n, h, decay = self._substeps(dt)
        tc = self.time_constant
        half_band = 0.5 * self.deadband
        gain = self.loop_gain / self._w_m
        tau_m, slope, fric = self._tau_m, self._slope, self.gear_friction
        target, th, w = self.target + self.trim, self.motor_angle, self.motor_speed
        rng = self.angle_range
        limited = stop = False
        off_time = 0.0
        for _ in range(n):
            err = target - th
            if -half_band <= err <= half_band:
                u = 0.0
                off_time += h
            else:
                u = gain * err
                if u > 1.0:
                    u, limited = 1.0, True
                elif u < -1.0:
                    u, limited = -1.0, True
            drive = tau_m * u - load_torque      # torque on the gears but friction [N m]
            # Friction opposes the motion, or the motion the drive would start.
            s = 1.0 if (w if w != 0.0 else drive) > 0.0 else -1.0
            w_inf = (drive - s * fric) / slope   # the speed it tends to [rad/s]
            w_end = w_inf + (w - w_inf) * decay
            if fric > 0.0 and w_end * s < 0.0:
                # Friction stops it inside the sub-step (and holds it: from rest with
                # |drive| <= T_f, w_inf opposes s and the stop is at once, r = 1).
                # Without friction nothing holds it: the speed passes through zero.
                r = w_inf / (w_inf - w)          # exp(-t0 / tc) at the stop
                th += w_inf * (-tc * math.log(r)) + (w - w_inf) * tc * (1.0 - r)
                w = 0.0
            else:
                th += w_inf * h + (w - w_inf) * tc * (1.0 - decay)
                w = w_end
            if rng is not None:
                th, w, hit = end_stop(th, w, rng)
                stop = stop or hit
        self.motor_angle, self.motor_speed = th, w
        link = self._link_in_play(th, load_torque)
        link, _, hit = end_stop(link, 0.0, rng)
        speed = (link - self.angle) / dt
        self.angle, self.speed = link, speed
        self.speed_limited, self.at_stop = limited, stop or hit
        self.deadband_time = off_time
        return link, speed

    def _link_in_play(self, motor: float, load_torque: float) -> float:
        """Link angle in the play around the gear angle ``motor`` [rad]; sets ``flank``."""
        half = 0.5 * self.backlash
        if half == 0.0:
            self.flank = 0
            return motor
        if load_torque > 0.0:        # the strut pushes the link down: lower flank
            self.flank = -1
            return motor - half
        if load_torque < 0.0:
            self.flank = 1
            return motor + half
        link = min(max(self.angle, motor - half), motor + half)   # play operator
        self.flank = -1 if link == motor - half else (1 if link == motor + half else 0)
        return link
