"""The scenario's validation rules across fields, with their messages.

Each rule raises ``ValueError`` whose message starts with the field it judges
(``timestep_s: ...``); ``models.Scenario`` runs them after its fields are valid and
``messages`` puts the file in front. Refused: physics steps outside the range a
model is validated for, control periods and road sample times that do not fit the
step or the run, link ranges without the vehicle's nominal link angle, settings
the chosen design or model ignores, and runs whose per-step arrays would need more
than :data:`~savgs_rig.scenario.reading.MEMORY_CAP_BYTES`
(``memory.memory_estimate_bytes``).
"""

from __future__ import annotations

import math
from typing import Any

from savgs_rig.scenario.memory import memory_estimate_bytes
from savgs_rig.scenario.reading import (
    LINEAR_MAX_TIMESTEP_S,
    MEMORY_CAP_BYTES,
    MULTIBODY_SAMPLE_DT_S,
    MULTIBODY_TIMESTEP_S,
)

# Controller fields a design does not use: set explicitly, they are refused.
_MPC_ONLY = ("mpc", "preview_s", "preview_noise_m")
#: The MPC replaces the controller and the SAVGS block: no filter, no command cap.
_NOT_MPC = ("link_stroke_weight", "command_weight", "cutoff_hz",
            "command_speed_limit_rad_s")
IGNORED_BY_DESIGN = {
    "lqr": ("link_stroke_weight", "command_weight", *_MPC_ONLY),
    "lqr_filter_aware": ("regularisation", *_MPC_ONLY),
    "mpc": (*_NOT_MPC, "preview_s", "preview_noise_m"),
    "mpc_preview": _NOT_MPC,
}

# The fields of controller.servo each actuator uses (the others refuse a set one).
SERVO_FIELDS_USED = {
    "servo_ideal": ("supply",),
    "mg996r": ("supply", "frame_rate_hz", "deadband_us", "pulse_us_per_deg", "backlash_deg",
               "loop_gain_per_s", "gear_friction_N_m", "reflected_inertia_kg_m2"),
}


def _whole_multiple(big: float, small: float) -> tuple[bool, float]:
    ratio = big / small
    if not math.isfinite(ratio):
        return False, ratio
    if ratio > 2.0**52:  # no float tells a whole ratio here; the memory cap refuses it
        return True, ratio
    return ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) <= 1e-6 * ratio, ratio


def check_scenario(scn: Any, nominal_link_deg: float) -> None:
    """Every rule across the fields of a validated ``models.Scenario``; ValueError
    naming the field. ``nominal_link_deg``: the vehicle's nominal link angle."""
    _check_timing(scn)
    _check_controller(scn, nominal_link_deg)


