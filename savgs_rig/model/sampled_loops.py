"""Discrete time: the loops sampled exactly, their sampled-noise statistics, simulation.

The highway's road velocity is held over each sample (zero-order hold); smooth
roads are linear between samples (first-order hold). Both are exact
discretisations (:mod:`savgs_rig.model.lti`), so a simulation differs from the
continuous loop only by how the input is sampled.

References: SPEC section 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import LinearModelError
from savgs_rig.model import lti
from savgs_rig.model.closed_loops import LoopSystem
from savgs_rig.model.loop_statistics import _core, _drift_rates, _stationary


def discretise(system: LoopSystem, dt: float, hold: str = "zoh") -> tuple[np.ndarray, ...]:
    """Exact discretisation of the loop for an input held over each step.

    Parameters
    ----------
    dt : float  Step [s].
    hold : {"zoh", "foh"}
        ``"zoh"``: w constant over [t_k, t_k+1) (the highway's held samples);
        returns (Ad, Bd). ``"foh"``: w linear between samples (smooth roads);
        returns (Ad, B0, B1) with x_k+1 = Ad x_k + B0 w_k + B1 (w_k+1 - w_k).
    """
    key = ("disc", float(dt), hold)
    c = system._cache
    if key in c:
        return c[key]
    if hold == "zoh":
        res = lti.zoh(system.A, system.B_w, dt)
    elif hold == "foh":
        res = lti.foh(system.A, system.B_w, dt)
    else:
        raise LinearModelError(f"hold must be 'zoh' or 'foh', found {hold!r}")
    c[key] = res
    return res


def _n_steps(dt: float, duration: float) -> int:
    if not (dt > 0 and duration > 0 and dt <= duration):
        raise LinearModelError(f"need 0 < dt <= duration, found dt={dt}, duration={duration}")
    return int(math.ceil(duration / dt - 1e-9))


def expected_mean_square_finite(system: LoopSystem, V: float, dt: float,
                                duration: float) -> dict[str, float]:
    """Expected mean square over a sampled run that starts at rest.

    The road velocity is the highway's discrete noise (each sample N(0, V/dt)
    held over dt) through the exact ZOH discretisation; the mean square is over
    the samples t_k = k dt, k = 0..N, N = ceil(duration/dt), z_0 = 0, as a
    simulation reports it. It differs from the stationary value (:func:`exact_rms`
    squared) by the time-step bias (held noise has the right intensity only at
    low frequency) and the start-at-rest bias (the first ~1/|slowest pole| s).

    Returns
    -------
    dict of str to float
        E[(1/(N+1)) sum_k y_k^2] per output [unit^2].
    """
    N = _n_steps(dt, duration)
    Ad, Bd = discretise(system, dt)
    Qd = (V / dt) * np.outer(Bd, Bd)
    n = system.n
    P = np.zeros((n, n))
    S = np.zeros((n, n))
    AdT = Ad.T
    for _ in range(N):
        P = Ad @ P @ AdT + Qd
        S += P
    Cm = system.output_matrix()
    ms = np.einsum("ij,jk,ik->i", Cm, S, Cm) / (N + 1)
    return {k: float(v) for k, v in zip(system.outputs, ms, strict=True)}


def _discrete_core(system: LoopSystem, V: float, dt: float):
    """(T, Ad_c, X): core of the ZOH loop and its stationary sample covariance.

    Ad V0 = V0 for the neutral modes, so T Ad = (T Ad T^T) T as in continuous time.
    X solves X = Ad_c X Ad_c^T + (V/dt) Bd_c Bd_c^T; None if the loop is unstable.
    """
    T = _core(system)[0]
    Ad, Bd = discretise(system, dt)
    Ad_c = T @ Ad @ T.T
    Bd_c = T @ Bd
    if _stationary(system) is None:
        return T, Ad_c, None
    X = sla.solve_discrete_lyapunov(Ad_c, (V / dt) * np.outer(Bd_c, Bd_c))
    return T, Ad_c, 0.5 * (X + X.T)


def discrete_stationary_variances(system: LoopSystem, V: float, dt: float) -> dict[str, float]:
    """Stationary variance at the samples for held noise (ZOH), per output [unit^2].

    The discrete Lyapunov equation X = Ad X Ad^T + (V/dt) Bd Bd^T on the loop's
    core; ``math.inf`` for outputs that are not stationary.
    """
    names = tuple(system.outputs)
    T, _, X = _discrete_core(system, V, dt)
    if X is None:
        return dict.fromkeys(names, math.inf)
    drift = _drift_rates(system)
    CT = system.output_matrix(names) @ T.T
    var = np.einsum("ij,jk,ik->i", CT, X, CT)
    return {k: (math.inf if drift[k] != 0.0 else float(v))
            for k, v in zip(names, var, strict=True)}


def mean_square_sampling_std(system: LoopSystem, V: float, dt: float,
                             duration: float) -> dict[str, float]:
    """Standard deviation of one run's sampled mean square, per output [unit^2].

    For a stationary Gaussian sequence y_k, Var(mean of y_k^2 over M samples) =
    (2/M) sum_|tau|<M (1 - |tau|/M) r(tau)^2 with r the autocovariance at lag
    tau (Isserlis). Uses the discrete stationary covariance (start-at-rest
    ignored); ``math.inf`` for non-stationary outputs.
    """
    M = _n_steps(dt, duration) + 1
    out = dict.fromkeys(system.outputs, math.inf)
    T, Ad_c, X = _discrete_core(system, V, dt)
    if X is None:
        return out
    drift = _drift_rates(system)
    names = [k for k in system.outputs if drift[k] == 0.0]
    CT = system.output_matrix(names) @ T.T
    G = X @ CT.T  # column j: Ad_c^tau X c_j^T
    r0 = np.einsum("ij,ji->i", CT, G)
    acc = r0 ** 2
    for tau in range(1, M):
        G = Ad_c @ G
        r = np.einsum("ij,ji->i", CT, G)
        acc = acc + 2.0 * (1.0 - tau / M) * r ** 2
        if np.all(np.abs(r) <= 1e-9 * np.abs(r0)):
            break
    for k, a in zip(names, acc, strict=True):
        out[k] = float(math.sqrt(2.0 * a / M))
    return out


@dataclass(frozen=True)
class LtiRun:
    """A linear simulation: states and outputs at t_k = k dt.

    Attributes
    ----------
    t : ndarray (m,)  [s]
    z : ndarray (m, n) or (m, n, r)  states (r runs side by side)
    outputs : dict of str to ndarray (m,) or (m, r)  in the outputs' units
    """

    t: np.ndarray
    z: np.ndarray
    outputs: dict[str, np.ndarray]


def simulate_lti(system: LoopSystem, w_samples, dt: float, hold: str = "zoh",
                 z0=None) -> LtiRun:
    """Simulate the loop exactly for a sampled road velocity.

    Parameters
    ----------
    system : LoopSystem
    w_samples : array_like, shape (m,) or (m, r)
        Road velocity at t_k = k dt [m/s]; r columns are r independent runs. With
        ``hold="zoh"`` sample k is held over [t_k, t_k+1) (as
        :meth:`savgs_rig.model.roads.WhiteNoiseHighway.samples`), so the last sample only
        matters after the final instant; with ``"foh"`` the velocity is linear
        between samples.
    dt : float
        Sample time [s].
    z0 : array_like (n,), optional
        Initial state (default: at rest, zero).

    Returns
    -------
    LtiRun
        States at the m instants t_k and every output of the loop.
    """
    w = np.asarray(w_samples, dtype=float)
    single = w.ndim == 1
    W_ = w[:, None] if single else w
    m, r = W_.shape
    n = system.n
    Z = np.empty((m, n, r))
    z = np.zeros((n, r)) if z0 is None else np.repeat(
        np.asarray(z0, dtype=float).reshape(n, 1), r, axis=1)
    Z[0] = z
    if hold == "zoh":
        Ad, B0 = discretise(system, dt, "zoh")
        B1 = None
    else:
        Ad, B0, B1 = discretise(system, dt, "foh")
    b0, b1 = B0[:, None], (None if B1 is None else B1[:, None])
    for k in range(m - 1):
        z = Ad @ z + b0 * W_[k]
        if b1 is not None:
            z += b1 * (W_[k + 1] - W_[k])
        Z[k + 1] = z
    Cm = system.output_matrix()
    Y = np.einsum("oj,mjr->omr", Cm, Z)
    if single:
        Z = Z[:, :, 0]
        Y = Y[:, :, 0]
    outputs = {k: Y[i] for i, k in enumerate(system.outputs)}
    return LtiRun(t=np.arange(m) * dt, z=Z, outputs=outputs)
