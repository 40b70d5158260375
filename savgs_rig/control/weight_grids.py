"""Weight grids ("carpet plots", thesis chapter 4): many LQR designs at once.

Two sweeps, as in SPEC section 7, on the one batched engine
(:mod:`savgs_rig.control.batched`: :func:`~savgs_rig.control.batched.batch_lqr`,
:func:`~savgs_rig.control.batched.batch_lyapunov`):

- :func:`weight_grid` -- exact white-noise statistics of the thesis's loop through
  the linearised SAVGS block (:func:`savgs_rig.model.closed_loops.augmented_loop`) over
  an (r2, r3) grid at fixed r1 (the linear-model carpet: r1 = 1, r2 and r3 over
  decades), the covariances on the loop's six-state core [x, alpha* - alpha,
  dalpha] (the link angle itself is a pure integrator outside it, see
  :mod:`savgs_rig.model.closed_loops`).
- :func:`bump_grid` -- the same loop simulated under the cam bump over an (r1, r3)
  grid at fixed r2 (the multibody carpet: r2 = 1, r1 1e-10..1e-3, r3 10..1e6),
  exact first-order hold (:func:`savgs_rig.model.lti.foh`), with the link's peak
  speed and angle range; :func:`best_bump_weights` picks the most comfortable
  design that respects the constraints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from savgs_rig.control.batched import (
    DEFAULT_REGULARISATION,
    batch_lqr,
    batch_lyapunov,
)
from savgs_rig.errors import SynthesisError
from savgs_rig.model import lti
from savgs_rig.model.closed_loops import augmented_loop, passive_loop
from savgs_rig.model.loop_statistics import is_stable, normalised_rms
from savgs_rig.model.plant import LinearModel
from savgs_rig.model.roads import CamBump
from savgs_rig.model.sampled_loops import simulate_lti
from savgs_rig.model.savgs_filter import DEFAULT_ZETA, angular_cutoff, filter_matrices
from savgs_rig.signals import rms

#: Outputs a weight grid reports.
GRID_OUTPUTS = ("body_acc", "strut_defl", "tyre_defl", "control_u", "link_speed")


def _check_values(name: str, values) -> np.ndarray:
    v = np.atleast_1d(np.asarray(values, dtype=float))
    if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise SynthesisError(f"{name} must be a non-empty 1-d array of finite weights >= 0, "
                             f"found {values!r}")
    return v


def _core_matrices(lm: LinearModel, K: np.ndarray, cutoff_hz: float, gamma: float,
                   zeta: float):
    """Batched 6-state core of the augmented loop: z = [x, alpha* - alpha, dalpha].

    Returns (Ac (G,6,6), Bw (6,), rows dict of (G,6)).
    """
    G = K.shape[0]
    A_f, B_f, _, _ = filter_matrices(angular_cutoff(cutoff_hz), zeta)
    Ac = np.zeros((G, 6, 6))
    Ac[:, :4, :4] = lm.A
    Ac[:, :4, 5] = lm.B_u * gamma
    Ac[:, 4, :4] = -K / gamma
    Ac[:, 4, 5] = -1.0
    Ac[:, 5, 4] = B_f[1, 0]            # d dalpha/dt = w_c^2 (alpha* - alpha) - 2 zeta w_c dalpha
    Ac[:, 5, 5] = A_f[1, 1]
    Bw = np.concatenate([lm.B_w, [0.0, 0.0]])
    e = np.eye(6)
    acc = np.concatenate([lm.C[0], [0.0, 0.0]]) + lm.D[0] * gamma * e[5]
    rows = {
        "body_acc": np.broadcast_to(acc, (G, 6)),
        "strut_defl": np.broadcast_to(e[0], (G, 6)),
        "tyre_defl": np.broadcast_to(e[1], (G, 6)),
        "control_u": np.broadcast_to(gamma * e[5], (G, 6)),
        "link_speed": np.broadcast_to(e[5], (G, 6)),
        "u_star": -np.concatenate([K, np.zeros((G, 2))], axis=1),
    }
    return Ac, Bw, rows


@dataclass(frozen=True)
class WeightGrid:
    """Exact white-noise statistics over an (r2, r3) grid at fixed r1.

    Arrays are shaped (len(r2_values), len(r3_values)); NaN where no design exists
    (``solved`` False) or the loop is unstable (``stable`` False).

    Attributes
    ----------
    r1 : float
    r2_values, r3_values : ndarray
    cutoff_hz : float  [Hz]
    gamma : float  [m/rad]
    V : float  Road-velocity intensity [m^2/s].
    rms : dict of str to ndarray
        rms at intensity V: body_acc [m/s^2], strut_defl, tyre_defl [m],
        control_u [m/s], link_speed [rad/s], u_star [m/s].
    normalised : dict of str to ndarray
        rms / sqrt(V).
    passive : dict of str to float
        Passive normalised rms (body_acc, strut_defl, tyre_defl) for reference.
    stable : ndarray of bool
        Core of the augmented loop asymptotically stable.
    solved : ndarray of bool
        LQR design exists (regularised, stabilising the plant).
    link_drift_gain : ndarray
        Link rotation per metre of road rise [rad/m] (see linear_model).
    K : ndarray (n2, n3, 4)
        The gains.
    loop_slowest : ndarray
        Largest real part of the core loop's poles [1/s].
    """

    r1: float
    r2_values: np.ndarray
    r3_values: np.ndarray
    cutoff_hz: float
    gamma: float
    V: float
    rms: dict[str, np.ndarray]
    normalised: dict[str, np.ndarray]
    passive: dict[str, float]
    stable: np.ndarray
    solved: np.ndarray
    link_drift_gain: np.ndarray
    K: np.ndarray
    loop_slowest: np.ndarray
    info: dict = field(default_factory=dict)

    def improvement_pct(self, name: str) -> np.ndarray:
        """PC = (1 - N/N_passive) 100 (eq. 3.67) against this configuration's passive."""
        return (1.0 - self.normalised[name] / self.passive[name]) * 100.0


