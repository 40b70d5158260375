"""The rig at rest: its static equilibrium and its linearisation there.

Every run starts at rest at the static equilibrium, with the deflections zeroed
there (the thesis's procedure, section 3.4: settle, then take the settled states
as initial states).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from savgs_rig.errors import SimulationDiverged
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig.checks import LOOP_BROKEN, check_finite
from savgs_rig.sim.rig.layout import link_qpos
from savgs_rig.sim.rig.statics import feasible_motion, tendon_jacobian
from savgs_rig.vehicle.configuration import Configuration

# Settling time from the build pose [s]: the pose is the statics' equilibrium
# apart from the contact's micrometre penetration; the slowest mode (the body's,
# zeta ~0.8 at 4.7 Hz) decays by e^-23 per second.
SETTLE_NOMINAL = 1.0
# From nominal to the link's minimal state the equilibrium moves by ~4 deg of arm.
SETTLE_MINIMAL = 3.0

# Joints of the exciters (the post's slide, the cam's hinge).
EXCITER_JOINTS = ("post_z", "cam_hinge")


@dataclass
class Equilibrium:
    """Settled static state of a rig.

    Attributes
    ----------
    qpos : ndarray
        Generalised positions at rest.
    sensordata : ndarray
        Sensors at rest (deflections are measured from these).
    lower_arm_angle : float
        alpha_LA at rest [rad].
    link_d : float
        Link rotation from its minimal state [rad].
    residual_qvel : float
        Largest joint speed left after settling [m/s or rad/s].
    link_torque : float
        Torque holding the link at rest [N m] (eq. 3.3 with the static strut force).
    settle_s : float
        Wall time of the settling [s].
    """

    qpos: np.ndarray
    sensordata: np.ndarray
    lower_arm_angle: float
    link_d: float
    residual_qvel: float
    link_torque: float
    settle_s: float


def new_data(rig: mb.Rig) -> mujoco.MjData:
    """Fresh MjData for ``rig`` with MuJoCo's auto-reset disabled."""
    m = rig.model
    # A diverging run must stop with an error, not be reset to qpos0 silently.
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    return mujoco.MjData(m)


def _hold_exciter(rig: mb.Rig, d: mujoco.MjData) -> None:
    for j in EXCITER_JOINTS:
        if j in rig.qadr:
            d.qpos[rig.qadr[j]] = 0.0
            d.qvel[rig.dof[j]] = 0.0


def settle(rig: mb.Rig, link_d: float | None = None, duration: float | None = None
           ) -> Equilibrium:
    """Static equilibrium with the exciter at rest and the link locked at ``link_d``.

    Parameters
    ----------
    rig : Rig
    link_d : float, optional
        Link rotation from the minimal state [rad]; default nominal.
    duration : float, optional
        Settling time [s] (default 1 s at nominal, 3 s elsewhere).

    Returns
    -------
    Equilibrium
    """
    t0 = time.perf_counter()
    cfg, m = rig.cfg, rig.model
    link_d = cfg.nominal_link if link_d is None else link_d
    d = new_data(rig)
    lock = rig.id(mujoco.mjtObj.mjOBJ_EQUALITY, "link_lock")
    target = link_qpos(cfg, link_d)
    saved = float(m.eq_data[lock, 0])
    m.eq_data[lock, 0] = target
    # Dry friction off while settling: with it every pose of the stick band is an
    # equilibrium and a soft friction constraint creeps through it (a chassis left at
    # 1.7e-5 m/s after 1 s at a 1 ms step); the run starts from the frictionless
    # equilibrium, a static state of the rig with friction too (builder.build_rig).
    fric = (m.dof_frictionloss.copy(), m.tendon_frictionloss.copy())
    m.dof_frictionloss[:] = 0.0
    m.tendon_frictionloss[:] = 0.0
    try:
        d.qpos[rig.qadr["link_hinge"]] = target
        if duration is None:
            duration = SETTLE_NOMINAL if target == 0.0 else SETTLE_MINIMAL
        # The exciter is held at rest like in a run (every 10 ms: 3e-10 m of sag):
        # its armature alone would let the tyre load push it down by ~3 um per
        # second (6.9 N on 1e6 kg).
        n = max(1, int(round(1e-2 / m.opt.timestep)))
        for _ in range(int(round(duration / (n * m.opt.timestep)))):
            _hold_exciter(rig, d)
            mujoco.mj_step(m, d, n)
        _hold_exciter(rig, d)
        resid = float(np.max(np.abs(d.qvel)))
        # Body and wheel at rest (the light upper arm keeps a sub-micrometre chatter
        # of the loop constraint, ~1e-3 rad/s at a 1 ms step, that says nothing
        # about the equilibrium).
        moving = max(abs(float(d.qvel[rig.dof["chassis_z"]])),
                     abs(float(d.sensordata[rig.sensors["wheel_vel"]][2])))
        d.qvel[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)
        check_finite(d, 0.0, "settling")
        sd = d.sensordata
        gap = float(np.linalg.norm(sd[rig.sensors["loop_knuckle"]] - sd[rig.sensors["loop_upper"]]))
        if gap > LOOP_BROKEN or moving > 1e-5:
            raise SimulationDiverged(
                f"the rig did not settle to a static equilibrium in {duration} s at step "
                f"{m.opt.timestep} s (loop residual {gap * 1e6:.1f} um, body or wheel "
                f"speed left {moving:.3g} m/s): use a finer timestep")
        ldof = rig.dof["link_hinge"]
        torque = float(d.qfrc_bias[ldof] - d.qfrc_passive[ldof])
        arm = cfg.alpha_la_eq + float(d.qpos[rig.qadr["lower_arm_hinge"]])
        eq = Equilibrium(qpos=d.qpos.copy(), sensordata=d.sensordata.copy(),
                         lower_arm_angle=arm,
                         link_d=link_d, residual_qvel=resid, link_torque=torque,
                         settle_s=time.perf_counter() - t0)
    finally:
        m.eq_data[lock, 0] = saved
        m.dof_frictionloss[:], m.tendon_frictionloss[:] = fric
    return eq


