"""The weight carpet: designs over two of (r1, r2, r3) at a fixed third."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from savgs_rig.errors import SweepError
from savgs_rig.model import linear_model as lmod
from savgs_rig.studies.sweep.designs import design_gains
from savgs_rig.studies.sweep.judge import design_stats, judge, other_passive, passive_stats
from savgs_rig.studies.sweep.outputs import write_outputs
from savgs_rig.studies.sweep.settings import (
    DEFAULT_CARPETS,
    WEIGHT_NAMES,
    SweepContext,
    checked_axis,
    sweep_context,
)
from savgs_rig.studies.sweep.tables import (
    best_point,
    column_units,
    result_header,
    table_columns,
    table_rows,
)


def sweep_weights(scn, *, x_axis: str | None = None, x_values=None, y_axis: str | None = None,
                  y_values=None, fixed_value: float | None = None, design: str | None = None,
                  out_dir: str | Path | None = None, plots: bool = True) -> dict:
    """Carpet of LQR designs over two weights at a fixed third.

    Parameters
    ----------
    scn : scenario.Scenario
        Configuration, road (highway or bump), cut-off, regularisation, link range.
    x_axis, y_axis : {"r1", "r2", "r3"}, optional
        The swept weights; default (r2, r3) on the highway, (r1, r3) on the bump.
    x_values, y_values : array_like or str, optional
        Their values (> 0; a string as :func:`parse_values`); default
        :data:`DEFAULT_CARPETS`.
    fixed_value : float, optional
        The third weight; default 1 (SPEC section 7: r1 = 1 on the highway,
        r2 = 1 on the bump), or the scenario's own value if the axes differ
        from the defaults.
    design : {"lqr", "lqr_filter_aware"}, optional
        Default the scenario's controller type (``lqr`` if passive).
    out_dir : path, optional
        Write sweep.json, sweep.csv, carpet.png and tradeoff.png there.
    plots : bool
        Write the PNGs too.

    Returns
    -------
    dict
        The header (scenario, road, design, limits), ``grid`` (axes), ``passive``,
        ``points`` (one row per design, x-major), ``best_feasible``,
        ``best_stable``, ``scenario_design`` and ``wall_s``.
    """
    t0 = time.perf_counter()
    ctx = sweep_context(scn, design)
    x_axis, xv, y_axis, yv, fixed, fixed_value, W = _grid(ctx, x_axis, x_values, y_axis,
                                                          y_values, fixed_value)
    lm = lmod.build_linear_model(ctx.cfg, k_eq_form=ctx.scn.k_eq_form)
    Kz, solved = design_gains(ctx, lm, W, ctx.cutoff_hz, lm.gamma)
    st = design_stats(ctx, lm, Kz, solved, ctx.cutoff_hz, lm.gamma)
    passive = passive_stats(ctx, lm)
    other = other_passive(ctx)
    judged = judge(ctx, st, passive, other)
    cols = table_columns(ctx, st, judged)
    data = {**st, **judged}
    points = table_rows(cols, {"r1": W[:, 0], "r2": W[:, 1], "r3": W[:, 2], "solved": solved},
                        data, W.shape[0])
    res = result_header(ctx, "weights")
    res.update({
        "gamma_m_per_rad": lm.gamma,
        "grid": {"x_axis": x_axis, "x_values": xv.tolist(), "y_axis": y_axis,
                 "y_values": yv.tolist(), "fixed": fixed, "fixed_value": fixed_value,
                 "order": "x-major: point i*len(y)+j has x_values[i], y_values[j]"},
        "passive": passive,
        **({f"passive_{ctx.other_config}": other} if ctx.other_config else {}),
        "units": column_units(ctx),
        "counts": {"points": len(points), "solved": int(solved.sum()),
                   "stable": int(np.sum(st["stable"])),
                   "over_speed": int(np.sum(judged["over_speed"])),
                   "feasible": int(np.sum(judged["feasible"]))},
        "best_feasible": best_point(points, "feasible"),
        "best_stable": best_point(points, "stable"),
        "scenario_design": _scenario_point(ctx, lm, passive, other),
        "points": points,
        "columns": ["r1", "r2", "r3", "solved", *cols],
    })
    res["wall_s"] = time.perf_counter() - t0
    if out_dir is not None:
        write_outputs(res, out_dir, plots=plots)
    return res


def _grid(ctx: SweepContext, x_axis: str | None, x_values, y_axis: str | None, y_values,
          fixed_value: float | None):
    """The carpet's axes, checked, and its weights W (nx * ny, 3), x-major.

    Returns (x_axis, x values, y_axis, y values, the fixed weight's name, its value, W).
    """
    dflt = DEFAULT_CARPETS[ctx.road_type]
    x_axis = dflt["x"][0] if x_axis is None else x_axis
    y_axis = dflt["y"][0] if y_axis is None else y_axis
    for name, v in (("x_axis", x_axis), ("y_axis", y_axis)):
        if v not in WEIGHT_NAMES:
            raise SweepError(f"{name}: unknown weight {v!r}; valid: {', '.join(WEIGHT_NAMES)}")
    if x_axis == y_axis:
        raise SweepError(f"y_axis: must differ from x_axis, both are {x_axis!r}")
    fixed = next(w for w in WEIGHT_NAMES if w not in (x_axis, y_axis))

    def axis_default(name):
        for key in ("x", "y"):
            if dflt[key][0] == name:
                _, lo, hi, n = dflt[key]
                return np.logspace(math.log10(lo), math.log10(hi), n)
        return np.logspace(-2, 12, 29)

    xv = axis_default(x_axis) if x_values is None else \
        checked_axis(x_values, "x_values", positive=True)
    yv = axis_default(y_axis) if y_values is None else \
        checked_axis(y_values, "y_values", positive=True)
    if fixed_value is None:
        fixed_value = dflt["fixed"][1] if fixed == dflt["fixed"][0] else \
            ctx.weights[WEIGHT_NAMES.index(fixed)]
    fixed_value = float(fixed_value)
    if not (math.isfinite(fixed_value) and fixed_value >= 0):
        raise SweepError(f"fixed_value: {fixed} must be finite and >= 0, found {fixed_value}")
    nx, ny = xv.size, yv.size
    W = np.empty((nx * ny, 3))
    W[:, WEIGHT_NAMES.index(x_axis)] = np.repeat(xv, ny)
    W[:, WEIGHT_NAMES.index(y_axis)] = np.tile(yv, nx)
    W[:, WEIGHT_NAMES.index(fixed)] = fixed_value
    return x_axis, xv, y_axis, yv, fixed, fixed_value, W


def _scenario_point(ctx: SweepContext, lm, passive, other) -> dict | None:
    """The scenario's own design at its weights (None when passive or not designable)."""
    if ctx.scn.controller.type == "passive":
        return None
    W = np.array([ctx.weights], dtype=float)
    Kz, ok = design_gains(ctx, lm, W, ctx.cutoff_hz, lm.gamma)
    if not ok[0]:
        return None
    st = design_stats(ctx, lm, Kz, ok, ctx.cutoff_hz, lm.gamma)
    judged = judge(ctx, st, passive, other)
    cols = table_columns(ctx, st, judged)
    return table_rows(cols, {"r1": W[:, 0], "r2": W[:, 1], "r3": W[:, 2]}, {**st, **judged}, 1)[0]
