"""The offline bound: the best any controller could do over a run with the whole road known.

One sparse QP over the whole run (``control.horizon_qp``) on the linear model with the
link's linear dynamics (``control.qp_model``: an ideal speed-bounded link, or the
MG996R hobby servo's small-signal model: 20 ms frame hold, the torque-driven P position
loop with the rotor's inertia and the droop under the link's load, the torque-speed
line and the stall torque through the linearised link torque), the link inside the
scenario's range. Cost: sum y1^2 + r3 x2^2 (SPEC section 9; r2 = 0), r3
chosen as the smallest value of a decade scan refined by bisection for which the tyre
deflection rms is not worse than passive (r3 = 0 when it already is).

Gamma(alpha): the QP plans in the equivalent link coordinate delta = s(alpha)/Gamma0
(``control.equivalent_link``, as the MPC does), so the plant's input u = Gamma0 v is
the link's stroke rate exactly and the range is exact; the link's speed limit
|dalpha/dt| <= w0, i.e. |v| <= w0 Gamma(alpha)/Gamma0, and its torque F* Gamma(alpha)
depend on the plan's angles. Two answers (:meth:`BoundProblem.solve`):

* the upper bound (``improvement_pct``): those limits relaxed to their loosest over
  the link's range (``HorizonQP.set_link_relaxed``), a relaxation of the real problem,
  so no plan on this hardware model does better (up to OSQP's tolerance). Its plan is
  simulated through Gamma(alpha) and its limits checked at its own angles: where it
  keeps them it is feasible, hence the optimum, and the bound is exact
  (``certified``);
* the best feasible plan found (``feasible_plan``): the relaxation's plan where
  certified, else the limits' fixed point started from it (:meth:`BoundProblem.plan`),
  a plan that keeps the link's limits at its own angles: an achievable lower end.

Every number reported comes from simulating the optimal input through the linear
simulator's exact discretisation (``sim.linear.simulate_input``) and the one metric
definitions (``results.metrics``), not from the QP's own prediction; the prediction's
disagreement with that simulation is reported too.

The cost's measure (``cost``, control/qp_model.py): ``sampled`` weighs the outputs at
the steps' starts, SPEC section 9's bound; ``integrated`` their mean square over each
step (the plant between samples under the held inputs), the rms a fine-stepped run
measures. With ``integrated`` the improvements of the outputs the cost holds
(``body_acc``, ``strut_defl`` = x1, ``tyre_defl``) are read in that measure from the
simulated trace's states and held inputs (``qp_model.integrated_mean_squares``), the
passive's alike, so the bound is an upper bound on the runs' own measure (up to their
step); ``susp_defl`` stays sampled. A sampled bound is not: the DC motor's sampled
bound is +100 %, its plan measured at 0.125 ms +90.3 %, and a causal preview MPC on
the rig reached +94.7 % (notes/bound-mpc.md).

What the bound leaves out: :data:`LEAVES_OUT`.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from savgs_rig.control.equivalent_link import EquivalentLink
from savgs_rig.control.horizon_qp import HorizonQP
from savgs_rig.control.qp_model import (
    LinkActuatorModel,
    dc_motor_link,
    exact_sub_steps,
    hobby_servo_link,
    ideal_link,
    integrated_mean_squares,
    prediction_model,
    servo_exact_link,
)
from savgs_rig.errors import RunError, UsageError
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R, substeps
from savgs_rig.hardware.link_load import link_torque_linear
from savgs_rig.model import plant
from savgs_rig.results import metrics
from savgs_rig.sim.linear import simulate_input
from savgs_rig.vehicle import kinematics as kin

BOUND_SCHEMA = "savgs-rig.bound/4"
BOUND = "bound.json"
#: SPEC section 9's step [s].
DEFAULT_STEP_S = 0.004
KEYS = ("body_acc", "strut_defl", "tyre_defl", "susp_defl")
LEAVES_OUT = (
    "the servo's deadband, backlash and gear friction (nonlinear; hardware/hobby_servo.py "
    "models them): the QP's servo is hardware/hobby_servo.py without them, with its "
    "rotor's inertia and its droop under the link's (linearised) load",
    "the clip of the servo's duty at +-1 (the torque-speed line): the plan is "
    "constrained to stay inside the line instead",
    "exactness where a Gamma-dependent limit binds: the upper bound relaxes the link's "
    "speed to w0 max Gamma/Gamma0 over the range (1.003 on the shipped corner, at 94.6 "
    "deg), its stall torque and torque-speed line to their loosest at min Gamma/Gamma0 "
    "(0.31, at the range's 20 deg end); where its plan breaks the real limits "
    "(certified false) the optimum lies between feasible_plan (a plan that keeps the "
    "limits at its own angles) and it; with r3 > 0 the upper bound is on the weighted "
    "cost, body_acc_tyre_rule_pct on the body acceleration under the tyre rule",
    "Gamma's change inside the servo's and the DC motor's own load droop (their models "
    "in the prediction take the link torque at nominal Gamma; the servo's loop acts on "
    "the equivalent coordinate: verification.servo_replay_* is the servo on the link angle)",
    "measurement noise and delay; the state is known exactly",
    "causality: the whole road is known in advance",
)
#: What the MG996R's model exact within each step (``servo_exact``, the integrated cost's)
#: leaves out besides (review10).
SERVO_EXACT_LEAVES_OUT = (
    "servo_exact: the road's part of the link's mean speed and torque in its limit rows "
    "(the road moves the link only through the servo's droop)",
    "servo_exact: the duty held over duty_hold_s (the rig's physics step, as its servo "
    "updates it; null: the servo model's 0.25 ms sub-steps, as the linear model's Python "
    "servo holds it, and on a rig whose step is longer than them or does not divide the "
    "QP step; C1 bump: +22.89 % at 0.125 ms, +22.78 % at 0.25 ms)",
    "servo_exact: the report's susp_defl, link torque peak and prediction_vs_simulation "
    "come from the linear simulator with the step's mean link speed held, not the "
    "model's own trajectory (body_acc, strut_defl, tyre_defl and the tyre rule are the "
    "model's own measure)",
)
#: Gamma(alpha) iteration (:meth:`BoundProblem.plan`): converged when the plan keeps
#: the link's limits at its own angles to this, and its slack on the rows active in its
#: QP moved by no more [rad/s on the speed rows and the line, N m on the stall torque]
#: (assumption: 1e-5, a hundred times OSQP's eps 1e-7 on rows of order 0.1-10); a row
#: is active at a slack up to GAMMA_ACTIVE_TOL (assumption: 1e-4, ten times that);
#: within GAMMA_MAX_PASSES passes (assumption; measured 1-6 on the bumps).
GAMMA_LIMIT_TOL = 1e-5
GAMMA_ACTIVE_TOL = 1e-4
GAMMA_MAX_PASSES = 20
#: r3 scan [1/m^2] (assumption: decades past SPEC 9's 0..1e6, since the tyre term
#: x2^2 ~ 1e-10 m^2 needs r3 ~ 1e8 to weigh like y1^2 ~ 1e-2).
R3_SCAN = (0.0, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12)
#: The outputs y1..y3 the cost holds, as metrics keys (the integrated measure's).
OUTPUT_KEYS = ("body_acc", "strut_defl", "tyre_defl")


def actuator_for(actuator: str, ideal_speed_limit: float | None = None,
                 exact_servo: bool = False, duty_hold: float | None = None
                 ) -> LinkActuatorModel:
    """The QP's link actuator for a scenario's ``controller.actuator``.

    ``ideal`` and ``servo_ideal`` (the reduced servo, speed-commanded): a speed-bounded link at
    the MG996R's 4.8 V no-load speed (SPEC section 9's bound), or for ``ideal`` at
    ``ideal_speed_limit`` [rad/s] (``controller.ideal_speed_limit_rad_s``); ``mg996r``: the hobby
    servo's small-signal model; ``dc_thesis`` / ``dc_datasheet``: the DC motor's speed
    loop as its steady state with its load droop, limited by its no-load speed and stall
    torque at 12 V (``qp_model.dc_motor_link``; the run's motor at gear ratio 1).
    ``exact_servo``: the MG996R's model exact within each step (``qp_model.servo_exact_link``;
    what the integrated cost's bound uses), its duty held ``duty_hold`` [s] (None: the
    servo model's own sub-steps; :func:`duty_hold_for`).
    """
    if actuator == "ideal" and ideal_speed_limit is not None:
        return ideal_link(ideal_speed_limit)
    if actuator in ("ideal", "servo_ideal"):
        return ideal_link()
    if actuator == "mg996r":
        return servo_exact_link(duty_hold) if exact_servo else hobby_servo_link()
    if actuator in ("dc_thesis", "dc_datasheet"):
        from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo

        return dc_motor_link(DcMotorServo(DC_MOTORS[actuator.removeprefix("dc_")]))
    raise UsageError(f"controller.actuator: the bound has a linear model of ideal, servo_ideal, "
                     f"mg996r, dc_thesis and dc_datasheet only, found {actuator!r}")


def duty_hold_for(scn, step: float) -> float | None:
    """How long the exact servo model holds the duty for scenario ``scn`` [s]: the rig's
    servo updates it every physics step, so on the multibody model the scenario's
    ``timestep_s`` when it divides the QP ``step`` and is no longer than the servo
    model's own sub-step; otherwise (the linear model's Python servo, stepped per
    control period with its own sub-steps) None, the servo model's sub-steps."""
    if scn.model != "multibody":
        return None
    from savgs_rig.hardware.hobby_servo import MG996R_LOOP_GAIN

    dt = scn.timestep_s
    n = round(step / dt)
    _, h = substeps(step, MG996R_LOOP_GAIN)
    if n < 1 or abs(n * dt - step) > 1e-9 * step or dt > h * (1 + 1e-9):
        return None
    return dt


