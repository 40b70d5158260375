"""Performance metrics of a run: rms, normalised rms, PC, constraint flags.

Sources: rms and normalised rms by sqrt(V), eq. 3.66; PC = (1 - N/N_ref) 100,
eq. 3.67; constraints y2_max, y3_max and the two rules of SPEC section 5; lift-off
and end-stop times (SPEC sections 2, 5); the ISO 2631-1 weighted rms, VDV and
MTVV of the body acceleration (``comfort``) and the dynamic tyre load (SPEC section
8). Each reported quantity is computed here once, from the Trace, for every model.
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.results import comfort
from savgs_rig.results.summary import (
    Comfort,
    Constraints,
    EstimatorReport,
    Peaks,
    Rms,
    ScaledWeighting,
    TyreLoad,
)
from savgs_rig.signals import rms  # the one rms (re-exported: metrics.rms)
from savgs_rig.sim.trace import Trace
from savgs_rig.vehicle.configuration import Configuration

#: summary key -> Trace attribute, for the rms block of summary.json.
RMS_SIGNALS = {
    "body_acc": "body_acc",
    "susp_defl": "susp_defl",
    "strut_defl": "strut_defl",
    "tyre_defl": "tyre_defl",
    "control_u": "u",
}


def estimator_report(rep: dict) -> EstimatorReport:
    """The estimator's errors against the true state (``state_feed.EstimatedState.report``:
    the true and estimated state at each control step)."""
    from savgs_rig.control.state_feed import STATE_NAMES

    true, est = rep["state_true"], rep["state_estimate"]
    return EstimatorReport(
        state_names=list(STATE_NAMES),
        error_rms=[rms(est[:, i] - true[:, i]) for i in range(4)],
        signal_rms=[rms(true[:, i]) for i in range(4)],
        predicted_std=list(rep["predicted_std"]),
        measurement_std=list(rep["measurement_std"]),
        bias_estimate_m_s2=rep["bias_estimate_m_s2"],
        bias_predicted_std_m_s2=rep["bias_predicted_std_m_s2"])


def rms_block(trace: Trace, scaling: comfort.FrequencyScaling | None = None) -> Rms:
    """The ``rms`` block of summary.json (None where a signal does not exist):
    the signals of :data:`RMS_SIGNALS`, the ISO 2631-1 Wk-weighted body acceleration
    (``body_acc_wk``, :func:`weighted_body_acc`), its frequency-scaled variant
    (``body_acc_wk_scaled``, :func:`weighted_body_acc_scaled`; only with a
    ``scaling``) and the dynamic tyre load (:func:`dynamic_tyre_load`)."""
    out = {}
    for key, attr in RMS_SIGNALS.items():
        x = getattr(trace, attr)
        out[key] = None if x is None else rms(x)
    a_w = weighted_body_acc(trace)
    out["body_acc_wk"] = None if a_w is None else comfort.weighted_rms(a_w)
    a_ws = None if scaling is None else weighted_body_acc_scaled(trace, scaling)
    out["body_acc_wk_scaled"] = None if a_ws is None else comfort.weighted_rms(a_ws)
    load = dynamic_tyre_load(trace)
    out["dynamic_tyre_load"] = None if load is None else rms(load)
    return Rms(**out)


def sample_dt(trace: Trace) -> float | None:
    """The trace's sample period [s], None unless its samples are uniform (every
    model's are) and there are at least two."""
    t = np.asarray(trace.t, dtype=float)
    if t.size < 2:
        return None
    steps = np.diff(t)
    dt = (t[-1] - t[0]) / (t.size - 1)
    return float(dt) if dt > 0 and np.ptp(steps) <= 1e-6 * dt else None


def weighted_body_acc(trace: Trace) -> np.ndarray | None:
    """The body acceleration weighted by ISO 2631-1 Wk, a_w(t) [m/s^2]
    (``comfort.wk_filter``, unscaled: the mini rig's signal as it is); None when
    the samples are not uniform."""
    dt = sample_dt(trace)
    return None if dt is None else comfort.wk_filter(trace.body_acc, dt)


def weighted_body_acc_scaled(trace: Trace, scaling: comfort.FrequencyScaling
                             ) -> np.ndarray | None:
    """The body acceleration weighted by Wk frequency-scaled for the mini rig
    (``comfort.wk_filter_scaled``: the rig's f weighted at f sqrt(lambda)) [m/s^2];
    None when the samples are not uniform."""
    dt = sample_dt(trace)
    return None if dt is None else comfort.wk_filter_scaled(trace.body_acc, dt, scaling)