def _check_timing(scn: Any) -> None:
    """The physics step, road sample time and control period against the run."""
    dt, dur, c = scn.timestep_s, scn.duration_s, scn.controller
    if dt > dur:
        raise ValueError(f"timestep_s: must not exceed duration_s ({dt:g} > {dur:g})")
    if scn.model == "multibody":
        lo, hi = MULTIBODY_TIMESTEP_S
        if dt > hi * (1 + 1e-9):
            raise ValueError(
                f"timestep_s: {dt:g} s is coarser than the {hi:g} s the multibody rig is "
                f"validated for (coarser, its wishbone loop residual passes 1 um)")
        if dt < lo * (1 - 1e-9):
            raise ValueError(
                f"timestep_s: {dt:g} s is finer than the {lo:g} s the multibody rig's "
                f"timestep study covered (not validated there)")
        ok, ratio = _whole_multiple(MULTIBODY_SAMPLE_DT_S, dt)
        if not ok:
            raise ValueError(
                f"timestep_s: the multibody rig samples every {MULTIBODY_SAMPLE_DT_S:g} s; "
                f"the step must divide it ({MULTIBODY_SAMPLE_DT_S:g} / {dt:g} = {ratio:.6g})")
    elif dt > LINEAR_MAX_TIMESTEP_S * (1 + 1e-9):
        raise ValueError(
            f"timestep_s: {dt:g} s is coarser than the {LINEAR_MAX_TIMESTEP_S:g} s the linear "
            f"model allows (a tenth of the wheel-hop period: coarser, the trace "
            f"cannot resolve it)")
    if scn.road.type == "highway" and scn.road.sample_dt_s is not None:
        ok, ratio = _whole_multiple(scn.road.sample_dt_s, dt)
        if not ok:
            raise ValueError(
                f"road.sample_dt_s: must be a whole multiple of timestep_s "
                f"({scn.road.sample_dt_s:g} / {dt:g} = {ratio:.6g})")
        if scn.road.sample_dt_s > dur:
            raise ValueError(f"road.sample_dt_s: must not exceed duration_s "
                             f"({scn.road.sample_dt_s:g} > {dur:g})")
    if scn.road.type == "iso8608":
        from savgs_rig.model.roads import ISO8608_MAX_COMPONENTS, iso8608_components

        r = scn.road
        k = iso8608_components(r.speed_m_s, dur, r.length_scale)
        if k > ISO8608_MAX_COMPONENTS:
            raise ValueError(
                f"road.speed_m_s: a {r.speed_m_s * dur:.4g} m road at length scale "
                f"{r.length_scale:g} needs {k} sinusoids, more than the "
                f"{ISO8608_MAX_COMPONENTS} allowed (shorten the run or lower the speed)")
        if k < 1:
            raise ValueError(
                f"road.speed_m_s: a {r.speed_m_s * dur:.4g} m road is too short for the "
                f"ISO 8608 band at length scale {r.length_scale:g} (no spatial frequency "
                f"of the band fits; lengthen the run or raise the speed)")
    if scn.road.type == "profile":
        _check_profile_length(scn)
    cdt = c.control_dt_s
    if cdt is not None:
        ok, ratio = _whole_multiple(cdt, dt)
        if not ok:
            raise ValueError(f"controller.control_dt_s: must be a whole multiple of "
                             f"timestep_s ({cdt:g} / {dt:g} = {ratio:.6g})")
    if (cdt is not None or c.type != "passive") and scn.control_dt > dur * (1 + 1e-9):
        what = "controller.control_dt_s" if cdt is not None else \
            "controller.control_dt_s (default: the step multiple nearest 1 ms)"
        raise ValueError(f"{what}: the control period {scn.control_dt:g} s is longer "
                         f"than duration_s {dur:g}: the controller would never act")


def _check_profile_length(scn: Any) -> None:
    """A profile road must last the run and, for ``mpc_preview``, its preview."""
    r, p = scn.road, scn.road.profile
    c = scn.controller
    preview = c.preview_s if c.type == "mpc_preview" and c.preview_s is not None else 0.0
    need = scn.duration_s + preview
    what = f"duration_s {scn.duration_s:g} s" + (f" + preview_s {preview:g} s" if preview
                                                 else "")
    if p.over == "distance":
        span = float(p.abscissa[-1] - p.abscissa[0])
        driven = need * r.speed_m_s / r.length_scale
        if driven > span * (1 + 1e-9):
            raise ValueError(
                f"road.file: {p.name} spans {span:g} m of road; {what} at "
                f"speed_m_s {r.speed_m_s:g} over length_scale {r.length_scale:g} drives "
                f"{driven:g} m of it (shorten the run, lower the speed or give a longer "
                f"profile; it is not padded)")
    else:
        span = float(p.abscissa[-1] - p.abscissa[0])
        if need > span * (1 + 1e-9):
            raise ValueError(f"road.file: {p.name} spans {span:g} s, shorter than {what} "
                             f"(shorten the run or give a longer profile; it is not "
                             f"padded)")


