"""Sweeps of LQR weights, filter bandwidth and geometry (SPEC sections 4, 5 and 7).

Three studies on the energy-equivalent linear model through the linearised SAVGS
block, each returning a JSON-ready dict and (with ``out_dir``) writing
``sweep.json``, ``sweep.csv`` and PNG plots:

``weights`` (:func:`sweep_weights`)
    A carpet over two of (r1, r2, r3) at a fixed third: the thesis's linear
    carpet (highway, r1 = 1, r2 and r3 over decades) and its multibody carpet
    (bump, r2 = 1, r1 1e-10..1e-3, r3 10..1e6).
``bandwidth`` (:func:`sweep_bandwidth`)
    The filter cut-off f_c (default 0.1..5 Hz, 25 log-spaced points) at the
    scenario's weights, with the loop's poles.
``geometry`` (:func:`sweep_geometry`)
    One geometry field of the configuration over given values: Gamma, R, k_eq,
    c_eq, strut free length, passive and active statistics, and the best comfort
    a small weight carpet finds within the link actuator's speed.

Statistics. On the highway (white road velocity of intensity V, eq. 3.66) every
number is exact: the stationary covariance of each closed loop from a Lyapunov
equation, batched over all designs of a sweep (:func:`carpet.batch_lqr` and
carpet's Kronecker Lyapunov solve); ``nrms_*`` are rms / sqrt(V) (the thesis's
normalised rms), ``rms_*`` the rms at the scenario's V. The link speed's "peak"
on the highway is its 3-sigma value (the 99.7 % rule the thesis applies to its
constraints). On the bump every design is simulated as :func:`carpet.bump_grid`
does (exact first-order-hold discretisation at the scenario's timestep, rms over
the whole run as the thesis's 8 s bump runs, peaks as they occur), all designs of
a sweep in one batched loop; the passive rig is the same loop with no command.

Speed (2-core machine under load): a 50 x 50 highway carpet 0.5 s (plant LQR) to
0.7-1.2 s (filter-aware), a 50 x 50 bump carpet 2.4-2.7 s, a 20-point geometry
sweep with its 12 x 12 carpets 1.6-2 s (highway) and 2-3 s (bump); the plots
add 0.5-2 s. :func:`run_benchmark` measures them.

Design. ``lqr`` is the thesis's plant LQR (:func:`savgs_rig.control.synthesis.design_lqr`,
regularised as the scenario says) closed through the filter
(:func:`savgs_rig.model.linear_model.augmented_loop`); ``lqr_filter_aware`` is
:func:`savgs_rig.control.synthesis.filter_aware_lqr` (the filter inside the design).
Both are solved for a whole grid at once from the stable invariant subspace of
the Hamiltonian; a point whose solution fails its check (Riccati residual,
closed-loop stability) is recomputed with the synthesis module's own function.

Link limits (SPEC section 4): a design whose link speed peak exceeds the MG996R's
no-load speed (:class:`savgs_rig.hardware.actuators.ServoMG996R`, 6.16 rad/s at 4.8 V) is
marked ``over_speed``; ``feasible`` also needs a stable loop, tyre deflection
rms not worse than passive (SPEC section 5: the passive rig itself breaks y3_max
on the highway), the body-to-wheel travel inside the rattle space (rms <=
y2_max / 3; "not worse than passive" would rule SAVGS out, its stroke adds to the
travel), the link torque under the stall torque and the link (on the bump also
its commanded angle, which the filter lets swing far wider) inside the link
range (:data:`FEASIBLE_MEANS`). The trade-off between comfort, road holding and
link speed is the result.

The link torque is T_SL = F* Gamma (eq. 3.3 with eq. 3.24; :mod:`savgs_rig.hardware.link_load`)
with F* = m_s g - k_eq x1 - c_eq dx1 at constant Gamma (the linearisation):
the static preload m_s g Gamma plus a Gaussian part, so its rms, the 3-sigma
peak and the power's mean and rms (Isserlis) follow from the covariance too.

Every sweep uses the linear model whatever the scenario's ``model`` says (a
multibody sweep would take minutes per point).
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from savgs_rig.control import batched as carpet
from savgs_rig.control import synthesis
from savgs_rig.errors import SweepError
from savgs_rig.model import linear_model as lmod
from savgs_rig.model.roads import WhiteNoiseHighway
from savgs_rig.vehicle import kinematics as km
from savgs_rig.vehicle.configuration import G_ACC, Configuration

SCHEMA = "savgs-rig.sweep/1"
KINDS = ("weights", "bandwidth", "geometry")
WEIGHT_NAMES = ("r1", "r2", "r3")
DESIGNS = ("lqr", "lqr_filter_aware")

#: Geometry fields a sweep may vary, with their unit (SI, as in Configuration).
GEOMETRY_FIELDS = {
    "l_sl": "m", "alpha_sl_min": "rad", "dg_y": "m", "dg_z": "m", "bc": "m", "ad": "m",
    "ab": "m", "theta_f": "rad", "dj": "m", "ej": "m", "ai_y": "m", "ai_z": "m",
    "cd_y": "m", "cd_z": "m", "nominal_link": "rad",
}

#: Default bandwidth sweep (SPEC section 7: f_c 0.1..5 Hz).
DEFAULT_CUTOFFS_HZ = (0.1, 5.0, 25)
#: Default carpets (SPEC section 7): (fixed weight, value, axes and their ranges).
DEFAULT_CARPETS = {
    "highway": {"fixed": ("r1", 1.0), "x": ("r2", 1e-2, 1e14, 33), "y": ("r3", 1e-2, 1e14, 33)},
    "bump": {"fixed": ("r2", 1.0), "x": ("r1", 1e-10, 1e-3, 29), "y": ("r3", 10.0, 1e6, 26)},
}
MAX_AXIS_POINTS = 200
MAX_GEOMETRY_POINTS = 200
_CHUNK = 2500  # designs per batched solve (memory: the Kronecker Lyapunov form is n^4)
_FAST_RESIDUAL_TOL = 1e-10

# Performance outputs compared with passive (PC, eq. 3.67).
_PC_KEYS = ("body_acc", "strut_defl", "susp_defl", "tyre_defl")
_RMS_KEYS = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed")
_UNITS = {"body_acc": "m/s^2", "strut_defl": "m", "susp_defl": "m", "tyre_defl": "m",
          "control_u": "m/s", "link_speed": "rad/s"}


# --- argument checking --------------------------------------------------------------

def parse_values(text: str, name: str, *, log: bool = True) -> np.ndarray:
    """Sweep values from a command-line string.

    ``"a,b,c"`` is a list; ``"lo:hi:n"`` n points from lo to hi, log-spaced when
    ``log`` (the default for weights and cut-offs) else linear; a fourth field
    ``:log`` or ``:lin`` chooses explicitly.

    Raises
    ------
    SweepError
        Naming ``name`` and what was expected.
    """
    s = str(text).strip()
    if not s:
        raise SweepError(f"{name}: expected 'a,b,c' or 'lo:hi:n[:log|lin]', found an empty value")
    if ":" in s:
        parts = s.split(":")
        if len(parts) not in (3, 4):
            raise SweepError(f"{name}: expected 'lo:hi:n[:log|lin]', found {s!r}")
        if len(parts) == 4:
            if parts[3] not in ("log", "lin"):
                raise SweepError(f"{name}: spacing must be 'log' or 'lin', found {parts[3]!r}")
            log = parts[3] == "log"
        try:
            lo, hi = float(parts[0]), float(parts[1])
            n = int(parts[2])
        except ValueError:
            raise SweepError(f"{name}: expected numbers in 'lo:hi:n', found {s!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise SweepError(f"{name}: range ends must be finite, found {s!r}")
        if n < 1:
            raise SweepError(f"{name}: need n >= 1 points, found {n}")
        if log:
            if not (lo > 0 and hi > 0):
                raise SweepError(f"{name}: a log range needs lo, hi > 0, found {s!r} "
                                 f"(add ':lin' for a linear range)")
            return np.logspace(math.log10(lo), math.log10(hi), n)
        return np.linspace(lo, hi, n)
    try:
        return np.array([float(v) for v in s.split(",")])
    except ValueError:
        raise SweepError(f"{name}: expected comma-separated numbers, found {s!r}") from None


def _axis(values, name: str, *, positive: bool, limit: int = MAX_AXIS_POINTS,
          minimum: float | None = None) -> np.ndarray:
    if isinstance(values, str):
        values = parse_values(values, name)
    try:
        v = np.atleast_1d(np.asarray(values, dtype=float))
    except (TypeError, ValueError):
        raise SweepError(f"{name}: expected a list of numbers, found {values!r}") from None
    if v.ndim != 1 or v.size == 0:
        raise SweepError(f"{name}: expected a non-empty 1-d list of numbers, found shape "
                         f"{v.shape}")
    if v.size > limit:
        raise SweepError(f"{name}: at most {limit} values, found {v.size}")
    if not np.all(np.isfinite(v)):
        raise SweepError(f"{name}: values must be finite, found {v[~np.isfinite(v)][0]}")
    if positive and np.any(v <= 0):
        raise SweepError(f"{name}: values must be > 0, found {v[v <= 0][0]:g}")
    if minimum is not None and np.any(v < minimum):
        raise SweepError(f"{name}: values must be >= {minimum:g}, found {v[v < minimum][0]:g}")
    return v


# --- the scenario's setting -----------------------------------------------------------

@dataclass(frozen=True)
class _Context:
    """Everything a sweep derives once from the scenario."""

    scn: object
    cfg: Configuration
    road_type: str
    road: object
    V: float | None         # highway intensity [m^2/s]
    design: str
    cutoff_hz: float
    zeta: float
    weights: tuple[float, float, float]
    regularisation: float
    link_stroke_weight: float | None
    command_weight: float | None
    max_speed: float        # link actuator's no-load speed [rad/s]
    max_torque: float       # its stall torque [N m]
    link_range: tuple[float, float]
    duration: float
    dt: float
    other_config: str


def _context(scn, design: str | None) -> _Context:
    from savgs_rig.hardware.actuators import ServoMG996R
    from savgs_rig.runner import configuration_for, road_for

    road_type = scn.road.type
    if road_type not in ("highway", "bump"):
        raise SweepError(f"road.type: sweeps support 'highway' (exact statistics) and 'bump' "
                         f"(simulated), found {road_type!r}")
    c = scn.controller
    if design is None:
        design = c.type if c.type in DESIGNS else "lqr"
    if design not in DESIGNS:
        raise SweepError(f"design: unknown value {design!r}; valid: {', '.join(DESIGNS)}")
    road = road_for(scn)
    V = road.intensity if isinstance(road, WhiteNoiseHighway) else None
    lim = ServoMG996R().limits
    return _Context(
        scn=scn, cfg=configuration_for(scn), road_type=road_type, road=road, V=V,
        design=design, cutoff_hz=float(c.cutoff_hz), zeta=lmod.DEFAULT_ZETA,
        weights=(c.weights.r1, c.weights.r2, c.weights.r3),
        regularisation=float(c.regularisation), link_stroke_weight=c.link_stroke_weight,
        command_weight=c.command_weight, max_speed=float(lim.max_speed),
        max_torque=float(lim.max_torque),
        link_range=tuple(math.radians(v) for v in c.link_range_deg),
        duration=float(scn.duration_s), dt=float(scn.timestep_s),
        other_config="C2" if scn.configuration == "C1" else "C1")


def _other_cfg(ctx: _Context) -> Configuration:
    from savgs_rig.runner import configuration_for

    return configuration_for(ctx.scn.model_copy(update={"configuration": ctx.other_config}))


# --- batched designs ------------------------------------------------------------------

def _batch_filter_aware(lm: lmod.LinearModel, W: np.ndarray, cutoff_hz: float, gamma: float,
                        zeta: float, link_stroke_weight: float | None,
                        command_weight: float | None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`synthesis.filter_aware_lqr` for many weights at once.

    Returns K (G, 7) (NaN rows where no design exists) and solved (G,). The
    defaults of the link-stroke and command weights are the design's own
    (r2 Gamma^2 and r1 (c_eq Gamma/m_s)^2).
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
        s = 1.0 / np.maximum(np.linalg.norm(Q[idx], axis=(1, 2)), rv[idx])
        Qs, Rs = Q[idx] * s[:, None, None], rv[idx] * s
        n = 7
        H = np.zeros((idx.size, 2 * n, 2 * n))
        H[:, :n, :n] = A
        H[:, :n, n:] = -np.outer(B_v, B_v)[None] / Rs[:, None, None]
        H[:, n:, :n] = -Qs
        H[:, n:, n:] = -A.T
        with np.errstate(all="ignore"):
            lam, vec = np.linalg.eig(H)
            order = np.argsort(lam.real, axis=1)[:, :n]
            good = np.sum(lam.real < 0, axis=1) == n
            V = np.take_along_axis(vec, order[:, None, :], axis=2)
            U1, U2 = V[:, :n, :], V[:, n:, :]
            P = np.zeros((idx.size, n, n))
            if np.any(good):
                Pg = np.real(np.linalg.solve(np.transpose(U1[good], (0, 2, 1)),
                                             np.transpose(U2[good], (0, 2, 1))))
                P[good] = 0.5 * (Pg + np.transpose(Pg, (0, 2, 1)))
                good[good] &= np.linalg.cond(U1[good]) < 1e12
            Ks = np.einsum("i,gij->gj", B_v, P) / Rs[:, None]
            PB = np.einsum("gij,j->gi", P, B_v)
            T = np.einsum("gi,gj->gij", PB, PB) / Rs[:, None, None]
            AtP = np.einsum("ji,gjk->gik", A, P)
            PA = np.einsum("gij,jk->gik", P, A)
            scale = (np.linalg.norm(AtP, axis=(1, 2)) + np.linalg.norm(PA, axis=(1, 2))
                     + np.linalg.norm(T, axis=(1, 2)) + np.linalg.norm(Qs, axis=(1, 2)))
            rel = np.linalg.norm(AtP + PA - T + Qs, axis=(1, 2)) / scale
            Acl = A[None] - B_v[None, :, None] * Ks[:, None, :]
            maxre = np.max(np.linalg.eigvals(Acl).real, axis=1)
            good &= np.isfinite(rel) & (rel < _FAST_RESIDUAL_TOL) & (maxre < 0)
            good &= np.all(np.isfinite(Ks), axis=1)
        K[idx[good]] = Ks[good]
    for g in np.flatnonzero(~np.all(np.isfinite(K), axis=1)):
        try:
            K[g] = synthesis.filter_aware_lqr(lm, W[g], cutoff_hz, gamma=gamma,
                                              link_stroke_weight=link_stroke_weight,
                                              command_weight=command_weight, zeta=zeta).K
        except synthesis.SynthesisError:
            K[g] = np.nan
    return K, np.all(np.isfinite(K), axis=1)


def _designs(ctx: _Context, lm: lmod.LinearModel, W: np.ndarray, cutoff_hz: float,
             gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Gains for each row of W on the filtered plant, as v = -Kz z (G, 7), and solved.

    The plant LQR u* = -K x becomes Kz = [K/Gamma, 0, 0, 0] (the SAVGS block
    integrates u*/Gamma into the link command).
    """
    Kz = np.full((W.shape[0], 7), np.nan)
    solved = np.zeros(W.shape[0], dtype=bool)
    for lo in range(0, W.shape[0], _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        if ctx.design == "lqr":
            K, ok, _ = carpet.batch_lqr(lm, W[sl], ctx.regularisation)
            Kz[sl, :4] = K / gamma
            Kz[sl, 4:] = np.where(ok[:, None], 0.0, np.nan)
        else:
            K, ok = _batch_filter_aware(lm, W[sl], cutoff_hz, gamma, ctx.zeta,
                                        ctx.link_stroke_weight, ctx.command_weight)
            Kz[sl] = K
        solved[sl] = ok
    return Kz, solved


# --- closed loops, batched ------------------------------------------------------------

def _loops(lm: lmod.LinearModel, Kz: np.ndarray, cutoff_hz, gamma: float, zeta: float):
    """Closed filtered loops (G, 7, 7), B_w (7,), output rows (G, O, 7) and their names.

    ``cutoff_hz`` may be one value or one per design. Rows: the performance
    outputs of :func:`linear_model.filtered_plant` and the link torque's
    dynamic part t = -Gamma (k_eq x1 + c_eq dx1), dx1 = dz_s - u - dz_u.
    """
    G = Kz.shape[0]
    fcs = np.broadcast_to(np.asarray(cutoff_hz, dtype=float), (G,))
    names = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed",
             "link_angle_dev", "link_angle_cmd_dev", "torque_dyn")
    Acl = np.empty((G, 7, 7))
    rows = np.empty((G, len(names), 7))
    e = np.eye(7)
    torque = -gamma * (lm.k_eq * e[0] + lm.c_eq * (e[2] - e[3] - gamma * e[6]))
    Kn = np.nan_to_num(Kz)
    B_w = None
    for fc in np.unique(fcs):
        sel = fcs == fc
        A, B_v, B_w, r = lmod.filtered_plant(lm, float(fc), gamma, zeta)
        Acl[sel] = A[None] - B_v[None, :, None] * Kn[sel][:, None, :]
        rows[sel] = np.vstack([r[k] for k in names[:-1]] + [torque])
    if B_w is None:  # no designs: B_w does not depend on the cut-off
        B_w = lmod.filtered_plant(lm, 1.0, gamma, zeta)[2]
    return Acl, B_w, rows, names


