"""Passive references, the statistics dispatch (highway or bump) and the verdict per design."""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.model import linear_model as lmod
from savgs_rig.studies.sweep.bump import bump_run, bump_stats, passive_from_run, passive_job
from savgs_rig.studies.sweep.highway import highway_stats
from savgs_rig.studies.sweep.settings import PC_KEYS, SweepContext, other_configuration


def passive_stats(ctx: SweepContext, lm: lmod.LinearModel) -> dict[str, float]:
    """Passive statistics of ``lm`` on the scenario's road (rms_*, and nrms_* on the highway)."""
    if ctx.road_type == "highway":
        n = lmod.normalised_rms(lmod.passive_loop(lm))
        out = {f"nrms_{k}": float(n[k]) for k in PC_KEYS}
        out.update({f"rms_{k}": float(n[k]) * math.sqrt(ctx.V) for k in PC_KEYS})
        return out
    return passive_from_run(bump_run([passive_job(ctx, lm)])[0])


def design_stats(ctx, lm, Kz, solved, cutoff_hz, gamma):
    if ctx.road_type == "highway":
        return highway_stats(ctx, lm, Kz, solved, cutoff_hz, gamma)
    return bump_stats(ctx, lm, Kz, solved, cutoff_hz, gamma)


def judge(ctx: SweepContext, st: dict[str, np.ndarray], passive: dict[str, float],
          other_passive: dict[str, float] | None) -> dict[str, np.ndarray]:
    """PC against passive, the speed mark and the feasibility verdict, per design."""
    key = "nrms" if ctx.road_type == "highway" else "rms"
    out = {}
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in PC_KEYS:
            out[f"pc_{k}"] = (1.0 - st[f"{key}_{k}"] / passive[f"{key}_{k}"]) * 100.0
            if other_passive is not None:
                out[f"pc_{k}_vs_{ctx.other_config}"] = (
                    1.0 - st[f"{key}_{k}"] / other_passive[f"{key}_{k}"]) * 100.0
        over = st["link_speed_peak"] > ctx.max_speed
        over_torque = st["link_torque_peak"] > ctx.max_torque
        # Travel: the rattle space the hardware has, rms <= y2_max / 3 (the 99.7 %
        # rule, as metrics.constraints): an active link adds its stroke to the
        # body-to-wheel travel, so "not worse than passive" would rule out SAVGS
        # itself. Where the link drifts (plant LQR on the highway) susp_defl is not
        # stationary: x1 is judged and the link range bounds the stroke.
        rms_travel = np.where(np.isfinite(st["rms_susp_defl"]), st["rms_susp_defl"],
                              st["rms_strut_defl"])
        travel = rms_travel <= ctx.cfg.y2_max / 3.0
        lo, hi = ctx.link_range
        if ctx.road_type == "bump":
            in_range = ((st["link_angle_min"] >= lo) & (st["link_angle_max"] <= hi)
                        & (st["link_cmd_min"] >= lo) & (st["link_cmd_max"] <= hi))
        else:
            a3 = st["link_angle_3sigma"]
            start = ctx.cfg.nominal_link
            in_range = (start - a3 >= lo) & (start + a3 <= hi)
        feasible = (st["stable"] & ~over & ~over_torque & travel & in_range
                    & (st[f"{key}_tyre_defl"] <= passive[f"{key}_tyre_defl"]))
    out["over_speed"] = np.where(st["stable"], over, False)
    out["over_torque"] = np.where(st["stable"], over_torque, False)
    out["link_in_range"] = np.where(st["stable"], in_range, False)
    out["feasible"] = feasible
    return out


def other_passive(ctx: SweepContext) -> dict[str, float] | None:
    """Passive statistics of the other configuration (C2 for a C1 scenario, and back;
    None for a vehicle file, which has no other configuration, as in ``compare``)."""
    if ctx.other_config is None:
        return None
    model = lmod.build_linear_model(other_configuration(ctx), k_eq_form=ctx.scn.k_eq_form)
    return passive_stats(ctx, model)
