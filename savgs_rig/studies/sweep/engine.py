"""The sweep engine: a sweep file's points run on an executor, cached, tabulated.

:func:`run_sweep_file` reads and validates the file (:mod:`.sweep_file`), resolves
and validates every point before anything runs (:mod:`.points`), checks the
output folder, serves the points already in the cache (:mod:`.cache`), runs the
others on the chosen executor (:mod:`.executors`) with a progress bar, storing
each result in the cache as it arrives, and writes the table (:mod:`.table`) when
all are done. A point that fails at run time is a row with its error; the sweep
goes on. Ctrl-C stops it: finished points stay in the cache (a rerun resumes),
no table is written.
"""

from __future__ import annotations

import time
from pathlib import Path

from savgs_rig.errors import SweepError
from savgs_rig.results.outputs import FolderLock, OutputError, check_folder, default_folder
from savgs_rig.studies.sweep.cache import Cache, code_hash, point_key
from savgs_rig.studies.sweep.executors import make_executor, start_pool_early
from savgs_rig.studies.sweep.points import resolve
from savgs_rig.studies.sweep.sweep_file import read_sweep_file
from savgs_rig.studies.sweep.table import TABLE_FILES, csv_text, rows_of, write_table

SCHEMA = "savgs-rig.sweep-table/1"
CACHE_FOLDER = "cache"


def _progress(total: int, name: str, enabled: bool):
    """A tqdm bar (points done, failed, estimated time left) on stderr, or None."""
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=name, unit="pt", dynamic_ncols=True, disable=None)


