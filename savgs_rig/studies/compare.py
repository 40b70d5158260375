"""Passive versus active on the same road and start (the thesis's PC tables).

The verdict (``verdict.checks``) sees every constraint: comfort, tyre deflection,
lift-off, end stops, rattle space, and the link's range, speed and torque. A
design that spends time at the SAVGS block's cap on the link speed command is
flagged with that time: its gain comes from the saturation, not from the gains.

With a bound (``savgs-rig bound``'s bound.json, ``compare --bound FILE``), the active
design's share of it: its body-acceleration improvement over the bound's, both against
passive on the same road (:func:`bound_share`; the bound is computed on the linear
model at its own step, the comparison on the scenario's model).
"""

from __future__ import annotations

import math
import time

from savgs_rig import runner
from savgs_rig.results import metrics, verdict
from savgs_rig.results.summary import COMPARE_SCHEMA, to_dict
from savgs_rig.scenario import Scenario, with_overrides

OTHER = {"C1": "C2", "C2": "C1"}


def _one(scn: Scenario, path: str):
    t0 = time.perf_counter()
    setup, trace, _ = runner.execute(scn)
    s = runner.summarise(setup, trace, scenario_path=path,
                         total_wall_s=time.perf_counter() - t0)
    return s, trace


def run_comparison(scn: Scenario, *, scenario_path: str, min_improvement: float = 0.0,
                   other_configuration: bool = True) -> tuple[dict, dict]:
    """Run passive and active (and the other configuration's passive).

    Returns the compare.json content and the traces {"passive", "active"}.
    """
    passive, p_trace = _one(with_overrides(scn, {"controller.type": "passive"}), scenario_path)
    active, a_trace = _one(scn, scenario_path)
    other = None
    if other_configuration and scn.configuration in OTHER:  # not for a vehicle file
        other, _ = _one(with_overrides(scn, {"controller.type": "passive",
                                         "configuration": OTHER[scn.configuration]}),
                        scenario_path)
    return comparison_result(scn, scenario_path, passive, active, other, min_improvement), \
        {"passive": p_trace, "active": a_trace}


def comparison_result(scn: Scenario, scenario_path: str, passive: dict, active: dict,
                      other: dict | None, min_improvement: float) -> dict:
    """compare.json content from the runs' summaries."""
    imp = metrics.compare_block(passive, active, other)
    results = verdict.checks(passive, active, imp, min_improvement)
    link = active.get("link") or {}
    return {
        "schema": COMPARE_SCHEMA,
        "scenario": {"name": scn.name, "path": scenario_path},
        "model": scn.model,
        "configuration": active["configuration"],  # the vehicle's name, as in summaries
        "passive": passive,
        "active": active,
        "other_passive": other,
        "improvement_pct": imp,
        "min_improvement_pct": min_improvement,
        "checks": [to_dict(c) for c in results],
        "command_speed_cap_s": link.get("time_at_command_speed_limit_s"),
        "passed": all(c.passed for c in results),
        "reasons": verdict.failure_reasons(results),
    }


def check_bound(bound: dict, bound_path: str, configuration: str, actuator: str,
                ideal_speed_limit: float | None = None) -> None:
    """UsageError unless ``bound`` (a bound.json) is of ``configuration`` (the vehicle's
    name) and of the QP model of ``actuator`` (the scenario's ``controller.actuator``):
    a bound of other hardware is no judge."""
    from savgs_rig.errors import UsageError
    from savgs_rig.studies.bound import actuator_for

    if bound.get("configuration") != configuration:
        raise UsageError(f"--bound {bound_path}: a bound of configuration "
                         f"{bound.get('configuration')!r}, not {configuration!r}")
    try:
        names = {actuator_for(actuator, ideal_speed_limit, exact_servo=x).name
                 for x in (False, True)}
        expected = " or ".join(sorted(names))
    except UsageError:
        names, expected = set(), None
    if bound.get("actuator") not in names:
        raise UsageError(f"--bound {bound_path}: the bound's actuator is "
                         f"{bound.get('actuator')!r}, not the scenario's {actuator!r} "
                         f"({expected!r})")


#: bound.json's problem keys (``bound.problem_record``) -> the scenario field named.
BOUND_PROBLEM_FIELDS = {"vehicle_overrides": "vehicle", "road": "road", "seed": "seed",
                        "duration_s": "duration_s",
                        "link_range_deg": "controller.link_range_deg",
                        "k_eq_form": "k_eq_form"}


