"""``savgs-rig optimise SCENARIO``: controller weights minimising the body acceleration.

The decision vector is the log10 of the chosen scenario fields (default: the output
weights r1 and r3, and for ``lqr_filter_aware`` also ``link_stroke_weight`` and
``command_weight``; ``--vary FIELD`` chooses them, ``--cutoff`` adds
``controller.cutoff_hz``, ``--horizon`` adds ``controller.mpc.horizon_s``), bounded to
the scenario's value +- ``decades`` (one decade for the cut-off and the horizon, clipped
to the schema's limits). Each value is rounded to :data:`SIGNIFICANT` significant
digits before it is evaluated, so the values evaluated are the values written, and
the evaluations are cached on those rounded values (a repeated point is free).

**Objective.** The active run's rms body acceleration over the passive run's on the
same road and start (the passive run is made once), plus a penalty where any
constraint fails: :data:`PENALTY` plus the sum of each failed check's relative
violation. The constraints are the verdict's checks (``results.verdict.checks``, one
definition; all but ``body_acc``, which is the objective): tyre deflection not worse
than passive, no longer lift-off, no new end stop, rattle space, the link's range,
speed and torque. Every infeasible point is therefore worse than every feasible one
that does not double the body acceleration, and among infeasible points the search
still sees which way the violation shrinks.

**Method.** Nelder-Mead (``scipy.optimize.minimize``, bounded) on that penalised
objective: it needs no gradient, and the objective has none to give (the SAVGS
block's speed cap and range clamp, and pass/fail checks such as time at an end stop,
make it piecewise flat and kinked). COBYLA needs each constraint as a continuous
function; most of the verdict's checks are zero on the whole feasible side (a time at
a stop), so its linear models of them carry no information there. The evaluation
count is a hard cap (``max_evals``), cached repeats included.

**Paths.** Points of the linear model on the white-noise highway with an LQR design
are evaluated with the exact closed-loop statistics (``studies.sweep.exact``: its
judge's checks, named as the verdict's; lift-off and end stops are not defined for
the stationary statistics and are reported as not judged); every other point is
simulated (either model) and judged by ``verdict.checks``. The best point is always
run once more through ``studies.compare.run_comparison``: ``optimise.json`` holds its
full compare result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from savgs_rig.errors import InputError, RunError, UsageError
from savgs_rig.scenario import Scenario, with_overrides

#: Significant digits of each evaluated value (the cache key and best.yaml's value).
SIGNIFICANT = 4
#: Penalty added to the normalised objective of a point failing any constraint [-].
PENALTY = 1.0
#: Objective of a point that could not be evaluated (no design, divergence) [-].
FAILED = 1e3
#: Decades either side of the start for weights, and for cut-off / horizon.
WEIGHT_DECADES = 3.0
TIME_DECADES = 1.0
#: Evaluations by default.
MAX_EVALS = 40
#: Designs with output weights (and which of them the default varies).
ACTIVE = ("lqr", "lqr_filter_aware", "mpc", "mpc_preview")
MPC = ("mpc", "mpc_preview")
EXACT_DESIGNS = ("lqr", "lqr_filter_aware")
OBJECTIVE_CHECK = "body_acc"


@dataclass(frozen=True)
class Decision:
    """One decision variable: a scenario field, its start and its log10 bounds."""

    field: str
    start: float
    lo: float       # log10 lower bound
    hi: float       # log10 upper bound


def field_value(scn: Scenario, field: str):
    """The value of a dotted scenario field (UsageError when it names none)."""
    obj = scn
    for part in field.split("."):
        if not hasattr(obj, part) or part.startswith("_"):
            raise UsageError(f"--vary {field}: no such scenario field")
        obj = getattr(obj, part)
    return obj


def _schema_upper(field: str) -> float | None:
    """The schema's upper limit (``le``) of a field, where it states one."""
    from pydantic import BaseModel

    model = Scenario
    info = None
    for part in field.split("."):
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return None
        info = model.model_fields.get(part)
        if info is None:
            return None
        model = info.annotation
    for m in info.metadata if info is not None else ():
        for attr in ("le", "lt"):
            v = getattr(m, attr, None)
            if v is not None:
                return float(v)
    return None


