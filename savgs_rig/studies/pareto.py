"""Comfort against the link actuator's speed limit on a random road (issue 10, item 6).

For a scenario's white-noise highway (SPEC section 5, eq. 3.66) and configuration, the
best body-acceleration improvement over passive each design reaches with an *ideal*
link actuator whose only limit is its speed (``controller.actuator: ideal`` with
``controller.ideal_speed_limit_rad_s``), from 1 to 1000 rad/s, the tyre deflection not
worse than passive and the link inside the scenario's range:

* **LQR designs, exact statistics** (the continuous loops' stationary covariance,
  ``studies.sweep``: :func:`designs.design_gains`, :func:`judge.design_stats`,
  :func:`judge.judge`): the plant LQR (``lqr``, eq. 2.7-2.11, through the SAVGS block's
  low pass) over a grid of r1, r3 (r2 = 1; the cost is invariant to a common scale) and
  cut-offs, and the filter-aware LQR (``lqr_filter_aware``) over r1, r2, r3, cut-offs
  and its link-stroke and command weights (:data:`FA_STROKE`, :data:`FA_COMMAND`). At
  each limit the best design whose 3-sigma link speed is within it, whose 3-sigma link
  excursion stays inside the range (``judge``: the stationary angle, or the plant LQR's random walk
  with the road height over the scenario's duration) and whose tyre deflection rms is
  not worse than passive. The ideal actuator follows any command, so the linear loop
  is exact (no clip); a design is feasible or not by its statistics.
* **MPC and preview MPC, simulated** (``controller.type: mpc | mpc_preview``, the
  linear model, the exact state, ``on_overrun: count`` so that a run does not depend
  on this machine's speed; the overruns are counted in the table): on seeded
  realisations of the road (``seed``, ``seed + 1``, ...), each against the passive
  run on the same realisation. The MPC clips its link speed command at the limit, so
  the simulated peak is within it by construction; r3 is the smallest found by a
  scan and bisection (:func:`mpc_row`) that keeps the tyre not worse than passive on
  every seed (the bound's rule, per realisation). The soft bounds are off in effect
  (:data:`SOFT_WEIGHT`): on this road the passive tyre already breaks y3_max (SPEC
  section 5), so a soft tyre bound would turn the MPC into a tyre controller.
* **The bound** (``studies.bound``: one QP over the whole realisation, the road known,
  ``qp_model.ideal_link(limit)``, r3 by the bound's own rule: the smallest with the
  tyre not worse than passive) on the same realisations as the MPCs, per seed: the
  upper bound (``bound``: the link's limits relaxed over its range, no design on this
  model beats it; feasible only where its plan keeps the real limits on every seed) and
  the best feasible plan found (``bound_feasible_plan``, the achievable lower end).

Intervals: the simulated rows give the mean over the seeds and the min and max
(not a confidence interval: with 3 seeds a t-interval is 4.3 standard errors wide).

References: SPEC sections 4, 5, 9, 10; thesis eq. 3.64-3.67.
"""

from __future__ import annotations

import math
import time

import numpy as np

from savgs_rig.errors import RunError, UsageError

PARETO = "pareto.json"
PARETO_CSV = "pareto.csv"
PARETO_PNG = "pareto.png"
SCHEMA = "savgs-rig.pareto/2"

#: The speed range [rad/s] (issue 10, item 6).
SPEED_RANGE = (1.0, 1000.0)
#: Exact-statistics limits: log-spaced over :data:`SPEED_RANGE` (plus the actuators').
EXACT_LIMITS = 31
#: The thesis's highway claims [%] body acceleration, no link speed stated (issue 10,
#: item 6, quoting the thesis's chapter 4: C1 +45.57 %, C2 +48.76 %).
THESIS_CLAIMS = {"C1": 45.57, "C2": 48.76}
#: Preview lengths of the preview MPC [s] (issue 10, item 6).
PREVIEWS = (0.1, 0.25, 0.5)
#: MPC horizon [s] (at least the preview): assumption, 0.25 s, the shortest that holds
#: the 0.25 s preview (a 0.5 s preview gets a 0.5 s horizon).
HORIZON_S = 0.25
#: The simulated designs' step: physics, control and QP step [s] (SPEC 9's 4 ms;
#: the road's velocity is held over each step, as the bound's QP sees it).
SIM_STEP_S = 0.004
#: Default simulated run length [s] and number of seeds (assumptions sized to the
#: two-minute budget of one call on this 2-core machine).
SIM_DURATION_S = 1.0
SIM_SEEDS = 3
#: r3 scan of the MPCs [1/m^2] (the bound's decades, SPEC 9: x2^2 ~ 5e-6 m^2 against
#: y1^2 ~ 1e2 (m/s^2)^2 on this road, so r3 ~ 1e7 weighs them alike).
R3_SCAN = (0.0, 1e6, 1e7, 1e8, 1e9)
#: Geometric bisections of the MPCs' r3 (a factor 1.33 at the end of a decade).
R3_BISECTIONS = 3
#: Step up of r3 while another seed's tyre is worse, and how many steps at most.
R3_STEP = 10 ** 0.125
R3_STEPS = 4
#: The first step up from r3 = 0 [1/m^2] (a decade below the scan's first non-zero).
R3_FIRST_STEP = 1e5
#: MPC soft-bound weight (fraction of trace(Q); the schema needs > 0): assumption,
#: small enough that the slack on |x1| <= y2_max, x2 <= y3_max costs nothing here.
SOFT_WEIGHT = 1e-6
#: OSQP tolerance of the MPC (measured: 1e-3 against 1e-5 moved the gain by <= 0.2
#: points on C1 at 6.16 and 1000 rad/s and cut the solve time 2-4x).
MPC_EPS = 1e-3

