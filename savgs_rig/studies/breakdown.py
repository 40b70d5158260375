"""What each piece of hardware realism costs a design: the verdict step by step.

``savgs-rig breakdown SCENARIO`` runs the scenario's design passive against active
(:func:`studies.compare.run_comparison`, the verdict of ``compare``) in a sequence
of hardware settings:

- ``cumulative``: from the thesis's idealised hardware (:data:`IDEAL`: the
  continuous servo with speed feed-forward, the exact state, no friction) the
  realisms of :func:`realisms` are switched on one after another; the last row is
  the realistic hardware the scenario runs (the servo's frames off: 1 kHz, or for an
  MPC one frame per QP step, :func:`fast_frame_rate`);
- ``without``: the realistic hardware with one realism switched off (what removing
  that one piece would give back);
- ``loop_gain``: the realistic hardware with the servo's internal loop gain (an
  assumption of ``hardware.hobby_servo``: the datasheet's step times do not identify
  it) varied.

Each row names its overrides (``savgs-rig compare SCENARIO --set KEY=VALUE ...``
reruns it). The passive run of a row has the row's friction (``compare`` sets only
the controller type), so each improvement is against a passive rig with the same
friction; its body-acceleration rms is in the row.
"""

from __future__ import annotations

import dataclasses
import time

from savgs_rig.hardware.servo_mechanics import MIN_REFLECTED_INERTIA
from savgs_rig.scenario import Scenario, with_overrides
from savgs_rig.studies.compare import run_comparison

#: The thesis's idealised hardware.
IDEAL: dict[str, object] = {
    "controller.actuator": "servo_ideal",
    "sensors": "ideal",
    "controller.state": "measured",
    "controller.estimator": {},          # the exact state: no estimator tuning
    "friction.strut": "none",
    "friction.rail_coulomb_N": 0.0,
}

#: The realistic MG996R with every feature beyond its position loop off: frames at
#: 1 kHz, no deadband, backlash, gear friction or rotor inertia.
SERVO_LOOP_ONLY: dict[str, object] = {
    "controller.actuator": "mg996r",
    "controller.servo.frame_rate_hz": 1000.0,
    "controller.servo.deadband_us": 0.0,
    "controller.servo.backlash_deg": 0.0,
    "controller.servo.gear_friction_N_m": 0.0,
    "controller.servo.reflected_inertia_kg_m2": 0.0,
}

#: The file breakdown writes.
BREAKDOWN = "breakdown.json"

#: Loop gains of the ``loop_gain`` rows [1/s] (the model's 200 1/s is an assumption).
LOOP_GAINS = (50.0, 100.0, 400.0)


@dataclasses.dataclass(frozen=True)
class Realism:
    """One piece of realism: its label, the overrides that switch it on (on top of
    the rows before it) and those that switch it off (on the realistic hardware)."""

    label: str
    on: dict[str, object]
    off: dict[str, object]
    off_label: str | None = None   # the "without" row's label, when not "- label"


def fast_frame_rate(scn: Scenario) -> float:
    """The servo's frame rate [Hz] of the rows without the frames: 1 kHz (the schema's
    fastest), or for an MPC one frame per QP step (its decisions are held over whole
    steps: ``controller.mpc.step_s``, default the control period)."""
    c = scn.controller
    if c.type not in ("mpc", "mpc_preview"):
        return SERVO_LOOP_ONLY["controller.servo.frame_rate_hz"]
    step = c.mpc.step_s if c.mpc.step_s is not None else scn.control_dt
    return 1.0 / step


def realisms(scn: Scenario) -> list[Realism]:
    """The realisms in the order the cumulative breakdown switches them on; "on"
    takes the scenario's own values, so the last cumulative row is what it runs."""
    s = scn.controller.servo
    strut, rail = scn.friction.applied(scn.model, scn.controller.actuator)
    sensors = scn.sensors if isinstance(scn.sensors, str) else scn.sensors.model_dump()
    servo_on = {"controller.actuator": "mg996r", "sensors": "ideal",
                "controller.state": "measured", "controller.estimator": {}}
    estimator = scn.controller.estimator.model_dump(exclude_unset=True)
    servo_on.update(SERVO_LOOP_ONLY)
    fast = fast_frame_rate(scn)
    servo_on["controller.servo.frame_rate_hz"] = fast
    # The rig's physical servo needs a gear inertia its step resolves
    # (hardware.servo_mechanics.MIN_REFLECTED_INERTIA); the linear model takes none.
    j_min = MIN_REFLECTED_INERTIA if scn.model == "multibody" else 0.0
    servo_on["controller.servo.reflected_inertia_kg_m2"] = j_min
    if j_min == 0.0:
        inertia = "no inertia"
    else:
        from savgs_rig.hardware.hobby_servo import HobbyServoMG996R
        from savgs_rig.runner import servo_parameters

        tc = HobbyServoMG996R.from_parameters(dataclasses.replace(
            servo_parameters(scn), reflected_inertia=j_min)).time_constant
        inertia = (f"gear inertia {j_min:g} kg m^2, the least the rig accepts; its "
                   f"{tc * 1e6:.0f} us time constant is not resolved at the rig's steps")
    rows = [
        Realism(f"MG996R position loop ({fast:g} Hz frames; no deadband, backlash, "
                f"friction; {inertia})", servo_on, {"controller.actuator": "servo_ideal"}),
        Realism("rotor inertia", {"controller.servo.reflected_inertia_kg_m2":
                                  s.reflected_inertia_kg_m2},
                {"controller.servo.reflected_inertia_kg_m2": j_min}),
        Realism("gear friction", {"controller.servo.gear_friction_N_m": s.gear_friction_N_m},
                {"controller.servo.gear_friction_N_m": 0.0}),
        Realism(f"{s.frame_rate_hz:g} Hz command frames",
                {"controller.servo.frame_rate_hz": s.frame_rate_hz},
                {"controller.servo.frame_rate_hz": fast}),
        Realism("deadband", {"controller.servo.deadband_us": s.deadband_us},
                {"controller.servo.deadband_us": 0.0}),
        Realism("backlash", {"controller.servo.backlash_deg": s.backlash_deg},
                {"controller.servo.backlash_deg": 0.0}),
    ]
    if scn.model == "multibody":
        rows += [
            Realism(f"strut friction ({strut})", {"friction.strut": strut},
                    {"friction.strut": "none"}),
            Realism(f"rail friction {rail:g} N", {"friction.rail_coulomb_N": rail},
                    {"friction.rail_coulomb_N": 0.0}),
        ]
    rows += [
        Realism("estimator on exact readings",
                {"controller.state": "estimated", "controller.estimator": estimator},
                {"controller.state": "measured", "sensors": "ideal",
                 "controller.estimator": {}},
                off_label="- estimator and sensors (the exact state)"),
        Realism("sensor noise, quantisation, bias (no delay)",
                {"sensors": {"delay_samples": 0}}, {"sensors": "ideal"}),
        Realism("sensor delay", {"sensors": sensors},
                {"sensors": {"delay_samples": 0}}),
    ]
    return rows