def check_bound_problem(bound: dict, bound_path: str, scn) -> None:
    """UsageError unless ``bound`` solved the problem of ``scn`` (``bound.problem_record``:
    its vehicle overrides, road, seed, run length, link range, stiffness form): a bound
    of another corner or road is no judge. One line naming the first field that differs."""
    from savgs_rig.errors import UsageError
    from savgs_rig.studies.bound import problem_record, refuse_servo_fields

    refuse_servo_fields(scn, f"--bound {bound_path}: ")
    mine = problem_record(scn)
    for key, field in BOUND_PROBLEM_FIELDS.items():
        if key not in bound or bound[key] != mine[key]:
            theirs = repr(bound.get(key, "(not recorded)"))
            raise UsageError(f"--bound {bound_path}: the bound's {field} is {theirs[:100]}, "
                             f"not the scenario's {repr(mine[key])[:100]} (run savgs-rig "
                             f"bound on this scenario)")
    if bound.get("actuator_kind") == "servo_exact":
        # the exact servo's duty hold follows the scenario's model and step
        from savgs_rig.studies.bound import duty_hold_for

        step = bound.get("step_s", 0.004)
        if not isinstance(step, (int, float)) or not step > 0:
            raise UsageError(f"--bound {bound_path}: the bound's step_s is {step!r}, not a "
                             f"positive time (run savgs-rig bound on this scenario)")
        want = duty_hold_for(scn, float(step))
        have = bound.get("duty_hold_s")
        if have != want:
            def hold(v):   # None: the servo model's own sub-steps (or not recorded)
                return "the servo model's sub-steps" if v is None else f"{v:g} s"

            raise UsageError(f"--bound {bound_path}: the bound's exact servo holds its duty "
                             f"over {hold(have)}, not this scenario's {hold(want)} (model "
                             f"{scn.model}, timestep_s {scn.timestep_s:g}; run savgs-rig "
                             f"bound on this scenario)")


#: What ``compare`` computes the bound for by itself (no ``--bound``): the actuators and
#: roads whose bound is cheap. The MG996R's on the 8 s bump: 150 OSQP iterations, about
#: 2-5 s with its replays at the run's step (`bench mpc`; the exact servo's at 0.125 ms
#: and its duty hold's, measured 2.0 s alone and 4.7 s on a loaded machine); the DC
#: motor's takes 8 s and the
#: ideal link's with a binding speed limit 6-25 s, so they need ``savgs-rig bound``; a
#: run longer than ``max_duration_s`` too (the QP and the servo replay grow with it).
AUTO_BOUND = {"actuators": ("mg996r",), "roads": ("bump",), "max_duration_s": 10.0,
              # with the integrated cost only: their sampled bound takes 8 s, the
              # integrated one about 1 s (3 s with its 0.125 ms replay; the 8 s bump)
              "integrated_actuators": ("dc_thesis", "dc_datasheet")}
#: The label of a bound computed by compare (bound_share's ``path``).
COMPUTED_BOUND_PATH = "computed here by savgs-rig bound at its 4 ms step"


def bound_is_cheap(scn) -> bool:
    """Whether ``compare`` computes the bound itself (:data:`AUTO_BOUND`; not where the
    scenario's servo is not the one the bound plans with, ``bound.ignored_servo_field``)."""
    from savgs_rig.studies.bound import ignored_servo_field

    c = scn.controller
    return ((c.actuator in AUTO_BOUND["actuators"]
             or (c.actuator in AUTO_BOUND["integrated_actuators"]
                 and c.mpc.cost == "integrated"))
            and scn.road.type in AUTO_BOUND["roads"]
            and scn.duration_s <= AUTO_BOUND["max_duration_s"]
            and ignored_servo_field(scn) is None)


def computed_bound(scn, scenario_path: str) -> tuple[dict | None, str, str | None]:
    """The scenario's bound.json content computed here (``studies.bound.run_bound``),
    its label, and None; or (None, label, why) when the bound cannot be computed: any
    error, in one line (the bound is optional: the comparison stands without it)."""
    from savgs_rig.errors import RunError, UsageError
    from savgs_rig.studies.bound import run_bound

    try:
        return run_bound(scn, scenario_path=scenario_path), COMPUTED_BOUND_PATH, None
    except Exception as exc:
        ours = isinstance(exc, (RunError, UsageError))   # already a one-line message
        return None, COMPUTED_BOUND_PATH, str(exc) if ours else f"{type(exc).__name__}: {exc}"


