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
* **3 axes or more**: no figure (a carpet takes two axes); :func:`sweep_figures`
  returns none and says why.

A categorical axis (``model``, ``configuration``, ``controller.type``) is drawn at
index positions with its values as tick labels; small carpets print each cell's value.
Failed points are blank (NaN).
"""

from __future__ import annotations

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
    out = np.full(pos.shape, -1)
    for i, p in enumerate(pos):
        if np.isfinite(p):
            j = int(np.argmin(np.abs(grid - p)))
            if abs(grid[j] - p) <= 1e-9 * max(abs(p), 1e-300):
                out[i] = j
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


def series_groups(table: SweepTable) -> list[tuple[str | None, np.ndarray]]:
    """The curves of a curves figure: (label, row mask) per value of the second plotted
    axis (a categorical series axis of a grid), or one unlabelled group of all rows."""
    plotted = table.plotted
    if len(plotted) < 2 or table.mode != "grid":
        return [(None, np.ones(len(table.rows), dtype=bool))]
    second = plotted[1]
    labels = [str(v) for v in table.params(second)]
    return [(f"{second.name} = {v}", np.array([lab == str(v) for lab in labels], dtype=bool))
            for v in second.values]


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
    colours = [f"C{i}" for i in range(len(groups))]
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
            _passive(ax, table.subset(sel) if own else table, q,
                     nominal[sel] if own else nominal, colour if label and own else "0.4")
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


def carpet_figure(table: SweepTable) -> Figure:
    """rms body acceleration and tyre deflection over two axes, the passive level marked."""
    ax_x, ax_y = table.plotted[0], table.plotted[1]
    gx, gy = _grid_values(ax_x), _grid_values(ax_y)
    ix = _index_on(gx, _positions(table, ax_x))
    iy = _index_on(gy, _positions(table, ax_y))
    fig = Figure(figsize=(12, 5.2))
    axs = fig.subplots(1, len(CARPET_METRICS))
    fig.subplots_adjust(left=0.11, right=0.97, bottom=0.14, top=0.88, wspace=0.45)
    for ax, q in zip(axs, CARPET_METRICS, strict=True):
        z = np.full((gy.size, gx.size), np.nan)
        v = table.column(q)
        ok = (ix >= 0) & (iy >= 0)
        z[iy[ok], ix[ok]] = v[ok]
        fin = z[np.isfinite(z)]
        m = ax.pcolormesh(gx, gy, np.ma.masked_invalid(z), shading="nearest", cmap="viridis")
        cb = fig.colorbar(m, ax=ax)
        cb.set_label(_label(q), fontsize=8)
        level, note = table.passive_level(q)
        if level is not None:
            cb.ax.axhline(level, color="k", ls="--", lw=1.5)
            if fin.size and fin.min() < level < fin.max() and gx.size > 1 and gy.size > 1:
                ax.contour(gx, gy, np.ma.masked_invalid(z), levels=[level], colors="k",
                           linestyles="--", linewidths=1.5)
            note = f"dashed: passive level {level:.4g} ({note})"
        if z.size <= _ANNOTATE_CELLS:
            for j in range(gy.size):
                for i in range(gx.size):
                    if np.isfinite(z[j, i]):
                        ax.text(gx[i], gy[j], f"{z[j, i]:.4g}", ha="center", va="center",
                                fontsize=7, color="w",
                                bbox={"fc": "k", "alpha": 0.4, "lw": 0})
        _set_axis(ax, ax_x, "x")
        _set_axis(ax, ax_y, "y")
        ax.set_title(f"{METRICS[q][2]}\n{note}", fontsize=8)
    fig.suptitle(f"{table.name}: carpet over {ax_x.name} x {ax_y.name}", fontsize=9)
    return fig


def constraints_figure(table: SweepTable) -> Figure:
    """rms y2 and y3 over the first axis (a curve per second-axis value), y_max dashed.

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
                    label=label if len(groups) <= 10 else None)
        if len(groups) > 10 and ax is axs[0]:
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
            ax.legend(fontsize=7, loc="best")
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
    """The figures a table gives, by file name, and a note when it gives none.

    The layout follows the plotted axes (all but the ``band`` axes): one axis (or
    ``mode: zip``), or a numeric axis and a categorical one (a grid), give curves
    (``bandwidth.png`` over the cut-off; with band axes ``sensitivity.png`` over any
    other axis; else ``curves.png``); two other axes a carpet (with band axes, of the
    nominal rows); three or more none.
    """
    plotted = table.plotted
    n = len(plotted)
    if n == 0:
        return {}, "the sweep has no axes: nothing to plot"
    if n >= 3 and table.mode == "grid":
        return {}, f"{n} axes: no plot (a carpet takes 2 axes; sweep 1 or 2 at a time)"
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