class BoundProblem:
    """The bound's QP and its verification for one configuration and road.

    Parameters
    ----------
    cfg : Configuration
    road : roads object  ``height(t)`` [m].
    duration, step : float  Run length and QP step [s].
    k_eq_form : str
    actuator : LinkActuatorModel
    link_range : (float, float)  Link rotation from the minimal state [rad].
    """

    def __init__(self, cfg, road, *, duration: float, step: float, k_eq_form: str,
                 actuator: LinkActuatorModel, link_range: tuple[float, float],
                 cost: str = "sampled"):
        ok = math.isfinite(step) and 0 < step <= 0.005
        n = int(round(duration / step)) if ok else 0
        if not ok or abs(n * step - duration) > 1e-9:
            raise UsageError(f"--step-s: the bound's step must be in (0, 0.005] s and divide "
                             f"duration_s {duration}; found {step}")
        self.cfg, self.road, self.duration, self.step = cfg, road, duration, step
        self.k_eq_form, self.actuator, self.link_range = k_eq_form, actuator, link_range
        self.N = n
        t = np.arange(n + 1) * step
        self.w = np.diff(np.asarray(road.height(t), dtype=float)) / step
        try:
            self.model = prediction_model(cfg, step, actuator, k_eq_form, cost)
        except ValueError as exc:
            raise UsageError(f"--step-s: {exc}") from None
        self.cost = cost
        self.lm = plant.build_linear_model(cfg, k_eq_form=k_eq_form)
        try:
            self.link = EquivalentLink(cfg, link_range, self.model.gamma0)
        except ValueError as exc:
            raise UsageError(f"controller.link_range_deg: {exc}") from None
        self.delta_range = self.link.delta_range
        self.passive = self._simulate(np.zeros(n), None, None)
        self.passive_rms = self._measure(self.passive, np.zeros(n))
        if not self.passive_rms.body_acc > 0.0:   # the cost is scaled by it
            raise UsageError(f"duration_s: the passive run's body acceleration is "
                             f"{self.passive_rms.body_acc:g} m/s^2 over the {duration:g} s "
                             f"(the road does not move the car within the run): no bound "
                             f"to compute")
        self._gamma = kin.gamma_table(cfg)

    def _measure(self, trace, u, sol=None):
        """The rms of ``trace`` in the cost's measure: the metrics' (every sample), with
        the integrated cost the outputs' mean square over each of the N steps under the
        held ``u`` (N,) and road velocity (module notes), or for ``servo_exact`` along the
        plan ``sol`` in the model's own measure (:meth:`_mean_squares`)."""
        rms = metrics.rms_block(trace)
        if self.cost == "integrated":
            ms = self._mean_squares(trace, u, sol)
            rms = replace(rms, **{k: math.sqrt(v)
                                  for k, v in zip(OUTPUT_KEYS, ms, strict=True)})
        return rms

    def _mean_squares(self, trace, u, sol=None) -> np.ndarray:
        """The integrated mean squares of y1..y3 over the N steps (integrated cost): of
        the trace under the held ``u``, or, for ``servo_exact`` with a plan ``sol``, of the
        plan in the model's own measure (the servo's speed varies within each step, which
        the linear simulator's held input does not follow; its prediction is the model's
        exact step)."""
        n = self.N
        if sol is not None and self.actuator.kind == "servo_exact":
            Z = np.column_stack([sol.xi[:n], sol.mu[:n], self.w])
            return np.einsum("kj,ijl,kl->i", Z, self.model.Yg, Z) / n
        x = np.column_stack([trace.strut_defl, trace.tyre_defl, trace.dz_s, trace.dz_u])
        return integrated_mean_squares(self.lm, self.step, x[:n], u, self.w)

    def _simulate(self, u, angle, speed):
        return simulate_input(self.cfg, self.road, u, duration=self.duration,
                              timestep=self.step, k_eq_form=self.k_eq_form,
                              link_angle=angle, link_speed=speed)

    def solve(self, r3: float, feasible: bool = False) -> dict:
        """The upper bound for ``r3``: the QP with the link's limits relaxed over the
        link's range (``HorizonQP.set_link_relaxed``), its plan simulated through
        Gamma(alpha), and whether the plan keeps the link's real limits at its own angles
        (``certified``). With ``feasible`` also the best feasible plan found
        (``feasible_plan``: the relaxation's plan where certified, else the Gamma(alpha)
        fixed point started from it, :meth:`plan`).

        Notes
        -----
        Why an upper bound: the QP's dynamics are the plant's exactly in the equivalent
        coordinate (u = Gamma0 v) and its range is the link's exactly; a plan the link
        can follow keeps, at every step, its speed, torque-speed line and stall torque
        at the step's angle alpha_k, i.e. at some r = Gamma(alpha_k)/Gamma0 in
        [r_min, r_max], and the relaxed rows hold for every (v, tau) keeping them at any
        such r (the argument in ``set_link_relaxed``). So every plan of the real problem
        is a plan of the relaxed one, whose optimal cost is at most the real optimum's:
        no plan on this model of the hardware does better on the cost. The improvement
        is read from the plan's simulation; where r3 = 0 the cost is the body
        acceleration's sum of squares itself, so no plan has a better body acceleration
        rms; with r3 > 0 it bounds the weighted cost (the r3 rule's). Tolerances: OSQP
        at eps 1e-7 (absolute and relative) leaves the plan outside the relaxed rows by
        at most that order (``relaxation.relaxed_limit_excess``) and its cost off the
        relaxed optimum by that order (tests/test_bound_gamma.py allows 1e-6 relative
        against SLSQP's optimum of the exact problem); r_max misses Gamma's maximum
        between scan points by about 1e-9 (``equivalent_link.RANGE_POINTS``).
        Certified: the plan keeps the real limits at its own angles to
        :data:`GAMMA_LIMIT_TOL`, so it is a plan of the real problem; as the relaxed
        problem's optimum it is then the real problem's optimum, and the bound is exact.
        """
        t0 = time.perf_counter()
        qp = HorizonQP(self.model, self.N, (1.0, 0.0, r3), self.delta_range,
                       cost_scale=1.0 / (self.N * self.passive_rms.body_acc ** 2))
        r_min, r_max, a_min, a_max = self.link.gamma_range()
        qp.set_link_relaxed(r_min, r_max)
        build = time.perf_counter() - t0
        sol = qp.solve(np.zeros(self.model.n), self.w)
        self.last_qp = qp
        base = {"r3": r3, "status": sol.status, "ok": False, "certified": False,
                "iterations": sol.iterations, "solve_s": sol.solve_s, "build_s": build}
        if not sol.ok:
            return base
        relaxed_excess = float(-qp.link_limit_slack(qp.last_z).min())
        out = {**base, "ok": True, **self._report(sol)}
        self.last_upper = self.last
        out["body_acc_tyre_rule_pct"] = self.tyre_rule_at(self.last[1], r3, self._last_u,
                                                          self.last[0])
        first, last, it = self.plan(qp, sol, stop_after_first=not feasible)
        out["certified"] = bool(it["limit_excess"][0] <= GAMMA_LIMIT_TOL)
        out["relaxation"] = {
            "gamma_rel_min": r_min, "gamma_rel_max": r_max,
            "gamma_min_at_deg": math.degrees(a_min), "gamma_max_at_deg": math.degrees(a_max),
            "relaxed_limit_excess": relaxed_excess,
            "real_limit_excess_at_own_angles": it["limit_excess"][0],
            "note": ("the link's limits relaxed to their loosest over Gamma/Gamma0 in "
                     "[gamma_rel_min, gamma_rel_max] (the link's range): speed w0 r_max, "
                     "stall torque Ts / r_min, the torque-speed line widened "
                     "(HorizonQP.set_link_relaxed); the plan's excess over the relaxed "
                     "rows (OSQP's tolerance) and over the real limits at its own angles "
                     "[rad/s or N m] (certified when <= limit_tol)"),
            "limit_tol": GAMMA_LIMIT_TOL}
        if not feasible:
            return out
        if out["certified"]:
            fp = {k: out[k] for k in ("improvement_pct", "rms", "link")}
            fp.update(r3=r3, ok=True, status=sol.status, source="the upper bound's plan "
                      "(certified: it keeps the real limits, so it is the optimum)",
                      gamma_iteration=it)
            self.last = self.last_upper
            out["feasible_plan"] = fp
            return out
        source = ("the Gamma(alpha) fixed point started from the upper bound's plan "
                  "(BoundProblem.plan): keeps the link's limits at its own angles; "
                  "feasible, not shown optimal")
        tried = {}
        if last.ok and not it["converged"]:
            # from the relaxation's plan the iteration can cycle (measured: a 3-cycle on
            # a 1 s highway at 90 rad/s, the link at its range's end; from nominal Gamma
            # too); continue from its last plan with each step's speed limit at the least
            # Gamma it has been planned at, until the plan keeps the limits
            tried = {"gamma_iteration_from_upper_bound": it}
            _, last, it = self.plan(qp, last, tighten=True)
            source = ("the Gamma(alpha) iteration from the upper bound's plan (it did not "
                      "converge), continued with each step's speed limit at the least "
                      "Gamma(alpha_k) planned at (BoundProblem.plan, tighten) until the "
                      "plan keeps the link's limits at its own angles; feasible, not shown "
                      "optimal")
        if last.ok and it["converged"]:
            rep = self._report(last)
            fp = {k: rep[k] for k in ("improvement_pct", "rms", "link", "verification")}
            fp.update(r3=r3, ok=True, status=last.status, source=source,
                      gamma_iteration=it, **tried)
        else:
            fp = {"r3": r3, "ok": False, "gamma_iteration": it, **tried,
                  "status": (last.status if not last.ok else
                             f"Gamma(alpha) iteration not converged in {it['passes'] - 1} "
                             f"passes")}
        out["feasible_plan"] = fp
        return out

    def tyre_rule_at(self, trace, r3: float, u=None, sol=None) -> float:
        """The body acceleration improvement [%] no plan of the relaxed problem with the
        tyre deflection not worse than passive exceeds, from the relaxed optimum's
        ``trace`` at ``r3`` (weak duality).

        Notes
        -----
        With J1 = sum y1^2, T = sum x2^2 over the QP's N steps (k = 0..N-1 of the
        simulated trace, the QP's own cost terms: its prediction agrees to 2e-5; for
        ``servo_exact`` the model's own states along the plan, which the held-mean
        trace misses by up to 2e-2), the
        optimum p* of J1 + r3 T has J1(p) + r3 T(p) >= J1(p*) + r3 T(p*) for every plan
        p of the relaxed problem, so a plan with T(p) <= T'_passive has
        J1(p) >= J1(p*) - r3 (T'_passive - T(p*)). With the integrated cost J1 and T
        are the integrated sums over the N steps for every plan and the passive alike
        (the plan's held input ``u``), which the rms of its measure counts exactly, so
        the bound is 100 (1 - sqrt(L / J1_passive)) with those. The sampled metrics'
        rms (the tyre rule's and the improvement's) count every sample of the trace,
        N + 1 with the last: a plan with the tyre not worse has T(p) <= T(p) +
        t_N(p)^2 <= T'_passive, the passive's sum over all N + 1 samples, and its
        J1'(p) = J1(p) + a_N(p)^2 >= J1(p); so its improvement is at most
        100 (1 - sqrt(L / J1'_passive)), L = max(J1(p*) -
        r3 (T'_passive - T(p*)), 0), with the passive's sums over all samples and the
        optimum's over the QP's N steps (review5: the passive's over N steps made the
        optimum's own plan beat its bound where the passive's last sample is large). It
        holds at every r3 (the least over a scan: :func:`tyre_rule_bound`), tightest
        near the r3 whose plan has the tyre at passive; at r3 = 0 it is the optimum's
        J1 over N steps against the passive's over N + 1.
        """
        n = self.N
        p = self.passive
        if self.cost == "integrated":
            a, _, b = n * self._mean_squares(trace, u, sol)
            # the passive's sums: its rms in the same measure (__init__)
            ap = n * self.passive_rms.body_acc ** 2
            bp = n * self.passive_rms.tyre_defl ** 2
            least = max(float(a - r3 * (bp - b)), 0.0)
            return 100.0 * (1.0 - math.sqrt(least / float(ap)))
        j1 = float(np.sum(np.asarray(trace.body_acc[:n]) ** 2))
        t = float(np.sum(np.asarray(trace.tyre_defl[:n]) ** 2))
        j1p = float(np.sum(np.asarray(p.body_acc) ** 2))    # all N + 1 samples
        tp = float(np.sum(np.asarray(p.tyre_defl) ** 2))
        least = max(j1 - r3 * (tp - t), 0.0)
        return 100.0 * (1.0 - math.sqrt(least / j1p))

    def plan(self, qp: HorizonQP, sol, stop_after_first: bool = False,
             tighten: bool = False):
        """From the plan ``sol`` of the relaxed limits, a plan that keeps the link's limits
        at Gamma(alpha) along it (sequential convex programming, the limits' fixed point).

        Pass 1 is ``sol`` (``qp`` holds the limits it was planned with). After each pass
        the limits are set (``HorizonQP.set_link_gamma``: the speed bound |v_k| <= w0
        Gamma(alpha_k) / Gamma0, the torque-speed line and the stall torque
        re-linearised at alpha_k) at the plan's own link angles alpha_k =
        s^-1(Gamma0 delta_k), and the plan's slack to each limit row is compared with its
        slack to the limits it was planned with. Pass 1 keeping them (every slack >=
        -:data:`GAMMA_LIMIT_TOL`) ends it: the relaxation's plan is feasible, so optimal.
        Later passes converge when the plan keeps the new limits and on every row it was
        planned against as active (slack <= :data:`GAMMA_ACTIVE_TOL`) the slack moved by
        at most :data:`GAMMA_LIMIT_TOL`: the plan then keeps the link's limits and is the
        optimum of the QP with the limits frozen at its own angles (a fixed point, not
        in general an optimum of the problem with Gamma(alpha): the frozen limits leave
        out how a limit grows where the link moves toward nominal). (A first-order
        version, the speed rows' tangents in delta, diverged without a trust region:
        the link ran along the tangent, 1 rad between passes.) Otherwise it is
        re-solved warm-started, up to :data:`GAMMA_MAX_PASSES` passes. (The link angles
        themselves are no test: where no limit binds the cost hardly fixes them, and
        OSQP's answers differed by up to 2 deg between passes.)

        With ``tighten`` each pass is planned with each step's speed limit at the least
        Gamma(alpha_k) of the passes so far (from ``sol``'s angles on; the torque rows
        at the last angles), so the limits only shrink and cannot cycle, and it ends
        as soon as a plan keeps the link's limits at its own angles (``converged``: a
        feasible plan, not a fixed point).

        Returns
        -------
        (QPSolution, QPSolution, dict)  ``sol``, the last pass's plan, and the
            iteration's record (passes, converged; per pass: the largest excess over
            the limits at its own angles, the largest slack change on its active rows
            [rad/s or N m], the rows active; per pass after the first the largest
            link-angle change [rad]; OSQP iterations; solve time [s]).
        """
        xi0 = np.zeros(self.model.n)
        first = sol
        iters, excess, moved, active, dangle = [sol.iterations], [], [], [], []
        solve_s = sol.solve_s
        converged = False
        prev_angle = floor = None
        while sol.ok:
            used = qp.link_limit_slack(qp.last_z)
            d = sol.xi[:-1, 4]
            g, slope = self.link.gamma(d)
            qp.set_link_gamma(g, slope, d)
            own = qp.link_limit_slack(qp.last_z)
            act = used <= GAMMA_ACTIVE_TOL
            excess.append(float(-own.min()))
            moved.append(float(np.max(np.abs(own - used)[act])) if act.any() else 0.0)
            active.append(int(act.sum()))
            angle = self.link.angle(d)
            if prev_angle is not None:
                dangle.append(float(np.max(np.abs(angle - prev_angle))))
            if excess[-1] <= GAMMA_LIMIT_TOL and (moved[-1] <= GAMMA_LIMIT_TOL
                                                  or len(iters) == 1 or tighten):
                converged = True
                break
            if stop_after_first or len(iters) >= GAMMA_MAX_PASSES:
                break
            if tighten:
                floor = g if floor is None else np.minimum(floor, g)
                qp.set_link_gamma(floor, slope, d, rows=False)
            prev_angle = angle
            sol = qp.solve(xi0, self.w, warm=qp.last_z)
            iters.append(sol.iterations)
            solve_s += sol.solve_s
        return first, sol, {"passes": len(iters), "converged": converged,
                            "limit_tol": GAMMA_LIMIT_TOL, "active_tol": GAMMA_ACTIVE_TOL,
                            "max_passes": GAMMA_MAX_PASSES,
                            "tighten": tighten, "limit_excess": excess,
                            "active_slack_change": moved,
                            "active_rows": active, "angle_change_rad": dangle,
                            "osqp_iterations": iters, "solve_s": solve_s}

    def _report(self, sol, keep: bool = True) -> dict:
        """The plan ``sol`` through the link: its angles s^-1(Gamma0 delta), its link speed
        Gamma0 v / Gamma(alpha_k) and the plant's input u = Gamma(alpha_k) times it,
        simulated by ``sim.linear.simulate_input``; metrics, link peaks and checks."""
        g0 = self.model.gamma0
        angle = self.link.angle(sol.xi[:, 4])
        gam = np.asarray(self._gamma(angle), dtype=float)
        link_speed = g0 * sol.v / gam[:-1]          # at each step's start angle
        trace = self._simulate(gam[:-1] * link_speed, angle,
                               np.concatenate([link_speed, link_speed[-1:]]))
        trace.link_torque = link_torque_linear(self.cfg, np.column_stack([
            trace.strut_defl, trace.tyre_defl, trace.dz_s, trace.dz_u]), trace.u, angle,
            self._gamma, self.lm.k_eq, self.lm.c_eq)
        rms = self._measure(trace, gam[:-1] * link_speed, sol)
        imp = {k: metrics.improvement_pct(getattr(rms, k), getattr(self.passive_rms, k))
               for k in KEYS}
        states = np.column_stack([trace.strut_defl, trace.tyre_defl, trace.dz_s, trace.dz_u])
        pred_err = np.abs(sol.xi[:, :4] - states).max(axis=0) / np.maximum(
            np.abs(states).max(axis=0), 1e-300)
        # the link's speed at each step's start angle (what the limits hold; the MPC's
        # link speed), and at its end (the equivalent speed is held over the step)
        start = float(np.max(np.abs(link_speed)))
        end = float(np.max(np.abs(g0 * sol.v / gam[1:])))
        lim = self.actuator.max_speed
        out = {
            "improvement_pct": imp,
            "rms": {k: getattr(rms, k) for k in KEYS},
            "link": {
                "speed_peak_rad_s": start,
                "speed_limit_rad_s": lim,
                "angle_min_deg": math.degrees(float(angle.min())),
                "angle_max_deg": math.degrees(float(angle.max())),
                "angle_peak_from_nominal_deg": math.degrees(
                    float(np.abs(angle - self.cfg.nominal_link).max())),
                "range_deg": [math.degrees(v) for v in self.link_range],
                "torque_peak_N_m": float(np.max(np.abs(trace.link_torque))),
                "gamma_range_rel": [float(gam.min() / g0), float(gam.max() / g0)],
            },
            "verification": {
                "prediction_vs_simulation_max_rel_error": {
                    k: float(e) for k, e in zip(("strut_defl", "tyre_defl", "body_vel",
                                                 "wheel_vel"), pred_err, strict=True)},
                "link_speed_excess_rad_s": start - lim,
                "link_speed_step_end_peak_rad_s": end,
            },
        }
        if keep:
            if self.actuator.kind in ("servo", "servo_torque", "servo_exact"):
                out["verification"].update(self._replay_servo(sol))
            self.last = (sol, trace)
            self._last_u = gam[:-1] * link_speed
        return out

    def _replay_servo(self, sol) -> dict:
        """The plan's commands through ``hardware.hobby_servo`` with no deadband, no
        backlash and no gear friction (:meth:`_servo_equivalent`, at the bound's step):
        its largest link-angle difference from the plan [rad] (an independent check of
        the small-signal model, whose loop acts on the equivalent coordinate), and the
        replayed link's stroke rate (s(alpha_k+1) - s(alpha_k)) / dt simulated
        (improvement over passive [%])."""
        m, link = self.model, self.link
        plan_angle = link.angle(sol.xi[:, 4])
        eq = self._servo_equivalent(sol, self.step)
        angles = link.angle(eq)
        worst = float(np.max(np.abs(angles[1:] - plan_angle[1:])))
        u = m.gamma0 * np.diff(eq) / self.step
        if m.actuator.kind == "servo_exact":
            # the replay's speed varies within a step as the model's does: measured at the
            # model's duty hold (the servo model's own sub-step, or duty_hold), not with the
            # step's mean held (review10)
            h = exact_sub_steps(m.actuator, self.step)[1]
            what = ("the servo's sub-step" if m.actuator.duty_hold is None
                    else "the model's duty hold")
            return {"servo_replay_max_angle_diff_rad": worst,
                    "servo_replay_improvement_pct": self.replay_at(h, sol),
                    "servo_replay_measure": f"every {h * 1e3:g} ms ({what})"}
        # in the bound's own measure (integrated or sampled), as the passive's
        rms = self._measure(self._simulate(u, angles, np.concatenate(
            [u / m.gamma0, [0.0]])), u)
        return {"servo_replay_max_angle_diff_rad": worst,
                "servo_replay_improvement_pct": {
                    k: metrics.improvement_pct(getattr(rms, k), getattr(self.passive_rms, k))
                    for k in KEYS}}

    def _servo_equivalent(self, sol, timestep: float) -> np.ndarray:
        """The servo's link in the equivalent coordinate at every ``timestep`` (which
        divides the bound's step) under the plan ``sol``: ``hardware.hobby_servo`` with no
        deadband, backlash or gear friction (the bound's terms), the plan's target of
        each QP step mapped to the link through the stroke (s^-1(Gamma0 (mu +
        mu_offset)), as the MPC sends them; the servo latches them on its frames), and
        the load the plan's link torque F* Gamma(alpha) of that step (``_torque_of``)."""
        a, m, link = self.actuator, self.model, self.link
        sub = int(round(self.step / timestep))
        servo = HobbyServoMG996R(deadband=0.0, backlash=0.0, gear_friction=0.0,
                                 reflected_inertia=a.reflected_inertia or 0.0,
                                 loop_gain=a.loop_gain, frame_period=a.frame_period,
                                 angle_range=self.link_range, start=self.cfg.nominal_link)
        torque = np.asarray(self._torque_of(sol, link.angle(sol.xi[:, 4])), dtype=float)
        eq = np.zeros(self.N * sub + 1)
        for j in range(self.N * sub):
            k = j // sub
            angle, _ = servo.step(link.angle(sol.mu[k] + m.mu_offset), 0.0,
                                  float(torque[k]), timestep)
            eq[j + 1] = link.equivalent(angle)
        return eq

    def replay_at(self, timestep: float, sol=None) -> dict:
        """The upper bound's plan (or ``sol``) measured as a run at ``timestep`` measures
        it: improvement over the passive run at that step [%] per key.

        The bound's cost sees the body acceleration at its own steps only; between them
        the held link speed (ideal link, DC motor) or the servo's motion in a step lets
        it differ. Here the plan is simulated on the linear model at ``timestep`` (which
        must divide the bound's step): the held speed repeated over the sub-steps, or
        the servo's commands through ``hardware.hobby_servo`` (no deadband, backlash or
        gear friction, as the bound's model) stepped at ``timestep`` under the plan's
        link torque. A plan's value, not a bound: the continuous-time optimum is at
        least this (the plan is one the hardware model can follow)."""
        sub = int(round(self.step / timestep))
        if sub < 1 or abs(sub * timestep - self.step) > 1e-9 * self.step:
            raise ValueError(f"timestep {timestep} s does not divide the bound's step "
                             f"{self.step} s")
        sol = self.last_upper[0] if sol is None else sol
        m = self.model
        g0 = m.gamma0
        n = self.N * sub
        if self.actuator.kind in ("servo", "servo_torque", "servo_exact"):
            u = g0 * np.diff(self._servo_equivalent(sol, timestep)) / timestep
        else:
            u = np.repeat(g0 * sol.v, sub)      # the plant's input, held over each step

        def sim(v):
            return simulate_input(self.cfg, self.road, v, duration=self.duration,
                                  timestep=timestep, k_eq_form=self.k_eq_form)

        act, pas = metrics.rms_block(sim(u)), metrics.rms_block(sim(np.zeros(n)))
        return {k: metrics.improvement_pct(getattr(act, k), getattr(pas, k)) for k in KEYS}

    def _torque_of(self, sol, angle):
        """The link torque F* Gamma(alpha) along the plan [N m] (``link_torque_linear``)."""
        g0 = self.model.gamma0
        u = g0 * sol.v
        return link_torque_linear(self.cfg, sol.xi[:-1, :4], u, angle[:-1], self._gamma,
                                  self.lm.k_eq, self.lm.c_eq)


