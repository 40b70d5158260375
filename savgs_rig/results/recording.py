"""Rerun ``.rrd`` recordings of a run, for headless review in the Rerun viewer.

A recording explains itself: every signal of the :class:`~savgs_rig.sim.trace.Trace`
on the ``sim_time`` timeline (exact nanosecond durations), the rig in 3D (body
meshes logged once as static assets, their poses over time), the scenario YAML
and the run's summary as static text, and a default viewer layout built in code.

Entity layout (``<prefix>`` is empty for a single run, ``passive/`` and
``active/`` in a comparison)::

    <prefix>signals/comfort/body_acc        body acceleration [m/s^2]
    <prefix>signals/travel/susp_defl        body-to-wheel travel z_s - z_u [m]
    <prefix>signals/travel/strut_defl       equivalent spring deflection x1 [m]
    <prefix>signals/travel/tyre_defl        tyre deflection z_u - z_r [m]
    <prefix>signals/link/{angle,angle_cmd}  link rotation from the minimal state [rad]
    <prefix>signals/link/speed|torque|power [rad/s], [N m], [W]
    <prefix>signals/control/{u_star,u}      equivalent actuator speed [m/s]
    <prefix>signals/tyre/force              tyre force [N]
    <prefix>road/height, road/velocity      road input [m], [m/s]
    <prefix>rig/<body>                      mesh (static) and pose (Transform3D) of a body
    <prefix>summary/json                    the run's summary (static text)
    <prefix>recording/digest                SHA-256 of every sampled entity (static text)
    scenario/yaml                           the scenario file (static text)

Signals are logged at every sample of the trace (the rms a reader recomputes must
equal the run's). Poses are decimated to at most :data:`POSE_RATE_HZ` (200 Hz;
the multibody run already samples them at 100 Hz): smooth playback of a 2 Hz
bump needs far less, and poses would otherwise dominate the file. A trace
without bodies (the linear model) gets a schematic quarter car (body box, wheel,
road plate) driven by z_s, z_u and z_r.

A recording is encoded in memory (footer included), then written either into a
temporary file the caller's :class:`~savgs_rig.results.outputs.RunOutputs` created and
will commit (a :class:`~savgs_rig.results.outputs.TempFile`), or atomically to a final
path (a unique, exclusively created temporary file beside it, renamed onto it).
Both never follow a symlink; every write returns the file's SHA-256.

Importing the Rerun SDK costs about 0.6 s, more than an 8 s multibody run
itself. :class:`RecordingWriter` starts a helper process that pays it in
parallel with the simulation; the run then hands its trace over and waits only
for the write (tens of milliseconds).
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import struct
import subprocess
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from savgs_rig.errors import RecordingError
from savgs_rig.paths import REPO_ROOT as _REPO_ROOT
from savgs_rig.sim.trace import Trace

TIMELINE = "sim_time"
"""Name of the simulation-time timeline (durations, nanoseconds)."""

POSE_RATE_HZ = 200.0
"""Default rate the body poses are decimated to [Hz]."""

DIGEST_ENTITY = "recording/digest"
SCENARIO_ENTITY = "scenario/yaml"
SUMMARY_ENTITY = "summary/json"

# Trace attribute -> (entity path, metric key, label, unit). The metric keys are
# the summary's names where it has one (rms.body_acc, rms.control_u, ...).
SIGNALS: dict[str, tuple[str, str, str, str]] = {
    "body_acc": ("signals/comfort/body_acc", "body_acc", "body acceleration", "m/s²"),
    "susp_defl": ("signals/travel/susp_defl", "susp_defl", "body-to-wheel travel", "m"),
    "strut_defl": ("signals/travel/strut_defl", "strut_defl", "strut deflection x1", "m"),
    "tyre_defl": ("signals/travel/tyre_defl", "tyre_defl", "tyre deflection", "m"),
    "link_angle": ("signals/link/angle", "link_angle", "link angle", "rad"),
    "link_angle_cmd": ("signals/link/angle_cmd", "link_angle_cmd", "link angle command", "rad"),
    "link_speed": ("signals/link/speed", "link_speed", "link speed", "rad/s"),
    "link_torque": ("signals/link/torque", "link_torque", "link torque", "N m"),
    "link_power": ("signals/link/power", "link_power", "link power", "W"),
    "u_star": ("signals/control/u_star", "control_u_star", "u* commanded", "m/s"),
    "u": ("signals/control/u", "control_u", "u achieved", "m/s"),
    "tyre_force": ("signals/tyre/force", "tyre_force", "tyre force", "N"),
    "z_r": ("road/height", "road_height", "road height", "m"),
    "dz_r": ("road/velocity", "road_velocity", "road velocity", "m/s"),
}

# Entity path (without prefix) -> metric key, for readers.
METRIC_KEYS: dict[str, str] = {path: key for path, key, _, _ in SIGNALS.values()}


_SERIES_COLORS = {
    "body_acc": (230, 85, 13), "susp_defl": (49, 130, 189), "strut_defl": (107, 174, 214),
    "tyre_defl": (49, 163, 84), "link_angle": (117, 107, 177), "link_angle_cmd": (188, 189, 220),
    "link_speed": (117, 107, 177), "link_torque": (222, 45, 38), "link_power": (140, 81, 10),
    "u_star": (188, 189, 220), "u": (117, 107, 177), "tyre_force": (49, 163, 84),
    "z_r": (99, 99, 99), "dz_r": (150, 150, 150),
}
# In a comparison the passive run is drawn faded towards grey, the active run in
# full colour, so that the two overlay legibly.
_PASSIVE_GREY, _PASSIVE_FADE = (150, 150, 150), 0.6

_BODY_COLORS = [(180, 180, 190), (70, 130, 180), (205, 133, 63), (60, 179, 113),
                (220, 20, 60), (255, 215, 0), (147, 112, 219), (64, 64, 64),
                (0, 191, 255), (244, 164, 96)]


def write_recording(path, trace: Trace, *, scenario_text: str, summary: dict,
                    prefix: str = "", application_id: str = "savgs_rig",
                    pose_rate_hz: float = POSE_RATE_HZ) -> str:
    """Write one run to a Rerun recording, atomically; return its SHA-256 (hex).

    Parameters
    ----------
    path : str, os.PathLike or savgs_rig.results.outputs.TempFile
        Destination ``.rrd`` file (parent directories are created), or a
        temporary file made by :meth:`savgs_rig.results.outputs.RunOutputs.temp` to write
        into (the caller commits it).
    trace : Trace
        The run's signals (and body poses for a multibody run).
    scenario_text : str
        The scenario YAML as run (logged verbatim at ``scenario/yaml``).
    summary : dict
        The run's summary (logged as JSON at ``<prefix>summary/json``).
    prefix : str
        Entity-path prefix for this run (``""`` or, e.g., ``"passive"``).
    application_id : str
        Rerun application id (the viewer groups recordings by it).
    pose_rate_hz : float
        Rate the body poses are decimated to [Hz]; every signal sample is kept.

    Raises
    ------
    RecordingError
        If the trace is malformed (times not 1-D and finite, a signal of the wrong
        shape); nothing is left at ``path`` then.
    """
    prefix = _norm_prefix(prefix)
    _check_trace(path, prefix, trace)
    return _write(path, [(prefix, trace, summary)], scenario_text=scenario_text,
           application_id=application_id, pose_rate_hz=pose_rate_hz,
           blueprint=default_blueprint([prefix], trace_has_link=_has_link(trace),
                                       eye=_eye_for(trace)))


def write_comparison_recording(path, traces: Mapping[str, Trace], *, scenario_text: str,
                               summaries: Mapping[str, dict],
                               application_id: str = "savgs_rig",
                               pose_rate_hz: float = POSE_RATE_HZ) -> str:
    """Write several runs (e.g. passive and active) into one recording; return its SHA-256.

    Each run lives under its own prefix (the key of ``traces``: ``passive/...``,
    ``active/...``); the plots of the default blueprint overlay the runs and the
    3D views sit side by side.

    Parameters
    ----------
    path : str, os.PathLike or savgs_rig.results.outputs.TempFile
        As for :func:`write_recording`.
    traces : mapping of str to Trace
        Runs by prefix, e.g. ``{"passive": tp, "active": ta}``.
    scenario_text : str
        The scenario YAML (logged once at ``scenario/yaml``).
    summaries : mapping of str to dict
        Summary of each run, same keys as ``traces``.
    application_id, pose_rate_hz
        As for :func:`write_recording`.
    """
    if set(traces) != set(summaries):
        raise RecordingError(f"{path}: traces and summaries must have the same runs; "
                             f"found {sorted(traces)} and {sorted(summaries)}")
    runs = [(_norm_prefix(k), traces[k], summaries[k]) for k in traces]
    if any(p == "" for p, _, _ in runs):
        raise RecordingError(f"{path}: every run of a comparison needs a non-empty prefix")
    for prefix, trace, _ in runs:
        _check_trace(path, prefix, trace)
    has_link = any(_has_link(tr) for tr in traces.values())
    return _write(path, runs, scenario_text=scenario_text, application_id=application_id,
           pose_rate_hz=pose_rate_hz,
           blueprint=default_blueprint([p for p, _, _ in runs], trace_has_link=has_link,
                                       eye=_eye_for(runs[0][1])))


def default_blueprint(prefixes, *, trace_has_link: bool = True, eye=None):
    """The viewer layout: 3D rig on the left, comfort/travel/road/actuator plots right.

    Parameters
    ----------
    prefixes : list of str
        Run prefixes (``[""]`` for a single run, ``["passive", "active"]``).
    trace_has_link : bool
        Whether to include the link/actuator plots.
    eye : tuple of (position, look_target), optional
        Initial 3D camera [m], in the rig's frame; the viewer's default otherwise.

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    import rerun.blueprint as rrb

    prefixes = [_norm_prefix(p) for p in prefixes]

    def contents(*paths):
        return [f"/{_join(p, path)}" for p in prefixes for path in paths]

    def plot(name, *paths):
        return rrb.TimeSeriesView(origin="/", contents=contents(*paths), name=name,
                                  plot_legend=rrb.PlotLegend(corner="LeftTop"))

    plots = [
        plot("comfort: body acceleration [m/s²]", "signals/comfort/**"),
        plot("travel [m]", "signals/travel/**"),
        plot("road [m]", "road/height"),
    ]
    if trace_has_link:
        plots.append(rrb.Tabs(
            plot("link angle [rad]", "signals/link/angle", "signals/link/angle_cmd"),
            plot("actuator u [m/s]", "signals/control/**"),
            plot("link speed [rad/s]", "signals/link/speed"),
            plot("link torque [N m]", "signals/link/torque"),
            plot("link power [W]", "signals/link/power"),
            plot("tyre force [N]", "signals/tyre/**"),
        ))
    else:
        plots.append(plot("tyre force [N]", "signals/tyre/**"))
    eye_controls = (rrb.EyeControls3D(position=eye[0], look_target=eye[1], eye_up=[0, 0, 1])
                    if eye is not None else None)
    views_3d = [rrb.Spatial3DView(origin=f"/{_join(p, 'rig')}",
                                  name=f"{p.rstrip('/') or 'rig'} 3D (z up)",
                                  eye_controls=eye_controls)
                for p in prefixes]
    left = views_3d[0] if len(views_3d) == 1 else rrb.Vertical(*views_3d)
    return rrb.Blueprint(
        rrb.Horizontal(left, rrb.Vertical(*plots, row_shares=[1.0] * len(plots)),
                       column_shares=[1.1, 1.0]),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


# --------------------------------------------------------------------------- helper process

class RecordingWriter:
    """Writes recordings from a helper process that imports the Rerun SDK in advance.

    Create it when a run starts (``savgs-rig run`` without ``--no-record``); the
    helper imports the SDK while the run simulates. :meth:`write_recording` and
    :meth:`write_comparison_recording` take the module functions' arguments,
    send them to the helper (pickled, through a pipe) and return when the file is
    complete, raising what the write raised. If the helper cannot be started or
    dies, the write happens in this process instead, with the same result.
    Both return the file's SHA-256. The helper runs in its own session, so a
    Ctrl-C reaches only this process, which then kills and joins the helper
    (leaving the context manager with an exception does the same).
    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self):
        self._proc = None
        env = dict(os.environ)  # the helper imports this package from where we did
        env["PYTHONPATH"] = os.pathsep.join(
            [str(_REPO_ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-c", "from savgs_rig.results.recording import _serve; _serve()"],
                stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env,
                start_new_session=True)
        except OSError:
            self._proc = None

    def write_recording(self, path, trace, **kwargs) -> str:
        """As :func:`write_recording`, written by the helper process."""
        return self._call("write_recording", path, trace, kwargs)

    def write_comparison_recording(self, path, traces, **kwargs) -> str:
        """As :func:`write_comparison_recording`, written by the helper process."""
        return self._call("write_comparison_recording", path, traces, kwargs)

    def _call(self, name, path, data, kwargs) -> str:
        from savgs_rig.results.outputs import TempFile

        target = path if isinstance(path, TempFile) else str(path)
        reply = None
        if self._proc is not None and self._proc.poll() is None:
            try:
                _send(self._proc.stdin, (name, target, data, kwargs))
                reply = _receive(self._proc.stdout)
            except (OSError, EOFError, pickle.PickleError, struct.error):
                reply = None
        if reply is None:  # no helper: write here
            self.close()
            return globals()[name](path, data, **kwargs)
        status, value = reply
        if status != "ok":
            raise value
        return value

    def close(self, *, kill: bool = False) -> None:
        """Stop the helper process: it exits when its input closes; ``kill``: at once."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            if kill:
                proc.kill()
            else:
                proc.stdin.close()
            proc.wait(timeout=30)
        except (OSError, subprocess.TimeoutExpired):
            proc.kill()
            proc.wait()
        finally:
            for stream in (proc.stdin, proc.stdout):
                try:
                    stream.close()
                except OSError:
                    pass

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(kill=exc_type is not None)

    def __del__(self):
        if getattr(self, "_proc", None) is not None:
            self.close()


def _send(stream, obj) -> None:
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(struct.pack("<Q", len(data)))
    stream.write(data)
    stream.flush()


def _receive(stream):
    head = stream.read(8)
    if len(head) < 8:
        raise EOFError("helper process closed its output")
    (size,) = struct.unpack("<Q", head)
    data = stream.read(size)
    if len(data) < size:
        raise EOFError("helper process closed its output mid-reply")
    return pickle.loads(data)


def _serve() -> None:
    """Helper process: import the SDK, then write each recording it is sent."""
    import rerun  # noqa: F401  (the point: paid before the first request)
    import rerun.blueprint  # noqa: F401

    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing may write into the reply stream
    while True:
        try:
            name, path, data, kwargs = _receive(stdin)
        except EOFError:
            return
        try:
            digest = {"write_recording": write_recording,
                      "write_comparison_recording": write_comparison_recording}[name](
                path, data, **kwargs)
            reply = ("ok", digest)
        except Exception as exc:  # sent back and raised in the caller
            try:
                pickle.dumps(exc)
                reply = ("error", exc)
            except Exception:
                reply = ("error", RuntimeError(f"{type(exc).__name__}: {exc}"))
        _send(stdout, reply)


# --------------------------------------------------------------------------- writing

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


def _write(path, runs, *, scenario_text, application_id, pose_rate_hz, blueprint) -> str:
    """Encode the runs, then write them to ``path``; return the file's SHA-256 (hex).

    ``path`` is either a :class:`~savgs_rig.results.outputs.TempFile` (created by the
    caller's :class:`~savgs_rig.results.outputs.RunOutputs`, which commits it): the bytes
    go into exactly that file, opened without following symlinks; or a final
    path: the bytes go to a unique, exclusively created temporary file beside it,
    renamed onto it. The recording is encoded in memory first, so a failure while
    logging leaves no file at all.
    """
    from savgs_rig.results.outputs import TempFile, create_temp, open_temp, write_fd

    data = _encode(runs, scenario_text=scenario_text, application_id=application_id,
                   pose_rate_hz=pose_rate_hz, blueprint=blueprint)
    if isinstance(path, TempFile):
        return write_fd(open_temp(path), data, path=path.path)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = create_temp(path.parent, path.name)
    try:
        digest = write_fd(fd, data, path=tmp.path)
        os.replace(tmp.path, path)
    except BaseException:
        Path(tmp.path).unlink(missing_ok=True)
        raise
    return digest


def _encode(runs, *, scenario_text, application_id, pose_rate_hz, blueprint) -> bytes:
    """The complete ``.rrd`` (footer included) of the runs, as bytes."""
    import rerun as rr

    rec = rr.RecordingStream(application_id)
    stream = rec.binary_stream()
    rec.send_blueprint(blueprint, make_active=False, make_default=True)
    with rec:
        _log_text(rec, SCENARIO_ENTITY, scenario_text)
        for prefix, trace, summary in runs:
            digests: dict[str, str] = {}
            _log_text(rec, _join(prefix, SUMMARY_ENTITY), summary_json(summary))
            _log_signals(rec, prefix, trace, digests,
                         faded=(len(runs) > 1 and prefix == "passive/"))
            _log_rig(rec, prefix, trace, pose_rate_hz, digests)
            _log_text(rec, _join(prefix, DIGEST_ENTITY), json.dumps(digests, indent=1))
    rec.disconnect()
    data = stream.read(flush=True)
    if not data:
        raise RecordingError(f"{application_id}: the Rerun SDK produced an empty recording")
    return data


def _log_text(rec, entity, text) -> None:
    import rerun as rr

    rec.log(entity, rr.TextDocument(str(text), media_type=rr.MediaType.TEXT), static=True)


def _time_column(t):
    import rerun as rr

    return rr.TimeColumn(TIMELINE, duration=_ns(t).astype("timedelta64[ns]"))


def _ns(t) -> np.ndarray:
    """Sample times [s] -> exact int64 nanoseconds (rounded, not truncated)."""
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _log_signals(rec, prefix, trace, digests, *, faded=False) -> None:
    import rerun as rr

    t_ns = _ns(trace.t)
    times = [_time_column(trace.t)]
    run = prefix.rstrip("/")
    for attr, values in trace.signals().items():
        if attr not in SIGNALS:
            continue  # z_s, z_u and their velocities: drawn in 3D, not plotted
        entity, _, label, unit = SIGNALS[attr]
        entity = _join(prefix, entity)
        color = _SERIES_COLORS[attr]
        if faded:
            color = tuple(int(round(c + _PASSIVE_FADE * (g - c)))
                          for c, g in zip(color, _PASSIVE_GREY, strict=True))
        name = f"{run} {label} [{unit}]" if run else f"{label} [{unit}]"
        rec.log(entity, rr.SeriesLines(names=name, colors=[color], widths=1.5), static=True)
        x = np.ascontiguousarray(values, dtype=np.float64)
        rec.send_columns(entity, indexes=times, columns=rr.Scalars.columns(scalars=x))
        digests["/" + entity] = sample_digest(t_ns, [x])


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


def sample_digest(t_ns: np.ndarray, arrays) -> str:
    """SHA-256 of a sampled entity as stored: int64 times then each component's values.

    Parameters
    ----------
    t_ns : ndarray of int64
        Sample times [ns].
    arrays : list of ndarray
        Component values in the stored dtype (float64 scalars; float32 quaternion
        xyzw then translation for poses), in this order.
    """
    h = hashlib.sha256(np.ascontiguousarray(t_ns, dtype=np.int64).tobytes())
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _check_trace(path, prefix, trace) -> None:
    t = np.asarray(trace.t)
    where = f"{path}: trace{' ' + prefix.rstrip('/') if prefix else ''}"
    if t.ndim != 1 or len(t) == 0 or not np.all(np.isfinite(t)):
        raise RecordingError(f"{where}: expected 1-D finite sample times, found shape {t.shape}")
    for name, x in trace.signals().items():
        if np.shape(x) != t.shape:
            raise RecordingError(f"{where}: signal {name} has shape {np.shape(x)}, "
                                 f"expected {t.shape} like t")
    for name, b in trace.bodies.items():
        m = len(b.pos)
        if np.shape(b.pos) != (m, 3) or np.shape(b.quat) != (m, 4):
            raise RecordingError(f"{where}: body {name} poses have shapes {np.shape(b.pos)} and "
                                 f"{np.shape(b.quat)}, expected (m, 3) and (m, 4)")
        try:
            t_pose = pose_times(trace, b)
        except RecordingError as exc:
            raise RecordingError(f"{where}: body {name} {exc}") from None
        if len(t_pose) != m:
            raise RecordingError(f"{where}: body {name} has {m} poses but {len(t_pose)} "
                                 "pose times")


def _has_link(trace) -> bool:
    return any(getattr(trace, a) is not None for a in
               ("link_angle", "link_speed", "link_torque", "link_power", "u", "u_star"))


def _norm_prefix(prefix: str) -> str:
    prefix = (prefix or "").strip("/")
    return f"{prefix}/" if prefix else ""


def _join(prefix: str, path: str) -> str:
    return f"{prefix}{path}"


SUMMARY_ARRAY_LIMIT = 64
"""Arrays longer than this in a summary are not copied into the recording's text."""


def summary_json(summary: dict) -> str:
    """The summary as logged: JSON, with long arrays replaced by a short note.

    A summary is numbers a reader scans; time series (a run's ``diagnostics``
    may carry some) are already in the recording as signals, and as JSON text
    they would cost more time and space than all the signals together.
    """
    return json.dumps(_shorten(summary), indent=2, default=_json_default)


def _shorten(obj):
    if isinstance(obj, dict):
        return {k: _shorten(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        if len(obj) > SUMMARY_ARRAY_LIMIT:
            return f"<{len(obj)} values, not copied into the recording>"
        return [_shorten(v) for v in obj]
    if isinstance(obj, np.ndarray) and obj.size > SUMMARY_ARRAY_LIMIT:
        return f"<array {obj.shape} {obj.dtype}, not copied into the recording>"
    return obj


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"summary value of type {type(obj).__name__} is not JSON serialisable")
