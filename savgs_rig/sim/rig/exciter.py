"""The exciter's kinematic drive: the post's slide or the cam's hinge on the chunk grid.

At each chunk instant t_c the exciter's qpos and qvel get the road's position and
the chunk's mean speed to the next instant; its large armature keeps that speed
in between, so the road is linear within a chunk (exact for the held-velocity
highway, 7e-8 m off for the bump at a 1 ms grid).
"""

from __future__ import annotations

import mujoco
import numpy as np

from savgs_rig.sim.rig import builder as mb

# The joint each exciter drives.
EXCITER_JOINT = {"post": "post_z", "cam": "cam_hinge"}


def check_exciter(exciter: str, road) -> None:
    """ValueError for an unknown exciter or a road the cam cannot make."""
    if exciter not in mb.EXCITERS:
        raise ValueError(f"unknown exciter {exciter!r}; valid: {', '.join(mb.EXCITERS)}")
    if exciter == "cam" and not (hasattr(road, "cam_angle") and hasattr(road, "cam_rate")):
        raise ValueError(
            f"exciter 'cam' can only make the cam bump (a road with cam_angle(t)); got "
            f"{type(road).__name__}: use exciter 'post' for it")


def cam_eccentricity(exciter: str, road) -> float:
    """Eccentricity of the cam to build [m]: the road's for the cam exciter."""
    return float(road.h_cam) if exciter == "cam" else mb.CAM_ECCENTRICITY


class Exciter:
    """The exciter's drive over the run: where its joint goes at each chunk instant.

    The loops (``loop._run_passive``, ``loop._run_active``) write ``targets[c]``
    and ``speeds[c]`` into ``d.qpos[qadr]`` and ``d.qvel[dof]`` at chunk ``c``
    themselves (a method call per chunk shows in the benchmarks).

    Parameters
    ----------
    rig : Rig
    d : MjData
    road : roads object
        ``height(t)`` [m] (post) or ``cam_angle(t)`` [rad] (cam).
    n_chunks : int
        Number of chunks of the run.
    dt_chunk : float
        Chunk length [s].

    Attributes
    ----------
    targets, speeds : list of float
        Joint position at each chunk instant (``n_chunks + 1``) [m or rad] and the
        mean speed over each chunk (``n_chunks``) [m/s or rad/s], plain floats for
        the loop.
    qadr, dof : int
        The joint's position and velocity index.
    """

    def __init__(self, rig: mb.Rig, d: mujoco.MjData, road, n_chunks: int, dt_chunk: float):
        kind = rig.exciter
        tau = np.arange(n_chunks + 1) * dt_chunk
        target = np.asarray(road.height(tau) if kind == "post" else road.cam_angle(tau), float)
        self.targets = target.tolist()
        self.speeds = (np.diff(target) / dt_chunk).tolist()
        joint = EXCITER_JOINT[kind]
        self.qadr, self.dof = rig.qadr[joint], rig.dof[joint]
        self._qpos, self._qvel = d.qpos, d.qvel

    def place_at_end(self) -> None:
        """Put the exciter at the run's last instant (for the last sample)."""
        self._qpos[self.qadr] = self.targets[-1]
