"""Tests that kill mutants of savgs_rig/control/state_feed.py (notes/mutation-testing.md).

The feed's measurement stds against their closed forms (white noise plus uniform
quantisation noise of variance step^2/12, the angle's through Gamma), and its
estimates against a SteadyStateKalman built and fed by hand.
"""

import math

import numpy as np
import pytest

from savgs_rig.control.estimator import R_FLOOR_STD, EstimatorSpec, SteadyStateKalman
from savgs_rig.control.state_feed import EstimatedState, MeasuredState, StateSpec, make_state_feed
from savgs_rig.hardware import sensors as hs
from savgs_rig.model.plant import build_linear_model
from savgs_rig.vehicle.configuration import CONFIGURATIONS

LM = build_linear_model(CONFIGURATIONS["C1"])
DT = 1e-3
GAMMA = 0.012                     # [m/rad], an assumption of this test
EST = EstimatorSpec(road_intensity=4.6e-5, road_hold_dt=DT, bias_walk=1e-3)


def _stroke(a):
    return GAMMA * (a - 1.0)


def test_measurement_stds_are_the_sensors_noise_and_quantisation():
    s = hs.SensorSet(name="custom",
                     accelerometer=hs.AccelerometerSpec(noise_density=3e-3),
                     travel=hs.TravelSensorSpec(noise_std=1e-5, range_m=0.04, adc_bits=12),
                     link_angle=hs.LinkAngleSensorSpec(encoder_bits=12, noise_std=1e-4),
                     wheel_accelerometer=hs.AccelerometerSpec(noise_density=2e-3))
    feed = EstimatedState(StateSpec(kind="estimated", sensors=s, estimator=EST), LM, DT,
                          _stroke, GAMMA)
    q_t, q_a = 0.04 / 4096, 2 * math.pi / 4096
    x1 = math.sqrt(1e-10 + q_t ** 2 / 12 + GAMMA ** 2 * (1e-8 + q_a ** 2 / 12))
    want = (x1, 3e-3 * math.sqrt(0.5 / DT), 2e-3 * math.sqrt(0.5 / DT))
    feed.state((0.0,) * 4, 0.0, 0.0, 1.0, 0.0)
    assert feed.report()["measurement_std"] == pytest.approx(want, rel=1e-14)
    # without a wheel accelerometer: two stds
    s2 = hs.SensorSet(name="custom", accelerometer=s.accelerometer, travel=s.travel,
                      link_angle=s.link_angle)
    f2 = EstimatedState(StateSpec(kind="estimated", sensors=s2, estimator=EST), LM, DT,
                        _stroke, GAMMA)
    f2.state((0.0,) * 4, 0.0, 0.0, 1.0)
    assert f2.report()["measurement_std"] == pytest.approx(want[:2], rel=1e-14)


