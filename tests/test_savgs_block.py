"""SAVGS block (thesis Figure 3.16, eq. 3.51; SPEC section 4)."""

import math

import numpy as np
import pytest
from scipy import signal

from savgs_rig.control.savgs_block import SavgsBlock, step_overshoot_pct
from savgs_rig.vehicle.configuration import C1, C2
from savgs_rig.vehicle.kinematics import gamma_table

DEG = math.pi / 180.0


@pytest.fixture(scope="module")
def gammas():
    return {"C1": gamma_table(C1), "C2": gamma_table(C2)}


def _check(out, lo, hi):
    assert all(math.isfinite(v) for v in (out.alpha_star, out.alpha, out.alpha_dot, out.u,
                                          out.speed_cmd))
    assert lo <= out.alpha <= hi
    assert lo <= out.alpha_star <= hi


def test_gamma_table_matches_kinematics(gammas):
    # The block reads kinematics.gamma_table's UniformSpline as it is (its scalar
    # path), against the exact Gamma: a cubic spline of a smooth function on a
    # 0.05 deg grid, error << 1e-9 m/rad.
    from savgs_rig.vehicle.kinematics import gamma

    g = gammas["C1"]
    block = SavgsBlock(g, C1.link_range_case2, 1.0, 1e-3)
    assert block.gamma_table is g
    d = np.linspace(0.0, math.pi, 5001)
    err = max(abs(block.gamma_table.at(float(x)) - gamma(C1, C1.alpha_la_eq, float(x)))
              for x in d)
    assert err < 1e-9


def test_filter_step_overshoot_matches_closed_form(gammas):
    # A one-step jump of alpha* by 45 deg (well inside case 2, no stop reached):
    # the link overshoots by 100 exp(-zeta pi / sqrt(1 - zeta^2)) = 4.3255 % at
    # zeta 0.707. The ramp over one 0.1 ms step against a true step changes the
    # peak by O((omega_c dt)^2) ~ 4e-7; sampling the peak every 0.1 ms by less
    # still: tolerance 0.005 percentage points.
    dt = 1e-4
    start = 45.0 * DEG
    block = SavgsBlock(gammas["C1"], C1.link_range_case2, 1.0, dt, start=start)
    jump = 45.0 * DEG
    out = block.step(block.gamma_table.at(start) * jump / dt)
    assert out.alpha_star == pytest.approx(start + jump, abs=1e-12)
    peak = out.alpha
    for _ in range(int(4.0 / dt)):     # 4 s: 18 time constants 1/(zeta omega_c)
        out = block.step(0.0)
        peak = max(peak, out.alpha)
        assert not out.at_stop
    overshoot = 100.0 * (peak - (start + jump)) / jump
    assert step_overshoot_pct(0.707) == pytest.approx(4.3255, abs=1e-4)
    assert overshoot == pytest.approx(step_overshoot_pct(0.707), abs=5e-3)
    assert out.alpha == pytest.approx(start + jump, abs=1e-6)   # settled: unit DC gain


