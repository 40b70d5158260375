"""The sparse quadratic program over a horizon, and its OSQP solver (the bound, the MPC).

Over N steps of a :class:`~savgs_rig.control.qp_model.PredictionModel` (scaled
variables), with z = [xi_0 .. xi_N, mu_0 .. mu_F-1] (F = ceil(N / hold) decisions, each
held over ``hold`` steps)::

    minimise   sum_k y_k' W y_k + r_mu sum_f mu_f^2 + xi_N' P_N xi_N
    subject to xi_0 = xi_init,  xi_k+1 = Phi xi_k + G mu_f(k) + E w_k     (equalities)
               |v_k| <= v_max Gamma(alpha_k) / Gamma0                    (link speed)
               torque-speed line and |T_k| <= T_stall, when the actuator has them
               delta_k inside the link's range, k = 1..N
               lo_j - s_j,k <= y_j,k / y_ref,j <= hi_j + s_j,k,  s >= 0   (soft bounds)

with y = [d2z_s, x1, x2], W = diag(r1, r2, r3). The matrices are built once with
scipy.sparse block constructors (``kron``, ``vstack``; NOTES-libraries: per element
is minutes); between solves the vectors change (xi_init, the road w, the bounds:
:meth:`HorizonQP.vectors`) and, with a torque-speed line, the values (not the sparsity)
of its rows and of the stall torque's, re-linearised where Gamma(alpha) moves along the
plan (:meth:`HorizonQP.set_link_gamma`: OSQP ``update(Ax=, Ax_idx=)``). OSQP gets P as
CSC upper triangle; every solve's status is checked by the caller
(:class:`QPSolution.ok`).

Soft bounds (:class:`SoftBound`, the MPC's rattle space and tyre contact): one slack
per bound and step, appended to z after the decisions, each costing ``weight`` s^2 in
the scaled cost; y_ref normalises the output so that a slack of 1 is a violation by
the whole bound. Quadratic only, not an exact (L1) penalty: a bound can be broken
where breaking it by s saves more than weight s^2 (measured: an L1 term of the same
weight made OSQP take 5-10x the iterations on the C1 bump, p95 1275 against 50, and
the MPC overran its 4 ms period).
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


def cost_factor(M, rel_tol: float = 1e-13) -> np.ndarray:
    """Rows F with F' F = M for a symmetric positive semi-definite ``M`` (eigenvectors
    scaled by the root of their eigenvalue; eigenvalues below ``rel_tol`` of the
    largest, rounding of a semi-definite form, dropped). Raises ValueError for an
    eigenvalue below -``rel_tol`` of the largest (not a cost)."""
    M = np.asarray(M, dtype=float)
    lam, V = np.linalg.eigh((M + M.T) / 2)
    top = max(float(lam.max()), 0.0)
    if top == 0.0:
        return np.zeros((0, M.shape[0]))
    if lam.min() < -rel_tol * top:
        raise ValueError(f"cost form not positive semi-definite (eigenvalue "
                         f"{lam.min():.3g} against {top:.3g})")
    keep = lam > rel_tol * top
    return (V[:, keep] * np.sqrt(lam[keep])).T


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
    prim_res, dual_res : float  Residuals recomputed here from the answer (scaled
        problem, inf-norm): ||A z - proj_[l,u](A z)|| and ||P z + q + A' y||.
    prim_tol, dual_tol : float  OSQP's stopping tolerances for them at that answer.
    """

    status: str
    ok: bool
    xi: np.ndarray | None
    mu: np.ndarray | None
    v: np.ndarray | None
    iterations: int
    solve_s: float
    objective: float
    prim_res: float = math.nan
    dual_res: float = math.nan
    prim_tol: float = math.nan
    dual_tol: float = math.nan

    @property
    def residuals_ok(self) -> bool:
        """Both recomputed residuals within 10x OSQP's tolerance (the solver stops on
        its own scaled residuals; 10x covers the unscaling)."""
        return bool(self.prim_res <= 10 * self.prim_tol and self.dual_res <= 10 * self.dual_tol)


