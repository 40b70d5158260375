"""Writing recordings of one run or of a comparison; the default viewer layout.

A recording is encoded in memory, then written atomically to its path or into the
caller's temporary file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from savgs_rig.errors import RecordingError
from savgs_rig.results.recording_entities import (
    DIGEST_ENTITY,
    POSE_RATE_HZ,
    SCENARIO_ENTITY,
    SUMMARY_ENTITY,
    _join,
    _norm_prefix,
)
from savgs_rig.results.recording_rig import _eye_for, _log_rig, pose_times
from savgs_rig.results.recording_signals import _log_signals, _log_text, summary_json
from savgs_rig.sim.trace import Trace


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
