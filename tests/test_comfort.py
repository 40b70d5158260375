"""ISO 2631-1 measures (savgs_rig/results/comfort.py) against the standard's table,
the analog filter and closed forms."""

import math

import numpy as np
import pytest

from savgs_rig.results import comfort

# ISO 2631-1:1997 Table 3, weighting Wk, in thousandths, at the nominal one-third
# octave frequencies 0.5-80 Hz. The table prints three digits; the formulas give it
# to within 0.5 thousandths except at 16 Hz (768.7 against 768), so the test allows 1
# thousandth (0.24 % at 0.5 Hz, far inside the 2 %).
ISO_2631_TABLE_3_WK = {
    0.5: 418, 0.63: 459, 0.8: 477, 1.0: 482, 1.25: 484, 1.6: 494, 2.0: 531, 2.5: 631,
    3.15: 804, 4.0: 967, 5.0: 1039, 6.3: 1054, 8.0: 1036, 10.0: 988, 12.5: 902,
    16.0: 768, 20.0: 636, 25.0: 513, 31.5: 405, 40.0: 314, 50.0: 246, 63.0: 186,
    80.0: 132,
}


@pytest.mark.parametrize("f, table", sorted(ISO_2631_TABLE_3_WK.items()))
def test_wk_matches_iso_2631_table_3(f, table):
    assert abs(comfort.wk_response(f)) * 1000 == pytest.approx(table, abs=1.0)


def test_wk_shape_limits():
    # SPEC section 8: the upward step's gain runs from (f5/f6)^2 to 1, so between the
    # band limit and the a-v transition (about 1 Hz) Wk sits near (2.37/3.35)^2 = 0.50;
    # the peak is about 1.05 near 6 Hz; far below f1 it falls as f^2 (high pass).
    f = np.logspace(-1, 2, 3001)
    g = np.abs(comfort.wk_response(f))
    assert g.max() == pytest.approx(1.0545, abs=5e-4)
    assert 5.5 < f[np.argmax(g)] < 7.0
    lo = abs(comfort.wk_response(0.004)) / abs(comfort.wk_response(0.002))
    assert lo == pytest.approx(4.0, rel=1e-3)
    assert abs(comfort.wk_response(1.0)) == pytest.approx((2.37 / 3.35) ** 2, rel=0.04)


def test_state_space_is_the_product_of_the_sections():
    A, b, c, d = comfort.wk_state_space()
    for f in (0.3, 2.0, 12.5, 90.0):
        s = 2j * math.pi * f
        h = c @ np.linalg.solve(s * np.eye(A.shape[0]) - A, b) + d
        assert h == pytest.approx(complex(comfort.wk_response(f)), rel=1e-12)


@pytest.mark.parametrize("dt", [5e-4, 1e-3])
@pytest.mark.parametrize("f", [0.5, 1.0, 4.0, 6.3, 16.0, 40.0])
def test_time_domain_filter_gain_on_sines(f, dt):
    # The first-order-hold discretisation weights the linearly interpolated signal:
    # a sampled sine's steady-state gain is |Wk(f)| sinc^2(f dt) (the interpolation's
    # own response), checked to 2e-4 (the 8 s transient window's leakage is below that).
    t = np.arange(0.0, 60.0, dt)
    y = comfort.wk_filter(np.sin(2 * math.pi * f * t), dt)
    gain = math.sqrt(2.0) * comfort.weighted_rms(y[t >= 20.0])
    expected = abs(comfort.wk_response(f)) * np.sinc(f * dt) ** 2
    assert gain == pytest.approx(expected, rel=2e-4)
    # and within 0.6 % of the analog weighting itself from 0.5 to 40 Hz at dt <= 1 ms
    assert gain == pytest.approx(abs(comfort.wk_response(f)), rel=6e-3)


def test_time_domain_filter_phase_on_a_sine():
    # Steady-state phase of the sampled filter: the analog phase (FOH has none of its
    # own: the triangle interpolation is symmetric), to 1e-3 rad.
    dt, f = 1e-3, 3.0
    t = np.arange(0.0, 40.0, dt)
    y = comfort.wk_filter(np.sin(2 * math.pi * f * t), dt)
    tail = t >= 20.0
    ph = np.angle(np.sum(y[tail] * np.exp(-2j * math.pi * f * t[tail])) / (-0.5j))
    assert ph == pytest.approx(np.angle(comfort.wk_response(f)), abs=1e-3)


def test_sos_filter_equals_the_state_recursion():
    # The second-order sections are the FOH state recursion, to rounding.
    dt = 1e-3
    rng = np.random.default_rng(3)
    a = rng.standard_normal(3000)
    F, g, h, e = comfort._discrete_wk(dt)
    x = np.zeros(F.shape[0])
    ref = np.empty_like(a)
    for k, u in enumerate(a):
        ref[k] = h @ x + e * u
        x = F @ x + g * u
    assert np.max(np.abs(comfort.wk_filter(a, dt) - ref)) < 1e-10 * np.max(np.abs(ref))


def test_vdv_of_a_sine_closed_form():
    # integral over whole periods of (A sin)^4 = 3/8 A^4 T  ->  VDV = A (3 T / 8)^(1/4)
    dt, amp, f, dur = 1e-4, 0.7, 2.0, 5.0
    t = np.arange(0.0, dur + dt / 2, dt)
    v = comfort.vdv(amp * np.sin(2 * math.pi * f * t), dt)
    assert v == pytest.approx(amp * (3.0 * dur / 8.0) ** 0.25, rel=1e-6)


def test_mtvv_of_a_sine_burst_closed_form():
    # A sine of amplitude A lasting 2 s in 10 s: every full 1 s window inside the
    # burst has rms A/sqrt(2) (whole periods at 4 Hz), the largest running rms.
    dt, amp, f = 1e-3, 1.3, 4.0
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    x = np.where((t >= 3.0) & (t <= 5.0), amp * np.sin(2 * math.pi * f * (t - 3.0)), 0.0)
    assert comfort.mtvv(x, dt) == pytest.approx(amp / math.sqrt(2.0), rel=1e-4)
    # a single 0.25 s half-sine of height A, 0 elsewhere: the 1 s window holding it
    # gives sqrt(A^2 * 0.125 / 1)
    y = np.where((t >= 2.0) & (t <= 2.25), amp * np.sin(math.pi * (t - 2.0) / 0.25), 0.0)
    assert comfort.mtvv(y, dt) == pytest.approx(amp * math.sqrt(0.125), rel=1e-4)
    # the crest of a transient: MTVV over a_w rms grows as the event shortens
    assert comfort.mtvv(y, dt) / comfort.weighted_rms(y) > 2.5


def test_mtvv_run_shorter_than_the_window():
    dt = 1e-3
    x = np.full(501, 2.0)
    assert comfort.mtvv(x, dt) == pytest.approx(2.0, rel=1e-12)
