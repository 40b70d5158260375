"""The sparse quadratic program over a horizon, and its OSQP solver (the bound, the MPC).

Over N steps of a :class:`~savgs_rig.control.qp_model.PredictionModel` (scaled
variables), with z = [xi_0 .. xi_N, mu_0 .. mu_F-1] (F = ceil(N / hold) decisions, each
held over ``hold`` steps)::

    minimise   sum_k y_k' W y_k + r_mu sum_f mu_f^2 + xi_N' P_N xi_N
    subject to xi_0 = xi_init,  xi_k+1 = Phi xi_k + G mu_f(k) + E w_k     (equalities)
               |v_k| <= v_max                                            (link speed)
               torque-speed line and |T_k| <= T_stall, when the actuator has them
               delta_k inside the link's range, k = 1..N

with y = [d2z_s, x1, x2], W = diag(r1, r2, r3). The matrices are built once with
scipy.sparse block constructors (``kron``, ``vstack``; NOTES-libraries: per element
is minutes); only the vectors (xi_init, the road w, the bounds) change between solves
(:meth:`HorizonQP.vectors`). OSQP gets P as CSC upper triangle; every solve's status is
checked by the caller (:class:`QPSolution.ok`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from savgs_rig.control.qp_model import PredictionModel

#: OSQP settings (assumption, measured on the C1 bump: eps 1e-7 with polishing gives
#: the bound's rms to 4 digits; the MPC uses looser ones per call).
BOUND_SETTINGS = dict(eps_abs=1e-7, eps_rel=1e-7, max_iter=200_000, polishing=True,
                      verbose=False)


@dataclass(frozen=True)
class QPSolution:
    """One solve: status, the plan (unscaled), and its cost in time.

    Attributes
    ----------
    status : str  OSQP's status text.
    ok : bool  Solved (or solved to reduced accuracy is *not* ok).
    xi : ndarray (N+1, 5)  Predicted states (unscaled).
    mu : ndarray (N,)  Decision per step (link speed [rad/s] or servo command [rad]).
    v : ndarray (N,)  Link speed per step [rad/s].
    iterations : int;  solve_s : float  OSQP iterations and its solve time [s].
    objective : float  Cost in the scaled problem.
    """

    status: str
    ok: bool
    xi: np.ndarray | None
    mu: np.ndarray | None
    v: np.ndarray | None
    iterations: int
    solve_s: float
    objective: float


class HorizonQP:
    """The QP of the module notes for ``model`` over ``horizon`` steps.

    Parameters
    ----------
    model : PredictionModel  Unscaled; it is scaled here.
    horizon : int  N steps.
    weights : (r1, r2, r3)  On y = [d2z_s, x1, x2] [1/(m/s^2)^2, 1/m^2, 1/m^2].
    delta_range : (float, float)  Link angle from nominal [rad].
    input_weight : float  r_mu on the scaled decision (per decision) [-].
    terminal : ndarray (5, 5) or None  P_N on the scaled state.
    cost_scale : float  Common factor on the cost (conditioning; the optimum is the same).
    state_weight : ndarray (5, 5) or None  Extra stage cost xi_k' Q_x xi_k, k = 0..N-1, on
        the scaled state (the MPC's regularisation).
    """

    def __init__(self, model: PredictionModel, horizon: int, weights, delta_range,
                 input_weight: float = 0.0, terminal=None, cost_scale: float = 1.0,
                 state_weight=None):
        self.raw = model
        m = model.scaled()
        self.model = m
        N, n, h = int(horizon), m.n, m.hold
        F = -(-N // h)
        self.N, self.F, self.n = N, F, n
        nx = (N + 1) * n
        self.nz = nx + F
        # frame -> step map H (N x F) and step selectors
        H = sp.csr_matrix((np.ones(N), (np.arange(N), np.arange(N) // h)), shape=(N, F))
        self.H = H
        sel = sp.hstack([sp.eye(N, format="csr"), sp.csr_matrix((N, 1))])  # xi_0..xi_N-1

        def rows(c, d):  # c xi_k + d mu_f(k), k = 0..N-1, as (N, nz)
            return sp.hstack([sp.kron(sel, sp.csr_matrix(np.atleast_2d(c))),
                              H * float(d)]).tocsr()

        # cost
        W = np.asarray(weights, dtype=float)
        My = sp.vstack([rows(m.Cy[i], m.Dy[i]) for i in range(3)])
        Wd = sp.diags(np.repeat(W, N))
        P = My.T @ Wd @ My
        if input_weight > 0:
            P = P + sp.block_diag([sp.csr_matrix((nx, nx)), input_weight * sp.eye(F)])
        if state_weight is not None:
            P = P + sp.block_diag([sp.kron(sp.eye(N), sp.csr_matrix(state_weight)),
                                   sp.csr_matrix((n + F, n + F))])
        if terminal is not None:
            Pt = sp.block_diag([sp.csr_matrix((N * n, N * n)), sp.csr_matrix(terminal),
                                sp.csr_matrix((F, F))])
            P = P + Pt
        self.P = sp.triu(2.0 * cost_scale * P, format="csc")
        self.cost_scale = cost_scale
        # equalities: xi_0 = xi_init; xi_k+1 - Phi xi_k - G mu = E w_k
        shift = sp.hstack([sp.csr_matrix((N, 1)), sp.eye(N, format="csr")])   # xi_1..xi_N
        Aeq_x = sp.vstack([sp.hstack([sp.eye(n), sp.csr_matrix((n, nx - n))]),
                           sp.kron(shift, sp.eye(n)) - sp.kron(sel, sp.csr_matrix(m.Phi))])
        Aeq_u = sp.vstack([sp.csr_matrix((n, F)), -sp.kron(H, sp.csr_matrix(m.G[:, None]))])
        blocks = [sp.hstack([Aeq_x, Aeq_u])]
        lo_hi: list[tuple[np.ndarray, np.ndarray]] = []
        self.n_eq = n * (N + 1)
        # link speed
        act = m.actuator
        Mv = rows(m.Cv, m.Dv)
        blocks.append(Mv)
        lo_hi.append((np.full(N, -act.max_speed), np.full(N, act.max_speed)))
        if act.stall_torque is not None:
            w0, ts, t0 = act.max_speed, act.stall_torque, m.T0
            Mt = rows(m.Ct, m.Dt)
            blocks += [Mv + (w0 / ts) * Mt, Mv - (w0 / ts) * Mt, Mt]
            lo_hi += [(np.full(N, -np.inf), np.full(N, w0 * (1 - t0 / ts))),
                      (np.full(N, -w0 * (1 + t0 / ts)), np.full(N, np.inf)),
                      (np.full(N, -ts - t0), np.full(N, ts - t0))]
        # link angle, k = 1..N (scaled)
        sd = model.scale_x[4]
        Md = sp.hstack([sp.csr_matrix((N, n)), sp.kron(sp.eye(N), sp.csr_matrix(
            np.eye(n)[4:5])), sp.csr_matrix((N, F))])
        blocks.append(Md)
        lo_hi.append((np.full(N, delta_range[0] / sd), np.full(N, delta_range[1] / sd)))
        self.A = sp.vstack(blocks, format="csc")
        self.l_ineq = np.concatenate([a for a, _ in lo_hi])
        self.u_ineq = np.concatenate([b for _, b in lo_hi])
        self._Mv = Mv
        self._solver = None

    def vectors(self, xi0, w) -> tuple[np.ndarray, np.ndarray]:
        """Bounds l, u for the initial state ``xi0`` (unscaled) and the road velocity
        ``w`` over the N steps [m/s]."""
        m = self.model
        w = np.asarray(w, dtype=float)
        beq = np.concatenate([np.asarray(xi0, dtype=float) / self.raw.scale_x,
                              np.outer(w, m.E).ravel()])
        return np.concatenate([beq, self.l_ineq]), np.concatenate([beq, self.u_ineq])

    def setup(self, settings: dict | None = None, xi0=None, w=None) -> None:
        """Build the OSQP solver once (matrices fixed; vectors updated per solve)."""
        import osqp

        xi0 = np.zeros(self.n) if xi0 is None else xi0
        w = np.zeros(self.N) if w is None else w
        lo, hi = self.vectors(xi0, w)
        s = osqp.OSQP()
        s.setup(self.P, np.zeros(self.nz), self.A, lo, hi, **(settings or BOUND_SETTINGS))
        self._solver = s

    def solve(self, xi0, w, warm: np.ndarray | None = None) -> QPSolution:
        """Solve for ``xi0`` and the road ``w``; :meth:`setup` first (or it is called)."""
        if self._solver is None:
            self.setup(xi0=xi0, w=w)
        else:
            lo, hi = self.vectors(xi0, w)
            self._solver.update(l=lo, u=hi)
        if warm is not None:
            self._solver.warm_start(x=warm)
        t0 = time.perf_counter()
        res = self._solver.solve(raise_error=False)
        wall = time.perf_counter() - t0
        status = str(res.info.status)
        ok = status == "solved"
        if res.x is None or not np.all(np.isfinite(res.x)):
            return QPSolution(status, False, None, None, None, int(res.info.iter), wall,
                              math.nan)
        z = res.x
        self.last_z = z
        return QPSolution(status, ok, *self.unpack(z), int(res.info.iter), wall,
                          float(res.info.obj_val))

    def unpack(self, z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """States (N+1, 5), decision per step (N,) and link speed (N,), unscaled."""
        n, N = self.n, self.N
        xi = z[:(N + 1) * n].reshape(N + 1, n) * self.raw.scale_x
        mu_f = z[(N + 1) * n:]
        mu = (self.H @ mu_f) * self.raw.scale_mu
        v = self._Mv @ z
        return xi, mu, v
