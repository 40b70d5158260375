"""The offline bound: the best any controller could do over a run with the whole road known.

One sparse QP over the whole run (``control.horizon_qp``) on the linear model with the
link's linear dynamics (``control.qp_model``: an ideal speed-bounded link, or the
MG996R hobby servo's small-signal model: 20 ms frame hold, the torque-driven P position
loop with the rotor's inertia and the droop under the link's load, the torque-speed
line and the stall torque through the linearised link torque), the link inside the
scenario's range. Cost: sum y1^2 + r3 x2^2 (SPEC section 9; r2 = 0), r3
chosen as the smallest value of a decade scan refined by bisection for which the tyre
deflection rms is not worse than passive (r3 = 0 when it already is).

Every number reported comes from simulating the optimal input through the linear
simulator's exact discretisation (``sim.linear.simulate_input``) and the one metric
definitions (``results.metrics``), not from the QP's own prediction; the prediction's
disagreement with that simulation is reported too, and the same input through the
nonlinear Gamma(alpha) (what linearising Gamma at nominal costs).

What the bound leaves out (:data:`LEAVES_OUT`): the servo's deadband, backlash and
gear friction (nonlinear), the
clip at the torque-speed line (the plan is constrained to stay inside it instead),
Gamma's change with the link angle (planned at nominal Gamma), measurement noise
and delay, and causality (the whole road is known).
"""

from __future__ import annotations

import math
import time

import numpy as np

from savgs_rig.control.horizon_qp import HorizonQP
from savgs_rig.control.qp_model import (
    LinkActuatorModel,
    dc_motor_link,
    hobby_servo_link,
    ideal_link,
    prediction_model,
)
from savgs_rig.errors import RunError, UsageError
from savgs_rig.hardware.hobby_servo import HobbyServoMG996R
from savgs_rig.hardware.link_load import link_torque_linear
from savgs_rig.model import plant
from savgs_rig.results import metrics
from savgs_rig.sim.linear import simulate_input
from savgs_rig.vehicle import kinematics as kin

BOUND_SCHEMA = "savgs-rig.bound/1"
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
    "Gamma(alpha)'s change with the link angle: planned with Gamma at nominal "
    "(verification.gamma_nonlinear_improvement_pct replays the plan through Gamma(alpha))",
    "measurement noise and delay; the state is known exactly",
    "causality: the whole road is known in advance",
)
#: r3 scan [1/m^2] (assumption: decades past SPEC 9's 0..1e6, since the tyre term
#: x2^2 ~ 1e-10 m^2 needs r3 ~ 1e8 to weigh like y1^2 ~ 1e-2).
R3_SCAN = (0.0, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12)