@dataclass(frozen=True)
class SoftBound:
    """A soft bound lo <= y_output <= hi on one output (index into y = [d2z_s, x1, x2]).

    Attributes
    ----------
    name : str
    output : int  0, 1 or 2.
    lo, hi : float  Bounds in the output's unit (-inf / inf for one-sided) [m/s^2 or m].
    weight : float  Penalty on the normalised slack (scaled cost units).
    """

    name: str
    output: int
    lo: float
    hi: float
    weight: float

    @property
    def ref(self) -> float:
        """Normalising magnitude: the largest finite bound [unit of the output]."""
        fin = [abs(v) for v in (self.lo, self.hi) if math.isfinite(v)]
        return max(fin) if fin else 1.0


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
    soft : sequence of SoftBound  Soft output bounds over k = 0..N-1 (slack appended).
    link_gamma : (gamma, slope, delta) or None  The link's limits built at these link
        angles (:meth:`set_link_gamma`); None: at nominal Gamma.
    speed_margin : (float, float)  The speed bound tightened to
        w0 r_k (1 - rel) - abs, (abs [rad/s], rel [-]): room for the solver's
        tolerance, so that an answer within it keeps the link's real limit; the
        torque-speed line by m = w0 rel + abs [rad/s], the stall torque by m Ts / w0
        (the line's slope) [N m].
    """

    def __init__(self, model: PredictionModel, horizon: int, weights, delta_range,
                 input_weight: float = 0.0, terminal=None, cost_scale: float = 1.0,
                 state_weight=None, soft=(), link_gamma=None, speed_margin=(0.0, 0.0)):
        self.raw = model
        self.speed_margin = (float(speed_margin[0]), float(speed_margin[1]))
        m = model.scaled()
        self.model = m
        N, n, h = int(horizon), m.n, m.hold
        F = -(-N // h)
        self.N, self.F, self.n = N, F, n
        nx = (N + 1) * n
        self.soft = tuple(soft)
        ns = N * len(self.soft)
        self.nx, self.ns = nx, ns
        self.nz = nx + F + ns
        # frame -> step map H (N x F) and step selectors
        H = sp.csr_matrix((np.ones(N), (np.arange(N), np.arange(N) // h)), shape=(N, F))
        self.H = H
        sel = sp.hstack([sp.eye(N, format="csr"), sp.csr_matrix((N, 1))])  # xi_0..xi_N-1

        def rows(c, d):  # c xi_k + d mu_f(k), k = 0..N-1, as (N, nz)
            return sp.hstack([sp.kron(sel, sp.csr_matrix(np.atleast_2d(c))),
                              H * float(d)]).tocsr()

        # cost
        W = np.asarray(weights, dtype=float)
        self._cost_rows, self._cost_w = None, None
        if m.Yg is None:
            My = sp.vstack([rows(m.Cy[i], m.Dy[i]) for i in range(3)])
            Wd = sp.diags(np.repeat(W, N))
            P = My.T @ Wd @ My
        else:
            # the integrated cost: its form M on [xi, mu, w] as F' F (rows f_j), so the
            # stage is sum_j (f_j,x xi_k + f_j,mu mu + f_j,w w_k)^2; the road's part is
            # the linear term q(w) (:meth:`cost_vector`)
            fac = cost_factor(m.output_form(W))
            My = sp.vstack([rows(f[:n], f[n]) for f in fac])
            P = My.T @ My
            self._cost_rows, self._cost_w = My, fac[:, n + 1].copy()
        if input_weight > 0:
            P = P + sp.block_diag([sp.csr_matrix((nx, nx)), input_weight * sp.eye(F)])
        if state_weight is not None:
            P = P + sp.block_diag([sp.kron(sp.eye(N), sp.csr_matrix(state_weight)),
                                   sp.csr_matrix((n + F, n + F))])
        if terminal is not None:
            Pt = sp.block_diag([sp.csr_matrix((N * n, N * n)), sp.csr_matrix(terminal),
                                sp.csr_matrix((F, F))])
            P = P + Pt
        P = P * (2.0 * cost_scale)
        q = np.zeros(self.nz)
        if ns:
            wsl = np.repeat([b.weight for b in self.soft], N)
            P = sp.block_diag([P, sp.diags(2.0 * wsl)])
        self.q = q
        self.P = sp.triu(P, format="csc")
        self.cost_scale = cost_scale
        # equalities: xi_0 = xi_init; xi_k+1 - Phi xi_k - G mu = E w_k
        shift = sp.hstack([sp.csr_matrix((N, 1)), sp.eye(N, format="csr")])   # xi_1..xi_N
        Aeq_x = sp.vstack([sp.hstack([sp.eye(n), sp.csr_matrix((n, nx - n))]),
                           sp.kron(shift, sp.eye(n)) - sp.kron(sel, sp.csr_matrix(m.Phi))])
        Aeq_u = sp.vstack([sp.csr_matrix((n, F)), -sp.kron(H, sp.csr_matrix(m.G[:, None]))])
        blocks = [sp.hstack([Aeq_x, Aeq_u])]
        lo_hi: list[tuple[np.ndarray, np.ndarray]] = []
        self.n_eq = n * (N + 1)
        # the link's limits at Gamma(alpha_k) along the plan (:meth:`set_link_gamma`;
        # nominal Gamma until it is called): speed, torque-speed line, stall torque
        act = m.actuator
        Mv = rows(m.Cv, m.Dv)
        self._Mv = Mv
        self._torque_rows = act.stall_torque is not None
        self._ineq0 = self.n_eq                 # first row of the speed bounds in A
        if self._torque_rows and not math.isfinite(m.Tv):
            raise ValueError("the prediction model has no torque slope Tv")
        # the torque's coefficients without Gamma' (the spring and damper through F*,
        # Gamma's part on delta replaced by the speed's): T = T0_k + r_k base xi +
        # b_k delta + r_k Dt mu (set_link_gamma's notes)
        base = np.array(m.Ct, dtype=float)
        if self._torque_rows:
            base[4] = m.Tv * m.Cv[4]
        self._base = base
        cols = np.flatnonzero((np.abs(m.Cv) + np.abs(base)) > 0)
        self._pat = np.union1d(cols, [4]).astype(np.intp)    # columns of xi_k in a row
        if link_gamma is None:
            link_gamma = self.nominal_gamma()
        lim = self._link_limits(*link_gamma)
        self.link_gamma = tuple(np.asarray(a, dtype=float).copy() for a in link_gamma)
        blocks.append(Mv)
        lo_hi.append(lim["speed"])
        if self._torque_rows:
            # the motor's line at full forward and full reverse drive (link speed
            # v / r_k): -w0 <= v / r_k + (w0/Ts) T <= w0; and -Ts <= T <= Ts
            ik, jk = self._pattern_ij()
            for vals in (lim["line_A"], lim["torque_A"]):
                blocks.append(sp.csr_matrix((vals.ravel(), (ik, jk)), shape=(N, nx + F)))
            lo_hi += [lim["line"], lim["torque"]]
        # link angle, k = 1..N (scaled)
        sd = model.scale_x[4]
        Md = sp.hstack([sp.csr_matrix((N, n)), sp.kron(sp.eye(N), sp.csr_matrix(
            np.eye(n)[4:5])), sp.csr_matrix((N, F))])
        blocks.append(Md)
        lo_hi.append((np.full(N, delta_range[0] / sd), np.full(N, delta_range[1] / sd)))
        if ns:
            # each block so far has no slack columns; the soft rows have +-I on theirs
            blocks = [sp.hstack([b, sp.csr_matrix((b.shape[0], ns))]) for b in blocks]
            for j, b in enumerate(self.soft):
                M = rows(m.Cy[b.output], m.Dy[b.output]) * (1.0 / b.ref)
                I_j = sp.csr_matrix((np.ones(N), (np.arange(N), j * N + np.arange(N))),
                                    shape=(N, ns))
                blocks += [sp.hstack([M, I_j]), sp.hstack([M, -I_j])]
                lo_hi += [(np.full(N, b.lo / b.ref), np.full(N, np.inf)),
                          (np.full(N, -np.inf), np.full(N, b.hi / b.ref))]
            blocks.append(sp.hstack([sp.csr_matrix((ns, nx + F)), sp.eye(ns)]))
            lo_hi.append((np.zeros(ns), np.full(ns, np.inf)))
        self.A = sp.vstack(blocks, format="csc")
        self.A.sort_indices()                   # OSQP's order of A's values (Ax_idx)
        self.l_ineq = np.concatenate([a for a, _ in lo_hi])
        self.u_ineq = np.concatenate([b for _, b in lo_hi])
        self._solver = None
        self._Ax_idx = self._gamma_positions() if self._torque_rows else None

    def nominal_gamma(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(gamma, slope, delta) of the nominal link over the N steps: Gamma0, its
        slope dGamma/dalpha there (from the model's torque, Ct - Tv Cv on delta =
        m_s g Gamma'), delta 0."""
        raw, N = self.raw, self.N
        slope = 0.0
        if self._torque_rows:
            slope = (raw.Ct[4] - raw.Tv * raw.Cv[4]) * raw.gamma0 / raw.T0
        return np.full(N, raw.gamma0), np.full(N, slope), np.zeros(N)

    def _pattern_ij(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns (within one N-row block) of the Gamma-dependent rows'
        values, in the order :meth:`_link_limits` gives them: per step k the columns
        of xi_k in ``_pat``, then mu_f(k)."""
        N, n, p = self.N, self.n, self._pat
        ik = np.repeat(np.arange(N), p.size + 1)
        jk = np.column_stack([np.arange(N)[:, None] * n + p[None, :],
                              self.nx + np.arange(N) // self.model.hold]).ravel()
        return ik, jk

    def _link_limits(self, gamma, slope, delta) -> dict:
        """The link's limits at the link angles of the N steps, in the scaled QP.

        Parameters
        ----------
        gamma : array (N,)  Gamma(alpha_k) [m/rad].
        slope : array (N,)  dGamma/dalpha at alpha_k [m/rad^2].
        delta : array (N,)  The equivalent link angle s(alpha_k)/Gamma0 the torque is
            linearised about [rad].

        Returns
        -------
        dict  ``speed``, ``line``, ``torque``: (lower, upper) bounds (N,) of the rows;
            ``line_A``, ``torque_A``: their values (N, len(_pat) + 1) on the columns of
            :meth:`_pattern_ij`.

        Notes
        -----
        The QP's v is the equivalent speed d(s/Gamma0)/dt; the link turns at
        v / r_k, r_k = Gamma(alpha_k) / Gamma0, so |dalpha/dt| <= w0 is |v| <= w0 r_k.
        The link torque T = F* Gamma(alpha) (``hardware.link_load``), F* = m_s g + dF*
        with dF* linear in x and u = Gamma0 v (exact in the equivalent coordinate), is
        linearised about alpha_k and dF* = 0, with dalpha/d delta = 1 / r_k:
        T = T0_k + r_k (dT0 xi + Dt mu) + b_k delta, b_k = m_s g Gamma'(alpha_k) / r_k,
        T0_k = m_s g Gamma(alpha_k) - b_k delta_k, dT0 the nominal torque's part
        without Gamma' (``_base``). At nominal (r = 1, delta_k = 0) the rows are
        the nominal model's Ct, Dt and T0.
        """
        m, raw = self.model, self.raw
        gamma, slope, delta = (np.asarray(a, dtype=float) for a in (gamma, slope, delta))
        if gamma.shape != (self.N,) or slope.shape != (self.N,) or delta.shape != (self.N,):
            raise ValueError(f"link gamma, slope and delta need {self.N} values each")
        if not np.all(gamma > 0):
            raise ValueError("Gamma along the plan must be > 0")
        r = gamma / raw.gamma0
        w0 = m.actuator.max_speed
        vb = w0 * r * (1.0 - self.speed_margin[1]) - self.speed_margin[0]
        out = {"speed": (-vb, vb)}
        if not self._torque_rows:
            return out
        ts = m.actuator.stall_torque
        f0 = raw.T0 / raw.gamma0                              # m_s g [N]
        b = f0 * slope / r                                    # [N m/rad]
        T0k = f0 * gamma - b * delta
        p = self._pat
        ct = r[:, None] * self._base[None, p]
        ct[:, p == 4] += (b * raw.scale_x[4])[:, None]        # scaled delta
        tq = np.column_stack([ct, r * m.Dt])
        cv = np.concatenate([m.Cv[p], [m.Dv]])
        line = cv[None, :] / r[:, None] + (w0 / ts) * tq
        mg = w0 * self.speed_margin[1] + self.speed_margin[0]   # the speed's margin
        out.update(line=(-w0 + mg - (w0 / ts) * T0k, w0 - mg - (w0 / ts) * T0k),
                   torque=(-ts + mg * ts / w0 - T0k, ts - mg * ts / w0 - T0k),
                   line_A=line, torque_A=tq)
        return out

    def _gamma_positions(self) -> np.ndarray:
        """Positions in ``A.data`` (CSC, sorted: OSQP's order) of the line's and the
        torque's values, in :meth:`_link_limits`' order (Ax_idx)."""
        A, N = self.A, self.N
        ik, jk = self._pattern_ij()
        r_line = self._ineq0 + N
        rows = np.concatenate([r_line + ik, r_line + N + ik])
        cols = np.concatenate([jk, jk])
        colof = np.repeat(np.arange(A.shape[1]), np.diff(A.indptr))
        keys = colof.astype(np.int64) * A.shape[0] + A.indices
        want = cols.astype(np.int64) * A.shape[0] + rows
        pos = np.searchsorted(keys, want)
        if not (np.all(pos < keys.size) and np.array_equal(keys[np.minimum(pos, keys.size - 1)],
                                                           want)):
            raise RuntimeError("the Gamma rows' pattern is not in A (explicit zeros lost)")
        return pos

    def set_link_gamma(self, gamma, slope, delta, rows: bool = True) -> None:
        """The link's limits at the link angles alpha_k of the N steps (see
        :meth:`_link_limits`): the speed bounds (vectors) and, with a torque-speed
        line and ``rows``, the line's and the torque's rows (matrix values, same
        sparsity: OSQP ``update(Ax=, Ax_idx=)``, which refactors the KKT matrix) and
        their bounds; ``rows`` False keeps those rows at their last angles
        (:attr:`link_gamma`)."""
        lim = self._link_limits(gamma, slope, delta)
        N = self.N
        self.l_ineq[:N], self.u_ineq[:N] = lim["speed"]
        if not (self._torque_rows and rows):
            return
        self.link_gamma = tuple(np.asarray(a, dtype=float).copy()
                                for a in (gamma, slope, delta))
        self.l_ineq[N:2 * N], self.u_ineq[N:2 * N] = lim["line"]
        self.l_ineq[2 * N:3 * N], self.u_ineq[2 * N:3 * N] = lim["torque"]
        ax = np.concatenate([lim["line_A"].ravel(), lim["torque_A"].ravel()])
        self.A.data[self._Ax_idx] = ax
        if self._solver is not None:
            self._solver.update(Ax=ax, Ax_idx=self._Ax_idx)

    def set_link_relaxed(self, r_min: float, r_max: float) -> None:
        """The link's limits relaxed to their loosest over Gamma/Gamma0 in [r_min, r_max]
        (the link's range: ``EquivalentLink.gamma_range``); every step alike.

        Parameters
        ----------
        r_min, r_max : float  The least and the largest Gamma(alpha)/Gamma0 over the
            link's range [-], 0 < r_min <= 1 <= r_max.

        Notes
        -----
        With tau = Gamma0 F* (the link torque at nominal Gamma: linear in the QP's
        variables, the static part m_s g Gamma0 included) the link's limits at an angle
        with r = Gamma(alpha)/Gamma0 are (:meth:`_link_limits`, evaluated at the angle
        itself) |v| <= w0 r, |r tau| <= Ts and |v / r + k r tau| <= w0, k = w0 / Ts.
        Each is relaxed to a limit that every (v, tau) keeping it at some r in
        [r_min, r_max] keeps:

        * speed: |v| <= w0 r_max;
        * stall torque: |tau| <= Ts / r_min (the row at r_min: r_min |tau| <= Ts);
        * the line, times r > 0: v + k r^2 tau <= w0 r. Where tau >= 0,
          v + k r_min^2 tau <= v + k r^2 tau <= w0 r <= w0 r_max; where tau < 0,
          v + k r_min^2 tau < v <= w0 r <= w0 r_max (the speed row at r). So
          v + k r_min^2 tau <= W r_min with W = w0 r_max / r_min, which is the line's
          row at r_min (v / r_min + k r_min tau) with its bound w0 widened to W; the
          lower side alike (v, tau -> -v, -tau). W is the least such bound: (v, tau) =
          (w0 r_max, 0) keeps every limit at r_max and reaches it. (review5: the
          earlier W = w0 (2 r_max - r_min^2 / r_max) / r_min, from the stall torque
          where tau < 0, held but was 1.9x looser on case 1.) At r_min = r_max = 1
          every row is the nominal one.

        The speed margins must be zero (the bound's QP; the relaxation is of the limits
        themselves).
        """
        if self.speed_margin != (0.0, 0.0):
            raise ValueError("the relaxed link limits need zero speed margins")
        if not (0.0 < r_min <= 1.0 <= r_max and math.isfinite(r_max)):
            raise ValueError(f"the relaxed link limits need 0 < r_min <= 1 <= r_max, found "
                             f"{r_min}, {r_max}")
        N, g0 = self.N, self.raw.gamma0
        zero = np.zeros(N)
        self.set_link_gamma(np.full(N, r_min * g0), zero, zero)
        w0 = self.model.actuator.max_speed
        self.l_ineq[:N], self.u_ineq[:N] = -w0 * r_max, w0 * r_max
        if self._torque_rows:
            widen = w0 * r_max / r_min - w0
            self.l_ineq[N:2 * N] -= widen
            self.u_ineq[N:2 * N] += widen

    def link_limit_slack(self, z) -> np.ndarray:
        """The plan ``z``'s (scaled) slack to the link's limits as last set
        (:meth:`set_link_gamma`), per row: the speed rows [rad/s], the torque-speed line
        [rad/s] and the stall torque [N m], N each; min(upper - A z, A z - lower),
        negative where a limit is exceeded."""
        n_rows = self.N * (3 if self._torque_rows else 1)
        Az = self.A[self._ineq0:self._ineq0 + n_rows] @ np.asarray(z, dtype=float)
        return np.minimum(self.u_ineq[:n_rows] - Az, Az - self.l_ineq[:n_rows])

    @property
    def has_torque_rows(self) -> bool:
        """The QP has the torque-speed line and the stall torque (Gamma-dependent
        matrix values)."""
        return self._torque_rows

    def rollout(self, xi0, w, policy, steps: int | None = None) -> np.ndarray:
        """A z of this QP (scaled) from the model's own step: xi_0 = ``xi0`` (unscaled),
        xi_k+1 = Phi xi_k + G mu_f(k) + E w_k over the first ``steps`` steps (default
        N; later states and decisions 0, slacks 0), with mu_f = ``policy(f, xi)`` (scaled
        decision of frame f from the scaled state at its first step).

        Parameters
        ----------
        xi0 : array (n,)  Start state (unscaled).
        w : array (N,)  Road velocity per step [m/s].
        policy : callable (int, ndarray) -> float  The scaled decision of each frame.
        steps : int, optional  Steps rolled out (1..N).
        """
        m, n, h = self.model, self.n, self.model.hold
        steps = self.N if steps is None else int(steps)
        if not 1 <= steps <= self.N:
            raise ValueError(f"rollout steps must be 1..{self.N}, found {steps}")
        w = np.asarray(w, dtype=float)
        z = np.zeros(self.nz)
        x = np.asarray(xi0, dtype=float) / self.raw.scale_x
        z[:n] = x
        mu = 0.0
        for k in range(steps):
            if k % h == 0:
                mu = float(policy(k // h, x))
                z[self.nx + k // h] = mu
            x = m.Phi @ x + m.G * mu + m.E * w[k]
            z[(k + 1) * n:(k + 2) * n] = x
        return z

    def hard_rows(self, steps: int) -> np.ndarray:
        """Indices in A of the hard inequality rows on the first ``steps`` steps: the
        link speed, the torque-speed line and the stall torque at k = 0..steps-1 and
        the link angle at k = 1..steps (the rows a decision held over those steps
        moves; soft rows left out)."""
        N, k = self.N, np.arange(int(steps))
        blocks = 3 if self._torque_rows else 1          # speed (line, torque)
        rows = [self._ineq0 + b * N + k for b in range(blocks)]
        rows.append(self._ineq0 + blocks * N + k)        # delta_k+1, k = 0..steps-1
        return np.concatenate(rows)

    def first_move_limits(self, xi0, w, steps: int):
        """The hard rows on the first ``steps`` steps as affine functions of one
        decision mu held over them: row values a + b mu (scaled mu), with their
        bounds as the QP has them now (the speed margin, Gamma along the plan).

        Returns
        -------
        a, b, lo, hi : ndarray  Per row of :meth:`hard_rows` (scaled rows).
        """
        rows = self.hard_rows(steps)
        w = np.asarray(w, dtype=float)
        z0 = self.rollout(xi0, w, lambda f, x: 0.0, steps)
        z1 = self.rollout(np.zeros(self.n), np.zeros(self.N), lambda f, x: 1.0, steps)
        Ar = self.A[rows]
        r = rows - self.n_eq
        return Ar @ z0, Ar @ z1, self.l_ineq[r].copy(), self.u_ineq[r].copy()

    def cost_vector(self, w) -> np.ndarray:
        """q of the cost for the road velocity ``w`` over the N steps [m/s]: zero with
        the sampled cost; with the integrated one 2 c My' (f_w w), the road's cross
        term with the plan (the road's own square is a constant, left out)."""
        if self._cost_w is None:
            return self.q
        o = np.kron(self._cost_w, np.asarray(w, dtype=float))
        q = np.zeros(self.nz)
        q[:self.nx + self.F] = (2.0 * self.cost_scale) * (self._cost_rows.T @ o)
        return q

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
        self._bounds = (lo, hi)
        self.q = self.cost_vector(w)
        settings = settings or BOUND_SETTINGS
        self._eps = (settings.get("eps_abs", 1e-3), settings.get("eps_rel", 1e-3))
        s = osqp.OSQP()
        s.setup(self.P, self.q, self.A, lo, hi, **settings)
        self._solver = s

    def solve(self, xi0, w, warm: np.ndarray | None = None) -> QPSolution:
        """Solve for ``xi0`` and the road ``w``; :meth:`setup` first (or it is called)."""
        if self._solver is None:
            self.setup(xi0=xi0, w=w)
        else:
            lo, hi = self.vectors(xi0, w)
            self._bounds = (lo, hi)
            if self._cost_w is None:
                self._solver.update(l=lo, u=hi)
            else:
                self.q = self.cost_vector(w)
                self._solver.update(q=self.q, l=lo, u=hi)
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
        res_tol = self._residuals(z, res.y)
        return QPSolution(status, ok, *self.unpack(z), int(res.info.iter), wall,
                          float(res.info.obj_val), *res_tol)

    def _residuals(self, z, y) -> tuple[float, float, float, float]:
        """Primal and dual residuals of the answer and OSQP's tolerances for them."""
        lo, hi = self._bounds
        Az = self.A @ z
        prim = float(np.max(np.abs(Az - np.clip(Az, lo, hi)))) if Az.size else 0.0
        Pz = self.P @ z + self.P.T @ z - self.P.diagonal() * z   # P is the upper triangle
        Aty = self.A.T @ y if y is not None else np.zeros_like(z)
        dual = float(np.max(np.abs(Pz + self.q + Aty)))
        ea = self._eps[0]
        er = self._eps[1]
        prim_tol = ea + er * max(float(np.max(np.abs(Az))), float(np.max(
            np.abs(np.where(np.isfinite(hi), hi, 0.0)))) if hi.size else 0.0)
        dual_tol = ea + er * max(float(np.max(np.abs(Pz))), float(np.max(np.abs(Aty))),
                                 float(np.max(np.abs(self.q))))
        return prim, dual, prim_tol, dual_tol

    def unpack(self, z) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """States (N+1, 5), decision per step (N,) and link speed (N,), unscaled."""
        n, N = self.n, self.N
        xi = z[:(N + 1) * n].reshape(N + 1, n) * self.raw.scale_x
        mu_f = z[self.nx:self.nx + self.F]
        mu = (self.H @ mu_f) * self.raw.scale_mu
        v = self._Mv @ z[:self.nx + self.F]
        return xi, mu, v

    def slack(self, z) -> np.ndarray:
        """The soft bounds' slacks (len(soft), N), normalised by each bound's ref."""
        return np.asarray(z[self.nx + self.F:]).reshape(len(self.soft), self.N)
