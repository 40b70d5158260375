"""Outputs commit whole or not at all (savgs_rig.results.outputs and the CLI around it).

In-process through ``savgs_rig.cli.main`` where possible; real processes for the
concurrency of two runs into one folder and for a real Ctrl-C.
"""

import hashlib
import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from savgs_rig import runner
from savgs_rig.cli import main
from savgs_rig.results import outputs
from savgs_rig.results.outputs import FolderLock, OutputError, RunOutputs, safe_name

REPO = Path(__file__).resolve().parents[1]
BUMP = str(REPO / "scenarios" / "thesis-bump-c1.yaml")
QUICK = ["--set", "model=linear", "--set", "duration_s=0.5", "--set", "road.start_periods=0"]


def _scenario(tmp_path: Path, name: str = "t", duration: float = 0.3) -> str:
    f = tmp_path / "s.yaml"
    f.write_text(textwrap.dedent(f"""\
        name: {json.dumps(name)}
        configuration: C1
        model: linear
        duration_s: {duration}
        timestep_s: 0.001
        seed: 0
        road: {{type: bump}}
        controller:
          type: lqr
          weights: {{r1: 1.0, r2: 1.0, r3: 1.0}}
          cutoff_hz: 0.7
          link_range_deg: [20, 160]
          actuator: servo_ideal
        """))
    return str(f)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _temps(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".part" in p.name)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())
            if p.name != outputs.LOCK_NAME}


def _one_line_error(capsys, *must_contain: str) -> str:
    err = capsys.readouterr().err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for s in must_contain:
        assert s in err, (s, err)
    return err


@pytest.fixture
def no_run(monkeypatch):
    """Fail the test if a simulation starts (errors must come before anything runs)."""
    def boom(*a, **k):
        raise AssertionError("the run started")

    monkeypatch.setattr(runner, "execute", boom)
    from savgs_rig.studies import compare
    monkeypatch.setattr(compare, "run_comparison", boom)


@pytest.fixture
def old_pair(tmp_path):
    """A folder holding a committed run pair (summary + recording)."""
    out = tmp_path / "out"
    assert main(["run", BUMP, "--out", str(out), *QUICK]) == 0
    return out, _snapshot(out)


# --------------------------------------------------------------------------- 1. temporary files

def test_temporary_names_are_unique_and_exclusive(tmp_path, monkeypatch):
    fd1, t1 = outputs.create_temp(tmp_path, "summary.json")
    fd2, t2 = outputs.create_temp(tmp_path, "summary.json")
    os.close(fd1)
    os.close(fd2)
    assert t1.path != t2.path
    assert Path(t1.path).name.startswith("summary.json.") and t1.path.endswith(".part")

    # A symlink planted at the next name is skipped, never followed.
    victim = tmp_path / "victim"
    victim.write_text("precious")
    names = iter(["planted.part", "fresh.part"])
    (tmp_path / "planted.part").symlink_to(victim)
    monkeypatch.setattr(outputs, "_temp_name", lambda name: next(names))
    fd, t = outputs.create_temp(tmp_path, "x")
    os.write(fd, b"new")
    os.close(fd)
    assert Path(t.path).name == "fresh.part"
    assert victim.read_text() == "precious"


def test_writer_refuses_a_symlink_or_another_file_at_the_temp_name(tmp_path):
    victim = tmp_path / "victim"
    victim.write_text("precious")
    fd, t = outputs.create_temp(tmp_path, "recording.rrd")
    os.close(fd)
    os.rename(t.path, tmp_path / "moved")  # kept, so its inode is not reused
    os.symlink(victim, t.path)
    with pytest.raises(OutputError, match="cannot open"):
        outputs.open_temp(t)
    os.unlink(t.path)
    Path(t.path).write_text("someone else's file")  # a regular file, another inode
    with pytest.raises(OutputError, match="not the temporary file"):
        outputs.open_temp(t)
    assert victim.read_text() == "precious"