def test_small_signal_u_is_low_pass_of_u_star():
    # With constant Gamma, u = Gamma d(alpha)/dt = H(s) u* exactly, H the filter of
    # eq. 3.51 (Gamma cancels). The block holds u*/Gamma over each step, so its u
    # at t_{k+1} equals scipy's lsim of H with the zero-order-held u* (interp=False)
    # at t_{k+1}: both are exact matrix-exponential solutions, tolerance 1e-6
    # relative to the signal's peak (agreement is ~1e-12 in practice).
    dt, fc, zeta = 1e-3, 2.9, 0.707
    wc = 2.0 * math.pi * fc
    block = SavgsBlock(lambda d: np.full_like(np.asarray(d, dtype=float), 7e-3),
                       C1.link_range_case2, fc, dt, zeta=zeta)
    rng = np.random.default_rng(3)
    n = 3000
    u_star = np.repeat(rng.normal(0.0, 2e-3, n // 20), 20) + 5e-4 * rng.normal(size=n)
    outs = [block.step(v) for v in u_star]
    u = np.array([o.u for o in outs])
    t = np.arange(n + 1) * dt
    h = signal.lti([wc**2], [1.0, 2.0 * zeta * wc, wc**2])
    _, y, _ = signal.lsim(h, np.append(u_star, 0.0), t, interp=False)
    assert np.max(np.abs(u - y[1:])) < 1e-6 * np.max(np.abs(y))
    # the linear regime: no stop, clamp, floor or limit was touched
    assert not any(o.at_stop or o.range_clamped or o.gamma_floored or o.speed_limited
                   for o in outs)


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_case2_driven_into_both_ends_stays_in_range(gammas, name):
    # SPEC section 4: a command that drives case 2 into 0 and 180 deg. A step of
    # alpha* to 180 deg would make the filter peak near 184 deg: the stops hold
    # the link at 180 exactly; then the other way, through Gamma's zero at 1.25 deg
    # (Gamma < 0 below it) into 0 deg.
    cfg = C1 if name == "C1" else C2
    lo, hi = cfg.link_range_case2
    block = SavgsBlock(gammas[name], (lo, hi), 2.9, 1e-3)
    outs = [block.step(1e6) for _ in range(2000)]
    for o in outs:
        _check(o, lo, hi)
    assert any(o.at_stop for o in outs)
    assert outs[-1].alpha == hi and outs[-1].alpha_dot == 0.0
    outs = [block.step(-1e6) for _ in range(2000)]
    for o in outs:
        _check(o, lo, hi)
    assert outs[-1].alpha == lo and outs[-1].alpha_dot == 0.0


@pytest.mark.parametrize("name", ["C1", "C2"])
def test_slow_command_passes_gammas_zero_into_the_end(gammas, name):
    # A moderate command with the servo's speed limit must carry the link through
    # the region around Gamma's zero (|Gamma| below the floor, negative below
    # 1.25 deg) into the 0 deg end and back out again, never trapped at the zero.
    cfg = C1 if name == "C1" else C2
    lo, hi = cfg.link_range_case2
    block = SavgsBlock(gammas[name], (lo, hi), 2.9, 1e-3, speed_limit=6.0,
                       start=20.0 * DEG)
    outs = [block.step(-0.01) for _ in range(3000)]
    for o in outs:
        _check(o, lo, hi)
        assert abs(o.speed_cmd) <= 6.0
    assert any(o.gamma_floored for o in outs)
    assert outs[-1].alpha == pytest.approx(lo, abs=1e-9)
    outs = [block.step(+0.01) for _ in range(3000)]
    for o in outs:
        _check(o, lo, hi)
    assert outs[-1].alpha > 10.0 * DEG


def test_random_garbage_commands_never_leave_range(gammas):
    # Property test with numpy's rng: random configurations, cases, cut-offs,
    # steps, speed limits, starts and commands from 1e-9 to 1e9 m/s (both signs,
    # zeros, long runs of one sign). Invariants: finite, alpha and alpha* in range,
    # |speed command| within its limit.
    rng = np.random.default_rng(20240611)
    kinds = set()
    for trial in range(24):
        name = ("C1", "C2")[trial % 2]
        cfg = C1 if name == "C1" else C2
        lo, hi = (cfg.link_range_case1, cfg.link_range_case2)[(trial // 2) % 2]
        limit = None if rng.random() < 0.5 else float(rng.uniform(0.1, 50.0))
        block = SavgsBlock(gammas[name], (lo, hi), float(rng.uniform(0.1, 5.0)),
                           float(10 ** rng.uniform(-4, -2)), speed_limit=limit,
                           start=float(rng.uniform(lo, hi)),
                           range_margin=float(rng.choice([0.0, 0.01])))
        n = 1500
        mag = 10 ** rng.uniform(-9, 9, n)
        sign = np.repeat(rng.choice([-1.0, 0.0, 1.0], n // 50), 50)
        # without a limit the command is still capped at the range-crossing speed
        cap = (hi - lo) / block.dt if limit is None else limit
        kinds.add(limit is None)
        for v in mag * sign:
            out = block.step(v)
            _check(out, lo, hi)
            assert abs(out.speed_cmd) <= cap * (1 + 1e-12)
    assert kinds == {True, False}   # both branches ran


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_raises(gammas, bad):
    block = SavgsBlock(gammas["C1"], C1.link_range_case1, 2.9, 1e-3)
    block.step(0.01)
    before = block.state
    with pytest.raises(ValueError, match="finite"):
        block.step(bad)
    assert block.state == before


@pytest.mark.parametrize("kwargs", [
    {"cutoff_hz": 0.0}, {"cutoff_hz": -1.0}, {"dt": 0.0}, {"link_range": (1.0, 1.0)},
    {"speed_limit": 0.0}, {"gamma_floor": 0.0}, {"start": 3.5}, {"range_margin": 2.0},
])
def test_bad_parameters_raise(gammas, kwargs):
    args = {"gamma": gammas["C1"], "link_range": C1.link_range_case2, "cutoff_hz": 1.0,
            "dt": 1e-3}
    args.update(kwargs)
    with pytest.raises(ValueError):
        SavgsBlock(**args)


def test_reset_returns_to_rest_at_start(gammas):
    block = SavgsBlock(gammas["C2"], C2.link_range_case1, 0.7, 1e-3)
    for _ in range(100):
        block.step(0.02)
    assert block.state[1] != math.pi / 2
    block.reset()
    assert block.state == (math.pi / 2, math.pi / 2, 0.0)
