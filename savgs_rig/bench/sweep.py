"""Speed of the sweeps (``savgs-rig bench sweep``): wall times and ratios in one run.

The timings the sweep's docstring quotes (:mod:`savgs_rig.studies.sweep`), and the
sweep engine's (:func:`engine_benchmark`: a multibody point in a sweep against a run
of it, 2 workers against 1, a repeated sweep from its cache). Nothing here is a
pass/fail test (shared, noisy machines).
"""

from __future__ import annotations

import math
import time

import numpy as np

from savgs_rig.studies.sweep import sweep_bandwidth, sweep_geometry, sweep_weights


def _burn(n: int) -> float:
    """CPU-bound pure Python work (a sum of ``n`` integers); its wall time [s]."""
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i
    return time.perf_counter() - t0


def machine_two_process_ratio(n: int = 10_000_000) -> float:
    """What two processes get from this machine now: the work of two processes of
    :func:`_burn` against one's, as a throughput ratio (2.0 on two free cores, less
    when other processes hold them): the ceiling of any 2-worker speed-up measured
    at that moment. (Forked from this process, not from the sweep's fork server,
    which must start with its own preload.)"""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork")) as pool:
        list(pool.map(_burn, [1000, 1000]))             # both workers up
        t0 = time.perf_counter()
        pool.submit(_burn, n).result()
        one = time.perf_counter() - t0
        t0 = time.perf_counter()
        list(pool.map(_burn, [n, n]))
        two = time.perf_counter() - t0
    return 2.0 * one / two


def _load() -> list[float]:
    """The load average over 1, 5 and 15 minutes."""
    import os

    return [round(x, 2) for x in os.getloadavg()]