def actuator_for(actuator: str, ideal_speed_limit: float | None = None) -> LinkActuatorModel:
    """The QP's link actuator for a scenario's ``controller.actuator``.

    ``ideal`` and ``servo_ideal`` (the reduced servo, speed-commanded): a speed-bounded link at
    the MG996R's 4.8 V no-load speed (SPEC section 9's bound), or for ``ideal`` at
    ``ideal_speed_limit`` [rad/s] (``controller.ideal_speed_limit_rad_s``); ``mg996r``: the hobby
    servo's small-signal model; ``dc_thesis`` / ``dc_datasheet``: the DC motor's speed
    loop as its steady state with its load droop, limited by its no-load speed and stall
    torque at 12 V (``qp_model.dc_motor_link``; the run's motor at gear ratio 1).
    """
    if actuator == "ideal" and ideal_speed_limit is not None:
        return ideal_link(ideal_speed_limit)
    if actuator in ("ideal", "servo_ideal"):
        return ideal_link()
    if actuator == "mg996r":
        return hobby_servo_link()
    if actuator in ("dc_thesis", "dc_datasheet"):
        from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo

        return dc_motor_link(DcMotorServo(DC_MOTORS[actuator.removeprefix("dc_")]))
    raise UsageError(f"controller.actuator: the bound has a linear model of ideal, servo_ideal, "
                     f"mg996r, dc_thesis and dc_datasheet only, found {actuator!r}")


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
                 actuator: LinkActuatorModel, link_range: tuple[float, float]):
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
            self.model = prediction_model(cfg, step, actuator, k_eq_form)
        except ValueError as exc:
            raise UsageError(f"--step-s: {exc}") from None
        nom = cfg.nominal_link
        self.delta_range = (link_range[0] - nom, link_range[1] - nom)
        self.passive = self._simulate(np.zeros(n), None, None)
        self.passive_rms = metrics.rms_block(self.passive)
        if not self.passive_rms.body_acc > 0.0:   # the cost is scaled by it
            raise UsageError(f"duration_s: the passive run's body acceleration is "
                             f"{self.passive_rms.body_acc:g} m/s^2 over the {duration:g} s "
                             f"(the road does not move the car within the run): no bound "
                             f"to compute")
        self._gamma = kin.gamma_table(cfg)
        self.lm = plant.build_linear_model(cfg, k_eq_form=k_eq_form)

    def _simulate(self, u, angle, speed):
        return simulate_input(self.cfg, self.road, u, duration=self.duration,
                              timestep=self.step, k_eq_form=self.k_eq_form,
                              link_angle=angle, link_speed=speed)

    def solve(self, r3: float) -> dict:
        """Solve for ``r3``; the plan, its simulated metrics and the checks."""
        acc_ref = self.passive_rms.body_acc
        t0 = time.perf_counter()
        qp = HorizonQP(self.model, self.N, (1.0, 0.0, r3), self.delta_range,
                       cost_scale=1.0 / (self.N * acc_ref ** 2))
        build = time.perf_counter() - t0
        sol = qp.solve(np.zeros(self.model.n), self.w)
        if not sol.ok:
            return {"r3": r3, "status": sol.status, "ok": False, "iterations": sol.iterations,
                    "solve_s": sol.solve_s, "build_s": build}
        nom = self.cfg.nominal_link
        angle = nom + sol.xi[:, 4]
        speed = np.concatenate([sol.v, sol.v[-1:]])
        g0 = self.model.gamma0
        trace = self._simulate(g0 * sol.v, angle, speed)
        trace.link_torque = link_torque_linear(self.cfg, np.column_stack([
            trace.strut_defl, trace.tyre_defl, trace.dz_s, trace.dz_u]), trace.u, angle,
            self._gamma, self.lm.k_eq, self.lm.c_eq)
        rms = metrics.rms_block(trace)
        imp = {k: metrics.improvement_pct(getattr(rms, k), getattr(self.passive_rms, k))
               for k in KEYS}
        # the plan through the nonlinear Gamma(alpha)
        g_true = np.asarray(self._gamma(angle[:-1]), dtype=float)
        nl = metrics.rms_block(self._simulate(g_true * sol.v, angle, speed))
        states = np.column_stack([trace.strut_defl, trace.tyre_defl, trace.dz_s, trace.dz_u])
        pred_err = np.abs(sol.xi[:, :4] - states).max(axis=0) / np.maximum(
            np.abs(states).max(axis=0), 1e-300)
        out = {
            "r3": r3, "status": sol.status, "ok": True, "iterations": sol.iterations,
            "solve_s": sol.solve_s, "build_s": build,
            "improvement_pct": imp,
            "rms": {k: getattr(rms, k) for k in KEYS},
            "link": {
                "speed_peak_rad_s": float(np.max(np.abs(sol.v))),
                "speed_limit_rad_s": self.actuator.max_speed,
                "angle_min_deg": math.degrees(float(angle.min())),
                "angle_max_deg": math.degrees(float(angle.max())),
                "angle_peak_from_nominal_deg": math.degrees(float(np.abs(sol.xi[:, 4]).max())),
                "range_deg": [math.degrees(v) for v in self.link_range],
                "torque_peak_N_m": float(np.max(np.abs(trace.link_torque))),
            },
            "verification": {
                "prediction_vs_simulation_max_rel_error": {
                    k: float(e) for k, e in zip(("strut_defl", "tyre_defl", "body_vel",
                                                 "wheel_vel"), pred_err, strict=True)},
                "gamma_nonlinear_improvement_pct": {
                    k: metrics.improvement_pct(getattr(nl, k), getattr(self.passive_rms, k))
                    for k in KEYS},
            },
        }
        if self.actuator.kind in ("servo", "servo_torque"):
            out["verification"]["servo_replay_max_angle_diff_rad"] = self._replay_servo(
                sol, nom)
        self.last = (sol, trace)
        return out

    def _replay_servo(self, sol, nom: float) -> float:
        """The plan's commands through ``hardware.hobby_servo`` with no deadband and no
        backlash: its largest link-angle difference from the plan [rad] (an independent
        check of the small-signal model)."""
        a = self.actuator
        servo = HobbyServoMG996R(deadband=0.0, backlash=0.0, gear_friction=0.0,
                                 reflected_inertia=a.reflected_inertia or 0.0,
                                 loop_gain=a.loop_gain,
                                 frame_period=a.frame_period, angle_range=self.link_range,
                                 start=nom)
        m = self.model
        worst = 0.0
        for k in range(self.N):
            torque = m.T0 + m.Ct @ sol.xi[k] + m.Dt * (sol.mu[k])
            angle, _ = servo.step(nom + sol.mu[k] + m.mu_offset, 0.0, float(torque),
                                  self.step)
            worst = max(worst, abs(angle - (nom + sol.xi[k + 1, 4])))
        return worst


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


