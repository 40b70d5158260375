"""Logging the rig in 3D: body meshes and their poses over time.

Meshes are logged once as static assets, poses decimated to ``pose_rate_hz``; a
trace without bodies (the linear model) gets a schematic quarter car.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from savgs_rig.errors import RecordingError
from savgs_rig.paths import REPO_ROOT as _REPO_ROOT
from savgs_rig.results.recording_entities import TIMELINE, _join, _ns, sample_digest
from savgs_rig.sim.trace import Trace

_BODY_COLORS = [(180, 180, 190), (70, 130, 180), (205, 133, 63), (60, 179, 113),
                (220, 20, 60), (255, 215, 0), (147, 112, 219), (64, 64, 64),
                (0, 191, 255), (244, 164, 96)]


def _eye_for(trace: Trace, direction=(-1.6, 0.9, 0.6)):
    """A camera looking at the rig's first pose from the front, outboard and above [m].

    The corner is planar in y-z (y outboard), so a view from -x shows the
    linkage as the thesis draws it, turned enough to show depth.
    """
    if trace.bodies:
        pts = np.array([np.asarray(b.pos)[0] for b in trace.bodies.values()])
    else:  # the schematic quarter car's layout heights
        pts = np.array([[0.0, -0.06, 0.0], [0.0, 0.06, 0.14]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    size = max(float(np.max(hi - lo)), 0.05)
    return (centre + size * np.asarray(direction)).tolist(), centre.tolist()


def _log_rig(rec, prefix, trace, pose_rate_hz, digests) -> None:
    import rerun as rr

    rig = _join(prefix, "rig")
    rec.log(rig, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    bodies = trace.bodies or _schematic_bodies(rec, rig, trace)
    missing = []
    for i, (name, poses) in enumerate(bodies.items()):
        entity = f"{rig}/{name}"
        mesh = _resolve_mesh(poses.mesh)
        if mesh is None and poses.mesh:
            missing.append(str(poses.mesh))
        if mesh is not None:
            color = _BODY_COLORS[i % len(_BODY_COLORS)]
            rec.log(entity, rr.Asset3D(path=mesh, albedo_factor=[*color, 255]), static=True)
        t_pose = pose_times(trace, poses)
        idx = _decimation(t_pose, pose_rate_hz)
        t_ns = _ns(t_pose[idx])
        times = [rr.TimeColumn(TIMELINE, duration=t_ns.astype("timedelta64[ns]"))]
        pos = np.ascontiguousarray(np.asarray(poses.pos, dtype=np.float64)[idx], dtype=np.float32)
        quat_wxyz = np.asarray(poses.quat, dtype=np.float64)[idx]
        xyzw = np.ascontiguousarray(quat_wxyz[:, [1, 2, 3, 0]], dtype=np.float32)
        rec.send_columns(entity, indexes=times,
                         columns=rr.Transform3D.columns(translation=pos, quaternion=xyzw))
        digests["/" + entity] = sample_digest(t_ns, [xyzw, pos])
    if missing:
        warnings.warn(f"{len(missing)} mesh file(s) not found, relative to the repository root "
                      f"or the working directory: {', '.join(missing)}; those bodies are "
                      "recorded without a mesh", stacklevel=4)


class _SchematicPoses:
    """Poses of a schematic body (same fields as BodyPoses, no mesh)."""

    def __init__(self, pos):
        self.pos = pos
        self.quat = np.tile([1.0, 0.0, 0.0, 0.0], (len(pos), 1))
        self.mesh = None


def _schematic_bodies(rec, rig, trace) -> dict:
    """Boxes for a trace without bodies: sprung mass, wheel and road plate [m].

    True scale (a 3.5 mm bump under a 60 mm wheel); the deflections are the
    trace's, offset by a fixed layout height.
    """
    import rerun as rr

    n = len(trace.t)
    zero = np.zeros(n)
    layout = {  # name: (layout height of the frame [m], trace signal, shape)
        "sprung": (0.12, trace.z_s, rr.Boxes3D(half_sizes=[[0.06, 0.04, 0.015]],
                                               colors=[(70, 130, 180)], fill_mode="solid")),
        "wheel": (0.05, trace.z_u, rr.Cylinders3D(lengths=[0.025], radii=[0.03],
                                                  rotation_axis_angles=[rr.RotationAxisAngle(
                                                      axis=[1, 0, 0], radians=np.pi / 2)],
                                                  colors=[(40, 40, 40)], fill_mode="solid")),
        "road": (0.0175, trace.z_r, rr.Boxes3D(half_sizes=[[0.08, 0.03, 0.0025]],
                                               colors=[(150, 150, 150)], fill_mode="solid")),
    }
    bodies = {}
    for name, (height, z, shape) in layout.items():
        rec.log(f"{rig}/{name}", shape, static=True)
        bodies[name] = _SchematicPoses(np.column_stack([zero, zero, height + np.asarray(z)]))
    return bodies


def pose_times(trace: Trace, poses) -> np.ndarray:
    """Sample times of a body's poses [s].

    The poses' own ``t`` if they carry one; the trace's ``t`` if they have one row
    per sample; otherwise every k-th sample of the trace (the multibody run
    records poses every ``pose_dt``, a multiple of its sample period), with k
    the one stride that gives as many times as there are poses.

    Raises
    ------
    RecordingError
        If no stride matches the number of poses.
    """
    t = np.asarray(trace.t, dtype=np.float64)
    own = getattr(poses, "t", None)
    if own is not None:
        return np.asarray(own, dtype=np.float64)
    m = len(poses.pos)
    if m == len(t):
        return t
    if 1 < m < len(t):
        k = (len(t) - 1) // (m - 1)
        if len(t[::k]) == m:
            return t[::k]
    raise RecordingError(f"poses: expected one pose per sample ({len(t)}) or every k-th "
                         f"sample, found {m} poses")


def _decimation(t, rate_hz) -> np.ndarray:
    """Indices of the samples kept for poses: a stride of ~1/(rate dt), plus the last."""
    n = len(t)
    if n < 2 or rate_hz <= 0:
        return np.arange(n)
    dt = float(np.median(np.diff(t)))
    stride = max(1, int(round(1.0 / (rate_hz * dt)))) if dt > 0 else 1
    idx = np.arange(0, n, stride)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


def _resolve_mesh(mesh) -> Path | None:
    """A body's mesh file: absolute, else relative to the repository root, else to the cwd."""
    if not mesh:
        return None
    p = Path(mesh)
    for cand in ([p] if p.is_absolute() else [_REPO_ROOT / p, Path.cwd() / p]):
        if cand.is_file():
            return cand
    return None
