"""Make docs/figures/: the thesis's studies run with the sweep engine, their figures.

    python docs/make_study_figures.py [--keep DIR] [--workers N] [--only NAME ...]
                                      [--dpi DPI] [--no-figures]

Runs each sweep file of :data:`STUDIES` (``scenarios/sweeps/``) with the sweep
engine (:func:`savgs_rig.studies.sweep.engine.run_sweep_file`) into a temporary
folder (``--keep DIR``: into ``DIR/<name>``, kept, and its cache reused by a rerun),
draws the figures from the table it wrote (:func:`savgs_rig.studies.plot.command.
folder_figures`, as ``savgs-rig plot`` does), and writes the main figure of each as
``docs/figures/<sweep name>.png`` at a modest resolution (``--dpi``, default 60) so
the README can show them. ``constraints.png`` is not copied (``savgs-rig plot``
draws it). Prints, for each study, the numbers the README quotes (:func:`report`)
and the wall time of each sweep and of the whole run.

The one place run pictures are committed: the README shows them.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SWEEPS = ROOT / "scenarios" / "sweeps"
FIGURES = ROOT / "docs" / "figures"
DEFAULT_DPI = 60
#: The MG996R's no-load speed at 4.8 V [rad/s] (SPEC section 10), the exact rows' limit.
MG996R_SPEED = 6.16
#: A simulated design whose link speed command sits at the SAVGS block's cap longer than
#: this share of the run is a relay loop (its gain is the saturation's, not the
#: design's): the report names the best cut-off without those too. A threshold
#: chosen here (the shipped bump designs sit there 12 % of the run), not a standard.
CAP_SHARE = 0.25

#: The sweep files the README's "The thesis's studies" shows, in its order.
STUDIES = (
    "bandwidth-highway-c1", "bandwidth-highway-c2",
    "bandwidth-highway-c1-50hz", "bandwidth-highway-c2-50hz", "bandwidth-highway-lqr-50hz",
    "bandwidth-bump-thesis-c1-rig", "bandwidth-bump-thesis-c2-rig",
    "bandwidth-bump-lqr-c1-rig", "bandwidth-bump-lqr-c2-rig",
    "weights-highway-c1", "weights-highway-c2",
    "weights-highway-c1-case2", "weights-highway-c2-case2",
    "weights-highway-lqr-c1", "weights-highway-lqr-c2",
    "weights-bump-c1-rig", "weights-bump-c2-rig",
    "weights-bump-c1-case2-rig", "weights-bump-c2-case2-rig",
    "sensitivity-highway-c1", "sensitivity-highway-c2",
    "sensitivity-bump-c1-rig", "sensitivity-bump-c2-rig",
)


def _pc(n: float, ref: float | None) -> str:
    return "n/a" if ref is None or not math.isfinite(n) else f"{(1 - n / ref) * 100:+.2f} %"


def _col(table, name: str) -> np.ndarray:
    """A column of the table's rows as floats (NaN where absent or not a number)."""
    return np.array([float(v) if isinstance(v, (int, float)) and not isinstance(v, bool)
                     else math.nan for v in (r.get(name) for r in table.rows)])