#: Relative excess of the bound's link speed over its limit taken as within it (the
#: QP's constraint holds to OSQP's tolerance, eps 1e-5 absolute on scaled variables).
BOUND_SPEED_TOL = 1e-3

#: LQR grids: (r1, r2, r3) values and cut-offs [Hz] (assumptions; the issue's point
#: r = (0.0316, 1, 1e6) at 50 Hz lies on the plant-LQR grid).
LQR_R1 = tuple(float(v) for v in np.logspace(-4, 2, 13))
LQR_R3 = tuple(float(v) for v in np.logspace(0, 10, 21))
LQR_CUTOFFS = (1.0, 2.5, 5.0, 10.0, 25.0, 50.0, 100.0)
FA_R1 = tuple(float(v) for v in np.logspace(-6, 0, 7))
FA_R2 = tuple(float(v) for v in np.logspace(0, 8, 5))
FA_R3 = tuple(float(v) for v in np.logspace(2, 10, 9))
FA_CUTOFFS = (2.5, 25.0, 50.0)
#: The filter-aware design's link-stroke [1/rad^2] and command [s^2/rad^2] weights;
#: None: its defaults r2 Gamma^2 and r1 (c_eq Gamma / m_s)^2 (assumption: decades
#: around the shipped highway files' 0.048..0.57 and 9e-6..1.1e-5).
FA_STROKE = (None, 1e-3, 1e-2, 1e-1, 1.0)
FA_COMMAND = (None, 1e-6, 1e-5, 1e-4)

COLUMNS = ("design", "method", "speed_limit_rad_s", "body_acc_pct", "body_acc_pct_min",
           "body_acc_pct_max", "tyre_defl_pct", "tyre_defl_pct_min", "tyre_defl_pct_max",
           "feasible", "link_speed_rad_s", "link_angle_dev_deg", "seeds", "r1", "r2", "r3",
           "cutoff_hz", "link_stroke_weight", "command_weight", "preview_s", "horizon_s",
           "overruns", "fallbacks", "certified", "body_acc_pct_seeds", "tyre_defl_pct_seeds",
           "note")


def actuator_limits() -> dict[str, float]:
    """The real actuators' no-load link speeds [rad/s]: the MG996R at 4.8 V (SPEC
    section 10: 60 deg in 0.17 s) and the DC motors at 12 V, gear ratio 1
    (``hardware.dc_motor``: thesis set 90.05, datasheet set 618.0)."""
    from savgs_rig.hardware.dc_motor import DC_MOTORS, DcMotorServo
    from savgs_rig.hardware.servo import MG996R_4V8

    return {"mg996r": float(MG996R_4V8["no_load_speed"]),
            "dc_thesis": float(DcMotorServo(DC_MOTORS["thesis"]).limits.max_speed),
            "dc_datasheet": float(DcMotorServo(DC_MOTORS["datasheet"]).limits.max_speed)}


def exact_limits(n: int = EXACT_LIMITS) -> np.ndarray:
    """n log-spaced limits over :data:`SPEED_RANGE` and the actuators' own [rad/s]."""
    lo, hi = SPEED_RANGE
    v = np.concatenate([np.logspace(math.log10(lo), math.log10(hi), n),
                        list(actuator_limits().values())])
    return np.unique(v)


def default_sim_limits() -> tuple[float, ...]:
    """The simulated designs' limits: the range's ends, the MG996R's and the thesis DC
    motor's (the datasheet motor's 618 rad/s is left out for time: above about 100
    rad/s the MPCs' link speed no longer reaches the limit, measured on C1 and C2, so
    its row would repeat the 1000 rad/s one)."""
    lim = actuator_limits()
    return tuple(sorted({SPEED_RANGE[0], lim["mg996r"], lim["dc_thesis"], SPEED_RANGE[1]}))


