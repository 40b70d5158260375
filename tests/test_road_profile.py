"""Measured road profiles from a CSV file (issue 11, item 4): ``road: {type: profile}``
(savgs_rig/scenario/road_file.py, savgs_rig/model/roads.py ProfileRoad)."""

import hashlib
import math

import numpy as np
import pytest

from savgs_rig import runner
from savgs_rig.errors import ScenarioError
from savgs_rig.model import roads
from savgs_rig.scenario import load_scenario, validate_scenario
from savgs_rig.scenario.road_file import MAX_PROFILE_BYTES


def _csv(path, header, xs, zs, comment="# test profile\n"):
    rows = "".join(f"{float(x)!r},{float(z)!r}\n" for x, z in zip(xs, zs, strict=True))
    path.write_text(f"{comment}{header}\n{rows}")
    return path


def _scenario(road, **kw):
    data = {"name": "t", "configuration": "C1", "model": "linear", "duration_s": 1.0,
            "timestep_s": 5e-4, "road": road, **kw}
    return validate_scenario(data, "t.yaml")


def _run(scn):
    setup, trace, wall = runner.execute(scn)
    return runner.summarise(setup, trace, scenario_path="x", total_wall_s=wall)


def test_interpolation_exact_at_samples_and_velocity_is_the_slope():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.01, 0.1, 50))
    z = rng.normal(0, 1e-2, 50)
    lam, v = 1 / 15, 2.0
    road = roads.ProfileRoad(x, z, speed=v, length_scale=lam)
    t = (x - x[0]) * lam / v  # the instants the road passes each sample
    # exact at the samples (numpy.interp): over time from 0 bit for bit; over distance
    # (position x_0 + v t / lambda, rounded) scaled by lambda and offset by z_0
    x0 = x - x[0]
    assert np.array_equal(roads.ProfileRoad(x0, z, over="time").height(x0), z - z[0])
    np.testing.assert_allclose(road.height(t), lam * (z - z[0]), rtol=0, atol=1e-15)
    # the velocity is the segment's slope: its integral over a step equals the height
    # difference (what the models apply on their grid) to rounding
    grid = np.linspace(0.0, road.span_s, 3001)
    mid = 0.5 * (grid[1:] + grid[:-1])
    inside = np.searchsorted(t, grid[:-1], side="right") == np.searchsorted(t, grid[1:],
                                                                             side="left")
    dz = np.diff(road.height(grid))
    np.testing.assert_allclose(dz[inside], road.velocity(mid)[inside] * np.diff(grid)[inside],
                               rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match="outside"):
        road.height(road.span_s * 1.01)


def test_sine_as_csv_gives_the_sine_roads_summary(tmp_path):
    # The sine road (2 Hz, 1 mm) written every h = 1.3 ms (not the 0.5 ms step, so the
    # grid falls between samples) over time and, at 0.8 m/s, over distance. Linear
    # interpolation of a sine is its fundamental times sinc^2(f h) (closed form) =
    # 1 - (2 pi f h)^2 / 12 = 1 - 2.2e-5: every rms within twice that of the sine's.
    f, a, h, dur = 2.0, 1e-3, 1.3e-3, 3.0
    t = np.arange(0.0, dur + 2 * h, h)
    z = a * np.sin(2 * math.pi * f * t)
    sine = _run(_scenario({"type": "sine", "amplitude_m": a, "frequency_hz": f},
                          duration_s=dur))
    tol = 2 * (2 * math.pi * f * h) ** 2 / 12
    v = 0.8
    for road in ({"type": "profile", "file": str(_csv(tmp_path / "t.csv", "t_s,z_m", t, z))},
                 {"type": "profile", "file": str(_csv(tmp_path / "x.csv", "x_m,z_m", v * t, z)),
                  "speed_m_s": v}):
        s = _run(_scenario(road, duration_s=dur))
        for key in ("body_acc", "susp_defl", "tyre_defl", "body_acc_wk", "dynamic_tyre_load"):
            assert s["rms"][key] == pytest.approx(sine["rms"][key], rel=tol), key
        assert s["road"]["applied_peak_m"] == pytest.approx(a, rel=tol)


def test_length_scale_scales_heights_and_lengths(tmp_path):
    x = np.linspace(0.0, 30.0, 301)
    z = 0.05 * np.sin(2 * math.pi * x / 7.0)
    p = str(_csv(tmp_path / "r.csv", "x_m,z_m", x, z))
    lam = 0.0667
    road = runner.road_for(_scenario({"type": "profile", "file": p, "speed_m_s": 2.0,
                                      "length_scale": lam}))
    full = roads.ProfileRoad(x, z, speed=2.0 / lam)
    tt = np.linspace(0, 1.0, 77)
    np.testing.assert_allclose(road.height(tt), lam * full.height(tt), rtol=1e-12, atol=1e-18)


def test_summary_records_the_file(tmp_path):
    t = np.linspace(0.0, 1.5, 31)
    z = 1e-3 + 2e-3 * np.sin(t)   # starts at 1 mm: taken off, recorded
    p = _csv(tmp_path / "rec.csv", "t_s,z_m", t, z)
    s = _run(_scenario({"type": "profile", "file": str(p)}))
    r = s["road"]
    assert r["file"] == "rec.csv" and r["samples"] == 31 and r["over"] == "time"
    assert r["sha256"] == hashlib.sha256(p.read_bytes()).hexdigest()
    assert r["interpolation"] == "linear" and r["start_offset_m"] == pytest.approx(1e-3)
    # the peak over the 1 s run, on its grid: 2 mm sin(1) (monotonic up to t = pi/2)
    assert r["applied_peak_m"] == pytest.approx(2e-3 * math.sin(1.0), rel=1e-3)


