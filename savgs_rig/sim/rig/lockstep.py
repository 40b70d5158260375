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
    from mujoco.batch import Batch

    if not roads:
        return []
    ecc = shared_cam(exciter, roads)
    g = loop._grids(duration, timestep, sample_dt, None, record_poses, pose_dt)
    # (the key exactly as loop._simulate passes it: the same cache entry)
    rig, eq = loop.rig_at_equilibrium(cfg, exciter, timestep, ecc, friction, None)
    eq_min = minimal_state_equilibrium(cfg)
    scratch = new_data(rig)            # (also disables auto-reset on the model)
    m = rig.model
    n = len(roads)
    dt_chunk = g.per_chunk * timestep
    tgt, spd, ex_q, ex_v = exciter_arrays(rig, scratch, roads, g.n_chunks, dt_chunk)

    t_start = time.perf_counter()
    batch = Batch(m, nsim=n, nthread=nthread)
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")
    qpos[:] = eq.qpos
    # Only the sensors are copied out of each call; the poses are the kinematics of
    # the recorded positions, computed after the run (_poses).
    sdata = batch.bind("sensordata")
    sens = np.empty((n, g.n_samples + 1, m.nsensordata))
    n_poses = g.n_samples // g.per_pose + 1 if g.per_pose else 0
    pose_q = np.empty((n, n_poses, m.nq))
    runs = BatchRuns(batch, sens)
    every = max(1, int(round(loop.CHECK_PERIOD / dt_chunk)))
    rest, n_pose = g.per_chunk - 1, g.per_pose
    step, check = runs.step, runs.check

    for c in range(g.n_chunks):
        if runs.ids is not None and runs.ids.size == 0:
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
    runs.forward()
    sens[:, g.n_samples] = sdata
    if n_pose and g.n_samples % n_pose == 0:
        pose_q[:, g.n_samples // n_pose] = qpos
    check(g.n_samples + 1)
    wall = (time.perf_counter() - t_start) / n            # each run's share
    traces: list[Trace | None] = []
    for k, road in enumerate(roads):
        if not runs.ok[k] or float(np.max(loop_residual(rig, sens[k]))) > LOOP_BROKEN:
            traces.append(None)
            continue
        rec = SampleRecorder(rig, scratch, g.n_samples, g.per_pose, drive_torque=False)
        rec.sensors = sens[k]
        _poses(m, scratch, pose_q[k], rec)
        traces.append(assemble(rig, eq, eq_min, road, rec, None, RunTiming(
            sample_dt=sample_dt, timestep=timestep, steps=g.n_chunks * g.per_chunk,
            wall_s=wall, duration=duration, mujoco_warnings=runs.warning_counts(k))))
    return traces


def shared_cam(exciter: str, roads: list) -> float:
    """The one cam eccentricity [m] of ``roads`` (each checked for ``exciter``): the
    runs of a batch share one compiled rig. ValueError for roads needing other cams."""
    for road in roads:
        check_exciter(exciter, road)
    eccs = {cam_eccentricity(exciter, r) for r in roads}
    if len(eccs) != 1:
        raise ValueError(f"lockstep runs share one compiled rig: roads need cams of "
                         f"{len(eccs)} eccentricities")
    return eccs.pop()


def exciter_arrays(rig, scratch: mujoco.MjData, roads: list, n_chunks: int,
                   dt_chunk: float):
    """The exciter's targets (n, n_chunks + 1) and speeds (n, n_chunks) of every road
    (``exciter.Exciter``) and the exciter joint's qpos address and dof."""
    drives = [Exciter(rig, scratch, road, n_chunks, dt_chunk) for road in roads]
    return (np.array([dr.targets for dr in drives]), np.array([dr.speeds for dr in drives]),
            drives[0].qadr, drives[0].dof)


class BatchRuns:
    """The runs of one ``Batch`` still going, shared by the passive and the active
    lockstep: a run whose MuJoCo step fails, whose samples turn non-finite or that counts
    a MuJoCo warning is dropped (``ok`` False) and no longer stepped (``ids``: None for
    all, else the indices still going).

    Parameters
    ----------
    batch : mujoco.batch.Batch
    sens : ndarray (n, n_samples + 1, nsensordata)  The samples :meth:`check` reads.
    """

    def __init__(self, batch, sens: np.ndarray):
        from mujoco.batch import SimulationError

        self._error = SimulationError
        self.batch, self.sens = batch, sens
        self.warning = batch.warning                       # (n, nwarning, 2) live
        self.ok = np.ones(sens.shape[0], bool)
        self.ids: np.ndarray | None = None
        self._checked = 0

    def drop(self, bad: np.ndarray) -> None:
        """Stop the runs flagged in ``bad`` (bool per run)."""
        if np.any(bad & self.ok):
            self.ok[bad] = False
            self.ids = np.flatnonzero(self.ok)

    def _failed(self, exc) -> np.ndarray:
        bad = np.zeros(self.ok.size, bool)
        bad[exc.ids] = True
        return bad

    def step(self, nstep: int) -> None:
        """``nstep`` physics steps of the runs still going (those that fail go back;
        the others ran)."""
        try:
            self.batch.step(self.ids, nstep)
        except self._error as exc:
            self.drop(self._failed(exc))

    def forward(self) -> None:
        """The forward pass of the last sample."""
        try:
            self.batch.forward(self.ids)
        except self._error as exc:
            self.ok[self._failed(exc)] = False

    def check(self, recorded: int) -> None:
        """Drop the runs with a non-finite sample since the last check (up to sample
        ``recorded``, not included) or a MuJoCo warning counted."""
        bad = ~np.all(np.isfinite(self.sens[:, self._checked:recorded]), axis=(1, 2))
        bad |= self.warning[:, :, 1].any(axis=1)          # mjWarningStat.number
        self._checked = recorded
        self.drop(bad)

    def warning_counts(self, r: int) -> dict[str, int]:
        """Run ``r``'s MuJoCo warning counts by name (as ``checks.warning_counts``)."""
        w = self.warning[r]
        return {mujoco.mjtWarning(i).name.removeprefix("mjWARN_").lower(): int(w[i, 1])
                for i in range(int(mujoco.mjtWarning.mjNWARNING))}


def _poses(m: mujoco.MjModel, d: mujoco.MjData, qpos_rows: np.ndarray,
           rec: SampleRecorder) -> None:
    """Fill ``rec``'s poses with the kinematics (``mj_kinematics``: body and site
    frames from qpos alone, the first stage of each step's forward pass) of each
    recorded position row."""
    for i, q in enumerate(qpos_rows):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        rec.record_pose(i)