@pytest.mark.parametrize("delay", [0, 1, 2])
@pytest.mark.parametrize("gain", [0.0, 0.3, 1.0])
def test_the_filters_input_is_the_commanded_u_corrected_by_the_encoder(gain, delay):
    # The feed's filter gets, for the step its reading ends (u_k-d-1, d the sensors'
    # delay), u = u_cmd + gain (s_read - s_pred) / dt with s_pred = s_prev + dt u_cmd, s
    # the stroke it tracks (started at the first reading's): gain 1 is the encoder's
    # stroke difference, gain 0 the commanded u. Closed form by hand, and the feed's
    # estimates against a SteadyStateKalman given that input before each estimate.
    est = EstimatorSpec(road_intensity=4.6e-5, road_hold_dt=DT, stroke_gain=gain)
    sens = hs.SensorSet(name="custom", accelerometer=hs.IDEAL.accelerometer,
                        travel=hs.IDEAL.travel, link_angle=hs.IDEAL.link_angle,
                        delay_samples=delay)
    feed = EstimatedState(StateSpec(kind="estimated", sensors=sens, estimator=est), LM, DT,
                          _stroke, GAMMA)
    angles = [1.0, 1.01, 1.03, 1.02, 1.05, 1.04, 1.08]
    cmds = [0.2, -0.1, 0.4, 0.05, 0.0, 0.3, -0.2]
    accs = [0.1, 0.3, -0.2, 0.05, 0.4, -0.1, 0.2]
    trs = [1e-3, 2e-3, -1e-3, 5e-4, 3e-3, 1e-3, -2e-3]
    ref = SteadyStateKalman(LM, DT, est, R_FLOOR_STD[:2], delay=delay, bias0=accs[0])
    s_hat = _stroke(angles[0])
    for k, ang in enumerate(angles):
        got = feed.state((0.0,) * 4, accs[k], trs[k], ang)
        j = max(k - delay, 0)                    # the sample this call's reading is of
        if k >= 1:
            u_cmd = cmds[k - delay - 1] if k - delay - 1 >= 0 else 0.0
            pred = s_hat + DT * u_cmd
            new = pred + gain * (_stroke(angles[j]) - pred)
            want_u = (new - s_hat) / DT
            assert feed.kalman.input_before == pytest.approx(want_u, rel=1e-12, abs=1e-15)
            ref.measured_input(want_u)
            s_hat = new
        want = ref.estimate(trs[j] - _stroke(angles[j]), accs[j])
        assert got == pytest.approx(want, rel=1e-10, abs=1e-15)
        feed.applied(cmds[k])
        ref.applied(cmds[k])
    if gain == 0.0:   # the commanded u kept: the filter's input is the one it was told
        assert feed.kalman.input_before == (cmds[len(angles) - delay - 1] if delay else
                                            cmds[-1])
    with pytest.raises(ValueError, match=r"stroke_gain must be in \[0, 1\], found 1.5"):
        EstimatedState(StateSpec(kind="estimated", sensors=sens, estimator=EstimatorSpec(
            road_intensity=1e-6, stroke_gain=1.5)), LM, DT, _stroke, GAMMA)


def test_estimates_are_the_filter_fed_with_travel_minus_stroke():
    # Ideal sensors read the true values; the feed's filter starts with the first body
    # acceleration as the bias, its floor stds, and x1 = travel - stroke(angle). With
    # stroke_gain 0 its input is the commanded u (the test above checks the gain).
    spec = EstimatorSpec(road_intensity=4.6e-5, road_hold_dt=DT, bias_walk=1e-3,
                         stroke_gain=0.0)
    feed = make_state_feed(StateSpec(kind="estimated", sensors=hs.IDEAL, estimator=spec),
                           LM, DT, _stroke, GAMMA)
    assert isinstance(feed, EstimatedState) and feed.estimating
    rng = np.random.default_rng(2)
    meas = [(0.3 * rng.standard_normal(), 1e-3 * rng.standard_normal(),
             1.0 + 0.1 * rng.standard_normal(), 0.01 * rng.standard_normal())
            for _ in range(6)]
    ref = SteadyStateKalman(LM, DT, spec, R_FLOOR_STD[:2], bias0=meas[0][0])
    truth, want = [], []
    for k, (acc, tr, ang, u) in enumerate(meas):
        x_true = (k, 2 * k, 3 * k, 4 * k)
        got = feed.state(x_true, acc, tr, ang)
        feed.applied(u)
        want.append(ref.estimate(tr - _stroke(ang), acc))
        ref.applied(u)
        truth.append(x_true)
        assert got == pytest.approx(want[-1], rel=1e-12, abs=1e-15)
    rep = feed.report()
    np.testing.assert_array_equal(rep["state_true"], np.array(truth, float))
    # float arrays even for integer states given
    assert rep["state_true"].dtype == rep["state_estimate"].dtype == np.float64
    np.testing.assert_allclose(rep["state_estimate"], np.array(want), rtol=1e-12, atol=1e-15)
    assert rep["predicted_std"] == pytest.approx(ref.predicted_std[:4].tolist(), rel=1e-12)
    assert rep["bias_estimate_m_s2"] == pytest.approx(ref.bias_estimate, rel=1e-12)
    assert rep["bias_predicted_std_m_s2"] == pytest.approx(float(ref.predicted_std[4]),
                                                           rel=1e-12)
    assert rep["wheel_bias_estimate_m_s2"] is None
    np.testing.assert_allclose(rep["kalman_gain"], ref.L, rtol=1e-12)
    assert rep["measurement_std"] == [0.0, 0.0]


