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

Its callers: :mod:`savgs_rig.control.synthesis` (single designs share
:func:`solve_lqr`), :mod:`savgs_rig.control.weight_grids` (the carpets) and the
sweep study.

References: thesis eq. 2.7-2.11, 3.48-3.50; python-control ``statefbk.lqr``;
Kleinman (1968) for the Newton iteration.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import SynthesisError
from savgs_rig.model.plant import LinearModel

#: Default body-velocity regularisation, as a fraction of trace(Q) (SPEC section 4).
DEFAULT_REGULARISATION = 1e-6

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


# --- the plant LQR over many weight sets ---------------------------------------------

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
