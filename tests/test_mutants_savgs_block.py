"""SAVGS block: closed forms, boundaries and flags the mutation run found unchecked.

Each test compares against a number from outside the block's code: the closed
forms of a 2nd-order low pass (natural frequency, damping, overshoot, DC gain),
kinematics.gamma_table / a plain math function for the Gamma table, the geometry
of the link range, and the identity alpha*(k+1) - alpha*(k) = speed_cmd * dt.
See notes/mutation-testing.md.
"""

import math

import numpy as np
import pytest
from scipy import signal

from savgs_rig.control.savgs_block import (
    SavgsBlock,
    discrete_chain,
    filter_matrices,
    step_overshoot_pct,
)
from savgs_rig.vehicle.configuration import C1
from savgs_rig.vehicle.kinematics import gamma_table

CASE1 = C1.link_range_case1          # 20-160 deg: the range does not start at 0
WIDTH1 = CASE1[1] - CASE1[0]


@pytest.fixture(scope="module")
def gamma_c1():
    return gamma_table(C1)


def _const(value):
    """A Gamma that is the same at every link angle [m/rad] (vectorised)."""
    return lambda x: np.full_like(np.asarray(x, dtype=float), value)


# ------------------------------------------------------------------ the low pass

@pytest.mark.parametrize("omega_c,zeta", [(2 * math.pi * 2.9, 0.707), (10.0, 0.3)])
def test_filter_matrices_have_the_closed_form_poles_gain_and_overshoot(omega_c, zeta):
    # Thesis eq. 3.52: alpha/alpha* = w_c^2 / (s^2 + 2 zeta w_c s + w_c^2). Poles of
    # modulus w_c with real part -zeta w_c, unit DC gain, step overshoot
    # 100 exp(-zeta pi / sqrt(1 - zeta^2)) (4.33 % at 0.707), peak at pi / w_d.
    A, B, C, D = filter_matrices(omega_c, zeta)
    poles = np.linalg.eigvals(A)
    assert np.allclose(np.abs(poles), omega_c, rtol=1e-12)
    assert np.allclose(poles.real, -zeta * omega_c, rtol=1e-12)
    dc = float((C @ np.linalg.solve(-A, B) + D)[0, 0])
    assert dc == pytest.approx(1.0, abs=1e-12)
    w_d = omega_c * math.sqrt(1 - zeta**2)
    t = np.linspace(0.0, 3 * math.pi / w_d, 30001)
    _, y = signal.step(signal.StateSpace(A, B, C, D), T=t)
    over = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert (y.max() - 1.0) * 100 == pytest.approx(over, abs=1e-3)
    assert t[np.argmax(y)] == pytest.approx(math.pi / w_d, rel=1e-3)
    assert y[0] == pytest.approx(0.0, abs=1e-12)      # no feed-through


def test_overshoot_closed_form_values_and_critical_damping():
    # SPEC section 4: the DC motor loop T(s) = 7.937e8/(s^2 + 3.979e4 s + 7.937e8)
    # overshoots 4.35 %; 4.33 % at zeta 0.707 (thesis eq. 3.51); no overshoot at or
    # above critical damping.
    zeta_dc = 3.979e4 / (2 * math.sqrt(7.937e8))
    # (4-digit coefficients: zeta to 1.5e-4, overshoot to 0.006 %)
    assert step_overshoot_pct(zeta_dc) == pytest.approx(4.35, abs=0.01)
    assert step_overshoot_pct(0.707) == pytest.approx(4.3255, abs=1e-3)
    assert step_overshoot_pct(1.0) == 0.0
    assert step_overshoot_pct(1.5) == 0.0
    assert step_overshoot_pct(2.5) == 0.0


def test_discrete_chain_shapes_and_integrator_row():
    # States [alpha*, alpha, alpha_dot], input the held link speed command: Phi 3x3,
    # Gamma 3; the alpha* row is a pure integrator [1, 0, 0 | dt]; a held speed v
    # for a long time makes alpha follow alpha* with the ramp lag 2 zeta v / w_c
    # (the low pass's velocity error constant).
    w, z, dt = 2 * math.pi * 2.9, 0.707, 1e-3
    phi, gam = discrete_chain(w, z, dt)
    assert phi.shape == (3, 3) and gam.shape == (3,)
    assert np.allclose(phi[0], [1.0, 0.0, 0.0], atol=1e-15)
    assert gam[0] == pytest.approx(dt, rel=1e-12)
    x, v = np.zeros(3), 0.2
    for _ in range(5000):
        x = phi @ x + gam * v
    assert x[0] - x[1] == pytest.approx(2 * z * v / w, rel=1e-6)
    assert x[2] == pytest.approx(v, rel=1e-6)


