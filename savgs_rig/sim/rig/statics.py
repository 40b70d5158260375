"""The rig's statics: the forces that hold the compiled model at its build pose.

:func:`solve_statics` gives the strut free length and the tyre spring reference
that put the static equilibrium at the table's angle; :func:`feasible_motion`
(the mechanism's motions with the road still) and :func:`tendon_jacobian` serve it
and the linearisation (``equilibrium.linearise``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.linalg import null_space

from savgs_rig.vehicle import kinematics as kin
from savgs_rig.vehicle.configuration import Configuration


@dataclass
class Statics:
    """Static balance of the build pose, from the compiled model.

    Attributes
    ----------
    strut_force : float
        Compressive strut force holding the pose [N].
    tyre_force : float
        Tyre load [N] (the weight of everything above the tyre slide).
    extra_strut_force : float
        ``strut_force`` minus eq. 3.7's m_s g/|R| [N]: the arms' weight share and
        the mass distribution's effect.
    free_length : float
        Strut free length putting the equilibrium at the build pose [m].
    tyre_springref : float
        Tyre slide reference [m].
    residual : float
        Largest unbalanced generalised force after the solve [N or N m].
    """

    strut_force: float
    tyre_force: float
    extra_strut_force: float
    free_length: float
    tyre_springref: float
    residual: float


def _dense_rows(m: mujoco.MjModel, d: mujoco.MjData, rows: np.ndarray) -> np.ndarray:
    j = np.asarray(d.efc_J)
    if j.size == d.nefc * m.nv:
        return j.reshape(d.nefc, m.nv)[rows]
    out = np.zeros((d.nefc, m.nv))
    mujoco.mju_sparse2dense(out, j, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind)
    return out[rows]


def tendon_jacobian(m: mujoco.MjModel, d: mujoco.MjData, tendon: int) -> np.ndarray:
    """Dense row dL/dq of one tendon after ``mj_forward`` [m per unit of q]."""
    out = np.zeros((m.ntendon, m.nv))
    mujoco.mju_sparse2dense(out, np.asarray(d.ten_J), m.ten_J_rownnz, m.ten_J_rowadr,
                            m.ten_J_colind)
    return out[tendon]


def feasible_motion(m: mujoco.MjModel, d: mujoco.MjData,
                    exciter_fixed: bool = True) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Generalised velocities the mechanism allows with the tyre on a fixed road.

    Constraints: the equality rows (wishbone loop, link lock), the exciter and the
    wheel spin held, and the tyre contact body's vertical velocity zero. The
    result spans the body's and the wheel's vertical motion.

    Returns
    -------
    basis : ndarray, shape (nv, 2)
        Columns: unit chassis velocity with the wheel centre still, and unit
        wheel-centre velocity with the chassis still [per m/s].
    jac : dict
        The rows used (``"constraints"``, ``"z_s"``, ``"z_u"``).
    """
    mujoco.mj_forward(m, d)
    eq_rows = np.flatnonzero(np.asarray(d.efc_type) == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    rows = [_dense_rows(m, d, eq_rows)]
    for jname in ("wheel_spin", "tyre_roll", "post_z", "cam_hinge"):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, jname)
        if jid >= 0 and (exciter_fixed or jname in ("wheel_spin", "tyre_roll")):
            r = np.zeros((1, m.nv))
            r[0, m.jnt_dofadr[jid]] = 1.0
            rows.append(r)
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jacp, None,
                      mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tyre_contact"))
    rows.append(jacp[2:3])
    cons = np.vstack(rows)
    zs = np.zeros((1, m.nv))
    zs[0, m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "chassis_z")]] = 1.0
    jsite = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jsite, None,
                      mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "wheel_centre"))
    zu = jsite[2:3]
    n = null_space(cons, rcond=1e-9)
    # Coordinates (z_s, z_u) on the null space: basis = N (P N)^-1, P = [zs; zu].
    p = np.vstack([zs, zu])
    basis = n @ np.linalg.solve(p @ n, np.eye(2))
    return basis, {"constraints": cons, "z_s": zs, "z_u": zu}


def solve_statics(m: mujoco.MjModel, cfg: Configuration) -> Statics:
    """Strut and tyre forces that hold the compiled model at its build pose.

    The model must have been built with zero spring forces at the pose (strut
    free length equal to its length, tyre springref 0); the virtual work of
    gravity, strut and tyre on the two feasible motions of :func:`feasible_motion`
    must vanish (eq. 3.4 on the true geometry, with every body's weight).
    """
    d = mujoco.MjData(m)
    basis, _ = feasible_motion(m, d)
    strut = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, "strut")
    j_ten = tendon_jacobian(m, d, strut)
    e_t = np.zeros(m.nv)
    e_t[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "tyre_slide")]] = 1.0
    gravity = -np.asarray(d.qfrc_bias) + np.asarray(d.qfrc_passive)
    # Tyre-slide generalised force f_t acts on the contact body along +z; basis
    # columns move the hub over a still contact body, so the slide closes.
    a = basis.T @ np.column_stack([j_ten, e_t])
    b = -basis.T @ gravity
    f, f_t = np.linalg.solve(a, b)
    residual = float(np.max(np.abs(a @ np.array([f, f_t]) - b)))
    a_eq, d_nom = cfg.alpha_la_eq, cfg.nominal_link
    extra = float(f) - kin.static_strut_force(cfg, a_eq, d_nom)
    l0 = kin.strut_free_length(cfg, extra_force=extra)
    return Statics(strut_force=float(f), tyre_force=float(-f_t), extra_strut_force=extra,
                   free_length=l0, tyre_springref=float(f_t) / cfg.k_t, residual=residual)