def check_scenario(scn, source: str) -> None:
    """UsageError unless the scenario is a linear-model white-noise highway."""
    if scn.road.type != "highway":
        raise UsageError(f"{source}: road.type: pareto needs 'highway' (the exact statistics "
                         f"are white-noise ones), found {scn.road.type!r}")
    if scn.model != "linear":
        raise UsageError(f"{source}: model: pareto runs the linear model only, found "
                         f"{scn.model!r} (set model=linear)")


# --------------------------------------------------------------------------- exact LQR

def _lqr_designs(ctx, lm, design: str):
    """Every design of ``design``'s grid: weights W (G, 3), cut-offs (G,), Kz, solved,
    and the filter-aware stroke and command weights (G, 2) (NaN: the design's default)."""
    from savgs_rig.studies.sweep.designs import design_gains

    if design == "lqr":
        W = np.array([(r1, 1.0, r3) for r1 in LQR_R1 for r3 in LQR_R3])
        Kz, ok = design_gains(ctx, lm, W, ctx.cutoff_hz, lm.gamma)  # no cut-off in the gain
        nc = len(LQR_CUTOFFS)
        return (np.tile(W, (nc, 1)), np.repeat(LQR_CUTOFFS, W.shape[0]), np.tile(Kz, (nc, 1)),
                np.tile(ok, nc), np.full((nc * W.shape[0], 2), np.nan))
    W = np.array([(r1, r2, r3) for r1 in FA_R1 for r2 in FA_R2 for r3 in FA_R3])
    parts = []
    for qa in FA_STROKE:
        for rv in FA_COMMAND:
            c = type(ctx)(**{**ctx.__dict__, "link_stroke_weight": qa, "command_weight": rv})
            extra = np.tile([np.nan if qa is None else qa, np.nan if rv is None else rv],
                            (W.shape[0], 1))
            parts += [(W, np.full(W.shape[0], fc), *design_gains(c, lm, W, fc, lm.gamma),
                       extra) for fc in FA_CUTOFFS]
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(5))


def exact_designs(scn, design: str) -> dict[str, np.ndarray]:
    """Exact statistics and judgement of every grid design of ``design``
    (``lqr`` or ``lqr_filter_aware``) on ``scn``'s highway.

    Returns arrays (G,): ``W`` (G, 3), ``cutoff_hz``, ``stable``, ``body_acc_pct``,
    ``tyre_defl_pct``, ``link_speed_3sigma`` [rad/s], ``link_angle_3sigma`` [rad],
    ``in_range``, ``tyre_ok``.
    """
    from savgs_rig.model import linear_model as lmod
    from savgs_rig.scenario import with_overrides
    from savgs_rig.studies.sweep.judge import design_stats, judge, passive_stats
    from savgs_rig.studies.sweep.settings import sweep_context

    # The ideal actuator: no speed limit in the judge (the limit is applied per row);
    # the filter-aware design's own default link-stroke and command weights (they scale
    # with r2 and r1), not the scenario's.
    ctx = sweep_context(with_overrides(scn, {"controller.actuator": "ideal",
                                             "controller.type": design,
                                             "controller.link_stroke_weight": None,
                                             "controller.command_weight": None}), design)
    ctx = type(ctx)(**{**ctx.__dict__, "max_speed": math.inf, "max_torque": math.inf})
    lm = lmod.build_linear_model(ctx.cfg, k_eq_form=ctx.scn.k_eq_form)
    W, fc, Kz, solved, fa_w = _lqr_designs(ctx, lm, design)
    st = design_stats(ctx, lm, Kz, solved, fc, lm.gamma)
    passive = passive_stats(ctx, lm)
    jd = judge(ctx, st, passive, None)
    with np.errstate(invalid="ignore"):
        tyre_ok = st["nrms_tyre_defl"] <= passive["nrms_tyre_defl"]
    return {"W": W, "cutoff_hz": fc, "fa_weights": fa_w,
            "stable": np.asarray(st["stable"], dtype=bool),
            "body_acc_pct": jd["pc_body_acc"], "tyre_defl_pct": jd["pc_tyre_defl"],
            "link_speed_3sigma": st["link_speed_peak"],
            "link_angle_3sigma": st["link_angle_3sigma"],
            "in_range": np.asarray(jd["link_in_range"], dtype=bool),
            "tyre_ok": np.asarray(tyre_ok, dtype=bool) & np.asarray(st["stable"], dtype=bool),
            "passive_nrms": passive}


