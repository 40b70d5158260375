"""Recording a run's samples: the sensor rows, the drive torque and the body poses.

One copy of ``sensordata`` samples a step (everything read is a sensor); the poses
are whole-array copies of ``xpos``, ``xquat`` and ``site_xpos`` (a fancy-indexed copy
costs ~10x more), the drawn bodies and the strut's sites picked out afterwards.
"""

from __future__ import annotations

import mujoco
import numpy as np

from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.trace import BodyPoses

# Bodies drawn in a recording (the exciter's body is added to them).
POSE_BODIES = ("chassis", "lower_arm", "upper_arm", "knuckle", "link", "wheel")


class SampleRecorder:
    """Buffers of a run's samples, filled from ``d`` in place.

    Parameters
    ----------
    rig : Rig
    d : MjData
    n_samples : int
        Sample intervals of the run (``n_samples + 1`` samples).
    pose_every : int
        Record the poses at every ``pose_every``-th sample; 0: no poses.
    drive_torque : bool
        Record the link drive's torque (an active run).

    Attributes
    ----------
    sensors : ndarray, shape (n_samples + 1, nsensordata)
    torque : ndarray or None
        The torque the drive applies to the link, along +d [N m]: the kinematic
        drive's armature reaction ``-armature * qacc`` (see :mod:`loop`); on the
        physical servo its flank force (:meth:`servo_torque`, after the run).
    pos, quat, site_pos : ndarray
        Poses of every body and site at the pose samples.
    """

    def __init__(self, rig: mb.Rig, d: mujoco.MjData, n_samples: int, pose_every: int,
                 drive_torque: bool):
        m = rig.model
        self.rig, self.d = rig, d
        self.pose_every = pose_every
        self.sensors = np.empty((n_samples + 1, m.nsensordata))
        self.torque = np.zeros(n_samples + 1) if drive_torque else None
        n_poses = n_samples // pose_every + 1 if pose_every else 0
        self.pos = np.empty((n_poses, m.nbody, 3))
        self.quat = np.empty((n_poses, m.nbody, 4))
        self.site_pos = np.empty((n_poses, m.nsite, 3))
        self.link_dof = rig.dof["link_hinge"]
        self.link_armature = float(m.dof_armature[self.link_dof])

    def record(self, k: int) -> None:
        """Sample number ``k``: sensors, drive torque (active), poses (if due)."""
        d = self.d
        self.sensors[k] = d.sensordata
        if self.torque is not None:
            self.torque[k] = -self.link_armature * d.qacc[self.link_dof]
        if self.pose_every and k % self.pose_every == 0:
            self.record_pose(k // self.pose_every)

    def servo_torque(self) -> None:
        """Replace ``torque`` by the physical servo's torque on the link, from the
        recorded flank force and play (``link_servo.flank_torque``)."""
        from savgs_rig.sim.rig.link_servo import flank_torque

        s = self.rig.sensors
        self.torque[:] = flank_torque(self.sensors[:, s["servo_flank_force"]][:, 0],
                                      self.sensors[:, s["servo_play"]][:, 0])

    def record_pose(self, i: int) -> None:
        """Pose sample number ``i``."""
        d = self.d
        self.pos[i] = d.xpos
        self.quat[i] = d.xquat
        self.site_pos[i] = d.site_xpos

    def poses(self) -> dict[str, BodyPoses]:
        """World poses of the drawn bodies, the exciter and the strut's two parts."""
        rig = self.rig
        names = [*POSE_BODIES, rig.exciter]
        body = [rig.id(mujoco.mjtObj.mjOBJ_BODY, b) for b in names]
        site = [rig.id(mujoco.mjtObj.mjOBJ_SITE, s) for s in ("strut_bottom", "strut_top")]
        return _poses(rig, self.pos[:, body], self.quat[:, body], self.site_pos[:, site], names)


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