def report(table) -> list[str]:
    """The numbers a study's README paragraph quotes, from its table.

    Curves over the cut-off: the best cut-off by rms body acceleration, and the best
    one inside the MG996R's speed (exact: the link's 3-sigma speed <= 6.16 rad/s; a
    run: ``link.within_limits``), each with its improvement over passive (PC, eq.
    3.67) and, for runs, the time at the SAVGS block's command speed cap. Carpets:
    the best cell, the passive level and how many cells beat it. Bands: the nominal
    value and the band's edges per group.
    """
    from savgs_rig.studies.plot.sweep import band_curve, series_groups

    lines = []
    plotted = table.plotted
    body = table.column("body_acc")
    active = ~table.is_passive()
    if table.band:
        for label, sel in series_groups(table):
            for q in ("body_acc", "tyre_defl"):
                x, nom, lo, hi = band_curve(table, sel & active, q)
                for xi, n, a, b in zip(x, nom, lo, hi, strict=True):
                    lines.append(f"  {label or ''} {plotted[0].name}={_x(plotted[0], xi)} "
                                 f"{q}: nominal {n:.4g}, band {a:.4g}..{b:.4g} "
                                 f"({(a / n - 1) * 100:+.2f} / {(b / n - 1) * 100:+.2f} %)")
            ref = table.passive_values("body_acc")[sel]
            nom = table.is_nominal()[sel]
            ok = np.isfinite(ref)
            if ok.any():
                lines.append(f"  passive body_acc: nominal {np.nanmedian(ref[nom & ok]):.4g}, "
                             f"band {ref[ok].min():.4g}..{ref[ok].max():.4g}")
            lines += _pc_band(table.subset(sel))
        return lines
    if len(plotted) == 1 or (len(plotted) == 2 and not plotted[1].numeric):
        for label, sel in series_groups(table):
            if not np.any(sel & active):
                continue  # the passive series: the reference below
            sub = table.subset(sel)
            own = table.exact or np.any(sel & ~active)  # as plot.sweep.curves_figure
            ref, _ = (sub if own else table).passive_level("body_acc")
            b = sub.column("body_acc")
            x = np.array([float(r.get(f"param.{plotted[0].name}")) for r in sub.rows])
            if table.exact:
                inside = _col(sub, "exact.link_speed_peak") <= MG996R_SPEED
                extra = _col(sub, "exact.link_speed_peak")
                what = "link speed 3-sigma [rad/s]"
                within = "inside the MG996R's speed"
            else:
                extra = _col(sub, "link.time_at_command_speed_limit_s")
                inside = extra <= CAP_SHARE * _col(sub, "duration_s")
                what = "time at the command speed cap [s]"
                within = f"with the command at its cap under {CAP_SHARE:.0%} of the run"
            fin = np.isfinite(b)
            if not fin.any():
                lines.append(f"  {label or ''}: no solved point")
                continue
            i = int(np.nanargmin(np.where(fin, b, np.inf)))
            lines.append(f"  {label or ''} best: f_c {x[i]:.3g} Hz, body_acc {b[i]:.4g} "
                         f"({_pc(b[i], ref)}), {what} {extra[i]:.3g}")
            ins = fin & inside
            if ins.any():
                j = int(np.nanargmin(np.where(ins, b, np.inf)))
                lines.append(f"  {label or ''} best {within}: f_c {x[j]:.3g} "
                             f"Hz, body_acc {b[j]:.4g} ({_pc(b[j], ref)}), {what} "
                             f"{extra[j]:.3g}")
            for k in range(len(x)):
                lines.append(f"    f_c {x[k]:8.3g}  body_acc {b[k]:.4g} ({_pc(b[k], ref)})"
                             f"  {what} {extra[k]:.3g}")
        return lines
    ref, note = table.passive_level("body_acc")
    fin = np.isfinite(body)
    n_ok = int(fin.sum())
    if n_ok:
        i = int(np.nanargmin(np.where(fin, body, np.inf)))
        params = ", ".join(f"{a.name}={table.rows[i].get(f'param.{a.name}')}"
                           for a in plotted)
        lines.append(f"  best cell: {params}: body_acc {body[i]:.4g} ({_pc(body[i], ref)})")
        if ref is not None:
            lines.append(f"  passive {ref:.4g} ({note}); cells better than passive: "
                         f"{int((body[fin] < ref).sum())} of {n_ok}; worst "
                         f"{np.nanmax(body):.4g} ({_pc(np.nanmax(body), ref)})")
    lines.append(f"  solved {n_ok} of {len(body)}")
    if table.exact:
        feas = np.array([r.get("exact.feasible") is True for r in table.rows])
        lines.append(f"  feasible (exact judge) {int(feas.sum())} of {len(body)}")
        if feas.any():
            j = int(np.nanargmin(np.where(feas & fin, body, np.inf)))
            lines.append(f"  best feasible: {_pc(body[j], ref)}")
    return lines


