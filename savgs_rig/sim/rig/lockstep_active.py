"""Active rig runs stepped together: one compiled rig, many controllers, one Batch.

Active runs on one compiled rig (same configuration, exciter, step, cam, friction and
control period, the link driven kinematically) are stepped together with
``mujoco.batch.Batch`` as the passive runs are (:mod:`lockstep`), chunk for chunk as
:func:`loop._run_active` steps one run: the exciter of all of them written in one
assignment, the chunk's first step (its sensors are the sample, ``-J_a qacc`` the drive
torque), at a control instant the control of all of them, then the rest of the chunk.

The control of all runs is computed at once in numpy (``sim.rig.feedback.Measurement
.measure_rows``, ``sim.rig.control.measured_state``, ``control.link_drive_batch
.LinkDriveBatch``, ``sim.rig.feedback.hinge_coordinate``): the sensor rows become the
states x of every run, each run's gain is its row of one array, the SAVGS block and
the actuator step as arrays, and the link hinges' speeds toward their targets are
written in one assignment. The maths is the one-at-a-time path's own, written for
floats and arrays alike (``savgs_rig.elementwise``), so each run's samples, commands
and controller record equal those of :func:`loop.simulate_multibody` with its
``RigController`` bit for bit (``tests/test_lockstep_active.py``).

What is stepped together (:func:`batchable`): the plant LQR (``lqr``) and the
filter-aware LQR (``lqr_filter_aware``) on the exact measured state, through the
SAVGS block, on the ``ideal`` link or the reduced servo (``servo_ideal``): the
thesis's idealised rig, which its carpets and bandwidth studies sweep. The MPC, the
Kalman estimator (``state: estimated``), the DC motors, the hobby servo model and
the rig's physical servo (``mg996r``) run one at a time (``loop.simulate_multibody``).

Anything out of the ordinary goes back to the one-at-a-time path: a run with a MuJoCo
warning counted, a MuJoCo error, a non-finite sample, a non-finite state, command or
link angle (a controller fault alone) or an open wishbone loop is returned as None,
and its caller runs it alone, which reports it exactly as it does. The controllers
of the runs returned get their record (``RigController.load_record``), so
``RigController.finish`` reports them as after a run alone.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from savgs_rig.control.link_drive_batch import LinkDriveBatch, vectorisable
from savgs_rig.elementwise import clamp_arrays
from savgs_rig.sim.rig import loop
from savgs_rig.sim.rig.assembly import RunTiming, assemble, loop_residual
from savgs_rig.sim.rig.checks import LOOP_BROKEN
from savgs_rig.sim.rig.control import RigController, measured_state
from savgs_rig.sim.rig.equilibrium import minimal_state_equilibrium, new_data
from savgs_rig.sim.rig.feedback import Measurement, hinge_coordinate
from savgs_rig.sim.rig.layout import link_angle
from savgs_rig.sim.rig.lockstep import BatchRuns, _poses, exciter_arrays, shared_cam
from savgs_rig.sim.rig.sampling import SampleRecorder
from savgs_rig.sim.trace import Trace
from savgs_rig.vehicle.configuration import Configuration


def batchable(controller) -> bool:
    """Whether :func:`simulate_active_lockstep` steps ``controller`` (a
    ``RigController`` on the exact state, kinematic link, vectorisable drive)."""
    return (isinstance(controller, RigController) and not controller.feed.estimating
            and not controller.physical_servo and vectorisable(controller.drive))


class _Commands:
    """A run's link commands as ``assemble`` reads them (``LinkCommand``'s record)."""

    def __init__(self, commands: np.ndarray, clipped: int):
        self.commands, self.clipped = commands, clipped


def simulate_active_lockstep(cfg: Configuration, roads: list, controllers: list, *,
                             duration: float, timestep: float, exciter: str = "post",
                             sample_dt: float = 1e-3, record_poses: bool = True,
                             pose_dt: float = 0.01, friction=None,
                             nthread: int = 1) -> list[Trace | None]:
    """Active runs of the rig, one per (road, controller), stepped together.

    Parameters
    ----------
    cfg : Configuration
    roads : list of roads objects
        One per run; with the cam exciter all of one cam eccentricity (one model).
    controllers : list of RigController
        One per run, each fresh and :func:`batchable`, all of one control period
        and of ``cfg``.
    duration, timestep, exciter, sample_dt, record_poses, pose_dt, friction
        As :func:`loop.simulate_multibody` (the kinematic link drive).
    nthread : int
        Threads stepping the batch (the caller's included; 0: all CPUs).

    Returns
    -------
    list of Trace or None
        Per run its Trace (the controller then holds its record: call its
        ``finish``), or None for a run the batch does not report (see the module
        notes): run that one with :func:`loop.simulate_multibody`.

    Raises
    ------
    ValueError
        As :func:`loop.simulate_multibody`; roads needing different cams; controllers
        that are not batchable or do not share a control period.
    """
    from mujoco.batch import Batch

    n = len(roads)
    if len(controllers) != n:
        raise ValueError(f"one controller per road: {len(controllers)} for {n} roads")
    if not roads:
        return []
    if not all(batchable(c) for c in controllers):
        raise ValueError("simulate_active_lockstep: every controller must be a RigController "
                         "with a vectorisable drive on the exact state, kinematic link")
    if len({c.dt for c in controllers}) != 1:
        raise ValueError("lockstep runs share one control period")
    ecc = shared_cam(exciter, roads)
    c0 = controllers[0]
    g = loop._grids(duration, timestep, sample_dt, c0, record_poses, pose_dt)
    rig, eq = loop.rig_at_equilibrium(cfg, exciter, timestep, ecc, friction, None)
    eq_min = minimal_state_equilibrium(cfg)
    scratch = new_data(rig)            # (also disables auto-reset on the model)
    m = rig.model
    dt_chunk = g.per_chunk * timestep
    tgt, spd, ex_q, ex_v = exciter_arrays(rig, scratch, roads, g.n_chunks, dt_chunk)
    measure = Measurement(rig, eq.sensordata, exciter).measure_rows
    stroke = c0.stroke_table                  # one configuration: one table
    drive = LinkDriveBatch([c.drive for c in controllers], c0.dl_dd_table)
    q, v = rig.qadr["link_hinge"], rig.dof["link_hinge"]
    lo, hi = m.jnt_range[rig.id(mujoco.mjtObj.mjOBJ_JOINT, "link_hinge")]
    link_arm = float(m.dof_armature[v])
    ctrl_dt = c0.dt

    t_start = time.perf_counter()
    batch = Batch(m, nsim=n, nthread=nthread)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    qpos[:] = eq.qpos
    batch.bind("eq_active")[:, rig.id(mujoco.mjtObj.mjOBJ_EQUALITY, "link_lock")] = 0
    sdata, qacc = batch.bind("sensordata"), batch.bind("qacc")
    sens = np.empty((n, g.n_samples + 1, m.nsensordata))
    torque = np.zeros((n, g.n_samples + 1))
    n_poses = g.n_samples // g.per_pose + 1 if g.per_pose else 0
    pose_q = np.empty((n, n_poses, m.nq))
    per_sample, per_ctrl = g.per_sample // g.per_chunk, g.per_control // g.per_chunk
    n_calls = -(-g.n_chunks // per_ctrl)
    commands = np.full((n, g.n_samples + 1), np.nan)
    clipped = np.zeros(n, dtype=int)
    rows = np.empty((n_calls, 9, n))
    states = np.empty((n_calls, 4, n))
    times: list[float] = []
    runs = BatchRuns(batch, sens)
    step, check, drop = runs.step, runs.check, runs.drop
    every = max(1, int(round(loop.CHECK_PERIOD / dt_chunk)))
    rest, n_pose = g.per_chunk - 1, g.per_pose

    def control(t: float, k: int) -> None:
        """RigController.update and LinkCommand.apply of every run at time ``t``."""
        meas = measure(sdata, False)
        x = measured_state(meas, stroke)
        angle, row, finite = drive.step(x, meas["strut_force"])
        target, out = hinge_coordinate(cfg, angle, lo, hi, clamp_arrays)
        qvel[:, v] = (target - qpos[:, q]) / ctrl_dt
        commands[:, k] = link_angle(cfg, target)
        clipped[:] += out
        j = len(times)
        rows[j] = row
        states[j] = x
        times.append(t)
        drop(~finite)

    with np.errstate(all="ignore"):           # a run turning non-finite is dropped
        for c in range(g.n_chunks):
            if runs.ids is not None and runs.ids.size == 0:
                break
            qpos[:, ex_q] = tgt[:, c]
            qvel[:, ex_v] = spd[:, c]
            k = c // per_sample
            sampled = c % per_sample == 0
            if sampled and n_pose and k % n_pose == 0:
                pose_q[:, k // n_pose] = qpos    # the state the step's forward pass sees
            step(1)
            if sampled:
                sens[:, k] = sdata
                torque[:, k] = -link_arm * qacc[:, v]
            if c % per_ctrl == 0:
                control(c * dt_chunk, k)
            if rest:
                step(rest)
            if c % every == every - 1:
                check(k + 1)
        # The last sample, at t = duration: a forward pass with the exciter there.
        qpos[:, ex_q] = tgt[:, -1]
        runs.forward()
        sens[:, g.n_samples] = sdata
        torque[:, g.n_samples] = -link_arm * qacc[:, v]
    if n_pose and g.n_samples % n_pose == 0:
        pose_q[:, g.n_samples // n_pose] = qpos
    check(g.n_samples + 1)
    wall = (time.perf_counter() - t_start) / n            # each run's share
    traces: list[Trace | None] = []
    for r, (road, ctl) in enumerate(zip(roads, controllers, strict=True)):
        if not runs.ok[r] or float(np.max(loop_residual(rig, sens[r]))) > LOOP_BROKEN:
            traces.append(None)
            continue
        rec = SampleRecorder(rig, scratch, g.n_samples, g.per_pose, drive_torque=True)
        rec.sensors, rec.torque = sens[r], torque[r]
        _poses(m, scratch, pose_q[r], rec)
        # the drive's record: its 9 columns, then the actuator's extras (deadband
        # time, flank, supply limited), zero for the ideal link and the reduced servo
        ctl.load_record(times, states[:, :, r].copy(), np.hstack(
            [rows[:, :, r], np.zeros((n_calls, 3))]))
        traces.append(assemble(rig, eq, eq_min, road, rec,
                               _Commands(commands[r], int(clipped[r])), RunTiming(
            sample_dt=sample_dt, timestep=timestep, steps=g.n_chunks * g.per_chunk,
            wall_s=wall, duration=duration, mujoco_warnings=runs.warning_counts(r))))
    return traces