def default_fields(scn: Scenario) -> list[str]:
    """The fields varied by default for the scenario's design."""
    out = ["controller.weights.r1", "controller.weights.r3"]
    if scn.controller.type == "lqr_filter_aware":
        out += ["controller.link_stroke_weight", "controller.command_weight"]
    return out


def decisions(scn: Scenario, vary: list[str] | None = None, *, cutoff: bool = False,
              horizon: bool = False, decades: float = WEIGHT_DECADES) -> list[Decision]:
    """The decision variables (UsageError for a field that cannot be varied)."""
    c = scn.controller
    if c.type not in ACTIVE:
        raise UsageError(f"controller.type: optimise needs an active controller "
                         f"({', '.join(ACTIVE)}), found {c.type}")
    if not (math.isfinite(decades) and decades > 0):
        raise UsageError(f"--decades: must be a positive number, found {decades}")
    fields = list(vary) if vary else default_fields(scn)
    if cutoff:
        fields.append("controller.cutoff_hz")
    if horizon:
        if c.type not in MPC:
            raise UsageError(f"--horizon: controller.mpc.horizon_s is used only by "
                             f"{' and '.join(MPC)}, the scenario's controller is {c.type}")
        fields.append("controller.mpc.horizon_s")
    if len(set(fields)) != len(fields):
        raise UsageError(f"--vary: a field is named twice ({', '.join(fields)})")
    out = []
    for f in fields:
        v = field_value(scn, f)
        if isinstance(v, bool) or not isinstance(v, float) or not (math.isfinite(v) and v > 0):
            hint = " (null takes the design's default: set a starting value with --set)" \
                if v is None else ""
            raise UsageError(f"--vary {f}: needs a positive number to search on a log "
                             f"scale, the scenario has {v!r}{hint}")
        d = TIME_DECADES if f in ("controller.cutoff_hz", "controller.mpc.horizon_s") \
            else decades
        x0 = math.log10(v)
        hi = x0 + d
        upper = _schema_upper(f)
        if upper is not None:
            hi = min(hi, math.log10(upper))
        out.append(Decision(f, v, x0 - d, hi))
    return out


def rounded(x: float) -> float:
    """10**x to :data:`SIGNIFICANT` significant digits."""
    return float(f"{10.0 ** float(x):.{SIGNIFICANT - 1}e}")


def violation(check: dict) -> float:
    """A failed check's relative violation [-] (1 where it has no numbers)."""
    a, lim = check.get("active"), check.get("limit")
    if a is None or lim is None or not (math.isfinite(a) and math.isfinite(lim)):
        return 1.0
    return min(10.0, max(0.0, a - lim) / (abs(lim) if lim != 0 else 1.0))


def score(body_acc: float, passive_body_acc: float, checks: list[dict]) -> tuple[float, bool]:
    """The penalised objective [-] and whether every constraint check passed."""
    failed = [c for c in checks if c["name"] != OBJECTIVE_CHECK and c["passed"] is False]
    f = body_acc / passive_body_acc
    if failed:
        f += PENALTY + sum(violation(c) for c in failed)
    return f, not failed


# --------------------------------------------------------------------------- search

class _Stop(Exception):
    """The evaluation budget is spent."""


