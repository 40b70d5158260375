"""The link drives of many runs stepped at once (control.link_drive_batch.LinkDriveBatch)
against each run's own LinkDrive stepped alone, with no simulation in between.

Reference: ``LinkDrive.step`` (the scalar path every run uses). The batch computes the
same maths (``savgs_rig.elementwise``: the same IEEE operations in the same order on
arrays), so every step's record is compared for equality, not within a tolerance.
The states and strut forces are random and large enough to drive each limit: the
speed cap, the range clamp, the link's end stops, the servo's torque-speed line
(loads beyond twice stall included) and the gamma floor near the ends of case 2.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from savgs_rig import elementwise as ew
from savgs_rig import runner
from savgs_rig.control.link_drive_batch import LinkDriveBatch, vectorisable
from savgs_rig.scenario import load_scenario

REPO = Path(__file__).resolve().parents[1]
C1 = REPO / "scenarios" / "thesis-bump-c1.yaml"
PLANT = ["controller.type=lqr", "controller.link_stroke_weight=null",
         "controller.command_weight=null"]
# Runs that differ in what a batch lets differ: weights, cut-off, link range, cap.
RUNS = [[], ["controller.weights.r1=1e-4"], ["controller.cutoff_hz=3.0"],
        ["controller.link_range_deg=[0, 180]"], ["controller.command_speed_limit_rad_s=2.0"],
        ["controller.weights.r3=1e4", "controller.link_range_deg=[0, 180]",
         "controller.cutoff_hz=10.0"]]


def controllers(*overrides):
    out = []
    for run in RUNS:
        scn = load_scenario(C1, [*overrides, *run])[0]
        out.append(runner.rig_controller(runner.Setup(
            scenario=scn, cfg=runner.configuration_for(scn), road=runner.road_for(scn))))
    return out


def inputs(n_steps, n_runs, seed):
    """States [m, m, m/s, m/s] and strut forces [N] that reach every limit."""
    rng = np.random.default_rng(seed)
    scale = np.array([3e-3, 1e-3, 0.3, 0.3])[:, None, None]
    x = scale * rng.standard_normal((4, n_steps, n_runs)) * rng.choice(
        [0.1, 1.0, 30.0], (1, n_steps, n_runs))
    # a slow drift as well, so the link runs into the range's ends and stays there
    # and a square wave: steps of the command the filter overshoots into the stops
    x[0] += 4e-3 * np.sin(np.linspace(0, 6 * np.pi, n_steps))[:, None]
    x[2] += 2.0 * np.sign(np.sin(np.linspace(0, 10 * np.pi, n_steps)))[:, None]
    force = 30.0 * rng.standard_normal((n_steps, n_runs)) * rng.choice([0.1, 1.0, 20.0],
                                                                        (n_steps, n_runs))
    return x, force


@pytest.mark.parametrize("overrides", [[], ["controller.actuator=ideal"], PLANT,
                                       [*PLANT, "controller.actuator=ideal"]],
                         ids=["filter-aware-servo", "filter-aware-ideal", "plant-servo",
                              "plant-ideal"])
def test_batch_steps_equal_each_drive_stepped_alone_bit_for_bit(overrides):
    ctls = controllers(*overrides)
    alone = controllers(*overrides)
    batch = LinkDriveBatch([c.drive for c in ctls], ctls[0].dl_dd_table)
    n_steps, n = 1500, len(ctls)
    x, force = inputs(n_steps, n, seed=3)
    rows = []
    for k in range(n_steps):
        angle, row, finite = batch.step(tuple(x[:, k]), force[k])
        assert finite.all()
        rows.append(np.array(row, dtype=float))
    rows = np.array(rows)                                   # (steps, 9, runs)
    for r, c in enumerate(alone):
        load = c._load
        for k in range(n_steps):
            load.strut_force = float(force[k, r])
            c.drive.step(tuple(float(v) for v in x[:, k, r]), k)
        ref = np.array(c.drive._rows, dtype=float)[:, :9]
        np.testing.assert_array_equal(rows[:, :, r], ref, err_msg=f"run {r}")
    # every limit was reached by some run (the equality above covers the branches)
    hit = rows[:, 5:8].reshape(n_steps, 3, n).any(axis=(0, 2))
    assert hit.all(), "at stop, speed limited, range clamped"
    assert np.ptp(rows[:, 2]) > 1.0                          # the link swept its range


def test_a_non_finite_state_is_flagged_for_that_run_only():
    ctls = controllers()
    batch = LinkDriveBatch([c.drive for c in ctls], ctls[0].dl_dd_table)
    x, force = inputs(3, len(ctls), seed=5)
    x[2, 1, 4] = np.nan
    force[2, 2] = np.inf
    with np.errstate(invalid="ignore"):
        for k in range(3):
            _, _, finite = batch.step(tuple(x[:, k]), force[k])
            expected = np.ones(len(ctls), bool)
            if k == 1:
                expected[4] = False
            if k == 2:
                expected[[2, 4]] = False          # run 4 stays NaN from its state
            np.testing.assert_array_equal(finite, expected)


def test_vectorisable_drives_are_the_lqrs_on_the_ideal_link_or_the_reduced_servo():
    assert vectorisable(controllers()[0].drive)
    assert vectorisable(controllers("controller.actuator=ideal")[0].drive)
    assert not vectorisable(controllers("controller.actuator=dc_thesis")[0].drive)
    assert not vectorisable(controllers("controller.actuator=dc_datasheet")[0].drive)


@pytest.mark.parametrize("x, lo, hi", [(-0.0, 0.0, 1.0), (0.0, -0.0, 1.0), (-0.0, -1.0, 0.0),
                                       (0.0, -1.0, -0.0), (2.0, 0.0, 1.0),
                                       (-3.0, 0.0, 1.0), (math.nan, 0.0, 1.0),
                                       (1.0, 0.0, 1.0), (0.5, 0.0, 1.0)])
def test_the_array_selections_give_the_float_selections_value_and_sign(x, lo, hi):
    got = ew.clamp_arrays(np.array([x]), lo, hi)[0]
    want = ew.clamp(x, lo, hi)
    assert (math.isnan(got) and math.isnan(want)) or (
        got == want and math.copysign(1, got) == math.copysign(1, want))
    for cond in (True, False):
        assert ew.pick_arrays(np.array([cond]), x, lo)[0] == ew.pick(cond, x, lo) or math.isnan(x)


def test_a_batch_of_one_drive_steps_as_the_drive_alone():
    ctl, ref = controllers()[3], controllers()[3]
    batch = LinkDriveBatch([ctl.drive], ctl.dl_dd_table)
    x, force = inputs(200, 1, seed=7)
    for k in range(200):
        angle, _, _ = batch.step(tuple(x[:, k]), force[k])
        ref._load.strut_force = float(force[k, 0])
        ref.drive.step(tuple(float(v) for v in x[:, k, 0]), k)
        assert angle[0] == ref.drive.link_angle


def test_link_drive_batch_names_what_its_drives_do_not_share():
    fa, plant = controllers()[0], controllers(*PLANT)[0]
    ideal = controllers("controller.actuator=ideal")[0]
    fast = controllers("controller.control_dt_s=0.002")[0]
    c2 = runner.rig_controller(runner.Setup(
        scenario=(s := load_scenario(REPO / "scenarios" / "thesis-bump-c2.yaml")[0]),
        cfg=runner.configuration_for(s), road=runner.road_for(s)))
    dc = controllers("controller.actuator=dc_thesis")[0]
    for other, what in ((plant, "one kind"), (ideal, "one actuator"),
                        (fast, "one control period"), (c2, "one configuration"),
                        (dc, "every drive must be a plant or filter-aware LQR on the ideal link")):
        with pytest.raises(ValueError, match=f"^LinkDriveBatch: .*{what}"):
            LinkDriveBatch([fa.drive, other.drive], fa.dl_dd_table)
    with pytest.raises(ValueError, match="every drive"):
        LinkDriveBatch([], fa.dl_dd_table)


def test_end_stop_holds_the_link_and_zeroes_only_an_outward_speed():
    from savgs_rig.hardware.actuator_common import end_stop

    rng = (0.2, 2.8)
    assert end_stop(3.0, 0.5, rng) == (2.8, 0.0, True)        # out at the top: held
    assert end_stop(3.0, -0.5, rng) == (2.8, -0.5, True)      # leaving the top: kept
    assert end_stop(0.1, -0.5, rng) == (0.2, 0.0, True)
    assert end_stop(0.1, 0.5, rng) == (0.2, 0.5, True)
    assert end_stop(1.0, 0.5, rng) == (1.0, 0.5, False)
    assert end_stop(9.0, 0.5, None) == (9.0, 0.5, False)      # no stops
    a = np.array([3.0, 3.0, 0.1, 0.1, 1.0])
    w = np.array([0.5, -0.5, -0.5, 0.5, 0.5])
    th, sp, hit = end_stop(a, w, (np.full(5, 0.2), np.full(5, 2.8)), ew.pick_arrays)
    assert th.tolist() == [2.8, 2.8, 0.2, 0.2, 1.0]
    assert sp.tolist() == [0.0, -0.5, 0.0, 0.5, 0.5] and hit.tolist() == [1, 1, 1, 1, 0]


def test_the_servo_on_its_line_ends_the_step_at_the_line():
    # ServoMG996R's notes: when the mean speed the position loop asks for is beyond
    # the torque-speed line, the step runs on the line: its mean and end speed are
    # the line's speed (checked over a grid of errors, feed-forward speeds and loads).
    from savgs_rig.hardware.servo import ServoMG996R

    dt = 4e-3
    seen = set()
    for cmd in np.linspace(-0.4, 0.4, 17):
        for speed_cmd in np.linspace(-40.0, 40.0, 17):
            for load in (-2.5, -0.5, 0.0, 0.5, 2.5):
                s = ServoMG996R(angle_range=(0.0, math.pi), start=1.5)
                lo, hi = s.speed_bounds(load)
                th, end = s.step(1.5 + cmd, speed_cmd, load, dt)
                if s.speed_limited:
                    side = hi if th > 1.5 else lo
                    assert end == side and th == 1.5 + side * dt, (cmd, speed_cmd, load)
                    seen.add(side == hi)
                else:
                    assert lo <= (th - 1.5) / dt <= hi and lo <= end <= hi
    assert seen == {True, False}
