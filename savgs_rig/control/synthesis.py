"""Output-weighted LQR synthesis for the SAVGS quarter car (thesis eq. 2.7-2.11, 3.48-3.50).

The cost is J = E[r1 y1^2 + r2 y2^2 + r3 y3^2] with y = C x + D u (body
acceleration, equivalent-spring deflection x1, tyre deflection x2), so with
W = diag(r1, r2, r3)::

    Q = C^T W C,   R = D^T W D,   N = C^T W D,   u* = -K x,
    K = R^-1 (B^T P + N^T),   A^T P + P A - (P B + N) R^-1 (B^T P + N^T) + Q = 0.

The invariant zero at the origin (SPEC section 4). (A, B_u, C, D) has a
transmission zero at s = 0: the body rising at constant speed while the actuator
winds at the same speed gives y = 0 and costs nothing, so the thesis's cost
leaves one closed-loop pole at s = 0 (about 1e-7 rad/s in floating point) and the
link drifts until it reaches its range; for some weights the Riccati solver fails
outright. :func:`design_lqr` therefore adds a small weight on the body velocity,
``regularisation * trace(Q)`` on Q[2, 2] (default 1e-6), which moves that pole to
about -1 to -6 rad/s. ``regularisation=0`` gives the thesis's unregularised design
(and its zero pole). Note what this does not fix: the regularised loop still has
a non-zero DC gain from road velocity to link speed, so under a white-noise road
velocity the link angle random-walks with the road height
(:func:`savgs_rig.model.linear_model.link_drift_gain`). :func:`filter_aware_lqr`
weights the link angle itself and has no drift.

Conditioning: Q, R and N are scaled by one common factor before solving (this
leaves K unchanged); Q - N R^-1 N^T >= 0 is checked here because
``control.lqr`` does not (python-control issue #252). Every weight set gives a
stabilising gain or a :class:`SynthesisError`; weights whose ratios exceed what
double precision can resolve (the thesis's 1e24-1e28 mixed with 1e-10) end in the
error, never in NaN.

References: thesis eq. 2.7-2.11, 3.44-3.50; SPEC section 4; python-control
``statefbk.lqr``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import SynthesisError
from savgs_rig.model.linear_model import DEFAULT_ZETA, LinearModel, filtered_plant

#: Default body-velocity regularisation, as a fraction of trace(Q) (SPEC section 4).
DEFAULT_REGULARISATION = 1e-6

# A Riccati solution whose relative residual exceeds this is not trusted.
_RESIDUAL_TOL = 1e-6
# Negative eigenvalues of Q - N R^-1 N^T down to this fraction of ||Q|| are rounding.
_PSD_TOL = 1e-9


@dataclass(frozen=True)
class LqrDesign:
    """Result of an LQR synthesis.

    Attributes
    ----------
    K : ndarray
        Gain, control = -K z: shape (4,) for :func:`design_lqr` (u* [m/s] from x),
        (7,) for :func:`filter_aware_lqr` (link speed command [rad/s] from
        [x, alpha*, alpha, dalpha]).
    poles : ndarray
        Closed-loop poles of (A - B K), sorted by real part [1/s].
    riccati_residual : float
        ||ARE(P)|| / (sum of the norms of its terms), relative [-].
    weights : tuple of float
        (r1, r2, r3).
    regularisation : float
        Body-velocity weight as a fraction of trace(Q) [-].
    P : ndarray
        Riccati solution (unscaled).
    Q, R, N : ndarray
        Cost matrices actually used (regularisation included, unscaled).
    kind : str
        ``"plant"`` or ``"filter_aware"``.
    info : dict
        Extra design data (scale factor, filter-aware weights, cut-off, Gamma).
    """

    K: np.ndarray
    poles: np.ndarray
    riccati_residual: float
    weights: tuple[float, float, float]
    regularisation: float
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray
    kind: str = "plant"
    info: dict = field(default_factory=dict)

    @property
    def slowest_pole(self) -> complex:
        """The pole with the largest real part [1/s]."""
        return complex(self.poles[-1])


def _check_weights(weights) -> tuple[float, float, float]:
    try:
        w = tuple(float(v) for v in weights)
    except (TypeError, ValueError):
        raise SynthesisError(f"weights must be three numbers (r1, r2, r3), found "
                             f"{weights!r}") from None
    if len(w) != 3:
        raise SynthesisError(f"weights must be three numbers (r1, r2, r3), found {len(w)}")
    if not all(math.isfinite(v) for v in w):
        raise SynthesisError(f"weights must be finite, found {w}")
    if any(v < 0 for v in w):
        raise SynthesisError(f"weights must be >= 0, found {w}")
    if all(v == 0 for v in w):
        raise SynthesisError("weights are all zero: the cost is empty, nothing to design")
    return w


def output_weights(lm: LinearModel, weights) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Q = C^T W C (4x4), R = D^T W D (1x1), N = C^T W D (4x1) for W = diag(weights).

    Parameters
    ----------
    weights : sequence of 3 float
        r1 on body acceleration [1/(m/s^2)^2], r2 on x1 [1/m^2], r3 on tyre
        deflection [1/m^2] (any common unit of cost).
    """
    w = np.asarray(_check_weights(weights))
    Q = lm.C.T @ (w[:, None] * lm.C)
    R = np.array([[float(lm.D @ (w * lm.D))]])
    N = (lm.C.T @ (w * lm.D))[:, None]
    return 0.5 * (Q + Q.T), R, N


