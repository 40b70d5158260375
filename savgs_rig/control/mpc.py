"""Receding-horizon (linear MPC) link controller on the QP prediction model.

Each call: the measured state xi = [x1, x2, dz_s, dz_u, delta] enters the QP's
equality vector (``HorizonQP.vectors``; the problem is set up once), the link's limits
are set at Gamma(alpha) along the previous plan (``link_gamma``: vectors every call, the
torque rows' matrix values where Gamma moved, :data:`GAMMA_ROW_TOL`), OSQP is
warm-started from the previous plan shifted by one step, and the first decision is
returned. Cost (issue 10): the thesis's outputs r1 y1^2 + r2 y2^2 + r3 y3^2, a small
input weight, the body-velocity regularisation of SPEC section 4 (a fraction of the
stage cost's trace), a small link-angle weight (assumption: the ideal link's angle is
an integrator the outputs do not see, which the discrete Riccati equation needs
detectable), and the terminal cost P of the discrete Riccati equation of the same
stage cost (:func:`terminal_cost`), so that without active constraints the plan's
first move is the infinite-horizon LQR's (tested).

Faults (issue 10 item 4): a solve that is not "solved" (infeasible, iteration or
time limit, a non-finite answer), whose residuals exceed the asked tolerance, or whose
wall time exceeds the call period (an overrun: a real controller would not have the
answer in time; its time is the process's CPU time, ``time.process_time``, since
this machine is shared and wall time counts other processes' work too; the timer is
injectable) falls back (:meth:`MpcController._fallback`), in this order:

1. the LQR of the same cost (``K``, the terminal Riccati gain) when its move, held
   over the call, keeps the QP's own hard rows at this call
   (``HorizonQP.first_move_limits``: the link speed at Gamma(alpha), the torque-speed
   line and the stall torque through the linear torque model, the link angle inside
   its range at the steps the move is held to; the bounds as the QP has them now);
2. else the previous plan shifted, when its move keeps them;
3. else the LQR clipped to them (:func:`clip_to_rows`).

With a road ahead in the prediction (a preview with any non-zero road velocity) 1 and
2 swap: the previous plan saw that road, the LQR does not. Each is counted with its
reason (:attr:`MpcController.fallbacks`: ``"<reason>: LQR"``, ``": previous plan
shifted"``, ``": LQR clipped"``); the previous plan moves on by the call whichever is
applied.

The issue states the previous plan first; the LQR is tried first here on purpose,
because of the cascade measured on the C2 bump (rig, ``dc_thesis``, input weight 1e-6,
no preview; notes/bound-mpc.md): one overrun at call 800, on the bump, applied the
previous plan shifted, an open-loop move made before the bump was seen (w = 0 ahead)
and 21 % off the fresh solve; the state left the warm start, OSQP's iterations rose
from 25 to 70-90 per call and 16-17 real overruns followed (+91 % -> +50-52 %). With no
constraint active and no road ahead the LQR of the same cost *is* the MPC's first
move (tested), a closed-loop move on the measured state; with the LQR first the same
overrun costs nothing (+91.3 %). With a preview the MPC's move has the road's
feed-forward the LQR lacks (measured: one overrun at call 160 of the C2 preview file
costs 0.5 points with the LQR first, none with the plan first), hence the swap. An
overrun's plan is not applied, but it warm-starts the next solve (the solver
finished, late; measured as good as or better than a warm start from the applied
move and the LQR after it).

Calls: every ``stride`` QP steps (the servo: once per frame, ``stride = hold``; the
speed-commanded link: every step). The previous plan shifted is the plan moved on by
``stride`` steps.

The road ahead is not known here (w = 0 over the horizon) unless ``step`` is given
a preview.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np
import scipy.linalg as sla

from savgs_rig.control.horizon_qp import HorizonQP
from savgs_rig.control.qp_model import PredictionModel
from savgs_rig.errors import SynthesisError

#: OSQP settings per call (assumption, measured on the C1 bump with a 0.4 s
#: horizon: eps 1e-5 keeps the applied move within 1e-4 relative of a tight solve).
#: Relative change of Gamma(alpha_k) at any step of the plan, since the QP's torque rows
#: were last set, past which they are set again (assumption: 0.1 % of Gamma against
#: its -12 % / +6 % over +-25 deg; a matrix update refactors OSQP's KKT matrix, 0.4 ms
#: of CPU per call on a 0.4 s horizon here, against 0.9 ms for the solve). The speed
#: bounds (vectors only) follow Gamma exactly every call.
GAMMA_ROW_TOL = 1e-3

#: The speed bound is tightened by this many times OSQP's primal tolerance,
#: eps_abs + eps_rel max(|A z|, |u|) as recomputed at the last solve
#: (``QPSolution.prim_tol``; before the first, eps_abs + eps_rel v_max): an answer
#: within the tolerance then keeps the link's real limit (assumption; measured: a plan
#: exceeds its speed bound by up to 0.8 of that tolerance, 0.046 rad/s at eps 1e-3 on the
#: highway with the tyre's soft bound reached, whose rows make max |A z| large).
SPEED_MARGIN_TOLS = 2.0

MPC_SETTINGS = dict(eps_abs=1e-5, eps_rel=1e-5, max_iter=4000, polishing=False,
                    warm_starting=True, verbose=False)


def stage_cost(model: PredictionModel, weights, input_weight: float,
               regularisation: float, angle_weight: float):
    """Q, R, N of the stage cost on the model's (scaled) variables.

    The outputs' cost sum_i W_i y_i^2 (``PredictionModel.output_form``: y = Cy xi + Dy
    mu at the step's start, or with the integrated cost its mean over the step, whose
    road term a feedback gain does not see); plus ``regularisation`` trace(Q) on the
    body velocity (SPEC section 4), ``angle_weight`` trace(Q) on delta and
    ``input_weight`` on mu.
    """
    n = model.n
    M = model.output_form(weights)
    Q, N, R = M[:n, :n], M[:n, n].copy(), float(M[n, n]) + input_weight
    tr = np.trace(Q)
    Q = Q.copy()
    Q[2, 2] += regularisation * tr
    Q[4, 4] += angle_weight * tr
    return Q, R, N


def terminal_cost(model: PredictionModel, Q, R, N) -> tuple[np.ndarray, np.ndarray]:
    """P of the discrete Riccati equation and the LQR gain K (mu = -K xi), scaled
    variables; the relative Riccati residual is checked (<= 1e-8)."""
    A, B = model.Phi, model.G[:, None]
    Rm = np.atleast_2d(R)
    try:
        P = sla.solve_discrete_are(A, B, Q, Rm, s=N[:, None])
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"MPC terminal cost: discrete Riccati equation failed: "
                             f"{exc}") from None
    S = Rm + B.T @ P @ B
    K = np.linalg.solve(S, B.T @ P @ A + N[None, :])
    res = A.T @ P @ A - P - (A.T @ P @ B + N[:, None]) @ K + Q
    if np.linalg.norm(res) > 1e-8 * max(np.linalg.norm(P), 1e-300):
        raise SynthesisError(f"MPC terminal cost: Riccati residual {np.linalg.norm(res):.3g}")
    return P, K[0]


def inside_rows(mu: float, a, b, lo, hi) -> bool:
    """Rows a + b mu all within [lo, hi] (a non-finite mu or row is not inside)."""
    r = np.asarray(a) + np.asarray(b) * mu
    return bool(np.isfinite(mu) and np.all(np.isfinite(r)) and np.all(r >= lo)
                and np.all(r <= hi))


def clip_to_rows(mu: float, a, b, lo, hi) -> float:
    """``mu`` clipped to the decisions whose rows a + b mu lie within [lo, hi].

    The rows are taken in order (the QP's: speed, line, torque, then the link angle):
    each narrows the interval of admissible mu to its own slab where they overlap; a
    row that cannot be met within the interval so far (its slab outside it, or b = 0
    with a outside [lo, hi]) leaves the interval at its end nearest the slab (a row
    met by no mu: left unchanged), so the actuator's limits come before the link's
    range when both cannot hold. A non-finite mu or row gives nan (nothing to apply).
    """
    a, b, lo, hi = (np.asarray(v, dtype=float) for v in (a, b, lo, hi))
    if not (np.isfinite(mu) and np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return math.nan
    left, right = -math.inf, math.inf
    for ai, bi, li, ui in zip(a, b, lo, hi, strict=True):
        if bi == 0.0:
            continue
        s_lo, s_hi = sorted(((li - ai) / bi, (ui - ai) / bi))
        if s_hi < left:
            right = left
        elif s_lo > right:
            left = right
        else:
            left, right = max(left, s_lo), min(right, s_hi)
    return float(min(max(mu, left), right))


class MpcController:
    """Linear MPC on ``model`` over ``horizon`` steps; see the module notes.

    Parameters
    ----------
    model : PredictionModel  Unscaled (scaled inside).
    horizon : int  Steps.
    weights : (r1, r2, r3)
    delta_range : (float, float)  Link angle from nominal [rad].
    input_weight : float  On the scaled decision [-] (default 1e-6 of trace(Q)).
    regularisation : float  Body-velocity weight, fraction of trace(Q) (SPEC 4).
    angle_weight : float  Link-angle weight, fraction of trace(Q) (assumption).
    settings : dict  OSQP settings (default :data:`MPC_SETTINGS`).
    soft : sequence of horizon_qp.SoftBound  Soft output bounds; their ``weight`` is
        a multiple of trace(Q) of the scaled stage cost (times the cost's scale).
    stride : int  QP steps between calls (default the model's hold).
    period : float or None  Wall-time budget per call [s]: a solve longer than it is an
        overrun (the run passes its call period, ``stride * dt``); None: no check.
    timer : callable () -> float  Clock of the overrun check [s] (default the process's
        CPU time, ``time.process_time``; tests inject a deterministic one).
    overrun_falls_back : bool  An overrun falls back (True) or is only counted (its plan
        applied: the run then does not depend on the machine's load).
    link_gamma : callable or None  delta (N,) [rad] -> (Gamma, dGamma/dalpha) (N,) at
        the link angles of those equivalent angles: each call sets the QP's link limits
        (``HorizonQP.set_link_gamma``) along the previous plan's predicted angles,
        shifted to this call (the measured angle at step 0; the measured angle
        throughout before the first plan). None: the limits stay at nominal Gamma.
    gamma_row_tol : float  :data:`GAMMA_ROW_TOL` (0: the torque rows whenever Gamma moved).
    """

    def __init__(self, model: PredictionModel, horizon: int, weights, delta_range,
                 input_weight: float | None = None, regularisation: float = 1e-6,
                 angle_weight: float = 1e-6, settings: dict | None = None, soft=(),
                 stride: int | None = None, period: float | None = None, timer=None,
                 overrun_falls_back: bool = True, link_gamma=None,
                 gamma_row_tol: float = GAMMA_ROW_TOL):
        scaled = model.scaled()
        Q0, _, _ = stage_cost(scaled, weights, 0.0, 0.0, 0.0)
        rw = 1e-6 * np.trace(Q0) if input_weight is None else input_weight
        Q, R, N = stage_cost(scaled, weights, rw, regularisation, angle_weight)
        self.P, self.K = terminal_cost(scaled, Q, R, N)
        scale = 1.0 / max(np.trace(Q), 1e-300)   # conditioning only
        extra = Q - Q0
        # soft weights: multiples of the scaled stage cost's trace, in the cost's scale
        soft = [type(b)(b.name, b.output, b.lo, b.hi, b.weight * np.trace(Q) * scale)
                for b in soft]
        self.settings = dict(settings or MPC_SETTINGS)
        ea, er = (self.settings.get(k, 1e-3) for k in ("eps_abs", "eps_rel"))
        self.qp = HorizonQP(model, horizon, weights, delta_range, input_weight=rw,
                            terminal=self.P, cost_scale=scale, state_weight=extra,
                            soft=soft, speed_margin=(SPEED_MARGIN_TOLS * ea,
                                                     SPEED_MARGIN_TOLS * er))
        self.qp.setup(self.settings)
        self.stride = int(model.hold if stride is None else stride)
        if self.stride < 1 or self.stride % model.hold:
            raise ValueError(f"MPC stride {self.stride} must be a whole number of servo "
                             f"frames ({model.hold} steps)")
        self.period = period
        self._timer = timer or time.process_time
        self.wall_s: list[float] = []
        self.overruns = 0
        self._overrun_falls_back = overrun_falls_back
        self.soft_active = 0   # calls whose applied plan used a soft bound's slack
        self.model, self.scaled_model = model, scaled
        self.horizon = int(horizon)
        self.delta_range = delta_range
        self.fallbacks: Counter = Counter()
        self.calls = 0
        self.solve_s: list[float] = []
        self._plan: np.ndarray | None = None   # remaining decisions (unscaled)
        self._z: np.ndarray | None = None
        self._link_gamma = link_gamma
        self._angles: np.ndarray | None = None  # the last plan's delta, moved to this call
        self.gamma_row_tol = float(gamma_row_tol)
        self.gamma_row_updates = 0   # calls that set the torque rows' matrix values

    def lqr(self, xi) -> float:
        """The infinite-horizon LQR of the same cost, mu = -K xi (unscaled in and out)."""
        m = self.model
        return float(-self.K @ (np.asarray(xi, dtype=float) / m.scale_x)) * m.scale_mu

    def step(self, xi, preview=None) -> float:
        """The decision for the state ``xi`` (unscaled); ``preview``: road velocity over
        the horizon [m/s] (default zeros, unknown)."""
        self.calls += 1
        w = np.zeros(self.horizon) if preview is None else np.asarray(preview, dtype=float)
        warm = None
        if self._z is not None:
            warm = self._shifted(self._z)
        t0 = self._timer()
        if self._link_gamma is not None:
            d = self._plan_angles(xi[4])
            gam, slope = self._link_gamma(d)
            rows = False
            if self.qp.has_torque_rows:
                last = self.qp.link_gamma[0]
                rows = bool(np.max(np.abs(gam - last)) > self.gamma_row_tol * self.model.gamma0)
                self.gamma_row_updates += rows
            self.qp.set_link_gamma(gam, slope, d, rows=rows)
        sol = self.qp.solve(np.asarray(xi, dtype=float), w, warm=warm)
        spent = self._timer() - t0
        self.solve_s.append(spent)
        self.wall_s.append(sol.solve_s)
        self.last = sol
        if not sol.ok:
            self._z = None
            return self._fallback(xi, sol.status, w)
        if not sol.residuals_ok:
            self._z = None
            return self._fallback(xi, "residual above tolerance", w)
        self._z = self.qp.last_z
        self._angles = sol.xi[:, 4].copy()
        self.qp.speed_margin = (SPEED_MARGIN_TOLS * sol.prim_tol, 0.0)
        if self.period is not None and spent > self.period:
            self.overruns += 1
            if self._overrun_falls_back:
                return self._fallback(xi, "overrun", w)
        if self.qp.ns and self._soft_reached(sol):
            self.soft_active += 1
        self._plan = sol.mu[self.stride:].copy()
        return float(sol.mu[0])

    def _plan_angles(self, delta0: float) -> np.ndarray:
        """The equivalent link angle delta_k [rad], k = 0..N-1, the link's limits are
        taken at this call: the last solved plan moved on by ``stride`` steps per call
        since (its last angle repeated), ``delta0`` (measured) at k = 0. Called once
        per call (it moves the plan on)."""
        N = self.horizon
        if self._angles is not None:
            k = min(self.stride, self._angles.size - 1)
            self._angles = np.concatenate([self._angles[k:], np.repeat(self._angles[-1], k)])
        d = np.full(N, float(delta0)) if self._angles is None else self._angles[:N].copy()
        d[0] = float(delta0)
        return d

    def _soft_reached(self, sol) -> bool:
        """The plan at (within 0.1 % of) or past one of its soft bounds."""
        m = self.model
        for b in self.qp.soft:
            y = sol.xi[:-1] @ m.Cy[b.output] + m.Dy[b.output] * sol.mu
            margin = 1e-3 * b.ref
            if np.any(y >= b.hi - margin) or np.any(y <= b.lo + margin):
                return True
        return False

    def _fallback(self, xi, reason: str, w) -> float:
        """The move of a call whose solve is not used (module notes: the LQR when
        inside the hard rows, else the previous plan shifted when inside them, those two
        swapped when ``w`` has a road ahead, else the LQR clipped to the rows), counted
        as ``"<reason>: <which>"``; the previous plan moves on by a call whichever is
        applied. ``w``: the road velocity over the horizon [m/s] the solve had (the
        rows' rollout)."""
        m = self.model
        shifted = None
        if self._plan is not None and self._plan.size:
            shifted, self._plan = float(self._plan[0]), self._plan[self.stride:]
        steps = min(self.stride, self.horizon)
        a, b, lo, hi = self.qp.first_move_limits(np.asarray(xi, dtype=float), w, steps)
        lqr = self.lqr(xi)
        order = [("LQR", lqr), ("previous plan shifted", shifted)]
        if np.any(np.asarray(w) != 0.0):
            order.reverse()          # a road ahead: the plan saw it, the LQR does not
        for name, cand in order:
            if cand is not None and inside_rows(cand / m.scale_mu, a, b, lo, hi):
                self.fallbacks[f"{reason}: {name}"] += 1
                return cand
        self.fallbacks[f"{reason}: LQR clipped"] += 1
        return clip_to_rows(lqr / m.scale_mu, a, b, lo, hi) * m.scale_mu

    def _shifted(self, z: np.ndarray) -> np.ndarray:
        """The previous solution moved ``stride`` steps on (last state, decision and
        slack repeated)."""
        qp = self.qp
        n, N, k = qp.n, qp.N, min(self.stride, qp.N)
        x = z[:qp.nx].reshape(N + 1, n)
        mu = z[qp.nx:qp.nx + qp.F]
        f = min(k // qp.model.hold, qp.F)
        x = np.vstack([x[k:], np.repeat(x[-1:], k, axis=0)])
        mu = np.concatenate([mu[f:], np.repeat(mu[-1:], f)])
        parts = [x.ravel(), mu]
        if qp.ns:
            sl = z[qp.nx + qp.F:].reshape(len(qp.soft), N)
            parts.append(np.hstack([sl[:, k:], np.repeat(sl[:, -1:], k, axis=1)]).ravel())
        return np.concatenate(parts)

    def diagnostics(self) -> dict:
        """Calls, fallbacks by reason, and the solve time per call [s] (``solve_s_*``: the
        overrun clock's, CPU time by default; ``wall_s_*``: wall time of OSQP's solve)."""
        s = np.asarray(self.solve_s)
        wl = np.asarray(self.wall_s)
        return {"calls": self.calls, "fallbacks": dict(self.fallbacks),
                "fallback_share": sum(self.fallbacks.values()) / max(self.calls, 1),
                "overruns": self.overruns, "call_period_s": self.period,
                "soft_bound_active_calls": self.soft_active,
                "gamma_row_updates": self.gamma_row_updates,
                "solve_s_mean": float(s.mean()) if s.size else None,
                "solve_s_median": float(np.median(s)) if s.size else None,
                "solve_s_max": float(s.max()) if s.size else None,
                "solve_s_p95": float(np.percentile(s, 95)) if s.size else None,
                "solve_s_p99": float(np.percentile(s, 99)) if s.size else None,
                "wall_s_median": float(np.median(wl)) if wl.size else None,
                "wall_s_p99": float(np.percentile(wl, 99)) if wl.size else None,
                "wall_s_max": float(wl.max()) if wl.size else None}
