"""The exact-statistics path of a sweep file (``method: exact``): linear highway points.

On the white-noise highway every statistic of a linear loop is exact: the stationary
covariance from a Lyapunov equation, batched over all designs of a sweep (the machinery
of ``savgs-rig sweep SCENARIO weights|bandwidth``: :func:`designs.design_gains`,
:func:`judge.design_stats`, :func:`judge.judge`). A sweep file with ``method: exact``
gets, for each point, the columns those studies write (``nrms_*`` at unit road
intensity, ``rms_*`` at the scenario's, ``pc_*`` against passive and the other
configuration's passive, the link's 3-sigma speed, torque and power, ``stable``,
``feasible``...), prefixed ``exact.``, instead of a simulated run's summary.

Only points of the linear model on the highway with an LQR design (``lqr``,
``lqr_filter_aware``) qualify. The statistics are those of the continuous loop and do
not depend on a run's sampling, so an axis or ``set:`` entry over a field the path
does not use (:data:`NOT_USED`) is refused rather than recorded as applied. Points
that share everything but their weights and cut-off are solved as one batch.
"""

from __future__ import annotations

import json

import numpy as np

from savgs_rig.errors import SweepError
from savgs_rig.yaml_input import quote, source_name

#: Scenario fields the exact statistics do not depend on.
NOT_USED = ("seed", "timestep_s", "road.sample_dt_s", "controller.control_dt_s",
            "controller.command_speed_limit_rad_s", "name", "description",
            # the exact rows carry no weighted acceleration, scaled or not
            "comfort.length_scale")
PREFIX = "exact."


def check_exact(sf, points, source) -> None:
    """SweepError unless every point qualifies and no axis or set entry is unused."""
    from savgs_rig.studies.sweep.settings import DESIGNS

    src = source_name(source)
    for where, keys in (("axes", sf.axes), ("set", sf.set)):
        for k in keys:
            if k in NOT_USED:
                raise SweepError(f"{src}: {where}.{k}: method exact does not use this field "
                                 f"(the statistics are the continuous loop's); remove it "
                                 f"or use method: run")
    for p in points:
        s = p.scenario
        bad = ("model", s.model, "linear") if s.model != "linear" else \
            ("road.type", s.road.type, "highway") if s.road.type != "highway" else \
            ("controller.type", s.controller.type, " or ".join(DESIGNS)) \
            if s.controller.type not in DESIGNS else None
        if bad:
            shown = ", ".join(f"{k} = {quote(v)}" for k, v in p.params.items())
            raise SweepError(f"{src}: method exact needs {bad[0]} {bad[2]}, found "
                             f"{quote(bad[1])} at point {p.index} ({shown})")


def _group_key(scn) -> str:
    d = scn.model_dump(mode="json")
    d["controller"].pop("weights")
    d["controller"].pop("cutoff_hz")
    return json.dumps(d, sort_keys=True)


def exact_results(points) -> dict[int, dict]:
    """Each point's result (``status``, ``error``, ``metrics``) from exact statistics."""
    from savgs_rig.model import linear_model as lmod
    from savgs_rig.studies.sweep.designs import design_gains
    from savgs_rig.studies.sweep.judge import design_stats, judge, other_passive, passive_stats
    from savgs_rig.studies.sweep.settings import sweep_context
    from savgs_rig.studies.sweep.tables import table_columns, table_rows

    groups: dict[str, list] = {}
    for p in points:
        groups.setdefault(_group_key(p.scenario), []).append(p)
    out: dict[int, dict] = {}
    for members in groups.values():
        scn0 = members[0].scenario
        ctx = sweep_context(scn0, None)
        lm = lmod.build_linear_model(ctx.cfg, k_eq_form=scn0.k_eq_form)
        W = np.array([[p.scenario.controller.weights.r1, p.scenario.controller.weights.r2,
                       p.scenario.controller.weights.r3] for p in members], dtype=float)
        fc = np.array([p.scenario.controller.cutoff_hz for p in members], dtype=float)
        Kz = np.full((len(members), 7), np.nan)
        solved = np.zeros(len(members), dtype=bool)
        # The plant LQR's gain does not depend on the cut-off; the filter-aware one does.
        cut_groups = [np.arange(len(members))] if ctx.design == "lqr" else \
            [np.flatnonzero(fc == f) for f in np.unique(fc)]
        for sel in cut_groups:
            Kz[sel], solved[sel] = design_gains(ctx, lm, W[sel], float(fc[sel[0]]), lm.gamma)
        st = design_stats(ctx, lm, Kz, solved, fc, lm.gamma)
        judged = judge(ctx, st, passive_stats(ctx, lm), other_passive(ctx))
        cols = table_columns(ctx, st, judged)
        rows = table_rows(cols, {"solved": solved}, {**st, **judged}, len(members))
        for p, ok, row in zip(members, solved, rows, strict=True):
            out[p.index] = {
                "status": "ok" if ok else "failed",
                "error": None if ok else f"no {ctx.design} design for these weights (the "
                                         "Riccati solution failed its checks)",
                # The allowed maxima y2_max, y3_max (SPEC section 5) of the point's
                # configuration, as a run's summary carries them (constraints.*_max_m).
                "metrics": {**{PREFIX + k: v for k, v in row.items()},
                            PREFIX + "susp_defl_max_m": float(ctx.cfg.y2_max),
                            PREFIX + "tyre_defl_max_m": float(ctx.cfg.y3_max)}}
    return out
