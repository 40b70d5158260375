"""The tyre rule's weak-duality bound (``BoundProblem.tyre_rule_at``) on hand-made traces:
fast, for mutmut's selection (review5)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from savgs_rig.results import metrics
from savgs_rig.signals import rms
from savgs_rig.studies.bound import BoundProblem


def test_the_tyre_rule_bound_counts_every_sample_the_metrics_count():
    # The tyre rule and the body acceleration are rms over every sample of the trace
    # (N + 1, signals.rms); the QP's cost sums k = 0..N-1. Weak duality bounds J1 over
    # the QP's N steps, so the reported improvement must divide by the passive's sum
    # over all N + 1 samples and take the tyre rule's passive sum over all of them
    # (T(p) <= T(p) + t_N(p)^2 <= T'_passive): else the optimum's own plan beats its own
    # "bound" when the passive's last sample is large. Hand-made traces (N = 4): the
    # passive's last body acceleration 3 m/s^2, the optimum's 0 with the same tyre.
    p = object.__new__(BoundProblem)
    p.N = 4
    p.cost = "sampled"
    p.passive = SimpleNamespace(body_acc=np.array([1.0, 1.0, 1.0, 1.0, 3.0]),
                                tyre_defl=np.array([1.0, 1.0, 1.0, 1.0, 2.0]))
    best = SimpleNamespace(body_acc=np.array([0.5, 0.5, 0.5, 0.5, 0.5]),
                           tyre_defl=np.array([1.5, 1.0, 1.0, 1.0, 0.5]))
    # the optimum is a plan with the tyre not worse than passive (5.5 <= 8 over 5
    # samples), though worse over the QP's 4 steps (5.25 > 4); its own last samples
    # are left out of J1* and T* (the QP's cost)
    assert rms(best.tyre_defl) <= rms(p.passive.tyre_defl)
    own = metrics.improvement_pct(rms(best.body_acc), rms(p.passive.body_acc))
    for r3 in (0.0, 0.2):
        assert p.tyre_rule_at(best, r3) >= own - 1e-12
    # closed form, J1* = 1, J1'_passive = 13, T'_passive = 8, T* = 5.25:
    # r3 = 0: 100 (1 - sqrt(1 / 13)) = 72.265 % (the plan's own);
    # r3 = 0.2: L = 1 - 0.2 (8 - 5.25) = 0.45, 100 (1 - sqrt(0.45 / 13)) = 81.395 %
    assert p.tyre_rule_at(best, 0.0) == pytest.approx(100.0 * (1.0 - math.sqrt(1.0 / 13.0)),
                                                      rel=1e-12)
    assert p.tyre_rule_at(best, 0.2) == pytest.approx(
        100.0 * (1.0 - math.sqrt(0.45 / 13.0)), rel=1e-12)
    # r3 = 1: L = 1 - 2.75 < 0, clamped to 0: no bound below 100 %
    assert p.tyre_rule_at(best, 1.0) == pytest.approx(100.0, rel=1e-12)