def choose_r3(problem: BoundProblem, scan=R3_SCAN, bisections: int = 4) -> tuple[dict, list]:
    """The smallest r3 of ``scan`` (refined by geometric bisection) whose tyre deflection
    rms is not worse than passive; (chosen result, every result tried)."""
    tried = []
    prev = None
    for r3 in scan:
        res = problem.solve(r3)
        tried.append(res)
        if not res["ok"]:
            continue
        if res["improvement_pct"]["tyre_defl"] >= 0.0:
            if prev is None or prev == 0.0:
                return res, tried
            lo, hi, best = prev, r3, res
            for _ in range(bisections):
                mid = math.sqrt(lo * hi)
                r = problem.solve(mid)
                tried.append(r)
                if r["ok"] and r["improvement_pct"]["tyre_defl"] >= 0.0:
                    hi, best = mid, r
                else:
                    lo = mid
            return best, tried
        prev = r3
    raise RunError("bound: no r3 of the scan " + ", ".join(f"{r:g}" for r in scan)
                   + " gives a tyre deflection not worse than passive (or OSQP failed: "
                   + ", ".join(sorted({r['status'] for r in tried})) + ")")


def tyre_rule_bound(results) -> float:
    """The least of the solves' ``body_acc_tyre_rule_pct`` [%]: each is a bound on the
    body acceleration of every plan with the tyre not worse than passive (weak duality
    holds at every r3, :meth:`BoundProblem.tyre_rule_at`), so the least is too."""
    vals = [r["body_acc_tyre_rule_pct"] for r in results if r.get("ok")]
    if not vals:
        raise RunError("bound: no solve succeeded")
    return min(vals)