def scaled_weighting(scaling: comfort.FrequencyScaling | None) -> ScaledWeighting | None:
    """The summary's statement of the frequency scaling used (None without one)."""
    if scaling is None:
        return None
    return ScaledWeighting(key="rms.body_acc_wk_scaled", length_scale=scaling.length_scale,
                           frequency_factor=scaling.frequency_factor, source=scaling.source,
                           law=comfort.FROUDE_LAW)


def comfort_block(trace: Trace, scaling: comfort.FrequencyScaling | None = None
                  ) -> Comfort | None:
    """ISO 2631-1's measures of the body acceleration (see :class:`Comfort`); with a
    ``scaling``, the statement of the scaled a_w's frequency scaling."""
    a_w = weighted_body_acc(trace)
    if a_w is None:
        return None
    dt = sample_dt(trace)
    a_rms = comfort.weighted_rms(a_w)
    v, m = comfort.vdv(a_w, dt), comfort.mtvv(a_w, dt)
    duration = dt * (len(a_w) - 1)
    mtvv_ratio = m / a_rms if a_rms > 0 else None
    vdv_ratio = v / (a_rms * duration ** 0.25) if a_rms > 0 else None
    return Comfort(
        weighting="ISO 2631-1 Wk", frequency_scaling=None, vdv=v, mtvv=m,
        scaled_weighting=scaled_weighting(scaling),
        mtvv_window_s=comfort.MTVV_WINDOW_S, mtvv_ratio=mtvv_ratio, vdv_ratio=vdv_ratio,
        basic_method_ok=(None if mtvv_ratio is None else
                         bool(mtvv_ratio <= MTVV_RATIO_LIMIT and
                              vdv_ratio <= VDV_RATIO_LIMIT)))


#: ISO 2631-1 6.3.3: the basic evaluation (a_w alone) may underestimate the effect of
#: shocks when MTVV / a_w exceeds 1.5 or VDV / (a_w T^(1/4)) exceeds 1.75.
MTVV_RATIO_LIMIT = 1.5
VDV_RATIO_LIMIT = 1.75


def dynamic_tyre_load(trace: Trace) -> np.ndarray | None:
    """(F_t - F_static) / F_static [-] over the run (SPEC section 8): the tyre-road
    force against the model's static tyre load (``Trace.tyre_static_force``); None
    when the model does not state that load."""
    f0 = trace.tyre_static_force
    if f0 is None or not f0 > 0:
        return None
    return (np.asarray(trace.tyre_force, dtype=float) - f0) / f0


def tyre_load_block(trace: Trace) -> TyreLoad:
    """The tyre's load over the run (see :class:`TyreLoad`)."""
    load = dynamic_tyre_load(trace)
    dur = float(trace.t[-1] - trace.t[0]) if len(trace.t) > 1 else 0.0
    return TyreLoad(
        static_force_n=trace.tyre_static_force,
        dynamic_load_peak=None if load is None else float(np.max(np.abs(load))),
        liftoff_share=liftoff_s(trace) / dur if dur > 0 else 0.0)


def normalised(rms_values: dict, intensity: float | None) -> dict | None:
    """rms / sqrt(V) for a white-noise road of intensity V [m^2/s] (eq. 3.66)."""
    if intensity is None:
        return None
    s = math.sqrt(intensity)
    return {k: (None if v is None else v / s) for k, v in rms_values.items()}


def improvement_pct(value: float | None, reference: float | None) -> float | None:
    """PC = (1 - value / reference) * 100 (eq. 3.67) [%]."""
    if value is None or reference is None or reference == 0:
        return None
    return (1.0 - value / reference) * 100.0


#: Tyre-road force at or below which the tyre counts as lifted off [N]. The rig's
#: touch sensor reads exactly 0 without contact; 1 mN is far below the 6.4 N static
#: load, so the same threshold serves the linear model's tyre force.
LIFTOFF_FORCE_N = 1e-3


