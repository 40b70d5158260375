"""The PNG plots of a sweep (matplotlib, Agg): carpet, trade-off, bandwidth, geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

PLOT_FILES = {"weights": ["carpet.png", "tradeoff.png"], "bandwidth": ["bandwidth.png"],
              "geometry": ["geometry.png"]}


def write_plots(result: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        {"weights": _plot_weights, "bandwidth": _plot_bandwidth,
         "geometry": _plot_geometry}[result["kind"]](result, out, plt)
    finally:
        plt.close("all")


def _column(points: list[dict], key: str) -> np.ndarray:
    return np.array([np.nan if p.get(key) is None else float(p[key]) for p in points])


def _title(result: dict) -> str:
    s = result["scenario"]
    fc = "" if result["kind"] == "bandwidth" else f", f_c {result['cutoff_hz']:g} Hz"
    return f"{s['name']} ({s['configuration']}), {result['road']['type']}, {result['design']}{fc}"


def _robust_limit(z: np.ndarray) -> float:
    """Symmetric colour/axis limit: the 98th percentile of |z| (a few wild designs
    near the stability edge would otherwise wash the scale out)."""
    fin = np.abs(z[np.isfinite(z)])
    return max(float(np.percentile(fin, 98)) * 1.05 if fin.size else 1.0, 1e-3)


_CATEGORY_LABELS = ("unstable / no design", "link over speed or torque", "link out of range",
                    "travel or tyre worse", "feasible")


def _categories(points: list[dict]) -> np.ndarray:
    """Why each design is (in)feasible, first reason of :data:`_CATEGORY_LABELS`."""
    out = np.empty(len(points))
    for i, p in enumerate(points):
        if not p.get("stable"):
            out[i] = 0
        elif p.get("over_speed") or p.get("over_torque"):
            out[i] = 1
        elif not p.get("link_in_range"):
            out[i] = 2
        elif not p.get("feasible"):
            out[i] = 3
        else:
            out[i] = 4
    return out


def _plot_weights(result: dict, out: Path, plt) -> None:
    """carpet.png (PC maps, link speed, feasibility) and tradeoff.png."""
    _plot_carpet(result, out, plt)
    _plot_tradeoff(result, out, plt)


def _plot_carpet(result: dict, out: Path, plt) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm, TwoSlopeNorm

    from savgs_rig.studies.plot.sweep import cell_edges

    g = result["grid"]
    x, y = np.array(g["x_values"]), np.array(g["y_values"])
    # each weight's cell centred on it on the log axes (edges at geometric means)
    ex, ey = cell_edges(x, log=True), cell_edges(y, log=True)
    pts = result["points"]
    shape = (x.size, y.size)

    def grid(key):
        return _column(pts, key).reshape(shape).T  # rows: y, columns: x

    vmax_speed = result["limits"]["max_link_speed_rad_per_s"]
    best, scen = result.get("best_feasible"), result.get("scenario_design")

    def marks(ax):
        if best is not None:
            ax.plot(best[g["x_axis"]], best[g["y_axis"]], "*", ms=14, mfc="gold", mec="k",
                    label="best feasible")
        # The designs depend on the weights' ratios only (one common factor leaves K
        # unchanged), so the scenario's design sits on this plane scaled to the fixed
        # weight -- unless explicit link-stroke or command weights break the scaling.
        invariant = result["link_stroke_weight"] is None and result["command_weight"] is None
        if scen is not None and scen[g["fixed"]] and (invariant or result["design"] == "lqr"):
            sx = scen[g["x_axis"]] * g["fixed_value"] / scen[g["fixed"]]
            sy = scen[g["y_axis"]] * g["fixed_value"] / scen[g["fixed"]]
            if x.min() <= sx <= x.max() and y.min() <= sy <= y.max():
                ax.plot(sx, sy, "X", ms=10, mfc="w", mec="k", label="scenario (scaled)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(ex.min(), ex.max())     # the cells' edges (a contour pulls them in)
        ax.set_ylim(ey.min(), ey.max())
        ax.set_xlabel(f"{g['x_axis']}")
        ax.set_ylabel(f"{g['y_axis']}")

    # Fixed margins: constrained_layout costs seconds on log axes.
    fig, axs = plt.subplots(2, 2, figsize=(12, 9.5))
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.07, top=0.92, wspace=0.25, hspace=0.3)
    for ax, key, label in ((axs[0, 0], "pc_body_acc", "PC body acceleration [%]"),
                           (axs[0, 1], "pc_tyre_defl", "PC tyre deflection [%]")):
        z = grid(key)
        lim = _robust_limit(z)
        m = ax.pcolormesh(ex, ey, z, shading="flat", cmap="RdBu",
                          norm=TwoSlopeNorm(0.0, -lim, lim))
        fig.colorbar(m, ax=ax, label=label)
        ax.set_title(label + " vs passive")
        marks(ax)
    ax = axs[1, 0]
    z = grid("link_speed_peak")
    fin = z[np.isfinite(z) & (z > 0)]
    if fin.size:
        m = ax.pcolormesh(ex, ey, z, shading="flat", cmap="viridis",
                          norm=LogNorm(max(fin.min(), 1e-6), fin.max()))
        fig.colorbar(m, ax=ax, label="link speed peak [rad/s]")
        if fin.min() < vmax_speed < fin.max():
            ax.contour(x, y, z, levels=[vmax_speed], colors="r", linewidths=2)
    ax.set_title(f"link speed peak (red: MG996R {vmax_speed:.2f} rad/s)")
    marks(ax)
    ax = axs[1, 1]
    cat = _categories(pts).reshape(shape).T
    colours = ["0.25", "tab:red", "tab:purple", "tab:orange", "tab:green"]
    ax.pcolormesh(ex, ey, cat, shading="flat", cmap=ListedColormap(colours),
                  norm=BoundaryNorm(np.arange(-0.5, 5.0), 5))
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(color=c, label=t) for c, t in zip(colours, _CATEGORY_LABELS,
                                                               strict=True)],
              loc="lower left", fontsize=8)
    ax.set_title("feasibility")
    marks(ax)
    fig.suptitle(f"weight carpet, {g['fixed']} = {g['fixed_value']:g}: {_title(result)}")
    fig.savefig(out / "carpet.png", dpi=90)


def _plot_tradeoff(result: dict, out: Path, plt) -> None:
    from matplotlib.colors import LogNorm

    pts = result["points"]
    vmax_speed = result["limits"]["max_link_speed_rad_per_s"]
    fig, ax = plt.subplots(figsize=(8, 6))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.1, top=0.92)
    pb, pt = _column(pts, "pc_body_acc"), _column(pts, "pc_tyre_defl")
    sp = _column(pts, "link_speed_peak")
    ok = np.isfinite(pb) & np.isfinite(pt) & np.isfinite(sp) & (sp > 0)
    if np.any(ok):
        lx, ly = _robust_limit(pt[ok]), _robust_limit(pb[ok])
        ax.set_xlim(-lx, lx)
        ax.set_ylim(-ly, ly)
        sc = ax.scatter(pt[ok], pb[ok], c=sp[ok], s=12, cmap="viridis",
                        norm=LogNorm(sp[ok].min(), max(sp[ok].max(), sp[ok].min() * 1.01)))
        fig.colorbar(sc, ax=ax, label="link speed peak [rad/s]")
        f = ok & (_column(pts, "feasible") > 0)
        ax.scatter(pt[f], pb[f], s=40, facecolors="none", edgecolors="r",
                   label=f"feasible (link <= {vmax_speed:.2f} rad/s, ...)")
        ax.legend(loc="lower left")
    ax.axhline(0, color="k", lw=0.8)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("PC tyre deflection (road holding) [%]")
    ax.set_ylabel("PC body acceleration (comfort) [%]")
    ax.set_title(f"comfort vs road holding vs link speed: {_title(result)}", fontsize=9)
    fig.savefig(out / "tradeoff.png", dpi=90)


def _plot_bandwidth(result: dict, out: Path, plt) -> None:
    pts = result["points"]
    fc = _column(pts, "cutoff_hz")
    fig, axs = plt.subplots(3, 1, figsize=(8, 10), sharex=True)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.06, top=0.95, hspace=0.12)
    ax = axs[0]
    for k, lab in (("pc_body_acc", "body acceleration"), ("pc_strut_defl", "strut deflection"),
                   ("pc_susp_defl", "body-to-wheel travel"), ("pc_tyre_defl", "tyre deflection")):
        v = _column(pts, k)
        if np.any(np.isfinite(v)):
            ax.plot(fc, v, "o-", ms=3, label=lab)
    ideal = result.get("ideal")
    if ideal and ideal.get("pc_body_acc") is not None:
        ax.axhline(ideal["pc_body_acc"], color="C0", ls=":", label="body acc., no filter")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("PC vs passive [%]")
    ax.legend(fontsize=8)
    ax = axs[1]
    ax.plot(fc, _column(pts, "link_speed_peak"), "o-", ms=3, label="link speed peak")
    ax.axhline(result["limits"]["max_link_speed_rad_per_s"], color="r", ls="--",
               label="MG996R no-load speed")
    ax.set_yscale("log")
    ax.set_ylabel("[rad/s]")
    ax.legend(fontsize=8)
    ax = axs[2]
    ax.plot(fc, _column(pts, "slowest_pole"), "o-", ms=3)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("slowest pole, real part [1/s]")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_xscale("log")
    ax.set_xlabel("filter cut-off f_c [Hz]")
    w = result["weights"]
    fig.suptitle(f"bandwidth, weights {w[0]:g}, {w[1]:g}, {w[2]:g}: {_title(result)}",
                 fontsize=9)
    fig.savefig(out / "bandwidth.png", dpi=90)


def _plot_geometry(result: dict, out: Path, plt) -> None:
    pts = result["points"]
    v = _column(pts, "value")
    unit = result["field_unit"]
    scale, label = (1e3, "mm") if unit == "m" else (180.0 / math.pi, "deg")
    xv = v * scale
    fig, axs = plt.subplots(2, 2, figsize=(12, 8.5), sharex=True)
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.08, top=0.93, wspace=0.22, hspace=0.15)
    ax = axs[0, 0]
    ax.plot(xv, _column(pts, "gamma") * 1e3, "o-", ms=3, label="Gamma [mm/rad]")
    ax.plot(xv, np.abs(_column(pts, "installation_ratio")) * 10, "s-", ms=3,
            label="|R| x 10")
    ax.legend(fontsize=8)
    ax.set_title("transmission")
    ax = axs[0, 1]
    ax.plot(xv, _column(pts, "k_eq"), "o-", ms=3, label="k_eq = k R^2 [N/m]")
    ax.plot(xv, _column(pts, "k_eq_full"), "--", label="k_eq, eq. 3.29 [N/m]")
    ax.plot(xv, _column(pts, "c_eq") * 10, "s-", ms=3, label="c_eq x 10 [N s/m]")
    ax.legend(fontsize=8)
    ax.set_title("equivalent strut")
    ax = axs[1, 0]
    for k, lab in (("pc_body_acc", "body acc., scenario weights"),
                   ("pc_tyre_defl", "tyre defl., scenario weights"),
                   ("best_feasible_pc_body_acc", "body acc., best feasible of the carpet")):
        c = _column(pts, k)
        if np.any(np.isfinite(c)):
            ax.plot(xv, c, "o-", ms=3, label=lab)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("PC vs passive of this geometry [%]")
    ax.legend(fontsize=8)
    ax = axs[1, 1]
    for k, lab in (("link_speed_peak", "scenario weights"),
                   ("best_stable_link_speed_peak", "most comfortable stable design")):
        c = _column(pts, k)
        if np.any(np.isfinite(c) & (c > 0)):
            ax.plot(xv, c, "o-", ms=3, label=lab)
            ax.set_yscale("log")
    ax.axhline(result["limits"]["max_link_speed_rad_per_s"], color="r", ls="--",
               label="MG996R no-load speed")
    ax.set_ylabel("link speed peak [rad/s]")
    ax.legend(fontsize=8)
    bad = [p["value"] * scale for p in pts if p.get("error")]
    for a in axs.ravel():
        a.axvline(result["table_value"] * scale, color="0.6", ls=":")
        for b in bad:
            a.axvline(b, color="r", alpha=0.25, lw=3)
    for a in axs[1]:
        a.set_xlabel(f"{result['field']} [{label}] (dotted: table value; red: error)")
    fig.suptitle(f"geometry sweep of {result['field']}: {_title(result)}", fontsize=9)
    fig.savefig(out / "geometry.png", dpi=90)