def _core(Acl: np.ndarray, B_w: np.ndarray, rows: np.ndarray):
    """Quotient by the neutral mode alpha* = alpha = const of the plant-LQR loop.

    Core coordinates [x, alpha* - alpha, dalpha]; valid for gains with no weight
    on alpha* and alpha (the plant LQR). Rows blind to the mode (r_a* + r_a = 0)
    map to [r_x, r_a*, r_da]; the others (susp_defl, the angles) random-walk and
    their core rows are meaningless (NaN).
    """
    # T maps z to core coordinates, S (7x6) lifts a core vector to a representative z.
    T = np.zeros((6, 7))
    T[:4, :4] = np.eye(4)
    T[4, 4], T[4, 5] = 1.0, -1.0
    T[5, 6] = 1.0
    S = np.zeros((7, 6))
    S[:4, :4] = np.eye(4)
    S[4, 4] = 1.0
    S[6, 5] = 1.0
    Ac = np.einsum("ij,gjk,kl->gil", T, Acl, S)
    blind = np.abs(rows[:, :, 4] + rows[:, :, 5]) == 0.0
    crow = rows @ S
    crow[~blind] = np.nan
    return Ac, T @ B_w, crow


def _highway_stats(ctx: _Context, lm: lmod.LinearModel, Kz: np.ndarray, solved: np.ndarray,
                   cutoff_hz, gamma: float) -> dict[str, np.ndarray]:
    """Exact white-noise statistics of each design's loop (NaN where unstable).

    Returns arrays (G,): ``nrms_<out>`` at unit intensity, ``rms_<out>`` at the
    scenario's V, ``stable``, ``slowest_pole``, the link's speed, torque and power
    statistics and (plant LQR) ``link_drift_rad_per_m``.
    """
    G = Kz.shape[0]
    V = ctx.V
    out = {f"nrms_{k}": np.full(G, np.nan) for k in _RMS_KEYS}
    extra = ("link_angle_dev", "link_angle_cmd_dev")
    out.update({f"nrms_{k}": np.full(G, np.nan) for k in extra})
    stable = np.zeros(G, dtype=bool)
    slowest = np.full(G, np.nan)
    drift = np.full(G, np.nan if ctx.design == "lqr" else 0.0)
    tq_var = np.full(G, np.nan)
    cov_tw = np.full(G, np.nan)
    idx = np.flatnonzero(solved)
    for lo in range(0, idx.size, _CHUNK):
        gi = idx[lo:lo + _CHUNK]
        Acl, B_w, rows, names = _loops(lm, Kz[gi], np.broadcast_to(cutoff_hz, (G,))[gi],
                                       gamma, ctx.zeta)
        if ctx.design == "lqr":
            A, b, R = _core(Acl, B_w, rows)
        else:
            A, b, R = Acl, B_w, rows
        with np.errstate(all="ignore"):
            slow = np.max(np.linalg.eigvals(A).real, axis=1)
        slowest[gi] = slow
        st = slow < 0
        stable[gi] = st
        if not np.any(st):
            continue
        S = carpet._batch_lyapunov(A[st], b)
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
    for k in (*_RMS_KEYS, *extra):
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
    res["link_angle_3sigma"] = _link_angle_3sigma(ctx, res)
    return res