@lru_cache(maxsize=16)
def minimal_state_equilibrium(cfg: Configuration) -> float:
    """Equilibrium lower-arm angle with the link at its minimal state (d = 0) [rad].

    The strut's free length is set for the nominal state, so this is where the
    other state lands (SPEC section 2). A static property: settled once per
    configuration at a 1 ms step and cached.
    """
    rig = mb.build_rig(cfg, exciter="post", timestep=1e-3)
    return settle(rig, link_d=0.0).lower_arm_angle


@dataclass
class Linearisation:
    """The rig's own linear model at equilibrium, reduced to the quarter car.

    Attributes
    ----------
    k_eq, c_eq : float
        Equivalent suspension stiffness [N/m] and damping [N s/m].
    k_t, c_t : float
        Tyre stiffness [N/m] and damping [N s/m] seen at the wheel centre.
    mass : ndarray, shape (2, 2)
        Reduced mass matrix on (z_s, z_u) [kg] (off-diagonal: the arms' coupling).
    stiffness, damping : ndarray, shape (2, 2)
        Reduced stiffness [N/m] and damping [N s/m] matrices on (z_s, z_u).
    state_matrix : ndarray, shape (4, 4)
        Continuous state matrix A on x = [z_s - z_u, z_u - z_r, dz_s, dz_u] [1/s,
        1/s^2].
    """

    k_eq: float
    c_eq: float
    k_t: float
    c_t: float
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    state_matrix: np.ndarray


def linearise(rig: mb.Rig, eq: Equilibrium | None = None, eps: float = 1e-6
              ) -> Linearisation:
    """Linearise the rig at equilibrium with ``mujoco.mjd_transitionFD``.

    The discrete transition of the semi-implicit integrators is
    v+ = v + h (M + h D)^-1 f(q, v), D the damping integrated implicitly (joint
    and tendon damping); so the continuous stiffness and damping are
    K = -(M + h D) dv+/dq / h and C = -(M + h D) (dv+/dv - I) / h (using M alone
    would leak damping into K, NOTES). They are projected on the mechanism's
    feasible motions with the road still (:func:`builder.feasible_motion`),
    parametrised by (z_s, z_u): K_r = T^T K T, C_r = T^T C T, M_r = T^T M T, which
    for the quarter car of SPEC section 3 is [[k, -k], [-k, k + k_t]] and so on.
    Soft constraints act only across the feasible motions, so they drop out.

    Parameters
    ----------
    rig : Rig
        Built with an exciter, integrator implicitfast or Euler.
    eq : Equilibrium, optional
        Settled state (default: settle now).
    eps : float
        Finite-difference step [m or rad].
    """
    m = rig.model
    if m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
        raise ValueError("linearise needs a semi-implicit integrator (implicitfast, Euler); "
                         "got RK4")
    eq = settle(rig) if eq is None else eq
    d = new_data(rig)
    d.qpos[:] = eq.qpos
    mujoco.mj_forward(m, d)
    nv, h = m.nv, m.opt.timestep
    transition = np.zeros((2 * nv + m.na, 2 * nv + m.na))
    mujoco.mjd_transitionFD(m, d, eps, True, transition, None, None, None)
    dvdq, dvdv = transition[nv:2 * nv, :nv], transition[nv:2 * nv, nv:2 * nv]
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(m, d, mass)
    damp = np.diag(np.asarray(m.dof_damping, float))
    if m.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        strut = rig.id(mujoco.mjtObj.mjOBJ_TENDON, "strut")
        jt = tendon_jacobian(m, d, strut)
        damp = damp + float(m.tendon_damping[strut]) * np.outer(jt, jt)
    mt = mass + h * damp
    k_gen = -mt @ dvdq / h
    c_gen = -mt @ (dvdv - np.eye(nv)) / h
    basis, _ = feasible_motion(m, d)
    k_r = basis.T @ k_gen @ basis
    c_r = basis.T @ c_gen @ basis
    m_r = basis.T @ mass @ basis
    k_r, c_r, m_r = [0.5 * (x + x.T) for x in (k_r, c_r, m_r)]
    k_eq, c_eq = k_r[0, 0], c_r[0, 0]
    k_t, c_t = k_r[1, 1] - k_eq, c_r[1, 1] - c_eq
    # State x = [z_s - z_u, z_u - z_r, dz_s, dz_u] with the road still (w = 0).
    to_z = np.array([[1.0, 1.0], [0.0, 1.0]])  # (z_s, z_u) from (x1, x2), z_r = 0
    minv = np.linalg.inv(m_r)
    a4 = np.zeros((4, 4))
    a4[0, 2], a4[0, 3], a4[1, 3] = 1.0, -1.0, 1.0
    a4[2:, :2] = -minv @ k_r @ to_z
    a4[2:, 2:] = -minv @ c_r
    return Linearisation(k_eq=float(k_eq), c_eq=float(c_eq), k_t=float(k_t), c_t=float(c_t),
                         mass=m_r, stiffness=k_r, damping=c_r, state_matrix=a4)