def search(evaluate: Callable[[dict], dict], decs: list[Decision],
           max_evals: int = MAX_EVALS) -> dict:
    """Nelder-Mead on log10 of ``decs`` with ``evaluate`` (values -> record).

    ``evaluate`` returns a record with ``objective`` (penalised) and ``feasible``.
    Returns ``trajectory`` (one record per evaluation, cached ones marked),
    ``best`` (the feasible record of least objective, or the least objective when no
    point was feasible), ``evaluations``, ``computed`` and ``message``.
    """
    from scipy.optimize import minimize

    if max_evals < 1:
        raise UsageError(f"--max-evals: must be at least 1, found {max_evals}")
    cache: dict[tuple, dict] = {}
    trajectory: list[dict] = []

    def f(x) -> float:
        if len(trajectory) >= max_evals:
            raise _Stop
        values = {d.field: rounded(xi) for d, xi in zip(decs, x, strict=True)}
        key = tuple(values.values())
        cached = key in cache
        if not cached:
            cache[key] = evaluate(values)
        rec = {"evaluation": len(trajectory), "cached": cached, **cache[key]}
        trajectory.append(rec)
        return rec["objective"]

    x0 = np.array([math.log10(d.start) for d in decs])
    lo = np.array([d.lo for d in decs])
    hi = np.array([d.hi for d in decs])
    # Initial simplex: half a decade along each axis (inward where a bound is near).
    simplex = [x0]
    for i in range(len(decs)):
        v = x0.copy()
        step = 0.5 if x0[i] + 0.5 <= hi[i] else -0.5
        v[i] += step
        simplex.append(v)
    message = "budget spent"
    try:
        res = minimize(f, x0, method="Nelder-Mead", bounds=list(zip(lo, hi, strict=True)),
                       options={"initial_simplex": np.array(simplex), "maxfev": max_evals,
                                "xatol": 0.01, "fatol": 1e-4})
        message = str(res.message)
    except _Stop:
        pass
    feasible = [r for r in trajectory if r["feasible"]]
    pool = feasible or trajectory
    best = min(pool, key=lambda r: (r["objective"], r["evaluation"]))
    return {"trajectory": trajectory, "best": best, "evaluations": len(trajectory),
            "computed": len(cache), "message": message, "any_feasible": bool(feasible)}


# --------------------------------------------------------------------------- evaluators

def exact_path(scn: Scenario) -> bool:
    """Whether the scenario's points take the exact-statistics path."""
    return (scn.model == "linear" and scn.road.type == "highway"
            and scn.controller.type in EXACT_DESIGNS)


def _derived(scn: Scenario, values: dict) -> Scenario:
    return with_overrides(scn, values)


class SimulationEvaluator:
    """Active run per point against one passive run, judged by the verdict."""

    method = "simulation"

    def __init__(self, scn: Scenario, scenario_path: str):
        from savgs_rig.studies.compare import _one

        self.scn, self.path = scn, scenario_path
        self.passive, _ = _one(with_overrides(scn, {"controller.type": "passive"}),
                               scenario_path)

    def __call__(self, values: dict) -> dict:
        from savgs_rig.studies.compare import _one, comparison_result

        p_acc = self.passive["rms"]["body_acc"]
        try:
            scn = _derived(self.scn, values)
            active, _ = _one(scn, self.path)
        except (InputError, RunError, ArithmeticError, ValueError, RuntimeError) as exc:
            return {"values": values, "status": "failed", "error": str(exc).splitlines()[0],
                    "body_acc": None, "objective": FAILED, "feasible": False, "checks": {}}
        r = comparison_result(scn, self.path, self.passive, active, None, 0.0)
        f, ok = score(active["rms"]["body_acc"], p_acc, r["checks"])
        return {"values": values, "status": "ok", "error": None,
                "body_acc": active["rms"]["body_acc"],
                "improvement_pct": r["improvement_pct"]["body_acc"], "objective": f,
                "feasible": ok, "checks": {c["name"]: c["passed"] for c in r["checks"]},
                "check_list": r["checks"]}


#: The exact path's checks, named as the verdict's (``sweep.judge``'s definitions on
#: the stationary statistics): name -> how each is read from the exact columns.
EXACT_NOT_JUDGED = ("tyre_liftoff", "strut_stop", "arm_stop")