def _expm_batch(M: np.ndarray) -> np.ndarray:
    """exp(M) for a stack of small matrices (G, n, n): scaling and squaring, Taylor.

    Written with einsum (no BLAS call per matrix): ``scipy.linalg.expm`` on one
    9x9 matrix costs ~25 us single-threaded but ~8 ms when OpenBLAS threads
    contend on a loaded machine, which made a few hundred designs take seconds.
    Each matrix is scaled by 2^-s to a 1-norm <= 1/2, where the Taylor series to
    order 18 is exact to rounding (0.5^19/19! ~ 2e-23), then squared s times.
    """
    norm = np.max(np.sum(np.abs(M), axis=1), axis=1)
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.5))).astype(int)
    X = M / (2.0 ** s)[:, None, None]
    n = M.shape[1]
    eye = np.broadcast_to(np.eye(n), M.shape)
    E = eye.copy()
    for k in range(18, 0, -1):  # Horner: I + X/1 (I + X/2 (I + ...))
        E = eye + np.einsum("gij,gjk->gik", X, E) / k
    for i in range(int(s.max())):
        sq = np.einsum("gij,gjk->gik", E, E)
        E = np.where((s > i)[:, None, None], sq, E)
    return E


def _simulate_foh(Acl: np.ndarray, B_w: np.ndarray, rows: np.ndarray, w: np.ndarray,
                  dt: float, k0: int):
    """First-order-hold simulation of G loops at once from rest (as carpet.bump_grid).

    Samples before ``k0`` have w = 0 and zero state. Returns the sum of squares,
    the maximum and the minimum of each output over all samples, each (G, O).
    """
    G, n, _ = Acl.shape
    M = np.zeros((G, n + 2, n + 2))
    M[:, :n, :n] = Acl * dt
    M[:, :n, n] = B_w * dt  # (n,) or (G, n)
    M[:, n, n + 1] = 1.0
    E = _expm_batch(M)
    # Designs along the last axis: einsum over (i, j, g) runs ~3x faster than over
    # (g, i, j) for these 7x7 blocks. y_k+1 comes from z_k in the same product:
    # y_k+1 = (C Ad) z_k + (C B0) w_k + (C B1) (w_k+1 - w_k).
    Ad, B0, B1 = E[:, :n, :n], E[:, :n, n], E[:, :n, n + 1]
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


def _bump_time(ctx: _Context) -> tuple[np.ndarray, np.ndarray, int]:
    n_steps = int(math.ceil(ctx.duration / ctx.dt - 1e-9))
    t = np.arange(n_steps + 1) * ctx.dt
    w = ctx.road.velocity(t)
    nz = np.flatnonzero(w)
    k0 = max(int(nz[0]) - 1, 0) if nz.size else n_steps
    return t, w, k0


_BUMP_NAMES = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed",
               "link_angle_dev", "link_angle_cmd_dev", "torque_dyn")


@dataclass
class _BumpJob:
    """Designs of one (configuration, gain set) waiting for the batched bump simulation."""

    ctx: _Context
    gamma: float
    G: int
    idx: np.ndarray          # designs simulated (stable ones)
    Acl: np.ndarray          # their loops (len(idx), 7, 7)
    B_w: np.ndarray          # (7,)
    rows: np.ndarray         # (len(idx), O, 7)
    stable: np.ndarray       # (G,)
    slowest: np.ndarray      # (G,)


def _bump_job(ctx: _Context, lm: lmod.LinearModel, Kz: np.ndarray, solved: np.ndarray,
              cutoff_hz, gamma: float, passive: bool = False) -> _BumpJob:
    """Build and check the loops of a set of designs (``passive``: Kz = 0, link locked)."""
    G = Kz.shape[0]
    stable = np.zeros(G, dtype=bool)
    slowest = np.full(G, np.nan)
    idx = np.flatnonzero(solved)
    Acl, B_w, rows, _ = _loops(lm, Kz[idx], np.broadcast_to(cutoff_hz, (G,))[idx], gamma,
                               ctx.zeta)
    if passive:
        # With no command the link stays at rest: the loop is the passive plant
        # (its poles; the idle command integrator is not a mode of the run).
        slow = np.full(idx.size, float(np.max(np.linalg.eigvals(lm.A).real)))
    else:
        A = _core(Acl, B_w, rows)[0] if ctx.design == "lqr" else Acl
        with np.errstate(all="ignore"):
            slow = np.max(np.linalg.eigvals(A).real, axis=1) if idx.size else np.zeros(0)
    slowest[idx] = slow
    st = slow < 0
    stable[idx] = st
    return _BumpJob(ctx=ctx, gamma=gamma, G=G, idx=idx[st], Acl=Acl[st], B_w=B_w,
                    rows=rows[st], stable=stable, slowest=slowest)


def _bump_run(jobs: list[_BumpJob]) -> list[dict[str, np.ndarray]]:
    """Simulate the designs of all ``jobs`` under the cam bump at once.

    All jobs must share the road, duration and timestep (one scenario).
    """
    ctx = jobs[0].ctx
    t, w, k0 = _bump_time(ctx)
    sizes = [j.idx.size for j in jobs]
    if sum(sizes):
        Acl = np.concatenate([j.Acl for j in jobs])
        B_w = np.concatenate([np.broadcast_to(j.B_w, (j.idx.size, 7)) for j in jobs])
        rows = np.concatenate([j.rows for j in jobs])
        ssq, mx, mn = _simulate_foh(Acl, B_w, rows, w, ctx.dt, k0)
    out = []
    lo = 0
    for j, n in zip(jobs, sizes, strict=True):
        res = {f"rms_{k}": np.full(j.G, np.nan) for k in _BUMP_NAMES}
        ymax = {k: np.full(j.G, np.nan) for k in _BUMP_NAMES}
        ymin = {k: np.full(j.G, np.nan) for k in _BUMP_NAMES}
        if n:
            for i, k in enumerate(_BUMP_NAMES):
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


def _bump_stats(ctx: _Context, lm: lmod.LinearModel, Kz: np.ndarray, solved: np.ndarray,
                cutoff_hz, gamma: float) -> dict[str, np.ndarray]:
    """Each design's loop simulated under the cam bump (as :func:`carpet.bump_grid`)."""
    return _bump_run([_bump_job(ctx, lm, Kz, solved, cutoff_hz, gamma)])[0]


def _passive_job(ctx: _Context, lm: lmod.LinearModel) -> _BumpJob:
    return _bump_job(ctx, lm, np.zeros((1, 7)), np.ones(1, dtype=bool), ctx.cutoff_hz,
                     lm.gamma, passive=True)


def _passive_from(st: dict[str, np.ndarray]) -> dict[str, float]:
    return {f"rms_{k}": float(st[f"rms_{k}"][0]) for k in _PC_KEYS}