#: The road types whose realisation depends on the scenario's seed (runner.road_for).
SEEDED_ROADS = ("highway", "iso8608")


def problem_record(scn) -> dict:
    """What of ``scn`` the bound's problem depends on beyond its configuration's name and
    actuator (JSON values, as bound.json holds them): the vehicle overrides, the road
    (and its seed for a random road), the run length, the link range and the equivalent
    stiffness form. ``compare --bound`` refuses a bound whose record differs."""
    import json

    from savgs_rig import runner

    rec = {"vehicle_overrides": runner.vehicle_overrides_record(scn),
           "road": scn.road.model_dump(mode="json"),
           "seed": int(scn.seed) if scn.road.type in SEEDED_ROADS else None,
           "duration_s": scn.duration_s,
           "link_range_deg": list(scn.controller.link_range_deg),
           "k_eq_form": scn.k_eq_form}
    return json.loads(json.dumps(rec))


#: The MG996R's ``controller.servo`` fields that change the bound's QP servo (supply:
#: the torque-speed line; frames; loop gain; rotor inertia). The bound plans with the
#: datasheet servo (``actuator_for``); deadband, backlash and gear friction it leaves out
#: by design (LEAVES_OUT), so those may differ.
BOUND_SERVO_FIELDS = ("supply", "frame_rate_hz", "loop_gain_per_s", "reflected_inertia_kg_m2")