def best_exact(d: dict, limit: float, design: str) -> dict:
    """The best design of ``d`` (:func:`exact_designs`) feasible at ``limit`` [rad/s].

    When none is, the row is infeasible and shows the best design that breaks the
    fewest rules: within the speed and the tyre rule but not the range, else within
    the speed only (its note says which), else no design.
    """
    with np.errstate(invalid="ignore"):
        fast = d["stable"] & (d["link_speed_3sigma"] <= limit)
    ladder = ((fast & d["in_range"] & d["tyre_ok"], "exact statistics"),
              (fast & d["tyre_ok"], "infeasible: the link leaves its range (3 sigma); "
                                    "best within the speed and the tyre rule shown"),
              (fast, "infeasible: tyre worse than passive or link out of range; best "
                     "within the speed shown"))
    row = {"design": design, "method": "exact", "speed_limit_rad_s": float(limit),
           "feasible": bool(ladder[0][0].any()), "seeds": None}
    ok, note = next(((m, n) for m, n in ladder if m.any()), (None, None))
    if ok is None:
        row["note"] = "no stable grid design within the limit"
        return row
    g = int(np.flatnonzero(ok)[np.argmax(d["body_acc_pct"][ok])])
    r1, r2, r3 = (float(v) for v in d["W"][g])
    row.update({"body_acc_pct": float(d["body_acc_pct"][g]),
                "tyre_defl_pct": float(d["tyre_defl_pct"][g]),
                "link_speed_rad_s": float(d["link_speed_3sigma"][g]),
                "link_angle_dev_deg": math.degrees(float(d["link_angle_3sigma"][g])),
                "r1": r1, "r2": r2, "r3": r3, "cutoff_hz": float(d["cutoff_hz"][g]),
                **{k: (None if not np.isfinite(v) else float(v)) for k, v in
                   zip(("link_stroke_weight", "command_weight"), d["fa_weights"][g],
                       strict=True)},
                "note": note + "; link speed and angle are 3 sigma"})
    return row


# --------------------------------------------------------------------------- simulated

def _sim_scenario(scn, seed: int, duration: float, overrides: dict):
    from savgs_rig.scenario import with_overrides

    base = {"duration_s": duration, "timestep_s": SIM_STEP_S,
            "controller.control_dt_s": SIM_STEP_S, "seed": seed,
            "controller.state": "measured", "sensors": "ideal", "controller.estimator": {},
            "controller.actuator": "ideal"}
    return with_overrides(scn, {**base, **overrides})


def _run(scn):
    """(rms block, trace) of a run of ``scn``."""
    from savgs_rig import runner
    from savgs_rig.results import metrics

    _, trace, _ = runner.execute(scn)
    return metrics.rms_block(trace), trace


def _pct(active: float, passive: float) -> float:
    return (1.0 - active / passive) * 100.0


class Realisations:
    """The seeded road realisations of the simulated designs and their passive runs."""

    def __init__(self, scn, seeds: int, duration: float):
        self.scn, self.duration = scn, duration
        self.seeds = [int(scn.seed) + i for i in range(seeds)]
        self.passive = {s: _run(_sim_scenario(scn, s, duration,
                                              {"controller.type": "passive"}))[0]
                        for s in self.seeds}

    def scenario(self, seed: int, overrides: dict):
        return _sim_scenario(self.scn, seed, self.duration, overrides)


def mpc_overrides(limit: float, r3: float, preview: float | None) -> dict:
    """Scenario fields of an MPC (``preview`` None) or preview MPC at ``limit``."""
    horizon = max(HORIZON_S, preview or 0.0)
    ov = {"controller.type": "mpc" if preview is None else "mpc_preview",
          "controller.ideal_speed_limit_rad_s": float(limit),
          "controller.weights": {"r1": 1.0, "r2": 0.0, "r3": float(r3)},
          "controller.mpc": {"horizon_s": horizon, "on_overrun": "count",
                             "max_fallback_share": 1.0, "soft_weight": SOFT_WEIGHT,
                             "eps": MPC_EPS}}
    if preview is not None:
        ov["controller.preview_s"] = float(preview)
    return ov


def _mpc_seed(real: Realisations, seed: int, ov: dict, limit: float) -> dict:
    rms, tr = _run(real.scenario(seed, ov))
    p = real.passive[seed]
    d = tr.diagnostics.get("mpc") or {}
    from savgs_rig import runner

    lo, hi = (math.radians(v) for v in real.scn.controller.link_range_deg)
    ang = np.asarray(tr.link_angle, dtype=float)
    nominal = runner.configuration_for(real.scn).nominal_link   # vehicle.geometry's
    return {"body_acc_pct": _pct(rms.body_acc, p.body_acc),
            "tyre_defl_pct": _pct(rms.tyre_defl, p.tyre_defl),
            "speed_peak": float(np.max(np.abs(tr.link_speed))),
            "angle_dev": float(np.max(np.abs(ang - nominal))),
            "in_range": bool(ang.min() >= lo - 1e-9 and ang.max() <= hi + 1e-9),
            "overruns": int(d.get("overruns") or 0),
            "fallbacks": int(sum((d.get("fallbacks") or {}).values()))}