class ExactEvaluator:
    """Exact closed-loop statistics per point (linear model, white-noise highway)."""

    method = "exact"

    def __init__(self, scn: Scenario, scenario_path: str):
        from savgs_rig.model import linear_model as lmod
        from savgs_rig.studies.sweep.judge import passive_stats
        from savgs_rig.studies.sweep.settings import sweep_context

        self.scn, self.path = scn, scenario_path
        ctx = sweep_context(scn, None)
        self.y2_max = ctx.cfg.y2_max
        self.passive = passive_stats(ctx, lmod.build_linear_model(ctx.cfg,
                                                                  k_eq_form=scn.k_eq_form))

    def __call__(self, values: dict) -> dict:
        from savgs_rig.studies.sweep.exact import exact_results
        from savgs_rig.studies.sweep.points import Point

        try:
            scn = _derived(self.scn, values)
            res = exact_results([Point(0, values, scn)])[0]
        except (InputError, ArithmeticError, ValueError, RuntimeError) as exc:
            res = {"status": "failed", "error": str(exc).splitlines()[0]}
        m = res.get("metrics") or {}
        if res["status"] != "ok" or not m.get("exact.stable"):
            return {"values": values, "status": "failed",
                    "error": res.get("error") or "unstable loop", "body_acc": None,
                    "objective": FAILED, "feasible": False, "checks": {}}
        p = self.passive
        travel = m["exact.rms_susp_defl"]
        if travel is None or not math.isfinite(travel):
            travel = m["exact.rms_strut_defl"]
        checks = [
            _check("tyre_defl", p["rms_tyre_defl"], m["exact.rms_tyre_defl"],
                   p["rms_tyre_defl"], "m", "rms not larger than passive's"),
            _check("rattle_space", p["rms_susp_defl"], travel, self.y2_max / 3.0, "m",
                   "susp_defl rms <= y2_max/3 (exact, stationary)"),
            {"name": "link_range", "passive": None, "active": m["exact.link_angle_3sigma"],
             "limit": None, "unit": "rad", "rule": "nominal +- 3 sigma inside the range",
             "passed": bool(m["exact.link_in_range"])},
            {"name": "link_speed", "passive": None, "active": m["exact.link_speed_peak"],
             "limit": None, "unit": "rad/s", "rule": "3-sigma speed within the actuator's",
             "passed": not m["exact.over_speed"]},
            {"name": "link_torque", "passive": None, "active": m["exact.link_torque_peak"],
             "limit": None, "unit": "N m", "rule": "3-sigma torque within the actuator's",
             "passed": not m["exact.over_torque"]},
        ]
        checks += [{"name": n, "passive": None, "active": None, "limit": None, "unit": "",
                    "rule": "not defined for the stationary statistics", "passed": None}
                   for n in EXACT_NOT_JUDGED]
        body = m["exact.rms_body_acc"]
        checks.insert(0, _check("body_acc", p["rms_body_acc"], body, p["rms_body_acc"],
                                "m/s^2", "rms improvement over passive >= 0 %"))
        f, ok = score(body, p["rms_body_acc"], checks)
        return {"values": values, "status": "ok", "error": None, "body_acc": body,
                "improvement_pct": m["exact.pc_body_acc"], "objective": f, "feasible": ok,
                "checks": {c["name"]: c["passed"] for c in checks}, "check_list": checks}


def _check(name, passive, active, limit, unit, rule) -> dict:
    ok = bool(active <= limit * (1.0 + 1e-9) + 1e-15)
    return {"name": name, "passive": passive, "active": active, "limit": limit,
            "unit": unit, "rule": rule, "passed": ok}


# --------------------------------------------------------------------------- the command

def optimise(scn: Scenario, *, scenario_path: str, vary: list[str] | None = None,
             cutoff: bool = False, horizon: bool = False, max_evals: int = MAX_EVALS,
             decades: float = WEIGHT_DECADES) -> dict:
    """Search the scenario's controller fields; the optimise.json content (without
    files) plus ``trajectory`` and ``best_scenario`` (the best point's Scenario)."""
    from savgs_rig.studies.compare import run_comparison

    t0 = time.perf_counter()
    decs = decisions(scn, vary, cutoff=cutoff, horizon=horizon, decades=decades)
    try:  # the start must itself be a valid scenario
        with_overrides(scn, {d.field: d.start for d in decs})
    except InputError as exc:
        raise UsageError(f"--vary: {exc}") from None
    ev = (ExactEvaluator if exact_path(scn) else SimulationEvaluator)(scn, scenario_path)
    found = search(ev, decs, max_evals)
    best, start = found["best"], found["trajectory"][0]
    best_scn = with_overrides(scn, best["values"])
    compare, _ = run_comparison(best_scn, scenario_path=scenario_path)
    return {
        "scenario": {"name": scn.name, "path": scenario_path},
        "model": scn.model,
        "controller_type": scn.controller.type,
        "method": {"search": "scipy.optimize.minimize Nelder-Mead (bounded) on log10 of "
                             "the fields, penalised objective",
                   "evaluation": ev.method,
                   "objective": "rms body_acc active / passive, + "
                                f"{PENALTY:g} + sum of relative violations of failed "
                                "constraint checks",
                   "significant_digits": SIGNIFICANT,
                   "scipy_message": found["message"]},
        "decisions": [{"field": d.field, "start": d.start, "lower": 10.0 ** d.lo,
                       "upper": 10.0 ** d.hi} for d in decs],
        "max_evals": max_evals,
        "evaluations": found["evaluations"],
        "computed": found["computed"],
        "feasible_found": found["any_feasible"],
        "start": _brief(start),
        "best": _brief(best),
        "compare": compare,
        "search_wall_s": time.perf_counter() - t0,
        "trajectory": found["trajectory"],
        "best_scenario": best_scn,
    }