def riccati_residual(A, B, Q, R, N, P) -> float:
    """Relative residual of A^T P + P A - (P B + N) R^-1 (B^T P + N^T) + Q = 0 [-]."""
    G = P @ B + N
    T = G @ np.linalg.solve(R, G.T)
    res = A.T @ P + P @ A - T + Q
    scale = (np.linalg.norm(A.T @ P) + np.linalg.norm(P @ A) + np.linalg.norm(T)
             + np.linalg.norm(Q))
    return float(np.linalg.norm(res) / scale) if scale > 0 else 0.0


def _solve(A, B, Q, R, N, what: str):
    """Scaled, checked ``control.lqr``. Returns (K (m,n), P, poles, residual, scale)."""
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


def design_lqr(lm: LinearModel, weights, regularisation: float = DEFAULT_REGULARISATION,
               require_stable: bool = True) -> LqrDesign:
    """LQR gain for the plant, u* = -K x (eq. 3.48-3.50 with the cross term).

    Parameters
    ----------
    lm : LinearModel
    weights : sequence of 3 float
        (r1, r2, r3) >= 0; r1 > 0 is required because the body acceleration is
        the only output with a direct term in u (R = r1 (c_eq/m_s)^2).
    regularisation : float
        Extra weight on the body velocity dz_s, as a fraction of trace(Q) [-]
        (default 1e-6; 0 gives the thesis's design with its pole at s = 0).
    require_stable : bool
        Raise :class:`SynthesisError` if a closed-loop pole has Re >= 0. With
        ``regularisation=0`` pass False to inspect the zero pole.

    Raises
    ------
    SynthesisError
        Negative, non-finite or all-zero weights, r1 = 0, a Riccati equation that
        cannot be solved to a small residual, or (``require_stable``) a loop that
        is not asymptotically stable.
    """
    w = _check_weights(weights)
    if not (regularisation >= 0 and math.isfinite(regularisation)):
        raise SynthesisError(f"regularisation must be finite and >= 0, found {regularisation}")
    if w[0] == 0:
        raise SynthesisError("r1 must be > 0: the body acceleration is the only output with a "
                             "direct term in u, so R = r1 (c_eq/m_s)^2 = 0 otherwise")
    Q, R, N = output_weights(lm, w)
    Q = Q.copy()
    Q[2, 2] += regularisation * float(np.trace(Q))
    what = f"{lm.config} LQR with weights {w}, regularisation {regularisation:g}"
    K, P, poles, residual, scale, refined = _solve(lm.A, lm.B_u[:, None], Q, R, N, what)
    if require_stable and not np.max(poles.real) < 0:
        raise SynthesisError(f"{what}: closed loop not asymptotically stable, slowest pole "
                             f"{poles[-1]:.3e} 1/s")
    return LqrDesign(K=K.ravel(), poles=poles, riccati_residual=residual, weights=w,
                     regularisation=float(regularisation), P=P, Q=Q, R=R, N=N, kind="plant",
                     info={"scale": scale, "newton_steps": refined})


