"""The Trace of a rig run, assembled from its samples, and the rig's diagnostics.

:func:`assemble` turns the recorded sensor rows into the Trace's signals (the
deflections from the equilibrium's sensors), its series and its
:class:`~savgs_rig.sim.trace.RigDiagnostics`; :func:`cam_check` checks the cam's
road and servo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from savgs_rig.model import roads
from savgs_rig.signals import rms
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig.equilibrium import Equilibrium
from savgs_rig.sim.rig.feedback import LinkCommand
from savgs_rig.sim.rig.layout import link_angle
from savgs_rig.sim.rig.sampling import SampleRecorder
from savgs_rig.sim.trace import CamCheck, RigDiagnostics, ServoLimits, Trace
from savgs_rig.vehicle.configuration import CONFIGURATIONS
from savgs_rig.vehicle.kinematics import actuator_stroke


@dataclass(frozen=True)
class RunTiming:
    """How a run was stepped: sampling period and physics step [s], steps, loop wall [s],
    simulated duration [s], and MuJoCo's warning counts at its end."""

    sample_dt: float
    timestep: float
    steps: int
    wall_s: float
    duration: float
    mujoco_warnings: dict[str, int]


def assemble(rig: mb.Rig, eq: Equilibrium, minimal_arm_angle: float, road,
             rec: SampleRecorder, command: LinkCommand | None, run: RunTiming) -> Trace:
    """The Trace of a run.

    Parameters
    ----------
    rig : Rig
    eq : Equilibrium
        The run's starting equilibrium.
    minimal_arm_angle : float
        Equilibrium lower-arm angle with the link at its minimal state [rad].
    road : roads object
    rec : SampleRecorder
        The run's samples.
    command : LinkCommand or None
        The control calls of an active run.
    run : RunTiming
    """
    trace, measured = _passive_signals(rig, eq, road, rec.sensors, run.sample_dt)
    if command is not None:
        _active_signals(rig, eq, trace, rec, command)
    if rec.pose_every:
        trace.bodies = rec.poses()
    trace.rig_diagnostics = _diagnostics(rig, eq, minimal_arm_angle, measured, command, run,
                                         cam_check(rig, road, trace)
                                         if rig.exciter == "cam" else None)
    return trace


def _active_signals(rig: mb.Rig, eq: Equilibrium, trace: Trace, rec: SampleRecorder,
                    command: LinkCommand) -> None:
    cfg, s = rig.cfg, rig.sensors
    trace.link_angle = link_angle(cfg, rec.sensors[:, s["link_angle"]][:, 0])
    trace.link_speed = rec.sensors[:, s["link_speed"]][:, 0]
    trace.link_angle_cmd = hold(command.commands)
    trace.link_torque = rec.torque
    if hasattr(command, "motor_off"):   # the physical servo's board, per control call
        trace.diagnostics["servo_calls"] = {
            "motor_off": np.asarray(command.motor_off, dtype=float),
            "flank": np.asarray(command.flank, dtype=float)}
    # Power the drive delivers to the link (positive: the actuator drives the
    # suspension; negative: the strut drives the actuator), link_load's convention.
    trace.link_power = rec.torque * trace.link_speed
    stroke = actuator_stroke(cfg, trace.link_angle)  # the controller's x1 (one arm angle)
    trace.strut_defl = trace.susp_defl - stroke


def _diagnostics(rig: mb.Rig, eq: Equilibrium, minimal_arm_angle: float, measured: dict,
                 command: LinkCommand | None, run: RunTiming, cam: CamCheck | None
                 ) -> RigDiagnostics:
    cfg, times = rig.cfg, rig.times
    active = command is not None
    return RigDiagnostics(
        **measured,
        model="multibody",
        exciter=rig.exciter,
        timestep_s=run.timestep,
        sample_dt_s=run.sample_dt,
        steps=run.steps,
        wall_s=run.wall_s,
        wall_per_step_s=run.wall_s / run.steps,
        realtime_factor=run.duration / run.wall_s,
        mujoco_warnings=run.mujoco_warnings,
        build_s=times["build_s"],
        compile_s=times["compile_s"],
        statics_s=times["statics_s"],
        equilibrium_s=eq.settle_s,
        equilibrium_lower_arm_angle_rad=eq.lower_arm_angle,
        equilibrium_lower_arm_angle_deg=math.degrees(eq.lower_arm_angle),
        equilibrium_lower_arm_angle_minimal_link_deg=math.degrees(minimal_arm_angle),
        equilibrium_residual_qvel=eq.residual_qvel,
        strut_free_length_m=rig.statics.free_length,
        strut_static_force_n=rig.statics.strut_force,
        strut_extra_force_n=rig.statics.extra_strut_force,
        link_static_torque_nm=eq.link_torque,
        link_control=("locked" if not active else "kinematic" if rig.link_servo is None
                      else "physical servo"),
        link_torque_source=(None if not active else
                            ("drive reaction -armature * qacc at the link hinge (strut, "
                             "gravity, inertia and constraint terms)")
                            if rig.link_servo is None else
                            "the servo's flank force on the link (limit force of the "
                            "play tendon servo_play)"),
        link_clipped_samples=command.clipped if active else 0,
        meshes_match_configuration=CONFIGURATIONS.get(cfg.name) == cfg,
        cam=cam,
    )


