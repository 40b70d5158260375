"""The one batched LQR / Lyapunov engine, and the weight grids ("carpet plots") on it.

The engine (used by :mod:`savgs_rig.control.synthesis` for single designs, by the
grids here and by the sweeps):

- :func:`solve_lqr` -- one design, robust: scaled ``control.lqr`` (Schur method),
  its relative Riccati residual checked, Newton-Kleinman refinement when it is
  not small (each step one Lyapunov solve);
- :func:`solve_lqr_batch` -- many single-input designs at once: the stable
  invariant subspace of the batched 2n x 2n Hamiltonian (numpy's batched eig),
  P = U2 U1^-1, then each solution checked (Riccati residual <= 1e-10 relative,
  closed-loop stability, conditioning); a point that fails is returned as NaN
  for the caller to recompute with :func:`solve_lqr`;
- :func:`batch_lqr` -- the plant LQR of :func:`savgs_rig.control.synthesis.design_lqr`
  for many weight sets: the fast path, then :func:`solve_lqr` on the same cost
  matrices for any point it does not trust (so every reported gain is one
  ``design_lqr`` accepts; they agree to rounding, ~1e-10 relative, a test checks it);
- :func:`batch_lyapunov` -- A S + S A^T + B B^T = 0 for a stack of stable A, one
  batched linear solve in Kronecker form.

Speed: one LQR through ``control.lqr`` costs about 1 ms, too slow for 2500 designs
in under 2 s; the fast path solves them together.

Two sweeps, as in SPEC section 7:

- :func:`weight_grid` -- exact white-noise statistics of the thesis's loop through
  the linearised SAVGS block (:func:`savgs_rig.model.closed_loops.augmented_loop`) over
  an (r2, r3) grid at fixed r1 (the linear-model carpet: r1 = 1, r2 and r3 over
  decades), the covariances by :func:`batch_lyapunov` on the loop's six-state core
  [x, alpha* - alpha, dalpha] (the link angle itself is a pure integrator outside
  it, see :mod:`savgs_rig.model.closed_loops`).
- :func:`bump_grid` -- the same loop simulated under the cam bump over an (r1, r3)
  grid at fixed r2 (the multibody carpet: r2 = 1, r1 1e-10..1e-3, r3 10..1e6),
  with the link's peak speed and angle range; :func:`best_bump_weights` picks the
  most comfortable design that respects the constraints.

References: thesis eq. 2.7-2.11, 3.48-3.50; python-control ``statefbk.lqr``;
Kleinman (1968) for the Newton iteration.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import SynthesisError
from savgs_rig.model import lti
from savgs_rig.model.closed_loops import augmented_loop, passive_loop
from savgs_rig.model.loop_statistics import is_stable, normalised_rms
from savgs_rig.model.plant import LinearModel
from savgs_rig.model.roads import CamBump
from savgs_rig.model.sampled_loops import simulate_lti
from savgs_rig.model.savgs_filter import DEFAULT_ZETA, angular_cutoff, filter_matrices

#: Default body-velocity regularisation, as a fraction of trace(Q) (SPEC section 4).
DEFAULT_REGULARISATION = 1e-6

#: Outputs a weight grid reports.
GRID_OUTPUTS = ("body_acc", "strut_defl", "tyre_defl", "control_u", "link_speed")

_FAST_RESIDUAL_TOL = 1e-10  # fast-path solutions above this are recomputed by solve_lqr
# A Riccati solution whose relative residual exceeds this is not trusted.
_RESIDUAL_TOL = 1e-6
# Negative eigenvalues of Q - N R^-1 N^T down to this fraction of ||Q|| are rounding.
_PSD_TOL = 1e-9


# --- the Riccati and Lyapunov core ---------------------------------------------------

def riccati_residual(A, B, Q, R, N, P) -> float:
    """Relative residual of A^T P + P A - (P B + N) R^-1 (B^T P + N^T) + Q = 0 [-]."""
    G = P @ B + N
    T = G @ np.linalg.solve(R, G.T)
    res = A.T @ P + P @ A - T + Q
    scale = (np.linalg.norm(A.T @ P) + np.linalg.norm(P @ A) + np.linalg.norm(T)
             + np.linalg.norm(Q))
    return float(np.linalg.norm(res) / scale) if scale > 0 else 0.0


def solve_lqr(A, B, Q, R, N, what: str):
    """One LQR design: scaled, checked ``control.lqr``, Newton-refined if needed.

    Returns (K (m, n), P, poles sorted by real part, relative residual, scale,
    Newton steps); raises :class:`SynthesisError` when no accurate solution exists.
    """
    if R.shape != (B.shape[1], B.shape[1]) or np.min(np.linalg.eigvalsh(R)) <= 0:
        raise SynthesisError(f"{what}: R must be positive definite, found {R.ravel()}")
    Rinv_NT = np.linalg.solve(R, N.T)
    Qt = Q - N @ Rinv_NT
    qn = float(np.linalg.norm(Q))
    lam = float(np.min(np.linalg.eigvalsh(0.5 * (Qt + Qt.T))))
    if lam < -_PSD_TOL * max(qn, 1e-300):
        raise SynthesisError(f"{what}: Q - N R^-1 N^T must be positive semidefinite, found "
                             f"smallest eigenvalue {lam:.3e} (||Q|| = {qn:.3e})")
    # One common factor: K is unchanged, the solver sees numbers of order one.
    scale = 1.0 / max(qn, float(np.max(np.abs(R))))
    Qs, Rs, Ns = Q * scale, R * scale, N * scale
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            K, Ps, _ = control.lqr(A, B, Qs, Rs, Ns)
    except Exception as exc:  # scipy/python-control raise several types here
        raise SynthesisError(f"{what}: the Riccati equation could not be solved "
                             f"({type(exc).__name__}: {exc})") from None
    K = np.asarray(K, dtype=float)
    Ps = np.asarray(Ps, dtype=float)
    if not (np.all(np.isfinite(K)) and np.all(np.isfinite(Ps))):
        raise SynthesisError(f"{what}: the Riccati solver returned non-finite values")
    residual = riccati_residual(A, B, Qs, Rs, Ns, Ps)
    refined = 0
    if residual > _RESIDUAL_TOL and np.max(np.linalg.eigvals(A - B @ K).real) < 0:
        K, Ps, residual, refined = _newton_refine(A, B, Qs, Rs, Ns, K, Ps, residual)
    P = Ps / scale
    poles = np.linalg.eigvals(A - B @ K)
    poles = poles[np.argsort(poles.real, kind="stable")]
    if residual > _RESIDUAL_TOL:
        raise SynthesisError(f"{what}: no accurate Riccati solution (relative residual "
                             f"{residual:.2e}, expected <= {_RESIDUAL_TOL:.0e}, also after "
                             f"Newton refinement): the cost's terms span more orders of "
                             f"magnitude than double precision resolves; bring the weights' "
                             f"ratios closer")
    return K, P, poles, residual, scale, refined


def _newton_refine(A, B, Q, R, N, K, P, residual, max_iter: int = 8):
    """Newton-Kleinman steps from a stabilising gain (each one Lyapunov solve).

    For wide weight spreads the Schur-based solver returns a stabilising but
    inaccurate P (relative residual ~1e-5); Newton's method converges
    quadratically from any stabilising gain. Returns the best (K, P, residual,
    steps) found; a step that loses stability or does not improve ends it.
    """
    Rinv_NT = np.linalg.solve(R, N.T)
    At = A - B @ Rinv_NT
    Qt = Q - N @ Rinv_NT
    best = (K, P, residual, 0)
    Kv = K - Rinv_NT
    for it in range(1, max_iter + 1):
        Ai = At - B @ Kv
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                Pn = sla.solve_continuous_lyapunov(Ai.T, -(Qt + Kv.T @ R @ Kv))
        except (ValueError, np.linalg.LinAlgError):
            break
        Pn = 0.5 * (Pn + Pn.T)
        Kv = np.linalg.solve(R, B.T @ Pn)
        Kn = Kv + Rinv_NT
        if not (np.all(np.isfinite(Kn)) and np.max(np.linalg.eigvals(A - B @ Kn).real) < 0):
            break
        res = riccati_residual(A, B, Q, R, N, Pn)
        if res >= best[2]:
            break
        best = (Kn, Pn, res, it)
        if res < 1e-13:
            break
    return best


def solve_lqr_batch(A: np.ndarray, b: np.ndarray, Q: np.ndarray, R: np.ndarray,
                    N: np.ndarray | None = None) -> np.ndarray:
    """Fast path: many single-input LQR designs on one plant at once.

    Parameters
    ----------
    A : ndarray (n, n)  plant.
    b : ndarray (n,)  input vector.
    Q : ndarray (G, n, n);  R : ndarray (G,) > 0;  N : ndarray (G, n), optional
        Cost matrices per design (N = 0 when omitted).

    Returns
    -------
    K : ndarray (G, n)
        Gains, control = -K x; NaN rows where the fast path is not trusted
        (Hamiltonian without n stable eigenvalues, ill-conditioned U1, relative
        Riccati residual above 1e-10, unstable loop): recompute those with
        :func:`solve_lqr`.
    """
    G, n = Q.shape[0], A.shape[0]
    K = np.full((G, n), np.nan)
    if G == 0:
        return K
    N = np.zeros((G, n)) if N is None else N
    # Common scale per design (K unchanged), as solve_lqr does.
    s = 1.0 / np.maximum(np.linalg.norm(Q, axis=(1, 2)), np.abs(R))
    Qs, Rs, Ns = Q * s[:, None, None], R * s, N * s[:, None]
    At = A[None] - b[None, :, None] * (Ns / Rs[:, None])[:, None, :]
    Qt = Qs - np.einsum("gi,gj->gij", Ns, Ns) / Rs[:, None, None]
    Gm = np.outer(b, b)[None] / Rs[:, None, None]
    H = np.zeros((G, 2 * n, 2 * n))
    H[:, :n, :n] = At
    H[:, :n, n:] = -Gm
    H[:, n:, :n] = -Qt
    H[:, n:, n:] = -np.transpose(At, (0, 2, 1))
    with np.errstate(all="ignore"):
        lam, vec = np.linalg.eig(H)
        order = np.argsort(lam.real, axis=1)[:, :n]
        good = np.sum(lam.real < 0, axis=1) == n
        V = np.take_along_axis(vec, order[:, None, :], axis=2)
        U1, U2 = V[:, :n, :], V[:, n:, :]
        P = np.zeros((G, n, n))
        if np.any(good):
            Pg = np.real(np.linalg.solve(np.transpose(U1[good], (0, 2, 1)),
                                         np.transpose(U2[good], (0, 2, 1))))
            P[good] = 0.5 * (Pg + np.transpose(Pg, (0, 2, 1)))
            good[good] &= np.linalg.cond(U1[good]) < 1e12
        Ks = (np.einsum("i,gij->gj", b, P) + Ns) / Rs[:, None]
        # Riccati residual (relative), as riccati_residual.
        Gv = np.einsum("gij,j->gi", P, b) + Ns
        T = np.einsum("gi,gj->gij", Gv, Gv) / Rs[:, None, None]
        AtP = np.einsum("ji,gjk->gik", A, P)
        PA = np.einsum("gij,jk->gik", P, A)
        res = AtP + PA - T + Qs
        scale = (np.linalg.norm(AtP, axis=(1, 2)) + np.linalg.norm(PA, axis=(1, 2))
                 + np.linalg.norm(T, axis=(1, 2)) + np.linalg.norm(Qs, axis=(1, 2)))
        rel = np.linalg.norm(res, axis=(1, 2)) / scale
        Acl = A[None] - b[None, :, None] * Ks[:, None, :]
        maxre = np.max(np.linalg.eigvals(Acl).real, axis=1)
        good &= np.isfinite(rel) & (rel < _FAST_RESIDUAL_TOL) & (maxre < 0)
        good &= np.all(np.isfinite(Ks), axis=1)
    K[good] = Ks[good]
    return K


def batch_lyapunov(Ac: np.ndarray, Bw: np.ndarray) -> np.ndarray:
    """Solve A S + S A^T + B B^T = 0 for a stack of stable A (Kronecker form)."""
    G, n, _ = Ac.shape
    eye = np.eye(n)
    # vec(A S + S A^T) = (I kron A + A kron I) vec(S)  (column-major vec).
    L = np.einsum("ij,gkl->gikjl", eye, Ac).reshape(G, n * n, n * n)
    L += np.einsum("gij,kl->gikjl", Ac, eye).reshape(G, n * n, n * n)
    rhs = -np.outer(Bw, Bw).reshape(n * n, order="F")
    S = np.linalg.solve(L, np.broadcast_to(rhs, (G, n * n))[..., None])[..., 0]
    S = S.reshape(G, n, n, order="F")
    return 0.5 * (S + np.transpose(S, (0, 2, 1)))


#: The name the sweep study calls (:mod:`savgs_rig.studies.sweep`); same function.
_batch_lyapunov = batch_lyapunov


# --- the plant LQR over many weight sets ---------------------------------------------

def _check_values(name: str, values) -> np.ndarray:
    v = np.atleast_1d(np.asarray(values, dtype=float))
    if v.ndim != 1 or v.size == 0 or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise SynthesisError(f"{name} must be a non-empty 1-d array of finite weights >= 0, "
                             f"found {values!r}")
    return v


def plant_costs(lm: LinearModel, weights: np.ndarray,
                regularisation: float = DEFAULT_REGULARISATION):
    """Q = C^T W C (+ body-velocity regularisation), R = D^T W D, N = C^T W D per design.

    Parameters
    ----------
    weights : ndarray (G, 3)
        (r1, r2, r3) per design, W = diag(weights).
    regularisation : float
        regularisation * trace(C^T W C) is added to Q[2, 2] [-].

    Returns
    -------
    Q (G, 4, 4), R (G,), N (G, 4) : ndarray
    """
    Wt = np.asarray(weights, dtype=float)
    C, D = lm.C, lm.D
    Q = np.matmul(C.T, Wt[:, :, None] * C)
    Q = 0.5 * (Q + np.transpose(Q, (0, 2, 1)))
    Q[:, 2, 2] += regularisation * np.trace(Q, axis1=1, axis2=2)
    WD = Wt * D
    return Q, WD @ D, WD @ C


def batch_lqr(lm: LinearModel, weights: np.ndarray,
              regularisation: float = DEFAULT_REGULARISATION):
    """Solve many plant LQR designs at once.

    Parameters
    ----------
    weights : ndarray, shape (G, 3)
        (r1, r2, r3) per design.
    regularisation : float
        Body-velocity weight, fraction of trace(Q) (as :func:`design_lqr`).

    Returns
    -------
    K : ndarray (G, 4)
        Gains (NaN rows where no design exists).
    solved : ndarray (G,) of bool
        The design exists and stabilises the plant (as :func:`design_lqr` decides).
    fallback : ndarray (G,) of bool
        The fast path did not trust the point; it was recomputed with :func:`solve_lqr`
        (on the same cost matrices, as :func:`design_lqr` solves it).
    """
    Wt = np.asarray(weights, dtype=float)
    G = Wt.shape[0]
    Q, R, N = plant_costs(lm, Wt, regularisation)
    ok = (Wt[:, 0] > 0) & np.all(np.isfinite(Wt), axis=1) & np.all(Wt >= 0, axis=1)
    K = np.full((G, 4), np.nan)
    idx = np.flatnonzero(ok)
    K[idx] = solve_lqr_batch(lm.A, lm.B_u, Q[idx], R[idx], N[idx])
    fallback = ~np.all(np.isfinite(K), axis=1)
    regularisation_ok = regularisation >= 0 and math.isfinite(regularisation)
    for g in np.flatnonzero(fallback & ok & regularisation_ok):
        what = f"{lm.config} LQR with weights {tuple(Wt[g])}, regularisation {regularisation:g}"
        try:
            Kg, _, poles, _, _, _ = solve_lqr(lm.A, lm.B_u[:, None], Q[g], R[g:g + 1, None],
                                              N[g][:, None], what)
        except SynthesisError:
            continue
        if np.max(poles.real) < 0:  # design_lqr's require_stable
            K[g] = Kg.ravel()
    solved = np.all(np.isfinite(K), axis=1)
    return K, solved, fallback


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
    passive = {k: float(np.sqrt(np.mean(v ** 2))) for k, v in run.outputs.items()}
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