@dataclasses.dataclass(frozen=True)
class Row:
    """One comparison of the breakdown (improvements over passive [%])."""

    table: str
    label: str
    overrides: dict[str, object]
    body_acc_pct: float | None
    tyre_defl_pct: float | None
    strut_defl_pct: float | None
    body_acc_wk_pct: float | None
    passive_body_acc: float | None
    passed: bool
    reasons: list[str]
    error: str | None = None


def _row(scn: Scenario, path: str, table: str, label: str, overrides: dict) -> Row:
    try:
        result, _ = run_comparison(with_overrides(scn, overrides), scenario_path=path,
                                   other_configuration=False)
    except Exception as exc:  # a row that cannot run is a row of the table, not a crash
        return Row(table, label, dict(overrides), None, None, None, None, None, False,
                   [], error=f"{type(exc).__name__}: {exc}")
    imp = result["improvement_pct"]
    return Row(table=table, label=label, overrides=dict(overrides),
               body_acc_pct=imp["body_acc"], tyre_defl_pct=imp["tyre_defl"],
               strut_defl_pct=imp["strut_defl"], body_acc_wk_pct=imp.get("body_acc_wk"),
               passive_body_acc=result["passive"]["rms"]["body_acc"],
               passed=result["passed"], reasons=list(result["reasons"]))


def breakdown(scn: Scenario, scenario_path: str, tables=("cumulative", "without", "loop_gain"),
              progress=None) -> dict:
    """Every row of the breakdown; {"rows": [...], "wall_s": ...}."""
    t0 = time.perf_counter()
    steps = realisms(scn)
    plan: list[tuple[str, str, dict]] = []
    if "cumulative" in tables:
        acc = dict(IDEAL)
        plan.append(("cumulative", "idealised (the thesis's hardware)", dict(acc)))
        for r in steps:
            acc = {**acc, **r.on}
            plan.append(("cumulative", f"+ {r.label}", dict(acc)))
    if "without" in tables:
        plan.append(("without", "realistic (as the scenario runs)", {}))
        for r in steps[1:]:
            plan.append(("without", r.off_label or f"- {r.label}", dict(r.off)))
    if "loop_gain" in tables:
        for g in LOOP_GAINS:
            plan.append(("loop_gain", f"servo loop gain {g:g} 1/s",
                         {"controller.servo.loop_gain_per_s": g}))
    rows = []
    for table, label, ov in plan:
        row = _row(scn, scenario_path, table, label, ov)
        rows.append(row)
        if progress is not None:
            progress(format_row(row))
    return {"scenario": {"name": scn.name, "path": scenario_path}, "model": scn.model,
            "configuration": scn.configuration,
            "rows": [dataclasses.asdict(r) for r in rows],
            "wall_s": time.perf_counter() - t0}


def _pct(v) -> str:
    return "n/a" if v is None else f"{v:+.1f} %"


def format_row(r: Row) -> str:
    verdict = "error: " + r.error if r.error else ("passes" if r.passed else
                                                   "fails: " + "; ".join(
                                                       x.split(":")[0] for x in r.reasons))
    return (f"| {r.label} | {_pct(r.body_acc_pct)} | {_pct(r.body_acc_wk_pct)} | "
            f"{_pct(r.tyre_defl_pct)} | {_pct(r.strut_defl_pct)} | {verdict} |")


def format_breakdown(result: dict) -> str:
    """Markdown tables, one per table of the breakdown."""
    out = [f"{result['scenario']['name']}: {result['model']} {result['configuration']}"]
    head = ("| hardware | body acc | body acc (Wk) | tyre defl | strut defl | verdict |\n"
            "|---|---|---|---|---|---|")
    for table in ("cumulative", "without", "loop_gain"):
        rows = [Row(**r) for r in result["rows"] if r["table"] == table]
        if rows:
            out += ["", f"{table}:", head, *(format_row(r) for r in rows)]
    return "\n".join(out)