def bound_share(result: dict, bound: dict, bound_path: str, actuator: str,
                ideal_speed_limit: float | None = None) -> dict:
    """The active design's share of the bound [%] on each improvement key
    (:func:`check_bound` first)."""
    from savgs_rig.studies.bound import KEYS

    check_bound(bound, bound_path, result["configuration"], actuator, ideal_speed_limit)
    b, a = dict(bound["improvement_pct"]), result["improvement_pct"]
    # the body acceleration's bound under the tyre rule (weak duality, schema 3): with
    # r3 > 0 the plan's own body acceleration bounds only the weighted cost (review5)
    tyre_rule = bound.get("body_acc_tyre_rule_pct")
    if tyre_rule is not None:
        b["body_acc"] = tyre_rule
    def shares(of):   # a's improvement as a share of ``of``'s, per key [%]
        return {k: (None if a.get(k) is None or not of.get(k) else 100.0 * a[k] / of[k])
                for k in KEYS}

    share = shares(b)
    cert = bool(bound.get("certified"))
    fp = (bound.get("feasible_plan") or {}).get("improvement_pct")
    # the bound's plan measured at the run's step (bound.json's at_run_timestep, when the
    # bound was made for a scenario of this step): the same measure as the run's
    at = bound.get("at_run_timestep")
    run_dt = (result.get("active") or {}).get("timestep_s")
    at_imp = (at["improvement_pct"] if at and run_dt is not None
              and abs(at["timestep_s"] - run_dt) <= 1e-12 * run_dt else None)
    at_share = None if at_imp is None else shares(at_imp)
    # a design above the bound does better than the bound's model allows: what the bound
    # leaves out (its leaves_out) produced that part of the gain (compared as
    # improvements, so that a bound of 0 %, which has no share, is judged too)
    above = (a.get("body_acc") is not None and b.get("body_acc") is not None
             and a["body_acc"] > b["body_acc"])
    return {"path": bound_path, "actuator": bound["actuator"],
            "above_bound": above,
            "cost": bound.get("cost", "sampled"),
            "actuator_kind": bound.get("actuator_kind"),
            "bound_improvement_pct": {k: b[k] for k in KEYS},
            "share_pct": share,
            "certified": cert,
            "feasible_plan_improvement_pct": fp,
            "plan_at_run_timestep_improvement_pct": at_imp,
            "share_of_plan_at_run_timestep_pct": at_share,
            "note": "the share is of the upper bound: the linear model's offline optimum "
                    f"at its own step ({bound.get('step_s')} s), the whole road known, the "
                    "link's limits relaxed over its range; body_acc's share is of "
                    "body_acc_tyre_rule_pct where bound.json has it (the bound on the body "
                    "acceleration with the tyre not worse than passive), the other keys' "
                    "of the upper bound's plan; "
                    + ("certified: its plan keeps the limits, so it is the optimum"
                       if cert else "not certified: its plan breaks the link's limits, the "
                       "optimum lies between feasible_plan_improvement_pct and it")
                    + "; it leaves out: " + "; ".join(bound.get("leaves_out", []))}


