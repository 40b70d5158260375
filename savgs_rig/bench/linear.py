"""Benchmark of the linear study: exact statistics versus simulation, and a weight grid.

Measured in one call of :func:`run_benchmark` (issue 2, "Speed"):

(a) the exact closed-loop highway rms of one design (the loop through the
    linearised SAVGS block, Lyapunov) against a 6 s time-domain simulation of the
    same loop (the highway's held noise, exact ZOH, dt = 1 ms): wall times, their
    ratio (target >= 100) and the agreement, as z-scores of the simulated mean
    squares against the exact finite-run expectation (time-step and start-at-rest
    biases included) in units of one run's sampling standard deviation;
(b) the wall time of a 50 x 50 (r2, r3) weight grid (target < 2 s on one core).

Nothing is printed; the numbers are returned (``savgs-rig bench`` shows them).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy import stats

from savgs_rig.control import weight_grids
from savgs_rig.control.synthesis import design_lqr
from savgs_rig.model import closed_loops, loop_statistics, sampled_loops
from savgs_rig.model.plant import build_linear_model
from savgs_rig.model.roads import WhiteNoiseHighway
from savgs_rig.signals import rms
from savgs_rig.vehicle.configuration import get_configuration

SPEEDUP_TARGET = 100.0
GRID_TARGET_S = 2.0
_OUTPUTS = ("body_acc", "strut_defl", "tyre_defl", "control_u", "link_speed")


def _best_time(fn, repeat: int) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def run_benchmark(config: str = "C1", weights=(1e-4, 1.0, 1e4), cutoff_hz: float = 2.5,
                  dt: float = 1e-3, duration: float = 6.0, seed: int = 0,
                  grid_size: int = 50, repeat: int = 5) -> dict:
    """Run both measurements and return their numbers.

    Parameters
    ----------
    config : str  Configuration name.
    weights : sequence of 3 float  LQR weights (r1, r2, r3) of the design in (a).
    cutoff_hz : float  SAVGS filter cut-off [Hz].
    dt, duration : float  Simulation step and length [s].
    seed : int  Seed of the highway realisation.
    grid_size : int  The grid in (b) is grid_size x grid_size.
    repeat : int  Each timing is the best of this many runs.

    Returns
    -------
    dict
        ``exact_s``, ``simulation_s``, ``speedup`` (target ``speedup_target``),
        ``rms_exact`` / ``rms_simulated`` [SI], ``z_scores``, ``agrees`` (all
        |z| within the family-wise 95 % bound ``z_bound``), ``grid_s`` (target
        ``grid_target_s``), ``grid_stable_points``, ``grid_points`` and the settings.
    """
    cfg = get_configuration(config)
    lm = build_linear_model(cfg)
    K = design_lqr(lm, weights).K
    road = WhiteNoiseHighway(dt=dt, duration=duration, seed=seed)
    V = road.intensity

    def exact():
        # A fresh loop each time: no cached factorisation is reused.
        return loop_statistics.exact_rms(closed_loops.augmented_loop(lm, K, cutoff_hz), V)

    def simulate():
        loop = closed_loops.augmented_loop(lm, K, cutoff_hz)
        run = sampled_loops.simulate_lti(loop, road.samples(), dt)
        return {k: rms(run.outputs[k]) for k in _OUTPUTS}

    t_exact, rms_exact = _best_time(exact, 10 * repeat)
    t_sim, rms_sim = _best_time(simulate, repeat)

    loop = closed_loops.augmented_loop(lm, K, cutoff_hz)
    expected = sampled_loops.expected_mean_square_finite(loop, V, dt, duration)
    sd = sampled_loops.mean_square_sampling_std(loop, V, dt, duration)
    z = {k: (rms_sim[k] ** 2 - expected[k]) / sd[k] for k in _OUTPUTS}
    z_bound = float(stats.norm.ppf(1 - 0.05 / (2 * len(_OUTPUTS))))

    n = grid_size
    r2 = np.logspace(-2, 8, n)
    r3 = np.logspace(-2, 8, n)
    t_grid, grid = _best_time(lambda: weight_grids.weight_grid(lm, 1.0, r2, r3, cutoff_hz, V=V),
                              max(1, repeat // 2))
    return {
        "config": config, "weights": [float(v) for v in weights], "cutoff_hz": cutoff_hz,
        "dt": dt, "duration": duration, "seed": seed,
        "exact_s": t_exact, "simulation_s": t_sim, "speedup": t_sim / t_exact,
        "speedup_target": SPEEDUP_TARGET,
        "rms_exact": {k: rms_exact[k] for k in _OUTPUTS},
        "rms_expected_finite_run": {k: math.sqrt(expected[k]) for k in _OUTPUTS},
        "rms_simulated": rms_sim,
        "z_scores": z, "z_bound": z_bound,
        "agrees": bool(all(abs(v) <= z_bound for v in z.values())),
        "grid_s": t_grid, "grid_target_s": GRID_TARGET_S, "grid_points": n * n,
        "grid_stable_points": int(np.sum(grid.stable)),
        "grid_fallback_points": int(grid.info["fallback_points"]),
    }