def hold(x: np.ndarray) -> np.ndarray:
    """Forward-fill NaNs (commands are set at control instants only)."""
    ok = ~np.isnan(x)
    idx = np.maximum.accumulate(np.where(ok, np.arange(len(x)), 0))
    return x[idx]  # leading NaNs map to x[0], itself NaN


def loop_residual(rig: mb.Rig, sens: np.ndarray) -> np.ndarray:
    """The wishbone loop's gap at each sample row of ``sens`` [m]."""
    s = rig.sensors
    return np.linalg.norm(sens[:, s["loop_knuckle"]] - sens[:, s["loop_upper"]], axis=1)


def _passive_signals(rig: mb.Rig, eq: Equilibrium, road, sens: np.ndarray, sample_dt: float
                     ) -> tuple[Trace, dict]:
    """The Trace with the locked link's signals and its series, and the measured
    diagnostics (loop residual, penetration, dHz/dIz, track change, static forces)."""
    cfg, S, e = rig.cfg, rig.sensors, eq.sensordata

    def col(name, k=0):
        return sens[:, S[name].start + k]

    def col0(name, k=0):
        return e[S[name].start + k]

    n = sens.shape[0]
    t = np.arange(n) * sample_dt
    z_s = col("chassis_z") - col0("chassis_z")
    z_u = col("wheel_pos", 2) - col0("wheel_pos", 2)
    g = -float(rig.model.opt.gravity[2])
    body_acc = col("chassis_acc", 2) - g
    touch = col("tyre_touch")
    if rig.exciter == "post":
        z_r = col("exciter_pos")
        dz_r = col("exciter_vel")
        normal_z = 1.0
    else:
        ecc = rig.layout.cam_eccentricity
        theta = col("exciter_pos")
        z_r = roads.cam_road_height(theta, eccentricity=ecc)
        dz_r = roads.cam_road_velocity(theta, col("exciter_vel"), eccentricity=ecc)
        normal_z = roads.cam_contact_normal_z(theta, eccentricity=ecc)
    # The tyre-road force: the contact's normal force (touch sensor, exactly 0 when
    # lifted off), its vertical part (the cam's normal leans by up to 5 deg). It
    # carries the contact body's 10 g besides the static load (m_s + m_u) g.
    tyre_force = touch * normal_z
    ref = rig.statics.tyre_springref
    spring = cfg.k_t * (col("tyre_slide") - ref) + cfg.c_t * col("tyre_slide_vel")
    susp = z_s - z_u
    loop = loop_residual(rig, sens)
    strut_stop = np.abs(col("strut_stop_force")) > 0.0
    arm_stop = np.abs(col("arm_stop_force")) > 0.0
    patch = col("patch_pos", 2) - col0("patch_pos", 2)
    # Contact penetration change: the contact body's travel beyond the road's.
    slide = col("tyre_slide") - col0("tyre_slide")
    penetration = -(z_u + slide - z_r)
    dhz_diz = float(np.polyfit(z_u, patch, 1)[0]) if np.ptp(z_u) > 1e-6 else float("nan")
    tr = Trace(t=t, z_r=z_r, dz_r=dz_r, z_s=z_s, z_u=z_u, dz_s=col("chassis_vz"),
               dz_u=col("wheel_vel", 2), body_acc=body_acc, susp_defl=susp,
               strut_defl=susp.copy(), tyre_defl=z_u - z_r, tyre_force=tyre_force,
               strut_stop=strut_stop, arm_stop=arm_stop,
               # the contact force at the settled equilibrium (the exciter at rest)
               tyre_static_force=float(col0("tyre_touch")
                                       * np.atleast_1d(normal_z)[0]))
    tr.series.update({"z_r_formula": np.asarray(_formula_height(road, t), float),
                      "dz_r_formula": np.asarray(_formula_velocity(road, t), float),
                      "loop_residual": loop, "contact_force": touch,
                      "tyre_spring_force": spring,
                      "strut_length": col("strut_length")})
    measured = {
        "max_loop_residual_m": float(np.max(loop)),
        "max_contact_penetration_change_m": float(np.max(np.abs(penetration))),
        "dHz_dIz": dhz_diz,
        "track_change_m": float(np.ptp(col("wheel_pos", 1))),
        "static_tyre_spring_force_n": float(spring[0]),
        "static_contact_force_n": float(tyre_force[0]),
    }
    return tr, measured


