"""One geometry field of the configuration swept: kinematics, passive, design, carpet."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from savgs_rig.errors import SweepError
from savgs_rig.model import linear_model as lmod
from savgs_rig.studies.sweep.bump import bump_job, bump_run, passive_from_run, passive_job
from savgs_rig.studies.sweep.designs import design_gains
from savgs_rig.studies.sweep.highway import highway_stats
from savgs_rig.studies.sweep.judge import judge, other_passive, passive_stats
from savgs_rig.studies.sweep.outputs import write_outputs
from savgs_rig.studies.sweep.settings import (
    DEFAULT_CARPETS,
    GEOMETRY_FIELDS,
    MAX_GEOMETRY_POINTS,
    RMS_KEYS,
    WEIGHT_NAMES,
    SweepContext,
    checked_axis,
    parse_values,
    sweep_context,
)
from savgs_rig.studies.sweep.tables import (
    best_point,
    clean_value,
    column_units,
    result_header,
    table_rows,
)
from savgs_rig.vehicle import kinematics as km
from savgs_rig.vehicle.configuration import G_ACC

_POSITIVE_FIELDS = ("ad", "bc", "ab", "dj", "l_sl")


def sweep_geometry(scn, field: str, values, *, design: str | None = None,
                   carpet_points: int = 12, out_dir: str | Path | None = None,
                   plots: bool = True) -> dict:
    """One geometry field of the configuration swept over ``values``.

    For each value: Gamma, R, k_eq (k R^2 and eq. 3.29), c_eq, strut length and
    free length at the table's equilibrium lower-arm angle with the link at
    nominal (the free length follows the geometry, so the static pose stays
    the table's), the passive statistics, the scenario's design at its weights,
    and the best feasible comfort of a ``carpet_points`` x ``carpet_points``
    weight carpet (:data:`DEFAULT_CARPETS` ranges) within the MG996R's limits.
    A geometry whose wishbone cannot close (:class:`kinematics.GeometryError`)
    or that cannot be designed for is reported for that point.

    Parameters
    ----------
    scn : scenario.Scenario
    field : str
        One of :data:`GEOMETRY_FIELDS` (SI units: m, rad).
    values : array_like or str
        Its values [m or rad]; a string as :func:`parse_values` (linear spacing).
    design : {"lqr", "lqr_filter_aware"}, optional
        Default the scenario's controller type (``lqr`` for the carpet if passive;
        a passive scenario has no design at its own weights).
    carpet_points : int
        Points per axis of the per-geometry carpet (0 disables it).
    """
    t0 = time.perf_counter()
    if field not in GEOMETRY_FIELDS:
        raise SweepError(f"field: unknown geometry field {field!r}; valid: "
                         f"{', '.join(GEOMETRY_FIELDS)}")
    from savgs_rig.vehicle.schema import GEOMETRY_FIELDS as FILE_FIELDS

    file_field = next(k for k, v in FILE_FIELDS.items() if v == field)
    if file_field in scn.vehicle.geometry.changes():
        raise SweepError(f"field: {field} is set by the scenario's vehicle.geometry."
                         f"{file_field}, which the sweep replaces at every value; remove "
                         f"the override")
    if isinstance(values, str):
        values = parse_values(values, "values", log=False)
    vals = checked_axis(values, "values", positive=field in _POSITIVE_FIELDS,
                        limit=MAX_GEOMETRY_POINTS)
    if not (isinstance(carpet_points, (int, np.integer)) and 0 <= carpet_points <= 60):
        raise SweepError(f"carpet_points: expected an integer 0..60, found {carpet_points!r}")
    ctx0 = sweep_context(scn, design)
    dflt = DEFAULT_CARPETS[ctx0.road_type]
    Wc = _carpet_weights(dflt, carpet_points)
    other = other_passive(ctx0)
    key = "nrms" if ctx0.road_type == "highway" else "rms"
    table_value = float(getattr(ctx0.cfg, field))
    # Phase 1: kinematics and designs per value; phase 2: statistics (on the bump,
    # every design of every value in one batched simulation); phase 3: the verdicts.
    points, work = [], []
    for v in vals:
        p, item = _geometry_point(ctx0, field, float(v), Wc)
        points.append(p)
        if item is not None:
            work.append(item)
    for (p, ctx, _, _), (passive, stats) in zip(work, _statistics(ctx0, work), strict=True):
        _fill_point(p, ctx, passive, stats, other, key, Wc)
    points = [{k: clean_value(v2) for k, v2 in p.items()} for p in points]
    # The kinematic columns first, the others as they first appear (a set here made
    # the order depend on the interpreter's string hashing).
    cols = sorted(dict.fromkeys(k for p in points for k in p
                                if k not in ("value", "closes", "error")),
                  key=lambda k: _GEOMETRY_ORDER.get(k, 99))
    res = result_header(ctx0, "geometry")
    res.update({
        "field": field, "field_unit": GEOMETRY_FIELDS[field], "table_value": table_value,
        "values": vals.tolist(), "weights": list(ctx0.weights),
        "units": column_units(ctx0),
        **({f"passive_{ctx0.other_config}": other} if ctx0.other_config else {}),
        "carpet": None if Wc is None else {"points_per_axis": carpet_points,
                                           "fixed": dflt["fixed"], "x": dflt["x"][:3],
                                           "y": dflt["y"][:3]},
        "points": points, "columns": ["value", "closes", "error", *cols],
        "counts": {"points": len(points), "closes": sum(p["closes"] for p in points),
                   "errors": sum(p["error"] is not None for p in points)},
    })
    res["wall_s"] = time.perf_counter() - t0
    if out_dir is not None:
        write_outputs(res, out_dir, plots=plots)
    return res


def _carpet_weights(dflt: dict, carpet_points: int) -> np.ndarray | None:
    """The per-geometry weight carpet (points_per_axis^2, 3), x-major; None when off."""
    if not carpet_points:
        return None
    (fx, fv), (xa, xlo, xhi, _), (ya, ylo, yhi, _) = dflt["fixed"], dflt["x"], dflt["y"]
    xv = np.logspace(math.log10(xlo), math.log10(xhi), carpet_points)
    yv = np.logspace(math.log10(ylo), math.log10(yhi), carpet_points)
    Wc = np.empty((carpet_points ** 2, 3))
    Wc[:, WEIGHT_NAMES.index(xa)] = np.repeat(xv, carpet_points)
    Wc[:, WEIGHT_NAMES.index(ya)] = np.tile(yv, carpet_points)
    Wc[:, WEIGHT_NAMES.index(fx)] = fv
    return Wc


def _geometry_point(ctx0: SweepContext, field: str, value: float, Wc: np.ndarray | None):
    """Kinematics and designs of one value of ``field``.

    Returns the point (its dict, filled later) and the work item (point, context,
    linear model, {"scenario" | "carpet": (Kz, solved)}), or None when the wishbone
    does not close, the geometry is degenerate or nothing is left to design.
    """
    cfg = ctx0.cfg.with_changes(**{field: value})
    ctx = replace(ctx0, cfg=cfg)
    p: dict = {"value": value, "closes": True, "error": None}
    try:
        a, d = cfg.alpha_la_eq, cfg.nominal_link
        p.update({
            "gamma": km.gamma(cfg, a, d),
            "installation_ratio": km.installation_ratio(cfg, a, d),
            "k_eq": km.k_eq_simple(cfg, a, d),
            "k_eq_full": km.k_eq_full(cfg, a, d),
            "c_eq": km.c_eq(cfg, a, d),
            "strut_length": km.strut_length(cfg, a, d),
            "strut_free_length": km.strut_free_length(cfg),
        })
        p["static_link_torque"] = cfg.m_s * G_ACC * p["gamma"]
        lm = lmod.build_linear_model(cfg, k_eq_form=ctx.scn.k_eq_form)
    except km.GeometryError as exc:
        p.update({"closes": False, "error": str(exc)})
        return p, None
    if not all(math.isfinite(p[k]) for k in ("gamma", "installation_ratio", "k_eq")) \
            or p["gamma"] == 0.0:
        p["error"] = (f"degenerate geometry: Gamma {p['gamma']!r} m/rad, R "
                      f"{p['installation_ratio']!r}")
        return p, None
    designs = {}
    if ctx.scn.controller.type != "passive":
        W = np.array([ctx0.weights], dtype=float)
        Kz, ok = design_gains(ctx, lm, W, ctx.cutoff_hz, lm.gamma)
        if ok[0]:
            designs["scenario"] = (Kz, ok)
        else:
            p["error"] = (f"no {ctx.design} design for weights {ctx.weights} at this "
                          f"geometry")
    if Wc is not None:
        designs["carpet"] = design_gains(ctx, lm, Wc, ctx.cutoff_hz, lm.gamma)
    return p, (p, ctx, lm, designs)


def _statistics(ctx0: SweepContext, work: list) -> list[tuple[dict, dict]]:
    """(passive, {design set: statistics}) per work item; the bump's in one batch."""
    if ctx0.road_type == "bump" and work:
        jobs = []
        for _, ctx, lm, designs in work:
            jobs.append(passive_job(ctx, lm))
            jobs += [bump_job(ctx, lm, Kz, ok, ctx.cutoff_hz, lm.gamma)
                     for Kz, ok in designs.values()]
        done = iter(bump_run(jobs))
        return [(passive_from_run(next(done)), {n: next(done) for n in designs})
                for _, _, _, designs in work]
    return [(passive_stats(ctx, lm), {n: highway_stats(ctx, lm, Kz, ok, ctx.cutoff_hz,
                                                       lm.gamma)
                                      for n, (Kz, ok) in designs.items()})
            for _, ctx, lm, designs in work]


