"""Benchmark of the active rig (issue 4's speed targets): `savgs-rig bench active`.

Measured in one process, each number the best of ``repeats`` interleaved runs (the
machines are shared and noisy):

- the active loop's cost per physics step (``simulate_multibody``'s ``wall_s /
  steps`` with the LQR, the SAVGS block and the servo model in the loop) against
  bare ``mujoco.mj_step(m, d, n)`` on the same model from the same equilibrium
  (target: at most 1.5x), at the shipped scenario's settings (1 ms physics,
  1 kHz control: one control call per physics step) and at 1 kHz control on a
  0.5 ms physics step (the rig's default step);
- the active 8 s bump with the reduced servo end to end (scenario to Trace:
  design, build, statics, equilibrium, loop) against real time (target: at least
  10x faster);
- the same loop with the DC motor (thesis and datasheet sets) in place of the
  servo, and the control call's own cost (measurement dict, state, LQR, block,
  actuator);
- ``mg996r_rig``: the shipped scenario with ``controller.actuator=mg996r``, the link
  on the physical servo (``sim/rig/link_servo.py``; target: loop at most
  :data:`RATIO_MAX_SERVO` x bare), its bare step measured on the same model (the
  servo's bodies and constraints, the link unlocked and its gear placed as in a run,
  the tighter solver tolerance); ``bare_vs_kinematic`` is that bare step over the
  kinematic rig's.
"""

from __future__ import annotations

import sys
import time

from savgs_rig import runner
from savgs_rig.paths import REPO_ROOT
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import loop as mbody
from savgs_rig.sim.trace import Trace

# The idealised cases run the thesis's rig (servo_ideal, exact state, no friction);
# ``mg996r_rig`` runs the shipped scenario as it is: the realistic hardware (the
# physical MG996R, the sensors and the Kalman estimator, sticking friction).
SCENARIO = REPO_ROOT / "scenarios" / "thesis-bump-c1.yaml"
REALISTIC = REPO_ROOT / "scenarios" / "bump-c1.yaml"


def _bare_step_cost(cfg, exciter: str, timestep: float, steps: int,
                    physical_servo: bool = False) -> float:
    from savgs_rig.bench.multibody import _bare_step_cost as bare

    if not physical_servo:
        rig = mb.build_rig(cfg, exciter=exciter, timestep=timestep)
        return bare(rig, mbody.settle(rig), steps)
    import mujoco

    from savgs_rig.hardware.servo_mechanics import mg996r_mechanics
    from savgs_rig.sim.rig.servo_command import place_gear

    rig = mb.build_rig(cfg, exciter=exciter, timestep=timestep,
                       link_servo=mg996r_mechanics())
    eq = mbody.settle(rig)
    m = rig.model
    d = mujoco.MjData(m)
    d.qpos[:] = eq.qpos
    place_gear(rig, d, eq.link_torque)
    d.eq_active[rig.id(mujoco.mjtObj.mjOBJ_EQUALITY, "link_lock")] = 0
    mujoco.mj_forward(m, d)
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, steps)
    return (time.perf_counter() - t0) / steps


def _active(overrides: list[str], path=SCENARIO) -> tuple[float, float, Trace]:
    """(loop cost per physics step [s], end-to-end wall [s], Trace) of one run."""
    scn, _, _ = load_scenario(path, ["model=multibody", *overrides])
    t0 = time.perf_counter()
    _, trace, _ = runner.execute(scn)
    e2e = time.perf_counter() - t0
    dg = trace.rig_diagnostics
    return dg.wall_s / dg.steps, e2e, trace


CASES = {
    # The shipped scenario as it is (0.5 ms physics, 2 ms control, servo).
    "servo_shipped": [],
    "servo_1ms": ["controller.actuator=servo_ideal", "timestep_s=0.001"],
    "servo_0.5ms": ["controller.actuator=servo_ideal", "timestep_s=0.0005",
                    "controller.control_dt_s=0.001"],
    "servo_0.25ms": ["controller.actuator=servo_ideal", "timestep_s=0.00025",
                     "controller.control_dt_s=0.001"],
    "servo_1ms_post": ["controller.actuator=servo_ideal", "timestep_s=0.001",
                       "road.exciter=post"],
    "dc_thesis_1ms": ["controller.actuator=dc_thesis", "timestep_s=0.001"],
    "dc_datasheet_1ms": ["controller.actuator=dc_datasheet", "timestep_s=0.001"],
    # The shipped scenario, scenarios/bump-c1.yaml, as it is (0.5 ms physics, 4 ms
    # control): the link on the physical servo, the sensors and the estimator, friction.
    "mg996r_rig": [],
}
"""Scenario overrides of each benchmarked case, by case name."""

RATIO_MAX = 1.5
"""Target: the active loop's cost per physics step at most this multiple of a bare ``mj_step``."""

RATIO_MAX_SERVO = 2.0
"""Target: the loop with the link on the physical servo at most this multiple of its bare step."""

REALTIME_FACTOR_MIN = 10.0
"""Target: the shipped active bump at least this many times faster than real time."""