def ignored_servo_field(scn) -> str | None:
    """Why the bound would not plan with the scenario's servo: the first
    ``controller.servo`` field of :data:`BOUND_SERVO_FIELDS` set away from its default
    on the MG996R, as a message; None when there is none."""
    from savgs_rig.scenario.models import ServoSpec

    c = scn.controller
    if c.actuator != "mg996r":
        return None
    default = ServoSpec()
    for f in BOUND_SERVO_FIELDS:
        if getattr(c.servo, f) != getattr(default, f):
            return (f"controller.servo.{f}: the bound's QP servo is the MG996R at its "
                    f"datasheet values ({getattr(default, f)!r}), not "
                    f"{getattr(c.servo, f)!r}; remove the field for the bound")
    return None


def refuse_servo_fields(scn, where: str) -> None:
    """UsageError (``where`` first) when :func:`ignored_servo_field` finds one."""
    why = ignored_servo_field(scn)
    if why is not None:
        raise UsageError(where + why)


def run_bound(scn, *, scenario_path: str, step: float = DEFAULT_STEP_S,
              cost: str | None = None) -> dict:
    """bound.json for a validated scenario (runner's configuration and road); the
    cost's measure ``cost`` (None: the scenario's ``controller.mpc.cost``)."""
    from savgs_rig import runner

    refuse_servo_fields(scn, f"{scenario_path}: ")
    c = scn.controller
    cost = c.mpc.cost if cost is None else cost
    # the integrated measure follows the servo's speed within each step: its exact model
    # (qp_model.servo_exact_link; the held mean speed's bound is +24.79 % on the C1 bump
    # against +22.78 %, its plan replayed at 0.125 ms +22.51 / +22.71 %)
    exact = cost == "integrated"
    actuator = actuator_for(c.actuator, c.ideal_speed_limit_rad_s, exact_servo=exact,
                            duty_hold=duty_hold_for(scn, step) if exact else None)
    cfg = runner.configuration_for(scn)
    road = runner.road_for(scn)
    rng = tuple(math.radians(v) for v in c.link_range_deg)
    t0 = time.perf_counter()
    problem = BoundProblem(cfg, road, duration=scn.duration_s, step=step,
                           k_eq_form=scn.k_eq_form, actuator=actuator, link_range=rng,
                           cost=cost)
    best, tried = choose_r3(problem)
    full = problem.solve(best["r3"], feasible=True)
    if not full["ok"]:
        raise RunError(f"bound: the re-solve at r3 = {best['r3']:g} failed: {full['status']}")
    best = full
    return {
        "schema": BOUND_SCHEMA,
        "scenario": {"name": scn.name, "path": scenario_path},
        "model": "linear (the bound is computed on the linear model whatever the "
                 "scenario's model)",
        "configuration": cfg.name,
        **problem_record(scn),
        "step_s": step,
        "actuator": actuator.name,
        "actuator_kind": actuator.kind,
        "duty_hold_s": actuator.duty_hold if actuator.kind == "servo_exact" else None,
        "cost": cost,
        "cost_terms": ("sum over the steps of y1^2 + r3 x2^2 (body acceleration [m/s^2], "
                       "tyre deflection [m]); r2 = 0; "
                       + ("each term at the step's start (sampled)" if cost == "sampled" else
                          "each term's mean square over the step, the plant between "
                          "samples under the held inputs (integrated); body_acc, "
                          "strut_defl and tyre_defl read in that measure, susp_defl "
                          "sampled")),
        "r3_rule": "smallest r3 of the scan (refined by bisection) with the upper "
                   "bound's tyre deflection rms not worse than passive; the feasible plan "
                   "at the same r3 (its tyre may then be worse than passive: "
                   "feasible_plan.improvement_pct.tyre_defl)",
        "r3": best["r3"],
        "improvement_pct": best["improvement_pct"],
        "body_acc_tyre_rule_pct": tyre_rule_bound(tried + [best]),
        "certified": best["certified"],
        "feasible_plan": best["feasible_plan"],
        "relaxation": best["relaxation"],
        "passive_rms": {k: getattr(problem.passive_rms, k) for k in KEYS},
        "bound_rms": best["rms"],
        "link": best["link"],
        "solver": {k: best[k] for k in ("status", "iterations", "solve_s", "build_s")},
        "verification": best["verification"],
        "at_run_timestep": _at_run_timestep(problem, scn.timestep_s),
        "r3_scan": [{k: r.get(k) for k in ("r3", "status", "ok", "certified", "iterations",
                                           "solve_s", "improvement_pct")} for r in tried],
        "leaves_out": list(LEAVES_OUT) + (list(SERVO_EXACT_LEAVES_OUT)
                                          if actuator.kind == "servo_exact" else []),
        "total_wall_s": time.perf_counter() - t0,
    }


