"""Statistics of sampled signals that every layer reports (imports nothing of the package).

The one definition of the rms the summaries, the recordings' read-back, the link
statistics, the sweeps and the benchmarks use.
"""

from __future__ import annotations

import math

import numpy as np


def rms(x, *, empty: float = math.nan) -> float:
    """Root mean square sqrt(mean(x^2)) over all samples [unit of x]; ``empty`` when
    there are none."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else empty