def run_benchmark(verbose: bool = False, repeats: int = 3) -> dict:
    """Time the active bump on the rig.

    Parameters
    ----------
    verbose : bool
        Print one line per measurement to stderr as it completes.
    repeats : int
        Interleaved repetitions; the best of each is kept.

    Returns
    -------
    dict
        Per case (``servo_1ms``, ``servo_0.5ms``, ``servo_0.25ms`` (1 kHz control
        on 1, 0.5, 0.25 ms physics, cam), ``servo_1ms_post`` (the post exciter),
        ``dc_thesis_1ms``, ``dc_datasheet_1ms``): ``bare_step_us``, ``loop_step_us``, ``ratio``
        (loop / bare; target <= 1.5), ``control_call_us`` (the loop's extra time
        per control call), ``end_to_end_s``, ``realtime_factor`` (8 s / end to
        end); ``targets`` and ``targets_met`` for the servo at the shipped
        settings (``realtime_factor``) and for the best loop ratio; flat
        ``"<case>.<field>"`` copies of the headline numbers for printing.
    """
    scn, _, _ = load_scenario(SCENARIO, ["model=multibody"])
    cfg = runner.configuration_for(scn)
    best = _best_timings(scn, cfg, repeats, verbose)
    out = {"scenario": scn.name, "configuration": cfg.name, "exciter": scn.road.exciter,
           "duration_s": scn.duration_s}
    for key, b in best.items():
        out[key] = _case_result(b, scn.duration_s)
    out["mg996r_rig"]["bare_vs_kinematic"] = (out["mg996r_rig"]["bare_step_us"]
                                              / out["servo_shipped"]["bare_step_us"])
    out.update(_targets(out))
    # Flat copies of the headline numbers (one line each in `savgs-rig bench`).
    for k in CASES:
        for f in ("bare_step_us", "loop_step_us", "ratio", "realtime_factor"):
            out[f"{k}.{f}"] = out[k][f]
    return out


def _case_timestep(key: str, shipped_timestep: float) -> float:
    """Physics step of case ``key`` [s] (the case names carry it)."""
    if key in ("servo_shipped", "mg996r_rig"):
        return shipped_timestep
    return {"0.5ms": 5e-4, "0.25ms": 2.5e-4}.get(key.split("_")[1], 1e-3)


def _best_timings(scn, cfg, repeats: int, verbose: bool) -> dict[str, dict]:
    """Best bare step [s], loop step [s] and end to end [s] of each case over ``repeats``.

    The cases are interleaved (every case once per repetition) so a slow spell of
    the shared machine spreads over all of them. Each case's entry also holds its
    ``control_dt`` [s], ``timestep`` [s] and ``exciter`` as the run reported them.
    """
    best = {k: {"bare": float("inf"), "loop": float("inf"), "e2e": float("inf")} for k in CASES}
    # Warm up: imports, mesh and equilibrium caches, the CPU's clocks.
    _active(CASES["servo_1ms"] + ["duration_s=1.0"])
    for _ in range(repeats):
        for key, ov in CASES.items():
            dt = _case_timestep(key, scn.timestep_s)
            ex = "post" if key.endswith("_post") else scn.road.exciter
            b = best[key]
            steps = int(round(scn.duration_s / dt))
            b["bare"] = min(b["bare"], _bare_step_cost(cfg, ex, dt, steps,
                                                       physical_servo=key == "mg996r_rig"))
            loop, e2e, trace = _active(ov, REALISTIC if key == "mg996r_rig" else SCENARIO)
            b["loop"] = min(b["loop"], loop)
            b["e2e"] = min(b["e2e"], e2e)
            b["control_dt"] = trace.diagnostics["control_dt_s"]
            b["timestep"] = trace.rig_diagnostics.timestep_s
            b["exciter"] = ex
            if verbose:
                print(f"{key}: bare {b['bare'] * 1e6:.1f} us, loop {loop * 1e6:.1f} us/step, "
                      f"end to end {e2e:.2f} s", file=sys.stderr)
    return best


def _case_result(b: dict, duration_s: float) -> dict:
    """One case's reported numbers from its best timings ``b`` (see :func:`_best_timings`)."""
    per_ctrl = b["control_dt"] / b["timestep"]
    return {
        "exciter": b["exciter"],
        "timestep_s": b["timestep"],
        "control_dt_s": b["control_dt"],
        "bare_step_us": b["bare"] * 1e6,
        "loop_step_us": b["loop"] * 1e6,
        "ratio": b["loop"] / b["bare"],
        "control_call_us": (b["loop"] - b["bare"]) * per_ctrl * 1e6,
        "end_to_end_s": b["e2e"],
        "realtime_factor": duration_s / b["e2e"],
    }


def _targets(out: dict) -> dict:
    """``targets`` and ``targets_met`` from the per-case results in ``out``."""
    best_ratio = min(out[k]["ratio"] for k in CASES if k.startswith("servo"))
    rtf = out["servo_shipped"]["realtime_factor"]
    rtf_real = out["mg996r_rig"]["realtime_factor"]
    return {
        "targets": {"ratio_max": RATIO_MAX, "ratio_max_servo": RATIO_MAX_SERVO,
                    "realtime_factor_min": REALTIME_FACTOR_MIN},
        "targets_met": {**{f"ratio_{k}": out[k]["ratio"] <= (
                            RATIO_MAX_SERVO if k == "mg996r_rig" else RATIO_MAX)
                           for k in CASES},
                        "best_servo_ratio": best_ratio <= RATIO_MAX,
                        "realtime_factor_servo_shipped": rtf >= REALTIME_FACTOR_MIN,
                        "realtime_factor_mg996r_rig": rtf_real >= REALTIME_FACTOR_MIN},
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run_benchmark(verbose=True), indent=2))
