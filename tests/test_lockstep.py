"""Passive rig runs stepped together (savgs_rig.sim.rig.lockstep, runner.execute_lockstep,
point_run.run_points) against the one-at-a-time path they must reproduce.

The reference is the rig's own loop (``loop.simulate_multibody``, one MjData a run):
MuJoCo's Batch documents bit-identical results to such a loop, so the samples, the
poses and every row are compared for equality, not within a tolerance.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rig_compare import assert_same_poses_and_diagnostics

from savgs_rig import runner
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig.lockstep import simulate_passive_lockstep
from savgs_rig.sim.rig.loop import simulate_multibody
from savgs_rig.studies.sweep import point_run

REPO = Path(__file__).resolve().parents[1]
BUMP = REPO / "scenarios" / "thesis-bump-c1.yaml"


def scenario(*overrides):
    return load_scenario(BUMP, ["duration_s=2.0", "controller.type=passive", *overrides])[0]


def sine(amplitude, frequency):
    return f'road={{"type": "sine", "amplitude_m": {amplitude}, "frequency_hz": {frequency}}}'


def setups(scns):
    return [runner.Setup(scenario=s, cfg=runner.configuration_for(s), road=runner.road_for(s))
            for s in scns]


@pytest.mark.parametrize("overrides", [
    [["road.start_periods=1.0"], ["road.start_periods=1.0", "road.f_r_hz=2.2"],
     ["road.start_periods=2.0"]],                                               # the cam
    [[sine(1e-3, 2.0)], [sine(2e-3, 5.0)]],                                     # the post
], ids=["cam", "post"])
def test_lockstep_traces_equal_the_one_at_a_time_traces_bit_for_bit(overrides):
    sts = setups([scenario(*o) for o in overrides])
    s0 = sts[0].scenario
    kw = dict(duration=s0.duration_s, timestep=s0.timestep_s, exciter=s0.road.exciter,
              friction=runner.rig_friction(s0))
    batch = simulate_passive_lockstep(sts[0].cfg, [st.road for st in sts], nthread=1, **kw)
    peaks = {float(np.max(np.abs(tr.body_acc))) for tr in batch}
    assert len(peaks) == len(sts) and min(peaks) > 0.1    # each road moves the body
    for st, tr in zip(sts, batch, strict=True):
        ref = simulate_multibody(st.cfg, st.road, **kw)
        assert tr is not None
        sig, ref_sig = tr.signals(), ref.signals()
        assert sig.keys() == ref_sig.keys()
        for k, x in sig.items():
            np.testing.assert_array_equal(x, ref_sig[k], err_msg=k)
        assert_same_poses_and_diagnostics(tr, ref)


def test_points_in_lockstep_give_the_rows_of_points_alone_a_failure_included():
    # The 20 mm, 20 Hz post opens the wishbone loop at 3 ms (the step cannot resolve
    # it): the batch hands that run back and the point alone records its error.
    scns = [scenario(sine(1e-3, 2.0)), scenario(sine(2e-2, 20.0)), scenario(sine(2e-3, 5.0))]
    tasks = [(i, s, "x") for i, s in enumerate(scns)]
    together = sorted(point_run.run_points(tasks), key=lambda r: r["index"])
    alone = [point_run.run_point(*t) for t in tasks]
    assert [r["status"] for r in alone] == ["ok", "failed", "ok"]
    assert "wishbone loop opened" in alone[1]["error"]
    for a, b in zip(together, alone, strict=True):
        assert (a["index"], a["status"], a["error"]) == (b["index"], b["status"], b["error"])
        assert a["metrics"] == b["metrics"]


def test_lockstep_key_groups_only_passive_rig_runs_of_one_rig():
    base = runner.lockstep_key(scenario())
    assert base is not None
    assert runner.lockstep_key(scenario("road.f_r_hz=1.8")) == base      # the road only
    assert runner.lockstep_key(scenario("duration_s=3.0")) != base       # other grids
    assert runner.lockstep_key(scenario("road.h_cam_m=0.004")) != base   # another cam
    # another compiled rig: the strut, the corner's geometry, the friction, the step
    for other in ("vehicle.k_sus_N_per_m=800.0", "vehicle.m_s_kg=2.0",
                  "vehicle.geometry.l_sl_mm=6.0", "friction.rail_coulomb_N=0.05",
                  "timestep_s=0.00025"):
        assert runner.lockstep_key(scenario(other)) != base, other
    assert runner.lockstep_key(scenario("model=linear")) is None
    assert runner.lockstep_key(load_scenario(BUMP, ["duration_s=2.0"])[0]) is None  # active


def test_lockstep_refuses_roads_needing_two_rigs():
    sts = setups([scenario(), scenario("road.h_cam_m=0.004")])
    with pytest.raises(ValueError, match="one compiled rig"):
        simulate_passive_lockstep(sts[0].cfg, [st.road for st in sts], duration=1.0,
                                  timestep=5e-4, exciter="cam")
    with pytest.raises(ValueError, match="one lockstep key"):
        runner.execute_lockstep([scenario(), scenario("duration_s=3.0")])


def test_lockstep_groups_split_a_key_over_the_workers():
    from savgs_rig.studies.sweep.point_run import LOCKSTEP_MAX, lockstep_groups

    passive = [(i, scenario(f"road.f_r_hz={1.5 + 0.01 * i}"), "x") for i in range(5)]
    active = [(9, load_scenario(BUMP, ["duration_s=2.0"])[0], "x")]
    alone, groups = lockstep_groups(passive + active, parts=2)
    assert [t[0] for t in alone] == [9]
    assert [[t[0] for t in g] for g in groups] == [[0, 1], [2, 3, 4]]
    alone, groups = lockstep_groups(passive[:3], parts=2)      # a part of one runs alone
    assert [t[0] for t in alone] == [0] and [[t[0] for t in g] for g in groups] == [[1, 2]]
    many = [(i, passive[0][1], "x") for i in range(LOCKSTEP_MAX + 2)]
    _, groups = lockstep_groups(many)
    assert sorted(len(g) for g in groups) == [9, 9]
