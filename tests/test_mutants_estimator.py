"""Tests that kill mutants of savgs_rig/control/estimator.py (notes/mutation-testing.md).

The noise matrices against their definitions (control/estimator.py's docstrings)
evaluated independently: the integrals by ``scipy.integrate.quad_vec`` of the
matrix exponential (not the Van Loan block or ``lti.zoh``).
"""

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sla

from savgs_rig.control.estimator import (
    EstimatorError,
    EstimatorSpec,
    SteadyStateKalman,
    measurement_road_noise,
    process_noise,
    road_model,
)
from savgs_rig.model.plant import build_linear_model
from savgs_rig.vehicle.configuration import CONFIGURATIONS

LM = build_linear_model(CONFIGURATIONS["C1"])
A, BW = np.asarray(LM.A, float), np.asarray(LM.B_w, float)
DT, V = 1e-3, 4.6e-5     # V: an intensity of the highway's order [m^2/s]


def _held(h):
    """(e^(A h), int_0^h e^(A s) ds B_w) by quadrature (epsabs 1e-14)."""
    Bh = si.quad_vec(lambda s: sla.expm(A * s) @ BW, 0.0, h, epsabs=1e-14, epsrel=1e-12)[0]
    return sla.expm(A * h), Bh


@pytest.mark.parametrize("hold", [None, DT, DT / 4])
def test_measurement_road_noise_against_its_definition(hold):
    # S = Ah^(m-1) Bwh B_w[3] V/h, r = B_w[3]^2 V/h, h = hold (None: the period),
    # m = dt/h. B_w[3] = c_t/m_u = 26.84 1/s here, so a division would show.
    h = DT if hold is None else hold
    m = round(DT / h)
    Ah, Bh = _held(h)
    S_want = np.linalg.matrix_power(Ah, m - 1) @ Bh * BW[3] * V / h
    S, r = measurement_road_noise(LM, DT, V, hold)
    np.testing.assert_allclose(S, S_want, rtol=1e-9, atol=1e-9 * np.max(np.abs(S_want)))
    assert r == pytest.approx(BW[3] ** 2 * V / h, rel=1e-14)


def test_continuous_process_noise_in_the_filter_without_a_wheel_accelerometer():
    # road_hold_dt None and two measurements: the filter's Qd is the continuous white
    # noise's, int_0^dt e^(As) Bw V Bw^T e^(A^T s) ds (quadrature), not a held road's
    # (which differs by 1e-3 relative at 1 ms).
    q = si.quad_vec(lambda s: (lambda v: np.outer(v, v))(sla.expm(A * s) @ BW) * V,
                    0.0, DT, epsabs=1e-18, epsrel=1e-12)[0]
    k = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V), (1e-5, 1e-2))
    np.testing.assert_allclose(k.Qd[:4, :4], q, rtol=1e-8, atol=1e-8 * np.max(np.abs(q)))
    held = process_noise(LM, DT, V, DT)
    assert np.max(np.abs(held - q)) > 1e-4 * np.max(np.abs(q))
    # and a stated hold is kept: the held road's Qd over sub-steps of dt/2
    k2 = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V, road_hold_dt=DT / 2),
                           (1e-5, 1e-2))
    np.testing.assert_allclose(k2.Qd[:4, :4], process_noise(LM, DT, V, DT / 2), rtol=1e-12)


def test_bias_state_starts_at_zero_by_default():
    # bias0 default 0 m/s^2 (no zeroing reading given), for body and wheel bias states.
    spec = EstimatorSpec(road_intensity=V, road_hold_dt=DT, bias_walk=1e-3)
    assert SteadyStateKalman(LM, DT, spec, (1e-5, 1e-2)).bias_estimate == 0.0
    k = SteadyStateKalman(LM, DT, spec, (1e-5, 1e-2, 1e-2))
    assert (k.bias_estimate, k.wheel_bias_estimate) == (0.0, 0.0)