def weight_grid(lm: LinearModel, r1: float, r2_values, r3_values, cutoff_hz: float,
                gamma: float | None = None, V: float = 1.0,
                regularisation: float = DEFAULT_REGULARISATION,
                zeta: float = DEFAULT_ZETA) -> WeightGrid:
    """Exact rms of the augmented loop over a grid of LQR weights.

    Parameters
    ----------
    lm : LinearModel
    r1 : float
        Body-acceleration weight (fixed).
    r2_values, r3_values : array_like
        Strut-deflection and tyre-deflection weights (the grid's axes).
    cutoff_hz : float
        SAVGS filter cut-off [Hz].
    gamma : float, optional
        Gamma [m/rad]; default ``lm.gamma``.
    V : float
        Road-velocity intensity [m^2/s] (the highway: 2 pi eps_f v).
    regularisation : float
        Body-velocity weight of each design (fraction of trace(Q)).
    zeta : float
        Filter damping ratio [-].
    """
    r2v = _check_values("r2_values", r2_values)
    r3v = _check_values("r3_values", r3_values)
    if not (r1 > 0 and math.isfinite(r1)):
        raise SynthesisError(f"r1 must be finite and > 0, found {r1}")
    if not (V > 0 and math.isfinite(V)):
        raise SynthesisError(f"V must be finite and > 0, found {V}")
    angular_cutoff(cutoff_hz)  # validates the cut-off
    gamma = lm.gamma if gamma is None else float(gamma)
    n2, n3 = r2v.size, r3v.size
    Wt = np.column_stack([np.full(n2 * n3, float(r1)), np.repeat(r2v, n3), np.tile(r3v, n2)])
    K, solved, fallback = batch_lqr(lm, Wt, regularisation)
    G = Wt.shape[0]
    out = {k: np.full(G, np.nan) for k in (*GRID_OUTPUTS, "u_star")}
    stable = np.zeros(G, dtype=bool)
    drift = np.full(G, np.nan)
    slowest = np.full(G, np.nan)
    idx = np.flatnonzero(solved)
    if idx.size:
        Ac, Bw, rows = _core_matrices(lm, K[idx], cutoff_hz, gamma, zeta)
        slow = np.max(np.linalg.eigvals(Ac).real, axis=1)
        slowest[idx] = slow
        st = slow < 0
        stable[idx] = st
        sidx = idx[st]
        if sidx.size:
            S = batch_lyapunov(Ac[st], Bw)
            for k in out:
                r = rows[k][st]
                out[k][sidx] = np.sqrt(np.maximum(np.einsum("gi,gij,gj->g", r, S, r), 0.0))
            # DC gain w -> dalpha: -c A^-1 B (the link's drift per metre of road).
            x = np.linalg.solve(Ac[st], np.broadcast_to(Bw, (sidx.size, 6))[..., None])
            drift[sidx] = -x[:, 5, 0]
    shape = (n2, n3)
    normalised = {k: v.reshape(shape) for k, v in out.items()}
    rms = {k: v * math.sqrt(V) for k, v in normalised.items()}
    pas = normalised_rms(passive_loop(lm))
    passive = {k: pas[k] for k in ("body_acc", "strut_defl", "tyre_defl")}
    return WeightGrid(r1=float(r1), r2_values=r2v, r3_values=r3v, cutoff_hz=float(cutoff_hz),
                      gamma=gamma, V=float(V), rms=rms, normalised=normalised, passive=passive,
                      stable=stable.reshape(shape), solved=solved.reshape(shape),
                      link_drift_gain=drift.reshape(shape), K=K.reshape(n2, n3, 4),
                      loop_slowest=slowest.reshape(shape),
                      info={"fallback_points": int(np.sum(fallback)),
                            "regularisation": regularisation, "zeta": zeta})


