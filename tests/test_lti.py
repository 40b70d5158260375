"""The one exact discretisation (model/lti): against closed forms and scipy.signal."""

import math

import numpy as np
import pytest
from scipy import signal

from savgs_rig.model import lti

RNG = np.random.default_rng(3)


def _stable(n):
    A = RNG.normal(size=(n, n))
    return A - (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)


def test_zoh_scalar_closed_form():
    # dx/dt = a x + b u held: Ad = e^(a dt), Bd = b (e^(a dt) - 1)/a (exact).
    a, b, dt = -3.0, 2.0, 0.1
    Ad, Bd = lti.zoh(np.array([[a]]), np.array([b]), dt)
    assert Ad[0, 0] == pytest.approx(math.exp(a * dt), rel=1e-14)
    assert Bd[0] == pytest.approx(b * math.expm1(a * dt) / a, rel=1e-13)


@pytest.mark.parametrize("m", [1, 2])
def test_zoh_matches_scipy_cont2discrete(m):
    # scipy.signal.cont2discrete(method="zoh") as the independent check, 1e-12.
    A, B = _stable(5), RNG.normal(size=(5, m))
    Ad, Bd = lti.zoh(A, B, 2e-3)
    ref = signal.cont2discrete((A, B, np.eye(5), np.zeros((5, m))), 2e-3, method="zoh")
    np.testing.assert_allclose(Ad, ref[0], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, ref[1], rtol=1e-12, atol=1e-14)
    Ad1, Bd1 = lti.zoh(A, B[:, 0], 2e-3)  # a vector input gives a vector
    assert Bd1.shape == (5,)
    np.testing.assert_allclose(Bd1, ref[1][:, 0], rtol=1e-12, atol=1e-14)


def test_stack_equals_one_at_a_time():
    # expm_stack (einsum Taylor) on a stack against scipy's expm per system, 1e-12, for zoh and
    # foh, with norms needing several squarings.
    A = np.stack([_stable(6) * s for s in (0.1, 1.0, 40.0)])
    b = RNG.normal(size=6)
    Ad, Bd = lti.zoh(A, b, 0.05, expm=lti.expm_stack)
    F = lti.foh(A, b, 0.05, expm=lti.expm_stack)
    for g in range(3):
        ref = lti.zoh(A[g], b, 0.05)
        np.testing.assert_allclose(Ad[g], ref[0], rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(Bd[g], ref[1], rtol=1e-11, atol=1e-13)
        for x, y in zip(F, lti.foh(A[g], b, 0.05), strict=True):
            np.testing.assert_allclose(x[g], y, rtol=1e-11, atol=1e-13)


def test_foh_is_exact_for_a_ramp():
    # A ramp input u = t / dt over one step from rest: x(dt) = B0 u_0 + B1 (u_1 - u_0)
    # with u_0 = 0, u_1 = 1, against scipy.signal.lsim's exact linear interpolation.
    A, b, dt = _stable(3), RNG.normal(size=3), 0.2
    _, B0, B1 = lti.foh(A, b, dt)
    t = np.array([0.0, dt])
    _, _, x = signal.lsim((A, b[:, None], np.eye(3), np.zeros((3, 1))), [0.0, 1.0], t,
                          interp=True)
    np.testing.assert_allclose(B1, x[-1], rtol=1e-9, atol=1e-12)
    _, _, x0 = signal.lsim((A, b[:, None], np.eye(3), np.zeros((3, 1))), [1.0, 1.0], t)
    np.testing.assert_allclose(B0, x0[-1], rtol=1e-9, atol=1e-12)