def engine_benchmark(points: int = 64, duration_s: float = 8.0, runs: int = 8) -> dict:
    """The sweep engine on multibody points, measured in one run.

    A sweep of ``points`` active C1 bumps on the rig (``scenarios/bump-c1.yaml``: the
    link on the physical MG996R, ``duration_s``; the axis is the cut-off 0.5..1.2 Hz)
    in a temporary folder:

    * ``run_s``: one point run as ``savgs-rig run`` runs it in a process that has
      imported the package (``runner.execute`` + ``summarise``; the rig built and
      settled and the static travel table made for each: the per-process caches
      cleared first), the mean of ``runs`` runs before the sweep and ``runs`` after
      it (the machine's load drifts);
    * ``serial_point_s``: the serial sweep's wall time per point (resolving,
      caching, the table included; the rig and table made once and reused);
      ``point_vs_run`` their ratio (target <= 1.2); ``serial_overhead_s`` the
      sweep's wall time not spent inside its points; ``serial_point_cpu_s`` a
      point's CPU time;
    * ``pool2_s``: the same sweep on a 2-worker process pool (a new empty cache; the
      pool's fork server with its imports and the workers' one-off tables included,
      as ``savgs-rig sweep --workers 2`` pays them); ``pool2_speedup`` = serial_s /
      pool2_s (target >= 1.8 on two free cores); ``pool2_point_cpu_s`` a point's CPU
      time in a worker (the serial one if nothing in a worker waits or is redone);
    * ``pool_1_vs_2_workers``: the executors alone (no cache, no table) on the
      resolved points, a pool of 1 and of 2 workers from the fork server already
      up, each paying its workers' start: ``pool1_s``, ``pool2_warm_s`` and
      ``pool2_vs_pool1`` = pool1_s / pool2_warm_s (the throughput of 2 workers
      against 1);
    * ``machine_two_process_ratio``: what two processes of pure Python get from the
      machine at that moment (:func:`machine_two_process_ratio`), the ceiling of the
      2-worker ratios, measured between them; ``load_average`` (1, 5, 15 min) at the
      start and the end;
    * ``cached_rerun_s``: the serial sweep again, every point from the cache;
    * ``lockstep_*``: ``points`` passive C1 bumps (``scenarios/thesis-bump-c1.yaml``
      passive, ``duration_s``, the cam's frequency 1.6..2.3 Hz: one compiled rig),
      serially each alone (``lockstep=False``: ``lockstep_alone_point_s`` and
      ``_cpu_s``) against stepped together (``sim.rig.lockstep``:
      ``lockstep_point_s`` and ``_cpu_s``, ``lockstep_speedup`` the wall ratio), and
      on the 2-worker pool in lockstep groups (``lockstep_pool2_s``).

    The sweeps run with ``plots=False``: these are the engine's costs; the plots'
    own cost is :func:`engine_exact_benchmark`'s ``engine_plots_s``.
    """
    import tempfile
    from pathlib import Path

    from savgs_rig import runner
    from savgs_rig.paths import REPO_ROOT
    from savgs_rig.scenario import load_scenario
    from savgs_rig.sim.rig.control import static_travel_table
    from savgs_rig.sim.rig.loop import rig_at_equilibrium
    from savgs_rig.studies.sweep.engine import run_sweep_file
    from savgs_rig.studies.sweep.executors import PoolExecutor
    from savgs_rig.studies.sweep.points import resolve
    from savgs_rig.studies.sweep.sweep_file import read_sweep_file

    load_before = _load()
    base = REPO_ROOT / "scenarios" / "bump-c1.yaml"
    scn, _, _ = load_scenario(base, [f"duration_s={duration_s!r}"])
    runner.execute(scn)  # imports and one-off tables (Gamma, the minimal state) warm

    def clear() -> None:
        rig_at_equilibrium.cache_clear()
        static_travel_table.cache_clear()

    def run_times() -> list[float]:
        out = []
        for _ in range(runs):
            clear()
            t0 = time.perf_counter()
            setup, trace, _ = runner.execute(scn)
            runner.summarise(setup, trace, scenario_path=str(base), total_wall_s=0.0)
            out.append(time.perf_counter() - t0)
        return out

    def sweep(f: Path, out: Path, **kw) -> tuple[float, dict]:
        clear()
        t0 = time.perf_counter()
        m = run_sweep_file(f, out=out, progress=False, plots=False, **kw)
        return time.perf_counter() - t0, m

    def pool(workers: int, tasks: list) -> float:
        t0 = time.perf_counter()
        with PoolExecutor(workers) as ex:
            for _ in ex.results(tasks):
                pass
        return time.perf_counter() - t0

    before = run_times()
    res: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        f = tmp / "active.yaml"
        f.write_text(f"base: {base}\nset: {{duration_s: {duration_s!r}}}\n"
                     f"axes: {{controller.cutoff_hz: {{lin: [0.5, 1.2, {points}]}}}}\n")
        serial_s, m = sweep(f, tmp / "serial", workers=1)
        after = run_times()
        t0 = time.perf_counter()
        run_sweep_file(f, out=tmp / "serial", workers=1, progress=False, plots=False)
        cached_s = time.perf_counter() - t0
        pool_s, mp = sweep(f, tmp / "pool", workers=2)
        sf, b = read_sweep_file(f)
        tasks = [(p.index, p.scenario, sf.base) for p in resolve(sf, b, f)]
        pool1_s = pool(1, tasks)
        machine = machine_two_process_ratio()
        pool2_warm_s = pool(2, tasks)
        run_s = float(np.mean(before + after))
        res.update({
            "engine_points": points, "engine_failed": m["failed"],
            "engine_run_s": run_s, "engine_run_s_before_after": [
                float(np.mean(before)), float(np.mean(after))],
            "engine_serial_point_s": serial_s / points,
            "engine_point_vs_run": serial_s / points / run_s,
            "engine_serial_overhead_s": serial_s - m["points_wall_s"],
            "engine_serial_point_cpu_s": m["points_cpu_s"] / points,
            "engine_serial_s": serial_s, "engine_pool2_s": pool_s,
            "engine_pool2_speedup": serial_s / pool_s,
            "engine_pool2_point_cpu_s": mp["points_cpu_s"] / points,
            "engine_pool1_s": pool1_s, "engine_pool2_warm_s": pool2_warm_s,
            "engine_pool2_vs_pool1": pool1_s / pool2_warm_s,
            "engine_cached_rerun_s": cached_s,
            "machine_two_process_ratio": machine,
        })
        passive = REPO_ROOT / "scenarios" / "thesis-bump-c1.yaml"
        f = tmp / "passive.yaml"
        f.write_text(f"base: {passive}\nset: {{duration_s: {duration_s!r}, "
                     f"controller.type: passive}}\n"
                     f"axes: {{road.f_r_hz: {{lin: [1.6, 2.3, {points}]}}}}\n")
        alone_s, ma = sweep(f, tmp / "alone", workers=1, lockstep=False)
        lock_s, ml = sweep(f, tmp / "lockstep", workers=1)
        lock_pool_s, _ = sweep(f, tmp / "lockstep-pool", workers=2)
        res.update({
            "lockstep_failed": ml["failed"],
            "lockstep_alone_point_s": alone_s / points,
            "lockstep_alone_point_cpu_s": ma["points_cpu_s"] / points,
            "lockstep_point_s": lock_s / points,
            "lockstep_point_cpu_s": ml["points_cpu_s"] / points,
            "lockstep_speedup": alone_s / lock_s,
            "lockstep_pool2_s": lock_pool_s,
            "lockstep_pool2_speedup_vs_alone": alone_s / lock_pool_s,
            "load_average": [load_before, _load()],
        })
    return res


