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
  actuator).
"""

from __future__ import annotations

import time
from pathlib import Path

import mujoco

from . import mjcf_builder as mb
from . import multibody as mbody
from . import runner
from .scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "bump-c1.yaml"


def _bare_step_cost(cfg, exciter: str, timestep: float, steps: int) -> float:
    rig = mb.build_rig(cfg, exciter=exciter, timestep=timestep)
    eq = mbody.settle(rig)
    m = rig.model
    d = mujoco.MjData(m)
    d.qpos[:] = eq.qpos
    mujoco.mj_forward(m, d)
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, steps)
    return (time.perf_counter() - t0) / steps


def _active(overrides: list[str]) -> tuple[float, float, dict]:
    """(loop cost per physics step [s], end-to-end wall [s], diagnostics) of one run."""
    scn, _, _ = load_scenario(SCENARIO, ["model=multibody", *overrides])
    t0 = time.perf_counter()
    _, trace, _ = runner.execute(scn)
    e2e = time.perf_counter() - t0
    dg = trace.diagnostics
    return dg["wall_s"] / dg["steps"], e2e, dg


def run_benchmark(verbose: bool = False, repeats: int = 3) -> dict:
    """Time the active bump on the rig.

    Parameters
    ----------
    verbose : bool
        Print one line per measurement as it completes.
    repeats : int
        Interleaved repetitions; the best of each is kept.

    Returns
    -------
    dict
        Per case (``servo_1ms``, ``servo_0.5ms``, ``dc_thesis_1ms``,
        ``dc_datasheet_1ms``): ``bare_step_us``, ``loop_step_us``, ``ratio``
        (loop / bare; target <= 1.5), ``control_call_us`` (the loop's extra time
        per control call), ``end_to_end_s``, ``realtime_factor`` (8 s / end to
        end); ``targets`` and ``targets_met`` for the servo at the shipped
        settings (``realtime_factor``) and for the best loop ratio.
    """
    scn, _, _ = load_scenario(SCENARIO, ["model=multibody"])
    from .runner import configuration_for

    cfg = configuration_for(scn)
    exciter = scn.road.exciter
    cases = {
        "servo_1ms": ["controller.actuator=servo", "timestep_s=0.001"],
        "servo_0.5ms": ["controller.actuator=servo", "timestep_s=0.0005",
                        "controller.control_dt_s=0.001"],
        "dc_thesis_1ms": ["controller.actuator=dc_thesis", "timestep_s=0.001"],
        "dc_datasheet_1ms": ["controller.actuator=dc_datasheet", "timestep_s=0.001"],
    }
    steps = {k: int(round(scn.duration_s / (5e-4 if "0.5ms" in k else 1e-3))) for k in cases}
    best = {k: {"bare": float("inf"), "loop": float("inf"), "e2e": float("inf")} for k in cases}
    # Warm up: imports, mesh and equilibrium caches, the CPU's clocks.
    _active(cases["servo_1ms"] + ["duration_s=1.0"])
    for _ in range(repeats):
        for key, ov in cases.items():
            dt = 5e-4 if "0.5ms" in key else 1e-3
            b = best[key]
            b["bare"] = min(b["bare"], _bare_step_cost(cfg, exciter, dt, steps[key]))
            loop, e2e, dg = _active(ov)
            b["loop"] = min(b["loop"], loop)
            b["e2e"] = min(b["e2e"], e2e)
            b["control_dt"] = dg["control_dt_s"]
            b["timestep"] = dg["timestep_s"]
            if verbose:
                print(f"{key}: bare {b['bare'] * 1e6:.1f} us, loop {loop * 1e6:.1f} us/step, "
                      f"end to end {e2e:.2f} s")
    out = {"scenario": scn.name, "configuration": cfg.name, "exciter": exciter,
           "duration_s": scn.duration_s}
    for key, b in best.items():
        per_ctrl = b["control_dt"] / b["timestep"]
        out[key] = {
            "timestep_s": b["timestep"],
            "control_dt_s": b["control_dt"],
            "bare_step_us": b["bare"] * 1e6,
            "loop_step_us": b["loop"] * 1e6,
            "ratio": b["loop"] / b["bare"],
            "control_call_us": (b["loop"] - b["bare"]) * per_ctrl * 1e6,
            "end_to_end_s": b["e2e"],
            "realtime_factor": scn.duration_s / b["e2e"],
        }
    best_ratio = min(out[k]["ratio"] for k in ("servo_1ms", "servo_0.5ms"))
    rtf = out["servo_1ms"]["realtime_factor"]
    out["targets"] = {"ratio_max": 1.5, "realtime_factor_min": 10.0}
    out["targets_met"] = {"ratio_servo_1ms": out["servo_1ms"]["ratio"] <= 1.5,
                          "ratio_servo_0.5ms": out["servo_0.5ms"]["ratio"] <= 1.5,
                          "best_ratio": best_ratio <= 1.5,
                          "realtime_factor": rtf >= 10.0}
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run_benchmark(verbose=True), indent=2))