# --- the bump sweep ----------------------------------------------------------------

@dataclass(frozen=True)
class BumpGrid:
    """The augmented loop simulated under the cam bump over an (r1, r3) grid.

    Arrays shaped (len(r1_values), len(r3_values)); NaN where no design exists.

    Attributes
    ----------
    rms : dict of str to ndarray
        rms over the whole run: body_acc [m/s^2], susp_defl, strut_defl,
        tyre_defl [m], control_u [m/s], link_speed [rad/s].
    peak_link_speed : ndarray  [rad/s]
    link_angle_min, link_angle_max : ndarray
        Extremes of the absolute link angle, start ``link_start`` [rad].
    link_cmd_min, link_cmd_max : ndarray
        Extremes of the commanded link angle alpha* [rad]: the 2nd-order filter
        lags, so alpha* can swing far beyond alpha; outside the link's range the
        real block clamps it and the linear loop no longer describes the run.
    passive : dict of str to float
        Passive rms over the same run.
    stable, solved : ndarray of bool
    """

    r1_values: np.ndarray
    r2: float
    r3_values: np.ndarray
    cutoff_hz: float
    gamma: float
    duration: float
    dt: float
    link_start: float
    rms: dict[str, np.ndarray]
    peak_link_speed: np.ndarray
    link_angle_min: np.ndarray
    link_angle_max: np.ndarray
    link_cmd_min: np.ndarray
    link_cmd_max: np.ndarray
    passive: dict[str, float]
    stable: np.ndarray
    solved: np.ndarray
    K: np.ndarray

    def improvement_pct(self, name: str) -> np.ndarray:
        """PC (eq. 3.67) against the passive run [%]."""
        return (1.0 - self.rms[name] / self.passive[name]) * 100.0


BUMP_OUTPUTS = ("body_acc", "susp_defl", "strut_defl", "tyre_defl", "control_u", "link_speed",
                "link_angle_dev", "link_angle_cmd_dev")


