"""The rig's sensors as the controller reads them: noise, bias, bandwidth, quantisation, delay.

Three sensors, and optionally a fourth, each sampled at the control rate (SPEC
section 10):

- a body accelerometer (MEMS): its own low pass (none, first or second order at
  ``bandwidth_hz``), a constant bias and white noise of ``noise_density`` sampled
  at f_s = 1/dt, i.e. std = density * sqrt(f_s / 2) (the noise band-limited to the
  Nyquist frequency by the sampling: an assumption; a part's own anti-alias filter
  would set the band);
- the suspension travel z_s - z_u (a linear potentiometer through an ADC of
  ``adc_bits`` over ``range_m``): white noise of ``noise_std_m``, then quantised to
  the ADC's step range / 2^bits;
- the link angle (a magnetic encoder of ``encoder_bits`` per turn): quantised to
  2 pi / 2^bits;
- optionally a wheel (hub) accelerometer, modelled as the body's.

Each reading reaches the controller ``delay_samples`` control periods after it was
taken. Before the first sample the buffer holds copies of the first reading (both
models start at rest, so this is the reading the rig had before t = 0).

The accelerometer's filter is discretised exactly for its input held over a
control period (``model.lti.zoh``). The noise comes from one numpy Generator
seeded from the scenario's seed on a stream of its own (:data:`SENSOR_STREAM`), so
the road's noise and the sensors' never share draws.

Every default below is an assumption (SPEC section 10 lists the typical values of
a small rig; no part of the prototype's was measured): :data:`REALISTIC` and the
table in ``notes/hardware-sensors.md`` name them.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from savgs_rig.model.lti import zoh

#: Standard gravity [m/s^2], for the datasheet units ug and mg.
G0 = 9.80665
#: spawn_key of the sensors' noise stream (the road uses the bare seed).
SENSOR_STREAM = 1
#: Noise draws made at once (one numpy call per block, plain floats per step).
_BLOCK = 4096


@dataclass(frozen=True)
class AccelerometerSpec:
    """A MEMS accelerometer on the body.

    Attributes
    ----------
    noise_density : float
        White-noise density [m/s^2/sqrt(Hz)].
    bias : float
        Constant offset of the reading [m/s^2].
    bandwidth_hz : float or None
        Cut-off of the sensor's own low pass [Hz]; None: no filter.
    filter_order : int
        1 (first order) or 2 (second order, damping 0.707).
    """

    noise_density: float = 0.0
    bias: float = 0.0
    bandwidth_hz: float | None = None
    filter_order: int = 1


@dataclass(frozen=True)
class TravelSensorSpec:
    """A body-to-wheel travel sensor (z_s - z_u) read through an ADC.

    Attributes
    ----------
    noise_std : float
        White noise before the ADC [m].
    range_m : float
        Travel the ADC's full scale spans [m].
    adc_bits : int or None
        ADC resolution [bits]; None: not quantised.
    """

    noise_std: float = 0.0
    range_m: float = 0.04
    adc_bits: int | None = None

    @property
    def step(self) -> float:
        """Quantisation step [m] (0: none)."""
        return 0.0 if self.adc_bits is None else self.range_m / 2 ** self.adc_bits


@dataclass(frozen=True)
class LinkAngleSensorSpec:
    """The link angle from a magnetic encoder (or the servo's potentiometer).

    Attributes
    ----------
    encoder_bits : int or None
        Counts per turn = 2^bits; None: not quantised.
    noise_std : float
        White noise before the quantiser [rad].
    """

    encoder_bits: int | None = None
    noise_std: float = 0.0

    @property
    def step(self) -> float:
        """Quantisation step [rad] (0: none)."""
        return 0.0 if self.encoder_bits is None else 2 * math.pi / 2 ** self.encoder_bits


@dataclass(frozen=True)
class SensorSet:
    """The sensors a run's controller reads, and their delay.

    Attributes
    ----------
    name : str
        ``ideal``, ``realistic`` or ``custom``.
    accelerometer, travel, link_angle : the three sensors' specs.
    delay_samples : int
        Control periods between a reading and its use [-].
    wheel_accelerometer : AccelerometerSpec or None
        An accelerometer on the wheel hub (SPEC section 10: "optionally a wheel
        accelerometer"); None: none. ``ideal`` allows a noise-free one.
    """

    name: str = "ideal"
    accelerometer: AccelerometerSpec = AccelerometerSpec()
    travel: TravelSensorSpec = TravelSensorSpec()
    link_angle: LinkAngleSensorSpec = LinkAngleSensorSpec()
    delay_samples: int = 0
    wheel_accelerometer: AccelerometerSpec | None = None

    @property
    def ideal(self) -> bool:
        """No noise, bias, filter, quantisation or delay."""
        w = self.wheel_accelerometer
        return self.__eq__(SensorSet(name=self.name, wheel_accelerometer=(
            None if w is None else AccelerometerSpec())))

    def record(self) -> dict:
        """The parameters as the summary records them (SI units in the keys)."""
        a, t, k = self.accelerometer, self.travel, self.link_angle
        return {"name": self.name, "delay_samples": self.delay_samples,
                "accelerometer": {"noise_density_m_s2_per_sqrt_hz": a.noise_density,
                                  "bias_m_s2": a.bias, "bandwidth_hz": a.bandwidth_hz,
                                  "filter_order": a.filter_order},
                "travel": {"noise_std_m": t.noise_std, "range_m": t.range_m,
                           "adc_bits": t.adc_bits, "step_m": t.step},
                "link_angle": {"encoder_bits": k.encoder_bits, "noise_std_rad": k.noise_std,
                               "step_rad": k.step},
                "wheel_accelerometer": _accelerometer_record(self.wheel_accelerometer)}


def _accelerometer_record(a: AccelerometerSpec | None) -> dict | None:
    if a is None:
        return None
    return {"noise_density_m_s2_per_sqrt_hz": a.noise_density, "bias_m_s2": a.bias,
            "bandwidth_hz": a.bandwidth_hz, "filter_order": a.filter_order}


IDEAL = SensorSet()

#: The realistic body-only set (assumptions after SPEC section 10, which gives the ranges):
#: 300 ug/sqrt(Hz) ("a few hundred ug/sqrt(Hz)"), 20 mg bias ("tens of mg"), a
#: first-order 200 Hz bandwidth (assumption: a MEMS part's output data rate of
#: 400 Hz, bandwidth half of it); a 40 mm travel potentiometer (assumption: spans
#: the C1/C2 rattle space of +-18.1 mm) through a 12-bit ADC ("10-12 bit") with
#: 1 LSB (9.8 um) of noise (assumption); a 12-bit magnetic encoder ("12-14 bit",
#: e.g. an AS5600-class part), noise-free; one control period of delay ("at least
#: one sample").
REALISTIC_BODY = SensorSet(
    name="realistic_body",
    accelerometer=AccelerometerSpec(noise_density=300e-6 * G0, bias=20e-3 * G0,
                                    bandwidth_hz=200.0, filter_order=1),
    travel=TravelSensorSpec(noise_std=0.04 / 2 ** 12, range_m=0.04, adc_bits=12),
    link_angle=LinkAngleSensorSpec(encoder_bits=12, noise_std=0.0),
    delay_samples=1)

#: The realistic set: :data:`REALISTIC_BODY` plus a wheel (hub) accelerometer of the
#: body's part class (assumption: the same 300 ug/sqrt(Hz), 20 mg, 200 Hz; a hub part
#: would have a wider range, which these numbers do not model). SPEC section 10 makes
#: it optional; it is in the default realistic set because without it the wheel
#: speed is barely observable and the shipped design, which feeds the speeds back,
#: keeps about half its gain on the bump (notes/hardware-sensors.md).
REALISTIC = SensorSet(
    name="realistic", accelerometer=REALISTIC_BODY.accelerometer,
    travel=REALISTIC_BODY.travel, link_angle=REALISTIC_BODY.link_angle,
    delay_samples=REALISTIC_BODY.delay_samples,
    wheel_accelerometer=REALISTIC_BODY.accelerometer)

#: Ideal sensors plus a noise-free wheel accelerometer.
IDEAL_WHEEL = SensorSet(name="ideal_wheel", wheel_accelerometer=AccelerometerSpec())

SENSOR_SETS = {"ideal": IDEAL, "realistic": REALISTIC, "realistic_body": REALISTIC_BODY,
               "ideal_wheel": IDEAL_WHEEL}


def noise_bandwidth_hz(spec: AccelerometerSpec, dt: float) -> float:
    """The bandwidth [Hz] the accelerometer's white noise density fills in a sample.

    With its own low pass of cut-off f_c, the part's noise is that filter's output: a
    sample holds its whole power, density^2 x the filter's equivalent noise bandwidth,
    pi/2 f_c (first order) or pi f_c / (4 zeta) (second order, zeta 0.707), whatever
    the sampling rate (sampled without a further anti-alias filter, the power above the
    Nyquist rate folds into the samples). Without a filter: an ideal anti-alias filter
    at the Nyquist rate, f_s / 2 (f_s = 1/dt).
    """
    if spec.bandwidth_hz is None:
        return 0.5 / dt
    if spec.filter_order == 1:
        return 0.5 * math.pi * spec.bandwidth_hz
    return math.pi * spec.bandwidth_hz / (4.0 * 0.707)


def accelerometer_noise_std(spec: AccelerometerSpec, dt: float) -> float:
    """Std of one accelerometer sample [m/s^2]: density * sqrt(noise bandwidth)
    (:func:`noise_bandwidth_hz`). The realistic part (300 ug/sqrt(Hz), first order at
    200 Hz): 0.0522 m/s^2 at any rate; without its filter at 250 Hz it would be 0.0329."""
    return spec.noise_density * math.sqrt(noise_bandwidth_hz(spec, dt))


def quantise(value: float, step: float) -> float:
    """``value`` rounded to the nearest multiple of ``step`` (0: unchanged)."""
    return value if step == 0.0 else step * round(value / step)


def filter_matrices(spec: AccelerometerSpec, dt: float) -> tuple[np.ndarray, np.ndarray,
                                                                  np.ndarray] | None:
    """The accelerometer's low pass, exact for its input held over ``dt`` [s].

    First order: dx/dt = w_c (a - x); second order: d2x/dt2 = w_c^2 (a - x) -
    2 zeta w_c dx/dt, zeta = 0.707; the reading is x. Returns (Ad, Bd, c) with
    x_k+1 = Ad x_k + Bd a_k, reading c . x_k, or None without a filter.
    """
    if spec.bandwidth_hz is None:
        return None
    wc = 2 * math.pi * spec.bandwidth_hz
    if spec.filter_order == 1:
        A, B = np.array([[-wc]]), np.array([wc])
        c = np.array([1.0])
    elif spec.filter_order == 2:
        A = np.array([[0.0, 1.0], [-wc * wc, -2 * 0.707 * wc]])
        B, c = np.array([0.0, wc * wc]), np.array([1.0, 0.0])
    else:
        raise ValueError(f"filter_order must be 1 or 2, got {spec.filter_order}")
    Ad, Bd = zoh(A, B, dt)
    return Ad, Bd, c


class _Noise:
    """Standard normal draws from ``rng``, a block at a time, as plain floats."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self.buf: list[float] = []

    def __call__(self) -> float:
        if not self.buf:
            self.buf = self.rng.standard_normal(_BLOCK).tolist()
            self.buf.reverse()
        return self.buf.pop()


class _AccelerometerChannel:
    """One accelerometer's low pass, noise std and bias, in plain floats."""

    def __init__(self, spec: AccelerometerSpec, dt: float):
        self.std = accelerometer_noise_std(spec, dt)
        self.bias = spec.bias
        filt = filter_matrices(spec, dt)
        # Plain floats: the filter runs at every control step.
        self.filt = None if filt is None else tuple(np.asarray(m, float).tolist()
                                                    for m in filt)
        self.fx: list[float] | None = None

    def filtered(self, acc: float) -> float:
        Ad, Bd, c = self.filt
        if self.fx is None:  # at rest before t = 0: the filter in steady state
            Adn = np.asarray(Ad)
            self.fx = (np.linalg.solve(np.eye(len(Bd)) - Adn, np.asarray(Bd)) * acc).tolist()
        x = self.fx
        if len(x) == 1:
            out = c[0] * x[0]
            self.fx = [Ad[0][0] * x[0] + Bd[0] * acc]
            return out
        out = c[0] * x[0] + c[1] * x[1]
        self.fx = [Ad[0][0] * x[0] + Ad[0][1] * x[1] + Bd[0] * acc,
                   Ad[1][0] * x[0] + Ad[1][1] * x[1] + Bd[1] * acc]
        return out

    def reading(self, acc: float, noise) -> float:
        """One sample of the true acceleration ``acc`` [m/s^2]."""
        if self.filt is not None:
            acc = self.filtered(acc)
        if self.std:
            acc += self.std * noise()
        return acc + self.bias


class SensorBank:
    """The sensors of a run, read once per control period.

    Parameters
    ----------
    sensors : SensorSet
    dt : float
        Control period [s] (the sampling period).
    seed : int
        The scenario's seed; the noise is drawn from
        ``default_rng(SeedSequence(seed, spawn_key=(SENSOR_STREAM,)))`` (per sample:
        the body accelerometer's, the travel's, the link angle's, then the wheel
        accelerometer's draw).
    """

    def __init__(self, sensors: SensorSet, dt: float, seed: int):
        self.sensors = sensors
        self.dt = dt
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(SENSOR_STREAM,)))
        self._noise = _Noise(rng)
        self._seed = seed
        self._acc = _AccelerometerChannel(sensors.accelerometer, dt)
        w = sensors.wheel_accelerometer
        self._wheel = None if w is None else _AccelerometerChannel(w, dt)
        self._travel_std, self._travel_q = sensors.travel.noise_std, sensors.travel.step
        self._angle_std, self._angle_q = sensors.link_angle.noise_std, sensors.link_angle.step
        self._queue: deque[tuple] = deque()
        self.delay = sensors.delay_samples

    def wheel_zero_reading(self) -> float:
        """The wheel accelerometer's reading at standstill before the run [m/s^2]:
        its bias plus one noise sample (the filter's state at rest is 0). A zeroing
        the rig does with the road still: the first reading of a run cannot serve, the
        wheel's acceleration sees the road's velocity at once (a white-noise road's at
        t = 0 is tens of m/s^2). Drawn from its own stream (spawn key
        (SENSOR_STREAM, 1)), so the readings' draws are those of a run without it."""
        w = self._wheel
        rng = np.random.default_rng(np.random.SeedSequence(self._seed,
                                                           spawn_key=(SENSOR_STREAM, 1)))
        return w.bias + w.std * float(rng.standard_normal())

    def sample(self, body_acc: float, travel: float, link_angle: float,
               wheel_acc: float = 0.0) -> tuple:
        """The readings of one sample of the true values [m/s^2, m, rad, m/s^2]: body
        acceleration, travel, link angle (and the wheel acceleration when the set has
        a wheel accelerometer)."""
        noise = self._noise
        acc = self._acc.reading(body_acc, noise)
        if self._travel_std:
            travel += self._travel_std * noise()
        if self._angle_std:
            link_angle += self._angle_std * noise()
        out = (acc, quantise(travel, self._travel_q), quantise(link_angle, self._angle_q))
        if self._wheel is None:
            return out
        return (*out, self._wheel.reading(wheel_acc, noise))

    def read(self, body_acc: float, travel: float, link_angle: float,
             wheel_acc: float = 0.0) -> tuple:
        """Sample the true values now; return the reading taken ``delay`` periods ago
        (:meth:`sample`'s tuple)."""
        q = self._queue
        reading = self.sample(body_acc, travel, link_angle, wheel_acc)
        if not self.delay:
            return reading
        while len(q) < self.delay:  # before t = 0: at rest where the run starts
            q.append(self.sample(body_acc, travel, link_angle, wheel_acc))
        q.append(reading)
        return q.popleft()


__all__ = ["AccelerometerSpec", "IDEAL", "IDEAL_WHEEL", "LinkAngleSensorSpec", "REALISTIC",
           "REALISTIC_BODY", "SENSOR_SETS",
           "SensorBank", "SensorSet", "TravelSensorSpec", "accelerometer_noise_std",
           "filter_matrices", "quantise"]
