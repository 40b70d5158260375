"""The steady-state Kalman estimator (control/estimator.py) and the state feed in the
linear loop: its error covariance against the Riccati prediction, convergence,
the delay's prediction, and the defaults reproducing the exact-state runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from savgs_rig.control.design import DesignSpec, DriveSpec
from savgs_rig.control.estimator import EstimatorSpec, SteadyStateKalman, process_noise
from savgs_rig.control.state_feed import StateSpec
from savgs_rig.hardware import sensors as hs
from savgs_rig.model import roads
from savgs_rig.model.lti import zoh
from savgs_rig.model.plant import build_linear_model
from savgs_rig.sim.linear import simulate_linear
from savgs_rig.vehicle.configuration import CONFIGURATIONS

CFG = CONFIGURATIONS["C1"]
LM = build_linear_model(CFG)
# scenarios/highway-c1.yaml's design.
DESIGN = DesignSpec(kind="lqr_filter_aware", weights=(1e-4, 1e4, 1e5), regularisation=1e-6,
                    cutoff_hz=2.5, link_stroke_weight=0.048, command_weight=1.09e-5)
DRIVE = DriveSpec(link_range=(math.radians(20), math.radians(160)), cutoff_hz=2.5,
                  actuator="ideal", command_speed_limit=None, nominal_link=CFG.nominal_link)
DT = 1e-3
GAUSS = hs.SensorSet(name="custom",
                     accelerometer=hs.AccelerometerSpec(noise_density=300e-6 * hs.G0),
                     travel=hs.TravelSensorSpec(noise_std=1e-5),
                     link_angle=hs.LinkAngleSensorSpec())


def _run(sensors, duration, *, delay=0, seed=3, kind="estimated"):
    road = roads.WhiteNoiseHighway(dt=DT, duration=duration, seed=seed)
    s = hs.SensorSet(name=sensors.name, accelerometer=sensors.accelerometer,
                     travel=sensors.travel, link_angle=sensors.link_angle,
                     delay_samples=delay)
    spec = StateSpec(kind=kind, sensors=s, seed=seed,
                     estimator=EstimatorSpec(road_intensity=road.intensity, road_hold_dt=DT))
    return simulate_linear(CFG, road, duration=duration, timestep=DT, k_eq_form="simple",
                           design_spec=DESIGN, drive_spec=DRIVE, control_dt=DT,
                           state_spec=spec)


@pytest.mark.parametrize("delay", [0, 1])
def test_error_covariance_matches_the_riccati_prediction(delay):
    """Highway road (white road velocity held over the control period: the filter's
    process model is exact) and white Gaussian sensor noise (no bias, filter or
    quantisation): the empirical error variance of each state matches P_out's diagonal.

    Tolerance from the sample count: for a Gaussian sequence of N samples with lag-j
    correlation rho_j the variance estimate has relative std sqrt(2/N sum_j rho_j^2)
    (j over all lags); rho_j of the error is (F^j P_out)_ii / P_out,ii with
    F = (I - L C) Ad the error's dynamics. Held to 4 of those std."""
    trace = _run(GAUSS, 40.0, delay=delay)
    rep = trace.diagnostics["estimator"]
    err = rep["state_estimate"] - rep["state_true"]
    skip = 500  # the start from rest (the filter's own transient)
    err = err[skip:]
    n = len(err)
    kal = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=roads.WhiteNoiseHighway(
        dt=DT).intensity, road_hold_dt=DT), rep["measurement_std"], delay=delay)
    F = (np.eye(4) - kal.L @ kal.C) @ kal.Ad
    P = kal.P_out
    for i in range(4):
        rho2, Fj = 1.0, np.eye(4)
        for _ in range(20000):
            Fj = F @ Fj
            r = (Fj @ P)[i, i] / P[i, i]
            rho2 += 2 * r * r
            if abs(r) < 1e-6:
                break
        rel = math.sqrt(2 * rho2 / n)
        got = float(np.mean(err[:, i] ** 2))
        assert got == pytest.approx(P[i, i], rel=4 * rel), (i, got, P[i, i], rel)
    np.testing.assert_allclose(rep["predicted_std"], np.sqrt(np.diag(P)), rtol=1e-12)