def _simulate_batch(Acl: np.ndarray, Bw: np.ndarray, rows: np.ndarray, w: np.ndarray,
                    dt: float, k0: int):
    """First-order-hold simulation of G loops at once from rest.

    Samples before ``k0`` have w = 0 and zero state. Returns (sum of squares
    (G, O), max (G, O), min (G, O)) over all samples.
    """
    G, n, _ = Acl.shape
    O = rows.shape[1]
    Ad, B0, B1 = lti.foh(Acl, Bw, dt)
    # Output-propagation form: y_k = C z_k, so iterate z and project once per step.
    z = np.zeros((G, n))
    ssq = np.zeros((G, O))
    ymax = np.zeros((G, O))
    ymin = np.zeros((G, O))
    AdT = np.transpose(Ad, (0, 2, 1))
    for k in range(k0, w.size - 1):
        z = np.einsum("gj,gji->gi", z, AdT) + B0 * w[k] + B1 * (w[k + 1] - w[k])
        y = np.einsum("goj,gj->go", rows, z)
        ssq += y * y
        np.maximum(ymax, y, out=ymax)
        np.minimum(ymin, y, out=ymin)
    return ssq, ymax, ymin


def bump_grid(lm: LinearModel, r1_values, r3_values, r2: float = 1.0, cutoff_hz: float = 0.7,
              gamma: float | None = None, road: CamBump | None = None, duration: float = 8.0,
              dt: float = 1e-3, link_start: float = math.pi / 2,
              regularisation: float = DEFAULT_REGULARISATION,
              zeta: float = DEFAULT_ZETA) -> BumpGrid:
    """Simulate the augmented loop under the cam bump for every (r1, r3).

    The exact first-order-hold discretisation of each loop at ``dt``; rms over
    the samples t = 0..duration, as the thesis's bump runs (8 s, rms over the
    whole run). Unstable loops are reported (``stable`` False) and not simulated.

    Parameters
    ----------
    r1_values, r3_values : array_like
        Grid axes.
    r2 : float
        Strut-deflection weight (fixed, 1 in the thesis's multibody carpet).
    cutoff_hz : float
        Filter cut-off [Hz] (0.7 for the thesis's bump runs).
    road : CamBump, optional
        Default ``CamBump()``.
    duration, dt : float
        Run length and sample time [s].
    link_start : float
        Starting link angle from the minimal state [rad] (nominal 90 deg).
    """
    r1v = _check_values("r1_values", r1_values)
    r3v = _check_values("r3_values", r3_values)
    road = CamBump() if road is None else road
    gamma = lm.gamma if gamma is None else float(gamma)
    n1, n3 = r1v.size, r3v.size
    Wt = np.column_stack([np.repeat(r1v, n3), np.full(n1 * n3, float(r2)), np.tile(r3v, n1)])
    K, solved, _ = batch_lqr(lm, Wt, regularisation)
    G = Wt.shape[0]
    n_steps = int(math.ceil(duration / dt - 1e-9))
    t = np.arange(n_steps + 1) * dt
    w = road.velocity(t)
    nz = np.flatnonzero(w)
    k0 = max(int(nz[0]) - 1, 0) if nz.size else n_steps
    res = {k: np.full(G, np.nan) for k in BUMP_OUTPUTS}
    ymax = {k: np.full(G, np.nan) for k in BUMP_OUTPUTS}
    ymin = {k: np.full(G, np.nan) for k in BUMP_OUTPUTS}
    stable = np.zeros(G, dtype=bool)
    for g in np.flatnonzero(solved):
        stable[g] = is_stable(augmented_loop(lm, K[g], cutoff_hz, gamma, zeta))
    idx = np.flatnonzero(stable)
    if idx.size:
        loops = [augmented_loop(lm, K[g], cutoff_hz, gamma, zeta) for g in idx]
        Acl = np.stack([lp.A for lp in loops])
        rows = np.stack([lp.output_matrix(BUMP_OUTPUTS) for lp in loops])
        ssq, mx, mn = _simulate_batch(Acl, loops[0].B_w, rows, w, dt, k0)
        for i, k in enumerate(BUMP_OUTPUTS):
            res[k][idx] = np.sqrt(ssq[:, i] / t.size)
            ymax[k][idx] = mx[:, i]
            ymin[k][idx] = mn[:, i]
    pas = passive_loop(lm)
    run = simulate_lti(pas, w, dt, hold="foh")
    passive = {k: rms(v) for k, v in run.outputs.items()}
    shape = (n1, n3)
    peak_speed = np.maximum(np.abs(ymax["link_speed"]), np.abs(ymin["link_speed"]))
    return BumpGrid(r1_values=r1v, r2=float(r2), r3_values=r3v, cutoff_hz=float(cutoff_hz),
                    gamma=gamma, duration=float(duration), dt=float(dt),
                    link_start=float(link_start),
                    rms={k: res[k].reshape(shape) for k in BUMP_OUTPUTS[:6]},
                    peak_link_speed=peak_speed.reshape(shape),
                    link_angle_min=(link_start + ymin["link_angle_dev"]).reshape(shape),
                    link_angle_max=(link_start + ymax["link_angle_dev"]).reshape(shape),
                    link_cmd_min=(link_start + ymin["link_angle_cmd_dev"]).reshape(shape),
                    link_cmd_max=(link_start + ymax["link_angle_cmd_dev"]).reshape(shape),
                    passive=passive, stable=stable.reshape(shape),
                    solved=solved.reshape(shape), K=K.reshape(n1, n3, 4))