def _aggregate(row: dict, per_seed: list[dict], limit: float, tol: float = 1e-9) -> dict:
    acc = np.array([r["body_acc_pct"] for r in per_seed])
    tyre = np.array([r["tyre_defl_pct"] for r in per_seed])
    speed = max(r["speed_peak"] for r in per_seed)
    in_range = all(r["in_range"] for r in per_seed)
    row.update({"body_acc_pct": float(acc.mean()), "body_acc_pct_min": float(acc.min()),
                "body_acc_pct_max": float(acc.max()), "tyre_defl_pct": float(tyre.mean()),
                "tyre_defl_pct_min": float(tyre.min()), "tyre_defl_pct_max": float(tyre.max()),
                "link_speed_rad_s": speed,
                "link_angle_dev_deg": math.degrees(max(r["angle_dev"] for r in per_seed)),
                "seeds": len(per_seed),
                "body_acc_pct_seeds": acc.tolist(), "tyre_defl_pct_seeds": tyre.tolist(),
                "feasible": bool(speed <= limit * (1 + tol) and in_range
                                 and tyre.min() >= 0.0)})
    return row


def mpc_row(real: Realisations, limit: float, preview: float | None,
            bracket: tuple[float, float] | None = None) -> tuple[dict, tuple | None]:
    """The MPC (``preview`` None) or preview MPC at ``limit`` [rad/s], and its r3 bracket.

    r3, as ``bound.choose_r3`` chooses the bound's, with the tyre not worse than passive
    on *every* seed (the bound's rule holds per realisation): on the first seed, the
    first of :data:`R3_SCAN` that keeps the tyre not worse, refined by
    :data:`R3_BISECTIONS` geometric bisections towards the last one that did not; then
    the other seeds at that r3, stepping r3 up by :data:`R3_STEP` (at most
    :data:`R3_STEPS` times) while a seed's tyre is worse. ``bracket`` (the previous,
    lower limit's (worse, not worse) pair) is tried first: if its upper end passes
    and its lower end does not, no scan is needed (measured on C1 and C2: the r3 the
    tyre needs grows with the speed the link may use). Returns the row and the bracket
    found (None without one).
    """
    design = "mpc" if preview is None else f"mpc_preview_{preview:g}s"
    seed0 = real.seeds[0]
    first: dict[float, dict] = {}

    def ok0(r3: float) -> bool:
        if r3 not in first:
            first[r3] = _mpc_seed(real, seed0, mpc_overrides(limit, r3, preview), limit)
        return first[r3]["tyre_defl_pct"] >= 0.0

    lo = hi = None
    if bracket is not None and ok0(bracket[1]) and not ok0(bracket[0]):
        lo, hi = bracket
    else:
        prev = None
        for r3 in R3_SCAN:
            if ok0(r3):
                hi = r3
                break
            prev = r3
        if hi is not None and prev is not None:
            lo = prev
            for _ in range(R3_BISECTIONS):
                mid = math.sqrt(max(lo, hi * 1e-2) * hi)   # lo = 0: a decade below hi
                if ok0(mid):
                    hi = mid
                else:
                    lo = mid
    ov = mpc_overrides(limit, 0.0, preview)
    row = {"design": design, "method": "simulated", "speed_limit_rad_s": float(limit),
           "r1": 1.0, "r2": 0.0, "preview_s": preview,
           "horizon_s": ov["controller.mpc"]["horizon_s"]}
    row["note"] = (f"simulated, {real.duration:g} s x {len(real.seeds)} seeds (mean, min, "
                   f"max); link speed and angle are peaks; r3 tried on seed {seed0}: "
                   + ", ".join(f"{v:.3g}" for v in first))
    if hi is None:   # no r3 of the scan keeps the first seed's tyre not worse
        r3 = max(first)
        r = first[r3]
        row.update({"r3": r3, "body_acc_pct": r["body_acc_pct"],
                    "tyre_defl_pct": r["tyre_defl_pct"], "seeds": 1, "feasible": False,
                    "overruns": r["overruns"], "fallbacks": r["fallbacks"]})
        row["note"] += f"; no r3 keeps the tyre not worse than passive on seed {seed0}"
        return row, None
    r3 = hi
    for step in range(R3_STEPS + 1):
        per_seed = [first[r3] if r3 in first else
                    _mpc_seed(real, seed0, mpc_overrides(limit, r3, preview), limit)]
        per_seed += [_mpc_seed(real, s, mpc_overrides(limit, r3, preview), limit)
                     for s in real.seeds[1:]]
        if min(r["tyre_defl_pct"] for r in per_seed) >= 0.0 or step == R3_STEPS:
            break
        r3 = r3 * R3_STEP if r3 > 0 else R3_FIRST_STEP
    row.update({"r3": r3, "overruns": sum(r["overruns"] for r in per_seed),
                "fallbacks": sum(r["fallbacks"] for r in per_seed)})
    row = _aggregate(row, per_seed, limit)
    if not row["feasible"]:
        row["note"] += (f"; at the last r3 tried a seed's tyre is still worse than passive "
                        f"({R3_STEPS} steps of x{R3_STEP:.3g} above seed {seed0}'s choice)")
        return row, None
    return row, (None if lo is None else (lo, r3))


