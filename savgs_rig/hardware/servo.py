"""The reduced MG996R hobby servo (``controller.actuator: servo_ideal``, the default).

Rate- and torque-limited first-order position servo on a DC-motor torque-speed
line, no electrical or inertial state. Reference tracking and the step call:
:mod:`savgs_rig.hardware.actuator_common`.
"""

from __future__ import annotations

import math

from savgs_rig.elementwise import clamp, pick
from savgs_rig.hardware.actuator_common import KGF_CM, ActuatorLimits, end_stop

# TowerPro MG996R at 4.8 V (maker's table): operating speed 0.17 s/60 deg, stall
# torque 9.4 kgf cm (at 6 V: 0.14 s/60 deg and 11 kgf cm). The 4.8 V figures are the
# conservative pair, taken as the no-load speed and the stall torque of the line.
MG996R_4V8 = {"no_load_speed": (math.pi / 3.0) / 0.17,   # 6.16 rad/s
              "stall_torque": 9.4 * KGF_CM,               # 0.922 N m
              "voltage": 4.8}
MG996R_6V = {"no_load_speed": (math.pi / 3.0) / 0.14,    # 7.48 rad/s
             "stall_torque": 11.0 * KGF_CM,               # 1.079 N m
             "voltage": 6.0}
# The two supplies by the names a scenario gives them (``controller.servo.supply``).
SUPPLIES = {"4.8V": MG996R_4V8, "6V": MG996R_6V}

# Position-loop bandwidth of the reduced servo [rad/s] (6.4 Hz): a hobby servo's
# small-signal position bandwidth is a few hertz; with speed feedforward it only
# sets how fast tracking errors (after saturation) decay.
MG996R_POSITION_BANDWIDTH = 40.0


class ServoMG996R:
    """Reduced hobby-servo model: position loop, speed limit on a torque-speed line.

    Parameters
    ----------
    no_load_speed : float
        Speed with no load w0 [rad/s] (default 6.16, MG996R at 4.8 V).
    stall_torque : float
        Torque at zero speed tau_s [N m] (default 0.922, MG996R at 4.8 V).
    position_bandwidth : float
        First-order position loop omega_p [rad/s].
    angle_range : (float, float) or None
        Link end stops [rad].
    start : float
        Initial link rotation [rad].
    name : str
        Reported model name.

    Notes
    -----
    The speed available in a direction falls linearly with the torque the servo
    must deliver in that direction, as on a DC motor's torque-speed line, and is
    capped at w0 when the load helps (the gear train and the servo's own loop do
    not let it run away)::

        w_max+ = w0 min(1, 1 - T/tau_s),   w_max- = -w0 min(1, 1 + T/tau_s)

    with T the load torque along +rotation. A load beyond stall back-drives the
    link along the line. Inertia and the electrical state are neglected (the
    MG996R's motor time constants are milliseconds, the SAVGS block's are above
    50 ms). The mean speed over the step is clipped to the line and the angle
    integrated with it.
    """

    def __init__(self, no_load_speed: float = MG996R_4V8["no_load_speed"],
                 stall_torque: float = MG996R_4V8["stall_torque"],
                 position_bandwidth: float = MG996R_POSITION_BANDWIDTH,
                 angle_range: tuple[float, float] | None = None,
                 start: float = math.pi / 2, name: str = "mg996r-4.8V"):
        if not (no_load_speed > 0.0 and stall_torque > 0.0 and position_bandwidth >= 0.0):
            raise ValueError(f"servo needs no_load_speed > 0 [rad/s], stall_torque > 0 "
                             f"[N m], position_bandwidth >= 0 [rad/s]; found "
                             f"{no_load_speed}, {stall_torque}, {position_bandwidth}")
        self.no_load_speed = float(no_load_speed)
        self.stall_torque = float(stall_torque)
        self.position_bandwidth = float(position_bandwidth)
        self.angle_range = None if angle_range is None else tuple(float(v) for v in angle_range)
        self.start = float(start)
        self.name = name
        self.limits = ActuatorLimits(name=name, max_speed=self.no_load_speed,
                                     max_torque=self.stall_torque)
        self._dt = None
        self._e = 1.0
        self.reset()

    def reset(self, angle: float | None = None) -> None:
        """Link at rest at ``angle`` [rad] (default ``start``)."""
        self.angle = self.start if angle is None else float(angle)
        self.speed = 0.0
        self.speed_limited = False
        self.at_stop = False

    def parameters(self) -> dict:
        """The parameters as run, SI units in the keys (for the summary's link block)."""
        return {"model": "servo_ideal", "no_load_speed_rad_s": self.no_load_speed,
                "stall_torque_N_m": self.stall_torque,
                "position_bandwidth_rad_s": self.position_bandwidth}

    def speed_bounds(self, load_torque: float) -> tuple[float, float]:
        """Slowest and fastest link speed available under ``load_torque`` [rad/s]."""
        return speed_bounds(self.no_load_speed, self.stall_torque, load_torque, pick)

    def step(self, angle_cmd: float, speed_cmd: float, load_torque: float,
             dt: float) -> tuple[float, float]:
        """Advance one control step; see the module notes for the arguments.

        Returns
        -------
        angle, speed : float
            Link rotation [rad] and speed [rad/s] at the end of the step;
            ``speed_limited`` and ``at_stop`` are left as attributes.
        """
        if not (math.isfinite(angle_cmd) and math.isfinite(speed_cmd)
                and math.isfinite(load_torque)):
            raise ValueError(f"{self.name}: commands must be finite; found angle "
                             f"{angle_cmd}, speed {speed_cmd}, load torque {load_torque}")
        if dt != self._dt:
            self._dt, self._e = dt, math.exp(-self.position_bandwidth * dt)
        th, end, limited, at_stop = servo_step(
            self.angle, angle_cmd, speed_cmd, load_torque, dt, self._e,
            self.no_load_speed, self.stall_torque, self.position_bandwidth,
            self.angle_range, pick, clamp)
        self.angle, self.speed = th, end
        self.speed_limited, self.at_stop = limited, at_stop
        return th, end


