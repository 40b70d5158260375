"""Exact discretisation of linear time-invariant systems: the one matrix exponential.

For dx/dt = A x + B u with the input held over a step dt (zero-order hold),
x_k+1 = Ad x_k + Bd u_k with Ad = e^(A dt), Bd = int_0^dt e^(A s) ds B; both come
out of one exponential of the augmented matrix (Van Loan 1978)::

    exp([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]

With the input linear between samples (first-order hold), a further integrator
block gives the ramp's response B1 (:func:`foh`). The integral of a quadratic form
along the free response, int_0^dt e^(A' s) Q e^(A s) ds, is one exponential of the
same kind (:func:`gram`; Van Loan 1978, Theorem 1): the estimator's process noise
(with A') and the QP's cost integrated over its steps. Every discretisation in the
package (loops, the linear simulator's plant, the SAVGS block's chain, the DC
motor, the weight carpets) calls :func:`zoh` or :func:`foh`.

Both take a stack of systems (A of shape (G, n, n)) as well as one. The matrix
exponential is ``scipy.linalg.expm`` (Pade, per matrix of a stack) unless
``expm=expm_stack`` is passed: a batched scaling-and-squaring Taylor series
written with einsum (no BLAS call per matrix), for many systems on a loaded
machine. The two agree to rounding per step (~1e-15 relative, tested).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla


def expm_stack(M: np.ndarray) -> np.ndarray:
    """exp(M) for a stack of small matrices (G, n, n): scaling and squaring, Taylor.

    Written with einsum (no BLAS call per matrix): ``scipy.linalg.expm`` on one
    9x9 matrix costs ~25 us single-threaded but ~8 ms when OpenBLAS threads
    contend on a loaded machine, which made a few hundred designs take seconds.
    Each matrix is scaled by 2^-s to a 1-norm <= 1/2, where the Taylor series to
    order 18 is exact to rounding (0.5^19/19! ~ 2e-23), then squared s times.
    """
    M = np.asarray(M, dtype=float)
    norm = np.max(np.sum(np.abs(M), axis=1), axis=1)
    s = np.maximum(0, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.5))).astype(int)
    X = M / (2.0 ** s)[:, None, None]
    n = M.shape[1]
    eye = np.broadcast_to(np.eye(n), M.shape)
    E = eye.copy()
    for k in range(18, 0, -1):  # Horner: I + X/1 (I + X/2 (I + ...))
        E = eye + np.einsum("gij,gjk->gik", X, E) / k
    for i in range(int(s.max(initial=0))):
        sq = np.einsum("gij,gjk->gik", E, E)
        E = np.where((s > i)[:, None, None], sq, E)
    return E


def _columns(A: np.ndarray, B) -> tuple[np.ndarray, bool]:
    """B as (..., n, m) columns; True when it was a vector (..., n)."""
    B = np.asarray(B, dtype=float)
    n = A.shape[-1]
    if B.shape[-1] == n and (B.ndim == 1 or (A.ndim == 3 and B.ndim == 2)):
        return B[..., None], True
    return B, False


def zoh(A, B, dt: float, *, expm=sla.expm) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Ad, Bd) [dt in s].

    Parameters
    ----------
    A : array_like, shape (n, n) or (G, n, n)
        State matrix (a stack of G systems is discretised at once).
    B : array_like, shape (n,), (n, m), or (G, n) / (G, n, m) for a stack
        Input matrix; a vector gives a vector Bd.
    dt : float
        Step [s].
    expm : callable
        Matrix exponential of a stack (default ``scipy.linalg.expm``; or
        :func:`expm_stack`).
    """
    A = np.asarray(A, dtype=float)
    Bc, vector = _columns(A, B)
    n, m = A.shape[-1], Bc.shape[-1]
    lead = A.shape[:-2]
    M = np.zeros((*lead, n + m, n + m))
    M[..., :n, :n] = A
    M[..., :n, n:] = Bc
    E = expm(M * dt)
    Bd = E[..., :n, n:]
    return E[..., :n, :n], (Bd[..., 0].copy() if vector else Bd.copy())


def foh(A, b, dt: float, *, expm=sla.expm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact first-order-hold discretisation of a single-input system [dt in s].

    The input is linear between samples: x_k+1 = Ad x_k + B0 w_k + B1 (w_k+1 - w_k).

    Parameters
    ----------
    A : array_like, shape (n, n) or (G, n, n)
    b : array_like, shape (n,) (or (G, n) with a stack of A)
    dt : float  Step [s].
    expm : callable  As for :func:`zoh`.

    Returns
    -------
    Ad, B0, B1 : ndarray
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[-1]
    lead = A.shape[:-2]
    M = np.zeros((*lead, n + 2, n + 2))
    M[..., :n, :n] = A * dt
    M[..., :n, n] = np.asarray(b, dtype=float) * dt
    M[..., n, n + 1] = 1.0  # the ramp's slope per step, (w_k+1 - w_k)
    E = expm(M)
    return E[..., :n, :n], E[..., :n, n].copy(), E[..., :n, n + 1].copy()


def gram(A, Q, dt: float) -> np.ndarray:
    """int_0^dt e^(A' s) Q e^(A s) ds [Q's units times s] for one system (Van Loan 1978):
    exp([[-A', Q], [0, A]] dt) = [[., G1], [0, F2]] gives F2' G1 (symmetrised).

    With A' for A it is int_0^dt e^(A s) Q e^(A' s) ds, a white noise's covariance
    over the step (``control.estimator.process_noise``).
    """
    A, Q = np.asarray(A, dtype=float), np.asarray(Q, dtype=float)
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A.T
    M[:n, n:] = Q
    M[n:, n:] = A
    E = sla.expm(M * dt)
    out = E[n:, n:].T @ E[:n, n:]
    return (out + out.T) / 2
