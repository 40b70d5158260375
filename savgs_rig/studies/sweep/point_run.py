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
from collections.abc import Iterator

from savgs_rig import errors

#: The failures ``savgs-rig run`` reports as a failed run (exit 1): repeatable.
RUN_FAILURES = (errors.RunError, errors.SimulationDiverged, errors.ControllerError,
                errors.SynthesisError, errors.GeometryError, errors.LinearModelError,
                errors.RigBuildError)


def run_point(index: int, scenario, scenario_path: str) -> dict:
    """Run one point; ``{"index", "status": ok|failed, "error", "metrics", "cacheable",
    "wall_s", "cpu_s"}`` (the point's wall and this process's CPU time [s]).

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

    t0, c0 = time.perf_counter(), time.process_time()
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
                "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
    return {"index": index, "status": "ok", "error": None, "metrics": flatten(jsonable(summary)),
            "cacheable": True, "wall_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - c0}


#: Runs stepped together at most (their samples are held at once: 16 runs of an 8 s
#: bump at 1 ms are about 40 MB).
LOCKSTEP_MAX = 16

#: Active runs stepped together at least (``sim.rig.lockstep_active``); a smaller
#: group's runs go alone. Its control costs numpy about 0.5 us per elementwise
#: operation whatever the number of runs, so the vectorised control of fewer than
#: about ten runs is no cheaper than their scalar calls (measured by ``savgs-rig bench
#: sweep``'s ``active_lockstep_*``: 9 runs together cost 1.03x the CPU of 9 alone, 16
#: runs 0.86x).
ACTIVE_LOCKSTEP_MIN = 12


def run_points(tasks: list[tuple], lockstep: bool = True) -> Iterator[dict]:
    """The results of :func:`run_point` for each task ``(index, scenario, path)``.

    With ``lockstep``, rig points that share a compiled rig and grids (passive:
    ``runner.lockstep_key``; active, the idealised rig's LQRs:
    ``runner.active_lockstep_key``) are stepped together (:func:`run_lockstep`);
    every other point runs alone, first.
    """
    alone, groups = lockstep_groups(tasks) if lockstep else (tasks, [])
    for t in alone:
        yield run_point(*t)
    for g in groups:
        yield from run_lockstep(g)


def lockstep_groups(tasks: list[tuple], parts: int = 1
                    ) -> tuple[list[tuple], list[list[tuple]]]:
    """``(alone, groups)``: the tasks to run alone, and groups of at least 2 (active:
    :data:`ACTIVE_LOCKSTEP_MIN`) and at most :data:`LOCKSTEP_MAX` tasks of one
    ``runner.group_key``, the tasks of a key split into at least ``parts`` groups of
    near-equal size (one per worker; active: as many as have their minimum, and where
    no split keeps both bounds, full groups of :data:`LOCKSTEP_MAX` and the rest
    alone)."""
    from savgs_rig import runner

    keyed: dict[tuple, list[tuple]] = {}
    alone = []
    for t in tasks:
        try:
            key = runner.group_key(t[1])
        except Exception:  # the point alone reports it
            key = None
        if key is None:
            alone.append(t)
        else:
            keyed.setdefault(key, []).append(t)
    groups = []
    for key, same in keyed.items():
        n = max(parts, -(-len(same) // LOCKSTEP_MAX))
        if key[0] == "active":        # groups of at least ACTIVE_LOCKSTEP_MIN, or alone
            n = min(n, len(same) // ACTIVE_LOCKSTEP_MIN)
            if n == 0:
                alone.extend(same)
                continue
            if len(same) > n * LOCKSTEP_MAX:   # (17-23, 33-35 runs): n full groups,
                alone.extend(same[n * LOCKSTEP_MAX:])   # the rest alone
                same = same[:n * LOCKSTEP_MAX]
        for i in range(n):
            part = same[i * len(same) // n:(i + 1) * len(same) // n]
            if len(part) == 1:
                alone.extend(part)
            elif part:
                groups.append(part)
    return alone, groups


def run_lockstep_list(group: list[tuple]) -> list[dict]:
    """:func:`run_lockstep` as a list (a pool worker's task)."""
    return list(run_lockstep(group))


def run_lockstep(group: list[tuple]) -> Iterator[dict]:
    """The results of :func:`run_point` for a group of :func:`lockstep_groups`, stepped
    together (``runner.execute_lockstep``: bit-identical samples, so the same rows);
    a point the batch hands back runs alone. The results come when the batch is
    done; ``wall_s`` and ``cpu_s`` of its points are their shares of the batch's (of
    a point handed back: its share plus its run alone).
    """
    from savgs_rig import runner
    from savgs_rig.results.outputs import jsonable
    from savgs_rig.studies.sweep.table import flatten

    w0, c0 = time.perf_counter(), time.process_time()
    try:
        runs = runner.execute_lockstep([t[1] for t in group])
    except KeyboardInterrupt:
        raise
    except Exception:  # each point alone reports its own error
        runs = [None] * len(group)
    wall = (time.perf_counter() - w0) / len(group)
    cpu = (time.process_time() - c0) / len(group)
    for task, run in zip(group, runs, strict=True):
        if run is None:             # alone, plus its share of the batch it left
            yield _plus_share(run_point(*task), wall, cpu)
            continue
        index, _, path = task
        setup, trace, share = run
        t0, c1 = time.perf_counter(), time.process_time()
        try:
            summary = runner.summarise(setup, trace, scenario_path=path, total_wall_s=share)
        except KeyboardInterrupt:
            raise
        except Exception:  # alone, the point reports its own error
            yield run_point(*task)
            continue
        yield {"index": index, "status": "ok", "error": None,
               "metrics": flatten(jsonable(summary)), "cacheable": True,
               "wall_s": share + time.perf_counter() - t0,
               "cpu_s": cpu + time.process_time() - c1}


def _plus_share(result: dict, wall: float, cpu: float) -> dict:
    """``result`` of :func:`run_point` with a batch's share ``wall``, ``cpu`` [s] added."""
    return {**result, "wall_s": result["wall_s"] + wall, "cpu_s": result["cpu_s"] + cpu}
