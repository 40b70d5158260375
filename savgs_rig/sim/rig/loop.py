"""Runs on the MuJoCo rig: static equilibrium, the stepping loop, the Trace.

Every run starts at rest at the static equilibrium, with the deflections zeroed
there (the thesis's procedure, section 3.4: settle, then take the settled states
as initial states). The exciter is driven kinematically: at each instant of the
sampling (and control) grid its slide or hinge gets the road's position and the
mean velocity to the next instant, and a large armature keeps that velocity in
between, so the road is linear between grid instants (exact for the held-velocity
highway, 7e-8 m off for the bump at a 1 ms grid). The physics runs in chunks of
``mj_step(m, d, n)`` between those instants; one copy of ``sensordata`` samples
a step (everything read is a sensor).

Timing of a sample: the sensors are computed by the forward pass at the start
of a step, so the sample at t_k is read after the first step of the chunk that
starts at t_k, with the exciter already at its t_k position.
"""

from __future__ import annotations

import math
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol

import mujoco
import numpy as np

from savgs_rig.errors import ControllerError, SimulationDiverged
from savgs_rig.model import roads
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.trace import BodyPoses, Trace
from savgs_rig.vehicle.configuration import CONFIGURATIONS, Configuration
from savgs_rig.vehicle.kinematics import actuator_stroke

# Bodies drawn in a recording, with the mesh part that draws each.
_POSE_BODIES = {"chassis": "chassis", "lower_arm": "lower_arm", "upper_arm": "upper_arm",
                "knuckle": "knuckle", "link": "link", "wheel": "wheel"}

# Contact force below which the tyre counts as lifted off [N] (the touch sensor
# reads exactly 0 without contact; 1 mN is far below the 6.4 N static load). The
# rig reports the force (Trace.tyre_force); metrics applies this rule to it.
LIFTOFF_FORCE = 1e-3

# A loop residual above this [m] means the step no longer resolves the constraints
# (measured: 0.4 um at the default step, 40-240 um where a too-coarse step turns
# the run into numerical garbage without a MuJoCo warning).
LOOP_BROKEN = 1e-5

# Settling time from the build pose [s]: the pose is the statics' equilibrium
# apart from the contact's micrometre penetration; the slowest mode (the body's,
# zeta ~0.8 at 4.7 Hz) decays by e^-23 per second.
SETTLE_NOMINAL = 1.0
# From nominal to the link's minimal state the equilibrium moves by ~4 deg of arm.
SETTLE_MINIMAL = 3.0


@contextmanager
def collect_mujoco_warnings():
    """Catch MuJoCo's warning messages instead of printing each (process-global).

    Yields the list the messages are appended to; the previous handler is restored
    on exit. :func:`warning_summary` turns them and the data's counters into one line.
    """
    got: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(got.append)
    try:
        yield got
    finally:
        mujoco.set_mju_user_warning(previous)


def warning_summary(d: mujoco.MjData | None, messages: list[str] | None = None) -> str:
    """One line: each MuJoCo warning type with its count (``d.warning[i].number``)
    and, if ``messages`` is given, how many messages MuJoCo emitted and the first of
    them; '' if there is nothing to say."""
    counts = _warning_counts(d) if d is not None else {}
    parts = [f"{k} x{v}" for k, v in counts.items() if v > 0]
    if not parts and not messages:
        return ""
    line = f"MuJoCo warnings: {', '.join(parts) or 'none counted in the run data'}"
    if messages:
        n = len(messages)
        line += f" ({n} message{'s' if n != 1 else ''}; first: {messages[0].strip()!r})"
    return line


class Controller(Protocol):
    """What the rig calls to drive the link (issue 4 plugs the LQR in here).

    Attributes
    ----------
    dt : float
        Control period [s], a multiple of the physics timestep.

    Methods
    -------
    update(t, meas) -> float
        Given the time [s] and the measurements at it (dict, see
        :func:`simulate_multibody`), return the link angle [rad] (rotation from the
        minimal state) to reach at ``t + dt``; the link moves at constant speed in
        between (one control period of computational delay).
    """

    dt: float

    def update(self, t: float, meas: dict[str, float]) -> float: ...


@dataclass
class Equilibrium:
    """Settled static state of a rig.

    Attributes
    ----------
    qpos : ndarray
        Generalised positions at rest.
    sensordata : ndarray
        Sensors at rest (deflections are measured from these).
    lower_arm_angle : float
        alpha_LA at rest [rad].
    link_d : float
        Link rotation from its minimal state [rad].
    residual_qvel : float
        Largest joint speed left after settling [m/s or rad/s].
    link_torque : float
        Torque holding the link at rest [N m] (eq. 3.3 with the static strut force).
    settle_s : float
        Wall time of the settling [s].
    """

    qpos: np.ndarray
    sensordata: np.ndarray
    lower_arm_angle: float
    link_d: float
    residual_qvel: float
    link_torque: float
    settle_s: float


def _new_data(rig: mb.Rig) -> mujoco.MjData:
    m = rig.model
    # A diverging run must stop with an error, not be reset to qpos0 silently.
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return mujoco.MjData(m)