def test_symlink_at_the_old_fixed_part_name_is_not_followed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim"
    victim.write_text("precious")
    (out / "recording.rrd.part").symlink_to(victim)
    (out / "summary.json.part").symlink_to(victim)
    assert main(["run", BUMP, "--out", str(out), *QUICK]) == 0
    assert victim.read_text() == "precious"
    s = json.loads((out / "summary.json").read_text())
    assert s["recording_sha256"] == _sha(out / "recording.rrd")


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_outputs_get_0666_less_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        out = tmp_path / "out"
        assert main(["run", BUMP, "--out", str(out), *QUICK]) == 0
        cmp_out = tmp_path / "cmp"
        main(["compare", BUMP, "--out", str(cmp_out), "--no-record", *QUICK])
    finally:
        os.umask(old)
    for p in (out / "summary.json", out / "recording.rrd", cmp_out / "compare.json"):
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask, p


# --------------------------------------------------------------------------- 2. the pair

def test_summary_names_the_recording_and_its_digest(old_pair):
    out, _ = old_pair
    s = json.loads((out / "summary.json").read_text())
    assert s["recording"] == "recording.rrd"
    assert s["recording_sha256"] == _sha(out / "recording.rrd")
    assert _temps(out) == []


def test_no_record_removes_the_old_recording(old_pair):
    out, _ = old_pair
    assert main(["run", BUMP, "--out", str(out), "--no-record", *QUICK]) == 0
    assert not (out / "recording.rrd").exists()
    s = json.loads((out / "summary.json").read_text())
    assert s["recording"] is None and s["recording_sha256"] is None


def test_compare_json_names_its_recording(tmp_path):
    out = tmp_path / "cmp"
    code = main(["compare", BUMP, "--out", str(out), *QUICK])
    r = json.loads((out / "compare.json").read_text())
    assert code == (0 if r["passed"] else 1)
    assert r["recording"] == "recording.rrd"
    assert r["recording_sha256"] == _sha(out / "recording.rrd")


def test_compare_without_recording_leaves_a_run_pair_alone(old_pair):
    out, before = old_pair
    main(["compare", BUMP, "--out", str(out), "--no-record", *QUICK])
    after = _snapshot(out)
    assert after["summary.json"] == before["summary.json"]
    assert after["recording.rrd"] == before["recording.rrd"]
    assert json.loads(after["compare.json"])["recording"] is None


def test_compare_overwriting_the_recording_removes_the_run_summary(old_pair):
    out, before = old_pair
    main(["compare", BUMP, "--out", str(out), *QUICK])
    assert not (out / "summary.json").exists()  # its recording was overwritten
    r = json.loads((out / "compare.json").read_text())
    assert r["recording_sha256"] == _sha(out / "recording.rrd")
    assert (out / "recording.rrd").read_bytes() != before["recording.rrd"]
    # ...and a run --no-record then keeps the comparison's recording.
    assert main(["run", BUMP, "--out", str(out), "--no-record", *QUICK]) == 0
    assert _sha(out / "recording.rrd") == r["recording_sha256"]
    assert (out / "compare.json").exists()


def test_failed_write_commits_nothing(old_pair, monkeypatch, capsys):
    out, before = old_pair
    from savgs_rig.results import recording

    def boom(self, path, trace, **kw):
        raise OutputError(f"{path}: write failed: No space left on device")

    monkeypatch.setattr(recording.RecordingWriter, "write_recording", boom)
    capsys.readouterr()
    assert main(["run", BUMP, "--out", str(out), *QUICK]) == 2
    _one_line_error(capsys, "No space left")
    assert _snapshot(out) == before and _temps(out) == []


# --------------------------------------------------------------------------- 3. one run per folder

def test_a_held_lock_refuses_a_second_run(old_pair, capsys, no_run):
    out, before = old_pair
    capsys.readouterr()
    with FolderLock(out):
        assert main(["run", BUMP, "--out", str(out), *QUICK]) == 2
    _one_line_error(capsys, str(out), "in use by another savgs-rig run")
    assert _snapshot(out) == before and _temps(out) == []


def test_lock_is_released_after_a_run(old_pair):
    out, _ = old_pair
    with FolderLock(out):  # would raise OutputError if the run had kept it
        pass


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + ([env["PYTHONPATH"]]
                                                       if env.get("PYTHONPATH") else []))
    return env


