"""Reproducible weight searches behind the shipped active scenarios (issue 4).

Every weight a scenario in ``scenarios/`` ships comes from a function here, so
that it can be rerun and checked (the YAML header names the call):

- :func:`tune_bump` -- the bump study (thesis section 4, f_c 0.7 Hz, the link
  servo): a grid over the design's weights, each point simulated **in the time
  domain** through the real SAVGS block and actuator model (the same
  :func:`savgs_rig.runner.execute` path as ``savgs-rig run``) on the linear
  model, judged against the passive run, then the best few re-run on the MuJoCo
  rig and the best one that passes there is the choice.
- :func:`tune_highway` -- the linear highway study (exact statistics from the
  Lyapunov equation for a grid of filter-aware designs, then the most
  comfortable designs re-run in the time domain; the choice is the design whose
  time-domain result is close to its exact one with the commanded link angle
  mostly inside its range).

Why the time domain for the bump. The exact linear loop (constant Gamma, no
limits) ranks the designs differently from the rig: the SAVGS block limits the
link speed command d alpha*/dt to the servo's no-load speed, and for the
designs that buy the most comfort through a 0.7 Hz filter this limit is active
for much of the bump (the filter passes about 1/8 of a 2 Hz command, so
alpha* swings far and fast). Linear-model time-domain runs agree with the rig
within about half a point of comfort improvement (measured,
``notes/active-results.md``), so they are the search's model; the rig decides
among the finalists.

What "feasible" means (:class:`Requirements`): the travel the scenario's
requirement names (``strut_defl``, the thesis's suspension deflection
y2 = z_a - z_u of eq. 3.1, by default; or ``susp_defl``, the body-to-wheel
travel z_s - z_u) and the tyre deflection with rms not worse than passive's;
the link inside its range and the actuator's speed and torque limits over the
whole run; and the loop settled: at the end of the run the link is back within
``max_final_offset_rad`` of nominal, and in the last ``tail_s`` seconds the
link speed command is never at its limit (a saturated high-gain loop that
chatters in a limit cycle would otherwise pass) and the body acceleration rms
is below ``max_tail_acc_ratio`` of the passive run's whole-run rms.

Run from a shell (minutes; the results go to JSON for the report)::

    python -m savgs_rig.studies.tuning bump scenarios/bump-c1.yaml --out notes/tuning/bump-c1.json
    python -m savgs_rig.studies.tuning highway scenarios/highway-c1.yaml --out ...
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from savgs_rig import runner
from savgs_rig.errors import TuningError
from savgs_rig.results import metrics
from savgs_rig.results.outputs import jsonable, write_json_atomic
from savgs_rig.results.summary import to_dict
from savgs_rig.scenario import Scenario, load_scenario, refuse_comfort_scale, with_overrides

#: Coarse grid of the bump search for the filter-aware design (r2 = 1 as in the
#: thesis's multibody carpet; r1 inside the thesis's 1e-10..1e-3). Values are
#: decades; the refinement adds quarter decades around the best point.
BUMP_GRID_FILTER_AWARE = {
    "controller.weights.r1": (1e-10, 1e-8, 1e-6),
    "controller.weights.r3": tuple(10.0 ** k for k in range(-2, 5)),
    "controller.link_stroke_weight": tuple(10.0 ** k for k in range(-11, -5)),
    "controller.command_weight": tuple(10.0 ** k for k in range(-16, -11)),
}

#: The thesis's own multibody carpet for its plant LQR: r2 = 1, r1 1e-10..1e-3,
#: r3 10..1e6 (SPEC section 7), half decades.
BUMP_GRID_PLANT = {
    "controller.weights.r1": tuple(10.0 ** (k / 2) for k in range(-20, -5)),
    "controller.weights.r3": tuple(10.0 ** (k / 2) for k in range(2, 13)),
}

#: Axes refined around the best coarse point, and the refinement's half-width
#: and step in decades.
REFINE_AXES_FILTER_AWARE = ("controller.weights.r3", "controller.link_stroke_weight",
                            "controller.command_weight")
REFINE_AXES_PLANT = ("controller.weights.r1", "controller.weights.r3")
REFINE_SPAN, REFINE_STEP = 0.5, 0.25


@dataclass(frozen=True)
class Requirements:
    """What a design must satisfy to be a candidate (module notes).

    Attributes
    ----------
    travel : {"strut_defl", "susp_defl"}
        Travel whose rms must not exceed passive's.
    tail_s : float
        Length of the end window for the settling checks [s].
    max_final_offset_rad : float
        Largest link offset from nominal at the end of the run [rad].
    max_tail_acc_ratio : float
        Largest body-acceleration rms in the end window, relative to the passive
        run's whole-run rms [-].
    """

    travel: str = "strut_defl"
    tail_s: float = 2.0
    max_final_offset_rad: float = math.radians(1.0)
    max_tail_acc_ratio: float = 0.02


def run_metrics(scn: Scenario, tail_s: float = 2.0) -> dict:
    """Simulate ``scn`` on its own model and return the numbers a search judges.

    Returns
    -------
    dict
        ``rms`` (summary keys), ``peak`` (body_acc, susp_defl, strut_defl,
        tyre_defl), ``link`` (the summary's link block, None when passive),
        ``final_link_offset_rad``, ``tail_body_acc_rms``, ``tail_link_speed_rms``,
        ``tail_command_at_limit`` (fraction of the end window's control steps
        whose link speed command sat at the block's limit), ``command_at_limit``
        (whole run), ``command_range_rad`` (alpha* extremes), ``command_clamped_s``
        (time alpha* sat on the range ends), ``wall_s``; ``error`` instead when
        the run failed.
    """
    t0 = time.perf_counter()
    try:
        setup, trace, _ = runner.execute(scn)
    except (runner.RunError, ValueError, ArithmeticError) as exc:
        return {"error": f"{type(exc).__name__}: {exc}"}
    out = {
        "rms": to_dict(metrics.rms_block(trace)),
        "peak": {k: float(np.max(np.abs(getattr(trace, k))))
                 for k in ("body_acc", "susp_defl", "strut_defl", "tyre_defl")},
        "link": trace.diagnostics.get("link"),
        "tyre_liftoff_s": metrics.liftoff_s(trace),
        "end_stop_s": _end_stop_s(trace),
    }
    tail = trace.t >= trace.t[-1] - tail_s
    out["tail_body_acc_rms"] = metrics.rms(trace.body_acc[tail])
    if trace.link_angle is not None and not setup.passive:
        c = scn.controller
        nominal = setup.cfg.nominal_link
        out["final_link_offset_rad"] = float(trace.link_angle[-1] - nominal)
        out["tail_link_speed_rms"] = metrics.rms(trace.link_speed[tail])
        cmd = np.asarray(trace.link_angle_cmd, float)
        dt = float(trace.t[1] - trace.t[0])
        rate = np.abs(np.diff(cmd)) / dt
        lim = _command_speed_limit(scn)
        at = rate >= 0.999 * lim if lim is not None else np.zeros(rate.size, bool)
        out["command_at_limit"] = float(np.mean(at))
        out["tail_command_at_limit"] = float(np.mean(at[tail[1:]]))
        lo, hi = (math.radians(v) for v in c.link_range_deg)
        out["command_range_rad"] = [float(cmd.min()), float(cmd.max())]
        out["command_clamped_s"] = float(np.sum((cmd <= lo + 1e-9) | (cmd >= hi - 1e-9)) * dt)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _end_stop_s(trace) -> float | None:
    """Time at either end stop [s] (strut or arm; None where the model cannot tell)."""
    if trace.strut_stop is None or trace.arm_stop is None:
        return None
    return metrics.time_where(np.asarray(trace.strut_stop) | np.asarray(trace.arm_stop),
                              trace.t)


def _command_speed_limit(scn: Scenario) -> float | None:
    # The block's link speed command limit (link_drive: the actuator's no-load speed,
    # at the scenario's servo supply).
    actuator = scn.controller.actuator
    if actuator == "ideal":
        return None
    from savgs_rig.control.link_drive import make_actuator

    return make_actuator(actuator, math.pi / 2, (0.0, math.pi),
                         runner.servo_parameters(scn)).limits.max_speed


def judge(m: dict, passive: dict, req: Requirements) -> tuple[bool, list[str], dict]:
    """Feasibility of one run against its passive reference.

    Returns (feasible, reasons it is not, improvement_pct).
    """
    if "error" in m:
        return False, [m["error"]], {}
    imp = {k: metrics.improvement_pct(m["rms"][k], passive["rms"][k])
           for k in ("body_acc", "susp_defl", "strut_defl", "tyre_defl")}
    why = []
    if m["rms"][req.travel] > passive["rms"][req.travel]:
        why.append(f"{req.travel} rms worse than passive ({imp[req.travel]:.1f} %)")
    if m["rms"]["tyre_defl"] > passive["rms"]["tyre_defl"]:
        why.append(f"tyre_defl rms worse than passive ({imp['tyre_defl']:.1f} %)")
    link = m.get("link") or {}
    if not link.get("within_limits", False):
        why.append("link left its limits: " + ", ".join(link.get("limits_broken", ["?"])))
    if abs(m.get("final_link_offset_rad", 0.0)) > req.max_final_offset_rad:
        why.append(f"link not back at nominal ({math.degrees(m['final_link_offset_rad']):.2f}"
                   f" deg at the end)")
    if m.get("tail_command_at_limit", 0.0) > 0.0:
        why.append("link speed command at its limit in the end window (limit cycle)")
    if m["tail_body_acc_rms"] > req.max_tail_acc_ratio * passive["rms"]["body_acc"]:
        why.append(f"body still accelerating in the end window ({m['tail_body_acc_rms']:.3g}"
                   f" m/s^2 rms)")
    return not why, why, imp


@dataclass
class Candidate:
    """One design of a search with its result."""

    overrides: dict
    model: str
    metrics: dict
    feasible: bool
    reasons: list[str]
    improvement_pct: dict

    @property
    def score(self) -> float:
        v = self.improvement_pct.get("body_acc")
        return -math.inf if v is None or not self.feasible else float(v)


def _evaluate_one(args):
    scn, overrides, tail_s = args
    return run_metrics(with_overrides(scn, overrides), tail_s)


def evaluate(scn: Scenario, points: list[dict], passive: dict, req: Requirements,
             processes: int = 1) -> list[Candidate]:
    """Run every override set in ``points`` on ``scn`` and judge it.

    Parameters
    ----------
    processes : int
        Worker processes (1: in this process). Results do not depend on it.
    """
    jobs = [(scn, p, req.tail_s) for p in points]
    if processes > 1 and len(jobs) > 1:
        import multiprocessing as mp

        # fork: the workers inherit the imported modules (and need no __main__ guard).
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("fork" if "fork" in methods else "spawn")
        with ctx.Pool(processes) as pool:
            results = pool.map(_evaluate_one, jobs, chunksize=max(1, len(jobs) // (8 * processes)))
    else:
        results = [_evaluate_one(j) for j in jobs]
    out = []
    for p, m in zip(points, results, strict=True):
        ok, why, imp = judge(m, passive, req)
        out.append(Candidate(overrides=dict(p), model=scn.model, metrics=m, feasible=ok,
                             reasons=why, improvement_pct=imp))
    return out


def grid_points(grid: dict) -> list[dict]:
    """All combinations of a {dotted key: values} grid, in a fixed order."""
    keys = list(grid)
    for k in keys:
        if len(grid[k]) == 0:
            raise TuningError(f"grid axis {k} is empty")
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(grid[k] for k in keys))]


def refine_points(best: dict, axes, span: float = REFINE_SPAN,
                  step: float = REFINE_STEP) -> list[dict]:
    """Log-spaced points around ``best`` on ``axes`` (+-``span`` decades, ``step``)."""
    n = int(round(span / step))
    offsets = [10.0 ** (k * step) for k in range(-n, n + 1)]
    grid = {k: (tuple(_round_sig(best[k] * f) for f in offsets) if k in axes else (best[k],))
            for k in best}
    return grid_points(grid)


def _round_sig(v: float, digits: int = 3) -> float:
    # Grid values written to YAML: three significant digits are plenty for weights.
    return float(f"{v:.{digits}g}")


def passive_reference(scn: Scenario, tail_s: float = 2.0) -> dict:
    """The passive run of ``scn`` (same road, model and start)."""
    m = run_metrics(with_overrides(scn, {"controller.type": "passive"}), tail_s)
    if "error" in m:
        raise TuningError(f"passive reference failed: {m['error']}")
    return m


@dataclass
class TuningResult:
    """Outcome of :func:`tune_bump` or :func:`tune_highway`.

    Attributes
    ----------
    scenario : str
        Scenario name.
    base_overrides : dict
        Fields the search fixed (configuration, range, actuator, controller type).
    choice : dict or None
        The overrides to ship (None if nothing was feasible).
    chosen : dict or None
        The choice's numbers on each model searched.
    candidates : list of dict
        Every evaluated point (overrides, model, improvement, feasible, reasons,
        key metrics), in evaluation order.
    passive : dict
        Passive references per model.
    requirements : dict
    wall_s : float
    """

    scenario: str
    base_overrides: dict
    choice: dict | None
    chosen: dict | None
    candidates: list[dict]
    passive: dict
    requirements: dict
    wall_s: float
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict:
        return jsonable(asdict(self))


def _row(c: Candidate) -> dict:
    m = c.metrics
    link = m.get("link") or {}
    return {"overrides": c.overrides, "model": c.model, "feasible": c.feasible,
            "reasons": c.reasons, "improvement_pct": c.improvement_pct,
            "rms": m.get("rms"), "peak": m.get("peak"),
            "link_speed_peak_rad_per_s": link.get("speed_peak_rad_per_s"),
            "link_torque_peak_N_m": link.get("torque_peak_N_m"),
            "link_angle_range_rad": [link.get("angle_min_rad"), link.get("angle_max_rad")],
            "command_range_rad": m.get("command_range_rad"),
            "command_at_limit": m.get("command_at_limit"),
            "final_link_offset_rad": m.get("final_link_offset_rad"),
            "tail_body_acc_rms": m.get("tail_body_acc_rms"), "error": m.get("error")}


def _verify(scn, ranked: list, rows: list, passive: dict, req: Requirements,
            verify_model: str | None, verify_top: int, say):
    """Re-run the best linear-model candidates on ``verify_model`` and pick the best
    that passes there (None: the linear ranking decides). Adds the verification rows to
    ``rows`` and the verification's passive reference to ``passive``.

    Returns (choice overrides or None, chosen rows or None, notes).
    """
    if not ranked:
        return None, None, []
    if not verify_model:
        return ranked[0].overrides, {"linear": _row(ranked[0])}, []
    vscn = with_overrides(scn, {"model": verify_model})
    passive[verify_model] = passive_reference(vscn, req.tail_s)
    finalists = ranked[:verify_top]
    say(f"verification: {len(finalists)} runs on the {verify_model} model")
    checked = evaluate(vscn, [c.overrides for c in finalists], passive[verify_model], req,
                       processes=1)
    rows += [_row(c) for c in checked]
    v, lin = sorted(zip(checked, finalists, strict=True), key=lambda p: -p[0].score)[0]
    if not v.feasible:
        return None, None, [f"none of the {len(finalists)} finalists passed on {verify_model}"]
    return v.overrides, {"linear": _row(lin), verify_model: _row(v)}, []


def tune_bump(scenario_path: str | Path, *, overrides: list[str] | None = None,
              design: str = "lqr_filter_aware", requirements: Requirements | None = None,
              grid: dict | None = None, refine: bool = True, verify_top: int = 6,
              verify_model: str | None = "multibody", processes: int = 2,
              progress=None) -> TuningResult:
    """Search the bump scenario's weights (module notes).

    Parameters
    ----------
    scenario_path : str or Path
        Scenario file (the bump, its road, duration, range, actuator, cut-off).
    overrides : list of str, optional
        ``--set``-style overrides applied first (for example
        ``["configuration=C2", "controller.link_range_deg=[0,180]"]``).
    design : {"lqr_filter_aware", "lqr"}
        The filter-aware design (grid over r1, r3, q_alpha, r_v) or the thesis's
        plant LQR (grid over r1, r3 at r2 = 1, the thesis's ranges).
    requirements : Requirements, optional
    grid : dict, optional
        Coarse grid {dotted key: values}; default ``BUMP_GRID_FILTER_AWARE`` or
        ``BUMP_GRID_PLANT``.
    refine : bool
        Refine around the best coarse point (quarter decades, +-0.5 decade).
    verify_top : int
        Number of the best linear-model candidates re-run on ``verify_model``.
    verify_model : str or None
        Model deciding among the finalists (None: the linear result decides).
    processes : int
        Worker processes for the linear-model grid.
    progress : callable(str), optional
        Called with one line per stage.

    Returns
    -------
    TuningResult
    """
    t0 = time.perf_counter()
    req = requirements or Requirements()
    say = progress or (lambda s: None)
    scn, _, _ = load_scenario(scenario_path, list(overrides or []) + ["model=linear"])
    refuse_comfort_scale(scn, scenario_path, "tuning")
    if scn.road.type != "bump":
        raise TuningError(f"tune_bump needs a bump scenario; {scenario_path} has road "
                          f"{scn.road.type}")
    scn = with_overrides(scn, {"controller.type": design, "controller.weights.r2": 1.0})
    grid = dict(grid or (BUMP_GRID_FILTER_AWARE if design == "lqr_filter_aware"
                         else BUMP_GRID_PLANT))
    axes = REFINE_AXES_FILTER_AWARE if design == "lqr_filter_aware" else REFINE_AXES_PLANT
    passive = {"linear": passive_reference(scn, req.tail_s)}
    points = grid_points(grid)
    say(f"coarse grid: {len(points)} linear-model runs")
    cands = evaluate(scn, points, passive["linear"], req, processes)
    best = max(cands, key=lambda c: c.score)
    if refine and best.feasible:
        seen = {json.dumps(c.overrides, sort_keys=True) for c in cands}
        extra = [p for p in refine_points(best.overrides, axes)
                 if json.dumps(p, sort_keys=True) not in seen]
        say(f"refinement: {len(extra)} linear-model runs around {best.overrides}")
        cands += evaluate(scn, extra, passive["linear"], req, processes)
    ranked = sorted((c for c in cands if c.feasible), key=lambda c: -c.score)
    rows = [_row(c) for c in cands]
    choice, chosen, notes = _verify(scn, ranked, rows, passive, req, verify_model,
                                    verify_top, say)
    base = {"configuration": scn.configuration, "controller.type": design,
            "controller.link_range_deg": list(scn.controller.link_range_deg),
            "controller.actuator": scn.controller.actuator,
            "controller.cutoff_hz": scn.controller.cutoff_hz}
    return TuningResult(scenario=scn.name, base_overrides=base, choice=choice, chosen=chosen,
                        candidates=rows, passive={k: _row_passive(v) for k, v in passive.items()},
                        requirements=asdict(req), wall_s=time.perf_counter() - t0, notes=notes)


def _row_passive(m: dict) -> dict:
    return {"rms": m["rms"], "peak": m["peak"], "tail_body_acc_rms": m["tail_body_acc_rms"]}


#: Highway search (linear model, filter-aware design): the thesis's weights r1,
#: r2, r3 around the linear carpet's feasible corner, and the link-stroke and
#: command weights as multiples of the design's defaults (r2 Gamma^2 and
#: r1 (c_eq Gamma/m_s)^2, :func:`savgs_rig.control.synthesis.filter_aware_weights`).
HIGHWAY_GRID = {
    "r1": (1e-4,),
    "r2": tuple(10.0 ** k for k in range(4, 10)),
    "r3": tuple(10.0 ** k for k in range(5, 11)),
    "link_stroke_factor": (0.1, 1.0, 10.0, 100.0),
    "command_factor": tuple(10.0 ** k for k in range(0, 6)),
}

#: A commanded link angle whose 2-sigma swing stays inside the range is "mostly in
#: range" (it reaches the clamp 4.6 % of the time if Gaussian); the time-domain run
#: must then show the clamp active for under ``HIGHWAY_MAX_CLAMPED`` of the run.
HIGHWAY_SIGMAS = 2.0
HIGHWAY_MAX_CLAMPED = 0.05
#: Largest difference between the time-domain and the exact body-acceleration
#: improvement for a design to count as honest in the time domain [points].
HIGHWAY_AGREEMENT_PCT = 3.0


def highway_exact(scn: Scenario, points: list[dict]) -> list[dict]:
    """Exact normalised statistics of filter-aware designs on the highway.

    Parameters
    ----------
    scn : Scenario
        Configuration, cut-off and link range.
    points : list of dict
        Each with r1, r2, r3, link_stroke_factor and command_factor.

    Returns
    -------
    list of dict
        Per point: ``overrides`` (the scenario fields), ``nrms`` (normalised rms
        of body_acc, strut_defl, susp_defl, tyre_defl, link_speed, link angle and
        commanded angle deviations), ``improvement_pct``, ``stable``; or
        ``error``.
    """
    from savgs_rig.control import synthesis as syn
    from savgs_rig.model import linear_model as lmod
    from savgs_rig.model.linear_model import build_linear_model

    setup = runner.Setup(scenario=scn, cfg=runner.configuration_for(scn),
                         road=runner.road_for(scn))
    lm = build_linear_model(setup.cfg, k_eq_form=setup.scenario.k_eq_form)
    fc = scn.controller.cutoff_hz
    pas = lmod.exact_rms(lmod.passive_loop(lm), 1.0)
    out = []
    for p in points:
        w = (p["r1"], p["r2"], p["r3"])
        _, _, _, _, _, qa0, rv0 = syn.filter_aware_weights(lm, w, fc)
        qa, rv = _round_sig(qa0 * p["link_stroke_factor"]), _round_sig(rv0 * p["command_factor"])
        ov = {"controller.weights.r1": w[0], "controller.weights.r2": w[1],
              "controller.weights.r3": w[2], "controller.link_stroke_weight": qa,
              "controller.command_weight": rv}
        try:
            d = syn.filter_aware_lqr(lm, w, fc, link_stroke_weight=qa, command_weight=rv)
        except syn.SynthesisError as exc:
            out.append({"overrides": ov, "error": str(exc)})
            continue
        loop = lmod.filter_aware_loop(lm, d.K, fc)
        var = lmod.exact_variances(loop, 1.0)
        nrms = {k: math.sqrt(var[k]) for k in ("body_acc", "strut_defl", "susp_defl",
                                                 "tyre_defl", "link_speed", "link_angle_dev",
                                                 "link_angle_cmd_dev")}
        # The link speed command v = d alpha*/dt (the loop's u* row is gamma v).
        nrms["link_speed_cmd"] = math.sqrt(var["u_star"]) / abs(loop.gamma)
        imp = {k: metrics.improvement_pct(nrms[k], pas[k])
               for k in ("body_acc", "strut_defl", "susp_defl", "tyre_defl")}
        out.append({"overrides": ov, "nrms": nrms, "improvement_pct": imp,
                    "stable": bool(lmod.is_stable(loop)),
                    "slowest_pole": float(d.slowest_pole.real)})
    return out


def tune_highway(scenario_path: str | Path, *, overrides: list[str] | None = None,
                 grid: dict | None = None, verify_top: int = 12, processes: int = 2,
                 progress=None) -> TuningResult:
    """Search the linear highway scenario's filter-aware weights (module notes).

    Stage 1, exact statistics (Lyapunov) over ``grid``: feasible when the loop is
    stable, the tyre deflection's rms is not worse than passive's, and the
    ``HIGHWAY_SIGMAS``-sigma swings of the commanded and the actual link angle
    stay inside the link range (measured from nominal) and, for an actuator with
    a speed limit, the link speed command's inside the block's limit on it (else
    the limit acts most of the time and the exact statistics do not describe
    the run). Stage 2, the ``verify_top`` most
    comfortable feasible designs run in the time domain (the scenario itself: its
    seed, duration, timestep and actuator); the choice is the most comfortable
    one whose time-domain body-acceleration improvement is within
    ``HIGHWAY_AGREEMENT_PCT`` points of the exact one and whose commanded angle
    sat on the range ends for under ``HIGHWAY_MAX_CLAMPED`` of the run.
    """
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    scn, _, _ = load_scenario(scenario_path, list(overrides or []) + ["model=linear"])
    refuse_comfort_scale(scn, scenario_path, "tuning")
    if scn.road.type != "highway":
        raise TuningError(f"tune_highway needs a highway scenario; {scenario_path} has road "
                          f"{scn.road.type}")
    scn = with_overrides(scn, {"controller.type": "lqr_filter_aware"})
    lo, hi = (math.radians(v) for v in scn.controller.link_range_deg)
    half = min(scn.controller.link_range_deg[1] - 90.0, 90.0 - scn.controller.link_range_deg[0])
    half = math.radians(half)
    pts = grid_points(dict(grid or HIGHWAY_GRID))
    say(f"exact statistics: {len(pts)} designs")
    exact = highway_exact(scn, pts)
    V = runner.road_for(scn).intensity
    cmd_limit = _command_speed_limit(scn)
    feas = []
    for e in exact:
        if "error" in e or not e["stable"]:
            e["feasible"] = False
            continue
        e["rms"] = r = {k: v * math.sqrt(V) for k, v in e["nrms"].items()}
        e["feasible"] = bool(e["improvement_pct"]["tyre_defl"] >= 0.0
                             and HIGHWAY_SIGMAS * r["link_angle_cmd_dev"] <= half
                             and HIGHWAY_SIGMAS * r["link_angle_dev"] <= half
                             and (cmd_limit is None
                                  or HIGHWAY_SIGMAS * r["link_speed_cmd"] <= cmd_limit))
        if e["feasible"]:
            feas.append(e)
    feas.sort(key=lambda e: -e["improvement_pct"]["body_acc"])
    req = Requirements(travel="strut_defl", tail_s=scn.duration_s)
    passive = passive_reference(scn, req.tail_s)
    finalists = feas[:verify_top]
    say(f"time domain: {len(finalists)} runs")
    cands = evaluate(scn, [e["overrides"] for e in finalists], passive, req, processes)
    choice = chosen = None
    rows = []
    for e, c in zip(finalists, cands, strict=True):
        td = c.improvement_pct.get("body_acc")
        m = c.metrics
        clamped = m.get("command_clamped_s", math.inf) / scn.duration_s
        agree = td is not None and abs(td - e["improvement_pct"]["body_acc"]) <= \
            HIGHWAY_AGREEMENT_PCT
        row = {"overrides": e["overrides"], "exact": e, "time_domain": _row(c),
               "agrees": bool(agree), "command_clamped_fraction": clamped}
        rows.append(row)
        if choice is None and agree and clamped < HIGHWAY_MAX_CLAMPED:
            choice, chosen = e["overrides"], row
    base = {"configuration": scn.configuration, "controller.type": "lqr_filter_aware",
            "controller.link_range_deg": [math.degrees(lo), math.degrees(hi)],
            "controller.actuator": scn.controller.actuator,
            "controller.cutoff_hz": scn.controller.cutoff_hz}
    notes = [f"{len(feas)} of {len(exact)} designs feasible in exact statistics"]
    if choice is None:
        notes.append("no finalist agreed with its exact statistics in the time domain")
    return TuningResult(scenario=scn.name, base_overrides=base, choice=choice, chosen=chosen,
                        candidates=rows + [{"exact_only": e} for e in feas[verify_top:40]],
                        passive={"linear": _row_passive(passive)},
                        requirements={"sigmas": HIGHWAY_SIGMAS,
                                      "max_clamped_fraction": HIGHWAY_MAX_CLAMPED,
                                      "agreement_pct": HIGHWAY_AGREEMENT_PCT,
                                      "tyre_not_worse": True},
                        wall_s=time.perf_counter() - t0, notes=notes)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m savgs_rig.studies.tuning",
                                 description="Rerun the weight searches behind the scenarios.")
    ap.add_argument("study", choices=("bump", "highway"))
    ap.add_argument("scenario")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--design", default="lqr_filter_aware", choices=("lqr_filter_aware", "lqr"))
    ap.add_argument("--travel", default="strut_defl", choices=("strut_defl", "susp_defl"))
    ap.add_argument("--no-verify", action="store_true", help="skip the rig verification")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--out", help="write the result as JSON here")
    args = ap.parse_args(argv)
    req = Requirements(travel=args.travel)
    if args.study == "bump":
        res = tune_bump(args.scenario, overrides=args.set, design=args.design, requirements=req,
                        verify_model=None if args.no_verify else "multibody",
                        processes=args.processes, progress=lambda s: print(s, file=sys.stderr))
    else:
        res = tune_highway(args.scenario, overrides=args.set, processes=args.processes,
                           progress=lambda s: print(s, file=sys.stderr))
    data = res.to_json()
    if args.out:
        write_json_atomic(Path(args.out), data)
    print(json.dumps({"choice": data["choice"], "chosen": data["chosen"],
                      "notes": data["notes"], "wall_s": data["wall_s"]}, indent=2))
    return 0 if res.choice is not None else 1


if __name__ == "__main__":
    raise SystemExit(main())