def test_without_a_bias_state_the_report_has_no_bias_std():
    spec = EstimatorSpec(road_intensity=4.6e-5, road_hold_dt=DT)
    feed = EstimatedState(StateSpec(kind="estimated", estimator=spec), LM, DT, _stroke, GAMMA)
    feed.state((0.0,) * 4, 0.0, 0.0, 1.0)
    rep = feed.report()
    assert rep["bias_estimate_m_s2"] is None and rep["bias_predicted_std_m_s2"] is None


def test_measured_feed_and_the_defaults():
    assert StateSpec() == StateSpec(kind="measured", sensors=hs.IDEAL, estimator=None, seed=0)
    for spec in (None, StateSpec()):
        feed = make_state_feed(spec, LM, DT, _stroke, GAMMA)
        assert isinstance(feed, MeasuredState) and not feed.estimating
        x = (1.0, 2.0, 3.0, 4.0)
        assert feed.state(x, 9.0, 9.0, 9.0) is x
        assert feed.applied(0.1) is None and feed.report() is None
    with pytest.raises(ValueError, match=r"unknown state source 'kalman'; valid: measured, "
                                         r"estimated"):
        make_state_feed(StateSpec(kind="kalman"), LM, DT, _stroke, GAMMA)


def test_the_feed_reads_its_sensors_on_the_scenario_seed():
    # The bank's noise is the scenario seed's sensor stream: the feed's next reading
    # equals that of a SensorBank built by hand on the same seed after one reading.
    s = hs.SensorSet(name="custom", accelerometer=hs.AccelerometerSpec(noise_density=3e-3),
                     travel=hs.TravelSensorSpec(noise_std=1e-5))
    feed = EstimatedState(StateSpec(kind="estimated", sensors=s, estimator=EST, seed=13),
                          LM, DT, _stroke, GAMMA)
    feed.state((0.0,) * 4, 0.0, 0.0, 1.0)
    ref = hs.SensorBank(s, DT, 13)
    ref.read(0.0, 0.0, 1.0)
    assert feed.bank.read(0.2, 1e-3, 1.0) == ref.read(0.2, 1e-3, 1.0)


def test_wheel_acceleration_defaults_to_rest():
    # state() without a wheel value: the wheel at rest, 0 m/s^2.
    spec = StateSpec(kind="estimated", sensors=hs.IDEAL_WHEEL, estimator=EST)
    a = EstimatedState(spec, LM, DT, _stroke, GAMMA)
    b = EstimatedState(spec, LM, DT, _stroke, GAMMA)
    for acc, tr in ((0.5, 1e-3), (0.2, -2e-3)):
        assert a.state((0.0,) * 4, acc, tr, 1.0) == b.state((0.0,) * 4, acc, tr, 1.0, 0.0)
        a.applied(0.0)
        b.applied(0.0)


@pytest.mark.parametrize("noise", [0.0, 2e-4])
def test_the_preview_road_reaches_the_filter_step_by_step(monkeypatch, noise):
    # StateSpec.preview_road with the estimator's road_input: at its k-th call (t_k =
    # k dt, the first at t = 0) the feed gives the filter w_k = (h_k+1 - h_k) / dt, the
    # heights read once each as the look-ahead sensor reads them, h(t) plus its noise
    # from its own stream (seed, "ROAD"), before the estimate. A hand-made road h(t) =
    # 1e-3 t^2 + 2e-4 t (nonzero, not linear); tolerance 1e-15 (the same arithmetic).
    spec_e = EstimatorSpec(road_intensity=1e-9, road_input=True)
    height = lambda t: 1e-3 * np.asarray(t) ** 2 + 2e-4 * np.asarray(t)   # noqa: E731
    spec = StateSpec(kind="estimated", sensors=hs.IDEAL, estimator=spec_e, seed=7,
                     preview_road=(height, noise))
    feed = EstimatedState(spec, LM, DT, _stroke, GAMMA)
    seen = []
    monkeypatch.setattr(SteadyStateKalman, "road",
                        lambda self, w: (seen.append(w), self._w.append(float(w))))
    for _ in range(5):
        feed.state((0.0,) * 4, 0.0, 0.0, 1.0, 0.0)
    rng = np.random.default_rng([7, 0x524F4144])
    h = [float(height(k * DT)) + (rng.normal(0.0, noise) if noise > 0 else 0.0)
         for k in range(6)]
    want = [(h[k + 1] - h[k]) / DT for k in range(5)]
    assert seen == pytest.approx(want, rel=1e-12, abs=1e-15)
    assert feed.kalman.nw == 2 and list(feed.kalman._w) == pytest.approx(want[-2:])
    # the road input without the preview's road is refused
    with pytest.raises(ValueError, match="needs the preview's road"):
        EstimatedState(StateSpec(kind="estimated", sensors=hs.IDEAL, estimator=spec_e),
                       LM, DT, _stroke, GAMMA)