def _formula_height(road, t):
    """Eq. 3.69 for a cam bump, else the road's own height [m]."""
    return road.formula_height(t) if hasattr(road, "formula_height") else road.height(t)


def _formula_velocity(road, t):
    return road.formula_velocity(t) if hasattr(road, "formula_velocity") else road.velocity(t)


def cam_check(rig: mb.Rig, road, trace: Trace) -> CamCheck:
    """The cam's road against eq. 3.69, and its servo's speed and torque."""
    m = rig.model
    t = trace.t
    theta = np.asarray(road.cam_angle(t), float)
    rate = np.asarray(road.cam_rate(t), float)
    acc = np.gradient(rate, t)
    f = trace.series["contact_force"]
    cam = rig.id(mujoco.mjtObj.mjOBJ_BODY, "cam")
    e = rig.layout.cam_eccentricity
    s = mb.CAM_RADIUS + mb.TYRE_RADIUS
    # Contact normal from the disc's centre to the tyre's centre (x-z plane).
    cx, cz = e * np.cos(theta), e * np.sin(theta)
    zc = roads.cam_road_height(theta, eccentricity=e) + math.sqrt(s**2 - e**2)
    nx, nz = -cx, zc - cz
    norm = np.hypot(nx, nz)
    nx, nz = nx / norm, nz / norm
    j_axis = _axis_inertia(m, cam)
    com_x = float(m.body_ipos[cam][0])
    g = -float(m.opt.gravity[2])
    torque = (j_axis * acc + f * e * (np.cos(theta) * nz - np.sin(theta) * nx)
              + float(m.body_mass[cam]) * g * com_x * np.cos(theta))
    omega = np.abs(rate)
    avail = mb.MG996R_STALL_TORQUE * np.clip(1.0 - omega / mb.MG996R_NO_LOAD_SPEED, 0.0, None)
    z_formula = np.asarray(_formula_height(road, t), float)
    peak_f = float(np.max(z_formula))
    peak = float(road.bump_height) if hasattr(road, "bump_height") else peak_f
    rms_diff = rms(trace.z_r - z_formula)
    exact = roads.cam_road_height(theta, eccentricity=e, radius_sum=s)
    default = e == mb.CAM_ECCENTRICITY
    return CamCheck(
        cam_eccentricity_m=e,
        cam_radius_m=mb.CAM_RADIUS,
        tyre_radius_m=mb.TYRE_RADIUS,
        cam_drawing=("meshes/cam.stl, the cam simulated" if default else
                     f"meshes/cam.stl draws the default {mb.CAM_ECCENTRICITY * 1e3:g} mm cam; "
                     f"the simulated cam has {e * 1e3:g} mm eccentricity"),
        # The road the rig applied against the cam's exact profile at the commanded
        # angle: the cam's motion is prescribed, so this is the drive's tracking.
        cam_road_vs_profile_max_diff_m=float(np.max(np.abs(trace.z_r - exact))),
        cam_road_peak_m=float(np.max(trace.z_r)),
        formula_road_peak_m=peak_f,
        # NaN when the run ends before the bump (no peak to compare).
        cam_road_peak_error_rel=(float(np.max(trace.z_r)) / peak_f - 1.0 if peak_f > 0
                                 else float("nan")),
        cam_road_rms_diff_rel_peak=rms_diff / peak if peak > 0 else float("nan"),
        cam_road_max_diff_m=float(np.max(np.abs(trace.z_r - z_formula))),
        cam_peak_speed_rad_s=float(np.max(omega)),
        cam_peak_torque_nm=float(np.max(np.abs(torque))),
        cam_servo_within_limits=bool(np.all(np.abs(torque) <= avail)),
        cam_servo_limits=ServoLimits(stall_torque_nm=mb.MG996R_STALL_TORQUE,
                                     no_load_speed_rad_s=mb.MG996R_NO_LOAD_SPEED,
                                     source="actuators.MG996R_4V8 (datasheet, 4.8 V)"),
    )


def _axis_inertia(m: mujoco.MjModel, body: int) -> float:
    """Moment of inertia of a body about its joint's axis through the joint [kg m^2]."""
    jnt = int(m.body_jntadr[body])
    axis = np.asarray(m.jnt_axis[jnt], float)
    q = np.asarray(m.body_iquat[body], float)
    r = np.zeros(9)
    mujoco.mju_quat2Mat(r, q)
    r = r.reshape(3, 3)
    inertia = r @ np.diag(m.body_inertia[body]) @ r.T
    c = np.asarray(m.body_ipos[body], float)
    mass = float(m.body_mass[body])
    parallel = mass * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
    return float(axis @ (inertia + parallel) @ axis)