def active_lockstep_benchmark(sizes: tuple[int, ...] = (9, 16),
                              duration_s: float = 8.0) -> dict:
    """Active rig points stepped together against one at a time, measured in one run.

    For each size n of ``sizes``: a column of the thesis's rig carpet
    (``scenarios/sweeps/weights-bump-c1-rig.yaml``: ``scenarios/thesis-bump-c1.yaml``,
    the filter-aware LQR on the reduced servo, the exact state, ``duration_s``;
    r1 = 1e-6 and n values of r3 over the carpet's 1e-2..1e6: one compiled rig, one
    lockstep group; 16 is ``point_run.LOCKSTEP_MAX``), serially, each point alone
    (``lockstep=False``) and stepped together (``sim.rig.lockstep_active``; a group
    smaller than ``point_run.ACTIVE_LOCKSTEP_MIN`` is stepped together here, where a
    sweep runs its points alone):
    ``active_lockstep_<n>_alone_point_cpu_s`` and ``_point_cpu_s`` a point's CPU
    time (design, loop, summary: the whole point), ``_cpu_ratio`` = together /
    alone (below 1 is a saving), ``_alone_point_s`` and ``_point_s`` the wall times
    per point, ``_rows_equal``: the two ``results.csv`` are identical (the runs are
    bit-identical).
    """
    import tempfile
    from pathlib import Path

    from savgs_rig import runner
    from savgs_rig.paths import REPO_ROOT
    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies.sweep import point_run
    from savgs_rig.studies.sweep.engine import run_sweep_file

    base = REPO_ROOT / "scenarios" / "thesis-bump-c1.yaml"
    runner.execute(load_scenario(base, ["duration_s=0.2"])[0])   # imports, tables warm
    res: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            d = Path(tmp) / str(n)
            d.mkdir()
            f = d / "column.yaml"
            f.write_text(f"base: {base}\nset: {{duration_s: {duration_s!r}, "
                         f"controller.weights.r1: 1.0e-6}}\n"
                         f"axes: {{controller.weights.r3: {{log: [1.0e-2, 1.0e6, {n}]}}}}\n")
            t0 = time.perf_counter()
            ma = run_sweep_file(f, out=d / "alone", workers=1, lockstep=False,
                                progress=False, plots=False)
            alone_s = time.perf_counter() - t0
            low = point_run.ACTIVE_LOCKSTEP_MIN
            point_run.ACTIVE_LOCKSTEP_MIN = min(n, low)   # below it, stepped together anyway
            try:
                t0 = time.perf_counter()
                ml = run_sweep_file(f, out=d / "lockstep", workers=1, progress=False,
                                    plots=False)
                lock_s = time.perf_counter() - t0
            finally:
                point_run.ACTIVE_LOCKSTEP_MIN = low
            key = f"active_lockstep_{n}"
            res.update({
                f"{key}_failed": [ma["failed"], ml["failed"]],
                f"{key}_alone_point_cpu_s": ma["points_cpu_s"] / n,
                f"{key}_point_cpu_s": ml["points_cpu_s"] / n,
                f"{key}_cpu_ratio": ml["points_cpu_s"] / ma["points_cpu_s"],
                f"{key}_alone_point_s": alone_s / n,
                f"{key}_point_s": lock_s / n,
                f"{key}_rows_equal": ((d / "alone" / "results.csv").read_text()
                                      == (d / "lockstep" / "results.csv").read_text()),
            })
    return res