def test_the_scenarios_stroke_gain_reaches_the_filter():
    # controller.estimator.stroke_gain: runner.state_spec passes it to the estimator's
    # spec (unset: control.estimator.STROKE_GAIN), and the summary's applied settings
    # record it; the field is refused outside [0, 1] (exit 2 at the CLI).
    from savgs_rig import runner
    from savgs_rig.control.estimator import STROKE_GAIN
    from savgs_rig.scenario import ScenarioError, load_scenario

    path = "scenarios/bump-c1-preview.yaml"
    for sets, want in (([], STROKE_GAIN), (["controller.estimator.stroke_gain=0.7"], 0.7),
                       (["controller.estimator.stroke_gain=0"], 0.0)):
        scn, _, _ = load_scenario(path, sets)
        spec = runner.state_spec(scn, runner.road_for(scn))
        assert spec.estimator.stroke_gain == want
        setup = runner.Setup(scenario=scn, cfg=runner.configuration_for(scn),
                             road=runner.road_for(scn))
        applied = runner.applied_controller_settings(scn)
        assert runner._with_estimator_tuning(applied, setup)["estimator"][
            "stroke_gain"] == want
    for bad in ("1.5", "-0.1"):
        with pytest.raises(ScenarioError, match=r"controller\.estimator\.stroke_gain"):
            load_scenario(path, [f"controller.estimator.stroke_gain={bad}"])


def test_the_road_input_needs_the_previews_road():
    spec = EstimatorSpec(road_intensity=1e-8, road_input=True)
    with pytest.raises(ValueError, match=r"^the estimator's road input needs the preview's "
                                         r"road$"):
        EstimatedState(StateSpec(kind="estimated", estimator=spec), LM, DT, _stroke, GAMMA)


def test_an_estimated_state_needs_the_estimators_tuning():
    with pytest.raises(ValueError, match=r"^an estimated state needs the estimator's tuning "
                                         r"\(StateSpec.estimator\)$"):
        EstimatedState(StateSpec(kind="estimated"), LM, DT, _stroke, GAMMA)


