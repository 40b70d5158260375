"""Performance metrics of a run: rms, normalised rms, PC, constraint flags.

Sources: rms and normalised rms by sqrt(V), eq. 3.66; PC = (1 - N/N_ref) 100,
eq. 3.67; constraints y2_max, y3_max and the two rules of SPEC section 5.
"""

from __future__ import annotations

import math

import numpy as np

from .configuration import Configuration
from .trace import Trace

#: summary key -> Trace attribute, for the rms block of summary.json.
RMS_SIGNALS = {
    "body_acc": "body_acc",
    "susp_defl": "susp_defl",
    "strut_defl": "strut_defl",
    "tyre_defl": "tyre_defl",
    "control_u": "u",
}


def rms(x) -> float:
    """Root mean square over all samples, sqrt(mean(x^2)) [unit of x]."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x**2)))


def rms_block(trace: Trace) -> dict[str, float | None]:
    """The ``rms`` block of summary.json (None where a signal does not exist)."""
    out = {}
    for key, attr in RMS_SIGNALS.items():
        x = getattr(trace, attr)
        out[key] = None if x is None else rms(x)
    return out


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


def constraints(trace: Trace, cfg: Configuration) -> dict:
    """Rattle-space and tyre constraint flags (SPEC section 5).

    ``*_ok``: the 99.7 % rule rms <= y_max/3 that the thesis states;
    ``*_ok_thesis``: rms <= y_max, what its plotted limits use; ``*_peak_ok``:
    the peak stays within y_max. ``susp_defl`` is the body-to-wheel travel.
    ``tyre_contact_ok``: the tyre force never reached zero (no lift-off). A linear
    model's tyre keeps pulling on the road when it would lift: its rms values are not
    physical while ``tyre_liftoff_s`` > 0.
    """
    dt = float(trace.t[1] - trace.t[0]) if len(trace.t) > 1 else 0.0
    liftoff_s = float(np.sum(np.asarray(trace.tyre_force)[:-1] <= 0.0) * dt)
    s_rms, t_rms = rms(trace.susp_defl), rms(trace.tyre_defl)
    s_peak = float(np.max(np.abs(trace.susp_defl)))
    t_peak = float(np.max(np.abs(trace.tyre_defl)))
    return {
        "susp_defl_max_m": cfg.y2_max,
        "tyre_defl_max_m": cfg.y3_max,
        "susp_defl_ok": s_rms <= cfg.y2_max / 3.0,
        "tyre_defl_ok": t_rms <= cfg.y3_max / 3.0,
        "susp_defl_ok_thesis": s_rms <= cfg.y2_max,
        "tyre_defl_ok_thesis": t_rms <= cfg.y3_max,
        "susp_defl_peak_m": s_peak,
        "tyre_defl_peak_m": t_peak,
        "susp_defl_peak_ok": s_peak <= cfg.y2_max,
        "tyre_defl_peak_ok": t_peak <= cfg.y3_max,
        "tyre_liftoff_s": liftoff_s,
        "tyre_contact_ok": liftoff_s == 0.0,
    }


def compare_block(passive: dict, active: dict, other_passive: dict | None = None) -> dict:
    """Improvement of ``active`` over ``passive`` summaries (and another passive)."""
    keys = ("body_acc", "susp_defl", "strut_defl", "tyre_defl")
    out = {k: improvement_pct(active["rms"][k], passive["rms"][k]) for k in keys}
    if other_passive is not None:
        out["vs_other_configuration"] = {
            "configuration": other_passive["configuration"],
            **{k: improvement_pct(active["rms"][k], other_passive["rms"][k]) for k in keys},
        }
    return out
