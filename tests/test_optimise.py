"""``savgs-rig optimise`` (studies/optimise.py): the search, its outputs, the penalty.

The physics reference of these tests is the package's own verdict and run: the
optimiser's best must pass ``results.verdict.checks`` in a fresh
``studies.compare.run_comparison``, and ``best.yaml`` run by ``savgs-rig run`` must give
the reported rms body acceleration (the runs are deterministic: equal to 1e-12
relative). The penalty test uses a constructed objective whose unconstrained optimum
is known in closed form.
"""

from __future__ import annotations

import csv
import json
import math

import pytest

from savgs_rig import cli
from savgs_rig.scenario import load_scenario
from savgs_rig.studies import optimise as opt

BUMP = "scenarios/thesis-bump-c1.yaml"
SHORT = ["model=linear", "duration_s=4"]


@pytest.fixture(scope="module")
def bump_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("opt")
    rc = cli.main(["optimise", BUMP, "--set", SHORT[0], "--set", SHORT[1],
                   "--max-evals", "14", "--out", str(out)])
    return rc, out, json.loads((out / "optimise.json").read_text())


def test_best_no_worse_than_start_and_passes_every_check(bump_run):
    rc, _, r = bump_run
    assert rc == 0
    assert r["method"]["evaluation"] == "simulation"
    assert r["best"]["objective"] <= r["start"]["objective"]
    assert r["best"]["body_acc"] <= r["start"]["body_acc"]
    assert r["best"]["feasible"] and all(r["best"]["checks"].values())
    # The fresh comparison of the best point: every verdict check passes.
    assert r["compare"]["passed"]
    assert all(c["passed"] for c in r["compare"]["checks"])
    assert r["compare"]["active"]["rms"]["body_acc"] == pytest.approx(r["best"]["body_acc"],
                                                                      rel=1e-12)


def test_trajectory_has_one_row_per_evaluation(bump_run):
    _, out, r = bump_run
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    assert len(rows) == r["evaluations"] == 14
    assert [int(x["evaluation"]) for x in rows] == list(range(14))
    assert {f"check.{n}" for n in opt.CHECK_NAMES} <= set(rows[0])
    assert all(x[f"check.{n}"] in ("pass", "fail") for x in rows for n in opt.CHECK_NAMES)
    start = rows[0]
    assert float(start["controller.weights.r1"]) == 1.0e-6  # the file's value
    assert float(start["objective"]) == pytest.approx(r["start"]["objective"], rel=1e-12)


def test_best_yaml_validates_and_reproduces(bump_run, tmp_path):
    _, out, r = bump_run
    scn, _, _ = load_scenario(out / "best.yaml")
    for field, value in r["best"]["values"].items():
        assert opt.field_value(scn, field) == value
    assert scn.model == "linear" and scn.duration_s == 4.0  # the --set overrides kept
    run = tmp_path / "run"
    assert cli.main(["run", str(out / "best.yaml"), "--no-record", "--out", str(run)]) == 0
    s = json.loads((run / "summary.json").read_text())
    assert s["rms"]["body_acc"] == pytest.approx(r["best"]["body_acc"], rel=1e-12)


def test_cache_makes_repeated_points_free():
    calls = []

    def evaluate(values):
        calls.append(values)
        x = math.log10(values["a"])
        return {"values": values, "status": "ok", "objective": (x - 0.3) ** 2,
                "feasible": True, "body_acc": 1.0, "checks": {}}

    decs = [opt.Decision("a", 1.0, -1.0, 1.0)]
    found = opt.search(evaluate, decs, max_evals=40)
    assert found["evaluations"] == len(found["trajectory"]) <= 40
    assert found["computed"] == len(calls) == len({c["a"] for c in calls})
    assert sum(r["cached"] for r in found["trajectory"]) == found["evaluations"] - len(calls)
    assert math.log10(found["best"]["values"]["a"]) == pytest.approx(0.3, abs=0.02)


def test_penalty_keeps_the_result_feasible():
    """Objective (x + 2)^2 + 1 over x = log10(a) in [-3, 1]: its unconstrained optimum
    x = -2 breaks a rattle-space check that holds for x >= -1 (active = -x against
    limit 1). The penalised search must end at a feasible point, at the constraint's
    edge x = -1 (the constrained optimum of this convex objective) within 0.05."""
    def evaluate(values):
        x = math.log10(values["a"])
        body = (x + 2.0) ** 2 + 1.0
        check = {"name": "rattle_space", "active": -x, "limit": 1.0,
                 "passed": -x <= 1.0}
        f, ok = opt.score(body, 1.0, [check])
        return {"values": values, "status": "ok", "objective": f, "feasible": ok,
                "body_acc": body, "checks": {"rattle_space": check["passed"]}}

    # The unconstrained optimum x = -2 (closed form) violates the constraint.
    assert not evaluate({"a": 1e-2})["feasible"]
    found = opt.search(evaluate, [opt.Decision("a", 10.0 ** 0.5, -3.0, 1.0)], max_evals=60)
    best = found["best"]
    assert best["feasible"] and best["checks"]["rattle_space"]
    assert math.log10(best["values"]["a"]) == pytest.approx(-1.0, abs=0.05)
    # The search visited infeasible points (it saw the better unconstrained side).
    assert any(not r["feasible"] for r in found["trajectory"])


def test_score_adds_the_penalty_only_for_constraints():
    checks = [{"name": "body_acc", "active": 2.0, "limit": 1.0, "passed": False},
              {"name": "tyre_defl", "active": 1.0, "limit": 1.0, "passed": True}]
    assert opt.score(0.5, 1.0, checks) == (0.5, True)
    checks[1].update(active=1.5, passed=False)
    f, ok = opt.score(0.5, 1.0, checks)
    assert not ok and f == pytest.approx(0.5 + opt.PENALTY + 0.5)


def test_exact_path_on_the_highway(tmp_path):
    scn, _, _ = load_scenario("scenarios/highway-c1.yaml")
    assert opt.exact_path(scn)
    r = opt.optimise(scn, scenario_path="scenarios/highway-c1.yaml", max_evals=6)
    assert r["method"]["evaluation"] == "exact" and r["evaluations"] == 6
    # Exact statistics and the simulated run of the same point: rms body acceleration
    # of a 6 s white-noise run within its sampling error (assumption: 10 %).
    best_sim = r["compare"]["active"]["rms"]["body_acc"]
    assert best_sim == pytest.approx(r["best"]["body_acc"], rel=0.10)
    assert r["best"]["checks"]["tyre_liftoff"] is None  # not judged by the statistics


@pytest.mark.parametrize("argv, needle", [
    (["--vary", "controller.weights.r7"], "no such scenario field"),
    (["--vary", "controller.type"], "positive number"),
    (["--horizon"], "horizon_s is used only by"),
    (["--max-evals", "0"], "--max-evals"),
    (["--vary", "controller.weights.r1", "--vary", "controller.weights.r1"], "twice"),
    (["--set", "controller.type=passive"], "active controller"),
])
def test_bad_input_exits_2_with_one_line(argv, needle, tmp_path, capsys):
    out = tmp_path / "o"
    rc = cli.main(["optimise", BUMP, "--set", "model=linear", "--set", "duration_s=4",
                   "--out", str(out), *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and needle in err and "\n" not in err
    assert not (out / "optimise.json").exists()
