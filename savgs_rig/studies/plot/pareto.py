"""``pareto.png``: comfort improvement against the link actuator's speed limit.

Drawn from pareto.json's content (``studies.pareto.run_pareto``): one line per design
over the speed limit (log axis), the simulated designs' and the bound's min-max over
the seeds as error bars around their mean; the upper bound (``bound``, not a design) as
a solid black line at every limit, filled markers where certified (its plan keeps the
link's limits), hollow where not, and the best feasible plan found
(``bound_feasible_plan``) as a dashed line with its min-max; an exact-statistics design's infeasible
rows (the best design that breaks a rule, e.g. the plant LQR's link walking out of its
range) as hollow markers on a dotted line; the real actuators' no-load speeds as
vertical lines; the thesis's claim (no link speed given) as a star at the lowest limit
where a feasible causal design reaches it, else where the bound does, else hollow at the
right edge.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

_STYLE = {"lqr": ("tab:gray", "s"), "lqr_filter_aware": ("tab:blue", "o"),
          "mpc": ("tab:orange", "v"), "mpc_preview_0.1s": ("tab:olive", "^"),
          "mpc_preview_0.25s": ("tab:green", "^"), "mpc_preview_0.5s": ("tab:cyan", "^"),
          "bound": ("black", "D"), "bound_feasible_plan": ("black", "d")}
_ACTUATOR_LABELS = {"mg996r": "MG996R 4.8 V", "dc_thesis": "DC motor (thesis set)",
                    "dc_datasheet": "DC motor (datasheet set)"}


def pareto_figure(r: dict) -> Figure:
    """The figure of one pareto result (see the module notes)."""
    fig = Figure(figsize=(13.0, 6.5))
    ax = fig.add_subplot(1, 1, 1)
    designs = list(dict.fromkeys(row["design"] for row in r["rows"]))
    for d in designs:
        rows = sorted((x for x in r["rows"] if x["design"] == d),
                      key=lambda x: x["speed_limit_rad_s"])
        color, marker = _STYLE.get(d, ("tab:purple", "x"))
        x = np.array([q["speed_limit_rad_s"] for q in rows])
        y = np.array([np.nan if q.get("body_acc_pct") is None else q["body_acc_pct"]
                      for q in rows])
        ok = np.array([bool(q.get("feasible")) for q in rows])
        method = rows[0]["method"]
        if d in ("bound", "bound_feasible_plan"):
            _bound_line(ax, d, rows, x, y)
            continue
        yf = np.where(ok, y, np.nan)
        if method == "exact":
            ax.plot(x, yf, color=color, lw=1.8, label=f"{d} (exact, feasible)")
            if np.any(~ok & np.isfinite(y)):
                ax.plot(x, np.where(ok, np.nan, y), color=color, ls=":", lw=1.2,
                        marker=marker, mfc="none", ms=4,
                        label=f"{d}: infeasible (best breaking a rule)")
            continue
        lo = np.array([q.get("body_acc_pct_min", np.nan) or np.nan for q in rows])
        hi = np.array([q.get("body_acc_pct_max", np.nan) or np.nan for q in rows])
        err = np.vstack([yf - np.where(ok, lo, np.nan), np.where(ok, hi, np.nan) - yf])
        ax.errorbar(x, yf, yerr=err, color=color, marker=marker, ms=5, capsize=3, lw=1.4,
                    label=f"{d} ({method}, mean and min-max of seeds)")
        if np.any(~ok & np.isfinite(y)):
            ax.plot(x[~ok], y[~ok], ls="none", marker=marker, mfc="none", color=color)
    for name, lim in r["actuator_limits_rad_s"].items():
        ax.axvline(lim, color="tab:red", ls="--", lw=1.0)
        ax.text(lim * 1.04, 0.98, f"{_ACTUATOR_LABELS.get(name, name)}\n{lim:.3g} rad/s",
                transform=ax.get_xaxis_transform(), va="top", fontsize=8, color="tab:red")
    _claims(ax, r)
    ax.set_xscale("log")
    ax.set_xlim(0.8, 1300.0)
    ax.set_xlabel("link actuator's speed limit [rad/s] (ideal link)")
    ax.set_ylabel("body acceleration rms improvement over passive [%]")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"{r['scenario']['name']} ({r['configuration']}): comfort against link speed, "
                 "tyre not worse than passive, link inside its range", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.subplots_adjust(left=0.06, right=0.66, top=0.93, bottom=0.09)
    return fig


def _bound_line(ax, d: str, rows: list[dict], x, y) -> None:
    """The upper bound (solid; filled where certified on every seed) or the feasible plan
    (dashed; filled where feasible), with the seeds' min-max, at every limit computed."""
    color, marker = _STYLE[d]
    lo = np.array([q.get("body_acc_pct_min", np.nan) or np.nan for q in rows])
    hi = np.array([q.get("body_acc_pct_max", np.nan) or np.nan for q in rows])
    if d == "bound":
        full = np.array([bool(q.get("certified")) for q in rows])
        label = ("bound, upper (limits relaxed over the range;\n"
                 "filled: certified, its plan keeps them), seeds' min-max")
        ls = "-"
    else:
        full = np.array([bool(q.get("feasible")) for q in rows])
        label = ("bound, best feasible plan found (road known;\n"
                 "hollow: tyre or link breaks a rule), seeds' min-max")
        ls = "--"
    ax.errorbar(x, y, yerr=np.vstack([y - lo, hi - y]), color=color, ls=ls, lw=1.4,
                capsize=3, marker="none", label=label)
    ax.plot(x[full], y[full], ls="none", marker=marker, ms=5, color=color)
    ax.plot(x[~full], y[~full], ls="none", marker=marker, ms=5, mfc="white", color=color)


def _claims(ax, r: dict) -> None:
    claim = r.get("thesis_claim_body_acc_pct")
    if claim is None:
        return
    hit = r.get("thesis_claim_reached_causal") or r.get("thesis_claim_reached")
    if hit is not None:
        ax.plot([hit["speed_limit_rad_s"]], [claim], marker="*", ms=16, color="gold",
                mec="black", ls="none", zorder=5,
                label=f"thesis {r['configuration']} {claim:+.2f} % (no speed given)\n"
                      f"at the limit where {hit['design']} first reaches it")
    else:
        ax.plot([1000.0], [claim], marker="*", ms=16, mfc="none", mec="black", ls="none",
                label=f"thesis {r['configuration']} {claim:+.2f} %: no feasible design "
                      "reaches it up to 1000 rad/s")
