"""Figures of a sweep's table: curves, carpets and constraint plots (the thesis's Ch. 4).

What a table gives (:func:`sweep_figures`):

* **1 axis** (or ``mode: zip``, drawn over its first axis): ``curves.png``, a curve
  per metric (rms body acceleration, y2, y3, link speed peak, rms link power, and for
  simulated rows the time at the SAVGS block's command speed cap) over
  the axis, the passive level a dashed grey line where the table gives one
  (:meth:`table.SweepTable.passive_level`), else a note; over
  ``controller.cutoff_hz`` the same figure is ``bandwidth.png`` (Figures 4.2, 4.19).
* **2 axes** (grid): ``carpet.png``, rms body acceleration and rms tyre deflection
  over both axes (pcolormesh, log axes where the values span decades; Figures
  4.3-4.4), the passive level a dashed black contour and a line on the colour bar,
  or the note "no passive point in this sweep".
* **1 or 2 axes**: ``constraints.png``, the rms of y2 and y3 over the first axis
  (one curve per value of the second), the allowed maximum y_max dashed and
  y_max/3 dotted (SPEC section 5: the thesis plots rms against y_max, its text
  states the 99.7 % rule rms <= y_max/3; Figures 4.5-4.8).
* **3 or 4 axes** (grid; :func:`panel_layout`): small multiples. ``carpet.png`` (rms
  body acceleration) and ``carpet_tyre_defl.png`` (rms tyre deflection): a carpet
  over the first two numeric axes (the first two axes if fewer are numeric) per value
  of the third axis (columns, wrapped into rows past 6) and of the fourth (rows), one
  shared colour scale, each panel titled with its fixed values and its passive level
  dashed (the panel's passive rows, else the sweep's single level; each level a line
  on the colour bar). More than :data:`MAX_PANEL_COLUMNS` x :data:`MAX_PANEL_ROWS`
  panels, or 5 axes: no carpet, and the note says why. One numeric axis and the rest
  categorical: curves (or ``bandwidth.png``) over the numeric axis, one curve per
  combination of the categorical values (at most :data:`MAX_SERIES`).
  ``constraints.png``: one curve per combination of the other axes' values over the
  first (at most :data:`MAX_SERIES`, else skipped with a note).

A categorical axis (``model``, ``configuration``, ``controller.type``) is drawn at
index positions with its values as tick labels; small carpets print each cell's value.
Failed points are blank (NaN).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from matplotlib.figure import Figure

from savgs_rig.studies.plot.table import METRICS, Axis, SweepTable

BANDWIDTH_AXIS = "controller.cutoff_hz"
CURVE_METRICS = ("body_acc", "susp_defl", "tyre_defl", "link_speed_peak", "link_power_rms",
                 "command_cap_s")
CARPET_METRICS = ("body_acc", "tyre_defl")
#: constraint quantity -> its allowed maximum.
CONSTRAINTS = {"susp_defl": "susp_defl_max", "tyre_defl": "tyre_defl_max"}
_ANNOTATE_CELLS = 64
#: Small multiples (3 or 4 axes): at most this many columns (the third axis's values)
#: and rows (the fourth axis's, or the third's wrapped) of carpets; more is refused.
MAX_PANEL_COLUMNS, MAX_PANEL_ROWS = 6, 4
#: The most curves (combinations of the series axes' values) a figure of 3+ axes draws.
MAX_SERIES = MAX_PANEL_COLUMNS * MAX_PANEL_ROWS
#: the rms tyre deflection's small multiples (``carpet.png`` holds the body acceleration's).
CARPET_TYRE_PNG = "carpet_tyre_defl.png"


def _positions(table: SweepTable, axis: Axis) -> np.ndarray:
    """Each row's coordinate on ``axis``: its value (numeric) or its index (categorical)."""
    vals = table.params(axis)
    if axis.numeric:
        return np.array([np.nan if v is None else float(v) for v in vals])
    labels = [str(v) for v in axis.values]
    return np.array([labels.index(str(v)) if str(v) in labels else np.nan for v in vals],
                    dtype=float)


