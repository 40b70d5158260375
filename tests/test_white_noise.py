"""Simulated white-noise rms converges to the exact (Lyapunov) value, SPEC section 5.

An ensemble of seeded highway runs (roads.WhiteNoiseHighway: each sample
N(0, V/dt) held over dt = 1 ms, 6 s as in the thesis) is simulated with the exact
ZOH discretisation from rest. Its ensemble-mean mean square differs from the
stationary continuous-time value by two known biases, both computed exactly by
``expected_mean_square_finite`` (the discrete covariance propagated from rest):

- time step: held noise has intensity V only at low frequency (for C1 passive
  body acceleration -0.08 %, tyre deflection -0.07 %);
- start at rest: the first ~1/|slowest pole| s are quieter than steady state
  (C1 passive: body acceleration -0.34 %, strut deflection -0.66 %; the
  thesis-structure loop's link speed -6.1 %, its slowest pole being -1.7 1/s).

The test: the ensemble's normalised rms must lie within its 95 % interval of the
exact normalised rms times sqrt(1 + bias). The interval is family-wise over all
outputs of a test (Bonferroni, Student t with n - 1 dof), its half-width from the
ensemble's own spread by the delta method. The drifting outputs of the thesis's
loop (susp_defl, not stationary: exact_rms gives inf) are checked against the
finite-run expectation alone.
"""

import math

import numpy as np
import pytest
from scipy import stats

from savgs_rig.control import synthesis as S
from savgs_rig.model import linear_model as L
from savgs_rig.model.roads import WhiteNoiseHighway
from savgs_rig.vehicle.configuration import C1, C2

N_SEEDS = 100
DT, DURATION = 1e-3, 6.0
V = WhiteNoiseHighway().intensity  # 2 pi 4.9e-6 25 m^2/s, eq. 3.66


def _ensemble_mean_squares(loop):
    w = np.column_stack([WhiteNoiseHighway(dt=DT, duration=DURATION, seed=s).samples()
                         for s in range(N_SEEDS)])
    run = L.simulate_lti(loop, w, DT)
    assert run.t[-1] == pytest.approx(DURATION)
    return {k: np.mean(y ** 2, axis=0) for k, y in run.outputs.items()}


def _check(loop, names, stationary=True):
    ms = _ensemble_mean_squares(loop)
    expected = L.expected_mean_square_finite(loop, V, DT, DURATION)
    exact = L.exact_variances(loop, 1.0)  # normalised: unit intensity
    crit = stats.t.ppf(1 - 0.05 / (2 * len(names)), N_SEEDS - 1)
    for k in names:
        m, se = float(np.mean(ms[k])), float(np.std(ms[k], ddof=1) / math.sqrt(N_SEEDS))
        n_sim = math.sqrt(m / V)
        half = crit * se / (2 * math.sqrt(m * V))
        if stationary:
            bias = expected[k] / (exact[k] * V) - 1
            assert abs(bias) < 0.1, (k, bias)
            target = math.sqrt(exact[k] * (1 + bias))
        else:
            target = math.sqrt(expected[k] / V)
        assert abs(n_sim - target) <= half, (k, n_sim, target, half)


def test_passive_c1():
    _check(L.passive_loop(L.build_linear_model(C1)), ["body_acc", "strut_defl", "tyre_defl"])


def test_passive_c2():
    _check(L.passive_loop(L.build_linear_model(C2)), ["body_acc", "strut_defl", "tyre_defl"])


def test_thesis_loop_through_savgs_block():
    # The regularised thesis-structure LQR through the linearised block at 2.5 Hz.
    lm = L.build_linear_model(C1)
    loop = L.augmented_loop(lm, S.design_lqr(lm, (1e-4, 1.0, 1e4)).K, 2.5)
    _check(loop, ["body_acc", "strut_defl", "tyre_defl", "control_u", "link_speed", "u_star"])
    # susp_defl random-walks with the road height: no stationary value ...
    assert L.exact_rms(loop, V)["susp_defl"] == math.inf
    # ... but its mean square over a 6 s run from rest is still exact.
    _check(loop, ["susp_defl", "link_angle_dev"], stationary=False)


def test_filter_aware_loop():
    lm = L.build_linear_model(C1)
    loop = L.filter_aware_loop(lm, S.filter_aware_lqr(lm, (1.0, 1e4, 1e6), 2.5).K, 2.5)
    _check(loop, ["body_acc", "strut_defl", "susp_defl", "tyre_defl", "control_u",
                  "link_speed", "link_angle_dev"])


def test_stated_biases():
    # The numbers quoted in the module docstring, recomputed (to 0.02 points).
    lm = L.build_linear_model(C1)
    pas = L.passive_loop(lm)
    ex = L.exact_variances(pas, V)
    fin = L.expected_mean_square_finite(pas, V, DT, DURATION)
    disc = L.discrete_stationary_variances(pas, V, DT)
    assert 100 * (disc["body_acc"] / ex["body_acc"] - 1) == pytest.approx(-0.08, abs=0.02)
    assert 100 * (fin["body_acc"] / disc["body_acc"] - 1) == pytest.approx(-0.34, abs=0.02)
    assert 100 * (fin["strut_defl"] / disc["strut_defl"] - 1) == pytest.approx(-0.66, abs=0.02)
    loop = L.augmented_loop(lm, S.design_lqr(lm, (1e-4, 1.0, 1e4)).K, 2.5)
    fl = L.expected_mean_square_finite(loop, V, DT, DURATION)
    exl = L.exact_variances(loop, V)
    assert 100 * (fl["link_speed"] / exl["link_speed"] - 1) == pytest.approx(-6.1, abs=0.05)


def test_benchmark_single_run_agrees():
    # bench_linear's one 6 s run (seed 0) must sit inside the family-wise 95 %
    # band of its own sampling error around the exact finite-run expectation
    # (timings are reported, not asserted).
    from savgs_rig.bench.linear import run_benchmark

    r = run_benchmark(grid_size=5, repeat=1)
    assert r["agrees"], r["z_scores"]
    assert r["grid_points"] == 25 and r["exact_s"] > 0 and r["simulation_s"] > 0
