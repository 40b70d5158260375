"""The energy-equivalent linear quarter car, its closed loops and their exact statistics.

Plant (SPEC section 3, thesis eq. 3.30 and 3.45-3.46): states
x = [z_a - z_u, z_u - z_r, dz_s, dz_u], input u = dz_s - dz_a (the speed of the
equivalent linear actuator), disturbance w = dz_r (road velocity)::

    dx/dt = A x + B_u u + B_w w
    y     = C x + D u,    y = [d2z_s, x1, x2]

Closed loops built on it (all LTI, driven by w only):

========== ================================================ =====================
loop       states                                           link
========== ================================================ =====================
passive    x                                                locked (u = 0)
ideal      x, s = z_s - z_a                                 u = u* = -K x
filtered   x, alpha*, alpha, dalpha (deviations, rad)       SAVGS block, Gamma
                                                            constant (eq. 3.51)
filter-    same as filtered, but the gain acts on all seven  v = dalpha* = -K z
aware      states (see :func:`savgs_rig.control.synthesis.filter_aware_lqr`)
========== ================================================ =====================

``alpha*`` is the commanded link angle (it integrates u*/Gamma), ``alpha`` and
``dalpha`` the output of the second-order low pass
d2alpha + 2 zeta w_c dalpha + w_c^2 alpha = w_c^2 alpha* (eq. 3.51), and the
applied equivalent speed is u = Gamma dalpha. Angles are deviations from the
starting (nominal) link angle. The actuator stroke z_s - z_a is the integral of
u, so the body-to-wheel travel is susp_defl = z_s - z_u = x1 + Gamma alpha
(filtered) or x1 + s (ideal); passive, it is x1.

A structural neutral mode: in the filtered loop nothing feeds the absolute link
angle back (the plant only sees its rate), so alpha* = alpha = const, x = 0 is
an equilibrium for any constant: the loop matrix always has an exact eigenvalue
at s = 0 (likewise the stroke s of the ideal loop). Outputs that do not see
this mode (body acceleration, strut and tyre deflection, u, link speed) are
stationary when the remaining poles are stable. The link angle and susp_defl
are stationary only if the loop's DC gain from road velocity to link speed is
zero; otherwise they random-walk with the road height (the link turns
``link_drift_gain`` rad per metre the road rises). :func:`exact_rms` returns
``math.inf`` for those; :func:`expected_mean_square_finite` gives their finite
mean square over a run started at rest.

References: thesis eq. 3.30, 3.45-3.52; SPEC sections 3-5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from savgs_rig.errors import LinearModelError
from savgs_rig.vehicle import kinematics as km
from savgs_rig.vehicle.configuration import Configuration

#: Output names every closed loop may define, in a fixed order.
OUTPUT_NAMES = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "u_star",
                "link_speed", "link_angle_dev", "link_angle_cmd_dev")

#: Keys of :func:`exact_rms` (``control_u`` is None when passive, link keys when the
#: loop has no link states).
RMS_KEYS = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed")

DEFAULT_ZETA = 0.707  # SAVGS low-pass damping ratio zeta_f (eq. 3.51, SPEC section 4)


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


# --- closed loops -------------------------------------------------------------------

@dataclass(frozen=True)
class LoopSystem:
    """A linear closed loop driven by the road velocity w [m/s].

    dz/dt = A z + B_w w; each output is a row ``c`` with y = c z (no loop here
    has a direct term in w).

    Attributes
    ----------
    kind : str
        ``"passive"``, ``"ideal"``, ``"filtered"`` or ``"filter_aware"``.
    A : ndarray, shape (n, n)
    B_w : ndarray, shape (n,)
    state_names : tuple of str
    outputs : dict of str to ndarray (n,)
        Output rows, keys from :data:`OUTPUT_NAMES`.
    neutral : ndarray (n, k) or None
        Right eigenvectors of the structural eigenvalues at s = 0 (exact by
        construction; see the module docstring).
    gamma : float or None
        Gamma used by the loop [m/rad].
    cutoff_hz : float or None
        Low-pass cut-off [Hz].
    zeta : float or None
        Low-pass damping ratio [-].
    K : ndarray or None
        The feedback gain the loop was built with.
    config : str
    """

    kind: str
    A: np.ndarray
    B_w: np.ndarray
    state_names: tuple[str, ...]
    outputs: dict[str, np.ndarray]
    neutral: np.ndarray | None = None
    gamma: float | None = None
    cutoff_hz: float | None = None
    zeta: float | None = None
    K: np.ndarray | None = None
    config: str = ""
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return self.A.shape[0]

    def output_matrix(self, names=None) -> np.ndarray:
        """Stack the rows of ``names`` (default: all outputs) into a matrix."""
        names = tuple(self.outputs) if names is None else tuple(names)
        return np.vstack([self.outputs[k] for k in names])


def _gain(K, n: int, what: str) -> np.ndarray:
    K = np.asarray(K, dtype=float).ravel()
    if K.shape != (n,):
        raise LinearModelError(f"{what}: gain must have shape ({n},), found {K.shape}")
    if not np.all(np.isfinite(K)):
        raise LinearModelError(f"{what}: gain must be finite, found {K}")
    return K


def passive_loop(lm: LinearModel) -> LoopSystem:
    """The passive quarter car (link locked, u = 0): states x."""
    out = {
        "body_acc": lm.C[0].copy(),
        "strut_defl": lm.C[1].copy(),
        "susp_defl": lm.C[1].copy(),  # no actuator stroke: z_s - z_u = x1
        "tyre_defl": lm.C[2].copy(),
    }
    return LoopSystem(kind="passive", A=lm.A.copy(), B_w=lm.B_w.copy(),
                      state_names=LinearModel.state_names, outputs=out, config=lm.config)


def ideal_loop(lm: LinearModel, K) -> LoopSystem:
    """u = u* = -K x with no actuator dynamics; states [x, s = z_s - z_a].

    Parameters
    ----------
    K : array_like, shape (4,)
        State-feedback gain (u* = -K x) [m/s per state unit].
    """
    K = _gain(K, 4, "ideal_loop")
    A = np.zeros((5, 5))
    A[:4, :4] = lm.A - np.outer(lm.B_u, K)
    A[4, :4] = -K  # ds/dt = u
    B_w = np.concatenate([lm.B_w, [0.0]])
    u = np.concatenate([-K, [0.0]])
    e = np.eye(5)
    out = {
        "body_acc": np.concatenate([lm.C[0], [0.0]]) + lm.D[0] * u,
        "strut_defl": e[0].copy(),
        "susp_defl": e[0] + e[4],
        "tyre_defl": e[1].copy(),
        "control_u": u,
        "u_star": u.copy(),
    }
    return LoopSystem(kind="ideal", A=A, B_w=B_w,
                      state_names=LinearModel.state_names + ("actuator_stroke",),
                      outputs=out, neutral=e[:, [4]], K=K, config=lm.config)


FILTER_STATE_NAMES = LinearModel.state_names + ("link_angle_cmd_dev", "link_angle_dev",
                                                "link_speed")


def filter_matrices(cutoff_hz: float, zeta: float = DEFAULT_ZETA) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """A_f, B_f of the SAVGS low pass (eq. 3.52) for states [alpha, dalpha].

    Parameters
    ----------
    cutoff_hz : float  Cut-off frequency f_c [Hz], omega_c = 2 pi f_c.
    zeta : float  Damping ratio [-].
    """
    if not (cutoff_hz > 0 and math.isfinite(cutoff_hz)):
        raise LinearModelError(f"cutoff_hz must be a finite number > 0, found {cutoff_hz}")
    wc = 2.0 * math.pi * cutoff_hz
    return np.array([[0.0, 1.0], [-wc * wc, -2.0 * zeta * wc]]), np.array([0.0, wc * wc])


def filtered_plant(lm: LinearModel, cutoff_hz: float, gamma: float | None = None,
                   zeta: float = DEFAULT_ZETA) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                        dict[str, np.ndarray]]:
    """The plant with the SAVGS block in series, open loop.

    States z = [x (4), alpha*, alpha, dalpha]; input v = d alpha*/dt, the link
    speed command [rad/s]; u = gamma dalpha. Returns (A, B_v, B_w, rows) with
    the output rows over z (no direct term in v).
    """
    gamma = lm.gamma if gamma is None else float(gamma)
    A_f, B_f = filter_matrices(cutoff_hz, zeta)
    A = np.zeros((7, 7))
    A[:4, :4] = lm.A
    A[:4, 6] = lm.B_u * gamma
    A[5:7, 5:7] = A_f
    A[5:7, 4] = B_f
    B_v = np.zeros(7)
    B_v[4] = 1.0
    B_w = np.concatenate([lm.B_w, np.zeros(3)])
    e = np.eye(7)
    u = gamma * e[6]
    rows = {
        "body_acc": np.concatenate([lm.C[0], np.zeros(3)]) + lm.D[0] * u,
        "strut_defl": e[0].copy(),
        "susp_defl": e[0] + gamma * e[5],  # z_s - z_a = int u = gamma alpha
        "tyre_defl": e[1].copy(),
        "control_u": u,
        "link_speed": e[6].copy(),
        "link_angle_dev": e[5].copy(),
        "link_angle_cmd_dev": e[4].copy(),
    }
    return A, B_v, B_w, rows


def augmented_loop(lm: LinearModel, K, cutoff_hz: float, gamma: float | None = None,
                   zeta: float = DEFAULT_ZETA) -> LoopSystem:
    """The thesis's loop through the linearised SAVGS block (Figure 3.16).

    u* = -K x, d alpha*/dt = u*/Gamma, 2nd-order low pass (eq. 3.51) to alpha,
    u = Gamma dalpha, Gamma constant (its value at the linearisation pose).

    Parameters
    ----------
    lm : LinearModel
    K : array_like, shape (4,)
        Plant state-feedback gain [m/s per state unit].
    cutoff_hz : float
        Filter cut-off f_c [Hz].
    gamma : float, optional
        Gamma [m/rad]; default ``lm.gamma``.
    zeta : float
        Filter damping ratio [-] (0.707).
    """
    K = _gain(K, 4, "augmented_loop")
    gamma = lm.gamma if gamma is None else float(gamma)
    if not (gamma != 0 and math.isfinite(gamma)):
        raise LinearModelError(f"gamma must be finite and non-zero, found {gamma}")
    A, B_v, B_w, rows = filtered_plant(lm, cutoff_hz, gamma, zeta)
    Kz = np.concatenate([K, np.zeros(3)]) / gamma  # v = u*/Gamma = -(K/Gamma) x
    A = A - np.outer(B_v, Kz)
    rows["u_star"] = -np.concatenate([K, np.zeros(3)])
    neutral = np.zeros((7, 1))
    neutral[4, 0] = neutral[5, 0] = 1.0  # alpha* = alpha = const, x = 0
    return LoopSystem(kind="filtered", A=A, B_w=B_w, state_names=FILTER_STATE_NAMES,
                      outputs=rows, neutral=neutral, gamma=gamma, cutoff_hz=cutoff_hz,
                      zeta=zeta, K=K, config=lm.config)


def filter_aware_loop(lm: LinearModel, K_aug, cutoff_hz: float, gamma: float | None = None,
                      zeta: float = DEFAULT_ZETA) -> LoopSystem:
    """Loop of a gain over the whole filtered plant: v = d alpha*/dt = -K_aug z.

    Parameters
    ----------
    K_aug : array_like, shape (7,)
        Gain over [x, alpha*, alpha, dalpha] [rad/s per state unit].
    """
    K_aug = _gain(K_aug, 7, "filter_aware_loop")
    gamma = lm.gamma if gamma is None else float(gamma)
    A, B_v, B_w, rows = filtered_plant(lm, cutoff_hz, gamma, zeta)
    A = A - np.outer(B_v, K_aug)
    rows["u_star"] = -gamma * K_aug  # the equivalent speed the command stands for
    return LoopSystem(kind="filter_aware", A=A, B_w=B_w, state_names=FILTER_STATE_NAMES,
                      outputs=rows, gamma=gamma, cutoff_hz=cutoff_hz, zeta=zeta, K=K_aug,
                      config=lm.config)


# --- exact stationary statistics ----------------------------------------------------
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


# --- discrete time: sampled noise, finite runs, simulation -------------------------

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
    n = system.n
    if hold == "zoh":
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = system.A * dt
        M[:n, n] = system.B_w * dt
        E = sla.expm(M)
        res = (E[:n, :n], E[:n, n].copy())
    elif hold == "foh":
        M = np.zeros((n + 2, n + 2))
        M[:n, :n] = system.A * dt
        M[:n, n] = system.B_w * dt
        M[n, n + 1] = 1.0
        E = sla.expm(M)
        res = (E[:n, :n], E[:n, n].copy(), E[:n, n + 1].copy())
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