def _grid_values(axis: Axis) -> np.ndarray:
    return np.asarray(axis.values, dtype=float) if axis.numeric else \
        np.arange(len(axis.values), dtype=float)


def _index_on(grid: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Index of each position in the axis grid (nearest; -1 if none within 1e-9 rel.)."""
    pos = np.asarray(pos, dtype=float)
    out = np.full(pos.shape, -1)
    fin = np.isfinite(pos)
    if grid.size == 0 or not np.any(fin):
        return out
    p = pos[fin]
    dist = np.abs(grid[None, :] - p[:, None])
    j = np.argmin(dist, axis=1)          # the first of equally near values, as argmin
    near = dist[np.arange(p.size), j] <= 1e-9 * np.maximum(np.abs(p), 1e-300)
    out[fin] = np.where(near, j, -1)
    return out


def _set_axis(ax, axis: Axis, which: str) -> None:
    label = {"x": ax.set_xlabel, "y": ax.set_ylabel}[which]
    label(axis.name)
    if axis.log:
        {"x": ax.set_xscale, "y": ax.set_yscale}[which]("log")
    if not axis.numeric:
        ticks = {"x": ax.set_xticks, "y": ax.set_yticks}[which]
        ticks(range(len(axis.values)), [str(v) for v in axis.values], fontsize=7,
              rotation=0 if which == "x" else 60)


def _label(quantity: str) -> str:
    _, _, label, unit = METRICS[quantity]
    return f"{label} [{unit}]"


def _note(ax, text: str) -> None:
    ax.text(0.02, 0.98, text, transform=ax.transAxes, va="top", ha="left", fontsize=7,
            bbox={"fc": "w", "ec": "0.7", "alpha": 0.85})


def _value_text(axis: Axis, v) -> str:
    return f"{v:.3g}" if axis.numeric else str(v)


def combinations(table: SweepTable, axes: tuple[Axis, ...]
                 ) -> list[tuple[str, np.ndarray, tuple[tuple[Axis, int], ...]]]:
    """(label, row mask, ((axis, value index), ...)) per combination of ``axes``' values
    that has rows, in sweep order (the last axis fastest)."""
    out = []
    on = [_index_on(_grid_values(a), _positions(table, a)) for a in axes]
    for idx in itertools.product(*(range(len(a.values)) for a in axes)):
        mask = np.ones(len(table.rows), dtype=bool)
        for where, j in zip(on, idx, strict=True):
            mask &= where == j
        if np.any(mask):
            label = ", ".join(f"{a.name} = {_value_text(a, a.values[j])}"
                              for a, j in zip(axes, idx, strict=True))
            out.append((label, mask, tuple(zip(axes, idx, strict=True))))
    return out


def series_groups(table: SweepTable) -> list[tuple[str | None, np.ndarray]]:
    """The curves of a curves figure: (label, row mask) per combination of the values
    of the plotted axes after the first (categorical series axes of a grid), or one
    unlabelled group of all rows."""
    plotted = table.plotted
    if len(plotted) < 2 or table.mode != "grid":
        return [(None, np.ones(len(table.rows), dtype=bool))]
    return [(label, mask) for label, mask, _ in combinations(table, plotted[1:])]


def _series_passive(table: SweepTable, label: str | None, sel: np.ndarray) -> np.ndarray:
    """The rows whose passive level a series without passive rows of its own is drawn
    against: the passive rows that share its values on every series axis but
    ``controller.type`` (all the passive rows when that is its only series axis)."""
    ref = table.is_passive()
    if label is None:
        return np.ones(len(table.rows), dtype=bool)
    for a in table.plotted[1:]:
        if a.name == "controller.type":
            continue
        mine = {str(v) for v, m in zip(table.params(a), sel, strict=True) if m}
        ref &= np.array([str(v) in mine for v in table.params(a)], dtype=bool)
    return ref if np.any(ref) else np.ones(len(table.rows), dtype=bool)


def band_curve(table: SweepTable, mask: np.ndarray, quantity: str
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A curve and its band over the first plotted axis: x, nominal, minimum, maximum.

    The rows in ``mask`` are grouped by the plotted axes' values; each group is one x
    (:meth:`SweepTable.band_of`: the nominal row's value and the minimum and maximum
    over the band axes). Sorted by x. Without band axes each row is its own group,
    and nominal = minimum = maximum = its value.
    """
    sub = table.subset(mask)
    xs = _positions(sub, table.plotted[0])
    if not table.band:
        y = sub.column(quantity)
        order = np.argsort(xs, kind="stable")
        order = order[np.isfinite(xs[order])]
        return xs[order], y[order], y[order], y[order]
    x_of = dict(zip(sub.group_keys(), xs, strict=True))
    items = sorted(((x_of[k], *b) for k, b in sub.band_of(sub.column(quantity)).items()
                    if np.isfinite(x_of[k])), key=lambda t: t[0])
    if not items:
        return (np.array([]),) * 4
    x, nom, lo, hi = (np.array(c, dtype=float) for c in zip(*items, strict=True))
    return x, nom, lo, hi


def _band_label(table: SweepTable) -> str:
    return "min-max over " + ", ".join(b.rsplit(".", 1)[-1] for b in table.band)


def curves_figure(table: SweepTable) -> Figure:
    """A curve per metric over the first plotted axis, the passive level dashed.

    A categorical second axis of a grid gives one curve per value (``series_groups``).
    With ``band`` axes, each curve is the nominal rows' value and a shaded band from
    the minimum to the maximum over the band axes (error bars on a categorical x);
    the passive level is the nominal passive's, its spread a grey band.
    """
    axis = table.plotted[0]
    groups = series_groups(table)
    shown = [q for q in CURVE_METRICS if np.any(np.isfinite(table.column(q)))]
    fig = Figure(figsize=(8, 2.3 * max(len(shown), 1) + 0.8))
    axs = fig.subplots(max(len(shown), 1), 1, sharex=True, squeeze=False)[:, 0]
    fig.subplots_adjust(left=0.13, right=0.97, bottom=0.08, top=0.93, hspace=0.15)
    active = ~table.is_passive()
    nominal = table.is_nominal() if table.band else np.ones(len(table.rows), dtype=bool)
    colours = [f"C{i}" for i in range(len(groups))] if len(groups) <= 10 else \
        [tuple(c) for c in _cmap(len(groups))]
    for ax, q in zip(axs, shown, strict=False):
        for (label, sel), colour in zip(groups, colours, strict=True):
            if not np.any(sel & active):
                continue  # a series of passive rows only: drawn as the passive level
            x, nom, lo, hi = band_curve(table, sel & active, q)
            name = "exact statistics" if table.exact else "active"
            name = f"{name}, {label}" if label else name
            ax.plot(x, nom, "o-", ms=3, color=colour, label=name)
            if table.band and x.size:
                if axis.numeric:
                    ax.fill_between(x, lo, hi, color=colour, alpha=0.25, lw=0,
                                    label=_band_label(table), gid="band")
                else:
                    ax.errorbar(x, nom, yerr=[np.abs(nom - lo), np.abs(hi - nom)], fmt="none",
                                ecolor=colour, capsize=4, gid="band")
            # The series' own passive (a configuration's; exact rows carry theirs in
            # their PC), else the sweep's (a controller.type series: the passive rows
            # are a series of their own).
            own = table.exact or np.any(sel & ~active)
            ref = sel if own else _series_passive(table, label, sel)
            matched = own or not np.all(ref | ~table.is_passive())
            _passive(ax, table.subset(ref), q, nominal[ref],
                     colour if label and matched else "0.4")
        handles = ax.get_legend_handles_labels()[0]
        if len(handles) > 1 or table.band:
            ax.legend(fontsize=6, loc="best")
        ax.set_ylabel(_label(q), fontsize=8)
        y = table.column(q)
        if q in ("link_speed_peak", "link_power_rms") and np.all(y[np.isfinite(y)] > 0):
            ax.set_yscale("log")
    _set_axis(axs[-1], axis, "x")
    kind = "bandwidth" if axis.name == BANDWIDTH_AXIS else "sweep"
    spread = f", band: {', '.join(table.band)}" if table.band else ""
    fig.suptitle(f"{table.name}: {kind} over {axis.name}{spread}", fontsize=9)
    return fig


def _passive(ax, table: SweepTable, q: str, nominal: np.ndarray, colour) -> None:
    """The passive level of ``table`` dashed (its nominal rows' with a band), its spread
    over the band axes a grey band, or a note where there is no single level."""
    level, note = table.subset(nominal).passive_level(q) if table.band \
        else table.passive_level(q)
    if level is not None:
        ax.axhline(level, color=colour, ls="--", label="passive")
        if table.band:
            ref = table.passive_values(q)
            ref = ref[np.isfinite(ref)]
            if ref.size and np.ptp(ref) > 0:
                ax.axhspan(ref.min(), ref.max(), color=colour, alpha=0.15, lw=0,
                           label="passive, " + _band_label(table), gid="passive band")
    elif not table.band and table.plotted[0].numeric \
            and np.any(np.isfinite(ref := table.passive_values(q))):
        # The passive moves along the axis (a geometry): each point's own, dashed (exact
        # rows: from their PC; simulated: the passive rows').
        xs = _positions(table, table.plotted[0])
        order = np.argsort(xs, kind="stable")
        order = order[np.isfinite(xs[order]) & np.isfinite(ref[order])]
        ax.plot(xs[order], ref[order], color=colour, ls="--", label="passive (each point's)")
    elif q in ("body_acc", "susp_defl", "tyre_defl"):
        _note(ax, note)


def _carpet_z(table: SweepTable, ax_x: Axis, ax_y: Axis, q: str
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid of ``q`` over two axes: x values, y values, z[y, x] (NaN: no row)."""
    gx, gy = _grid_values(ax_x), _grid_values(ax_y)
    ix = _index_on(gx, _positions(table, ax_x))
    iy = _index_on(gy, _positions(table, ax_y))
    z = np.full((gy.size, gx.size), np.nan)
    v = table.column(q)
    ok = (ix >= 0) & (iy >= 0)
    z[iy[ok], ix[ok]] = v[ok]
    return gx, gy, z


def cell_edges(centres, log: bool) -> np.ndarray:
    """The edges of carpet cells centred on ``centres`` (n + 1 values): midway between
    neighbours, the outer ones as far out again, in log10 space on a log axis (the
    geometric means there: arithmetic midpoints put the first edge of a grid spaced
    more than 3x apart below zero, off a log axis); a single value's cell spans
    +-0.5 (linear) or a decade (log)."""
    c = np.asarray(centres, dtype=float)
    t = np.log10(c) if log else c
    if t.size == 1:
        e = np.array([t[0] - 0.5, t[0] + 0.5])
    else:
        mid = 0.5 * (t[1:] + t[:-1])
        e = np.concatenate([[2 * t[0] - mid[0]], mid, [2 * t[-1] - mid[-1]]])
    return 10.0 ** e if log else e


def _draw_carpet(ax, gx, gy, z, level: float | None, *, norm=None, annotate: int,
                 fontsize: float = 7, log: tuple[bool, bool] = (False, False)):
    """One carpet panel: z over (gx, gy), each cell centred on its value
    (:func:`cell_edges`; ``log``: whether x and y are drawn on log axes), the passive
    ``level`` a dashed black contour where the panel crosses it; cell values printed
    when there are at most ``annotate`` cells. Returns the mesh."""
    fin = z[np.isfinite(z)]
    ex, ey = cell_edges(gx, log[0]), cell_edges(gy, log[1])
    m = ax.pcolormesh(ex, ey, np.ma.masked_invalid(z), shading="flat", cmap="viridis",
                      norm=norm)
    if level is not None and fin.size and fin.min() < level < fin.max() \
            and gx.size > 1 and gy.size > 1:
        ax.contour(gx, gy, np.ma.masked_invalid(z), levels=[level], colors="k",
                   linestyles="--", linewidths=1.5)
        # the contour sets the limits to the cell centres: back to the cells' edges
        ax.set_xlim(ex.min(), ex.max())
        ax.set_ylim(ey.min(), ey.max())
    if z.size <= annotate:
        for j in range(gy.size):
            for i in range(gx.size):
                if np.isfinite(z[j, i]):
                    ax.text(gx[i], gy[j], f"{z[j, i]:.4g}", ha="center", va="center",
                            fontsize=fontsize, color="w",
                            bbox={"fc": "k", "alpha": 0.4, "lw": 0})
    return m


def carpet_figure(table: SweepTable) -> Figure:
    """rms body acceleration and tyre deflection over two axes, the passive level marked."""
    ax_x, ax_y = table.plotted[0], table.plotted[1]
    fig = Figure(figsize=(12, 5.2))
    axs = fig.subplots(1, len(CARPET_METRICS))
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.14, top=0.88, wspace=0.45)
    for ax, q in zip(axs, CARPET_METRICS, strict=True):
        gx, gy, z = _carpet_z(table, ax_x, ax_y, q)
        level, note = table.passive_level(q)
        m = _draw_carpet(ax, gx, gy, z, level, annotate=_ANNOTATE_CELLS,
                         log=(ax_x.log, ax_y.log))
        cb = fig.colorbar(m, ax=ax)
        cb.set_label(_label(q), fontsize=8)
        if level is not None:
            cb.ax.axhline(level, color="k", ls="--", lw=1.5)
            note = f"dashed: passive level {level:.4g} ({note})"
        _set_axis(ax, ax_x, "x")
        _set_axis(ax, ax_y, "y")
        ax.set_title(f"{METRICS[q][2]}\n{note}", fontsize=8)
    fig.suptitle(f"{table.name}: carpet over {ax_x.name} x {ax_y.name}", fontsize=9)
    return fig


@dataclasses.dataclass(frozen=True)
class PanelLayout:
    """The small multiples of a 3- or 4-axis grid (:func:`panel_layout`).

    ``x``, ``y``: the carpet axes; ``panel_axes``: the axes fixed per panel (the third:
    columns, wrapped past :data:`MAX_PANEL_COLUMNS`; the fourth: rows); ``nrows`` x
    ``ncols`` the panel grid; ``panels``: each panel's fixed values as
    ((axis name, value), ...), row by row (fewer than nrows x ncols when wrapped).
    """

    x: Axis
    y: Axis
    panel_axes: tuple[Axis, ...]
    nrows: int
    ncols: int
    panels: tuple[tuple[tuple[str, object], ...], ...]

    def describe(self) -> str:
        """One line: the carpet axes and the panel grid."""
        fixed = " x ".join(f"{a.name} ({len(a.values)})" for a in self.panel_axes)
        return (f"{len(self.panels)} carpets of {self.x.name} x {self.y.name} in "
                f"{self.nrows} x {self.ncols} panels, one per {fixed}")


def panel_layout(table: SweepTable) -> tuple[PanelLayout | None, str | None]:
    """The small multiples of a grid of 3 or 4 plotted axes, or None and why not.

    The carpet axes are the first two numeric plotted axes (the first two plotted axes
    when fewer than two are numeric); the others, in sweep order, fix each panel: a
    third axis's values run along the columns (wrapped into rows past
    :data:`MAX_PANEL_COLUMNS`), a fourth's down the rows. Refused: 5 or more axes, more
    than :data:`MAX_PANEL_COLUMNS` x :data:`MAX_PANEL_ROWS` panels.
    """
    plotted = table.plotted
    numeric = [a for a in plotted if a.numeric]
    x, y = numeric[:2] if len(numeric) >= 2 else plotted[:2]
    rest = tuple(a for a in plotted if a.name not in (x.name, y.name))
    limit = f"{MAX_PANEL_COLUMNS} x {MAX_PANEL_ROWS}"
    if len(rest) > 2:
        return None, (f"{len(plotted)} axes: carpet skipped (small multiples take 2 carpet "
                      f"axes, a third for columns and a fourth for rows)")
    if len(rest) == 1:
        (c,) = rest
        n = len(c.values)
        if n > MAX_PANEL_COLUMNS * MAX_PANEL_ROWS:
            return None, (f"carpet skipped: {n} panels ({c.name}), more than {limit}")
        ncols = min(n, MAX_PANEL_COLUMNS)
        panels = tuple(((c.name, v),) for v in c.values)
        return PanelLayout(x, y, rest, math.ceil(n / ncols), ncols, panels), None
    c, r = rest
    if len(c.values) > MAX_PANEL_COLUMNS or len(r.values) > MAX_PANEL_ROWS:
        return None, (f"carpet skipped: {len(c.values)} x {len(r.values)} panels "
                      f"({c.name} x {r.name}), more than {limit}")
    panels = tuple(((c.name, vc), (r.name, vr)) for vr in r.values for vc in c.values)
    return PanelLayout(x, y, rest, len(r.values), len(c.values), panels), None


def _panel_masks(table: SweepTable, layout: PanelLayout) -> list[np.ndarray]:
    """Each panel's rows (its fixed values), in the order of ``layout.panels``."""
    on = [_index_on(_grid_values(a), _positions(table, a)) for a in layout.panel_axes]
    masks = []
    for fixed in layout.panels:
        mask = np.ones(len(table.rows), dtype=bool)
        for a, where, (_, v) in zip(layout.panel_axes, on, fixed, strict=True):
            mask &= where == list(a.values).index(v)
        masks.append(mask)
    return masks


def small_multiples_figure(table: SweepTable, layout: PanelLayout, q: str) -> Figure:
    """Carpets of ``q`` per panel of ``layout``, one shared colour scale.

    Each panel's passive level (dashed contour, and a line on the colour bar) is its
    own rows' (:meth:`SweepTable.passive_level`), else the sweep's single level, else
    none and the title says so.
    """
    from matplotlib.colors import Normalize

    width, height = max(2.9 * layout.ncols + 1.6, 7.5), 2.7 * layout.nrows + 1.4
    fig = Figure(figsize=(width, height))
    axs = fig.subplots(layout.nrows, layout.ncols, squeeze=False)
    # Fixed margins in inches (the titles of two lines, the suptitle of two).
    fig.subplots_adjust(left=0.75 / width, right=0.86, bottom=0.55 / height,
                        top=1.0 - 1.05 / height, wspace=0.4, hspace=0.75)
    subs = [table.subset(m) for m in _panel_masks(table, layout)]
    grids = [_carpet_z(sub, layout.x, layout.y, q) for sub in subs]
    fin = np.concatenate([z[np.isfinite(z)] for _, _, z in grids])
    norm = Normalize(fin.min(), fin.max()) if fin.size else Normalize(0.0, 1.0)
    whole, _ = table.passive_level(q)
    levels, mesh = [], None
    flat = axs.ravel()
    for k, (gx, gy, z) in enumerate(grids):
        ax = flat[k]
        level, _ = subs[k].passive_level(q)
        level = whole if level is None else level
        mesh = _draw_carpet(ax, gx, gy, z, level, norm=norm, annotate=16, fontsize=5,
                            log=(layout.x.log, layout.y.log))
        fixed = ", ".join(f"{n.rsplit('.', 1)[-1]} = {_value_text(a, v)}" for a, (n, v)
                          in zip(layout.panel_axes, layout.panels[k], strict=True))
        ax.set_title(fixed + ("\n" + (f"passive {level:.4g} (dashed)" if level is not None
                                       else "no passive level")), fontsize=7)
        if level is not None and level not in levels:
            levels.append(level)
        _set_axis(ax, layout.x, "x")
        _set_axis(ax, layout.y, "y")
        ax.tick_params(labelsize=6)
        ax.xaxis.label.set_fontsize(7)
        ax.yaxis.label.set_fontsize(7)
    for ax in flat[len(grids):]:
        ax.remove()
    cb = fig.colorbar(mesh, ax=list(flat[:len(grids)]), fraction=0.03, pad=0.03)
    cb.set_label(_label(q), fontsize=8)
    for level in levels:
        cb.ax.axhline(level, color="k", ls="--", lw=1.5)
    fig.suptitle(f"{table.name}: {METRICS[q][2]} over {layout.x.name} x {layout.y.name}\n"
                 f"per {' x '.join(a.name for a in layout.panel_axes)} (one colour scale; "
                 f"dashed: passive level)", fontsize=9)
    return fig


def constraints_figure(table: SweepTable) -> Figure:
    """rms y2 and y3 over the first axis (a curve per second-axis value, or per
    combination of the other axes' values for 3+ axes), y_max dashed.

    The dashed line of each panel is at the table's ``*_max`` column (the
    summary's ``constraints`` block: y2_max, y3_max of SPEC section 5), the dotted
    one at a third of it (the 99.7 % rule); a panel whose rows disagree on the
    limit (a ``configuration`` axis) draws no single limit and says so.
    """
    ax_x = table.plotted[0]
    x = _positions(table, ax_x)
    second = table.plotted[1] if len(table.plotted) > 1 and table.mode == "grid" else None
    groups: list[tuple[str | None, np.ndarray]]
    if second is None:
        groups = [(None, np.ones(len(table.rows), dtype=bool))]
    elif len(table.plotted) > 2:
        # 3+ axes: a curve per combination of the others (colours in sweep order).
        groups = [(label, mask) for label, mask, _ in combinations(table, table.plotted[1:])]
        second = None
    else:
        py = _positions(table, second)
        gy = _grid_values(second)
        iy = _index_on(gy, py)
        groups = [(f"{second.name} = {second.values[j]:.3g}" if second.numeric
                   else f"{second.name} = {second.values[j]}", iy == j)
                  for j in range(gy.size)]
    fig = Figure(figsize=(9, 7.5))
    axs = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(left=0.12, right=0.9 if len(groups) > 10 else 0.97, bottom=0.08,
                        top=0.93, hspace=0.12)
    for ax, (q, lim_q) in zip(axs, CONSTRAINTS.items(), strict=True):
        y = table.column(q)
        colours = [None] * len(groups) if len(groups) <= 10 else \
            [(*c[:3], 1.0) for c in _cmap(len(groups))]
        for (label, sel), c in zip(groups, colours, strict=True):
            s = np.flatnonzero(sel & np.isfinite(x))
            s = s[np.argsort(x[s], kind="stable")]
            ax.plot(x[s], y[s], "o-", ms=3, color=c,
                    label=label if len(groups) <= 10 or second is None else None)
        if len(groups) > 10 and ax is axs[0] and second is not None:
            _group_colourbar(fig, axs, second)
        lim = table.limit(lim_q)
        if lim is not None:
            ax.axhline(lim, color="r", ls="--", lw=1.5, label=f"{METRICS[lim_q][2]} "
                       f"{lim * 1e3:.4g} mm")
            ax.axhline(lim / 3.0, color="r", ls=":", lw=1.2, label="y_max / 3 (99.7 % rule)")
        else:
            _note(ax, "the rows' allowed maxima differ or are absent: no limit drawn")
        ax.set_ylabel(_label(q), fontsize=8)
        if np.all(y[np.isfinite(y)] > 0) and ax_x.log:
            ax.set_yscale("log")
        if ax.get_legend_handles_labels()[0]:
            many = len(groups) > 10
            ax.legend(fontsize=5 if many else 7, loc="best", ncol=2 if many else 1)
    _set_axis(axs[-1], ax_x, "x")
    fig.suptitle(f"{table.name}: constraints (dashed: allowed maximum)", fontsize=9)
    return fig


def _group_colourbar(fig, axs, axis: Axis) -> None:
    """A colour bar naming the second axis's value of each curve (too many for a legend)."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import LogNorm, Normalize

    v = _grid_values(axis)
    norm = LogNorm(v.min(), v.max()) if axis.log else Normalize(v.min(), v.max())
    # The curves take the colours in the axis's order (index), evenly spaced.
    sm = ScalarMappable(norm=Normalize(0, len(v) - 1), cmap="viridis")
    cb = fig.colorbar(sm, ax=list(axs), pad=0.02)
    ticks = np.unique(np.linspace(0, len(v) - 1, min(len(v), 6)).round().astype(int))
    cb.set_ticks(ticks, labels=[f"{v[t]:.3g}" for t in ticks])
    cb.set_label(axis.name + (" (log-spaced)" if isinstance(norm, LogNorm) else ""),
                 fontsize=8)


def _cmap(n: int):
    from matplotlib import colormaps

    return colormaps["viridis"](np.linspace(0.0, 1.0, n))


def sweep_figures(table: SweepTable) -> tuple[dict[str, Figure], str | None]:
    """The figures a table gives, by file name, and a note naming what it does not
    draw and why (None when it draws everything its layout gives).

    The layout follows the plotted axes (all but the ``band`` axes): one axis (or
    ``mode: zip``), or a numeric axis and a categorical one (a grid), give curves
    (``bandwidth.png`` over the cut-off; with band axes ``sensitivity.png`` over any
    other axis; else ``curves.png``); two other axes a carpet (with band axes, of the
    nominal rows); three or four small multiples, or curves per combination where only
    one axis is numeric (:func:`_many_axes_figures`); a layout over its panel or curve
    limit is skipped and the note says so.
    """
    plotted = table.plotted
    n = len(plotted)
    if n == 0:
        return {}, "the sweep has no axes: nothing to plot"
    if n >= 3 and table.mode == "grid":
        return _many_axes_figures(table)
    figs: dict[str, Figure] = {}
    series = n == 2 and plotted[0].numeric and not plotted[1].numeric
    if n == 1 or table.mode == "zip" or series:
        name = "bandwidth.png" if plotted[0].name == BANDWIDTH_AXIS else \
            "sensitivity.png" if table.band else "curves.png"
        figs[name] = curves_figure(table)
    else:
        figs["carpet.png"] = carpet_figure(table.subset(table.is_nominal()) if table.band
                                           else table)
    figs["constraints.png"] = constraints_figure(table.subset(table.is_nominal())
                                                 if table.band else table)
    return figs, None


def _reordered(table: SweepTable, first: tuple[Axis, ...]) -> SweepTable:
    """The table with the axes ``first`` moved to the front (in that order)."""
    names = [a.name for a in first]
    axes = (*first, *(a for a in table.axes if a.name not in names))
    return dataclasses.replace(table, axes=axes)


def _many_axes_figures(table: SweepTable) -> tuple[dict[str, Figure], str | None]:
    """The figures of a grid of 3 or more plotted axes (see :func:`sweep_figures`)."""
    plotted = table.plotted
    numeric = [a for a in plotted if a.numeric]
    notes: list[str] = []
    figs: dict[str, Figure] = {}
    if len(numeric) == 1:
        # One numeric axis, the others categorical: a curve per combination.
        t = _reordered(table, (numeric[0],))
        n_series = len(series_groups(t))
        if n_series > MAX_SERIES:
            return {}, (f"curves skipped: {n_series} combinations of "
                        f"{', '.join(a.name for a in t.plotted[1:])}, more than {MAX_SERIES}")
        name = "bandwidth.png" if numeric[0].name == BANDWIDTH_AXIS else \
            "sensitivity.png" if table.band else "curves.png"
        figs[name] = curves_figure(t)
    else:
        layout, note = panel_layout(table)
        if layout is None:
            # the carpet refused; constraints.png keeps its own limit (below)
            notes.append(note)
            t = table
        else:
            t = _reordered(table, (layout.x, layout.y, *layout.panel_axes))
            nominal = t.subset(t.is_nominal()) if t.band else t
            figs["carpet.png"] = small_multiples_figure(nominal, layout, "body_acc")
            figs[CARPET_TYRE_PNG] = small_multiples_figure(nominal, layout, "tyre_defl")
    n_curves = len(combinations(t, t.plotted[1:]))
    if n_curves > MAX_SERIES:
        notes.append(f"constraints.png skipped: {n_curves} curves (combinations of "
                     f"{', '.join(a.name for a in t.plotted[1:])}), more than {MAX_SERIES}")
    else:
        figs["constraints.png"] = constraints_figure(t.subset(t.is_nominal()) if t.band
                                                     else t)
    return figs, "; ".join(notes) or None