def test_two_real_runs_into_one_folder_leave_a_matching_pair(tmp_path):
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "savgs_rig.cli", "run", BUMP, "--out", str(out), *QUICK]
    for _ in range(2):
        procs = [subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True) for _ in range(2)]
        results = [(p.wait(timeout=120), p.stdout.read(), p.stderr.read()) for p in procs]
        for p in procs:
            p.stdout.close()
            p.stderr.close()
        codes = sorted(code for code, _, _ in results)
        assert codes in ([0, 0], [0, 2]), results
        for code, _, err in results:
            if code == 2:
                assert err.count("\n") == 1 and "in use by another savgs-rig run" in err
        s = json.loads((out / "summary.json").read_text())
        assert s["recording_sha256"] == _sha(out / "recording.rrd")
        ins = subprocess.run([sys.executable, "-m", "savgs_rig.cli", "inspect",
                              str(out / "recording.rrd"), "--json"], cwd=tmp_path, env=_env(),
                             capture_output=True, text=True, timeout=120)
        assert ins.returncode == 0, ins.stderr
        assert json.loads(ins.stdout)["runs"][""]["verified"] is True
        assert _temps(out) == []


# --------------------------------------------------------------------------- 4. Ctrl-C

@pytest.fixture
def terminal_sigint():
    """SIGINT handled as in a terminal (KeyboardInterrupt) for the test's duration. A
    shell starts a background job with SIGINT ignored (``pytest ... &`` in a script),
    and these tests send real signals: without this they measured the job's disposition
    (the signal ignored, the run finishing with 0), not the program."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_ctrl_c_during_the_run_commits_nothing(old_pair, monkeypatch, capsys,
                                               terminal_sigint):
    out, before = old_pair

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "execute", interrupted)
    capsys.readouterr()
    assert main(["run", BUMP, "--out", str(out), *QUICK]) == 130
    assert capsys.readouterr().err == "savgs-rig: interrupted\n"
    assert _snapshot(out) == before and _temps(out) == []


def test_ctrl_c_while_the_recording_is_written_kills_the_helper(old_pair, monkeypatch, capsys,
                                                                terminal_sigint):
    out, before = old_pair
    from savgs_rig.results import recording

    seen = {}

    def half_written(self, path, trace, **kw):
        seen["proc"] = self._proc
        seen["tmp"] = path.path
        with open(outputs.open_temp(path), "wb") as f:
            f.write(b"RRF2 half a recording")
        raise KeyboardInterrupt

    monkeypatch.setattr(recording.RecordingWriter, "write_recording", half_written)
    capsys.readouterr()
    assert main(["run", BUMP, "--out", str(out), *QUICK]) == 130
    assert capsys.readouterr().err == "savgs-rig: interrupted\n"
    assert seen["proc"] is not None and seen["proc"].poll() is not None  # killed and joined
    assert not os.path.exists(seen["tmp"])
    assert _snapshot(out) == before and _temps(out) == []


def test_ctrl_c_during_the_commit_lands_the_whole_pair(old_pair, monkeypatch, capsys,
                                                       terminal_sigint):
    out, before = old_pair
    real = outputs._replace
    calls = []

    def replace_then_ctrl_c(src, dst, **kw):
        calls.append(dst)
        if len(calls) == 1:  # the recording's rename: the first of the commit
            os.kill(os.getpid(), signal.SIGINT)
        real(src, dst, **kw)

    monkeypatch.setattr(outputs, "_replace", replace_then_ctrl_c)
    capsys.readouterr()
    assert main(["run", BUMP, "--out", str(out), *QUICK]) == 130
    assert calls == ["recording.rrd", "summary.json"]  # the signal waited for both
    s = json.loads((out / "summary.json").read_text())
    assert s["recording_sha256"] == _sha(out / "recording.rrd")
    assert _snapshot(out)["summary.json"] != before["summary.json"]
    assert _temps(out) == []


def test_a_real_ctrl_c_exits_130_in_one_line(tmp_path):
    """SIGINT to the process group, as a terminal sends it, while the run simulates."""
    out = tmp_path / "out"
    # the child handles SIGINT as a terminal's program does, whatever this job's
    # disposition (a background job's children inherit SIGINT ignored)
    code = textwrap.dedent(f"""\
        import signal, sys, time
        signal.signal(signal.SIGINT, signal.default_int_handler)
        from savgs_rig import runner
        from savgs_rig.cli import main
        def slow(*a, **k):
            open({str(tmp_path / 'started')!r}, 'w').close()
            time.sleep(60)
        runner.execute = slow
        sys.exit(main(["run", {BUMP!r}, "--out", {str(out)!r}]))
        """)
    p = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, env=_env(),
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    deadline = time.monotonic() + 60
    while not (tmp_path / "started").exists():
        assert p.poll() is None and time.monotonic() < deadline, p.stderr.read()
        time.sleep(0.05)
    time.sleep(0.5)  # the recording helper is importing the SDK by now
    os.killpg(p.pid, signal.SIGINT)
    rc = p.wait(timeout=60)
    err = p.stderr.read()
    p.stdout.close()
    p.stderr.close()
    assert rc == 130
    assert err == "savgs-rig: interrupted\n"  # the helper got no SIGINT and printed nothing
    assert not out.exists()  # created for this run, removed again: nothing committed


# --------------------------------------------------------------------------- 5. folders

@pytest.mark.parametrize("name, expected", [
    ("bump-c1", "bump-c1"), ("../../x", "x"), ("/etc/passwd", "etc_passwd"),
    ("a b//c", "a_b_c"), (".", "run"), ("..", "run"), ("", "run"), ("...", "run"),
    ("ünïcødé name", "n_c_d_name"), (".hidden", "hidden"),
])
def test_safe_name(name, expected):
    assert safe_name(name) == expected


def test_safe_name_is_short():
    assert safe_name("x" * 300) == "x" * outputs.NAME_MAX


# 120 characters: the longest name the scenario boundary accepts (longer: exit 2).
@pytest.mark.parametrize("name", ["../../x", "/tmp/abs", "x" * 120, "..", "a/../../b"])
def test_default_folder_stays_inside_runs(tmp_path, monkeypatch, name):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    scn = _scenario(tmp_path, name)
    assert main(["run", scn, "--no-record"]) == 0
    (folder,) = (work / "runs").iterdir()
    assert len(folder.name) <= outputs.NAME_MAX
    assert (folder / "summary.json").is_file()
    assert sorted(p.name for p in work.iterdir()) == ["runs"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml", "work"]


def test_default_folder_symlinked_outside_runs_is_refused(tmp_path, monkeypatch, capsys,
                                                          no_run):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "runs" / "t").symlink_to(tmp_path / "elsewhere")
    assert main(["run", _scenario(tmp_path), "--no-record"]) == 2
    _one_line_error(capsys, "outside the output root")
    assert list((tmp_path / "elsewhere").iterdir()) == []


def test_default_folder_rejects_escapes():
    with pytest.raises(OutputError, match="outside"):
        outputs.inside("runs/../x", "runs")
    assert outputs.default_folder("../../x") == Path("runs") / "x"


def _bad_out(tmp_path, kind):
    out = tmp_path / "out"
    if kind == "dangling symlink":
        out.symlink_to(tmp_path / "missing")
    elif kind == "file":
        out.write_text("a file")
    else:  # "<name> is a directory"
        (out / kind.split()[0]).mkdir(parents=True)
    return out


@pytest.mark.parametrize("command", ["run", "compare"])
@pytest.mark.parametrize("kind", ["dangling symlink", "file", "summary.json is a directory",
                                  "recording.rrd is a directory",
                                  "compare.json is a directory"])
def test_bad_out_is_exit_2_before_anything_runs(tmp_path, capsys, no_run, command, kind):
    out = _bad_out(tmp_path, kind)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main([command, BUMP, "--out", str(out), *QUICK]) == 2
    _one_line_error(capsys, str(out))
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
    assert not (tmp_path / "missing").exists()


def test_out_below_a_dangling_symlink_is_exit_2(tmp_path, capsys, no_run):
    (tmp_path / "link").symlink_to(tmp_path / "missing")
    assert main(["run", BUMP, "--out", str(tmp_path / "link" / "sub"), *QUICK]) == 2
    _one_line_error(capsys, "dangling symlink")


def test_kinematics_plot_into_a_file_is_exit_2(tmp_path, capsys):
    f = tmp_path / "maps"
    f.write_text("a file")
    assert main(["kinematics", "--plot", str(f)]) == 2
    _one_line_error(capsys, str(f), "not a directory")
    assert f.read_text() == "a file"


def test_sweep_out_a_file_is_exit_2(tmp_path, capsys):
    f = tmp_path / "sw"
    f.write_text("a file")
    assert main(["sweep", "scenarios/highway-c1.yaml", "bandwidth", "--out", str(f),
                 "--cutoffs", "0.5,1", "--no-plots"]) == 2
    _one_line_error(capsys, str(f), "not a directory")
    assert f.read_text() == "a file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sw"]


# --------------------------------------------------------------------------- 6. inspect --json

def test_inspect_json_is_strict_json_with_null_for_nan(tmp_path, capsys):
    import numpy as np

    from savgs_rig.results.recording import write_recording
    from savgs_rig.sim.trace import Trace

    n = 50
    t = np.arange(n) * 1e-3
    trace = Trace(t=t, z_s=np.zeros(n), z_u=np.zeros(n), z_r=np.zeros(n),
                  dz_s=np.zeros(n), dz_u=np.zeros(n), dz_r=np.zeros(n),
                  body_acc=np.ones(n), susp_defl=np.zeros(n), strut_defl=np.zeros(n),
                  tyre_defl=np.zeros(n), tyre_force=np.zeros(n))
    rrd = tmp_path / "r.rrd"
    summary = {"rms": {"body_acc": float("nan")}, "peak": float("inf")}
    digest = write_recording(rrd, trace, scenario_text="name: t\n", summary=summary)
    assert digest == _sha(rrd)
    assert main(["inspect", str(rrd), "--json"]) == 0
    text = capsys.readouterr().out

    def no_constants(c):
        raise AssertionError(f"{c} is not JSON")

    info = json.loads(text, parse_constant=no_constants)
    logged = info["runs"][""]["summary"]
    assert logged["rms"]["body_acc"] is None and logged["peak"] is None
    assert info["rms"]["body_acc"] == pytest.approx(1.0)


def test_json_text_never_writes_nan():
    assert json.loads(outputs.json_text({"a": float("nan"), "b": [float("-inf"), 1.5]})) == {
        "a": None, "b": [None, 1.5]}


# --------------------------------------------------------------------------- RunOutputs itself

def test_a_failed_run_into_a_new_folder_leaves_nothing(tmp_path, monkeypatch, capsys):
    from savgs_rig.runner import RunError

    def diverged(*a, **k):
        raise RunError("signal body_acc became non-finite at t = 0.1 s")

    monkeypatch.setattr(runner, "execute", diverged)
    out = tmp_path / "new"
    assert main(["run", BUMP, "--out", str(out), *QUICK]) == 1
    _one_line_error(capsys, "non-finite")
    assert not out.exists()


def test_run_outputs_without_commit_leaves_the_folder_untouched(tmp_path):
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(RuntimeError):
        with RunOutputs(tmp_path) as outs:
            t = outs.temp("recording.rrd")
            Path(t.path).write_bytes(b"partial")
            raise RuntimeError("failed")
    assert sorted(p.name for p in tmp_path.iterdir()) == [outputs.LOCK_NAME, "summary.json"]


def test_run_outputs_checks_the_writers_digest(tmp_path):
    with RunOutputs(tmp_path) as outs:
        t = outs.temp("recording.rrd")
        Path(t.path).write_bytes(b"what is on disk")
        with pytest.raises(OutputError, match="changed after it was written"):
            outs.commit({"recording.rrd": (t, hashlib.sha256(b"other").hexdigest()),
                         "summary.json": {}})
    assert sorted(p.name for p in tmp_path.iterdir()) == [outputs.LOCK_NAME]


def test_sigint_is_held_when_another_thread_could_take_it(terminal_sigint):
    # A SIGINT sent to the process goes to any thread that does not block it, and
    # CPython then runs the handler in the main thread at once, whatever the main
    # thread's mask. With a thread started before the hold (as numpy's, MuJoCo's or an
    # SDK's are), the mask alone let the interrupt land inside the held section (this
    # test fails so without the handler swap). Held, it arrives once, after it.
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    seen = []
    try:
        with pytest.raises(KeyboardInterrupt):
            with outputs.sigint_blocked():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.1)       # the other thread has taken the signal by now
                seen.append("section done")
            seen.append("after the section")
    finally:
        stop.set()
        other.join()
    assert seen == ["section done"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_sigint_hold_restores_the_handler_and_the_mask_when_the_section_raises(
        terminal_sigint):
    before = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    with pytest.raises(RuntimeError):
        with outputs.sigint_blocked():
            assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler
            raise RuntimeError("in the section")
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == before
