"""The sensors (hardware/sensors.py) and the scenario's sensors / controller.state fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from savgs_rig.errors import ScenarioError
from savgs_rig.hardware import sensors as hs
from savgs_rig.scenario import validate_scenario

N = 20000


def _bank(spec, dt=1e-3, seed=0):
    return hs.SensorBank(spec, dt, seed)


def test_accelerometer_noise_std_is_density_times_root_half_rate():
    """White noise of density n sampled at f_s: std n sqrt(f_s/2). The sample std of
    N Gaussian draws has relative std 1/sqrt(2N) (0.5 % here); held to 4 of them."""
    dens, dt = 300e-6 * hs.G0, 4e-3
    bank = _bank(hs.SensorSet(accelerometer=hs.AccelerometerSpec(noise_density=dens)), dt)
    acc = np.array([bank.read(0.0, 0.0, 0.0)[0] for _ in range(N)])
    want = dens * math.sqrt(0.5 / dt)
    assert want == pytest.approx(0.0329, rel=1e-2)  # 300 ug/sqrt(Hz) at 250 Hz
    assert np.std(acc) == pytest.approx(want, rel=4 / math.sqrt(2 * N))
    assert abs(np.mean(acc)) < 4 * want / math.sqrt(N)


def test_bias_is_added():
    bank = _bank(hs.SensorSet(accelerometer=hs.AccelerometerSpec(bias=0.196)))
    assert bank.read(1.5, 0.0, 0.0)[0] == pytest.approx(1.5 + 0.196, abs=1e-15)


def test_travel_quantisation_step_and_noise():
    """A 12-bit ADC over 40 mm: steps of 9.766 um; readings are whole steps and
    within half a step of the noisy value; the noise std as specified (quantised
    noise of std s has variance s^2 + q^2/12 for s >> q; held to 4 sampling std)."""
    spec = hs.TravelSensorSpec(noise_std=5e-5, range_m=0.04, adc_bits=12)
    assert spec.step == pytest.approx(0.04 / 4096, rel=1e-15)
    bank = _bank(hs.SensorSet(travel=spec))
    tr = np.array([bank.read(0.0, 1.234e-3, 0.0)[1] for _ in range(N)])
    k = tr / spec.step
    np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    want = math.sqrt(5e-5 ** 2 + spec.step ** 2 / 12)
    assert np.std(tr) == pytest.approx(want, rel=4 / math.sqrt(2 * N))
    # no noise: only the rounding
    bank = _bank(hs.SensorSet(travel=hs.TravelSensorSpec(adc_bits=12)))
    for v in np.linspace(-0.018, 0.018, 101):
        r = bank.read(0.0, v, 0.0)[1]
        assert abs(r - v) <= spec.step / 2 + 1e-15


def test_encoder_quantisation():
    """A 12-bit encoder: 2 pi / 4096 = 1.534 mrad (0.088 deg) steps."""
    spec = hs.LinkAngleSensorSpec(encoder_bits=12)
    assert spec.step == pytest.approx(1.5339808e-3, rel=1e-7)
    bank = _bank(hs.SensorSet(link_angle=spec))
    for v in np.linspace(0.3, 2.8, 77):
        r = bank.read(0.0, 0.0, v)[2]
        assert abs(r - v) <= spec.step / 2 + 1e-15
        assert r / spec.step == pytest.approx(round(r / spec.step), abs=1e-9)


@pytest.mark.parametrize("order", [1, 2])
def test_accelerometer_filter_is_exact_for_held_input(order):
    """Step response of the sensor's own low pass against its closed form at the
    samples: first order 1 - e^(-w t); second order (zeta 0.707) the underdamped
    step response."""
    fb, dt = 50.0, 1e-3
    bank = _bank(hs.SensorSet(accelerometer=hs.AccelerometerSpec(bandwidth_hz=fb,
                                                                 filter_order=order)), dt)
    bank.read(0.0, 0.0, 0.0)  # at rest: the filter's state 0
    got = np.array([bank.read(1.0, 0.0, 0.0)[0] for _ in range(40)])
    t = np.arange(40) * dt  # the reading at a sample is the state before its input
    w = 2 * math.pi * fb
    if order == 1:
        want = 1 - np.exp(-w * t)
    else:
        z = 0.707
        wd = w * math.sqrt(1 - z * z)
        want = 1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z)
                                         * np.sin(wd * t))
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_delay_returns_the_reading_of_d_samples_ago():
    bank = _bank(hs.SensorSet(delay_samples=2))
    out = [bank.read(float(k), 0.0, 0.0)[0] for k in range(6)]
    # before t = 0 the buffer holds the first reading (at rest where the run starts)
    assert out == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]


def test_seeded_reproducible_and_apart_from_the_road():
    a = [r[0] for r in (_bank(hs.REALISTIC, seed=7).read(0.0, 0.0, 0.0) for _ in range(1))]
    b1, b2 = _bank(hs.REALISTIC, seed=7), _bank(hs.REALISTIC, seed=7)
    s1 = [b1.read(0.0, 1e-3, 1.5) for _ in range(50)]
    s2 = [b2.read(0.0, 1e-3, 1.5) for _ in range(50)]
    assert s1 == s2
    s3 = [_bank(hs.REALISTIC, seed=8).read(0.0, 1e-3, 1.5) for _ in range(1)]
    assert s3[0] != s1[0] and a[0] == s1[0][0]
    # the road's stream (default_rng(seed)) is another sequence
    road = np.random.default_rng(7).standard_normal(4)
    sens = np.random.default_rng(np.random.SeedSequence(7, spawn_key=(hs.SENSOR_STREAM,))
                                 ).standard_normal(4)
    assert not np.any(np.isclose(road, sens))


def test_realistic_set_values():
    """The realistic set's numbers (SPEC section 10's ranges; assumptions)."""
    r = hs.REALISTIC
    assert r.accelerometer.noise_density == pytest.approx(300e-6 * 9.80665)
    assert r.accelerometer.bias == pytest.approx(0.02 * 9.80665)
    assert r.travel.step == pytest.approx(9.765625e-6)
    assert r.delay_samples >= 1
    assert hs.IDEAL.ideal and not r.ideal


BASE = {"name": "t", "configuration": "C1", "model": "linear", "duration_s": 1.0,
        "timestep_s": 1e-3, "road": {"type": "bump"},
        "controller": {"type": "lqr", "actuator": "ideal"}}


def _scn(**kw):
    d = {**BASE, **kw}
    return validate_scenario(d, "s.yaml")


def _ctrl(**kw):
    return {**BASE["controller"], **kw}


def test_scenario_defaults_realistic_estimated():
    s = _scn()
    assert s.sensors == "realistic" and s.controller.state == "estimated"


@pytest.mark.parametrize("kw, field", [
    ({"controller": {"type": "lqr", "state": "measured"}}, "sensors"),
    ({"controller": {"type": "lqr", "state": "measured"}, "sensors": {"delay_samples": 2}},
     "sensors"),
    ({"controller": {"type": "lqr", "state": "measured", "estimator":
                     {"road_intensity_m2_per_s": 1e-3}}, "sensors": "ideal"},
     "controller.estimator"),
    ({"controller": {"type": "lqr", "state": "estimated"},
      "sensors": {"travel": {"adc_bits": "12"}}}, "adc_bits"),
    ({"controller": {"type": "lqr", "state": "estimated"},
      "sensors": {"travel": {"bits": 12}}}, "bits"),
    ({"controller": {"type": "lqr", "state": "guessed"}}, "controller.state"),
])
def test_scenario_refuses_sensors_that_would_not_be_read(kw, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        _scn(**kw)


def test_passive_takes_the_active_hardware_and_records_none_of_it():
    """compare makes its passive run by setting the type alone: the sensors and state
    of the active scenario are accepted there, and the passive summary records no
    sensors (none were read)."""
    from savgs_rig.runner import Setup, sensors_block

    s = _scn(controller={"type": "passive", "state": "estimated"}, sensors="realistic")
    assert s.controller.state == "estimated"
    setup = Setup(scenario=s, cfg=s.base_configuration, road=None)
    assert sensors_block(setup) is None


def test_scenario_sensor_mapping_takes_realistic_defaults():
    s = _scn(controller=_ctrl(state="estimated"),
             sensors={"delay_samples": 3, "accelerometer": {"bias_m_s2": 0.0}})
    from savgs_rig.runner import sensor_set

    got = sensor_set(s)
    assert got.delay_samples == 3 and got.accelerometer.bias == 0.0
    assert got.travel == hs.REALISTIC.travel
    assert got.accelerometer.noise_density == hs.REALISTIC.accelerometer.noise_density


def test_wheel_accelerometer_reading_noise_bias_and_independence():
    """The realistic set's wheel accelerometer: a fourth reading with the body part's
    noise (std density sqrt(pi/2 x 200 Hz): its filter's noise bandwidth, to 4
    standard errors of a sample std), its bias
    (20 mg) and the first-order 200 Hz filter's steady state at rest; its noise is a
    separate draw (uncorrelated with the body's to 4/sqrt(N)). Without one the
    reading is the three-tuple of before."""
    dt = 4e-3
    bank = _bank(hs.REALISTIC, dt)
    r = np.array([bank.read(0.0, 0.0, 0.0, 0.0) for _ in range(N)])
    assert r.shape == (N, 4)
    want = 300e-6 * hs.G0 * math.sqrt(math.pi / 2 * 200.0)
    assert np.std(r[:, 3]) == pytest.approx(want, rel=4 / math.sqrt(2 * N))
    assert np.mean(r[:, 3]) == pytest.approx(20e-3 * hs.G0, abs=4 * want / math.sqrt(N))
    assert abs(np.corrcoef(r[:, 0], r[:, 3])[0, 1]) < 4 / math.sqrt(N)
    assert len(_bank(hs.REALISTIC_BODY, dt).read(0.0, 0.0, 0.0, 0.0)) == 3
    assert hs.IDEAL_WHEEL.ideal and not hs.REALISTIC.ideal
    # A constant acceleration at rest reads through the filter's steady state.
    b = _bank(hs.SensorSet(wheel_accelerometer=hs.AccelerometerSpec(bandwidth_hz=200.0)), dt)
    assert b.read(0.0, 0.0, 0.0, 2.5)[3] == pytest.approx(2.5, rel=1e-12)


def test_a_filtered_part_folds_its_noise_bandwidth_into_each_sample():
    """A part with its own first-order 200 Hz low pass sampled at 250 Hz (below twice
    its bandwidth): each sample holds the filter's whole noise power, density^2 x
    pi/2 x 200 Hz (the equivalent noise bandwidth of a first-order low pass), 1.58x
    the std of an ideal Nyquist-band-limited sample; second order (zeta 0.707):
    pi f_c / (4 zeta). Closed forms; the realistic part: 0.0522 m/s^2."""
    dens, dt = 300e-6 * hs.G0, 4e-3
    first = hs.AccelerometerSpec(noise_density=dens, bandwidth_hz=200.0, filter_order=1)
    second = hs.AccelerometerSpec(noise_density=dens, bandwidth_hz=200.0, filter_order=2)
    assert hs.accelerometer_noise_std(first, dt) == pytest.approx(
        dens * math.sqrt(math.pi / 2 * 200.0), rel=1e-12)
    assert hs.accelerometer_noise_std(first, dt) == pytest.approx(0.0522, rel=2e-3)
    assert hs.accelerometer_noise_std(second, dt) == pytest.approx(
        dens * math.sqrt(math.pi * 200.0 / (4 * 0.707)), rel=1e-12)
    assert hs.accelerometer_noise_std(hs.REALISTIC.accelerometer, 1e-3) == \
        hs.accelerometer_noise_std(hs.REALISTIC.accelerometer, 4e-3)
