"""Passive versus active on the same road and start (the thesis's PC tables).

The verdict (SPEC section 5): passed when the active body-acceleration rms beats
passive's by at least ``min_improvement`` percent, the active tyre-deflection
rms is not worse than passive's (road holding judged against passive, not
against a flag the passive rig already breaks), and the link stayed within its
limits.
"""

from __future__ import annotations

import time

from . import metrics, runner
from .scenario import Scenario, with_overrides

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
    if other_configuration:
        other, _ = _one(with_overrides(scn, {"controller.type": "passive",
                                         "configuration": OTHER[scn.configuration]}),
                        scenario_path)
    imp = metrics.compare_block(passive, active, other)
    link = active.get("link") or {}
    within = bool(link.get("within_limits", False))
    tyre_ok = active["rms"]["tyre_defl"] <= passive["rms"]["tyre_defl"]
    comfort_ok = imp["body_acc"] is not None and imp["body_acc"] >= min_improvement
    reasons = []
    if not comfort_ok:
        reasons.append(f"body_acc improvement {imp['body_acc']:.2f} % < required "
                       f"{min_improvement:.2f} %")
    if not tyre_ok:
        reasons.append("tyre_defl rms worse than passive")
    if not within:
        broken = link.get("limits_broken", ["no link data"])
        reasons.append("link left its limits: " + ", ".join(broken))
    result = {
        "schema": runner.COMPARE_SCHEMA,
        "scenario": {"name": scn.name, "path": scenario_path},
        "model": scn.model,
        "configuration": scn.configuration,
        "passive": passive,
        "active": active,
        "other_passive": other,
        "improvement_pct": imp,
        "min_improvement_pct": min_improvement,
        "passed": comfort_ok and tyre_ok and within,
        "reasons": reasons,
    }
    return result, {"passive": p_trace, "active": a_trace}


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
        line = f"  {k:<11}{p[k] * f:>11.5g}{a[k] * f:>11.5g}{imp[k]:>9.2f}"
        if other:
            line += f"{other[k]:>13.2f}"
        lines.append(line + f"  [{unit}]")
    verdict = "PASSED" if r["passed"] else "FAILED: " + "; ".join(r["reasons"])
    lines.append(f"  verdict (min improvement {r['min_improvement_pct']:g} %): {verdict}")
    return "\n".join(lines)