def test_zero_noise_estimate_converges_to_the_true_state():
    """No process or measurement noise, a wrong start: the error obeys e_k = F^k e_0
    exactly (F = (I - L C) Ad, stable), so the estimate converges to the true state.

    F's slowest mode (|lambda| = 0.99977 at 4 ms: a 17 s time constant with
    V = 1e-4 m^2/s) is the body and the wheel moving together at a constant
    speed, which a road rising at that speed would also give: from the travel and
    the body acceleration it is told apart only by the road's zero mean. The fast
    modes are gone after 0.5 s; the check is the exact error recursion plus the
    spectral radius, and the fast part's decay to rounding."""
    dt = 4e-3
    kal = SteadyStateKalman(LM, dt, EstimatorSpec(road_intensity=1e-4), (1e-5, 0.05))
    Ad, Bd = zoh(LM.A, LM.B_u, dt)
    F = (np.eye(4) - kal.L @ kal.C) @ kal.Ad
    rng = np.random.default_rng(0)
    x = np.array([1e-3, -2e-4, 0.05, -0.1])
    e0 = -Ad @ x  # the filter's prior for step 0 is 0 = Ad x_-1 with x_-1 = 0
    u_prev = 0.0
    for k in range(3000):
        u = 0.01 * rng.standard_normal()
        y = (x[0], float(LM.A[2] @ x + LM.B_u[2] * u_prev))
        est = np.array(kal.estimate(*y))
        kal.applied(u)
        if k == 0:
            e0 = est - x
        x_now = x
        x = Ad @ x + Bd * u
        u_prev = u
    radius = np.max(np.abs(np.linalg.eigvals(F)))
    assert radius < 1
    expect = np.linalg.matrix_power(F, 2999) @ e0
    np.testing.assert_allclose(est - x_now, expect, rtol=1e-6, atol=1e-15)
    # Project out the slow mode: what is left has decayed by more than 1e9.
    w, V = np.linalg.eig(F)
    slow = np.argmax(np.abs(w))
    c0 = np.linalg.solve(V, e0)
    ck = np.linalg.solve(V, est - x_now)
    fast = np.delete(np.arange(4), slow)
    assert np.all(np.abs(ck[fast]) <= 1e-9 * np.max(np.abs(c0)))
    assert abs(ck[slow]) == pytest.approx(abs(c0[slow]) * abs(w[slow]) ** 2999, rel=1e-6)


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_is_predicted_exactly(delay):
    """A known noise-free sequence, measurements d steps late: after the filter has
    converged the estimate is the state now (the d-step prediction with the stored
    inputs is exact), not the state d steps ago."""
    dt = 1e-3
    kal = SteadyStateKalman(LM, dt, EstimatorSpec(road_intensity=1e-4), (1e-5, 0.05),
                            delay=delay)
    Ad, Bd = zoh(LM.A, LM.B_u, dt)
    xs, us, ys = [np.zeros(4)], [], []
    u_prev = 0.0
    for k in range(4000):
        u = 0.02 * math.sin(0.013 * k) + 0.01 * math.cos(0.031 * k)
        x = xs[-1]
        ys.append((x[0], float(LM.A[2] @ x + LM.B_u[2] * u_prev)))
        us.append(u)
        xs.append(Ad @ x + Bd * u)
        u_prev = u
    errs = []
    for k in range(4000):
        y = ys[k - delay] if k >= delay else ys[0]
        est = np.array(kal.estimate(*y))
        kal.applied(us[k])
        errs.append(np.abs(est - xs[k]))
    scale = np.max(np.abs(np.array(xs)), axis=0)
    assert np.all(np.array(errs[-500:]) <= 1e-9 * scale)
    # and the delayed state is not what it returns (the prediction matters)
    assert np.max(np.abs(np.array(xs[-1 - delay]) - xs[-1]) / scale) > 1e-4


def test_process_noise_hold_and_continuous_agree_for_a_fine_hold():
    """Held white noise tends to continuous white noise as the hold shrinks (both
    exact formulas): at a hold of dt/64 within 2 % of Van Loan's integral."""
    dt, V = 4e-3, 7.7e-4
    Qc = process_noise(LM, dt, V, None)
    Qh = process_noise(LM, dt, V, dt / 64)
    np.testing.assert_allclose(Qh, Qc, rtol=0.02, atol=1e-3 * np.max(np.abs(Qc)))
    # One hold over the whole period: Bwd Bwd^T V / dt exactly.
    _, Bw = zoh(LM.A, LM.B_w, dt)
    np.testing.assert_allclose(process_noise(LM, dt, V, dt), np.outer(Bw, Bw) * V / dt,
                               rtol=1e-12)


def test_measured_state_spec_reproduces_the_exact_state_run():
    """controller.state: measured (any sensors) is today's run, bit for bit."""
    road = roads.WhiteNoiseHighway(dt=DT, duration=1.0, seed=1)
    kw = dict(duration=1.0, timestep=DT, k_eq_form="simple", design_spec=DESIGN,
              drive_spec=DRIVE, control_dt=DT)
    a = simulate_linear(CFG, road, **kw)
    b = simulate_linear(CFG, road, state_spec=StateSpec(kind="measured"), **kw)
    np.testing.assert_array_equal(a.body_acc, b.body_acc)
    np.testing.assert_array_equal(a.u, b.u)


def test_ideal_sensors_estimated_follow_the_exact_state():
    """Ideal sensors, no delay: the estimate is the state to the filter's numerical
    floor, so the run matches the exact-state run (body acceleration rms to 1e-6)."""
    a = _run(hs.IDEAL, 2.0, kind="measured")
    b = _run(hs.IDEAL, 2.0)
    ra, rb = (float(np.sqrt(np.mean(t.body_acc ** 2))) for t in (a, b))
    assert rb == pytest.approx(ra, rel=1e-6)
    rep = b.diagnostics["estimator"]
    err = np.max(np.abs(rep["state_estimate"] - rep["state_true"]), axis=0)
    assert np.all(err <= 1e-6 * np.max(np.abs(rep["state_true"]), axis=0))


def test_step_cost_is_small():
    """One estimator call is one small matrix product: well under a physics step of
    the rig (bare mj_step about 5 us); measured, bounded loosely for a loaded machine."""
    import time

    kal = SteadyStateKalman(LM, 4e-3, EstimatorSpec(road_intensity=1e-4, bias_walk=1e-3),
                            (1e-5, 0.05), delay=1)
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        kal.estimate(1e-4, 0.1)
        kal.applied(0.001)
    per = (time.perf_counter() - t0) / n
    assert per < 50e-6, per