def bound_rows(real: Realisations, limit: float) -> tuple[dict, dict]:
    """The offline bound at ``limit`` on each realisation (``studies.bound``): the upper
    bound (design ``bound``: the link's limits relaxed over its range, so no design on
    this model does better; ``feasible`` only where its plan keeps the real limits on
    every seed, i.e. certified) and the best feasible plan found (design
    ``bound_feasible_plan``: the achievable lower end, at the upper bound's r3 per seed,
    so its tyre may be worse than passive and the row then infeasible)."""
    from savgs_rig import runner
    from savgs_rig.control.qp_model import ideal_link
    from savgs_rig.studies.bound import BoundProblem, choose_r3, tyre_rule_bound

    rng = tuple(math.radians(v) for v in real.scn.controller.link_range_deg)
    upper, lower, r3s, status, certified = [], [], [], [], []

    def seed_row(imp, link):
        return {"body_acc_pct": imp["body_acc"], "tyre_defl_pct": imp["tyre_defl"],
                "speed_peak": link["speed_peak_rad_s"],
                "angle_dev": math.radians(link["angle_peak_from_nominal_deg"]),
                "in_range": bool(math.radians(link["angle_min_deg"]) >= rng[0] - 1e-6
                                 and math.radians(link["angle_max_deg"]) <= rng[1] + 1e-6)}

    for s in real.seeds:
        scn = real.scenario(s, {"controller.type": "passive"})
        prob = BoundProblem(runner.configuration_for(scn), runner.road_for(scn),
                            duration=real.duration, step=SIM_STEP_S, k_eq_form=scn.k_eq_form,
                            actuator=ideal_link(limit), link_range=rng)
        try:
            best, tried = choose_r3(prob)
        except RunError as exc:
            status.append(str(exc))
            continue
        full = prob.solve(best["r3"], feasible=True)
        if not full["ok"]:
            status.append(full["status"])
            continue
        # the body acceleration no plan with the tyre not worse than passive beats (weak
        # duality, the least over the r3 tried: bound.tyre_rule_bound), the tyre the plan's
        upper.append(seed_row({**full["improvement_pct"],
                               "body_acc": tyre_rule_bound(tried + [full])}, full["link"]))
        fp = full["feasible_plan"]
        if fp["ok"]:
            lower.append(seed_row(fp["improvement_pct"], fp["link"]))
        r3s.append(full["r3"])
        certified.append(bool(full["certified"]))
        status.append(full["status"] if fp["ok"] else f"feasible plan: {fp['status']}")
    common = {"method": "offline QP", "speed_limit_rad_s": float(limit),
              "r1": 1.0, "r2": 0.0, "r3": max(r3s) if r3s else None}
    seeds_note = (f"one QP over each {real.duration:g} s realisation, the road known "
                  f"(studies.bound); r3 per seed by the bound's rule on the upper bound: "
                  + ", ".join(f"{v:g}" for v in r3s) + "; OSQP: "
                  + ", ".join(sorted(set(status))))
    cert = (f"certified on {sum(certified)} of {len(certified)} seeds (the upper bound's "
            f"plan keeps the link's limits at its own angles)")
    row_u = {"design": "bound", **common, "certified": bool(certified) and all(certified),
             "note": ("the upper bound: the link's limits relaxed to their loosest over its "
                      "range, the body acceleration that no plan with the tyre not worse "
                      "than passive beats (weak duality, the least over the seed's r3 scan), the "
                      "tyre its "
                      "plan's (not a design; feasible only where certified on every seed); "
                      + cert + "; " + seeds_note)}
    row_l = {"design": "bound_feasible_plan", **common,
             "note": ("the best feasible plan found (the upper bound's plan where certified, "
                      "else the Gamma(alpha) iteration from it, BoundProblem.solve; the upper "
                      "bound's r3); "
                      + cert + "; " + seeds_note)}
    out = []
    for row, per_seed in ((row_u, upper), (row_l, lower)):
        if len(per_seed) < len(real.seeds):
            row.update({"feasible": False, "seeds": len(per_seed)})
            out.append(row)
        else:
            # The QP's speed bound holds to OSQP's tolerance (a 5e-6 relative excess
            # measured); the upper bound's plan may exceed the real limit by far.
            out.append(_aggregate(row, per_seed, limit, BOUND_SPEED_TOL))
    return out[0], out[1]


