"""``savgs-rig plot`` and the sweep's plots (savgs_rig.studies.plot).

Each plot kind is made from a tiny sweep or run made here and checked to be a PNG
of plausible size; the dashed lines are checked through the functions that return
the figures before they are saved: a constraint's allowed maximum against SPEC
section 5 (y2_max 18.1 mm, y3_max 2.19 mm for C1) and the summary's constraints
block, the passive level against the passive point's own row.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from savgs_rig.cli import main
from savgs_rig.studies.plot.command import folder_figures
from savgs_rig.studies.plot.sweep import (
    constraints_figure,
    curves_figure,
    panel_layout,
    sweep_figures,
)
from savgs_rig.studies.plot.table import read_sweep_table, table_from_text
from savgs_rig.studies.sweep.engine import run_sweep_file

REPO = Path(__file__).resolve().parents[1]
SMOKE = REPO / "scenarios" / "sweeps" / "smoke.yaml"
BUMP = REPO / "scenarios" / "thesis-bump-c1.yaml"
HIGHWAY = REPO / "scenarios" / "highway-c1.yaml"
#: SPEC section 5: C1's allowed maxima [m].
Y2_MAX_C1, Y3_MAX_C1 = 18.1e-3, 2.19e-3
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 10_000  # a blank 90-dpi figure of these sizes is about 5-8 kB


def _png_ok(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    assert MIN_PNG_BYTES < len(data) < 2_000_000, (path, len(data))


def _sweep(tmp_path: Path, name: str, text: str, **kw) -> Path:
    f = tmp_path / f"{name}.yaml"
    f.write_text(text)
    out = tmp_path / name
    run_sweep_file(f, out=out, workers=1, progress=False, **kw) if "method: exact" not in text \
        else run_sweep_file(f, out=out, progress=False, **kw)
    return out


def _dashed(ax) -> list[np.ndarray]:
    return [np.asarray(ln.get_ydata(), dtype=float) for ln in ax.get_lines()
            if ln.get_linestyle() == "--"]


@pytest.fixture(scope="module")
def smoke(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("plot") / "smoke"
    m = run_sweep_file(SMOKE, out=out, workers=1, progress=False)
    assert m["failed"] == 0
    return out


def test_smoke_sweep_writes_carpet_and_constraints(smoke):
    doc = json.loads((smoke / "sweep.json").read_text())
    assert doc["plots"] == "written"
    assert {"carpet.png", "constraints.png"} <= set(doc["files"])
    for n in ("carpet.png", "constraints.png"):
        _png_ok(smoke / n)
    # Its passive differs between the models (linear against the rig): no single level.
    table = read_sweep_table(smoke)
    level, note = table.passive_level("body_acc")
    assert level is None and "passive differs" in note


def test_constraint_limits_are_dashed_at_the_allowed_maximum(smoke):
    table = read_sweep_table(smoke)
    # The summary's constraints block (the source the plot reads) holds SPEC's values.
    np.testing.assert_allclose(table.column("susp_defl_max"), Y2_MAX_C1, rtol=1e-12)
    np.testing.assert_allclose(table.column("tyre_defl_max"), Y3_MAX_C1, rtol=1e-12)
    fig = constraints_figure(table)
    y2_ax, y3_ax = fig.axes[:2]
    for ax, lim in ((y2_ax, Y2_MAX_C1), (y3_ax, Y3_MAX_C1)):
        dashed = _dashed(ax)
        assert len(dashed) == 1, "one dashed line: the allowed maximum"
        np.testing.assert_allclose(dashed[0], [lim, lim], rtol=1e-12)
        dotted = [np.asarray(ln.get_ydata(), float) for ln in ax.get_lines()
                  if ln.get_linestyle() == ":"]
        np.testing.assert_allclose(dotted[0], [lim / 3, lim / 3], rtol=1e-12)  # 99.7 % rule


def test_one_axis_curves_mark_the_passive_row(tmp_path):
    out = _sweep(tmp_path, "ctl", f"base: {BUMP}\nset: {{model: linear, duration_s: 4.0}}\n"
                 "axes: {controller.type: [passive, lqr_filter_aware]}\n")
    _png_ok(out / "curves.png")
    _png_ok(out / "constraints.png")
    table = read_sweep_table(out)
    rows = {r["controller"]: r for r in table.rows}
    fig = curves_figure(table)
    acc_ax = fig.axes[0]
    dashed = _dashed(acc_ax)
    assert len(dashed) == 1
    np.testing.assert_allclose(dashed[0], rows["passive"]["rms.body_acc"], rtol=1e-12)
    # The active curve is the active row alone (the passive is the line, not a point).
    (active,) = [ln for ln in acc_ax.get_lines() if ln.get_linestyle() == "-"]
    np.testing.assert_allclose(active.get_ydata(), [rows["lqr_filter_aware"]["rms.body_acc"]])


def test_bandwidth_curve_and_exact_passive_level(tmp_path):
    out = _sweep(tmp_path, "bw", f"base: {HIGHWAY}\nmethod: exact\n"
                 "axes: {controller.cutoff_hz: [0.05, 0.5, 2.5]}\n")
    _png_ok(out / "bandwidth.png")
    assert not (out / "curves.png").exists()
    table = read_sweep_table(out)
    level, _ = table.passive_level("body_acc")
    # Independent of the PC inversion: as f_c -> 0 the filter passes no link motion and
    # the loop is the passive rig, so the 0.05 Hz point is within 0.01 % of passive
    # (the exact bandwidth sweep's PC at 0.1 Hz is 8e-5 %).
    assert table.column("body_acc")[0] == pytest.approx(level, rel=1e-4)
    np.testing.assert_allclose(table.column("tyre_defl_max"), Y3_MAX_C1, rtol=1e-12)


def test_carpet_without_a_passive_point_says_so(tmp_path):
    out = _sweep(tmp_path, "carpet", f"base: {BUMP}\nset: {{model: linear, duration_s: 4.0}}\n"
                 "axes: {controller.cutoff_hz: [0.5, 0.7], "
                 "controller.weights.r1: [1.0e-7, 1.0e-6]}\n")
    _png_ok(out / "carpet.png")
    figs, note = sweep_figures(read_sweep_table(out))
    assert note is None and set(figs) == {"carpet.png", "constraints.png"}
    titles = [ax.get_title() for ax in figs["carpet.png"].axes if ax.get_title()]
    assert titles and all("no passive point in this sweep" in t for t in titles)


# --- 3 and 4 axes: small multiples, curves per combination --------------------------

def _synthetic(axes: dict, passive: dict | None = None):
    """A table of every grid point of ``axes``: rms.body_acc = 1 + the point's index /
    100 (so each value is known), rms.tyre_defl = 1e-4 times that; ``passive``: an
    axis and its value whose rows are passive."""
    import csv
    import io
    import itertools

    cols = ["point", "status", "controller", *(f"param.{a}" for a in axes),
            "rms.body_acc", "rms.tyre_defl", "rms.susp_defl",
            "constraints.susp_defl_max_m", "constraints.tyre_defl_max_m"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    for i, combo in enumerate(itertools.product(*axes.values())):
        row = dict(zip(axes, combo, strict=True))
        ctl = "passive" if passive and all(row[k] == v for k, v in passive.items()) else "lqr"
        w.writerow([i, "ok", ctl, *combo, 1 + i / 100, 1e-4 * (1 + i / 100), 1e-3,
                    Y2_MAX_C1, Y3_MAX_C1])
    return table_from_text(buf.getvalue(), {"name": "syn", "mode": "grid", "method": "run",
                                            "axes": axes})


def _panels(fig):
    """The carpet panels of a small-multiples figure (not its colour bar)."""
    return [ax for ax in fig.axes if ax.collections and ax.get_label() != "<colorbar>"]


def test_three_axes_give_a_carpet_per_value_of_the_third():
    t = _synthetic({"a": [1.0, 2.0, 3.0], "b": [10.0, 20.0], "c": [5.0, 6.0, 7.0]})
    figs, note = sweep_figures(t)
    assert note is None
    assert set(figs) == {"carpet.png", "carpet_tyre_defl.png", "constraints.png"}
    layout, _ = panel_layout(t)
    assert (layout.x.name, layout.y.name, layout.nrows, layout.ncols) == ("a", "b", 1, 3)
    assert layout.describe() == "3 carpets of a x b in 1 x 3 panels, one per c (3)"
    for name, scale in (("carpet.png", 1.0), ("carpet_tyre_defl.png", 1e-4)):
        panels = _panels(figs[name])
        assert len(panels) == 3
        assert [ax.get_title().splitlines()[0] for ax in panels] == ["c = 5", "c = 6", "c = 7"]
        # one shared colour scale: every panel's mesh spans the whole table's range
        # (values 1 + i/100, i = 0..17)
        for ax in panels:
            mesh = ax.collections[0]
            assert (mesh.norm.vmin, mesh.norm.vmax) == pytest.approx((scale, 1.17 * scale))
        # each panel holds its own rows: c = 6 is every third point from 1
        z = np.ma.filled(panels[1].collections[0].get_array(), np.nan).ravel()
        np.testing.assert_allclose(np.sort(z), scale * (1 + np.arange(1, 18, 3) / 100))
    # constraints: one curve per combination of b and c over a
    y2 = figs["constraints.png"].axes[0]
    assert len([ln for ln in y2.get_lines() if ln.get_linestyle() == "-"]) == 6


def test_four_axes_give_rows_of_panels_and_the_passive_marked():
    axes = {"a": [1.0, 2.0], "b": [10.0, 20.0], "c": [5.0, 6.0, 7.0],
            "controller.type": ["passive", "lqr"]}
    t = _synthetic(axes, passive={"controller.type": "passive", "c": 5.0})
    layout, _ = panel_layout(t)
    assert (layout.nrows, layout.ncols, len(layout.panels)) == (2, 3, 6)
    figs, note = sweep_figures(t)
    assert note is None
    panels = _panels(figs["carpet.png"])
    assert len(panels) == 6
    assert panels[0].get_title().splitlines()[0] == "c = 5, type = passive"
    assert panels[5].get_title().splitlines()[0] == "c = 7, type = lqr"
    # The passive rows (c = 5, controller.type = passive: points 0, 2, 4, 6 by the
    # grid's order, the last axis fastest) differ, so the passive panel has no single
    # level and the others none of their own: no level is drawn anywhere.
    assert all("no passive level" in ax.get_title() for ax in panels)
    # One passive value: every panel marks it, and the colour bar carries it dashed.
    t1 = _synthetic({"a": [1.0, 2.0], "b": [10.0, 20.0], "c": [5.0, 6.0, 7.0],
                     "d": ["x", "y"]})
    rows = [dict(r, controller="passive", **{"rms.body_acc": 1.05})
            if r["param.c"] == 6.0 and r["param.d"] == "y" else r for r in t1.rows]
    t1 = dataclasses.replace(t1, rows=tuple(rows))
    figs, _ = sweep_figures(t1)
    panels = _panels(figs["carpet.png"])
    assert len(panels) == 6
    assert all("passive 1.05 (dashed)" in ax.get_title() for ax in panels)
    (cbar,) = [ax for ax in figs["carpet.png"].axes if ax.get_label() == "<colorbar>"]
    np.testing.assert_allclose(_dashed(cbar)[0], [1.05, 1.05])


def test_three_axes_wrap_past_six_columns():
    t = _synthetic({"a": [1.0, 2.0], "b": [10.0, 20.0], "c": [float(v) for v in range(8)]})
    layout, _ = panel_layout(t)
    assert (layout.nrows, layout.ncols, len(layout.panels)) == (2, 6, 8)
    figs, _ = sweep_figures(t)
    assert len(_panels(figs["carpet.png"])) == 8


@pytest.mark.parametrize("axes, why", [
    ({"a": [1.0, 2.0], "b": [1.0, 2.0], "c": [float(v) for v in range(7)], "d": ["x", "y"]},
     "carpet skipped: 7 x 2 panels (c x d), more than 6 x 4"),
    ({"a": [1.0, 2.0], "b": [1.0, 2.0], "c": [float(v) for v in range(25)]},
     "carpet skipped: 25 panels (c), more than 6 x 4"),
    ({"a": [1.0, 2.0], "b": [1.0, 2.0], "c": [1.0, 2.0], "d": [1.0, 2.0], "e": [1.0, 2.0]},
     "5 axes: carpet skipped"),
])
def test_too_many_panels_are_refused_not_drawn(axes, why):
    figs, note = sweep_figures(_synthetic(axes))
    assert "carpet.png" not in figs and note.startswith(why)
    # constraints.png keeps its own limit (24 curves over the first axis): drawn for
    # the 5 axes of 2 values (2^4 = 16 curves), else skipped and named in the note
    # too (review3: it was dropped with the carpet, unnamed)
    n_curves = math.prod(len(v) for v in list(axes.values())[1:])
    if n_curves <= 24:
        assert set(figs) == {"constraints.png"}
    else:
        assert figs == {} and f"constraints.png skipped: {n_curves} curves" in note


def test_one_numeric_and_two_categorical_axes_give_a_curve_per_combination():
    axes = {"configuration": ["C1", "C2"], "controller.cutoff_hz": [0.5, 1.0, 2.0],
            "controller.type": ["passive", "lqr", "mpc"]}
    t = _synthetic(axes, passive={"controller.type": "passive"})
    figs, note = sweep_figures(t)
    assert note is None and set(figs) == {"bandwidth.png", "constraints.png"}
    acc = figs["bandwidth.png"].axes[0]
    solid = [ln for ln in acc.get_lines() if ln.get_linestyle() == "-"]
    assert sorted(ln.get_label() for ln in solid) == [
        f"active, configuration = {c}, controller.type = {k}"
        for c in ("C1", "C2") for k in ("lqr", "mpc")]
    # Each curve over the cut-off: the rows of its combination in cut-off order.
    (c2_mpc,) = [ln for ln in solid if ln.get_label().endswith("C2, controller.type = mpc")]
    np.testing.assert_allclose(c2_mpc.get_xdata(), [0.5, 1.0, 2.0])
    np.testing.assert_allclose(c2_mpc.get_ydata(), 1 + np.array([11, 14, 17]) / 100)
    # Its passive: the passive rows of its configuration (C2: points 9, 12, 15), which
    # move along the cut-off here: drawn dashed point by point.
    dashed = [ln for ln in acc.get_lines() if ln.get_linestyle() == "--"]
    assert any(np.allclose(ln.get_ydata(), 1 + np.array([9, 12, 15]) / 100) for ln in dashed)


# --- a real 3-axis sweep through the command ----------------------------------------

def test_three_axis_sweep_writes_small_multiples_and_no_plots_writes_none(tmp_path, capsys):
    f = tmp_path / "s3.yaml"
    f.write_text(f"base: {BUMP}\nset: {{model: linear, duration_s: 4.0}}\n"
                 "axes: {controller.cutoff_hz: [0.5, 0.7], "
                 "controller.weights.r1: [1.0e-7, 1.0e-6], "
                 "controller.type: [passive, lqr_filter_aware]}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out), "--workers", "1"]) == 0
    assert capsys.readouterr().err == ""
    for n in ("carpet.png", "carpet_tyre_defl.png", "constraints.png"):
        _png_ok(out / n)
    table = read_sweep_table(out)
    passive = [r["rms.body_acc"] for r in table.rows if r["controller"] == "passive"]
    assert len(passive) == 4 and np.ptp(passive) <= 1e-9 * passive[0]
    figs, _ = sweep_figures(table)
    titles = [ax.get_title() for ax in _panels(figs["carpet.png"])]
    assert [t.splitlines()[0] for t in titles] == ["type = passive", "type = lqr_filter_aware"]
    assert all(f"passive {passive[0]:.4g} (dashed)" in t for t in titles)
    assert main(["sweep", str(f), "--out", str(out), "--no-plots", "--workers", "1"]) == 0
    assert list(out.glob("*.png")) == []
    capsys.readouterr()


def test_refused_small_multiples_say_so_on_stderr(tmp_path, capsys):
    f = tmp_path / "wide.yaml"
    f.write_text(f"base: {HIGHWAY}\nmethod: exact\n"
                 "axes: {controller.weights.r1: [1.0e-7, 1.0e-6], "
                 "controller.weights.r2: [1.0, 10.0], "
                 "controller.cutoff_hz: {lin: [0.5, 3.0, 25]}}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "carpet skipped: 25 panels (controller.cutoff_hz)" in err
    assert list(out.glob("*.png")) == [] and (out / "results.csv").is_file()
    assert json.loads((out / "sweep.json").read_text())["plots"].startswith("carpet skipped")


def test_no_plots_writes_none(tmp_path, capsys):
    f = tmp_path / "bw.yaml"
    f.write_text(f"base: {HIGHWAY}\nmethod: exact\naxes: {{controller.cutoff_hz: [0.5, 2.5]}}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(f), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.png")) == ["bandwidth.png", "constraints.png"]
    assert main(["sweep", str(f), "--out", str(out), "--no-plots"]) == 0
    assert list(out.glob("*.png")) == []  # the earlier sweep's plots removed with its table
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["plots"] == "not written: --no-plots"
    assert not any(n.endswith(".png") for n in doc["files"])
    # ... and `savgs-rig plot` draws them from the table afterwards.
    assert main(["plot", str(out)]) == 0
    assert sorted(p.name for p in out.glob("*.png")) == ["bandwidth.png", "constraints.png"]
    capsys.readouterr()


def test_compare_and_run_time_histories(tmp_path, capsys):
    cmp_dir, run_dir = tmp_path / "cmp", tmp_path / "run"
    common = ["--set", "model=linear", "--set", "duration_s=4.0"]
    assert main(["compare", str(BUMP), "--out", str(cmp_dir), *common]) == 0
    assert main(["run", str(BUMP), "--out", str(run_dir), *common]) == 0
    for d in (cmp_dir, run_dir):
        assert main(["plot", str(d)]) == 0
        _png_ok(d / "history.png")
    figs, _ = folder_figures(cmp_dir)
    acc_ax = figs["history.png"].axes[0]
    labels = [ln.get_label() for ln in acc_ax.get_lines()]
    assert "passive: body acceleration" in labels and "active: body acceleration" in labels
    # The plotted samples are the recording's: their rms is the summary's (to float32).
    doc = json.loads((cmp_dir / "compare.json").read_text())
    for run in ("passive", "active"):
        (ln,) = [ln for ln in acc_ax.get_lines() if ln.get_label() == f"{run}: body acceleration"]
        y = np.asarray(ln.get_ydata(), float)
        assert math.sqrt(np.mean(y ** 2)) == pytest.approx(doc[run]["rms"]["body_acc"], rel=1e-5)
    link_ax = figs["history.png"].axes[3]
    assert any(ln.get_label() == "active: link angle" for ln in link_ax.get_lines())
    capsys.readouterr()


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such directory" in err
    (tmp_path / "empty").mkdir()
    assert main(["plot", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nothing to plot" in err
    norec = tmp_path / "norec"
    assert main(["run", str(BUMP), "--out", str(norec), "--no-record", "--set", "model=linear",
                 "--set", "duration_s=1.0"]) == 0
    capsys.readouterr()
    assert main(["plot", str(norec)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "names no recording.rrd" in err


# --- bands (a sweep file's `band:` axes: the strut's measured spread) ----------------

def _csv_rows(folder: Path) -> list[dict]:
    import csv

    with open(folder / "results.csv") as f:
        return list(csv.DictReader(f))


def _poly_edges(coll) -> dict[float, tuple[float, float]]:
    """The lower and upper y of a fill_between polygon at each of its x."""
    v = np.concatenate([p.vertices for p in coll.get_paths()])
    return {float(x): (float(v[v[:, 0] == x, 1].min()), float(v[v[:, 0] == x, 1].max()))
            for x in np.unique(v[:, 0])}


def test_band_edges_are_the_rows_min_and_max(tmp_path):
    # Thesis Tables 2.1-2.2's extremes (k 759.61-823.15 N/m, c 35.408-50.29 N s/m), null
    # the average: the band drawn at each cut-off must be the min and max over the
    # struts of the rows in results.csv (read here with the csv module, not through
    # the plot's table reader), the curve the null row's value, and the passive band
    # each strut's passive N / (1 - PC/100) (eq. 3.67).
    out = _sweep(tmp_path, "band", f"base: {HIGHWAY}\nmethod: exact\n"
                 "band: [vehicle.k_sus_N_per_m, vehicle.c_sus_Ns_per_m]\n"
                 "axes: {controller.cutoff_hz: [0.5, 2.5], "
                 "vehicle.k_sus_N_per_m: [759.61, null, 823.15], "
                 "vehicle.c_sus_Ns_per_m: [35.408, null]}\n")
    _png_ok(out / "bandwidth.png")
    rows = _csv_rows(out)
    assert len(rows) == 12 and all(r["status"] == "ok" for r in rows)
    figs, note = sweep_figures(read_sweep_table(out))
    assert note is None and set(figs) == {"bandwidth.png", "constraints.png"}
    fig = figs["bandwidth.png"]
    for ax, col in ((fig.axes[0], "exact.rms_body_acc"), (fig.axes[2], "exact.rms_tyre_defl")):
        (band,) = [c for c in ax.collections if c.get_gid() == "band"]
        edges = _poly_edges(band)
        (curve,) = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
        for fc in (0.5, 2.5):
            vals = [float(r[col]) for r in rows if float(r["param.controller.cutoff_hz"]) == fc]
            nominal = [float(r[col]) for r in rows
                       if float(r["param.controller.cutoff_hz"]) == fc
                       and r["param.vehicle.k_sus_N_per_m"] == ""
                       and r["param.vehicle.c_sus_Ns_per_m"] == ""]
            assert len(vals) == 6 and len(nominal) == 1
            assert edges[fc] == pytest.approx((min(vals), max(vals)), rel=1e-12)
            i = list(curve.get_xdata()).index(fc)
            assert curve.get_ydata()[i] == pytest.approx(nominal[0], rel=1e-12)
            assert min(vals) < nominal[0] < max(vals)  # the strut's spread moves it
    # The passive band: each strut's own passive, from its row's PC.
    acc_ax = fig.axes[0]
    (pband,) = [c for c in acc_ax.patches if c.get_gid() == "passive band"]
    y = pband.get_path().transformed(pband.get_patch_transform()).vertices[:, 1]
    ref = [float(r["exact.rms_body_acc"]) / (1 - float(r["exact.pc_body_acc"]) / 100)
           for r in rows]
    assert (y.min(), y.max()) == pytest.approx((min(ref), max(ref)), rel=1e-9)


def test_band_over_a_categorical_axis_is_drawn_as_error_bars(tmp_path):
    # Passive and active, two struts (Table 2.1's softest and the average): the active
    # point's error bar spans the active rows' min..max, the passive band the passive rows'.
    out = _sweep(tmp_path, "cat", f"base: {BUMP}\nset: {{model: linear, duration_s: 4.0}}\n"
                 "band: [vehicle.k_sus_N_per_m]\n"
                 "axes: {controller.type: [passive, lqr_filter_aware], "
                 "vehicle.k_sus_N_per_m: [759.61, null]}\n")
    _png_ok(out / "sensitivity.png")
    rows = _csv_rows(out)
    figs, _ = sweep_figures(read_sweep_table(out))
    acc_ax = figs["sensitivity.png"].axes[0]
    active = [float(r["rms.body_acc"]) for r in rows if r["controller"] != "passive"]
    passive = [float(r["rms.body_acc"]) for r in rows if r["controller"] == "passive"]
    (bars,) = [c for c in acc_ax.collections if c.get_gid() == "band"]
    seg = bars.get_segments()[0]
    assert (seg[:, 1].min(), seg[:, 1].max()) == pytest.approx((min(active), max(active)),
                                                                 rel=1e-12)
    (pband,) = [c for c in acc_ax.patches if c.get_gid() == "passive band"]
    y = pband.get_path().transformed(pband.get_patch_transform()).vertices[:, 1]
    assert (y.min(), y.max()) == pytest.approx((min(passive), max(passive)), rel=1e-12)
    nominal_passive = [float(r["rms.body_acc"]) for r in rows if r["controller"] == "passive"
                       and r["param.vehicle.k_sus_N_per_m"] == ""]
    np.testing.assert_allclose(_dashed(acc_ax)[0], nominal_passive * 2, rtol=1e-12)


def test_a_categorical_second_axis_gives_one_curve_per_value(tmp_path):
    # cut-off x configuration: a bandwidth curve per configuration, each its own rows,
    # each with its own passive level (C1 and C2's passives differ).
    out = _sweep(tmp_path, "series", f"base: {HIGHWAY}\nmethod: exact\n"
                 "axes: {controller.cutoff_hz: [0.5, 2.5], configuration: [C1, C2]}\n")
    rows = _csv_rows(out)
    figs, _ = sweep_figures(read_sweep_table(out))
    assert set(figs) == {"bandwidth.png", "constraints.png"}
    acc_ax = figs["bandwidth.png"].axes[0]
    curves = [ln for ln in acc_ax.get_lines() if ln.get_linestyle() == "-"]
    assert [ln.get_label() for ln in curves] == ["exact statistics, configuration = C1",
                                                 "exact statistics, configuration = C2"]
    for ln, cfg in zip(curves, ("C1", "C2"), strict=True):
        want = [float(r["exact.rms_body_acc"]) for r in rows if r["param.configuration"] == cfg]
        np.testing.assert_allclose(ln.get_ydata(), want, rtol=1e-12)
    levels = [d[0] for d in _dashed(acc_ax)]
    assert len(levels) == 2 and levels[0] != pytest.approx(levels[1], rel=1e-3)
    for level, cfg in zip(levels, ("C1", "C2"), strict=True):
        r = next(r for r in rows if r["param.configuration"] == cfg)
        ref = float(r["exact.rms_body_acc"]) / (1 - float(r["exact.pc_body_acc"]) / 100)
        assert level == pytest.approx(ref, rel=1e-9)  # each configuration's own passive


def test_study_figure_script_names_shipped_files_and_reports_the_rows(tmp_path):
    # docs/make_study_figures.py runs minutes of sweeps (not here): its list must name
    # shipped sweep files, and its report's best cut-off must be the rows' own argmin.
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_study_figures",
                                                  REPO / "docs" / "make_study_figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name in mod.STUDIES:
        assert (REPO / "scenarios" / "sweeps" / f"{name}.yaml").is_file(), name
    out = _sweep(tmp_path, "bw", f"base: {HIGHWAY}\nmethod: exact\n"
                 "axes: {controller.cutoff_hz: [0.5, 1.0, 2.5]}\n")
    rows = _csv_rows(out)
    best = min(rows, key=lambda r: float(r["exact.rms_body_acc"]))
    lines = mod.report(read_sweep_table(out))
    assert lines[0].strip().startswith(
        f"best: f_c {float(best['param.controller.cutoff_hz']):.3g} Hz")
    assert f"({float(best['exact.pc_body_acc']):+.2f} %)" in lines[0]


@pytest.mark.parametrize("n_axes", [2, 3])
def test_log_carpet_cells_are_centred_on_their_values_in_log_space(n_axes):
    # A carpet over log axes (the thesis's weight carpets, Figs. 4.3-4.4) draws one
    # cell per grid value, centred on it in log space: cell edges at the geometric
    # means of neighbouring values, the outer edges as far out again. With edges at
    # the arithmetic midpoints (pcolormesh's shading="nearest") the first cell's edge
    # of a grid spaced by more than 3x is negative, and on the log axis the first row
    # and column vanished (review3 finding).
    axes = {"a": [1e-6, 1e-4, 1e-2], "b": [1.0, 1e2, 1e4]}
    if n_axes == 3:
        axes["c"] = [5.0, 6.0]
    t = _synthetic(axes)
    # one passive row, at a level inside the values (1.00 .. 1.08 or 1.17): the
    # dashed contour is drawn, and must not pull the axes in to the cell centres
    rows = [dict(r, controller="passive") if i == 4 else r for i, r in enumerate(t.rows)]
    figs, _ = sweep_figures(dataclasses.replace(t, rows=tuple(rows)))
    panels = [ax for ax in figs["carpet.png"].axes if ax.collections
              and ax.get_label() != "<colorbar>"]
    assert any(len(ax.collections) > 1 for ax in panels)   # a contour drawn
    assert len(panels) == 2    # body acceleration and tyre deflection; c = 5 and 6
    for ax in panels:
        mesh = ax.collections[0]
        xy = mesh.get_coordinates()          # (ny + 1, nx + 1, 2) cell corners
        ex, ey = np.log10(xy[0, :, 0]), np.log10(xy[:, 0, 1])
        np.testing.assert_allclose(ex, [-7.0, -5.0, -3.0, -1.0], atol=1e-12)
        np.testing.assert_allclose(ey, [-1.0, 1.0, 3.0, 5.0], atol=1e-12)
        # every value's whole cell is on the axes
        np.testing.assert_allclose(np.log10(ax.get_xlim()), [-7.0, -1.0], atol=1e-9)
        np.testing.assert_allclose(np.log10(ax.get_ylim()), [-1.0, 5.0], atol=1e-9)