# ------------------------------------------------------------------ the Gamma table

def test_gamma_table_on_a_range_not_starting_at_zero(gamma_c1):
    # Case 1 starts at 20 deg: a Gamma that is not a table is tabulated on the
    # range, indexed from the range's start.
    block = SavgsBlock(lambda x: gamma_c1(x), CASE1, 2.9, 1e-3)
    assert block.gamma_table.lo == CASE1[0] and block.gamma_table.hi == CASE1[1]
    d = np.linspace(CASE1[0], CASE1[1], 3001)
    err = max(abs(block.gamma_table.at(float(x)) - float(gamma_c1(x))) for x in d)
    assert err < 1e-9
    # just outside the range (3 grid steps of 6e-4 rad) the table extrapolates its
    # end cubic (smooth Gamma)
    for x in (CASE1[0] - 2e-3, CASE1[1] + 2e-3):
        assert block.gamma_table.at(x) == pytest.approx(float(gamma_c1(x)), abs=1e-9)


def test_scalar_only_gamma_is_tabulated_point_by_point():
    # A Gamma written with math (scalars only) must give the same table.
    def g(x):
        return 0.007 * math.sin(x) + 1e-3
    block = SavgsBlock(g, CASE1, 2.9, 1e-3)
    for x in np.linspace(CASE1[0], CASE1[1], 101):
        assert block.gamma_table.at(float(x)) == pytest.approx(g(float(x)), abs=1e-12)


def test_array_only_gamma_is_tabulated_in_one_call():
    # A Gamma that only takes arrays (a table look-up on the whole grid).
    calls = []

    def g(x):
        calls.append(x.shape)                 # a float has no shape: arrays only
        return 0.007 * np.sin(x) + 1e-3
    block = SavgsBlock(g, CASE1, 2.9, 1e-3)
    assert calls == [(4097,)]
    assert block.gamma_table.at(1.0) == pytest.approx(0.007 * math.sin(1.0) + 1e-3, abs=1e-12)


def test_non_finite_gamma_is_refused_with_the_count():
    # Gamma undefined (NaN) above 2.5 rad on the 0..pi grid of 4097 points.
    x = np.linspace(0.0, math.pi, 4097)
    n_bad = int(np.count_nonzero(x > 2.5))
    with pytest.raises(ValueError, match=rf"finite.*found {n_bad} non-finite"):
        SavgsBlock(lambda d: np.where(np.asarray(d) > 2.5, np.nan, 0.007),
                   (0.0, math.pi), 2.9, 1e-3)


# ------------------------------------------------------------------ parameters

BASE = {"link_range": CASE1, "cutoff_hz": 1.0, "dt": 1e-3}


