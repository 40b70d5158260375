"""Read a savgs-rig ``.rrd`` recording back with the Rerun SDK (``savgs-rig inspect``).

The reader lists the entities, the ``sim_time`` range and the sample counts, and
recomputes the rms of every recorded signal from the samples stored in the file
(not from the logged summary), under the summary's metric names (``body_acc``,
``susp_defl``, ``strut_defl``, ``tyre_defl``, ``control_u``, ...). The rms is
``sqrt(mean(x**2))`` over the samples in logging order, the metrics' own formula,
so a recording reproduces its run's summary to rounding.

A file is rejected with :class:`~savgs_rig.results.recording.RecordingError` (one line,
naming the file) when it is missing, empty, not an ``.rrd``, truncated (our writer
always writes the footer, so a file without one did not finish), undecodable, or
when its samples no longer match the SHA-256 digests written with them (Rerun's
format has no checksum of its own: a flipped byte inside a sample would otherwise
go unnoticed).
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import re
import select
import signal
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path
from typing import NoReturn

import numpy as np

from savgs_rig.results.recording import (
    DIGEST_ENTITY,
    METRIC_KEYS,
    SCENARIO_ENTITY,
    SUMMARY_ENTITY,
    TIMELINE,
    RecordingError,
    sample_digest,
)
from savgs_rig.signals import rms

__all__ = ["RecordingError", "inspect_recording", "format_inspection", "read_signals",
           "read_poses"]

INSPECT_SCHEMA = "savgs-rig.inspect/1"

_ROW_ID = "rerun.controls.RowId"
_SCALARS = "Scalars:scalars"
_TRANSLATION = "Transform3D:translation"
_QUATERNION = "Transform3D:quaternion"
_TEXT = "TextDocument:text"
_POSE_RE = re.compile(r"^(?:(?P<prefix>.+)/)?rig/(?P<body>[^/]+)$")

_UNITS = {"body_acc": "m/s^2", "susp_defl": "m", "strut_defl": "m", "tyre_defl": "m",
          "link_angle": "rad", "link_angle_cmd": "rad", "link_speed": "rad/s",
          "link_torque": "N m", "link_power": "W", "control_u_star": "m/s",
          "control_u": "m/s", "tyre_force": "N", "road_height": "m", "road_velocity": "m/s"}


class _Entity:
    """Everything one entity holds, assembled from its chunks."""

    def __init__(self, path: str):
        self.path = path
        self.static: dict[str, list] = {}
        self.components: set[str] = set()
        self._rowids: list[np.ndarray] = []
        self._times: list[np.ndarray] = []
        self._values: dict[str, list[np.ndarray]] = {}
        self.rows = 0
        self.t_ns: np.ndarray | None = None
        self.values: dict[str, np.ndarray] = {}

    def finish(self) -> None:
        if not self._times:
            return
        order = _row_order(np.concatenate(self._rowids))
        self.t_ns = np.concatenate(self._times)[order]
        for comp, parts in self._values.items():
            if sum(len(p) for p in parts) == len(order):
                self.values[comp] = np.concatenate(parts)[order]


def inspect_recording(path) -> dict:
    """Entities, time range, sample counts and recomputed rms of a recording.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.rrd`` file written by :func:`savgs_rig.results.recording.write_recording`
        (or :func:`~savgs_rig.results.recording.write_comparison_recording`).

    Returns
    -------
    dict
        ``schema``, ``file``, ``size_bytes``, ``application_id``, ``recording_id``,
        ``timeline``, ``time_range`` {``start_ns``, ``end_ns``, ``start_s``,
        ``end_s``}, ``entities`` (list of {``path``, ``samples`` (rows on the
        timeline), ``static`` (has static data), ``components``, ``start_ns``,
        ``end_ns``}), ``runs`` keyed by prefix
        (``""`` for a single run, ``"passive"``/``"active"`` in a comparison), each
        {``rms`` [SI units of the signal], ``samples``, ``time_range``,
        ``bodies`` {name: {``poses``, ``mesh``}}, ``summary`` (the logged summary or
        None), ``summary_rms_rel_diff`` (recomputed against logged, per key),
        ``verified`` (digests checked)}, ``scenario_yaml``; and for a single run
        ``rms`` and ``samples`` at top level too.

    Raises
    ------
    RecordingError
        The file is missing, empty, not a recording, truncated or corrupt.
    """
    path = Path(path)
    meta, entities = _load(path)
    runs: dict[str, dict] = {}
    _check_digests(path, entities, runs)  # first: no numbers from samples that fail it
    _add_signals_and_poses(entities, runs)
    _add_summaries(path, entities, runs)
    scen = entities.get("/" + SCENARIO_ENTITY)
    all_t = [e.t_ns for e in entities.values() if e.t_ns is not None and len(e.t_ns)]
    info = {
        "schema": INSPECT_SCHEMA,
        "file": str(path),
        "size_bytes": path.stat().st_size,
        "application_id": meta["application_id"],
        "recording_id": meta["recording_id"],
        "timeline": TIMELINE,
        "time_range": _merge_range(None, np.concatenate(all_t)) if all_t else None,
        "entities": _entity_table(entities),
        "runs": {k: _ordered(runs[k]) for k in sorted(runs)},
        "scenario_yaml": scen.static[_TEXT][-1] if scen and _TEXT in scen.static else None,
    }
    if list(runs) == [""]:
        info["rms"] = runs[""]["rms"]
        info["samples"] = runs[""]["samples"]
    return info


def read_signals(path, prefix: str = "") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The recorded signals of one run, by metric key.

    Parameters
    ----------
    path : str or os.PathLike
        The recording.
    prefix : str
        Run prefix (``""``, ``"passive"``, ``"active"``).

    Returns
    -------
    dict
        ``key -> (t_ns, values)``: int64 times [ns] and float64 values (SI), in
        logging order.
    """
    _, entities = _load(Path(path))
    out = {}
    for ent in entities.values():
        key = _metric_key(ent.path)
        if key and key[0] == prefix.strip("/") and _SCALARS in ent.values:
            out[key[1]] = (ent.t_ns, ent.values[_SCALARS])
    return out