def _check_controller(scn: Any, nominal_link_deg: float) -> None:
    """The link range, the settings the design or model ignores, the memory cap."""
    dt, dur, c = scn.timestep_s, scn.duration_s, scn.controller
    nominal = nominal_link_deg
    lo, hi = c.link_range_deg
    if not lo < nominal < hi:
        raise ValueError(f"controller.link_range_deg: [{lo:g}, {hi:g}] must contain the "
                         f"nominal link angle {nominal:g} deg strictly inside (the link "
                         f"starts there and the design is made about it)")
    for fld in IGNORED_BY_DESIGN.get(c.type, ()):
        # null is "not set" (the design's default), e.g. --set controller.command_weight=null
        if fld in c.model_fields_set and getattr(c, fld) is not None:
            raise ValueError(f"controller.{fld}: not used by controller type {c.type!r}; "
                             f"remove it (it would be recorded but not applied)")
    if c.type != "passive":   # a passive run records no controller settings at all
        _check_servo(c)
        if c.ideal_speed_limit_rad_s is not None and c.actuator != "ideal":
            raise ValueError(f"controller.ideal_speed_limit_rad_s: not used by actuator "
                             f"{c.actuator!r} (the ideal link's limit only); remove it (it "
                             f"would be recorded but not applied)")
    if scn.model == "multibody" and c.type == "passive" and \
            "k_eq_form" in scn.model_fields_set:
        raise ValueError("k_eq_form: not used by a passive multibody run (the rig has the "
                         "full stiffness physically); remove it")
    strut, _ = scn.friction.applied(scn.model, scn.controller.actuator)
    if strut != "none" and scn.vehicle.c_sus_Ns_per_m is not None:
        raise ValueError("vehicle.c_sus_Ns_per_m: the rig's strut friction (friction.strut, "
                         "table_2_2 by default) replaces the strut's damping by Table 2.2's "
                         "fit (28.9 N s/m + 0.425 N); set friction.strut=none to use c_sus")
    if scn.model == "linear" and scn.friction.explicit:
        raise ValueError("friction: the linear model has no dry friction (only the rig "
                         "models it); remove it or run --set model=multibody")
    _check_state(scn)
    _check_mpc(scn)
    est = memory_estimate_bytes(scn)
    if est > MEMORY_CAP_BYTES:
        raise ValueError(
            f"timestep_s: {scn.duration_s / dt:.3g} steps over duration_s {dur:g} need an "
            f"estimated {est:.3g} bytes ({est / 2**30:.3g} GiB) of per-step arrays, more "
            f"than the {MEMORY_CAP_BYTES / 2**30:g} GiB cap")


def _check_mpc(scn: Any) -> None:
    """The MPC's step against the control period and the servo's frame, its horizon
    against the step, the preview against the horizon."""
    c = scn.controller
    if c.type not in ("mpc", "mpc_preview"):
        # (a passive run ignores every controller field, as compare's derived passive
        # run of an active scenario has them; its summary records no settings)
        return
    cdt = scn.control_dt
    step = c.mpc.step_s if c.mpc.step_s is not None else cdt
    ok, ratio = _whole_multiple(step, cdt)
    if not ok:
        raise ValueError(f"controller.mpc.step_s: must be a whole multiple of the control "
                         f"period {cdt:g} s ({step:g} / {cdt:g} = {ratio:.6g})")
    if c.mpc.servo_model is not None and c.actuator != "mg996r":
        raise ValueError(f"controller.mpc.servo_model: not used by actuator {c.actuator!r} "
                         "(the mg996r's QP model only)")
    if c.actuator == "mg996r":
        # the frame the run's servo has (controller.servo.frame_rate_hz), which the QP
        # model holds each decision over
        frame = 1.0 / c.servo.frame_rate_hz
        ok, ratio = _whole_multiple(frame, step)
        if not ok:
            raise ValueError(f"controller.mpc.step_s: the mg996r's {frame:g} s "
                             f"frame must be a whole number of MPC steps ({ratio:.6g})")
    n = c.mpc.horizon_s / step
    if n < 2 - 1e-9 or n > 1000:
        raise ValueError(f"controller.mpc.horizon_s: {n:.4g} steps of {step:g} s; must be "
                         f"2 to 1000 steps")
    if c.type == "mpc_preview":
        if c.preview_s is None:
            raise ValueError("controller.preview_s: required by controller type "
                             "'mpc_preview' (the road seen ahead [s])")
        if c.preview_s > c.mpc.horizon_s * (1 + 1e-9):
            raise ValueError(f"controller.preview_s: {c.preview_s:g} s is longer than the "
                             f"horizon controller.mpc.horizon_s {c.mpc.horizon_s:g} s (the "
                             f"road past it would not be used)")