def time_where(mask, t) -> float:
    """Time [s] during which ``mask`` holds, each sample standing for the interval to
    the next one (the last sample, at the end of the run, counts for nothing)."""
    mask = np.asarray(mask, dtype=bool)
    t = np.asarray(t, dtype=float)
    if mask.size < 2:
        return 0.0
    steps = np.diff(t)
    if np.ptp(steps) <= 1e-9 * steps[0]:  # a uniform grid (every model's): count x step
        return float(np.count_nonzero(mask[:-1]) * ((t[-1] - t[0]) / (t.size - 1)))
    return float(np.sum(steps[mask[:-1]]))


def liftoff_s(trace: Trace) -> float:
    """Time with the tyre lifted off [s]: the tyre-road force (``Trace.tyre_force``,
    the contact force on the rig) at or below :data:`LIFTOFF_FORCE_N`."""
    return time_where(np.asarray(trace.tyre_force) <= LIFTOFF_FORCE_N, trace.t)


def stop_time_s(trace: Trace, which: str) -> float | None:
    """Time at an end stop [s]: ``which`` is "strut" (its stroke) or "arm" (the lower
    arm's travel); None when the model does not report that stop."""
    mask = getattr(trace, f"{which}_stop")
    return None if mask is None else time_where(mask, trace.t)


def peaks(trace: Trace) -> Peaks:
    """Largest absolute values of the performance signals."""
    return Peaks(**{k: float(np.max(np.abs(getattr(trace, k))))
                    for k in ("body_acc", "susp_defl", "strut_defl", "tyre_defl")})


def constraints(trace: Trace, cfg: Configuration) -> Constraints:
    """Rattle-space, tyre and end-stop constraints of one run (SPEC sections 2 and 5).

    ``susp_defl`` is the body-to-wheel travel z_s - z_u. See :class:`Constraints`.
    """
    s_rms, t_rms = rms(trace.susp_defl), rms(trace.tyre_defl)
    s_peak = float(np.max(np.abs(trace.susp_defl)))
    t_peak = float(np.max(np.abs(trace.tyre_defl)))
    lift = liftoff_s(trace)
    strut, arm = stop_time_s(trace, "strut"), stop_time_s(trace, "arm")
    stops_ok = None if strut is None or arm is None else (strut == 0.0 and arm == 0.0)
    rule_997 = s_rms <= cfg.y2_max / 3.0
    return Constraints(
        susp_defl_max_m=cfg.y2_max,
        tyre_defl_max_m=cfg.y3_max,
        susp_defl_ok=rule_997,
        tyre_defl_ok=t_rms <= cfg.y3_max / 3.0,
        susp_defl_ok_thesis=s_rms <= cfg.y2_max,
        tyre_defl_ok_thesis=t_rms <= cfg.y3_max,
        susp_defl_peak_m=s_peak,
        tyre_defl_peak_m=t_peak,
        susp_defl_peak_ok=s_peak <= cfg.y2_max,
        tyre_defl_peak_ok=t_peak <= cfg.y3_max,
        rattle_space_ok=rule_997 and s_peak <= cfg.y2_max,
        liftoff_force_n=LIFTOFF_FORCE_N,
        tyre_liftoff_s=lift,
        tyre_contact_ok=lift == 0.0,
        strut_stop_s=strut,
        arm_stop_s=arm,
        end_stop_ok=stops_ok,
    )


def compare_block(passive: dict, active: dict, other_passive: dict | None = None) -> dict:
    """Improvement of ``active`` over ``passive`` summaries (and another passive)."""
    keys = ("body_acc", "susp_defl", "strut_defl", "tyre_defl", "body_acc_wk",
            "body_acc_wk_scaled", "dynamic_tyre_load")
    out = {k: improvement_pct(active["rms"].get(k), passive["rms"].get(k)) for k in keys}
    if other_passive is not None:
        out["vs_other_configuration"] = {
            "configuration": other_passive["configuration"],
            **{k: improvement_pct(active["rms"].get(k), other_passive["rms"].get(k))
               for k in keys},
        }
    for k in ("vdv", "mtvv"):  # ISO 2631-1's transient measures (``comfort`` block)
        out[k] = improvement_pct(_comfort(active, k), _comfort(passive, k))
        if other_passive is not None:
            out["vs_other_configuration"][k] = improvement_pct(
                _comfort(active, k), _comfort(other_passive, k))
    return out


def _comfort(summary: dict, key: str) -> float | None:
    block = summary.get("comfort")
    return None if block is None else block.get(key)
