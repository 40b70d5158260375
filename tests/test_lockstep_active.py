"""Active rig runs stepped together with their control computed at once in numpy
(savgs_rig.sim.rig.lockstep_active, control.link_drive_batch, runner.execute_lockstep,
point_run.run_points) against the one-at-a-time path they must reproduce.

The reference is the rig's own loop (``loop.simulate_multibody`` with the run's
``RigController``, one MjData a run). MuJoCo's Batch is bit-identical to such a loop,
and the batch's control is the one-at-a-time control's maths on arrays
(``savgs_rig.elementwise``: the same IEEE operations in the same order), so samples,
poses, controller records and rows are compared for equality, not within a tolerance.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from rig_compare import assert_same_poses_and_diagnostics

from savgs_rig import runner
from savgs_rig.control.link_drive_batch import LinkDriveBatch
from savgs_rig.errors import ControllerFault
from savgs_rig.scenario import load_scenario
from savgs_rig.sim.rig.lockstep_active import simulate_active_lockstep
from savgs_rig.sim.rig.loop import simulate_multibody
from savgs_rig.studies.sweep import point_run

REPO = Path(__file__).resolve().parents[1]
C1 = REPO / "scenarios" / "thesis-bump-c1.yaml"
C2 = REPO / "scenarios" / "thesis-bump-c2.yaml"
PLANT = ["controller.type=lqr", "controller.link_stroke_weight=null",
         "controller.command_weight=null"]
# Weight points of the carpets (scenarios/sweeps/weights-bump-c*-rig.yaml), the bump
# moved to 0.5-1.0 s of a 1.5 s run (start_periods 1) to keep the test short.
WEIGHTS = [["controller.weights.r1=1e-6"], ["controller.weights.r1=1e-4"],
           ["controller.weights.r1=1e-8", "controller.weights.r3=100"]]


def scenario(base, *overrides):
    return load_scenario(base, ["duration_s=1.5", "road.start_periods=1.0", *overrides])[0]


def setup_of(scn):
    return runner.Setup(scenario=scn, cfg=runner.configuration_for(scn), road=runner.road_for(scn))


def rig_kw(scn):
    return dict(duration=scn.duration_s, timestep=scn.timestep_s, exciter=scn.road.exciter,
                friction=runner.rig_friction(scn))


def alone(setup):
    """The one-at-a-time run and its finished controller (as runner.execute runs it)."""
    ctl = runner.rig_controller(setup)
    trace = simulate_multibody(setup.cfg, setup.road, controller=ctl, **rig_kw(setup.scenario))
    ctl.finish(trace)
    return trace


def together(setups):
    ctls = [runner.rig_controller(st) for st in setups]
    traces = simulate_active_lockstep(setups[0].cfg, [st.road for st in setups], ctls,
                                      **rig_kw(setups[0].scenario))
    for c, tr in zip(ctls, traces, strict=True):
        if tr is not None:
            c.finish(tr)
    return traces


def assert_traces_equal(tr, ref):
    sig, ref_sig = tr.signals(), ref.signals()
    assert sig.keys() == ref_sig.keys()
    for k, x in sig.items():
        np.testing.assert_array_equal(x, ref_sig[k], err_msg=k)
    assert tr.series.keys() == ref.series.keys()
    for k, x in tr.series.items():
        np.testing.assert_array_equal(x, ref.series[k], err_msg=k)
    assert tr.diagnostics == ref.diagnostics        # link stats, gain, saturation times
    assert_same_poses_and_diagnostics(tr, ref)


@pytest.mark.parametrize("base, overrides", [
    (C1, []),                                          # filter-aware, servo_ideal
    (C2, ["controller.actuator=ideal"]),               # filter-aware, ideal
    (C1, PLANT),                                       # plant LQR, servo_ideal
    (C2, [*PLANT, "controller.actuator=ideal"]),       # plant LQR, ideal
], ids=["c1-filter-aware-servo", "c2-filter-aware-ideal", "c1-plant-servo", "c2-plant-ideal"])
def test_lockstep_active_traces_equal_the_one_at_a_time_traces_bit_for_bit(base, overrides):
    setups = [setup_of(scenario(base, *overrides, *w)) for w in WEIGHTS]
    batch = together(setups)
    # the weights give each run its own link motion: equality below is informative
    peaks = {float(np.max(np.abs(tr.link_angle - tr.link_angle[0]))) for tr in batch}
    assert len(peaks) == len(setups) and min(peaks) > 1e-3
    for st, tr in zip(setups, batch, strict=True):
        assert tr is not None
        assert_traces_equal(tr, alone(st))


def test_a_permutation_of_the_gains_changes_the_runs(monkeypatch):
    # The equality above fails if the batch uses another run's gain: here the gain
    # columns are rotated by one run, and no run matches its one-at-a-time trace.
    setups = [setup_of(scenario(C1, *w)) for w in WEIGHTS]
    init = LinkDriveBatch.__init__

    def rotated(self, drives, dl_dd):
        init(self, drives, dl_dd)
        self.gain = tuple(np.roll(g, 1) for g in self.gain)

    monkeypatch.setattr(LinkDriveBatch, "__init__", rotated)
    for st, tr in zip(setups, together(setups), strict=True):
        assert not np.array_equal(tr.link_angle, alone(st).link_angle)


def test_a_controller_fault_goes_back_to_the_one_at_a_time_path():
    setups = [setup_of(scenario(C1, *w)) for w in WEIGHTS]
    ctls = [runner.rig_controller(st) for st in setups]
    d = ctls[1].drive                     # a non-finite gain: u* NaN at the first call
    d.K = np.full_like(d.K, np.nan)
    d._gains = tuple(d.K.tolist())
    traces = simulate_active_lockstep(setups[0].cfg, [st.road for st in setups], ctls,
                                      **rig_kw(setups[0].scenario))
    assert traces[1] is None and traces[0] is not None and traces[2] is not None
    ctls[0].finish(traces[0])
    assert_traces_equal(traces[0], alone(setups[0]))
    with pytest.raises(ControllerFault, match="u\\* = nan"):   # alone, it is reported
        simulate_multibody(setups[1].cfg, setups[1].road, controller=ctls[1],
                           **rig_kw(setups[1].scenario))


def sine(amplitude, frequency):
    return f'road={{"type": "sine", "amplitude_m": {amplitude}, "frequency_hz": {frequency}}}'


def test_active_points_in_lockstep_give_the_rows_of_points_alone_a_failure_included(
        monkeypatch):
    monkeypatch.setattr(point_run, "ACTIVE_LOCKSTEP_MIN", 2)     # a group of three
    # The 20 mm, 20 Hz post opens the wishbone loop at 3 ms (the step cannot resolve
    # it): the batch hands that run back and the point alone records its error.
    scns = [scenario(C1, "duration_s=1.0", sine(*r))
            for r in [(1e-3, 2.0), (2e-2, 20.0), (2e-3, 5.0)]]
    assert len({runner.group_key(s) for s in scns}) == 1
    runs = runner.execute_lockstep(scns)
    assert [r is None for r in runs] == [False, True, False]
    tasks = [(i, s, "x") for i, s in enumerate(scns)]
    assert [len(g) for g in point_run.lockstep_groups(tasks)[1]] == [3]
    grouped = sorted(point_run.run_points(tasks), key=lambda r: r["index"])
    alone_rows = [point_run.run_point(*t) for t in tasks]
    assert [r["status"] for r in alone_rows] == ["ok", "failed", "ok"]
    assert "wishbone loop opened" in alone_rows[1]["error"]
    for a, b in zip(grouped, alone_rows, strict=True):
        assert (a["index"], a["status"], a["error"]) == (b["index"], b["status"], b["error"])
        assert a["metrics"] == b["metrics"]


def test_active_groups_are_made_of_at_least_their_minimum():
    scns = [scenario(C1, f"controller.weights.r3={10.0 ** (k / 4)}") for k in range(40)]
    tasks = [(i, s, "x") for i, s in enumerate(scns)]
    low = point_run.ACTIVE_LOCKSTEP_MIN
    for n, parts, sizes in ((low - 1, 1, []), (low, 2, [low]), (2 * low + 1, 2, [low, low + 1]),
                            (40, 2, [13, 13, 14])):
        alone, groups = point_run.lockstep_groups(tasks[:n], parts=parts)
        assert [len(g) for g in groups] == sizes, n
        assert len(alone) == n - sum(sizes)


def test_active_groups_hold_at_most_lockstep_max_runs():
    # 17-23 (and 33-35) points of one key cannot be split into groups within both
    # bounds (ACTIVE_LOCKSTEP_MIN 12, LOCKSTEP_MAX 16: 17 // 12 = 1 group); the
    # shipped bandwidth study (scenarios/sweeps/bandwidth-bump-lqr-c1-rig.yaml) has
    # 17 LQR points. Full groups of LOCKSTEP_MAX, the rest alone.
    scns = [scenario(C1, f"controller.weights.r3={10.0 ** (k / 4)}") for k in range(35)]
    tasks = [(i, s, "x") for i, s in enumerate(scns)]
    low, top = point_run.ACTIVE_LOCKSTEP_MIN, point_run.LOCKSTEP_MAX
    for n, parts, sizes in ((17, 1, [top]), (20, 2, [top]), (23, 1, [top]),
                            (24, 1, [low, low]), (33, 1, [top, top]), (35, 2, [top, top])):
        alone, groups = point_run.lockstep_groups(tasks[:n], parts=parts)
        assert [len(g) for g in groups] == sizes, n
        assert sorted(t[0] for t in [*alone, *(t for g in groups for t in g)]) == list(range(n))


def test_points_handed_back_carry_their_share_of_the_batch_in_wall_and_cpu(monkeypatch):
    # A batch that hands every run back (here after 0.3 s of CPU) cost its points that
    # time too: the manifest's points_wall_s / points_cpu_s (what `savgs-rig bench
    # sweep` divides) count it, as they count the share of the runs the batch kept.
    def spin_then_hand_back(scns, nthread=1):
        t = time.process_time()
        while time.process_time() - t < 0.3:
            pass
        return [None] * len(scns)

    monkeypatch.setattr(runner, "execute_lockstep", spin_then_hand_back)
    tasks = [(i, scenario(C1, "duration_s=0.2", "controller.type=passive",
                          f"road.f_r_hz={f}"), "x") for i, f in enumerate((1.8, 2.0))]
    rows = list(point_run.run_lockstep(tasks))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert sum(r["cpu_s"] for r in rows) >= 0.3
    assert sum(r["wall_s"] for r in rows) >= 0.3


def test_the_pool_runs_active_lockstep_groups_with_the_rows_of_points_alone(monkeypatch):
    from savgs_rig.studies.sweep.executors import PoolExecutor

    # (the groups are made here, in this process: two of two runs, for a short test)
    monkeypatch.setattr(point_run, "ACTIVE_LOCKSTEP_MIN", 2)
    scns = [scenario(C1, "duration_s=1.0", f"controller.cutoff_hz={f}")
            for f in (0.5, 0.7, 1.0, 2.0)]                  # a bandwidth study's points
    tasks = [(i, s, "x") for i, s in enumerate(scns)]
    assert [len(g) for g in point_run.lockstep_groups(tasks, parts=2)[1]] == [2, 2]
    with PoolExecutor(2) as pool:
        pooled = sorted(pool.results(tasks), key=lambda r: r["index"])
    for a, b in zip(pooled, [point_run.run_point(*t) for t in tasks], strict=True):
        assert a["status"] == b["status"] == "ok"
        assert a["metrics"] == b["metrics"]


def test_active_lockstep_key_separates_what_cannot_share_a_batch():
    base = runner.active_lockstep_key(scenario(C1))
    assert base is not None
    # what differs per run inside a batch: the weights, the cut-off, the link range,
    # the speed cap, the road, the design model
    for same in ("controller.weights.r1=1e-4", "controller.cutoff_hz=2.0",
                 "controller.link_range_deg=[0, 180]", "road.f_r_hz=1.8",
                 "controller.command_speed_limit_rad_s=3.0", "k_eq_form=simple"):
        assert runner.active_lockstep_key(scenario(C1, same)) == base, same
    # another compiled rig, other grids, another control chain
    for other in (["duration_s=2.0"], ["timestep_s=0.00025"], ["controller.control_dt_s=0.002"],
                  ["road.h_cam_m=0.004"], ["vehicle.k_sus_N_per_m=800.0"],
                  ["friction.rail_coulomb_N=0.05"], ["controller.actuator=ideal"], PLANT):
        key = runner.active_lockstep_key(scenario(C1, *other))
        assert key is not None and key != base, other
    assert runner.active_lockstep_key(scenario(C2)) != base
    # one at a time: the MPC (above), the estimator, the physical servo, the DC motor, the
    # linear model; passive runs have their own key
    mpc = load_scenario(REPO / "scenarios" / "bump-c1-mpc.yaml", ["duration_s=1.5"])[0]
    assert runner.active_lockstep_key(mpc) is None and runner.group_key(mpc) is None
    for alone_only in (["controller.state=estimated"],
                       ["controller.actuator=mg996r"], ["controller.actuator=dc_thesis"],
                       ["model=linear"], ["controller.type=passive"]):
        assert runner.active_lockstep_key(scenario(C1, *alone_only)) is None, alone_only
    assert runner.group_key(scenario(C1))[0] == "active"
    assert runner.group_key(scenario(C1, "controller.type=passive"))[0] == "passive"


def test_link_drive_batch_refuses_drives_it_cannot_step_together():
    s_fa, s_plant = setup_of(scenario(C1)), setup_of(scenario(C1, *PLANT))
    a, b = runner.rig_controller(s_fa), runner.rig_controller(s_plant)
    with pytest.raises(ValueError, match="one kind"):
        LinkDriveBatch([a.drive, b.drive], a.dl_dd_table)
    dc = runner.rig_controller(setup_of(scenario(C1, "controller.actuator=dc_thesis")))
    with pytest.raises(ValueError, match="plant or filter-aware"):
        LinkDriveBatch([a.drive, dc.drive], a.dl_dd_table)
