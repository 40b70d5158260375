"""Runs on the MuJoCo rig: the stepping loop from the static equilibrium to the Trace.

Every run starts at rest at the static equilibrium (:mod:`equilibrium`), with the
deflections zeroed there (the thesis's procedure, section 3.4). The exciter is
driven kinematically (:mod:`exciter`): at each instant of the sampling (and
control) grid its slide or hinge gets the road's position and the mean velocity to
the next instant. The physics runs in chunks of ``mj_step(m, d, n)`` between those
instants; :mod:`sampling` records the sensors (one copy of ``sensordata`` a step:
everything read is a sensor) and the poses; :mod:`feedback` makes the controller's
measurement and applies its command; :mod:`checks` stops a run that diverges;
:mod:`assembly` makes the Trace and its diagnostics.

Reuse: the compiled rig at its static equilibrium is kept per process
(:func:`rig_at_equilibrium`, the last :data:`RIG_CACHE_SIZE` of (configuration,
exciter, step, cam, friction, physical servo)); each run gets a fresh ``MjData`` set to that
equilibrium, so a run's numbers do not depend on what ran before it in the process
(a sweep's worker runs many points; ``tests/test_sweep_engine.py`` checks the rows
equal). The rig diagnostics' build and settle times are then those of the build.

Timing of a sample: the sensors are computed by the forward pass at the start
of a step, so the sample at t_k is read after the first step of the chunk that
starts at t_k, with the exciter already at its t_k position.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from functools import lru_cache

import mujoco

from savgs_rig.errors import ControllerError, SimulationDiverged
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig.assembly import RunTiming, assemble, loop_residual
from savgs_rig.sim.rig.checks import (
    check_loop,
    check_run,
    collect_mujoco_warnings,
    grid,
    message_count,
    warning_counts,
    warning_summary,
)
from savgs_rig.sim.rig.equilibrium import (
    Equilibrium,
    Linearisation,
    linearise,
    minimal_state_equilibrium,
    new_data,
    settle,
)
from savgs_rig.sim.rig.exciter import Exciter, cam_eccentricity, check_exciter
from savgs_rig.sim.rig.feedback import Controller, LinkCommand, Measurement
from savgs_rig.sim.rig.link_servo import restore_drive
from savgs_rig.sim.rig.sampling import SampleRecorder
from savgs_rig.sim.rig.servo_command import ServoCommand, place_gear
from savgs_rig.sim.trace import Trace
from savgs_rig.vehicle.configuration import Configuration

# What callers of the rig use from here (the pieces live in the modules named above).
__all__ = ["Controller", "ControllerError", "Equilibrium", "Linearisation",
           "SimulationDiverged", "collect_mujoco_warnings", "linearise",
           "minimal_state_equilibrium", "settle", "simulate_multibody", "warning_summary"]

#: Compiled rigs kept per process (a sweep over both configurations, two exciters...).
RIG_CACHE_SIZE = 8

# Simulated time between two divergence checks [s].
CHECK_PERIOD = 0.1


def simulate_multibody(cfg: Configuration, road, *, duration: float,
                       timestep: float = mb.DEFAULT_TIMESTEP, exciter: str = "post",
                       sample_dt: float = 1e-3, controller: Controller | None = None,
                       record_poses: bool = True, pose_dt: float = 0.01,
                       friction: mb.RigFriction | None = None,
                       link_servo=None) -> Trace:
    """Run the multibody rig over a road and return its Trace.

    MuJoCo's own warning messages are caught (:func:`collect_mujoco_warnings`) and
    summarised in one line with their counts: in the SimulationDiverged message of a
    run that goes bad, on stderr (and in ``rig_diagnostics.mujoco_warning_summary``)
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
        Drives the link (see :class:`feedback.Controller`); None locks it at nominal.
        ``meas`` holds z_s, z_u, dz_s, dz_u, z_r, dz_r, body_acc, tyre_defl [m,
        m/s, m/s^2], link_angle [rad from the minimal state], link_speed [rad/s],
        strut_length [m] and strut_force [N, compression positive].
    record_poses : bool
        Record body poses for a 3D recording.
    pose_dt : float
        Pose sampling period [s], a multiple of ``sample_dt``.
    friction : builder.RigFriction, optional
        Strut and rail friction; None: the frictionless rig.
    link_servo : hardware.servo_mechanics.ServoMechanics, optional
        Drive the link through this physical servo (``link_servo.py``,
        ``servo_command.py``) instead of kinematically; needs a controller whose
        angle is the servo's pulse. None: the kinematic drive.

    Returns
    -------
    Trace
        Deflections from the static equilibrium; ``rig_diagnostics``
        (:class:`~savgs_rig.sim.trace.RigDiagnostics`) and ``series`` as described in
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
                              record_poses=record_poses, pose_dt=pose_dt,
                              friction=friction, link_servo=link_servo)
        except SimulationDiverged as exc:
            extra = f" [{message_count(messages, 'MuJoCo warning message')}]" \
                if messages else ""
            raise SimulationDiverged(f"{exc}{extra}") from None
    diag = trace.rig_diagnostics
    summary = ""
    if messages:
        counts = {k: v for k, v in diag.mujoco_warnings.items() if v}
        summary = (f"MuJoCo warnings: {', '.join(f'{k} x{v}' for k, v in counts.items())} "
                   f"({message_count(messages)})")
        print(f"savgs-rig: {summary}", file=sys.stderr)
    trace.rig_diagnostics = dataclasses.replace(diag, mujoco_warning_summary=summary)
    return trace


