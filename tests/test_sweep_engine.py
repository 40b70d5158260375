"""The sweep engine (savgs_rig.studies.sweep.engine): sweep files, points, executors, cache.

Rows are compared between executors byte for byte (each with its own empty cache);
the cache is judged by how many points were computed (the manifest's ``computed``
and a counter on the point function), never by seconds.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from savgs_rig.cli import main
from savgs_rig.errors import SweepError
from savgs_rig.studies.sweep import executors, point_run
from savgs_rig.studies.sweep.cache import code_hash
from savgs_rig.studies.sweep.engine import run_sweep_file
from savgs_rig.studies.sweep.points import expand, resolve
from savgs_rig.studies.sweep.sweep_file import read_sweep_file

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "scenarios" / "sweeps" / "smoke.yaml"
BUMP = REPO / "scenarios" / "thesis-bump-c1.yaml"


def sweep_file(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    p = tmp_path / name
    p.write_text(f"base: {BUMP}\n" + text)
    return p


LINEAR_SET = "set: {model: linear, duration_s: 1.0}\n"


def rows(folder: Path) -> list[dict]:
    with open(folder / "results.csv") as f:
        return list(csv.DictReader(f))


# --- the sweep file and its points -------------------------------------------------

@pytest.mark.parametrize("body, where", [
    ("axes: {model: [linear]}\nextra: 1\n", "extra: unknown field"),
    ("axes: {controller.cutoff_hz: {lin: [1, 2]}}\n", "axes.controller.cutoff_hz"),
    ("axes: {controller.cutoff_hz: {log: [0, 2, 3]}}\n", "lo, hi > 0"),
    ("axes: {controller.cutoff_hz: {lin: [1, 2, 3], log: [1, 2, 3]}}\n",
     "axes.controller.cutoff_hz"),
    ("axes: {controller.cutoff_hz: [0.7, -1.0]}\n",
     "axes.controller.cutoff_hz = -1.0 (point 1)"),
    ("axes: {controller.cutof_hz: [0.7]}\n", "axes.controller.cutof_hz = 0.7 (point 0)"),
    ("axes: {controller.cutoff_hz: ['0.7']}\n", "axes.controller.cutoff_hz = '0.7'"),
    ("set: {duration_s: -1}\naxes: {model: [linear]}\n", "set.duration_s"),
    ("mode: zip\naxes: {model: [linear, multibody], seed: [1, 2, 3]}\n",
     "mode zip needs axes of equal length"),
    ("mode: stack\naxes: {model: [linear]}\n", "mode"),
    ("axes: {}\n", "axes"),
    ("axes: {model: [linear]}\naxes: {model: [linear]}\n", "duplicate key"),
    # band: axes drawn as a spread (the strut's measured k, c): named axes, grid only
    ("band: [seed]\naxes: {model: [linear], controller.cutoff_hz: [0.7]}\n",
     "band: 'seed' is not one of the axes"),
    ("mode: zip\nband: [seed]\naxes: {model: [linear], seed: [1]}\n", "band: needs mode grid"),
    ("band: [seed, seed]\naxes: {model: [linear], seed: [1]}\n", "named twice"),
    ("band: [seed]\naxes: {seed: [1, 2]}\n", "every axis is a band axis"),
    ("band: seed\naxes: {model: [linear], seed: [1]}\n", "band"),
    # a band axis without null has no nominal row: no nominal curve, no passive level
    ("band: [vehicle.k_sus_N_per_m]\naxes: {controller.cutoff_hz: [0.7], "
     "vehicle.k_sus_N_per_m: [760.0, 823.0]}\n", "band: axis 'vehicle.k_sus_N_per_m' has no null"),
    ("band: [vehicle.k_sus_N_per_m]\naxes: {controller.cutoff_hz: [0.7], "
     "vehicle.k_sus_N_per_m: {lin: [760, 823, 3]}}\n", "has no null"),
])
def test_bad_sweep_file_is_exit_2_one_line_nothing_written(tmp_path, capsys, body, where):
    p = sweep_file(tmp_path, body)
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(p) in err and where in err, err
    assert not out.exists()


def test_missing_base_is_named(tmp_path, capsys):
    p = tmp_path / "s.yaml"
    p.write_text("base: nowhere.yaml\naxes: {model: [linear]}\n")
    assert main(["sweep", str(p), "--out", str(tmp_path / "o")]) == 2
    assert "base: scenario file 'nowhere.yaml' not found" in capsys.readouterr().err


def test_scenario_without_kind_and_options_of_the_other_form_are_refused(tmp_path, capsys):
    assert main(["sweep", str(BUMP), "--out", str(tmp_path / "o")]) == 2
    assert "not a sweep file" in capsys.readouterr().err
    assert main(["sweep", str(SMOKE), "--set", "seed=1", "--out", str(tmp_path / "o")]) == 2
    assert "--set: not an option of a sweep file's run" in capsys.readouterr().err
    assert main(["sweep", "scenarios/highway-c1.yaml", "bandwidth", "--workers", "2",
                 "--out", str(tmp_path / "o")]) == 2
    assert "--workers: belongs to a sweep file's run" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_grid_and_zip_point_counts(tmp_path):
    grid = sweep_file(tmp_path, "axes: {seed: [1, 2, 3], controller.cutoff_hz: "
                                "{lin: [0.5, 1.0, 4]}, model: [linear, multibody]}\n", "g.yaml")
    sf, _ = read_sweep_file(grid)
    pts = expand(sf, grid)
    assert len(pts) == 3 * 4 * 2
    assert pts[0] == {"seed": 1, "controller.cutoff_hz": 0.5, "model": "linear"}
    assert pts[1]["model"] == "multibody"  # the last axis fastest
    zipped = sweep_file(tmp_path, "mode: zip\naxes: {seed: [1, 2, 3], controller.cutoff_hz: "
                                  "{log: [0.5, 2.0, 3]}}\n", "z.yaml")
    sf, _ = read_sweep_file(zipped)
    pts = expand(sf, zipped)
    assert [p["seed"] for p in pts] == [1, 2, 3]
    assert [p["controller.cutoff_hz"] for p in pts] == pytest.approx([0.5, 1.0, 2.0],
                                                                     rel=1e-15)


def test_lin_and_log_ranges_equal_numpy_with_exact_ends(tmp_path):
    # Against numpy's linspace/logspace (independent implementation), 1e-14 relative;
    # the ends exactly as written.
    p = sweep_file(tmp_path, "axes: {controller.weights.r2: {log: [1.0e-2, 1.0e12, 29]}, "
                             "controller.cutoff_hz: {lin: [0.1, 5, 50]}}\n")
    sf, _ = read_sweep_file(p)
    ax = sf.axis_values()
    r2, fc = ax["controller.weights.r2"], ax["controller.cutoff_hz"]
    np.testing.assert_allclose(r2, np.logspace(-2, 12, 29), rtol=1e-14)
    np.testing.assert_allclose(fc, np.linspace(0.1, 5, 50), rtol=1e-14)
    assert (r2[0], r2[-1], fc[0], fc[-1]) == (1e-2, 1e12, 0.1, 5.0)


def test_points_are_validated_scenarios_with_the_values_applied(tmp_path):
    # The base's filter-aware settings are refused with lqr (the boundary's rule: they
    # would be recorded, not applied), naming the point; null unsets them.
    body = "axes: {configuration: [C1, C2], controller.type: [passive, lqr]}\n"
    p = sweep_file(tmp_path, LINEAR_SET + body)
    sf, base = read_sweep_file(p)
    with pytest.raises(SweepError, match=r"controller.type = 'lqr'; point 1\): "
                                         r"controller.link_stroke_weight: not used"):
        resolve(sf, base, p)
    p = sweep_file(tmp_path, "set: {model: linear, duration_s: 1.0, "
                             "controller.link_stroke_weight: null, "
                             "controller.command_weight: null}\n" + body)
    sf, base = read_sweep_file(p)
    pts = resolve(sf, base, p)
    assert [(q.scenario.configuration, q.scenario.controller.type) for q in pts] == [
        ("C1", "passive"), ("C1", "lqr"), ("C2", "passive"), ("C2", "lqr")]
    assert all(q.scenario.model == "linear" and q.scenario.duration_s == 1.0 for q in pts)


# --- executors, cache, failures, resume ---------------------------------------------

def test_smoke_rows_identical_serial_pool_and_dask(tmp_path):
    pytest.importorskip("dask.distributed")
    outs = {}
    for name, kw in {"serial": {"workers": 1}, "pool": {"workers": 2},
                     "dask": {"workers": 2, "scheduler": "local"}}.items():
        m = run_sweep_file(SMOKE, out=tmp_path / name, progress=False, **kw)
        assert (m["computed"], m["cached"], m["failed"]) == (4, 0, 0), name
        outs[name] = (tmp_path / name / "results.csv").read_bytes()
    assert outs["serial"] == outs["pool"] == outs["dask"]
    r = rows(tmp_path / "serial")
    assert {(x["param.model"], x["param.controller.type"]) for x in r} == {
        (m, c) for m in ("linear", "multibody") for c in ("passive", "lqr_filter_aware")}
    # Both models' passive bump agree as notes/validation-multibody.md says (within 1 %),
    # and active is better than passive on both: the rows are real runs.
    acc = {(x["param.model"], x["param.controller.type"]): float(x["rms.body_acc"]) for x in r}
    assert acc["multibody", "passive"] == pytest.approx(acc["linear", "passive"], rel=0.01)
    for model in ("linear", "multibody"):
        assert acc[model, "lqr_filter_aware"] < 0.9 * acc[model, "passive"]


def test_passive_rig_rows_identical_in_lockstep_and_one_at_a_time(tmp_path):
    # The local executors step passive rig points of one rig together
    # (sim.rig.lockstep; the pool of 2 as a group of 2 and a point alone);
    # lockstep=False runs each alone: the same bytes.
    p = sweep_file(tmp_path, "set: {duration_s: 2.0, controller.type: passive, "
                             "road.start_periods: 1.0}\n"
                             "axes: {road.f_r_hz: [1.6, 1.984, 2.3]}\n")
    outs = {}
    for name, workers, lockstep in (("serial", 1, True), ("pool", 2, True),
                                    ("alone", 1, False)):
        m = run_sweep_file(p, out=tmp_path / name, workers=workers, progress=False,
                           plots=False, lockstep=lockstep)
        assert (m["computed"], m["failed"]) == (3, 0), name
        outs[name] = (tmp_path / name / "results.csv").read_bytes()
    assert "lockstep" in json.loads((tmp_path / "serial" / "sweep.json").read_text())[
        "executor"]
    assert "lockstep" not in json.loads((tmp_path / "alone" / "sweep.json").read_text())[
        "executor"]
    assert outs["serial"] == outs["pool"] == outs["alone"]
    acc = [float(x["rms.body_acc"]) for x in rows(tmp_path / "serial")]
    assert len(set(acc)) == 3          # three different roads, three different runs


class Counter:
    """Wraps run_point in the serial executor and counts the calls."""

    def __init__(self, monkeypatch, fail_after: int | None = None):
        self.calls = 0
        self.fail_after = fail_after
        real = point_run.run_point

        def counted(*a):
            if self.fail_after is not None and self.calls == self.fail_after:
                raise KeyboardInterrupt
            self.calls += 1
            return real(*a)
        monkeypatch.setattr(executors, "run_point", counted)


CUTOFFS = LINEAR_SET + "axes: {controller.cutoff_hz: [0.5, 0.7, 1.0, 2.0]}\n"


def test_cache_makes_a_rerun_compute_nothing(tmp_path, monkeypatch):
    p = sweep_file(tmp_path, CUTOFFS)
    count = Counter(monkeypatch)
    m1 = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    first = (tmp_path / "o" / "results.csv").read_bytes()
    m2 = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    assert (m1["computed"], m2["computed"], m2["cached"], count.calls) == (4, 0, 4, 4)
    assert (tmp_path / "o" / "results.csv").read_bytes() == first


def test_code_hash_change_recomputes(tmp_path, monkeypatch):
    p = sweep_file(tmp_path, CUTOFFS)
    count = Counter(monkeypatch)
    run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False, code="a" * 64)
    m = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False, code="b" * 64)
    assert (m["computed"], m["cached"], count.calls) == (4, 0, 8)


def test_code_hash_follows_the_package_files(tmp_path):
    import savgs_rig

    pkg = tmp_path / "savgs_rig"
    shutil.copytree(Path(savgs_rig.__file__).parent, pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))
    h0 = code_hash(str(pkg))
    assert h0 == code_hash.__wrapped__(str(Path(savgs_rig.__file__).parent))
    f = pkg / "runner.py"
    f.write_text(f.read_text() + "\n# changed\n")
    assert code_hash.__wrapped__(str(pkg)) != h0
    f2 = pkg / "vehicle" / "data" / "c1.yaml"
    h1 = code_hash.__wrapped__(str(pkg))
    f2.write_text(f2.read_text() + "\n# changed\n")
    assert code_hash.__wrapped__(str(pkg)) != h1


def test_failing_point_is_recorded_and_the_rest_complete(tmp_path):
    # Point 0 has every weight zero: the design refuses it (SynthesisError, a failed
    # run, exit 1 for `savgs-rig run`); the others run.
    p = sweep_file(tmp_path, "set: {model: linear, duration_s: 1.0, controller.weights.r2: 0, "
                             "controller.weights.r3: 0}\n"
                             "axes: {controller.weights.r1: [0, 1.0e-6, 1.0e-5]}\n")
    m = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    assert (m["points"], m["failed"]) == (3, 1)
    r = rows(tmp_path / "o")
    assert r[0]["status"] == "failed" and r[0]["error"].startswith("SynthesisError: weights "
                                                                   "are all zero")
    assert r[0]["rms.body_acc"] == ""
    assert [x["status"] for x in r[1:]] == ["ok", "ok"]
    assert all(math.isfinite(float(x["rms.body_acc"])) for x in r[1:])
    # The failure is deterministic: cached, not rerun.
    m2 = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    assert (m2["computed"], m2["failed"]) == (0, 1)


def test_interrupted_sweep_resumes_without_recomputing(tmp_path, monkeypatch):
    p = sweep_file(tmp_path, CUTOFFS)
    count = Counter(monkeypatch, fail_after=2)  # Ctrl-C while the third point runs
    with pytest.raises(KeyboardInterrupt):
        run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    assert not (tmp_path / "o" / "results.csv").exists()  # no half table
    assert not (tmp_path / "o" / "sweep.json").exists()
    assert len(list((tmp_path / "o" / "cache").rglob("*.json"))) == 2
    count.fail_after = None
    m = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    assert (m["computed"], m["cached"], count.calls) == (2, 2, 4)
    fresh = run_sweep_file(p, out=tmp_path / "fresh", workers=1, progress=False)
    assert fresh["computed"] == 4
    assert (tmp_path / "o" / "results.csv").read_bytes() == \
        (tmp_path / "fresh" / "results.csv").read_bytes()


def test_cache_shared_between_sweeps_resumes_a_larger_one(tmp_path, monkeypatch):
    small = sweep_file(tmp_path, LINEAR_SET + "axes: {controller.cutoff_hz: [0.5, 0.7]}\n",
                       "small.yaml")
    big = sweep_file(tmp_path, CUTOFFS, "big.yaml")
    cache = tmp_path / "cache"
    run_sweep_file(small, out=tmp_path / "a", workers=1, cache=cache, progress=False)
    m = run_sweep_file(big, out=tmp_path / "b", workers=1, cache=cache, progress=False)
    assert (m["computed"], m["cached"]) == (2, 2)


def test_table_has_every_summary_metric_and_parquet_matches(tmp_path):
    pa = pytest.importorskip("pyarrow.parquet")
    p = sweep_file(tmp_path, CUTOFFS)
    m = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    r = rows(tmp_path / "o")
    for col in ("rms.body_acc", "peak.tyre_defl", "constraints.rattle_space_ok",
                "link.speed_peak_rad_per_s", "param.controller.cutoff_hz"):
        assert col in r[0]
    assert not any("wall" in c for c in r[0])  # measured times are not results
    assert [float(x["param.controller.cutoff_hz"]) for x in r] == [0.5, 0.7, 1.0, 2.0]
    t = pa.read_table(tmp_path / "o" / "results.parquet").to_pylist()
    assert [x["rms.body_acc"] for x in t] == [float(x["rms.body_acc"]) for x in r]
    doc = json.loads((tmp_path / "o" / "sweep.json").read_text())
    assert doc["columns"] == list(r[0]) and doc["parquet"] == "written"
    assert m["points"] == doc["points"] == 4


def test_sweep_file_via_cli(tmp_path, capsys):
    p = sweep_file(tmp_path, CUTOFFS)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert "4 points (grid), 4 computed on serial" in out
    assert len(rows(tmp_path / "o")) == 4


def test_bad_workers_and_scheduler_are_exit_2(tmp_path, capsys):
    for extra in (["--workers", "0"], ["--scheduler", "http://x"]):
        assert main(["sweep", str(SMOKE), "--out", str(tmp_path / "o"), *extra]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_unreadable_cache_entry_is_recomputed(tmp_path):
    p = sweep_file(tmp_path, LINEAR_SET + "axes: {controller.cutoff_hz: [0.5]}\n")
    run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    (entry,) = (tmp_path / "o" / "cache").rglob("*.json")
    entry.write_text("{not json")
    m = run_sweep_file(p, out=tmp_path / "o", workers=1, progress=False)
    assert m["computed"] == 1


def test_sweep_error_is_an_input_error():
    assert issubclass(SweepError, ValueError)


def test_multibody_points_reuse_the_compiled_rig_with_the_same_numbers(tmp_path):
    # A worker builds the rig once per configuration and exciter: the second run of
    # C1 is a cache hit (no build), and its row equals a run on a freshly built rig,
    # after a C2 run in between.
    from savgs_rig.scenario import load_scenario
    from savgs_rig.sim.rig.loop import rig_at_equilibrium

    def scn(*ov):
        return load_scenario(BUMP, ["duration_s=4.0", *ov])[0]

    rig_at_equilibrium.cache_clear()
    fresh = point_run.run_point(0, scn(), "x")
    assert rig_at_equilibrium.cache_info().misses == 1
    point_run.run_point(1, scn("configuration=C2", "controller.type=passive"), "x")
    again = point_run.run_point(0, scn(), "x")
    info = rig_at_equilibrium.cache_info()
    assert (info.misses, info.hits) == (2, 1)
    assert again["status"] == fresh["status"] == "ok"
    assert again["metrics"] == fresh["metrics"]


@pytest.mark.parametrize("path", sorted((REPO / "scenarios" / "sweeps").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_shipped_sweep_files_resolve(path):
    sf, base = read_sweep_file(path)
    pts = resolve(sf, base, path)
    n = 1
    for v in sf.axis_values().values():
        n *= len(v)
    assert len(pts) == n and n > 0
    # Each file's header says what it gives, with numbers filled in (no placeholder).
    text = path.read_text()
    assert text.startswith("# ") and "MEASURED" not in text
    if sf.method == "exact":
        from savgs_rig.studies.sweep.exact import check_exact

        check_exact(sf, pts, path)


def test_band_null_is_the_configurations_own_strut(tmp_path):
    # A band axis's null leaves the field unset: the point's strut is Table 2.1-2.2's
    # average (SPEC section 2: k 782.94 N/m, c 42.26 N s/m), the others the override.
    from savgs_rig.runner import configuration_for

    p = tmp_path / "b.yaml"
    p.write_text(f"base: {HIGHWAY}\nmethod: exact\nband: [vehicle.k_sus_N_per_m]\n"
                 "axes: {controller.cutoff_hz: [1.0], vehicle.k_sus_N_per_m: [759.61, null]}\n")
    sf, base = read_sweep_file(p)
    ks = [configuration_for(pt.scenario).k_sus for pt in resolve(sf, base, p)]
    assert ks[0] == 759.61
    assert ks[1] == pytest.approx(782.94, abs=0.005)


# --- method: exact (linear highway points by exact statistics) ----------------------

HIGHWAY = REPO / "scenarios" / "highway-c1.yaml"


def exact_file(tmp_path: Path, axes: str, extra: str = "") -> Path:
    p = tmp_path / "exact.yaml"
    p.write_text(f"base: {HIGHWAY}\nmethod: exact\n{extra}axes: {axes}\n")
    return p


def test_exact_rows_are_the_bandwidth_study_numbers(tmp_path):
    # The engine's exact path routes each point to the batched statistics of
    # `sweep SCENARIO bandwidth` (tested against independent solvers in
    # tests/test_sweep.py): the same numbers to 1e-12.
    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies import sweep

    fcs = [0.5, 1.0, 2.5, 4.0]
    p = exact_file(tmp_path, f"{{controller.cutoff_hz: {fcs}}}")
    m = run_sweep_file(p, out=tmp_path / "o", progress=False)
    assert (m["points"], m["failed"], m["method"]) == (4, 0, "exact")
    r = rows(tmp_path / "o")
    ref = sweep.sweep_bandwidth(load_scenario(HIGHWAY)[0], cutoffs_hz=fcs)["points"]
    for row, q in zip(r, ref, strict=True):
        for k in ("nrms_body_acc", "rms_tyre_defl", "pc_body_acc", "link_speed_peak"):
            assert float(row[f"exact.{k}"]) == pytest.approx(q[k], rel=1e-12), k
        assert row["exact.feasible"] == ("true" if q["feasible"] else "false")


def test_exact_agrees_with_a_long_simulated_run(tmp_path):
    # Independent route: the same point simulated for 60 s (seed 1, noise held at
    # the 1 ms step) gives rms within sampling error of the exact stationary values
    # (measured -2.5 % / +0.3 % for seeds 1 / 2 on body acceleration): 6 %.
    from savgs_rig.scenario import load_scenario

    p = exact_file(tmp_path, "{controller.cutoff_hz: [2.5]}")
    run_sweep_file(p, out=tmp_path / "o", progress=False)
    (row,) = rows(tmp_path / "o")
    scn = load_scenario(HIGHWAY, ["duration_s=60.0"])[0]
    sim = point_run.run_point(0, scn, "x")["metrics"]
    for k in ("body_acc", "tyre_defl", "strut_defl"):
        assert sim[f"rms.{k}"] == pytest.approx(float(row[f"exact.rms_{k}"]), rel=0.06), k


@pytest.mark.parametrize("axes, extra, args, where", [
    ("{seed: [1, 2]}", "", [], "axes.seed: method exact does not use this field"),
    ("{controller.cutoff_hz: [1.0]}", "set: {timestep_s: 0.0005}\n", [],
     "set.timestep_s: method exact does not use"),
    ("{model: [linear, multibody]}", "", [], "method exact needs model linear, found "
                                            "'multibody' at point 1"),
    ("{controller.type: [passive]}", "", [], "needs controller.type lqr or lqr_filter_aware"),
    ("{controller.cutoff_hz: [1.0]}", "", ["--workers", "2"], "--workers: method exact"),
])
def test_exact_refuses_points_and_fields_it_cannot_honour(tmp_path, capsys, axes, extra,
                                                          args, where):
    p = exact_file(tmp_path, axes, extra)
    assert main(["sweep", str(p), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and where in err, err
    assert not (tmp_path / "o").exists()


def test_points_on_the_physical_servo_reuse_the_compiled_rig():
    # bump-c1 drives the link through the MG996R in MuJoCo, whose board writes the
    # servo actuator's gain and bias during a run (motor off in the deadband): the
    # compiled rig is reused, the drive reset to as built before each run, and the
    # second run equals the run on a freshly built rig. (Stale gains would not show in
    # the numbers: the board writes them at the first control call, and the one step
    # before it starts with the gear at its target at rest, zero force either way; so
    # the reset is checked against a freshly built model's parameters.)
    import mujoco
    import numpy as np

    from savgs_rig.runner import Setup, configuration_for, rig_friction, rig_link_servo, road_for
    from savgs_rig.scenario import load_scenario
    from savgs_rig.sim.rig.builder import build_rig
    from savgs_rig.sim.rig.control import static_travel_table
    from savgs_rig.sim.rig.exciter import cam_eccentricity
    from savgs_rig.sim.rig.link_servo import restore_drive
    from savgs_rig.sim.rig.loop import rig_at_equilibrium

    scn = load_scenario(REPO / "scenarios" / "bump-c1.yaml", ["duration_s=2.0"])[0]
    rig_at_equilibrium.cache_clear()
    static_travel_table.cache_clear()
    fresh = point_run.run_point(0, scn, "x")
    assert fresh["status"] == "ok", fresh["error"]
    setup = Setup(scenario=scn, cfg=configuration_for(scn), road=road_for(scn))
    rig, _ = rig_at_equilibrium(setup.cfg, scn.road.exciter, scn.timestep_s,
                                cam_eccentricity(scn.road.exciter, setup.road),
                                rig_friction(scn), rig_link_servo(setup.drive_spec))
    assert rig_at_equilibrium.cache_info().misses == 1   # the run's rig, not a new one
    m = rig.model
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "link_servo")
    m.actuator_gainprm[a, 0] = 0.0      # as a run that ended with the motor off
    m.actuator_biasprm[a, :3] = 0.0
    again = point_run.run_point(0, scn, "x")
    info = rig_at_equilibrium.cache_info()
    assert (info.misses, info.hits) == (1, 2)
    assert static_travel_table.cache_info().hits == 1
    assert again["metrics"] == fresh["metrics"]
    m.actuator_gainprm[a, 0] = 0.0
    m.actuator_biasprm[a, :3] = 0.0
    restore_drive(m, rig.link_servo)
    built = build_rig(setup.cfg, exciter=scn.road.exciter, timestep=scn.timestep_s,
                      link_servo=rig.link_servo).model
    np.testing.assert_array_equal(m.actuator_gainprm[a], built.actuator_gainprm[a])
    np.testing.assert_array_equal(m.actuator_biasprm[a], built.actuator_biasprm[a])


def test_pool_workers_start_with_one_thread_per_numerical_library(monkeypatch):
    # OpenBLAS's thread per core made a rig point cost 0.30 s of CPU instead of 0.20 s
    # and two workers ran four threads on two cores: the fork server (whose
    # environment every worker inherits) starts with the limits; ours is unchanged,
    # and a limit the user set is kept.
    import multiprocessing.forkserver
    import os

    seen = {}
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    monkeypatch.setattr(multiprocessing.forkserver, "ensure_running",
                        lambda: seen.update(os.environ))
    executors._pool_context()
    assert (seen["OPENBLAS_NUM_THREADS"], seen["MKL_NUM_THREADS"],
            seen["OMP_NUM_THREADS"]) == ("1", "1", "3")
    assert "OPENBLAS_NUM_THREADS" not in os.environ and "MKL_NUM_THREADS" not in os.environ
