"""A realistic MG996R hobby servo: framed position commands, deadband, backlash.

Unlike the reduced servo (:mod:`savgs_rig.hardware.servo`, a continuous position loop
with speed feedforward), a hobby servo takes only a position: one pulse per frame,
which its own controller then chases on its potentiometer. This model keeps that:

1. Frames. The commanded angle is latched at the start of each frame (a new pulse
   every ``frame_period``, 20 ms at the standard 50 Hz) and held until the next: the
   target changes only on frame boundaries. The speed command is ignored.
2. Deadband. Inside ``|target - motor angle| <= deadband / 2`` the servo does not
   drive (the motor is off); outside it demands a speed ``loop_gain`` times the
   error. After a move the servo rests at the band's edge, so a command change
   smaller than the deadband back toward where it came from does not move it.
3. Torque-speed line. The demanded speed is clipped to the speeds the DC motor can
   deliver under the load torque (:meth:`ServoMG996R.speed_bounds`, the same line as
   the reduced servo's: no-load speed w0 falling to zero at the stall torque).
4. Backlash. The loop closes on the gear side (the motor angle); the link sits in a
   play of width ``backlash`` around it. The load torque presses the link on one
   flank (a positive load, which the servo must push against, on the lower flank:
   link = motor - backlash/2); with no load the link stays where it is until a flank
   takes it along (the play operator). Inertia is neglected (as in the reduced
   servo), so the link crosses the play within one step when the load reverses.

Integration over a control step dt: with the target held, the loop's mean speed
over the step is the exact one of the unconstrained proportional loop,
``(1 - exp(-K dt)) e / dt``, then clipped to the line; the angle moves by that mean
times dt. Friction is not modelled.

Every number below names its source: SPEC section 10 (the TowerPro datasheet values
it lists) or "assumption".
"""

from __future__ import annotations

import math

from savgs_rig.hardware.actuator_common import ActuatorLimits, end_stop
from savgs_rig.hardware.servo import MG996R_4V8, MG996R_6V, ServoMG996R

# SPEC section 10: a standard hobby-servo pulse every 20 ms (50 Hz).
MG996R_FRAME_PERIOD = 0.020                      # [s]
# Assumption (SPEC section 10 gives about 500-2500 us across the travel, "calibrate:
# servos differ"): 2000 us of pulse across 180 deg.
MG996R_PULSE_PER_RAD = 2000e-6 / math.pi         # [s/rad]
# SPEC section 10, TowerPro datasheet: dead band width 5 us of pulse (some versions
# print 1 us); at the calibration above 5 us is 0.45 deg of link rotation.
MG996R_DEADBAND_PULSE = 5e-6                     # [s]
MG996R_DEADBAND = MG996R_DEADBAND_PULSE / MG996R_PULSE_PER_RAD   # [rad] 0.45 deg
# Assumption: proportional gain of the servo's internal position loop [1/s]. Chosen
# so that a 60 deg no-load step, which runs at w0 and so cannot be shorter than the
# datasheet time (w0 is defined from it), comes within the deadband only a few per
# cent later: 0.175 s at 4.8 V (datasheet 0.17 s), 0.146 s at 6 V (0.14 s). The
# speed saturates for errors above w0/K = 1.8 deg (4.8 V).
MG996R_LOOP_GAIN = 200.0                         # [1/s]
# Assumption (SPEC section 10: "backlash of the order of a degree at the output, an
# assumption to state and vary, not a datasheet figure").
MG996R_BACKLASH = math.radians(1.0)              # [rad]

SUPPLIES = {"4.8V": MG996R_4V8, "6V": MG996R_6V}  # SPEC section 10 (TowerPro datasheet)

