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
    # stroke_gain 0: the filter's input is the commanded u, which the ideal link
    # follows exactly, so its process model is exact. With a gain the encoder's stroke
    # difference enters, the link's mean rate over the step, while the linear plant is
    # driven by the block's rate at the step's end, held: 1.8 % rms apart (review11), a
    # half-step lag of the linear model's block path, which shows as +23 % on x1's error
    # variance against the Riccati prediction here. The gain is tested in
    # tests/test_mutants_state_feed.py.
    road = roads.WhiteNoiseHighway(dt=DT, duration=duration, seed=seed)
    s = hs.SensorSet(name=sensors.name, accelerometer=sensors.accelerometer,
                     travel=sensors.travel, link_angle=sensors.link_angle,
                     delay_samples=delay, wheel_accelerometer=sensors.wheel_accelerometer)
    spec = StateSpec(kind=kind, sensors=s, seed=seed,
                     estimator=EstimatorSpec(road_intensity=road.intensity, road_hold_dt=DT,
                                             stroke_gain=0.0))
    return simulate_linear(CFG, road, duration=duration, timestep=DT, k_eq_form="simple",
                           design_spec=DESIGN, drive_spec=DRIVE, control_dt=DT,
                           state_spec=spec)


GAUSS_WHEEL = hs.SensorSet(name="custom", accelerometer=GAUSS.accelerometer,
                           travel=GAUSS.travel, link_angle=GAUSS.link_angle,
                           wheel_accelerometer=GAUSS.accelerometer)


@pytest.mark.parametrize("delay,sensors", [(0, GAUSS), (1, GAUSS), (0, GAUSS_WHEEL),
                                           (1, GAUSS_WHEEL)],
                         ids=["delay0", "delay1", "wheel-delay0", "wheel-delay1"])
def test_error_covariance_matches_the_riccati_prediction(delay, sensors):
    """Highway road (white road velocity held over the control period: the filter's
    process model is exact) and white Gaussian sensor noise (no bias, filter or
    quantisation): the empirical error variance of each state matches P_out's diagonal.

    Tolerance from the sample count: for a Gaussian sequence of N samples with lag-j
    correlation rho_j the variance estimate has relative std sqrt(2/N sum_j rho_j^2)
    (j over all lags); rho_j of the error is (F^j P_out)_ii / P_out,ii with
    F = (I - L C) Ad the error's dynamics. Held to 4 of those std."""
    trace = _run(sensors, 40.0, delay=delay)
    rep = trace.diagnostics["estimator"]
    err = rep["state_estimate"] - rep["state_true"]
    skip = 500  # the start from rest (the filter's own transient)
    err = err[skip:]
    n = len(err)
    kal = SteadyStateKalman(LM, DT, EstimatorSpec(road_intensity=roads.WhiteNoiseHighway(
        dt=DT).intensity, road_hold_dt=DT), rep["measurement_std"], delay=delay)
    # The error's dynamics (the filtered estimate's; with the wheel accelerometer's
    # correlated noise the prior's gain is Ad L + S Re^-1, and x_f's error follows
    # (I - L C) (Ad - G C) in place of (I - L C) Ad).
    F = (np.eye(4) - kal.L @ kal.C) @ (kal.Ad - kal.G @ kal.C)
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


def test_leaky_road_height_decays_with_its_time_constant():
    """road_model's fifth state: z_r = z_u - x2 obeys dz_r/dt = -z_r/tau + w whatever
    the suspension does (closed form z_r(t) = z_r(0) e^(-t/tau) with w = 0, from the
    exact matrix exponential of A5), and the other four rows are the plant's with
    the road velocity w + (x2 - z_u)/tau in place of w."""
    import scipy.linalg as sla

    from savgs_rig.control.estimator import road_model

    tau = 0.3
    rm = road_model(LM, tau)
    x0 = np.array([1e-3, -2e-4, 0.05, -0.1, 3e-3])
    for t in (0.01, 0.1, 0.5):
        x = sla.expm(rm.A * t) @ x0
        assert x[4] - x[1] == pytest.approx((x0[4] - x0[1]) * math.exp(-t / tau), rel=1e-9)
    dzr = (x0[1] - x0[4]) / tau
    np.testing.assert_allclose(rm.A[:4] @ x0, LM.A @ x0[:4] + LM.B_w * dzr, rtol=1e-12)
    assert road_model(LM, None).A.shape == (4, 4)