def read_poses(path, prefix: str = "") -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The recorded body poses of one run.

    Returns
    -------
    dict
        ``body -> (t_ns, pos, quat)``: int64 times [ns], positions (n, 3) [m] and
        quaternions (n, 4) in MuJoCo order (w, x, y, z); both stored as float32.
    """
    _, entities = _load(Path(path))
    out = {}
    for ent in entities.values():
        m = _POSE_RE.match(ent.path.lstrip("/"))
        if m and (m.group("prefix") or "") == prefix.strip("/") and _TRANSLATION in ent.values:
            q = ent.values.get(_QUATERNION)
            quat = q[:, [3, 0, 1, 2]] if q is not None else None
            out[m.group("body")] = (ent.t_ns, ent.values[_TRANSLATION], quat)
    return out


def format_inspection(info: dict) -> str:
    """Human-readable tables of :func:`inspect_recording`'s result.

    Parameters
    ----------
    info : dict
        What :func:`inspect_recording` returned.
    """
    lines = [f"{info['file']}  ({info['size_bytes'] / 1e6:.2f} MB, application "
             f"{info['application_id']}, recording {info['recording_id']})"]
    tr = info["time_range"]
    if tr:
        lines.append(f"timeline {info['timeline']}: {tr['start_s']:.6f} .. {tr['end_s']:.6f} s "
                     f"({tr['start_ns']} .. {tr['end_ns']} ns)")
    for prefix, r in info["runs"].items():
        lines.append("")
        verified = "samples match their digests" if r["verified"] else "no digests to check"
        lines.append(f"run {prefix or '(single)'}: {verified}")
        lines.append(f"  {'signal':<16}{'samples':>9}  {'rms':>14}  {'unit':<6} "
                     f"{'summary rel diff':>16}")
        for k, v in r["rms"].items():
            diff = r["summary_rms_rel_diff"].get(k)
            diff_s = f"{diff:.1e}" if diff is not None else "-"
            lines.append(f"  {k:<16}{r['samples'][k]:>9}  {v:>14.6e}  {_UNITS.get(k, ''):<6} "
                         f"{diff_s:>16}")
        if r["bodies"]:
            bodies = ", ".join(f"{n} {b['poses']}{'' if b['mesh'] else ' (no mesh)'}"
                               for n, b in r["bodies"].items())
            lines.extend(textwrap.wrap(f"bodies (poses): {bodies}", width=96,
                                       initial_indent="  ", subsequent_indent="    "))
    lines.append("")
    lines.append(f"{'entity':<44}{'samples':>8}  {'time [s]':<16} components")
    for e in info["entities"]:
        when = ("static" if not e["samples"] else
                f"{e['start_ns'] / 1e9:.3f} .. {e['end_ns'] / 1e9:.3f}")
        archetypes = sorted({c.split(":")[0] for c in e["components"]})
        lines.append(f"{e['path']:<44}{e['samples']:>8}  {when:<16} {', '.join(archetypes)}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- internals

def _run(runs: dict[str, dict], prefix: str) -> dict:
    """The inspection of run ``prefix`` in ``runs``, created empty on first use."""
    return runs.setdefault(prefix, {"rms": {}, "samples": {}, "time_range": None,
                                    "bodies": {}, "summary": None,
                                    "summary_rms_rel_diff": {}, "verified": False})


def _check_digests(path: Path, entities: dict, runs: dict[str, dict]) -> None:
    """Check every run's samples against its digest entity; mark those runs verified."""
    for ent in entities.values():
        p = ent.path.lstrip("/")
        if p.endswith(DIGEST_ENTITY) and _TEXT in ent.static:
            _verify_digests(path, ent, entities)
            _run(runs, p[: -len(DIGEST_ENTITY)].rstrip("/"))["verified"] = True


