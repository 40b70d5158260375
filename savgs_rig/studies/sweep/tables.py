"""The rows, units and header of a sweep's result (the JSON-ready dict and its CSV)."""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.studies.sweep.settings import OUTPUT_UNITS, RMS_KEYS, SCHEMA, SweepContext

MODEL_NOTE = ("linear loop through the SAVGS block linearised (constant Gamma, no link "
              "speed-command cap, no range clamp): a design that relies on the block's "
              "saturation, such as the shipped bump scenarios', is not represented; check "
              "it with `savgs-rig compare`")

FEASIBLE_MEANS = ("stable loop; tyre deflection rms not worse than passive (SPEC section 5); "
                  "travel rms (susp_defl, or strut_defl where the link drifts) <= y2_max/3; "
                  "link speed peak (highway: "
                  "3 sigma) <= the MG996R no-load speed and torque peak <= its stall torque; "
                  "link angle (highway: nominal +- 3 sigma, a drifting link's over the "
                  "scenario's duration; bump: achieved and commanded) inside the link range")


def clean_value(v):
    """A JSON/CSV-ready scalar: None for NaN and inf, plain bool/float otherwise."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    return v


def table_columns(ctx: SweepContext, st: dict, judged: dict) -> list[str]:
    key = "nrms" if ctx.road_type == "highway" else "rms"
    cols = [f"{key}_{k}" for k in RMS_KEYS]
    if key == "nrms":
        cols += [f"rms_{k}" for k in RMS_KEYS]
    cols += [k for k in ("link_speed_peak", "link_torque_rms", "link_torque_peak",
                         "link_power_rms", "link_power_mean", "link_angle_3sigma",
                         "link_drift_rad_per_m", "link_angle_min", "link_angle_max",
                         "link_cmd_min", "link_cmd_max") if k in st]
    cols += ["stable", "slowest_pole"]
    cols += list(judged)
    return cols


def table_rows(columns: list[str], prefix: dict[str, np.ndarray], data: dict[str, np.ndarray],
               n: int) -> list[dict]:
    out = []
    for g in range(n):
        row = {k: clean_value(v[g]) for k, v in prefix.items()}
        row.update({k: clean_value(data[k][g]) for k in columns})
        out.append(row)
    return out


def best_point(points: list[dict], where: str | None) -> dict | None:
    """The point of largest body-acceleration PC among those with ``where`` true."""
    cand = [p for p in points if p.get("pc_body_acc") is not None
            and (where is None or p.get(where))]
    return max(cand, key=lambda p: p["pc_body_acc"]) if cand else None


def column_units(ctx: SweepContext) -> dict[str, str]:
    u = {}
    for k, unit in OUTPUT_UNITS.items():
        u[f"rms_{k}"] = unit
        if ctx.road_type == "highway":
            u[f"nrms_{k}"] = f"{unit} per sqrt(m^2/s)"
    u.update({"link_speed_peak": "rad/s", "link_torque_rms": "N m", "link_torque_peak": "N m",
              "link_power_rms": "W", "link_power_mean": "W", "link_angle_3sigma": "rad",
              "link_drift_rad_per_m": "rad/m", "link_angle_min": "rad", "link_angle_max": "rad",
              "link_cmd_min": "rad", "link_cmd_max": "rad", "slowest_pole": "1/s",
              "pc_*": "%", "cutoff_hz": "Hz", "gamma": "m/rad", "k_eq": "N/m",
              "k_eq_full": "N/m", "c_eq": "N s/m", "strut_free_length": "m",
              "strut_length": "m", "static_link_torque": "N m"})
    return u


def result_header(ctx: SweepContext, kind: str) -> dict:
    from savgs_rig.runner import vehicle_overrides_record

    scn = ctx.scn
    d = {
        "schema": SCHEMA,
        "kind": kind,
        "scenario": {"name": scn.name, "configuration": scn.configuration,
                     "scenario_model": scn.model, "k_eq_form": scn.k_eq_form,
                     "vehicle_overrides": vehicle_overrides_record(scn)},
        "model": "linear equivalent model through the linearised SAVGS block",
        "road": {"type": ctx.road_type, **scn.road.model_dump()},
        "statistics": ("exact stationary (Lyapunov); nrms = rms / sqrt(V); link peaks are "
                       "3 sigma" if ctx.road_type == "highway" else
                       f"simulated, {ctx.duration:g} s at dt {ctx.dt:g} s (FOH), rms over the "
                       "whole run, peaks as they occur"),
        "design": ctx.design,
        "cutoff_hz": ctx.cutoff_hz,
        "zeta": ctx.zeta,
        "regularisation": ctx.regularisation if ctx.design == "lqr" else 0.0,
        "link_stroke_weight": ctx.link_stroke_weight,
        "command_weight": ctx.command_weight,
        "limits": {"actuator": "MG996R at 4.8 V (actuators.ServoMG996R)",
                   "max_link_speed_rad_per_s": ctx.max_speed,
                   "max_link_torque_N_m": ctx.max_torque,
                   "link_range_rad": list(ctx.link_range)},
        "feasible_means": FEASIBLE_MEANS,
        "model_note": MODEL_NOTE,
    }
    if ctx.V is not None:
        d["road"]["intensity_m2_per_s"] = ctx.V
    return d
