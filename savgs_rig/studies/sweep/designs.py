"""Batched LQR designs of a sweep: one gain per row of weights, on the filtered plant.

``lqr`` calls :func:`savgs_rig.control.batched.batch_lqr` (the plant LQR of
:func:`savgs_rig.control.synthesis.design_lqr`). ``lqr_filter_aware`` is solved here
(:func:`batch_filter_aware_lqr`): ``control.batched`` has no batched form of
:func:`savgs_rig.control.synthesis.filter_aware_lqr` (the 7-state plant with the
filter inside, no cross term). Its Hamiltonian solve follows ``batch_lqr``'s step by
step; if ``control.batched`` gains a generic batched Riccati solve, this one should
call it.
"""

from __future__ import annotations

import numpy as np

from savgs_rig.control import batched, synthesis
from savgs_rig.model import linear_model as lmod
from savgs_rig.studies.sweep.settings import DESIGN_CHUNK, SweepContext


def batch_filter_aware_lqr(lm: lmod.LinearModel, W: np.ndarray, cutoff_hz: float, gamma: float,
                           zeta: float, link_stroke_weight: float | None,
                           command_weight: float | None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`synthesis.filter_aware_lqr` for many weights at once.

    Returns K (G, 7) (NaN rows where no design exists) and solved (G,). The
    defaults of the link-stroke and command weights are the design's own
    (r2 Gamma^2 and r1 (c_eq Gamma/m_s)^2).

    The batched Riccati solve is ``control.batched.solve_lqr_batch`` (7 states, no
    cross term); what is the sweep's own is the filter-aware cost built here.
    """
    G = W.shape[0]
    A, B_v, _, rows = lmod.filtered_plant(lm, cutoff_hz, gamma, zeta)
    Cz = np.vstack([rows["body_acc"], rows["strut_defl"], rows["tyre_defl"]])
    Q = np.einsum("ki,gk,kj->gij", Cz, W, Cz)
    tr = np.trace(Q, axis1=1, axis2=2)
    if link_stroke_weight is None:
        qa = np.where(W[:, 1] > 0, W[:, 1] * gamma ** 2, 1e-6 * tr)
    else:
        qa = np.full(G, float(link_stroke_weight))
    if command_weight is None:
        rv = W[:, 0] * (lm.D[0] * gamma) ** 2
    else:
        rv = np.full(G, float(command_weight))
    Q[:, 5, 5] += qa
    K = np.full((G, 7), np.nan)
    ok = (rv > 0) & (qa > 0) & np.all(np.isfinite(W), axis=1) & np.all(W >= 0, axis=1)
    idx = np.flatnonzero(ok)
    if idx.size:
        # The one batched Riccati solve (its trust checks included); NaN rows fall
        # back to the single robust design below.
        K[idx] = batched.solve_lqr_batch(A, B_v, Q[idx], rv[idx])
    for g in np.flatnonzero(~np.all(np.isfinite(K), axis=1)):
        try:
            K[g] = synthesis.filter_aware_lqr(lm, W[g], cutoff_hz, gamma=gamma,
                                              link_stroke_weight=link_stroke_weight,
                                              command_weight=command_weight, zeta=zeta).K
        except synthesis.SynthesisError:
            K[g] = np.nan
    return K, np.all(np.isfinite(K), axis=1)


def design_gains(ctx: SweepContext, lm: lmod.LinearModel, W: np.ndarray, cutoff_hz: float,
                 gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Gains for each row of W on the filtered plant, as v = -Kz z (G, 7), and solved.

    The plant LQR u* = -K x becomes Kz = [K/Gamma, 0, 0, 0] (the SAVGS block
    integrates u*/Gamma into the link command).
    """
    Kz = np.full((W.shape[0], 7), np.nan)
    solved = np.zeros(W.shape[0], dtype=bool)
    for lo in range(0, W.shape[0], DESIGN_CHUNK):
        sl = slice(lo, lo + DESIGN_CHUNK)
        if ctx.design == "lqr":
            K, ok, _ = batched.batch_lqr(lm, W[sl], ctx.regularisation)
            Kz[sl, :4] = K / gamma
            Kz[sl, 4:] = np.where(ok[:, None], 0.0, np.nan)
        else:
            K, ok = batch_filter_aware_lqr(lm, W[sl], cutoff_hz, gamma, ctx.zeta,
                                           ctx.link_stroke_weight, ctx.command_weight)
            Kz[sl] = K
        solved[sl] = ok
    return Kz, solved