def _add_signals_and_poses(entities: dict, runs: dict[str, dict]) -> None:
    """Each run's rms, sample count and time range per signal, and pose count per body."""
    for ent in entities.values():
        key = _metric_key(ent.path)
        if key is not None and _SCALARS in ent.values:
            prefix, name = key
            x = ent.values[_SCALARS]
            r = _run(runs, prefix)
            # The metrics' formula, over all samples in logging order.
            r["rms"][name] = rms(x)
            r["samples"][name] = int(len(x))
            r["time_range"] = _merge_range(r["time_range"], ent.t_ns)
        m = _POSE_RE.match(ent.path.lstrip("/"))
        if m and _TRANSLATION in ent.values:
            r = _run(runs, m.group("prefix") or "")
            r["bodies"][m.group("body")] = {
                "poses": int(len(ent.values[_TRANSLATION])),
                "mesh": "Asset3D:blob" in ent.static,
            }


def _add_summaries(path: Path, entities: dict, runs: dict[str, dict]) -> None:
    """Each run's logged summary, and its rms against the recomputed one (relative)."""
    for ent in entities.values():
        p = ent.path.lstrip("/")
        if p.endswith(SUMMARY_ENTITY) and _TEXT in ent.static:
            prefix = p[: -len(SUMMARY_ENTITY)].rstrip("/")
            try:
                summary = json.loads(ent.static[_TEXT][-1])
            except ValueError:
                raise RecordingError(f"{path}: corrupt recording: {ent.path} is not valid "
                                     "JSON") from None
            r = _run(runs, prefix)
            r["summary"] = summary
            logged = summary.get("rms") if isinstance(summary, dict) else None
            for k, v in (logged or {}).items():
                if isinstance(v, (int, float)) and k in r["rms"]:
                    r["summary_rms_rel_diff"][k] = _rel_diff(r["rms"][k], float(v))


def _entity_table(entities: dict) -> list[dict]:
    """One row per entity (path order): samples on the timeline, static data, components."""
    return [
        {"path": e.path, "samples": 0 if e.t_ns is None else int(len(e.t_ns)),
         "static": bool(e.static), "components": sorted(e.components),
         "start_ns": int(e.t_ns.min()) if e.t_ns is not None and len(e.t_ns) else None,
         "end_ns": int(e.t_ns.max()) if e.t_ns is not None and len(e.t_ns) else None}
        for e in sorted(entities.values(), key=lambda e: e.path)
        if e.path != "/__properties"
    ]


READ_TIMEOUT_S = 120.0
"""Longest a (forked) read may take before it is killed [s]."""