def test_state_spec_is_the_scenarios_state_source_whole():
    # runner.state_spec, whole (mutation survivors once runner.py was mutated): measured
    # keeps the scenario's sensors and seed; estimated on a bump takes BUMP_TUNING for
    # each field left unset and the field where set (a leak time of 0: none); on a
    # highway the road's own V, no leak, HIGHWAY_BIAS_WALK and the road's hold time when
    # it divides the control period (not when it does not, nor when it is longer); the
    # preview's road with its error when the filter takes it (no leak then). The
    # summary's applied settings name each in the scenario's units.
    from savgs_rig import runner
    from savgs_rig.control import estimator as est
    from savgs_rig.scenario import load_scenario

    def spec(path, sets):
        scn, _, _ = load_scenario(path, sets)
        return scn, runner.state_spec(scn, runner.road_for(scn))

    bump = "scenarios/bump-c1.yaml"
    scn, s = spec("scenarios/thesis-bump-c1.yaml", ["seed=5"])
    assert scn.controller.state == "measured" and scn.sensors == "ideal"
    assert s == StateSpec(kind="measured", sensors=hs.IDEAL, seed=5)
    scn, s = spec(bump, ["seed=5", "sensors=realistic"])
    t = est.BUMP_TUNING
    assert s == StateSpec(kind="estimated", sensors=hs.REALISTIC, seed=5, estimator=(
        EstimatorSpec(road_intensity=t["road_intensity"], road_hold_dt=None,
                      bias_walk=t["bias_walk"], road_leak_time=t["road_leak_time"],
                      force_walk=0.0, road_input=False, stroke_gain=est.STROKE_GAIN)),
        preview_road=None)
    scn, s = spec(bump, ["controller.estimator.accel_bias_walk_m_s2_per_sqrt_s=0.05",
                         "controller.estimator.road_leak_time_s=0.5",
                         "controller.estimator.road_intensity_m2_per_s=2e-6",
                         "controller.estimator.strut_force_walk_N_per_sqrt_s=3.0"])
    e = s.estimator
    assert (e.bias_walk, e.road_leak_time, e.road_intensity, e.force_walk) == (
        0.05, 0.5, 2e-6, 3.0)
    _, s = spec(bump, ["controller.estimator.road_leak_time_s=0"])
    assert s.estimator.road_leak_time is None
    setup = runner.Setup(scenario=scn, cfg=runner.configuration_for(scn),
                         road=runner.road_for(scn))
    applied = runner._with_estimator_tuning(runner.applied_controller_settings(scn), setup)
    assert applied["estimator"] == {
        "road_intensity_m2_per_s": 2e-6, "accel_bias_walk_m_s2_per_sqrt_s": 0.05,
        "road_leak_time_s": 0.5, "road_hold_s": None,
        "strut_force_walk_N_per_sqrt_s": 3.0, "road_from_preview": False,
        "stroke_gain": est.STROKE_GAIN}
    hw = ["controller.state=estimated", "controller.actuator=mg996r", "timestep_s=0.0005"]
    for sets, hold in ((["controller.control_dt_s=0.004", "road.sample_dt_s=0.001"], 0.001),
                       (["controller.control_dt_s=0.004", "road.sample_dt_s=0.0015"], None),
                       (["controller.control_dt_s=0.004", "road.sample_dt_s=0.004"], 0.004),
                       (["controller.control_dt_s=0.002", "road.sample_dt_s=0.004"], None)):
        scn, s = spec("scenarios/highway-c1.yaml", hw + sets)
        road = runner.road_for(scn)
        assert s.estimator.road_intensity == road.intensity
        assert s.estimator.road_leak_time is None
        assert s.estimator.bias_walk == est.HIGHWAY_BIAS_WALK
        assert s.estimator.road_hold_dt == hold, sets
    scn, s = spec("scenarios/bump-c1-preview.yaml", ["controller.preview_noise_m=2e-5"])
    assert s.estimator.road_input is True and s.estimator.road_leak_time is None
    height, noise = s.preview_road
    assert noise == 2e-5 and height(np.array([3.1])) == runner.road_for(scn).height(
        np.array([3.1]))
    setup = runner.Setup(scenario=scn, cfg=runner.configuration_for(scn),
                         road=runner.road_for(scn))
    applied = runner._with_estimator_tuning(runner.applied_controller_settings(scn), setup)
    assert applied["estimator"]["road_from_preview"] is True
    assert applied["estimator"]["road_leak_time_s"] == 0.0


def test_a_filter_without_a_road_input_refuses_a_road():
    kal = SteadyStateKalman(LM, DT, EST, R_FLOOR_STD[:2])
    with pytest.raises(ValueError, match=r"^the filter has no road input$"):
        kal.road(0.01)


def test_a_known_road_does_not_go_with_a_leaky_road():
    spec = EstimatorSpec(road_intensity=1e-8, road_leak_time=0.3, road_input=True)
    with pytest.raises(ValueError, match=r"^a known road input does not go with a leaky "
                                         r"road model$"):
        SteadyStateKalman(LM, DT, spec, R_FLOOR_STD[:2])
