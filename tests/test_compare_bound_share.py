"""compare --bound: the body acceleration's share is of the bound on it (review5)."""

from __future__ import annotations

import pytest

from savgs_rig.studies import compare


def _bound(tyre_rule):
    b = {"actuator": "ideal", "step_s": 0.004, "certified": False, "leaves_out": ["x"],
         "improvement_pct": {"body_acc": 60.0, "strut_defl": 10.0, "tyre_defl": 0.5,
                             "susp_defl": -5.0},
         "feasible_plan": {"improvement_pct": {"body_acc": 55.0}}}
    if tyre_rule is not None:
        b["body_acc_tyre_rule_pct"] = tyre_rule
    return b


def test_the_body_acc_share_is_of_the_tyre_rule_bound(monkeypatch):
    # With r3 > 0 the relaxed plan's own body acceleration (improvement_pct) bounds
    # only the weighted cost: a design with the tyre not worse than passive can beat
    # it (notes/bound-mpc.md: by 0.24 points on C2's highway). The bound on the body
    # acceleration of such designs is body_acc_tyre_rule_pct (weak duality), which
    # the pareto's bound rows use; compare's share is of the same number. Hand-made
    # bound.json (schema 3 fields), the problem check bypassed.
    monkeypatch.setattr(compare, "check_bound", lambda *a, **k: None)
    result = {"configuration": "C1", "improvement_pct": {
        "body_acc": 61.0, "strut_defl": 5.0, "tyre_defl": 0.1, "susp_defl": 1.0}}
    s = compare.bound_share(result, _bound(62.5), "b.json", "ideal")
    assert s["share_pct"]["body_acc"] == pytest.approx(100.0 * 61.0 / 62.5, rel=1e-12)
    assert s["bound_improvement_pct"]["body_acc"] == 62.5
    # the other keys' shares stay of the upper bound's plan (no bound on them)
    assert s["share_pct"]["strut_defl"] == pytest.approx(50.0, rel=1e-12)
    assert "body_acc_tyre_rule_pct" in s["note"]
    # a bound.json before schema 3 (no such field): the plan's own, as before
    s = compare.bound_share(result, _bound(None), "b.json", "ideal")
    assert s["share_pct"]["body_acc"] == pytest.approx(100.0 * 61.0 / 60.0, rel=1e-12)
