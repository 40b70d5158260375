"""The closed loops on the linear quarter car, all LTI and driven by the road velocity.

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
``dalpha`` the output of the SAVGS low pass (:mod:`savgs_rig.model.savgs_filter`),
and the applied equivalent speed is u = Gamma dalpha. Angles are deviations from
the starting (nominal) link angle. The actuator stroke z_s - z_a is the integral
of u, so the body-to-wheel travel is susp_defl = z_s - z_u = x1 + Gamma alpha
(filtered) or x1 + s (ideal); passive, it is x1.

A structural neutral mode: in the filtered loop nothing feeds the absolute link
angle back (the plant only sees its rate), so alpha* = alpha = const, x = 0 is
an equilibrium for any constant: the loop matrix always has an exact eigenvalue
at s = 0 (likewise the stroke s of the ideal loop). ``LoopSystem.neutral`` holds
those modes; :mod:`savgs_rig.model.loop_statistics` works on the rest.

References: thesis eq. 3.45-3.52, Figure 3.16; SPEC sections 3-4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from savgs_rig.errors import LinearModelError
from savgs_rig.model.plant import LinearModel
from savgs_rig.model.savgs_filter import DEFAULT_ZETA, angular_cutoff, filter_matrices

#: Output names every closed loop may define, in a fixed order.
OUTPUT_NAMES = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "u_star",
                "link_speed", "link_angle_dev", "link_angle_cmd_dev")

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


def filtered_plant(lm: LinearModel, cutoff_hz: float, gamma: float | None = None,
                   zeta: float = DEFAULT_ZETA) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                        dict[str, np.ndarray]]:
    """The plant with the SAVGS block in series, open loop.

    States z = [x (4), alpha*, alpha, dalpha]; input v = d alpha*/dt, the link
    speed command [rad/s]; u = gamma dalpha. Returns (A, B_v, B_w, rows) with
    the output rows over z (no direct term in v).
    """
    gamma = lm.gamma if gamma is None else float(gamma)
    A_f, B_f, _, _ = filter_matrices(angular_cutoff(cutoff_hz), zeta)
    A = np.zeros((7, 7))
    A[:4, :4] = lm.A
    A[:4, 6] = lm.B_u * gamma
    A[5:7, 5:7] = A_f
    A[5:7, 4] = B_f[:, 0]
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