def test_leaky_wheel_filter_on_its_own_process_model():
    """The estimator's own discrete model (leaky road, wheel accelerometer, bias states,
    delay 1), its process and measurement noise drawn jointly with the cross-covariance
    S: the error variance of each of x1..dz_u matches P_out within 4 standard errors of
    a variance estimate (N/(sum rho_j^2) effective samples, rho from the error's own
    dynamics); S left out of the filter (G = 0) misses it (checked: the same test
    then fails)."""
    dt = 4e-3
    spec = EstimatorSpec(road_intensity=1e-5, bias_walk=1e-2, road_leak_time=0.3)
    kal = SteadyStateKalman(LM, dt, spec, (1e-5, 0.033, 0.033), delay=1)
    n, nm = kal.n, kal.nm
    cov = np.block([[kal.Qd, kal.S], [kal.S.T, kal.R]])
    rng = np.random.default_rng(5)
    N = 60000
    noise = rng.multivariate_normal(np.zeros(n + nm), cov, size=N, method="eigh")
    x = np.zeros(n)
    u_prev, ys, xs, us = 0.0, [], [], []
    for k in range(N):
        u = 0.002 * math.sin(0.01 * k)
        ys.append(kal.C @ x + kal.D * u_prev + noise[k, n:])
        xs.append(x)
        us.append(u)
        x = kal.Ad @ x + kal.Bd * u + noise[k, :n]
        u_prev = u
    err = []
    for k in range(N):
        y = ys[k - 1] if k >= 1 else ys[0]
        est = np.array(kal.estimate(*y))
        kal.applied(us[k])
        err.append(est - xs[k][:4])
    err = np.array(err[2000:])
    F = kal.Ad - (kal.Ad @ kal.L + kal.G) @ kal.C  # the prior's error dynamics
    P = kal.P_out
    for i in range(4):
        rho2, Fj = 1.0, np.eye(n)
        for _ in range(20000):
            Fj = F @ Fj
            r = (Fj @ P)[i, i] / P[i, i]
            rho2 += 2 * r * r
            if abs(r) < 1e-6:
                break
        rel = math.sqrt(2 * rho2 / len(err))
        got = float(np.mean(err[:, i] ** 2))
        assert got == pytest.approx(P[i, i], rel=4 * rel), (i, got, P[i, i], rel)


def test_leak_shortens_the_slow_common_mode():
    """Without the leak the filter's slowest mode at 4 ms is |lambda| = 0.99977 (17 s:
    the body and the wheel rising together, see above); a 0.3 s leak on the road
    height ties that mode to the road's mean and shortens it to 3.2 s (measured
    0.99876; bound: under 4 s)."""
    dt = 4e-3
    taus = []
    for leak in (None, 0.3):
        kal = SteadyStateKalman(LM, dt, EstimatorSpec(road_intensity=1e-4, road_leak_time=leak),
                                (1e-5, 0.05))
        F = (np.eye(kal.n) - kal.L @ kal.C) @ kal.Ad
        radius = float(np.max(np.abs(np.linalg.eigvals(F))))
        taus.append(-dt / math.log(radius))
    assert taus[0] == pytest.approx(17.4, rel=0.05)
    assert taus[1] < 4.0, taus


def test_wheel_bias_state_starts_from_a_standstill_reading():
    """Highway, white Gaussian sensors with 20 mg biases on both accelerometers, bias
    states (walk 1e-3), 4 s: the wheel's bias state starts at a reading with the
    road still (SensorBank.wheel_zero_reading), so the x1 and x2 errors stay within
    4x the DARE's prediction (measured 1.31x and 1.32x: the bias states' own start
    transient). Started from the run's first reading, which holds B_w[3] times the
    road velocity at t = 0 (tens of m/s^2 on this road), x1's error was 210x (checked)."""
    acc = hs.AccelerometerSpec(noise_density=300e-6 * hs.G0, bias=20e-3 * hs.G0)
    s = hs.SensorSet(name="custom", accelerometer=acc, travel=GAUSS.travel,
                     link_angle=GAUSS.link_angle, wheel_accelerometer=acc)
    road = roads.WhiteNoiseHighway(dt=DT, duration=4.0, seed=1)
    spec = StateSpec(kind="estimated", sensors=s, seed=1,
                     estimator=EstimatorSpec(road_intensity=road.intensity, road_hold_dt=DT,
                                             bias_walk=1e-3))
    tr = simulate_linear(CFG, road, duration=4.0, timestep=DT, k_eq_form="simple",
                         design_spec=DESIGN, drive_spec=DRIVE, control_dt=DT, state_spec=spec)
    rep = tr.diagnostics["estimator"]
    err = np.sqrt(np.mean((rep["state_estimate"] - rep["state_true"]) ** 2, axis=0))
    pred = np.asarray(rep["predicted_std"])
    assert np.all(err[:2] < 4 * pred[:2]), (err, pred)


