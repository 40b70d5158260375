"""The link's physical servo in the rig's MJCF: gear body, play and voltage loop.

:func:`add_link_servo` puts the servo of :class:`~savgs_rig.hardware.servo_mechanics.
ServoMechanics` next to a link hinge (same axis, same parent):

- body ``servo_gear`` with hinge ``servo_gear`` (the output gear and everything
  behind it): ``armature`` = the motor's reflected inertia, ``damping`` = the
  back-EMF slope T_s / w0 (integrated implicitly by implicitfast), ``frictionloss``
  = the gear friction, with stiff friction constraints (:data:`FRICTION_SOLREF_STEPS`)
  so that the gear sticks instead of creeping;
- fixed tendon ``servo_play`` = q_link - q_gear with range +-backlash/2: the link
  turns freely inside the play and is pushed by a flank at its ends (a limit
  constraint as stiff as the wishbone loop's: the gear train is rigid to within the
  constraint's softness, an assumption);
- actuator ``link_servo`` on ``servo_gear``: force = kp (ctrl - q) - kv dq clipped to
  +-(T_s + T_f) (``forcerange``, T_f the gear friction, as ``hobby_servo``). With the
  damping the gear sees clip(...) - (T_s / w0) dq, and at the output, less T_f, the
  datasheet's torque-speed line when saturated.

Sign: the tendon limit force F >= 0 pushes the play back inside; at the lower flank
(play = -backlash/2, the gear ahead of the link) it acts on the link along +q, at the
upper along -q. :func:`flank_torque` turns the recorded force and play into the
servo's torque on the link along +d (``hardware.link_load``'s convention; the hinges
turn about -x so q grows with d).
"""

from __future__ import annotations

import mujoco
import numpy as np

from savgs_rig.hardware.servo_mechanics import MIN_PLAY, ServoMechanics

# The gear's friction constraint time constant in physics steps (MuJoCo's minimum is
# 2: smaller values are clamped) and its impedance: stiff so that a stuck gear holds
# (MuJoCo's default 0.02 s / 0.9 lets it creep; notes/hardware-friction.md).
FRICTION_SOLREF_STEPS = 2.0
FRICTION_SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)

# The gear body's own inertia: negligible (its inertia is the joint armature); MuJoCo
# needs a positive one. 1e-6 kg on the axis adds 1 mg to the sprung mass.
# Newton solver tolerance of a rig with the servo (the kinematic rig's is 1e-10):
# when the gear's friction row switches between slip and stick, the solver stopping
# at 1e-10 left the light upper arm with a spurious speed of up to 0.6 rad/s, which
# opened the wishbone loop by 13-29 um in one step (measured on a 3 deg step of the
# servo on the C1 rig: 21 um at 1e-10, 0.44 um at 1e-14, the same as with no gear
# friction). The upper arm's small inertia makes its velocity error cheap in the
# solver's cost, so a loose tolerance leaves it there.
SOLVER_TOLERANCE = 1e-14

_GEAR_MASS = 1e-6                       # [kg]
_GEAR_INERTIA = 1e-12                   # [kg m^2]

SENSORS = ("servo_gear_angle", "servo_gear_speed", "servo_flank_force", "servo_play",
           "servo_force")


def drive_parameters(mech: ServoMechanics) -> tuple[list[float], list[float]]:
    """The ``link_servo`` actuator's ``gainprm`` and ``biasprm`` with the motor on.

    The voltage loop's force kp (ctrl - q) - kv dq: gain [kp, 0, ...], bias
    [0, -kp, -kv, 0, ...] (kp [N m/rad], kv [N m s/rad]). The servo's board
    (``servo_command.ServoCommand``) zeroes them while the motor is off and
    :func:`restore_drive` puts them back before a run on a reused model.
    """
    gain = [0.0] * 10
    gain[0] = mech.kp
    return gain, [0.0, -mech.kp, -mech.velocity_gain] + [0.0] * 7


def restore_drive(model: mujoco.MjModel, mech: ServoMechanics) -> None:
    """Write :func:`drive_parameters` into ``model``'s ``link_servo`` actuator (as built)."""
    a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "link_servo")
    gain, bias = drive_parameters(mech)
    model.actuator_gainprm[a] = gain
    model.actuator_biasprm[a] = bias