def _brief(rec: dict) -> dict:
    return {k: rec.get(k) for k in ("evaluation", "values", "body_acc", "improvement_pct",
                                     "objective", "feasible", "checks")}


CHECK_NAMES = ("body_acc", "tyre_defl", "tyre_liftoff", "strut_stop", "arm_stop",
               "rattle_space", "link_range", "link_speed", "link_torque")


def trajectory_csv(result: dict) -> str:
    """trajectory.csv: one row per evaluation (values, objective, each check)."""
    import csv
    import io

    fields = [d["field"] for d in result["decisions"]]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["evaluation", "cached", "status", *fields, "body_acc", "improvement_pct",
                "objective", "feasible", *[f"check.{n}" for n in CHECK_NAMES], "error"])

    def cell(v):
        if v is None:
            return ""
        if isinstance(v, bool):
            return "pass" if v else "fail"
        return repr(v) if isinstance(v, float) else str(v)

    for r in result["trajectory"]:
        ch = r.get("checks") or {}
        w.writerow([r["evaluation"], "true" if r["cached"] else "false", r["status"],
                    *[cell(r["values"][f]) for f in fields], cell(r["body_acc"]),
                    cell(r.get("improvement_pct")), cell(r["objective"]),
                    "true" if r["feasible"] else "false",
                    *[cell(ch.get(n)) for n in CHECK_NAMES], r.get("error") or ""])
    return buf.getvalue()


def best_yaml(text: str, data: dict, values: dict, *, source: str, evaluations: int) -> str:
    """best.yaml: the base file's data (with its ``--set`` overrides) and the found
    values, as YAML; the base file's leading comment block is kept, under a header
    saying so (comments inside the body are not kept: the data is written anew). A
    vehicle file named by ``configuration`` is written as an absolute path (best.yaml
    is read from its output folder, not the base file's)."""
    import copy
    from pathlib import Path

    import yaml

    from savgs_rig.vehicle.files import is_vehicle_path

    data = copy.deepcopy(data)
    cfg = data.get("configuration")
    if isinstance(cfg, str) and is_vehicle_path(cfg):  # best.yaml lives in another folder
        data["configuration"] = str(Path(cfg).resolve())
    for key, v in values.items():
        node = data
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = v
    lead = []
    for line in text.splitlines():
        if line.startswith("#") or not line.strip():
            lead.append(line)
        else:
            break
    shown = ", ".join(f"{k} = {v:g}" for k, v in values.items())
    head = [f"# savgs-rig optimise of {source} ({evaluations} evaluations): {shown}.",
            "# The base file's leading comments follow unchanged: they describe the base",
            "# file's values, not the ones found (see optimise.json for those results).",
            "#"]
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None)
    return "\n".join(head + lead).rstrip() + "\n" + body


BEST, TRAJECTORY, RESULT = "best.yaml", "trajectory.csv", "optimise.json"


def write_outputs(folder, result: dict, yaml_text: str) -> dict:
    """Write best.yaml, trajectory.csv and optimise.json into ``folder`` as a whole:
    each to an exclusive temporary file first, then renamed in with Ctrl-C held off,
    optimise.json last (its presence means the three are complete). The folder's
    lock (``results.outputs.FolderLock``) keeps a second command out meanwhile."""
    import os
    from pathlib import Path

    from savgs_rig.results import outputs as o

    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise o.OutputError(f"{folder}: cannot create the folder: "
                            f"{exc.strerror or exc}") from None
    doc = {k: v for k, v in result.items() if k not in ("trajectory", "best_scenario")}
    doc["files"] = [BEST, TRAJECTORY, RESULT]
    texts = {BEST: yaml_text, TRAJECTORY: trajectory_csv(result),
             RESULT: o.json_text(doc) + "\n"}
    with o.FolderLock(folder):
        temps = {}
        try:
            for name, text in texts.items():
                fd, t = o.create_temp(folder, name)
                temps[name] = t
                o.write_fd(fd, text.encode(), path=t.path)
            with o.sigint_blocked():
                for name in (BEST, TRAJECTORY, RESULT):
                    os.replace(temps.pop(name).path, folder / name)
        finally:
            for t in temps.values():
                try:
                    os.unlink(t.path)
                except OSError:
                    pass
    return {n: folder / n for n in texts}


