"""One sweep point run: the function the executors call (importable by worker processes).

A point runs exactly as ``savgs-rig run`` runs it (:func:`savgs_rig.runner.execute`
then :func:`savgs_rig.runner.summarise`) and returns the flattened summary
(:func:`~savgs_rig.studies.sweep.table.flatten`). A failure is returned, not raised:
its type and message are recorded and the sweep goes on. Deterministic failures of
the run (divergence, a controller fault, a design that cannot be made: the errors
``savgs-rig run`` exits 1 for) are ``cacheable``; anything else (a worker's
unexpected error) is recomputed on the next resume.
"""

from __future__ import annotations

import time

from savgs_rig import errors

#: The failures ``savgs-rig run`` reports as a failed run (exit 1): repeatable.
RUN_FAILURES = (errors.RunError, errors.SimulationDiverged, errors.ControllerError,
                errors.SynthesisError, errors.GeometryError, errors.LinearModelError,
                errors.RigBuildError)


def run_point(index: int, scenario, scenario_path: str) -> dict:
    """Run one point; ``{"index", "status": ok|failed, "error", "metrics", "cacheable"}``.

    Parameters
    ----------
    index : int
        The point's index in its sweep.
    scenario : savgs_rig.scenario.Scenario
        The resolved, validated scenario.
    scenario_path : str
        The path recorded in the summary (the sweep's base scenario as given).
    """
    from savgs_rig import runner
    from savgs_rig.results.outputs import jsonable
    from savgs_rig.studies.sweep.table import flatten

    t0 = time.perf_counter()
    try:
        setup, trace, _ = runner.execute(scenario)
        summary = runner.summarise(setup, trace, scenario_path=scenario_path,
                                   total_wall_s=time.perf_counter() - t0)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # recorded, the sweep goes on
        return {"index": index, "status": "failed",
                "error": errors.one_line(f"{type(exc).__name__}: {exc}"), "metrics": {},
                "cacheable": isinstance(exc, RUN_FAILURES),
                "wall_s": time.perf_counter() - t0}
    return {"index": index, "status": "ok", "error": None, "metrics": flatten(jsonable(summary)),
            "cacheable": True, "wall_s": time.perf_counter() - t0}
