"""Tests that kill mutants of savgs_rig/results/comfort.py (notes/mutation-testing.md).

Each compares against a closed form of ISO 2631-1's definitions (eq. 3-5) on traces
whose integrals are exact under the trapezoidal rule (constants, whole periods), or
against the scalar evaluation of the same analog filter.
"""

import math

import numpy as np
import pytest

from savgs_rig.results import comfort


def test_mtvv_uses_its_window_length_not_one_second():
    # ISO 2631-1 eq. 3: the running rms sqrt(1/tau integral a^2 dt). A constant c has
    # running rms c for every tau (exact under the trapezoidal rule, to rounding).
    dt = 1e-3
    x = np.full(3001, 2.0)
    assert comfort.mtvv(x, dt, window=0.5) == pytest.approx(2.0, rel=1e-12)
    assert comfort.mtvv(x, dt, window=2.0) == pytest.approx(2.0, rel=1e-12)
    # A single 0.25 s half-sine of height A: the window holding it integrates
    # A^2 * 0.125 s, so MTVV = sqrt(A^2 0.125 / tau): A/2 at tau = 0.5 s and
    # A sqrt(0.125)/sqrt(2) at 2 s (to the trapezoid's 1e-4 relative at 1 ms).
    amp = 1.3
    t = np.arange(3001) * dt
    y = np.where((t >= 1.0) & (t <= 1.25), amp * np.sin(math.pi * (t - 1.0) / 0.25), 0.0)
    assert comfort.mtvv(y, dt, window=0.5) == pytest.approx(amp * 0.5, rel=1e-4)
    assert comfort.mtvv(y, dt, window=2.0) == pytest.approx(
        amp * math.sqrt(0.125 / 2.0), rel=1e-4)


def test_mtvv_run_exactly_one_window_of_samples_long():
    # 1000 samples at 1 ms and tau = 1 s: m = 1000 = the sample count, so no full
    # window exists; the rms over the run (999 dt long) of a constant is the constant.
    x = np.full(1000, 2.0)
    assert comfort.mtvv(x, 1e-3) == pytest.approx(2.0, rel=1e-12)
    x = np.full(1001, 2.0)      # exactly one full window
    assert comfort.mtvv(x, 1e-3) == pytest.approx(2.0, rel=1e-12)


def test_two_sample_run_has_a_dose_and_a_transient_value():
    # Two samples of 3 m/s^2, 0.1 s apart: integral a^4 dt = 81 * 0.1 (eq. 5), so
    # VDV = 3 * 0.1^(1/4); the run is shorter than tau, MTVV = its rms = 3.
    x = [3.0, 3.0]
    assert comfort.vdv(x, 0.1) == pytest.approx(3.0 * 0.1 ** 0.25, rel=1e-12)
    assert comfort.mtvv(x, 0.1) == pytest.approx(3.0, rel=1e-12)


@pytest.mark.parametrize("x", [[], [5.0]])
def test_runs_without_duration_have_zero_dose(x):
    # No time elapses over zero or one sample: both integrals are 0.
    assert comfort.vdv(x, 1e-3) == 0.0
    assert comfort.mtvv(x, 1e-3) == 0.0


def test_wk_response_of_an_array_is_a_complex_array_equal_to_the_scalar_values():
    f = np.array([0.5, 1.0, 6.3, 40.0])
    h = comfort.wk_response(f)
    assert h.dtype == np.complex128
    for fi, hi in zip(f, h, strict=True):
        assert hi == pytest.approx(complex(comfort.wk_response(float(fi))), rel=1e-14)
    # np.angle of a complex array is a float array (an object array would not be)
    assert np.angle(h).dtype == np.float64


def test_wk_has_no_direct_feedthrough():
    # The low pass H_l = w2^2/(s^2 + ...) is strictly proper, so Wk's d is 0
    # (why the sign of d in the discretisation cannot show: see the notes).
    assert comfort.wk_state_space()[3] == 0.0