def run_sweep_file(path: str | Path, *, out: str | Path | None = None,
                   workers: int | None = None, scheduler: str | None = None,
                   cache: str | Path | None = None, progress: bool = True,
                   code: str | None = None, plots: bool = True,
                   lockstep: bool = True) -> dict:
    """Run a sweep file; returns its manifest (also written as ``DIR/sweep.json``).

    Parameters
    ----------
    path : str or Path
        The sweep file.
    out : str or Path, optional
        Output folder (default ``runs/<sweep name>``).
    workers : int, optional
        Worker processes (default the number of cores; 1 runs in this process).
    scheduler : str, optional
        A Dask scheduler address ``tcp://host:port``, or ``"local"`` for a
        LocalCluster of ``workers`` processes.
    cache : str or Path, optional
        Cache folder (default ``DIR/cache``).
    progress : bool
        Show the progress bar (on a terminal).
    code : str, optional
        The code hash the cache keys use (default :func:`cache.code_hash`; tests
        pass another to stand for changed code).
    plots : bool
        Write the table's PNG plots with it (:mod:`savgs_rig.studies.plot`), as one
        set; False writes none and removes an earlier sweep's from the folder.
    lockstep : bool
        On the local executors, step rig points that share a compiled rig
        together (``sim.rig.lockstep``: the same rows); False runs each alone (the
        benchmark's reference).

    Returns
    -------
    dict
        The manifest: the sweep, its points' counts (``computed``, ``cached``,
        ``failed``), the columns and the files written; ``wall_s`` the sweep's wall
        time, ``points_wall_s`` and ``points_cpu_s`` the sums of the computed points'
        own wall and CPU times (the CPU of the process that ran each).
    """
    t0 = time.perf_counter()
    sf, base = read_sweep_file(path)
    name = sf.name or Path(path).stem
    if sf.method == "run":
        start_pool_early(workers, scheduler)
    points = resolve(sf, base, path)
    if sf.method == "exact":
        from savgs_rig.studies.sweep.exact import check_exact

        check_exact(sf, points, path)
        for flag, v in (("--workers", workers), ("--scheduler", scheduler), ("--cache", cache)):
            if v is not None:
                raise SweepError(f"{flag}: method exact solves all points as one batch in "
                                 f"this process, uncached; remove {flag}")
    executor = make_executor(workers, scheduler, lockstep)
    from savgs_rig.studies.plot.command import SWEEP_PLOT_NAMES

    names = (*TABLE_FILES, *SWEEP_PLOT_NAMES)
    folder = check_folder(out, names) if out else check_folder(
        default_folder(name, "runs"), names, what="output folder")
    store = Cache(Path(cache) if cache else folder / CACHE_FOLDER)
    code = code or code_hash()
    keys = {p.index: point_key(p.scenario, code) for p in points}
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot create the output folder: "
                          f"{exc.strerror or exc}") from None
    results: dict[int, dict] = {}
    with FolderLock(folder):
        if sf.method == "exact":
            from savgs_rig.studies.sweep.exact import exact_results

            results = exact_results(points)
        for p in points:
            if p.index in results:
                continue
            hit = store.get(keys[p.index])
            if hit is not None:
                results[p.index] = hit
        todo = [(p.index, p.scenario, sf.base) for p in points if p.index not in results]
        bar = _progress(len(points), name, progress)
        failed = sum(r["status"] != "ok" for r in results.values())
        computed, compute_s, compute_cpu = 0, 0.0, 0.0
        try:
            if bar is not None:
                bar.update(len(results))
                bar.set_postfix(failed=failed, cached=len(results))
            if todo:
                with executor:
                    for r in executor.results(todo):
                        computed += 1
                        compute_s += r["wall_s"]
                        compute_cpu += r.get("cpu_s", 0.0)
                        entry = {k: r[k] for k in ("status", "error", "metrics")}
                        if r["cacheable"]:
                            store.put(keys[r["index"]], entry)
                        results[r["index"]] = entry
                        failed += r["status"] != "ok"
                        if bar is not None:
                            bar.update(1)
                            bar.set_postfix(failed=failed, cached=len(points) - len(todo))
        finally:
            if bar is not None:
                bar.close()
        columns, rows = rows_of(points, results)
        manifest = {
            "schema": SCHEMA, "name": name, "sweep_file": str(path), "base": sf.base,
            "mode": sf.mode, "axes": sf.axis_values(), "band": sf.band, "set": sf.set,
            "points": len(points),
            "computed": len(points) if sf.method == "exact" else computed,
            "cached": 0 if sf.method == "exact" else len(points) - len(todo),
            "failed": failed,
            "method": sf.method,
            "executor": executor.name if todo else (
                "exact statistics, batched in this process" if sf.method == "exact"
                else "none (all points cached)"),
            "code_sha256": code, "cache": str(store.folder) if sf.method == "run" else None,
            "columns": columns,
            "wall_s": time.perf_counter() - t0, "points_wall_s": compute_s,
            "points_cpu_s": compute_cpu,
        }
        extra: dict[str, bytes] = {}
        if plots:
            from savgs_rig.studies.plot.command import sweep_plot_blobs

            extra, note = sweep_plot_blobs(csv_text(columns, rows), manifest)
            manifest["plots"] = (f"written; {note}" if note else "written") if extra \
                else note
        else:
            manifest["plots"] = "not written: --no-plots"
        written = write_table(folder, columns, rows, manifest, extra=extra,
                              stale=SWEEP_PLOT_NAMES)
    manifest["written"] = [str(p) for p in written]
    manifest["folder"] = str(folder)
    return manifest


def format_manifest(m: dict) -> str:
    """The one-paragraph report ``savgs-rig sweep`` prints."""
    if m["method"] == "exact":
        return (f"{m['name']}: {m['points']} points ({m['mode']}), {m['executor']}, "
                f"{m['failed']} failed; {m['wall_s']:.3g} s\nwrote " + ", ".join(m["written"]))
    return (f"{m['name']}: {m['points']} points ({m['mode']}), {m['computed']} computed on "
            f"{m['executor']}, {m['cached']} from the cache, {m['failed']} failed; "
            f"{m['wall_s']:.3g} s\nwrote " + ", ".join(m["written"]))
