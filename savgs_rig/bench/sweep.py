"""Speed of the sweeps (``savgs-rig bench sweep``): wall times, no files written.

The timings the sweep's docstring quotes (:mod:`savgs_rig.studies.sweep`); nothing
here is a pass/fail test (shared, noisy machines).
"""

from __future__ import annotations

import math
import time

import numpy as np

from savgs_rig.studies.sweep import sweep_bandwidth, sweep_geometry, sweep_weights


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