def _passive(ctx: _Context, lm: lmod.LinearModel) -> dict[str, float]:
    """Passive statistics of ``lm`` on the scenario's road (rms_*, and nrms_* on the highway)."""
    if ctx.road_type == "highway":
        n = lmod.normalised_rms(lmod.passive_loop(lm))
        out = {f"nrms_{k}": float(n[k]) for k in _PC_KEYS}
        out.update({f"rms_{k}": float(n[k]) * math.sqrt(ctx.V) for k in _PC_KEYS})
        return out
    return _passive_from(_bump_run([_passive_job(ctx, lm)])[0])


def _stats(ctx, lm, Kz, solved, cutoff_hz, gamma):
    if ctx.road_type == "highway":
        return _highway_stats(ctx, lm, Kz, solved, cutoff_hz, gamma)
    return _bump_stats(ctx, lm, Kz, solved, cutoff_hz, gamma)


def _judge(ctx: _Context, st: dict[str, np.ndarray], passive: dict[str, float],
           other_passive: dict[str, float] | None) -> dict[str, np.ndarray]:
    """PC against passive, the speed mark and the feasibility verdict, per design."""
    key = "nrms" if ctx.road_type == "highway" else "rms"
    out = {}
    with np.errstate(invalid="ignore", divide="ignore"):
        for k in _PC_KEYS:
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


def _link_angle_3sigma(ctx: _Context, st: dict[str, np.ndarray]) -> np.ndarray:
    """3-sigma link-angle excursion on the highway [rad].

    Stationary (filter-aware): 3 rms. Drifting (plant LQR): the link follows the
    road height, a random walk of variance V t, so over the scenario's run the
    leading term is 3 |drift| sqrt(V T).
    """
    a = 3.0 * st["rms_link_angle_dev"]
    walk = 3.0 * np.abs(st["link_drift_rad_per_m"]) * math.sqrt(ctx.V * ctx.duration)
    return np.where(np.isfinite(a), a, walk)


# --- tables ---------------------------------------------------------------------------

def _clean(v):
    """A JSON/CSV-ready scalar: None for NaN and inf, plain bool/float otherwise."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    return v


def _columns(ctx: _Context, st: dict, judged: dict) -> list[str]:
    key = "nrms" if ctx.road_type == "highway" else "rms"
    cols = [f"{key}_{k}" for k in _RMS_KEYS]
    if key == "nrms":
        cols += [f"rms_{k}" for k in _RMS_KEYS]
    cols += [k for k in ("link_speed_peak", "link_torque_rms", "link_torque_peak",
                         "link_power_rms", "link_power_mean", "link_angle_3sigma",
                         "link_drift_rad_per_m", "link_angle_min", "link_angle_max",
                         "link_cmd_min", "link_cmd_max") if k in st]
    cols += ["stable", "slowest_pole"]
    cols += list(judged)
    return cols


def _rows(columns: list[str], prefix: dict[str, np.ndarray], data: dict[str, np.ndarray],
          n: int) -> list[dict]:
    out = []
    for g in range(n):
        row = {k: _clean(v[g]) for k, v in prefix.items()}
        row.update({k: _clean(data[k][g]) for k in columns})
        out.append(row)
    return out


def _best(points: list[dict], where: str | None) -> dict | None:
    """The point of largest body-acceleration PC among those with ``where`` true."""
    cand = [p for p in points if p.get("pc_body_acc") is not None
            and (where is None or p.get(where))]
    return max(cand, key=lambda p: p["pc_body_acc"]) if cand else None


def _units(ctx: _Context) -> dict[str, str]:
    u = {}
    for k, unit in _UNITS.items():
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


def _header(ctx: _Context, kind: str) -> dict:
    scn = ctx.scn
    d = {
        "schema": SCHEMA,
        "kind": kind,
        "scenario": {"name": scn.name, "configuration": scn.configuration,
                     "scenario_model": scn.model, "k_eq_form": scn.k_eq_form},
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


# --- the sweeps -----------------------------------------------------------------------

def sweep_weights(scn, *, x_axis: str | None = None, x_values=None, y_axis: str | None = None,
                  y_values=None, fixed_value: float | None = None, design: str | None = None,
                  out_dir: str | Path | None = None, plots: bool = True) -> dict:
    """Carpet of LQR designs over two weights at a fixed third.

    Parameters
    ----------
    scn : scenario.Scenario
        Configuration, road (highway or bump), cut-off, regularisation, link range.
    x_axis, y_axis : {"r1", "r2", "r3"}, optional
        The swept weights; default (r2, r3) on the highway, (r1, r3) on the bump.
    x_values, y_values : array_like or str, optional
        Their values (> 0; a string as :func:`parse_values`); default
        :data:`DEFAULT_CARPETS`.
    fixed_value : float, optional
        The third weight; default 1 (SPEC section 7: r1 = 1 on the highway,
        r2 = 1 on the bump), or the scenario's own value if the axes differ
        from the defaults.
    design : {"lqr", "lqr_filter_aware"}, optional
        Default the scenario's controller type (``lqr`` if passive).
    out_dir : path, optional
        Write sweep.json, sweep.csv, carpet.png and tradeoff.png there.
    plots : bool
        Write the PNGs too.

    Returns
    -------
    dict
        The header (scenario, road, design, limits), ``grid`` (axes), ``passive``,
        ``points`` (one row per design, x-major), ``best_feasible``,
        ``best_stable``, ``scenario_design`` and ``wall_s``.
    """
    t0 = time.perf_counter()
    ctx = _context(scn, design)
    dflt = DEFAULT_CARPETS[ctx.road_type]
    x_axis = dflt["x"][0] if x_axis is None else x_axis
    y_axis = dflt["y"][0] if y_axis is None else y_axis
    for name, v in (("x_axis", x_axis), ("y_axis", y_axis)):
        if v not in WEIGHT_NAMES:
            raise SweepError(f"{name}: unknown weight {v!r}; valid: {', '.join(WEIGHT_NAMES)}")
    if x_axis == y_axis:
        raise SweepError(f"y_axis: must differ from x_axis, both are {x_axis!r}")
    fixed = next(w for w in WEIGHT_NAMES if w not in (x_axis, y_axis))

    def axis_default(name):
        for key in ("x", "y"):
            if dflt[key][0] == name:
                _, lo, hi, n = dflt[key]
                return np.logspace(math.log10(lo), math.log10(hi), n)
        return np.logspace(-2, 12, 29)

    xv = axis_default(x_axis) if x_values is None else _axis(x_values, "x_values",
                                                              positive=True)
    yv = axis_default(y_axis) if y_values is None else _axis(y_values, "y_values",
                                                              positive=True)
    if fixed_value is None:
        fixed_value = dflt["fixed"][1] if fixed == dflt["fixed"][0] else \
            ctx.weights[WEIGHT_NAMES.index(fixed)]
    fixed_value = float(fixed_value)
    if not (math.isfinite(fixed_value) and fixed_value >= 0):
        raise SweepError(f"fixed_value: {fixed} must be finite and >= 0, found {fixed_value}")
    lm = lmod.build_linear_model(ctx.cfg, k_eq_form=ctx.scn.k_eq_form)
    nx, ny = xv.size, yv.size
    W = np.empty((nx * ny, 3))
    W[:, WEIGHT_NAMES.index(x_axis)] = np.repeat(xv, ny)
    W[:, WEIGHT_NAMES.index(y_axis)] = np.tile(yv, nx)
    W[:, WEIGHT_NAMES.index(fixed)] = fixed_value
    Kz, solved = _designs(ctx, lm, W, ctx.cutoff_hz, lm.gamma)
    st = _stats(ctx, lm, Kz, solved, ctx.cutoff_hz, lm.gamma)
    passive = _passive(ctx, lm)
    other = _passive(ctx, lmod.build_linear_model(_other_cfg(ctx), k_eq_form=scn.k_eq_form))
    judged = _judge(ctx, st, passive, other)
    cols = _columns(ctx, st, judged)
    data = {**st, **judged}
    points = _rows(cols, {"r1": W[:, 0], "r2": W[:, 1], "r3": W[:, 2], "solved": solved},
                   data, W.shape[0])
    res = _header(ctx, "weights")
    res.update({
        "gamma_m_per_rad": lm.gamma,
        "grid": {"x_axis": x_axis, "x_values": xv.tolist(), "y_axis": y_axis,
                 "y_values": yv.tolist(), "fixed": fixed, "fixed_value": fixed_value,
                 "order": "x-major: point i*len(y)+j has x_values[i], y_values[j]"},
        "passive": passive,
        f"passive_{ctx.other_config}": other,
        "units": _units(ctx),
        "counts": {"points": len(points), "solved": int(solved.sum()),
                   "stable": int(np.sum(st["stable"])),
                   "over_speed": int(np.sum(judged["over_speed"])),
                   "feasible": int(np.sum(judged["feasible"]))},
        "best_feasible": _best(points, "feasible"),
        "best_stable": _best(points, "stable"),
        "scenario_design": _scenario_point(ctx, lm, passive, other),
        "points": points,
        "columns": ["r1", "r2", "r3", "solved", *cols],
    })
    res["wall_s"] = time.perf_counter() - t0
    if out_dir is not None:
        write_outputs(res, out_dir, plots=plots)
    return res


def _scenario_point(ctx: _Context, lm, passive, other) -> dict | None:
    """The scenario's own design at its weights (None when passive or not designable)."""
    if ctx.scn.controller.type == "passive":
        return None
    W = np.array([ctx.weights], dtype=float)
    Kz, ok = _designs(ctx, lm, W, ctx.cutoff_hz, lm.gamma)
    if not ok[0]:
        return None
    st = _stats(ctx, lm, Kz, ok, ctx.cutoff_hz, lm.gamma)
    judged = _judge(ctx, st, passive, other)
    cols = _columns(ctx, st, judged)
    return _rows(cols, {"r1": W[:, 0], "r2": W[:, 1], "r3": W[:, 2]}, {**st, **judged}, 1)[0]


