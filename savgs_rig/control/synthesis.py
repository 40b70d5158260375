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
leaves K unchanged); Q - N R^-1 N^T >= 0 is checked (``batched.solve_lqr``, the
Riccati core this module shares with the weight grids) because
``control.lqr`` does not (python-control issue #252). Every weight set gives a
stabilising gain or a :class:`SynthesisError`; weights whose ratios exceed what
double precision can resolve (the thesis's 1e24-1e28 mixed with 1e-10) end in the
error, never in NaN.

References: thesis eq. 2.7-2.11, 3.44-3.50; SPEC section 4; python-control
``statefbk.lqr``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from savgs_rig.control.batched import (  # noqa: F401 (public here too: riccati_residual)
    DEFAULT_REGULARISATION,
    plant_costs,
    riccati_residual,
    solve_lqr,
)
from savgs_rig.errors import SynthesisError
from savgs_rig.model.closed_loops import filtered_plant
from savgs_rig.model.plant import LinearModel
from savgs_rig.model.savgs_filter import DEFAULT_ZETA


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
    Q, R, N = plant_costs(lm, np.asarray([_check_weights(weights)]), 0.0)
    return Q[0], R[:, None], N[0][:, None]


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
    Q, R, N = plant_costs(lm, np.asarray([w]), regularisation)
    Q, R, N = Q[0], R[:, None], N[0][:, None]
    what = f"{lm.config} LQR with weights {w}, regularisation {regularisation:g}"
    K, P, poles, residual, scale, refined = solve_lqr(lm.A, lm.B_u[:, None], Q, R, N, what)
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
    K, P, poles, residual, scale, refined = solve_lqr(A, B_v[:, None], Q, R, N, what)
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
