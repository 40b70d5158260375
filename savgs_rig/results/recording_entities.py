"""What a recording holds and where (shared by the writer and the reader).

The timeline, the entity paths, the signals' table and the per-entity sample digest.
"""

from __future__ import annotations

import hashlib

import numpy as np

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


def _ns(t) -> np.ndarray:
    """Sample times [s] -> exact int64 nanoseconds (rounded, not truncated)."""
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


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


def _norm_prefix(prefix: str) -> str:
    prefix = (prefix or "").strip("/")
    return f"{prefix}/" if prefix else ""


def _join(prefix: str, path: str) -> str:
    return f"{prefix}{path}"
