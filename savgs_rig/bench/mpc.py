"""Benchmark of the MPC and the bound (issue 10's speed section): `savgs-rig bench mpc`.

The issue's targets: "the 99th-percentile solve time of each design at the shipped
settings is under its control period; an 8 s MPC bump on the rig runs at least 2x
faster than real time; the bound of an 8 s bump takes under 10 s."

Each design is one run of a shipped scenario (or of one with the actuator switched)
on the rig, end to end through :func:`runner.execute`. The solve times are not timed
here: they are the ones the MPC records on every call (``control.mpc.MpcController``:
``solve_s_*`` the CPU time its overrun check uses, ``wall_s_*`` OSQP's wall time),
reported in the summary's ``mpc`` block; this module reads them from the run's
diagnostics. The control period a solve must fit is the MPC's call period (a servo
frame, 20 ms, for the hobby servo; the QP step for the speed-commanded actuators).
The machine is shared: the wall-clock figures vary with its load, the CPU ones less.

Layer: ``bench`` (imports ``runner``, ``scenario`` and ``studies``).
"""

from __future__ import annotations

import sys
import time

from savgs_rig import runner
from savgs_rig.paths import REPO_ROOT
from savgs_rig.scenario import load_scenario

SCENARIOS = REPO_ROOT / "scenarios"

#: Designs: (scenario file, overrides). The four shipped MPC files as they are, and the
#: C1 MPC with the thesis's DC motor and with the ideal link (the same file, the
#: actuator switched).
DESIGNS: dict[str, tuple[str, list[str]]] = {
    "bump-c1-mpc": ("bump-c1-mpc.yaml", []),
    "bump-c2-mpc": ("bump-c2-mpc.yaml", []),
    "bump-c1-preview": ("bump-c1-preview.yaml", []),
    "bump-c2-preview": ("bump-c2-preview.yaml", []),
    # The speed-commanded actuators at the rig's usual 0.5 ms step: the files' 0.125 ms
    # is for the hobby servo's gear play (its flank contact), which these links lack
    # (the rig imposes their link motion).
    "bump-c1-mpc.dc_thesis": ("bump-c1-mpc.yaml", ["controller.actuator=dc_thesis",
                                                   "timestep_s=0.0005"]),
    "bump-c1-mpc.ideal": ("bump-c1-mpc.yaml", ["controller.actuator=ideal",
                                               "timestep_s=0.0005"]),
}

#: The realistic hardware (the defaults: the strut's and rails' friction, the realistic
#: sensors and the Kalman estimator), where the shipped files keep the frictionless rig
#: and the exact state: reported beside the designs, not judged by the targets (the
#: issue states them at the shipped settings).
REALISTIC = ["friction.strut=table_2_2", "friction.rail_coulomb_N=0.05",
             "sensors=realistic", "controller.state=estimated"]
REALISTIC_DESIGNS: dict[str, tuple[str, list[str]]] = {
    "bump-c1-preview.realistic": ("bump-c1-preview.yaml", REALISTIC),
    "bump-c2-preview.realistic": ("bump-c2-preview.yaml", REALISTIC),
}

#: Bounds timed: (scenario file, overrides); the C1 bump with the MG996R (the shipped
#: MPC files' actuator) and with the thesis's DC motor.
BOUNDS: dict[str, tuple[str, list[str]]] = {
    "bump-c1.mg996r": ("bump-c1-mpc.yaml", []),
    "bump-c1.dc_thesis": ("bump-c1-mpc.yaml", ["controller.actuator=dc_thesis"]),
}

REALTIME_FACTOR_MIN = 2.0
"""Target: an 8 s MPC bump on the rig at least this many times faster than real time."""

BOUND_WALL_MAX_S = 10.0
"""Target: the bound of an 8 s bump within this wall time [s]."""

#: The MPC's recorded solve-time fields copied into each design's result.
SOLVE_FIELDS = ("solve_s_median", "solve_s_p99", "solve_s_max", "solve_s_mean",
                "wall_s_median", "wall_s_p99", "wall_s_max")


def _scenario(name: str, overrides: list[str], duration_s: float | None):
    extra = [] if duration_s is None else [f"duration_s={duration_s:g}"]
    scn, _, _ = load_scenario(SCENARIOS / name, [*overrides, *extra])
    return scn


def run_design(name: str, overrides: list[str], duration_s: float | None = None) -> dict:
    """One design's run on its scenario's model, and the MPC's recorded solve times.

    Parameters
    ----------
    name : str
        Scenario file under ``scenarios/``.
    overrides : list of str
        ``--set`` overrides applied to it.
    duration_s : float, optional
        Run length [s] (default the scenario's).

    Returns
    -------
    dict
        ``model``, ``actuator``, ``duration_s`` [s]; the MPC's ``solve_median_s``,
        ``solve_p99_s``, ``solve_max_s``, ``solve_mean_s`` (CPU time per solve [s], as
        the MPC's overrun check counts it), ``wall_median_s``, ``wall_p99_s``,
        ``wall_max_s`` (OSQP's wall time per solve [s]); ``control_dt_s`` (the MPC's
        call period [s]), ``calls``, ``fallbacks`` (count per reason), ``overruns``;
        ``end_to_end_s`` (scenario to trace, design and build included [s]; its CPU
        time ``end_to_end_cpu_s``),
        ``loop_s`` (the stepping loop alone [s]) and ``realtime_factor`` (run length
        over ``end_to_end_s``); ``p99_under_period``.
    """
    scn = _scenario(name, overrides, duration_s)
    t0, c0 = time.perf_counter(), time.process_time()
    _, trace, _ = runner.execute(scn)
    e2e, cpu = time.perf_counter() - t0, time.process_time() - c0
    d = trace.diagnostics["mpc"]
    rig = trace.rig_diagnostics
    out = {"scenario": name, "overrides": list(overrides), "model": scn.model,
           "actuator": scn.controller.actuator, "duration_s": scn.duration_s}
    for f in SOLVE_FIELDS:
        kind, _, stat = f.partition("_s_")
        out[f"{kind}_{stat}_s"] = d[f]
    out.update(control_dt_s=d["call_period_s"], calls=d["calls"],
               fallbacks=dict(d["fallbacks"]), fallback_count=sum(d["fallbacks"].values()),
               overruns=d["overruns"], end_to_end_s=e2e, end_to_end_cpu_s=cpu,
               loop_s=rig.wall_s if rig is not None else None,
               realtime_factor=scn.duration_s / e2e)
    out["p99_under_period"] = bool(out["solve_p99_s"] is not None
                                   and out["solve_p99_s"] < out["control_dt_s"])
    return out


