"""Tests that kill mutants of savgs_rig/hardware/sensors.py (notes/mutation-testing.md).

The noise stream and the draw order against an independent numpy Generator built
as the docstring states; the summary record written out by hand from the realistic
set's stated numbers (SPEC section 10 ranges, assumptions in the module).
"""

import math

import numpy as np
import pytest

from savgs_rig.hardware import sensors as hs

G0 = 9.80665


def _stream(seed, *key):
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def test_readings_draw_from_the_sensor_stream_in_the_stated_order():
    # SensorBank docstring: default_rng(SeedSequence(seed, spawn_key=(SENSOR_STREAM,))),
    # per sample the body accelerometer's, the travel's, the link angle's, then the
    # wheel accelerometer's draw. Exact to rounding (1e-15 relative).
    dt, seed = 2e-3, 11
    acc = hs.AccelerometerSpec(noise_density=1e-3, bias=0.05)
    wheel = hs.AccelerometerSpec(noise_density=2e-3, bias=-0.03)
    spec = hs.SensorSet(accelerometer=acc, travel=hs.TravelSensorSpec(noise_std=1e-5),
                        link_angle=hs.LinkAngleSensorSpec(noise_std=2e-4),
                        wheel_accelerometer=wheel)
    bank = hs.SensorBank(spec, dt, seed)
    assert bank.sensors is spec and bank.dt == dt
    z = _stream(seed, 1).standard_normal(8)
    s_acc, s_wheel = 1e-3 * math.sqrt(0.5 / dt), 2e-3 * math.sqrt(0.5 / dt)
    for k in range(2):
        r = bank.read(0.4, 1e-3, 1.2, -0.7)
        want = (0.4 + s_acc * z[4 * k] + 0.05, 1e-3 + 1e-5 * z[4 * k + 1],
                1.2 + 2e-4 * z[4 * k + 2], -0.7 + s_wheel * z[4 * k + 3] - 0.03)
        assert r == pytest.approx(want, rel=1e-15, abs=1e-17)


def test_wheel_zero_reading_is_its_own_stream():
    # wheel_zero_reading: bias + std * the first draw of spawn key (SENSOR_STREAM, 1).
    dt, seed = 4e-3, 5
    bank = hs.SensorBank(hs.REALISTIC, dt, seed)
    w = hs.REALISTIC.wheel_accelerometer
    std = w.noise_density * math.sqrt(math.pi / 2 * w.bandwidth_hz)   # its filter's ENBW
    want = w.bias + std * _stream(seed, 1, 1).standard_normal()
    assert bank.wheel_zero_reading() == pytest.approx(want, rel=1e-15)
    # and another seed gives another zero reading
    assert hs.SensorBank(hs.REALISTIC, dt, seed + 1).wheel_zero_reading() != pytest.approx(
        want, rel=1e-6)


def test_bad_filter_order_message():
    with pytest.raises(ValueError, match="filter_order must be 1 or 2, got 3"):
        hs.filter_matrices(hs.AccelerometerSpec(bandwidth_hz=100.0, filter_order=3), 1e-3)


def test_realistic_record_written_out():
    # The realistic set's stated numbers: 300 ug/sqrt(Hz), 20 mg, 200 Hz first order;
    # 40 mm over 12 bits (9.765625 um step, 1 LSB noise); 12-bit encoder
    # (2 pi/4096 rad); one period of delay; the wheel part the body's.
    accel = {"noise_density_m_s2_per_sqrt_hz": pytest.approx(300e-6 * G0, rel=1e-15),
             "bias_m_s2": pytest.approx(20e-3 * G0, rel=1e-15), "bandwidth_hz": 200.0,
             "filter_order": 1}
    want = {"name": "realistic", "delay_samples": 1, "accelerometer": accel,
            "travel": {"noise_std_m": pytest.approx(9.765625e-6, rel=1e-15),
                       "range_m": 0.04, "adc_bits": 12,
                       "step_m": pytest.approx(9.765625e-6, rel=1e-15)},
            "link_angle": {"encoder_bits": 12, "noise_std_rad": 0.0,
                           "step_rad": pytest.approx(2 * math.pi / 4096, rel=1e-15)},
            "wheel_accelerometer": accel}
    assert hs.REALISTIC.record() == want
    assert hs.REALISTIC_BODY.record()["wheel_accelerometer"] is None
    assert hs.REALISTIC_BODY.record()["name"] == "realistic_body"


def test_wheel_acceleration_defaults_to_rest():
    # Without a wheel value the noise-free wheel accelerometer reads a wheel at rest: 0.
    bank = hs.SensorBank(hs.IDEAL_WHEEL, 1e-3, 0)
    assert bank.sample(1.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)
    assert bank.read(1.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)


def test_delay_prefill_holds_the_first_reading_of_every_channel():
    # Module docstring: before the first sample the buffer holds the first reading
    # (the run starts at rest). Delay 2, noise-free: readings 3, 3, 3, then 4 (the
    # second sample), for the wheel channel as for the body's.
    spec = hs.SensorSet(delay_samples=2, wheel_accelerometer=hs.AccelerometerSpec())
    bank = hs.SensorBank(spec, 1e-3, 0)
    got = [bank.read(v, 0.0, 0.0, v) for v in (3.0, 4.0, 5.0, 6.0)]
    assert got == [(v, 0.0, 0.0, v) for v in (3.0, 3.0, 3.0, 4.0)]