def format_comparison(r: dict) -> str:
    p, a, imp = r["passive"]["rms"], r["active"]["rms"], r["improvement_pct"]
    rows = [("body_acc", "m/s^2", 1.0), ("susp_defl", "mm", 1e3), ("strut_defl", "mm", 1e3),
            ("tyre_defl", "mm", 1e3)]
    other = imp.get("vs_other_configuration")
    head = f"  {'rms':<11}{'passive':>11}{'active':>11}{'PC %':>9}"
    if other:
        head += f"{'PC vs ' + other['configuration'] + ' %':>13}"
    lines = [f"{r['scenario']['name']}: {r['model']} {r['configuration']}, passive vs active",
             head]
    for k, unit, f in rows:
        line = f"  {k:<11}{p[k] * f:>11.5g}{a[k] * f:>11.5g}{_pct(imp[k], 9)}"
        if other:
            line += _pct(other[k], 13)
        lines.append(line + f"  [{unit}]")
    lines += _standard_rows(r)
    lines.append(f"  {'check':<14}{'passive':>11}{'active':>11}{'limit':>11}  unit   verdict")
    for c in r["checks"]:
        lines.append(f"  {c['name']:<14}{_cell(c['passive'])}{_cell(c['active'])}"
                     f"{_cell(c['limit'])}  {c['unit']:<6} {'ok' if c['passed'] else 'FAIL'}"
                     f"  ({c['rule']})")
    fr = r["active"].get("friction")
    lines.append("  friction: none" if not fr else
                 f"  friction: strut {fr['strut']} ({fr['strut_coulomb_N']:.3g} N Coulomb), "
                 f"rails {fr['rail_coulomb_N']:.3g} N; "
                 + ("sticks (the physical servo's rig)" if fr.get("sticks") else
                    "soft, does not stick (MuJoCo's default softness: the kinematic "
                    "link drive, notes/hardware-friction.md)"))
    link = r["active"].get("link")
    if link and "angle_start_rad" in link:
        d = math.degrees
        lines.append(f"  link angle: {d(link['angle_start_rad']):.1f} deg at the start, "
                     f"{d(link['angle_min_rad']):.1f}..{d(link['angle_max_rad']):.1f} deg, "
                     f"{d(link['angle_end_rad']):.1f} deg at the end")
    cap = r.get("command_speed_cap_s")
    if cap:
        lines.append(f"  note: the design spent {cap:.3g} s at the SAVGS block's cap on the "
                     "link speed command (part of its gain comes from that saturation)")
    bs = r.get("bound_share")
    if bs:
        sh, bi = bs["share_pct"]["body_acc"], bs["bound_improvement_pct"]["body_acc"]
        lines.append(f"  share of the bound ({bs['path']}): body_acc {_pct(sh, 0).strip()} % "
                     f"of the bound's {bi:.2f} % ({bs['actuator']}; cost "
                     f"{bs.get('cost', 'sampled')}; "
                     + ("certified: the optimum)" if bs.get("certified") else
                        "an upper bound, not certified)"))
        at = bs.get("plan_at_run_timestep_improvement_pct")
        if at:
            from savgs_rig.studies.bound import replay_differs

            why = replay_differs(bs.get("cost", "sampled"), bs.get("actuator_kind"))
            lines.append(f"  the bound's plan measured at this run's step: body_acc "
                         f"{at['body_acc']:.2f} %; this design "
                         f"{_pct(bs['share_of_plan_at_run_timestep_pct']['body_acc'], 0).strip()}"
                         f" % of it ({why})")
        if bs.get("above_bound"):
            lines.append("  note: this design is above the bound: the run holds something "
                         "the bound's model leaves out (bound.json's leaves_out; e.g. a link "
                         "that drifts, see the link angle above), or its tyre is worse than "
                         "the bound's tyre rule allows, so the gain is not one the bound "
                         "can judge")
    if r.get("bound_not_computed"):
        lines.append(f"  bound: not computed here ({r['bound_not_computed']})")
    verdict_line = "PASSED" if r["passed"] else "FAILED: " + "; ".join(r["reasons"])
    lines.append(f"  verdict (min improvement {r['min_improvement_pct']:g} %): {verdict_line}")
    return "\n".join(lines)


#: The standard measures' rows: (label, where in a summary, key, unit, factor).
STANDARD_ROWS = (
    ("acc_wk", "rms", "body_acc_wk", "m/s^2", 1.0),          # ISO 2631-1 a_w, rms
    ("acc_wk_scl", "rms", "body_acc_wk_scaled", "m/s^2", 1.0),  # a_w, Wk Froude-scaled
    ("vdv", "comfort", "vdv", "m/s^1.75", 1.0),              # ISO 2631-1 eq. 5
    ("mtvv", "comfort", "mtvv", "m/s^2", 1.0),               # ISO 2631-1 eq. 3-4
    ("tyre_load", "rms", "dynamic_tyre_load", "%", 100.0),   # rms (F - F0) / F0
)


def _standard_rows(r: dict) -> list[str]:
    """Table lines of the standard measures (ISO 2631-1 a_w, VDV, MTVV; dynamic tyre
    load), each with its improvement over passive; a measure a run lacks is left out."""

    imp = r["improvement_pct"]
    other = imp.get("vs_other_configuration")
    lines = []
    for label, block, key, unit, f in STANDARD_ROWS:
        pv = (r["passive"].get(block) or {}).get(key)
        av = (r["active"].get(block) or {}).get(key)
        if pv is None or av is None:
            continue
        line = f"  {label:<11}{pv * f:>11.5g}{av * f:>11.5g}{_pct(imp.get(key), 9)}"
        if other:
            line += _pct(other.get(key), 13)
        lines.append(line + f"  [{unit}]")
    return lines


def _pct(v, width: int) -> str:
    # None: the passive rms is zero (no motion yet), so no improvement is defined.
    return f"{'n/a':>{width}}" if v is None else f"{v:>{width}.2f}"


def _cell(v) -> str:
    return f"{'n/a':>11}" if v is None else f"{v:>11.4g}"