def sweep_bandwidth(scn, *, cutoffs_hz=None, design: str | None = None,
                    out_dir: str | Path | None = None, plots: bool = True) -> dict:
    """The SAVGS filter's cut-off f_c swept at the scenario's weights.

    Parameters
    ----------
    scn : scenario.Scenario
        An active controller (or pass ``design``); its weights are used.
    cutoffs_hz : array_like or str, optional
        Cut-offs f_c [Hz] (> 0); default 0.1..5 Hz, 25 log-spaced points.
    design : {"lqr", "lqr_filter_aware"}, optional
        Default the scenario's controller type. The plant LQR's gain does not
        depend on f_c; the filter-aware design is redone at every f_c.

    Returns
    -------
    dict
        Header, ``passive``, ``points`` (one per f_c: statistics, PC, link,
        ``poles`` as [re, im] pairs [1/s]), ``ideal`` (plant LQR only: the loop
        without the filter, the limit f_c -> inf) and ``wall_s``.
    """
    t0 = time.perf_counter()
    if design is None and scn.controller.type not in DESIGNS:
        raise SweepError(f"controller.type: a bandwidth sweep needs an active controller "
                         f"({', '.join(DESIGNS)}) or a design, found "
                         f"{scn.controller.type!r}")
    ctx = _context(scn, design)
    fc = np.logspace(math.log10(DEFAULT_CUTOFFS_HZ[0]), math.log10(DEFAULT_CUTOFFS_HZ[1]),
                     DEFAULT_CUTOFFS_HZ[2]) if cutoffs_hz is None else \
        _axis(cutoffs_hz, "cutoffs_hz", positive=True)
    lm = lmod.build_linear_model(ctx.cfg, k_eq_form=scn.k_eq_form)
    W = np.repeat(np.array([ctx.weights], dtype=float), fc.size, axis=0)
    if ctx.design == "lqr":
        Kz, solved = _designs(ctx, lm, W, fc[0], lm.gamma)
    else:
        Kz = np.full((fc.size, 7), np.nan)
        solved = np.zeros(fc.size, dtype=bool)
        for i, f in enumerate(fc):
            Kz[i:i + 1], solved[i:i + 1] = _designs(ctx, lm, W[i:i + 1], float(f), lm.gamma)
    if not np.any(solved):
        raise SweepError(f"controller.weights: no {ctx.design} design exists for weights "
                         f"{ctx.weights} at any cut-off")
    st = _stats(ctx, lm, Kz, solved, fc, lm.gamma)
    passive = _passive(ctx, lm)
    other = _passive(ctx, lmod.build_linear_model(_other_cfg(ctx), k_eq_form=scn.k_eq_form))
    judged = _judge(ctx, st, passive, other)
    cols = _columns(ctx, st, judged)
    points = _rows(cols, {"cutoff_hz": fc, "solved": solved}, {**st, **judged}, fc.size)
    for i, p in enumerate(points):
        loop = _loop_system(ctx, lm, Kz[i], float(fc[i])) if solved[i] else None
        p["poles"] = None if loop is None else [[float(z.real), float(z.imag)]
                                                for z in lmod.loop_poles(loop)]
    res = _header(ctx, "bandwidth")
    res.update({"weights": list(ctx.weights), "gamma_m_per_rad": lm.gamma,
                "cutoffs_hz": fc.tolist(), "passive": passive,
                f"passive_{ctx.other_config}": other, "units": _units(ctx),
                "ideal": _ideal(ctx, lm, Kz[0] * lm.gamma, passive)
                if ctx.design == "lqr" and solved[0] else None,
                "best_feasible": _best(points, "feasible"), "points": points,
                "columns": ["cutoff_hz", "solved", *cols]})
    res["wall_s"] = time.perf_counter() - t0
    if out_dir is not None:
        write_outputs(res, out_dir, plots=plots)
    return res


def _loop_system(ctx: _Context, lm, kz: np.ndarray, cutoff_hz: float) -> lmod.LoopSystem:
    if ctx.design == "lqr":
        return lmod.augmented_loop(lm, kz[:4] * lm.gamma, cutoff_hz, zeta=ctx.zeta)
    return lmod.filter_aware_loop(lm, kz, cutoff_hz, zeta=ctx.zeta)


