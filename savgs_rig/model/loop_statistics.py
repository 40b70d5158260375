"""Exact stationary statistics of the closed loops under white road velocity.

Outputs that do not see the loop's structural neutral mode (body acceleration,
strut and tyre deflection, u, link speed) are stationary when the remaining poles
are stable. The link angle and susp_defl are stationary only if the loop's DC gain
from road velocity to link speed is zero; otherwise they random-walk with the road
height (the link turns :func:`link_drift_gain` rad per metre the road rises).
:func:`exact_rms` returns ``math.inf`` for those;
:func:`savgs_rig.model.sampled_loops.expected_mean_square_finite` gives their finite
mean square over a run started at rest.

References: thesis eq. 3.66-3.67; SPEC section 5.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import LinearModelError
from savgs_rig.model.closed_loops import LoopSystem

#: Keys of :func:`exact_rms` (``control_u`` is None when passive, link keys when the
#: loop has no link states).
RMS_KEYS = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed")

#
# A loop with structural neutral modes V0 (A V0 = 0) is split with the quotient
# ("core") coordinates z_c = T z, T the orthonormal complement of V0 (T V0 = 0):
# since A V0 = 0, T A = A_c T with A_c = T A T^T, so z_c obeys its own equation
# dz_c/dt = A_c z_c + T B_w w. An output c blind to the neutral modes (c V0 = 0)
# is c = (c T^T) T. The neutral coordinates a = V0^+ z obey
# da/dt = V0^+ A T^T z_c + V0^+ B_w w, so under white w they random-walk at the
# DC rate rho = V0^+ B_w - V0^+ A T^T A_c^-1 T B_w per unit w (the residue of the
# pole at s = 0); an output with c V0 != 0 drifts at (c V0) rho.

_COMPLEMENTS: dict[bytes, np.ndarray] = {}


def _complement(V0: np.ndarray) -> np.ndarray:
    """Orthonormal rows T with T V0 = 0 (memoised: each loop kind has one V0)."""
    key = V0.tobytes() + bytes(str(V0.shape), "ascii")
    T = _COMPLEMENTS.get(key)
    if T is None:
        q, _ = np.linalg.qr(V0, mode="complete")
        T = _COMPLEMENTS[key] = q[:, V0.shape[1]:].T.copy()
    return T


def _outputs(system: LoopSystem) -> tuple[tuple[str, ...], np.ndarray]:
    c = system._cache
    if "outputs" not in c:
        names = tuple(system.outputs)
        c["outputs"] = (names, system.output_matrix(names))
    return c["outputs"]


def _core(system: LoopSystem):
    """Quotient coordinates. Returns (T, A_c, B_c, V0, blind)."""
    c = system._cache
    if "core" in c:
        return c["core"]
    names, Cm = _outputs(system)
    if system.neutral is None:
        res = (np.eye(system.n), system.A, system.B_w, None, np.ones(len(names), dtype=bool))
    else:
        V0 = system.neutral
        T = _complement(V0)
        cv = Cm @ V0  # exactly zero for blind outputs (the neutral entries are 0/1)
        res = (T, T @ system.A @ T.T, T @ system.B_w, V0, ~np.any(cv != 0.0, axis=1))
    c["core"] = res
    return res


def _drift_rates(system: LoopSystem) -> dict[str, float]:
    """Per output, the DC rate of change per unit road velocity (0 if stationary)."""
    c = system._cache
    if "drift" in c:
        return c["drift"]
    T, A_c, B_c, V0, blind = _core(system)
    names, Cm = _outputs(system)
    if V0 is None or np.all(blind):
        out = dict.fromkeys(names, 0.0)
    else:
        Vp = np.linalg.solve(V0.T @ V0, V0.T)  # pseudo-inverse of V0
        try:
            rho = Vp @ system.B_w - Vp @ system.A @ (T.T @ np.linalg.solve(A_c, B_c))
        except np.linalg.LinAlgError:
            rho = np.full(V0.shape[1], np.inf)
        cv = Cm @ V0
        r = cv @ rho
        # rho vanishes (to rounding) for a loop whose DC gain to the neutral mode is zero.
        tol = 1e-12 * np.sqrt(np.sum(cv * cv, axis=1)) * math.sqrt(
            float(np.sum(Vp * Vp)) * float(system.B_w @ system.B_w))
        out = {k: (0.0 if (b or abs(v) <= t) else float(v))
               for k, v, t, b in zip(names, r.tolist(), tol.tolist(), blind.tolist(),
                                     strict=True)}
    c["drift"] = out
    return out


def loop_poles(system: LoopSystem, include_neutral: bool = False) -> np.ndarray:
    """Poles of the loop, sorted by real part (largest last) [1/s].

    The structural eigenvalues at s = 0 (``system.neutral``) are left out unless
    ``include_neutral``: they are the absolute link angle (or actuator stroke),
    which the plant does not see, not a property of the design.
    """
    A = system.A if include_neutral else _core(system)[1]
    p = np.linalg.eigvals(A)
    return p[np.argsort(p.real, kind="stable")]


def is_stable(system: LoopSystem) -> bool:
    """True when every pole except the structural neutral ones has Re < 0."""
    return bool(np.max(loop_poles(system).real) < 0.0)


def _lyapunov(A: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """S with A S + S A^T + b b^T = 0, or None when A is not Hurwitz.

    Bartels-Stewart (what ``scipy.linalg.solve_continuous_lyapunov`` does) with
    the LAPACK calls made directly, to save Python overhead on these small
    matrices: one real Schur form (``gees``, which also returns the eigenvalues
    for the stability test), one triangular Sylvester solve (``trsyl``).
    """
    A = np.asarray(A, dtype=float)
    Ts, _, wr, _, U, _, info = _GEES(_no_select, A, compute_v=1, sort_t=0)
    if info != 0:
        raise LinearModelError(f"Schur decomposition failed (LAPACK gees info {info})")
    if np.max(wr) >= 0.0:
        return None
    bu = U.T @ b
    Y, scale, info = _TRSYL(Ts, Ts, -np.outer(bu, bu), tranb="T")
    if info < 0:
        raise LinearModelError(f"Lyapunov solve failed (LAPACK trsyl info {info})")
    S = U @ (Y / scale) @ U.T
    return 0.5 * (S + S.T)


def _no_select(wr, wi):  # gees's eigenvalue-ordering callback (ordering unused)
    return False


_GEES, _TRSYL = sla.get_lapack_funcs(("gees", "trsyl"), (np.zeros((1, 1)),))


def _stationary(system: LoopSystem):
    """Unit-intensity stationary covariance of the core coordinates (or None)."""
    c = system._cache
    if "S_c" not in c:
        T, A_c, B_c, _, _ = _core(system)
        c["S_c"] = _lyapunov(A_c, B_c)
    return c["S_c"]


def stationary_covariance(system: LoopSystem, V: float) -> np.ndarray:
    """Steady-state covariance of z for white w of intensity V [m^2/s].

    Solves A S + S A^T + B_w V B_w^T = 0. For a loop with structural neutral
    modes this is the covariance of the core coordinates T z (see
    :func:`core_map`); the neutral coordinates themselves are not stationary.

    Raises
    ------
    LinearModelError
        If the loop is unstable.
    """
    S = _stationary(system)
    if S is None:
        raise LinearModelError(f"{system.kind} loop is unstable: poles "
                               f"{loop_poles(system)[-2:]} [1/s]; no stationary covariance")
    return V * S


def core_map(system: LoopSystem) -> np.ndarray:
    """T with z_c = T z the loop's core coordinates (identity without neutral modes)."""
    return _core(system)[0]