def _pc_band(table) -> list[str]:
    """Each strut's active improvement over its own passive (PC, eq. 3.67): nominal and
    range over the band. Exact rows carry it (``exact.pc_body_acc``); simulated rows are
    paired with the passive row of the same band values."""
    from savgs_rig.studies.plot.sweep import band_curve

    nominal = table.is_nominal()
    if table.exact:
        pc = _col(table, "exact.pc_body_acc")
        by_x: dict = {}
        x, _, _, _ = band_curve(table, np.ones(len(table.rows), dtype=bool), "body_acc")
        xs = [r.get(f"param.{table.plotted[0].name}") for r in table.rows]
        for xi, p, n in zip(xs, pc, nominal, strict=True):
            g = by_x.setdefault(xi, [math.nan, []])
            g[1].append(p)
            if n:
                g[0] = p
        return [f"    PC body_acc at {table.plotted[0].name}={k:.3g}: nominal {g[0]:+.2f} %, "
                f"band {min(g[1]):+.2f}..{max(g[1]):+.2f} %" for k, g in by_x.items()]
    band_key = [tuple(str(r.get(f"param.{b}")) for b in table.band) for r in table.rows]
    body = table.column("body_acc")
    passive = table.is_passive()
    ref = {k: v for k, v, p in zip(band_key, body, passive, strict=True) if p}
    pcs = [(1 - v / ref[k]) * 100 for k, v, p in zip(band_key, body, passive, strict=True)
           if not p and k in ref]
    nom = [(1 - v / ref[k]) * 100 for k, v, p, n in
           zip(band_key, body, passive, nominal, strict=True) if not p and n and k in ref]
    if not pcs:
        return []
    return [f"    PC body_acc (each strut against its own passive): nominal "
            f"{nom[0] if nom else math.nan:+.2f} %, band {min(pcs):+.2f}..{max(pcs):+.2f} %"]


def _x(axis, v) -> str:
    return f"{v:.3g}" if axis.numeric else str(axis.values[int(v)])


def main() -> None:
    from savgs_rig.studies.plot.command import folder_figures, png_bytes
    from savgs_rig.studies.plot.table import read_sweep_table
    from savgs_rig.studies.sweep.engine import run_sweep_file
    from savgs_rig.studies.sweep.sweep_file import read_sweep_file

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", help="keep each sweep's folder as DIR/<name> (default: "
                    "a temporary folder)")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes for the simulated sweeps (default: the cores)")
    ap.add_argument("--only", nargs="+", choices=STUDIES, help="these studies only")
    ap.add_argument("--dpi", type=int, default=DEFAULT_DPI)
    ap.add_argument("--no-figures", action="store_true",
                    help="run and report, write nothing into docs/figures")
    args = ap.parse_args()
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(args.keep) if args.keep else Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        if not args.no_figures:
            FIGURES.mkdir(parents=True, exist_ok=True)
        for name in args.only or STUDIES:
            path = SWEEPS / f"{name}.yaml"
            sf, _ = read_sweep_file(path)
            t0 = time.perf_counter()
            m = run_sweep_file(path, out=root / name, progress=False, plots=False,
                               workers=None if sf.method == "exact" else args.workers)
            wall = time.perf_counter() - t0
            table = read_sweep_table(root / name)
            print(f"{name}: {m['points']} points, {m['computed']} computed, {m['cached']} "
                  f"cached, {m['failed']} failed; {wall:.1f} s")
            for line in report(table):
                print(line)
            if args.no_figures:
                continue
            figs, note = folder_figures(root / name)
            main_fig = [n for n in figs if n != "constraints.png"]
            if not main_fig:
                print(f"  no figure: {note}")
                continue
            target = FIGURES / f"{name}.png"
            target.write_bytes(png_bytes(figs[main_fig[0]], dpi=args.dpi))
            print(f"  wrote {target.relative_to(ROOT)} ({target.stat().st_size // 1024} kB)")
    print(f"all: {time.perf_counter() - t_all:.1f} s")


if __name__ == "__main__":
    main()