def test_with_a_wheel_accelerometer_a_continuous_road_is_taken_as_held():
    # SteadyStateKalman docstring: with three measurements and road_hold_dt None the
    # road is taken as held over the period (Qd and S both of h = dt); a stated hold
    # is kept (h = dt/2). Against the held road's Qd and S of their definitions.
    for hold, h in ((None, DT), (DT / 2, DT / 2)):
        k = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V, road_hold_dt=hold),
                              (1e-5, 1e-2, 1e-2))
        np.testing.assert_allclose(k.Qd[:4, :4], process_noise(LM, DT, V, h), rtol=1e-12)
        Ah, Bh = _held(h)
        S_want = np.linalg.matrix_power(Ah, round(DT / h) - 1) @ Bh * BW[3] * V / h
        np.testing.assert_allclose(k.S[:4, 2], S_want, rtol=1e-9,
                                   atol=1e-9 * np.max(np.abs(S_want)))


def test_bias_random_walk_variance_per_period():
    # A random walk of intensity q [m/s^2/sqrt(s)] gains variance q^2 dt per period
    # (module docstring), for the body and the wheel bias state; nothing couples them.
    q = 0.3
    spec = EstimatorSpec(road_intensity=V, road_hold_dt=DT, bias_walk=q)
    k = SteadyStateKalman(LM, DT, spec, (1e-5, 1e-2, 1e-2))
    np.testing.assert_allclose(k.Qd[4:, 4:], np.eye(2) * q ** 2 * DT, rtol=1e-15, atol=0.0)
    assert not np.any(k.Qd[:4, 4:])


def test_noise_std_of_another_length_is_refused():
    # Two stds (x1, body) or three (with the wheel's); four are not silently cut to two.
    with pytest.raises(ValueError):
        SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V, road_hold_dt=DT),
                          (1e-5, 1e-2, 1e-2, 1e-2))


def test_a_riccati_failure_is_one_line_naming_the_stds_and_the_intensity():
    # A non-finite std leaves the DARE without a solution: an EstimatorError (exit 1)
    # that names what was asked.
    with pytest.raises(EstimatorError, match=r"no stabilising solution at measurement std "
                                             r"\[nan, 0.01\] and road intensity 4.6e-05 m\^2/s"):
        SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V, road_hold_dt=DT),
                          (float("nan"), 1e-2))


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_delayed_estimate_covariance_is_the_prediction_sum(delay):
    # Module docstring: P_out = Ad^(d-1) P Ad^(d-1)T + sum_{j<d-1} Ad^j Qd Ad^jT for
    # d >= 1 (P the DARE's prior), written as the sum, not the recursion.
    k = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V, road_hold_dt=DT),
                          (1e-5, 1e-2), delay=delay)
    Ad, Qd = k.Ad, k.Qd
    pw = np.linalg.matrix_power
    want = pw(Ad, delay - 1) @ k.P @ pw(Ad, delay - 1).T
    want = want + sum((pw(Ad, j) @ Qd @ pw(Ad, j).T for j in range(delay - 1)),
                      np.zeros_like(Qd))
    np.testing.assert_allclose(k.P_out, want, rtol=1e-10, atol=1e-12 * np.max(np.abs(want)))
    # the prediction adds: each state's predicted std grows with the delay
    if delay > 1:
        k1 = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V, road_hold_dt=DT),
                               (1e-5, 1e-2), delay=delay - 1)
        assert np.all(k.predicted_std > k1.predicted_std)


@pytest.mark.parametrize("hold", [3e-4, 3 * DT, DT / 4 * (1 + 1e-6)])
def test_a_hold_that_does_not_divide_the_period_is_refused(hold):
    # 3e-4 s: 3 holds make 0.9 ms; 3 ms: longer than the period; dt/4 (1 + 1e-6): off
    # by 1e-6 relative, far above the 1e-9 relative rounding allowance.
    with pytest.raises(ValueError, match=f"road_hold_dt {hold} must divide the period {DT}"):
        process_noise(LM, DT, V, hold)


def test_a_hold_that_divides_the_period_to_rounding_is_accepted():
    # dt/3 is not exact in binary; 3 * (dt/3) differs from dt by rounding only. The
    # held Qd is a covariance (positive semi-definite to rounding) and the filter keeps it.
    q3 = process_noise(LM, DT, V, DT / 3)
    assert np.all(np.linalg.eigvalsh(q3) > -1e-12 * np.max(np.abs(q3)))
    k = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=V, road_hold_dt=DT / 3),
                          (1e-5, 1e-2))
    assert k.spec.road_hold_dt == DT / 3
    np.testing.assert_allclose(k.Qd[:4, :4], q3, rtol=1e-12)