def run_bound_timed(name: str, overrides: list[str], duration_s: float | None = None) -> dict:
    """Wall and CPU time [s] of ``savgs-rig bound`` on a scenario (the r3 scan included),
    its QP solves (``r3_solves``), OSQP's iterations at the chosen r3, and its gain."""
    from savgs_rig.studies.bound import DEFAULT_STEP_S, run_bound

    scn = _scenario(name, overrides, duration_s)
    t0, c0 = time.perf_counter(), time.process_time()
    r = run_bound(scn, scenario_path=name, step=DEFAULT_STEP_S)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"scenario": name, "overrides": list(overrides), "actuator": r["actuator"],
            "duration_s": scn.duration_s, "wall_s": wall, "cpu_s": cpu,
            "r3_solves": len(r["r3_scan"]), "iterations": r["solver"]["iterations"],
            "body_acc_pct": r["improvement_pct"]["body_acc"],
            "under_target": wall < BOUND_WALL_MAX_S}


def run_benchmark(verbose: bool = False, duration_s: float | None = None,
                  designs: dict | None = None, bounds: dict | None = None,
                  realistic: dict | None = None) -> dict:
    """Run every design once and time every bound once.

    Parameters
    ----------
    verbose : bool
        Print one line per design and bound to stderr as it completes.
    duration_s : float, optional
        Run length of every design and bound [s] (default the scenarios' 8 s; the
        targets are stated for 8 s).
    designs, bounds, realistic : dict, optional
        Subsets of :data:`DESIGNS`, :data:`BOUNDS` and :data:`REALISTIC_DESIGNS`
        (default all).

    Returns
    -------
    dict
        ``designs`` (per design :func:`run_design`'s dict), ``realistic`` (the same
        for :data:`REALISTIC_DESIGNS`, not judged), ``bounds`` (per bound
        :func:`run_bound_timed`'s dict), ``targets``, ``targets_met`` (every design's
        p99 under its period, every rig run's real-time factor, every bound's wall
        time), and flat ``"<design>.<field>"`` copies of the headline numbers.
    """
    designs = DESIGNS if designs is None else designs
    bounds = BOUNDS if bounds is None else bounds
    realistic = REALISTIC_DESIGNS if realistic is None else realistic
    # Warm up: imports, the rig's model and equilibrium caches, the Kalman/LQR designs.
    first = next(iter(designs.values()), None)
    if first is not None:
        runner.execute(_scenario(first[0], first[1], 0.2))
    out: dict = {"designs": {}, "realistic": {}, "bounds": {}}
    runs = [("designs", k, v) for k, v in designs.items()]
    runs += [("realistic", k, v) for k, v in realistic.items()]
    for group, key, (name, ov) in runs:
        r = run_design(name, ov, duration_s)
        out[group][key] = r
        if verbose:
            print(f"{key}: solve median {r['solve_median_s'] * 1e3:.2f} ms, p99 "
                  f"{r['solve_p99_s'] * 1e3:.2f} ms (period {r['control_dt_s'] * 1e3:g} ms), "
                  f"{r['realtime_factor']:.1f}x real time", file=sys.stderr)
    for key, (name, ov) in bounds.items():
        r = run_bound_timed(name, ov, duration_s)
        out["bounds"][key] = r
        if verbose:
            print(f"bound {key}: {r['wall_s']:.2f} s", file=sys.stderr)
    rig = {k: r for k, r in out["designs"].items() if r["model"] == "multibody"}
    out["targets"] = {"solve_p99_under_control_dt": True,
                      "rig_realtime_factor_min": REALTIME_FACTOR_MIN,
                      "bound_wall_max_s": BOUND_WALL_MAX_S}
    out["targets_met"] = {
        "solve_p99_under_control_dt": all(r["p99_under_period"]
                                          for r in out["designs"].values()),
        "rig_realtime_factor": all(r["realtime_factor"] >= REALTIME_FACTOR_MIN
                                   for r in rig.values()),
        "bound_wall": all(r["under_target"] for r in out["bounds"].values()),
    }
    for key, r in {**out["designs"], **out["realistic"]}.items():
        for f in ("solve_median_s", "solve_p99_s", "control_dt_s", "realtime_factor"):
            out[f"{key}.{f}"] = r[f]
    for key, r in out["bounds"].items():
        out[f"bound.{key}.wall_s"] = r["wall_s"]
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run_benchmark(verbose=True), indent=2))