#: Actuator kinds whose link speed is held over each QP step in the bound's model and
#: in its replay alike (the ideal link, the DC motor's speed follower).
HELD_SPEED_KINDS = ("ideal", "dc_speed")


def replay_differs(cost: str, kind: str | None = None) -> str:
    """Why the bound's plan measured at a run's step differs from the bound (a clause),
    by the cost and the actuator's model kind (None: not known, as in a bound.json of
    schema 3)."""
    if cost != "integrated":
        return "the bound's cost sees its own steps only"
    if kind in HELD_SPEED_KINDS:
        return ("the same held speed sampled at the run's step; the integrated measure "
                "is its limit")
    if kind == "servo_exact":
        return ("the servo stepped on the link angle at the run's step; the model holds "
                "Gamma at nominal in its droop, and its duty over duty_hold_s (the rig's "
                "step, or the servo's sub-step where null)")
    return ("the bound's model holds each step's mean link speed; the servo's own "
            "motion within a step differs")


def _at_run_timestep(problem: BoundProblem, timestep: float) -> dict | None:
    """The upper bound's plan measured at the scenario's step (``BoundProblem.replay_at``);
    None when that step does not divide the bound's."""
    sub = round(problem.step / timestep)
    if sub < 1 or abs(sub * timestep - problem.step) > 1e-9 * problem.step:
        return None
    imp = problem.replay_at(timestep, problem.last_upper[0])
    return {"timestep_s": timestep, "improvement_pct": imp,
            "note": "the upper bound's plan simulated on the linear model at the "
                    "scenario's step (the held link speed, or the servo without deadband, "
                    "backlash and friction stepped at it): what the runs measure; "
                    + replay_differs(problem.cost, problem.actuator.kind)
                    + ", so this differs from "
                    "improvement_pct; a plan's value, not a bound"}