def test_leaky_road_model_matrices_as_stated():
    # road_model docstring: A5[:4, :4] = A + B_w [0, 1/tau, 0, 0], A5[:4, 4] = -B_w/tau,
    # A5[4, 3] = 1 (dz_u/dt = x4), the rest 0; u and w do not drive z_u directly.
    tau = 0.3
    rm = road_model(LM, tau)
    want = np.zeros((5, 5))
    want[:4, :4] = A + np.outer(BW, [0.0, 1.0 / tau, 0.0, 0.0])
    want[:4, 4] = -BW / tau
    want[4, 3] = 1.0
    np.testing.assert_array_equal(rm.A, want)
    np.testing.assert_array_equal(rm.B_u, [*np.asarray(LM.B_u, float), 0.0])
    np.testing.assert_array_equal(rm.B_w, [*BW, 0.0])


@pytest.mark.parametrize("tau", [0.0, -0.1])
def test_a_leak_time_that_is_not_positive_is_refused(tau):
    with pytest.raises(ValueError, match=f"road_leak_time must be > 0 s, got {tau}"):
        road_model(LM, tau)


@pytest.mark.parametrize("wheel,bias", [(False, 0.0), (True, 0.0), (True, 1e-2), (False, 1e-2)])
def test_the_force_states_rows_are_the_force_on_body_and_wheel(wheel, bias):
    # The force state f (EstimatorSpec.force_walk): last in the state, after the biases;
    # held over the step, so its column in Ad is the ZOH of [0, 0, -1/m_s, 1/m_u] (and 0
    # on the leaky road's z_u); the accelerometers read -f/m_s and f/m_u; its walk
    # q^2 dt; it starts at 0. Exact (the same arithmetic), and any walk > 0 makes it.
    from savgs_rig.control.estimator import EstimatorSpec, SteadyStateKalman
    from savgs_rig.model.lti import zoh

    lm = build_linear_model(CONFIGURATIONS["C1"])
    dt, q = 4e-3, 3.0
    noise = (1e-5, 0.05, 0.05) if wheel else (1e-5, 0.05)
    spec = EstimatorSpec(road_intensity=1e-6, road_leak_time=0.3, bias_walk=bias,
                         force_walk=q)
    kal = SteadyStateKalman(lm, dt, spec, noise)
    nb = (2 if wheel else 1) if bias > 0 else 0
    assert (kal.nx, kal.nb, kal.nf, kal.n) == (5, nb, 1, 5 + nb + 1)
    k = kal.nx + kal.nb
    bf = np.array([0.0, 0.0, -1.0 / lm.m_s, 1.0 / lm.m_u, 0.0])
    A5 = np.asarray(road_model(lm, 0.3).A)
    np.testing.assert_array_equal(kal.Ad[:5, k], zoh(A5, bf, dt)[1])
    assert kal.Ad[k, k] == 1.0 and not np.any(kal.Ad[k, :k])
    assert kal.C[1, k] == -1.0 / lm.m_s and kal.C[0, k] == 0.0
    if wheel:
        assert kal.C[2, k] == 1.0 / lm.m_u
    assert kal.Qd[k, k] == q ** 2 * dt
    assert kal.force_estimate == 0.0
    # the bias accessors read the bias states only, never the force (review7)
    kal._z[k] = 7.0
    assert kal.force_estimate == 7.0
    assert kal.bias_estimate == (kal._z[kal.nx] if nb >= 1 else None)
    assert kal.wheel_bias_estimate == (kal._z[kal.nx + 1] if nb >= 2 else None)
    assert 7.0 not in (kal.bias_estimate, kal.wheel_bias_estimate)
    small = SteadyStateKalman(lm, dt, EstimatorSpec(road_intensity=1e-6, force_walk=0.5),
                              noise)
    assert small.nf == 1 and small.Qd[-1, -1] == 0.25 * dt