def settle(rig: mb.Rig, link_d: float | None = None, duration: float | None = None
           ) -> Equilibrium:
    """Static equilibrium with the exciter at rest and the link locked at ``link_d``.

    Parameters
    ----------
    rig : Rig
    link_d : float, optional
        Link rotation from the minimal state [rad]; default nominal.
    duration : float, optional
        Settling time [s] (default 1 s at nominal, 3 s elsewhere).

    Returns
    -------
    Equilibrium
    """
    t0 = time.perf_counter()
    cfg, m = rig.cfg, rig.model
    link_d = cfg.nominal_link if link_d is None else link_d
    d = _new_data(rig)
    lock = rig.id(mujoco.mjtObj.mjOBJ_EQUALITY, "link_lock")
    target = link_d - cfg.nominal_link
    saved = float(m.eq_data[lock, 0])
    m.eq_data[lock, 0] = target
    try:
        d.qpos[rig.qadr["link_hinge"]] = target
        if duration is None:
            duration = SETTLE_NOMINAL if target == 0.0 else SETTLE_MINIMAL
        # The exciter is held at rest like in a run (every 10 ms: 3e-10 m of sag):
        # its armature alone would let the tyre load push it down by ~3 um per
        # second (6.9 N on 1e6 kg).
        ex = [j for j in ("post_z", "cam_hinge") if j in rig.qadr]
        n = max(1, int(round(1e-2 / m.opt.timestep)))
        for _ in range(int(round(duration / (n * m.opt.timestep)))):
            for j in ex:
                d.qpos[rig.qadr[j]] = 0.0
                d.qvel[rig.dof[j]] = 0.0
            mujoco.mj_step(m, d, n)
        for j in ex:
            d.qpos[rig.qadr[j]] = 0.0
            d.qvel[rig.dof[j]] = 0.0
        resid = float(np.max(np.abs(d.qvel)))
        # Body and wheel at rest (the light upper arm keeps a sub-micrometre chatter
        # of the loop constraint, ~1e-3 rad/s at a 1 ms step, that says nothing
        # about the equilibrium).
        moving = max(abs(float(d.qvel[rig.dof["chassis_z"]])),
                     abs(float(d.sensordata[rig.sensors["wheel_vel"]][2])))
        d.qvel[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        _check_finite(d, 0.0, "settling")
        sd = d.sensordata
        gap = float(np.linalg.norm(sd[rig.sensors["loop_knuckle"]] - sd[rig.sensors["loop_upper"]]))
        if gap > LOOP_BROKEN or moving > 1e-5:
            raise SimulationDiverged(
                f"the rig did not settle to a static equilibrium in {duration} s at step "
                f"{m.opt.timestep} s (loop residual {gap * 1e6:.1f} um, body or wheel "
                f"speed left {moving:.3g} m/s): use a finer timestep")
        ldof = rig.dof["link_hinge"]
        torque = float(d.qfrc_bias[ldof] - d.qfrc_passive[ldof])
        arm = cfg.alpha_la_eq + float(d.qpos[rig.qadr["lower_arm_hinge"]])
        eq = Equilibrium(qpos=d.qpos.copy(), sensordata=d.sensordata.copy(),
                         lower_arm_angle=arm,
                         link_d=link_d, residual_qvel=resid, link_torque=torque,
                         settle_s=time.perf_counter() - t0)
    finally:
        m.eq_data[lock, 0] = saved
    return eq


@lru_cache(maxsize=16)
def minimal_state_equilibrium(cfg: Configuration) -> float:
    """Equilibrium lower-arm angle with the link at its minimal state (d = 0) [rad].

    The strut's free length is set for the nominal state, so this is where the
    other state lands (SPEC section 2). A static property: settled once per
    configuration at a 1 ms step and cached.
    """
    rig = mb.build_rig(cfg, exciter="post", timestep=1e-3)
    return settle(rig, link_d=0.0).lower_arm_angle


@dataclass
class Linearisation:
    """The rig's own linear model at equilibrium, reduced to the quarter car.

    Attributes
    ----------
    k_eq, c_eq : float
        Equivalent suspension stiffness [N/m] and damping [N s/m].
    k_t, c_t : float
        Tyre stiffness [N/m] and damping [N s/m] seen at the wheel centre.
    mass : ndarray, shape (2, 2)
        Reduced mass matrix on (z_s, z_u) [kg] (off-diagonal: the arms' coupling).
    stiffness, damping : ndarray, shape (2, 2)
        Reduced stiffness [N/m] and damping [N s/m] matrices on (z_s, z_u).
    a : ndarray, shape (4, 4)
        Continuous state matrix on x = [z_s - z_u, z_u - z_r, dz_s, dz_u].
    """

    k_eq: float
    c_eq: float
    k_t: float
    c_t: float
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    a: np.ndarray


def linearise(rig: mb.Rig, eq: Equilibrium | None = None, eps: float = 1e-6
              ) -> Linearisation:
    """Linearise the rig at equilibrium with ``mujoco.mjd_transitionFD``.

    The discrete transition of the semi-implicit integrators is
    v+ = v + h (M + h D)^-1 f(q, v), D the damping integrated implicitly (joint
    and tendon damping); so the continuous stiffness and damping are
    K = -(M + h D) dv+/dq / h and C = -(M + h D) (dv+/dv - I) / h (using M alone
    would leak damping into K, NOTES). They are projected on the mechanism's
    feasible motions with the road still (:func:`mjcf_builder.feasible_motion`),
    parametrised by (z_s, z_u): K_r = T^T K T, C_r = T^T C T, M_r = T^T M T, which
    for the quarter car of SPEC section 3 is [[k, -k], [-k, k + k_t]] and so on.
    Soft constraints act only across the feasible motions, so they drop out.

    Parameters
    ----------
    rig : Rig
        Built with an exciter, integrator implicitfast or Euler.
    eq : Equilibrium, optional
        Settled state (default: settle now).
    eps : float
        Finite-difference step [m or rad].
    """
    m = rig.model
    if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        raise ValueError("linearise needs a semi-implicit integrator (implicitfast, Euler); "
                         "got RK4")
    eq = settle(rig) if eq is None else eq
    d = _new_data(rig)
    d.qpos[:] = eq.qpos
    mujoco.mj_forward(m, d)
    nv, h = m.nv, m.opt.timestep
    a = np.zeros((2 * nv + m.na, 2 * nv + m.na))
    mujoco.mjd_transitionFD(m, d, eps, True, a, None, None, None)
    dvdq, dvdv = a[nv:2 * nv, :nv], a[nv:2 * nv, nv:2 * nv]
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(m, d, mass)
    damp = np.diag(np.asarray(m.dof_damping, float))
    if m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        strut = rig.id(mujoco.mjtObj.mjOBJ_TENDON, "strut")
        jt = mb.tendon_jacobian(m, d, strut)
        damp = damp + float(m.tendon_damping[strut]) * np.outer(jt, jt)
    mt = mass + h * damp
    k_gen = -mt @ dvdq / h
    c_gen = -mt @ (dvdv - np.eye(nv)) / h
    basis, _ = mb.feasible_motion(m, d)
    k_r = basis.T @ k_gen @ basis
    c_r = basis.T @ c_gen @ basis
    m_r = basis.T @ mass @ basis
    k_r, c_r, m_r = [0.5 * (x + x.T) for x in (k_r, c_r, m_r)]
    k_eq, c_eq = k_r[0, 0], c_r[0, 0]
    k_t, c_t = k_r[1, 1] - k_eq, c_r[1, 1] - c_eq
    # State x = [z_s - z_u, z_u - z_r, dz_s, dz_u] with the road still (w = 0).
    to_z = np.array([[1.0, 1.0], [0.0, 1.0]])  # (z_s, z_u) from (x1, x2), z_r = 0
    minv = np.linalg.inv(m_r)
    a4 = np.zeros((4, 4))
    a4[0, 2], a4[0, 3], a4[1, 3] = 1.0, -1.0, 1.0
    a4[2:, :2] = -minv @ k_r @ to_z
    a4[2:, 2:] = -minv @ c_r
    return Linearisation(k_eq=float(k_eq), c_eq=float(c_eq), k_t=float(k_t), c_t=float(c_t),
                         mass=m_r, stiffness=k_r, damping=c_r, a=a4)


def _check_finite(d: mujoco.MjData, t: float, where: str) -> None:
    bad = [mujoco.mjtWarning(i).name for i in (mujoco.mjtWarning.mjWARN_BADQACC,
                                               mujoco.mjtWarning.mjWARN_BADQPOS,
                                               mujoco.mjtWarning.mjWARN_BADQVEL)
           if d.warning[i].number > 0]
    if bad or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
        raise SimulationDiverged(
            f"the multibody simulation diverged during {where} at t = {t:.4f} s "
            f"({warning_summary(d) or 'no MuJoCo warning'}; non-finite state)")


def _check_run(d: mujoco.MjData, recorded: np.ndarray, first: int, t: float,
               sample_dt: float) -> None:
    """Raise SimulationDiverged, with the time of the first bad sample, if the run blew up.

    ``recorded`` holds the samples since the last check, the first being number
    ``first``.
    """
    finite = np.all(np.isfinite(recorded), axis=1)
    if np.all(finite):
        try:
            _check_finite(d, t, "the run")
        except SimulationDiverged:
            pass
        else:
            return
    t_bad = (first + float(np.argmax(~finite))) * sample_dt if not np.all(finite) else t
    _check_finite(d, t_bad, "the run")
    raise SimulationDiverged(
        f"the multibody simulation diverged during the run at t = {t_bad:.4f} s "
        f"(non-finite sensor values)")


def _warning_counts(d: mujoco.MjData) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name.removeprefix("mjWARN_").lower(): int(d.warning[i].number)
            for i in range(int(mujoco.mjtWarning.mjNWARNING))}