# --------------------------------------------------------------------------- the study

def run_pareto(scn, *, scenario_path: str, seeds: int = SIM_SEEDS,
               duration: float = SIM_DURATION_S, sim_limits=None,
               exact_n: int = EXACT_LIMITS, progress=None) -> dict:
    """pareto.json's content (its ``rows`` are pareto.csv's) for a validated scenario.

    Parameters
    ----------
    scn : Scenario  A linear-model highway (:func:`check_scenario`).
    scenario_path : str
    seeds : int  Realisations of the simulated designs (>= 1).
    duration : float  Their run length [s].
    sim_limits : sequence of float, optional  Their speed limits [rad/s] (default
        :func:`default_sim_limits`); empty: no simulated design and no bound.
    exact_n : int  Log-spaced limits of the exact LQR rows.
    progress : callable(str), optional
    """
    say = progress or (lambda _m: None)
    t0 = time.perf_counter()
    sim_limits = default_sim_limits() if sim_limits is None else tuple(sim_limits)
    rows: list[dict] = []
    timing: dict[str, float] = {}
    exact_grid = exact_limits(exact_n)
    for design in ("lqr", "lqr_filter_aware"):
        t = time.perf_counter()
        d = exact_designs(scn, design)
        rows += [best_exact(d, lim, design) for lim in exact_grid]
        timing[design] = time.perf_counter() - t
        say(f"{design}: {d['W'].shape[0]} designs, exact statistics, "
            f"{timing[design]:.1f} s")
    if sim_limits:
        t = time.perf_counter()
        real = Realisations(scn, seeds, duration)
        shared: dict[float, tuple] = {}   # a preview MPC's r3 bracket per limit
        for preview in (None, *PREVIEWS):
            t1 = time.perf_counter()
            bracket = None
            for lim in sim_limits:
                # the previous preview's bracket at this limit (the previews differ little
                # in the tyre's need of r3), else this design's at the previous limit
                start = shared.get(lim) if preview is not None else None
                row, bracket = mpc_row(real, lim, preview, start or bracket)
                if preview is not None and bracket is not None:
                    shared[lim] = bracket
                rows.append(row)
            name = rows[-1]["design"]
            timing[name] = time.perf_counter() - t1
            say(f"{name}: {len(sim_limits)} limits x {seeds} seeds, {timing[name]:.1f} s")
        t1 = time.perf_counter()
        rows += [row for lim in sim_limits for row in bound_rows(real, lim)]
        timing["bound"] = time.perf_counter() - t1
        say(f"bound: {len(sim_limits)} limits x {seeds} seeds, {timing['bound']:.1f} s")
        timing["simulated"] = time.perf_counter() - t
    from savgs_rig.runner import vehicle_overrides_record

    cfg_name = scn.base_configuration.name
    limits = actuator_limits()
    result = {
        "schema": SCHEMA,
        "scenario": {"name": scn.name, "path": scenario_path},
        "configuration": cfg_name,
        "vehicle_overrides": vehicle_overrides_record(scn),
        "road": scn.road.model_dump(mode="json"),
        "link_range_deg": list(scn.controller.link_range_deg),
        "actuator": "ideal link with a speed limit (controller.ideal_speed_limit_rad_s)",
        "actuator_limits_rad_s": limits,
        "thesis_claim_body_acc_pct": THESIS_CLAIMS.get(cfg_name),
        "thesis_claims_source": "issue 10 item 6, quoting the thesis's chapter 4 highway "
                                "results (C1 +45.57 %, C2 +48.76 %; no link speed given)",
        "feasible_rule": "3-sigma link speed (exact) or simulated peak within the limit; "
                         "link inside link_range_deg (exact: 3 sigma, the plant LQR's "
                         "random walk over duration_s); tyre deflection rms not worse than "
                         "passive (simulated: on every seed)",
        "simulated": {"seeds": [int(scn.seed) + i for i in range(seeds)] if sim_limits
                      else [], "duration_s": duration, "step_s": SIM_STEP_S,
                      "speed_limits_rad_s": list(sim_limits), "horizon_s": HORIZON_S,
                      "previews_s": list(PREVIEWS), "r3_scan": list(R3_SCAN),
                      "mpc_eps": MPC_EPS, "soft_weight": SOFT_WEIGHT,
                      "interval": "mean over the seeds, min and max"},
        "grids": {"lqr": {"r1": [min(LQR_R1), max(LQR_R1), len(LQR_R1)], "r2": 1.0,
                          "r3": [min(LQR_R3), max(LQR_R3), len(LQR_R3)],
                          "cutoff_hz": list(LQR_CUTOFFS)},
                  "lqr_filter_aware": {"r1": list(FA_R1), "r2": list(FA_R2),
                                       "r3": list(FA_R3), "cutoff_hz": list(FA_CUTOFFS),
                                       "link_stroke_weight": list(FA_STROKE),
                                       "command_weight": list(FA_COMMAND),
                                       "none_means": "the design's default"}},
        "scenario_fields_used": ["configuration", "road", "duration_s (exact: the plant "
                                 "LQR's link walk)", "seed (the first realisation)",
                                 "k_eq_form", "controller.link_range_deg",
                                 "controller.regularisation (plant LQR)"],
        "scenario_fields_replaced": "the controller design, weights, cut-off, actuator, "
                                    "state and sensors (each row's own); timestep_s and "
                                    "duration_s of the simulated runs (simulated block)",
        "best_within": best_within(rows, limits),
        "thesis_claim_reached": (None if cfg_name not in THESIS_CLAIMS
                                 else claim_speed(rows, THESIS_CLAIMS[cfg_name])),
        "thesis_claim_reached_causal": (
            None if cfg_name not in THESIS_CLAIMS
            else claim_speed([r for r in rows if r["method"] != "offline QP"],
                             THESIS_CLAIMS[cfg_name])),
        "columns": list(COLUMNS),
        "rows": rows,
        "wall_s": timing,
        "total_wall_s": time.perf_counter() - t0,
    }
    return result


