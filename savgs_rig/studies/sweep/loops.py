"""The closed filtered loops of many designs at once, and their neutral-mode quotient."""

from __future__ import annotations

import numpy as np

from savgs_rig.model import linear_model as lmod


def closed_loops(lm: lmod.LinearModel, Kz: np.ndarray, cutoff_hz, gamma: float, zeta: float):
    """Closed filtered loops (G, 7, 7), B_w (7,), output rows (G, O, 7) and their names.

    ``cutoff_hz`` may be one value or one per design. Rows: the performance
    outputs of :func:`linear_model.filtered_plant` and the link torque's
    dynamic part t = -Gamma (k_eq x1 + c_eq dx1), dx1 = dz_s - u - dz_u.
    """
    G = Kz.shape[0]
    fcs = np.broadcast_to(np.asarray(cutoff_hz, dtype=float), (G,))
    names = ("body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u", "link_speed",
             "link_angle_dev", "link_angle_cmd_dev", "torque_dyn")
    Acl = np.empty((G, 7, 7))
    rows = np.empty((G, len(names), 7))
    e = np.eye(7)
    torque = -gamma * (lm.k_eq * e[0] + lm.c_eq * (e[2] - e[3] - gamma * e[6]))
    Kn = np.nan_to_num(Kz)
    B_w = None
    for fc in np.unique(fcs):
        sel = fcs == fc
        A, B_v, B_w, r = lmod.filtered_plant(lm, float(fc), gamma, zeta)
        Acl[sel] = A[None] - B_v[None, :, None] * Kn[sel][:, None, :]
        rows[sel] = np.vstack([r[k] for k in names[:-1]] + [torque])
    if B_w is None:  # no designs: B_w does not depend on the cut-off
        B_w = lmod.filtered_plant(lm, 1.0, gamma, zeta)[2]
    return Acl, B_w, rows, names


def neutral_core(Acl: np.ndarray, B_w: np.ndarray, rows: np.ndarray):
    """Quotient by the neutral mode alpha* = alpha = const of the plant-LQR loop.

    Core coordinates [x, alpha* - alpha, dalpha]; valid for gains with no weight
    on alpha* and alpha (the plant LQR). Rows blind to the mode (r_a* + r_a = 0)
    map to [r_x, r_a*, r_da]; the others (susp_defl, the angles) random-walk and
    their core rows are meaningless (NaN).
    """
    # T maps z to core coordinates, S (7x6) lifts a core vector to a representative z.
    T = np.zeros((6, 7))
    T[:4, :4] = np.eye(4)
    T[4, 4], T[4, 5] = 1.0, -1.0
    T[5, 6] = 1.0
    S = np.zeros((7, 6))
    S[:4, :4] = np.eye(4)
    S[4, 4] = 1.0
    S[6, 5] = 1.0
    Ac = np.einsum("ij,gjk,kl->gil", T, Acl, S)
    blind = np.abs(rows[:, :, 4] + rows[:, :, 5]) == 0.0
    crow = rows @ S
    crow[~blind] = np.nan
    return Ac, T @ B_w, crow