def speed_bounds(no_load_speed, stall_torque, load_torque, pick):
    """Slowest and fastest link speed [rad/s] on the torque-speed line (class notes)
    under ``load_torque`` [N m]: floats, or arrays with ``elementwise.pick_arrays``."""
    w0 = no_load_speed
    tau = load_torque / stall_torque
    up, down = 1.0 - tau, 1.0 + tau
    hi = w0 * pick(up < 1.0, up, 1.0)            # w0 min(1, 1 - T/tau_s)
    lo = -w0 * pick(down < 1.0, down, 1.0)
    # Beyond twice stall: back-driven along the line.
    cross = lo > hi
    both = pick(tau > 0.0, hi, lo)
    return pick(cross, both, lo), pick(cross, both, hi)


def servo_step(angle, angle_cmd, speed_cmd, load_torque, dt, e, no_load_speed,
               stall_torque, position_bandwidth, angle_range, pick, clamp):
    """One control step of the reduced servo (:class:`ServoMG996R`, its notes) from
    link rotation ``angle`` [rad]; ``e`` = exp(-position_bandwidth dt).

    The servo's one implementation: floats with ``elementwise.pick``/``clamp`` (one
    run), or arrays of many runs with ``pick_arrays``/``clamp_arrays`` (identical
    results, ``savgs_rig.elementwise``).

    Returns
    -------
    tuple
        (angle [rad], speed [rad/s], speed_limited, at_stop) at the step's end.
    """
    err = angle_cmd - speed_cmd * dt - angle           # error at the ramp's start
    mean = (angle_cmd - e * err - angle) / dt
    end = speed_cmd + position_bandwidth * e * err     # speed at the step's end
    lo, hi = speed_bounds(no_load_speed, stall_torque, load_torque, pick)
    over, under = mean > hi, mean < lo
    end = pick(over, hi, pick(under, lo, clamp(end, lo, hi)))
    mean = clamp(mean, lo, hi)
    th, end, at_stop = end_stop(angle + mean * dt, end, angle_range, pick)
    return th, end, over | under, at_stop