def _fill_point(p: dict, ctx: SweepContext, passive: dict, stats: dict, other: dict,
                key: str, Wc: np.ndarray | None) -> None:
    """Passive, the scenario design's numbers and the carpet's best designs into ``p``."""
    p.update({f"passive_{k}": v2 for k, v2 in passive.items() if k.startswith(key)})
    if "scenario" in stats:
        st = stats["scenario"]
        judged = judge(ctx, st, passive, other)
        for k in (*(f"{key}_{q}" for q in RMS_KEYS), "link_speed_peak",
                  "link_torque_peak", "stable", "slowest_pole", *judged):
            p[k] = clean_value({**st, **judged}[k][0])
    if "carpet" in stats:
        stc = stats["carpet"]
        jc = judge(ctx, stc, passive, other)
        rows = table_rows(["pc_body_acc", "pc_tyre_defl", "link_speed_peak", "feasible",
                           "stable"], {"r1": Wc[:, 0], "r2": Wc[:, 1], "r3": Wc[:, 2]},
                          {**stc, **jc}, Wc.shape[0])
        bf, bs = best_point(rows, "feasible"), best_point(rows, "stable")
        p["carpet_feasible_points"] = int(np.sum(jc["feasible"]))
        p["best_feasible_pc_body_acc"] = None if bf is None else bf["pc_body_acc"]
        p["best_feasible_pc_tyre_defl"] = None if bf is None else bf["pc_tyre_defl"]
        p["best_feasible_link_speed_peak"] = None if bf is None else bf["link_speed_peak"]
        p["best_feasible_weights"] = None if bf is None else [bf["r1"], bf["r2"], bf["r3"]]
        p["best_stable_pc_body_acc"] = None if bs is None else bs["pc_body_acc"]
        p["best_stable_link_speed_peak"] = None if bs is None else bs["link_speed_peak"]


_GEOMETRY_ORDER = {k: i for i, k in enumerate((
    "gamma", "installation_ratio", "k_eq", "k_eq_full", "c_eq", "strut_length",
    "strut_free_length", "static_link_torque"))}