def format_result(result: dict) -> str:
    """The console summary: start, best, evaluations and the best's verdict."""
    s, b = result["start"], result["best"]

    def vals(r):
        return ", ".join(f"{k.rsplit('.', 1)[-1]} {v:.4g}" for k, v in r["values"].items())

    def line(label, r):
        acc = "n/a" if r["body_acc"] is None else f"{r['body_acc']:.5g} m/s^2"
        imp = r.get("improvement_pct")
        imp = "n/a" if imp is None else f"{imp:+.2f} %"
        return (f"  {label:<6}{vals(r)}: body_acc {acc} ({imp} vs passive), "
                f"{'feasible' if r['feasible'] else 'infeasible'}")

    c = result["compare"]
    verdict = "PASSED" if c["passed"] else "FAILED: " + "; ".join(c["reasons"])
    return "\n".join([
        f"{result['scenario']['name']}: optimise {result['controller_type']} on "
        f"{result['model']} ({result['method']['evaluation']}), "
        f"{result['evaluations']} evaluations ({result['computed']} computed) in "
        f"{result['search_wall_s']:.1f} s",
        line("start", s), line("best", b),
        f"  best's compare verdict: {verdict}"])


def add_arguments(p) -> None:
    """The ``optimise`` subcommand's arguments."""
    p.add_argument("scenario", help="scenario YAML file (an active controller)")
    p.add_argument("--out", help="output directory (default runs/<scenario name>-optimise)")
    p.add_argument("--vary", action="append", default=None, metavar="FIELD",
                   help="a dotted scenario field to search (log scale; repeatable; default "
                        "r1 and r3, and link_stroke_weight and command_weight for "
                        "lqr_filter_aware)")
    p.add_argument("--cutoff", action="store_true", help="also search controller.cutoff_hz")
    p.add_argument("--horizon", action="store_true",
                   help="also search controller.mpc.horizon_s (mpc, mpc_preview)")
    p.add_argument("--max-evals", type=int, default=MAX_EVALS, metavar="N",
                   help=f"evaluations at most, cached repeats included (default {MAX_EVALS})")
    p.add_argument("--decades", type=float, default=WEIGHT_DECADES, metavar="D",
                   help=f"search each weight over its value +- D decades (default "
                        f"{WEIGHT_DECADES:g}; the cut-off and horizon +- {TIME_DECADES:g})")
    p.add_argument("--model", choices=("linear", "multibody"), default=None,
                   help="the model to search on (default the scenario's)")
    p.add_argument("--set", dest="overrides", action="append", default=[],
                   metavar="KEY=VALUE", help="override a scenario field (dotted path)")


def command(args) -> int:
    """Run ``savgs-rig optimise``: exit 0 when the best point's compare verdict
    passes, 1 when it does not (or no feasible point was found)."""
    from savgs_rig.results.outputs import check_folder, default_folder
    from savgs_rig.scenario import load_scenario

    overrides = list(args.overrides)
    if args.model:
        overrides.append(f"model={args.model}")
    scn, text, data = load_scenario(args.scenario, overrides)
    names = (BEST, TRAJECTORY, RESULT)
    out = check_folder(args.out, names) if args.out else \
        check_folder(default_folder(scn.name + "-optimise"), names, what="")
    result = optimise(scn, scenario_path=args.scenario, vary=args.vary, cutoff=args.cutoff,
                      horizon=args.horizon, max_evals=args.max_evals, decades=args.decades)
    yml = best_yaml(text, data, result["best"]["values"], source=args.scenario,
                    evaluations=result["evaluations"])
    written = write_outputs(out, result, yml)
    print(format_result(result))
    print("wrote " + ", ".join(str(p) for p in written.values()))
    return 0 if result["compare"]["passed"] and result["feasible_found"] else 1
