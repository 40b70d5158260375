"""Designs for the realistic MG996R hobby servo on the bump (issue 9, item 5).

Each candidate is a set of scenario overrides on a bump scenario with
``controller.actuator: mg996r``; :func:`evaluate` runs it and its passive twin on
the same road and start and returns the verdict (``results.verdict``) with the
numbers that explain it:

* improvements of body acceleration, tyre and strut deflection over passive [%];
* the body acceleration split at 10 Hz (:func:`band_split`): the frames' bursts
  land above it (a 50 Hz staircase), the design's intended effect below it;
* link extremes [deg], speed peak [rad/s], time the servo sat inside its deadband
  with the motor off [s] (``link.time_in_deadband_s``, the hobby servo's own count).

:func:`search` runs a small grid of candidates (tens, not thousands) on the linear
model and re-runs the best few on the rig. ``python -m savgs_rig.studies.servo_design
SCENARIO`` prints the table; notes/hardware-design.md has the results.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from savgs_rig import runner
from savgs_rig.results import metrics, verdict
from savgs_rig.scenario import Scenario, load_scenario, with_overrides

SPLIT_HZ = 10.0   # [Hz] band split: the bump's content (f_r 1.98 Hz, body and wheel modes
#                   below 10 Hz on the mini rig) against the 50 Hz frame bursts


# The hobby servo is stepped at the control period and its speed held over it (the
# linear model and the rig both): its 5 ms loop (1/MG996R_LOOP_GAIN) is resolved only
# with a control step of 1 ms or less. The shipped C1 design: -78.9 % at 4 ms, -102.7 %
# at 2 ms, -109.2 % at 1 ms, -107.9 % at 0.5 ms; at 20 ms (the frame) +14.5 %, an
# artefact of spreading each burst over the whole frame. The search runs at 1 ms.
RESOLVED = ["controller.control_dt_s=0.001", "timestep_s=0.001"]


def band_split(signal, dt: float, split_hz: float = SPLIT_HZ) -> tuple[float, float]:
    """rms of ``signal`` below and above ``split_hz`` [same unit as signal].

    An ideal (FFT) split over the whole run; by Parseval the two squares add up
    to the whole rms squared.
    """
    x = np.asarray(signal, dtype=float)
    spec = np.fft.rfft(x)
    f = np.fft.rfftfreq(x.size, dt)
    low = np.fft.irfft(np.where(f < split_hz, spec, 0.0), x.size)
    return metrics.rms(low), metrics.rms(x - low)


def _summary(scn: Scenario) -> tuple[dict, object]:
    t0 = time.perf_counter()
    setup, trace, _ = runner.execute(scn)
    return runner.summarise(setup, trace, scenario_path=scn.name,
                            total_wall_s=time.perf_counter() - t0), trace


def evaluate(base: Scenario, overrides: dict, passive: tuple[dict, object] | None = None,
             min_improvement: float = 0.0) -> dict:
    """One candidate against passive on ``base`` with ``overrides`` (a row of the table).

    Returns a dict: ``overrides``, ``passed``, ``reasons``, ``improvement_pct``
    (body_acc, tyre_defl, strut_defl, susp_defl), ``body_acc_low``/``_high`` and the
    passive's (rms below/above :data:`SPLIT_HZ` [m/s^2]), ``link_deg`` (min, max),
    ``speed_peak_rad_s``, ``torque_peak_N_m``, ``time_in_deadband_s``,
    ``time_at_command_speed_limit_s``; ``error`` when the run failed.
    """
    scn = with_overrides(base, overrides)
    if passive is None:
        passive = _summary(with_overrides(scn, {"controller.type": "passive"}))
    p_sum, p_tr = passive
    try:
        a_sum, a_tr = _summary(scn)
    except (runner.RunError, ValueError, ArithmeticError) as exc:
        return {"overrides": overrides, "error": f"{type(exc).__name__}: {exc}"}
    imp = metrics.compare_block(p_sum, a_sum, None)
    checks = verdict.checks(p_sum, a_sum, imp, min_improvement)
    dt = float(a_tr.t[1] - a_tr.t[0])
    lo, hi = band_split(a_tr.body_acc, dt)
    plo, phi = band_split(p_tr.body_acc, dt)
    link = a_sum.get("link") or {}
    return {
        "overrides": overrides,
        "model": scn.model,
        "passed": all(c.passed for c in checks),
        "reasons": verdict.failure_reasons(checks),
        "improvement_pct": {k: imp[k] for k in ("body_acc", "tyre_defl", "strut_defl",
                                                "susp_defl")},
        "body_acc_low": lo, "body_acc_high": hi,
        "passive_body_acc_low": plo, "passive_body_acc_high": phi,
        "link_deg": [math.degrees(float(np.min(a_tr.link_angle))),
                     math.degrees(float(np.max(a_tr.link_angle)))],
        "speed_peak_rad_s": link.get("speed_peak_rad_per_s"),
        "torque_peak_N_m": link.get("torque_peak_N_m"),
        "time_in_deadband_s": link.get("time_in_deadband_s"),
        "time_at_command_speed_limit_s": link.get("time_at_command_speed_limit_s"),
    }


def _decades(lo: float, hi: float, per: int = 1) -> list[float]:
    n = int(round((math.log10(hi) - math.log10(lo)) * per))
    return [float(f"{10 ** (math.log10(lo) + i / per):.3g}") for i in range(n + 1)]


def candidates(base: Scenario) -> list[tuple[str, dict]]:
    """The grid of candidate designs (label, overrides) for ``base`` (module notes).

    (a) the thesis's plant LQR with the filter opened (2, 5, 20, 50 Hz), r1 and r3
        over decades; (b) the filter-aware design at the shipped 0.7 Hz and at
        higher cut-offs, command weight raised (a gentler link); (d) both with the
        control synchronised to the servo's frames (control_dt_s 0.02).
    """
    out: list[tuple[str, dict]] = [("shipped", {})]
    for fc in (2.0, 5.0, 20.0, 50.0):
        for r1 in _decades(1e-8, 1e-5):
            for r3 in (1e-2, 1.0, 1e2):
                out.append(("a plant LQR", {
                    "controller.type": "lqr", "controller.cutoff_hz": fc,
                    "controller.weights": {"r1": r1, "r2": 1.0, "r3": r3},
                    "controller.link_stroke_weight": None,
                    "controller.command_weight": None}))
    c = base.controller
    for fc in (0.7, 2.0, 5.0):
        for rv in _decades(1.78e-14, 1.78e-8):
            for qa in (c.link_stroke_weight, 10 * c.link_stroke_weight):
                out.append(("b filter-aware", {
                    "controller.cutoff_hz": fc, "controller.command_weight": rv,
                    "controller.link_stroke_weight": qa}))
    return out


SERVO_VARIANTS = {   # controller.servo overrides (notes/hardware-design.md)
    "as modelled": {}, "no backlash": {"controller.servo.backlash_deg": 0.0},
    "no deadband": {"controller.servo.deadband_us": 0.0},
    "frames 5 ms": {"controller.servo.frame_rate_hz": 200.0},
    "frames 1 ms": {"controller.servo.frame_rate_hz": 1000.0},
    "frames 1 ms, no deadband": {"controller.servo.frame_rate_hz": 1000.0,
                                 "controller.servo.deadband_us": 0.0},
    "loop gain 50 1/s": {"controller.servo.loop_gain_per_s": 50.0},
    "loop gain 20 1/s": {"controller.servo.loop_gain_per_s": 20.0},
}


def sensitivity(scenario_path: str, designs: dict[str, dict], progress=print) -> list[dict]:
    """Each design of ``designs`` (label: overrides) with each of :data:`SERVO_VARIANTS`,
    linear model, mg996r, control at 1 ms; rows as :func:`evaluate`."""
    base, _, _ = load_scenario(scenario_path, ["controller.actuator=mg996r", "model=linear"]
                               + RESOLVED)
    passive = _summary(with_overrides(base, {"controller.type": "passive"}))
    rows = []
    for name, servo in SERVO_VARIANTS.items():
        for label, o in designs.items():
            r = evaluate(base, {**servo, **o}, passive)
            r["label"] = f"{name}: {label}"
            rows.append(r)
            progress(r["label"] + " " + _line(r))
    return rows


GENTLEST = {"controller.command_weight": 1.78e-8, "controller.link_stroke_weight": 1.78e-9}


def _key(row: dict) -> float:
    if "error" in row:
        return -math.inf
    imp = row["improvement_pct"]["body_acc"]
    return -math.inf if imp is None else imp


def search(scenario_path: str, overrides: list[str] | None = None, verify_top: int = 4,
           progress=print) -> dict:
    """Grid :func:`candidates` on the linear model (mg996r), best ``verify_top`` on the rig.

    Returns {"linear": rows, "multibody": rows}; rows as :func:`evaluate`.
    """
    ov = ["controller.actuator=mg996r", "model=linear"] + RESOLVED + list(overrides or [])
    base, _, _ = load_scenario(scenario_path, ov)
    passive = _summary(with_overrides(base, {"controller.type": "passive"}))
    rows = []
    for label, o in candidates(base):
        r = evaluate(base, o, passive)
        r["label"] = label
        rows.append(r)
        progress(_line(r))
    good = sorted((r for r in rows if "error" not in r and
                   not any(n.startswith(("tyre", "rattle", "link")) for n in r["reasons"])),
                  key=_key, reverse=True)
    # the rig at its default step; control_dt_s stays 1 ms
    rig = with_overrides(base, {"model": "multibody", "timestep_s": 0.0005})
    rig_passive = _summary(with_overrides(rig, {"controller.type": "passive"}))
    checked = []
    for r in good[:verify_top]:
        v = evaluate(rig, r["overrides"], rig_passive)
        v["label"] = r["label"]
        checked.append(v)
        progress("rig " + _line(v))
    return {"linear": rows, "multibody": checked}


def _line(r: dict) -> str:
    if "error" in r:
        return f"{r.get('label', '')}: {json.dumps(r['overrides'])}: {r['error']}"
    i = r["improvement_pct"]
    return (f"{r.get('label', ''):<15} acc {i['body_acc']:+7.1f}% tyre {i['tyre_defl']:+7.1f}% "
            f"strut {i['strut_defl']:+7.1f}%  acc<10Hz {r['body_acc_low']:.4f} "
            f">10Hz {r['body_acc_high']:.4f}  link {r['link_deg'][0]:.1f}..{r['link_deg'][1]:.1f}"
            f" deg  dead {r['time_in_deadband_s']} s  {'PASS' if r['passed'] else 'fail'}  "
            f"{json.dumps(r['overrides'])}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m savgs_rig.studies.servo_design",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--verify-top", type=int, default=4)
    ap.add_argument("--json", help="write the rows to this file")
    ap.add_argument("--sensitivity", action="store_true",
                    help="the servo variants instead of the design search")
    a = ap.parse_args(argv)
    if a.sensitivity:
        out = {"sensitivity": sensitivity(a.scenario, {"shipped": {}, "gentlest": GENTLEST})}
    else:
        out = search(a.scenario, a.set, a.verify_top)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