# The cam's profile lives in ``roads`` (one implementation for the rig and the
# linear model); re-exported here, where the rig's road is made.
cam_road_height = roads.cam_road_height
cam_road_velocity = roads.cam_road_velocity


def _grid(duration: float, step: float, timestep: float, what: str) -> int:
    n = step / timestep
    if abs(n - round(n)) > 1e-6 * n or round(n) < 1:
        raise ValueError(f"{what} = {step} s must be a positive multiple of the timestep "
                         f"{timestep} s")
    return int(round(n))


def simulate_multibody(cfg: Configuration, road, *, duration: float,
                       timestep: float = mb.DEFAULT_TIMESTEP, exciter: str = "post",
                       sample_dt: float = 1e-3, controller: Controller | None = None,
                       record_poses: bool = True, pose_dt: float = 0.01) -> Trace:
    """Run the multibody rig over a road and return its Trace.

    MuJoCo's own warning messages are caught (:func:`collect_mujoco_warnings`) and
    summarised in one line with their counts: in the SimulationDiverged message of a
    run that goes bad, on stderr (and in ``diagnostics["mujoco_warning_summary"]``)
    for a run that completes with warnings.

    Parameters
    ----------
    cfg : Configuration
    road : roads object
        Gives ``height(t)`` [m] and ``velocity(t)`` [m/s]; the cam exciter needs
        ``cam_angle(t)`` [rad] and ``cam_rate(t)`` [rad/s] (a ``CamBump``).
    duration : float
        Simulated time [s]; samples at 0, sample_dt, ..., duration.
    timestep : float
        Physics step [s].
    exciter : {"post", "cam"}
        ``"post"``: a plate driven along ``road.height(t)``; ``"cam"``: an eccentric
        cam of eccentricity ``road.h_cam`` (5 mm by default; radii
        ``roads.CAM_RADIUS`` and ``roads.TYRE_RADIUS``) driven along
        ``road.cam_angle(t)``: the road is then the cam's exact profile
        (:func:`roads.cam_road_height`), whatever ``road.profile`` says.
    sample_dt : float
        Sampling period of the Trace [s], a multiple of ``timestep``.
    controller : Controller, optional
        Drives the link (see :class:`Controller`); None locks it at nominal.
        ``meas`` holds z_s, z_u, dz_s, dz_u, z_r, dz_r, body_acc, tyre_defl [m,
        m/s, m/s^2], link_angle [rad from the minimal state], link_speed [rad/s],
        strut_length [m] and strut_force [N, compression positive].
    record_poses : bool
        Record body poses for a 3D recording.
    pose_dt : float
        Pose sampling period [s], a multiple of ``sample_dt``.

    Returns
    -------
    Trace
        Deflections from the static equilibrium; ``diagnostics`` as described in
        ``notes/validation-multibody.md``.

    Raises
    ------
    ValueError
        Unknown exciter, a road the cam cannot make, or periods that are not
        multiples of the timestep.
    SimulationDiverged
        Non-finite state or a MuJoCo instability warning; the message gives the
        simulated time.
    ControllerError
        The controller returned a non-finite link angle.
    """
    with collect_mujoco_warnings() as messages:
        try:
            trace = _simulate(cfg, road, duration=duration, timestep=timestep,
                              exciter=exciter, sample_dt=sample_dt, controller=controller,
                              record_poses=record_poses, pose_dt=pose_dt)
        except SimulationDiverged as exc:
            extra = (f" [{len(messages)} MuJoCo warning message"
                     f"{'s' if len(messages) != 1 else ''}; first: {messages[0].strip()!r}]"
                     if messages else "")
            raise SimulationDiverged(f"{exc}{extra}") from None
    summary = ""
    if messages:
        counts = {k: v for k, v in trace.diagnostics["mujoco_warnings"].items() if v}
        summary = (f"MuJoCo warnings: {', '.join(f'{k} x{v}' for k, v in counts.items())} "
                   f"({len(messages)} message{'s' if len(messages) != 1 else ''}; first: "
                   f"{messages[0].strip()!r})")
        print(f"savgs-rig: {summary}", file=sys.stderr)
    trace.diagnostics["mujoco_warning_summary"] = summary
    return trace