@dataclasses.dataclass(frozen=True)
class _Grid:
    """The run's grids: physics steps per sample, per pose sample (0: no poses), per
    control call (0: passive) and per chunk; sample intervals and chunks of the run."""

    per_sample: int
    per_pose: int
    per_control: int
    per_chunk: int
    n_samples: int
    n_chunks: int


def _grids(duration: float, timestep: float, sample_dt: float, controller,
           record_poses: bool, pose_dt: float) -> _Grid:
    if not duration > 0:
        raise ValueError(f"duration must be > 0 s, got {duration}")
    n_sample = grid(sample_dt, timestep, "sample_dt")
    n_pose = grid(pose_dt, sample_dt, "pose_dt") if record_poses else 0
    n_ctrl = grid(controller.dt, timestep, "controller.dt") if controller else 0
    n_chunk = math.gcd(n_sample, n_ctrl) if controller else n_sample
    n_samples = int(round(duration / sample_dt))
    return _Grid(per_sample=n_sample, per_pose=n_pose, per_control=n_ctrl, per_chunk=n_chunk,
                 n_samples=n_samples, n_chunks=n_samples * (n_sample // n_chunk))


def _simulate(cfg: Configuration, road, *, duration: float, timestep: float, exciter: str,
              sample_dt: float, controller: Controller | None, record_poses: bool,
              pose_dt: float, friction: mb.RigFriction | None = None,
              link_servo=None) -> Trace:
    check_exciter(exciter, road)
    if link_servo is not None and controller is None:
        raise ValueError("a link on the physical servo needs a controller")
    g = _grids(duration, timestep, sample_dt, controller, record_poses, pose_dt)
    rig, eq = rig_at_equilibrium(cfg, exciter, timestep, cam_eccentricity(exciter, road),
                                 friction, link_servo)
    if link_servo is not None:
        # The servo's board writes its actuator's gain and bias at the control
        # instants (servo_command.py): a run on the reused model starts as built.
        restore_drive(rig.model, link_servo)
    eq_min = minimal_state_equilibrium(cfg)
    m = rig.model
    d = new_data(rig)
    d.qpos[:] = eq.qpos
    if link_servo is not None:
        place_gear(rig, d, eq.link_torque)
    mujoco.mj_forward(m, d)

    # Chunk c covers [t_c, t_c+1), t_c = c dt_chunk, the exciter set at its start.
    # The chunk's first step is a separate mj_step call because its forward pass
    # computes the sensors at t_c (the sample), then mj_step(m, d, n - 1) does the rest.
    dt_chunk = g.per_chunk * timestep
    drive = Exciter(rig, d, road, g.n_chunks, dt_chunk)
    rec = SampleRecorder(rig, d, g.n_samples, g.per_pose, drive_torque=controller is not None)
    command_type = LinkCommand if link_servo is None else ServoCommand
    command = (command_type(rig, d, controller, Measurement(rig, eq.sensordata, exciter),
                            g.n_samples) if controller is not None else None)
    check = _Checker(d, rec, dt_chunk, sample_dt)
    t_start = time.perf_counter()
    if command is None:
        _run_passive(m, d, g, drive, rec, check)
    else:
        _run_active(m, d, g, drive, rec, command, check)
    # The last sample, at t = duration: a forward pass with the exciter there.
    drive.place_at_end()
    mujoco.mj_forward(m, d)
    rec.record(g.n_samples)
    wall = time.perf_counter() - t_start
    if link_servo is not None:
        rec.servo_torque()
    check(g.n_samples + 1, duration)
    check_loop(loop_residual(rig, rec.sensors), sample_dt, timestep)
    return assemble(rig, eq, eq_min, road, rec, command,
                     RunTiming(sample_dt=sample_dt, timestep=timestep,
                               steps=g.n_chunks * g.per_chunk, wall_s=wall, duration=duration,
                               mujoco_warnings=warning_counts(d)))


@lru_cache(maxsize=RIG_CACHE_SIZE)
def rig_at_equilibrium(cfg: Configuration, exciter: str, timestep: float,
                       cam_ecc: float, friction: mb.RigFriction | None,
                       link_servo=None):
    """The compiled rig and its static equilibrium, built once per process and key.

    Parameters are those of :func:`builder.build_rig` (``cam_ecc``: the cam's
    eccentricity [m]; ``link_servo``: a ``ServoMechanics`` or None). The model is
    only read by a run (each run steps its own ``MjData``), except the physical
    servo's actuator gain and bias, which the servo's board writes during a run and
    :func:`link_servo.restore_drive` resets before the next; :func:`settle`
    restores what it changes.
    """
    rig = mb.build_rig(cfg, exciter=exciter, timestep=timestep, cam_eccentricity=cam_ecc,
                       friction=friction, link_servo=link_servo)
    eq = settle(rig)
    for a in (eq.qpos, eq.sensordata):  # shared by every run of this rig: read-only
        a.flags.writeable = False
    return rig, eq


class _Checker:
    """The divergence check over the samples recorded since the last one."""

    def __init__(self, d: mujoco.MjData, rec: SampleRecorder, dt_chunk: float,
                 sample_dt: float):
        self.d, self.sensors, self.sample_dt = d, rec.sensors, sample_dt
        self.every = max(1, int(round(CHECK_PERIOD / dt_chunk)))
        self.checked = 0

    def __call__(self, recorded: int, t: float) -> None:
        """Check samples up to (not including) number ``recorded``, at time ``t`` [s]."""
        check_run(self.d, self.sensors[self.checked:recorded], self.checked, t, self.sample_dt)
        self.checked = recorded


def _run_passive(m: mujoco.MjModel, d: mujoco.MjData, g: _Grid, drive: Exciter,
                 rec: SampleRecorder, check: _Checker) -> None:
    """The locked link's loop: one chunk per sample.

    Kept apart from the active loop so that each chunk costs the fewest Python
    operations (the passive 8 s bump at 0.5 ms is 16000 steps of ~5 us each:
    ``savgs-rig bench multibody`` measures the loop against bare ``mj_step``). Both
    loops write the exciter's and the recorder's work out on local names rather
    than calling ``Exciter.drive`` and ``SampleRecorder.record``: a method call and
    its attribute reads per chunk show in the benchmarks.
    """
    step = mujoco.mj_step
    qpos, qvel, sdata = d.qpos, d.qvel, d.sensordata
    xpos, xquat, site_xpos = d.xpos, d.xquat, d.site_xpos
    ex_q, ex_v, tgt, spd = drive.qadr, drive.dof, drive.targets, drive.speeds
    sens, pos_buf, quat_buf, ef_buf = rec.sensors, rec.pos, rec.quat, rec.site_pos
    n_pose, every, dt_chunk = g.per_pose, check.every, g.per_chunk * m.opt.timestep
    rest = g.per_chunk - 1
    for c in range(g.n_chunks):
        qpos[ex_q] = tgt[c]
        qvel[ex_v] = spd[c]
        step(m, d, 1)
        sens[c] = sdata
        if n_pose and c % n_pose == 0:
            i = c // n_pose
            pos_buf[i] = xpos
            quat_buf[i] = xquat
            ef_buf[i] = site_xpos
        if rest:
            step(m, d, rest)
        if c % every == every - 1:
            check(c + 1, (c + 1) * dt_chunk)


def _run_active(m: mujoco.MjModel, d: mujoco.MjData, g: _Grid, drive: Exciter,
                rec: SampleRecorder, command: LinkCommand, check: _Checker) -> None:
    """The driven link's loop: chunks of the greatest common step of the sampling and
    the control grids; a sample (with the drive torque) and a control call at their
    chunks. Written out like :func:`_run_passive` (see there)."""
    step = mujoco.mj_step
    qpos, qvel, qacc, sdata = d.qpos, d.qvel, d.qacc, d.sensordata
    xpos, xquat, site_xpos = d.xpos, d.xquat, d.site_xpos
    ex_q, ex_v, tgt, spd = drive.qadr, drive.dof, drive.targets, drive.speeds
    sens, torque = rec.sensors, rec.torque
    pos_buf, quat_buf, ef_buf = rec.pos, rec.quat, rec.site_pos
    link_v, link_arm = rec.link_dof, rec.link_armature
    control = command.apply
    per_sample, per_ctrl = g.per_sample // g.per_chunk, g.per_control // g.per_chunk
    n_pose, every, dt_chunk = g.per_pose, check.every, g.per_chunk * m.opt.timestep
    rest = g.per_chunk - 1
    for c in range(g.n_chunks):
        qpos[ex_q] = tgt[c]
        qvel[ex_v] = spd[c]
        step(m, d, 1)
        k = c // per_sample
        if c % per_sample == 0:
            sens[k] = sdata
            torque[k] = -link_arm * qacc[link_v]
            if n_pose and k % n_pose == 0:
                i = k // n_pose
                pos_buf[i] = xpos
                quat_buf[i] = xquat
                ef_buf[i] = site_xpos
        if c % per_ctrl == 0:
            control(c * dt_chunk, k)
        if rest:
            step(m, d, rest)
        if c % every == every - 1:
            check(k + 1, (c + 1) * dt_chunk)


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
# SampleRecorder.record takes it at each sample.