def test_shipped_example_path_relative_to_the_scenario_file():
    scn, _, _ = load_scenario("scenarios/profile-c1.yaml", ["controller.type=passive",
                                                            "duration_s=1.0"])
    s = _run(scn)
    assert s["road"]["file"] == "hump-3m7.csv" and s["road"]["over"] == "distance"
    # the 75 mm hump at 1/15 scale: 5.0 mm (the grid point nearest its crest)
    assert s["road"]["applied_peak_m"] == pytest.approx(0.075 * 0.0667, rel=1e-3)


def _refused(tmp_path, text, match, name="bad.csv", **road):
    p = tmp_path / name
    if text is not None:
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ScenarioError) as exc:
        _scenario({"type": "profile", "file": str(p), **road})
    msg = str(exc.value)
    assert msg.startswith("t.yaml: road.") and "\n" not in msg, msg
    assert match in msg, msg
    return msg


GOOD = "x_m,z_m\n0,0\n10,0\n"


@pytest.mark.parametrize("text, match, line", [
    (None, "not found", None),
    ("a,b\n0,0\n1,0\n", "header", "line 1"),
    ("x_m,z_m,w\n0,0,0\n", "header", "line 1"),
    ("# only a comment\n", "no header", None),
    ("x_m,z_m\n0,0\n1,abc\n", "is not a number", "line 3"),
    ("x_m,z_m\n0,0\n1,nan\n", "is not finite", "line 3"),
    ("x_m,z_m\n0,0\n1,inf\n", "is not finite", "line 3"),
    ("x_m,z_m\n0,0\n1,0,2\n", "3 fields", "line 3"),
    ("x_m,z_m\n0,0\n2,0\n2,1\n", "does not increase", "line 4"),
    ("x_m,z_m\n0,0\n2,0\n1,1\n", "does not increase", "line 4"),
    ("x_m,z_m\n0,0\n", "at least 2", None),
    (b"x_m,z_m\n0,\xff\n", "not UTF-8", None),
    ("x_m,z_m\n0,0\n1,__import__('os')\n", "is not a number", "line 3"),
])
def test_bad_files_refused_naming_file_and_line(tmp_path, text, match, line):
    msg = _refused(tmp_path, text, match, speed_m_s=1.0)
    assert "road.file: " in msg and "bad.csv" in msg
    if line:
        assert line in msg


def test_too_big_refused_before_reading(tmp_path):
    p = tmp_path / "big.csv"
    with open(p, "wb") as f:
        f.truncate(MAX_PROFILE_BYTES + 1)
    _refused(tmp_path, None, "more than the", name="big.csv", speed_m_s=1.0)


def test_profile_shorter_than_the_run_refused(tmp_path):
    # 10 m at 5 m/s over length scale 0.5: 10 m/s of the file's road, 1 s lasts 10 m;
    # 1.2 s needs 12 m
    p = tmp_path / "ok.csv"
    p.write_text(GOOD)
    _scenario({"type": "profile", "file": str(p), "speed_m_s": 5.0, "length_scale": 0.5})
    with pytest.raises(ScenarioError, match="^t.yaml: road.file: ok.csv spans 10 m"):
        _scenario({"type": "profile", "file": str(p), "speed_m_s": 5.0,
                   "length_scale": 0.5}, duration_s=1.2)
    (tmp_path / "t.csv").write_text("t_s,z_m\n0,0\n0.5,0\n")
    _refused(tmp_path, "t_s,z_m\n0,0\n0.5,0\n", "spans 0.5 s", name="t.csv")


def test_fields_against_the_files_abscissa(tmp_path):
    _refused(tmp_path, GOOD, "road.speed_m_s: required")
    _refused(tmp_path, "t_s,z_m\n0,0\n2,0\n", "road.speed_m_s: a profile over time",
             speed_m_s=1.0)
    _refused(tmp_path, "t_s,z_m\n0,0\n2,0\n", "road.length_scale: a profile over time",
             length_scale=0.5)
    p = tmp_path / "ok.csv"
    p.write_text(GOOD)
    with pytest.raises(ScenarioError, match="road.exciter"):
        _scenario({"type": "profile", "file": str(p), "speed_m_s": 1.0, "exciter": "cam"})
    with pytest.raises(ScenarioError, match="road.length_scale"):
        _scenario({"type": "profile", "file": str(p), "speed_m_s": 1.0,
                   "length_scale": 2.0})


def test_a_sweeps_cache_key_follows_the_profiles_content(tmp_path):
    """The sweep cache keys a point by its road file's bytes, not only its path: an
    edited profile recomputes (studies/sweep/cache.point_key)."""
    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies.sweep.cache import point_key

    csv = tmp_path / "r.csv"
    scn_file = tmp_path / "s.yaml"
    scn_file.write_text("name: p\nconfiguration: C1\nmodel: linear\nduration_s: 0.5\n"
                        "timestep_s: 0.001\nroad: {type: profile, file: r.csv}\n")
    csv.write_text("t_s,z_m\n0,0\n1,0.001\n")
    a = point_key(load_scenario(str(scn_file), [])[0], "code")
    csv.write_text("t_s,z_m\n0,0\n1,0.002\n")
    b = point_key(load_scenario(str(scn_file), [])[0], "code")
    assert a != b