@pytest.mark.parametrize("kwargs,message", [
    ({"link_range": (0.0, math.inf)}, "link_range"),
    ({"link_range": (-math.inf, 1.0)}, "link_range"),
    ({"link_range": (math.nan, 1.0)}, "link_range"),
    ({"link_range": (1.0, 1.0)}, "link_range"),
    ({"link_range": (2.0, 1.0)}, "link_range"),
    ({"cutoff_hz": 0.0}, "cutoff_hz"),
    ({"cutoff_hz": math.inf}, "cutoff_hz"),
    ({"dt": -1e-3}, "dt must be"),
    ({"dt": math.inf}, "dt must be"),
    ({"zeta": 0.0}, "zeta"),
    ({"gamma_floor": 0.0}, "gamma_floor"),
    ({"speed_limit": -1.0}, "speed_limit"),
    ({"speed_limit": 0.0}, "speed_limit"),
    ({"range_margin": -0.01}, "range_margin"),
    ({"range_margin": WIDTH1 / 2}, "range_margin"),
    # 1.3 rad leaves no room in 20-160 deg (2.44 rad) though 2.6 < lo + hi
    ({"range_margin": 1.3}, "range_margin"),
    ({"start": CASE1[0] - 1e-9}, "start must lie"),
    ({"start": CASE1[1] + 1e-9}, "start must lie"),
])
def test_bad_parameters_name_the_parameter(gamma_c1, kwargs, message):
    args = dict(BASE, gamma=gamma_c1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        SavgsBlock(**args)


def test_margin_error_states_the_largest_allowed_margin(gamma_c1):
    # the bound is half the range width: 1.2217 rad for 20-160 deg
    with pytest.raises(ValueError, match=rf"\[0, {WIDTH1 / 2:.4f}\) rad"):
        SavgsBlock(gamma_c1, CASE1, 1.0, 1e-3, range_margin=WIDTH1)


def test_valid_edge_parameters_are_accepted(gamma_c1):
    # start exactly at either end, a slow speed limit under 1 rad/s, a margin
    # leaving a third of the range: all legal (SavgsBlock docstring).
    lo, hi = CASE1
    for s in (lo, hi):
        b = SavgsBlock(gamma_c1, CASE1, 1.0, 1e-3, start=s)
        assert b.state == (s, s, 0.0)
        b.reset(s)
        assert b.state == (s, s, 0.0)
    b = SavgsBlock(gamma_c1, CASE1, 1.0, 1e-3, speed_limit=0.5)
    out = b.step(1.0)                    # 1 m/s / 7 mm/rad = 140 rad/s wanted
    assert out.speed_cmd == pytest.approx(0.5, rel=1e-12) and out.speed_limited is True
    m = WIDTH1 / 3
    b = SavgsBlock(gamma_c1, CASE1, 1.0, 1e-3, range_margin=m)
    for _ in range(3000):
        out = b.step(1.0)
    assert out.alpha_star == pytest.approx(hi - m, abs=1e-12)


def test_reset_to_a_given_angle_and_its_checks(gamma_c1):
    b = SavgsBlock(gamma_c1, CASE1, 1.0, 1e-3)
    b.step(0.05)
    b.reset(1.0)
    assert b.state == (1.0, 1.0, 0.0)
    b.reset(np.float64(2.0))
    assert b.state == (2.0, 2.0, 0.0)
    with pytest.raises(ValueError, match="start must lie"):
        b.reset(CASE1[1] + 1e-6)


# ------------------------------------------------------------------ step flags

def test_range_crossing_speed_cap_is_width_over_dt():
    # No speed limit: the link speed command is capped at (hi - lo)/dt, the speed
    # that crosses the whole 20-160 deg range in one step (SavgsBlock docstring).
    g, dt = 0.5, 1e-3
    cap = WIDTH1 / dt
    b = SavgsBlock(_const(g), CASE1, 1.0, dt, start=CASE1[0])
    out = b.step(1.05 * cap * g)
    assert out.speed_limited is True
    b.reset()
    out = b.step(0.95 * cap * g)
    assert out.speed_limited is False


def test_flags_and_ramp_identity_on_an_exact_grid():
    # Powers of two make every step exact: Gamma 0.5 m/rad, dt 0.5 s, range 0..2 rad,
    # margin 0.5 rad (alpha* in [0.5, 1.5]), speed limit 2 rad/s.
    b = SavgsBlock(_const(0.5), (0.0, 2.0), 0.1, 0.5, speed_limit=2.0, start=1.0,
                   gamma_floor=0.5, range_margin=0.5)
    out = b.step(1.0)                   # 1/0.5 = 2 rad/s: at the limit, not over it
    assert out.speed_limited is False
    assert out.gamma_floored is False   # Gamma equal to the floor is not below it
    assert out.range_clamped is True    # 1 + 2*0.5 = 2 > 1.5
    assert out.alpha_star == 1.5
    assert out.speed_cmd == (1.5 - 1.0) / 0.5   # the ramp to the clamp, 1 rad/s
    b.reset(1.0)
    out = b.step(0.25)                  # 0.5 rad/s: 1 + 0.25 = 1.25, inside
    assert out.range_clamped is False and out.speed_limited is False
    b.reset(1.0)
    out = b.step(0.5)                   # exactly onto the clamp: not clamped
    assert out.alpha_star == 1.5 and out.range_clamped is False
    b.reset(1.0)
    out = b.step(-0.5)                  # exactly onto the lower clamp
    assert out.alpha_star == 0.5 and out.range_clamped is False
    b.reset(1.0)
    out = b.step(-1.0)                  # at the negative limit, not over it
    assert out.speed_limited is False and out.range_clamped is True
    assert out.speed_cmd == (0.5 - 1.0) / 0.5
    b.reset(1.0)
    out = b.step(-1.5)                  # -3 rad/s: over the limit
    assert out.speed_limited is True and out.alpha_star == 0.5


@pytest.mark.parametrize("u_star", [5.0, -5.0, 0.3, -0.3, 0.01])
def test_speed_command_is_the_ramp_followed(gamma_c1, u_star):
    # alpha*(k+1) - alpha*(k) = speed_cmd dt every step, limited or clamped or
    # not; the flags say which.
    lo, hi = CASE1
    dt = 1e-3
    b = SavgsBlock(gamma_c1, CASE1, 2.9, dt, speed_limit=6.0, range_margin=0.01)
    seen_limited = seen_clamped = False
    for _ in range(2000):
        a0 = b.state[0]
        out = b.step(u_star)
        assert out.alpha_star - a0 == pytest.approx(out.speed_cmd * dt, abs=1e-12)
        assert isinstance(out.speed_limited, bool) and isinstance(out.range_clamped, bool)
        assert isinstance(out.at_stop, bool)
        assert out.at_stop == (out.alpha in (lo, hi))
        if out.range_clamped:
            assert out.alpha_star in (lo + 0.01, hi - 0.01)
        seen_limited |= out.speed_limited
        seen_clamped |= out.range_clamped
    # 6 rad/s is 0.042 m/s at nominal Gamma (7 mm/rad), and 0.01 m/s is under
    # 6 rad/s down to Gamma = 1.7 mm/rad (Gamma(20 deg) = 2.2 mm/rad); every
    # command reaches an end within the 2 s.
    assert seen_clamped
    assert seen_limited == (abs(u_star) >= 0.3)


def test_lower_stop_holds_the_link_and_keeps_a_speed_into_the_range():
    # Case 2 starts at the minimal state d = 0. Resting there is resting on the stop;
    # coarse control steps (dt up to 0.3 s against a 0.2-0.3 s filter period) make
    # the filter land on the stop while already moving back into the range: the
    # stop is inelastic only for outward speed, so that inward speed is kept, and
    # u = Gamma alpha_dot throughout (Gamma 7 mm/rad here).
    g = 0.007
    b = SavgsBlock(_const(g), (0.0, math.pi), 2.9, 1e-3, start=0.0)
    out = b.step(0.0)
    assert out.alpha == 0.0 and out.at_stop is True
    rng = np.random.default_rng(0)
    inward = 0
    for _ in range(40):
        fc, dt = float(rng.uniform(0.5, 5)), float(10 ** rng.uniform(-3, -0.5))
        b = SavgsBlock(_const(g), (0.0, math.pi), fc, dt, start=float(rng.uniform(0, 0.5)))
        for _ in range(200):
            out = b.step(float(rng.choice([-1, 1]) * 10 ** rng.uniform(-4, -1)))
            assert out.u == pytest.approx(g * out.alpha_dot, rel=1e-12, abs=1e-18)
            if out.at_stop and out.alpha == 0.0:
                assert out.alpha_dot >= 0.0
                inward += out.alpha_dot > 0.0
    assert inward >= 2


@pytest.mark.parametrize("zeta", [0.3, 0.707, 1.2])
def test_discrete_chain_is_the_exact_solution_for_any_damping(zeta):
    # The chain [alpha*, alpha, alpha_dot] with the command speed v held: alpha* = v t
    # and the low pass alpha'' = w^2 (alpha* - alpha) - 2 zeta w alpha'. Independent
    # check: scipy's cont2discrete (ZOH) of the same continuous system at this zeta.
    w, dt = 2 * math.pi * 1.3, 2e-3
    A = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [w * w, -w * w, -2 * zeta * w]])
    B = np.array([[1.0], [0.0], [0.0]])
    Ad, Bd, *_ = signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 1))), dt, method="zoh")
    phi, gam = discrete_chain(w, zeta, dt)
    np.testing.assert_allclose(phi, Ad, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gam, Bd[:, 0], rtol=0, atol=1e-15)


def test_a_gamma_table_must_cover_the_link_range():
    from savgs_rig.vehicle.kinematics import UniformSpline

    narrow = UniformSpline.of(lambda d: 6.9e-3 + 0.0 * d, 0.5, 2.5, 65)
    for rng in [(0.4, 2.0), (0.6, 2.6), (0.4, 2.6)]:
        with pytest.raises(ValueError, match="must cover the link range"):
            SavgsBlock(narrow, rng, 2.9, 1e-3)
    # Exactly the table's ends are covered.
    SavgsBlock(narrow, (0.5, 2.5), 2.9, 1e-3)
