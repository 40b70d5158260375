"""The SAVGS filter's cut-off f_c swept at the scenario's weights."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from savgs_rig.errors import SweepError
from savgs_rig.model import linear_model as lmod
from savgs_rig.signals import rms
from savgs_rig.studies.sweep.bump import bump_time
from savgs_rig.studies.sweep.designs import design_gains
from savgs_rig.studies.sweep.judge import design_stats, judge, other_passive, passive_stats
from savgs_rig.studies.sweep.outputs import write_outputs
from savgs_rig.studies.sweep.settings import (
    DEFAULT_CUTOFFS_HZ,
    DESIGNS,
    SweepContext,
    checked_axis,
    sweep_context,
)
from savgs_rig.studies.sweep.tables import (
    best_point,
    clean_value,
    column_units,
    result_header,
    table_columns,
    table_rows,
)


def sweep_bandwidth(scn, *, cutoffs_hz=None, design: str | None = None,
                    out_dir: str | Path | None = None, plots: bool = True) -> dict:
    """The SAVGS filter's cut-off f_c swept at the scenario's weights.

    Parameters
    ----------
    scn : scenario.Scenario
        An active controller (or pass ``design``); its weights are used.
    cutoffs_hz : array_like or str, optional
        Cut-offs f_c [Hz] (> 0); default 0.1..5 Hz, 25 log-spaced points.
    design : {"lqr", "lqr_filter_aware"}, optional
        Default the scenario's controller type. The plant LQR's gain does not
        depend on f_c; the filter-aware design is redone at every f_c.

    Returns
    -------
    dict
        Header, ``passive``, ``points`` (one per f_c: statistics, PC, link,
        ``poles`` as [re, im] pairs [1/s]), ``ideal`` (plant LQR only: the loop
        without the filter, the limit f_c -> inf) and ``wall_s``.
    """
    t0 = time.perf_counter()
    if design is None and scn.controller.type not in DESIGNS:
        raise SweepError(f"controller.type: a bandwidth sweep needs an active controller "
                         f"({', '.join(DESIGNS)}) or a design, found "
                         f"{scn.controller.type!r}")
    ctx = sweep_context(scn, design)
    fc = np.logspace(math.log10(DEFAULT_CUTOFFS_HZ[0]), math.log10(DEFAULT_CUTOFFS_HZ[1]),
                     DEFAULT_CUTOFFS_HZ[2]) if cutoffs_hz is None else \
        checked_axis(cutoffs_hz, "cutoffs_hz", positive=True)
    lm = lmod.build_linear_model(ctx.cfg, k_eq_form=scn.k_eq_form)
    W = np.repeat(np.array([ctx.weights], dtype=float), fc.size, axis=0)
    if ctx.design == "lqr":
        Kz, solved = design_gains(ctx, lm, W, fc[0], lm.gamma)
    else:
        Kz = np.full((fc.size, 7), np.nan)
        solved = np.zeros(fc.size, dtype=bool)
        for i, f in enumerate(fc):
            Kz[i:i + 1], solved[i:i + 1] = design_gains(ctx, lm, W[i:i + 1], float(f), lm.gamma)
    if not np.any(solved):
        raise SweepError(f"controller.weights: no {ctx.design} design exists for weights "
                         f"{ctx.weights} at any cut-off")
    st = design_stats(ctx, lm, Kz, solved, fc, lm.gamma)
    passive = passive_stats(ctx, lm)
    other = other_passive(ctx)
    judged = judge(ctx, st, passive, other)
    cols = table_columns(ctx, st, judged)
    points = table_rows(cols, {"cutoff_hz": fc, "solved": solved}, {**st, **judged}, fc.size)
    for i, p in enumerate(points):
        loop = _loop_system(ctx, lm, Kz[i], float(fc[i])) if solved[i] else None
        p["poles"] = None if loop is None else [[float(z.real), float(z.imag)]
                                                for z in lmod.loop_poles(loop)]
    res = result_header(ctx, "bandwidth")
    res.update({"weights": list(ctx.weights), "gamma_m_per_rad": lm.gamma,
                "cutoffs_hz": fc.tolist(), "passive": passive,
                "units": column_units(ctx),
                **({f"passive_{ctx.other_config}": other} if ctx.other_config else {}),
                "ideal": _ideal(ctx, lm, Kz[0] * lm.gamma, passive)
                if ctx.design == "lqr" and solved[0] else None,
                "best_feasible": best_point(points, "feasible"), "points": points,
                "columns": ["cutoff_hz", "solved", *cols]})
    res["wall_s"] = time.perf_counter() - t0
    if out_dir is not None:
        write_outputs(res, out_dir, plots=plots)
    return res


def _loop_system(ctx: SweepContext, lm, kz: np.ndarray, cutoff_hz: float) -> lmod.LoopSystem:
    if ctx.design == "lqr":
        return lmod.augmented_loop(lm, kz[:4] * lm.gamma, cutoff_hz, zeta=ctx.zeta)
    return lmod.filter_aware_loop(lm, kz, cutoff_hz, zeta=ctx.zeta)


def _ideal(ctx: SweepContext, lm, K: np.ndarray, passive: dict) -> dict:
    """The plant LQR without the filter (u = u*): the limit f_c -> inf."""
    loop = lmod.ideal_loop(lm, K[:4])
    if ctx.road_type == "highway":
        n = lmod.normalised_rms(loop)
        out = {f"nrms_{k}": n[k] for k in ("body_acc", "strut_defl", "tyre_defl",
                                            "control_u")}
        key = "nrms"
    else:
        t, w, _ = bump_time(ctx)
        run = lmod.simulate_lti(loop, w, ctx.dt, hold="foh")
        out = {f"rms_{k}": rms(run.outputs[k])
               for k in ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u")}
        key = "rms"
    for k in ("body_acc", "strut_defl", "tyre_defl"):
        out[f"pc_{k}"] = (1.0 - out[f"{key}_{k}"] / passive[f"{key}_{k}"]) * 100.0
    return {k: clean_value(v) for k, v in out.items()}