def _ideal(ctx: _Context, lm, K: np.ndarray, passive: dict) -> dict:
    """The plant LQR without the filter (u = u*): the limit f_c -> inf."""
    loop = lmod.ideal_loop(lm, K[:4])
    if ctx.road_type == "highway":
        n = lmod.normalised_rms(loop)
        out = {f"nrms_{k}": n[k] for k in ("body_acc", "strut_defl", "tyre_defl",
                                            "control_u")}
        key = "nrms"
    else:
        t, w, _ = _bump_time(ctx)
        run = lmod.simulate_lti(loop, w, ctx.dt, hold="foh")
        out = {f"rms_{k}": float(np.sqrt(np.mean(run.outputs[k] ** 2)))
               for k in ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u")}
        key = "rms"
    for k in ("body_acc", "strut_defl", "tyre_defl"):
        out[f"pc_{k}"] = (1.0 - out[f"{key}_{k}"] / passive[f"{key}_{k}"]) * 100.0
    return {k: _clean(v) for k, v in out.items()}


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
    if isinstance(values, str):
        values = parse_values(values, "values", log=False)
    vals = _axis(values, "values", positive=field in _POSITIVE_FIELDS,
                 limit=MAX_GEOMETRY_POINTS)
    if not (isinstance(carpet_points, (int, np.integer)) and 0 <= carpet_points <= 60):
        raise SweepError(f"carpet_points: expected an integer 0..60, found {carpet_points!r}")
    ctx0 = _context(scn, design)
    dflt = DEFAULT_CARPETS[ctx0.road_type]
    Wc = None
    if carpet_points:
        (fx, fv), (xa, xlo, xhi, _), (ya, ylo, yhi, _) = dflt["fixed"], dflt["x"], dflt["y"]
        xv = np.logspace(math.log10(xlo), math.log10(xhi), carpet_points)
        yv = np.logspace(math.log10(ylo), math.log10(yhi), carpet_points)
        Wc = np.empty((carpet_points ** 2, 3))
        Wc[:, WEIGHT_NAMES.index(xa)] = np.repeat(xv, carpet_points)
        Wc[:, WEIGHT_NAMES.index(ya)] = np.tile(yv, carpet_points)
        Wc[:, WEIGHT_NAMES.index(fx)] = fv
    other = _passive(ctx0, lmod.build_linear_model(_other_cfg(ctx0), k_eq_form=scn.k_eq_form))
    key = "nrms" if ctx0.road_type == "highway" else "rms"
    table_value = float(getattr(ctx0.cfg, field))
    active = scn.controller.type != "passive"
    W = np.array([ctx0.weights], dtype=float)
    # Phase 1: kinematics and designs per value; phase 2: statistics (on the bump,
    # every design of every value in one batched simulation).
    points, work = [], []
    for v in vals:
        cfg = ctx0.cfg.with_changes(**{field: float(v)})
        ctx = replace(ctx0, cfg=cfg)
        p: dict = {"value": float(v), "closes": True, "error": None}
        points.append(p)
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
            lm = lmod.build_linear_model(cfg, k_eq_form=scn.k_eq_form)
        except km.GeometryError as exc:
            p.update({"closes": False, "error": str(exc)})
            continue
        if not all(math.isfinite(p[k]) for k in ("gamma", "installation_ratio", "k_eq")) \
                or p["gamma"] == 0.0:
            p["error"] = (f"degenerate geometry: Gamma {p['gamma']!r} m/rad, R "
                          f"{p['installation_ratio']!r}")
            continue
        designs = {}
        if active:
            Kz, ok = _designs(ctx, lm, W, ctx.cutoff_hz, lm.gamma)
            if ok[0]:
                designs["scenario"] = (Kz, ok)
            else:
                p["error"] = (f"no {ctx.design} design for weights {ctx.weights} at this "
                              f"geometry")
        if Wc is not None:
            designs["carpet"] = _designs(ctx, lm, Wc, ctx.cutoff_hz, lm.gamma)
        work.append((p, ctx, lm, designs))
    if ctx0.road_type == "bump" and work:
        jobs = []
        for _, ctx, lm, designs in work:
            jobs.append(_passive_job(ctx, lm))
            jobs += [_bump_job(ctx, lm, Kz, ok, ctx.cutoff_hz, lm.gamma)
                     for Kz, ok in designs.values()]
        done = iter(_bump_run(jobs))
        results = [(_passive_from(next(done)), {n: next(done) for n in designs})
                   for _, _, _, designs in work]
    else:
        results = [(_passive(ctx, lm), {n: _highway_stats(ctx, lm, Kz, ok, ctx.cutoff_hz,
                                                          lm.gamma)
                                        for n, (Kz, ok) in designs.items()})
                   for _, ctx, lm, designs in work]
    for (p, ctx, _, _), (passive, stats) in zip(work, results, strict=True):
        p.update({f"passive_{k}": v2 for k, v2 in passive.items() if k.startswith(key)})
        if "scenario" in stats:
            st = stats["scenario"]
            judged = _judge(ctx, st, passive, other)
            for k in (*(f"{key}_{q}" for q in _RMS_KEYS), "link_speed_peak",
                      "link_torque_peak", "stable", "slowest_pole", *judged):
                p[k] = _clean({**st, **judged}[k][0])
        if "carpet" in stats:
            stc = stats["carpet"]
            jc = _judge(ctx, stc, passive, other)
            rows = _rows(["pc_body_acc", "pc_tyre_defl", "link_speed_peak", "feasible",
                          "stable"], {"r1": Wc[:, 0], "r2": Wc[:, 1], "r3": Wc[:, 2]},
                         {**stc, **jc}, Wc.shape[0])
            bf, bs = _best(rows, "feasible"), _best(rows, "stable")
            p["carpet_feasible_points"] = int(np.sum(jc["feasible"]))
            p["best_feasible_pc_body_acc"] = None if bf is None else bf["pc_body_acc"]
            p["best_feasible_pc_tyre_defl"] = None if bf is None else bf["pc_tyre_defl"]
            p["best_feasible_link_speed_peak"] = None if bf is None else bf["link_speed_peak"]
            p["best_feasible_weights"] = None if bf is None else [bf["r1"], bf["r2"], bf["r3"]]
            p["best_stable_pc_body_acc"] = None if bs is None else bs["pc_body_acc"]
            p["best_stable_link_speed_peak"] = None if bs is None else bs["link_speed_peak"]
    points = [{k: _clean(v2) for k, v2 in p.items()} for p in points]
    cols = sorted({k for p in points for k in p} - {"value", "closes", "error"},
                  key=lambda k: _GEOMETRY_ORDER.get(k, 99))
    res = _header(ctx0, "geometry")
    res.update({
        "field": field, "field_unit": GEOMETRY_FIELDS[field], "table_value": table_value,
        "values": vals.tolist(), "weights": list(ctx0.weights),
        f"passive_{ctx0.other_config}": other, "units": _units(ctx0),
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


_GEOMETRY_ORDER = {k: i for i, k in enumerate((
    "gamma", "installation_ratio", "k_eq", "k_eq_full", "c_eq", "strut_length",
    "strut_free_length", "static_link_torque"))}


def run_sweep(kind: str, scn, *, out_dir: str | Path | None = None, **options) -> dict:
    """Run sweep ``kind`` ("weights", "bandwidth" or "geometry") with its options."""
    import inspect

    fns = {"weights": sweep_weights, "bandwidth": sweep_bandwidth, "geometry": sweep_geometry}
    if kind not in fns:
        raise SweepError(f"kind: unknown sweep {kind!r}; valid: {', '.join(KINDS)}")
    params = inspect.signature(fns[kind]).parameters
    allowed = [n for n, p in params.items() if n not in ("scn", "out_dir")]
    for name in options:
        if name not in allowed:
            raise SweepError(f"{name}: not an option of the {kind} sweep; valid: "
                             f"{', '.join(allowed)}")
    for name, p in params.items():
        if p.default is inspect.Parameter.empty and name != "scn" and name not in options:
            raise SweepError(f"{name}: required by the {kind} sweep")
    return fns[kind](scn, out_dir=out_dir, **options)


# --- output files ---------------------------------------------------------------------

def _csv_value(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return " ".join(_csv_value(x) for x in v)
    return str(v)


def _write_csv(path: Path, columns: list[str], points: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for p in points:
            w.writerow([_csv_value(p.get(c)) for c in columns])


def write_outputs(result: dict, out_dir: str | Path, plots: bool = True) -> list[Path]:
    """Write sweep.json, sweep.csv and the PNGs of ``result`` into ``out_dir``.

    Everything is written into a temporary directory beside ``out_dir`` first and
    moved in file by file (``os.replace``) only when all files exist, so an error
    leaves no half-written output. ``result["files"]`` is set to the names.
    """
    from savgs_rig.results.outputs import write_json_atomic

    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    names = ["sweep.json", "sweep.csv"]
    if plots:
        names += _PLOT_FILES[result["kind"]]
    result["files"] = names
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".part", dir=out.parent))
    try:
        _write_csv(tmp / "sweep.csv", result["columns"], result["points"])
        if plots:
            _plot(result, tmp)
        write_json_atomic(tmp / "sweep.json", result)
        missing = [n for n in names if not (tmp / n).is_file()]
        if missing:
            raise RuntimeError(f"sweep output incomplete: {', '.join(missing)} not written")
        out.mkdir(parents=True, exist_ok=True)
        for n in names[1:] + names[:1]:  # sweep.json last: its presence means complete
            os.replace(tmp / n, out / n)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return [out / n for n in names]


_PLOT_FILES = {"weights": ["carpet.png", "tradeoff.png"], "bandwidth": ["bandwidth.png"],
               "geometry": ["geometry.png"]}


def _plot(result: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        {"weights": _plot_weights, "bandwidth": _plot_bandwidth,
         "geometry": _plot_geometry}[result["kind"]](result, out, plt)
    finally:
        plt.close("all")


def _column(points: list[dict], key: str) -> np.ndarray:
    return np.array([np.nan if p.get(key) is None else float(p[key]) for p in points])


def _title(result: dict) -> str:
    s = result["scenario"]
    fc = "" if result["kind"] == "bandwidth" else f", f_c {result['cutoff_hz']:g} Hz"
    return f"{s['name']} ({s['configuration']}), {result['road']['type']}, {result['design']}{fc}"


def _robust_limit(z: np.ndarray) -> float:
    """Symmetric colour/axis limit: the 98th percentile of |z| (a few wild designs
    near the stability edge would otherwise wash the scale out)."""
    fin = np.abs(z[np.isfinite(z)])
    return max(float(np.percentile(fin, 98)) * 1.05 if fin.size else 1.0, 1e-3)


_CATEGORY_LABELS = ("unstable / no design", "link over speed or torque", "link out of range",
                    "travel or tyre worse", "feasible")


def _categories(points: list[dict]) -> np.ndarray:
    """Why each design is (in)feasible, first reason of :data:`_CATEGORY_LABELS`."""
    out = np.empty(len(points))
    for i, p in enumerate(points):
        if not p.get("stable"):
            out[i] = 0
        elif p.get("over_speed") or p.get("over_torque"):
            out[i] = 1
        elif not p.get("link_in_range"):
            out[i] = 2
        elif not p.get("feasible"):
            out[i] = 3
        else:
            out[i] = 4
    return out


def _plot_weights(result: dict, out: Path, plt) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm, TwoSlopeNorm

    g = result["grid"]
    x, y = np.array(g["x_values"]), np.array(g["y_values"])
    pts = result["points"]
    shape = (x.size, y.size)

    def grid(key):
        return _column(pts, key).reshape(shape).T  # rows: y, columns: x

    vmax_speed = result["limits"]["max_link_speed_rad_per_s"]
    best, scen = result.get("best_feasible"), result.get("scenario_design")

    def marks(ax):
        if best is not None:
            ax.plot(best[g["x_axis"]], best[g["y_axis"]], "*", ms=14, mfc="gold", mec="k",
                    label="best feasible")
        # The designs depend on the weights' ratios only (one common factor leaves K
        # unchanged), so the scenario's design sits on this plane scaled to the fixed
        # weight -- unless explicit link-stroke or command weights break the scaling.
        invariant = result["link_stroke_weight"] is None and result["command_weight"] is None
        if scen is not None and scen[g["fixed"]] and (invariant or result["design"] == "lqr"):
            sx = scen[g["x_axis"]] * g["fixed_value"] / scen[g["fixed"]]
            sy = scen[g["y_axis"]] * g["fixed_value"] / scen[g["fixed"]]
            if x.min() <= sx <= x.max() and y.min() <= sy <= y.max():
                ax.plot(sx, sy, "X", ms=10, mfc="w", mec="k", label="scenario (scaled)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"{g['x_axis']}")
        ax.set_ylabel(f"{g['y_axis']}")

    # Fixed margins: constrained_layout costs seconds on log axes.
    fig, axs = plt.subplots(2, 2, figsize=(12, 9.5))
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.07, top=0.92, wspace=0.25, hspace=0.3)
    for ax, key, label in ((axs[0, 0], "pc_body_acc", "PC body acceleration [%]"),
                           (axs[0, 1], "pc_tyre_defl", "PC tyre deflection [%]")):
        z = grid(key)
        lim = _robust_limit(z)
        m = ax.pcolormesh(x, y, z, shading="nearest", cmap="RdBu",
                          norm=TwoSlopeNorm(0.0, -lim, lim))
        fig.colorbar(m, ax=ax, label=label)
        ax.set_title(label + " vs passive")
        marks(ax)
    ax = axs[1, 0]
    z = grid("link_speed_peak")
    fin = z[np.isfinite(z) & (z > 0)]
    if fin.size:
        m = ax.pcolormesh(x, y, z, shading="nearest", cmap="viridis",
                          norm=LogNorm(max(fin.min(), 1e-6), fin.max()))
        fig.colorbar(m, ax=ax, label="link speed peak [rad/s]")
        if fin.min() < vmax_speed < fin.max():
            ax.contour(x, y, z, levels=[vmax_speed], colors="r", linewidths=2)
    ax.set_title(f"link speed peak (red: MG996R {vmax_speed:.2f} rad/s)")
    marks(ax)
    ax = axs[1, 1]
    cat = _categories(pts).reshape(shape).T
    colours = ["0.25", "tab:red", "tab:purple", "tab:orange", "tab:green"]
    ax.pcolormesh(x, y, cat, shading="nearest", cmap=ListedColormap(colours),
                  norm=BoundaryNorm(np.arange(-0.5, 5.0), 5))
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(color=c, label=t) for c, t in zip(colours, _CATEGORY_LABELS,
                                                               strict=True)],
              loc="lower left", fontsize=8)
    ax.set_title("feasibility")
    marks(ax)
    fig.suptitle(f"weight carpet, {g['fixed']} = {g['fixed_value']:g}: {_title(result)}")
    fig.savefig(out / "carpet.png", dpi=90)

    fig, ax = plt.subplots(figsize=(8, 6))
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.1, top=0.92)
    pb, pt = _column(pts, "pc_body_acc"), _column(pts, "pc_tyre_defl")
    sp = _column(pts, "link_speed_peak")
    ok = np.isfinite(pb) & np.isfinite(pt) & np.isfinite(sp) & (sp > 0)
    if np.any(ok):
        lx, ly = _robust_limit(pt[ok]), _robust_limit(pb[ok])
        ax.set_xlim(-lx, lx)
        ax.set_ylim(-ly, ly)
        sc = ax.scatter(pt[ok], pb[ok], c=sp[ok], s=12, cmap="viridis",
                        norm=LogNorm(sp[ok].min(), max(sp[ok].max(), sp[ok].min() * 1.01)))
        fig.colorbar(sc, ax=ax, label="link speed peak [rad/s]")
        f = ok & (_column(pts, "feasible") > 0)
        ax.scatter(pt[f], pb[f], s=40, facecolors="none", edgecolors="r",
                   label=f"feasible (link <= {vmax_speed:.2f} rad/s, ...)")
        ax.legend(loc="lower left")
    ax.axhline(0, color="k", lw=0.8)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("PC tyre deflection (road holding) [%]")
    ax.set_ylabel("PC body acceleration (comfort) [%]")
    ax.set_title(f"comfort vs road holding vs link speed: {_title(result)}", fontsize=9)
    fig.savefig(out / "tradeoff.png", dpi=90)


def _plot_bandwidth(result: dict, out: Path, plt) -> None:
    pts = result["points"]
    fc = _column(pts, "cutoff_hz")
    fig, axs = plt.subplots(3, 1, figsize=(8, 10), sharex=True)
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.06, top=0.95, hspace=0.12)
    ax = axs[0]
    for k, lab in (("pc_body_acc", "body acceleration"), ("pc_strut_defl", "strut deflection"),
                   ("pc_susp_defl", "body-to-wheel travel"), ("pc_tyre_defl", "tyre deflection")):
        v = _column(pts, k)
        if np.any(np.isfinite(v)):
            ax.plot(fc, v, "o-", ms=3, label=lab)
    ideal = result.get("ideal")
    if ideal and ideal.get("pc_body_acc") is not None:
        ax.axhline(ideal["pc_body_acc"], color="C0", ls=":", label="body acc., no filter")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("PC vs passive [%]")
    ax.legend(fontsize=8)
    ax = axs[1]
    ax.plot(fc, _column(pts, "link_speed_peak"), "o-", ms=3, label="link speed peak")
    ax.axhline(result["limits"]["max_link_speed_rad_per_s"], color="r", ls="--",
               label="MG996R no-load speed")
    ax.set_yscale("log")
    ax.set_ylabel("[rad/s]")
    ax.legend(fontsize=8)
    ax = axs[2]
    ax.plot(fc, _column(pts, "slowest_pole"), "o-", ms=3)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("slowest pole, real part [1/s]")
    ax.set_yscale("symlog", linthresh=1e-2)
    ax.set_xscale("log")
    ax.set_xlabel("filter cut-off f_c [Hz]")
    w = result["weights"]
    fig.suptitle(f"bandwidth, weights {w[0]:g}, {w[1]:g}, {w[2]:g}: {_title(result)}",
                 fontsize=9)
    fig.savefig(out / "bandwidth.png", dpi=90)