# The torque-speed line, one implementation: the reduced servo's (it reads only
# ``no_load_speed`` and ``stall_torque`` from the instance).
_speed_bounds = ServoMG996R.speed_bounds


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
    angle_range : (float, float) or None
        Link end stops [rad].
    start : float
        Initial link rotation [rad].
    """

    def __init__(self, supply: str = "4.8V", frame_period: float = MG996R_FRAME_PERIOD,
                 deadband: float = MG996R_DEADBAND, loop_gain: float = MG996R_LOOP_GAIN,
                 backlash: float = MG996R_BACKLASH,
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
        self.no_load_speed = float(line["no_load_speed"])
        self.stall_torque = float(line["stall_torque"])
        self.frame_period = float(frame_period)
        self.deadband = float(deadband)
        self.loop_gain = float(loop_gain)
        self.backlash = float(backlash)
        self.angle_range = None if angle_range is None else tuple(float(v) for v in angle_range)
        self.start = float(start)
        self.name = (f"mg996r-hobby-{supply} ({1e3 * frame_period:g} ms frames, "
                     f"deadband {math.degrees(deadband):.2f} deg, "
                     f"backlash {math.degrees(backlash):.2f} deg)")
        self.limits = ActuatorLimits(name=self.name, max_speed=self.no_load_speed,
                                     max_torque=self.stall_torque)
        self._dt = None
        self._e = 1.0
        self.reset()

    def reset(self, angle: float | None = None) -> None:
        """Link at rest at ``angle`` [rad] (default ``start``), target held there.

        The link starts on the lower flank of the play (gear angle = link +
        backlash/2): at the nominal static equilibrium the load torque is positive
        (+m_s g Gamma, :mod:`savgs_rig.hardware.actuator_common`).
        """
        self.angle = self.start if angle is None else float(angle)
        self.motor_angle = self.angle + 0.5 * self.backlash   # gear side, measured [rad]
        self.target = self.angle        # latched command [rad]
        self.speed = 0.0
        self.speed_limited = False
        self.at_stop = False
        self._clock = 0.0               # time since reset [s]
        self._next_frame = 0.0          # the first step takes a pulse
        self.time_in_deadband = 0.0     # time with the motor off inside the band [s]
        self.time_moving = 0.0          # time with the motor driving [s]

    def speed_bounds(self, load_torque: float) -> tuple[float, float]:
        """Slowest and fastest gear speed available under ``load_torque`` [rad/s]."""
        return _speed_bounds(self, load_torque)

    def step(self, angle_cmd: float, speed_cmd: float, load_torque: float,
             dt: float) -> tuple[float, float]:
        """Advance one control step; ``speed_cmd`` is ignored (positions only).

        Returns
        -------
        angle, speed : float
            Link rotation [rad] and mean link speed over the step [rad/s];
            ``speed_limited`` and ``at_stop`` are left as attributes.
        """
        if not (math.isfinite(angle_cmd) and math.isfinite(load_torque)):
            raise ValueError(f"{self.name}: commands must be finite; found angle "
                             f"{angle_cmd}, load torque {load_torque}")
        period = self.frame_period
        if self._clock >= self._next_frame - 1e-6 * period:   # a new pulse
            self.target = float(angle_cmd)
            while self._next_frame <= self._clock + 1e-6 * period:
                self._next_frame += period
        self._clock += dt
        if dt != self._dt:
            self._dt, self._e = dt, math.exp(-self.loop_gain * dt)
        err = self.target - self.motor_angle
        inside = abs(err) <= 0.5 * self.deadband
        demand = 0.0 if inside else (1.0 - self._e) * err / dt
        if inside:
            self.time_in_deadband += dt
        else:
            self.time_moving += dt
        lo, hi = self.speed_bounds(load_torque)
        limited = not (lo <= demand <= hi)
        mean = min(max(demand, lo), hi)
        motor, _, at_stop = end_stop(self.motor_angle + mean * dt, mean, self.angle_range)
        self.motor_angle = motor
        link = self._link_in_play(motor, load_torque)
        link, _, stop = end_stop(link, 0.0, self.angle_range)
        speed = (link - self.angle) / dt
        self.angle, self.speed = link, speed
        self.speed_limited, self.at_stop = limited, at_stop or stop
        return link, speed

    def _link_in_play(self, motor: float, load_torque: float) -> float:
        """Link angle in the play around the gear angle ``motor`` [rad]."""
        half = 0.5 * self.backlash
        if load_torque > 0.0:        # the strut pushes the link down: lower flank
            return motor - half
        if load_torque < 0.0:
            return motor + half
        return min(max(self.angle, motor - half), motor + half)   # play operator
