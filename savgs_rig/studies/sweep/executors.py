"""Where a sweep's points run: in this process, a local process pool, or Dask.

Each executor takes tasks ``(index, scenario, scenario_path)`` and yields the
results of :func:`~savgs_rig.studies.sweep.point_run.run_point` as they complete
(in any order; the table sorts them). The rows do not depend on the executor: each
point runs the same function on the same resolved scenario.

* :class:`SerialExecutor` (``--workers 1``): in this process, rig points that share a
  compiled rig stepped together (``sim.rig.lockstep`` for passive points,
  ``sim.rig.lockstep_active`` for the idealised rig's LQRs; bit-identical).
* :class:`PoolExecutor` (``--workers N``, default the number of cores; rig points of
  one compiled rig sent as lockstep groups, one or more a worker): a
  ``concurrent.futures`` process pool forked from a fork server that has imported
  the simulation modules once (:data:`PRELOAD`: about 2 s of imports a worker would
  otherwise pay), never forked from this process (it may hold threads, e.g. the
  progress bar's); ``spawn`` where there is no fork server.
* :class:`DaskExecutor` (``--scheduler tcp://host:port`` or ``--scheduler local``):
  a ``dask.distributed`` client of a running scheduler, or of a ``LocalCluster`` of
  ``--workers`` single-threaded worker processes started for the sweep. Dask is the
  optional ``cluster`` extra; the task function is importable on the workers
  (they need the same package installed).

Closing an executor (also on Ctrl-C) cancels the points not yet started.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

from savgs_rig.errors import UsageError
from savgs_rig.studies.sweep.point_run import (
    lockstep_groups,
    run_lockstep,
    run_lockstep_list,
    run_point,
)
from savgs_rig.threads import limit_unless_set


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


class SerialExecutor:
    """Points one after another in this process; rig points that share a
    compiled rig stepped together (``point_run.run_points``) unless ``lockstep`` is
    False."""

    def __init__(self, lockstep: bool = True):
        self.lockstep = lockstep
        self.name = "serial" + (", rig points in lockstep" if lockstep else "")

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        pass

    def results(self, tasks: list[tuple]) -> Iterator[dict]:
        alone, groups = lockstep_groups(tasks) if self.lockstep else (tasks, [])
        for t in alone:
            yield run_point(*t)
        for g in groups:
            yield from run_lockstep(g)


#: Modules the pool's fork server imports before forking its workers.
PRELOAD = ["savgs_rig.studies.sweep.point_run", "savgs_rig.runner",
           "savgs_rig.control.synthesis", "savgs_rig.control.design", "savgs_rig.sim.linear",
           "savgs_rig.sim.rig.loop", "savgs_rig.sim.rig.control", "savgs_rig.results.metrics"]


def _pool_context():
    """The pool's start method: the fork server (started here, with :data:`PRELOAD`
    and :data:`savgs_rig.threads.SINGLE_THREAD` in its environment, inherited by every worker), or
    ``spawn`` where there is none."""
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    import multiprocessing.forkserver

    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    added = limit_unless_set()        # read when the server starts; ours unchanged after
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        for k in added:
            del os.environ[k]
    return ctx


def start_pool_early(workers: int | None, scheduler: str | None) -> None:
    """Start the pool's fork server now if the sweep will use one: it imports
    :data:`PRELOAD` (about 1.6 s of CPU) in the background while this process
    resolves and validates the points and reads the cache."""
    n = default_workers() if workers is None else workers
    if scheduler is not None or n < 2:
        return
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        _pool_context()


class PoolExecutor:
    """A local pool of ``workers`` processes; rig points that share a compiled
    rig go to the workers as groups stepped together (at least one group a worker)
    unless ``lockstep`` is False."""

    def __init__(self, workers: int, lockstep: bool = True):
        self.workers = workers
        self.lockstep = lockstep
        self.name = f"process pool ({workers} workers" + (
            ", rig points in lockstep)" if lockstep else ")")
        self._pool = None

    def __enter__(self):
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=_pool_context())
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def results(self, tasks: list[tuple]) -> Iterator[dict]:
        from concurrent.futures import as_completed

        alone, groups = (lockstep_groups(tasks, self.workers) if self.lockstep
                         else (tasks, []))
        futures = [self._pool.submit(run_lockstep_list, g) for g in groups]
        futures += [self._pool.submit(run_point, *t) for t in alone]
        try:
            for f in as_completed(futures):
                r = f.result()
                yield from (r if isinstance(r, list) else [r])
        finally:
            for f in futures:
                f.cancel()


class DaskExecutor:
    """A ``dask.distributed`` client: of ``address`` or of a LocalCluster (``"local"``)."""

    def __init__(self, address: str, workers: int):
        self.address = address
        self.workers = workers
        self.name = (f"dask LocalCluster ({workers} workers)" if address == "local"
                     else f"dask scheduler {address}")
        self._client = self._cluster = None

    def __enter__(self):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise UsageError("--scheduler: needs dask.distributed (pip install "
                             "'savgs-rig[cluster]')") from None
        try:
            if self.address == "local":
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                             processes=True, dashboard_address=None)
                self._client = Client(self._cluster)
            else:
                self._client = Client(self.address, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            self.__exit__()
            raise UsageError(f"--scheduler {self.address}: cannot connect "
                             f"({type(exc).__name__}: {str(exc)[:120]})") from None
        return self

    def __exit__(self, *exc) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def results(self, tasks: list[tuple]) -> Iterator[dict]:
        from dask.distributed import as_completed

        if not tasks:
            return
        idx, scns, paths = zip(*tasks, strict=True)
        futures = self._client.map(run_point, idx, scns, paths, pure=False)
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            self._client.cancel(futures)


def make_executor(workers: int | None, scheduler: str | None, lockstep: bool = True):
    """The executor the command line asks for (``lockstep``: the local executors step
    rig points of one compiled rig together; Dask runs every point alone)."""
    n = default_workers() if workers is None else workers
    if n < 1:
        raise UsageError(f"--workers: must be >= 1, found {n}")
    if scheduler is not None:
        if scheduler != "local" and not scheduler.startswith(("tcp://", "tls://", "ucx://")):
            raise UsageError(f"--scheduler: expected tcp://HOST:PORT or local, found "
                             f"{scheduler!r}")
        return DaskExecutor(scheduler, n)
    return SerialExecutor(lockstep) if n == 1 else PoolExecutor(n, lockstep)
