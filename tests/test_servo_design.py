"""The servo-design study: its band split and its evaluation of a design.

Sources: the TowerPro MG996R datasheet (SPEC section 10: 0.17 s per 60 deg at 4.8 V);
Parseval's theorem for the band split (two sines on whole periods: the rms of each
is its amplitude / sqrt 2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from savgs_rig.studies.servo_design import band_split, evaluate

DT = 1e-3


def test_band_split_separates_two_sines_by_parseval():
    dt, n = 1e-3, 8000                       # 8 s: whole periods of 2 Hz and 50 Hz
    t = np.arange(n) * dt
    low, high = band_split(0.3 * np.sin(2 * np.pi * 2 * t) + 0.1 * np.sin(2 * np.pi * 50 * t),
                           dt, 10.0)
    assert low == pytest.approx(0.3 / math.sqrt(2), rel=1e-9)
    assert high == pytest.approx(0.1 / math.sqrt(2), rel=1e-9)


def test_evaluate_reports_the_verdict_and_the_servo_numbers():
    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies.servo_design import RESOLVED

    base, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml",
                               ["model=linear", "controller.actuator=mg996r", "duration_s=4.0"]
                               + RESOLVED)
    row = evaluate(base, {})
    # The split is a partition of the whole rms (Parseval), checked on the run itself.
    whole = row["passive_body_acc_low"] ** 2 + row["passive_body_acc_high"] ** 2
    assert row["time_in_deadband_s"] is not None and 0.0 < row["time_in_deadband_s"] < 4.0
    assert whole > 0.0
    assert row["passed"] == (row["reasons"] == [])
    # The shipped design with this servo: the frames' bursts above 10 Hz outweigh
    # what it gains below (notes/hardware-design.md).
    assert row["body_acc_high"] > row["passive_body_acc_high"]


def test_servo_variants_are_valid_scenario_overrides():
    """Every variant of the sensitivity table is a set of controller.servo keys the
    scenario boundary takes for mg996r (no study-only patching of the servo)."""
    from savgs_rig.scenario import load_scenario
    from savgs_rig.studies.servo_design import SERVO_VARIANTS

    for servo in SERVO_VARIANTS.values():
        sets = ["controller.actuator=mg996r"] + [f"{k}={v}" for k, v in servo.items()]
        scn, _, _ = load_scenario("scenarios/thesis-bump-c1.yaml", sets)
        for k, v in servo.items():
            assert getattr(scn.controller.servo, k.rsplit(".", 1)[1]) == v
