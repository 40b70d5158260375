"""`savgs-rig bench mpc` runs and reports what the issue asks per design (no timing
assertions: the machine is shared; the timings are read from the MPC's own record)."""

from savgs_rig.bench import mpc as bm

KEYS = {"solve_median_s", "solve_p99_s", "solve_max_s", "wall_median_s", "wall_p99_s",
        "control_dt_s", "calls", "fallbacks", "overruns", "realtime_factor",
        "end_to_end_s", "p99_under_period"}


def test_bench_mpc_on_a_short_run_returns_its_keys():
    # 3.6 s: the cam's bump starts at 3 s (6 periods of 2 Hz), so the bound's passive
    # run is not zero there. One servo design (call per 20 ms frame) and one
    # speed-commanded one (call per 4 ms QP step).
    designs = {k: bm.DESIGNS[k] for k in ("bump-c1-preview", "bump-c1-mpc.ideal")}
    bounds = {"bump-c1.mg996r": bm.BOUNDS["bump-c1.mg996r"]}
    out = bm.run_benchmark(duration_s=3.6, designs=designs, bounds=bounds, realistic={})
    assert set(out["designs"]) == set(designs) and set(out["bounds"]) == set(bounds)
    assert out["realistic"] == {}
    for key, r in out["designs"].items():
        assert KEYS <= set(r)
        assert r["duration_s"] == 3.6 and r["model"] == "multibody"
        assert r["solve_median_s"] <= r["solve_p99_s"] <= r["solve_max_s"]
        assert out[f"{key}.solve_p99_s"] == r["solve_p99_s"]
    servo, ideal = out["designs"]["bump-c1-preview"], out["designs"]["bump-c1-mpc.ideal"]
    # The call period: the MG996R's 20 ms frame; the ideal link's 4 ms QP step. Calls:
    # one per period over 3.6 s (the speed-commanded link is also called at t = 3.6 s).
    assert servo["control_dt_s"] == 0.02 and servo["calls"] == 180
    assert ideal["control_dt_s"] == 0.004 and ideal["calls"] in (900, 901)
    b = out["bounds"]["bump-c1.mg996r"]
    assert b["wall_s"] > 0 and b["r3_solves"] >= 1 and b["body_acc_pct"] > 0
    assert set(out["targets_met"]) == {"solve_p99_under_control_dt", "rig_realtime_factor",
                                       "bound_wall"}