def _check_state(scn: Any) -> None:
    """Sensors and estimator settings that would not be read are refused."""
    c = scn.controller
    if c.type == "passive":
        # A passive run reads no sensor and feeds no controller: its summary records
        # neither (``sensors`` and the state are null there). Not refused, because
        # ``compare`` makes its passive run from the active scenario by setting the
        # type alone (as with the servo's fields).
        return
    if c.state == "measured":
        if scn.sensors != "ideal":
            raise ValueError("sensors: not read with controller.state=measured (the "
                             "controller gets the model's exact state); set "
                             "controller.state=estimated or remove sensors")
        if c.estimator.model_fields_set:
            # a set field would be recorded as if applied; an empty block (`--set
            # controller.estimator={}`, how a derived scenario takes the exact state)
            # sets nothing
            fld = sorted(c.estimator.model_fields_set)[0]
            raise ValueError(f"controller.estimator.{fld}: not used with "
                             f"controller.state=measured; set controller.state=estimated "
                             f"or remove it (--set 'controller.estimator={{}}')")
    if c.estimator.road_from_preview:
        if c.type != "mpc_preview":
            raise ValueError(f"controller.estimator.road_from_preview: needs the preview's "
                             f"road (controller.type mpc_preview), not {c.type!r}")
        if c.estimator.road_leak_time_s:
            raise ValueError("controller.estimator.road_leak_time_s: not used with "
                             "road_from_preview (the known road is an input, not a leaky "
                             "state); remove it or set 0")
        hold = ((scn.road.sample_dt_s or scn.timestep_s) if scn.road.type == "highway"
                else None)
        if hold is not None and hold < scn.control_dt * (1 - 1e-9):
            # its velocity steps every sample, inside a control period, where the
            # filter's input is the period's mean (measured at 0.5 ms samples: the
            # wheel-speed estimate 2.7 times worse than the white-road filter's at
            # V 1e-10; review8)
            raise ValueError(f"controller.estimator.road_from_preview: the highway's road "
                             f"velocity changes every {hold:g} s, within the "
                             f"{scn.control_dt:g} s control period, where the filter's "
                             f"road input holds the period's mean; set road.sample_dt_s "
                             f"to a multiple of the period or remove it")


def _check_servo(c: Any) -> None:
    """controller.servo's and the DC encoder's set fields against the actuator."""
    if "dc_encoder_counts_per_rev" in c.model_fields_set and \
            not c.actuator.startswith("dc_"):
        raise ValueError(f"controller.dc_encoder_counts_per_rev: not used by actuator "
                         f"{c.actuator!r} (only dc_thesis, dc_datasheet); remove it (it "
                         f"would be recorded but not applied)")
    used = SERVO_FIELDS_USED.get(c.actuator, ())
    for fld in sorted(c.servo.model_fields_set):
        if fld not in used:
            only = f" (it uses only {', '.join(used)})" if used else ""
            raise ValueError(f"controller.servo.{fld}: not used by actuator {c.actuator!r}"
                             f"{only}; remove it (it would be recorded but not applied)")


def refuse_comfort_scale(scn: Any, source: str, command: str) -> None:
    """ScenarioError naming ``source`` and ``comfort.length_scale`` when the scenario sets
    the scaled comfort measure's length scale for a ``command`` that reports no
    frequency-weighted acceleration (bound, pareto, the sweep kinds, the tuning search):
    the field would not be applied, so it is refused rather than passed over."""
    from savgs_rig.errors import ScenarioError

    if scn.comfort.length_scale is not None:
        raise ScenarioError(f"{source}: comfort.length_scale: `{command}` reports no "
                            f"frequency-weighted acceleration, so the scale would not be "
                            f"applied; remove the field (run, compare and sweep files "
                            f"use it)")