def _load(path: Path):
    """Decode a recording in a forked child where the OS allows it.

    Rerun's decoder aborts the whole process (SIGABRT from a Rust panic in a
    worker thread) on some corrupt files, for example a flipped bit in a buffer
    offset; no exception can be caught then. Reading in a forked child turns
    that into a RecordingError. Forking copies the already imported SDK, so it
    costs milliseconds, not a new interpreter. Elsewhere (no ``os.fork``) the
    file is read in-process.
    """
    if not hasattr(os, "fork"):
        return _load_here(path)
    read_fd, write_fd = os.pipe()
    with warnings.catch_warnings():
        # Python >= 3.12 warns about fork() in a threaded process; the child only
        # reads a file with fresh reader objects and leaves with os._exit.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # child
        os.close(read_fd)
        _decode_in_child(path, write_fd)
    os.close(write_fd)
    return _result_from_child(path, pid, read_fd)


def _decode_in_child(path: Path, write_fd: int) -> NoReturn:
    """In the forked child: decode ``path``, pickle the outcome into ``write_fd``, exit.

    Never returns: the child leaves with ``os._exit`` (status 0 once the outcome,
    a result or a RecordingError's message, is written; 3 if writing it failed).
    """
    import faulthandler

    faulthandler.disable()  # an abort here is reported by the parent, in one line
    code = 0
    try:
        try:
            payload = pickle.dumps(("ok", _load_here(path)))
        except RecordingError as exc:
            payload = pickle.dumps(("error", str(exc)))
        with os.fdopen(write_fd, "wb") as out:
            out.write(payload)
    except BaseException:
        code = 3
    os._exit(code)


def _result_from_child(path: Path, pid: int, read_fd: int):
    """In the parent: read the child's pickled outcome from ``read_fd`` and reap it.

    Kills the child after :data:`READ_TIMEOUT_S`; a crash (signal or non-zero
    status, or nothing written) or an error the child reported becomes a
    RecordingError.
    """
    chunks, deadline = [], time.monotonic() + READ_TIMEOUT_S
    try:
        while True:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([read_fd], [], [], max(left, 0.0))
            if not ready:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                raise RecordingError(f"{path}: reading the recording took longer than "
                                     f"{READ_TIMEOUT_S:.0f} s; gave up")
            block = os.read(read_fd, 1 << 20)
            if not block:
                break
            chunks.append(block)
    finally:
        os.close(read_fd)
    _, status = os.waitpid(pid, 0)
    if not chunks or status != 0:
        why = (f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status)
               else f"exit status {os.waitstatus_to_exitcode(status)}")
        raise RecordingError(f"{path}: corrupt recording: the Rerun decoder crashed reading it "
                             f"({why})")
    kind, value = pickle.loads(b"".join(chunks))
    if kind == "error":
        raise RecordingError(value)
    return value


def _load_here(path: Path):
    """Open, check and decode a recording; every failure becomes one RecordingError line."""
    from rerun.chunk import RrdReader

    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    if not path.is_file():
        raise RecordingError(f"{path}: not a file")
    if path.stat().st_size == 0:
        raise RecordingError(f"{path}: empty file, not a Rerun recording")
    try:
        with _stderr_kept_on_success(), warnings.catch_warnings():
            # A missing footer is reported by store() below, as an error.
            warnings.simplefilter("ignore")
            reader = RrdReader(path)
            stores = reader.recordings()
            if not stores:
                raise RecordingError(f"{path}: holds no Rerun recording store")
            store = stores[0]
            try:
                reader.store(store=store)
            except Exception as exc:
                if "footer" in str(exc):
                    raise RecordingError(f"{path}: truncated or unfinished recording (no "
                                         "footer: the writer did not close it)") from None
                raise
            entities: dict[str, _Entity] = {}
            for chunk in reader.stream(store=store):
                _add_chunk(entities, chunk)
    except RecordingError:
        raise
    except (KeyboardInterrupt, SystemExit, GeneratorExit):
        raise
    except BaseException as exc:  # noqa: B036 - a Rust panic in the decoder is a BaseException
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise RecordingError(f"{path}: not a readable Rerun recording: {msg[:300]}") from None
    for ent in entities.values():
        ent.finish()
    meta = {"application_id": store.application_id, "recording_id": store.recording_id}
    return meta, entities


@contextlib.contextmanager
def _stderr_kept_on_success():
    """Hold back what the native decoder prints on fd 2 (a panic's backtrace) while reading.

    On success the held-back text is written out; on failure it is dropped, so
    the caller's one-line RecordingError is all a user sees.
    """
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:  # no usable fd 2 (embedded interpreters): read unguarded
        yield
        return
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), 2)
        ok = False
        try:
            yield
            ok = True
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            if ok:
                held.seek(0)
                text = held.read()
                if text:
                    sys.stderr.write(text.decode(errors="replace"))