def add_link_servo(spec: mujoco.MjSpec, parent, pos, axis, link_joint: str,
                   mech: ServoMechanics, timestep: float, limit_solimp) -> None:
    """Add the servo of ``mech`` on the axis of ``link_joint`` (a hinge in ``parent``).

    Parameters
    ----------
    spec : MjSpec
    parent : MjsBody
        The body the link hinge's body hangs from.
    pos, axis : sequence of float
        The link body's position in ``parent`` [m] and the hinge axis.
    link_joint : str
        The link's hinge.
    mech : ServoMechanics
    timestep : float
        Physics step [s] (the constraint time constants are 2 steps).
    limit_solimp : sequence of float
        solimp of the play's limit (the rig's equality impedance).
    """
    spec.option.tolerance = SOLVER_TOLERANCE
    gear = parent.add_body(name="servo_gear", pos=list(pos))
    gear.explicitinertial = True
    gear.mass = _GEAR_MASS
    gear.ipos = [0.0, 0.0, 0.0]
    gear.fullinertia = [_GEAR_INERTIA] * 3 + [0.0] * 3
    gear.add_joint(name="servo_gear", type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis),
                   armature=mech.reflected_inertia, damping=mech.back_emf_damping,
                   frictionloss=mech.gear_friction,
                   solref_friction=[FRICTION_SOLREF_STEPS * timestep, 1.0],
                   solimp_friction=list(FRICTION_SOLIMP))
    half = max(0.5 * mech.backlash, MIN_PLAY)
    play = spec.add_tendon(name="servo_play", range=[-half, half], limited=True,
                           solref_limit=[max(2.0 * timestep, mech.mesh_time_constant
                                             or 0.0), 1.0],
                           solimp_limit=list(limit_solimp))
    play.wrap_joint(link_joint, 1.0)
    play.wrap_joint("servo_gear", -1.0)
    act = spec.add_actuator(name="link_servo", target="servo_gear",
                            trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    act.gainprm, act.biasprm = drive_parameters(mech)
    act.forcelimited = True
    act.forcerange = [-mech.motor_torque, mech.motor_torque]
    s, o = mujoco.mjtSensor, mujoco.mjtObj
    for name, typ, objtype, objname in (
            ("servo_gear_angle", s.mjSENS_JOINTPOS, o.mjOBJ_JOINT, "servo_gear"),
            ("servo_gear_speed", s.mjSENS_JOINTVEL, o.mjOBJ_JOINT, "servo_gear"),
            ("servo_flank_force", s.mjSENS_TENDONLIMITFRC, o.mjOBJ_TENDON, "servo_play"),
            ("servo_play", s.mjSENS_TENDONPOS, o.mjOBJ_TENDON, "servo_play"),
            ("servo_force", s.mjSENS_ACTUATORFRC, o.mjOBJ_ACTUATOR, "link_servo")):
        spec.add_sensor(name=name, type=typ, objtype=objtype, objname=objname)


def flank_torque(flank_force: np.ndarray, play: np.ndarray) -> np.ndarray:
    """The servo's torque on the link along +q [N m] from the play's limit force
    ``flank_force`` [N m, >= 0] and the play ``play`` = q_link - q_gear [rad]."""
    return np.where(np.asarray(play) < 0.0, 1.0, -1.0) * np.asarray(flank_force)


def servo_bench_spec(mech: ServoMechanics, timestep: float, link_inertia: float = 1e-8,
                     limit_solimp=(0.9999, 0.9999, 0.001, 0.5, 2.0)) -> mujoco.MjSpec:
    """The servo alone on a fixed base: a link of ``link_inertia`` [kg m^2] (plus the
    servo's output inertia, as on the rig) on hinge ``link`` (about -x, no gravity),
    for the servo's bench tests. A ``link_load``
    motor actuator on the link applies a load torque [N m] along +q."""
    spec = mujoco.MjSpec()
    spec.compiler.autolimits = True
    o = spec.option
    o.timestep = timestep
    o.gravity = [0.0, 0.0, 0.0]
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    o.solver = mujoco.mjtSolver.mjSOL_NEWTON
    o.iterations = 100
    axis = [-1.0, 0.0, 0.0]
    base = spec.worldbody.add_body(name="base")
    link = base.add_body(name="link")
    link.explicitinertial = True
    link.mass = 1e-3
    link.ipos = [0.0, 0.0, 0.0]
    link.fullinertia = [link_inertia] * 3 + [0.0] * 3
    link.add_joint(name="link", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                   armature=mech.output_inertia)
    add_link_servo(spec, base, [0.0, 0.0, 0.0], axis, "link", mech, timestep, limit_solimp)
    load = spec.add_actuator(name="link_load", target="link", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    load.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    load.gainprm = [1.0] + [0.0] * 9
    return spec