def run_bound(scn, *, scenario_path: str, step: float = DEFAULT_STEP_S) -> dict:
    """bound.json for a validated scenario (runner's configuration and road)."""
    from savgs_rig import runner

    c = scn.controller
    actuator = actuator_for(c.actuator, c.ideal_speed_limit_rad_s)
    cfg = runner.configuration_for(scn)
    road = runner.road_for(scn)
    rng = tuple(math.radians(v) for v in c.link_range_deg)
    t0 = time.perf_counter()
    problem = BoundProblem(cfg, road, duration=scn.duration_s, step=step,
                           k_eq_form=scn.k_eq_form, actuator=actuator, link_range=rng)
    best, tried = choose_r3(problem)
    return {
        "schema": BOUND_SCHEMA,
        "scenario": {"name": scn.name, "path": scenario_path},
        "model": "linear (the bound is computed on the linear model whatever the "
                 "scenario's model)",
        "configuration": cfg.name,
        **problem_record(scn),
        "step_s": step,
        "actuator": actuator.name,
        "cost": "sum over the steps of y1^2 + r3 x2^2 (body acceleration [m/s^2], tyre "
                "deflection [m]); r2 = 0",
        "r3_rule": "smallest r3 of the scan (refined by bisection) with the tyre "
                   "deflection rms not worse than passive",
        "r3": best["r3"],
        "improvement_pct": best["improvement_pct"],
        "passive_rms": {k: getattr(problem.passive_rms, k) for k in KEYS},
        "bound_rms": best["rms"],
        "link": best["link"],
        "solver": {k: best[k] for k in ("status", "iterations", "solve_s", "build_s")},
        "verification": best["verification"],
        "r3_scan": [{k: r.get(k) for k in ("r3", "status", "ok", "iterations", "solve_s",
                                           "improvement_pct")} for r in tried],
        "leaves_out": list(LEAVES_OUT),
        "total_wall_s": time.perf_counter() - t0,
    }


def format_bound(r: dict) -> str:
    """A short table of bound.json."""
    imp, link = r["improvement_pct"], r["link"]
    lines = [f"{r['scenario']['name']}: offline bound, {r['configuration']}, linear model, "
             f"{r['step_s'] * 1e3:g} ms steps over {r['duration_s']:g} s",
             f"  actuator: {r['actuator']}",
             f"  r3 = {r['r3']:g} ({r['solver']['status']}, {r['solver']['iterations']} "
             f"iterations, {r['solver']['solve_s']:.2f} s)"]
    for k in KEYS:
        lines.append(f"  {k:<11} {imp[k]:>8.2f} % better than passive")
    lines.append(f"  link: speed peak {link['speed_peak_rad_s']:.3g} rad/s (limit "
                 f"{link['speed_limit_rad_s']:.3g}), {link['angle_min_deg']:.1f}.."
                 f"{link['angle_max_deg']:.1f} deg, torque peak {link['torque_peak_N_m']:.3g} N m")
    lines.append("  leaves out: " + "; ".join(r["leaves_out"]))
    return "\n".join(lines)