def _simulate(cfg: Configuration, road, *, duration: float, timestep: float, exciter: str,
              sample_dt: float, controller: Controller | None, record_poses: bool,
              pose_dt: float) -> Trace:
    if exciter not in mb.EXCITERS:
        raise ValueError(f"unknown exciter {exciter!r}; valid: {', '.join(mb.EXCITERS)}")
    if exciter == "cam" and not (hasattr(road, "cam_angle") and hasattr(road, "cam_rate")):
        raise ValueError(
            f"exciter 'cam' can only make the cam bump (a road with cam_angle(t)); got "
            f"{type(road).__name__}: use exciter 'post' for it")
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    n_sample = _grid(duration, sample_dt, timestep, "sample_dt")
    n_pose = _grid(duration, pose_dt, sample_dt, "pose_dt") if record_poses else 0
    n_ctrl = _grid(duration, controller.dt, timestep, "controller.dt") if controller else 0
    n_chunk = math.gcd(n_sample, n_ctrl) if controller else n_sample
    n_samples = int(round(duration / sample_dt))
    n_chunks = n_samples * (n_sample // n_chunk)

    ecc = float(road.h_cam) if exciter == "cam" else mb.CAM_ECCENTRICITY
    rig = mb.build_rig(cfg, exciter=exciter, timestep=timestep, cam_eccentricity=ecc)
    eq = settle(rig)
    eq_min = minimal_state_equilibrium(cfg)
    m = rig.model
    d = _new_data(rig)
    d.qpos[:] = eq.qpos
    mujoco.mj_forward(m, d)
    S = rig.sensors

    # Chunk c covers [t_c, t_c+1), t_c = c dt_chunk. At t_c the exciter's qpos and
    # qvel get the road's position and the chunk's mean speed (the road is linear
    # within a chunk: exact for the held-velocity highway); the chunk's first step
    # is a separate mj_step call because its forward pass computes the sensors at
    # t_c (the sample), then mj_step(m, d, n - 1) does the rest.
    dt_chunk = n_chunk * timestep
    tau = np.arange(n_chunks + 1) * dt_chunk
    if exciter == "post":
        target = np.asarray(road.height(tau), float)
    else:
        target = np.asarray(road.cam_angle(tau), float)
    speed = np.diff(target) / dt_chunk
    ex_q = rig.qadr["post_z" if exciter == "post" else "cam_hinge"]
    ex_v = rig.dof["post_z" if exciter == "post" else "cam_hinge"]

    link_q, link_v = rig.qadr["link_hinge"], rig.dof["link_hinge"]
    lock = rig.id(mujoco.mjtObj.mjOBJ_EQUALITY, "link_lock")
    link_lo, link_hi = m.jnt_range[rig.id(mujoco.mjtObj.mjOBJ_JOINT, "link_hinge")]
    if controller is not None:
        d.eq_active[lock] = 0
    link_cmd = np.full(n_samples + 1, np.nan) if controller else None
    torque = np.zeros(n_samples + 1) if controller else None
    clipped = 0

    sens = np.empty((n_samples + 1, m.nsensordata))
    pose_ids = [rig.id(mujoco.mjtObj.mjOBJ_BODY, b) for b in _POSE_BODIES]
    pose_ids.append(rig.id(mujoco.mjtObj.mjOBJ_BODY, exciter))
    site_ef = [rig.id(mujoco.mjtObj.mjOBJ_SITE, s) for s in ("strut_bottom", "strut_top")]
    n_poses = n_samples // n_pose + 1 if record_poses else 0
    # Whole-array copies in the loop (a fancy-indexed copy costs ~10x more); the
    # bodies and sites are picked out afterwards.
    pos_buf = np.empty((n_poses, m.nbody, 3))
    quat_buf = np.empty((n_poses, m.nbody, 4))
    ef_buf = np.empty((n_poses, m.nsite, 3))

    qpos, qvel, sdata = d.qpos, d.qvel, d.sensordata
    xpos, xquat, site_xpos = d.xpos, d.xquat, d.site_xpos
    qacc = d.qacc  # view, bound once
    # The torque the kinematic drive applies to the link, along +d: the armature's
    # reaction -armature * qacc (see _link_drive_torque).
    link_arm = float(m.dof_armature[link_v])
    per_sample = n_sample // n_chunk
    per_ctrl = n_ctrl // n_chunk if controller else 0
    check_every = max(1, int(round(0.1 / dt_chunk)))
    ctx = _MeasContext(rig, eq, exciter) if controller else None
    step = mujoco.mj_step
    tgt, spd = target.tolist(), speed.tolist()
    checked = 0

    def control(c: int, sample: int) -> None:
        nonlocal clipped
        t_c = c * dt_chunk
        cmd = float(controller.update(t_c, ctx.measure(sdata)))
        if not math.isfinite(cmd):
            raise ControllerError(
                f"the controller returned link angle {cmd} at t = {t_c:.4f} s; "
                f"expected a finite angle [rad] from the link's minimal state")
        rel = cmd - cfg.nominal_link
        if rel < link_lo or rel > link_hi:
            clipped += 1
            rel = min(max(rel, link_lo), link_hi)
        # Constant speed to the command over one control period (from now, one
        # physics step after t_c: the chunk's first step has been taken).
        qvel[link_v] = (rel - qpos[link_q]) / controller.dt
        link_cmd[sample] = rel + cfg.nominal_link

    t_start = time.perf_counter()
    rest = n_chunk - 1
    if controller is None:
        # Passive: one chunk per sample; the fewest Python operations per chunk.
        for c in range(n_chunks):
            qpos[ex_q] = tgt[c]
            qvel[ex_v] = spd[c]
            step(m, d, 1)
            sens[c] = sdata
            if record_poses and c % n_pose == 0:
                i = c // n_pose
                pos_buf[i] = xpos
                quat_buf[i] = xquat
                ef_buf[i] = site_xpos
            if rest:
                step(m, d, rest)
            if c % check_every == check_every - 1:
                _check_run(d, sens[checked:c + 1], checked, (c + 1) * dt_chunk, sample_dt)
                checked = c + 1
    else:
        for c in range(n_chunks):
            qpos[ex_q] = tgt[c]
            qvel[ex_v] = spd[c]
            step(m, d, 1)
            k = c // per_sample
            if c % per_sample == 0:
                sens[k] = sdata
                torque[k] = -link_arm * qacc[link_v]
                if record_poses and k % n_pose == 0:
                    i = k // n_pose
                    pos_buf[i] = xpos
                    quat_buf[i] = xquat
                    ef_buf[i] = site_xpos
            if c % per_ctrl == 0:
                control(c, k)
            if rest:
                step(m, d, rest)
            if c % check_every == check_every - 1:
                _check_run(d, sens[checked:k + 1], checked, (c + 1) * dt_chunk, sample_dt)
                checked = k + 1
    # The last sample, at t = duration: a forward pass with the exciter there.
    qpos[ex_q] = tgt[n_chunks]
    mujoco.mj_forward(m, d)
    sens[n_samples] = sdata
    if controller is not None:
        torque[n_samples] = -link_arm * d.qacc[link_v]
    if record_poses and n_samples % n_pose == 0:
        i = n_samples // n_pose
        pos_buf[i], quat_buf[i], ef_buf[i] = xpos, xquat, site_xpos
    wall = time.perf_counter() - t_start
    _check_run(d, sens[checked:], checked, duration, sample_dt)
    loop = np.linalg.norm(sens[:, S["loop_knuckle"]] - sens[:, S["loop_upper"]], axis=1)
    if np.max(loop) > LOOP_BROKEN:
        bad = int(np.argmax(loop > LOOP_BROKEN))
        raise SimulationDiverged(
            f"the multibody simulation diverged at t = {bad * sample_dt:.4f} s: the wishbone "
            f"loop opened by {np.max(loop) * 1e6:.1f} um (expected < 1 um; above "
            f"{LOOP_BROKEN * 1e6:.0f} um the step {timestep} s does not resolve the "
            f"constraints: use a finer timestep)")

    trace = _to_trace(rig, eq, road, sens, sample_dt, exciter)
    steps = n_chunks * n_chunk
    if controller is not None:
        trace.link_angle = sens[:, S["link_angle"]][:, 0] + cfg.nominal_link
        trace.link_speed = sens[:, S["link_speed"]][:, 0]
        trace.link_angle_cmd = _hold(link_cmd)
        trace.link_torque = torque
        # Power the drive delivers to the link (positive: the actuator drives the
        # suspension; negative: the strut drives the actuator), link_load's convention.
        trace.link_power = torque * trace.link_speed
        stroke = actuator_stroke(cfg, trace.link_angle)  # the controller's x1 (one arm angle)
        trace.strut_defl = trace.susp_defl - stroke
    if record_poses:
        trace.bodies = _poses(rig, pos_buf[:, pose_ids], quat_buf[:, pose_ids],
                              ef_buf[:, site_ef], list(_POSE_BODIES) + [exciter])
    diag = trace.diagnostics
    diag.update({
        "model": "multibody",
        "exciter": exciter,
        "timestep_s": timestep,
        "sample_dt_s": sample_dt,
        "steps": steps,
        "wall_s": wall,
        "wall_per_step_s": wall / steps,
        "realtime_factor": duration / wall,
        "mujoco_warnings": _warning_counts(d),
        "build_s": rig.times["build_s"],
        "compile_s": rig.times["compile_s"],
        "statics_s": rig.times["statics_s"],
        "equilibrium_s": eq.settle_s,
        "equilibrium_lower_arm_angle_rad": eq.lower_arm_angle,
        "equilibrium_lower_arm_angle_deg": math.degrees(eq.lower_arm_angle),
        "equilibrium_lower_arm_angle_minimal_link_deg": math.degrees(eq_min),
        "equilibrium_residual_qvel": eq.residual_qvel,
        "strut_free_length_m": rig.statics.free_length,
        "strut_static_force_n": rig.statics.strut_force,
        "strut_extra_force_n": rig.statics.extra_strut_force,
        "link_static_torque_nm": eq.link_torque,
        "link_control": "kinematic" if controller else "locked",
        "link_torque_source": ("drive reaction -armature * qacc at the link hinge (strut, "
                               "gravity, inertia and constraint terms)") if controller else None,
        "link_clipped_samples": clipped,
        "meshes_match_configuration": CONFIGURATIONS.get(cfg.name) == cfg,
    })
    if exciter == "cam":
        diag.update(_cam_check(rig, road, trace))
    return trace


# The link's drive torque. The link hinge carries the drive's armature J_a (1e6) on
# top of the link's own inertia. For the physical link (inertia row M_p) the
# equation of motion at its dof is (M_p qacc)_link = f_passive - f_bias +
# f_constraint + T, T the drive's torque; the model solves (M_p qacc)_link + J_a
# qacc_link = f_passive - f_bias + f_constraint. So T = -J_a qacc_link exactly, with
# the strut's force, gravity, the link's inertia (its coupling to the chassis's
# acceleration included) and any end-stop force in it: what ``mj_inverse`` gives on
# the model without the armature (tests/test_rig_quantities.py checks both). Left
# out are the impulses I_link * (change of speed) at the control instants, where the
# drive resets the speed (I_link about 1e-7 kg m^2). Positive along increasing d,
# the convention of ``link_load`` (the hinge turns about -x, so qpos grows with d).


class _MeasContext:
    """Turns a sensordata row into the controller's measurement dict."""

    def __init__(self, rig: mb.Rig, eq: Equilibrium, exciter: str):
        s = rig.sensors
        self.i = {k: s[k].start for k in s}
        self.e = eq.sensordata
        self.k, self.c = rig.cfg.k_sus, rig.cfg.c_sus
        self.l0 = rig.statics.free_length
        self.g = -float(rig.model.opt.gravity[2])
        self.nom = rig.cfg.nominal_link
        self.exciter = exciter
        self._eq = (float(self.e[self.i["chassis_z"]]), float(self.e[self.i["wheel_pos"] + 2]))
        self._s2 = (mb.CAM_RADIUS + mb.TYRE_RADIUS) ** 2
        self._ecc = rig.layout.cam_eccentricity
        self._root0 = math.sqrt(self._s2 - self._ecc ** 2)

    def measure(self, sd: np.ndarray) -> dict[str, float]:
        # Plain floats (one tolist per call): this runs at every control step.
        i = self.i
        row = sd.tolist()
        e = self._eq
        ex_pos, ex_vel = row[i["exciter_pos"]], row[i["exciter_vel"]]
        z_s = row[i["chassis_z"]] - e[0]
        z_u = row[i["wheel_pos"] + 2] - e[1]
        if self.exciter == "post":
            z_r, dz_r = ex_pos, ex_vel
        else:
            ce, se = math.cos(ex_pos), math.sin(ex_pos)
            ecc, s2 = self._ecc, self._s2
            root = math.sqrt(s2 - (ecc * ce) ** 2)
            z_r = ecc * se + root - self._root0          # cam_road_height, scalar
            dz_r = ex_vel * (ecc * ce + ecc * ecc * ce * se / root)  # cam_road_velocity
        length, vel = row[i["strut_length"]], row[i["strut_vel"]]
        return {
            "z_s": z_s, "z_u": z_u, "dz_s": row[i["chassis_vz"]],
            "dz_u": row[i["wheel_vel"] + 2], "z_r": z_r, "dz_r": dz_r,
            "body_acc": row[i["chassis_acc"] + 2] - self.g,
            "tyre_defl": z_u - z_r,
            "link_angle": row[i["link_angle"]] + self.nom,
            "link_speed": row[i["link_speed"]],
            "strut_length": length,
            "strut_force": self.k * (self.l0 - length) - self.c * vel,
        }


def _hold(x: np.ndarray) -> np.ndarray:
    """Forward-fill NaNs (commands are set at control instants only)."""
    ok = ~np.isnan(x)
    idx = np.maximum.accumulate(np.where(ok, np.arange(len(x)), 0))
    return x[idx]  # leading NaNs map to x[0], itself NaN


def _to_trace(rig: mb.Rig, eq: Equilibrium, road, sens: np.ndarray, sample_dt: float,
              exciter: str) -> Trace:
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
    if exciter == "post":
        z_r = col("exciter_pos")
        dz_r = col("exciter_vel")
        normal_z = 1.0
    else:
        ecc = rig.layout.cam_eccentricity
        theta = col("exciter_pos")
        z_r = cam_road_height(theta, eccentricity=ecc)
        dz_r = cam_road_velocity(theta, col("exciter_vel"), eccentricity=ecc)
        normal_z = roads.cam_contact_normal_z(theta, eccentricity=ecc)
    # The tyre-road force: the contact's normal force (touch sensor, exactly 0 when
    # lifted off), its vertical part (the cam's normal leans by up to 5 deg). It
    # carries the contact body's 10 g besides the static load (m_s + m_u) g.
    tyre_force = touch * normal_z
    ref = rig.statics.tyre_springref
    spring = cfg.k_t * (col("tyre_slide") - ref) + cfg.c_t * col("tyre_slide_vel")
    susp = z_s - z_u
    loop = np.linalg.norm(sens[:, S["loop_knuckle"]] - sens[:, S["loop_upper"]], axis=1)
    strut_stop = np.abs(col("strut_stop_force")) > 0.0
    arm_stop = np.abs(col("arm_stop_force")) > 0.0
    patch = col("patch_pos", 2) - col0("patch_pos", 2)
    # Contact penetration change: the contact body's travel beyond the road's.
    slide = col("tyre_slide") - col0("tyre_slide")
    penetration = -(z_u + slide - z_r)
    diu = z_u
    dhz_dIz = float(np.polyfit(diu, patch, 1)[0]) if np.ptp(diu) > 1e-6 else float("nan")
    tr = Trace(t=t, z_r=z_r, dz_r=dz_r, z_s=z_s, z_u=z_u, dz_s=col("chassis_vz"),
               dz_u=col("wheel_vel", 2), body_acc=body_acc, susp_defl=susp,
               strut_defl=susp.copy(), tyre_defl=z_u - z_r, tyre_force=tyre_force,
               strut_stop=strut_stop, arm_stop=arm_stop)
    tr.diagnostics.update({
        "max_loop_residual_m": float(np.max(loop)),
        "max_contact_penetration_change_m": float(np.max(np.abs(penetration))),
        "dHz_dIz": dhz_dIz,
        "track_change_m": float(np.ptp(col("wheel_pos", 1))),
        "static_tyre_spring_force_n": float(spring[0]),
        "static_contact_force_n": float(tyre_force[0]),
        "series": {"z_r_formula": np.asarray(_formula_height(road, t), float),
                   "dz_r_formula": np.asarray(_formula_velocity(road, t), float),
                   "loop_residual": loop, "contact_force": touch,
                   "tyre_spring_force": spring,
                   "strut_length": col("strut_length")},
    })
    return tr


def _formula_height(road, t):
    """Eq. 3.69 for a cam bump, else the road's own height [m]."""
    return road.formula_height(t) if hasattr(road, "formula_height") else road.height(t)


def _formula_velocity(road, t):
    return road.formula_velocity(t) if hasattr(road, "formula_velocity") else road.velocity(t)


def _cam_check(rig: mb.Rig, road, trace: Trace) -> dict:
    """The cam's road against eq. 3.69, and its servo's speed and torque."""
    m = rig.model
    t = trace.t
    theta = np.asarray(road.cam_angle(t), float)
    rate = np.asarray(road.cam_rate(t), float)
    acc = np.gradient(rate, t)
    f = trace.diagnostics["series"]["contact_force"]
    cam = rig.id(mujoco.mjtObj.mjOBJ_BODY, "cam")
    e = rig.layout.cam_eccentricity
    s = mb.CAM_RADIUS + mb.TYRE_RADIUS
    # Contact normal from the disc's centre to the tyre's centre (x-z plane).
    cx, cz = e * np.cos(theta), e * np.sin(theta)
    zc = cam_road_height(theta, eccentricity=e) + math.sqrt(s**2 - e**2)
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
    rms_diff = float(np.sqrt(np.mean((trace.z_r - z_formula)**2)))
    exact = cam_road_height(theta, eccentricity=e, radius_sum=s)
    default = e == mb.CAM_ECCENTRICITY
    return {
        "cam_eccentricity_m": e,
        "cam_radius_m": mb.CAM_RADIUS,
        "tyre_radius_m": mb.TYRE_RADIUS,
        "cam_drawing": ("meshes/cam.stl, the cam simulated" if default else
                        f"meshes/cam.stl draws the default {mb.CAM_ECCENTRICITY * 1e3:g} mm cam; "
                        f"the simulated cam has {e * 1e3:g} mm eccentricity"),
        # The road the rig applied against the cam's exact profile at the commanded
        # angle: the cam's motion is prescribed, so this is the drive's tracking.
        "cam_road_vs_profile_max_diff_m": float(np.max(np.abs(trace.z_r - exact))),
        "cam_road_peak_m": float(np.max(trace.z_r)),
        "formula_road_peak_m": peak_f,
        # NaN when the run ends before the bump (no peak to compare).
        "cam_road_peak_error_rel": (float(np.max(trace.z_r)) / peak_f - 1.0 if peak_f > 0
                                    else float("nan")),
        "cam_road_rms_diff_rel_peak": rms_diff / peak if peak > 0 else float("nan"),
        "cam_road_max_diff_m": float(np.max(np.abs(trace.z_r - z_formula))),
        "cam_peak_speed_rad_s": float(np.max(omega)),
        "cam_peak_torque_nm": float(np.max(np.abs(torque))),
        "cam_servo_within_limits": bool(np.all(np.abs(torque) <= avail)),
        "cam_servo_limits": {"stall_torque_nm": mb.MG996R_STALL_TORQUE,
                             "no_load_speed_rad_s": mb.MG996R_NO_LOAD_SPEED,
                             "source": "actuators.MG996R_4V8 (datasheet, 4.8 V)"},
    }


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


def _poses(rig: mb.Rig, pos: np.ndarray, quat: np.ndarray, ef: np.ndarray,
           names: list[str]) -> dict[str, BodyPoses]:
    from savgs_rig.sim.rig import meshes

    tag = rig.cfg.name.lower()
    config_parts = set(meshes.config_parts(rig.cfg))
    out = {}
    for i, name in enumerate(names):
        fname = f"{tag}_{name}.stl" if name in config_parts else f"{name}.stl"
        out[name] = BodyPoses(pos=pos[:, i].copy(), quat=quat[:, i].copy(),
                              mesh=f"meshes/{fname}")
    # The strut as a telescope: body at E pointing to F, rod at F pointing to E.
    e, f = ef[:, 0], ef[:, 1]
    out["strut_body"] = BodyPoses(pos=e.copy(), quat=_quat_z_to(f - e),
                                  mesh="meshes/strut_body.stl")
    out["strut_rod"] = BodyPoses(pos=f.copy(), quat=_quat_z_to(e - f),
                                 mesh="meshes/strut_rod.stl")
    return out


def _quat_z_to(v: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) turning +z onto each row of ``v`` (here in the y-z plane)."""
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    # Rotation about x by phi takes z to (0, -sin phi, cos phi).
    phi = np.arctan2(-v[:, 1], v[:, 2])
    return np.column_stack([np.cos(phi / 2), np.sin(phi / 2), np.zeros_like(phi),
                            np.zeros_like(phi)])
