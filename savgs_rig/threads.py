"""The numerical libraries' thread pools: one thread each unless the user chose.

With OpenBLAS's default of a thread per core, a rig point cost 0.30 s of CPU instead
of 0.20 s (the LQR design's small matrices gain nothing from threads that spin), and
two pool workers ran four threads on two cores (notes/sweep-engine.md). The variables
are read when a library loads, so :func:`limit_unless_set` must run before numpy is
imported: the CLI calls it first, and the sweep pool puts the same values in its fork
server's environment. Dask's nanny sets them for its workers.
"""

from __future__ import annotations

import os

#: The variables and the value each gets where the environment does not set it.
SINGLE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                 "MKL_NUM_THREADS": "1"}


def unset_limits() -> dict[str, str]:
    """The entries of :data:`SINGLE_THREAD` the environment does not set."""
    return {k: v for k, v in SINGLE_THREAD.items() if k not in os.environ}


def limit_unless_set() -> dict[str, str]:
    """Set each unset variable of :data:`SINGLE_THREAD` in this process's
    environment; returns what it set."""
    added = unset_limits()
    os.environ.update(added)
    return added
