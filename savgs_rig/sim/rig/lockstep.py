"""Passive rig runs stepped together: one compiled rig, many roads, MuJoCo's Batch.

Passive runs on one compiled rig (same configuration, exciter, step, cam and
friction) over the same grids differ only in the road, i.e. in the exciter's
targets. :func:`simulate_passive_lockstep` steps them together with
``mujoco.batch.Batch`` (MuJoCo 4: many simulations of one model on a thread pool,
bit-identical to a loop over one ``MjData`` each): at each chunk instant the
exciter's qpos and qvel of all of them are written in one numpy assignment, then
one call steps them all on ``nthread`` threads outside the GIL. The loop is
:func:`loop._run_passive`'s, chunk for chunk (the first step of a chunk alone, its
sensors taken as the sample, then the rest), so each run's samples, and with them
its Trace, are those of :func:`loop.simulate_multibody` (``tests/test_lockstep.py``
compares them bit for bit).

Why not ``mujoco.rollout``: a rollout steps open loop with the *controls* (or other
``mjSTATE_USER`` inputs) it is given, but the rig drives its exciter kinematically,
by writing the exciter joint's qpos and qvel at each chunk instant
(:mod:`exciter`); the post or cam would have to become an actuated or mocap body,
a different model whose numbers are not the one-at-a-time path's. A Batch takes
those state writes between its calls, which costs one Python assignment per chunk
for all the runs.

Anything out of the ordinary goes back to the one-at-a-time path: a run with a
MuJoCo warning counted, a non-finite sample, a MuJoCo error or an open loop is
returned as None (its caller runs it alone, which reports it exactly as it does),
so the batch only handles runs that complete cleanly.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from savgs_rig.sim.rig import loop
from savgs_rig.sim.rig.assembly import RunTiming, assemble, loop_residual
from savgs_rig.sim.rig.checks import LOOP_BROKEN
from savgs_rig.sim.rig.equilibrium import minimal_state_equilibrium, new_data
from savgs_rig.sim.rig.exciter import Exciter, cam_eccentricity, check_exciter
from savgs_rig.sim.rig.sampling import SampleRecorder
from savgs_rig.sim.trace import Trace
from savgs_rig.vehicle.configuration import Configuration


def simulate_passive_lockstep(cfg: Configuration, roads: list, *, duration: float,
                              timestep: float, exciter: str = "post",
                              sample_dt: float = 1e-3, record_poses: bool = True,
                              pose_dt: float = 0.01, friction=None,
                              nthread: int = 1) -> list[Trace | None]:
    """Passive runs of the rig over each of ``roads``, stepped together.

    Parameters
    ----------
    cfg : Configuration
    roads : list of roads objects
        One run each; with the cam exciter all of one cam eccentricity (one model).
    duration, timestep, exciter, sample_dt, record_poses, pose_dt, friction
        As :func:`loop.simulate_multibody` (its passive runs: no controller).
    nthread : int
        Threads stepping the batch (the caller's included; 0: all CPUs).

    Returns
    -------
    list of Trace or None
        Per road, its Trace, or None for a run the batch does not report (a MuJoCo
        warning, a non-finite sample, a MuJoCo error, the wishbone loop open): run
        that one with :func:`loop.simulate_multibody`, which reports it.

    Raises
    ------
    ValueError
        As :func:`loop.simulate_multibody`, or roads needing different cams.
    """
    from mujoco.batch import Batch, SimulationError

    if not roads:
        return []
    for road in roads:
        check_exciter(exciter, road)
    eccs = {cam_eccentricity(exciter, r) for r in roads}
    if len(eccs) != 1:
        raise ValueError(f"lockstep runs share one compiled rig: roads need cams of "
                         f"{len(eccs)} eccentricities")
    g = loop._grids(duration, timestep, sample_dt, None, record_poses, pose_dt)
    # (the key exactly as loop._simulate passes it: the same cache entry)
    rig, eq = loop.rig_at_equilibrium(cfg, exciter, timestep, eccs.pop(), friction, None)
    eq_min = minimal_state_equilibrium(cfg)
    scratch = new_data(rig)            # (also disables auto-reset on the model)
    m = rig.model
    n = len(roads)
    dt_chunk = g.per_chunk * timestep
    drives = [Exciter(rig, scratch, road, g.n_chunks, dt_chunk) for road in roads]
    tgt = np.array([dr.targets for dr in drives])          # (n, n_chunks + 1)
    spd = np.array([dr.speeds for dr in drives])           # (n, n_chunks)
    ex_q, ex_v = drives[0].qadr, drives[0].dof

    t_start = time.perf_counter()
    batch = Batch(m, nsim=n, nthread=nthread)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    qpos[:] = eq.qpos
    # Only the sensors are copied out of each call; the poses are the kinematics of
    # the recorded positions, computed after the run (_poses).
    sdata = batch.bind("sensordata")
    warning = batch.warning                                  # (n, nwarning, 2) live
    sens = np.empty((n, g.n_samples + 1, m.nsensordata))
    n_poses = g.n_samples // g.per_pose + 1 if g.per_pose else 0
    pose_q = np.empty((n, n_poses, m.nq))
    ok = np.ones(n, bool)
    ids = None                      # None: all; else the runs still going, an array
    every = max(1, int(round(loop.CHECK_PERIOD / dt_chunk)))
    rest, n_pose, checked = g.per_chunk - 1, g.per_pose, 0

    def step(nstep: int) -> None:
        nonlocal ids
        try:
            batch.step(ids, nstep)
        except SimulationError as exc:          # those runs go back; the others ran
            ok[exc.ids] = False
            ids = np.flatnonzero(ok)

    def check(recorded: int) -> None:
        nonlocal ids, checked
        bad = ~np.all(np.isfinite(sens[:, checked:recorded]), axis=(1, 2))
        bad |= warning[:, :, 1].any(axis=1)          # mjWarningStat.number
        checked = recorded
        if np.any(bad & ok):
            ok[bad] = False
            ids = np.flatnonzero(ok)

    for c in range(g.n_chunks):
        if ids is not None and ids.size == 0:
            break
        qpos[:, ex_q] = tgt[:, c]
        qvel[:, ex_v] = spd[:, c]
        if n_pose and c % n_pose == 0:
            pose_q[:, c // n_pose] = qpos       # the state the step's forward pass sees
        step(1)
        sens[:, c] = sdata
        if rest:
            step(rest)
        if c % every == every - 1:
            check(c + 1)
    # The last sample, at t = duration: a forward pass with the exciter there.
    qpos[:, ex_q] = tgt[:, -1]
    try:
        batch.forward(ids)
    except SimulationError as exc:
        ok[exc.ids] = False
    sens[:, g.n_samples] = sdata
    if n_pose and g.n_samples % n_pose == 0:
        pose_q[:, g.n_samples // n_pose] = qpos
    check(g.n_samples + 1)
    wall = (time.perf_counter() - t_start) / n            # each run's share
    traces: list[Trace | None] = []
    for k, road in enumerate(roads):
        if not ok[k] or float(np.max(loop_residual(rig, sens[k]))) > LOOP_BROKEN:
            traces.append(None)
            continue
        rec = SampleRecorder(rig, scratch, g.n_samples, g.per_pose, drive_torque=False)
        rec.sensors = sens[k]
        _poses(m, scratch, pose_q[k], rec)
        counts = {mujoco.mjtWarning(i).name.removeprefix("mjWARN_").lower():
                  int(warning[k, i, 1]) for i in range(int(mujoco.mjtWarning.mjNWARNING))}
        traces.append(assemble(rig, eq, eq_min, road, rec, None, RunTiming(
            sample_dt=sample_dt, timestep=timestep, steps=g.n_chunks * g.per_chunk,
            wall_s=wall, duration=duration, mujoco_warnings=counts)))
    return traces


def _poses(m: mujoco.MjModel, d: mujoco.MjData, qpos_rows: np.ndarray,
           rec: SampleRecorder) -> None:
    """Fill ``rec``'s poses with the kinematics (``mj_kinematics``: body and site
    frames from qpos alone, the first stage of each step's forward pass) of each
    recorded position row."""
    for i, q in enumerate(qpos_rows):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        rec.record_pose(i)