def _plot_geometry(result: dict, out: Path, plt) -> None:
    pts = result["points"]
    v = _column(pts, "value")
    unit = result["field_unit"]
    scale, label = (1e3, "mm") if unit == "m" else (180.0 / math.pi, "deg")
    xv = v * scale
    fig, axs = plt.subplots(2, 2, figsize=(12, 8.5), sharex=True)
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.08, top=0.93, wspace=0.22, hspace=0.15)
    ax = axs[0, 0]
    ax.plot(xv, _column(pts, "gamma") * 1e3, "o-", ms=3, label="Gamma [mm/rad]")
    ax.plot(xv, np.abs(_column(pts, "installation_ratio")) * 10, "s-", ms=3,
            label="|R| x 10")
    ax.legend(fontsize=8)
    ax.set_title("transmission")
    ax = axs[0, 1]
    ax.plot(xv, _column(pts, "k_eq"), "o-", ms=3, label="k_eq = k R^2 [N/m]")
    ax.plot(xv, _column(pts, "k_eq_full"), "--", label="k_eq, eq. 3.29 [N/m]")
    ax.plot(xv, _column(pts, "c_eq") * 10, "s-", ms=3, label="c_eq x 10 [N s/m]")
    ax.legend(fontsize=8)
    ax.set_title("equivalent strut")
    ax = axs[1, 0]
    for k, lab in (("pc_body_acc", "body acc., scenario weights"),
                   ("pc_tyre_defl", "tyre defl., scenario weights"),
                   ("best_feasible_pc_body_acc", "body acc., best feasible of the carpet")):
        c = _column(pts, k)
        if np.any(np.isfinite(c)):
            ax.plot(xv, c, "o-", ms=3, label=lab)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylabel("PC vs passive of this geometry [%]")
    ax.legend(fontsize=8)
    ax = axs[1, 1]
    for k, lab in (("link_speed_peak", "scenario weights"),
                   ("best_stable_link_speed_peak", "most comfortable stable design")):
        c = _column(pts, k)
        if np.any(np.isfinite(c) & (c > 0)):
            ax.plot(xv, c, "o-", ms=3, label=lab)
            ax.set_yscale("log")
    ax.axhline(result["limits"]["max_link_speed_rad_per_s"], color="r", ls="--",
               label="MG996R no-load speed")
    ax.set_ylabel("link speed peak [rad/s]")
    ax.legend(fontsize=8)
    bad = [p["value"] * scale for p in pts if p.get("error")]
    for a in axs.ravel():
        a.axvline(result["table_value"] * scale, color="0.6", ls=":")
        for b in bad:
            a.axvline(b, color="r", alpha=0.25, lw=3)
    for a in axs[1]:
        a.set_xlabel(f"{result['field']} [{label}] (dotted: table value; red: error)")
    fig.suptitle(f"geometry sweep of {result['field']}: {_title(result)}", fontsize=9)
    fig.savefig(out / "geometry.png", dpi=90)


# --- command line -------------------------------------------------------------------

def add_arguments(p) -> None:
    """Arguments of ``savgs-rig sweep`` on an argparse (sub)parser ``p``."""
    p.add_argument("scenario", help="scenario YAML file (configuration, road, controller)")
    p.add_argument("kind", choices=KINDS, help="what to sweep")
    p.add_argument("--out", help="output directory (default runs/<scenario name>/sweep-<kind>)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario field (dotted path)")
    p.add_argument("--design", choices=DESIGNS,
                   help="LQR design (default the scenario's controller type)")
    p.add_argument("--x", dest="x_axis", choices=WEIGHT_NAMES,
                   help="weights: first swept weight (default r2 highway, r1 bump)")
    p.add_argument("--x-values", metavar="SPEC",
                   help="weights: its values, 'a,b,c' or 'lo:hi:n' (log-spaced)")
    p.add_argument("--y", dest="y_axis", choices=WEIGHT_NAMES,
                   help="weights: second swept weight (default r3)")
    p.add_argument("--y-values", metavar="SPEC", help="weights: its values")
    p.add_argument("--fixed", dest="fixed_value", type=float, metavar="VALUE",
                   help="weights: value of the third weight (default 1)")
    p.add_argument("--cutoffs", dest="cutoffs_hz", metavar="SPEC",
                   help="bandwidth: f_c values [Hz] (default 0.1:5:25)")
    p.add_argument("--field", choices=tuple(GEOMETRY_FIELDS),
                   help="geometry: the configuration field to vary")
    p.add_argument("--values", metavar="SPEC",
                   help="geometry: its values in SI units (m, rad); 'lo:hi:n' is linear")
    p.add_argument("--carpet-points", type=int, default=12, metavar="N",
                   help="geometry: N x N weight carpet per point for the best feasible "
                        "comfort (0: off; default 12)")
    p.add_argument("--no-plots", action="store_true", help="write JSON and CSV only")
    p.add_argument("--json", action="store_true", help="print sweep.json instead of a table")


