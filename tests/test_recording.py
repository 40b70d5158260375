"""Rerun recordings: write, read back, round trips, bad files, atomic writes.

The round trips compare the recording with the arrays that were logged, so the
reference is the trace itself: rms as the metrics compute it,
``float(np.sqrt(np.mean(x**2)))`` (the lead's metrics, issue 5: to 1e-9 relative),
times as ``np.round(t * 1e9)`` int64 nanoseconds (exact), poses as float32, the
precision Rerun stores Transform3D in (so within 6e-8 relative of the float64
positions).
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from savgs_rig.results import recording, recording_writer
from savgs_rig.results.recording import (
    POSE_RATE_HZ,
    RecordingError,
    write_comparison_recording,
    write_recording,
)
from savgs_rig.results.recording_reader import (
    format_inspection,
    inspect_recording,
    read_poses,
    read_signals,
)
from savgs_rig.sim.trace import BodyPoses, Trace

REL = 1e-9  # issue 5: the recomputed rms equals the run's to 1e-9 relative

SCENARIO = "name: synthetic\nconfiguration: C1\nmodel: linear\n"


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


def _trace(n=2001, dt=1e-3, active=True, seed=0, irregular=False) -> Trace:
    rng = np.random.default_rng(seed)
    if irregular:
        # Times that are not whole nanoseconds: they must round, not truncate.
        t = np.cumsum(rng.uniform(0.5, 1.5, n) * dt)
    else:
        t = np.arange(n) * dt
    sig = {k: rng.standard_normal(n) * s for k, s in
           [("z_r", 1e-3), ("dz_r", 1e-2), ("z_s", 1e-3), ("z_u", 1e-3), ("dz_s", 1e-2),
            ("dz_u", 1e-2), ("body_acc", 0.3), ("susp_defl", 2e-4), ("strut_defl", 2e-4),
            ("tyre_defl", 1e-4), ("tyre_force", 6.4)]}
    if active:
        sig.update({k: rng.standard_normal(n) for k in
                    ("u_star", "u", "link_angle", "link_angle_cmd", "link_speed",
                     "link_torque", "link_power")})
    return Trace(t=t, **sig)


def _summary(trace: Trace) -> dict:
    u = _rms(trace.u) if trace.u is not None else None
    return {"schema": "savgs-rig.summary/1",
            "rms": {"body_acc": _rms(trace.body_acc), "susp_defl": _rms(trace.susp_defl),
                    "strut_defl": _rms(trace.strut_defl), "tyre_defl": _rms(trace.tyre_defl),
                    "control_u": u}}


def _with_bodies(trace: Trace, tmp_path: Path) -> Trace:
    import trimesh

    mesh = tmp_path / "box.stl"
    trimesh.creation.box(extents=[0.01, 0.02, 0.03]).export(mesh)
    n = len(trace.t)
    rng = np.random.default_rng(1)
    q = rng.standard_normal((n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    trace.bodies = {
        "chassis": BodyPoses(pos=0.1 + 0.01 * rng.standard_normal((n, 3)), quat=q,
                             mesh=str(mesh)),
        "lower_arm": BodyPoses(pos=rng.standard_normal((n, 3)) * 0.05,
                               quat=np.tile([1.0, 0, 0, 0], (n, 1)),
                               mesh="meshes/no_such_mesh.stl"),
    }
    return trace


# --------------------------------------------------------------------------- round trips

def test_rms_times_and_text_round_trip(tmp_path):
    trace = _trace(irregular=True)
    out = tmp_path / "recording.rrd"
    summary = _summary(trace)
    digest = write_recording(out, trace, scenario_text=SCENARIO, summary=summary)
    assert digest == hashlib.sha256(out.read_bytes()).hexdigest()
    info = inspect_recording(out)

    for attr, (_, key, _, _) in recording.SIGNALS.items():
        x = getattr(trace, attr)
        assert info["rms"][key] == pytest.approx(_rms(x), rel=REL), key
        assert info["samples"][key] == len(trace.t)
    assert info["runs"][""]["verified"]
    assert info["scenario_yaml"] == SCENARIO
    assert info["runs"][""]["summary"] == summary
    assert max(info["runs"][""]["summary_rms_rel_diff"].values()) <= REL

    ns = np.round(trace.t * 1e9).astype(np.int64)
    assert info["time_range"]["start_ns"] == ns[0]
    assert info["time_range"]["end_ns"] == ns[-1]
    signals = read_signals(out)
    for attr, (_, key, _, _) in recording.SIGNALS.items():
        t_ns, x = signals[key]
        assert t_ns.dtype == np.int64
        np.testing.assert_array_equal(t_ns, ns)  # exact nanoseconds
        np.testing.assert_array_equal(x, getattr(trace, attr))  # float64, bit for bit
    assert [p.name for p in tmp_path.iterdir()] == ["recording.rrd"]  # no temporary left


def test_entity_layout_and_inspection_table(tmp_path):
    out = tmp_path / "r.rrd"
    trace = _trace(n=300)
    write_recording(out, trace, scenario_text=SCENARIO, summary=_summary(trace))
    info = inspect_recording(out)
    paths = {e["path"] for e in info["entities"]}
    for p in ["/signals/comfort/body_acc", "/signals/travel/susp_defl",
              "/signals/travel/strut_defl", "/signals/travel/tyre_defl", "/signals/link/angle",
              "/signals/link/angle_cmd", "/signals/link/speed", "/signals/link/torque",
              "/signals/link/power", "/signals/control/u_star", "/signals/control/u",
              "/signals/tyre/force", "/road/height", "/road/velocity", "/scenario/yaml",
              "/summary/json", "/rig"]:
        assert p in paths, p
    table = format_inspection(info)
    assert "body_acc" in table and "/signals/comfort/body_acc" in table
    json.dumps(info)  # --json must be able to print it


def test_passive_trace_records_only_present_signals(tmp_path):
    out = tmp_path / "passive.rrd"
    trace = _trace(n=500, active=False)
    write_recording(out, trace, scenario_text=SCENARIO, summary=_summary(trace))
    info = inspect_recording(out)
    assert set(info["rms"]) == {"body_acc", "susp_defl", "strut_defl", "tyre_defl",
                                "tyre_force", "road_height", "road_velocity"}
    assert not any(e["path"].startswith("/signals/link") for e in info["entities"])
    # No bodies: a schematic quarter car follows z_s, z_u and z_r.
    poses = read_poses(out)
    assert set(poses) == {"sprung", "wheel", "road"}
    t_ns, pos, _ = poses["sprung"]
    idx = np.round(t_ns / 1e6).astype(int)  # dt = 1 ms
    np.testing.assert_allclose(pos[:, 2] - 0.12, trace.z_s[idx], rtol=0, atol=1e-7)


def test_poses_round_trip_with_meshes(tmp_path):
    trace = _with_bodies(_trace(n=1001), tmp_path)
    out = tmp_path / "mb.rrd"
    with pytest.warns(UserWarning, match="no_such_mesh.stl"):
        write_recording(out, trace, scenario_text=SCENARIO, summary=_summary(trace))
    info = inspect_recording(out)
    bodies = info["runs"][""]["bodies"]
    assert bodies["chassis"]["mesh"] and not bodies["lower_arm"]["mesh"]

    ns = np.round(trace.t * 1e9).astype(np.int64)
    stride = round(1.0 / (POSE_RATE_HZ * 1e-3))  # 200 Hz of 1 kHz samples: every 5th
    idx = np.arange(0, len(trace.t), stride)
    assert idx[-1] == len(trace.t) - 1  # 1001 samples: the last one is on the stride
    for name, (t_ns, pos, quat) in read_poses(out).items():
        ref = trace.bodies[name]
        np.testing.assert_array_equal(t_ns, ns[idx])
        # Stored as float32: equal to the float32 rounding of the run's positions.
        np.testing.assert_array_equal(pos, ref.pos[idx].astype(np.float32))
        np.testing.assert_allclose(pos, ref.pos[idx], rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(quat, ref.quat[idx], rtol=0, atol=1e-7)  # wxyz again
        assert bodies[name]["poses"] == len(idx)


def test_comparison_recording_reports_each_run(tmp_path):
    passive, active = _trace(n=800, active=False, seed=1), _trace(n=800, seed=2)
    out = tmp_path / "compare.rrd"
    write_comparison_recording(out, {"passive": passive, "active": active},
                               scenario_text=SCENARIO,
                               summaries={"passive": _summary(passive),
                                          "active": _summary(active)})
    info = inspect_recording(out)
    assert set(info["runs"]) == {"passive", "active"}
    assert "rms" not in info
    for name, trace in [("passive", passive), ("active", active)]:
        run = info["runs"][name]
        assert run["verified"]
        assert run["rms"]["body_acc"] == pytest.approx(_rms(trace.body_acc), rel=REL)
        assert run["summary"]["rms"]["body_acc"] == _summary(trace)["rms"]["body_acc"]
        t_ns, x = read_signals(out, prefix=name)["tyre_defl"]
        np.testing.assert_array_equal(x, trace.tyre_defl)
    assert "control_u" in info["runs"]["active"]["rms"]
    assert "control_u" not in info["runs"]["passive"]["rms"]
    assert any(e["path"] == "/active/signals/comfort/body_acc" for e in info["entities"])


# --------------------------------------------------------------------------- bad files

@pytest.fixture(scope="module")
def good_rrd(tmp_path_factory) -> bytes:
    path = tmp_path_factory.mktemp("good") / "good.rrd"
    trace = _trace(n=3000)
    write_recording(path, trace, scenario_text=SCENARIO, summary=_summary(trace))
    return path.read_bytes()


def _bad_files(good: bytes) -> dict[str, bytes | None]:
    rng = np.random.default_rng(3)
    overwritten = bytearray(good)
    mid = len(good) // 2
    overwritten[mid:mid + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
    return {
        "missing": None,
        "empty": b"",
        "text": b"name: not a recording\nmodel: linear\n" * 20,
        "random": rng.integers(0, 256, 4096, dtype=np.uint8).tobytes(),
        "truncated_half": good[: len(good) // 2],
        "truncated_footer": good[:-10],
        "overwritten_middle": bytes(overwritten),
    }


@pytest.mark.parametrize("kind", ["missing", "empty", "text", "random", "truncated_half",
                                  "truncated_footer", "overwritten_middle"])
def test_bad_files_give_one_line_recording_error(tmp_path, good_rrd, kind):
    path = tmp_path / f"{kind}.rrd"
    data = _bad_files(good_rrd)[kind]
    if data is not None:
        path.write_bytes(data)
    with pytest.raises(RecordingError) as err:
        inspect_recording(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg
    assert isinstance(err.value, ValueError)


def test_flipped_sample_bit_is_caught_by_the_digest(tmp_path, good_rrd, monkeypatch):
    # Rerun compresses chunks, so the samples cannot be found and flipped in the
    # file. Instead the digest check is fed a changed sample, which is what a flip
    # that the decoder survives amounts to.
    from savgs_rig.results import recording_reader

    path = tmp_path / "ok.rrd"
    path.write_bytes(good_rrd)
    real = recording_reader._add_chunk

    def corrupting(entities, chunk):
        real(entities, chunk)
        ent = entities.get("/signals/comfort/body_acc")
        if ent is not None and ent._values.get("Scalars:scalars"):
            x = ent._values["Scalars:scalars"][0].copy()
            x[7] = np.nextafter(x[7], np.inf)  # one ulp
            ent._values["Scalars:scalars"][0] = x

    monkeypatch.setattr(recording_reader, "_add_chunk", corrupting)
    with pytest.raises(RecordingError, match="signals/comfort/body_acc.*digest"):
        inspect_recording(path)


def test_decoder_crash_becomes_a_recording_error(tmp_path, good_rrd, monkeypatch):
    # Some corrupt files make Rerun's decoder abort the process (a Rust panic in a
    # worker thread): the read runs in a forked child so that this is survivable.
    if not hasattr(os, "fork"):
        pytest.skip("reads in-process without os.fork")
    from savgs_rig.results import recording_reader

    path = tmp_path / "ok.rrd"
    path.write_bytes(good_rrd)
    monkeypatch.setattr(recording_reader, "_load_here", lambda p: os.abort())
    with pytest.raises(RecordingError, match="decoder crashed"):
        inspect_recording(path)


# --------------------------------------------------------------------------- atomic writes

def test_failed_write_leaves_no_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    out = tmp_path / "recording.rrd"
    out.write_bytes(b"previous recording")

    def boom(*args, **kwargs):
        raise RuntimeError("simulated failure while logging the rig")

    monkeypatch.setattr(recording_writer, "_log_rig", boom)  # after the signals were logged
    trace = _trace(n=200)
    with pytest.raises(RuntimeError, match="simulated failure"):
        write_recording(out, trace, scenario_text=SCENARIO, summary=_summary(trace))
    assert out.read_bytes() == b"previous recording"
    assert list(tmp_path.iterdir()) == [out]

    fresh = tmp_path / "fresh.rrd"
    with pytest.raises(RuntimeError):
        write_recording(fresh, trace, scenario_text=SCENARIO, summary=_summary(trace))
    assert not fresh.exists() and list(tmp_path.iterdir()) == [out]


def test_malformed_trace_is_rejected_before_writing(tmp_path):
    trace = _trace(n=100)
    trace.body_acc = trace.body_acc[:-1]
    out = tmp_path / "bad.rrd"
    with pytest.raises(RecordingError, match="body_acc has shape"):
        write_recording(out, trace, scenario_text=SCENARIO, summary={})
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- helper process

def test_recording_writer_helper_process_matches_in_process_write(tmp_path):
    trace = _trace(n=400)
    direct, helped = tmp_path / "direct.rrd", tmp_path / "helped.rrd"
    write_recording(direct, trace, scenario_text=SCENARIO, summary=_summary(trace))
    with recording.RecordingWriter() as writer:
        writer.write_recording(helped, trace, scenario_text=SCENARIO, summary=_summary(trace))
        bad = _trace(n=400)
        bad.tyre_defl = bad.tyre_defl[:10]
        with pytest.raises(RecordingError, match="tyre_defl"):  # raised in the helper
            writer.write_recording(tmp_path / "bad.rrd", bad, scenario_text=SCENARIO,
                                   summary={})
    a, b = inspect_recording(direct), inspect_recording(helped)
    assert a["rms"] == b["rms"] and a["samples"] == b["samples"]
    assert not (tmp_path / "bad.rrd").exists()


def test_recording_writer_writes_into_the_temp_file_it_is_given(tmp_path):
    from savgs_rig.results import outputs

    trace = _trace(n=200)
    victim = tmp_path / "victim"
    victim.write_text("precious")
    with recording.RecordingWriter() as writer:
        fd, tmp = outputs.create_temp(tmp_path, "recording.rrd")
        os.close(fd)
        digest = writer.write_recording(tmp, trace, scenario_text=SCENARIO,
                                        summary=_summary(trace))
        assert writer._proc is not None  # written by the helper, not the fallback
        assert digest == hashlib.sha256(Path(tmp.path).read_bytes()).hexdigest()
        assert inspect_recording(tmp.path)["samples"]["body_acc"] == 200
        # A symlink swapped in at the temporary name: the helper refuses to follow it.
        os.rename(tmp.path, tmp_path / "kept")  # its inode stays in use
        os.symlink(victim, tmp.path)
        with pytest.raises(outputs.OutputError, match="cannot open the temporary file"):
            writer.write_recording(tmp, trace, scenario_text=SCENARIO, summary={})
    assert victim.read_text() == "precious"


def test_recording_writer_falls_back_when_the_helper_is_gone(tmp_path):
    trace = _trace(n=100)
    writer = recording.RecordingWriter()
    writer._proc.kill()
    writer._proc.wait()
    out = tmp_path / "fallback.rrd"
    writer.write_recording(out, trace, scenario_text=SCENARIO, summary=_summary(trace))
    writer.close()
    assert inspect_recording(out)["samples"]["body_acc"] == 100


def test_long_arrays_in_the_summary_are_not_copied(tmp_path):
    trace = _trace(n=300)
    summary = _summary(trace)
    summary["diagnostics"] = {"series": {"loop_residual": np.ones(300)}, "steps": 300}
    out = tmp_path / "r.rrd"
    write_recording(out, trace, scenario_text=SCENARIO, summary=summary)
    logged = inspect_recording(out)["runs"][""]["summary"]
    assert logged["diagnostics"]["steps"] == 300
    assert "not copied" in logged["diagnostics"]["series"]["loop_residual"]
    assert logged["rms"] == summary["rms"]


# --------------------------------------------------------------------------- through the CLI

ROOT = Path(__file__).resolve().parent.parent
BUMP = str(ROOT / "scenarios" / "thesis-bump-c1.yaml")


def _cli_run(tmp_path, *overrides):
    from savgs_rig.cli import main

    out = tmp_path / "run"
    args = ["run", BUMP, "--out", str(out)]
    for o in overrides:
        args += ["--set", o]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text()), out / "recording.rrd"


def _assert_rms_round_trip(summary_rms: dict, recorded_rms: dict):
    checked = 0
    for key, value in summary_rms.items():
        if key in ("body_acc_wk", "dynamic_tyre_load"):
            continue  # measures derived from a signal (tests/test_measures.py), not signals
        if value is None:
            assert key not in recorded_rms
            continue
        assert recorded_rms[key] == pytest.approx(value, rel=REL), key
        checked += 1
    assert checked >= 4  # body_acc, susp_defl, strut_defl, tyre_defl at least


def test_cli_linear_active_run_round_trip(tmp_path, capsys):
    from savgs_rig.cli import main

    summary, rrd = _cli_run(tmp_path, "model=linear", "timestep_s=0.001")
    info = inspect_recording(rrd)
    _assert_rms_round_trip(summary["rms"], info["rms"])
    assert "control_u" in info["rms"] and "link_speed" in info["rms"]
    t_ns, _ = read_signals(rrd)["body_acc"]
    # 1 ms samples: k * 1e6 ns exactly, no float truncation.
    np.testing.assert_array_equal(t_ns, np.arange(len(t_ns), dtype=np.int64) * 1_000_000)
    assert info["time_range"]["end_ns"] == 8_000_000_000

    capsys.readouterr()
    assert main(["inspect", str(rrd), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["rms"]["body_acc"] == info["rms"]["body_acc"]

    bad = tmp_path / "truncated.rrd"
    bad.write_bytes(rrd.read_bytes()[:-100])
    assert main(["inspect", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(bad) in err


def test_cli_multibody_run_round_trip_with_poses(tmp_path):
    from savgs_rig import runner
    from savgs_rig.scenario import load_scenario

    # 0.5 ms, finer than the scenario's 1 ms: this test is about the recording, and the
    # rig's settling check has refused 1 ms while the rig was being tuned.
    overrides = ["model=multibody", "controller.type=passive", "timestep_s=0.0005"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # meshes/ may not be generated yet
        summary, rrd = _cli_run(tmp_path, *overrides)
    info = inspect_recording(rrd)
    _assert_rms_round_trip(summary["rms"], info["rms"])

    # The same scenario again: MuJoCo is deterministic, so its poses are the run's.
    scn, _, _ = load_scenario(BUMP, overrides)
    _, trace, _ = runner.execute(scn)
    poses = read_poses(rrd)
    assert set(poses) == set(trace.bodies)
    for name, (t_ns, pos, quat) in poses.items():
        body = trace.bodies[name]
        t_pose = recording.pose_times(trace, body)
        idx = np.searchsorted(np.round(t_pose * 1e9).astype(np.int64), t_ns)
        np.testing.assert_array_equal(np.round(t_pose[idx] * 1e9).astype(np.int64), t_ns)
        np.testing.assert_allclose(pos, body.pos[idx], rtol=0, atol=1e-8)  # float32 of ~0.1 m
        np.testing.assert_allclose(quat, body.quat[idx], rtol=0, atol=1e-7)


def test_cli_compare_records_both_runs(tmp_path):
    from savgs_rig.cli import main

    out = tmp_path / "cmp"
    code = main(["compare", BUMP, "--out", str(out), "--set", "model=linear"])
    result = json.loads((out / "compare.json").read_text())
    assert code == (0 if result["passed"] else 1)
    assert result["recording"] == "recording.rrd"
    assert result["recording_sha256"] == hashlib.sha256(
        (out / "recording.rrd").read_bytes()).hexdigest()
    info = inspect_recording(out / "recording.rrd")
    assert set(info["runs"]) == {"passive", "active"}
    for name in ("passive", "active"):
        _assert_rms_round_trip(result[name]["rms"], info["runs"][name]["rms"])
