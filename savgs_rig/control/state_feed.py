"""Where the controller's state comes from: the exact state, or the sensors and a Kalman filter.

Both loops (``sim.linear``, ``sim.rig.control``) call the same object once per
control step, before ``LinkDrive.step``, and tell it the input the drive commanded
after it (what the controller knows of the step: the block's output, the MPC's plan;
not the actuator's achieved u, which on the rig is the physics'):

    x = feed.state(x_true, body_acc, travel, link_angle[, wheel_acc])
    drive.step(x, k)
    feed.applied(drive.commanded_u)

The estimator corrects each step's commanded u once the link encoder has read the
step's end (``EstimatorSpec.stroke_gain``).

``measured`` (:class:`MeasuredState`): the controller gets ``x_true`` itself (the
model's exact state, road height and wheel speed included: what no sensor gives;
the default, today's results). ``estimated`` (:class:`EstimatedState`): the
sensors (``hardware.sensors.SensorBank``) read the body acceleration, the travel
z_s - z_u and the link angle (and the wheel acceleration, when the set has a wheel
accelerometer); the steady-state Kalman filter
(``control.estimator``) turns travel - stroke(angle) and the acceleration into x.
It keeps the true and the estimated state of every step for the report.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from savgs_rig.control.estimator import EstimatorSpec, SteadyStateKalman
from savgs_rig.hardware.sensors import IDEAL, SensorBank, SensorSet, accelerometer_noise_std

STATE_NAMES = ("strut_defl_x1", "tyre_defl_x2", "body_vel", "wheel_vel")


@dataclass(frozen=True)
class StateSpec:
    """The controller's state source (``runner`` builds it from the scenario).

    Attributes
    ----------
    kind : str
        ``measured`` or ``estimated``.
    sensors : SensorSet
    estimator : EstimatorSpec or None
        Needed when ``estimated``.
    seed : int
        The scenario's seed (the sensors' noise stream).
    preview_road : (callable, float) or None
        With the estimator's ``road_input``: the road height [m] at times [s] as the
        preview's look-ahead sensor reads it, and that reading's error std [m].
    """

    kind: str = "measured"
    sensors: SensorSet = IDEAL
    estimator: EstimatorSpec | None = None
    seed: int = 0
    preview_road: tuple | None = None


class MeasuredState:
    """The exact state, passed through."""

    estimating = False

    def state(self, x_true, body_acc: float, travel: float, link_angle: float):
        return x_true

    def applied(self, u: float) -> None:
        pass

    def report(self) -> None:
        return None


class EstimatedState:
    """Sensors plus the steady-state Kalman filter.

    Parameters
    ----------
    spec : StateSpec
    lm : plant.LinearModel
        The estimator's model.
    dt : float
        Control period [s].
    stroke_at : callable
        Link angle [rad] -> actuator stroke z_s - z_a [m] (``kinematics.stroke_table``).
    gamma : float
        Gamma at nominal [m/rad]: the link angle's error in the x1 measurement.
    """

    estimating = True

    def __init__(self, spec: StateSpec, lm, dt: float, stroke_at, gamma: float):
        s = spec.sensors
        self.sensors = s
        self.bank = SensorBank(s, dt, spec.seed)
        t, a = s.travel, s.link_angle
        # Quantisation as uniform noise of variance step^2/12.
        x1_var = (t.noise_std ** 2 + t.step ** 2 / 12
                  + gamma ** 2 * (a.noise_std ** 2 + a.step ** 2 / 12))
        std = (float(np.sqrt(x1_var)), accelerometer_noise_std(s.accelerometer, dt))
        if s.wheel_accelerometer is not None:
            std = (*std, accelerometer_noise_std(s.wheel_accelerometer, dt))
        self._spec = spec
        self._lm, self._dt, self._std = lm, dt, std
        self.kalman: SteadyStateKalman | None = None
        self._stroke_at = stroke_at
        self.true: list = []
        self.est: list = []
        self._road = None
        if spec.estimator is None:
            raise ValueError("an estimated state needs the estimator's tuning "
                             "(StateSpec.estimator)")
        if spec.estimator.road_input:
            if spec.preview_road is None:
                raise ValueError("the estimator's road input needs the preview's road")
            height, noise = spec.preview_road
            # its own stream: the look-ahead sensor's reading of each road sample
            rng = np.random.default_rng([spec.seed, 0x524F4144])   # "ROAD"
            self._road = (height, float(noise), rng)
            self._h_next = self._read_height(0)
        self._k = 0
        # the link stroke the filter's input follows, at the last reading [m] (a
        # complementary filter of the commanded u and the encoder's stroke)
        self._stroke: float | None = None
        self._gain = float(spec.estimator.stroke_gain)
        if not 0.0 <= self._gain <= 1.0:
            raise ValueError(f"the estimator's stroke_gain must be in [0, 1], found "
                             f"{spec.estimator.stroke_gain:g}")

    def state(self, x_true, body_acc: float, travel: float, link_angle: float,
              wheel_acc: float = 0.0):
        r = self.bank.read(body_acc, travel, link_angle, wheel_acc)
        acc, tr, ang = r[:3]
        if self.kalman is None:
            # The run starts at rest: the first reading of the body acceleration is
            # its bias (a zeroing at standstill), the bias state's start value; the
            # wheel accelerometer's is a reading with the road still
            # (SensorBank.wheel_zero_reading).
            wheel0 = (self.bank.wheel_zero_reading(),) if len(r) > 3 else ()
            self.kalman = SteadyStateKalman(self._lm, self._dt, self._spec.estimator,
                                            self._std, delay=self.sensors.delay_samples,
                                            bias0=(acc, *wheel0))
        if self._road is not None:
            # the road velocity over the step starting now, from the look-ahead
            # sensor's readings of the heights at its two ends (read once each)
            h0, self._h_next = self._h_next, self._read_height(self._k + 1)
            self.kalman.road((self._h_next - h0) / self._dt)
        self._k += 1
        stroke = self._stroke_at(ang)
        if self._stroke is None:
            self._stroke = stroke
        else:
            # the filter's input over the step this reading ends: the commanded u
            # moves the stroke it tracks, plus a share of the encoder's difference
            # (EstimatorSpec.stroke_gain; the run's link is not what it was told)
            pred = self._stroke + self._dt * self.kalman.input_before
            new = pred + self._gain * (stroke - pred)
            self.kalman.measured_input((new - self._stroke) / self._dt)
            self._stroke = new
        x = self.kalman.estimate(tr - stroke, acc, *r[3:])
        self.true.append(tuple(x_true))
        self.est.append(x)
        return x

    def _read_height(self, k: int) -> float:
        """The preview's reading of the road height at step k's sample [m]."""
        height, noise, rng = self._road
        h = float(np.asarray(height(np.array([k * self._dt])), dtype=float)[0])
        return h + (rng.normal(0.0, noise) if noise > 0 else 0.0)

    def applied(self, u: float) -> None:
        self.kalman.applied(u)

    def report(self) -> dict:
        """True and estimated states per control step and the filter's prediction."""
        k = self.kalman
        return {"state_true": np.asarray(self.true, float),
                "state_estimate": np.asarray(self.est, float),
                "predicted_std": k.predicted_std[:4].tolist(),
                "measurement_std": list(self._std),
                "bias_estimate_m_s2": k.bias_estimate,
                "bias_predicted_std_m_s2": (float(k.predicted_std[k.nx]) if k.nb >= 1
                                            else None),
                "wheel_bias_estimate_m_s2": k.wheel_bias_estimate,
                "kalman_gain": k.L.tolist()}


def make_state_feed(spec: StateSpec | None, lm, dt: float, stroke_at, gamma: float):
    """The feed ``spec`` asks for (None: measured)."""
    if spec is None or spec.kind == "measured":
        return MeasuredState()
    if spec.kind == "estimated":
        return EstimatedState(spec, lm, dt, stroke_at, gamma)
    raise ValueError(f"unknown state source {spec.kind!r}; valid: measured, estimated")
