"""Benchmark of the multibody rig's run loop (issue 3's speed targets).

Measured in one process on the same model: the cost per physics step of the run
loop (``simulate_multibody``'s ``wall_s / steps``) against bare
``mujoco.mj_step(m, d, n)`` over the same number of steps from the same
equilibrium; the passive 8 s bump end to end (build, statics, equilibrium, loop,
Trace) against real time; and the build, compile, statics and equilibrium times.
Each number is the best of ``repeats`` interleaved runs, so that a busy machine
inflates them as little as possible. Nothing is printed; the result is a dict.
"""

from __future__ import annotations

import time

import mujoco

from savgs_rig.model.roads import CamBump
from savgs_rig.sim.rig import builder as mb
from savgs_rig.sim.rig import loop as mbody
from savgs_rig.vehicle.configuration import C1, Configuration


def _bare_step_cost(rig: mb.Rig, eq: mbody.Equilibrium, steps: int) -> float:
    m = rig.model
    d = mujoco.MjData(m)
    d.qpos[:] = eq.qpos
    mujoco.mj_forward(m, d)
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, steps)
    return (time.perf_counter() - t0) / steps


def run_benchmark(cfg: Configuration = C1, exciter: str = "post", duration: float = 8.0,
                  timestep: float = mb.DEFAULT_TIMESTEP, repeats: int = 9) -> dict:
    """Time the passive bump on the rig.

    Parameters
    ----------
    cfg : Configuration
    exciter : {"post", "cam"}
    duration : float
        Simulated time [s] (the thesis's bump: 8 s).
    timestep : float
        Physics step [s].
    repeats : int
        Interleaved repetitions; the best of each is kept.

    Returns
    -------
    dict
        ``bare_step_us``, ``loop_step_us``, ``loop_overhead`` (loop / bare - 1;
        target <= 0.30), ``end_to_end_s``, ``realtime_factor`` (duration /
        end_to_end; target >= 20), ``loop_s``, ``build_s``, ``compile_s``,
        ``statics_s``, ``equilibrium_s``, ``steps``, ``timestep_s``, ``exciter``,
        ``configuration``; ``targets_met`` (both targets).
    """
    road = CamBump()
    # Warm up: imports, mesh and minimal-state caches, the CPU's clocks.
    mbody.simulate_multibody(cfg, road, duration=1.0, timestep=timestep, exciter=exciter)
    rig = mb.build_rig(cfg, exciter=exciter, timestep=timestep)
    eq = mbody.settle(rig)
    best = {"bare": float("inf"), "loop": float("inf"), "e2e": float("inf")}
    last = None
    for _ in range(repeats):
        steps = int(round(duration / timestep))
        best["bare"] = min(best["bare"], _bare_step_cost(rig, eq, steps))
        t0 = time.perf_counter()
        tr = mbody.simulate_multibody(cfg, road, duration=duration, timestep=timestep,
                                      exciter=exciter)
        e2e = time.perf_counter() - t0
        dg = tr.rig_diagnostics
        best["loop"] = min(best["loop"], dg.wall_s / dg.steps)
        if e2e < best["e2e"]:
            best["e2e"] = e2e
            last = dg
    overhead = best["loop"] / best["bare"] - 1.0
    rtf = duration / best["e2e"]
    return {
        "configuration": cfg.name,
        "exciter": exciter,
        "timestep_s": timestep,
        "steps": last.steps,
        "bare_step_us": best["bare"] * 1e6,
        "loop_step_us": best["loop"] * 1e6,
        "loop_overhead": overhead,
        "loop_s": last.wall_s,
        "end_to_end_s": best["e2e"],
        "realtime_factor": rtf,
        "build_s": last.build_s,
        "compile_s": last.compile_s,
        "statics_s": last.statics_s,
        "equilibrium_s": last.equilibrium_s,
        "targets": {"loop_overhead_max": 0.30, "realtime_factor_min": 20.0},
        "targets_met": bool(overhead <= 0.30 and rtf >= 20.0),
    }


if __name__ == "__main__":
    import json

    print(json.dumps(run_benchmark(), indent=2))
