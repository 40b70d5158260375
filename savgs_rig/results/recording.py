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

Modules: ``recording_entities`` (timeline, entity paths, :data:`SIGNALS`,
:func:`sample_digest`), ``recording_signals`` (signals and texts),
``recording_rig`` (meshes and poses), ``recording_writer`` (encoding, the atomic
write, the viewer layout) and ``recording_helper`` (:class:`RecordingWriter`'s
process); this module gathers what the CLI, the reader and the tests use.
"""

from __future__ import annotations

from savgs_rig.errors import RecordingError
from savgs_rig.results.recording_entities import (
    DIGEST_ENTITY,
    METRIC_KEYS,
    POSE_RATE_HZ,
    SCENARIO_ENTITY,
    SIGNALS,
    SUMMARY_ENTITY,
    TIMELINE,
    sample_digest,
)
from savgs_rig.results.recording_helper import RecordingWriter
from savgs_rig.results.recording_rig import _log_rig, pose_times
from savgs_rig.results.recording_signals import (
    SUMMARY_ARRAY_LIMIT,
    _log_signals,
    _log_text,
    summary_json,
)
from savgs_rig.results.recording_writer import (
    default_blueprint,
    write_comparison_recording,
    write_recording,
)

# The underscored loggers are here for bench/recording.py, which times each stream.
__all__ = [
    "DIGEST_ENTITY", "METRIC_KEYS", "POSE_RATE_HZ", "SCENARIO_ENTITY", "SIGNALS",
    "SUMMARY_ARRAY_LIMIT", "SUMMARY_ENTITY", "TIMELINE", "RecordingError", "RecordingWriter",
    "_log_rig", "_log_signals", "_log_text", "default_blueprint", "pose_times",
    "sample_digest", "summary_json", "write_comparison_recording", "write_recording",
]