_KIND_OPTIONS = {"weights": ("x_axis", "x_values", "y_axis", "y_values", "fixed_value"),
                 "bandwidth": ("cutoffs_hz",), "geometry": ("field", "values", "carpet_points")}


def options_from_args(args) -> dict:
    """The options of ``run_sweep`` from parsed arguments; SweepError on misuse."""
    opts = {"design": args.design}
    for kind, names in _KIND_OPTIONS.items():
        for n in names:
            v = getattr(args, n, None)
            if kind == args.kind:
                if v is not None:
                    opts[n] = v
            elif v is not None and not (n == "carpet_points" and v == 12):
                flag = "--" + {"x_axis": "x", "y_axis": "y", "fixed_value": "fixed",
                               "cutoffs_hz": "cutoffs"}.get(n, n).replace("_", "-")
                raise SweepError(f"{flag}: belongs to the {kind} sweep, not {args.kind}")
    if args.kind == "geometry":
        if "field" not in opts or "values" not in opts:
            raise SweepError("--field/--values: the geometry sweep needs both")
    opts["plots"] = not args.no_plots
    return opts


def command(args) -> int:
    """``savgs-rig sweep``: run, write the files, print a table (or the JSON)."""
    import json

    from savgs_rig.errors import UsageError
    from savgs_rig.results.outputs import check_folder, default_folder
    from savgs_rig.scenario import load_scenario

    scn, _, _ = load_scenario(args.scenario, args.overrides)
    names = ("sweep.json", "sweep.csv", *_PLOT_FILES.get(args.kind, []))
    if args.out:  # as given; checked before anything runs (OutputError: exit 2)
        out = check_folder(args.out, names)
    else:
        out = check_folder(default_folder(scn.name, "runs", f"sweep-{args.kind}"), names,
                           what="output folder")
    try:
        res = run_sweep(args.kind, scn, out_dir=out, **options_from_args(args))
    except SweepError as exc:
        raise UsageError(str(exc)) from None
    res["scenario"]["path"] = str(args.scenario)
    if args.json:
        from savgs_rig.results.outputs import jsonable as _jsonable

        print(json.dumps(_jsonable(res), indent=2))
    else:
        print(format_result(res))
        print(f"wrote {', '.join(str(out / f) for f in res['files'])}")
    return 0


def _pct(v) -> str:
    return "    -" if v is None else f"{v:+6.1f}"


def _num(v, fmt=".3g") -> str:
    return "-" if v is None else format(v, fmt)


def format_result(res: dict) -> str:
    """A short human-readable account of a sweep."""
    s = res["scenario"]
    lim = res["limits"]["max_link_speed_rad_per_s"]
    lines = [f"{res['kind']} sweep of {s['name']} ({s['configuration']}), road "
             f"{res['road']['type']}, design {res['design']}, linear model; link limit "
             f"{lim:.2f} rad/s (MG996R); {res['wall_s']:.2f} s",
             f"  note: {res.get('model_note', MODEL_NOTE)}"]
    if res["kind"] == "weights":
        g, c = res["grid"], res["counts"]
        lines.append(f"  {g['x_axis']} x {g['y_axis']} = {len(g['x_values'])} x "
                     f"{len(g['y_values'])} at {g['fixed']} = {g['fixed_value']:g}: "
                     f"{c['stable']} stable, {c['over_speed']} over speed, "
                     f"{c['feasible']} feasible")
        for label, p in (("best feasible", res["best_feasible"]),
                         ("best stable", res["best_stable"]),
                         ("scenario design", res["scenario_design"])):
            if p is None:
                lines.append(f"  {label:<16} none")
                continue
            lines.append(f"  {label:<16} r = ({p['r1']:.3g}, {p['r2']:.3g}, {p['r3']:.3g}): "
                         f"PC body {_pct(p['pc_body_acc'])} %, tyre "
                         f"{_pct(p['pc_tyre_defl'])} %, travel {_pct(p['pc_susp_defl'])} %, "
                         f"link peak {_num(p['link_speed_peak'])} rad/s")
    elif res["kind"] == "bandwidth":
        lines.append(f"  {'f_c [Hz]':>9} {'PC body':>8} {'PC tyre':>8} {'PC trav':>8} "
                     f"{'link pk':>8} {'slowest':>9}  stable feasible")
        for p in res["points"]:
            lines.append(f"  {p['cutoff_hz']:>9.3g} {_pct(p.get('pc_body_acc')):>8} "
                         f"{_pct(p.get('pc_tyre_defl')):>8} {_pct(p.get('pc_susp_defl')):>8} "
                         f"{_num(p.get('link_speed_peak')):>8} "
                         f"{_num(p.get('slowest_pole')):>9}  {str(p['stable']):<6} "
                         f"{p['feasible']}")
        if res.get("ideal"):
            lines.append(f"  no filter (ideal loop): PC body {_pct(res['ideal']['pc_body_acc'])}"
                         f" %, tyre {_pct(res['ideal']['pc_tyre_defl'])} %")
    else:
        unit = res["field_unit"]
        sc, u = (1e3, "mm") if unit == "m" else (180 / math.pi, "deg")
        lines.append(f"  {res['field']} [{u}] (table {res['table_value'] * sc:.4g}); scenario "
                     f"weights {tuple(res['weights'])}; best feasible of a carpet")
        lines.append(f"  {'value':>8} {'Gamma':>7} {'|R|':>6} {'k_eq':>6} {'PC body':>8} "
                     f"{'PC tyre':>8} {'link pk':>8} | {'best ok':>7} {'its link':>8}")
        for p in res["points"]:
            if p.get("error"):
                lines.append(f"  {p['value'] * sc:>8.4g}  {p['error']}")
                continue
            lines.append(
                f"  {p['value'] * sc:>8.4g} {p['gamma'] * 1e3:>7.3f} "
                f"{abs(p['installation_ratio']):>6.4f} {p['k_eq']:>6.1f} "
                f"{_pct(p.get('pc_body_acc')):>8} {_pct(p.get('pc_tyre_defl')):>8} "
                f"{_num(p.get('link_speed_peak')):>8} | "
                f"{_pct(p.get('best_feasible_pc_body_acc')):>7} "
                f"{_num(p.get('best_feasible_link_speed_peak')):>8}")
        lines.append("  (Gamma in mm/rad, k_eq in N/m, link speed peaks in rad/s; PC in % vs "
                     "the passive rig of the same geometry)")
    return "\n".join(lines)


# --- benchmark ------------------------------------------------------------------------

def run_benchmark(repeat: int = 3) -> dict:
    """Wall times of the sweeps (no files written), best of ``repeat``.

    A 50 x 50 highway carpet for both designs, a 50 x 50 bump carpet (8 s at
    1 ms), a 25-point bandwidth sweep and a 20-point geometry sweep with its
    12 x 12 carpets, on the committed scenarios' settings.
    """
    from savgs_rig.scenario import validate_scenario

    def scn(road, ctype):
        return validate_scenario({
            "name": "bench", "configuration": "C1", "duration_s": 8.0 if road == "bump"
            else 6.0, "timestep_s": 1e-3, "road": {"type": road},
            "controller": {"type": ctype, "weights": {"r1": 1e-4, "r2": 1e7, "r3": 1e8}
                           if road == "highway" else {"r1": 1e-4, "r2": 1.0, "r3": 100.0},
                           "cutoff_hz": 2.5 if road == "highway" else 0.7}}, "bench")

    def best(fn):
        t = math.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            t = min(t, time.perf_counter() - t0)
        return t

    hw_fa, hw_lqr, bump = scn("highway", "lqr_filter_aware"), scn("highway", "lqr"), \
        scn("bump", "lqr")
    axis = "1e-2:1e14:50"
    return {
        "weights_highway_filter_aware_50x50_s": best(lambda: sweep_weights(
            hw_fa, x_values=axis, y_values=axis)),
        "weights_highway_lqr_50x50_s": best(lambda: sweep_weights(
            hw_lqr, x_values=axis, y_values=axis)),
        "weights_bump_lqr_50x50_s": best(lambda: sweep_weights(
            bump, x_values="1e-10:1e-3:50", y_values="10:1e6:50")),
        "bandwidth_highway_25_s": best(lambda: sweep_bandwidth(hw_fa)),
        "bandwidth_bump_25_s": best(lambda: sweep_bandwidth(bump)),
        "geometry_highway_20_s": best(lambda: sweep_geometry(
            hw_fa, "l_sl", np.linspace(2e-3, 12e-3, 20))),
        "geometry_bump_20_s": best(lambda: sweep_geometry(
            bump, "l_sl", np.linspace(2e-3, 12e-3, 20))),
        "geometry_highway_20_no_carpet_s": best(lambda: sweep_geometry(
            hw_fa, "l_sl", np.linspace(2e-3, 12e-3, 20), carpet_points=0)),
    }