def engine_exact_benchmark(n: int = 50) -> dict:
    """A ``method: exact`` carpet of ``n`` x ``n`` weights through the engine (resolving
    and validating each point, the batched statistics, the table), wall time [s]
    without its plots; ``engine_plots_s``: drawing that table's plots (carpet and
    constraints, :func:`savgs_rig.studies.plot.command.sweep_plot_blobs`, matplotlib
    imported first), which ``savgs-rig sweep`` adds unless ``--no-plots``."""
    import tempfile
    from pathlib import Path

    from savgs_rig.paths import REPO_ROOT
    from savgs_rig.studies.sweep.engine import run_sweep_file

    base = REPO_ROOT / "scenarios" / "highway-c1.yaml"
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "carpet.yaml"
        f.write_text(f"base: {base}\nmethod: exact\naxes:\n"
                     f"  controller.weights.r2: {{log: [1.0e-2, 1.0e14, {n}]}}\n"
                     f"  controller.weights.r3: {{log: [1.0e-2, 1.0e14, {n}]}}\n")
        t0 = time.perf_counter()
        m = run_sweep_file(f, out=Path(tmp) / "o", progress=False, plots=False)
        wall = time.perf_counter() - t0
        import json

        import matplotlib.backends.backend_agg  # noqa: F401  (imported before the timing)

        from savgs_rig.studies.plot.command import sweep_plot_blobs

        text = (Path(tmp) / "o" / "results.csv").read_text()
        manifest = json.loads((Path(tmp) / "o" / "sweep.json").read_text())
        t0 = time.perf_counter()
        sweep_plot_blobs(text, manifest)
        plots_s = time.perf_counter() - t0
    return {f"engine_exact_carpet_{n}x{n}_s": wall, "engine_exact_carpet_failed": m["failed"],
            "engine_plots_s": plots_s}


def run_benchmark(repeat: int = 3) -> dict:
    """Wall times of the sweeps (no files written), best of ``repeat``.

    A 50 x 50 highway carpet for both designs, a 50 x 50 bump carpet (8 s at
    1 ms), a 25-point bandwidth sweep and a 20-point geometry sweep with its
    12 x 12 carpets, on the committed scenarios' settings.
    """
    from savgs_rig.scenario import validate_scenario

    def scn(road, ctype):
        return validate_scenario({
            "name": "bench", "configuration": "C1", "duration_s": 8.0 if road == "bump"
            else 6.0, "timestep_s": 1e-3, "road": {"type": road},
            "controller": {"type": ctype, "weights": {"r1": 1e-4, "r2": 1e7, "r3": 1e8}
                           if road == "highway" else {"r1": 1e-4, "r2": 1.0, "r3": 100.0},
                           "cutoff_hz": 2.5 if road == "highway" else 0.7}}, "bench")

    def best(fn):
        t = math.inf
        for _ in range(repeat):
            t0 = time.perf_counter()
            fn()
            t = min(t, time.perf_counter() - t0)
        return t

    hw_fa, hw_lqr, bump = scn("highway", "lqr_filter_aware"), scn("highway", "lqr"), \
        scn("bump", "lqr")
    axis = "1e-2:1e14:50"
    return {
        **engine_benchmark(),
        **active_lockstep_benchmark(),
        **engine_exact_benchmark(),
        "weights_highway_filter_aware_50x50_s": best(lambda: sweep_weights(
            hw_fa, x_values=axis, y_values=axis)),
        "weights_highway_lqr_50x50_s": best(lambda: sweep_weights(
            hw_lqr, x_values=axis, y_values=axis)),
        "weights_bump_lqr_50x50_s": best(lambda: sweep_weights(
            bump, x_values="1e-10:1e-3:50", y_values="10:1e6:50")),
        "bandwidth_highway_25_s": best(lambda: sweep_bandwidth(hw_fa)),
        "bandwidth_bump_25_s": best(lambda: sweep_bandwidth(bump)),
        "geometry_highway_20_s": best(lambda: sweep_geometry(
            hw_fa, "l_sl", np.linspace(2e-3, 12e-3, 20))),
        "geometry_bump_20_s": best(lambda: sweep_geometry(
            bump, "l_sl", np.linspace(2e-3, 12e-3, 20))),
        "geometry_highway_20_no_carpet_s": best(lambda: sweep_geometry(
            hw_fa, "l_sl", np.linspace(2e-3, 12e-3, 20), carpet_points=0)),
    }
