"""Logging a trace's signals and the run's texts (scenario, summary) into a Rerun stream."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from savgs_rig.results.recording_entities import SIGNALS, TIMELINE, _join, _ns, sample_digest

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


def _log_text(rec, entity, text) -> None:
    import rerun as rr

    rec.log(entity, rr.TextDocument(str(text), media_type=rr.MediaType.TEXT), static=True)


def _time_column(t):
    import rerun as rr

    return rr.TimeColumn(TIMELINE, duration=_ns(t).astype("timedelta64[ns]"))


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