@pytest.mark.parametrize("wheel", [False, True])
def test_the_force_state_estimates_an_unknown_suspension_force(wheel):
    """A constant unknown force f0 in the suspension (the stuck strut's friction, in the
    equivalent coordinate: -f0/m_s on the body, +f0/m_u on the wheel) on the exact
    linear plant (its own ZOH, independent of the filter's), noiseless readings, a
    random input. With a force state (``force_walk``) the filter's force estimate
    converges to f0 and its velocity estimates to the true ones; without it the body
    velocity stays off (the filter explains the force with its spring and road).
    Tolerances: 1 % of f0 and 1e-5 m/s after 3 s (measured 5e-11 relative and 2e-12
    m/s); without the force state the error is above 1e-2 m/s (measured 0.083-0.087)."""
    dt, f0 = 4e-3, 0.05
    bf = np.array([0.0, 0.0, -1.0 / LM.m_s, 1.0 / LM.m_u])
    Ad, B = zoh(LM.A, np.column_stack([LM.B_u, bf]), dt)
    noise = (1e-5, 0.05, 0.05) if wheel else (1e-5, 0.05)
    spec = dict(road_intensity=1e-6, road_leak_time=0.3)

    def run(force_walk):
        kal = SteadyStateKalman(LM, dt, EstimatorSpec(**spec, force_walk=force_walk), noise)
        rng = np.random.default_rng(1)
        x, u_prev = np.zeros(4), 0.0
        for _ in range(750):
            u = 0.002 * rng.standard_normal()
            acc = LM.A @ x + LM.B_u * u_prev + bf * f0
            y = (x[0], float(acc[2])) + ((float(acc[3]),) if wheel else ())
            est = np.array(kal.estimate(*y))
            kal.applied(u)
            x_now = x
            x = Ad @ x + B[:, 0] * u + B[:, 1] * f0
            u_prev = u
        return kal, est - x_now

    kal, err = run(10.0)
    assert kal.nf == 1 and kal.n == kal.nx + kal.nb + 1
    assert kal.force_estimate == pytest.approx(f0, rel=1e-2)
    assert np.max(np.abs(err[2:4])) < 1e-5
    plain, err0 = run(0.0)
    assert plain.nf == 0 and plain.force_estimate is None
    assert np.max(np.abs(err0[2:4])) > 1e-2


@pytest.mark.parametrize("wheel", [False, True])
@pytest.mark.parametrize("delay", [0, 1, 2, 3])
def test_a_known_road_input_is_the_filters_road(wheel, delay):
    """``road_input``: the road velocity w_k over each step is known (the preview's
    reading of the road under the wheel) and enters the filter as an input. On the
    exact linear plant driven by a bump of road velocity (its own ZOH of [B_u, B_w],
    independent of the filter's), noiseless readings, the wheel acceleration seeing
    the w of the step from its sample on (the convention of ``measurement_road_noise``)
    and ``delay`` samples of delay, the estimate converges to the state; the same
    filter without the road input (the road white noise of the same small V) is off
    during the bump. Tolerances: 1e-6 m/s on the velocities from the bump's start on;
    without the input above 1e-3 m/s (measured 6e-17, and 0.060 m/s without)."""
    dt, V = 4e-3, 1e-10
    Ad, B = zoh(LM.A, np.column_stack([LM.B_u, LM.B_w]), dt)
    noise = (1e-5, 0.05, 0.05) if wheel else (1e-5, 0.05)
    t = np.arange(500) * dt
    w = np.where((t > 0.2) & (t < 0.6), 0.05 * np.sin(2 * np.pi * (t - 0.2) / 0.4), 0.0)

    def run(road_input):
        spec = EstimatorSpec(road_intensity=V, road_input=road_input)
        kal = SteadyStateKalman(LM, dt, spec, noise, delay=delay)
        rng = np.random.default_rng(2)
        x, u_prev, ys, errs = np.zeros(4), 0.0, [], []
        for k in range(len(t)):
            u = 0.002 * rng.standard_normal()
            acc = LM.A @ x + LM.B_u * u_prev + LM.B_w * w[k]
            ys.append((x[0], float(acc[2])) + ((float(acc[3]),) if wheel else ()))
            if road_input:
                kal.road(w[k])
            y = ys[max(k - delay, 0)] if k >= delay else ys[0]
            errs.append(np.array(kal.estimate(*y)) - x)
            kal.applied(u)
            x = Ad @ x + B[:, 0] * u + B[:, 1] * w[k]
            u_prev = u
        return kal, np.array(errs)[t > 0.2]

    kal, err = run(True)
    assert kal.nw == delay + 2
    assert np.max(np.abs(err[:, 2:4])) < 1e-6
    _, err0 = run(False)
    assert np.max(np.abs(err0[:, 2:4])) > 1e-3
    with pytest.raises(ValueError, match="no road input"):
        SteadyStateKalman(LM, dt, EstimatorSpec(road_intensity=V), noise).road(0.0)
    with pytest.raises(ValueError, match="leaky road"):
        SteadyStateKalman(LM, dt, EstimatorSpec(road_intensity=V, road_input=True,
                                                road_leak_time=0.3), noise)
