"""The MuJoCo multibody rig, generated with ``mujoco.MjSpec`` from the kinematics.

The masses and the layout it is built from are in :mod:`layout`, the statics that
set its strut free length in :mod:`statics`.

One function builds the whole rig from a :class:`~savgs_rig.vehicle.configuration.
Configuration`: every hard point comes from :func:`savgs_rig.vehicle.kinematics.points`
at the static-equilibrium pose (lower arm at ``cfg.alpha_la_eq``, link at
nominal), so a change to a table moves the model and the linear model together.

Frames: world x is the car's longitudinal axis (every suspension hinge turns
about it), y outboard, z up; the thesis's planar y-z frame is the world's y-z
plane, with D at height ``h_D`` above the exciter's surface. Body frames are
parallel to the world's at the build pose (the wheel's is turned by the knuckle
angle so that its y axis is the axle); hinge coordinates are zero at the build
pose. The lower-arm and link hinges turn about -x so that their coordinates
grow clockwise in the y-z view, like the thesis's alpha_LA and Delta alpha_SL:
``qpos(lower_arm) = alpha_LA - cfg.alpha_la_eq``, ``qpos(link) = d - nominal``.

Bodies and joints (thesis section 3.4, SPEC section 6):

============  ==========================  ========================================
body          joint (type, axis)          role
============  ==========================  ========================================
chassis       chassis_z (slide, z)        sprung mass on the rails (0.46 kg with the
                                          link and half of each arm)
link          link_hinge (hinge, -x)      single link FG at G; locked (equality) or
                                          driven kinematically (its speed set at each
                                          control instant, a huge armature keeps it),
                                          or (``link_servo``) through the physical
                                          servo's gear body ``servo_gear`` and play
                                          (``link_servo.py``)
lower_arm     lower_arm_hinge (hinge, -x) D-A with the strut mount E; end stops
upper_arm     upper_arm_hinge (hinge, -x) C-B
knuckle       knuckle_hinge (hinge, -x)   A-B-I, closed to the upper arm at B by an
                                          equality connect
wheel         wheel_spin (hinge, axle)    tyre and rim, spins freely
tyre_contact  tyre_slide (slide, z)       the tyre's compliance k_t, c_t; a light
                                          sphere beyond it touches the exciter
post          post_z (slide, z)           road post plate, driven along z_r(t)
cam           cam_hinge (hinge, -y)       eccentric cam (default 5 mm), driven along
                                          theta(t)
============  ==========================  ========================================

The strut is a spatial tendon from site E to site F with the measured k and c
and the free length that puts the static equilibrium at the table's angle,
including the part of the arms' weight it carries (:func:`build_rig` solves the
statics of the compiled model for it).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from savgs_rig.errors import RigBuildError
from savgs_rig.hardware.actuators import MG996R_4V8
from savgs_rig.hardware.servo_mechanics import ServoMechanics
from savgs_rig.sim.rig import meshes
from savgs_rig.sim.rig.layout import (
    CAM_DENSITY,
    CAM_ECCENTRICITY,
    CAM_RADIUS,
    POST_MASS,
    TYRE_RADIUS,
    RigLayout,
    RigMasses,
    link_qpos,
    rig_layout,
    rig_masses,
)
from savgs_rig.sim.rig.link_servo import add_link_servo
from savgs_rig.sim.rig.statics import Statics, solve_statics
from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import G_ACC, Configuration

EXCITERS = ("cam", "post")
INTEGRATORS = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
               "rk4": mujoco.mjtIntegrator.mjINT_RK4,
               "euler": mujoco.mjtIntegrator.mjINT_EULER,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT}
DEFAULT_INTEGRATOR = "implicitfast"

# --- Tuned numbers (each one's reason is in its comment) ------------------------------

# Physics step [s]: the coarsest of the timestep study (notes/validation-multibody.md)
# that keeps the passive bump within 1 % of the linear model on every rms.
DEFAULT_TIMESTEP = 5e-4

# Prescribed motion: the exciters are slides/hinges whose qpos and qvel are
# overwritten at every sampling instant (the driven link: its qvel at every control
# instant, the constant speed that reaches the command at the next one); this
# armature makes them keep that velocity in between, whatever the contact pushes
# (6 N of tyre load move a 1e6 kg slide by 3e-12 m per millisecond). NOTES: a
# position servo lagged by 0.2-5 mm, a mocap body chattered.
DRIVE_ARMATURE = 1e6

# Equality constraints (the wishbone loop, the link lock): NOTES measured that
# solref (2 dt, 1) with this solimp and the Newton solver hold the loop to ~1 um
# (the default solref/solimp sag about 3 mm); solref below 2 dt is clamped.
EQ_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
# Tyre contact: solimp 0.9999 made a light contact body chatter (NOTES); 0.99
# with solref (2 dt, 1), condim 1 (frictionless: the wheel's track change slides
# freely on the exciter, as in the linear model) and priority on the tyre geom is
# clean.
CONTACT_SOLIMP = (0.99, 0.99, 0.001, 0.5, 2.0)
# End stops (strut stroke, lower-arm travel): rubber-like, 5 ms time constant.
STOP_SOLREF = (0.005, 1.0)

# Solver tolerance: tight enough that the loop residual is set by the constraint
# softness, not by early termination.
SOLVER_TOLERANCE = 1e-10

# MG996R, the link and cam servo: the datasheet's 4.8 V values (SPEC section 10),
# the same definition the link's servo model uses (``actuators.MG996R_4V8``).
MG996R_STALL_TORQUE = MG996R_4V8["stall_torque"]    # 0.922 N m
MG996R_NO_LOAD_SPEED = MG996R_4V8["no_load_speed"]  # 6.16 rad/s


def _quat_x(angle: float) -> list[float]:
    """Quaternion (w, x, y, z) of a rotation by ``angle`` [rad] about x."""
    return [math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]


# Quaternion turning a geom's local z onto the world y axis (cylinders, capsules).
_Z_TO_Y = _quat_x(-math.pi / 2)


def _set_inertial(body, part: meshes.Part, mass: float) -> None:
    ipos, full = meshes.inertial(part, mass)
    body.explicitinertial = True
    body.mass = mass
    body.ipos = ipos
    body.fullinertia = full


def _add_mesh_geom(spec, body, part: meshes.Part, mesh_mode: str, rgba, quat=None):
    if mesh_mode == "none":
        return None
    name = part.filename.removesuffix(".stl")
    if spec.mesh(name) is None:
        if mesh_mode == "files":
            spec.add_mesh(name=name, file=part.filename)
        else:
            spec.add_mesh(name=name, uservert=np.asarray(part.mesh.vertices, float).ravel(),
                          userface=np.asarray(part.mesh.faces, np.int32).ravel())
    kw = {"quat": quat} if quat is not None else {}
    return body.add_geom(default=spec.find_default("visual"), type=mujoco.mjtGeom.mjGEOM_MESH,
                         meshname=name, rgba=rgba, name=f"{part.name}_visual", **kw)


# Colours of the visual parts (RGBA).
_RGBA = {
    "chassis": [0.35, 0.45, 0.6, 1.0], "arm": [0.8, 0.8, 0.82, 1.0],
    "knuckle": [0.85, 0.55, 0.2, 1.0], "link": [0.9, 0.2, 0.2, 1.0],
    "wheel": [0.15, 0.15, 0.15, 1.0], "exciter": [0.5, 0.7, 0.4, 1.0],
    "rails": [0.6, 0.6, 0.6, 1.0], "strut": [0.9, 0.75, 0.1, 1.0],
}


def _defaults(spec: mujoco.MjSpec, timestep: float) -> None:
    vis = spec.add_default("visual", spec.default)
    vis.geom.group = 2
    vis.geom.contype = 0
    vis.geom.conaffinity = 0
    col = spec.add_default("collision", spec.default)
    col.geom.group = 3
    col.geom.contype = 1
    col.geom.conaffinity = 1
    col.geom.condim = 1
    col.geom.solref = [2 * timestep, 1.0]
    col.geom.solimp = list(CONTACT_SOLIMP)
    loop = spec.add_default("loop", spec.default)
    loop.equality.solref = [2 * timestep, 1.0]
    loop.equality.solimp = list(EQ_SOLIMP)
    stop = spec.add_default("stop", spec.default)
    stop.joint.solref_limit = list(STOP_SOLREF)
    stop.tendon.solref_limit = list(STOP_SOLREF)


def _options(spec: mujoco.MjSpec, timestep: float, integrator: str) -> None:
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.meshdir = "../meshes"
    o = spec.option
    o.timestep = timestep
    o.gravity = [0.0, 0.0, -G_ACC]
    # implicitfast: the strut's and tyre's damping are integrated implicitly
    # (Euler would treat the tendon damping explicitly); RK4 costs 4 steps.
    o.integrator = INTEGRATORS[integrator]
    o.solver = mujoco.mjtSolver.mjSOL_NEWTON
    o.tolerance = SOLVER_TOLERANCE
    o.iterations = 100
    o.ls_iterations = 50
    o.jacobian = mujoco.mjtJacobian.mjJAC_DENSE


def _add_car(spec: mujoco.MjSpec, cfg: Configuration, lay: RigLayout, masses: RigMasses,
             parts: dict[str, meshes.Part], mesh_mode: str, free_length: float,
             tyre_springref: float, link_servo: ServoMechanics | None = None,
             timestep: float = DEFAULT_TIMESTEP) -> None:
    p = lay.points
    wb = spec.worldbody
    X_NEG = [-1.0, 0.0, 0.0]
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    slide = mujoco.mjtJoint.mjJNT_SLIDE

    if mesh_mode != "none":
        rails = wb.add_body(name="base")
        _add_mesh_geom(spec, rails, parts["rails"], mesh_mode, _RGBA["rails"])

    chassis = wb.add_body(name="chassis", pos=lay.world(p.D))
    _set_inertial(chassis, parts["chassis"], masses.chassis)
    # Linear bearings on two rods: a frictionless vertical slide.
    chassis.add_joint(name="chassis_z", type=slide, axis=[0.0, 0.0, 1.0])
    _add_mesh_geom(spec, chassis, parts["chassis"], mesh_mode, _RGBA["chassis"])
    chassis.add_site(name="chassis_imu", pos=[0.0, 0.0, 0.0])

    link = chassis.add_body(name="link", pos=[0.0, p.G[0], p.G[1]])
    _set_inertial(link, parts["link"], masses.link)
    lo, hi = cfg.link_range_case2
    # The kinematic drive's armature; a link on the physical servo carries the
    # servo's output side (the motor's inertia is on its gear, link_servo.py).
    link.add_joint(name="link_hinge", type=hinge, axis=X_NEG,
                   armature=(DRIVE_ARMATURE if link_servo is None
                             else link_servo.output_inertia),
                   range=[link_qpos(cfg, lo), link_qpos(cfg, hi)],
                   default=spec.find_default("stop"))
    if link_servo is not None:
        add_link_servo(spec, chassis, [0.0, p.G[0], p.G[1]], X_NEG, "link_hinge",
                       link_servo, timestep, EQ_SOLIMP)
    _add_mesh_geom(spec, link, parts["link"], mesh_mode, _RGBA["link"])
    link.add_site(name="strut_top", pos=[0.0, *(p.F - p.G)])

    lower = chassis.add_body(name="lower_arm", pos=[0.0, 0.0, 0.0])
    _set_inertial(lower, parts["lower_arm"], masses.lower_arm)
    lower.add_joint(name="lower_arm_hinge", type=hinge, axis=X_NEG, range=list(lay.arm_range),
                    default=spec.find_default("stop"))
    _add_mesh_geom(spec, lower, parts["lower_arm"], mesh_mode, _RGBA["arm"])
    lower.add_site(name="strut_bottom", pos=[0.0, *(p.E - p.D)])

    upper = chassis.add_body(name="upper_arm", pos=[0.0, *(p.C - p.D)])
    _set_inertial(upper, parts["upper_arm"], masses.upper_arm)
    upper.add_joint(name="upper_arm_hinge", type=hinge, axis=X_NEG)
    _add_mesh_geom(spec, upper, parts["upper_arm"], mesh_mode, _RGBA["arm"])
    upper.add_site(name="upper_ball_joint", pos=[0.0, *(p.B - p.C)])

    knuckle = lower.add_body(name="knuckle", pos=[0.0, *(p.A - p.D)])
    _set_inertial(knuckle, parts["knuckle"], masses.knuckle)
    knuckle.add_joint(name="knuckle_hinge", type=hinge, axis=X_NEG)
    _add_mesh_geom(spec, knuckle, parts["knuckle"], mesh_mode, _RGBA["knuckle"])
    knuckle.add_site(name="knuckle_ball_joint", pos=[0.0, *(p.B - p.A)])
    knuckle.add_site(name="wheel_centre", pos=[0.0, *(p.I - p.A)])
    # Contact patch H of a disc tyre (radius r in the wheel plane, below I along
    # the knuckle's z'): for the dH_z = dI_z check of eq. 3.4.
    zp = np.array([-math.sin(p.theta), math.cos(p.theta)])
    knuckle.add_site(name="contact_patch", pos=[0.0, *(p.I - p.A - TYRE_RADIUS * zp)])

    # The wheel's frame is turned by the knuckle angle so that its y is the axle y'.
    wheel = knuckle.add_body(name="wheel", pos=[0.0, *(p.I - p.A)], quat=_quat_x(p.theta))
    _set_inertial(wheel, parts["wheel"], masses.wheel)
    wheel.add_joint(name="wheel_spin", type=hinge, axis=[0.0, 1.0, 0.0])
    _add_mesh_geom(spec, wheel, parts["wheel"], mesh_mode, _RGBA["wheel"])
    _add_tyre(spec, cfg, knuckle, p, masses, tyre_springref)
    _add_loop_and_strut(spec, cfg, lay, free_length)


def _add_tyre(spec: mujoco.MjSpec, cfg: Configuration, knuckle, p: kin.Points,
              masses: RigMasses, tyre_springref: float) -> None:
    """The tyre's contact body on the knuckle: its slide spring and contact sphere."""
    # Tyre compliance: the thesis's prismatic spring-damper (k_t, c_t) between hub
    # and tyre; everything above it is the 0.19 kg of the linear model's m_u.
    contact = knuckle.add_body(name="tyre_contact", pos=[0.0, *(p.I - p.A)])
    contact.explicitinertial = True
    contact.mass = masses.contact
    contact.ipos = [0.0, 0.0, 0.0]
    j = 0.4 * masses.contact * TYRE_RADIUS**2  # solid sphere
    contact.fullinertia = [j, j, j, 0.0, 0.0, 0.0]
    contact.add_joint(name="tyre_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                      stiffness=cfg.k_t, damping=cfg.c_t, springref=tyre_springref)
    contact.add_geom(name="tyre", default=spec.find_default("collision"),
                     type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[TYRE_RADIUS, 0.0, 0.0],
                     priority=1, rgba=[0.2, 0.2, 0.2, 0.3])
    contact.add_site(name="tyre_touch", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                     size=[1.1 * TYRE_RADIUS, 0.0, 0.0], rgba=[0.0, 0.0, 0.0, 0.0])


def _add_loop_and_strut(spec: mujoco.MjSpec, cfg: Configuration, lay: RigLayout,
                        free_length: float) -> None:
    """The wishbone loop's closure, the link lock and the strut tendon [free length m]."""
    # The wishbone loop: knuckle to upper arm at B (a connect between two sites; a
    # weld would remove the mechanism's freedom).
    spec.add_equality(name="upper_ball_joint", type=mujoco.mjtEq.mjEQ_CONNECT,
                      objtype=mujoco.mjtObj.mjOBJ_SITE, name1="knuckle_ball_joint",
                      name2="upper_ball_joint", default=spec.find_default("loop"))
    # Passive runs hold the link at nominal (joint value 0); an active run turns
    # this off and drives the hinge kinematically (its qvel set at each control
    # instant; the torque the drive applies is the armature's reaction,
    # ``multibody``).
    spec.add_equality(name="link_lock", type=mujoco.mjtEq.mjEQ_JOINT,
                      objtype=mujoco.mjtObj.mjOBJ_JOINT, name1="link_hinge",
                      default=spec.find_default("loop"))

    strut = spec.add_tendon(name="strut", stiffness=[cfg.k_sus, 0.0, 0.0],
                            damping=[cfg.c_sus, 0.0, 0.0],
                            springlength=[free_length, free_length],
                            range=[lay.strut_min, lay.strut_max], width=0.004,
                            rgba=_RGBA["strut"], default=spec.find_default("stop"))
    strut.wrap_site("strut_bottom")
    strut.wrap_site("strut_top")


def _add_exciter(spec: mujoco.MjSpec, lay: RigLayout, exciter: str, mesh_mode: str,
                 parts: dict[str, meshes.Part]) -> None:
    wb = spec.worldbody
    y = float(lay.points.I[0])
    if exciter == "post":
        post = wb.add_body(name="post", pos=[0.0, y, 0.0])
        _set_inertial(post, parts["post"], POST_MASS)
        post.add_joint(name="post_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, 1.0],
                       armature=DRIVE_ARMATURE)
        px, py, pz = meshes.POST_PLATE
        post.add_geom(name="post_plate", default=spec.find_default("collision"),
                      type=mujoco.mjtGeom.mjGEOM_BOX, size=[px / 2, py / 2, pz / 2],
                      pos=[0.0, 0.0, -pz / 2], rgba=[0.5, 0.7, 0.4, 0.3])
        _add_mesh_geom(spec, post, parts["post"], mesh_mode, _RGBA["exciter"])
    elif exciter == "cam":
        ecc = lay.cam_eccentricity
        cam_part = meshes.cam_part(ecc)
        cam = wb.add_body(name="cam", pos=[0.0, y, lay.cam_axis_z])
        mass = CAM_DENSITY * float(cam_part.mesh.volume)
        _set_inertial(cam, cam_part, mass)
        # Axis -y: a positive cam angle raises the disc's centre, (e cos, e sin).
        cam.add_joint(name="cam_hinge", type=mujoco.mjtJoint.mjJNT_HINGE,
                      axis=[0.0, -1.0, 0.0], armature=DRIVE_ARMATURE)
        # A capsule's middle is the disc's cylinder, and sphere-capsule collision is
        # analytic; the tyre's track change (about 1.5 mm) stays inside its length.
        cam.add_geom(name="cam_disc", default=spec.find_default("collision"),
                     type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                     size=[CAM_RADIUS, meshes.CAM_WIDTH / 2, 0.0],
                     pos=[ecc, 0.0, 0.0], quat=_Z_TO_Y,
                     rgba=[0.5, 0.7, 0.4, 0.3])
        # The drawing: the committed cam.stl (the default 5 mm cam) in files mode,
        # this cam's own mesh in memory.
        _add_mesh_geom(spec, cam, parts["cam"] if mesh_mode == "files" else cam_part,
                       mesh_mode, _RGBA["exciter"])
    else:
        raise ValueError(f"unknown exciter {exciter!r}; valid: {', '.join(EXCITERS)}")


# Sensors: (name, type, object type, object name). Everything the metrics and the
# controller read is a sensor, so one copy of ``sensordata`` samples a step.
_S = mujoco.mjtSensor
_O = mujoco.mjtObj
_CAR_SENSORS = [
    ("clock", _S.mjSENS_CLOCK, _O.mjOBJ_UNKNOWN, ""),
    ("chassis_z", _S.mjSENS_JOINTPOS, _O.mjOBJ_JOINT, "chassis_z"),
    ("chassis_vz", _S.mjSENS_JOINTVEL, _O.mjOBJ_JOINT, "chassis_z"),
    ("chassis_acc", _S.mjSENS_ACCELEROMETER, _O.mjOBJ_SITE, "chassis_imu"),
    ("wheel_pos", _S.mjSENS_FRAMEPOS, _O.mjOBJ_SITE, "wheel_centre"),
    ("wheel_vel", _S.mjSENS_FRAMELINVEL, _O.mjOBJ_SITE, "wheel_centre"),
    ("patch_pos", _S.mjSENS_FRAMEPOS, _O.mjOBJ_SITE, "contact_patch"),
    ("tyre_slide", _S.mjSENS_JOINTPOS, _O.mjOBJ_JOINT, "tyre_slide"),
    ("tyre_slide_vel", _S.mjSENS_JOINTVEL, _O.mjOBJ_JOINT, "tyre_slide"),
    ("tyre_touch", _S.mjSENS_TOUCH, _O.mjOBJ_SITE, "tyre_touch"),
    ("strut_length", _S.mjSENS_TENDONPOS, _O.mjOBJ_TENDON, "strut"),
    ("strut_vel", _S.mjSENS_TENDONVEL, _O.mjOBJ_TENDON, "strut"),
    ("strut_stop_force", _S.mjSENS_TENDONLIMITFRC, _O.mjOBJ_TENDON, "strut"),
    ("lower_arm_angle", _S.mjSENS_JOINTPOS, _O.mjOBJ_JOINT, "lower_arm_hinge"),
    ("arm_stop_force", _S.mjSENS_JOINTLIMITFRC, _O.mjOBJ_JOINT, "lower_arm_hinge"),
    ("link_angle", _S.mjSENS_JOINTPOS, _O.mjOBJ_JOINT, "link_hinge"),
    ("link_speed", _S.mjSENS_JOINTVEL, _O.mjOBJ_JOINT, "link_hinge"),
    ("loop_knuckle", _S.mjSENS_FRAMEPOS, _O.mjOBJ_SITE, "knuckle_ball_joint"),
    ("loop_upper", _S.mjSENS_FRAMEPOS, _O.mjOBJ_SITE, "upper_ball_joint"),
    # The optional wheel (hub) accelerometer the estimator may read (SPEC section 10).
    ("wheel_acc", _S.mjSENS_ACCELEROMETER, _O.mjOBJ_SITE, "wheel_centre"),
]
_EXCITER_SENSORS = {
    "post": [("exciter_pos", _S.mjSENS_JOINTPOS, _O.mjOBJ_JOINT, "post_z"),
             ("exciter_vel", _S.mjSENS_JOINTVEL, _O.mjOBJ_JOINT, "post_z")],
    "cam": [("exciter_pos", _S.mjSENS_JOINTPOS, _O.mjOBJ_JOINT, "cam_hinge"),
            ("exciter_vel", _S.mjSENS_JOINTVEL, _O.mjOBJ_JOINT, "cam_hinge")],
}


def _add_sensors(spec: mujoco.MjSpec, exciter: str | None, car: bool = True) -> None:
    rows = (list(_CAR_SENSORS) if car else []) + (_EXCITER_SENSORS[exciter] if exciter else [])
    for name, typ, objtype, objname in rows:
        spec.add_sensor(name=name, type=typ, objtype=objtype, objname=objname)


def build_spec(cfg: Configuration, exciter: str | None = "post", *,
               timestep: float = DEFAULT_TIMESTEP, mesh_mode: str = "none",
               free_length: float | None = None, tyre_springref: float = 0.0,
               car: bool = True, integrator: str = DEFAULT_INTEGRATOR,
               cam_eccentricity: float = CAM_ECCENTRICITY,
               link_servo: ServoMechanics | None = None) -> mujoco.MjSpec:
    """Assemble the rig's MjSpec (not compiled).

    Parameters
    ----------
    cfg : Configuration
        Geometry, masses and stiffnesses.
    exciter : {"post", "cam", None}
        Exciter under the tyre; None for the rig alone (the model file that the
        scenes include).
    timestep : float
        Physics step [s]; the constraint time constants are 2 timesteps.
    mesh_mode : {"none", "files", "memory"}
        Visual meshes: none (simulation only), file references into ``meshes/``
        (the committed models) or vertex data in the spec.
    free_length : float, optional
        Strut spring free length [m]; default: the kinematic value without the
        arms (:func:`build_rig` replaces it by the statics of the model).
    tyre_springref : float
        Tyre slide spring reference [m] (negative: the spring is compressed at the
        build pose).
    car : bool
        Include the car (False builds the exciter alone, for the scene files).
    cam_eccentricity : float
        Eccentricity of the cam exciter [m] (its radius stays ``CAM_RADIUS``).
    link_servo : ServoMechanics, optional
        Drive the link through this physical servo (``link_servo.py``) instead of
        kinematically; None (the committed models): the kinematic drive.

    Returns
    -------
    mujoco.MjSpec

    Raises
    ------
    kinematics.GeometryError
        If the linkage cannot be assembled.
    ValueError
        If ``exciter`` or ``mesh_mode`` is not one of the valid choices.
    """
    if exciter is not None and exciter not in EXCITERS:
        raise ValueError(f"unknown exciter {exciter!r}; valid: {', '.join(EXCITERS)}")
    if mesh_mode not in ("none", "files", "memory"):
        raise ValueError(f"unknown mesh_mode {mesh_mode!r}; valid: none, files, memory")
    if not timestep > 0:
        raise ValueError(f"timestep must be > 0 s, got {timestep}")
    lay = rig_layout(cfg, cam_eccentricity)
    masses = rig_masses(cfg)
    parts = meshes.all_parts(cfg)
    spec = mujoco.MjSpec()
    spec.modelname = f"savgs_rig_{cfg.name.lower()}"
    _options(spec, timestep, integrator)
    _defaults(spec, timestep)
    if car:
        l0 = kin.strut_free_length(cfg) if free_length is None else free_length
        _add_car(spec, cfg, lay, masses, parts, mesh_mode, l0, tyre_springref,
                 link_servo, timestep)
    if exciter is not None:
        _add_exciter(spec, lay, exciter, mesh_mode, parts)
    _add_sensors(spec, exciter, car)
    return spec


@dataclass
class Rig:
    """A compiled rig with its statics, names resolved to indices.

    Attributes
    ----------
    cfg : Configuration
    exciter : str or None
    spec : mujoco.MjSpec
        The spec the model was compiled from (with the solved free length).
    model : mujoco.MjModel
    statics : Statics
    layout : RigLayout
    masses : RigMasses
    timestep : float
        Physics step [s].
    sensors : dict of slice
        ``sensordata`` slice of each named sensor.
    dof : dict of int
        Velocity index of each named joint.
    qadr : dict of int
        Position index of each named joint.
    times : dict of float
        Build, compile and statics wall times [s].
    link_servo : ServoMechanics or None
        The link's physical servo (None: the kinematic drive).
    """

    cfg: Configuration
    exciter: str | None
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    statics: Statics
    layout: RigLayout
    masses: RigMasses
    timestep: float
    sensors: dict[str, slice] = field(default_factory=dict)
    dof: dict[str, int] = field(default_factory=dict)
    qadr: dict[str, int] = field(default_factory=dict)
    times: dict[str, float] = field(default_factory=dict)
    link_servo: ServoMechanics | None = None

    def id(self, objtype: mujoco.mjtObj, name: str) -> int:
        """Index of a named element; raises KeyError if it does not exist."""
        i = mujoco.mj_name2id(self.model, objtype, name)
        if i < 0:
            raise KeyError(f"no {objtype.name} named {name!r} in the rig")
        return i


def _compile(spec: mujoco.MjSpec, cfg: Configuration) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise RigBuildError(f"{cfg.name}: the rig's MJCF does not compile: {exc}") from exc


@dataclass(frozen=True)
class RigFriction:
    """Friction the rig adds to its frictionless default (``scenario.friction``).

    Attributes
    ----------
    strut_coulomb_n : float
        Coulomb friction of the strut along its axis [N] (MuJoCo tendon
        ``frictionloss``: a soft constraint that holds the strut still below it).
    strut_viscous_ns_per_m : float or None
        The strut's viscous damping [N s/m]; None keeps the configuration's c_sus
        (which already lumps the dry friction in, Table 2.2's average).
    rail_coulomb_n : float
        Coulomb friction of the chassis's linear bearings [N] (joint ``frictionloss``).
    stick : bool
        Stiff friction constraints (:data:`STICK_SOLREF_STEPS`, :data:`STICK_SOLIMP`)
        and the tight solver tolerance they need, so that a joint below its Coulomb
        level sticks instead of creeping; False: MuJoCo's default softness.
    """

    strut_coulomb_n: float = 0.0
    strut_viscous_ns_per_m: float | None = None
    rail_coulomb_n: float = 0.0
    stick: bool = False


# Sticking friction: the friction rows' time constant in physics steps (2: the
# stiffest MuJoCo resolves) and impedance, and the Newton tolerance they need (as
# the servo's gear friction, link_servo.SOLVER_TOLERANCE: at 1e-10 a stick
# transition leaves the light upper arm a spurious speed that opens the loop).
# The impedance trades creep against the loop (measured, notes/hardware-friction.md):
# 0.99 creeps 11 um/s under 1 N below 2 N of rail friction, 0.999 1.1 um/s, 0.9999
# 0.11 um/s but then opened the wishbone loop by up to 4.6 um on the bump with
# strut and 0.01 N rail friction (0.999: at most 0.5 um).
STICK_SOLREF_STEPS = 2.0
STICK_SOLIMP = (0.999, 0.999, 0.001, 0.5, 2.0)
STICK_SOLVER_TOLERANCE = 1e-14


def apply_friction(rig: Rig, friction: RigFriction) -> None:
    """Set ``friction`` on the compiled model (the committed models/ stay frictionless).

    Without ``friction.stick`` the friction constraints keep MuJoCo's default softness
    (solref 0.02 s, impedance 0.9-0.95), under which a "stuck" joint creeps: 1 N
    below 2 N of rail friction moves the chassis 1.5 mm in 1 s (frictionless 2.8 mm).
    With ``stick`` (:data:`STICK_SOLREF_STEPS`, :data:`STICK_SOLIMP`, and the solver
    tolerance :data:`STICK_SOLVER_TOLERANCE`, without which a stick transition opens
    the wishbone loop by tens of um) it moves 1.1 um. Against the kinematically
    driven link the sticking friction still opened the loop by up to 9.9 um on the
    active bump (bar 1 um); through the physical servo (``link_servo.py``) it stays
    under 0.4 um. notes/hardware-friction.md.
    """
    m = rig.model
    strut = rig.id(mujoco.mjtObj.mjOBJ_TENDON, "strut")
    m.tendon_frictionloss[strut] = friction.strut_coulomb_n
    if friction.strut_viscous_ns_per_m is not None:
        m.tendon_damping[strut] = friction.strut_viscous_ns_per_m
    m.dof_frictionloss[rig.dof["chassis_z"]] = friction.rail_coulomb_n
    if friction.stick:
        solref = (STICK_SOLREF_STEPS * m.opt.timestep, 1.0)
        m.tendon_solref_fri[strut] = solref
        m.tendon_solimp_fri[strut] = STICK_SOLIMP
        m.dof_solref[rig.dof["chassis_z"]] = solref
        m.dof_solimp[rig.dof["chassis_z"]] = STICK_SOLIMP
        m.opt.tolerance = min(float(m.opt.tolerance), STICK_SOLVER_TOLERANCE)


def build_rig(cfg: Configuration, exciter: str | None = "post", *,
              timestep: float = DEFAULT_TIMESTEP, mesh_mode: str = "none",
              integrator: str = DEFAULT_INTEGRATOR,
              cam_eccentricity: float = CAM_ECCENTRICITY,
              friction: RigFriction | None = None,
              link_servo: ServoMechanics | None = None) -> Rig:
    """Build and compile the rig with the strut free length from its own statics.

    Parameters
    ----------
    cfg : Configuration
    exciter : {"post", "cam", None}
    timestep : float
        Physics step [s].
    mesh_mode : {"none", "files", "memory"}
        See :func:`build_spec`; ``"files"`` needs ``spec.meshdir`` to resolve.
    cam_eccentricity : float
        Eccentricity of the cam exciter [m].
    friction : RigFriction, optional
        Strut and rail friction; None: frictionless (the validated default). The
        statics (free length, equilibrium pose) are the frictionless ones: with dry
        friction any pose in the stick band is an equilibrium, and the rig starts at
        the frictionless one.
    link_servo : ServoMechanics, optional
        The link on this physical servo (:func:`build_spec`); the statics are those
        of the link locked at nominal, as without it.

    Returns
    -------
    Rig

    Raises
    ------
    kinematics.GeometryError
        If the linkage cannot close (for example an upper arm too short).
    RigBuildError
        If MuJoCo rejects the model.
    """
    t0 = time.perf_counter()
    lay = rig_layout(cfg, cam_eccentricity)
    l_pose = kin.strut_length(cfg, cfg.alpha_la_eq, cfg.nominal_link)
    # First pass with zero spring forces at the pose, to read off the statics.
    spec0 = build_spec(cfg, exciter=None, timestep=timestep, free_length=l_pose)
    t1 = time.perf_counter()
    m0 = _compile(spec0, cfg)
    t2 = time.perf_counter()
    st = solve_statics(m0, cfg)
    t3 = time.perf_counter()
    spec = build_spec(cfg, exciter=exciter, timestep=timestep, mesh_mode=mesh_mode,
                      free_length=st.free_length, tyre_springref=st.tyre_springref,
                      integrator=integrator, cam_eccentricity=cam_eccentricity,
                      link_servo=link_servo)
    t4 = time.perf_counter()
    m = _compile(spec, cfg)
    t5 = time.perf_counter()
    rig = Rig(cfg=cfg, exciter=exciter, spec=spec, model=m, statics=st, layout=lay,
              masses=rig_masses(cfg), timestep=timestep, link_servo=link_servo)
    for i in range(m.nsensor):
        adr, dim = int(m.sensor_adr[i]), int(m.sensor_dim[i])
        rig.sensors[mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, i)] = slice(adr, adr + dim)
    for j in range(m.njnt):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        rig.dof[name] = int(m.jnt_dofadr[j])
        rig.qadr[name] = int(m.jnt_qposadr[j])
    rig.times = {"build_s": (t1 - t0) + (t4 - t3), "compile_s": (t2 - t1) + (t5 - t4),
                 "statics_s": t3 - t2}
    if friction is not None:
        apply_friction(rig, friction)
    return rig
