"""What every link actuator shares: its limits record, the link's end stops, a unit.

Each actuator (:mod:`savgs_rig.hardware.dc_motor`, :mod:`savgs_rig.hardware.servo`)
steps with the same call, once per control step::

    angle, speed = actuator.step(angle_cmd, speed_cmd, load_torque, dt)

``angle_cmd`` [rad] and ``speed_cmd`` [rad/s] are the link rotation and speed the
SAVGS block wants at the end of the step; ``load_torque`` [N m] is the link torque
T_SL the actuator must supply to hold the link against the strut, positive along
increasing link rotation (``link_load.link_torque``; at nominal static
equilibrium it is +m_s g Gamma = +0.031 N m). Each actuator has a ``name`` saying
which model and parameter set a run used, and ``limits`` (:class:`ActuatorLimits`)
for the metrics' ``within_limits``; both stop the link at the same inelastic end
stops (:func:`end_stop`).

Reference tracking (both actuators). Over a step the reference is taken as the
ramp that ends at ``angle_cmd`` with slope ``speed_cmd``; a first-order position
loop of bandwidth ``position_bandwidth`` (omega_p) with speed feedforward then
asks for the mean link speed::

    w_ref = (1 - e) (angle_cmd - angle) / dt + e speed_cmd,   e = exp(-omega_p dt)

which is exact for the unconstrained loop at any dt (omega_p -> inf: reach
angle_cmd at the end of the step; omega_p = 0: pure speed following, as the
thesis's speed loop).
"""

from __future__ import annotations

from dataclasses import dataclass

from savgs_rig.elementwise import pick

KGF_CM = 9.80665e-2   # 1 kgf cm in N m (standard gravity: a unit definition)


@dataclass(frozen=True)
class ActuatorLimits:
    """What an actuator can deliver at the link, for ``within_limits``.

    Attributes
    ----------
    name : str
        Actuator model and parameter set.
    max_speed : float
        No-load link speed [rad/s].
    max_torque : float
        Stall link torque [N m].
    """

    name: str
    max_speed: float
    max_torque: float


def end_stop(angle, speed, angle_range, pick=pick):
    """Inelastic link end stops: hold the angle at a stop and zero an outward speed.

    ``speed`` may be the motor's (a positive factor of the link's): only its sign
    matters here. Returns (angle, speed, at_stop). Floats, or arrays of many runs with
    ``pick = elementwise.pick_arrays`` and ``angle_range`` a pair of arrays (the one
    implementation for both, ``savgs_rig.elementwise``).
    """
    if angle_range is None:
        return angle, speed, False
    lo, hi = angle_range
    top, bottom = angle >= hi, angle <= lo
    speed = pick((top & (speed > 0.0)) | (bottom & (speed < 0.0)), 0.0, speed)
    return pick(top, hi, pick(bottom, lo, angle)), speed, top | bottom