@dataclass(frozen=True)
class BumpChoice:
    """The design :func:`best_bump_weights` picked, with its numbers."""

    weights: tuple[float, float, float]
    K: np.ndarray
    improvement_pct: dict[str, float]
    rms: dict[str, float]
    peak_link_speed: float
    link_angle_range: tuple[float, float]
    link_cmd_range: tuple[float, float]
    feasible_points: int


def best_bump_weights(grid: BumpGrid, max_link_speed: float = 6.0,
                      link_range: tuple[float, float] = (math.radians(20), math.radians(160)),
                      travel: str = "susp_defl",
                      command_range: tuple[float, float] | None = None) -> BumpChoice | None:
    """Most comfortable feasible design of a bump grid, or None.

    Feasible: loop stable; ``travel`` and tyre_defl rms not worse than passive;
    peak link speed <= ``max_link_speed`` [rad/s] (MG996R: about 6); link angle
    inside ``link_range`` [rad] (case 1: 20-160 deg); the commanded angle alpha*
    inside ``command_range`` [rad] (default ``link_range``: beyond it the block's
    clamp acts and the linear prediction does not hold; (-inf, inf) disables it).
    For a linear prediction that holds quantitatively, keep both angles where
    Gamma is within 10 % of its nominal value, about 68-120 deg for C1 and C2:
    the real block integrates u*/Gamma(alpha*).

    Parameters
    ----------
    travel : {"susp_defl", "strut_defl"}
        The travel constraint: the body-to-wheel travel z_s - z_u the hardware
        sees (default), or the equivalent spring's x1 (the thesis's y2).
    """
    if travel not in ("susp_defl", "strut_defl"):
        raise ValueError(f"travel must be 'susp_defl' or 'strut_defl', found {travel!r}")
    with np.errstate(invalid="ignore"):
        ok = (grid.stable
              & (grid.rms[travel] <= grid.passive[travel])
              & (grid.rms["tyre_defl"] <= grid.passive["tyre_defl"])
              & (grid.peak_link_speed <= max_link_speed)
              & (grid.link_angle_min >= link_range[0])
              & (grid.link_angle_max <= link_range[1]))
        cr = link_range if command_range is None else command_range
        ok &= (grid.link_cmd_min >= cr[0]) & (grid.link_cmd_max <= cr[1])
    if not np.any(ok):
        return None
    score = np.where(ok, grid.improvement_pct("body_acc"), -np.inf)
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    names = ("body_acc", "susp_defl", "strut_defl", "tyre_defl")
    return BumpChoice(
        weights=(float(grid.r1_values[i]), grid.r2, float(grid.r3_values[j])),
        K=grid.K[i, j].copy(),
        improvement_pct={k: float(grid.improvement_pct(k)[i, j]) for k in names},
        rms={k: float(v[i, j]) for k, v in grid.rms.items()},
        peak_link_speed=float(grid.peak_link_speed[i, j]),
        link_angle_range=(float(grid.link_angle_min[i, j]), float(grid.link_angle_max[i, j])),
        link_cmd_range=(float(grid.link_cmd_min[i, j]), float(grid.link_cmd_max[i, j])),
        feasible_points=int(np.sum(ok)))