def filter_aware_weights(lm: LinearModel, weights, cutoff_hz: float, gamma: float | None = None,
                         link_stroke_weight: float | None = None,
                         command_weight: float | None = None,
                         zeta: float = DEFAULT_ZETA):
    """Cost matrices of :func:`filter_aware_lqr` over z = [x, alpha*, alpha, dalpha].

    Returns (A, B_v, Q, R, N, link_stroke_weight, command_weight).
    """
    w = _check_weights(weights)
    gamma = lm.gamma if gamma is None else float(gamma)
    A, B_v, _, rows = filtered_plant(lm, cutoff_hz, gamma, zeta)
    Cz = np.vstack([rows["body_acc"], rows["strut_defl"], rows["tyre_defl"]])
    Q = Cz.T @ (np.asarray(w)[:, None] * Cz)
    # Defaults in the thesis's own currency: the link stroke gamma*alpha [m] weighed
    # like the strut deflection (r2), the command like the thesis's implicit
    # weight on u (r1 (c_eq/m_s)^2, through the body acceleration's direct term),
    # with u ~ gamma v at low frequency.
    if link_stroke_weight is None:
        link_stroke_weight = w[1] * gamma ** 2 if w[1] > 0 else 1e-6 * float(np.trace(Q))
    if command_weight is None:
        command_weight = w[0] * (lm.D[0] * gamma) ** 2
    for name, v in (("link_stroke_weight", link_stroke_weight),
                    ("command_weight", command_weight)):
        if not (math.isfinite(v) and v > 0):
            raise SynthesisError(f"{name} must be finite and > 0, found {v}")
    Q[5, 5] += link_stroke_weight
    Q = 0.5 * (Q + Q.T)
    R = np.array([[float(command_weight)]])
    N = np.zeros((7, 1))
    return A, B_v, Q, R, N, float(link_stroke_weight), float(command_weight)


def filter_aware_lqr(lm: LinearModel, weights, cutoff_hz: float, gamma: float | None = None,
                     link_stroke_weight: float | None = None,
                     command_weight: float | None = None, regularisation: float = 0.0,
                     zeta: float = DEFAULT_ZETA) -> LqrDesign:
    """LQR over the plant with the SAVGS block in series (not in the thesis).

    State z = [x (4), alpha*, alpha, dalpha] (angles as deviations [rad]); input
    v = d alpha*/dt, the link speed command [rad/s]; u = gamma dalpha. Cost
    E[r1 y1^2 + r2 y2^2 + r3 y3^2 + q_a alpha^2 + r_v v^2]: the filter's lag is
    inside the design, and weighting the link angle (q_a > 0) removes both the
    zero pole and the link's drift. Close the loop with
    :func:`savgs_rig.model.linear_model.filter_aware_loop`.

    Parameters
    ----------
    lm : LinearModel
    weights : sequence of 3 float
        (r1, r2, r3) as in :func:`design_lqr`.
    cutoff_hz : float
        Filter cut-off [Hz].
    gamma : float, optional
        Gamma [m/rad]; default ``lm.gamma``.
    link_stroke_weight : float, optional
        q_a on alpha^2 [cost/rad^2]; default r2 gamma^2 (the stroke gamma alpha
        weighed like the strut deflection).
    command_weight : float, optional
        r_v on v^2 [cost/(rad/s)^2]; default r1 (c_eq gamma/m_s)^2.
    regularisation : float
        Optional body-velocity weight, fraction of trace(Q) (default 0; not needed).
    zeta : float
        Filter damping ratio [-].
    """
    w = _check_weights(weights)
    if not (regularisation >= 0 and math.isfinite(regularisation)):
        raise SynthesisError(f"regularisation must be finite and >= 0, found {regularisation}")
    A, B_v, Q, R, N, qa, rv = filter_aware_weights(lm, w, cutoff_hz, gamma, link_stroke_weight,
                                                   command_weight, zeta)
    Q[2, 2] += regularisation * float(np.trace(Q))
    what = (f"{lm.config} filter-aware LQR with weights {w}, f_c {cutoff_hz:g} Hz, "
            f"q_alpha {qa:.3g}, r_v {rv:.3g}")
    K, P, poles, residual, scale, refined = _solve(A, B_v[:, None], Q, R, N, what)
    if not np.max(poles.real) < 0:
        raise SynthesisError(f"{what}: closed loop not asymptotically stable, slowest pole "
                             f"{poles[-1]:.3e} 1/s")
    return LqrDesign(K=K.ravel(), poles=poles, riccati_residual=residual, weights=w,
                     regularisation=float(regularisation), P=P, Q=Q, R=R, N=N,
                     kind="filter_aware",
                     info={"scale": scale, "newton_steps": refined, "link_stroke_weight": qa,
                           "command_weight": rv,
                           "cutoff_hz": float(cutoff_hz),
                           "gamma": lm.gamma if gamma is None else float(gamma),
                           "zeta": float(zeta)})
