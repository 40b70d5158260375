"""Exact white-noise statistics of many designs: batched Lyapunov equations.

The stationary covariance of each closed loop comes from
:func:`savgs_rig.control.batched.batch_lyapunov` (Kronecker form); the link's torque
and power statistics follow from it (Gaussian, Isserlis).
"""

from __future__ import annotations

import math

import numpy as np

from savgs_rig.control import batched
from savgs_rig.model import linear_model as lmod
from savgs_rig.studies.sweep.loops import closed_loops, neutral_core
from savgs_rig.studies.sweep.settings import DESIGN_CHUNK, RMS_KEYS, SweepContext
from savgs_rig.vehicle.configuration import G_ACC


def highway_stats(ctx: SweepContext, lm: lmod.LinearModel, Kz: np.ndarray, solved: np.ndarray,
                  cutoff_hz, gamma: float) -> dict[str, np.ndarray]:
    """Exact white-noise statistics of each design's loop (NaN where unstable).

    Returns arrays (G,): ``nrms_<out>`` at unit intensity, ``rms_<out>`` at the
    scenario's V, ``stable``, ``slowest_pole``, the link's speed, torque and power
    statistics and (plant LQR) ``link_drift_rad_per_m``.
    """
    G = Kz.shape[0]
    V = ctx.V
    out = {f"nrms_{k}": np.full(G, np.nan) for k in RMS_KEYS}
    extra = ("link_angle_dev", "link_angle_cmd_dev")
    out.update({f"nrms_{k}": np.full(G, np.nan) for k in extra})
    stable = np.zeros(G, dtype=bool)
    slowest = np.full(G, np.nan)
    drift = np.full(G, np.nan if ctx.design == "lqr" else 0.0)
    tq_var = np.full(G, np.nan)
    cov_tw = np.full(G, np.nan)
    idx = np.flatnonzero(solved)
    for lo in range(0, idx.size, DESIGN_CHUNK):
        gi = idx[lo:lo + DESIGN_CHUNK]
        Acl, B_w, rows, names = closed_loops(lm, Kz[gi], np.broadcast_to(cutoff_hz, (G,))[gi],
                                             gamma, ctx.zeta)
        if ctx.design == "lqr":
            A, b, R = neutral_core(Acl, B_w, rows)
        else:
            A, b, R = Acl, B_w, rows
        with np.errstate(all="ignore"):
            slow = np.max(np.linalg.eigvals(A).real, axis=1)
        slowest[gi] = slow
        st = slow < 0
        stable[gi] = st
        if not np.any(st):
            continue
        S = batched.batch_lyapunov(A[st], b)
        Rst = np.nan_to_num(R[st])
        C = np.einsum("goi,gij,gpj->gop", Rst, S, Rst)  # output covariances (G', O, O)
        var = np.maximum(np.einsum("goo->go", C), 0.0)
        blind = np.all(np.isfinite(R[st]), axis=2)
        sgi = gi[st]
        for i, k in enumerate(names[:-1]):
            out[f"nrms_{k}"][sgi] = np.where(blind[:, i], np.sqrt(var[:, i]), np.inf)
        it, iw = names.index("torque_dyn"), names.index("link_speed")
        tq_var[sgi] = var[:, it]
        cov_tw[sgi] = C[:, it, iw]
        if ctx.design == "lqr":
            # DC gain road velocity -> link speed (link_speed is core state 5): the
            # link turns this many radians per metre the road rises.
            x = np.linalg.solve(A[st], np.broadcast_to(b, (st.sum(), 6))[..., None])
            drift[sgi] = -x[:, 5, 0]
    res = {k: v for k, v in out.items()}
    for k in (*RMS_KEYS, *extra):
        res[f"rms_{k}"] = out[f"nrms_{k}"] * math.sqrt(V)
    T0 = ctx.cfg.m_s * G_ACC * gamma  # static preload of the link [N m]
    sw2 = res["rms_link_speed"] ** 2
    st2 = tq_var * V
    ctw = cov_tw * V
    res["link_speed_peak"] = 3.0 * res["rms_link_speed"]
    res["link_torque_rms"] = np.sqrt(T0 ** 2 + st2)
    res["link_torque_peak"] = abs(T0) + 3.0 * np.sqrt(st2)
    # Power P = (T0 + t) w with (t, w) zero-mean Gaussian: E[P] = cov(t, w),
    # E[P^2] = T0^2 s_w^2 + s_t^2 s_w^2 + 2 cov(t, w)^2 (Isserlis).
    res["link_power_mean"] = ctw
    res["link_power_rms"] = np.sqrt(T0 ** 2 * sw2 + st2 * sw2 + 2.0 * ctw ** 2)
    res["stable"] = stable
    res["slowest_pole"] = slowest
    res["link_drift_rad_per_m"] = drift
    res["link_angle_3sigma"] = link_angle_3sigma(ctx, res)
    return res


def link_angle_3sigma(ctx: SweepContext, st: dict[str, np.ndarray]) -> np.ndarray:
    """3-sigma link-angle excursion on the highway [rad].

    Stationary (filter-aware): 3 rms. Drifting (plant LQR): the link follows the
    road height, a random walk of variance V t, so over the scenario's run the
    leading term is 3 |drift| sqrt(V T).
    """
    a = 3.0 * st["rms_link_angle_dev"]
    walk = 3.0 * np.abs(st["link_drift_rad_per_m"]) * math.sqrt(ctx.V * ctx.duration)
    return np.where(np.isfinite(a), a, walk)
