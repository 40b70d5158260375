"""The MG996R as a physical servo on the rig: its mechanical numbers and its electronics.

The rig (``sim/rig/link_servo.py``) builds the servo as MuJoCo bodies: a gear/rotor
body on the link hinge's axis carrying the motor's reflected inertia (joint
armature), the back-EMF as joint damping, gear friction as joint ``frictionloss``,
the link in a play of ``backlash`` around it, and an actuator that is the servo's
voltage loop. Its torque on the gear is

    T = clip(kp (target - q) - kv dq, -T_s, T_s) - (T_s / w0) dq

which, saturated, is the DC motor's torque-speed line T_s (1 - dq / w0) (no-load
speed w0, stall torque T_s: SPEC section 10, ``hardware.servo.MG996R_4V8`` /
``MG996R_6V``), and for small errors a proportional speed loop of gain
kp / (T_s / w0) = ``MG996R_LOOP_GAIN`` (200 1/s), the Python model's
(``hardware.hobby_servo``).

:class:`ServoElectronics` is what the servo's board does, run at the rig's control
instants: it latches the commanded position at the start of each frame (20 ms) and
switches the motor off inside the deadband. Every new physical number here names
its source; the ones no datasheet gives are marked "assumption".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from savgs_rig.hardware.hobby_servo import SUPPLIES, HobbyServoParameters

# The servo's parameters (supply, frames, deadband, loop gain, backlash, gear
# friction, reflected inertia J_rotor N^2) are hobby_servo's (the scenario's
# controller.servo); the two below exist only on the rig.

# Assumption, partly numerical: the inertia on the link's side of the play (output
# gear and shaft, horn). Physically about 1e-6 kg m^2 (a few grams of metal gear and
# horn within ~1 cm); 1e-5 is used, the smallest the rig's 0.5 ms step resolves
# (measured on the C1 bump with the servo, notes/hardware-servo.md: with 1e-6 the
# link chatters between the flanks of the play, body acceleration rms 0.40 m/s^2
# against 0.087 at 1e-5; the printed link alone, 3e-8, does not even settle).
MG996R_OUTPUT_INERTIA = 1.0e-5                   # [kg m^2]
# Assumption: no extra velocity feedback in the voltage loop (kv = 0): the small-
# error loop is then exactly the Python model's proportional speed loop.
MG996R_VELOCITY_GAIN = 0.0                       # [N m s/rad]
# A backlash of zero is built as this play [rad], far inside the flanks' contact
# compliance (0.03 deg under 0.05 N m): MuJoCo's limit needs a range.
MIN_PLAY = 1e-6
# Below this reflected inertia [kg m^2] the gear (a 6 ms time constant at 9e-4)
# is not resolved by the rig's step: refused (the Python model's quasi-static J = 0
# has no rig counterpart). At it (67 us) it is not resolved at 0.5 ms either
# (notes/hardware-servo.md, "Fast frames": C1 preview -89 % at 0.5 ms, +2.5 % at
# 0.125 ms).
MIN_REFLECTED_INERTIA = 1e-5


@dataclass(frozen=True)
class ServoMechanics:
    """The physical servo's parameters, at the output shaft.

    Attributes
    ----------
    stall_torque : float
        T_s [N m] at the output, friction included (the actuator's force range is
        +-(T_s + gear_friction), :attr:`motor_torque`).
    no_load_speed : float
        w0 [rad/s].
    reflected_inertia : float
        Rotor inertia times gear ratio squared [kg m^2] (the rotor joint's armature).
    output_inertia : float
        Inertia on the link's side of the play [kg m^2] (the link hinge's armature).
    gear_friction : float
        Coulomb friction of the gear train [N m] (rotor joint ``frictionloss``).
    mesh_time_constant : float or None
        Time constant of the flank contact (the play's limit ``solref``, critically
        damped) [s]: the gear mesh's compliance; None: 2 physics steps (the
        stiffest MuJoCo resolves).
    backlash : float
        Full play between the gear and the link [rad] (0 is built as
        :data:`MIN_PLAY`).
    loop_gain : float
        Small-error speed loop gain [1/s]: kp = loop_gain T_s / w0.
    velocity_gain : float
        kv [N m s/rad].
    frame_period : float
        Time between command pulses [s].
    deadband : float
        Full width of the deadband [rad].
    name : str
    """

    stall_torque: float
    no_load_speed: float
    reflected_inertia: float
    gear_friction: float
    backlash: float
    loop_gain: float
    frame_period: float
    deadband: float
    output_inertia: float = MG996R_OUTPUT_INERTIA
    mesh_time_constant: float | None = None
    velocity_gain: float = MG996R_VELOCITY_GAIN
    name: str = "mg996r"

    def __post_init__(self):
        if not (self.stall_torque > 0 and self.no_load_speed > 0
                and self.reflected_inertia > 0 and self.output_inertia >= 0
                and 0 <= self.gear_friction < self.stall_torque
                and self.backlash >= 0 and self.loop_gain > 0 and self.velocity_gain >= 0
                and self.frame_period > 0 and self.deadband >= 0):
            raise ValueError(f"servo mechanics need positive torque, speed, inertia, "
                             f"backlash, loop gain and frame period and non-negative "
                             f"friction, kv and deadband; found {self}")

    @property
    def back_emf_damping(self) -> float:
        """T_s / w0 [N m s/rad]: the slope of the torque-speed line (joint damping)."""
        return self.stall_torque / self.no_load_speed

    @property
    def motor_torque(self) -> float:
        """The motor's torque at full duty and zero speed at the output, before the
        gears' friction [N m]: T_s + T_f (``hobby_servo`` module notes 3), so that the
        output stalls at T_s and runs free at w0 with the friction included."""
        return self.stall_torque + self.gear_friction

    @property
    def kp(self) -> float:
        """Voltage-loop stiffness [N m/rad]: loop_gain T_s / w0."""
        return self.loop_gain * self.back_emf_damping

    @property
    def damping_ratio(self) -> float:
        """Small-error damping ratio of J s^2 + (c + kv) s + kp [-]."""
        return (self.back_emf_damping + self.velocity_gain) / (
            2.0 * math.sqrt(self.kp * self.reflected_inertia))

    @property
    def natural_frequency(self) -> float:
        """Small-error natural frequency sqrt(kp / J) [rad/s]."""
        return math.sqrt(self.kp / self.reflected_inertia)


def mechanics_from(params: HobbyServoParameters, **rig_overrides) -> ServoMechanics:
    """The physical servo of the scenario's servo parameters (``controller.servo``).

    Raises
    ------
    ValueError
        A reflected inertia below :data:`MIN_REFLECTED_INERTIA` (not resolved by the
        rig's step).
    """
    if params.reflected_inertia < MIN_REFLECTED_INERTIA:
        raise ValueError(f"controller.servo.reflected_inertia {params.reflected_inertia:g} "
                         f"kg m^2: the rig's physical servo needs at least "
                         f"{MIN_REFLECTED_INERTIA:g} (its gear is not resolved below)")
    line = SUPPLIES[params.supply]
    return ServoMechanics(stall_torque=float(line["stall_torque"]),
                          no_load_speed=float(line["no_load_speed"]),
                          reflected_inertia=params.reflected_inertia,
                          gear_friction=params.gear_friction, backlash=params.backlash,
                          loop_gain=params.loop_gain, frame_period=params.frame_period,
                          deadband=params.deadband,
                          name=f"mg996r-{params.supply} physical servo on the rig",
                          **rig_overrides)


def mg996r_mechanics(supply: str = "4.8V", **overrides) -> ServoMechanics:
    """The MG996R's physical servo with ``hobby_servo``'s default parameters at
    ``supply`` ("4.8V" or "6V", SPEC section 10); ``overrides`` replace fields."""
    if supply not in SUPPLIES:
        raise ValueError(f"servo supply must be one of {sorted(SUPPLIES)}; found {supply!r}")
    import dataclasses

    return dataclasses.replace(mechanics_from(HobbyServoParameters(supply=supply)),
                               **overrides)


class ServoElectronics:
    """The servo board at the control instants: frame latch and deadband.

    Approximation: the real board compares its potentiometer with the pulse
    continuously; here the comparison (motor on or off) is made at each control
    instant and held until the next (2 ms on the shipped bump, against the 20 ms
    frame), so the motor can run up to one control period into the band, or stay
    off that long after the load pushed the gear out of it.

    Parameters
    ----------
    frame_period : float
        [s].
    deadband : float
        Full width [rad].
    start : float
        Initial latched target [rad] (the rotor joint's coordinate).
    """

    def __init__(self, frame_period: float, deadband: float, start: float = 0.0):
        self.frame_period = float(frame_period)
        self.half_band = 0.5 * float(deadband)
        self.target = float(start)
        self._next_frame = 0.0

    def step(self, t: float, command: float, gear_angle: float) -> tuple[float, bool]:
        """Control instant ``t`` [s]: the latched target [rad] and whether the motor drives.

        ``command`` [rad] is taken only at a frame boundary (the first call takes
        one); ``gear_angle`` [rad] is the gear's (potentiometer's) angle now.
        """
        period = self.frame_period
        if t >= self._next_frame - 1e-6 * period:
            self.target = command
            while self._next_frame <= t + 1e-6 * period:
                self._next_frame += period
        return self.target, abs(self.target - gear_angle) > self.half_band
