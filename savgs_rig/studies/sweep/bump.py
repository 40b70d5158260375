"""Many designs simulated under the cam bump in one batched first-order-hold loop.

:func:`savgs_rig.model.lti.foh` discretises every loop (exact FOH at the scenario's timestep) and
:func:`simulate_foh` runs them all at once. This is the computation of
``control.batched._simulate_batch`` (``bump_grid``) with a faster layout and an
einsum matrix exponential (no BLAS call per matrix); the discretisation will move to
the shared routine that replaces the copies of this step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from savgs_rig.model import linear_model as lmod
from savgs_rig.model import lti
from savgs_rig.studies.sweep.loops import closed_loops, neutral_core
from savgs_rig.studies.sweep.settings import PC_KEYS, SweepContext
from savgs_rig.vehicle.configuration import G_ACC


def simulate_foh(Acl: np.ndarray, B_w: np.ndarray, rows: np.ndarray, w: np.ndarray,
                 dt: float, k0: int):
    """First-order-hold simulation of G loops at once from rest (as batched.bump_grid).

    The computation of ``batched._simulate_batch`` (not part of its stable API),
    with the designs along the last axis (~3x faster), discretised by the one exact
    FOH (``model.lti.foh`` with its einsum matrix exponential); the two agree to
    ~4e-11 relative on an 8 s bump (summation order), not bit for bit.

    Samples before ``k0`` have w = 0 and zero state. Returns the sum of squares,
    the maximum and the minimum of each output over all samples, each (G, O).
    """
    G, n, _ = Acl.shape
    Ad, B0, B1 = lti.foh(Acl, B_w, dt, expm=lti.expm_stack)  # B_w (n,) or (G, n)
    # Designs along the last axis: einsum over (i, j, g) runs ~3x faster than over
    # (g, i, j) for these 7x7 blocks. y_k+1 comes from z_k in the same product:
    # y_k+1 = (C Ad) z_k + (C B0) w_k + (C B1) (w_k+1 - w_k).
    Mz = np.concatenate([Ad, np.einsum("goi,gij->goj", rows, Ad)], axis=1)  # (G, n+O, n)
    Bz0 = np.concatenate([B0, np.einsum("goi,gi->go", rows, B0)], axis=1)
    Bz1 = np.concatenate([B1, np.einsum("goi,gi->go", rows, B1)], axis=1)
    Mz = np.ascontiguousarray(np.transpose(Mz, (1, 2, 0)))  # (n+O, n, G)
    Bz0, Bz1 = np.ascontiguousarray(Bz0.T), np.ascontiguousarray(Bz1.T)  # (n+O, G)
    O = rows.shape[1]
    z = np.zeros((n, G))
    ssq, ymax, ymin = np.zeros((O, G)), np.zeros((O, G)), np.zeros((O, G))
    for k in range(k0, w.size - 1):
        zy = np.einsum("ijg,jg->ig", Mz, z) + Bz0 * w[k] + Bz1 * (w[k + 1] - w[k])
        z, y = zy[:n], zy[n:]
        ssq += y * y
        np.maximum(ymax, y, out=ymax)
        np.minimum(ymin, y, out=ymin)
    ssq, ymax, ymin = ssq.T, ymax.T, ymin.T
    return ssq, ymax, ymin


def bump_time(ctx: SweepContext) -> tuple[np.ndarray, np.ndarray, int]:
    n_steps = int(math.ceil(ctx.duration / ctx.dt - 1e-9))
    t = np.arange(n_steps + 1) * ctx.dt
    w = ctx.road.velocity(t)
    nz = np.flatnonzero(w)
    k0 = max(int(nz[0]) - 1, 0) if nz.size else n_steps
    return t, w, k0


BUMP_OUTPUTS = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed",
                "link_angle_dev", "link_angle_cmd_dev", "torque_dyn")


@dataclass
class BumpJob:
    """Designs of one (configuration, gain set) waiting for the batched bump simulation."""

    ctx: SweepContext
    gamma: float
    G: int
    idx: np.ndarray          # designs simulated (stable ones)
    Acl: np.ndarray          # their loops (len(idx), 7, 7)
    B_w: np.ndarray          # (7,)
    rows: np.ndarray         # (len(idx), O, 7)
    stable: np.ndarray       # (G,)
    slowest: np.ndarray      # (G,)


def bump_job(ctx: SweepContext, lm: lmod.LinearModel, Kz: np.ndarray, solved: np.ndarray,
             cutoff_hz, gamma: float, passive: bool = False) -> BumpJob:
    """Build and check the loops of a set of designs (``passive``: Kz = 0, link locked)."""
    G = Kz.shape[0]
    stable = np.zeros(G, dtype=bool)
    slowest = np.full(G, np.nan)
    idx = np.flatnonzero(solved)
    Acl, B_w, rows, _ = closed_loops(lm, Kz[idx], np.broadcast_to(cutoff_hz, (G,))[idx], gamma,
                                     ctx.zeta)
    if passive:
        # With no command the link stays at rest: the loop is the passive plant
        # (its poles; the idle command integrator is not a mode of the run).
        slow = np.full(idx.size, float(np.max(np.linalg.eigvals(lm.A).real)))
    else:
        A = neutral_core(Acl, B_w, rows)[0] if ctx.design == "lqr" else Acl
        with np.errstate(all="ignore"):
            slow = np.max(np.linalg.eigvals(A).real, axis=1) if idx.size else np.zeros(0)
    slowest[idx] = slow
    st = slow < 0
    stable[idx] = st
    return BumpJob(ctx=ctx, gamma=gamma, G=G, idx=idx[st], Acl=Acl[st], B_w=B_w,
                   rows=rows[st], stable=stable, slowest=slowest)


def bump_run(jobs: list[BumpJob]) -> list[dict[str, np.ndarray]]:
    """Simulate the designs of all ``jobs`` under the cam bump at once.

    All jobs must share the road, duration and timestep (one scenario).
    """
    ctx = jobs[0].ctx
    t, w, k0 = bump_time(ctx)
    sizes = [j.idx.size for j in jobs]
    if sum(sizes):
        Acl = np.concatenate([j.Acl for j in jobs])
        B_w = np.concatenate([np.broadcast_to(j.B_w, (j.idx.size, 7)) for j in jobs])
        rows = np.concatenate([j.rows for j in jobs])
        ssq, mx, mn = simulate_foh(Acl, B_w, rows, w, ctx.dt, k0)
    out = []
    lo = 0
    for j, n in zip(jobs, sizes, strict=True):
        res = {f"rms_{k}": np.full(j.G, np.nan) for k in BUMP_OUTPUTS}
        ymax = {k: np.full(j.G, np.nan) for k in BUMP_OUTPUTS}
        ymin = {k: np.full(j.G, np.nan) for k in BUMP_OUTPUTS}
        if n:
            for i, k in enumerate(BUMP_OUTPUTS):
                res[f"rms_{k}"][j.idx] = np.sqrt(ssq[lo:lo + n, i] / t.size)
                ymax[k][j.idx] = mx[lo:lo + n, i]
                ymin[k][j.idx] = mn[lo:lo + n, i]
        lo += n
        T0 = j.ctx.cfg.m_s * G_ACC * j.gamma
        res["link_speed_peak"] = np.maximum(np.abs(ymax["link_speed"]),
                                            np.abs(ymin["link_speed"]))
        res["link_torque_peak"] = np.maximum(np.abs(T0 + ymax["torque_dyn"]),
                                             np.abs(T0 + ymin["torque_dyn"]))
        start = j.ctx.cfg.nominal_link
        res["link_angle_min"] = start + ymin["link_angle_dev"]
        res["link_angle_max"] = start + ymax["link_angle_dev"]
        res["link_cmd_min"] = start + ymin["link_angle_cmd_dev"]
        res["link_cmd_max"] = start + ymax["link_angle_cmd_dev"]
        for k in ("torque_dyn", "link_angle_dev", "link_angle_cmd_dev"):
            del res[f"rms_{k}"]
        res["stable"] = j.stable
        res["slowest_pole"] = j.slowest
        out.append(res)
    return out


def bump_stats(ctx: SweepContext, lm: lmod.LinearModel, Kz: np.ndarray, solved: np.ndarray,
               cutoff_hz, gamma: float) -> dict[str, np.ndarray]:
    """Each design's loop simulated under the cam bump (as :func:`batched.bump_grid`)."""
    return bump_run([bump_job(ctx, lm, Kz, solved, cutoff_hz, gamma)])[0]


def passive_job(ctx: SweepContext, lm: lmod.LinearModel) -> BumpJob:
    return bump_job(ctx, lm, np.zeros((1, 7)), np.ones(1, dtype=bool), ctx.cutoff_hz,
                    lm.gamma, passive=True)


def passive_from_run(st: dict[str, np.ndarray]) -> dict[str, float]:
    return {f"rms_{k}": float(st[f"rms_{k}"][0]) for k in PC_KEYS}
