"""Road inputs: each gives the road height z_r(t) [m] and its velocity [m/s].

Sources: cam bump, thesis eq. 3.69-3.71; highway white noise, eq. 3.64-3.66 with
the intensity convention of SPEC section 5; a sine for frequency checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CamBump:
    """Smooth bump of the eccentric cam (eq. 3.69-3.71).

    z_r = (h_cam + h_e) sin(theta_cam), theta_cam = theta_amp (1 - cos(2 pi f_r t))
    for start_periods*T <= t <= (start_periods+1)*T, T = 1/f_r, else 0.

    Attributes
    ----------
    h_cam : float  Cam eccentricity [m] (5 mm).
    h_e : float  The thesis's offset term [m] (0.15 mm).
    f_r : float  Cam motion frequency [Hz] (1.984).
    theta_amp : float  Half the cam's angle swing [rad] (0.3708).
    start_periods : float  Bump starts after this many periods T (6).
    """

    h_cam: float = 5e-3
    h_e: float = 0.15e-3
    f_r: float = 1.984
    theta_amp: float = 0.3708
    start_periods: float = 6.0

    @property
    def period(self) -> float:
        return 1.0 / self.f_r

    def _window(self, t):
        t = np.asarray(t, dtype=float)
        t0 = self.start_periods * self.period
        return t, (t >= t0) & (t <= t0 + self.period)

    def cam_angle(self, t):
        """theta_cam(t) (eq. 3.70) [rad]."""
        t, w = self._window(t)
        return np.where(w, self.theta_amp * (1.0 - np.cos(2 * math.pi * self.f_r * t)), 0.0)

    def cam_rate(self, t):
        """d theta_cam/dt [rad/s]."""
        t, w = self._window(t)
        om = 2 * math.pi * self.f_r
        return np.where(w, self.theta_amp * om * np.sin(om * t), 0.0)

    def height(self, t):
        """Road height z_r (eq. 3.69) [m]."""
        return (self.h_cam + self.h_e) * np.sin(self.cam_angle(t))

    def velocity(self, t):
        """Road velocity dz_r (eq. 3.71) [m/s]."""
        return (self.h_cam + self.h_e) * self.cam_rate(t) * np.cos(self.cam_angle(t))

    @property
    def bump_height(self) -> float:
        """Peak road height [m] (3.479 mm for the thesis's values)."""
        return (self.h_cam + self.h_e) * math.sin(2 * self.theta_amp)


@dataclass(frozen=True)
class WhiteNoiseHighway:
    """Road velocity as white noise of intensity V (eq. 3.64-3.66, SPEC section 5).

    E[w(t) w(t+tau)] = V delta(tau), V = 2 pi eps_f v. In discrete time each
    sample is N(0, V/dt), held over its step [dt]; z_r is its exact integral
    (piecewise linear between samples), starting at 0.

    Attributes
    ----------
    eps_f : float  Roughness factor [m] (4.9e-6, medium-quality road).
    speed : float  Vehicle speed v [m/s] (25).
    dt : float  Sample (hold) time of the noise [s].
    duration : float  Length of the realisation [s].
    seed : int  Seed of the generator (numpy PCG64).
    """

    eps_f: float = 4.9e-6
    speed: float = 25.0
    dt: float = 1e-3
    duration: float = 6.0
    seed: int = 0

    @property
    def intensity(self) -> float:
        """White-noise intensity V = 2 pi eps_f v [m^2/s]."""
        return 2 * math.pi * self.eps_f * self.speed

    def samples(self) -> np.ndarray:
        """The held road-velocity samples w_k [m/s], k = 0 .. ceil(duration/dt)."""
        n = int(math.ceil(self.duration / self.dt - 1e-9)) + 1
        rng = np.random.default_rng(self.seed)
        return rng.standard_normal(n) * math.sqrt(self.intensity / self.dt)

    def _index(self, t):
        t = np.asarray(t, dtype=float)
        w = self.samples()
        k = np.clip(np.floor(t / self.dt + 1e-9).astype(int), 0, len(w) - 1)
        return t, w, k

    def velocity(self, t):
        """Road velocity, the sample held over [k dt, (k+1) dt) [m/s]."""
        _, w, k = self._index(t)
        return w[k]

    def height(self, t):
        """Road height, the exact integral of the held velocity [m]."""
        t, w, k = self._index(t)
        z_k = np.concatenate(([0.0], np.cumsum(w) * self.dt))
        return z_k[k] + w[k] * (t - k * self.dt)


@dataclass(frozen=True)
class SineRoad:
    """z_r = amplitude sin(2 pi f t) [m], starting at rest height 0.

    Attributes
    ----------
    amplitude : float  [m]
    frequency : float  [Hz]
    """

    amplitude: float = 1e-3
    frequency: float = 2.0

    def height(self, t):
        t = np.asarray(t, dtype=float)
        return self.amplitude * np.sin(2 * math.pi * self.frequency * t)

    def velocity(self, t):
        t = np.asarray(t, dtype=float)
        om = 2 * math.pi * self.frequency
        return self.amplitude * om * np.cos(om * t)


Road = CamBump | WhiteNoiseHighway | SineRoad