def best_within(rows: list[dict], limits: dict[str, float]) -> dict:
    """Per actuator and design: the best feasible body-acceleration gain at a limit at
    or below the actuator's [%] (None when no feasible row)."""
    out: dict = {}
    for act, lim in limits.items():
        out[act] = {}
        for r in rows:
            if not r.get("feasible") or r["speed_limit_rad_s"] > lim * (1 + 1e-9):
                continue
            cur = out[act].get(r["design"])
            if cur is None or r["body_acc_pct"] > cur["body_acc_pct"]:
                out[act][r["design"]] = {k: r.get(k) for k in (
                    "speed_limit_rad_s", "body_acc_pct", "body_acc_pct_min",
                    "body_acc_pct_max", "tyre_defl_pct", "link_speed_rad_s")}
    return out


def claim_speed(rows: list[dict], claim: float) -> dict | None:
    """The smallest limit at which a feasible row reaches ``claim`` [%] (its design and
    limit), or None."""
    hit = [r for r in rows if r.get("feasible") and r["body_acc_pct"] >= claim]
    if not hit:
        return None
    r = min(hit, key=lambda r: r["speed_limit_rad_s"])
    return {"design": r["design"], "speed_limit_rad_s": r["speed_limit_rad_s"],
            "link_speed_rad_s": r.get("link_speed_rad_s")}


def format_pareto(r: dict) -> str:
    """A short table: the best gain inside each actuator's limit per design."""
    lines = [f"{r['scenario']['name']}: comfort against the link's speed limit, "
             f"{r['configuration']}, linear model, ideal link"]
    for act, lim in r["actuator_limits_rad_s"].items():
        best = r["best_within"][act]
        cells = ", ".join(f"{d} {b['body_acc_pct']:+.1f} %" for d, b in best.items()) or "none"
        lines.append(f"  within {act} ({lim:.4g} rad/s): {cells}")
    claim = r.get("thesis_claim_body_acc_pct")
    if claim is not None:
        c = r.get("thesis_claim_reached")
        where = "not reached by a feasible design" if c is None else \
            f"first reached by {c['design']} at {c['speed_limit_rad_s']:.3g} rad/s"
        lines.append(f"  thesis claim {claim:+.2f} %: {where}")
        c = r.get("thesis_claim_reached_causal")
        lines.append("  by a causal design: " + ("not reached" if c is None else
                     f"{c['design']} at {c['speed_limit_rad_s']:.3g} rad/s"))
    lines.append(f"  {r['total_wall_s']:.1f} s")
    return "\n".join(lines)