def format_bound(r: dict) -> str:
    """A short table of bound.json: the upper bound and the feasible plan."""
    imp, link, fp = r["improvement_pct"], r["link"], r["feasible_plan"]
    it = fp["gamma_iteration"]
    lines = [f"{r['scenario']['name']}: offline bound, {r['configuration']}, linear model, "
             f"{r['step_s'] * 1e3:g} ms steps over {r['duration_s']:g} s",
             f"  actuator: {r['actuator']}; cost {r['cost']}",
             f"  r3 = {r['r3']:g} ({r['solver']['status']}, {r['solver']['iterations']} "
             f"iterations, {r['solver']['solve_s']:.2f} s)",
             "  certified: " + ("yes, the upper bound's plan keeps the link's limits at its "
                                "own angles: the bound is the optimum" if r["certified"] else
                                "no, the upper bound's plan breaks the link's limits at its "
                                "own angles: the optimum's cost lies between the two plans'"),
             f"  {'':<11} {'upper bound':>12} {'feasible plan':>14}  (% better than passive)"]
    fimp = fp.get("improvement_pct") or {}
    for k in KEYS:
        f = f"{fimp[k]:>14.2f}" if k in fimp else f"{'-':>14}"
        lines.append(f"  {k:<11} {imp[k]:>12.2f} {f}")
    if r["r3"] > 0:
        lines.append(f"  body_acc of any plan with the tyre not worse than passive: at most "
                     f"{r['body_acc_tyre_rule_pct']:.2f} % (weak duality, the least over the "
                     f"r3 scan)")
    lines.append(f"  link (upper bound's plan): speed peak {link['speed_peak_rad_s']:.3g} rad/s "
                 f"(limit {link['speed_limit_rad_s']:.3g}), {link['angle_min_deg']:.1f}.."
                 f"{link['angle_max_deg']:.1f} deg, torque peak {link['torque_peak_N_m']:.3g} N m")
    if fp.get("ok"):
        fl = fp["link"]
        lines.append(f"  link (feasible plan, {it['passes']} passes): speed peak "
                     f"{fl['speed_peak_rad_s']:.3g} rad/s, {fl['angle_min_deg']:.1f}.."
                     f"{fl['angle_max_deg']:.1f} deg, torque peak {fl['torque_peak_N_m']:.3g} N m")
    else:
        lines.append(f"  feasible plan: none ({fp['status']})")
    at = r.get("at_run_timestep")
    if at:
        lines.append(f"  the upper bound's plan measured every {at['timestep_s'] * 1e3:g} ms "
                     f"(the scenario's step, as a run measures): body_acc "
                     f"{at['improvement_pct']['body_acc']:.2f} %, tyre_defl "
                     f"{at['improvement_pct']['tyre_defl']:.2f} % ("
                     + replay_differs(r.get("cost", "sampled"), r.get("actuator_kind"))
                     + ")")
    lines.append("  leaves out: " + "; ".join(r["leaves_out"]))
    return "\n".join(lines)
