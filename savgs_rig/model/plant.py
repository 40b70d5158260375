"""The energy-equivalent linear quarter car (thesis eq. 3.30, 3.45-3.46) and its checks.

Plant (SPEC section 3): states x = [z_a - z_u, z_u - z_r, dz_s, dz_u], input
u = dz_s - dz_a (the speed of the equivalent linear actuator), disturbance
w = dz_r (road velocity)::

    dx/dt = A x + B_u u + B_w w
    y     = C x + D u,    y = [d2z_s, x1, x2]

The design criteria of thesis section 3.2.1 (controllability, observability, the
Lyapunov matrix of the passive plant) are here too. Closed loops built on the
plant: :mod:`savgs_rig.model.closed_loops`.

References: thesis eq. 3.30, 3.34, 3.39, 3.45-3.46; SPEC section 3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import LinearModelError
from savgs_rig.vehicle import kinematics as km
from savgs_rig.vehicle.configuration import Configuration


@dataclass(frozen=True)
class LinearModel:
    """Energy-equivalent linear quarter car (eq. 3.45-3.46).

    Attributes
    ----------
    A : ndarray, shape (4, 4)
        State matrix [1/s, 1/s^2 mixed, per state].
    B_u : ndarray, shape (4,)
        Input vector for u = dz_s - dz_a [m/s].
    B_w : ndarray, shape (4,)
        Disturbance vector for w = dz_r [m/s].
    C : ndarray, shape (3, 4)
        Performance outputs: body acceleration [m/s^2], x1 [m], x2 [m].
    D : ndarray, shape (3,)
        Direct term of u in the outputs (only the body acceleration has one).
    k_eq, c_eq : float
        Equivalent stiffness [N/m] and damping [N s/m].
    m_s, m_u : float
        Sprung and unsprung mass [kg].
    k_t, c_t : float
        Tyre stiffness [N/m] and damping [N s/m].
    gamma : float
        Gamma at the linearisation pose [m/rad] (eq. 3.26).
    config : str
        Configuration name.
    k_eq_form : str
        ``"simple"`` (k R^2, the thesis) or ``"full"`` (eq. 3.29).
    a, d : float
        Lower-arm angle and link rotation of the linearisation pose [rad].
    """

    A: np.ndarray
    B_u: np.ndarray
    B_w: np.ndarray
    C: np.ndarray
    D: np.ndarray
    k_eq: float
    c_eq: float
    m_s: float
    m_u: float
    k_t: float
    c_t: float
    gamma: float
    config: str
    k_eq_form: str
    a: float
    d: float

    state_names = ("strut_defl_x1", "tyre_defl_x2", "body_vel", "wheel_vel")
    output_names = ("body_acc", "strut_defl", "tyre_defl")


def plant_matrices(k_eq: float, c_eq: float, m_s: float, m_u: float, k_t: float,
                   c_t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                        np.ndarray]:
    """A, B_u, B_w, C, D of eq. 3.46 and the performance outputs (SPEC section 3).

    Parameters
    ----------
    k_eq : float  Equivalent suspension stiffness [N/m].
    c_eq : float  Equivalent suspension damping [N s/m].
    m_s : float  Sprung mass [kg].
    m_u : float  Unsprung mass [kg].
    k_t : float  Tyre stiffness [N/m].
    c_t : float  Tyre damping [N s/m].
    """
    A = np.array([
        [0.0, 0.0, 1.0, -1.0],
        [0.0, 0.0, 0.0, 1.0],
        [-k_eq / m_s, 0.0, -c_eq / m_s, c_eq / m_s],
        [k_eq / m_u, -k_t / m_u, c_eq / m_u, -(c_eq + c_t) / m_u],
    ])
    B_u = np.array([-1.0, 0.0, c_eq / m_s, -c_eq / m_u])
    B_w = np.array([0.0, -1.0, 0.0, c_t / m_u])
    # y1 = d2z_s = A[2] x + (c_eq/m_s) u, y2 = x1, y3 = x2.
    C = np.vstack([A[2], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    D = np.array([c_eq / m_s, 0.0, 0.0])
    return A, B_u, B_w, C, D


def build_linear_model(cfg: Configuration, k_eq_form: str = "simple", a: float | None = None,
                       d: float | None = None) -> LinearModel:
    """Linear equivalent model of configuration ``cfg`` at one pose.

    Parameters
    ----------
    cfg : Configuration
        C1 or C2.
    k_eq_form : {"simple", "full"}
        ``"simple"``: k_eq = k R^2, the thesis's linear model (default);
        ``"full"``: eq. 3.29 with the geometric term (what the multibody rig has).
    a : float, optional
        Lower-arm angle [rad]; default the static equilibrium ``cfg.alpha_la_eq``.
    d : float, optional
        Link rotation from the minimal state [rad]; default ``cfg.nominal_link``.
    """
    a = cfg.alpha_la_eq if a is None else float(a)
    d = cfg.nominal_link if d is None else float(d)
    if k_eq_form == "simple":
        k_eq = km.k_eq_simple(cfg, a, d)
    elif k_eq_form == "full":
        k_eq = km.k_eq_full(cfg, a, d)
    else:
        raise LinearModelError(f"k_eq_form must be 'simple' or 'full', found {k_eq_form!r}")
    c_eq = km.c_eq(cfg, a, d)
    A, B_u, B_w, C, D = plant_matrices(k_eq, c_eq, cfg.m_s, cfg.m_u, cfg.k_t, cfg.c_t)
    return LinearModel(A=A, B_u=B_u, B_w=B_w, C=C, D=D, k_eq=k_eq, c_eq=c_eq, m_s=cfg.m_s,
                       m_u=cfg.m_u, k_t=cfg.k_t, c_t=cfg.c_t, gamma=km.gamma(cfg, a, d),
                       config=cfg.name, k_eq_form=k_eq_form, a=a, d=d)


# --- design criteria of thesis section 3.2.1 -----------------------------------------

def controllability_matrix(lm: LinearModel) -> np.ndarray:
    """CM = [B_u, A B_u, A^2 B_u, A^3 B_u] (eq. 3.34)."""
    cols = [lm.B_u]
    for _ in range(3):
        cols.append(lm.A @ cols[-1])
    return np.column_stack(cols)


def controllability_determinant(lm: LinearModel) -> float:
    """det(CM) (eq. 3.34); thesis: -2.706e15 (C1), -1.596e15 (C2)."""
    return float(np.linalg.det(controllability_matrix(lm)))


def observability_rank(lm: LinearModel, outputs: str = "states") -> int:
    """Rank of OM = [C; C A; C A^2; C A^3] (eq. 3.39).

    Parameters
    ----------
    outputs : {"states", "performance"}
        ``"states"``: C_p = I as in the thesis (eq. 3.46); ``"performance"``: the
        three performance outputs y = C x.
    """
    if outputs == "states":
        c = np.eye(4)
    elif outputs == "performance":
        c = lm.C
    else:
        raise LinearModelError(f"outputs must be 'states' or 'performance', found {outputs!r}")
    om = np.vstack([c @ np.linalg.matrix_power(lm.A, i) for i in range(4)])
    return int(np.linalg.matrix_rank(om))


def lyapunov_matrix(lm: LinearModel) -> np.ndarray:
    """P solving A^T P + P A = -I (thesis section 3.2.2, MATLAB ``lyap(A', I)``)."""
    return sla.solve_continuous_lyapunov(lm.A.T, -np.eye(4))


def lyapunov_eigenvalues(lm: LinearModel) -> np.ndarray:
    """Eigenvalues of P (ascending); all positive means asymptotically stable."""
    return np.linalg.eigvalsh(lyapunov_matrix(lm))