def _add_chunk(entities: dict, chunk) -> None:
    import pyarrow as pa

    ent = entities.setdefault(chunk.entity_path, _Entity(chunk.entity_path))
    rb = chunk.to_record_batch()
    ent.rows += rb.num_rows
    data = [f.name for f in rb.schema
            if (f.metadata or {}).get(b"rerun:kind") == b"data"]
    ent.components.update(data)
    if chunk.is_static or TIMELINE not in rb.schema.names:
        for name in data:
            ent.static[name] = _flat(rb.column(name)).to_pylist()
        return
    ent._rowids.append(_rowids(rb.column(_ROW_ID)))
    ent._times.append(rb.column(TIMELINE).cast(pa.int64()).to_numpy(zero_copy_only=False))
    for name in data:
        col = rb.column(name)
        if col.null_count or not np.all(col.value_lengths().to_numpy(zero_copy_only=False) == 1):
            continue  # not one instance per row: counted, not decoded
        values = _flat(col)
        width = None
        if pa.types.is_fixed_size_list(values.type):
            width = values.type.list_size
            values = values.flatten()
        arr = values.to_numpy(zero_copy_only=False)
        ent._values.setdefault(name, []).append(arr.reshape(-1, width) if width else arr)


def _flat(col):
    """The instances of a list column (one list per row), concatenated."""
    return col.flatten()


def _rowids(col) -> np.ndarray:
    """Row ids (16-byte TUIDs, big-endian time then counter) as (n, 2) uint64."""
    buf = col.buffers()[1]
    raw = np.frombuffer(buf, dtype=np.uint8)[col.offset * 16:(col.offset + len(col)) * 16]
    return raw.reshape(-1, 16).view(">u8").astype(np.uint64).reshape(-1, 2)


def _row_order(rowids: np.ndarray) -> np.ndarray:
    """Indices that put rows in logging order (row ids increase as rows are logged)."""
    return np.lexsort((rowids[:, 1], rowids[:, 0]))


def _ordered(run: dict) -> dict:
    """Signals in the recording module's order (comfort, travel, link, ...)."""
    order = {key: i for i, key in enumerate(METRIC_KEYS.values())}
    for field in ("rms", "samples"):
        run[field] = dict(sorted(run[field].items(), key=lambda kv: order.get(kv[0], 99)))
    return run


def _metric_key(entity_path: str) -> tuple[str, str] | None:
    p = entity_path.lstrip("/")
    for sub, key in METRIC_KEYS.items():
        if p == sub:
            return "", key
        if p.endswith("/" + sub):
            return p[: -len(sub) - 1], key
    return None


def _merge_range(current, t_ns):
    if t_ns is None or len(t_ns) == 0:
        return current
    lo, hi = int(t_ns.min()), int(t_ns.max())
    if current is not None:
        lo, hi = min(lo, current["start_ns"]), max(hi, current["end_ns"])
    return {"start_ns": lo, "end_ns": hi, "start_s": lo / 1e9, "end_s": hi / 1e9}


def _rel_diff(a: float, b: float) -> float:
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if scale > 0 else 0.0


def _verify_digests(path, digest_entity, entities) -> None:
    try:
        digests = json.loads(digest_entity.static[_TEXT][-1])
    except ValueError:
        raise RecordingError(f"{path}: corrupt recording: {digest_entity.path} is not valid "
                             "JSON") from None
    for entity_path, expected in digests.items():
        ent = entities.get(entity_path)
        if ent is None or ent.t_ns is None:
            raise RecordingError(f"{path}: corrupt or incomplete recording: {entity_path} is "
                                 "listed in the digest but holds no samples")
        if _SCALARS in ent.values:
            arrays = [ent.values[_SCALARS].astype(np.float64, copy=False)]
        else:
            arrays = [ent.values.get(_QUATERNION, np.zeros((0, 4), np.float32)),
                      ent.values.get(_TRANSLATION, np.zeros((0, 3), np.float32))]
        if sample_digest(ent.t_ns, arrays) != expected:
            raise RecordingError(f"{path}: corrupt recording: the samples of {entity_path} do "
                                 "not match the digest written with them")