def exact_variances(system: LoopSystem, V: float) -> dict[str, float]:
    """Stationary variance of every output [unit^2]; ``math.inf`` when not stationary."""
    names, Cm = _outputs(system)
    S = _stationary(system)
    if S is None:
        return dict.fromkeys(names, math.inf)
    T = _core(system)[0]
    drift = _drift_rates(system)
    CT = Cm @ T.T
    var = V * np.einsum("ij,jk,ik->i", CT, S, CT)
    return {k: (math.inf if drift[k] != 0.0 else max(float(v), 0.0))
            for k, v in zip(names, var, strict=True)}


def exact_rms(system: LoopSystem, V: float) -> dict[str, float | None]:
    """Exact steady-state rms for white road velocity of intensity V.

    Parameters
    ----------
    system : LoopSystem
    V : float
        Intensity of the road-velocity white noise, E[w(t) w(t+tau)] = V delta(tau)
        [m^2/s] (highway: V = 2 pi eps_f v, eq. 3.66). V = 1 gives the normalised
        rms (rms / sqrt(V)).

    Returns
    -------
    dict
        Keys :data:`RMS_KEYS`: body_acc [m/s^2], strut_defl, susp_defl, tyre_defl [m],
        control_u [m/s] (None when passive), link_speed [rad/s] (None without a
        link). ``math.inf`` for an output that is not stationary (unstable loop, or
        susp_defl of a loop whose link angle drifts).
    """
    var = exact_variances(system, V)
    return {k: (math.sqrt(var[k]) if k in var else None) for k in RMS_KEYS}


def normalised_rms(system: LoopSystem) -> dict[str, float | None]:
    """rms / sqrt(V): :func:`exact_rms` at unit intensity [unit / sqrt(m^2/s)]."""
    return exact_rms(system, 1.0)


def drift_gain(system: LoopSystem, output: str) -> float:
    """Asymptotic change of ``output`` per metre of road rise [output unit / m].

    The residue of the structural pole at s = 0, c V0 L0 B_w: the loop's DC gain
    from road velocity to the output's rate. Under white road velocity the
    output's variance then grows like gain^2 V t (a random walk that follows the
    road height). Zero for a stationary output.
    """
    if output not in system.outputs:
        raise LinearModelError(f"{system.kind} loop has no output {output!r}; "
                               f"valid: {', '.join(system.outputs)}")
    return float(_drift_rates(system)[output])


def link_drift_gain(system: LoopSystem) -> float:
    """Link rotation per metre of road rise [rad/m] (0 without a drifting link)."""
    if "link_angle_dev" not in system.outputs:
        return 0.0
    return drift_gain(system, "link_angle_dev")
